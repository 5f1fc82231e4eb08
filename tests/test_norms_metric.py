"""The metric of every norm (`MetricOptions.norm`; docs/norms.md, "The metric for each norm").

The unit triangle of the metric the code builds for a constant Hessian has the error the
continuous model predicts (Lp by a degree-4 Gauss rule, exact for the square of the error of
a quadratic; H1 by a degree-2 rule, exact for the square of its gradient); the count
normalisation holds for every norm; norm=inf is the metric of before the norms, bit for bit.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from anisoadapt.cli import _add_option_flags, _options_of
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import linf_metric, metric_for, pack, predicted_error, predicted_triangles, validate_metric
from anisoadapt.norms import SADDLE_H1, saddle_weight, unit_error
from anisoadapt.options import MetricOptions
from anisoadapt.start import count_for_error

NORMS = [math.inf, 1.0, 2.0, 2.5, "h1"]

# Degree-4 Gauss rule on a triangle (6 points: barycentric coordinates, weights summing to 1).
_A, _B = 0.445948490915965, 0.091576213509771
GAUSS4 = np.array([[_A, _A, 1 - 2 * _A], [_A, 1 - 2 * _A, _A], [1 - 2 * _A, _A, _A],
                   [_B, _B, 1 - 2 * _B], [_B, 1 - 2 * _B, _B], [1 - 2 * _B, _B, _B]])
GAUSS4_W = np.array([0.223381589678011] * 3 + [0.109951743655322] * 3)
# Degree-2 rule: the three edge midpoints, equal weights.
GAUSS2 = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]])
GAUSS2_W = np.full(3, 1.0 / 3.0)

DEFINITE = [np.diag([4.0, 1.0]), np.array([[3.0, 1.0], [1.0, 2.0]]), np.diag([50.0, 0.5]),
            np.array([[10.0, -4.0], [-4.0, 3.0]]), -np.array([[2.0, 0.5], [0.5, 6.0]])]


def _unit_triangle(m: np.ndarray, theta: float) -> np.ndarray:
    """Vertices (3, 2) of the triangle with unit sides in the metric m, rotated by theta in it."""
    w, v = np.linalg.eigh(m)
    ang = theta + np.array([0.0, 2.0, 4.0]) * np.pi / 3.0
    return (np.stack([np.cos(ang), np.sin(ang)], 1) / np.sqrt(3.0)) @ (v @ np.diag(w**-0.5) @ v.T).T


def _triangle_errors(x: np.ndarray, h: np.ndarray) -> tuple[float, float]:
    """(integral of (q - Pi q)^2, integral of |grad(q - Pi q)|^2) over the triangle x (3, 2),
    q = x^T h x / 2."""
    def q(z):
        return 0.5 * np.einsum("ni,ij,nj->n", z, h, z)

    area = 0.5 * abs((x[1, 0] - x[0, 0]) * (x[2, 1] - x[0, 1]) - (x[1, 1] - x[0, 1]) * (x[2, 0] - x[0, 0]))
    p4 = GAUSS4 @ x
    l2 = area * np.sum(GAUSS4_W * (q(p4) - GAUSS4 @ q(x)) ** 2)
    grad_pi = np.linalg.solve(np.array([x[1] - x[0], x[2] - x[0]]), q(x[1:]) - q(x[:1]))
    p2 = GAUSS2 @ x
    h1 = area * np.sum(GAUSS2_W * np.sum((p2 @ h - grad_pi) ** 2, axis=1))
    return l2, h1


def _square(n: int = 9) -> Mesh:
    return rectangle(-1.0, 1.0, -1.0, 1.0, elements=n * n * 2)


@pytest.mark.parametrize("h", DEFINITE, ids=lambda h: "h" + "_".join(f"{v:g}" for v in h.ravel()))
@pytest.mark.parametrize("norm", [2.0, "h1"])
def test_unit_triangle_error_is_the_predicted_one(h, norm):
    """A mesh of N unit triangles of the metric for N has the predicted error: sqrt(N times
    the unit triangle's measured error^2), at any rotation inside the metric, within 2%."""
    mesh = _square()
    hs = np.repeat(h[None], mesh.n_points, axis=0)
    opts = MetricOptions(norm=norm, gradation=None, h_min=1e-6, h_max=10.0, max_aspect=1e6)
    m = linf_metric(mesh, hs, 2000, opts)
    np.testing.assert_allclose(m, np.broadcast_to(m[0], m.shape), rtol=1e-12)  # constant: no clamp acts
    count = predicted_triangles(mesh, m)
    predicted = predicted_error(mesh, hs, count, options=opts)
    for theta in (0.0, 0.3, 1.1):
        l2, h1 = _triangle_errors(_unit_triangle(m[0], theta), h)
        measured = math.sqrt(count * (h1 if norm == "h1" else l2))
        assert measured == pytest.approx(predicted, rel=0.02), (theta, measured, predicted)


def test_unit_triangle_constants():
    """e_1 = 1/8, e_2 = 1/sqrt(60) (definite), 1/sqrt(480) (saddle), e_inf = 1/6, the L2 saddle
    weight 1/2; the L2 and H1 errors of a saddle's unit triangle of k|H| (mean over rotations)
    are the saddle constants."""
    assert unit_error(1.0) == pytest.approx(1 / 8, rel=1e-4)
    assert unit_error(2.0) == pytest.approx(60**-0.5, rel=1e-4)
    assert unit_error(2.0, saddle=True) == pytest.approx(480**-0.5, rel=1e-3)
    assert unit_error(math.inf) == pytest.approx(1 / 6, rel=1e-3)
    assert saddle_weight(2.0) == pytest.approx(0.5, rel=1e-3)
    h = np.diag([3.0, -1.5])
    m = np.abs(h) * 7.0  # k|H| with k = 7
    thetas = np.linspace(0.0, 2.0 * np.pi / 3.0, 12, endpoint=False)
    errs = np.array([_triangle_errors(_unit_triangle(m, t), h) for t in thetas])
    area = math.sqrt(3.0) / 4.0 / math.sqrt(np.linalg.det(m))
    np.testing.assert_allclose(errs[:, 0] / area, (unit_error(2.0, saddle=True) / 7.0) ** 2, rtol=2e-3)
    assert errs[:, 1].mean() / area == pytest.approx(SADDLE_H1 * np.trace(np.abs(h)) / (24 * 7.0), rel=1e-3)


def _mixed(mesh: Mesh) -> np.ndarray:
    """A Hessian field with definite and saddle parts (that of f1 on the square)."""
    x, y = mesh.points.T * 3.0
    h = np.empty((mesh.n_points, 2, 2))
    h[:, 0, 0], h[:, 1, 1] = -y * np.cos(x), -np.sin(y) - 0.3
    h[:, 0, 1] = h[:, 1, 0] = -np.sin(x)
    return h


@pytest.mark.parametrize("norm", NORMS)
def test_count_normalisation_and_count_for_error(norm):
    """The predicted count is the target within 0.1% for every norm (clamps, gradation and
    saddle weights included), and count_for_error inverts predicted_error."""
    mesh = _square(16)
    h = _mixed(mesh)
    for elements in (300, 5000):
        for opts in (MetricOptions(norm=norm), MetricOptions(norm=norm, h_max=0.2, sign_aware=False)):
            m = linf_metric(mesh, h, elements, opts)
            assert predicted_triangles(mesh, m) == pytest.approx(elements, rel=1e-3)
    err = predicted_error(mesh, h, 3000, norm)
    # for inf, count_for_error keeps its own closed form (the same capped integral,
    # tensor.capped_eigenvalues, in another order of operations)
    assert count_for_error(mesh, h, err, norm=norm) == pytest.approx(3000, rel=1e-5 if norm == math.inf else 1e-9)
    low = predicted_error(mesh, h, 12000, norm)
    assert err / low == pytest.approx(2.0 if norm == "h1" else 4.0, rel=1e-9)  # 1/sqrt(N), 1/N


def test_norm_inf_is_the_metric_of_before():
    """The default and norm=inf give the metric of before the norms bit for bit (the reference
    computed by the code of a61be0b on a 4x4 grid, a Hessian with a saddle part)."""
    xs = np.linspace(-1, 1, 4)
    xx, yy = np.meshgrid(xs, xs)
    tris = [t for j in range(3) for i in range(3) for t in ([j * 4 + i, j * 4 + i + 1, j * 4 + i + 5],
                                                            [j * 4 + i, j * 4 + i + 5, j * 4 + i + 4])]
    mesh = Mesh(np.column_stack([xx.ravel(), yy.ravel()]), np.array(tris))
    x, y = mesh.points.T
    h = np.zeros((16, 2, 2))
    h[:, 0, 0], h[:, 1, 1] = 2 + 6 * x, -2 + 0.5 * y
    h[:, 0, 1] = h[:, 1, 0] = 0.3 * x * y
    for kw, ref in (({}, REF_DEFAULT), ({"sign_aware": False, "gradation": None}, REF_PLAIN)):
        expected = np.array([float.fromhex(v) for v in ref]).reshape(-1, 3)
        for norm in ({}, {"norm": math.inf}, {"norm": "inf"}):
            assert np.array_equal(pack(linf_metric(mesh, h, 300, **kw, **norm)), expected), (kw, norm)
        assert np.array_equal(pack(metric_for(mesh, h, 300, MetricOptions(**kw))), expected)


@pytest.mark.parametrize("bad", [0.5, "h2", math.nan, -1, 0, "", True])
def test_norm_validation_names_the_value(bad):
    with pytest.raises(ValueError, match=r"norm must be inf, a number p >= 1 or 'h1', got"):
        MetricOptions(norm=bad)
    mesh = _square(3)
    h = np.repeat(np.eye(2)[None], mesh.n_points, axis=0)
    with pytest.raises(ValueError, match=r"norm must be"):
        linf_metric(mesh, h, 100, norm=bad)
    with pytest.raises(ValueError, match=r"norm must be"):
        predicted_error(mesh, h, 100, bad)
    with pytest.raises(ValueError, match=r"norm must be"):
        count_for_error(mesh, h, 0.01, norm=bad)


def test_norm_representation_and_flag():
    assert MetricOptions().norm == math.inf
    assert MetricOptions(norm=2).norm == 2.0 and type(MetricOptions(norm=np.int64(2)).norm) is float
    assert MetricOptions(norm="h1").norm == "h1" and MetricOptions(norm="H1").norm == "h1"
    assert MetricOptions(norm=float("inf")).norm == math.inf
    with pytest.raises(ValueError, match="saddle_boost"):
        MetricOptions(norm="h1", saddle_boost=True)
    parser = argparse.ArgumentParser()
    _add_option_flags(parser, MetricOptions)
    for text, value in (("inf", math.inf), ("2", 2.0), ("2.5", 2.5), ("h1", "h1")):
        assert _options_of(parser.parse_args(["--norm", text]), MetricOptions).norm == value
    assert _options_of(parser.parse_args([]), MetricOptions).norm == math.inf
    with pytest.raises(SystemExit):
        parser.parse_args(["--norm", "0.5"])


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("kind", ["rank_one", "ridge", "zero"])
def test_degenerate_hessians_give_finite_spd_metrics(norm, kind):
    """A 1D feature (rank-one Hessian, constant or varying) and a zero Hessian give a finite
    SPD metric with the count, and a finite predicted error, in every norm."""
    mesh = _square(10)
    h = np.zeros((mesh.n_points, 2, 2))
    if kind == "rank_one":
        h[:, 0, 0] = 2.0
    elif kind == "ridge":
        h[:, 1, 1] = -8.0 / np.cosh(4.0 * mesh.points[:, 1]) ** 2
    m = linf_metric(mesh, h, 800, norm=norm)
    validate_metric(m, mesh.n_points)
    assert predicted_triangles(mesh, m) == pytest.approx(800, rel=1e-3)
    assert np.isfinite(predicted_error(mesh, h, 800, norm))


def test_lp_saddle_weight_applies_where_det_h_is_negative():
    """With sign_aware, the L2 metric of a saddle is 1/2 of the one without it, relative to
    the definite part; for h1 sign_aware changes nothing."""
    mesh = _square(8)
    h = np.repeat(np.diag([2.0, 1.0])[None], mesh.n_points, axis=0)
    left = mesh.points[:, 0] < 0
    h[left] = np.diag([2.0, -1.0])
    kw = {"gradation": None, "saddle_transition": 0.0}
    aware = linf_metric(mesh, h, 1000, norm=2, **kw)
    plain = linf_metric(mesh, h, 1000, norm=2, sign_aware=False, **kw)
    ratio = aware[:, 0, 0] / plain[:, 0, 0]
    assert ratio[left].max() / ratio[~left].min() == pytest.approx(0.5 * (1 + 1e-3), rel=2e-3)
    np.testing.assert_array_equal(linf_metric(mesh, h, 1000, norm="h1", **kw),
                                  linf_metric(mesh, h, 1000, norm="h1", sign_aware=False, **kw))


REF_DEFAULT = [
    '0x1.0c8c80582bfffp+6', '-0x1.4242339d01997p+2', '0x1.4fafa06e37000p+5',
    '0x1.5586634011466p+2', '-0x1.edf29a93ab9a7p+0', '0x1.4fb84f1451a13p+5',
    '0x1.92f14241f4087p+5', '-0x1.295429ceac97ep-2', '0x1.f7e90a0e00c6bp+4',
    '0x1.93076abe81225p+6', '-0x1.f994e40ee9279p+0', '0x1.fa27f81966829p+4',
    '0x1.0c8c80582bffep+6', '-0x1.adad9a26acccap+0', '0x1.22ed8b0a2faa8p+5',
    '0x1.528dd9c7c27acp+2', '-0x1.a78a77d411446p-1', '0x1.230f94ba9cee7p+5',
    '0x1.92d6042420302p+5', '-0x1.fef050e476967p-4', '0x1.b4705dd326ad8p+4',
    '0x1.92d8283641293p+6', '-0x1.71bbc1221fd20p-1', '0x1.b4b41de9ef8c6p+4',
    '0x1.0c8c80582c001p+6', '0x1.adad9a26acccbp+0', '0x1.ec56eb4c50aacp+4',
    '0x1.51dc78b6f7234p+2', '0x1.ce09c845cfa22p-2', '0x1.ec6b016ec0963p+4',
    '0x1.92d5d6b54b1bfp+5', '0x1.3f2b2b2cc8ce9p-3', '0x1.714ea8635bad6p+4',
    '0x1.92d7a428ddb4ap+6', '0x1.941aece662d06p-1', '0x1.71967dff81d72p+4',
    '0x1.0c8c80582c000p+6', '0x1.4242339d0199ap+2', '0x1.92d2c08442000p+4',
    '0x1.566da572dbb26p+2', '0x1.b69aae9cf6420p+0', '0x1.92400c1cb8dc7p+4',
    '0x1.92ec534485107p+5', '0x1.24c4d41a8924ep-1', '0x1.2ea659fb6e699p+4',
    '0x1.92f9718b5b293p+6', '0x1.4a14d75391715p+1', '0x1.3153472d4cef3p+4',
]
REF_PLAIN = [
    '0x1.ebb2429883463p+5', '-0x1.27048e5b81f70p+2', '0x1.334f699f520bdp+5',
    '0x1.7d10d46c90ad9p-3', '-0x1.87746c0182bc4p+0', '0x1.335005359ab3bp+5',
    '0x1.ebd77f5d5e239p+5', '-0x1.6aed5456ff9c5p-2', '0x1.338afa8930562p+5',
    '0x1.ebf28b58acf31p+6', '-0x1.34901a17dee28p+1', '0x1.34e9dd9d22569p+5',
    '0x1.ebb2429883460p+5', '-0x1.895b687a029e6p+0', '0x1.0a55e4129c709p+5',
    '0x1.1011cd952a13fp-3', '-0x1.05311e462316dp-1', '0x1.0a55f48cd0cd3p+5',
    '0x1.ebb63e948ea9ep+5', '-0x1.37d519a492190p-3', '0x1.0a5d3f0ca115ep+5',
    '0x1.ebb8db91cb8a4p+6', '-0x1.c34e583266c57p-1', '0x1.0a86985e31284p+5',
    '0x1.ebb2429883464p+5', '0x1.895b687a029e8p+0', '0x1.c2b8bd0bcdab3p+4',
    '0x1.12f9870274e97p-3', '0x1.04fd12e8fdd36p-1', '0x1.c2b8eb8e792d2p+4',
    '0x1.ebb6071faab40p+5', '0x1.8595da657e0eap-3', '0x1.c2c92da8930fcp+4',
    '0x1.ebb83a6213774p+6', '0x1.ed42d640ad9bbp-1', '0x1.c320dc7c38610p+4',
    '0x1.ebb2429883464p+5', '0x1.27048e5b81f70p+2', '0x1.70c5b1f262749p+4',
    '0x1.ced3ca15f62a2p-3', '0x1.85846495ba317p+0', '0x1.70c9c5e08a7abp+4',
    '0x1.ebd179ba19c95p+5', '0x1.655c736b8dbcep-1', '0x1.716c0d1357f61p+4',
    '0x1.ebe17cecd483ap+6', '0x1.92e7e185b4306p+1', '0x1.74b0170213798p+4',
]


def test_h1_error_of_the_h2_shape_depends_on_the_rotation_and_of_abs_h_not():
    """docs/norms.md: the unit triangles of M ∝ H^2 (the shape that minimises tr(H M^-1 H))
    have an H1 error that depends on their rotation inside the metric (the H-circumcentre's
    offset); those of M ∝ |H| have the same error at every rotation, at the same area."""
    h = np.diag([10.0, 1.0])
    thetas = np.linspace(0.0, 2.0 * np.pi / 3.0, 24, endpoint=False)
    squared = [_triangle_errors(_unit_triangle(np.diag([10.0, 0.1]), t), h)[1] for t in thetas]
    absolute = [_triangle_errors(_unit_triangle(np.diag([10.0, 1.0]) / math.sqrt(10.0), t), h)[1] for t in thetas]
    assert max(squared) / min(squared) > 10.0
    assert max(absolute) / min(absolute) == pytest.approx(1.0, abs=1e-9)
    assert min(squared) < absolute[0] < np.mean(squared)  # better only near its best rotation
