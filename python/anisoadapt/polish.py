"""Measured-error polishing at fixed triangle count.

The L-infinity error is set by the single worst triangle, so after metric adaptation
the vertices of the worst triangles are relocated to minimise the measured maximum
error over their ball. Each pass picks an independent set of such vertices (no two in
one triangle, so every ball is judged on its own), proposes moves in several directions
at a per-vertex step, checks them in C++ (exact orientation, minimum-angle floor,
boundary vertices slide on their segment), evaluates f for all candidates in one batch,
and keeps the best move of a vertex only if it lowers its ball's maximum error; the
global maximum therefore never rises. Steps grow on success and shrink on failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from anisoadapt import _core
from anisoadapt.error import interpolation_error, lattice
from anisoadapt.mesh import Mesh
from anisoadapt.options import PolishOptions


@dataclass
class PolishReport:
    iterations: int
    moves: int
    error_before: float
    error_after: float


def _incidence(n: int, triangles: np.ndarray) -> sp.csr_matrix:
    m = len(triangles)
    rows = triangles.ravel()
    cols = np.repeat(np.arange(m), 3)
    return sp.csr_matrix((np.ones(3 * m, dtype=np.int8), (rows, cols)), shape=(n, m))


def _ball_errors(points, triangles, fv, f, lam, verts, cands, inc):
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
    xy = np.einsum("kj,pjd->pkd", lam, coords)
    fs = np.asarray(f(xy[..., 0], xy[..., 1]), dtype=np.float64)
    err = np.abs(fs - vals @ lam.T).max(axis=1)
    ball = np.full(len(verts), -np.inf)
    np.maximum.at(ball, pair_cand, err)
    return ball, pair_cand, pair_tri, err, fp


def polish(mesh: Mesh, f, options: PolishOptions | None = None, seed: int = 0):
    """Relocate vertices of the worst triangles to lower the measured L-infinity error.

    Parameters
    ----------
    mesh : Mesh
    f : callable f(x, y) on numpy arrays
    options : PolishOptions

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
    fv = np.asarray(f(points[:, 0], points[:, 1]), dtype=np.float64)
    lam = lattice(opts.order)
    _, err = interpolation_error(points, tris, f, order=opts.order, vertex_values=fv)
    before = float(err.max())
    inc = _incidence(n, tris)
    e = mesh.edges
    elen = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
    step = np.full(n, np.inf)
    np.minimum.at(step, e[:, 0], elen)
    np.minimum.at(step, e[:, 1], elen)
    step *= 0.2
    floor = step * 1e-3
    rng = np.random.default_rng(seed)
    d = opts.directions
    moves = 0
    it = 0
    for it in range(opts.iterations):  # noqa: B007
        # Vertices of the worst triangles, worst first.
        k = max(1, int(opts.fraction * len(tris)))
        worst = np.argpartition(-err, k - 1)[:k]
        worst = worst[np.argsort(-err[worst], kind="stable")]
        order = tris[worst].ravel()
        _, first = np.unique(order, return_index=True)
        order = order[np.sort(first)]
        order = order[(kind[order] != 2) & (step[order] > floor[order])]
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
        dv = np.broadcast_to(dirs, (nv, d, 2)).copy()
        slide = kind[verts] == 1
        dv[slide] = direction[verts[slide]][:, None, :] * np.where(np.arange(d) % 2 == 0, 1.0, -1.0)[:, None]
        disp = dv[:, None, :, :] * (scales[None, :, None, None] * step[verts][:, None, None, None])
        cand = (points[verts][:, None, None, :] + disp).reshape(nv, -1, 2)
        nc = cand.shape[1]
        cv = np.repeat(verts, nc)
        cp = cand.reshape(-1, 2)
        ok = _core.check_moves(points, tris, cv, cp, opts.min_angle)
        cv, cp = cv[ok], cp[ok]
        improved = np.zeros(nv, dtype=bool)
        if cv.size:
            ball, pair_cand, pair_tri, pair_err, fp = _ball_errors(points, tris, fv, f, lam, cv, cp, inc)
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
    out = mesh.replace(points=points)
    _, final = interpolation_error(points, tris, f, order=opts.order, vertex_values=fv)
    return out, PolishReport(it + 1, moves, before, float(final.max()))
