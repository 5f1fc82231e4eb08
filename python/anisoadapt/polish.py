"""Measured-error polishing at fixed triangle count.

The L-infinity error is set by the single worst triangle, so after metric adaptation
the vertices of the worst triangles are relocated to minimise the measured maximum
error over their ball. Each pass picks an independent set of such vertices (no two in
one triangle, so every ball is judged on its own), proposes moves in several directions
at a per-vertex step measured in the metric the mesh was built for (so moves follow
the anisotropy; boundary vertices only slide along their segment, or on a Domain along
their curve), checks them in C++
(exact orientation, minimum-angle floor), evaluates f for all candidates in one batch,
and keeps the best move of a vertex only if it lowers its ball's maximum error. Steps
grow on success and shrink on failure. Moves are judged on an error estimate (see
`error_estimator`); if the sampled maximum at the end is above the one at the start,
the mesh is returned unchanged, so the global maximum never rises.

For an Lp norm (`polish(..., norm=p)`, p >= 1) the same loop lowers the sum of the
triangles' contributions instead: each triangle's is its estimated int_K |f - Pi_h f|^p
(`lattice_contributions`), every pass ranks all triangles by contribution, a move is
kept only if it lowers its ball's sum, and the mesh is returned unchanged if the global Lp
error (`interpolation_error(norm=p)`, by quadrature) rose.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from anisoadapt import _core
from anisoadapt.error import interpolation_error, lattice
from anisoadapt.error_norms import check_norm
from anisoadapt.mesh import Mesh, min_angles, signed_areas
from anisoadapt.mesh_arrays import edge_keys, find_keys
from anisoadapt.norms import H1
from anisoadapt.remesh import core_geometry, labelled
from anisoadapt.tensor import sym_eigen, unpack
from anisoadapt.options import PolishOptions


@dataclass
class PolishReport:
    iterations: int
    moves: int
    error_before: float
    error_after: float
    spike_splits: int = 0
    collapses: int = 0

    def then(self, later: PolishReport, splits: int = 0, collapses: int = 0) -> PolishReport:
        """This report followed by a later polish that started from its result."""
        return PolishReport(self.iterations + later.iterations, self.moves + later.moves,
                            self.error_before, later.error_after,
                            self.spike_splits + later.spike_splits + splits,
                            self.collapses + later.collapses + collapses)


def polish_threads(options: PolishOptions) -> int:
    """The threads the polishing runs on: ``options.threads``, 0 meaning every core."""
    return options.threads or os.cpu_count() or 1


def constrained_edges(mesh: Mesh) -> np.ndarray:
    """The labelled edges of a mesh on a domain (its boundary and interface edges; in a
    polishing window, those the window kept), boundary ones oriented with the mesh on
    their left."""
    e, b = mesh.labelled_edges.copy(), mesh.boundary_edges
    if not len(e) or not len(b):
        return e
    at, hit = find_keys(edge_keys(b, mesh.n_points), edge_keys(e, mesh.n_points))
    e[hit] = b[at[hit]]
    return e


def _geometry(mesh: Mesh) -> dict:
    """The core's geometry arguments for a mesh on a domain (`anisoadapt.remesh.core_geometry`),
    none for a mesh without one."""
    return {} if mesh.domain is None else core_geometry(mesh, mesh.domain, constrained_edges(mesh))


def _core_mesh(mesh: Mesh, out: tuple) -> Mesh:
    """The Mesh of a listed-edge core call's (points, triangles, metric, ...) output:
    labelled on the input's domain when it has one (the output's last two items)."""
    if mesh.domain is None:
        return Mesh(out[0], out[1], point_data={"metric": out[2]})
    return labelled(out[0], out[1], out[2], out[-2], out[-1], mesh.domain)


def _step_shape(mesh: Mesh) -> np.ndarray:
    """M^-1/2 per vertex, from the metric the mesh carries, else from its edge lengths;
    zero (the vertex does not move) where that is not finite (a vertex in no edge, a
    metric that is not SPD)."""
    n = mesh.n_points
    packed = mesh.point_data.get("metric")
    if packed is not None and np.shape(packed) == (n, 3):
        lam, vec = sym_eigen(unpack(np.asarray(packed)))
        with np.errstate(divide="ignore", invalid="ignore"):
            shape = np.einsum("nij,nj,nkj->nik", vec, 1.0 / np.sqrt(lam), vec)
        shape[~np.isfinite(shape).all(axis=(1, 2))] = 0.0
        return shape
    e = mesh.edges
    elen = np.linalg.norm(mesh.points[e[:, 0]] - mesh.points[e[:, 1]], axis=1)
    h = np.full(n, np.inf)
    np.minimum.at(h, e[:, 0], elen)
    np.minimum.at(h, e[:, 1], elen)
    h[~np.isfinite(h)] = 0.0
    return h[:, None, None] * np.eye(2)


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
    powers, inverse = _fit_basis(fit_order)
    basis = _monomials(dense, powers) @ inverse  # Lagrange basis at the dense points
    return lattice(fit_order), np.ascontiguousarray(basis[:, 3:])


def _fit_basis(fit_order: int):
    """The monomials b0^i b1^j of degree <= `fit_order` (as (i, j)) and the inverse of their
    Vandermonde matrix at the triangle's corners, then the order-`fit_order` lattice (the
    fit's nodes): row r of ``monomials(x) @ inverse`` holds the Lagrange basis at x."""
    powers = [(i, j) for i in range(fit_order + 1) for j in range(fit_order + 1 - i)]
    full = np.vstack([np.eye(3), lattice(fit_order)])
    return powers, np.linalg.inv(_monomials(full, powers))


def _monomials(lam: np.ndarray, powers, axis: int | None = None) -> np.ndarray:
    """(n, len(powers)) the monomials b0^i b1^j at the barycentric points `lam`, or with
    `axis` 0 or 1 their derivatives along b0 or b1."""
    a, b = lam[:, 0], lam[:, 1]
    if axis is None:
        return np.stack([a ** i * b ** j for i, j in powers], axis=1)
    if axis == 0:
        return np.stack([i * a ** max(i - 1, 0) * b ** j for i, j in powers], axis=1)
    return np.stack([j * a ** i * b ** max(j - 1, 0) for i, j in powers], axis=1)


def gradient_estimator(order: int, fit_order: int) -> np.ndarray:
    """(2d, k) matrix G of the fitted error's derivatives (`error_estimator`'s degree-
    `fit_order` interpolant of e at its k nodes) at the d points of the order-`order`
    lattice, along the barycentric coordinates b0 and b1 (b2 = 1 - b0 - b1): row 2r is
    d/db0 at point r, row 2r + 1 d/db1, so that ``e_nodes @ G.T`` gives them. With the
    triangle's Jacobian J = [q0 - q2, q1 - q2], grad e = J^-T (d/db0, d/db1). Exact, like
    the fit, for polynomial f of degree up to `fit_order`."""
    if fit_order < 2:
        raise ValueError(f"the H1 estimator needs fit_order >= 2 (the error of a quadratic), got {fit_order}")
    dense = lattice(order)
    powers, inverse = _fit_basis(fit_order)
    g = np.empty((2 * len(dense), inverse.shape[0] - 3))
    g[0::2] = (_monomials(dense, powers, 0) @ inverse)[:, 3:]
    g[1::2] = (_monomials(dense, powers, 1) @ inverse)[:, 3:]
    return np.ascontiguousarray(g)


def lattice_weights(order: int) -> np.ndarray:
    """(k,) quadrature weights on the points of `lattice(order)` for a triangle of area 1:
    the composite vertex rule of the order**2 sub-triangles the lattice cuts it into (each
    sub-triangle's area times the mean of its 3 vertex values), so that
    ``area * weights @ g(lattice)`` estimates int_K g, exactly for linear g, to O(h^2) for
    smooth g. The triangle's 3 vertices, left out of the lattice, carry the rest (3 / (3
    order**2)): there the interpolation error is 0."""
    ijk = np.rint(lattice(order) * order).astype(np.int64)
    on_edge = (ijk == 0).any(axis=1)  # 3 sub-triangles touch an edge point, 6 an interior one
    return np.where(on_edge, 3.0, 6.0) / (3.0 * order * order)


def lattice_contributions(points, tris, f, fv, p, order: int = 12, fit_order: int = 4,
                          chunk: int = 2048) -> np.ndarray:
    """(m,) per-triangle estimates of int_K |f - Pi_h f|^p, as the polisher makes them
    (`_core.Polisher` with ``norm=p``): area x `lattice_weights`(order) @ |ê|^p, ê the
    error at the order-`order` lattice as `error_estimator`(order, fit_order) gives it (the
    fitted degree-`fit_order` error; the sampled one for fit_order 0). With p = "h1", of
    int_K |grad(f - Pi_h f)|^2: area x weights @ |grad ê|^2 (`gradient_estimator`)."""
    h1 = p == H1
    nodes, fit = error_estimator(order, fit_order)
    grad = gradient_estimator(order, fit_order) if h1 else None
    w = lattice_weights(order)
    out = np.zeros(len(tris))
    for s in range(0, len(tris), chunk):
        t = tris[s:s + chunk]
        q = points[t]  # (c, 3, 2)
        x, y = q[..., 0] @ nodes.T, q[..., 1] @ nodes.T  # (c, k)
        e = np.asarray(f(x, y), dtype=np.float64) - fv[t] @ nodes.T
        a, b = q[:, 0] - q[:, 2], q[:, 1] - q[:, 2]
        det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        area = 0.5 * np.abs(det)
        if h1:
            g = e @ grad.T  # (c, 2d): d/db0, d/db1 interleaved
            g0, g1 = g[:, 0::2], g[:, 1::2]
            gx = (b[:, 1:] * g0 - a[:, 1:] * g1) / det[:, None]
            gy = (-b[:, :1] * g0 + a[:, :1] * g1) / det[:, None]
            out[s:s + chunk] = area * ((gx * gx + gy * gy) @ w)
            continue
        if fit is not None:
            e = e @ fit.T  # (c, d): at the dense lattice
        out[s:s + chunk] = area * (np.abs(e) ** p @ w)
    return out


def _norm_of(norm):
    """The polishing norm: inf, a float p >= 1, or "h1" (ValueError otherwise)."""
    norm = check_norm(norm)
    return norm if norm == H1 else float(norm)


def polish(mesh: Mesh, f, options: PolishOptions | None = None, seed: int = 0, active=None, norm=np.inf):
    """Relocate vertices of the worst triangles to lower the measured L-infinity (or Lp) error.

    The pass loop runs in C++ (`_core.Polisher`); each pass asks for f at its candidate
    positions and estimator nodes in one batch. It runs on ``options.threads`` threads (0:
    every core), as do the error measurements; the result does not depend on them.

    Parameters
    ----------
    mesh : Mesh
    f : callable f(x, y) on numpy arrays
    options : PolishOptions
    seed : int
        Seeds the random rotation of the move directions of each pass.
    active : (n,) bool, optional
        Only these vertices may move (default: all but corners).
    norm : float or "h1"
        ``np.inf`` (default): moves are judged on the ball's maximum error; a number
        ``p >= 1``: on the sum of its triangles' contributions (estimates of
        int_K |f - Pi_h f|^p, `lattice_contributions`), and the global guarantee is on the
        Lp error; "h1": the same with int_K |grad(f - Pi_h f)|^2, the gradient of the
        fitted error (`gradient_estimator`: f values only, no gradient of f), the guarantee
        on the H1 seminorm as `interpolation_error` measures it (with ``f.gradient`` when f
        has one). ValueError for anything else.

    Returns
    -------
    mesh : Mesh (same triangles, moved points)
    report : PolishReport (errors in the norm: the sampled maximum, or the Lp error)
    """
    p = _norm_of(norm)
    opts = options or PolishOptions()
    threads = polish_threads(opts)
    points, tris = mesh.points, mesh.triangles
    fv = np.array(f(points[:, 0], points[:, 1]), dtype=np.float64)
    nodes, fit = error_estimator(opts.order, opts.fit_order)
    if p == np.inf:
        def errors(points, fv):  # the sampled per-triangle maxima
            return interpolation_error(points, tris, f, order=opts.order, vertex_values=fv, threads=threads)[1]

        def measured(points, fv, err):
            return float(err.max())

        score, selection = np.max, dict(fraction=opts.fraction, tail=opts.tail)
    else:
        def errors(points, fv):  # the contributions, estimated as the polisher's candidates'
            return lattice_contributions(points, tris, f, fv, p, opts.order, opts.fit_order)

        def measured(points, fv, err):  # the global Lp error, by quadrature
            return interpolation_error(points, tris, f, norm=p, vertex_values=fv)[0]

        # Every triangle counts in the sum: each pass ranks all of them by contribution
        # (tail 0, fraction 1; `tail` and `fraction` are for the maximum). Measured on f2
        # at 1500 triangles, L2 after / before: 0.96 with tail 0.8, 0.81 with tail 0 and
        # fraction 0.3, 0.76 with fraction 1.
        score = np.sum
        selection = dict(fraction=1.0, tail=0.0, norm=2.0 if p == H1 else p, weights=lattice_weights(opts.order))
        if p == H1:  # the contributions of |grad e|^2, from the fit's derivatives
            selection["gradient"] = gradient_estimator(opts.order, opts.fit_order)
    err = errors(points, fv)
    before = measured(points, fv, err)
    shape = _step_shape(mesh)
    # On a domain, vertices inside a curve slide along it (no chord beyond the Hausdorff
    # bound, 0.01 x the diameter as the remesher's default), corners stay (`_core.Polisher`).
    geometry = _geometry(mesh)
    if geometry:
        geometry["hausdorff"] = 0.01 * mesh.domain.diameter
    rng = np.random.default_rng(seed)
    passes = moves = 0
    # Rounds: once the steps of the worst triangles' vertices have all shrunk to the floor
    # (or progress stalled), a fresh round restarts every step, while the last round
    # lowered the sampled maximum (Lp: the sum of the contributions) by at least 1%.
    for _ in range(1 + opts.restarts):
        start = float(score(err))
        polisher = _core.Polisher(points, tris, fv, err, shape, nodes, fit, active,
                                  min_angle=opts.min_angle,
                                  directions=opts.directions if p == np.inf else opts.lp_directions,
                                  iterations=opts.iterations, patience=opts.patience, **selection,
                                  **geometry, threads=threads)
        while True:
            x, y = polisher.propose(rng.random())  # candidates, then their balls' estimator nodes
            if x.size == 0:
                break
            polisher.accept(np.asarray(f(x, y), dtype=np.float64))
        passes, moves = passes + polisher.passes, moves + polisher.moves
        points, fv = polisher.points, polisher.vertex_values
        err = errors(points, fv)
        if polisher.moves == 0 or not score(err) < 0.99 * start:
            break
    after = measured(points, fv, err) if moves or p == np.inf else before
    if after > before:
        # Moves are judged on an estimate of the error (fit_order); should the measured
        # error (the sampled maximum, or the Lp error) have risen all the same, keep the
        # mesh as it was.
        return mesh, PolishReport(passes, 0, before, before)
    return mesh.replace(points=points), PolishReport(passes, moves, before, after)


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
    out = _core.split_edges(mesh.points, mesh.triangles, np.asarray(packed), edges, min_angle, **_geometry(mesh))
    return _core_mesh(mesh, out), int(out[3])


def coarsen_best(mesh: Mesh, f, tri_err: np.ndarray, level: float, ratio: float = 0.9,
                 accept: float = 0.95, min_angle: float = 5.0, order: int = 12, movable=None, threads: int = 1):
    """Collapse edges of the triangles with the lowest measured error, freeing triangles
    for the worst ones (which `refine_worst` then splits): the budget moves to where the
    error is.

    Candidates are the edges of the triangles whose error is below `ratio` * `level`
    (`level`: the mesh's maximum error), each end merged into the other; a collapse is
    predicted from the measured error (lattice `order`) of the triangles it would make,
    and kept if that stays below `accept` * `level`, no triangle inverts and no angle
    falls below min(`min_angle`, the ball's smallest) (degrees). A vertex goes at most
    once, and no two merged vertices share a triangle, so that every prediction holds;
    the C++ core re-checks each collapse exactly (orientation, link condition, corners
    and boundary segments: a boundary vertex only goes along its boundary). With
    `movable` ((n,) bool) only movable vertices are merged away. The predictions are
    measured on `threads` threads (a thread-safe f; `interpolation_error`).

    Returns (mesh, number of collapses, kept, keeps): `kept` lists the input indices of
    the surviving vertices (in order; the mesh's vertices are those), `keeps` the
    (new) indices of the vertices the chosen collapses merge into (including those of
    any that the exact checks then refused).
    """
    packed = mesh.point_data.get("metric")
    n = mesh.n_points
    every, nothing = np.arange(n), np.zeros(0, dtype=np.int64)
    if packed is None or len(tri_err) < 20:
        return mesh, 0, every, nothing
    p, t = mesh.points, mesh.triangles
    low = np.flatnonzero(tri_err < ratio * level)
    if low.size == 0:
        return mesh, 0, every, nothing
    kind = mesh.boundary_kind
    e = np.concatenate([t[low][:, [0, 1]], t[low][:, [1, 2]], t[low][:, [2, 0]]])
    pairs = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)  # (gone, keep)
    gone, keep = pairs[:, 0], pairs[:, 1]
    ok = kind[gone] == 0
    boundary = kind[gone] == 1
    if boundary.any():  # along its own boundary only
        b = mesh.boundary_edges
        key = np.sort(b, axis=1) @ np.array([n, 1], dtype=np.int64)
        pk = np.sort(pairs, axis=1) @ np.array([n, 1], dtype=np.int64)
        ok |= boundary & np.isin(pk, key)
    if movable is not None:
        ok &= movable[gone]
    gone, keep = gone[ok], keep[ok]
    if gone.size == 0:
        return mesh, 0, every, nothing
    # the balls of the vertices to go, as (candidate, triangle) rows
    flat = t.ravel()
    by_vertex = np.argsort(flat, kind="stable")
    start = np.searchsorted(flat[by_vertex], np.arange(n + 1))
    count = start[gone + 1] - start[gone]
    cand = np.repeat(np.arange(len(gone)), count)
    offset = np.arange(len(cand)) - np.repeat(np.cumsum(count) - count, count)
    ball = by_vertex[start[gone][cand] + offset] // 3
    old_angle = np.full(len(gone), np.inf)
    np.minimum.at(old_angle, cand, min_angles(p, t[ball]))
    tri = t[ball]
    stays = ~(tri == keep[cand][:, None]).any(axis=1)
    cand, tri = cand[stays], tri[stays]
    tri = np.where(tri == gone[cand][:, None], keep[cand][:, None], tri)
    bad = np.zeros(len(gone), dtype=bool)
    bad[cand[signed_areas(p, tri) <= 0.0]] = True
    new_angle = np.full(len(gone), np.inf)
    np.minimum.at(new_angle, cand, min_angles(p, tri))
    bad |= new_angle < np.minimum(min_angle, old_angle)
    bad |= np.bincount(cand, minlength=len(gone)) == 0
    fine = ~bad[cand]
    predicted = np.full(len(gone), np.inf)
    if fine.any():
        _, err = interpolation_error(p, tri[fine], f, order=order, threads=threads)
        predicted[:] = -np.inf
        np.maximum.at(predicted, cand[fine], err)
        predicted[bad] = np.inf
    good = np.flatnonzero(predicted < accept * level)
    if good.size == 0:
        return mesh, 0, every, nothing
    # least harmful first; each vertex once (its best keep), no two in one triangle
    good = good[np.lexsort((predicted[good], gone[good]))]
    first = np.r_[True, gone[good][1:] != gone[good][:-1]]
    good = good[first]
    good = good[np.argsort(predicted[good], kind="stable")]
    chosen = _core.independent_vertices(n, t, np.zeros(n, dtype=np.int8), gone[good])
    best = dict(zip(gone[good].tolist(), keep[good].tolist()))
    pairs = np.array([[g, best[g]] for g in chosen.tolist()], dtype=np.int64).reshape(-1, 2)
    geometry = _geometry(mesh)
    if geometry:
        geometry["hausdorff"] = 0.01 * mesh.domain.diameter
    out = _core.collapse_edges(p, t, np.asarray(packed), pairs, min_angle, **geometry)
    done, kept = int(out[3]), out[4]
    if done == 0:
        return mesh, 0, every, nothing
    keeps = np.searchsorted(kept, pairs[:, 1])  # keep vertices survive
    return _core_mesh(mesh, out), done, kept, keeps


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
    in_sub: np.ndarray | None = None  # (k,) bool: the mesh's labelled edges that sub carries

    def stitch(self, sub: Mesh, sub_error: np.ndarray, origin=None):
        """The mesh with `sub` (a polished, possibly refined or coarsened, `self.sub`) put
        back in.

        `origin` ((sub.n_points,) int) gives, for each vertex of `sub`, its index in
        `self.sub`, or -1 for a new one; default: `self.sub`'s vertices first, in order,
        then new ones. Window vertices that are gone (merged away: active ones only) are
        dropped from the mesh, new ones appended; the triangles outside the window keep
        their order and come first. Returns (mesh, per-triangle error).
        """
        mesh, n_old = self.mesh, self.sub.n_points
        if origin is None:
            origin = np.concatenate([np.arange(n_old), np.full(sub.n_points - n_old, -1)])
        origin = np.asarray(origin, dtype=np.int64)
        old, new = origin >= 0, origin < 0
        survived = np.zeros(n_old, dtype=bool)
        survived[origin[old]] = True
        if (~survived & ~self.active).any():
            raise ValueError("a frozen vertex of the window is gone: it cannot be stitched back")
        alive = np.ones(mesh.n_points, dtype=bool)
        alive[self.vertices[~survived]] = False
        renumber = np.cumsum(alive) - 1
        n_kept = int(alive.sum())
        index = np.empty(sub.n_points, dtype=np.int64)
        index[old] = renumber[self.vertices[origin[old]]]
        index[new] = n_kept + np.arange(int(new.sum()))
        points = np.empty((n_kept + int(new.sum()), 2))
        points[:n_kept] = mesh.points[alive]
        points[index] = sub.points
        triangles = np.vstack([renumber[mesh.triangles[~self.inside]], index[sub.triangles]])
        point_data = {}
        for name, values in mesh.point_data.items():
            if name in sub.point_data:
                values = np.asarray(values)
                merged = np.empty((len(points),) + values.shape[1:], dtype=values.dtype)
                merged[:n_kept] = values[alive]
                merged[index] = np.asarray(sub.point_data[name])
                point_data[name] = merged
        error = np.concatenate([self.outside_error, sub_error])
        if mesh.domain is None:
            return Mesh(points, triangles, point_data=point_data), error
        kept = mesh.labelled_edges[~self.in_sub]  # outside the window: their ends stay
        edges = np.vstack([renumber[kept], index[sub.labelled_edges]])
        return Mesh(points, triangles, point_data=point_data,
                    cell_labels=np.concatenate([mesh.cell_labels[~self.inside], sub.cell_labels]),
                    labelled_edges=edges, edge_labels=np.concatenate([mesh.edge_labels[~self.in_sub], sub.edge_labels]),
                    domain=mesh.domain, label_names=mesh.label_names), error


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
    if mesh.domain is None:
        sub = Mesh(mesh.points[vertices], sub_triangles, point_data=point_data)
        return Window(mesh, sub, movable[vertices], vertices, inside, tri_err[~inside])
    # The labelled edges of the window's triangles go with it (kept on their curves); the
    # edges where it is cut from the mesh are not listed, so the core keeps them frozen.
    local = np.full(mesh.n_points, -1, dtype=np.int64)
    local[vertices] = np.arange(len(vertices))
    ends = local[mesh.labelled_edges]
    n = np.int64(len(vertices))
    se = np.sort(np.concatenate([sub_triangles[:, [0, 1]], sub_triangles[:, [1, 2]], sub_triangles[:, [2, 0]]]),
                 axis=1) @ np.array([n, 1])
    in_sub = (ends >= 0).all(axis=1)
    in_sub[in_sub] = np.isin(np.sort(ends[in_sub], axis=1) @ np.array([n, 1]), se)
    sub = Mesh(mesh.points[vertices], sub_triangles, point_data=point_data, cell_labels=mesh.cell_labels[inside],
               labelled_edges=ends[in_sub], edge_labels=mesh.edge_labels[in_sub], domain=mesh.domain,
               label_names=mesh.label_names)
    return Window(mesh, sub, movable[vertices], vertices, inside, tri_err[~inside], in_sub)
