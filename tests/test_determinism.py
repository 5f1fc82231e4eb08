"""Determinism: the same input and options give the same mesh, bit for bit (sha256 of
points.tobytes(), triangles.tobytes() and the carried metric), call after call, thread
against thread and process against process (with different hash seeds), for remesh and a
short adapt run."""

import hashlib
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import anisoadapt
import numpy as np
import pytest
from anisoadapt.adapt import adapt
from anisoadapt.expression import F1, PAPER_DOMAIN, Expression
from anisoadapt.options import PolishOptions, RemeshOptions
from anisoadapt.remesh import remesh
from test_properties import build_domain, metric_field

# Three cases that exercise every operation: a jittered L-shape under a smooth metric, a
# square with a hole under a metric with a 1e6 jump, a warped quadrilateral under a
# metric of aspect ratio 1e3; default options (all on).
DOMAIN = dict(cells=10, aspect_exp=0.2, jitter=0.25, quarter=0, angle=None, scale_exp=0.0,
              offset=[0.5, -0.25], seed=7)
CASES = {
    "lshape-smooth": dict(DOMAIN, shape="lshape", kind="smooth", elements=1500, metric_seed=1),
    "hole-jump": dict(DOMAIN, shape="hole", kind="discontinuous", jump_exp=6.0, elements=1500, metric_seed=2),
    # metric_seed 11: one direction everywhere (uncorrelated rotations ask for 60x more
    # triangles than the metric predicts, and take a minute)
    "quad-anisotropic": dict(DOMAIN, shape="quad", kind="anisotropic", aspect_metric_exp=3.0,
                             elements=1500, metric_seed=11),
}


def digest(mesh) -> str:
    h = hashlib.sha256()
    h.update(mesh.points.tobytes())
    h.update(mesh.triangles.tobytes())
    if "metric" in mesh.point_data:  # the metric remesh carries to the new vertices
        h.update(np.ascontiguousarray(mesh.point_data["metric"]).tobytes())
    return h.hexdigest()


def remesh_input(name):
    p = CASES[name]
    dom = build_domain(p)
    return dom.mesh, metric_field(dom.mesh, dom, p)


def remesh_digest(name) -> str:
    mesh, metric = remesh_input(name)
    out, _ = remesh(mesh, metric, RemeshOptions())
    return digest(out)


def adapt_digest() -> str:
    f = Expression(F1)
    res = adapt(f, domain=PAPER_DOMAIN, elements=400, iterations=3,
                polish_options=PolishOptions(iterations=10, spike_rounds=1))
    return digest(res.mesh)


def all_digests() -> dict:
    out = {name: remesh_digest(name) for name in CASES}
    out["adapt"] = adapt_digest()
    return out


def test_cases_are_not_trivial():
    # every case changes the mesh by all four operations (else determinism is cheap)
    for name in CASES:
        mesh, metric = remesh_input(name)
        out, st = remesh(mesh, metric, RemeshOptions())
        assert min(st["splits"], st["collapses"], st["swaps"], st["smooths"]) > 0, (name, st)
        assert out.n_triangles > 500


@pytest.mark.parametrize("name", CASES)
def test_repeated_remesh_is_bit_identical(name):
    mesh, metric = remesh_input(name)
    digests = {digest(remesh(mesh, metric, RemeshOptions())[0]) for _ in range(3)}
    assert len(digests) == 1
    # a copy of the input (other addresses, same values) gives the same mesh too
    again = remesh(mesh.replace(points=mesh.points.copy(), triangles=mesh.triangles.copy()), metric.copy())[0]
    assert digest(again) in digests


def test_concurrent_remesh_calls_agree():
    # the GIL is released during remesh: two threads at once must not share state
    mesh, metric = remesh_input("hole-jump")
    with ThreadPoolExecutor(2) as pool:
        outs = list(pool.map(lambda _: digest(remesh(mesh, metric)[0]), range(4)))
    assert len(set(outs)) == 1
    assert outs[0] == remesh_digest("hole-jump")


def test_repeated_adapt_is_bit_identical():
    assert adapt_digest() == adapt_digest()


def test_separate_processes_agree():
    here = all_digests()
    tests = Path(__file__).resolve().parent
    package = Path(anisoadapt.__file__).resolve().parent.parent
    script = (f"import json, sys; sys.path.insert(0, {str(tests)!r}); "
              "import test_determinism as t; print(json.dumps(t.all_digests()))")
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(package), str(tests)]),
               "PYTHONHASHSEED": hash_seed, "OPENBLAS_NUM_THREADS": "1"}
        run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                             timeout=300, check=True)
        assert json.loads(run.stdout.strip().splitlines()[-1]) == here, f"PYTHONHASHSEED={hash_seed}"
    assert len(set(here.values())) == len(here)  # four different meshes, not one
    np.testing.assert_equal(len(here), len(CASES) + 1)
