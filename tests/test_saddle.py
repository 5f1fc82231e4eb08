"""The sign-aware L-infinity metric: saddle constants checked numerically, the unit
triangle of the metric, the count normalisation, the transition, bad input."""

import numpy as np
import pytest
from anisoadapt.error import interpolation_error, lattice
from anisoadapt.generators import grid
from anisoadapt.metric import hessian_integral, linf_metric, predicted_triangles
from anisoadapt.options import MetricOptions
from anisoadapt.saddle import (
    DEFINITE_CONSTANT,
    SADDLE_CONSTANT,
    SADDLE_DENSITY,
    boost_to_mesh,
    implied_metric,
    optimal_triangle,
    saddle_factors,
)
from scipy.optimize import minimize, minimize_scalar


def _rotation(t):
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def _quadratic(h):
    return lambda x, y: 0.5 * (h[0, 0] * x * x + 2 * h[0, 1] * x * y + h[1, 1] * y * y)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _area(tri):
    return 0.5 * abs(_cross(tri[1] - tri[0], tri[2] - tri[0]))


def _error(tri, h, order=60):
    """Lattice-sampled max |q - Pi q| on one triangle."""
    tri = np.asarray(tri, dtype=float)
    if _cross(tri[1] - tri[0], tri[2] - tri[0]) < 0:
        tri = tri[[0, 2, 1]]
    return interpolation_error(tri, np.array([[0, 1, 2]]), _quadratic(h), order=order)[0]


def _error_per_area(tri, h, order=60):
    """Lattice-sampled max |q - Pi q| / (area sqrt|det H|) of one triangle."""
    return _error(tri, h, order) / _area(tri) / np.sqrt(abs(np.linalg.det(h)))


def _unit_triangle(m, direction, turn=0.0):
    """Triangle equilateral with unit sides in the metric m, with one edge along
    `direction` (then turned by `turn` radians inside the metric)."""
    lam, vec = np.linalg.eigh(m)
    root = vec @ np.diag(np.sqrt(lam)) @ vec.T  # m^(1/2): the metric to Euclidean
    d = root @ np.asarray(direction, dtype=float)
    d = _rotation(turn) @ (d / np.linalg.norm(d))
    eq = np.array([[0.0, 0.0], d, _rotation(np.pi / 3) @ d])
    return eq @ np.linalg.inv(root).T


def _constant_metric(h, elements=500, **kw):
    mesh = grid(0.0, 1.0, 0.0, 1.0, 6, 6)
    hh = np.tile(h, (mesh.n_points, 1, 1))
    m = linf_metric(mesh, hh, elements, gradation=None, **kw)
    return mesh, m


def _least_error_per_area(h, starts=6, seed=1):
    lam = lattice(40)
    rng = np.random.default_rng(seed)

    def ratio(p):
        v = np.array([[0.0, 0.0], p[:2], p[2:]])
        area = 0.5 * abs(p[0] * p[3] - p[1] * p[2])
        if area < 1e-9:
            return 1e9
        q = 0.5 * np.einsum("ni,ij,nj->n", v, h, v)
        x = lam @ v
        return np.abs(lam @ q - 0.5 * np.einsum("ni,ij,nj->n", x, h, x)).max() / area / np.sqrt(abs(np.linalg.det(h)))

    opts = {"xatol": 1e-9, "fatol": 1e-12, "maxiter": 3000}
    return min(minimize(ratio, rng.normal(size=4), method="Nelder-Mead", options=opts).fun for _ in range(starts))


def test_least_error_per_area_over_all_shapes():
    # Optimisation over triangle shapes of the lattice-sampled error (not the formulas):
    # saddle 1/(2 sqrt 5) = 0.2236, definite 2/(3 sqrt 3) = 0.3849 (the order-40 lattice
    # misses the interior maximum of the definite case by < 0.1%).
    assert _least_error_per_area(np.diag([1.0, -1.0])) == pytest.approx(SADDLE_CONSTANT, rel=1e-4)
    assert _least_error_per_area(np.diag([1.0, 1.0])) == pytest.approx(DEFINITE_CONSTANT, rel=1.5e-3)
    assert SADDLE_DENSITY == pytest.approx(0.5809, abs=1e-4)


def test_optimal_triangle_edges_and_error():
    tri = optimal_triangle()
    h = np.diag([1.0, -1.0])
    edges = np.array([tri[1] - tri[0], tri[2] - tri[1], tri[0] - tri[2]])
    c = np.einsum("ni,ij,nj->n", edges, h, edges)
    area = _area(tri)
    assert area == pytest.approx(1.0)
    # all three |v^T H v| = (4 / sqrt 5) * area, two of one sign and one of the other
    np.testing.assert_allclose(np.abs(c), 4 / np.sqrt(5), rtol=1e-12)
    assert sorted(np.sign(c)) == [-1, -1, 1]
    assert _error_per_area(tri, h) == pytest.approx(SADDLE_CONSTANT, rel=1e-6)


@pytest.mark.parametrize("h", [
    np.diag([3.0, -0.7]),
    _rotation(0.6) @ np.diag([-5.0, 2.0]) @ _rotation(0.6).T,
    _rotation(-1.1) @ np.diag([1.0, -1.0]) @ _rotation(-1.1).T,
])
def test_unit_triangle_of_sign_aware_metric_is_optimal_for_a_saddle(h):
    _, m = _constant_metric(h, sign_aware=True, saddle_shape=1.0, saddle_boost=False)
    lam, vec = np.linalg.eigh(h)
    # saddle_base="dominant": the larger |eigenvalue|, the positive one on a tie
    base = vec[:, 0] if abs(lam[0]) > 1.001 * lam[1] else vec[:, 1]
    tri = _unit_triangle(m[0], base)
    assert _error_per_area(tri, h) == pytest.approx(SADDLE_CONSTANT, rel=1e-4)
    # The same metric with the triangle turned by 30 degrees inside it: 0.3727, worse
    # than the |H| metric's worst rotation (1 / (2 sqrt 3) = 0.2887).
    turned = _unit_triangle(m[0], base, np.pi / 6)
    assert _error_per_area(turned, h) == pytest.approx(0.3727, abs=2e-4)
    _, m_abs = _constant_metric(h, sign_aware=False)
    worst = max(_error_per_area(_unit_triangle(m_abs[0], base, t), h) for t in np.linspace(0, np.pi / 3, 7))
    assert worst == pytest.approx(1 / (2 * np.sqrt(3)), rel=1e-3)


def test_unit_triangle_of_definite_metric_unchanged():
    h = _rotation(0.3) @ np.diag([4.0, 0.5]) @ _rotation(0.3).T
    _, m = _constant_metric(h, sign_aware=True, saddle_shape=1.0, saddle_boost=False)
    _, m_abs = _constant_metric(h, sign_aware=False)
    np.testing.assert_array_equal(m, m_abs)  # no saddle: the |H| metric
    for t in (0.0, 0.4, 0.9):
        tri = _unit_triangle(m[0], [1.0, 0.0], t)
        assert _error_per_area(tri, h, order=90) == pytest.approx(DEFINITE_CONSTANT, rel=2e-3)


def test_equidistribution_between_saddle_and_definite_vertices():
    # One metric, half the vertices definite and half saddle: the unit triangles at both
    # have the same error gamma (one k for the whole domain), and the count is on target.
    mesh = grid(0.0, 1.0, 0.0, 1.0, 8, 8)
    hd = _rotation(0.2) @ np.diag([6.0, 1.5]) @ _rotation(0.2).T
    hs = _rotation(0.9) @ np.diag([6.0, -1.5]) @ _rotation(0.9).T
    left = mesh.points[:, 0] < 0.5
    h = np.where(left[:, None, None], hd, hs)
    m = linf_metric(mesh, h, 2000, gradation=None, sign_aware=True, saddle_shape=1.0, saddle_boost=False,
                    saddle_transition=0.0)
    assert predicted_triangles(mesh, m) == pytest.approx(2000, rel=2e-3)
    # I_+ + 0.581 I_- by P1 quadrature: sqrt|det H| = 3 at every vertex, times 0.581 at
    # the saddle ones (columns x >= 0.5); the P1 integral is the trapezoidal rule in x.
    plain, aware = hessian_integral(mesh, h), hessian_integral(mesh, h, sign_aware=True)
    assert plain == pytest.approx(3.0, rel=1e-12)
    assert aware == pytest.approx(3.0 * (3.5 + 4.5 * SADDLE_DENSITY) / 8.0, rel=1e-12)
    i, j = np.flatnonzero(left)[0], np.flatnonzero(~left)[0]
    tri_d = _unit_triangle(m[i], [1.0, 0.0])
    lam, vec = np.linalg.eigh(hs)
    tri_s = _unit_triangle(m[j], vec[:, np.argmax(np.abs(lam))])
    err_d, err_s = _error(tri_d, hd, order=90), _error(tri_s, hs)
    assert err_d / _area(tri_d) / np.sqrt(np.linalg.det(hd)) == pytest.approx(DEFINITE_CONSTANT, rel=2e-3)
    assert err_s == pytest.approx(err_d, rel=2e-3)
    # the saddle unit triangle is 1 / 0.581 times larger (per sqrt|det H|)
    assert _area(tri_s) * np.sqrt(abs(np.linalg.det(hs))) == pytest.approx(
        _area(tri_d) * np.sqrt(np.linalg.det(hd)) / SADDLE_DENSITY, rel=1e-9)


def test_constant_saddle_count_and_error_target():
    # Constant saddle: the count is on target, and the unit triangle's error is 0.581
    # times the |H| metric's for the same number of triangles.
    h = np.diag([2.0, -2.0])
    mesh, m = _constant_metric(h, elements=800, sign_aware=True, saddle_shape=1.0, saddle_boost=False)
    _, m_abs = _constant_metric(h, elements=800, sign_aware=False)
    assert predicted_triangles(mesh, m) == pytest.approx(800, rel=2e-3)
    # |l1| = |l2|: the base goes to the positive eigenvector (x)
    tri = _unit_triangle(m[0], [1.0, 0.0])
    tri_abs = _unit_triangle(m_abs[0], [1.0, 0.0])
    # the |H| metric's unit triangle with an edge on x has error per area 1 / (2 sqrt 3)
    assert _error_per_area(tri_abs, h) == pytest.approx(1 / (2 * np.sqrt(3)), rel=1e-3)
    assert _error(tri, h) / _error(tri_abs, h) == pytest.approx(SADDLE_CONSTANT * 2 * np.sqrt(3), rel=1e-3)


def test_transition_is_continuous_and_clamps_hold():
    # H = diag(1, s) with s from 0.2 down to -0.5: det H changes sign at s = 0.
    s = np.linspace(0.2, -0.5, 1401)
    lam = np.sort(np.stack([np.ones_like(s), s], 1), axis=1)
    fac = saddle_factors(lam, transition=0.1)
    np.testing.assert_array_equal(fac[s >= 0], 1.0)  # definite (and semi-definite): |H|
    far = s <= -0.1  # rho >= transition: the optimal saddle factors
    assert np.allclose(np.sort(fac[far], axis=1), [0.45, 0.75])
    assert np.abs(np.diff(np.log(fac), axis=0)).max() < 0.02  # no jump
    jump = saddle_factors(lam, transition=0.0)
    assert np.abs(np.diff(np.log(jump), axis=0)).max() > 0.5  # a jump without the blend
    # h_max stays in force where |det H| -> 0 on the saddle side
    mesh = grid(0.0, 1.0, 0.0, 1.0, 6, 6)
    h = np.tile(np.diag([1e-9, -1e-9]), (mesh.n_points, 1, 1))
    h[: mesh.n_points // 2] = np.diag([50.0, -40.0])
    m = linf_metric(mesh, h, 300, h_max=0.25, sign_aware=True)
    assert np.linalg.eigvalsh(m).min() >= 1 / 0.25**2 * (1 - 1e-9)


def test_positive_base_follows_positive_eigenvalue():
    lam = np.array([[-3.0, 1.0], [-1.0, 3.0]])
    np.testing.assert_allclose(saddle_factors(lam, base="positive"), [[0.45, 0.75], [0.45, 0.75]])
    np.testing.assert_allclose(saddle_factors(lam, base="dominant"), [[0.75, 0.45], [0.45, 0.75]])
    np.testing.assert_allclose(saddle_factors(lam, shape=0.0), 0.75)


def test_bad_options_raise():
    mesh = grid(0.0, 1.0, 0.0, 1.0, 3, 3)
    h = np.tile(np.diag([1.0, -1.0]), (mesh.n_points, 1, 1))
    with pytest.raises(ValueError, match="shape"):
        linf_metric(mesh, h, 100, sign_aware=True, saddle_shape=1.5)
    with pytest.raises(ValueError, match="base"):
        linf_metric(mesh, h, 100, sign_aware=True, saddle_base="largest")
    with pytest.raises(ValueError, match="transition"):
        linf_metric(mesh, h, 100, sign_aware=True, saddle_transition=1.0)
    with pytest.raises(ValueError, match="eigenvalues"):
        saddle_factors(np.ones(3))


def test_implied_metric_makes_the_mesh_unit():
    # grid of hx x hy cells cut by the (0,0)-(1,1) diagonal: every triangle has edges
    # (hx, 0), (0, hy), (hx, hy), all of unit length in [[1/hx^2, -1/(2 hx hy)], ., 1/hy^2]
    mesh = grid(0.0, 2.0, 0.0, 1.0, 8, 5)
    hx, hy = 0.25, 0.2
    m = implied_metric(mesh.points, mesh.triangles)
    expected = np.array([[1 / hx**2, -1 / (2 * hx * hy)], [-1 / (2 * hx * hy), 1 / hy**2]])
    np.testing.assert_allclose(m, np.broadcast_to(expected, m.shape), rtol=1e-10)
    e = mesh.points[mesh.edges[:, 1]] - mesh.points[mesh.edges[:, 0]]
    mid = 0.5 * (m[mesh.edges[:, 0]] + m[mesh.edges[:, 1]])
    np.testing.assert_allclose(np.einsum("ni,nij,nj->n", e, mid, e), 1.0, rtol=1e-10)


def _boosted(h, implied, cap=3.0, weight=1.0, shape=0.0):
    lam, vec = np.linalg.eigh(h[None])
    fac = saddle_factors(lam, shape=shape, transition=0.0)
    return boost_to_mesh(lam, vec, fac, implied[None], np.array([weight]), cap)[0]


def test_boost_keeps_determinant_and_error_profile():
    # A boost preserves q, so the unit triangles of the boosted metric have the same
    # errors, over all rotations inside the metric, as the unboosted one's.
    h = _rotation(0.4) @ np.diag([3.0, -1.2]) @ _rotation(0.4).T
    implied = _rotation(-0.3) @ np.diag([5.0, 0.8]) @ _rotation(-0.3).T
    plain = _boosted(h, implied, weight=0.0)
    boosted = _boosted(h, implied)
    assert not np.allclose(plain / plain[0, 0], boosted / boosted[0, 0], rtol=1e-2)  # it moved
    assert np.linalg.det(boosted) == pytest.approx(np.linalg.det(plain), rel=1e-10)
    def extremes(m):
        # min and max over the rotation inside the metric (a 60-degree period)
        err = lambda t: _error_per_area(_unit_triangle(m, [1.0, 0.0], t), h, order=80)
        grid_t = np.linspace(0.0, np.pi / 3, 61)
        vals = np.array([err(t) for t in grid_t])
        lo = minimize_scalar(err, bounds=(grid_t[max(vals.argmin() - 1, 0)], grid_t[min(vals.argmin() + 1, 60)]),
                             method="bounded").fun
        hi = -minimize_scalar(lambda t: -err(t), bounds=(grid_t[max(vals.argmax() - 1, 0)],
                              grid_t[min(vals.argmax() + 1, 60)]), method="bounded").fun
        return lo, hi

    prof, prof_b = extremes(plain), extremes(boosted)
    # same range of errors: the rotation at which each is reached differs
    assert prof_b[0] == pytest.approx(prof[0], rel=2e-3)
    assert prof_b[1] == pytest.approx(prof[1], rel=2e-3)
    # and the robust shape's range: 1/4 (a null edge) to 1/(2 sqrt 3)
    assert prof[0] == pytest.approx(0.25, rel=2e-3)
    assert prof[1] == pytest.approx(1 / (2 * np.sqrt(3)), rel=2e-3)


def test_boost_matches_a_reachable_mesh_metric_and_respects_the_cap():
    h = np.diag([2.0, -2.0])
    grid_metric = np.array([[1.0, -0.5], [-0.5, 1.0]])  # the grid above, hx = hy = 1: a boost of I
    m = _boosted(h, 40.0 * grid_metric)
    np.testing.assert_allclose(m / m[0, 0], grid_metric, rtol=1e-10)
    # far-stretched mesh metric: kappa^2 capped (eigenvalue ratio kappa^4 = cap^2)
    stretched = np.array([[10.0, -9.9], [-9.9, 10.0]])
    for cap in (1.0, 2.0, 3.0):
        ev = np.linalg.eigvalsh(_boosted(h, stretched, cap=cap))
        assert ev[1] / ev[0] == pytest.approx(cap**2, rel=1e-9)
    # definite H: untouched whatever the mesh
    hd = np.diag([2.0, 0.5])
    np.testing.assert_allclose(_boosted(hd, stretched, weight=0.0), hd, rtol=1e-12)


def test_boost_keeps_a_good_saddle_mesh_in_adapt():
    # x^2 - y^2 from the structured start: its right triangles have a null diagonal
    # (error per area 1/4 sqrt|det H|, r = 0.65, below the robust shape's 0.72); the
    # boosted metric lets the remesher keep them, the plain one does not.
    from anisoadapt.adapt import MetricOptions, adapt
    from anisoadapt.error import figure_of_merit
    from anisoadapt.expression import Expression

    from anisoadapt.generators import rectangle

    f = Expression("x**2 - y**2")
    rs = {}
    for boost in (False, True):
        res = adapt(f, mesh=rectangle(-1, 1, -1, 1, 1000, cells="right"), elements=1000, iterations=4,
                    hessian=f.hessian,
                    polish_options=None, metric_options=MetricOptions(sign_aware=True, saddle_boost=boost))
        err, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=20)
        rs[boost] = figure_of_merit(err, res.mesh.n_triangles, 8.0)
    assert rs[True] < 0.70
    assert rs[False] > 0.75


def test_linf_metric_defaults_are_metric_options_and_sign_aware_is_robust_and_leaves_definite_alone():
    mesh = grid(0.0, 1.0, 0.0, 1.0, 6, 6)
    # a saddle on the left half, definite on the right (a constant saddle alone would only
    # rescale the robust metric, which the count normalisation undoes)
    saddle = _rotation(0.3) @ np.diag([2.0, -1.0]) @ _rotation(0.3).T
    bowl = _rotation(0.3) @ np.diag([2.0, 1.0]) @ _rotation(0.3).T
    hs = np.where((mesh.points[:, 0] < 0.5)[:, None, None], saddle, bowl)
    # linf_metric's defaults are MetricOptions(): the sign-aware metric adapt uses
    np.testing.assert_array_equal(linf_metric(mesh, hs, 400), linf_metric(mesh, hs, 400, sign_aware=True))
    np.testing.assert_array_equal(linf_metric(mesh, hs, 400), linf_metric(mesh, hs, 400, MetricOptions()))
    aware = linf_metric(mesh, hs, 400, sign_aware=True)
    np.testing.assert_array_equal(aware, linf_metric(mesh, hs, 400, sign_aware=True, saddle_shape=0.0, saddle_boost=False))
    assert not np.allclose(aware, linf_metric(mesh, hs, 400, sign_aware=False))
    assert not np.allclose(aware, linf_metric(mesh, hs, 400, sign_aware=True, saddle_boost=True))
    hd = np.tile(_rotation(0.3) @ np.diag([2.0, 1.0]) @ _rotation(0.3).T, (mesh.n_points, 1, 1))
    np.testing.assert_array_equal(linf_metric(mesh, hd, 400, sign_aware=True), linf_metric(mesh, hd, 400))


def test_metric_options_validate_the_saddle_fields():
    from anisoadapt.adapt import MetricOptions

    assert MetricOptions().sign_aware  # adapt sizes saddles for their own triangle by default
    assert not MetricOptions().saddle_boost
    with pytest.raises(ValueError, match="sign_aware"):
        MetricOptions(sign_aware="yes")
    with pytest.raises(ValueError, match="saddle_shape"):
        MetricOptions(saddle_shape=2.0)
    with pytest.raises(ValueError, match="saddle_boost"):
        MetricOptions(saddle_boost=1)
