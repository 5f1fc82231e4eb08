"""Curves as polylines: the parameters that discretise a curve, and the polyline tests a
Domain's validation needs (segment crossings, point in polygon), vectorised with numpy."""

from __future__ import annotations

import numpy as np

from anisoadapt.curves import TWO_PI, Arc, Curve, Line

#: Cap on the candidate pairs examined at once by `crossing_pairs` (memory).
_PAIR_CHUNK = 4_000_000


def polyline_parameters(curve: Curve, arc_segments: int = 64, spline_segments: int = 4) -> np.ndarray:
    """Parameters of a fixed-resolution polyline of the curve: the two ends of a Line,
    `arc_segments` per full turn of an Arc (at least 4), `spline_segments` per spline piece."""
    if isinstance(curve, Line):
        return np.array([0.0, 1.0])
    if isinstance(curve, Arc):
        n = max(4, int(np.ceil(arc_segments * abs(curve.sweep) / TWO_PI - 1e-9)))
        return curve.parameters(n)
    s = curve.knots
    u = np.arange(spline_segments) / spline_segments
    return np.append((s[:-1, None] + u[None, :] * np.diff(s)[:, None]).ravel(), s[-1])


def spacing_parameters(curve: Curve, spacing: float, deviation: float, max_rounds: int = 40) -> np.ndarray:
    """Increasing (or, for a clockwise Arc, decreasing) parameters from t_start to t_end
    with points about `spacing` apart along the curve and every chord within `deviation`
    of the curve: uniform in angle for an Arc (at least 8 pieces a full turn), uniform in
    arc length for a Spline, whose pieces are then halved where the chord deviates more."""
    length = curve.length
    n = max(1, int(np.ceil(length / spacing - 1e-9)))
    if isinstance(curve, Line):
        return curve.parameters(n)
    if isinstance(curve, Arc):
        ratio = max(-1.0, 1.0 - deviation / curve.radius)
        step = 2.0 * np.arccos(ratio)
        turns = abs(curve.sweep) / TWO_PI
        n = max(n, int(np.ceil(abs(curve.sweep) / step - 1e-9)), int(np.ceil(8 * turns - 1e-9)))
        return curve.parameters(n)
    if curve.closed:
        n = max(n, 3)
    fine = polyline_parameters(curve, spline_segments=16)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve.evaluate(fine), axis=0), axis=1))])
    t = np.interp(np.linspace(0.0, arc[-1], n + 1), arc, fine)
    t[0], t[-1] = curve.t_start, curve.t_end
    for _ in range(max_rounds):
        bad = np.flatnonzero(curve.chord_deviation(t[:-1], t[1:]) > deviation)
        if not len(bad):
            return t
        t = np.sort(np.concatenate([t, 0.5 * (t[bad] + t[bad + 1])]))
    raise ValueError(f"could not discretise {curve!r} within a chord deviation of {deviation:g}")


def inside_polygon(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """(n,) bool: points (n, 2) strictly inside the closed polygon `ring` (m, 2), its last
    point joined back to the first (crossing number; points on the ring either way)."""
    q = np.atleast_2d(np.asarray(points, dtype=np.float64))
    a, b = ring, np.roll(ring, -1, axis=0)
    inside = np.zeros(len(q), dtype=bool)
    for k in range(0, len(q), 256):
        qx, qy = q[k:k + 256, :1], q[k:k + 256, 1:]
        straddle = (a[None, :, 1] > qy) != (b[None, :, 1] > qy)
        dy = np.where(b[:, 1] != a[:, 1], b[:, 1] - a[:, 1], 1.0)
        x = a[None, :, 0] + (qy - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / dy[None, :]
        inside[k:k + 256] = np.count_nonzero(straddle & (qx < x), axis=1) % 2 == 1
    return inside


def _candidate_pairs(lo: np.ndarray, hi: np.ndarray):
    """Index pairs (i, j), i != j, of the boxes [lo, hi] (m, 2) that overlap: a sweep along
    x (sorted by lower x, each box paired with the later ones that start before it ends),
    then the y test; yielded in chunks."""
    m = len(lo)
    order = np.argsort(lo[:, 0], kind="stable")
    start = lo[order, 0]
    end = np.searchsorted(start, hi[order, 0], side="right")
    counts = np.maximum(end - np.arange(m) - 1, 0)
    bounds = np.concatenate([[0], np.cumsum(counts)])
    first = 0
    while first < m:
        last = int(np.searchsorted(bounds, bounds[first] + _PAIR_CHUNK, side="right"))
        last = max(last - 1, first + 1)
        c = counts[first:last]
        i = np.repeat(np.arange(first, last), c)
        j = i + 1 + np.arange(len(i)) - np.repeat(bounds[first:last] - bounds[first], c)
        a, b = order[i], order[j]
        keep = (lo[a, 1] <= hi[b, 1]) & (lo[b, 1] <= hi[a, 1])
        yield a[keep], b[keep]
        first = last


def crossing_pairs(points: np.ndarray, segments: np.ndarray, tolerance: float):
    """Pairs of segments (index pairs into `points`) that meet where they should not: a
    crossing or touch of two segments with no common vertex, or an overlap of two that
    share one (a fold back) or both. Returns (i (p,), j (p,), where (p, 2)): the pairs and
    a point near each meeting. `tolerance` is the distance below which points count as
    on a segment."""
    a, b = points[segments[:, 0]], points[segments[:, 1]]
    lo, hi = np.minimum(a, b) - tolerance, np.maximum(a, b) + tolerance
    found_i, found_j, found_p = [], [], []
    for i, j in _candidate_pairs(lo, hi):
        hit, where = _meet(a[i], b[i], a[j], b[j], segments[i], segments[j], tolerance)
        found_i.append(i[hit]), found_j.append(j[hit]), found_p.append(where[hit])
    if not found_i:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2))
    return np.concatenate(found_i), np.concatenate(found_j), np.concatenate(found_p)


def _cross(u, v):
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _meet(p, q, r, s, ids_pq, ids_rs, tol):
    """Vectorised test of segment pairs pq, rs (see crossing_pairs); -> (hit, where)."""
    d1, d2 = q - p, s - r
    len1 = np.maximum(np.linalg.norm(d1, axis=1), tol)
    len2 = np.maximum(np.linalg.norm(d2, axis=1), tol)
    # signed distances of each end from the other segment's line, zero within tol
    o1, o2 = _cross(d1, r - p) / len1, _cross(d1, s - p) / len1
    o3, o4 = _cross(d2, p - r) / len2, _cross(d2, q - r) / len2
    o1, o2, o3, o4 = (np.where(np.abs(o) <= tol, 0.0, o) for o in (o1, o2, o3, o4))
    shared = ((ids_pq[:, :1] == ids_rs) | (ids_pq[:, 1:] == ids_rs)).sum(axis=1)
    straddle = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    collinear = (o1 == 0) & (o2 == 0)
    # 1-D overlap along pq of the collinear ones
    u = d1 / len1[:, None]
    t_r, t_s = np.sum((r - p) * u, axis=1), np.sum((s - p) * u, axis=1)
    overlap = np.minimum(np.maximum(t_r, t_s), len1) - np.maximum(np.minimum(t_r, t_s), 0.0)
    apart = straddle & ~collinear
    hit = np.where(shared == 0, apart | (collinear & (overlap >= -tol)),
                   np.where(shared == 1, collinear & (overlap > tol), True))
    den = np.where(o3 != o4, o3 - o4, 1.0)
    where = np.where((o3 != o4)[:, None], p + (o3 / den)[:, None] * d1, 0.5 * (r + s))
    return hit, where
