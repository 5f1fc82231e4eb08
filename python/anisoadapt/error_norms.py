"""Integral norms of the P1 interpolation error: Lp (p >= 1) and the H1 seminorm.

For a triangle ``K`` and the P1 interpolant ``Pi_h f`` of the vertex values:

* Lp: contribution ``int_K |f - Pi_h f|^p dx``, global error ``(sum of contributions)^(1/p)``;
* H1: contribution ``int_K |grad f - grad Pi_h f|^2 dx``, global error ``sqrt(sum)``.

The integrals use the composite degree-5 rule of `anisoadapt.quadrature` on ``s^2``
sub-triangles of every triangle (exact for the error of a quadratic in L2 and H1 at any
``s``). ``grad f`` comes from, in this order: the ``gradient`` argument, ``f.gradient``
(an `anisoadapt.expression.Expression` has the exact one), or the gradient of the quadratic
fitted through f at the 6 P2 nodes of each sub-triangle (exact for quadratics, ``O(h_s^2)``
for smooth f, ``h_s`` the sub-triangle size). See docs/norms.md, "Measuring the error".

`interpolation_error` (anisoadapt.error) is the entry point; this module computes the
integral norms on inputs it has checked.
"""
from __future__ import annotations

import math

import numpy as np

from anisoadapt.norms import check_norm  # noqa: F401 (re-export)
from anisoadapt.quadrature import p2_gradient_operator, subdivided_rule
from anisoadapt.sampling import call_f, chunk_size

__all__ = ["DEFAULT_SUBDIVISIONS", "check_norm", "error_norm", "integral_error"]

#: Sub-triangles per edge of the composite rule by default (``4^2 = 16`` sub-triangles, 112
#: points per triangle, about as many as the L-infinity lattice of order 16): on the
#: triangles of an adapted mesh a smooth f's error is nearly quadratic, integrated exactly
#: for p = 2; for other p (|e|^p has kinks where e changes sign) the composite rule
#: converges as s^-2 or faster. Chosen for 1e-3 relative on smooth f; the measurements are
#: in docs/norms.md ("Measuring the error").
DEFAULT_SUBDIVISIONS = 4


def error_norm(per_triangle, norm) -> float:
    """Global error from per-triangle contributions, as `interpolation_error` returns them.

    Parameters
    ----------
    per_triangle : array_like, shape (m,)
        Non-negative contributions: the per-triangle maximum for ``norm=np.inf``,
        ``int_K |e|^p`` for ``norm=p``, ``int_K |grad e|^2`` for ``"h1"`` (units of f^p
        times area, resp. of (f / length)^2 times area).
    norm : float or str
        As in `check_norm`.

    Returns
    -------
    error : float
        ``max`` (inf), ``sum^(1/p)`` (p) or ``sqrt(sum)`` (h1); 0.0 when ``m = 0``.

    Raises
    ------
    ValueError
        If ``norm`` is not a valid norm or ``per_triangle`` is not 1-D.
    """
    norm = check_norm(norm)
    c = np.asarray(per_triangle, dtype=np.float64)
    if c.ndim != 1:
        raise ValueError(f"per_triangle must have shape (m,), got {c.shape}")
    if c.size == 0:
        return 0.0
    if norm == math.inf:
        return float(c.max())
    total = float(c.sum())
    return math.sqrt(total) if norm == "h1" else total ** (1.0 / norm)


def _check_subdivisions(subdivisions) -> int:
    if subdivisions is None:
        return DEFAULT_SUBDIVISIONS
    subdivided_rule(subdivisions)  # ValueError naming the value
    return int(subdivisions)


def _gradient_source(f, gradient):
    """The callable giving grad f (the argument, else f.gradient), or None for the local fit."""
    if gradient is not None:
        if not callable(gradient):
            raise ValueError(f"gradient must be a callable (x, y) -> (n, 2), got {type(gradient).__name__}")
        return gradient
    own = getattr(f, "gradient", None)
    return own if callable(own) else None


def integral_error(points, triangles, f, fvert, norm, subdivisions=None, chunk=None, gradient=None):
    """Lp or H1 error of the P1 interpolant of `fvert` on checked mesh arrays.

    Parameters
    ----------
    points : ndarray, shape (n, 2), float64
    triangles : ndarray, shape (m, 3), int64
    f : callable
        ``f(x, y)`` on arrays of shape (c, k).
    fvert : ndarray, shape (n,), float64
        Finite vertex values of the interpolant.
    norm : float or str
        A finite ``p >= 1`` or ``"h1"`` (see `check_norm`).
    subdivisions, chunk, gradient
        As in `anisoadapt.error.interpolation_error`.

    Returns
    -------
    error : float
        The global error (see the module docstring).
    per_triangle : ndarray, shape (m,), float64
        The contributions.
    """
    norm = check_norm(norm)
    if norm == math.inf:
        raise ValueError("integral_error measures p < inf and 'h1'; np.inf is interpolation_error's lattice")
    s = _check_subdivisions(subdivisions)
    m = triangles.shape[0]
    per_triangle = np.zeros(m, dtype=np.float64)
    if m == 0:
        return 0.0, per_triangle
    if norm == "h1":
        _h1_contributions(points, triangles, f, fvert, s, chunk, _gradient_source(f, gradient), per_triangle)
    else:
        _lp_contributions(points, triangles, f, fvert, s, chunk, norm, per_triangle)
    return error_norm(per_triangle, norm), per_triangle


def _frames(points, tri):
    """Edges e1 = v1 - v0, e2 = v2 - v0 (c, 2) and det [e1 e2] (c,) of the triangles `tri` (c, 3)."""
    p0 = points[tri[:, 0]]
    e1 = points[tri[:, 1]] - p0
    e2 = points[tri[:, 2]] - p0
    return e1, e2, e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


def _check_finite(values, what: str) -> None:
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what} NaN/inf at quadrature points of "
                         f"{int(np.count_nonzero(~np.isfinite(values)))} triangles; finite values are required")


def _lp_contributions(points, triangles, f, fvert, s, chunk, p, out) -> None:
    """int_K |f - Pi_h f|^p per triangle into `out` (m,), `chunk` triangles per call of f."""
    lam, w = subdivided_rule(s)
    lam_t = np.ascontiguousarray(lam.T)  # (3, q)
    px, py = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
    m = triangles.shape[0]
    chunk = chunk_size(chunk, lam.shape[0], m)
    for start in range(0, m, chunk):
        tri = triangles[start:start + chunk]
        e = call_f(f, px[tri] @ lam_t, py[tri] @ lam_t, "the quadrature points") - fvert[tri] @ lam_t
        g = e * e if p == 2.0 else np.abs(e) ** p
        _, _, det = _frames(points, tri)
        contrib = (g @ w) * (0.5 * np.abs(det))
        _check_finite(contrib, "f returned")
        out[start:start + chunk] = contrib


def _h1_contributions(points, triangles, f, fvert, s, chunk, gradient, out) -> None:
    """int_K |grad f - grad Pi_h f|^2 per triangle into `out` (m,); grad f from the callable
    `gradient` at the quadrature points, or (None) from the local P2 fits of f."""
    lam, w = subdivided_rule(s)
    nodes, d_xi, d_eta = p2_gradient_operator(s)
    at = np.ascontiguousarray((lam if gradient is not None else nodes).T)  # where f or grad f is called
    px, py = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
    m = triangles.shape[0]
    chunk = chunk_size(chunk, at.shape[1], m)
    for start in range(0, m, chunk):
        tri = triangles[start:start + chunk]
        x, y = px[tri] @ at, py[tri] @ at
        e1, e2, det = _frames(points, tri)
        fv = fvert[tri]
        d1, d2 = (fv[:, 1] - fv[:, 0])[:, None], (fv[:, 2] - fv[:, 0])[:, None]  # grad Pi_h f, reference
        if gradient is None:
            fn = call_f(f, x, y, "the P2 nodes of the sub-triangles")
            g_xi, g_eta = fn @ d_xi.T - d1, fn @ d_eta.T - d2
        else:
            gfx, gfy = _call_gradient(gradient, x, y)
        with np.errstate(divide="ignore", invalid="ignore"):  # degenerate triangles: zeroed below
            if gradient is None:
                gx, gy = _physical(g_xi, g_eta, e1, e2, det)
            else:
                ix, iy = _physical(d1, d2, e1, e2, det)
                gx, gy = gfx - ix, gfy - iy
            contrib = ((gx * gx + gy * gy) @ w) * (0.5 * np.abs(det))
        contrib[det == 0.0] = 0.0  # a degenerate triangle has no area to integrate over
        _check_finite(contrib, "f or its gradient returned" if gradient is not None else "f returned")
        out[start:start + chunk] = contrib


def _physical(g_xi, g_eta, e1, e2, det):
    """(d/dx, d/dy) from the derivatives along the reference coordinates (c, k):
    grad = J^-T (d/dxi, d/deta) with J = [e1 e2] (columns) per triangle."""
    ex1, ey1 = e1[:, 0:1], e1[:, 1:2]
    ex2, ey2 = e2[:, 0:1], e2[:, 1:2]
    d = det[:, None]
    return (ey2 * g_xi - ey1 * g_eta) / d, (ex1 * g_eta - ex2 * g_xi) / d


def _call_gradient(gradient, x, y):
    """(d/dx, d/dy) of shape x.shape (c, k) from gradient(x.ravel(), y.ravel()) -> (c k, 2)."""
    n = x.size
    out = np.asarray(gradient(x.ravel(), y.ravel()))
    if out.shape != (n, 2):
        raise ValueError(f"gradient returned an array of shape {out.shape} for {n} points; "
                         f"gradient(x, y) must return shape ({n}, 2)")
    if np.iscomplexobj(out):
        raise ValueError("gradient returned complex values; real values are required")
    out = out.astype(np.float64, copy=False)
    return out[:, 0].reshape(x.shape), out[:, 1].reshape(x.shape)
