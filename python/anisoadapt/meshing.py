"""Meshing a Domain: a start mesh of about N near-equilateral triangles fitted to its curves.

Each curve is cut into pieces about h = sqrt(4 A / (sqrt(3) N)) long (finer where its
chord would stray more than 0.01 h from it, at least 8 pieces a full circle); the pieces
are the constrained segments of CGAL's constrained Delaunay triangulation, seeded with an
equilateral lattice of spacing h kept 0.6 h from the segments, then refined by
Delaunay_mesher_2 (`_core.triangulate`: every angle above 20.7 degrees, every edge below
1.47 h), which fills the strip along the curves. The lattice's spacing is retried until the
count is within 5% of N. Points the mesher puts on a segment are moved onto its curve (at
the parameter interpolated along the chord), so every boundary and interface vertex is
`curve.evaluate(t)` of its curve.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from anisoadapt import _core
from anisoadapt.domain import Domain, first_within
from anisoadapt.domain_readers import CORNER_TOLERANCE
from anisoadapt.generators import MAX_ELEMENTS
from anisoadapt.mesh import Mesh, signed_areas
from anisoadapt.polylines import spacing_parameters

#: The chord of a boundary piece stays within this fraction of h of its curve.
CHORD_DEVIATION = 0.01
#: The mesher's size bound (longest edge) over the lattice spacing: what a refinement without
#: a lattice needs to make N triangles (its edges run from about 0.55 to 1 times the bound),
#: so the strip along the curves gets the lattice's density.
SIZE_FACTOR = 1.47
#: Lattice points (the seeds of the interior) stay this far (times h) from the segments:
#: beyond half a segment, so none encroaches on one (the mesher would split it).
LATTICE_CLEARANCE = 0.6
#: The size bound is retried until the count is within this fraction of the target.
COUNT_TOLERANCE = 0.05
MAX_TRIES = 5


class DomainMesh(NamedTuple):
    """A mesh of a Domain and its labels as plain arrays (`mesh_domain(return_arrays=True)`).

    mesh : the Mesh, with these labels and `domain`
    points : (n, 2) float64
    triangles : (m, 3) int64, counter-clockwise
    cell_labels : (m,) int64, the label of each triangle's subdomain
    labelled_edges : (k, 2) int64, the boundary edges (domain on their left) and the
        interface edges (in their curve's direction)
    edge_labels : (k,) int64, the label of each edge's curve
    edge_curves : (k, 3) int64, [a, b, curve index] of the same edges
    corners : (c,) int64, the vertices at curve ends (they never move)
    """

    mesh: Mesh
    points: np.ndarray
    triangles: np.ndarray
    cell_labels: np.ndarray
    labelled_edges: np.ndarray
    edge_labels: np.ndarray
    edge_curves: np.ndarray
    corners: np.ndarray


class _Boundary(NamedTuple):
    points: np.ndarray  # (p, 2) corners first, then the curves' inner points
    segments: np.ndarray  # (k, 2)
    curve: np.ndarray  # (k,) curve of each segment
    t: np.ndarray  # (k, 2) curve parameters at the segment's ends
    regions: np.ndarray  # (k, 2) subdomain index left and right of the segment, -1 outside
    n_corners: int


def mesh_domain(domain: Domain, elements: int = 1000, *, return_arrays: bool = False):
    """A triangle mesh of `domain` with about `elements` near-equilateral triangles.

    Parameters
    ----------
    domain : Domain
    elements : target number of triangles (the result lands within about 5%; a coarse
        target on a curved domain gets more, as its curves need the pieces).
    return_arrays : return a `DomainMesh` (the Mesh and the label arrays) instead of the Mesh.

    Returns
    -------
    Mesh, or DomainMesh with `return_arrays`. Every boundary and interface vertex lies on
    its curve (evaluated at its parameter), every triangle is counter-clockwise.
    """
    if not isinstance(domain, Domain):
        raise TypeError(f"domain must be an anisoadapt Domain, got {type(domain).__name__}")
    if not (np.isfinite(elements) and 2 <= elements <= MAX_ELEMENTS):
        raise ValueError(f"elements must be in [2, {MAX_ELEMENTS}], got {elements!r}")
    h = np.sqrt(4.0 * domain.area / (np.sqrt(3.0) * elements))
    boundary = discretise(domain, h)
    out = _refine_to_count(boundary, h, elements)
    arrays = _finish(domain, boundary, *out[:5])
    return arrays if return_arrays else arrays.mesh


def discretise(domain: Domain, spacing: float) -> _Boundary:
    """The curves cut into segments about `spacing` long, within CHORD_DEVIATION * spacing of
    their curves; shared curve ends are one point."""
    curves = domain.curves
    ends = np.array([[c.start, c.end] for c in curves]).reshape(-1, 2)
    scale = max(float(np.ptp(ends, axis=0).max()), domain.diameter)
    rep = first_within(ends, CORNER_TOLERANCE * scale)
    unique, corner = np.unique(rep, return_inverse=True)
    points, segments, owner, ts = [ends[unique]], [], [], []
    count = len(unique)
    for i, c in enumerate(curves):
        t = spacing_parameters(c, spacing, CHORD_DEVIATION * spacing)
        inner = c.evaluate(t[1:-1])
        ids = np.concatenate([[corner[2 * i]], count + np.arange(len(inner)), [corner[2 * i + 1]]])
        points.append(inner)
        count += len(inner)
        segments.append(np.column_stack([ids[:-1], ids[1:]]))
        owner.append(np.full(len(t) - 1, i))
        ts.append(np.column_stack([t[:-1], t[1:]]))
    owner = np.concatenate(owner)
    return _Boundary(np.vstack(points), np.vstack(segments), owner, np.vstack(ts),
                     domain.curve_sides()[owner], len(unique))


def lattice(boundary: _Boundary, spacing: float, clearance: float) -> np.ndarray:
    """(q, 2) points of the equilateral lattice of the given spacing over the boundary's
    bounding box, farther than `clearance` from every segment (a KD-tree of the segments
    sampled at spacing / 8); the core keeps those inside the domain."""
    seg = boundary.points[boundary.segments]
    pieces = max(1, int(np.ceil(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).max() / (spacing / 8))))
    u = np.arange(pieces)[:, None, None] / pieces
    dense = (seg[None, :, 0] + u * (seg[None, :, 1] - seg[None, :, 0])).reshape(-1, 2)
    lo, hi = boundary.points.min(axis=0), boundary.points.max(axis=0)
    dy = spacing * np.sqrt(3.0) / 2.0
    rows = np.arange(lo[1] + 0.5 * dy, hi[1], dy)
    cols = np.arange(lo[0] + 0.25 * spacing, hi[0], spacing)
    x = cols[None, :] + 0.5 * spacing * (np.arange(len(rows)) % 2)[:, None]
    points = np.column_stack([x.ravel(), np.repeat(rows, len(cols))])
    distance, _ = cKDTree(dense).query(points, distance_upper_bound=clearance + spacing / 16)
    return points[np.isinf(distance)]


def _refine_to_count(boundary: _Boundary, h: float, elements: int):
    """_core.triangulate of the boundary seeded with a lattice, the lattice's spacing
    retried until the count is within COUNT_TOLERANCE of `elements`; the closest try."""
    spacing, best = h, None
    cap = int(8 * elements + 4 * len(boundary.points) + 1000)
    for _ in range(MAX_TRIES):
        seeds = lattice(boundary, spacing, LATTICE_CLEARANCE * h)
        out = _core.triangulate(boundary.points, boundary.segments, SIZE_FACTOR * spacing,
                                segment_regions=boundary.regions, max_points=cap, interior_points=seeds)
        count = len(out[1])
        if best is None or abs(count - elements) < abs(len(best[1]) - elements):
            best = out
        if abs(count / elements - 1.0) <= COUNT_TOLERANCE or not out[5]:
            break
        spacing *= np.sqrt(count / elements)
    return best


def _finish(domain: Domain, boundary: _Boundary, points, triangles, regions, edges, edge_segment) -> DomainMesh:
    """Moves the mesher's points on segments onto their curves, orients the edges, labels."""
    points = np.array(points)
    n_in = len(boundary.points)
    seg_curve = boundary.curve[edge_segment]
    steiner = edges[:, 1] >= n_in
    if np.any(steiner):
        v, s = edges[steiner, 1], edge_segment[steiner]
        a, b = boundary.points[boundary.segments[s, 0]], boundary.points[boundary.segments[s, 1]]
        ab = b - a
        lam = np.clip(np.sum((points[v] - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        t = boundary.t[s, 0] + lam * (boundary.t[s, 1] - boundary.t[s, 0])
        for c in np.unique(seg_curve[steiner]):
            mine = seg_curve[steiner] == c
            points[v[mine]] = domain.curves[c].evaluate(t[mine])
    bad = np.flatnonzero(signed_areas(points, triangles) <= 0)
    if len(bad):
        raise _core.MeshTopologyError(
            f"moving the points on the curves inverted {len(bad)} triangles (first: {bad[0]}); "
            f"mesh with more elements")
    left = boundary.regions[edge_segment, 0]
    oriented = np.where((left < 0)[:, None], edges[:, ::-1], edges)
    edge_curves = np.column_stack([oriented, seg_curve]).astype(np.int64)
    cell_labels = domain.subdomain_labels[regions]
    edge_labels = domain.curve_labels[seg_curve]
    mesh = _labelled_mesh(points, triangles, cell_labels, oriented, edge_labels, domain)
    return DomainMesh(mesh, mesh.points, mesh.triangles, cell_labels, oriented.astype(np.int64),
                      edge_labels, edge_curves, np.arange(boundary.n_corners, dtype=np.int64))


def _labelled_mesh(points, triangles, cell_labels, labelled_edges, edge_labels, domain) -> Mesh:
    """The Mesh of a domain's mesh, with its labels, their names and its domain."""
    return Mesh(points, triangles, cell_labels=cell_labels, labelled_edges=labelled_edges, edge_labels=edge_labels,
                domain=domain, label_names=domain.label_names)
