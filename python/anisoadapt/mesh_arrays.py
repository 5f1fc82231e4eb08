"""The Mesh's array helpers: validation of label arrays, edge keys, areas and angles.

Plain functions of numpy arrays (no Mesh), shared by `anisoadapt.mesh` and the readers and
writers; `signed_areas` and `min_angles` are also exported by `anisoadapt.mesh`.
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger("anisoadapt")


def padding(v: np.ndarray, k: int) -> np.ndarray:
    """k rows shaped like those of `v`: NaN for a real field, 0 otherwise."""
    fill = np.nan if np.issubdtype(v.dtype, np.inexact) else 0
    return np.full((k, *v.shape[1:]), fill, dtype=v.dtype)


def usable_edges(edges, labels, triangles, n_points) -> tuple[np.ndarray, np.ndarray]:
    """The lines of a file that can be labelled edges: edges of the triangles, each once
    (first label kept); the others dropped and logged."""
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    labels = np.asarray(labels, dtype=np.int64)
    if not len(edges):
        return edges, labels
    inside = ((edges >= 0) & (edges < n_points)).all(axis=1)
    ok = inside.copy()
    ok[inside] = ~not_mesh_edges(edges[inside], triangles, n_points)
    if not ok.all():
        log.warning("%d line cells are not edges of the triangles: not read as labelled edges", int((~ok).sum()))
    edges, labels = edges[ok], labels[ok]
    _, first = np.unique(edge_keys(edges, n_points), return_index=True)
    if len(first) < len(edges):
        log.warning("%d line cells repeat an edge: the first label kept", len(edges) - len(first))
        first.sort()
        edges, labels = edges[first], labels[first]
    return edges, labels


def integers(name: str, a, shape: tuple) -> np.ndarray:
    """`a` as a C-contiguous int64 array of `shape` (-1: any length), or ValueError."""
    a = np.asarray(a)
    if a.size == 0 and a.ndim == 1 and len(shape) == 2:
        a = a.reshape(0, shape[1])  # an empty list of edges
    if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape, strict=True)):
        want = ", ".join("k" if s == -1 else str(s) for s in shape)
        raise ValueError(f"{name} has shape {a.shape}, expected ({want}{',' if len(shape) == 1 else ''})")
    if a.dtype == np.bool_ or not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise ValueError(f"{name} must hold integers, got dtype {a.dtype}")
    if np.issubdtype(a.dtype, np.floating) and a.size:
        bad = np.flatnonzero(~(np.mod(a, 1) == 0).reshape(len(a), -1).all(axis=1))
        if bad.size:
            raise ValueError(f"{name} must hold integers, row {int(bad[0])} is {a[bad[0]].tolist()}")
    return np.ascontiguousarray(a, dtype=np.int64)


def vertex_set(name: str, a, n_points: int) -> np.ndarray:
    """`a` (vertex indices, or None: none) as a sorted int64 array, each index once; or
    ValueError naming the first entry that is not an index in [0, n_points)."""
    if a is None:
        return np.zeros(0, dtype=np.int64)
    v = integers(name, a, (-1,))
    bad = np.flatnonzero((v < 0) | (v >= n_points))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}[{i}] is {v[i]}, not a vertex index (expected 0 to {n_points - 1})")
    return np.unique(v)


def label_names_of(names, what: str = "label_names") -> dict:
    """`names` (a dict, or None: none) as a new {(dim, label): str} dict, dim 1 or 2; or
    TypeError for another type, ValueError naming the entry whose key is not such a pair
    or whose name Gmsh cannot store (empty, with a double quote or a line break)."""
    if names is None:
        return {}
    if not isinstance(names, dict):
        raise TypeError(f"{what} must be a dict {{(dim, label): name}}, got {type(names).__name__}")
    out = {}
    for key, name in names.items():
        try:
            dim, label = key
            ok = int(dim) == dim and int(label) == label and int(dim) in (1, 2)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"{what} key {key!r} is not a (dim, label) pair of integers with dim 1 or 2")
        if not isinstance(name, str) or not name or any(c in name for c in '"\n\r'):
            raise ValueError(f"{what}[{key!r}] is {name!r}: a name is a non-empty string without double "
                             "quotes or line breaks")
        out[int(dim), int(label)] = name
    return out


def half_edges(triangles: np.ndarray) -> np.ndarray:
    """(3m, 2) the triangles' directed edges: all first edges, then second, then third."""
    t = triangles
    return np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])


def edge_keys(edges: np.ndarray, n_points: int) -> np.ndarray:
    """(k,) int64 one key per undirected edge: min * n + max."""
    n = np.int64(max(n_points, 1))
    return np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])


def find_keys(keys: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each of `queries` is in `keys` (distinct values of any sortable dtype, e.g.
    `edge_keys`): (index into `keys`, found); where not found the index is some valid one,
    so it is to be read through `found` only. Sorting once: O((k + q) log k)."""
    if not len(keys):
        return np.zeros(len(queries), dtype=np.int64), np.zeros(len(queries), dtype=bool)
    order = np.argsort(keys, kind="stable")
    at = order[np.minimum(np.searchsorted(keys[order], queries), len(keys) - 1)]
    return at, keys[at] == queries


def not_mesh_edges(edges: np.ndarray, triangles: np.ndarray, n_points: int) -> np.ndarray:
    """(k,) bool: the rows of `edges` (valid indices) that are not edges of `triangles`.

    Only the triangles with two vertices among the edges' are sorted: O(m) for the
    boundary edges of a large mesh."""
    mark = np.zeros(n_points, dtype=bool)
    mark[edges.ravel()] = True
    a, b, c = (mark[triangles[:, k]] for k in range(3))
    near = triangles[(a & (b | c)) | (b & c)]  # two marked vertices or more
    keys = edge_keys(edges, n_points)
    return ~np.isin(keys, edge_keys(half_edges(near), n_points)) | (edges[:, 0] == edges[:, 1])


def check_edges(edges: np.ndarray, triangles: np.ndarray, n_points: int) -> None:
    """ValueError naming the first labelled edge out of range, not a mesh edge, or repeated."""
    if not len(edges):
        return
    if edges.min() < 0 or edges.max() >= n_points:
        bad = int(np.flatnonzero(((edges < 0) | (edges >= n_points)).any(axis=1))[0])
        raise ValueError(f"labelled edge {bad} {edges[bad].tolist()} indexes points outside [0, {n_points - 1}]")
    missing = np.flatnonzero(not_mesh_edges(edges, triangles, n_points))
    if missing.size:
        bad = int(missing[0])
        more = f" (and {missing.size - 1} more)" if missing.size > 1 else ""
        raise ValueError(f"labelled edge {bad} {edges[bad].tolist()} is not an edge of the mesh{more}")
    keys = edge_keys(edges, n_points)
    order = np.argsort(keys, kind="stable")
    twice = np.flatnonzero(keys[order[1:]] == keys[order[:-1]])
    if twice.size:
        i, j = sorted((int(order[twice[0]]), int(order[twice[0] + 1])))
        raise ValueError(f"edge {edges[j].tolist()} is labelled twice (labelled edges {i} and {j})")


def mapped(labels: np.ndarray, mapping) -> np.ndarray:
    """`labels` with each value v replaced by mapping.get(v, v)."""
    if not mapping or not len(labels):
        return labels
    values, inverse = np.unique(labels, return_inverse=True)
    new = np.array([mapping.get(int(v), int(v)) for v in values], dtype=np.int64)
    return new[inverse.ravel()]


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m,) signed areas of the triangles (indices into points), positive counter-clockwise."""
    # the coordinates gathered per axis (two (m, 3) lookups: 3.5x faster than three (m, 2)
    # row gathers on a large mesh), the same arithmetic
    x, y = points[:, 0][triangles], points[:, 1][triangles]
    return 0.5 * ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0]))


def min_angles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m,) smallest angle of each of the triangles (indices into points), in degrees."""
    p = points[triangles]  # (m, 3, 2)
    u = np.roll(p, -1, axis=1) - p
    v = np.roll(p, 1, axis=1) - p
    cross = np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
    dot = (u * v).sum(axis=2)
    return np.degrees(np.arctan2(cross, dot).min(axis=1))
