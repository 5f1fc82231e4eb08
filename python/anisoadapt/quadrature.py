"""Quadrature on triangles for the integral norms of the interpolation error.

* `RULE_POINTS`, `RULE_WEIGHTS`: the symmetric 7-point Gauss rule of degree 5 on a
  triangle (Radon 1948; Strang & Fix 1973, table 4.1; Dunavant 1985, degree 5), in
  barycentric coordinates, with weights summing to 1 (multiply by the area). Degree 5
  integrates ``|e|^2`` (degree 4) and ``|grad e|^2`` (degree 2) exactly when ``e`` is the
  P1 interpolation error of a quadratic.
* `subdivided_rule` applies it on the ``s^2`` congruent sub-triangles of the uniform
  subdivision of a triangle (composite rule), for functions that are not polynomials and
  for ``|e|^p`` with ``p`` not an even integer.
* `p2_gradient_operator` gives, at the same points, the gradient of the piecewise-quadratic
  interpolant through the P2 nodes of each sub-triangle: the approximate gradient of a
  function known only by its values (exact for quadratics).

Coordinates: a point of a triangle ``(v0, v1, v2)`` has barycentric coordinates
``(l0, l1, l2)`` and reference coordinates ``(xi, eta) = (l1, l2)``, i.e.
``x = v0 + xi (v1 - v0) + eta (v2 - v0)``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["RULE_DEGREE", "RULE_POINTS", "RULE_WEIGHTS", "subdivided_rule", "p2_gradient_operator"]

_R15 = math.sqrt(15.0)
_A1, _B1 = (9.0 - 2.0 * _R15) / 21.0, (6.0 + _R15) / 21.0  # orbit near the edge midpoints
_A2, _B2 = (9.0 + 2.0 * _R15) / 21.0, (6.0 - _R15) / 21.0  # orbit near the vertices
_W1, _W2 = (155.0 + _R15) / 1200.0, (155.0 - _R15) / 1200.0

#: Polynomial degree the rule integrates exactly.
RULE_DEGREE = 5
#: Barycentric coordinates of the rule's points, shape (7, 3).
RULE_POINTS = np.array([
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [_A1, _B1, _B1], [_B1, _A1, _B1], [_B1, _B1, _A1],
    [_A2, _B2, _B2], [_B2, _A2, _B2], [_B2, _B2, _A2],
])
#: Weights of the rule's points, shape (7,), summing to 1.
RULE_WEIGHTS = np.array([9.0 / 40.0, _W1, _W1, _W1, _W2, _W2, _W2])
RULE_POINTS.setflags(write=False)
RULE_WEIGHTS.setflags(write=False)


def _check_subdivisions(s) -> int:
    if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)) or s < 1:
        raise ValueError(f"subdivisions must be an int >= 1, got {s!r}")
    return int(s)


@functools.lru_cache(maxsize=16)
def _sub_triangles(s: int) -> np.ndarray:
    """(s^2, 3, 2) integer lattice coordinates (i, j), in units of 1/s of the reference
    coordinates (xi, eta), of the vertices of the sub-triangles, counter-clockwise."""
    up = [((a, b), (a + 1, b), (a, b + 1)) for a in range(s) for b in range(s - a)]
    down = [((a + 1, b), (a + 1, b + 1), (a, b + 1)) for a in range(s - 1) for b in range(s - 1 - a)]
    return np.array(up + down, dtype=np.int64)


@functools.lru_cache(maxsize=16)
def _subdivided(s: int) -> tuple[np.ndarray, np.ndarray]:
    sub = _sub_triangles(s).astype(np.float64) / s  # (s^2, 3, 2) reference coordinates
    ref = np.einsum("qk,tkd->tqd", RULE_POINTS, sub).reshape(-1, 2)  # (7 s^2, 2)
    lam = np.column_stack([1.0 - ref[:, 0] - ref[:, 1], ref[:, 0], ref[:, 1]])
    w = np.tile(RULE_WEIGHTS, s * s) / (s * s)
    lam.setflags(write=False)
    w.setflags(write=False)
    return lam, w


def subdivided_rule(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """The composite rule: `RULE_POINTS` on each sub-triangle of a uniform subdivision.

    Parameters
    ----------
    subdivisions : int
        ``s >= 1``: the triangle is cut into ``s^2`` congruent sub-triangles (``s`` parts
        per edge).

    Returns
    -------
    lam : ndarray, shape (7 s^2, 3), float64
        Barycentric coordinates of the points, sub-triangle by sub-triangle (the 7 points of
        sub-triangle ``t`` are rows ``7t .. 7t+6``). Read-only, cached.
    weights : ndarray, shape (7 s^2,), float64
        Weights summing to 1: ``integral over K of g ~ area(K) * weights @ g(points)``.
        Read-only, cached.

    Raises
    ------
    ValueError
        If ``subdivisions`` is not an int ``>= 1``.
    """
    return _subdivided(_check_subdivisions(subdivisions))


@functools.lru_cache(maxsize=16)
def _p2_operator(s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = 2 * s  # the P2 nodes of all sub-triangles: the lattice of order 2s
    i, j = (a.ravel() for a in np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij"))
    keep = i + j <= n
    i, j = i[keep], j[keep]
    index = {(a, b): k for k, (a, b) in enumerate(zip(i.tolist(), j.tolist()))}
    nodes = np.column_stack([n - i - j, i, j]).astype(np.float64) / n
    lam, _ = _subdivided(s)
    d_xi = np.zeros((lam.shape[0], nodes.shape[0]))
    d_eta = np.zeros_like(d_xi)
    q = RULE_POINTS.shape[0]
    for t, corners in enumerate(2 * _sub_triangles(s)):
        mids = (corners + np.roll(corners, -1, axis=0)) // 2
        six = np.vstack([corners, mids])  # (6, 2) in units of 1/(2s)
        cols = [index[(int(a), int(b))] for a, b in six]
        rows = slice(q * t, q * (t + 1))
        dx, dy = _quadratic_fit_derivatives(six / n, lam[rows, 1:])
        d_xi[rows, cols], d_eta[rows, cols] = dx, dy
    for a in (nodes, d_xi, d_eta):
        a.setflags(write=False)
    return nodes, d_xi, d_eta


def _quadratic_fit_derivatives(six: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d/dxi, d/deta), each (k, 6): the derivatives at the k points `at` (k, 2) of the
    quadratic through six values at the P2 nodes `six` (6, 2), as weights of those values.
    Centred and scaled coordinates keep the 6x6 Vandermonde matrix well conditioned."""
    centre = six[:3].mean(axis=0)
    scale = np.ptp(six[:3], axis=0).max()
    u, v = ((six - centre) / scale).T
    vander = np.column_stack([np.ones(6), u, v, u * u, u * v, v * v])
    inv = np.linalg.inv(vander)  # monomial coefficients from the six values
    pu, pv = ((at - centre) / scale).T
    zero, one = np.zeros_like(pu), np.ones_like(pu)
    du = np.column_stack([zero, one, zero, 2 * pu, pv, zero]) @ inv
    dv = np.column_stack([zero, zero, one, zero, pu, 2 * pv]) @ inv
    return du / scale, dv / scale


def p2_gradient_operator(subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gradient, at the points of `subdivided_rule`, of the local quadratic fits of a function.

    On each sub-triangle the function is replaced by the quadratic through its values at
    the sub-triangle's 6 P2 nodes (vertices and edge midpoints); that quadratic is
    differentiated at the sub-triangle's quadrature points. The result is exact when the
    function is a quadratic, and ``O(h^2)`` accurate (``h`` the sub-triangle's size) for a
    smooth one.

    Parameters
    ----------
    subdivisions : int
        ``s >= 1``, as in `subdivided_rule`.

    Returns
    -------
    nodes : ndarray, shape ((2s+1)(2s+2)/2, 3), float64
        Barycentric coordinates of the P2 nodes of all sub-triangles (the lattice of order
        ``2s``, vertices included).
    d_xi, d_eta : ndarray, shape (7 s^2, (2s+1)(2s+2)/2), float64
        ``d_xi @ values(nodes)`` is the derivative along the reference coordinate ``xi``
        (``x = v0 + xi (v1 - v0) + eta (v2 - v0)``) at each quadrature point; likewise
        ``d_eta``. Read-only, cached.

    Raises
    ------
    ValueError
        If ``subdivisions`` is not an int ``>= 1``.
    """
    return _p2_operator(_check_subdivisions(subdivisions))
