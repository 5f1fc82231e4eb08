"""The L-infinity metric: ERRATA constants checked numerically, normalisation, gradation."""

import numpy as np
import pytest
from anisoadapt.error import interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.generators import grid, rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import (
    abs_eigen,
    gamma_of_n,
    gradate,
    hessian_integral,
    linf_metric,
    pack,
    predicted_triangles,
    unpack,
    validate_metric,
)


def test_pack_unpack_roundtrip_in_sol_order():
    m = np.array([[[2.0, 0.5], [0.5, 3.0]]])
    assert pack(m).tolist() == [[2.0, 0.5, 3.0]]  # (xx, xy, yy), the .sol order
    np.testing.assert_array_equal(unpack(pack(m)), m)


def test_errata_item2_unit_triangle_of_metric_has_error_gamma():
    # M = |H| / (6 gamma): a triangle equilateral with unit sides in M has max error gamma.
    h = np.array([[4.0, 1.0], [1.0, 1.0]])
    gamma = 0.01
    m = h / (6 * gamma)
    lam, vec = np.linalg.eigh(m)
    t = vec @ np.diag(lam**-0.5) @ vec.T  # maps the unit-metric ball to the Euclidean one
    eq = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2]]) @ t.T
    mesh = Mesh(eq, np.array([[0, 1, 2]]))
    err, _ = interpolation_error(mesh.points, mesh.triangles, lambda x, y: 0.5 * (h[0, 0] * x * x + 2 * h[0, 1] * x * y + h[1, 1] * y * y), order=90)
    assert err == pytest.approx(gamma, rel=2e-3)


def test_errata_item3_count_and_gamma():
    # Constant SPD Hessian on the unit square: k = sqrt(3) N / (4 I) gives N triangles.
    mesh = grid(0, 1, 0, 1, 10, 10)
    h = np.tile(np.array([[9.0, 0.0], [0.0, 1.0]]), (mesh.n_points, 1, 1))
    integral = hessian_integral(mesh, h)
    assert integral == pytest.approx(3.0)
    n = 800
    k = np.sqrt(3) * n / (4 * integral)
    assert predicted_triangles(mesh, k * h) == pytest.approx(n)
    # gamma(N) = 1 / (6k), decreasing in N (the paper's printed formula grows with N).
    assert gamma_of_n(integral, n) == pytest.approx(1 / (6 * k))
    assert gamma_of_n(integral, 2 * n) < gamma_of_n(integral, n)
    assert gamma_of_n(14.74, 1000) == pytest.approx(5.67e-3, rel=2e-3)


def test_errata_item4_taylor_remainder_is_third_order():
    f = Expression("y*cos(x) + sin(y) + 1")
    x0, y0, d = 1.3, 0.7, np.array([0.6, 0.8])
    g = np.array([-y0 * np.sin(x0), np.cos(x0) + np.cos(y0)])
    h = f.hessian(np.array([x0]), np.array([y0]))[0]
    rem = []
    for step in (0.1, 0.05, 0.025):
        p = np.array([x0, y0]) + step * d
        model = f(x0, y0) + step * g @ d + 0.5 * step**2 * d @ h @ d
        rem.append(abs(float(f(p[0], p[1])) - float(model)))
    ratios = [rem[0] / rem[1], rem[1] / rem[2]]
    assert all(7.0 < r < 9.0 for r in ratios)  # halving h divides the remainder by 8


def test_linf_metric_normalises_count_with_clamping_and_gradation():
    mesh = rectangle(0, 6.5, 0, 2.5, elements=4000)
    f = Expression("((x - 3.25)**2 + 100*(y - 1.25)**2) * exp(-5*((x - 3.25)**2 + (y - 1.25)**2))")
    h = f.hessian(*mesh.points.T)
    for grad in (None, 1.6):
        m = linf_metric(mesh, h, elements=1500, gradation=grad, max_aspect=50)
        assert predicted_triangles(mesh, m) == pytest.approx(1500, rel=5e-3)
        lam = np.linalg.eigvalsh(m)
        assert lam.min() > 0 and (np.sqrt(lam[:, 1] / lam[:, 0]) <= 50 * (1 + 1e-9)).all()


def test_linf_metric_of_linear_function_is_uniform():
    mesh = grid(0, 2, 0, 1, 6, 3)
    m = linf_metric(mesh, np.zeros((mesh.n_points, 2, 2)), elements=200)
    assert np.allclose(m, m[0]) and predicted_triangles(mesh, m) == pytest.approx(200, rel=1e-6)


def test_gradation_bounds_growth_along_edges():
    mesh = grid(0, 1, 0, 1, 20, 20)
    m = np.tile(np.eye(2), (mesh.n_points, 1, 1))
    m[0] = np.diag([1e6, 1e4])  # a single very fine, anisotropic vertex at the corner
    beta = 1.5
    g = gradate(mesh, m, beta)
    assert np.all(np.linalg.eigvalsh(g - m) >= -1e-9 * np.abs(g).max())  # only refines
    e = mesh.edges
    for a, b in np.vstack([e, e[:, ::-1]]):
        v = mesh.points[b] - mesh.points[a]
        la = np.sqrt(v @ g[a] @ v)
        eta = (1 + la * np.log(beta)) ** -2
        # b's metric contains a's, grown by at most beta per unit length (3% tolerance: the
        # sweeps stop once nothing changes by more than 1e-3).
        assert np.linalg.eigvalsh(g[b] - 0.97 * eta * g[a]).min() >= -1e-6 * np.abs(g[a]).max()


@pytest.mark.parametrize(
    ("metric", "message"),
    [
        (np.ones((4, 2, 2)), "not positive definite"),
        (np.full((4, 2, 2), np.nan), "not finite"),
        (np.array([[[1.0, 0.2], [0.1, 1.0]]] * 4), "not symmetric"),
        (np.ones((3, 3)), "shape"),
    ],
)
def test_validate_metric_errors(metric, message):
    with pytest.raises(ValueError, match=message):
        validate_metric(metric, 4)


def test_linf_metric_errors():
    mesh = grid(0, 1, 0, 1, 2, 2)
    h = np.zeros((mesh.n_points, 2, 2))
    with pytest.raises(ValueError, match="elements"):
        linf_metric(mesh, h, elements=1)
    with pytest.raises(ValueError, match="hessian has shape"):
        linf_metric(mesh, h[:3], elements=10)
    with pytest.raises(ValueError, match="gradation"):
        linf_metric(mesh, h, elements=10, gradation=0.9)
    with pytest.raises(ValueError, match="h_min"):
        linf_metric(mesh, h, elements=10, h_min=2.0, h_max=1.0)


def test_abs_eigen_of_saddle():
    lam, vec = abs_eigen(np.array([[[2.0, 0.0], [0.0, -3.0]]]))
    assert sorted(lam[0]) == [2.0, 3.0]


def test_error_correction_equalises_a_quadratic_error():
    # Two halves of a uniform grid for f = a x^2 with a = 1 (left) and 4 (right): one
    # full step of the correction (damping 1, no clipping) times the |H|-free uniform
    # metric gives sizes whose predicted errors (size^2 * a) are equal, and the count
    # normalisation keeps the target.
    from anisoadapt.metric import error_correction, predicted_triangles

    mesh = grid(0.0, 2.0, 0.0, 1.0, 40, 20)
    def f(x, y):
        return np.where(x < 1.0, 1.0, 4.0) * x**2

    _, te = interpolation_error(mesh.points, mesh.triangles, f, order=8)
    fac = error_correction(mesh, te, damping=1.0, bounds=(1e-3, 1e3))
    x = mesh.points[:, 0]
    left, right = np.median(fac[x < 0.8]), np.median(fac[x > 1.2])
    # error 4x on the right: metric 4x there, sizes halved, errors equal
    assert right / left == pytest.approx(4.0, rel=0.05)
    half = error_correction(mesh, te, damping=0.5, bounds=(1e-3, 1e3))
    assert np.median(half[x > 1.2]) / np.median(half[x < 0.8]) == pytest.approx(2.0, rel=0.05)
    clipped = error_correction(mesh, te)
    assert clipped.min() >= 0.8
    assert clipped.max() <= 1.4
    h = np.tile(np.eye(2), (mesh.n_points, 1, 1))
    m = linf_metric(mesh, h, 3000, gradation=None, scale=fac)
    assert predicted_triangles(mesh, m) == pytest.approx(3000, rel=2e-3)
    with pytest.raises(ValueError, match="triangle_error"):
        error_correction(mesh, te[:-1])
    with pytest.raises(ValueError, match="statistic"):
        error_correction(mesh, te, statistic="median")
    with pytest.raises(ValueError, match="damping"):
        error_correction(mesh, te, damping=0.0)
