"""Tests for the Lp and H1 norms of the interpolation error (anisoadapt.error_norms,
anisoadapt.quadrature, `interpolation_error(..., norm=...)`, `Expression.gradient`)."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import sympy
from anisoadapt import Expression, interpolation_error
from anisoadapt.error_norms import DEFAULT_SUBDIVISIONS, check_norm, error_norm
from anisoadapt.expression import F1
from anisoadapt.quadrature import (
    RULE_DEGREE,
    RULE_POINTS,
    RULE_WEIGHTS,
    p2_gradient_operator,
    subdivided_rule,
)

from test_error import quadratic, random_mesh, structured_mesh

# ---------------------------------------------------------------------------- helpers


def one_triangle(tri):
    return np.asarray(tri, dtype=float), np.array([[0, 1, 2]], dtype=np.int64)


def random_triangle(rng, min_angle_sin=0.3):
    """A counter-clockwise triangle in [-1, 1]^2, not too flat."""
    while True:
        t = rng.uniform(-1.0, 1.0, size=(3, 2))
        e1, e2 = t[1] - t[0], t[2] - t[0]
        cross = e1[0] * e2[1] - e1[1] * e2[0]
        if abs(cross) > min_angle_sin * np.linalg.norm(e1) * np.linalg.norm(e2):
            return t if cross > 0 else t[[0, 2, 1]]


def exact_errors(tri, h, g=(0.3, -0.7), c=0.2):
    """(int |e|^2, int |grad e|^2) over the triangle `tri` (3, 2), by sympy, exactly, for
    q = 1/2 x^T H x + g.x + c and e = q - (the linear interpolant of q at the vertices)."""
    x, y, xi, eta = sympy.symbols("x y xi eta", real=True)
    rat = sympy.Rational
    v = [[rat(float(a)) for a in row] for row in tri]
    hh = [[rat(float(a)) for a in row] for row in h]
    q = (hh[0][0] * x * x + 2 * hh[0][1] * x * y + hh[1][1] * y * y) / 2 + rat(g[0]) * x + rat(g[1]) * y + rat(c)
    a0, a1, a2 = sympy.symbols("a0 a1 a2")
    lin = a0 + a1 * x + a2 * y
    sol = sympy.solve([(lin - q).subs({x: px, y: py}) for px, py in v], [a0, a1, a2])
    e = q - lin.subs(sol)
    ex = v[0][0] + xi * (v[1][0] - v[0][0]) + eta * (v[2][0] - v[0][0])
    ey = v[0][1] + xi * (v[1][1] - v[0][1]) + eta * (v[2][1] - v[0][1])
    jac = abs((v[1][0] - v[0][0]) * (v[2][1] - v[0][1]) - (v[1][1] - v[0][1]) * (v[2][0] - v[0][0]))

    def integrate(expr):
        inner = sympy.integrate(sympy.expand(expr.subs({x: ex, y: ey}, simultaneous=True)), (eta, 0, 1 - xi))
        return float(jac * sympy.integrate(inner, (xi, 0, 1)))

    return integrate(e**2), integrate(sympy.diff(e, x) ** 2 + sympy.diff(e, y) ** 2)


def centroid_rule(tri, f, p, n=300):
    """int_K |f - Pi_h f|^p by the centroid rule on n^2 sub-triangles: an independent, slow
    reference for one triangle (3, 2)."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    keep = i + j <= n - 1
    up = np.column_stack([i[keep] + 1 / 3, j[keep] + 1 / 3]) / n
    keep = i + j <= n - 2
    down = np.column_stack([i[keep] + 2 / 3, j[keep] + 2 / 3]) / n
    ref = np.vstack([up, down])
    lam = np.column_stack([1 - ref.sum(axis=1), ref])
    pts = lam @ tri
    fv = f(tri[:, 0], tri[:, 1])
    e = f(pts[:, 0], pts[:, 1]) - lam @ fv
    e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
    area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0])
    return area * np.mean(np.abs(e) ** p)


def smooth(x, y):
    return np.exp(x) * np.sin(4 * y) + x * y * y


def saddle(x, y):
    return x * x - y * y + 0.3 * x**3


# ---------------------------------------------------------------------------- the rule


def test_rule_is_a_symmetric_barycentric_rule():
    assert RULE_POINTS.shape == (7, 3)
    assert RULE_WEIGHTS.shape == (7,)
    np.testing.assert_allclose(RULE_POINTS.sum(axis=1), 1.0, atol=1e-15)
    assert np.all(RULE_POINTS > 0) and np.all(RULE_WEIGHTS > 0)
    assert math.fsum(RULE_WEIGHTS) == pytest.approx(1.0, abs=1e-15)
    # Dunavant (1985) table, degree 5, as printed to 15 digits
    assert sorted(set(np.round(RULE_POINTS.ravel(), 15))) == pytest.approx(
        [0.059715871789770, 0.101286507323456, 0.333333333333333, 0.470142064105115, 0.797426985353087],
        abs=1e-15)
    assert sorted(set(np.round(RULE_WEIGHTS, 15))) == pytest.approx(
        [0.125939180544827, 0.132394152788506, 0.225], abs=1e-15)
    for perm in itertools.permutations(range(3)):  # invariant under the vertex permutations
        permuted = {tuple(np.round(r, 14)) for r in RULE_POINTS[:, perm]}
        assert permuted == {tuple(np.round(r, 14)) for r in RULE_POINTS}


@pytest.mark.parametrize("s", [1, 2, 3, 5])
def test_rule_integrates_monomials_up_to_its_degree_exactly(s):
    lam, w = subdivided_rule(s)
    assert lam.shape == (7 * s * s, 3)
    assert w.shape == (7 * s * s,)
    for a in range(RULE_DEGREE + 1):
        for b in range(RULE_DEGREE + 1 - a):
            exact = math.factorial(a) * math.factorial(b) / math.factorial(a + b + 2)  # unit triangle
            got = 0.5 * w @ (lam[:, 1] ** a * lam[:, 2] ** b)
            assert got == pytest.approx(exact, rel=1e-13), (a, b)


def test_rule_degree_is_not_higher_than_five():
    lam, w = subdivided_rule(1)
    got = 0.5 * w @ (lam[:, 1] ** 6)
    assert abs(got / (math.factorial(6) / math.factorial(8)) - 1) > 1e-3


def test_subdivided_rule_cached_and_read_only():
    lam, w = subdivided_rule(3)
    assert subdivided_rule(3)[0] is lam
    with pytest.raises(ValueError, match="read-only"):
        w[0] = 1.0


@pytest.mark.parametrize("s", [1, 2, 4])
def test_local_fit_gradient_exact_for_quadratics(s):
    nodes, d_xi, d_eta = p2_gradient_operator(s)
    lam, _ = subdivided_rule(s)
    assert nodes.shape == ((2 * s + 1) * (2 * s + 2) // 2, 3)
    assert d_xi.shape == d_eta.shape == (7 * s * s, nodes.shape[0])

    def q(xi, eta):
        return 1 + 2 * xi - 3 * eta + xi * xi - 4 * xi * eta + 5 * eta * eta

    v = q(nodes[:, 1], nodes[:, 2])
    xi, eta = lam[:, 1], lam[:, 2]
    np.testing.assert_allclose(d_xi @ v, 2 + 2 * xi - 4 * eta, atol=1e-12)
    np.testing.assert_allclose(d_eta @ v, -3 - 4 * xi + 10 * eta, atol=1e-12)


# ---------------------------------------------------------------------------- exact on quadratics


@pytest.mark.parametrize(("h", "seed"), [([[2.0, 0.5], [0.5, 1.0]], 1), ([[1.0, 0.8], [0.8, -1.5]], 2)],
                         ids=["definite", "saddle"])
def test_quadratic_l2_and_h1_equal_sympy_integrals(h, seed):
    rng = np.random.default_rng(seed)
    h = np.asarray(h)
    base = quadratic(h)

    def q(x, y):
        return base(x, y) + 0.3 * x - 0.7 * y + 0.2

    def grad(x, y):
        return np.column_stack([h[0, 0] * x + h[0, 1] * y + 0.3, h[0, 1] * x + h[1, 1] * y - 0.7])

    for _ in range(2):
        tri = random_triangle(rng)
        l2_exact, h1_exact = exact_errors(tri, h)
        points, triangles = one_triangle(tri)
        for s in (1, 3):
            l2, per = interpolation_error(points, triangles, q, norm=2, subdivisions=s)
            assert per[0] == pytest.approx(l2_exact, rel=1e-12)
            assert l2 == pytest.approx(math.sqrt(l2_exact), rel=1e-12)
            for g in (grad, None):  # the exact gradient, and the local P2 fit
                h1, per = interpolation_error(points, triangles, q, norm="h1", gradient=g, subdivisions=s)
                assert per[0] == pytest.approx(h1_exact, rel=1e-11)
                assert h1 == pytest.approx(math.sqrt(h1_exact), rel=1e-11)


def test_quadratic_l2_on_a_mesh_independent_of_subdivisions():
    points, triangles = random_mesh(40, seed=8)
    q = quadratic([[1.0, 0.3], [0.3, -2.0]])
    _, per1 = interpolation_error(points, triangles, q, norm=2, subdivisions=1)
    _, per4 = interpolation_error(points, triangles, q, norm=2)
    np.testing.assert_allclose(per4, per1, rtol=1e-11, atol=1e-18)


# ---------------------------------------------------------------------------- other p, other f


@pytest.mark.parametrize("p", [1, 2.5, 3])
@pytest.mark.parametrize("f", [smooth, saddle], ids=["smooth", "saddle"])
def test_lp_matches_an_independent_fine_rule(p, f):
    rng = np.random.default_rng(12)
    for _ in range(2):
        tri = 0.5 * random_triangle(rng)
        points, triangles = one_triangle(tri)
        reference = centroid_rule(tri, f, p)
        # |e|^p has a kink where e changes sign in the triangle: for p = 1 the rule converges as s^-2
        _, per = interpolation_error(points, triangles, f, norm=p, subdivisions=16)
        assert per[0] == pytest.approx(reference, rel=3e-4 if p == 1 else 1e-4)
        _, per = interpolation_error(points, triangles, f, norm=p)
        assert per[0] == pytest.approx(reference, rel=5e-3 if p == 1 else 1e-4)


@pytest.mark.parametrize("norm", [1, 2.5, 3, "h1"])
def test_default_subdivisions_accurate_to_1e3_on_a_mesh(norm):
    points, triangles = random_mesh(200, seed=9)
    f = Expression("exp(x)*sin(4*y) + x*y*y")
    fine, _ = interpolation_error(points, triangles, f, norm=norm, subdivisions=24)
    got, _ = interpolation_error(points, triangles, f, norm=norm)
    assert got == pytest.approx(fine, rel=1e-3)
    if norm == "h1":  # and the local fit, from a plain callable
        got, _ = interpolation_error(points, triangles, lambda x, y: f(x, y), norm="h1")
        assert got == pytest.approx(fine, rel=1e-3)


def test_convergence_l2_fourth_h1_half_per_halving():
    f = Expression("sin(3*x)*cos(2*y)")
    meshes = [structured_mesh(n, n) for n in (8, 16, 32, 64)]
    l2 = np.array([interpolation_error(*m, f, norm=2)[0] for m in meshes])
    h1 = np.array([interpolation_error(*m, f, norm="h1")[0] for m in meshes])
    r2, r1 = l2[:-1] / l2[1:], h1[:-1] / h1[1:]
    assert np.all((r2 > 3.7) & (r2 < 4.3)), r2
    assert np.all((r1 > 1.9) & (r1 < 2.1)), r1


# ---------------------------------------------------------------------------- gradients


def test_expression_gradient_matches_finite_differences():
    f = Expression(F1 + " + x**2*exp(-y)")
    rng = np.random.default_rng(4)
    x, y = rng.uniform(0, 3, 20), rng.uniform(0, 2, 20)
    g = f.gradient(x, y)
    assert g.shape == (20, 2)
    d = 1e-6
    np.testing.assert_allclose(g[:, 0], (f(x + d, y) - f(x - d, y)) / (2 * d), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(g[:, 1], (f(x, y + d) - f(x, y - d)) / (2 * d), rtol=1e-7, atol=1e-8)
    assert Expression("3").gradient(np.zeros((2, 3)), np.zeros((2, 3))).shape == (6, 2)


def test_gradient_sources_in_order():
    points, triangles = structured_mesh(3, 3)
    calls = []

    class F:
        def __call__(self, x, y):
            return np.sin(x + 2 * y)

        def gradient(self, x, y):
            calls.append("own")
            return np.column_stack([np.cos(x + 2 * y), 2 * np.cos(x + 2 * y)])

    def given(x, y):
        calls.append("given")
        return np.column_stack([np.cos(x + 2 * y), 2 * np.cos(x + 2 * y)])

    a = interpolation_error(points, triangles, F(), norm="h1")
    b = interpolation_error(points, triangles, F(), norm="h1", gradient=given)
    assert calls == ["own", "given"]
    assert a[0] == b[0]
    c = interpolation_error(points, triangles, F().__call__, norm="h1")  # no gradient: the fit
    assert calls == ["own", "given"]  # the fit calls f only
    assert c[0] == pytest.approx(a[0], rel=1e-3)


# ---------------------------------------------------------------------------- API, chunks, L-inf


def test_global_is_error_norm_of_contributions():
    points, triangles = random_mesh(50, seed=2)
    for norm in (np.inf, 1, 2, 2.5, "h1"):
        e, per = interpolation_error(points, triangles, smooth, norm=norm)
        assert per.shape == (triangles.shape[0],)
        assert np.all(per >= 0)
        assert e == pytest.approx(error_norm(per, norm), rel=1e-14)
    assert error_norm(np.array([9.0, 16.0]), 2) == 5.0
    assert error_norm(np.array([1.0, 8.0]), "h1") == 3.0
    assert error_norm(np.zeros(0), 2.5) == 0.0
    assert interpolation_error(points, np.zeros((0, 3), dtype=np.int64), smooth, norm=2)[0] == 0.0


@pytest.mark.parametrize("norm", [2, 3, "h1"])
def test_chunking_and_calls(norm):
    points, triangles = structured_mesh(5, 5)  # 50 triangles
    shapes = []

    def f(x, y):
        shapes.append(x.shape)
        return np.cos(x) * y

    whole = interpolation_error(points, triangles, f, norm=norm, subdivisions=2)
    shapes.clear()
    part = interpolation_error(points, triangles, f, norm=norm, subdivisions=2, chunk=20)
    np.testing.assert_allclose(part[1], whole[1], rtol=1e-13)
    k = 28 if norm != "h1" else 15  # 7 s^2 quadrature points, or the (2s+1)(2s+2)/2 P2 nodes
    assert shapes == [(36,), (20, k), (20, k), (10, k)]


def test_degenerate_triangle_contributes_zero():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    for norm in (2, "h1"):
        e, per = interpolation_error(points, triangles, saddle, norm=norm)
        assert per[0] == 0.0
        assert np.isfinite(e) and per[1] > 0


# The L-infinity values of the code before the norms (commit a61be0b), bit for bit.
_LINF_BEFORE = {
    (16, None): ("0x1.fc37583a08d56p-2", [
        "0x1.662bb1d0f9c32p-2", "0x1.fc37583a08d56p-2", "0x1.b701ae76e2ed0p-2", "0x1.6e2c241ab4183p-2",
        "0x1.5bcf645590fd4p-3", "0x1.6e2c241ab4183p-2", "0x1.b701ae76e2ecep-2", "0x1.d8ffae66f8251p-2",
        "0x1.81958e96ea20ep-2", "0x1.a37efe025f16dp-2", "0x1.d8ffae66f824fp-2", "0x1.b701ae76e2ed0p-2",
        "0x1.6e2c241ab4183p-2", "0x1.41dd3cb24d004p-3", "0x1.6e2c241ab4183p-2", "0x1.b701ae76e2ecep-2",
        "0x1.f01dabc141ba5p-2", "0x1.6c3908686c583p-2"]),
    (7, 5): ("0x1.f6113559b5778p-2", [
        "0x1.63adc50fe6ef0p-2", "0x1.f6113559b5778p-2", "0x1.b6f7b46b62136p-2", "0x1.69de8b3c270c0p-2",
        "0x1.50d11be1d5cb0p-3", "0x1.69de8b3c270c0p-2", "0x1.b6f7b46b62136p-2", "0x1.d93ae4ff757bap-2",
        "0x1.7d8e18904ea23p-2", "0x1.9ee5b8df18056p-2", "0x1.d93ae4ff757b7p-2", "0x1.b6f7b46b62136p-2",
        "0x1.69de8b3c270c0p-2", "0x1.3ad73e31d6d2cp-3", "0x1.69de8b3c270c0p-2", "0x1.b6f7b46b62136p-2",
        "0x1.ecb55982d8874p-2", "0x1.67e341e623376p-2"]),
}


@pytest.mark.parametrize(("order", "chunk"), list(_LINF_BEFORE))
def test_linf_default_bit_identical_to_before(order, chunk):
    xs = np.linspace(-1, 1, 4)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    points = np.column_stack([gx.ravel(), gy.ravel()])
    points[5] += [0.07, -0.05]
    points[10] += [-0.04, 0.06]
    idx = np.arange(16).reshape(4, 4)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    triangles = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])

    def f(x, y):
        return np.sin(3 * x) * np.cos(2 * y) + x * y * y

    mx_hex, per_hex = _LINF_BEFORE[(order, chunk)]
    for norm in ({}, {"norm": np.inf}, {"norm": "inf"}):
        mx, per = interpolation_error(points, triangles, f, order=order, chunk=chunk, **norm)
        assert mx.hex() == mx_hex
        assert [v.hex() for v in per] == per_hex


# ---------------------------------------------------------------------------- validation


@pytest.mark.parametrize("norm", [0.5, 0, -2, "h2", "l2", float("nan"), True, None, [2]])
def test_bad_norm_raises_naming_it(norm):
    points, triangles = structured_mesh(2, 2)
    with pytest.raises(ValueError, match="norm must be .* got " + repr(norm).replace("[", r"\[").replace("]", r"\]")):
        interpolation_error(points, triangles, smooth, norm=norm)
    with pytest.raises(ValueError, match="norm must be"):
        error_norm(np.ones(3), norm)


def test_check_norm_canonical():
    assert check_norm(2) == 2.0 and isinstance(check_norm(2), float)
    assert check_norm(np.float32(2.5)) == 2.5
    assert check_norm(np.inf) == math.inf == check_norm("inf")
    assert check_norm("H1") == "h1"
    assert check_norm(1) == 1.0


def test_bad_gradient_raises():
    points, triangles = structured_mesh(2, 2)
    with pytest.raises(ValueError, match=r"gradient returned an array of shape \(56,\) for 56 points"):
        interpolation_error(points, triangles, smooth, norm="h1", gradient=lambda x, y: x, subdivisions=1)
    with pytest.raises(ValueError, match=r"shape \(2, 56\)"):
        interpolation_error(points, triangles, smooth, norm="h1", gradient=lambda x, y: np.stack([x, y]),
                            subdivisions=1)
    with pytest.raises(ValueError, match="gradient must be a callable"):
        interpolation_error(points, triangles, smooth, norm="h1", gradient=3.0)
    with pytest.raises(ValueError, match="NaN/inf"):
        interpolation_error(points, triangles, smooth, norm="h1",
                            gradient=lambda x, y: np.full((x.size, 2), np.nan))


@pytest.mark.parametrize("s", [0, -1, 2.5, "4", True])
def test_bad_subdivisions_raise(s):
    points, triangles = structured_mesh(2, 2)
    with pytest.raises(ValueError, match=f"subdivisions must be an int >= 1, got {s!r}"):
        interpolation_error(points, triangles, smooth, norm=2, subdivisions=s)


def test_nan_at_quadrature_points_raises():
    points, triangles = structured_mesh(2, 2)  # vertices at x in {0, 0.5, 1}

    def f(x, y):
        return np.where((x > 0.1) & (x < 0.2), np.nan, x)

    for norm in (2, 1.5, "h1"):
        with pytest.raises(ValueError, match="NaN/inf"):
            interpolation_error(points, triangles, f, norm=norm)


def test_error_norm_bad_shape():
    with pytest.raises(ValueError, match=r"per_triangle must have shape \(m,\), got \(2, 2\)"):
        error_norm(np.ones((2, 2)), 2)


def test_default_subdivisions_documented_value():
    assert DEFAULT_SUBDIVISIONS == 4
