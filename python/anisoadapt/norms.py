"""The norms of the interpolation error that a metric can be built for, and their constants.

A norm is ``inf`` (L-infinity, the default), a number p >= 1 (Lp) or ``"h1"`` (the H1
seminorm, the L2 norm of the gradient error). `parse_norm` turns a value or its text into
that form (a float, or the string "h1").

For q = 1/2 x^T H x and a triangle K that is unit (equilateral with unit sides) in the
metric M = k |H| (docs/norms.md, "The metric for each norm"):

* Lp: the mean of |q - Pi q|^p over K is (`unit_error`(p) / k)^p where H is definite
  (whatever K's rotation inside the metric), and (`unit_error`(p, saddle=True) / k)^p on
  average over the rotations where it is indefinite;
* H1: the mean of |grad(q - Pi q)|^2 over K is tr|H| / (24 k) where H is definite (whatever
  the rotation), and twice that on average over the rotations where it is indefinite.

The metric for each norm is k(x) |H| with k(x) = D * `density`(x): the density is the
norm's optimal distribution of the count (1 for L-infinity), D is fixed by the count.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from anisoadapt.tensor import capped_eigenvalues

__all__ = ["H1", "SADDLE_H1", "check_norm", "count_rate", "density", "label", "parse_norm", "saddle_weight",
           "size_error", "unit_error"]

#: The H1 seminorm's name.
H1 = "h1"
#: The mean over rotations of the H1 error of a unit triangle of k|H| where H is indefinite,
#: over the definite one's (tr|H| / (24 k)): exactly 2 (docs/norms.md).
SADDLE_H1 = 2.0
#: Sub-triangles per side, and rotations, of `unit_error`'s quadrature.
_QUADRATURE_SIDE = 96
_ROTATIONS = 24


def parse_norm(value) -> float | str | None:
    """The norm `value` stands for: a float p >= 1 (inf included) for a number or its text
    ("2", "2.5", "inf"), "h1" for "h1" (any case); None for anything else (nan, p < 1,
    another string, a bool)."""
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, str):
        text = value.strip().lower()
        if text == H1:
            return H1
        if text == "linf":
            return math.inf
        try:
            value = float(text)
        except ValueError:
            return None
    if not isinstance(value, (int, float, np.integer, np.floating)):
        return None
    p = float(value)
    return p if p >= 1.0 else None  # nan fails the comparison


def check_norm(norm) -> float | str:
    """`parse_norm`(norm), or ValueError naming the value."""
    parsed = parse_norm(norm)
    if parsed is None:
        raise ValueError(f"norm must be inf, a number p >= 1 or 'h1', got {norm!r}")
    return parsed


@functools.cache
def _unit_points() -> tuple[np.ndarray, np.ndarray]:
    """Quadrature points (m, 2) and equal weights' mean rule on the equilateral triangle of
    unit side centred at 0: centroids of `_QUADRATURE_SIDE`^2 equal sub-triangles."""
    n = _QUADRATURE_SIDE
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up = (i + j < n)
    down = (i + j < n - 1)
    bary = np.concatenate([np.stack([i[up] + 1 / 3, j[up] + 1 / 3], 1),
                           np.stack([i[down] + 2 / 3, j[down] + 2 / 3], 1)]) / n
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3.0) / 2.0]])
    corners -= corners.mean(axis=0)
    pts = corners[0] + bary[:, :1] * (corners[1] - corners[0]) + bary[:, 1:] * (corners[2] - corners[0])
    return pts, corners


@functools.cache
def unit_error(p: float, saddle: bool = False) -> float:
    """(mean over K of |q - Pi q|^p)^(1/p) for K the equilateral triangle of unit side, q =
    (u^2 + w^2) / 2 (definite) or (u^2 - w^2) / 2 rotated by K's rotation (`saddle`; the
    mean over the rotations of the mean of |q - Pi q|^p); the maximum for p = inf.

    Measured by quadrature (centroids of 96^2 sub-triangles, 24 rotations); the exact values
    it reproduces are 1/8 (p = 1) and 1/sqrt(60) (p = 2) definite, 1/sqrt(480) (p = 2)
    saddle, 1/6 (inf) definite (docs/norms.md).
    """
    p = float(p)
    if not p >= 1.0:
        raise ValueError(f"p must be >= 1, got {p}")
    pts, corners = _unit_points()
    angles = np.arange(_ROTATIONS) * (2.0 * np.pi / 3.0 / _ROTATIONS) if saddle else [0.0]
    means = []
    for t in angles:  # rotate q by -t instead of K by t
        c, s = math.cos(t), math.sin(t)
        u = pts[:, 0] * c + pts[:, 1] * s
        w = -pts[:, 0] * s + pts[:, 1] * c
        sign = -1.0 if saddle else 1.0
        q = 0.5 * (u * u + sign * w * w)
        uc = corners[:, 0] * c + corners[:, 1] * s
        wc = -corners[:, 0] * s + corners[:, 1] * c
        qc = 0.5 * (uc * uc + sign * wc * wc)
        # Pi q: the affine function through the corners' values
        coef = np.linalg.solve(np.column_stack([corners, np.ones(3)]), qc)
        e = np.abs(q - pts @ coef[:2] - coef[2])
        means.append(e.max() if math.isinf(p) else np.mean(e**p))
    mean = float(np.mean(means))
    return mean if math.isinf(p) else mean ** (1.0 / p)


def saddle_weight(p: float) -> float:
    """The factor on the Lp metric where H is indefinite (sign-aware sizing):
    (`unit_error`(p, saddle=True) / `unit_error`(p))^(p / (p + 1)), 1/2 for p = 2."""
    return (unit_error(p, saddle=True) / unit_error(p)) ** (p / (p + 1.0))


def density(lam: np.ndarray, norm: float | str, max_aspect: float) -> np.ndarray:
    """The norm's density w of k(x) = D w(x) for the metric k |H|:

    * inf: 1;
    * Lp: det|H|^(-1 / (2p + 2));
    * h1: (tr|H| / (2 sqrt det|H|))^(1/2) (1 for an isotropic H);

    computed with the smaller eigenvalue raised to the larger / max_aspect^2 (as the metric
    caps them, so that a rank-one Hessian has a finite density); 1 where |H| = 0.

    Parameters
    ----------
    lam : (n, 2) non-negative
        Eigenvalues of |H|, in any order.
    norm : inf, p >= 1 or "h1"
    max_aspect : float >= 1 (inf: no cap)

    Returns
    -------
    w : (n,) positive
    """
    norm = check_norm(norm)
    if norm == math.inf:
        return np.ones(len(lam))
    small, big = capped_eigenvalues(lam, max_aspect)
    det = big * small
    ok = det > 0.0
    safe = np.where(ok, det, 1.0)
    if norm == H1:
        w = np.sqrt((big + small) / (2.0 * np.sqrt(safe)))
    else:
        w = safe ** (-1.0 / (2.0 * norm + 2.0))
    return np.where(ok, w, 1.0)


def size_error(per_triangle: np.ndarray, norm: float | str) -> np.ndarray:
    """(m,) per-triangle error on the scale of the L-infinity one (proportional to the
    triangle's size squared, so to the inverse of the metric) from the contributions that
    `anisoadapt.interpolation_error` returns for `norm`: ∫_K |e|^p ~ h^(2p + 2) for Lp,
    ∫_K |grad e|^2 ~ h^4 for H1; the maximum itself for L-infinity. The measured-error
    correction of the metric equalises it."""
    if norm == math.inf:
        return per_triangle
    power = 0.5 if norm == H1 else 1.0 / (norm + 1.0)
    return np.asarray(per_triangle, dtype=np.float64) ** power


def count_rate(norm: float | str) -> float:
    """a in error ~ N^-a of an optimal mesh: 1 for L-infinity and Lp, 1/2 for H1."""
    return 0.5 if norm == H1 else 1.0


def label(norm: float | str) -> str:
    """"L-inf", "L2", "L2.5", "H1": the norm's name in messages and tables."""
    if norm == H1:
        return "H1"
    return "L-inf" if norm == math.inf else f"L{norm:g}"
