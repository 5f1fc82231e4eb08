"""Recovery of nodal Hessians from piecewise-linear (P1) nodal values.

Meshes are plain numpy arrays:

* ``points``    -- ``(n, 2)`` float64 vertex coordinates,
* ``triangles`` -- ``(m, 3)`` int64 vertex indices (counter-clockwise),
* ``values``    -- ``(n,)`` float64 nodal values of the function ``f``.

Every recovery function returns an ``(n, 2, 2)`` float64 array of symmetric
matrices, one per vertex.

Two recoveries are provided:

``"lsq"`` (:func:`recover_hessian_lsq`)
    The two-step weighted least-squares recovery of the reference paper: a
    gradient is fitted on the 1-ring with weights ``|dx|**-1.5``, then the
    three Hessian entries are fitted to the remainder ``df - g.dx``.  On
    centrally symmetric stencils (interior nodes of structured meshes) it is
    exact for quadratics and converges.  At boundary nodes the gradient is
    one-sided and only first-order accurate, so the boundary Hessian has an
    ``O(1)`` error that does not vanish under refinement.

``"quadratic"`` (:func:`recover_hessian_quadratic`, the default)
    A simultaneous weighted least-squares fit of a full quadratic
    (gradient + Hessian, 5 unknowns) over the 2-ring (3-ring where the 2-ring
    is too small or ill-conditioned).  It is exact for quadratics at every
    node of any mesh, and converges (at least ``O(h)``) at boundary nodes too.

The quadratic fit runs in the C++ core (``_core.recover_hessian_quadratic``,
``cpp/src/recovery.cpp``), one vertex at a time; its vectorised numpy version,
``_recover_hessian_quadratic_numpy``, is kept as the tests' reference.  The
two-step recovery is vectorised numpy: normal equations are accumulated over
directed vertex pairs with :func:`numpy.bincount` and solved as batched small
dense systems.  In both, rank-deficient stencils fall back to a wider ring;
whatever remains rank-deficient (e.g. meshes with only a couple of triangles)
is solved with a tiny Tikhonov term relative to the largest eigenvalue, so the
result is always finite.
"""

from __future__ import annotations

import operator

import numpy as np
import scipy.sparse as sp

from anisoadapt import _core

__all__ = [
    "METHODS",
    "recover_hessian",
    "recover_hessian_lsq",
    "recover_hessian_quadratic",
    "vertex_adjacency",
]

#: Names accepted by :func:`recover_hessian`.
METHODS = ("quadratic", "lsq")

# These constants are repeated in cpp/src/recovery.cpp.
# A local system whose normal matrix has lambda_min <= _RCOND_FALLBACK * lambda_max
# (in locally scaled coordinates) is treated as rank-deficient and recomputed
# on a wider ring.
_RCOND_FALLBACK = 1e-8
# Tikhonov term (relative to lambda_max) added to systems that are still
# rank-deficient after the fallback, so that the solve is always well defined.
_RCOND_REG = 1e-10
# The quadratic fit widens the 2-ring stencil to the 3-ring below this size.
_MIN_QUADRATIC_STENCIL = 8


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------


def _check_n_points(n_points):
    try:
        n = operator.index(n_points)
    except TypeError:
        raise ValueError(f"n_points must be an integer, got {n_points!r}") from None
    if n < 0:
        raise ValueError(f"n_points must be non-negative, got {n}")
    return n


def _check_triangles(triangles, n_points):
    tri = np.asarray(triangles)
    if tri.ndim != 2 or tri.shape[1] != 3:
        raise ValueError(f"triangles has shape {tri.shape}, expected (m, 3)")
    if tri.size and not np.issubdtype(tri.dtype, np.integer):
        raise ValueError(f"triangles must have an integer dtype, got {tri.dtype}")
    tri = tri.astype(np.int64, copy=False)
    if tri.size and (tri.min() < 0 or tri.max() >= n_points):
        raise ValueError(
            f"triangles contains vertex indices in [{tri.min()}, {tri.max()}], "
            f"expected indices in [0, {n_points - 1}]"
        )
    return tri


def _validate(points, triangles, values):
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points has shape {pts.shape}, expected (n, 2)")
    n = pts.shape[0]
    if not np.all(np.isfinite(pts)):
        raise ValueError("points contains non-finite (NaN or inf) coordinates")
    tri = _check_triangles(triangles, n)
    f = np.asarray(values, dtype=np.float64)
    if f.shape != (n,):
        raise ValueError(f"values has shape {f.shape}, expected ({n},)")
    if not np.all(np.isfinite(f)):
        raise ValueError("values contains non-finite (NaN or inf) entries")
    return pts, tri, f


# ---------------------------------------------------------------------------
# graph helpers
# ---------------------------------------------------------------------------


def vertex_adjacency(triangles, n_points):
    """Vertex adjacency matrix of a triangle mesh.

    Parameters
    ----------
    triangles : array_like, shape (m, 3)
        Integer vertex indices of the triangles.
    n_points : int
        Number of vertices ``n``; all indices must lie in ``[0, n)``.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n, n), dtype bool
        Symmetric adjacency of the edge graph: entry ``(i, j)`` is ``True``
        iff ``i != j`` share a triangle edge.  The diagonal is empty, indices
        are sorted and there are no duplicate entries.

    Raises
    ------
    ValueError
        If ``triangles`` is not an ``(m, 3)`` integer array with indices in
        range, or ``n_points`` is not a non-negative integer.
    """
    n = _check_n_points(n_points)
    tri = _check_triangles(triangles, n)
    a = tri.ravel()
    b = tri[:, [1, 2, 0]].ravel()
    rows = np.concatenate([a, b])
    cols = np.concatenate([b, a])
    keep = rows != cols  # degenerate triangles must not create self-loops
    adj = sp.coo_matrix(
        (np.ones(int(keep.sum()), dtype=np.int32), (rows[keep], cols[keep])), shape=(n, n)
    ).tocsr()  # sums duplicate entries
    adj.sum_duplicates()  # also sorts the column indices
    adj.data = np.ones(adj.data.size, dtype=bool)
    return adj


def _ring_pairs(adj, nodes, k):
    """Directed pairs ``(r, j)``: ``j`` in the k-ring of ``nodes[r]``, ``j != nodes[r]``.

    Parameters
    ----------
    adj : scipy.sparse.csr_matrix, shape (n, n)
        Vertex adjacency.
    nodes : ndarray, shape (s,)
        Centre vertices.
    k : int
        Ring depth (1 = edge neighbours).

    Returns
    -------
    rows : ndarray, shape (p,)
        Local indices into ``nodes``.
    cols : ndarray, shape (p,)
        Neighbour vertex indices.
    """
    af = adj.astype(np.float64)
    ring = af[nodes]
    for _ in range(k - 1):
        ring = ring + ring @ af
    ring = ring.tocoo()
    rows = ring.row.astype(np.int64)
    cols = ring.col.astype(np.int64)
    keep = (ring.data != 0) & (cols != nodes[rows])
    return rows[keep], cols[keep]


def _local_length(points, adj):
    """Mean 1-ring edge length per vertex, shape (n,); 1.0 where undefined."""
    n = adj.shape[0]
    rows = np.repeat(np.arange(n), np.diff(adj.indptr))
    lengths = np.linalg.norm(points[adj.indices] - points[rows], axis=1)
    total = np.bincount(rows, weights=lengths, minlength=n)
    deg = np.bincount(rows, minlength=n)
    h = np.ones(n)
    np.divide(total, deg, out=h, where=deg > 0)
    h[~(h > 0)] = 1.0  # isolated vertices or all neighbours coincident
    return h


# ---------------------------------------------------------------------------
# batched least squares
# ---------------------------------------------------------------------------


def _normal_equations(rows, design, weights, rhs, n_rows):
    """Accumulate weighted normal equations per row group.

    Parameters
    ----------
    rows : ndarray, shape (p,)
        Group (system) index of every observation.
    design : ndarray, shape (p, d)
        Design-matrix rows.
    weights : ndarray, shape (p,)
        Observation weights (already squared).
    rhs : ndarray, shape (p,)
        Observed values.
    n_rows : int
        Number of systems ``s``.

    Returns
    -------
    mat : ndarray, shape (s, d, d)
        ``sum w a a^T`` per system.
    vec : ndarray, shape (s, d)
        ``sum w a rhs`` per system.
    """
    d = design.shape[1]
    mat = np.empty((n_rows, d, d))
    vec = np.empty((n_rows, d))
    for a in range(d):
        wa = weights * design[:, a]
        vec[:, a] = np.bincount(rows, weights=wa * rhs, minlength=n_rows)
        for b in range(a, d):
            col = np.bincount(rows, weights=wa * design[:, b], minlength=n_rows)
            mat[:, a, b] = col
            mat[:, b, a] = col
    return mat, vec


def _solve_spd(mat, vec):
    """Solve a batch of symmetric positive semi-definite systems.

    Parameters
    ----------
    mat : ndarray, shape (s, d, d)
    vec : ndarray, shape (s, d)

    Returns
    -------
    x : ndarray, shape (s, d)
        Solutions; rank-deficient systems get a Tikhonov term
        ``_RCOND_REG * lambda_max`` (or 1 if the matrix is zero).
    ill : ndarray of bool, shape (s,)
        Systems with ``lambda_min <= _RCOND_FALLBACK * lambda_max``.
    """
    if mat.shape[0] == 0:
        return np.zeros(vec.shape), np.zeros(0, dtype=bool)
    lam = np.linalg.eigvalsh(mat)
    lmin, lmax = lam[:, 0], lam[:, -1]
    ill = ~(lmin > _RCOND_FALLBACK * lmax)
    if np.any(ill):
        reg = np.where(lmax[ill] > 0, _RCOND_REG * lmax[ill], 1.0)
        mat = mat.copy()
        mat[ill] += reg[:, None, None] * np.eye(mat.shape[1])
    x = np.linalg.solve(mat, vec[..., None])[..., 0]
    return x, ill


def _scaled_offsets(points, values, h, nodes, rows, cols):
    """Offsets ``(x_j - x_i) / h_i`` (shape (p, 2)) and ``f_j - f_i`` (shape (p,))."""
    centre = nodes[rows]
    dx = (points[cols] - points[centre]) / h[centre, None]
    df = values[cols] - values[centre]
    return dx, df


def _to_hessian(hxx, hxy, hyy, h):
    """Assemble (n, 2, 2) Hessians from entries in scaled coordinates."""
    s = 1.0 / (h * h)
    out = np.empty((h.size, 2, 2))
    out[:, 0, 0] = hxx * s
    out[:, 0, 1] = out[:, 1, 0] = hxy * s
    out[:, 1, 1] = hyy * s
    return out


def _quadratic_design(dx):
    """Columns ``(dx^2/2, dx dy, dy^2/2)``, shape (p, 3)."""
    return np.column_stack((0.5 * dx[:, 0] ** 2, dx[:, 0] * dx[:, 1], 0.5 * dx[:, 1] ** 2))


def _lsq_two_step(points, values, h, nodes, rows, cols):
    """Paper's two-step recovery on a given stencil (scaled coordinates).

    Returns the scaled Hessian entries, shape (s, 3), and an ill-conditioning
    flag per node, shape (s,).
    """
    s = nodes.size
    dx, df = _scaled_offsets(points, values, h, nodes, rows, cols)
    d2 = np.einsum("ij,ij->i", dx, dx)
    # w_k^2 = |dx_k|^-3 (scale-invariant up to a per-node factor)
    w2 = np.zeros_like(d2)
    pos = d2 > 0
    w2[pos] = d2[pos] ** -1.5
    mat, vec = _normal_equations(rows, dx, w2, df, s)
    grad, ill_g = _solve_spd(mat, vec)
    resid = df - np.einsum("ij,ij->i", grad[rows], dx)
    mat, vec = _normal_equations(rows, _quadratic_design(dx), np.ones_like(d2), resid, s)
    hs, ill_h = _solve_spd(mat, vec)
    return hs, ill_g | ill_h


def _quadratic_fit(points, values, h, nodes, rows, cols):
    """Full quadratic fit on a given stencil (scaled coordinates).

    Returns the scaled Hessian entries, shape (s, 3), an ill-conditioning
    flag, shape (s,), and the stencil size, shape (s,).
    """
    s = nodes.size
    dx, df = _scaled_offsets(points, values, h, nodes, rows, cols)
    d2 = np.einsum("ij,ij->i", dx, dx)
    design = np.column_stack((dx, _quadratic_design(dx)))
    mat, vec = _normal_equations(rows, design, 1.0 / (1.0 + d2), df, s)
    x, ill = _solve_spd(mat, vec)
    count = np.bincount(rows[d2 > 0], minlength=s)
    return x[:, 2:], ill, count


# ---------------------------------------------------------------------------
# public recoveries
# ---------------------------------------------------------------------------


def recover_hessian_lsq(points, triangles, values):
    """Two-step weighted least-squares Hessian recovery (reference paper).

    At every vertex ``i`` with 1-ring neighbours ``k`` (``dx_k = x_k - x_i``,
    ``df_k = f_k - f_i``):

    1. the gradient ``g_i`` minimises ``sum_k w_k^2 (g . dx_k - df_k)^2`` with
       ``w_k = |dx_k|^(-3/2)``;
    2. ``(hxx, hxy, hyy)`` minimise
       ``sum_k (hxx dx^2/2 + hxy dx dy + hyy dy^2/2 - (df_k - g_i . dx_k))^2``.

    Vertices with fewer than 3 neighbours or a rank-deficient 1-ring system
    (e.g. corners of coarse meshes) use the 2-ring for both steps.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Vertex coordinates.
    triangles : array_like, shape (m, 3)
        Integer vertex indices of the (CCW) triangles.
    values : array_like, shape (n,)
        Nodal values.

    Returns
    -------
    ndarray, shape (n, 2, 2)
        Symmetric recovered Hessians (always finite).

    Raises
    ------
    ValueError
        On malformed shapes, out-of-range indices or non-finite input.

    Notes
    -----
    Exact for quadratic ``f`` on centrally symmetric stencils (interior
    vertices of structured meshes), ``O(h)`` accurate there for smooth ``f``.
    At boundary vertices the one-sided gradient makes the Hessian error
    ``O(1)``.
    """
    pts, tri, f = _validate(points, triangles, values)
    n = pts.shape[0]
    adj = vertex_adjacency(tri, n)
    h = _local_length(pts, adj)
    nodes = np.arange(n)
    hs, ill = _lsq_two_step(pts, f, h, nodes, *_ring_pairs(adj, nodes, 1))
    redo = ill | (np.diff(adj.indptr) < 3)
    if np.any(redo):
        sub = nodes[redo]
        hs[redo], _ = _lsq_two_step(pts, f, h, sub, *_ring_pairs(adj, sub, 2))
    return _to_hessian(hs[:, 0], hs[:, 1], hs[:, 2], h)


def recover_hessian_quadratic(points, triangles, values, threads: int = 1):
    """Hessian recovery by a local weighted least-squares quadratic fit.

    At every vertex ``i`` the five unknowns ``(g, H)`` minimise
    ``sum_k w_k (g . dx_k + dx_k^T H dx_k / 2 - df_k)^2`` over the 2-ring
    neighbours ``k``, with ``w_k = 1 / (1 + |dx_k|^2 / h_i^2)`` and ``h_i`` the
    mean 1-ring edge length (coordinates are scaled by ``h_i`` for
    conditioning).  Where the 2-ring has fewer than 8 vertices (at nonzero
    distance) or its system is ill-conditioned (corners, coarse meshes) the
    3-ring is used; a system still rank-deficient there gets a tiny Tikhonov
    term.  Computed by the C++ core without the GIL, the vertices spread over
    `threads` threads (0: every core; the same result on any count).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Vertex coordinates.
    triangles : array_like, shape (m, 3)
        Integer vertex indices of the (CCW) triangles.
    values : array_like, shape (n,)
        Nodal values.

    Returns
    -------
    ndarray, shape (n, 2, 2)
        Symmetric recovered Hessians (always finite).

    Raises
    ------
    ValueError
        On malformed shapes, out-of-range indices or non-finite input.

    Notes
    -----
    Exact for quadratic ``f`` at every vertex of every mesh whose stencils are
    unisolvent; for smooth ``f`` the error is ``O(h)`` at all vertices,
    boundary included (``O(h^2)`` at interior vertices of symmetric stencils).
    """
    pts, tri, f = _validate(points, triangles, values)
    return _core.recover_hessian_quadratic(pts, tri, f, threads)


def _recover_hessian_quadratic_numpy(points, triangles, values):
    """Vectorised numpy version of :func:`recover_hessian_quadratic`.

    The reference the tests compare the C++ core with: same arguments, results
    (to rounding, amplified by the condition number of each local system) and
    errors; much slower on large meshes (one numpy pass per ring and fallback).
    """
    pts, tri, f = _validate(points, triangles, values)
    n = pts.shape[0]
    adj = vertex_adjacency(tri, n)
    h = _local_length(pts, adj)
    nodes = np.arange(n)
    hs, ill, count = _quadratic_fit(pts, f, h, nodes, *_ring_pairs(adj, nodes, 2))
    redo = ill | (count < _MIN_QUADRATIC_STENCIL)
    if np.any(redo):
        sub = nodes[redo]
        hs[redo], _, _ = _quadratic_fit(pts, f, h, sub, *_ring_pairs(adj, sub, 3))
    return _to_hessian(hs[:, 0], hs[:, 1], hs[:, 2], h)


_DISPATCH = {
    "quadratic": recover_hessian_quadratic,
    "lsq": recover_hessian_lsq,
}


def recover_hessian(points, triangles, values, method="quadratic", threads: int = 1):
    """Recover nodal Hessians of a P1 field.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Vertex coordinates.
    triangles : array_like, shape (m, 3)
        Integer vertex indices of the (CCW) triangles.
    values : array_like, shape (n,)
        Nodal values.
    method : {"quadratic", "lsq"}, optional
        ``"quadratic"`` (default): :func:`recover_hessian_quadratic`, accurate
        up to the boundary.  ``"lsq"``: the paper's two-step weighted least
        squares, :func:`recover_hessian_lsq`.
    threads : int, optional
        ``"quadratic"`` only: threads of the fits (0: every core); same result.

    Returns
    -------
    ndarray, shape (n, 2, 2)
        Symmetric recovered Hessians.

    Raises
    ------
    ValueError
        For an unknown ``method``, malformed shapes, out-of-range indices or
        non-finite input.
    """
    if not isinstance(method, str) or method not in _DISPATCH:
        raise ValueError(
            f"unknown Hessian recovery method {method!r}; expected one of "
            + ", ".join(repr(m) for m in METHODS)
        )
    if method == "quadratic":
        return recover_hessian_quadratic(points, triangles, values, threads)
    return _DISPATCH[method](points, triangles, values)
