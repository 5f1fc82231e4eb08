"""Where a Domain's curves and loops come from: vertex rings, shapely polygons, a gmsh model,
a mesh with no CAD. Each reader returns the parts of a Domain, (curves, curve labels,
subdomains as (label, loops) pairs), which `anisoadapt.domain.Domain` validates; gmsh and
shapely are optional (gmsh imported here only when it is used, shapely never: its
geometries are read through their attributes)."""

from __future__ import annotations

import itertools
import logging
from pathlib import Path

import numpy as np

from anisoadapt.curves import Arc, Line, Spline
from anisoadapt.mesh_arrays import edge_keys, find_keys, half_edges
from anisoadapt.polylines import inside_polygon, polyline_parameters

log = logging.getLogger("anisoadapt")

#: Curve ends closer than this times the domain's size are the same corner.
CORNER_TOLERANCE = 1e-9
#: Relative spread of the distances to the centre below which gmsh's curve is an Arc.
ARC_TOLERANCE = 1e-11
GMSH_SUFFIXES = (".geo", ".geo_unrolled", ".brep", ".step", ".stp", ".iges", ".igs")


def ring(vertices, name: str) -> np.ndarray:
    p = np.asarray(vertices, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} has shape {p.shape}, expected (n, 2)")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} has non-finite vertices")
    if len(p) > 1 and np.all(p[0] == p[-1]):
        p = p[:-1]
    if len(p) < 3:
        raise ValueError(f"{name} needs at least 3 vertices, got {len(p)}")
    same = np.flatnonzero(np.all(p == np.roll(p, -1, axis=0), axis=1))
    if len(same):
        i = int(same[0])
        raise ValueError(f"{name} has repeated points {i} and {(i + 1) % len(p)} at {p[i].tolist()}")
    return p


def oriented_loop(curves, indices, reverse, outer: bool) -> tuple:
    """The loop of the given curves (run reversed where asked) turned to run
    counter-clockwise (outer) or clockwise (hole)."""
    loop = list(zip(indices, reverse, strict=True))
    area = sum(-curves[c].green() if r else curves[c].green() for c, r in loop)
    if area != 0 and (area > 0) != outer:  # zero: the Domain's validation names the problem
        loop = [(c, not r) for c, r in reversed(loop)]
    return tuple(loop)


def chain_directions(loop, k: int) -> list[bool]:
    """Whether each curve of a loop given in chain order runs reversed."""
    if len(loop) == 1:
        return [False]
    scale = max(float(np.ptp(np.array([[c.start, c.end] for c in loop]).reshape(-1, 2), axis=0).max()), 1e-300)

    def meets(p, q):
        return np.linalg.norm(p - q) <= CORNER_TOLERANCE * scale

    first, second = loop[0], loop[1]
    reverse = [not (meets(first.end, second.start) or meets(first.end, second.end))]
    at = first.start if reverse[0] else first.end
    for i, c in enumerate(loop[1:], start=1):
        if meets(c.start, at):
            reverse.append(False)
        elif meets(c.end, at):
            reverse.append(True)
        else:
            raise ValueError(f"open loop: loop {k} is not a chain: curve {i} touches neither end of "
                             f"curve {i - 1} at {at.tolist()}")
        at = c.start if reverse[-1] else c.end
    return reverse


def curve_labels_of(labels, sizes, what: str) -> np.ndarray:
    """Labels given one per curve (`what`) or one per loop, or by default 1, 2, ... per loop."""
    per_loop = np.arange(1, len(sizes) + 1)
    if labels is None:
        return np.repeat(per_loop, sizes)
    labels = np.asarray(labels)
    if labels.ndim == 1 and len(labels) == sum(sizes):
        return labels
    if labels.ndim == 1 and len(labels) == len(sizes):
        return np.repeat(labels, sizes)
    raise ValueError(f"labels has shape {labels.shape}, expected ({sum(sizes)},) (one per {what}) or "
                     f"({len(sizes)},) (one per loop)")


def loop_area(curves, loop) -> float:
    return sum(-curves[c].green() if r else curves[c].green() for c, r in loop)


def chain_loops(curves, items, tolerance: float) -> list[tuple]:
    """Closed loops from oriented curves (curve index, reversed) given in any order: each
    one followed by the one that starts where it ends. Raises ValueError (an open loop)."""
    ends = {it: (curves[it[0]].end, curves[it[0]].start) if it[1] else (curves[it[0]].start, curves[it[0]].end)
            for it in items}
    todo, loops = list(items), []
    while todo:
        loop = [todo.pop(0)]
        start = ends[loop[0]][0]
        while np.linalg.norm(ends[loop[-1]][1] - start) > tolerance:
            at = ends[loop[-1]][1]
            nxt = [it for it in todo if np.linalg.norm(ends[it][0] - at) <= tolerance]
            if not nxt:
                raise ValueError(f"open loop: no curve continues curve {loop[-1][0]} at {at.tolist()}")
            todo.remove(nxt[0])
            loop.append(nxt[0])
        loops.append(tuple(loop))
    return loops


def nest_loops(curves, loops) -> list[list[tuple]]:
    """Loops of one label grouped into [outer, holes...] lists: counter-clockwise loops are
    outer ones, each clockwise loop a hole of the smallest outer loop around it."""
    areas = [loop_area(curves, lp) for lp in loops]
    outers = sorted((i for i, a in enumerate(areas) if a > 0), key=lambda i: areas[i])
    groups = {i: [loops[i]] for i in outers}
    rings = {i: _ring_of(curves, loops[i]) for i in outers}
    for h, a in enumerate(areas):
        if a > 0:
            continue
        q = _ring_of(curves, loops[h])[:1]
        around = [i for i in outers if inside_polygon(q, rings[i])[0]]
        if not around:
            raise ValueError(f"a clockwise loop (curves {[c for c, _ in loops[h]]}) lies in no outer loop")
        groups[around[0]].append(loops[h])
    return [groups[i] for i in outers]


def _ring_of(curves, loop) -> np.ndarray:
    parts = []
    for c, r in loop:
        p = curves[c].evaluate(polyline_parameters(curves[c]))
        parts.append((p[::-1] if r else p)[:-1])
    return np.vstack(parts)


def size_of(curves) -> float:
    """The larger side of the curves' bounding box (from their polylines): the length that
    CORNER_TOLERANCE is relative to."""
    p = np.vstack([c.evaluate(polyline_parameters(c)) for c in curves])
    return max(float(np.ptp(p, axis=0).max()), 1e-300)


# --------------------------------------------------------------------------- shapely
def from_shapely(geometry):
    """-> (curves, loop sizes, subdomains): one subdomain per polygon, labelled 1, 2, ..."""
    kind = getattr(geometry, "geom_type", None)
    if kind not in ("Polygon", "MultiPolygon"):
        raise ValueError(f"from_shapely takes a shapely Polygon or MultiPolygon, got {kind or type(geometry).__name__}")
    polygons = list(geometry.geoms) if kind == "MultiPolygon" else [geometry]
    curves, sizes, subdomains = [], [], []
    for k, poly in enumerate(polygons):
        if poly.is_empty:
            raise ValueError(f"polygon {k} is empty")
        rings = [ring(np.asarray(poly.exterior.coords)[:, :2], f"the exterior of polygon {k}")]
        rings += [ring(np.asarray(r.coords)[:, :2], f"interior {j} of polygon {k}") for j, r in enumerate(poly.interiors)]
        loops = []
        for j, r in enumerate(rings):
            first = len(curves)
            curves += [Line(r[i], r[(i + 1) % len(r)]) for i in range(len(r))]
            loops.append(oriented_loop(curves, list(range(first, len(curves))), [False] * len(r), j == 0))
            sizes.append(len(r))
        subdomains.append((k + 1, tuple(loops)))
    return curves, sizes, subdomains


# --------------------------------------------------------------------------- gmsh
def from_gmsh(source, spline_pieces: int):
    """-> (curves, curve labels, subdomains, {(dim, label): name}) of the plane surfaces of
    a gmsh model, the names those of its physical curves and surfaces."""
    try:
        import gmsh
    except ImportError as error:
        raise ImportError("Domain.from_gmsh needs the gmsh package (pip install gmsh)") from error
    own = not gmsh.isInitialized()
    if own:
        # not interruptible: gmsh would set SIGINT to its default action (kill the
        # process) and leave it so, and Ctrl-C in a later remesh would lose the mesh
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
    previous = None
    try:
        if source is not None:
            path = Path(source)
            if not path.is_file():
                raise ValueError(f"gmsh file {str(path)!r} does not exist")
            if path.suffix.lower() not in GMSH_SUFFIXES:
                raise ValueError(f"gmsh file {str(path)!r}: expected one of {', '.join(GMSH_SUFFIXES)}")
            if not own:
                previous = gmsh.model.getCurrent()
            try:
                gmsh.open(str(path))
            except Exception as error:  # gmsh raises a bare Exception with its last error
                raise ValueError(f"gmsh could not load {str(path)!r}: {error}") from error
        where = "the current gmsh model" if source is None else repr(str(source))
        return _read_gmsh_model(gmsh, spline_pieces, where)
    finally:
        if own:
            gmsh.finalize()
        elif source is not None:
            gmsh.model.remove()
            if previous:
                gmsh.model.setCurrent(previous)


def _gmsh_label(gmsh, dim: int, tag: int) -> int:
    groups = gmsh.model.getPhysicalGroupsForEntity(dim, tag)
    return int(groups[0]) if len(groups) else int(tag)


def _read_gmsh_model(gmsh, spline_pieces: int, where: str):
    surfaces = [tag for _, tag in gmsh.model.getEntities(2)]
    if not surfaces:
        raise ValueError(f"{where} has no surface (a Domain is read from gmsh's plane surfaces)")
    boundaries = {s: gmsh.model.getBoundary([(2, s)], combined=False, oriented=True) for s in surfaces}
    tags = sorted({abs(t) for b in boundaries.values() for _, t in b})
    curves = [_gmsh_curve(gmsh, t, spline_pieces) for t in tags]
    index = {t: i for i, t in enumerate(tags)}
    tolerance = CORNER_TOLERANCE * size_of(curves)
    subdomains = []
    for s in surfaces:
        items = [(index[abs(t)], t < 0) for _, t in boundaries[s]]
        loops = chain_loops(curves, items, tolerance)
        areas = [loop_area(curves, lp) for lp in loops]
        outer = int(np.argmax(np.abs(areas)))
        loops = [loops[outer]] + [lp for i, lp in enumerate(loops) if i != outer]
        loops = [lp if (loop_area(curves, lp) > 0) == (i == 0) else tuple((c, not r) for c, r in reversed(lp))
                 for i, lp in enumerate(loops)]
        subdomains.append((_gmsh_label(gmsh, 2, s), tuple(loops)))
    names = {(dim, tag): gmsh.model.getPhysicalName(dim, tag) for dim, tag in gmsh.model.getPhysicalGroups()
             if dim in (1, 2)}
    return curves, [_gmsh_label(gmsh, 1, t) for t in tags], subdomains, {k: v for k, v in names.items() if v}


def _gmsh_curve(gmsh, tag: int, pieces: int):
    """A gmsh curve as a Line, an Arc or a Hermite Spline in gmsh's parametrisation."""
    kind = gmsh.model.getType(1, tag)
    lo, hi = (float(v[0]) for v in gmsh.model.getParametrizationBounds(1, tag))
    t = np.array([lo, hi]) if kind == "Line" else np.linspace(lo, hi, pieces + 1)
    xyz = np.reshape(gmsh.model.getValue(1, tag, t), (-1, 3))
    scale = max(float(np.ptp(xyz[:, :2], axis=0).max()), float(np.abs(xyz[:, :2]).max()), 1e-300)
    if np.abs(xyz[:, 2]).max() > 1e-12 * scale:
        raise ValueError(f"gmsh curve {tag} is not in the plane z = 0")
    p = xyz[:, :2]
    if np.linalg.norm(p[-1] - p[0]) <= CORNER_TOLERANCE * scale:
        p[-1] = p[0]  # a closed curve: exactly (a Spline is closed when P_0 == P_K)
    if kind == "Line":
        return Line(p[0], p[1])
    if kind in ("Circle", "Ellipse"):
        arc = _as_arc(p)
        if arc is not None:
            return arc
    d = np.reshape(gmsh.model.getDerivative(1, tag, t), (-1, 3))[:, :2]
    return Spline(p, d, t)


def _as_arc(p: np.ndarray):
    """The Arc through the sampled points p (n, 2), if they are equidistant from the centre
    of the circle through three of them; else None."""
    n = len(p)
    a, b, c = p[0], p[n // 3], p[(2 * n) // 3]
    ab, ac = b - a, c - a
    den = 2.0 * (ab[0] * ac[1] - ab[1] * ac[0])
    if den == 0:
        return None
    center = a + np.array([ac[1] * ab @ ab - ab[1] * ac @ ac, ab[0] * ac @ ac - ac[0] * ab @ ab]) / den
    r = np.linalg.norm(p - center, axis=1)
    if np.ptp(r) > ARC_TOLERANCE * r.mean():
        return None
    theta = np.unwrap(np.arctan2(p[:, 1] - center[1], p[:, 0] - center[0]))
    t0, t1 = float(theta[0]), float(theta[-1])
    if abs(abs(t1 - t0) - 2 * np.pi) < 1e-9:
        t1 = t0 + np.copysign(2 * np.pi, t1 - t0)
    return Arc(center, float(r.mean()), t0, t1)


# --------------------------------------------------------------------------- a mesh
def from_mesh(mesh, ridge_angle: float, labels):
    """-> (curves, curve labels, subdomains) of a mesh's boundary and label interfaces."""
    if not (0.0 <= ridge_angle <= 180.0):
        raise ValueError(f"ridge_angle must be in [0, 180] degrees, got {ridge_angle!r}")
    p, tri = mesh.points, mesh.triangles
    n = np.int64(max(len(p), 1))
    cells = getattr(mesh, "cell_labels", None)
    cells = np.ones(len(tri), np.int64) if cells is None or not np.any(cells) else np.asarray(cells, np.int64)
    half = half_edges(tri)
    owner = cells[np.tile(np.arange(len(tri)), 3)]
    key = half[:, 0] * n + half[:, 1]
    twin, has_twin = find_keys(key, half[:, 1] * n + half[:, 0])
    twin_label = np.where(has_twin, owner[twin], -1)
    boundary = ~has_twin
    interface = has_twin & (twin_label != owner)
    edges = np.vstack([half[boundary], half[interface & (half[:, 0] < half[:, 1])]])
    directed = np.concatenate([np.ones(boundary.sum(), bool), np.zeros(len(edges) - boundary.sum(), bool)])
    n_boundary = int(boundary.sum())
    edge_labels = _mesh_edge_labels(mesh, edges, n_boundary, labels, n)
    if not np.any(edge_labels[:n_boundary]):  # no boundary labels: 1, 2, ... per boundary loop
        from scipy.sparse import coo_matrix  # imported here: only a mesh without labels needs it
        from scipy.sparse.csgraph import connected_components

        graph = coo_matrix((np.ones(n_boundary), (edges[:n_boundary, 0], edges[:n_boundary, 1])),
                           shape=(len(p), len(p)))
        _, component = connected_components(graph, directed=True, connection="weak")
        _, number = np.unique(component[edges[:n_boundary, 0]], return_inverse=True)
        edge_labels[:n_boundary] = number + 1
    kept = np.asarray(getattr(mesh, "kept_vertices", ()), dtype=np.int64)
    inside = np.setdiff1d(kept, edges.ravel())
    if len(inside):
        log.warning("Domain.from_mesh: %d corners or required vertices (the first %d) lie on no boundary or "
                    "interface: no curve passes there, the domain does not keep them", len(inside), inside[0])
    chains = _chains(p, edges, directed, edge_labels, ridge_angle, set(kept.tolist()))
    curves, curve_labels, side = [], [], {}
    for verts, first_edge, smooth in chains:
        curves.append(_chain_curve(p[verts], smooth))
        curve_labels.append(int(edge_labels[first_edge]))
        for u, v in itertools.pairwise(verts):
            side[u * n + v], side[v * n + u] = (len(curves) - 1, False), (len(curves) - 1, True)
    tolerance = CORNER_TOLERANCE * size_of(curves)
    subdomains = []
    for label in np.unique(owner[boundary | interface]):
        mine = (boundary | interface) & (owner == label)
        items = sorted({side[k] for k in key[mine]})
        for group in nest_loops(curves, chain_loops(curves, items, tolerance)):
            subdomains.append((int(label), tuple(group)))
    return curves, curve_labels, subdomains


def _mesh_edge_labels(mesh, edges, n_boundary, labels, n):
    """Labels of the boundary edges (given, or the mesh's boundary_labels), then of the
    interface edges (the mesh's edge_labels where it has them), 0 where none."""
    out = np.zeros(len(edges), np.int64)
    bkey = mesh.boundary_edges[:, 0] * n + mesh.boundary_edges[:, 1]
    if labels is None:
        labels = getattr(mesh, "boundary_labels", None)
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != (len(bkey),):
            raise ValueError(f"labels has shape {labels.shape}, expected ({len(bkey)},) (one per boundary edge)")
        order = np.argsort(bkey)
        out[:n_boundary] = labels[order][np.searchsorted(bkey[order], edges[:n_boundary, 0] * n + edges[:n_boundary, 1])]
    known, values = getattr(mesh, "labelled_edges", None), getattr(mesh, "edge_labels", None)
    if known is not None and values is not None and len(known) and len(edges) > n_boundary:
        at, hit = find_keys(edge_keys(np.asarray(known), n), edge_keys(edges[n_boundary:], n))
        out[n_boundary:] = np.where(hit, np.asarray(values)[at], 0)
    return out


def _chains(p, edges, directed, labels, ridge_angle, kept):
    """Vertex chains between corners: [(vertices, index of its first edge)], boundary
    chains along the edges' direction, then the corner-free cycles. Corners: the vertices
    of `kept` on the edges, those where the edges turn by more than `ridge_angle` or their
    label changes, and those in other than two edges."""
    nbr = {}
    for i, (u, v) in enumerate(edges):
        nbr.setdefault(u, []).append((v, i, True))
        nbr.setdefault(v, []).append((u, i, not directed[i]))
    corner = kept & nbr.keys()
    cos_ridge = np.cos(np.radians(ridge_angle))
    for v, around in nbr.items():
        if len(around) != 2:
            corner.add(v)
            continue
        (w, i, _), (x, j, _) = around
        d1, d2 = p[v] - p[w], p[x] - p[v]
        turn = d1 @ d2 / (np.linalg.norm(d1) * np.linalg.norm(d2))
        if turn < cos_ridge or labels[i] != labels[j]:
            corner.add(v)
    used = np.zeros(len(edges), bool)

    def walk(start, first, edge):
        verts, at = [start, first], first
        used[edge] = True
        while at not in corner and at != start:
            nxt = [(x, i) for x, i, _ in nbr[at] if not used[i]]
            if not nxt:
                break
            at, e = nxt[0]
            used[e] = True
            verts.append(at)
        return np.array(verts), edge, start not in corner

    chains = [walk(c, x, i) for c in sorted(corner) for x, i, out in nbr[c] if out and not used[i]]
    for i in np.flatnonzero(~used):
        if not used[i]:
            u, v = edges[i]
            chains.append(walk(u, v, i))
    return chains


def _chain_curve(points, smooth: bool):
    """A Line through collinear points, else the Hermite spline through them (a closed,
    smooth one for a cycle without a corner, `smooth`)."""
    a, b = points[0], points[-1]
    if len(points) == 2:
        return Line(a, b)
    d = b - a
    length = np.linalg.norm(d)
    if length > 0:
        off = np.abs((points[:, 0] - a[0]) * d[1] - (points[:, 1] - a[1]) * d[0]) / length
        along = (points - a) @ d / length
        if off.max() <= 1e-10 * length and np.all(np.diff(along) > 0):
            return Line(a, b)
    return Spline.through(points, closed=smooth)
