"""The metric M = k(x)|H| for a norm of the interpolation error, and its helpers.

Metrics are (n, 2, 2) symmetric positive definite arrays in the Python API and are
packed as (n, 3) in the order (xx, xy, yy) only at the C++/file boundary (the order of
MMG/medit ``.sol`` files).

Constants follow ``ERRATA.md`` (the paper prints them wrongly): the unit triangle for a
target error gamma is equilateral in |H| with side sqrt(6 gamma), so M = |H| / (6 gamma);
a unit mesh of M has about N = (4/sqrt 3) * integral sqrt(det M) triangles, so for
M = k|H|, k = sqrt(3) N / (4 I) with I = integral sqrt(lambda_1 lambda_2), and the
equidistributed error is gamma(N) = 2 I / (3 sqrt(3) N).

Where H is indefinite (a saddle) `linf_metric` by default sizes the unit triangle for the
error a saddle triangle really has on the remesher's meshes (`anisoadapt.saddle`), and
`error_correction` turns measured per-triangle errors into a metric factor.

`MetricOptions.norm` chooses the norm (`anisoadapt.norms`; docs/norms.md): the metric is
D w(x) |H| with the norm's density w (1 for L-infinity, det|H|^(-1/(2p+2)) for Lp), through
the same clamps, aspect cap, gradation, scale and count normalisation for every norm;
`predicted_error` is the continuous model's global error for a count.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from anisoadapt import _core
from anisoadapt.error import gamma_continuous as gamma_of_n  # noqa: F401 (re-export)
from anisoadapt.mesh import Mesh
from anisoadapt.norms import H1, SADDLE_H1, check_norm, density, saddle_weight, unit_error
from anisoadapt.options import MetricOptions
from anisoadapt.saddle import (
    SADDLE_DENSITY,
    boost_to_mesh,
    implied_metric,
    saddle_factors,
    transition_weight,
)
from anisoadapt.tensor import (  # noqa: F401 (re-export)
    abs_eigen,
    capped_eigenvalues,
    eigh,
    from_eigen,
    pack,
    sym_eigen,
    unpack,
)

SQRT3 = np.sqrt(3.0)


def validate_metric(m: np.ndarray, n: int) -> np.ndarray:
    """Check an (n, 2, 2) or packed (n, 3) metric is finite, symmetric and SPD; return (n, 2, 2)."""
    m = np.asarray(m, dtype=np.float64)
    if m.ndim == 2 and m.shape[1] == 3:
        m = unpack(m)
    if m.shape != (n, 2, 2):
        raise ValueError(f"metric has shape {m.shape}, expected ({n}, 2, 2) or ({n}, 3)")
    if not np.all(np.isfinite(m)):
        bad = int(np.flatnonzero(~np.isfinite(m).all(axis=(1, 2)))[0])
        raise ValueError(f"metric at point {bad} is not finite")
    # symmetric up to round-off relative to the matrix's size (R diag R^T is not exact)
    asym = np.abs(m[:, 0, 1] - m[:, 1, 0]) > 1e-10 * (np.abs(m[:, 0, 0]) + np.abs(m[:, 1, 1]))
    if asym.any():
        bad = int(np.flatnonzero(asym)[0])
        raise ValueError(f"metric at point {bad} is not symmetric: {m[bad].tolist()}")
    with np.errstate(over="ignore"):
        det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] ** 2
    huge = np.flatnonzero(~np.isfinite(det))
    if huge.size:
        raise ValueError(f"metric at point {int(huge[0])} is too large: {m[huge[0]].tolist()}")
    bad = np.flatnonzero((m[:, 0, 0] <= 0) | (det <= 0))
    if bad.size:
        raise ValueError(
            f"metric at point {int(bad[0])} is not positive definite: {m[bad[0]].tolist()}"
        )
    return m


def integral_sqrt_det(mesh: Mesh, m_det_sqrt: np.ndarray) -> float:
    """Integral over the mesh of a P1 nodal field (vertex average times area)."""
    return float(np.sum(mesh.areas * m_det_sqrt[mesh.triangles].mean(axis=1)))


def hessian_integral(mesh: Mesh, hessian: np.ndarray, sign_aware: bool = False) -> float:
    """I = integral of sqrt(lambda_1 lambda_2) of |H| (P1 quadrature on the mesh).

    With `sign_aware`, the integrand is multiplied by `anisoadapt.saddle.SADDLE_DENSITY`
    (0.581) where det H < 0: I_+ + 0.581 I_-, the integral that gives the equidistributed
    error gamma(N) = 2 I / (3 sqrt(3) N) of the sign-aware optimum.
    """
    h = np.asarray(hessian, dtype=np.float64)
    lam, _ = abs_eigen(h)
    root = np.sqrt(lam[:, 0] * lam[:, 1])
    if sign_aware:
        det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] * h[:, 1, 0]
        root = np.where(det < 0.0, SADDLE_DENSITY * root, root)
    return integral_sqrt_det(mesh, root)


def predicted_triangles(mesh: Mesh, metric: np.ndarray) -> float:
    """Number of triangles of a unit mesh: (4 / sqrt 3) * integral sqrt(det M)."""
    det = metric[:, 0, 0] * metric[:, 1, 1] - metric[:, 0, 1] ** 2
    return 4.0 / SQRT3 * integral_sqrt_det(mesh, np.sqrt(np.maximum(det, 0.0)))


def gradate(mesh: Mesh, metric: np.ndarray, gradation: float) -> np.ndarray:
    """Bound the metric's growth along edges by `gradation` per unit metric length (C++)."""
    out = _core.gradate(mesh.points, mesh.edges, pack(metric), float(gradation))
    return unpack(out)


# Fixed-point steps of the count normalisation (k rescaled until the predicted count of the
# metric built, clamps, gradation and scale included, is within 0.1% of the target).
NORMALIZATION_STEPS = 10
# Largest stretch of the hyperbolic rotation of `MetricOptions.saddle_boost`.
BOOST_CAP = 3.0


def linf_metric(mesh: Mesh, hessian: np.ndarray, elements: float, options: MetricOptions | None = None, *,
                scale: np.ndarray | None = None, normalization_steps: int = NORMALIZATION_STEPS,
                **fields) -> np.ndarray:
    """The metric for `elements` triangles in the norm `MetricOptions.norm`: for L-infinity
    (the default) k|H| where H is definite, sized for the saddle's own triangle where it is
    not (`MetricOptions.sign_aware`); for Lp and H1 k w(x) |H| with the norm's density w
    (`anisoadapt.norms.density`); in every norm with its eigenvalues clamped to
    [1/h_max^2, 1/h_min^2] and the aspect ratio capped (ERRATA item 5), graded, and
    multiplied by `scale`. (The name is from before the other norms.)

    Parameters
    ----------
    mesh : Mesh
        Mesh whose vertices carry the Hessian.
    hessian : (n, 2, 2)
        Hessian of f at the vertices (need not be definite).
    elements : float
        Target number of triangles. k is fixed by the count normalisation of ERRATA
        item 3 applied to the metric actually built (clamps, saddle factors, gradation
        and `scale` included): the predicted count (4/sqrt 3) * integral sqrt(det M) is
        `elements` within 0.1% after at most `normalization_steps` rescalings.
    options : MetricOptions, optional
        Default ``MetricOptions()``; keyword `fields` override its fields
        (``linf_metric(mesh, h, 1000, gradation=None)``).
    scale : (n,) positive, optional
        Per-vertex factor applied after clamping and gradation (the measured-error
        correction of `adapt`).

    Returns
    -------
    metric : (n, 2, 2)
    """
    opts = dataclasses.replace(options or MetricOptions(), **fields)
    n = mesh.n_points
    hessian = _checked_hessian(mesh, hessian)
    if not (np.isfinite(elements) and elements >= 2):
        raise ValueError(f"elements must be >= 2, got {elements}")
    if scale is not None:
        scale = np.asarray(scale, dtype=np.float64)
        if scale.shape != (n,) or not np.all(np.isfinite(scale) & (scale > 0)):
            raise ValueError(f"scale must be ({n},) finite and positive")
    lo, hi = _eigenvalue_bounds(mesh, opts)
    lam, vec = _shaped_eigen(mesh, hessian, opts)
    # The first guess of k uses the aspect-capped eigenvalues: for a rank-one Hessian
    # (a 1D feature) the plain integral of sqrt(l1 l2) is 0 and says nothing.
    small, big = capped_eigenvalues(lam, opts.max_aspect)
    integral = integral_sqrt_det(mesh, np.sqrt(small * big))
    if integral > 0.0:
        k = SQRT3 * elements / (4.0 * integral)
    else:  # f is (nearly) linear or a ridge: start from a uniform size
        k = 1.0
        lam = np.full_like(lam, SQRT3 * elements / (4.0 * float(mesh.areas.sum())))
    raise_along = _boundary_raise(mesh, hessian, opts)
    return _normalised(mesh, lam, vec, k, elements, opts, (lo, hi), raise_along, scale, normalization_steps)


def _normalised(mesh: Mesh, lam, vec, k: float, elements: float, opts: MetricOptions, bounds, raise_along,
                scale, normalization_steps: int) -> np.ndarray:
    """The metric from the shaped eigenvalues (n, 2) and vectors (n, 2, 2), k rescaled until
    its predicted count is `elements` within 0.1% (`linf_metric`)."""
    lo, hi = bounds

    def build(k: float) -> np.ndarray:
        mu = np.clip(k * lam, lo, hi)
        mu = np.stack(capped_eigenvalues(mu, opts.max_aspect), axis=1)
        mu = np.where(lam[:, :1] > lam[:, 1:], mu[:, ::-1], mu)  # back to the vectors' order
        m = from_eigen(mu, vec)
        if raise_along is not None:
            raise_along(m, k)
        m = gradate(mesh, m, opts.gradation) if opts.gradation is not None else m
        return m if scale is None else m * scale[:, None, None]

    metric = build(k)
    for _ in range(normalization_steps):
        count = predicted_triangles(mesh, metric)
        if abs(count / elements - 1.0) < 1e-3:
            break
        k *= elements / count
        metric = build(k)
    return metric


#: The general name: `linf_metric` builds the metric of every norm.
metric_for = linf_metric


def predicted_error(mesh: Mesh, hessian: np.ndarray, elements: float, norm=None,
                    options: MetricOptions | None = None) -> float:
    """The continuous model's global interpolation error in `norm` of a mesh of `elements`
    triangles unit in the norm's metric (docs/norms.md, "The metric for each norm").

    With J_p = integral of s det|H|^(p / (2p + 2)) (s: `anisoadapt.norms.saddle_weight`
    where det H < 0 with `sign_aware`, else 1), D = sqrt(3) N / (4 J_p) and the unit
    triangle's constants e_p (`anisoadapt.norms.unit_error`):

    * inf: gamma(N) = 2 I / (3 sqrt(3) N), I = integral sqrt det|H| (ERRATA item 3);
    * Lp: (integral of c s^-p det|H|^(p / (2p + 2)))^(1/p) e_p / D, c = (e_p,saddle /
      e_p)^p where det H < 0, else 1; (4 e_p / sqrt 3) J_p^((p + 1) / p) / N if s is optimal;
    * h1: (J c' / (3 sqrt(3) N))^(1/2) with J = integral of ((tr|H| / 2)^(1/2) det|H|^(1/4))
      and J c' the same integral with the factor `anisoadapt.norms.SADDLE_H1` where
      det H < 0 (the mean over the rotations of a saddle triangle's error).

    The smaller eigenvalue of |H| is raised to the larger / max_aspect^2 first, as the metric
    caps it (a rank-one Hessian then has a finite error); the h_min, h_max clamps and the
    gradation are not modelled.

    Parameters
    ----------
    mesh : Mesh
    hessian : (n, 2, 2) at the vertices
    elements : float > 0
        The count N.
    norm : inf, p >= 1 or "h1", optional
        Default `options.norm`.
    options : MetricOptions, optional
        Its max_aspect, sign_aware and saddle_transition are used (default ``MetricOptions()``).

    Returns
    -------
    error : float
    """
    opts = options or MetricOptions()
    norm = opts.norm if norm is None else check_norm(norm)
    if not (np.isfinite(elements) and elements > 0):
        raise ValueError(f"elements must be a finite number > 0, got {elements}")
    signed, _ = sym_eigen(_checked_hessian(mesh, hessian))
    lam = np.abs(signed)
    small, big = capped_eigenvalues(lam, opts.max_aspect)
    root = np.sqrt(big * small)  # capped sqrt det
    saddle = (signed[:, 0] < 0.0) & (signed[:, 1] > 0.0)
    if norm == math.inf:
        return 2.0 * integral_sqrt_det(mesh, root) / (3.0 * SQRT3 * elements)
    w = density(lam, norm, opts.max_aspect)
    if integral_sqrt_det(mesh, w * root) == 0.0:
        return 0.0  # f is linear: no error
    if norm == H1:
        j = integral_sqrt_det(mesh, w * root)
        return math.sqrt(j * integral_sqrt_det(mesh, np.where(saddle, SADDLE_H1, 1.0) * w * root)
                         / (3.0 * SQRT3 * elements))
    s = saddle_weight(norm) ** transition_weight(signed, opts.saddle_transition) if opts.sign_aware else 1.0
    c = np.where(saddle, (unit_error(norm, saddle=True) / unit_error(norm)) ** norm, 1.0)
    d = SQRT3 * elements / (4.0 * integral_sqrt_det(mesh, s * w * root))
    return unit_error(norm) / d * integral_sqrt_det(mesh, c * s ** -norm * w * root) ** (1.0 / norm)


def _checked_hessian(mesh: Mesh, hessian) -> np.ndarray:
    n = mesh.n_points
    hessian = np.asarray(hessian, dtype=np.float64)
    if hessian.shape != (n, 2, 2):
        raise ValueError(f"hessian has shape {hessian.shape}, expected ({n}, 2, 2)")
    if not np.all(np.isfinite(hessian)):
        bad = int(np.flatnonzero(~np.isfinite(hessian).all(axis=(1, 2)))[0])
        x, y = mesh.points[bad]
        raise ValueError(f"hessian is not finite at point {bad} ({x:.6g}, {y:.6g})")
    return hessian


def _eigenvalue_bounds(mesh: Mesh, opts: MetricOptions) -> tuple[float, float]:
    """[1/h_max^2, 1/h_min^2]; by default h_max is the domain's diameter and h_min 1e-7 of it."""
    diameter = float(np.linalg.norm(mesh.points.max(axis=0) - mesh.points.min(axis=0)))
    h_max = diameter if opts.h_max is None else float(opts.h_max)
    h_min = 1e-7 * diameter if opts.h_min is None else float(opts.h_min)
    if not (0.0 < h_min < h_max):
        raise ValueError(f"need 0 < h_min < h_max, got h_min={h_min}, h_max={h_max}")
    return 1.0 / h_max**2, 1.0 / h_min**2


def _shaped_eigen(mesh: Mesh, hessian: np.ndarray, opts: MetricOptions):
    """Eigenvalues (n, 2) and vectors (n, 2, 2) of the metric's shape before k: for
    L-infinity those of |H|, times `anisoadapt.saddle.saddle_factors` where H is indefinite
    with `sign_aware` (hyperbolically rotated towards `mesh` with `saddle_boost`); for the
    other norms `_norm_shaped`'s."""
    signed, vec = sym_eigen(hessian)
    lam = np.abs(signed)  # |H|'s eigenvalues, as abs_eigen
    if opts.norm != math.inf:
        return _norm_shaped(mesh, signed, vec, opts)
    if not opts.sign_aware:
        return lam, vec
    factors = saddle_factors(signed, opts.saddle_shape, opts.saddle_base, opts.saddle_transition)
    if not opts.saddle_boost:
        return lam * factors, vec
    weight = transition_weight(signed, opts.saddle_transition)
    implied = implied_metric(mesh.points, mesh.triangles)
    return eigh(boost_to_mesh(signed, vec, factors, implied, weight, BOOST_CAP))


def _norm_shaped(mesh: Mesh, signed: np.ndarray, vec: np.ndarray, opts: MetricOptions):
    """`_shaped_eigen` for Lp and H1: |H|'s eigenvalues times the norm's density
    (`anisoadapt.norms.density`) and, for Lp with `sign_aware`, times
    `anisoadapt.norms.saddle_weight` where H is indefinite (blended in over
    `saddle_transition`, hyperbolically rotated towards `mesh` with `saddle_boost`)."""
    lam = np.abs(signed)
    w = density(lam, opts.norm, opts.max_aspect)
    if opts.norm == H1 or not opts.sign_aware:
        return lam * w[:, None], vec
    blend = transition_weight(signed, opts.saddle_transition)
    w = w * saddle_weight(opts.norm) ** blend
    if not opts.saddle_boost:
        return lam * w[:, None], vec
    implied = implied_metric(mesh.points, mesh.triangles)
    return eigh(boost_to_mesh(signed, vec, np.column_stack([w, w]), implied, blend, BOOST_CAP))


def _boundary_raise(mesh: Mesh, hessian: np.ndarray, opts: MetricOptions):
    """With `boundary_error`: a function m, k -> None raising m in place along straight
    boundary segments, t^T M t >= 3 k |t^T H t| / (2 boundary_error) (a boundary edge at the
    split length sqrt(2) then has a midpoint error |t^T H t| h^2 / 8 of at most
    boundary_error / (6 k), the unit triangle's error times boundary_error: a boundary
    edge has no neighbour across it to share its error with). None without it."""
    if opts.boundary_error is None:
        return None
    seg, tangent = boundary_tangents(mesh)
    if not len(seg):
        return None
    h_tt = np.abs(np.einsum("ni,nij,nj->n", tangent, hessian[seg], tangent))
    if opts.norm != math.inf:  # relative to the local unit triangle, k w(x) |H|
        h_tt = h_tt * density(abs_eigen(hessian[seg])[0], opts.norm, opts.max_aspect)

    def raise_along(m: np.ndarray, k: float) -> None:
        by = np.maximum(0.0, 1.5 * k * h_tt / opts.boundary_error - np.einsum(
            "ni,nij,nj->n", tangent, m[seg], tangent))
        m[seg] += by[:, None, None] * tangent[:, :, None] * tangent[:, None, :]

    return raise_along


def boundary_tangents(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(indices (s,), unit tangents (s, 2)) of the vertices on straight boundary segments
    (`Mesh.boundary_kind` 1; corners excluded), from `_core.boundary_info`: the directions
    along which the remesher slides them."""
    seg = np.flatnonzero(mesh.boundary_kind == 1)
    return seg, mesh.boundary_direction[seg]


def error_correction(
    mesh: Mesh,
    triangle_error: np.ndarray,
    damping: float = 0.5,
    statistic: str = "max",
    bounds: tuple[float, float] = (0.8, 1.4),
) -> np.ndarray:
    """Per-vertex metric factor that moves the size budget to where the measured error is.

    The error of a triangle scales like the square of its size, i.e. like the inverse of
    the metric, so multiplying the metric at a vertex by e_v / e_ref would bring its error
    e_v to the level e_ref. With `damping` d the factor is (e_v / e_ref)^d (d = 1: the full
    step; 0.5: half of it in log, as `adapt` uses between iterations, where the factors
    accumulate), clipped to `bounds`. e_v is the `statistic` ("max" or "mean") of the
    errors of the vertex's triangles, averaged with its neighbours'; e_ref is the
    geometric mean of e_v. The reference level does not matter for the count: pass the
    factor as `linf_metric(..., scale=factor)`, whose normalisation puts the count back on
    target (that is what fixes the equidistributed level).

    Parameters
    ----------
    mesh : Mesh
    triangle_error : (m,) non-negative measured error per triangle
    damping : float in (0, 1]
    statistic : "max" or "mean"
    bounds : (lo, hi) with 0 < lo <= 1 <= hi

    Returns
    -------
    factor : (n,)
    """
    e = np.asarray(triangle_error, dtype=np.float64)
    if e.shape != (mesh.n_triangles,) or not np.all(np.isfinite(e) & (e >= 0.0)):
        raise ValueError(f"triangle_error must be ({mesh.n_triangles},) finite and >= 0")
    if not 0.0 < damping <= 1.0:
        raise ValueError(f"damping must be in (0, 1], got {damping}")
    if statistic not in ("max", "mean"):
        raise ValueError(f"statistic must be 'max' or 'mean', got {statistic!r}")
    lo, hi = bounds
    if not 0.0 < lo <= 1.0 <= hi:
        raise ValueError(f"bounds must satisfy 0 < lo <= 1 <= hi, got {bounds}")
    n = mesh.n_points
    corners = mesh.triangles.ravel()
    per_corner = np.repeat(e, 3)
    if statistic == "max":
        ev = np.zeros(n)
        np.maximum.at(ev, corners, per_corner)
    else:
        ev = np.bincount(corners, per_corner, n) / np.maximum(np.bincount(corners, minlength=n), 1)
    edges = mesh.edges
    deg = np.bincount(edges.ravel(), minlength=n) + 1.0
    ev = (ev + np.bincount(edges[:, 0], ev[edges[:, 1]], n) + np.bincount(edges[:, 1], ev[edges[:, 0]], n)) / deg
    ev = np.maximum(ev, 1e-300)
    ref = np.exp(np.mean(np.log(ev)))
    return np.clip((ev / ref) ** damping, lo, hi)
