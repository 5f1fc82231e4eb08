"""The L-infinity optimal triangle where the Hessian is indefinite (a saddle).

For q = 1/2 x^T H x the least max |q - Pi_h q| per unit area is

* (2 / (3 sqrt 3)) sqrt|det H| ~ 0.3849 sqrt|det H| for H definite (equilateral in |H|,
  ERRATA item 3), and
* (1 / (2 sqrt 5)) sqrt|det H| ~ 0.2236 sqrt|det H| for H indefinite: 0.581 times less.

In the coordinates (u, w) = |H|^(1/2) x along H's eigenvectors, q = (u^2 - w^2) / 2. The
optimal saddle triangles have three edges with the same |v^T H v| = (4 / sqrt 5) * area
(two of one sign, one of the other) and their maximum error on the edges (the midpoints).
Hyperbolic rotations (which preserve q) map them onto each other; the best-shaped member
of the family (closest to equilateral in |H|: smallest trace of its unit metric for a given
determinant) is the isosceles triangle with its base along one eigenvector and apex angle
48.19 degrees. The metric that makes it equilateral with error gamma is

    M = (1 / (6 gamma)) * R diag(3/4 |lambda_b|, 9/20 |lambda_o|) R^T,

with lambda_b the eigenvalue along the base and lambda_o the other one: the |H| metric
M = |H| / (6 gamma) with the eigenvalues multiplied by `BASE_FACTOR` = 3/4 and
`OTHER_FACTOR` = 9/20, so sqrt(det M) is 0.581 times the |H| metric's (the count
normalisation of ERRATA item 3 with I replaced by I_+ + 0.581 I_-).

Unlike the definite case, the error of an M-equilateral saddle triangle depends on its
rotation inside the metric: equilateral triangles of M rotated by 30 degrees (in the
metric) from the optimal one have error per area 0.3727 sqrt|det H|. The most
rotation-robust shape is equilateral in |H| (error per area between 0.2713 and
1 / (2 sqrt 3) = 0.2887 whatever the rotation), i.e. the |H| metric with both eigenvalues
multiplied by 3/4 (`ROBUST_FACTOR`). `saddle_factors` interpolates between the two
with `shape` in [0, 1] (0: robust, 1: optimal).

All constants are checked numerically in ``tests/test_saddle.py`` (lattice-sampled error,
optimisation over triangle shapes) and by ``benchmarks/saddle.py``.
"""

from __future__ import annotations

import numpy as np

#: Least error per area and sqrt|det H| of q = x^T H x / 2, H definite (ERRATA item 3).
DEFINITE_CONSTANT = 2.0 / (3.0 * np.sqrt(3.0))
#: Least error per area and sqrt|det H| of q = x^T H x / 2, H indefinite.
SADDLE_CONSTANT = 1.0 / (2.0 * np.sqrt(5.0))
#: Ratio of the two: sqrt(det M) of the saddle metric over the |H| metric's (0.581).
SADDLE_DENSITY = SADDLE_CONSTANT / DEFINITE_CONSTANT
#: Factor on the |H| eigenvalue along the optimal saddle triangle's base.
BASE_FACTOR = 0.75
#: Factor on the other |H| eigenvalue (BASE_FACTOR * OTHER_FACTOR = SADDLE_DENSITY**2).
OTHER_FACTOR = 0.45
#: Factor on both |H| eigenvalues for the rotation-robust saddle shape (equilateral in |H|).
ROBUST_FACTOR = 0.75
#: Relative margin by which the negative eigenvalue must dominate to carry the base.
TIE = 1e-6


def optimal_triangle() -> np.ndarray:
    """Vertices (3, 2) of the best-shaped optimal triangle of q = (x^2 - y^2) / 2 with
    unit area (base along x, apex on the y axis, counter-clockwise)."""
    # Base b along x, height t: edges (b, 0) and (b/2, t); |v^T H v| equal and of opposite
    # sign: b^2 = t^2 - b^2 / 4, so t = b sqrt(5) / 2 and area = b t / 2 = 1.
    b = np.sqrt(4.0 / np.sqrt(5.0))
    t = b * np.sqrt(5.0) / 2.0
    return np.array([[-b / 2, 0.0], [b / 2, 0.0], [0.0, t]])


def saddle_factors(
    eigenvalues: np.ndarray,
    shape: float = 1.0,
    base: str = "dominant",
    transition: float = 0.1,
) -> np.ndarray:
    """Factors (n, 2) for the |H| eigenvalues that turn the |H| metric into the
    sign-aware one.

    Parameters
    ----------
    eigenvalues : (n, 2)
        Signed eigenvalues of H, ascending (as `numpy.linalg.eigh` returns them).
    shape : float in [0, 1]
        0: the rotation-robust saddle shape (both factors `ROBUST_FACTOR`); 1: the optimal
        triangle (`BASE_FACTOR`, `OTHER_FACTOR`); in between, a geometric interpolation
        of the factor on the non-base eigenvalue.
    base : "dominant" or "positive"
        Which eigenvector the optimal triangle's base follows: the one of the eigenvalue
        largest in magnitude (the metric is then continuous across det H = 0 except for
        the factor 3/4, but switches orientation where |lambda_1| = |lambda_2|), or the
        one of the positive eigenvalue (no switch inside a saddle region).
    transition : float in [0, 1)
        Width of the blend at the sign change: with rho = |lambda_min| / |lambda_max| of
        a saddle, the factors go from 1 (rho = 0) to the saddle's (rho >= transition)
        by a smoothstep in rho (log-interpolated). 0: a jump at det H = 0.

    Returns
    -------
    factors : (n, 2)
        Per eigenvalue (same order as `eigenvalues`); 1 where H is semi-definite.
    """
    lam = np.asarray(eigenvalues, dtype=np.float64)
    if lam.ndim != 2 or lam.shape[1] != 2:
        raise ValueError(f"eigenvalues have shape {lam.shape}, expected (n, 2)")
    if not 0.0 <= shape <= 1.0:
        raise ValueError(f"shape must be in [0, 1], got {shape}")
    if base not in ("dominant", "positive"):
        raise ValueError(f"base must be 'dominant' or 'positive', got {base!r}")
    if not 0.0 <= transition < 1.0:
        raise ValueError(f"transition must be in [0, 1), got {transition}")
    a = np.abs(lam)
    saddle = (lam[:, 0] < 0.0) & (lam[:, 1] > 0.0)
    big = np.maximum(a[:, 0], a[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(big > 0.0, np.minimum(a[:, 0], a[:, 1]) / big, 0.0)
    if base == "dominant":
        # near-ties (|lambda_1| = |lambda_2| up to TIE, e.g. x^2 - y^2) go to the
        # positive eigenvalue, so that round-off does not pick the orientation
        base_col = np.where(a[:, 0] > (1.0 + TIE) * a[:, 1], 0, 1)
    else:
        base_col = np.ones(len(lam), dtype=int)  # eigh: the positive one is second
    other = ROBUST_FACTOR ** (1.0 - shape) * OTHER_FACTOR**shape
    log_f = np.zeros_like(a)
    rows = np.arange(len(lam))
    log_f[rows, base_col] = np.log(BASE_FACTOR)
    log_f[rows, 1 - base_col] = np.log(other)
    if transition > 0.0:
        s = np.clip(rho / transition, 0.0, 1.0)
        w = s * s * (3.0 - 2.0 * s)
    else:
        w = np.ones(len(lam))
    w = np.where(saddle, w, 0.0)
    return np.exp(w[:, None] * log_f)
