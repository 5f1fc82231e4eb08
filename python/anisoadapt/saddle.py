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

Measured on the meshes the remesher actually makes (``benchmarks/saddle.py``, error per
area over sqrt|det H| of each triangle in det H < 0): about 0.276 (0.72 of the definite
constant) whatever the shape asked for. A Riemannian metric fixes a triangle's size and
shape up to a rotation inside the metric, and the remesher picks that rotation freely:
an |H|-equilateral triangle has 0.25 to 0.2887 depending on it (mean 0.2755), the
optimal shape's metric 0.2236 to 0.3727 (mean 0.321). No metric does better than |H|
(or its boosts, below) in the worst case, so `shape` = 0 is the one to use; the optimal
0.2236 would need the remesher to control orientation. What a metric can do is to
choose, among the boosts (hyperbolic rotations, which preserve q and hence every
triangle's error) of the saddle metric, the one in which the current mesh is already unit
(`boost_to_mesh`): a mesh with well-oriented saddle triangles (e.g. right triangles with a
null diagonal, 0.25) is then kept instead of being remeshed to a random rotation.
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


def transition_weight(eigenvalues: np.ndarray, transition: float = 0.1) -> np.ndarray:
    """Weight (n,) in [0, 1] of the saddle shape: 0 where H is semi-definite, a smoothstep
    in rho = |lambda_min| / |lambda_max| reaching 1 at rho = `transition` (1 everywhere
    in a saddle for `transition` = 0)."""
    lam = np.asarray(eigenvalues, dtype=np.float64)
    a = np.abs(lam)
    saddle = (lam[:, 0] < 0.0) & (lam[:, 1] > 0.0)
    big = np.maximum(a[:, 0], a[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(big > 0.0, np.minimum(a[:, 0], a[:, 1]) / big, 0.0)
    if transition > 0.0:
        s = np.clip(rho / transition, 0.0, 1.0)
        w = s * s * (3.0 - 2.0 * s)
    else:
        w = np.ones(len(lam))
    return np.where(saddle, w, 0.0)


def implied_metric(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per-vertex metric (n, 2, 2) in which the mesh is unit: the mean over the incident
    triangles of M_K, the metric in which triangle K is equilateral with unit sides
    (e^T M_K e = 1 for its three edges; the paper's M_K)."""
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    e = np.stack([p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 1]], p[t[:, 0]] - p[t[:, 2]]], axis=1)
    a = np.stack([e[..., 0] ** 2, 2.0 * e[..., 0] * e[..., 1], e[..., 1] ** 2], axis=2)  # (m, 3, 3)
    abc = np.linalg.solve(a, np.ones((len(t), 3, 1)))[..., 0]
    n = len(p)
    out = np.zeros((n, 3))
    for j in range(3):
        np.add.at(out, t[:, j], abc)
    out /= np.maximum(np.bincount(t.ravel(), minlength=n), 1)[:, None]
    m = np.empty((n, 2, 2))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = out[:, 0], out[:, 1], out[:, 1], out[:, 2]
    return m


#: Light-cone frame of q = (z_0^2 - z_1^2) / 2: s = (z_0 + z_1) / sqrt 2, t = (z_0 - z_1) / sqrt 2.
_LIGHT_CONE = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)


def boost_to_mesh(
    signed: np.ndarray,
    vectors: np.ndarray,
    factors: np.ndarray,
    implied: np.ndarray,
    weight: np.ndarray,
    cap: float = 3.0,
) -> np.ndarray:
    """Unscaled metric R diag(factors |lambda|) R^T hyperbolically rotated towards the mesh.

    In a saddle the hyperbolic rotations (boosts) that preserve H map triangles onto
    triangles of the same error, so a whole family of metrics is equally good; this picks,
    at each vertex, the member closest to `implied` (the metric in which the current mesh
    is unit), so that the remesher keeps a mesh it has no reason to change. In the
    coordinates z = |Lambda|^(1/2) R^T x (where H = diag(-1, 1) up to order) a boost is
    diag(kappa, 1/kappa) in the light-cone frame (s, t); kappa^2 is the one that matches
    the ratio of the implied metric's s and t entries, capped to [1/cap, cap] and faded
    by `weight` (0: no boost; the `transition_weight`).

    Parameters
    ----------
    signed : (n, 2) ascending signed eigenvalues of H; vectors : (n, 2, 2) its eigenvectors
        (columns); factors : (n, 2) factors on |lambda| (`saddle_factors`); implied :
        (n, 2, 2) SPD; weight : (n,) in [0, 1]; cap : float >= 1.

    Returns
    -------
    metric : (n, 2, 2), with the same determinant as R diag(factors |lambda|) R^T.
    """
    if not cap >= 1.0:
        raise ValueError(f"cap must be >= 1, got {cap}")
    a = np.abs(np.asarray(signed, dtype=np.float64))
    mu = factors * a
    base = np.einsum("nij,nj,nkj->nik", vectors, mu, vectors)
    sel = (weight > 0.0) & (a > 0.0).all(axis=1)
    if not sel.any():
        return base
    v, root = vectors[sel], np.sqrt(a[sel])
    # J = diag(sqrt|lambda|) R^T maps x to z; Q = P J maps x to the light-cone frame.
    j = root[:, :, None] * np.swapaxes(v, 1, 2)
    q = np.einsum("ij,njk->nik", _LIGHT_CONE, j)
    qi = np.linalg.inv(q)
    n_st = np.einsum("nji,njk,nkl->nil", qi, implied[sel], qi)  # Q^-T N Q^-1
    x_st = np.einsum("nji,njk,nkl->nil", qi, base[sel], qi)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_k2 = 0.5 * np.log((x_st[:, 0, 0] * n_st[:, 1, 1]) / (x_st[:, 1, 1] * n_st[:, 0, 0]))
    log_k2 = np.where(np.isfinite(log_k2), log_k2, 0.0)
    log_k2 = np.clip(log_k2, -np.log(cap), np.log(cap)) * weight[sel]
    kappa = np.exp(0.5 * log_k2)
    d = np.zeros((len(kappa), 2, 2))
    d[:, 0, 0], d[:, 1, 1] = 1.0 / kappa, kappa
    x_new = d @ x_st @ d
    out = base.copy()
    out[sel] = np.einsum("nji,njk,nkl->nil", q, x_new, q)  # Q^T X Q
    out[sel] = 0.5 * (out[sel] + np.swapaxes(out[sel], 1, 2))
    return out
