"""The C++ metric value type and element measures, checked against numpy."""

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.metric import pack, unpack


def random_spd(rng, n, spread=3.0):
    theta = rng.uniform(0, np.pi, n)
    lam = np.exp(rng.uniform(-spread, spread, (n, 2)))
    c, s = np.cos(theta), np.sin(theta)
    r = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    return np.einsum("nij,nj,nkj->nik", r, lam, r)


def test_log_exp_match_numpy_and_invert():
    rng = np.random.default_rng(1)
    m = random_spd(rng, 50)
    lam, vec = np.linalg.eigh(m)
    ref = np.einsum("nij,nj,nkj->nik", vec, np.log(lam), vec)
    got = unpack(_core.metric_map(pack(m), "log"))
    np.testing.assert_allclose(got, ref, atol=1e-12 * np.abs(ref).max())
    back = unpack(_core.metric_map(pack(got), "exp"))
    np.testing.assert_allclose(back, m, rtol=1e-10)


def test_intersection_contains_both_and_is_tight():
    rng = np.random.default_rng(2)
    a, b = random_spd(rng, 40), random_spd(rng, 40)
    c = unpack(_core.metric_intersect(pack(a), pack(b)))
    # c - a and c - b are positive semi-definite: the unit ball of c is inside both.
    for d in (c - a, c - b):
        assert np.linalg.eigvalsh(d).min() >= -1e-9 * np.abs(c).max()
    # Tight: det c equals det a * max(1, mu1) * max(1, mu2) with mu the eigenvalues of a^-1 b.
    mu = np.linalg.eigvals(np.linalg.solve(a, b)).real
    expected = np.linalg.det(a) * np.prod(np.maximum(1.0, mu), axis=1)
    np.testing.assert_allclose(np.linalg.det(c), expected, rtol=1e-8)
    # Intersecting with itself changes nothing.
    np.testing.assert_allclose(unpack(_core.metric_intersect(pack(a), pack(a))), a, rtol=1e-10)


def test_quality_and_error_constant_of_equilateral():
    s = 0.3
    corners = np.array([[0, 0, s, 0, s / 2, s * np.sqrt(3) / 2]])
    q, e = _core.element_measures(corners, np.array([[1.0, 0.0, 1.0]]))
    assert q[0] == pytest.approx(1.0, rel=1e-12)
    # ERRATA item 1: the true maximum of |q - Pi q| for H = I is s^2 / 6.
    assert e[0] == pytest.approx(s**2 / 6, rel=1e-12)
    # Inverted triangle: negative quality.
    q, _ = _core.element_measures(corners[:, [0, 1, 4, 5, 2, 3]], np.array([[1.0, 0.0, 1.0]]))
    assert q[0] < 0


def test_element_error_constant_matches_sampled_maximum():
    rng = np.random.default_rng(3)
    h = random_spd(rng, 1, spread=1.0)[0]
    for tri in (np.array([[0.0, 0.0], [1.0, 0.1], [0.3, 0.9]]), np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.05]])):
        n = 200
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
        keep = i + j <= n
        lam = np.column_stack([i[keep], j[keep], n - i[keep] - j[keep]]) / n
        x = lam @ tri
        q = 0.5 * np.einsum("ki,ij,kj->k", x, h, x)
        qv = 0.5 * np.einsum("ki,ij,kj->k", tri, h, tri)
        sampled = np.abs(q - lam @ qv).max()
        _, e = _core.element_measures(tri.reshape(1, 6), pack(h[None]))
        assert e[0] == pytest.approx(sampled, rel=2e-3)


def test_metric_bindings_reject_bad_input():
    with pytest.raises(ValueError, match="shape"):
        _core.metric_map(np.ones((3, 2)), "log")
    with pytest.raises(ValueError, match="not SPD"):
        _core.metric_intersect(np.array([[1.0, 2.0, 1.0]]), np.array([[1.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="unknown op"):
        _core.metric_map(np.array([[1.0, 0.0, 1.0]]), "sqrt")
