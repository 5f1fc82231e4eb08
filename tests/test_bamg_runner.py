"""benchmarks/bamg.py: the BAMG peer's runner (ffbamg comes with Debian's freefem++, which
`make deps` installs)."""

import importlib.util
from pathlib import Path

import numpy as np
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.metric import linf_metric
from anisoadapt.tensor import pack

from helpers import assert_valid_rectangle

_spec = importlib.util.spec_from_file_location(
    "bamg_runner", Path(__file__).resolve().parents[1] / "benchmarks" / "bamg.py")
bamg = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bamg)

def test_msh_reader_turns_triangles_counter_clockwise(tmp_path):
    p = tmp_path / "t.msh"
    p.write_text("4 2 4\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n1 3 2 0\n1 3 4 0\n1 2 1\n2 3 1\n3 4 1\n4 1 1\n")
    mesh = bamg.read_freefem_msh(p)
    assert mesh.triangles.dtype == np.int64
    assert (mesh.areas > 0).all() and mesh.areas.sum() == 1.0


def test_bamg_adapts_f2_to_the_given_metric(tmp_path):
    f = Expression(F2)
    start = rectangle(*PAPER_DOMAIN, elements=1000)
    packed = pack(linf_metric(start, f.hessian(*start.points.T), 1000.0,
                              gradation=None, sign_aware=False))
    binary = bamg.bamg_binary()
    assert binary is not None, bamg.why_no_bamg()
    out, seconds = bamg.run_bamg(binary, start, packed, tmp_path)
    assert_valid_rectangle(out, *PAPER_DOMAIN, rtol_area=1e-10)
    assert 850 <= out.n_triangles <= 1150 and seconds > 0
    # bamg used the metric given, vertex for vertex (its -oM file: 6 digits)
    assert bamg.metric_change(tmp_path, packed) < 1e-5
