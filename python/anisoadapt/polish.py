"""Measured-error polishing at fixed triangle count.

The L-infinity error is set by the single worst triangle, so after metric adaptation
the vertices of the worst triangles are relocated to minimise the measured maximum
error over their ball. Each pass picks an independent set of such vertices (no two in
one triangle, so every ball is judged on its own), proposes moves in several directions
at a per-vertex step measured in the metric the mesh was built for (so moves follow
the anisotropy; boundary vertices only slide along their segment), checks them in C++
(exact orientation, minimum-angle floor), evaluates f for all candidates in one batch,
and keeps the best move of a vertex only if it lowers its ball's maximum error. Steps
grow on success and shrink on failure. Moves are judged on an error estimate (see
`error_estimator`); if the sampled maximum at the end is above the one at the start,
the mesh is returned unchanged, so the global maximum never rises.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from anisoadapt import _core
from anisoadapt.error import interpolation_error, lattice
from anisoadapt.mesh import Mesh
from anisoadapt.metric import unpack
from anisoadapt.options import PolishOptions


@dataclass
class PolishReport:
    iterations: int
    moves: int
    error_before: float
    error_after: float
    spike_splits: int = 0

    def then(self, later: PolishReport, splits: int = 0) -> PolishReport:
        """This report followed by a later polish that started from its result."""
        return PolishReport(self.iterations + later.iterations, self.moves + later.moves,
                            self.error_before, later.error_after, self.spike_splits + splits)


def metric_of(shape: np.ndarray) -> np.ndarray:
    """M = (S S^T)^-1 for the step shapes S = M^-1/2."""
    return np.linalg.inv(shape @ np.swapaxes(shape, 1, 2))


def _step_shape(mesh: Mesh) -> np.ndarray:
    """M^-1/2 per vertex, from the metric the mesh carries, else from its edge lengths."""
    n = mesh.n_points
    packed = mesh.point_data.get("metric")
    if packed is not None and np.shape(packed) == (n, 3):
        lam, vec = np.linalg.eigh(unpack(np.asarray(packed)))
        return np.einsum("nij,nj,nkj->nik", vec, 1.0 / np.sqrt(lam), vec)
    e = mesh.edges
    elen = np.linalg.norm(mesh.points[e[:, 0]] - mesh.points[e[:, 1]], axis=1)
    h = np.full(n, np.inf)
    np.minimum.at(h, e[:, 0], elen)
    np.minimum.at(h, e[:, 1], elen)
    return h[:, None, None] * np.eye(2)


def _incidence(n: int, triangles: np.ndarray) -> sp.csr_matrix:
    m = len(triangles)
    rows = triangles.ravel()
    cols = np.repeat(np.arange(m), 3)
    return sp.csr_matrix((np.ones(3 * m, dtype=np.int8), (rows, cols)), shape=(n, m))


def error_estimator(order: int, fit_order: int):
    """Nodes and matrix to estimate the error on the order-`order` lattice from f at the
    non-vertex nodes of the order-`fit_order` lattice.

    The P1 error e = f - Pi_h f vanishes at the vertices; its degree-`fit_order` Lagrange
    interpolant on the `fit_order` lattice, sampled on the dense lattice, is
    ``e_dense = e_nodes @ B.T``. It is exact for polynomials f of that degree, so with
    fit_order = 4 each candidate triangle costs 12 evaluations of f instead of
    (order + 1)(order + 2)/2 - 3. fit_order = 0 samples f on the dense lattice itself.

    Returns
    -------
    nodes : (k, 3) barycentric coordinates where f is evaluated
    b : (d, k) matrix, or None when sampling directly
    """
    dense = lattice(order)
    if fit_order == 0:
        return dense, None
    nodes = lattice(fit_order)
    corners = np.eye(3)
    full = np.vstack([corners, nodes])
    powers = [(i, j) for i in range(fit_order + 1) for j in range(fit_order + 1 - i)]

    def vander(lam):
        return np.stack([lam[:, 0] ** i * lam[:, 1] ** j for i, j in powers], axis=1)

    basis = vander(dense) @ np.linalg.inv(vander(full))  # Lagrange basis at the dense points
    return nodes, np.ascontiguousarray(basis[:, 3:])


def _ball_errors(points, triangles, fv, f, est, verts, cands, inc):
    """Max error of each candidate's ball, and the per-(candidate, triangle) errors."""
    counts = np.diff(inc.indptr)[verts]
    pair_cand = np.repeat(np.arange(len(verts)), counts)
    starts = inc.indptr[verts]
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    pair_tri = inc.indices[np.repeat(starts, counts) + offsets]
    tri = triangles[pair_tri]  # (P, 3)
    coords = points[tri]  # (P, 3, 2)
    vals = fv[tri]  # (P, 3)
    moving = tri == verts[pair_cand][:, None]
    fp = np.asarray(f(cands[:, 0], cands[:, 1]), dtype=np.float64)
    coords[moving] = cands[pair_cand]
    vals[moving] = fp[pair_cand]
    nodes, b = est
    lt = np.ascontiguousarray(nodes.T)
    fs = np.asarray(f(coords[:, :, 0] @ lt, coords[:, :, 1] @ lt), dtype=np.float64)
    e = fs - vals @ lt
    err = np.abs(e if b is None else e @ b.T).max(axis=1)
    ball = np.full(len(verts), -np.inf)
    np.maximum.at(ball, pair_cand, err)
    return ball, pair_cand, pair_tri, err, fp


def polish(mesh: Mesh, f, options: PolishOptions | None = None, seed: int = 0, active=None):
    """Relocate vertices of the worst triangles to lower the measured L-infinity error.

    Parameters
    ----------
    mesh : Mesh
    f : callable f(x, y) on numpy arrays
    options : PolishOptions
    active : (n,) bool, optional
        Only these vertices may move (default: all but corners).

    Returns
    -------
    mesh : Mesh (same triangles, moved points)
    report : PolishReport
    """
    opts = options or PolishOptions()
    points = mesh.points.copy()
    tris = mesh.triangles
    n = len(points)
    kind, direction = _core.boundary_info(points, tris)
    fv = np.array(f(points[:, 0], points[:, 1]), dtype=np.float64)
    est = error_estimator(opts.order, opts.fit_order)
    _, err = interpolation_error(points, tris, f, order=opts.order, vertex_values=fv)
    before = float(err.max())
    inc = _incidence(n, tris)
    shape = _step_shape(mesh)  # (n, 2, 2): unit-metric-length displacements
    step = np.full(n, 0.15)  # in units of metric length
    floor = 1e-4
    rng = np.random.default_rng(seed)
    d = opts.directions
    moves = 0
    passes = 0
    # Progress is the mean of the top 1% of errors (at least 10): where many triangles
    # share the maximum, it falls before the maximum itself does.
    top = max(10, len(tris) // 100)
    best, best_it = np.inf, 0
    for it in range(opts.iterations):
        progress = float(np.partition(err, len(err) - min(top, len(err)))[-top:].mean())
        if progress < best * (1.0 - 1e-4):
            best, best_it = progress, it
        elif it - best_it >= opts.patience:
            break  # the top errors have not dropped for `patience` passes
        passes = it + 1
        # Vertices of the worst triangles, worst first.
        # Triangles within `tail` of the maximum, at most a `fraction` of them.
        k = max(1, min(int(opts.fraction * len(tris)), int(np.count_nonzero(err >= opts.tail * err.max()))))
        worst = np.argpartition(-err, k - 1)[:k]
        worst = worst[np.argsort(-err[worst], kind="stable")]
        order = tris[worst].ravel()
        _, first = np.unique(order, return_index=True)
        order = order[np.sort(first)]
        order = order[(kind[order] != 2) & (step[order] > floor)]
        if active is not None:
            order = order[active[order]]
        if order.size == 0:
            break
        verts = _core.independent_vertices(n, tris, kind, order)
        if verts.size == 0:
            break
        # Candidate moves: d directions at full and half step (sliding for boundary).
        theta = 2.0 * np.pi * (np.arange(d) + rng.random()) / d
        dirs = np.column_stack([np.cos(theta), np.sin(theta)])
        scales = np.array([1.0, 0.5])
        nv = len(verts)
        dv = np.einsum("vij,dj->vdi", shape[verts], dirs)
        slide = kind[verts] == 1
        if slide.any():  # along the segment, by the metric length of that direction
            u = direction[verts[slide]]
            unit = 1.0 / np.sqrt(np.einsum("vi,vij,vj->v", u, metric_of(shape[verts[slide]]), u))
            # both ways along the segment, at d/2 different lengths (not d copies of two)
            j = np.arange(d)
            sign = np.where(j % 2 == 0, 1.0, -1.0) * (j // 2 + 1) / ((d + 1) // 2)
            dv[slide] = (u * unit[:, None])[:, None, :] * sign[:, None]
        disp = dv[:, None, :, :] * (scales[None, :, None, None] * step[verts][:, None, None, None])
        cand = (points[verts][:, None, None, :] + disp).reshape(nv, -1, 2)
        nc = cand.shape[1]
        cv = np.repeat(verts, nc)
        cp = cand.reshape(-1, 2)
        ok = _core.check_moves(points, tris, cv, cp, opts.min_angle)
        cv, cp = cv[ok], cp[ok]
        improved = np.zeros(nv, dtype=bool)
        if cv.size:
            ball, pair_cand, pair_tri, pair_err, fp = _ball_errors(points, tris, fv, f, est, cv, cp, inc)
            current = np.zeros(n)
            np.maximum.at(current, tris.ravel(), np.repeat(err, 3))
            # Best candidate per vertex.
            order_c = np.lexsort((ball, cv))
            first_c = order_c[np.r_[True, cv[order_c][1:] != cv[order_c][:-1]]]
            best_ok = ball[first_c] < current[cv[first_c]] * (1.0 - 1e-6)
            chosen = first_c[best_ok]
            if chosen.size:
                vsel = cv[chosen]
                points[vsel] = cp[chosen]
                fv[vsel] = fp[chosen]
                sel = np.isin(pair_cand, chosen)
                err[pair_tri[sel]] = pair_err[sel]
                moves += len(chosen)
                improved = np.isin(verts, vsel)
        step[verts[improved]] *= 1.5
        step[verts[~improved]] *= 0.5
    _, final = interpolation_error(points, tris, f, order=opts.order, vertex_values=fv)
    if final.max() > before:
        # Moves are judged on an estimate of the error (fit_order); should the sampled
        # maximum have risen all the same, keep the mesh as it was.
        return mesh, PolishReport(passes, 0, before, before)
    return mesh.replace(points=points), PolishReport(passes, moves, before, float(final.max()))


def refine_worst(mesh: Mesh, tri_err: np.ndarray, budget: int = 0, ratio: float = 1.15,
                 quantile: float = 0.99, min_angle: float = 0.0, movable=None, level=None):
    """Split the longest edge of the worst triangles: spikes, plus more while under budget.

    Triangles whose error exceeds `ratio` times the `quantile` of all errors are spikes,
    which vertex relocation cannot lower; besides them, the `budget` worst triangles are
    refined too (a split adds two triangles, so this spends up to 2 * budget triangles
    where the error is largest). The longest edge of each, measured in the metric the
    mesh carries, is split at its metric midpoint (C++, boundary-aware), unless a new
    angle would fall below min(`min_angle`, the replaced triangles' smallest) (degrees).

    `level`, if given, replaces the `quantile` of `tri_err` (a window of a larger mesh
    passes its mesh's). With `movable` ((n,) bool) only edges between two movable vertices are split (the
    longest such edge of each selected triangle; triangles without one are skipped).

    Returns (mesh, number of splits); the mesh is unchanged when nothing is selected or it
    carries no metric.
    """
    packed = mesh.point_data.get("metric")
    if packed is None or len(tri_err) < 20:
        return mesh, 0
    reference = np.quantile(tri_err, quantile) if level is None else level
    spikes = np.flatnonzero(tri_err > ratio * reference)
    if budget > 0:
        worst = np.argsort(-tri_err, kind="stable")[:budget]
        spikes = np.union1d(spikes, worst)
    if spikes.size == 0:
        return mesh, 0
    m = unpack(np.asarray(packed))
    tri = mesh.triangles[spikes]
    pairs = np.stack([tri[:, [1, 2]], tri[:, [2, 0]], tri[:, [0, 1]]], axis=1)  # (s, 3, 2)
    v = mesh.points[pairs[..., 1]] - mesh.points[pairs[..., 0]]
    mm = 0.5 * (m[pairs[..., 0]] + m[pairs[..., 1]])
    lengths = np.einsum("sei,seij,sej->se", v, mm, v)
    if movable is not None:
        lengths[~(movable[pairs[..., 0]] & movable[pairs[..., 1]])] = -np.inf
        usable = np.isfinite(lengths.max(axis=1))
        pairs, lengths = pairs[usable], lengths[usable]
        if len(pairs) == 0:
            return mesh, 0
    longest = pairs[np.arange(len(pairs)), lengths.argmax(axis=1)]
    edges = np.unique(np.sort(longest, axis=1), axis=0)
    p, t, mt, count = _core.split_edges(mesh.points, mesh.triangles, np.asarray(packed), edges, min_angle)
    return Mesh(p, t, point_data={"metric": mt}), int(count)


def neighbourhood(mesh: Mesh, seeds: np.ndarray, rings: int = 2) -> np.ndarray:
    """(n,) bool mask of the vertices within `rings` edges of the `seeds` vertices."""
    mask = np.zeros(mesh.n_points, dtype=bool)
    mask[seeds] = True
    e = mesh.edges
    for _ in range(rings):
        hit = mask[e[:, 0]] | mask[e[:, 1]]
        mask[e[hit].ravel()] = True
    return mask


@dataclass
class Window:
    """The part of a large mesh around its worst triangles, polished on its own.

    `sub` holds the triangles of the balls of the worst triangles' vertices; `active`
    marks its vertices whose whole ball is in `sub` (those may move, and edges between
    two of them may be split); the others are frozen, so that the sub-mesh stitches back
    into the mesh conformingly whatever polishing does inside.
    """

    mesh: Mesh
    sub: Mesh
    active: np.ndarray  # (sub.n_points,) bool
    vertices: np.ndarray  # sub vertex -> mesh vertex
    inside: np.ndarray  # (mesh.n_triangles,) bool: the triangles in sub
    outside_error: np.ndarray  # errors of the triangles not in sub

    def stitch(self, sub: Mesh, sub_error: np.ndarray):
        """The mesh with `sub` (a polished, possibly refined, `self.sub`) put back in.

        Vertices appended to `sub` are appended to the mesh; the triangles outside the
        window keep their order and come first. Returns (mesh, per-triangle error).
        """
        mesh, n_old = self.mesh, self.sub.n_points
        points = mesh.points.copy()
        points[self.vertices] = sub.points[:n_old]
        points = np.vstack([points, sub.points[n_old:]])
        index = np.concatenate([self.vertices, mesh.n_points + np.arange(sub.n_points - n_old)])
        triangles = np.vstack([mesh.triangles[~self.inside], index[sub.triangles]])
        point_data = {}
        for name, values in mesh.point_data.items():
            if name in sub.point_data:
                merged = np.concatenate([np.asarray(values), np.asarray(sub.point_data[name])[n_old:]])
                merged[self.vertices] = np.asarray(sub.point_data[name])[:n_old]
                point_data[name] = merged
        error = np.concatenate([self.outside_error, sub_error])
        return Mesh(points, triangles, point_data=point_data), error


def _pinched(triangles: np.ndarray, n: int) -> np.ndarray:
    """Vertices with more than two boundary edges in the triangle set."""
    e = np.sort(triangles[:, [1, 2, 2, 0, 0, 1]].reshape(-1, 2), axis=1)
    key = e[:, 0] * n + e[:, 1]
    uniq, count = np.unique(key, return_counts=True)
    once = uniq[count == 1]
    ends = np.concatenate([once // n, once % n])
    per = np.bincount(ends, minlength=n)
    return np.flatnonzero(per > 2)


def window(mesh: Mesh, tri_err: np.ndarray, seeds: int) -> Window:
    """The `Window` of the `seeds` worst triangles of `mesh` (by `tri_err`)."""
    worst = np.argpartition(-tri_err, seeds - 1)[:seeds]
    movable = np.zeros(mesh.n_points, dtype=bool)
    movable[mesh.triangles[worst].ravel()] = True
    inside = movable[mesh.triangles].any(axis=1)
    # Where two fans of the window meet at a frozen vertex (a pinch, which no triangulation
    # data structure takes), its whole ball joins the window, until there is none.
    for _ in range(100):
        pinched = _pinched(mesh.triangles[inside], mesh.n_points)
        if pinched.size == 0:
            break
        grow = np.zeros(mesh.n_points, dtype=bool)
        grow[pinched] = True
        inside |= grow[mesh.triangles].any(axis=1)
    else:
        raise RuntimeError("could not make the polishing window manifold")
    local = mesh.triangles[inside]
    vertices, sub_triangles = np.unique(local, return_inverse=True)
    sub_triangles = sub_triangles.reshape(-1, 3)
    point_data = {name: np.asarray(v)[vertices] for name, v in mesh.point_data.items()
                  if np.shape(v)[:1] == (mesh.n_points,)}
    sub = Mesh(mesh.points[vertices], sub_triangles, point_data=point_data)
    return Window(mesh, sub, movable[vertices], vertices, inside, tri_err[~inside])
