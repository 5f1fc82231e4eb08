"""Corners and required vertices: the Mesh fields, Medit's Corners / RequiredVertices /
RequiredEdges sections (ours and MMG2D's), Domain.from_mesh's corners, and remesh keeping
them."""

import logging
import subprocess

import numpy as np
import pytest
from anisoadapt.adapt import adapt
from anisoadapt.domain import Domain
from anisoadapt.generators import grid
from anisoadapt.io import read_mesh, write_mesh, write_metric
from anisoadapt.mesh import Mesh
from anisoadapt.meshing import mesh_domain
from anisoadapt.remesh import remesh
from test_io import mmg2d

SQUARE = Mesh(np.array([[0, 0], [1, 0], [1, 1], [0, 1.5]]), np.array([[0, 1, 2], [0, 2, 3]]))


def disc_mesh(sides: int = 16, elements: int = 600) -> tuple[Mesh, int]:
    """A mesh of the regular `sides`-gon (turns of 360 / sides degrees: below the ridge
    angle, so Domain.from_mesh sees one smooth closed curve) without labels or domain, and
    a boundary vertex in the middle of a side (a smooth part of the boundary, kind 1)."""
    th = 2 * np.pi * np.arange(sides) / sides
    m = mesh_domain(Domain.polygon(np.column_stack([np.cos(th), np.sin(th)])), elements)
    m = m.replace(domain=None, labelled_edges=None, edge_labels=None, cell_labels=None)
    b = np.unique(m.boundary_edges)
    b = b[m.boundary_kind[b] == 1]
    p = m.points[b]
    return m, int(b[np.argmin(np.abs(np.arctan2(p[:, 1], p[:, 0]) - 0.2))])


def curve_ends(d: Domain) -> np.ndarray:
    return np.array([e for c in d.curves for e in (c.start, c.end)])


def has_point(points: np.ndarray, q) -> bool:
    return bool(np.any((points == np.asarray(q)).all(axis=1)))


def test_fields_default_empty_and_are_normalised():
    assert SQUARE.corners.shape == (0,)
    assert SQUARE.corners.dtype == np.int64
    assert SQUARE.required_vertices.shape == (0,)
    assert SQUARE.kept_vertices.shape == (0,)
    m = SQUARE.replace(corners=[3, 0, 3], required_vertices=np.array([2.0, 0.0]))
    assert m.corners.tolist() == [0, 3]
    assert m.required_vertices.tolist() == [0, 2]
    assert m.kept_vertices.tolist() == [0, 2, 3]
    assert m.replace(points=m.points * 2).corners.tolist() == [0, 3]  # replace carries them
    assert m.relabel().required_vertices.tolist() == [0, 2]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"required_vertices": [0, 4]}, r"required_vertices\[1\] is 4, not a vertex index \(expected 0 to 3\)"),
        ({"corners": [-1]}, r"corners\[0\] is -1, not a vertex index"),
        ({"corners": [[0, 1]]}, r"corners has shape \(1, 2\), expected \(k,\)"),
        ({"required_vertices": [0.5]}, "required_vertices must hold integers, row 0 is 0.5"),
    ],
)
def test_field_validation_names_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SQUARE.replace(**kwargs)


def test_medit_sections_as_mmg_writes_them(tmp_path):
    mesh = SQUARE.replace(corners=[0, 1], required_vertices=[3])
    write_mesh(mesh, tmp_path / "m.mesh")
    assert (tmp_path / "m.mesh").read_text() == (
        "MeshVersionFormatted 2\n\nDimension 2\n\nVertices\n4\n0 0 1\n1 0 1\n1 1 1\n0 1.5 1\n\n"
        "Corners\n2\n1\n2\n\nRequiredVertices\n1\n4\n\nTriangles\n2\n1 2 3 1\n1 3 4 1\n\nEnd\n")


def test_medit_round_trip_keeps_them(tmp_path):
    mesh, v = disc_mesh()
    b = np.unique(mesh.boundary_edges)
    mesh = mesh.replace(corners=b[::7], required_vertices=[v, 0])  # vertex 0: inside the disc
    write_mesh(mesh, tmp_path / "a.mesh")
    back = read_mesh(tmp_path / "a.mesh")
    np.testing.assert_array_equal(back.points, mesh.points)
    np.testing.assert_array_equal(back.corners, mesh.corners)
    np.testing.assert_array_equal(back.required_vertices, mesh.required_vertices)
    write_mesh(back, tmp_path / "b.mesh")
    assert (tmp_path / "b.mesh").read_bytes() == (tmp_path / "a.mesh").read_bytes()
    again = read_mesh(tmp_path / "b.mesh")
    np.testing.assert_array_equal(again.kept_vertices, mesh.kept_vertices)
    # formats without the sections drop them
    write_mesh(mesh, tmp_path / "c.vtu")
    assert read_mesh(tmp_path / "c.vtu").kept_vertices.shape == (0,)


def test_from_mesh_makes_a_required_vertex_a_corner():
    mesh, v = disc_mesh()
    smooth = Domain.from_mesh(mesh)
    assert len(smooth.curves) == 1
    assert smooth.curves[0].closed
    assert not has_point(curve_ends(smooth), mesh.points[v])  # the loop's seam is elsewhere
    one = Domain.from_mesh(mesh.replace(required_vertices=[v]))
    assert len(one.curves) == 1
    np.testing.assert_array_equal(one.curves[0].start, mesh.points[v])
    np.testing.assert_array_equal(one.curves[0].end, mesh.points[v])
    b = np.unique(mesh.boundary_edges)
    opposite = int(b[np.argmin(np.linalg.norm(mesh.points[b] + mesh.points[v], axis=1))])
    two = Domain.from_mesh(mesh.replace(required_vertices=[v], corners=[opposite]))
    ends = curve_ends(two)
    assert len(two.curves) == 2
    assert has_point(ends, mesh.points[v])
    assert has_point(ends, mesh.points[opposite])
    assert two.area == pytest.approx(smooth.area, rel=1e-3)  # the same curve, cut at two more corners


def test_from_mesh_leaves_out_an_interior_required_vertex(caplog):
    mesh, _ = disc_mesh()
    inside = int(np.argmin(np.linalg.norm(mesh.points, axis=1)))
    with caplog.at_level(logging.WARNING, logger="anisoadapt"):
        d = Domain.from_mesh(mesh.replace(required_vertices=[inside]))
    assert "1 corners or required vertices" in caplog.text
    assert "lie on no boundary" in caplog.text
    assert len(d.curves) == 1
    assert d.curves[0].closed


def test_remesh_keeps_a_required_vertex_on_a_smooth_side():
    mesh, v = disc_mesh()
    metric = np.tile(np.eye(2) / 0.5**2, (mesh.n_points, 1, 1))  # coarse: most boundary vertices go
    plain, _ = remesh(mesh, metric)
    assert not has_point(plain.points, mesh.points[v])
    out, _ = remesh(mesh.replace(required_vertices=[v]), metric)
    out.check()
    assert out.n_points < mesh.n_points / 4
    (w,) = out.required_vertices
    np.testing.assert_array_equal(out.points[w], mesh.points[v])


def test_adapt_keeps_a_required_vertex_through_the_polishing():
    mesh, v = disc_mesh()
    f = "exp(-((x - 0.9)**2 + (y - 0.2)**2) / 0.01)"  # refines next to the vertex
    res = adapt(f, mesh=mesh.replace(required_vertices=[v]), elements=800, iterations=3)
    res.mesh.check()
    (w,) = res.mesh.required_vertices
    np.testing.assert_array_equal(res.mesh.points[w], mesh.points[v])
    assert not has_point(adapt(f, mesh=mesh, elements=800, iterations=3).mesh.points, mesh.points[v])


def test_medit_reader_names_the_problem(tmp_path, caplog):
    head = "MeshVersionFormatted 2\nDimension 2\nVertices\n4\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
    tail = "Triangles\n2\n1 2 3 0\n1 3 4 0\nEnd\n"
    cases = {
        "RequiredVertices\n2\n1\n5\n": r"RequiredVertices entry 2 is vertex 5, expected 1 to 4",
        "Corners\n1\n0\n": r"Corners entry 1 is vertex 0, expected 1 to 4",
        "Edges\n1\n1 2 7\nRequiredEdges\n1\n2\n": r"RequiredEdges entry 1 is edge 2, expected 1 to 1",
        "Corners\n3\n1\n2\n": r"Corners announces 3 rows of 1 numbers, found 2 numbers",
        "Wobbles\n1\n1\n": r"unknown Medit keyword 'Wobbles'",
    }
    for i, (section, message) in enumerate(cases.items()):
        (tmp_path / f"{i}.mesh").write_text(head + section + tail)
        with pytest.raises(ValueError, match=message):
            read_mesh(tmp_path / f"{i}.mesh")
    (tmp_path / "t.mesh").write_text("MeshVersionFormatted 2\nVertices\n1\n0 0 1\nEnd\n")
    with pytest.raises(ValueError, match="Vertices before a Dimension of 2 or 3"):
        read_mesh(tmp_path / "t.mesh")
    # required edges: their ends become required vertices; sections MMG writes are read
    (tmp_path / "ok.mesh").write_text(
        head + "Corners 1 2\nEdges\n2\n1 2 7\n2 3 8\nRequiredEdges\n1\n2\nRidges\n1\n1\n" + tail
        + "RequiredTriangles\n1\n1\n")
    with caplog.at_level(logging.WARNING, logger="anisoadapt"):
        m = read_mesh(tmp_path / "ok.mesh")
    assert "1 required edges read as their ends' required vertices" in caplog.text
    assert m.corners.tolist() == [1]
    assert m.required_vertices.tolist() == [1, 2]
    assert m.labelled_edges.tolist() == [[0, 1], [1, 2]]
    assert m.edge_labels.tolist() == [7, 8]


def test_mmg2d_reads_ours_and_we_read_its_corners_and_required_vertices(tmp_path):
    """Our RequiredVertices through mmg2d_O3: the vertex at (0.5, 0), in the middle of a
    side, comes back required (MMG keeps it); MMG's own Corners (the square's, found by
    its angle detection, also required) are read as corners, and Domain.from_mesh makes
    all five curve ends."""
    mesh = grid(0.0, 1.0, 0.0, 1.0, 4, 4)
    mid = int(np.flatnonzero((mesh.points == [0.5, 0.0]).all(axis=1))[0])
    write_mesh(mesh.replace(required_vertices=[mid]), tmp_path / "in.mesh")
    write_metric(tmp_path / "in.sol", np.tile(np.eye(2) / 0.06**2, (mesh.n_points, 1, 1)))
    p = subprocess.run([mmg2d(), "-v", "-1", "-in", "in.mesh", "-sol", "in.sol", "-out", "out.mesh"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60, check=False)
    assert p.returncode == 0, p.stdout + p.stderr
    text = (tmp_path / "out.mesh").read_text()
    assert "\nCorners\n" in text
    assert "\nRequiredVertices\n" in text
    out = read_mesh(tmp_path / "out.mesh")
    out.check()
    assert out.n_triangles > 4 * mesh.n_triangles
    square = {(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)}
    assert set(map(tuple, out.points[out.corners].tolist())) == square
    assert set(map(tuple, out.points[out.required_vertices].tolist())) == square | {(0.5, 0.0)}
    d = Domain.from_mesh(out)
    assert len(d.curves) == 5
    assert set(map(tuple, curve_ends(d).tolist())) == square | {(0.5, 0.0)}
