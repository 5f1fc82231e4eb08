"""The Mesh data object: plain numpy arrays, validated once, connectivity cached.

The bottom of the package's layers: a mesh knows its arrays, their derived quantities
(areas, angles, edges, boundary) and its meshio conversion, nothing else. Structured
meshes are built in `anisoadapt.generators`, pictures drawn by `anisoadapt.plot`
(``plot.show(mesh)``, ``plot.to_pyvista(mesh)``).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import meshio
import numpy as np

from anisoadapt import _core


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
    """

    points: np.ndarray
    triangles: np.ndarray
    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)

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
        t = self.triangles
        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        e.sort(axis=1)
        # One int64 key a pair, sorted, repeats dropped: a plain sort of one integer
        # array, where np.unique(e, axis=0) (a lexicographic sort of rows) and numpy 2's
        # hash-based 1-D np.unique are many times slower on large meshes, each an
        # uninterruptible C call.
        n = np.int64(max(self.n_points, 1))
        key = np.sort(e[:, 0] * n + e[:, 1])
        key = key[np.concatenate([[True], key[1:] != key[:-1]])] if len(key) else key
        return np.column_stack([key // n, key % n])

    @functools.cached_property
    def boundary_edges(self) -> np.ndarray:
        """(b, 2) int64 boundary edges, oriented with the domain on their left."""
        t = self.triangles
        half = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        pair = np.sort(half, axis=1)
        key = pair[:, 0] * np.int64(max(self.n_points, 1)) + pair[:, 1]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        return half[counts[inverse] == 1]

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

    # ---------------------------------------------------------------- I/O
    def to_meshio(self, dim: int = 2):
        """meshio.Mesh with a "triangle" block; `dim=3` pads the points with z = 0."""
        points = self.points if dim == 2 else np.column_stack([self.points, np.zeros(self.n_points)])
        return meshio.Mesh(
            points,
            [("triangle", self.triangles)],
            point_data=dict(self.point_data),
            cell_data={k: [v] for k, v in self.cell_data.items()},
        )

    @classmethod
    def from_meshio(cls, m) -> Mesh:
        tris = [c.data for c in m.cells if c.type == "triangle"]
        if not tris:
            raise ValueError("the file has no triangle cells")
        blocks = [i for i, c in enumerate(m.cells) if c.type == "triangle"]
        cell_data = {
            k: np.concatenate([np.asarray(v[i]) for i in blocks]) for k, v in m.cell_data.items()
        }
        return cls(np.asarray(m.points)[:, :2], np.concatenate(tris), dict(m.point_data), cell_data)

    def write(self, path, **kwargs) -> None:
        """Write through meshio (format from the suffix); VTK formats get z = 0."""
        three_d = str(path).lower().endswith((".vtu", ".vtk", ".vtp", ".xdmf", ".xmf"))
        self.to_meshio(dim=3 if three_d else 2).write(path, **kwargs)

    @classmethod
    def read(cls, path) -> Mesh:
        """Read through meshio (see `anisoadapt.io.read_mesh` for checked reading)."""
        return cls.from_meshio(meshio.read(path))


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m,) signed areas of the triangles (indices into points), positive counter-clockwise."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def min_angles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m,) smallest angle of each of the triangles (indices into points), in degrees."""
    p = points[triangles]  # (m, 3, 2)
    u = np.roll(p, -1, axis=1) - p
    v = np.roll(p, 1, axis=1) - p
    cross = np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
    dot = (u * v).sum(axis=2)
    return np.degrees(np.arctan2(cross, dot).min(axis=1))
