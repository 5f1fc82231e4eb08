"""Tests for anisoadapt.error: sampled interpolation error, element error constant, gamma(N)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from anisoadapt.error import (
    element_error_constant,
    figure_of_merit,
    gamma_continuous,
    interpolation_error,
    lattice,
)

# ---------------------------------------------------------------------------- helpers


def structured_mesh(nx, ny, lx=1.0, ly=1.0):
    """[0, lx] x [0, ly] split into nx*ny cells, each cut by one diagonal (CCW triangles)."""
    xs = np.linspace(0.0, lx, nx + 1)
    ys = np.linspace(0.0, ly, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    points = np.column_stack([gx.ravel(), gy.ravel()])
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    a = idx[:-1, :-1].ravel()
    b = idx[1:, :-1].ravel()
    c = idx[1:, 1:].ravel()
    d = idx[:-1, 1:].ravel()
    triangles = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return points, triangles.astype(np.int64)


def random_mesh(n_points, seed):
    """Delaunay mesh of random points in the unit square, oriented CCW."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    points = np.vstack([[[0, 0], [1, 0], [1, 1], [0, 1]], rng.random((n_points, 2))])
    triangles = Delaunay(points).simplices.astype(np.int64)
    p = points[triangles]
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (
        p[:, 1, 1] - p[:, 0, 1]
    ) * (p[:, 2, 0] - p[:, 0, 0])
    cw = cross < 0
    triangles[cw] = triangles[cw][:, [0, 2, 1]]
    return points, triangles


def quadratic(h):
    """q(x, y) = 1/2 [x y] H [x y]^T, vectorised."""
    h = np.asarray(h, dtype=float)

    def q(x, y):
        return 0.5 * (h[0, 0] * x * x + 2.0 * h[0, 1] * x * y + h[1, 1] * y * y)

    return q


def metric_edge_lengths2(tri_points, h):
    """Squared |H|-lengths v_i^T H v_i of the three edges of one triangle (3, 2)."""
    v = np.roll(tri_points, -2, axis=0) - np.roll(tri_points, -1, axis=0)
    return np.einsum("ij,jk,ik->i", v, h, v)


def random_spd(rng, lo=0.5, hi=3.0):
    theta = rng.uniform(0.0, np.pi)
    r = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return r @ np.diag(rng.uniform(lo, hi, size=2)) @ r.T


def random_triangle(rng, h, obtuse):
    """Random triangle that is clearly acute (or clearly obtuse) measured in the H-metric."""
    while True:
        tri = rng.uniform(-1.0, 1.0, size=(3, 2))
        q = np.sort(metric_edge_lengths2(tri, h))
        if q[0] < 0.05 * q[2]:
            continue  # avoid needle-like triangles
        if obtuse and q[2] > 1.3 * (q[0] + q[1]):
            return tri
        if not obtuse and q[2] < 0.8 * (q[0] + q[1]):
            return tri


def one_triangle(tri):
    return np.asarray(tri, dtype=float), np.array([[0, 1, 2]], dtype=np.int64)


# ---------------------------------------------------------------------------- lattice


@pytest.mark.parametrize("order", [1, 2, 3, 7, 16, 60])
def test_lattice_properties(order):
    lam = lattice(order)
    assert lam.shape == ((order + 1) * (order + 2) // 2 - 3, 3)
    assert lam.dtype == np.float64
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.all(lam >= 0.0)
    assert not np.any(np.isclose(lam, 1.0).any(axis=1)), "vertex rows must be excluded"
    # all points are distinct lattice points i/order
    ijk = np.rint(lam * order)
    np.testing.assert_allclose(lam * order, ijk, atol=1e-12)
    assert len({tuple(r) for r in ijk.astype(int)}) == lam.shape[0]


def test_lattice_cached_and_read_only():
    assert lattice(9) is lattice(9)
    with pytest.raises(ValueError, match="read-only"):
        lattice(9)[0, 0] = 1.0


@pytest.mark.parametrize("order", [0, -3, 2.0, "4", True])
def test_lattice_bad_order(order):
    with pytest.raises(ValueError, match="order"):
        lattice(order)


# ---------------------------------------------------------------------------- interpolation_error


def test_linear_function_has_zero_error():
    def f(x, y):
        return 2.0 * x - 3.0 * y + 0.5

    for points, triangles in (structured_mesh(5, 3), random_mesh(60, seed=1)):
        mx, per = interpolation_error(points, triangles, f, order=12)
        assert per.shape == (triangles.shape[0],)
        assert per.dtype == np.float64
        assert mx <= 1e-14
        assert np.all(per <= 1e-14)


def test_errata_item1_equilateral_identity():
    # H = I, equilateral triangle of side s: max |q - Pi q| = s^2 / 6 (paper's 16 would give s^2/3)
    s = 0.7
    tri = np.array([[0.3, -0.2], [0.3 + s, -0.2], [0.3 + s / 2, -0.2 + s * math.sqrt(3) / 2]])
    points, triangles = one_triangle(tri)
    mx, per = interpolation_error(points, triangles, quadratic(np.eye(2)), order=60)
    assert mx == pytest.approx(s * s / 6, rel=1e-3)
    assert per[0] == mx
    e = element_error_constant(points, triangles, np.eye(2)[None])
    assert e.shape == (1,)
    assert e[0] == pytest.approx(s * s / 6, rel=1e-12)


def test_errata_item1_random_spd_acute():
    rng = np.random.default_rng(20240607)
    for _ in range(3):
        h = random_spd(rng)
        points, triangles = one_triangle(random_triangle(rng, h, obtuse=False))
        mx, _ = interpolation_error(points, triangles, quadratic(h), order=80)
        e = element_error_constant(points, triangles, h[None])[0]
        assert mx == pytest.approx(e, rel=1e-3)
        assert mx <= e * (1 + 1e-12)  # samples can only under-estimate the true maximum
        # and it is not the edge-midpoint value: the circumcentre branch is exercised
        assert e > 1.01 * metric_edge_lengths2(points, h).max() / 8


def test_errata_item1_random_spd_obtuse():
    rng = np.random.default_rng(7)
    for _ in range(3):
        h = random_spd(rng)
        points, triangles = one_triangle(random_triangle(rng, h, obtuse=True))
        mx, _ = interpolation_error(points, triangles, quadratic(h), order=80)
        edge = metric_edge_lengths2(points, h).max() / 8
        e = element_error_constant(points, triangles, h[None])[0]
        assert mx == pytest.approx(edge, rel=1e-3)
        assert e == pytest.approx(edge, rel=1e-12)


def test_element_error_constant_whole_mesh_matches_sampling():
    # constant SPD H on a random Delaunay mesh: both branches occur, vectorised at once
    rng = np.random.default_rng(3)
    h = random_spd(rng, 1.0, 4.0)
    points, triangles = random_mesh(40, seed=5)
    m = triangles.shape[0]
    e = element_error_constant(points, triangles, np.broadcast_to(h, (m, 2, 2)))
    _, per = interpolation_error(points, triangles, quadratic(h), order=60)
    assert np.all(per <= e * (1 + 1e-10))
    assert np.all(per >= e * (1 - 5e-3))


def test_element_error_constant_uses_absolute_hessian():
    rng = np.random.default_rng(11)
    points, triangles = random_mesh(20, seed=2)
    m = triangles.shape[0]
    r, _ = np.linalg.qr(rng.normal(size=(m, 2, 2)))
    lam = rng.uniform(0.2, 3.0, size=(m, 2))
    signs = np.array([1.0, -1.0])
    h_abs = np.einsum("mij,mj,mkj->mik", r, lam, r)
    h_indef = np.einsum("mij,mj,mkj->mik", r, lam * signs, r)
    e_abs = element_error_constant(points, triangles, h_abs)
    np.testing.assert_allclose(element_error_constant(points, triangles, h_indef), e_abs, rtol=1e-12)
    np.testing.assert_allclose(element_error_constant(points, triangles, -h_abs), e_abs, rtol=1e-12)


def test_element_error_constant_singular_hessian():
    points, triangles = structured_mesh(2, 2)
    m = triangles.shape[0]
    h = np.zeros((m, 2, 2))
    h[:, 0, 0] = 2.0  # q = x^2, |H| singular
    e = element_error_constant(points, triangles, h)
    assert np.all(np.isfinite(e))
    _, per = interpolation_error(points, triangles, quadratic(h[0]), order=32)
    np.testing.assert_allclose(e, per, rtol=1e-12)
    np.testing.assert_array_equal(
        element_error_constant(points, triangles, np.zeros((m, 2, 2))), np.zeros(m)
    )


def test_per_triangle_matches_slow_reference():
    points, triangles = random_mesh(30, seed=4)

    def f(x, y):
        return np.exp(x) * np.sin(4 * y) + x * y * y

    order = 10
    _, per = interpolation_error(points, triangles, f, order=order)
    for t in range(5):
        v = points[triangles[t]]
        fv = [float(f(np.array(v[i, 0]), np.array(v[i, 1]))) for i in range(3)]
        best = 0.0
        for i in range(order + 1):
            for j in range(order + 1 - i):
                lam = np.array([i, j, order - i - j]) / order
                x, y = lam @ v
                best = max(best, abs(float(f(np.array(x), np.array(y))) - lam @ fv))
        assert per[t] == pytest.approx(best, rel=1e-12, abs=1e-15)


def test_vertex_values_are_used():
    points, triangles = structured_mesh(4, 4)

    def f(x, y):
        return np.sin(3 * x) * np.cos(2 * y)

    vals = f(points[:, 0], points[:, 1])
    a = interpolation_error(points, triangles, f, order=8)
    b = interpolation_error(points, triangles, f, order=8, vertex_values=vals)
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[1], b[1])
    # shifting the vertex values by a constant shifts the interpolant: error = max |f - Pi f - c|
    c = interpolation_error(points, triangles, f, order=8, vertex_values=vals + 1.0)
    assert c[0] > 0.9
    with pytest.raises(ValueError, match="vertex_values"):
        interpolation_error(points, triangles, f, vertex_values=vals[:-1])
    bad = vals.copy()
    bad[3] = np.inf
    with pytest.raises(ValueError, match="NaN/inf"):
        interpolation_error(points, triangles, f, vertex_values=bad)


def test_chunking_does_not_change_result():
    points, triangles = random_mesh(80, seed=6)

    def f(x, y):
        return y * np.cos(5 * x) + np.sin(3 * y) + 1

    mx1, per1 = interpolation_error(points, triangles, f, order=16)
    mx2, per2 = interpolation_error(points, triangles, f, order=16, chunk=7)
    mx3, per3 = interpolation_error(points, triangles, f, order=16, chunk=1)
    np.testing.assert_allclose(per2, per1, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(per3, per1, rtol=1e-13, atol=1e-16)
    assert mx2 == pytest.approx(mx1, rel=1e-13)
    assert mx3 == pytest.approx(mx1, rel=1e-13)


def test_f_called_once_per_chunk_plus_vertices():
    points, triangles = structured_mesh(5, 5)  # 50 triangles
    shapes = []

    def f(x, y):
        shapes.append(x.shape)
        return x * x

    interpolation_error(points, triangles, f, order=4, chunk=20)
    k = lattice(4).shape[0]
    assert shapes == [(36,), (20, k), (20, k), (10, k)]


def test_convergence_second_order():
    def f(x, y):
        return np.sin(3 * x) * np.cos(2 * y)

    errs = [interpolation_error(*structured_mesh(n, n), f, order=16)[0] for n in (8, 16, 32, 64)]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 3.3) & (ratios < 4.7)), ratios


def test_order_one_and_empty_mesh():
    points, triangles = structured_mesh(2, 2)

    def f(x, y):
        return x * x

    mx, per = interpolation_error(points, triangles, f, order=1)
    assert mx == 0.0
    np.testing.assert_array_equal(per, np.zeros(triangles.shape[0]))
    mx, per = interpolation_error(points, np.zeros((0, 3), dtype=np.int64), f)
    assert mx == 0.0
    assert per.shape == (0,)


# ---------------------------------------------------------------------------- errors


def test_bad_order_raises():
    points, triangles = structured_mesh(2, 2)

    def f(x, y):
        return x

    for order in (0, -1, 2.5):
        with pytest.raises(ValueError, match="order"):
            interpolation_error(points, triangles, f, order=order)


def test_wrong_shape_raises():
    points, triangles = structured_mesh(2, 2)
    with pytest.raises(ValueError, match="shape"):
        interpolation_error(points, triangles, lambda x, y: np.ones(3))
    with pytest.raises(ValueError, match="shape"):
        interpolation_error(points, triangles, lambda x, y: 1.0)
    # right shape at the vertices (1-D), wrong shape at the lattice points (2-D)
    with pytest.raises(ValueError, match="shape"):
        interpolation_error(points, triangles, lambda x, y: (x * y).ravel())


def test_nan_and_inf_raise():
    points, triangles = structured_mesh(2, 2)  # vertices at x in {0, 0.5, 1}
    with pytest.raises(ValueError, match="NaN"):
        interpolation_error(points, triangles, lambda x, y: np.full_like(x, np.nan))

    # finite at the vertices, NaN / inf only at interior lattice points
    def f_nan(x, y):
        return np.where((x > 0.1) & (x < 0.2), np.nan, x)

    def f_inf(x, y):
        return np.where((x > 0.1) & (x < 0.2), -np.inf, x)

    for f in (f_nan, f_inf):
        with pytest.raises(ValueError, match="NaN/inf"):
            interpolation_error(points, triangles, f, order=16)


def test_bad_mesh_raises():
    points, triangles = structured_mesh(2, 2)

    def f(x, y):
        return x

    with pytest.raises(ValueError, match="points"):
        interpolation_error(points[:, :1], triangles, f)
    with pytest.raises(ValueError, match="indices"):
        interpolation_error(points, triangles + 100, f)
    with pytest.raises(ValueError, match="hessian"):
        element_error_constant(points, triangles, np.zeros((3, 2, 2)))


# ---------------------------------------------------------------------------- gamma and r


def _sig3(x):
    return float(f"{x:.2e}")


def test_gamma_continuous_errata_table():
    # ERRATA.md item 3 table
    assert _sig3(gamma_continuous(14.74, 500)) == 1.13e-2
    assert _sig3(gamma_continuous(14.74, 1000)) == 5.67e-3
    assert _sig3(gamma_continuous(14.74, 2000)) == 2.84e-3
    assert _sig3(gamma_continuous(95.29, 500)) == 7.34e-2
    assert _sig3(gamma_continuous(95.29, 1000)) == 3.67e-2
    assert _sig3(gamma_continuous(95.29, 2000)) == 1.83e-2
    g = gamma_continuous(14.74, np.array([500, 1000, 2000]))
    assert g.shape == (3,)
    assert np.all(np.diff(g) < 0), "gamma must decrease with N"
    assert isinstance(gamma_continuous(14.74, 500), float)


def test_gamma_matches_equilateral_metric_mesh():
    # Independent check of item 3 for constant H = I on a unit square: the optimal mesh is
    # equilateral with side sqrt(6 gamma) (item 2); N such triangles cover area 1, and the
    # per-element error of each is s^2/6 = gamma.
    n = 1000
    gamma = gamma_continuous(1.0, n)  # I = integral of sqrt(1 * 1) over [0,1]^2 = 1
    s = math.sqrt(6.0 * gamma)
    assert n * (math.sqrt(3) / 4 * s * s) == pytest.approx(1.0, rel=1e-12)


def test_figure_of_merit():
    for n in (500, 1000, 2000):
        assert figure_of_merit(gamma_continuous(14.74, n), n, 14.74) == pytest.approx(1.0)
    # ERRATA: the paper's f1 at 1000 elements has r = 1.6, i.e. linf ~ 1.6 * gamma(1000)
    assert figure_of_merit(1.6 * 5.674e-3, 1000, 14.74) == pytest.approx(1.6, rel=1e-3)
    r = figure_of_merit(np.array([1e-2, 2e-2]), 1000, 14.74)
    np.testing.assert_allclose(r[1] / r[0], 2.0)
    with pytest.raises(ValueError):
        figure_of_merit(1e-2, 1000, 0.0)


def test_threads_give_the_same_errors_and_only_thread_safe_functions_get_them():
    """L-infinity chunks on several threads: the same per-triangle errors bit for bit; a plain
    callable is called from one thread only, one marked thread_safe (as Expression is) from
    several."""
    import threading

    from anisoadapt.expression import Expression
    from anisoadapt.generators import grid

    mesh = grid(0.0, 1.0, 0.0, 1.0, 60, 60)
    expr = Expression("exp(x) * sin(3*y) + x*y**2")
    seen = []

    class Plain:
        def __call__(self, x, y):
            seen.append(threading.get_ident())
            return expr(x, y)

    class Safe(Plain):
        thread_safe = True

    one = interpolation_error(mesh.points, mesh.triangles, expr, order=8, chunk=500, threads=1)[1]
    two = interpolation_error(mesh.points, mesh.triangles, expr, order=8, chunk=500, threads=2)[1]
    assert np.array_equal(one, two)
    interpolation_error(mesh.points, mesh.triangles, Plain(), order=8, chunk=500, threads=3)
    assert len(set(seen)) == 1
    seen.clear()
    safe = interpolation_error(mesh.points, mesh.triangles, Safe(), order=8, chunk=500, threads=3)[1]
    assert np.array_equal(safe, one) and len(set(seen)) >= 2  # the vertex values here, the chunks on workers
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="threads"):
            interpolation_error(mesh.points, mesh.triangles, expr, order=8, threads=bad)
