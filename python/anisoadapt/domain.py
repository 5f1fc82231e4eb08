"""The geometry a mesh lives on: labelled curves closed into loops around labelled subdomains.

A `Domain` holds

* ``curves``: `anisoadapt.curves` objects (Line, Arc, Spline), each with one label
  (``curve_labels``: the boundary-condition tag of a boundary curve, or of an interface);
* ``subdomains``: `Subdomain(label, loops)`; each loop a closed chain of
  ``(curve index, reversed)`` pairs oriented with the subdomain on its left: the first loop
  is the outer one (counter-clockwise), the others are holes (clockwise). An interface curve
  belongs to two subdomains, once in each direction.

Constructors: `Domain.polygon`, `Domain.rectangle`, `Domain.disc`, `Domain.from_curves`,
`Domain.from_shapely`, `Domain.from_gmsh`, `Domain.from_mesh`. Every constructor validates
the geometry (closed loops, no crossings, holes inside their shell and apart) and raises a
ValueError that names the problem. Meshing a domain: `anisoadapt.meshing.mesh_domain`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from anisoadapt import domain_readers, fitting
from anisoadapt.curves import Arc, Curve, Line
from anisoadapt.domain_readers import (
    CORNER_TOLERANCE,
    chain_directions,
    curve_labels_of,
    oriented_loop,
    ring,
    size_of,
)
from anisoadapt.mesh_arrays import label_names_of
from anisoadapt.polylines import (
    crossing_pairs,
    inside_polygon,
    polyline_parameters,
    spacing_parameters,
)


def first_within(points: np.ndarray, tolerance: float) -> np.ndarray:
    """For each point, the smallest index of the points within `tolerance` of it (itself
    included): pairwise for up to 1024 points, else by a k-d tree (scipy, imported only
    then: a remesh of a polygon with few curves imports no scipy)."""
    if len(points) <= 1024:
        d2 = np.sum((points[:, None, :] - points[None, :, :]) ** 2, axis=-1)
        return np.argmax(d2 <= tolerance * tolerance, axis=1)
    from scipy.spatial import cKDTree

    return np.array([min(g) for g in cKDTree(points).query_ball_point(points, tolerance)])


@dataclass(frozen=True)
class Subdomain:
    """A labelled region: `loops[0]` its outer loop (counter-clockwise), the others its holes
    (clockwise), each a tuple of (curve index, reversed) with the region on its left."""

    label: int
    loops: tuple


def _oriented(curve: Curve, reverse: bool):
    """(start, end) points of a curve run in the given direction."""
    return (curve.end, curve.start) if reverse else (curve.start, curve.end)


class Domain:
    """Labelled curves and the labelled subdomains their loops bound (see the module's doc).

    Parameters
    ----------
    curves : sequence of Curve
    curve_labels : (len(curves),) int
    subdomains : sequence of Subdomain (or (label, loops) pairs)
    label_names : dict, optional
        Names of labels, {(dim, label): name}: dim 1 for curve labels, 2 for subdomain
        labels (Gmsh's physical names, from `from_gmsh`). Meshes of the domain carry them
        (`Mesh.label_names`), and ``.msh`` files store them.
    """

    def __init__(self, curves, curve_labels, subdomains, label_names=None):
        self.curves = tuple(curves)
        for i, c in enumerate(self.curves):
            if not isinstance(c, Curve):
                raise TypeError(f"curve {i} is a {type(c).__name__}, expected Line, Arc or Spline")
        labels = np.asarray(curve_labels)
        if labels.shape != (len(self.curves),):
            raise ValueError(f"curve_labels has shape {labels.shape}, expected ({len(self.curves)},) "
                             f"(one label per curve)")
        if labels.size and not np.all(np.mod(labels, 1) == 0):
            raise ValueError("curve_labels must be integers")
        self._curve_labels = labels.astype(np.int64)
        subs = []
        for s in subdomains:
            label, loops = (s.label, s.loops) if isinstance(s, Subdomain) else s
            subs.append(Subdomain(int(label), tuple(tuple((int(c), bool(r)) for c, r in loop) for loop in loops)))
        self.subdomains = tuple(subs)
        self.label_names = label_names_of(label_names)
        self._validate()

    # ------------------------------------------------------------------ constructors
    @classmethod
    def polygon(cls, shell, holes=(), labels=None, subdomain_label: int = 1) -> Domain:
        """A polygon with polygonal holes, one Line per segment.

        Parameters
        ----------
        shell : (n, 2) vertices of the outer boundary, either orientation (a repeated
            closing vertex is dropped); segment i runs from vertex i to vertex i + 1.
        holes : sequence of (m_j, 2) vertex arrays, inside the shell and apart.
        labels : the curve labels: one per segment (the shell's segments, then each hole's,
            in the order given), or one per loop (shell, then holes); default: 1 for the
            shell's segments, 2, 3, ... for each hole's.
        subdomain_label : the label of the polygon's area.
        """
        rings = [ring(shell, "shell")] + [ring(h, f"hole {i}") for i, h in enumerate(holes)]
        curves, loops = [], []
        for k, r in enumerate(rings):
            first = len(curves)
            curves += [Line(r[i], r[(i + 1) % len(r)]) for i in range(len(r))]
            loops.append(oriented_loop(curves, list(range(first, len(curves))), [False] * len(r), k == 0))
        return cls(curves, curve_labels_of(labels, [len(r) for r in rings], "segment"),
                   [Subdomain(subdomain_label, tuple(loops))])

    @classmethod
    def rectangle(cls, x0: float, x1: float, y0: float, y1: float, labels=(1, 2, 3, 4),
                  subdomain_label: int = 1) -> Domain:
        """[x0, x1] x [y0, y1]; `labels` of its sides in the order bottom (y = y0), right
        (x = x1), top, left (curves 0 to 3), or one label for all."""
        if not (np.isfinite([x0, x1, y0, y1]).all() and x1 > x0 and y1 > y0):
            raise ValueError(f"rectangle needs x0 < x1 and y0 < y1, got {x0}, {x1}, {y0}, {y1}")
        labels = np.broadcast_to(np.asarray(labels), (4,)) if np.ndim(labels) == 0 else labels
        return cls.polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], labels=labels,
                           subdomain_label=subdomain_label)

    @classmethod
    def disc(cls, center=(0.0, 0.0), radius: float = 1.0, label: int = 1, subdomain_label: int = 1) -> Domain:
        """The disc bounded by one full circle (an Arc from angle 0 to 2 pi), labelled `label`."""
        return cls([Arc.circle(center, radius)], [label], [Subdomain(subdomain_label, (((0, False),),))])

    @classmethod
    def from_curves(cls, loops, labels=None, subdomain_label: int = 1) -> Domain:
        """One subdomain bounded by loops of curves: `loops[0]` the outer loop, the others
        holes (a single list of curves: the outer loop only). Each loop lists its curves in
        chain order; a curve whose end (not its start) meets the chain is run reversed, and
        each loop is turned to its orientation (outer counter-clockwise, holes clockwise).
        `labels`: one per curve (in the order given) or one per loop; default 1, 2, ... per
        loop. E.g. a rectangle with a circular hole: ``from_curves([[Line(a, b), Line(b, c),
        Line(c, d), Line(d, a)], [Arc.circle((0, 0), 0.5)]])``."""
        if loops and isinstance(loops[0], Curve):
            loops = [loops]
        curves, out = [], []
        for k, loop in enumerate(loops):
            loop = list(loop)
            if not loop:
                raise ValueError(f"loop {k} has no curve")
            first = len(curves)
            curves += loop
            reverse = chain_directions(loop, k)
            out.append(oriented_loop(curves, list(range(first, len(curves))), reverse, k == 0))
        return cls(curves, curve_labels_of(labels, [len(lp) for lp in loops], "curve"),
                   [Subdomain(subdomain_label, tuple(out))])

    @classmethod
    def from_shapely(cls, geometry, labels=None) -> Domain:
        """A shapely Polygon (as `Domain.polygon`: the exterior, then the interiors) or
        MultiPolygon: one subdomain per polygon, labelled 1, 2, ...; without `labels`, the
        loops are labelled 1, 2, ... in order (each polygon's exterior, then its
        interiors). `labels`: one per segment or one per loop, over all polygons in order."""
        curves, sizes, subdomains = domain_readers.from_shapely(geometry)
        return cls(curves, curve_labels_of(labels, sizes, "segment"), subdomains)

    @classmethod
    def from_gmsh(cls, source=None, spline_pieces: int = 256) -> Domain:
        """The plane surfaces of a gmsh model: `source` a .geo, .geo_unrolled, .brep or
        .step path, or None for the calling process's current gmsh model (gmsh is
        initialised and finalised here only if it was not initialised already).

        Curve labels are the curves' physical groups, subdomain labels the surfaces', the
        entity tags where there is none (the first group where there are several). Curves
        become Lines where gmsh's type is "Line", Arcs where the curve is a circle or an arc
        of one ("Circle", or an "Ellipse" with equal axes), otherwise Hermite Splines with
        `spline_pieces` pieces from gmsh's parametrisation. The loops come from
        ``gmsh.model.getBoundary([(2, s)], oriented=True)``. The names of the physical
        curves and surfaces become `label_names`."""
        curves, labels, subdomains, names = domain_readers.from_gmsh(source, spline_pieces)
        return cls(curves, labels, subdomains, names)

    @classmethod
    def from_mesh(cls, mesh, ridge_angle: float = 45.0, labels=None) -> Domain:
        """The geometry of a mesh with no CAD behind it: corners where the boundary (or an
        interface between cell labels) turns by more than `ridge_angle` degrees, where the
        edge label changes, where curves meet, and at the mesh's `Mesh.corners` and
        `Mesh.required_vertices` on the boundary or an interface (those inside a subdomain
        are not kept: logged); between corners a Line where the vertices are collinear,
        else `Spline.through` the vertices (a closed one for a loop without a corner). `labels` (b,) labels of `mesh.boundary_edges` (default: the mesh's
        `boundary_labels` if it has them and they are not all 0, else 1, 2, ... per
        boundary loop); subdomains from `mesh.cell_labels` if any (else one, label 1);
        `label_names` the mesh's `Mesh.label_names`."""
        curves, curve_labels, subdomains = domain_readers.from_mesh(mesh, ridge_angle, labels)
        return cls(curves, curve_labels, subdomains, getattr(mesh, "label_names", None))

    # ------------------------------------------------------------------ properties
    @property
    def curve_labels(self) -> np.ndarray:
        """(n_curves,) int64 label of each curve."""
        return self._curve_labels.copy()

    @property
    def subdomain_labels(self) -> np.ndarray:
        """(n_subdomains,) int64 label of each subdomain."""
        return np.array([s.label for s in self.subdomains], dtype=np.int64)

    @property
    def area(self) -> float:
        """Total area by Green's formula over the loops (exact for lines and arcs)."""
        return float(sum(self.subdomain_area(i) for i in range(len(self.subdomains))))

    def subdomain_area(self, index: int) -> float:
        return float(sum(self._loop_area(loop) for loop in self.subdomains[index].loops))

    def _loop_area(self, loop) -> float:
        return sum(-self.curves[c].green() if r else self.curves[c].green() for c, r in loop)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) of the curves (from a dense sampling of arcs and splines)."""
        p = self._dense_points()
        return float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()), float(p[:, 1].max())

    @functools.cached_property
    def diameter(self) -> float:
        """Largest distance between two points of the domain (from a dense sampling of its
        curves: 1e-5 relative)."""
        p = self._dense_points()
        if len(p) > 1024:  # the same maximum over the hull's vertices (scipy imported only then)
            from scipy.spatial import ConvexHull

            p = p[ConvexHull(p).vertices]
        h = p
        d = h[:, None, :] - h[None, :, :]
        return float(np.sqrt(np.max(np.sum(d * d, axis=-1))))

    def _dense_points(self) -> np.ndarray:
        pts = [c.evaluate(polyline_parameters(c, 1024)) for c in self.curves]
        return np.vstack(pts)

    def core_curves(self) -> list[tuple[int, np.ndarray]]:
        """The curves as the core takes them: a list of (kind, data) (see anisoadapt.curves)."""
        return [c.core() for c in self.curves]

    @property
    def interface_curves(self) -> np.ndarray:
        """Indices of the curves that two subdomains share."""
        uses = np.zeros(len(self.curves), dtype=int)
        for s in self.subdomains:
            for loop in s.loops:
                for c, _ in loop:
                    uses[c] += 1
        return np.flatnonzero(uses == 2)

    def curve_sides(self) -> np.ndarray:
        """(n_curves, 2) int64: the subdomain index on the left and on the right of each
        curve run from its start to its end, -1 outside."""
        sides = np.full((len(self.curves), 2), -1, dtype=np.int64)
        for k, s in enumerate(self.subdomains):
            for loop in s.loops:
                for c, r in loop:
                    sides[c, int(r)] = k
        return sides

    def sample(self, spacing: float) -> list[np.ndarray]:
        """Points about `spacing` apart on each curve, both ends included, each chord within
        0.01 spacing of its curve (`polylines.spacing_parameters`): a list of (n_i, 2)
        arrays, in the order of the curves."""
        if not (np.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be > 0, got {spacing!r}")
        return [c.evaluate(spacing_parameters(c, spacing, 0.01 * spacing)) for c in self.curves]

    # ------------------------------------------------------------------ meshes
    def assign_curves(self, points, edges=None, labels=None, tolerance: float | None = None) -> np.ndarray:
        """The curve of each edge of a mesh of this domain: (k, 3) int64 [a, b, curve].

        Parameters
        ----------
        points : (n, 2) vertices, or a Mesh (then `edges` defaults to its boundary edges,
            and its `interface_edges` if it has any).
        edges : (k, 2) vertex pairs: boundary edges with the domain on their left, and
            interface edges (either way).
        labels : (k,) optional curve labels of the edges; only curves with the edge's
            label are candidates.
        tolerance : distance within which a vertex lies on a curve (default 1e-6 times
            the diameter).

        An edge goes to a curve on which both its ends lie; among several, one whose loop
        runs from a to b (the domain on the left), then the one nearest the edge's
        midpoint. Raises ValueError naming an edge that lies on no curve.
        """
        return fitting.assign_curves(self, points, edges, labels, tolerance)

    def fit(self, mesh, hausdorff: float | None = None) -> dict:
        """How well `mesh` fits the domain: `anisoadapt.fitting.fit_report` (boundary
        vertices' distance to their curves, chords' distance to the curves against the
        Hausdorff bound, area error and what the bound allows, corners)."""
        return fitting.fit_report(self, mesh, hausdorff)

    def subdomain_of(self, points) -> np.ndarray:
        """(n,) label of the subdomain each point lies in, -1 outside (`fitting.subdomain_of`)."""
        return fitting.subdomain_of(self, points)

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        if not self.subdomains:
            raise ValueError("a Domain needs at least one subdomain")
        n, uses = len(self.curves), {}
        for k, sub in enumerate(self.subdomains):
            if not sub.loops:
                raise ValueError(f"subdomain {k} (label {sub.label}) has no loop")
            for lp, loop in enumerate(sub.loops):
                if not loop:
                    raise ValueError(f"loop {lp} of subdomain {k} is empty")
                for c, r in loop:
                    if not 0 <= c < n:
                        raise ValueError(f"loop {lp} of subdomain {k} uses curve {c}, expected 0 to {n - 1}")
                    if (c, r) in uses:
                        raise ValueError(f"curve {c} is used twice in the same direction (loop {lp} of "
                                         f"subdomain {k} and loop {uses[c, r][1]} of subdomain {uses[c, r][0]})")
                    uses[c, r] = (k, lp)
        unused = [c for c in range(n) if (c, False) not in uses and (c, True) not in uses]
        if unused:
            raise ValueError(f"curve {unused[0]} belongs to no loop")
        self._where = {c: kl for (c, _), kl in sorted(uses.items(), reverse=True)}
        self._tolerance = CORNER_TOLERANCE * size_of(self.curves)
        self._check_closed()
        self._check_crossings()
        self._check_orientation()
        self._check_nesting()

    def _check_closed(self) -> None:
        for k, sub in enumerate(self.subdomains):
            for lp, loop in enumerate(sub.loops):
                for (c0, r0), (c1, r1) in zip(loop, loop[1:] + loop[:1], strict=True):
                    end, start = _oriented(self.curves[c0], r0)[1], _oriented(self.curves[c1], r1)[0]
                    if np.linalg.norm(end - start) > self._tolerance:
                        raise ValueError(
                            f"open loop: loop {lp} of subdomain {k} is not closed: curve {c0} ends at "
                            f"{end.tolist()} but the next, curve {c1}, starts at {start.tolist()}")

    def _check_orientation(self) -> None:
        for k, sub in enumerate(self.subdomains):
            for lp, loop in enumerate(sub.loops):
                a = self._loop_area(loop)
                name = "the outer loop" if lp == 0 else f"hole {lp - 1} (loop {lp})"
                if lp == 0 and not a > 0 or lp > 0 and not a < 0:
                    want = "counter-clockwise" if lp == 0 else "clockwise"
                    raise ValueError(f"{name} of subdomain {k} has signed area {a:.6g}: it must run "
                                     f"{want} (the subdomain on its left)")

    def _polylines(self):
        """Points and segments of a polyline of every curve, with the curve of each segment;
        curve ends that coincide are one point."""
        ends = np.array([[c.start, c.end] for c in self.curves]).reshape(-1, 2)
        corner = first_within(ends, self._tolerance)
        points, segments, owner = [ends], [], []
        count = len(ends)
        for i, c in enumerate(self.curves):
            inner = c.evaluate(polyline_parameters(c)[1:-1])
            ids = np.concatenate([[corner[2 * i]], count + np.arange(len(inner)), [corner[2 * i + 1]]])
            points.append(inner)
            count += len(inner)
            segments.append(np.column_stack([ids[:-1], ids[1:]]))
            owner.append(np.full(len(ids) - 1, i))
        return np.vstack(points), np.vstack(segments), np.concatenate(owner), corner

    def _check_crossings(self) -> None:
        points, segments, owner, corner = self._polylines()
        i, j, where = crossing_pairs(points, segments, self._tolerance)
        if len(i):
            raise ValueError(self._crossing_message(owner[i[0]], owner[j[0]], where[0]))
        for sub in self.subdomains:
            seen = {}
            for loop in sub.loops:
                for c, r in loop:
                    v = corner[2 * c + (1 if r else 0)]
                    if v in seen:
                        raise ValueError(self._crossing_message(seen[v], c, points[v]))
                    seen[v] = c

    def _crossing_message(self, c0: int, c1: int, where) -> str:
        (k0, l0), (k1, l1) = self._where[c0], self._where[c1]
        near = f"near ({where[0]:.6g}, {where[1]:.6g})"
        if k0 != k1:
            return f"subdomains {k0} and {k1} overlap: curves {c0} and {c1} cross {near}"
        if l0 == l1:
            return f"self-intersecting loop: loop {l0} of subdomain {k0} crosses itself (curves {c0} and {c1}) {near}"
        if min(l0, l1) == 0:
            hole = max(l0, l1) - 1
            return f"hole {hole} of subdomain {k0} crosses the shell {near}: it lies partly outside the shell"
        return f"holes {min(l0, l1) - 1} and {max(l0, l1) - 1} of subdomain {k0} overlap: they cross {near}"

    def loop_polygon(self, subdomain: int, loop: int) -> np.ndarray:
        """(m, 2) polyline of a loop in its direction (the first point not repeated)."""
        parts = []
        for c, r in self.subdomains[subdomain].loops[loop]:
            p = self.curves[c].evaluate(polyline_parameters(self.curves[c]))
            parts.append((p[::-1] if r else p)[:-1])
        return np.vstack(parts)

    def _check_nesting(self) -> None:
        rings = [[self.loop_polygon(k, lp) for lp in range(len(sub.loops))] for k, sub in enumerate(self.subdomains)]
        for k, own in enumerate(rings):
            for h in range(1, len(own)):
                if not inside_polygon(own[h][:1], own[0])[0]:
                    raise ValueError(f"hole {h - 1} of subdomain {k} lies outside the shell")
                for g in range(1, len(own)):
                    if g != h and inside_polygon(own[h][:1], own[g])[0]:
                        raise ValueError(f"holes {h - 1} and {g - 1} of subdomain {k} overlap: "
                                         f"hole {h - 1} lies inside hole {g - 1}")
        self._check_subdomains_apart(rings)

    def _check_subdomains_apart(self, rings) -> None:
        """A subdomain with a curve of its outer loop strictly inside another one's region
        (their boundaries do not cross: that was checked before)."""
        sides = self.curve_sides()
        boxes = [(r[0].min(axis=0), r[0].max(axis=0)) for r in rings]
        for k2, other in enumerate(self.subdomains):
            for k in range(len(self.subdomains)):
                free = [c for c, _ in other.loops[0] if k not in sides[c]]
                if k2 == k or not free:
                    continue
                c = self.curves[free[0]]
                q = c.evaluate(0.5 * (c.t_start + c.t_end))[None, :]
                if np.any(q < boxes[k][0]) or np.any(q > boxes[k][1]):
                    continue
                if inside_polygon(q, rings[k][0])[0] and not any(inside_polygon(q, r)[0] for r in rings[k][1:]):
                    raise ValueError(f"subdomains {k} and {k2} overlap: subdomain {k2} lies inside subdomain "
                                     f"{k} (make its outer loop a hole of subdomain {k}, reversed)")

    def __repr__(self) -> str:
        return (f"Domain({len(self.curves)} curves, subdomains {self.subdomain_labels.tolist()}, "
                f"area {self.area:.6g})")

