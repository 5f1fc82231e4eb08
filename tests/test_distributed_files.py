"""Distributed meshes on disk (issue 18): one Medit file a part with its vertices' global
numbers (``GlobalVertexIds``), cut by `parallel.split` and joined by `parallel.join`; the
CLI's --distributed-in / --distributed-out in one process (tests/test_mpi.py runs them
under mpirun)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from anisoadapt import parallel
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain
from anisoadapt.generators import grid
from anisoadapt.io import read_mesh, write_mesh, write_metric
from anisoadapt.meshing import mesh_domain

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "OPENBLAS_NUM_THREADS": "1"}


def plate_mesh():
    """A labelled plate with a hole (5 boundary labels, cell label 7), two corners and a
    required vertex, with a metric and one more point field."""
    c = [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
    domain = Domain.from_curves([[Line(c[i], c[(i + 1) % 4]) for i in range(4)], [Arc.circle((0.0, 0.0), 0.5)]],
                                labels=[1, 2, 3, 4, 5], subdomain_label=7)
    m = mesh_domain(domain, elements=1500)
    m = m.replace(domain=None)
    n = m.n_points
    metric = np.column_stack([1.0 + m.points[:, 0] ** 2, 0.1 * m.points[:, 1], np.full(n, 2.0)])
    return m.replace(point_data={"metric": metric, "speed": np.arange(n, dtype=float)},
                     corners=np.array([0, 1]), required_vertices=np.array([n // 2]))


def edge_label_map(m):
    return {tuple(sorted(e)): lab for e, lab in zip(m.labelled_edges.tolist(), m.edge_labels.tolist())}


def triangle_set(m):
    return sorted(map(tuple, np.sort(m.triangles, axis=1).tolist()))


@pytest.mark.parametrize("parts", [1, 2, 5])
def test_split_then_join_gives_the_mesh_back(parts):
    m = plate_mesh()
    pieces = parallel.split(m, parts)
    assert len(pieces) == parts
    sizes = [p.n_triangles for p in pieces]
    assert sum(sizes) == m.n_triangles and max(sizes) - min(sizes) <= 1
    for p in pieces:
        g = p.point_data["global_id"]
        assert np.all(np.diff(g) > 0)  # its vertices in the whole mesh's order
        assert np.array_equal(p.points, m.points[g]) and np.array_equal(p.point_data["speed"], m.point_data["speed"][g])
        assert np.all(p.areas > 0)
        # its labelled edges are edges of its triangles, with the whole mesh's labels
        whole = edge_label_map(m)
        assert all(whole[tuple(sorted(g[list(e)]))] == lab for e, lab in edge_label_map(p).items())
    if parts > 1:  # the parts share vertices (their interfaces), not triangles
        assert sum(p.n_points for p in pieces) > m.n_points
    j = parallel.join(pieces)
    assert np.array_equal(j.points, m.points)
    assert triangle_set(j) == triangle_set(m)
    assert np.all(j.areas > 0)
    assert edge_label_map(j) == edge_label_map(m)
    order = np.lexsort(np.sort(m.triangles, axis=1).T[::-1])
    assert np.array_equal(j.cell_labels, m.cell_labels[order])
    assert np.array_equal(j.corners, m.corners) and np.array_equal(j.required_vertices, m.required_vertices)
    assert np.array_equal(j.point_data["metric"], m.point_data["metric"])
    assert "global_id" not in j.point_data


def test_join_does_not_depend_on_the_cut():
    m = plate_mesh()
    a, b = parallel.join(parallel.split(m, 2)), parallel.join(parallel.split(m, 7))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)
    assert np.array_equal(a.cell_labels, b.cell_labels)


def test_parts_round_trip_through_medit_files(tmp_path):
    m = plate_mesh()
    pieces = parallel.split(m, 3)
    for k, p in enumerate(pieces):
        parallel.write_part(p, tmp_path / "x.mesh", k, 3, m.n_points)
    assert parallel.part_count(tmp_path / "x.mesh") == (3, m.n_points)
    assert parallel.part_path(tmp_path / "x.mesh", 2).name == "x.2.mesh"
    back = [parallel.read_part(tmp_path / "x.mesh", k, parts=(3, m.n_points)) for k in range(3)]
    for p, q in zip(pieces, back):
        assert np.array_equal(p.point_data["global_id"], q.point_data["global_id"])
        assert np.array_equal(p.points, q.points) and np.array_equal(p.triangles, q.triangles)
        assert np.allclose(q.point_data["metric"][:, 0, 0], p.point_data["metric"][:, 0])
    j = parallel.join(back)
    mesh, metric = parallel.without_metric(j)
    assert np.array_equal(mesh.points, m.points) and triangle_set(mesh) == triangle_set(m)
    assert edge_label_map(mesh) == edge_label_map(m)
    assert metric.shape == (m.n_points, 2, 2) and np.allclose(metric[:, 0, 1], m.point_data["metric"][:, 1])
    whole, whole_metric = parallel.read_all_parts(tmp_path / "x.mesh")
    assert np.array_equal(whole.triangles, j.triangles) and np.array_equal(whole_metric, metric)
    # a whole mesh's file is not a part; a part read as another one, or of another mesh, is refused
    write_mesh(m, tmp_path / "whole.0.mesh")
    with pytest.raises(ValueError, match="no DistributedPart"):
        parallel.part_count(tmp_path / "whole.mesh")
    with pytest.raises(ValueError, match="expected part 0"):
        parallel.read_part(tmp_path / "whole.mesh", 0)
    (tmp_path / "y.0.mesh").write_bytes(parallel.part_path(tmp_path / "x.mesh", 1).read_bytes())
    with pytest.raises(ValueError, match="expected part 0"):
        parallel.read_part(tmp_path / "y.mesh", 0)
    with pytest.raises(ValueError, match="expected part 1 of 2 parts"):
        parallel.read_part(tmp_path / "x.mesh", 1, parts=(2, m.n_points))


@pytest.mark.parametrize("lost", [0, 1])
def test_a_lost_part_is_found(tmp_path, lost):
    """Two parts of a grid (the second has the highest ids of its own): either one lost."""
    m = grid(0.0, 1.0, 0.0, 1.0, 12, 12)
    for k, p in enumerate(parallel.split(m, 2)):
        parallel.write_part(p, tmp_path / "g.mesh", k, 2, m.n_points)
    parallel.part_path(tmp_path / "g.mesh", lost).unlink()
    with pytest.raises((ValueError, FileNotFoundError), match="no such file"):
        parallel.read_all_parts(tmp_path / "g.mesh")
    kept = parallel.read_part(tmp_path / "g.mesh", 1 - lost)
    with pytest.raises(ValueError, match="is missing .a part is missing"):
        parallel.join([kept], vertices=m.n_points)


def test_join_names_what_is_wrong():
    m = grid(0.0, 1.0, 0.0, 1.0, 6, 6)
    a, b = parallel.split(m, 2)
    with pytest.raises(ValueError, match="no parts"):
        parallel.join([])
    with pytest.raises(ValueError, match="part 1 has no point_data"):
        parallel.join([a, b.replace(point_data={})])
    moved = b.points.copy()
    shared = np.flatnonzero(np.isin(b.point_data["global_id"], a.point_data["global_id"]))[0]
    moved[shared] += 1e-9
    with pytest.raises(ValueError, match="part 1: vertex .* another part has it"):
        parallel.join([a, b.replace(points=moved)])
    with pytest.raises(ValueError, match="parts 0 and 1 both have the triangle"):
        parallel.join([a, a])
    twice = a.point_data["global_id"].copy()
    twice[1] = twice[0]
    with pytest.raises(ValueError, match="given to two of its vertices"):
        parallel.join([a.replace(point_data={"global_id": twice}), b])
    c = parallel.split(m, 3)
    with pytest.raises(ValueError, match="is missing .a part is missing"):
        parallel.join([c[0], c[2]])
    with pytest.raises(ValueError, match="parts must be an int"):
        parallel.split(m, 0)
    with pytest.raises(ValueError, match="rank must be"):
        parallel.part_path("x.mesh", -1)


def test_a_bad_global_ids_section_is_refused(tmp_path):
    m = parallel.split(grid(0.0, 1.0, 0.0, 1.0, 3, 3), 1)[0]
    write_mesh(m, tmp_path / "p.mesh")
    text = (tmp_path / "p.mesh").read_text()
    n = m.n_points
    (tmp_path / "short.mesh").write_text(text.replace(f"GlobalVertexIds\n{n}\n", f"GlobalVertexIds\n{n - 1}\n", 1)
                                         .replace(f"\n{n}\n\nTriangles", "\n\nTriangles", 1))
    with pytest.raises(ValueError, match="GlobalVertexIds has"):
        read_mesh(tmp_path / "short.mesh")


def test_cli_distributed_files_in_one_process(tmp_path):
    start = grid(0.0, 1.0, 0.0, 1.0, 20, 20)
    x, y = start.points.T
    metric = np.column_stack([400.0 * (1 + 30 * x ** 2), np.zeros_like(x), 400.0 * (1 + 10 * y ** 2)])
    whole = start.replace(point_data={"metric": metric})
    write_mesh(start, tmp_path / "in.mesh")
    write_metric(tmp_path / "in.sol", metric, start)
    for k, p in enumerate(parallel.split(whole, 3)):
        parallel.write_part(p, tmp_path / "in.mesh", k, 3, whole.n_points)

    def run(*args):
        r = subprocess.run([sys.executable, "-m", "anisoadapt", "remesh", *args], capture_output=True, text=True,
                           timeout=240, env=ENV, cwd=tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
        return r

    run("--mesh-in", "in.mesh", "--distributed-in", "--mesh-out", "d.mesh", "--distributed-out", "-q")
    out = read_mesh(tmp_path / "d.mesh")
    out.check()
    part = parallel.read_part(tmp_path / "d.mesh", 0)
    assert parallel.part_count(tmp_path / "d.mesh") == (1, out.n_points)
    assert np.array_equal(part.points, out.points) and triangle_set(part) == triangle_set(out)
    # the joined input is the whole mesh with its triangles sorted: remeshing that file
    # gives the same mesh
    sorted_start = start.replace(triangles=start.triangles[np.lexsort(np.sort(start.triangles, axis=1).T[::-1])])
    write_mesh(sorted_start, tmp_path / "sorted.mesh")
    write_metric(tmp_path / "sorted.sol", metric, sorted_start)
    run("--mesh-in", "sorted.mesh", "--mesh-out", "w.mesh", "-q")
    w = read_mesh(tmp_path / "w.mesh")
    assert np.array_equal(w.points, out.points) and np.array_equal(w.triangles, out.triangles)
    r = subprocess.run([sys.executable, "-m", "anisoadapt", "remesh", "--mesh-in", "none.mesh", "--distributed-in",
                        "--mesh-out", "x.mesh"], capture_output=True, text=True, timeout=120, env=ENV, cwd=tmp_path)
    assert r.returncode == 2 and "none.0.mesh: no such file" in r.stderr
    r = subprocess.run([sys.executable, "-m", "anisoadapt", "remesh", "--mesh-in", "in.mesh", "--distributed-in",
                        "--mesh-out", "x.vtu", "--distributed-out"], capture_output=True, text=True, timeout=120,
                       env=ENV, cwd=tmp_path)
    assert r.returncode == 2 and "are Medit .mesh files" in r.stderr
