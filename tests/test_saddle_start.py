"""adapt's start for a Hessian that is one saddle: the test that recognises it, the rows of
optimal saddle triangles, the boundary constraint of the metric, and the run (issue 6,
item 3: x^2 - y^2 at 2000 triangles, r <= 0.68)."""

import numpy as np
import pytest
from anisoadapt.adapt import MetricOptions, adapt
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.metric import boundary_tangents, linf_metric
from anisoadapt.saddle import SADDLE_DENSITY, coherent_saddle, saddle_rows

SQUARE = (-1.0, 1.0, -1.0, 1.0)
I_SADDLE = 8.0  # integral of sqrt|det H| = 2 over the square, for x^2 - y^2 and y^2 - x^2


def _on_start(text, domain=SQUARE, elements=1000):
    m = rectangle(*domain, elements, cells="equilateral")
    h = Expression(text).hessian(m.points[:, 0], m.points[:, 1])
    return coherent_saddle(h, np.ones(m.n_points))


@pytest.mark.parametrize("text, axis, ratio", [
    ("x**2 - y**2", 0, 1.0), ("y**2 - x**2", 1, 1.0), ("3*x**2 - y**2 + 2*x - y", 0, 3.0),
    ("x**2 - 4*y**2", 0, 0.25),
])
def test_coherent_saddle_finds_the_axis_and_ratio(text, axis, ratio):
    found = _on_start(text)
    assert found is not None and found[0] == axis
    assert found[1] == pytest.approx(ratio, rel=1e-9)


@pytest.mark.parametrize("text, domain", [
    ("x**2 + y**2", SQUARE),  # definite
    ("x*y", SQUARE),  # eigenvectors at 45 degrees
    ("x**2 - y**2 + 0.3*x*y", SQUARE),  # rotated by 4 degrees
    ("x**4 - y**2", SQUARE),  # the ratio varies
    ("(x**2 - y**2) * exp(x)", SQUARE),  # the size (and the directions) vary
    ("x**2 - y**2 + 2*y**4", SQUARE),  # a bowl near y = +-1
    (F1, PAPER_DOMAIN), (F2, PAPER_DOMAIN),  # the paper's: about 73% of I in saddles
])
def test_coherent_saddle_rejects_everything_else(text, domain):
    assert _on_start(text, domain) is None


def test_coherent_saddle_validates_its_input():
    with pytest.raises(ValueError, match="weights"):
        coherent_saddle(np.zeros((3, 2, 2)), np.ones(2))
    assert coherent_saddle(np.zeros((3, 2, 2)), np.ones(3)) is None  # f linear: no saddle


def _edge_q(mesh, h):
    """|v^T H v| per edge and the edges' boundary flag."""
    e = mesh.edges
    v = mesh.points[e[:, 1]] - mesh.points[e[:, 0]]
    q = np.abs(np.einsum("ni,ij,nj->n", v, h, v))
    b = np.sort(mesh.boundary_edges, axis=1)
    key = lambda a: a[:, 0] * mesh.n_points + a[:, 1]  # noqa: E731
    return q, np.isin(key(e), key(b))


@pytest.mark.parametrize("elements", [2, 7, 60, 500, 2000, 4000, 30000])
@pytest.mark.parametrize("axis, ratio", [(0, 1.0), (1, 1.0), (0, 3.0), (1, 0.2)])
def test_saddle_rows_tile_the_rectangle_with_the_count(elements, axis, ratio):
    x0, x1, y0, y1 = 0.0, 3.0, -1.0, 1.0
    m = saddle_rows(x0, x1, y0, y1, elements, axis, ratio)
    m.check()
    assert np.all(m.areas > 0)
    assert m.areas.sum() == pytest.approx((x1 - x0) * (y1 - y0), rel=1e-12)
    assert np.isin(m.points[m.boundary_edges.ravel(), 0], [x0, x1]).sum() + np.isin(
        m.points[m.boundary_edges.ravel(), 1], [y0, y1]).sum() >= 2 * len(m.boundary_edges)
    if elements >= 500:
        assert abs(m.n_triangles / elements - 1.0) <= 0.02


@pytest.mark.parametrize("text, axis, ratio", [("x**2 - y**2", 0, 1.0), ("y**2 - x**2", 1, 1.0),
                                               ("3*x**2 - y**2", 0, 3.0)])
@pytest.mark.parametrize("elements", [1000, 2000, 8000])
def test_saddle_rows_are_near_optimal_for_their_saddle(text, axis, ratio, elements):
    f = Expression(text)
    m = saddle_rows(*SQUARE, elements, axis, ratio)
    h = f.hessian(np.zeros(1), np.zeros(1))[0]
    q, boundary = _edge_q(m, h)
    # the interior edges: the optimal triangle's, all with the same |v^T H v| (up to the
    # rows' stretch to fit the square); no boundary edge above them (the sides across the
    # rows have their own vertices: a row-high edge would have 5/4 of it)
    inner = np.median(q[~boundary])
    assert q[~boundary].max() <= 1.1 * inner
    assert q[boundary].max() <= 1.0 * q[~boundary].max()
    err, _ = interpolation_error(m.points, m.triangles, f, order=20)
    r = figure_of_merit(err, m.n_triangles, I_SADDLE * np.sqrt(ratio))
    assert SADDLE_DENSITY * 0.99 < r <= 0.65  # optimum 0.581; the grid of right triangles: 0.65


def test_saddle_rows_validate_their_input():
    with pytest.raises(ValueError, match="axis"):
        saddle_rows(*SQUARE, 100, axis=2)
    with pytest.raises(ValueError, match="ratio"):
        saddle_rows(*SQUARE, 100, ratio=-1.0)
    with pytest.raises(ValueError, match="x0 < x1"):
        saddle_rows(1.0, 0.0, 0.0, 1.0, 100)
    with pytest.raises(ValueError, match="elements"):
        saddle_rows(*SQUARE, 1)


def test_boundary_error_raises_the_metric_along_the_boundary_only():
    m = rectangle(*SQUARE, 400, cells="equilateral")
    h = np.tile(np.diag([2.0, -2.0]), (m.n_points, 1, 1))
    kw = dict(gradation=None, normalization_steps=0, sign_aware=True, saddle_shape=1.0, saddle_base="positive")
    plain = linf_metric(m, h, 400, **kw)
    raised = linf_metric(m, h, 400, boundary_error=1.2, **kw)
    seg, tangent = boundary_tangents(m)
    inside = np.ones(m.n_points, dtype=bool)
    inside[seg] = False
    np.testing.assert_array_equal(plain[inside], raised[inside])
    # k from the plain metric: along x (the base) it is k 3/4 |H_xx|
    k = plain[inside][0, 0, 0] / (0.75 * 2.0)
    m_tt = np.einsum("ni,nij,nj->n", tangent, raised[seg], tangent)
    np.testing.assert_allclose(m_tt, 1.5 * k * 2.0 / 1.2, rtol=1e-12)  # |H_tt| = 2 on every side
    assert np.all(np.linalg.eigvalsh(raised[seg] - plain[seg]) >= -1e-12)  # only raised
    with pytest.raises(ValueError, match="boundary_error"):
        linf_metric(m, h, 400, boundary_error=0.0, **kw)


def _r(res, f, i):
    err, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=20)
    return figure_of_merit(err, res.mesh.n_triangles, i)


@pytest.mark.parametrize("text", ["x**2 - y**2", "y**2 - x**2"])
def test_adapt_meets_the_saddle_bar_from_its_rows(text):
    # issue 6, item 3: r <= 0.68 at 2000 triangles (optimum 0.581); from the default
    # start (rows of |H|-equilateral triangles, the worst rotation for this saddle) 0.775
    f = Expression(text)
    res = adapt(f, domain=SQUARE, elements=2000, hessian=f.hessian)
    res.mesh.check()
    assert abs(res.mesh.n_triangles / 2000 - 1.0) <= 0.03
    assert _r(res, f, I_SADDLE) <= 0.63
    without = adapt(f, domain=SQUARE, elements=2000, hessian=f.hessian,
                    metric_options=MetricOptions(saddle_start=False))
    assert _r(without, f, I_SADDLE) > 0.72


def test_adapt_keeps_the_rows_with_a_recovered_hessian():
    f = Expression("2*x**2 - y**2 + x")
    res = adapt(f, domain=(0.0, 2.0, 0.0, 1.0), elements=1000, polish_options=None)
    assert all(abs(row.triangles - res.history[0].triangles) == 0 for row in res.history)
    assert _r(res, f, 2.0 * np.sqrt(8.0)) <= 0.68


def test_saddle_start_only_with_a_domain_and_the_sign_aware_metric():
    f = Expression("x**2 - y**2")
    given = adapt(f, mesh=rectangle(*SQUARE, 2000, cells="equilateral"), elements=2000, hessian=f.hessian,
                  polish_options=None)
    aware_off = adapt(f, domain=SQUARE, elements=2000, hessian=f.hessian, polish_options=None,
                      metric_options=MetricOptions(sign_aware=False))
    for res in (given, aware_off):
        assert _r(res, f, I_SADDLE) > 0.72
    with pytest.raises(ValueError, match="saddle_start"):
        MetricOptions(saddle_start="no")


def test_error_target_counts_the_optimal_saddle_triangles():
    # in error= mode the count is the one at which the rows' triangles (0.581 of the
    # definite optimum's error per triangle) reach the target: the error lands on it, with
    # 58% of the triangles the definite constant would ask for
    from anisoadapt.adapt import count_for_error

    f = Expression("x**2 - y**2")
    for target in (1e-3, 1e-4):
        res = adapt(f, domain=SQUARE, error=target, hessian=f.hessian)
        res.mesh.check()
        assert 0.9 * target <= res.error <= 1.15 * target
        m = rectangle(*SQUARE, 1000, cells="equilateral")
        definite = count_for_error(m, f.hessian(m.points[:, 0], m.points[:, 1]), target)
        assert res.mesh.n_triangles == pytest.approx(SADDLE_DENSITY * definite, rel=0.03)
