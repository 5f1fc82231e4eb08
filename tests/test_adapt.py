"""Whole adaptation runs: validity, count on target, error bounds, polishing invariants."""

import numpy as np
import pytest
from anisoadapt.adapt import MetricOptions, adapt
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.mesh import rectangle
from anisoadapt.options import PolishOptions
from anisoadapt.polish import polish
from helpers import assert_valid_rectangle

I = {"f1": 14.74, "f2": 95.29}


def r_of(err, n, name):
    return figure_of_merit(err, n, I[name])


@pytest.fixture(scope="module")
def f1_exact():
    f = Expression(F1)
    return adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=8, hessian=f.hessian)


def test_exact_f1_valid_on_target_and_below_peers(f1_exact):
    res = f1_exact
    assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
    assert_valid_rectangle(res.unpolished, *PAPER_DOMAIN)
    assert abs(res.mesh.n_triangles / 1000 - 1) <= 0.03
    r = r_of(res.error, res.mesh.n_triangles, "f1")
    assert r <= 1.3  # best peer (MMG2D/BAMG) measured 1.44-1.63 for f1
    bt = res.mesh.boundary_triangles
    assert res.triangle_error[bt].max() <= 1.3 * res.triangle_error[~bt].max()
    assert res.stats["fraction_lengths_in_range"] >= 0.9
    assert res.mesh.min_angles.min() >= 5.0 - 1e-9 or res.mesh.min_angles.min() >= res.unpolished.min_angles.min()


def test_history_records_each_iteration(f1_exact):
    h = f1_exact.history
    assert len(h) >= 8 and [row.iteration for row in h] == list(range(len(h)))
    assert all(row.error > 0 and row.gamma > 0 and row.seconds >= 0 for row in h)
    assert "error" in f1_exact.mesh.cell_data


def test_polishing_never_raises_the_maximum_and_keeps_the_floor():
    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, elements=600, iterations=4, hessian=f.hessian, polish_options=None)
    before, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=10)
    out, rep = polish(res.mesh, f, PolishOptions(iterations=30, min_angle=10.0))
    after, _ = interpolation_error(out.points, out.triangles, f, order=10)
    assert after <= before * (1 + 1e-12) and rep.moves > 0 and after < 0.95 * before
    assert_valid_rectangle(out, *PAPER_DOMAIN)
    np.testing.assert_array_equal(out.triangles, res.mesh.triangles)
    old_floor = min(10.0, res.mesh.min_angles.min())
    assert out.min_angles.min() >= old_floor - 1e-9


def test_recovered_f2_reaches_paper_error():
    # The polished error at 1000 triangles moves by +-10% with the iteration count (each
    # count ends on a different mesh of the loop's noisy fixed point): the median of three
    # counts is the property, one count alone would be a coin toss near the bar.
    f = Expression(F2)
    errors = []
    for iterations in (13, 15, 17):
        res = adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=iterations, hessian="recovered")
        assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
        assert abs(res.mesh.n_triangles / 1000 - 1) <= 0.03
        assert res.error <= 0.05
        if iterations == 15:  # the paper's run: its last 5 iterations have settled
            last = [row.error for row in res.history[-5:]]
            assert (max(last) - min(last)) / min(last) < 0.10
        errors.append(res.error)
    assert sorted(errors)[1] <= 0.045  # paper: 0.048; BAMG's own recovery 0.058, MMG2D 0.10


def test_callback_stops_early():
    f = Expression(F1)
    seen = []
    res = adapt(f, domain=PAPER_DOMAIN, elements=300, iterations=10, hessian=f.hessian,
                polish_options=None, callback=lambda row: seen.append(row) or len(seen) == 2)
    assert len(res.history) == 2 == len(seen)


def test_adapt_argument_errors():
    f = Expression(F1)
    with pytest.raises(ValueError, match="elements"):
        adapt(f, domain=PAPER_DOMAIN, elements=1)
    with pytest.raises(ValueError, match="hessian"):
        adapt(f, domain=PAPER_DOMAIN, elements=100, hessian="analytic")
    with pytest.raises(ValueError, match="domain"):
        adapt(f, elements=100)
    with pytest.raises(ValueError, match="returned shape"):
        adapt(f, mesh=rectangle(0, 1, 0, 1, 50), elements=100, hessian=lambda x, y: np.zeros((3, 2, 2)))
    with pytest.raises(ValueError, match="gradation"):
        MetricOptions(gradation=1.0)


def _without(mesh, drop):
    """Sub-mesh keeping the triangles whose centroid is not in `drop`, renumbered."""
    from anisoadapt.mesh import Mesh

    c = mesh.points[mesh.triangles].mean(axis=1)
    tris = mesh.triangles[~drop(c[:, 0], c[:, 1])]
    used = np.unique(tris)
    remap = np.full(mesh.n_points, -1)
    remap[used] = np.arange(len(used))
    return Mesh(mesh.points[used], remap[tris])


@pytest.mark.parametrize(
    ("name", "expr"),
    [("lshape", "(x**2 + y**2)**(1/3.)*sin(2/3.*(atan2(y, x) + pi/2))"), ("hole", "sin(3*x)*cos(2*y)")],
)
def test_non_convex_domains_stay_valid_and_on_target(name, expr):
    from anisoadapt.mesh import grid

    if name == "lshape":  # re-entrant corner at the origin, singular solution there
        mesh = _without(grid(-1, 1, -1, 1, 16, 16), lambda x, y: (x < 0) & (y < 0))
    else:  # a square hole in the middle
        mesh = _without(grid(0, 3, 0, 3, 18, 18), lambda x, y: (x > 1) & (x < 2) & (y > 1) & (y < 2))
    f = Expression(expr)
    res = adapt(f, mesh=mesh, elements=1500, iterations=8)
    res.mesh.check()
    assert abs(res.mesh.areas.sum() - mesh.areas.sum()) <= 1e-12 * mesh.areas.sum()
    assert abs(res.mesh.n_triangles / 1500 - 1) <= 0.03
    assert res.mesh.boundary_kind.tolist().count(2) >= (6 if name == "lshape" else 8)  # corners kept
    uniform, _ = interpolation_error(mesh.points, mesh.triangles, f, order=16)
    assert res.error < 0.3 * uniform
