"""What importing costs (issue 18): the package's names load lazily, and a process that only
remeshes (the Python API or ``anisoadapt remesh``) does not import sympy.

Each check runs in a fresh interpreter (this test process has imported everything), with
the tests' PYTHONPATH, so that it sees the package the tests import.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from anisoadapt.generators import grid
from anisoadapt.io import write_mesh, write_metric

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "OPENBLAS_NUM_THREADS": "1"}
HEAVY = ("sympy", "scipy", "scipy.spatial", "scipy.sparse")
#: Modules that the remesh path may not import.
NOT_FOR_REMESHING = ("sympy",)
#: Its anisoadapt modules that only adapt or Expression need.
ADAPT_ONLY = ("anisoadapt.adapt", "anisoadapt.expression", "anisoadapt.problem", "anisoadapt.recovery",
              "anisoadapt.start", "anisoadapt.meshing", "anisoadapt.polish")
REPORT = ("import json, sys\n"
          f"print(json.dumps({{'heavy': sorted(m for m in {HEAVY!r} if m in sys.modules),\n"
          "                  'modules': sorted(m for m in sys.modules if m.startswith('anisoadapt'))}))\n")


def python(code: str, *args, cwd=None) -> dict:
    """Run `code` then `REPORT` in a fresh interpreter; the heavy modules and the anisoadapt
    modules it had imported."""
    p = subprocess.run([sys.executable, "-c", code + "\n" + REPORT, *map(str, args)], capture_output=True,
                       text=True, env=ENV, cwd=cwd, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_import_anisoadapt_imports_no_submodule():
    seen = python("import anisoadapt")
    assert seen == {"heavy": [], "modules": ["anisoadapt"]}


def test_remeshing_python_api_does_not_import_sympy():
    seen = python("import anisoadapt, anisoadapt.remesh, anisoadapt.io\n"
                  "from anisoadapt import Mesh, read_mesh, remesh")
    assert not set(seen["heavy"]) & set(NOT_FOR_REMESHING), seen
    assert not set(seen["modules"]) & set(ADAPT_ONLY), seen


@pytest.fixture
def pair(tmp_path):
    """A labelled Medit .mesh + .sol pair (a grid: its sides labelled), so that the remesh
    goes through `Domain.from_mesh`."""
    mesh = grid(0, 2, 0, 1, 8, 4)
    metric = np.tile([100.0, 0.0, 100.0], (mesh.n_points, 1))
    write_mesh(mesh, tmp_path / "start.mesh")
    write_metric(tmp_path / "start.sol", metric)
    return tmp_path


def test_remesh_command_does_not_import_sympy_or_scipy(pair):
    # the CLI's main, as python -m anisoadapt runs it, then what it had imported
    main = "import sys\nfrom anisoadapt.cli import main\nassert main(sys.argv[1:]) == 0\n"
    for argv in (["remesh", "-q", "--mesh-in", "start.mesh", "--metric-in", "start.sol", "--mesh-out", "out.mesh"],
                 ["remesh", "-q", "--mesh-in", "start.mesh", "--mesh-out", "out.vtu", "--ridge-angle", "30"]):
        seen = python(main, *argv, cwd=pair)
        assert not set(seen["heavy"]) & set(NOT_FOR_REMESHING), (argv, seen)
        # a polygon of few curves needs no scipy (about 1 s and 40 MB of a fresh process)
        assert not [m for m in seen["heavy"] if m.startswith("scipy")], (argv, seen)
        assert not set(seen["modules"]) & set(ADAPT_ONLY), (argv, seen)
    assert (pair / "out.mesh").is_file() and (pair / "out.sol").is_file() and (pair / "out.vtu").is_file()
    p = subprocess.run([sys.executable, "-m", "anisoadapt", "remesh", "--help"], capture_output=True, text=True,
                       env=ENV, timeout=120)
    assert p.returncode == 0 and "--mesh-in" in p.stdout, p.stderr


def test_every_exported_name_loads_and_the_functions_keep_their_names():
    code = ("import anisoadapt as a\n"
            "import anisoadapt.adapt, anisoadapt.remesh  # the submodules first: they are bound, then replaced\n"
            "import importlib, types\n"
            "assert a.adapt is importlib.import_module('anisoadapt.adapt').adapt\n"
            "assert a.remesh is importlib.import_module('anisoadapt.remesh').remesh\n"
            "assert not isinstance(a.adapt, types.ModuleType) and not isinstance(a.remesh, types.ModuleType)\n"
            "assert isinstance(a.options, types.ModuleType) and isinstance(a.plot, types.ModuleType)\n"
            "assert sorted(a.__all__) == sorted([*a._WHERE, *a._SUBMODULES])\n"
            "assert set(a.__all__) <= set(dir(a))\n"
            "from anisoadapt import *  # noqa: F403\n"
            "for name in a.__all__:\n"
            "    assert getattr(a, name) is globals()[name], name\n"
            "try:\n"
            "    a.no_such_name\n"
            "except AttributeError as exc:\n"
            "    assert 'no_such_name' in str(exc)\n"
            "else:\n"
            "    raise AssertionError('no AttributeError')\n")
    python(code)
    # the other order: the name first, then the module
    python("import anisoadapt as a, types\nf = a.adapt\nfrom anisoadapt.adapt import adapt\n"
           "import anisoadapt.adapt\nassert a.adapt is f is adapt and isinstance(f, types.FunctionType)\n")


def test_expression_and_adapt_load_on_use():
    seen = python("from anisoadapt import Expression, adapt\n"
                  "f = Expression('x*y')\n"
                  "res = adapt(f, domain=(0, 1, 0, 1), elements=50, iterations=1, polish_options=None)\n"
                  "assert res.mesh.n_triangles > 0")
    assert "sympy" in seen["heavy"] and "anisoadapt.adapt" in seen["modules"]
