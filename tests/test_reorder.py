"""The loop's reorder (cpp/src/reorder.cpp): from 32768 vertex ids on, and again each time
they have grown by half, the mesh is rebuilt with its vertices along a Hilbert curve and
its ids renumbered in that order, for the cache. The mesh must come out the same kind of
mesh (valid, the count and quality the metric asks for), its output numbered in space
order, and the partitioned path must still find each part's frozen vertices (the part
results are mapped back through the reordered ids)."""

from __future__ import annotations

import numpy as np
import pytest

from anisoadapt.generators import grid
from anisoadapt.mesh import Mesh
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh


def iso_metric(points: np.ndarray) -> np.ndarray:
    """Packed isotropic metric of size h = 0.004 + 0.02 |x - 0.5| on [0, 1]^2."""
    h = 0.004 + 0.02 * np.abs(points[:, 0] - 0.5)
    return np.column_stack([1 / h**2, np.zeros_like(h), 1 / h**2])


def shuffled(mesh: Mesh, seed: int = 3) -> Mesh:
    """The same mesh with its vertices and triangles in a random order."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(mesh.n_points)  # new vertex k is old perm[k]
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    tri = inv[mesh.triangles][rng.permutation(mesh.n_triangles)]
    return Mesh(mesh.points[perm], tri)


def step_lengths(points: np.ndarray) -> float:
    """Median distance between consecutively numbered vertices."""
    return float(np.median(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def median_edge(mesh: Mesh) -> float:
    e = mesh.edges
    return float(np.median(np.linalg.norm(mesh.points[e[:, 1]] - mesh.points[e[:, 0]], axis=1)))


@pytest.fixture(scope="module")
def start():
    return grid(0.0, 1.0, 0.0, 1.0, 200, 200)  # 40401 vertices: the first iteration reorders


def test_a_shuffled_input_comes_out_in_space_order(start):
    mixed = shuffled(start)
    assert step_lengths(mixed.points) > 50 * median_edge(mixed)  # the input: random order
    out, st = remesh(mixed, iso_metric(mixed.points), RemeshOptions(parts=1))
    out.check()
    assert st["seconds"]["reorder"] > 0.0
    assert step_lengths(out.points) < 3.0 * median_edge(out)  # measured 1.0
    # the same mesh as from the ordered input, up to the order of the visits
    same, _ = remesh(start, iso_metric(start.points), RemeshOptions(parts=1))
    assert out.n_triangles == pytest.approx(same.n_triangles, rel=0.01)
    assert st["min_quality"] > 0.5 and st["fraction_lengths_in_range"] > 0.95


def test_reorder_off_keeps_the_id_order(start):
    mixed = shuffled(start)
    out, st = remesh(mixed, iso_metric(mixed.points), RemeshOptions(parts=1, reorder=False))
    out.check()
    assert st["seconds"]["reorder"] == 0.0
    # the input's vertices that stay come first, in their input order (ids never move)
    n = mixed.n_points
    kept = out.points[: min(n, out.n_points) // 2]
    assert step_lengths(kept) > 50 * median_edge(out)


def test_a_small_mesh_is_not_reordered():
    small = grid(0.0, 1.0, 0.0, 1.0, 40, 40)
    _, st = remesh(small, iso_metric(small.points) * 0.05, RemeshOptions(parts=1))
    assert st["seconds"]["reorder"] == 0.0


def test_partitioned_parts_reorder_and_merge(start):
    # each of the 2 parts grows past 32768 ids: its frozen vertices are found again
    # through the renumbering, or the merge raises
    metric = iso_metric(start.points) * 3.0  # 145k triangles
    a, st = remesh(start, metric, RemeshOptions(parts=2, threads=2))
    a.check()
    assert st["parts"] == 2 and st["seconds"]["reorder"] > 0.0
    b, _ = remesh(start, metric, RemeshOptions(parts=2, threads=1))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)
    serial, _ = remesh(start, metric, RemeshOptions(parts=1))
    assert a.n_triangles == pytest.approx(serial.n_triangles, rel=0.02)
