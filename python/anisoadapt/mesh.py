"""The Mesh data object: plain numpy arrays, validated once, connectivity cached.

The bottom of the package's layers: a mesh knows its arrays, their derived quantities
(areas, angles, edges, boundary) and its meshio conversion, nothing else. Structured
meshes are built in `anisoadapt.generators`, pictures drawn by `anisoadapt.plot`
(``plot.show(mesh)``, ``plot.to_pyvista(mesh)``).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from dataclasses import dataclass, field
from pathlib import Path

import meshio
import numpy as np

from anisoadapt import _core
from anisoadapt.mesh_arrays import (
    check_edges,
    edge_keys,
    find_keys,
    half_edges,
    integers,
    label_names_of,
    mapped,
    min_angles,
    padding,
    signed_areas,
    usable_edges,
    vertex_set,
)

log = logging.getLogger("anisoadapt")


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangular mesh of a planar polygonal domain.

    Parameters
    ----------
    points : (n, 2) float64
        Vertex coordinates.
    triangles : (m, 3) int64
        Vertex indices of each triangle, counter-clockwise.
    point_data, cell_data : dict of str -> ndarray
        Fields with one row per vertex / per triangle.
    cell_labels : (m,) int64, optional
        A label per triangle (its subdomain: Gmsh physical surface, Medit reference);
        zeros when not given.
    labelled_edges : (k, 2) int64, optional
        Mesh edges that carry a label: boundary edges (their boundary part) and interface
        edges between subdomains; orientation is not significant, each edge at most once.
        Empty when not given.
    edge_labels : (k,) int64, optional
        The label of each labelled edge (given with `labelled_edges`).
    domain : anisoadapt.domain.Domain, optional
        The geometry the mesh lives on (its boundary and interface vertices lie on the
        domain's curves): `anisoadapt.remesh` and the polishing keep them there. Set by
        `anisoadapt.meshing.mesh_domain`, `remesh` and `adapt`; not stored in files.
    corners, required_vertices : (c,) int64, optional
        Vertices that must stay where they are, as Medit's ``Corners`` (geometric
        corners) and ``RequiredVertices`` (what MMG may neither move nor remove) say:
        `anisoadapt.domain.Domain.from_mesh` makes each one on the boundary or an
        interface a corner (a curve end), so `remesh` of a mesh without a domain keeps
        them (on another domain, those at its corners stay: `carry_from`). Sorted, each
        once; empty when not given. Stored in Medit ``.mesh`` files only.
    label_names : dict, optional
        Names of labels, {(dim, label): name}: dim 2 for `cell_labels`, 1 for
        `edge_labels` (Gmsh's physical names; written in ``.msh`` files for the labels
        the mesh has). Empty when not given.

    Label 0 means "no label": `boundary_labels` is 0 on the boundary edges that are not
    labelled, and writers store labels only for a mesh with `has_labels`.
    """

    points: np.ndarray
    triangles: np.ndarray
    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)
    cell_labels: np.ndarray | None = None
    labelled_edges: np.ndarray | None = None
    edge_labels: np.ndarray | None = None
    domain: object = field(default=None, repr=False)
    corners: np.ndarray | None = None
    required_vertices: np.ndarray | None = None
    label_names: dict = field(default_factory=dict)

    def __post_init__(self):
        p = np.asarray(self.points)
        if np.iscomplexobj(p):
            raise ValueError(f"points must be real, got dtype {p.dtype}")
        p = np.ascontiguousarray(p, dtype=np.float64)
        t = np.asarray(self.triangles)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"points has shape {p.shape}, expected (N, 2)")
        if t.ndim != 2 or t.shape[1] != 3:
            raise ValueError(f"triangles has shape {t.shape}, expected (M, 3)")
        if t.dtype == np.bool_ or not (np.issubdtype(t.dtype, np.integer) or np.issubdtype(t.dtype, np.floating)):
            raise ValueError(f"triangles must hold integer vertex indices, got dtype {t.dtype}")
        if t.size and np.issubdtype(t.dtype, np.floating) and not np.all(np.mod(t, 1) == 0):
            raise ValueError("triangles must hold integer vertex indices")
        t = np.ascontiguousarray(t, dtype=np.int64)
        if not np.all(np.isfinite(p)):
            bad = int(np.flatnonzero(~np.isfinite(p).all(axis=1))[0])
            raise ValueError(f"point {bad} is not finite: {p[bad].tolist()}")
        if t.size and (t.min() < 0 or t.max() >= len(p)):
            raise ValueError(
                f"triangles index points in [{t.min()}, {t.max()}], expected [0, {len(p) - 1}]"
            )
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "triangles", t)
        self._set_labels()

    def _set_labels(self) -> None:
        # Without labels this costs two small allocations (np.zeros is calloc'd): the
        # mesh-edge check below runs only when labelled edges are given.
        m, n = len(self.triangles), len(self.points)
        cells = np.zeros(m, dtype=np.int64) if self.cell_labels is None else integers(
            "cell_labels", self.cell_labels, (m,))
        if self.edge_labels is None and self.labelled_edges is not None:
            raise ValueError("labelled_edges given without edge_labels")
        if self.labelled_edges is None and self.edge_labels is not None:
            raise ValueError("edge_labels given without labelled_edges")
        if self.labelled_edges is None:
            edges, labels = np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
        else:
            edges = integers("labelled_edges", self.labelled_edges, (-1, 2))
            labels = integers("edge_labels", self.edge_labels, (len(edges),))
            check_edges(edges, self.triangles, n)
        object.__setattr__(self, "cell_labels", cells)
        object.__setattr__(self, "labelled_edges", edges)
        object.__setattr__(self, "edge_labels", labels)
        for name in ("corners", "required_vertices"):
            object.__setattr__(self, name, vertex_set(name, getattr(self, name), n))
        object.__setattr__(self, "label_names", label_names_of(self.label_names))

    @property
    def kept_vertices(self) -> np.ndarray:
        """(k,) int64 the `corners` and `required_vertices` together, sorted, each once."""
        return np.union1d(self.corners, self.required_vertices)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @functools.cached_property
    def areas(self) -> np.ndarray:
        """(m,) signed areas (positive for counter-clockwise triangles)."""
        return signed_areas(self.points, self.triangles)

    @functools.cached_property
    def min_angles(self) -> np.ndarray:
        """(m,) smallest angle of each triangle, in degrees."""
        return min_angles(self.points, self.triangles)

    @functools.cached_property
    def edges(self) -> np.ndarray:
        """(e, 2) int64 unique undirected edges, sorted pairs."""
        # One int64 key a pair, sorted, repeats dropped: a plain sort of one integer
        # array, where np.unique(e, axis=0) (a lexicographic sort of rows) and numpy 2's
        # hash-based 1-D np.unique are many times slower on large meshes, each an
        # uninterruptible C call.
        n = np.int64(max(self.n_points, 1))
        key = np.sort(edge_keys(half_edges(self.triangles), self.n_points))
        key = key[np.concatenate([[True], key[1:] != key[:-1]])] if len(key) else key
        return np.column_stack([key // n, key % n])

    @functools.cached_property
    def boundary_edges(self) -> np.ndarray:
        """(b, 2) int64 boundary edges, oriented with the domain on their left."""
        # The half-edges whose undirected key appears once, in half_edges' order: the keys
        # sorted (a plain sort, as in `edges`; np.unique's inverse costs twice that), the
        # lone ones found beside their neighbours, then looked up (few) by bisection.
        half = half_edges(self.triangles)
        key = edge_keys(half, self.n_points)
        s = np.sort(key)
        lone = np.ones(len(s), dtype=bool)
        repeat = s[1:] == s[:-1]
        lone[1:] &= ~repeat
        lone[:-1] &= ~repeat
        single = s[lone]
        if not len(single):
            return half[:0]
        return half[single[np.minimum(np.searchsorted(single, key), len(single) - 1)] == key]

    @property
    def has_labels(self) -> bool:
        """True when a triangle has a nonzero label or an edge is labelled."""
        return len(self.edge_labels) > 0 or bool(self.cell_labels.any())

    @functools.cached_property
    def boundary_labels(self) -> np.ndarray:
        """(b,) int64 label of each of `boundary_edges` (same order), 0 where unlabelled."""
        b = edge_keys(self.boundary_edges, self.n_points)
        out = np.zeros(len(b), dtype=np.int64)
        if len(self.edge_labels):
            at, hit = find_keys(edge_keys(self.labelled_edges, self.n_points), b)
            out[hit] = self.edge_labels[at[hit]]
        return out

    @functools.cached_property
    def _interface(self) -> np.ndarray:
        # (k,) bool: the labelled edges that are not boundary edges
        b = edge_keys(self.boundary_edges, self.n_points)
        return ~np.isin(edge_keys(self.labelled_edges, self.n_points), b)

    @property
    def interface_edges(self) -> np.ndarray:
        """(i, 2) int64 labelled edges that are interior edges (interfaces between
        subdomains, or labelled lines inside one), in `labelled_edges` order."""
        return self.labelled_edges[self._interface]

    @property
    def interface_labels(self) -> np.ndarray:
        """(i,) int64 labels of `interface_edges`."""
        return self.edge_labels[self._interface]

    def relabel(self, cells=None, edges=None) -> Mesh:
        """A copy with labels mapped and unlabelled edges dropped.

        `cells` and `edges` map old labels to new ones (a dict; labels it does not
        name are kept). Labelled edges whose label is (or becomes) 0 are removed from
        `labelled_edges`, 0 meaning no label; ``mesh.relabel()`` only does that. The
        `label_names` follow their labels (where two labels become one, the first name,
        by (dim, label), stays; a label that becomes 0 loses its name).
        """
        cell_labels = mapped(self.cell_labels, cells)
        edge_labels = mapped(self.edge_labels, edges)
        keep = edge_labels != 0
        names, maps = {}, {2: cells or {}, 1: edges or {}}
        for (dim, label), name in sorted(self.label_names.items()):
            if (new := maps[dim].get(label, label)) != 0:
                names.setdefault((dim, new), name)
        return self.replace(cell_labels=cell_labels, labelled_edges=self.labelled_edges[keep],
                            edge_labels=edge_labels[keep], label_names=names)

    @functools.cached_property
    def _boundary_info(self) -> tuple[np.ndarray, np.ndarray]:
        # The core's classification (`_core.boundary_info`, the polisher's): Python
        # classifies no boundary vertex itself.
        return _core.boundary_info(self.points, self.triangles)

    @property
    def boundary_kind(self) -> np.ndarray:
        """(n,) int8: 0 interior, 1 boundary vertex on a straight segment, 2 corner."""
        return self._boundary_info[0]

    @property
    def boundary_direction(self) -> np.ndarray:
        """(n, 2) unit tangent of the boundary at the vertices of kind 1 (the direction
        along which they may slide), zero at the others."""
        return self._boundary_info[1]

    @functools.cached_property
    def boundary_triangles(self) -> np.ndarray:
        """(m,) bool: triangles with at least one vertex on the boundary."""
        return (self.boundary_kind[self.triangles] > 0).any(axis=1)

    def check(self) -> None:
        """Raise anisoadapt.MeshTopologyError if one of these checks fails.

        With exact predicates: every point finite, every triangle counter-clockwise with
        three distinct vertices, each half-edge used once (so each edge is shared by at
        most two consistently oriented triangles), every point used, no two points
        equal. Overlaps between triangles that share no edge are not detected; total
        area against the domain's is the tests' check for that.
        """
        problems = _core.check_mesh(self.points, self.triangles)
        if problems:
            more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
            raise _core.MeshTopologyError("; ".join(problems[:3]) + more)

    def replace(self, **changes) -> Mesh:
        return dataclasses.replace(self, **changes)

    def carry_from(self, source: Mesh) -> Mesh:
        """This mesh, made from `source` (by a remesh, a polish), with what `source` says
        beyond its arrays: its `label_names` (over this mesh's own), and those of its
        `corners` and `required_vertices` that this mesh has at the same coordinates (the
        ones that were kept; the others are dropped, logged)."""
        changes = {"label_names": {**self.label_names, **source.label_names}} if source.label_names else {}
        if len(source.kept_vertices):
            # exact coordinates: complex numbers sort by x, then y
            here, lost = self.points[:, 0] + 1j * self.points[:, 1], 0
            for name in ("corners", "required_vertices"):
                q = source.points[getattr(source, name)].reshape(-1, 2)
                at, found = find_keys(here, q[:, 0] + 1j * q[:, 1])
                changes[name] = at[found]
                lost += int((~found).sum())
            if lost:
                log.warning("%d corners or required vertices were not kept (no vertex at their place)", lost)
        return self.replace(**changes) if changes else self

    # ---------------------------------------------------------------- I/O
    def to_meshio(self, dim: int = 2, labels="label"):
        """meshio.Mesh with a "triangle" block; `dim=3` pads the points with z = 0.

        A mesh with labels (`has_labels`) also gets a "line" block of its labelled
        edges (if any) and its labels as the cell data named `labels` (a name or a
        tuple of names: "label", "medit:ref", ("gmsh:physical", "gmsh:geometrical")):
        `cell_labels` on the triangles, `edge_labels` on the lines. Its other cell data
        are padded on the lines (NaN, or 0 for integer fields). A mesh without labels
        converts exactly as before labels existed.
        """
        points = self.points if dim == 2 else np.column_stack([self.points, np.zeros(self.n_points)])
        cells = [("triangle", self.triangles)]
        cell_data = {k: [v] for k, v in self.cell_data.items()}
        if self.has_labels:
            k = len(self.labelled_edges)
            names = (labels,) if isinstance(labels, str) else tuple(labels)
            for name in names:
                cell_data[name] = [self.cell_labels]
            if k:
                cells.append(("line", self.labelled_edges))
                for name, v in cell_data.items():
                    v.append(self.edge_labels if name in names else padding(np.asarray(v[0]), k))
        return meshio.Mesh(points, cells, point_data=dict(self.point_data), cell_data=cell_data)

    @classmethod
    def from_meshio(cls, m) -> Mesh:
        """Mesh of the "triangle" blocks of a meshio.Mesh, with their point and cell data.

        Labels come from the first integer cell data among `LABEL_FIELDS` ("medit:ref",
        "gmsh:physical", "gmsh:geometrical", "label"), which leaves `cell_data` (with
        "gmsh:physical", "gmsh:geometrical" goes too): `cell_labels` from the triangles,
        labelled edges from the "line" blocks. Lines that are not edges of the triangles
        are dropped, and an edge listed twice keeps its first label (both logged).
        Gmsh's node classification ``point_data["gmsh:dim_tags"]`` is dropped; with
        "gmsh:physical" labels, meshio's ``field_data`` {name: [tag, dim]} (Gmsh's
        physical names) gives `label_names`.
        """
        blocks = [i for i, c in enumerate(m.cells) if c.type == "triangle"]
        if not blocks:
            raise ValueError("the file has no triangle cells")
        lines = [i for i, c in enumerate(m.cells) if c.type == "line"]
        key = next((k for k in LABEL_FIELDS if k in m.cell_data and all(
            np.issubdtype(np.asarray(v).dtype, np.integer) for v in m.cell_data[k])), None)
        used = {key, "gmsh:geometrical"} if key == "gmsh:physical" else {key}
        cell_data = {
            k: np.concatenate([np.asarray(v[i]) for i in blocks]) for k, v in m.cell_data.items() if k not in used
        }
        point_data = {k: v for k, v in m.point_data.items() if k != "gmsh:dim_tags"}
        points = np.asarray(m.points)[:, :2]
        triangles = np.concatenate([m.cells[i].data for i in blocks])
        if key is None:
            return cls(points, triangles, point_data, cell_data)
        labels = m.cell_data[key]
        cell_labels = np.concatenate([labels[i] for i in blocks])
        edges = np.concatenate([m.cells[i].data for i in lines]) if lines else np.zeros((0, 2), np.int64)
        edge_labels = np.concatenate([labels[i] for i in lines]) if lines else np.zeros(0, np.int64)
        edges, edge_labels = usable_edges(edges, edge_labels, triangles, len(points))
        names = _names_of_field_data(m.field_data) if key == "gmsh:physical" else {}
        return cls(points, triangles, point_data, cell_data, cell_labels, edges, edge_labels, label_names=names)

    def to_meshio_for(self, suffix: str, file_format: str | None = None):
        """`to_meshio` for writing with meshio in the format of `suffix` (or the meshio
        `file_format`): the labels under that format's names ("medit:ref" for Medit,
        "gmsh:physical" and "gmsh:geometrical" for Gmsh, else "label"), z = 0 for the
        VTK formats.

        With labels, Medit gets no other fields (meshio's Medit writer would take the
        first integer one as the references), and Gmsh 2.2 with labelled edges no cell
        data (meshio 5.3.5's reader splits the ElementData of a file with two element
        types at element 2: it would not read back; logged). Gmsh gets the
        `label_names` of the labels the mesh has as meshio's ``field_data`` {name: [label,
        dim]} (its $PhysicalNames; a name given to several labels, once: logged).
        """
        suffix, mesh = suffix.lower(), self
        if (file_format or "").startswith("gmsh") or (file_format is None and suffix == ".msh"):
            labels = ("gmsh:physical", "gmsh:geometrical")
            if file_format == "gmsh22" and len(self.labelled_edges) and self.cell_data:
                log.warning("Gmsh 2.2 with labelled edges: written without the cell data %s (use Gmsh 4.1)",
                            ", ".join(self.cell_data))
                mesh = self.replace(cell_data={})
            m = mesh.to_meshio(dim=3 if suffix in VTK_SUFFIXES else 2, labels=labels)
            if self.has_labels:
                m.field_data = _field_data_of_names(self)
            return m
        elif file_format == "medit" or (file_format is None and suffix in (".mesh", ".meshb")):
            labels = "medit:ref"
            if self.has_labels:
                refs = {k: v for k, v in self.point_data.items() if k == "medit:ref"}
                mesh = self.replace(point_data=refs, cell_data={})
        else:
            labels = "label"
        return mesh.to_meshio(dim=3 if suffix in VTK_SUFFIXES else 2, labels=labels)

    def write(self, path, **kwargs) -> None:
        """Write through meshio (format from the suffix, `kwargs` to meshio), labels
        included (`to_meshio_for`). ``.msh`` is Gmsh binary: 4.1 without labels, 2.2 with
        them (meshio's 4.1 writer cannot give each label its entity: that is
        `anisoadapt.io.write_mesh`'s, which also writes Medit faster)."""
        suffix = Path(path).suffix.lower()
        if suffix == ".msh" and "file_format" not in kwargs:
            kwargs = {"file_format": "gmsh22" if self.has_labels else "gmsh", "binary": True, **kwargs}
        self.to_meshio_for(suffix, kwargs.get("file_format")).write(path, **kwargs)

    @classmethod
    def read(cls, path) -> Mesh:
        """Read through meshio (see `anisoadapt.io.read_mesh` for checked reading, and for
        Medit's corners and required vertices, which meshio drops)."""
        return cls.from_meshio(meshio.read(path))


def _names_of_field_data(field_data: dict) -> dict:
    """{(dim, label): name} of meshio's Gmsh ``field_data`` {name: [tag, dim]}, dims 1 and 2."""
    out = {}
    for name, value in field_data.items():
        value = np.asarray(value)
        if value.shape == (2,) and np.issubdtype(value.dtype, np.integer) and value[1] in (1, 2):
            out[int(value[1]), int(value[0])] = name
    return out


def _field_data_of_names(mesh: Mesh) -> dict:
    """meshio's ``field_data`` {name: [label, dim]} of the names of the labels `mesh` has."""
    out = {}
    for (dim, label), name in sorted(present_names(mesh).items()):
        if name in out:
            log.warning("Gmsh through meshio: the name %r of several labels is written for label %d "
                        "(dim %d) only", name, out[name][0], out[name][1])
            continue
        out[name] = np.array([label, dim])
    return out


def present_names(mesh: Mesh) -> dict:
    """The `Mesh.label_names` of labels the mesh has: cell labels (dim 2), edge labels (dim 1)."""
    have = {2: set(np.unique(mesh.cell_labels).tolist()), 1: set(np.unique(mesh.edge_labels).tolist())}
    return {key: name for key, name in mesh.label_names.items() if key[1] in have[key[0]]}


#: Suffixes of the VTK formats, whose points get z = 0.
VTK_SUFFIXES = (".vtu", ".vtk", ".vtp", ".xdmf", ".xmf")

#: Cell-data names that `Mesh.from_meshio` reads labels from, the first present first.
LABEL_FIELDS = ("medit:ref", "gmsh:physical", "gmsh:geometrical", "label")
