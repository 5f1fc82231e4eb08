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

On the meshes the remesher makes, saddle triangles come out with about the error of an
|H|-equilateral triangle at a random rotation, whatever shape is asked for
(``benchmarks/saddle.py`` measures it per triangle): a Riemannian metric fixes a
triangle's size and shape up to a rotation inside the metric, and the remesher picks
that rotation freely. The |H|-equilateral shape is the one whose error varies least with
that rotation and the optimal shape's the most, so no metric does better than |H| (or
its boosts, below) in the worst case and `shape` = 0 is the one to use; the optimal
constant would need the remesher to control orientation. What a metric can do is to
choose, among the boosts (hyperbolic rotations, which preserve q and hence every
triangle's error) of the saddle metric, the one in which the current mesh is already unit
(`boost_to_mesh`): a mesh with well-oriented saddle triangles (e.g. right triangles with a
null diagonal, 0.25) is then kept instead of being remeshed to a random rotation.

Where the Hessian is one saddle over the whole rectangle, with its eigenvectors along the
axes (x^2 - y^2, a x^2 - b y^2 + a linear part), the orientation can be chosen once, at
the start: `coherent_saddle` recognises such a Hessian and `saddle_rows` builds rows of
the optimal triangles (bases along the positive eigenvector) that tile the rectangle;
`adapt` then starts from them and asks for the optimal shape (`shape` = 1), in which
that mesh is unit, so that the remesher keeps it. The rows cannot close the two sides
across them with optimal triangles: a boundary edge one row high has 5/4 of the
interior edges' |v^T H v|, so `saddle_rows` gives those sides vertices of their own,
closer together, and `adapt` raises the metric along the boundary
(`linf_metric(..., boundary_error=BOUNDARY_ERROR)`) so that the remesher keeps them.
"""

from __future__ import annotations

import numpy as np

from anisoadapt.mesh import Mesh, signed_areas
from anisoadapt.tensor import sym_eigen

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
#: `coherent_saddle`: least share of the integral of sqrt|det H| (and of the weight within
#: `COHERENT_ANGLE` of the axis) that must be in saddles, largest angle (radians) between
#: the positive eigenvector and the axis, largest weighted standard deviation of
#: log(lambda_+ / |lambda_-|) and of log sqrt|det H|.
COHERENT_SHARE = 0.95
COHERENT_ANGLE = np.radians(2.0)
COHERENT_SPREAD = 0.05
#: The midpoint error (in units of the unit triangle's error gamma) that a boundary edge may
#: reach at the remesher's split length sqrt(2), for `adapt`'s rows of saddle triangles
#: (`linf_metric`'s `boundary_error`). It takes the sides' edges (`SIDE_EDGE` in the
#: optimal shape's metric) to 1.27 and the bases along the rows to 1.29, both clear of the
#: collapse length 1/sqrt(2) and below the split length: without it the sides' edges,
#: just above 1/sqrt(2), were collapsed in some runs.
BOUNDARY_ERROR = 1.2
#: `saddle_rows`: length (in the optimal shape's metric, where rows are sqrt(3)/2 high) of
#: the boundary edges on the sides across the rows.
SIDE_EDGE = 0.76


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
    return np.exp(transition_weight(lam, transition)[:, None] * log_f)


def transition_weight(eigenvalues: np.ndarray, transition: float = 0.1) -> np.ndarray:
    """Weight (n,) in [0, 1] of the saddle shape: 0 where H is semi-definite, a smoothstep
    in rho = |lambda_min| / |lambda_max| reaching 1 at rho = `transition` (1 everywhere
    in a saddle for `transition` = 0)."""
    lam = np.asarray(eigenvalues, dtype=np.float64)
    a = np.abs(lam)
    big = np.maximum(a[:, 0], a[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(big > 0.0, np.minimum(a[:, 0], a[:, 1]) / big, 0.0)
    if transition > 0.0:
        s = np.clip(rho / transition, 0.0, 1.0)
        w = s * s * (3.0 - 2.0 * s)
    else:
        w = np.ones(len(lam))
    return np.where(_is_saddle(lam), w, 0.0)


def _is_saddle(lam: np.ndarray) -> np.ndarray:
    """(n,) bool: H indefinite, from its ascending eigenvalues (n, 2)."""
    return (lam[:, 0] < 0.0) & (lam[:, 1] > 0.0)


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


def coherent_saddle(hessian: np.ndarray, weights: np.ndarray) -> tuple[int, float] | None:
    """(axis, ratio) if the Hessian is one saddle with its eigenvectors along the axes, else
    None.

    Parameters
    ----------
    hessian : (n, 2, 2)
        Hessian at n points.
    weights : (n,) non-negative
        The points' areas (e.g. lumped vertex areas); the tests weigh each point by its
        area times sqrt|det H|.

    Returns
    -------
    (axis, ratio) or None
        `axis` (0: x, 1: y) is the one along which the positive eigenvector lies and
        `ratio` the weighted geometric mean of lambda_+ / |lambda_-|, when at least
        `COHERENT_SHARE` of the weight is in saddles whose positive eigenvector lies within
        `COHERENT_ANGLE` of that axis, and log(ratio) and log sqrt|det H| each vary by at
        most `COHERENT_SPREAD` (weighted standard deviation) over them: a uniform mesh is
        then within a few percent of equidistributing the error.
    """
    h = np.asarray(hessian, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if h.ndim != 3 or h.shape[1:] != (2, 2) or w.shape != (len(h),):
        raise ValueError(f"need hessian (n, 2, 2) and weights (n,), got {h.shape} and {w.shape}")
    lam, vec = sym_eigen(h)
    w = w * np.sqrt(np.abs(lam[:, 0] * lam[:, 1]))
    total = w.sum()
    if not (np.isfinite(total) and total > 0.0):
        return None
    saddle = _is_saddle(lam)
    positive = vec[:, :, 1]  # eigh: the positive eigenvalue's eigenvector is the second
    best = None
    for axis in (0, 1):
        ok = saddle & (np.abs(positive[:, axis]) >= np.cos(COHERENT_ANGLE))
        share = w[ok].sum() / total
        if share >= COHERENT_SHARE and (best is None or share > best[1]):
            best = (axis, share, ok)
    if best is None:
        return None
    axis, _, ok = best
    log_ratio = np.log(lam[ok, 1] / -lam[ok, 0])
    log_size = 0.5 * np.log(lam[ok, 1] * -lam[ok, 0])
    for v in (log_ratio, log_size):
        mean = np.average(v, weights=w[ok])
        if np.sqrt(np.average((v - mean) ** 2, weights=w[ok])) > COHERENT_SPREAD:
            return None
    return axis, float(np.exp(np.average(log_ratio, weights=w[ok])))


def saddle_rows(x0: float, x1: float, y0: float, y1: float, elements: int, axis: int = 0,
                ratio: float = 1.0):
    """About `elements` triangles on [x0, x1] x [y0, y1], optimal for a saddle whose positive
    eigenvalue, along `axis` (0: x, 1: y), is `ratio` times the other's magnitude.

    Rows of the optimal triangles: bases b along `axis`, every other row shifted by b / 2,
    rows b sqrt(5 ratio) / 2 high (stretched to fit); in the metric of the optimal shape
    (`saddle_factors(shape=1, base="positive")`) they are equilateral. On the two sides
    across the rows a boundary edge one row high would have 5/4 of the interior edges'
    |v^T H v| (and its error), so those sides get their own vertices instead, `SIDE_EDGE`
    metric units apart (|v^T H v| (5/3) SIDE_EDGE^2 = 0.96 of the interior's, and above
    the remesher's collapse length 1/sqrt(2)), joined to the rows' end points by a zipper
    in y (each triangle advances the side or the ends, whichever next vertex is lower), so
    that no edge there spans more than a row. nx and ny are the pair nearest the optimal
    row shape among those within 2% of `elements` (or the nearest count).
    """
    if axis not in (0, 1):
        raise ValueError(f"axis must be 0 or 1, got {axis!r}")
    if not (np.isfinite(ratio) and ratio > 0.0):
        raise ValueError(f"ratio must be a finite number > 0, got {ratio!r}")
    if not (np.isfinite([x0, x1, y0, y1]).all() and x1 > x0 and y1 > y0):
        raise ValueError(f"saddle_rows needs x0 < x1 and y0 < y1, got {x0}, {x1}, {y0}, {y1}")
    if not 2 <= elements <= 100_000_000:
        raise ValueError(f"elements must be in [2, 1e8], got {elements}")
    if axis == 1:  # build along x on the transposed rectangle, then swap x and y back
        m = saddle_rows(y0, y1, x0, x1, elements, 0, ratio)
        return Mesh(m.points[:, ::-1].copy(), m.triangles[:, [0, 2, 1]])
    along, across = x1 - x0, y1 - y0
    height = np.sqrt(5.0 * ratio) / 2.0  # row height over base
    base = np.sqrt(2.0 * along * across / (height * elements))
    # the (nx, ny) nearest the optimal shape among those within 2% of the count (or the
    # nearest count): the loop keeps the count it starts from
    ny0, nx0 = across / (height * base), along / base
    ny, nx = np.meshgrid(np.arange(max(1, int(ny0 * 0.9)), int(ny0 * 1.1) + 2),
                         np.arange(max(2, int(nx0 * 0.9)), max(2, int(nx0 * 1.1)) + 2), indexing="ij")
    off = np.maximum(np.abs(_rows_count(nx, ny) / elements - 1.0), 0.02)
    stretch = np.abs(np.log((across / ny) / (along / nx) / height))
    best = np.lexsort((stretch.ravel(), off.ravel()))[0]
    nx, ny = int(nx.ravel()[best]), int(ny.ravel()[best])
    return _rows_mesh(x0, x1, y0, y1, nx, ny)


def _side_vertices(ny):
    """Edges on each side across `saddle_rows`' ny rows (int or array)."""
    return np.maximum(1, np.ceil(np.asarray(ny) * np.sqrt(3.0) / 2.0 / SIDE_EDGE).astype(np.int64))


def _zipper(a: np.ndarray, key_a: np.ndarray, b: np.ndarray, key_b: np.ndarray) -> np.ndarray:
    """Triangles (unoriented) between two chains of vertex indices `a` and `b` whose keys
    increase along them, from the edge (a[0], b[0]) to (a[-1], b[-1]): each step advances
    the chain whose next vertex has the smaller key."""
    steps_a = np.r_[np.ones(len(a) - 1, dtype=bool), np.zeros(len(b) - 1, dtype=bool)]
    on_a = steps_a[np.argsort(np.r_[key_a[1:], key_b[1:]], kind="stable")]
    i = np.cumsum(on_a) - on_a  # the current vertex of each chain before the step
    k = np.cumsum(~on_a) - ~on_a
    return np.where(on_a[:, None], np.column_stack([a[i], a[np.minimum(i + 1, len(a) - 1)], b[k]]),
                    np.column_stack([a[i], b[np.minimum(k + 1, len(b) - 1)], b[k]]))


def _rows_mesh(x0, x1, y0, y1, nx: int, ny: int):
    """`saddle_rows`' mesh of nx bases per row and ny rows."""
    hx, hy = (x1 - x0) / nx, (y1 - y0) / ny
    ys = y0 + hy * np.arange(ny + 1.0)
    ys[-1] = y1
    inner = [x0 + hx * (np.arange(1.0, nx) if j % 2 == 0 else np.arange(nx) + 0.5) for j in range(ny + 1)]
    sides = _side_vertices(ny)
    side_y = y0 + (y1 - y0) * np.arange(1, sides) / sides
    pts = [np.column_stack([xs, np.full(len(xs), y)]) for xs, y in zip(inner, ys)]
    pts.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
    pts += [np.column_stack([np.full(len(side_y), x), side_y]) for x in (x0, x1)]
    p = np.concatenate(pts)
    first = np.cumsum([0] + [len(xs) for xs in inner])
    corner = first[-1] + np.arange(4)  # (x0, y0), (x1, y0), (x1, y1), (x0, y1)
    left = corner[3] + 1 + np.arange(len(side_y))
    right = corner[3] + 1 + len(side_y) + np.arange(len(side_y))
    tris = []
    for j in range(ny):  # the rows, between the inner points of two lines
        lo, hi = np.arange(first[j], first[j + 1]), np.arange(first[j + 1], first[j + 2])
        tris.append(_zipper(lo, p[lo, 0], hi, p[hi, 0]))
    # the sides: between the side's vertices (corners included) and the lines' end points
    start, stop = first[:-1], first[1:] - 1
    for side, end, bottom, top in ((left, start, corner[0], corner[3]), (right, stop, corner[1], corner[2])):
        chain = np.r_[bottom, side, top]
        tris.append(_zipper(chain, p[chain, 1], end, p[end, 1]))
    t = np.concatenate(tris).astype(np.int64)
    area = signed_areas(p, t)
    t[area < 0] = t[area < 0][:, [0, 2, 1]]
    if not (np.all(area != 0.0) and np.isclose(np.abs(area).sum(), (x1 - x0) * (y1 - y0), rtol=1e-9)):
        raise RuntimeError(f"saddle_rows: the triangles of {nx} x {ny} rows do not tile the rectangle")
    return Mesh(p, t)


def _rows_count(nx, ny):
    """Triangles of `saddle_rows` with nx bases per row and ny rows (ints or arrays):
    2 V - B - 2 for a triangulated convex polygon of V points, B of them on its boundary."""
    nx, ny = np.asarray(nx), np.asarray(ny)
    even, odd = ny // 2 + 1, (ny + 1) // 2  # row lines 0, 2, ... and 1, 3, ...
    line_points = even * (nx - 1) + odd * nx  # points strictly inside the lines
    ends = (nx - 1) + np.where(ny % 2 == 0, nx - 1, nx)  # those of the bottom and top lines
    side = 2 * (_side_vertices(ny) - 1)
    v = line_points + 4 + side
    b = ends + 4 + side
    return 2 * v - b - 2
