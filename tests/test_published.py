"""Regression gate: the quality figures the README publishes, read from README.md itself,
must hold within 5% (issue 14, item 7). A change that loses accuracy fails here; a change
that gains it must update the README (and so the bar).

r = L-inf * N / (2 I / (3 sqrt 3)) with the order-20 lattice error, as `benchmarks/paper.py`
measures it.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from anisoadapt.adapt import adapt
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.saddle import SADDLE_DENSITY
from helpers import assert_valid_rectangle

sys.path.append(str(Path(__file__).resolve().parents[1] / "benchmarks"))
from published import figure  # noqa: E402 - benchmarks/published.py, the one README parser

FUNCTIONS = {"f1": F1, "f2": F2}
MARGIN = 1.05  # the published figure may be missed by at most 5%
I = {name: figure(f"I {name}") for name in FUNCTIONS}
COUNT = figure("count tolerance %") / 100
IN_RANGE = figure("edges in range %") / 100
BOUNDARY = figure("boundary/interior exact")


def _integrals(text: str, n: int = 1200):
    x0, x1, y0, y1 = PAPER_DOMAIN
    hx, hy = (x1 - x0) / n, (y1 - y0) / n
    x, y = np.meshgrid(x0 + hx * (np.arange(n) + 0.5), y0 + hy * (np.arange(n) + 0.5))
    h = Expression(text).hessian(x.ravel(), y.ravel())
    det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] ** 2
    root = np.sqrt(np.abs(det)) * hx * hy
    return float(root[det > 0].sum()), float(root[det < 0].sum())


@pytest.mark.parametrize("name", FUNCTIONS)
def test_integral_and_saddle_optimum(name):
    plus, minus = _integrals(FUNCTIONS[name])
    assert plus + minus == pytest.approx(I[name], rel=1e-3)
    r_star = figure(f"r* {name}")
    assert (plus + SADDLE_DENSITY * minus) / (plus + minus) == pytest.approx(r_star, abs=1e-3)


@pytest.mark.parametrize(("name", "n", "key"), [
    ("f1", 500, "fig1 uniform 500"), ("f1", 1000, "fig1 uniform 1000"), ("f1", 2000, "fig1 uniform 2000"),
    ("f2", 1000, "f2 uniform")])
def test_uniform_column(name, n, key):
    mesh = rectangle(*PAPER_DOMAIN, elements=n)
    err, _ = interpolation_error(mesh.points, mesh.triangles, Expression(FUNCTIONS[name]), order=20)
    assert err == pytest.approx(figure(key), rel=5e-3)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_exact_hessian_at_1000_meets_the_readme(name):
    f = Expression(FUNCTIONS[name])
    res = adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=15, hessian="exact")
    mesh = res.mesh
    assert_valid_rectangle(mesh, *PAPER_DOMAIN)
    assert abs(mesh.n_triangles / 1000 - 1) <= COUNT
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=20)
    r = figure_of_merit(err, mesh.n_triangles, I[name])
    assert r <= MARGIN * figure(f"exact r {name} 1000"), r
    assert res.stats["fraction_lengths_in_range"] >= IN_RANGE
    bt = mesh.boundary_triangles
    assert tri_err[bt].max() <= BOUNDARY * tri_err[~bt].max()


def test_recovered_f2_at_1000_meets_the_readme():
    # The polished error at 1000 triangles moves by a few percent with the iteration count
    # (each count ends on another mesh of the loop's noisy fixed point, and polishing is
    # chaotic): the median of five counts is the property the README's figure states.
    f = Expression(F2)
    published = figure("f2 recovered error")
    variation = figure("last-5 variation %") / 100
    errors = []
    for iterations in (11, 13, 15, 17, 19):
        res = adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=iterations, hessian="recovered")
        assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
        assert abs(res.mesh.n_triangles / 1000 - 1) <= 0.03
        if iterations == 15:  # the paper's run: its last 5 iterations have settled
            last = [row.error for row in res.history[-5:]]
            assert (max(last) - min(last)) / min(last) <= MARGIN * variation
        errors.append(res.error)
    assert sorted(errors)[2] <= MARGIN * published, errors  # the paper: 0.048
