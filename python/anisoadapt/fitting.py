"""How well a mesh fits its Domain: boundary vertices on their curves, chords near the
curves, area, corners, the subdomain of points and the curve of mesh edges (`Domain.fit`,
`Domain.subdomain_of`, `Domain.assign_curves`)."""

from __future__ import annotations

import numpy as np

from anisoadapt.curves import Arc, Line
from anisoadapt.polylines import inside_polygon

# Points per curve of the polygons that `subdomain_of` tests points against.
LABEL_SAMPLES = 4096


def _end_parameters(curve, ta: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The parameters of an edge's ends on a closed curve taken on the same turn: the one
    at the seam moved by a period where that brings it nearer the other end."""
    if not curve.closed:
        return ta, tb
    period = curve.t_end - curve.t_start
    shift = np.round((tb - ta) / period)
    return ta, tb - shift * period


def assign_curves(domain, points, edges=None, labels=None, tolerance: float | None = None) -> np.ndarray:
    """`Domain.assign_curves`: the curve of each edge, (k, 3) int64 [a, b, curve]."""
    if edges is None:
        mesh, points = points, points.points
        edges = mesh.boundary_edges
        interface = getattr(mesh, "interface_edges", None)
        if interface is not None and len(interface):
            edges = np.vstack([edges, interface])
    p = np.asarray(points, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points has shape {p.shape}, expected (n, 2)")
    if e.size and (e.min() < 0 or e.max() >= len(p)):
        raise ValueError(f"edges index points in [{e.min()}, {e.max()}], expected [0, {len(p) - 1}]")
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != (len(e),):
            raise ValueError(f"labels has shape {labels.shape}, expected ({len(e)},) (one per edge)")
    tol = 1e-6 * domain.diameter if tolerance is None else float(tolerance)
    verts, inverse = np.unique(e, return_inverse=True)
    ia, ib = inverse.reshape(-1, 2).T
    best, score = np.full(len(e), -1, dtype=np.int64), np.full(len(e), np.inf)
    sides, curve_labels = domain.curve_sides(), domain.curve_labels
    penalty = 10.0 * (domain.diameter + np.abs(p).max(initial=0.0)) + 1.0  # beyond any midpoint distance
    for c, curve in enumerate(domain.curves):
        _, t, d = curve.project(p[verts])
        cand = (d[ia] <= tol) & (d[ib] <= tol)
        if labels is not None:
            cand &= labels == curve_labels[c]
        idx = np.flatnonzero(cand)
        if not len(idx):
            continue
        _, _, mid = curve.project(0.5 * (p[e[idx, 0]] + p[e[idx, 1]]))
        dt = t[ib[idx]] - t[ia[idx]]
        period = curve.t_end - curve.t_start
        if curve.closed:
            dt = np.mod(dt + 0.5 * abs(period), abs(period)) - 0.5 * abs(period)
        forward = dt * np.sign(period) > 0
        runs = np.where(forward, sides[c, 0] >= 0, sides[c, 1] >= 0)
        sc = mid + np.where(runs, 0.0, penalty)  # the direction first, then the midpoint
        better = sc < score[idx]
        best[idx[better]], score[idx[better]] = c, sc[better]
    if np.any(best < 0):
        i = int(np.flatnonzero(best < 0)[0])
        a, b = e[i]
        which = "" if labels is None else f" labelled {labels[i]}"
        raise ValueError(f"edge {i} (points {a} to {b}, {p[a].tolist()} to {p[b].tolist()}) lies on no "
                         f"curve{which} of the domain (tolerance {tol:g})")
    return np.column_stack([e, best])


def fit_report(domain, mesh, hausdorff: float | None = None) -> dict:
    """The fit of `mesh` (its boundary and interface edges) to `domain`.

    Returns a dict: ``on_curve`` the largest distance of an edge's end from its curve,
    relative to the curve's radius for arcs and to the domain's diameter otherwise;
    ``hausdorff`` the largest distance of a curve from the chord of an edge on it;
    ``hausdorff_bound`` the bound it is compared with (`hausdorff`, default 0.01 times the
    diameter: RemeshOptions' default); ``area_error`` |mesh area - domain area|;
    ``area_allowance`` what the bound allows of it (the bound times the length of the
    chords on curves that are not lines); ``corners`` the number of vertices at curve ends (not counting the
    seams of periodic curves, `Curve.periodic`).
    """
    bound = 0.01 * domain.diameter if hausdorff is None else float(hausdorff)
    edges = mesh.boundary_edges
    if len(mesh.interface_edges):
        edges = np.vstack([edges, mesh.interface_edges])
    ec = domain.assign_curves(mesh.points, edges)
    p = mesh.points
    on_curve, deviation, curved_length = 0.0, 0.0, 0.0
    ends = []
    for c, curve in enumerate(domain.curves):
        rows = ec[ec[:, 2] == c]
        if not len(rows):
            continue
        _, t, d = curve.project(p[rows[:, :2].ravel()])
        scale = curve.radius if isinstance(curve, Arc) else domain.diameter
        on_curve = max(on_curve, float(d.max() / scale))
        ta, tb = _end_parameters(curve, *t.reshape(-1, 2).T)
        deviation = max(deviation, float(curve.chord_deviation(ta, tb).max()))
        if not isinstance(curve, Line):
            curved_length += float(np.linalg.norm(p[rows[:, 1]] - p[rows[:, 0]], axis=1).sum())
        if not curve.periodic:  # a periodic curve's seam is no corner
            ends += [curve.start, curve.end]
    tol = 1e-9 * domain.diameter
    corner = np.zeros(mesh.n_points, dtype=bool)
    for q in ends:
        corner |= np.hypot(*(p - q).T) <= tol
    return {"on_curve": on_curve, "hausdorff": deviation, "hausdorff_bound": bound,
            "area_error": abs(float(mesh.areas.sum()) - domain.area), "area_allowance": bound * curved_length,
            "corners": int(corner.sum())}


def subdomain_of(domain, points) -> np.ndarray:
    """(n,) int64: the label of the subdomain each point lies in (-1 outside), tested
    against polygons of `LABEL_SAMPLES` points per curve (within about 1e-7 of the curves
    for a unit circle)."""
    q = np.atleast_2d(np.asarray(points, dtype=np.float64))
    out = np.full(len(q), -1, dtype=np.int64)
    for s in domain.subdomains:
        inside = None
        for k, loop in enumerate(s.loops):
            parts = []
            for c, r in loop:
                curve = domain.curves[c]
                x = curve.evaluate(np.linspace(curve.t_start, curve.t_end, LABEL_SAMPLES))
                parts.append((x[::-1] if r else x)[:-1])
            ring = np.vstack(parts)
            hit = inside_polygon(q, ring)
            inside = hit if k == 0 else inside & ~hit
        out[inside] = s.label
    return out
