"""Labels through the files: .msh 4.1 / 2.2, Medit .mesh, .vtu, meshio, Gmsh itself and MMG2D."""

import logging
import subprocess

import meshio
import numpy as np
import pytest
from anisoadapt.generators import grid
from anisoadapt.io import read_mesh, write_mesh, write_metric
from anisoadapt.mesh import Mesh
from test_io import _mesh, mmg2d
from test_labels import side_of, two_regions


def labelled() -> Mesh:
    """two_regions with point and cell fields; its cell labels are not sorted."""
    mesh = two_regions(4)
    c = mesh.points[mesh.triangles].mean(axis=1)
    return mesh.replace(point_data={"u": mesh.points[:, 0] ** 2, "w": np.column_stack([mesh.points, mesh.points[:, 0]]) * 3.0},
                        cell_data={"error": c[:, 0] + 10.0 * c[:, 1], "n": np.arange(mesh.n_triangles)})


def assert_same_labels(back: Mesh, mesh: Mesh, same_order: bool = True):
    np.testing.assert_array_equal(back.points, mesh.points)
    if same_order:
        np.testing.assert_array_equal(back.triangles, mesh.triangles)
        np.testing.assert_array_equal(back.cell_labels, mesh.cell_labels)
        np.testing.assert_array_equal(back.labelled_edges, mesh.labelled_edges)
        np.testing.assert_array_equal(back.edge_labels, mesh.edge_labels)
    else:  # Gmsh 4.1 groups the elements by label, stably
        t, e = np.argsort(mesh.cell_labels, kind="stable"), np.argsort(mesh.edge_labels, kind="stable")
        np.testing.assert_array_equal(back.triangles, mesh.triangles[t])
        np.testing.assert_array_equal(back.cell_labels, mesh.cell_labels[t])
        np.testing.assert_array_equal(back.labelled_edges, mesh.labelled_edges[e])
        np.testing.assert_array_equal(back.edge_labels, mesh.edge_labels[e])
    np.testing.assert_array_equal(back.boundary_labels, side_of(back.points, back.boundary_edges) + 10)
    assert sorted(map(tuple, np.sort(back.interface_edges, axis=1).tolist())) == sorted(
        map(tuple, np.sort(mesh.interface_edges, axis=1).tolist()))


@pytest.mark.parametrize(
    ("suffix", "kwargs", "fields", "same_order"),
    [
        (".msh", {}, True, False),
        (".msh", {"file_format": "gmsh22"}, False, True),
        (".mesh", {}, False, True),
        (".vtu", {}, True, True),
        (".vtk", {}, True, True),
        (".meshb", {}, False, True),
    ],
)
def test_labels_round_trip(tmp_path, suffix, kwargs, fields, same_order):
    mesh = labelled()
    path = tmp_path / f"m{suffix}"
    write_mesh(mesh, path, **kwargs)
    back = read_mesh(path)
    assert_same_labels(back, mesh, same_order)
    assert back.has_labels
    if fields:  # the fields travel with their rows
        np.testing.assert_array_equal(back.point_data["u"], mesh.point_data["u"])
        np.testing.assert_array_equal(back.point_data["w"], mesh.point_data["w"])
        c = back.points[back.triangles].mean(axis=1)
        np.testing.assert_allclose(back.cell_data["error"], c[:, 0] + 10.0 * c[:, 1], rtol=1e-15)
        np.testing.assert_array_equal(mesh.triangles[back.cell_data["n"].astype(int)], back.triangles)
        assert not {"label", "gmsh:physical", "gmsh:geometrical", "medit:ref"} & set(back.cell_data)
    Mesh.read(path)  # meshio's plain reading too


def test_msh41_with_sorted_labels_keeps_the_order(tmp_path):
    mesh = labelled()
    t, e = np.argsort(mesh.cell_labels, kind="stable"), np.argsort(mesh.edge_labels, kind="stable")
    mesh = mesh.replace(triangles=mesh.triangles[t], cell_labels=mesh.cell_labels[t], cell_data={},
                        labelled_edges=mesh.labelled_edges[e], edge_labels=mesh.edge_labels[e])
    write_mesh(mesh, tmp_path / "m.msh")
    assert_same_labels(read_mesh(tmp_path / "m.msh"), mesh)


def test_msh41_is_what_meshio_and_gmsh_read_as_physical_groups(tmp_path):
    mesh = labelled()
    write_mesh(mesh, tmp_path / "m.msh")
    assert (tmp_path / "m.msh").read_bytes().startswith(b"$MeshFormat\n4.1 1 8\n")
    m = meshio.read(tmp_path / "m.msh")
    assert [(c.type, len(c), int(tag[0])) for c, tag in zip(m.cells, m.cell_data["gmsh:physical"], strict=True)] == [
        ("triangle", 16, 1), ("triangle", 16, 2), ("line", 4, 11), ("line", 4, 12), ("line", 4, 13),
        ("line", 4, 14), ("line", 4, 20)]
    gmsh = pytest.importorskip("gmsh")
    gmsh.initialize(interruptible=False)  # gmsh would leave SIGINT at its default action
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(tmp_path / "m.msh"))
        groups = {}
        for dim, tag in gmsh.model.getEntities():
            (label,) = gmsh.model.getPhysicalGroupsForEntity(dim, tag)
            _, _, nodes = gmsh.model.mesh.getElements(dim, tag)
            groups[(dim, int(label))] = np.sort(np.asarray(nodes[0], dtype=np.int64).reshape(-1, dim + 1) - 1, axis=1)
        for label in (1, 2):
            want = np.sort(mesh.triangles[mesh.cell_labels == label], axis=1)
            np.testing.assert_array_equal(groups[(2, label)], want)
        for label in (11, 12, 13, 14, 20):
            want = np.sort(mesh.labelled_edges[mesh.edge_labels == label], axis=1)
            np.testing.assert_array_equal(groups[(1, label)], want)
    finally:
        gmsh.finalize()


def test_medit_file_has_references_and_edges(tmp_path):
    mesh = Mesh(np.array([[0, 0], [1, 0], [1, 1], [0, 1.5]]), np.array([[0, 1, 2], [0, 2, 3]]),
                cell_labels=[3, 0], labelled_edges=[[0, 1], [3, 0], [0, 2]], edge_labels=[5, 6, 9])
    write_mesh(mesh, tmp_path / "m.mesh")
    assert (tmp_path / "m.mesh").read_text() == (
        "MeshVersionFormatted 2\n\nDimension 2\n\nVertices\n4\n0 0 1\n1 0 1\n1 1 1\n0 1.5 1\n\n"
        "Triangles\n2\n1 2 3 3\n1 3 4 0\n\nEdges\n3\n1 2 5\n4 1 6\n1 3 9\n\nEnd\n")


def test_unlabelled_files_are_unchanged(tmp_path):
    # Medit: the bytes written before labels existed (triangle references from
    # cell_data["medit:ref"], else 1; no Edges)
    square = Mesh(np.array([[0, 0], [1, 0], [1, 1], [0, 1.5]]), np.array([[0, 1, 2], [0, 2, 3]]))
    head = "MeshVersionFormatted 2\n\nDimension 2\n\nVertices\n4\n0 0 1\n1 0 1\n1 1 1\n0 1.5 1\n\nTriangles\n2\n"
    write_mesh(square, tmp_path / "a.mesh")
    assert (tmp_path / "a.mesh").read_text() == head + "1 2 3 1\n1 3 4 1\n\nEnd\n"
    write_mesh(square.replace(cell_data={"medit:ref": np.array([3, 7])}), tmp_path / "b.mesh")
    assert (tmp_path / "b.mesh").read_text() == head + "1 2 3 3\n1 3 4 7\n\nEnd\n"
    # meshio formats: the bytes of meshio's writer on the triangle block alone
    mesh = _mesh()
    assert not mesh.has_labels
    for suffix, kwargs in ((".vtu", {}), (".msh", {"file_format": "gmsh", "binary": True})):
        points = mesh.points if suffix == ".msh" else np.column_stack([mesh.points, np.zeros(mesh.n_points)])
        meshio.Mesh(points, [("triangle", mesh.triangles)], point_data=dict(mesh.point_data),
                    cell_data={k: [v] for k, v in mesh.cell_data.items()}).write(tmp_path / f"ref{suffix}", **kwargs)
        write_mesh(mesh, tmp_path / f"ours{suffix}")
        assert (tmp_path / f"ours{suffix}").read_bytes() == (tmp_path / f"ref{suffix}").read_bytes()
        back = read_mesh(tmp_path / f"ours{suffix}")
        assert not back.has_labels
        assert back.labelled_edges.shape == (0, 2)
        assert "gmsh:dim_tags" not in back.point_data
    mesh.write(tmp_path / "w.msh")  # Mesh.write is write_mesh: Gmsh 4.1 for .msh
    assert (tmp_path / "w.msh").read_bytes() == (tmp_path / "ours.msh").read_bytes()


def test_reading_lines_that_are_not_labelled_edges(tmp_path, caplog):
    g = grid(0.0, 1.0, 0.0, 1.0, 2, 2)
    # line cells without any label field: read as before, no labels
    meshio.Mesh(g.points, [("triangle", g.triangles), ("line", [[0, 1], [0, 4]])]).write(tmp_path / "a.vtu")
    back = read_mesh(tmp_path / "a.vtu")
    np.testing.assert_array_equal(back.triangles, g.triangles)
    assert not back.has_labels
    # labelled lines that are not mesh edges, or repeat one, are dropped (logged)
    lines = np.array([[0, 1], [0, 5], [1, 0], [1, 2], [3, 3]])
    meshio.Mesh(g.points, [("triangle", g.triangles), ("line", lines)],
                cell_data={"medit:ref": [np.full(g.n_triangles, 4), np.array([1, 2, 3, 4, 5])]}).write(
        tmp_path / "b.mesh")
    with caplog.at_level(logging.WARNING, logger="anisoadapt"):
        back = read_mesh(tmp_path / "b.mesh")
    assert "2 line cells are not edges" in caplog.text
    assert "1 line cells repeat an edge" in caplog.text
    assert back.labelled_edges.tolist() == [[0, 1], [1, 2]]
    assert back.edge_labels.tolist() == [1, 4]
    assert (back.cell_labels == 4).all()
    # a non-integer "label" field is data, not labels
    meshio.Mesh(g.points, [("triangle", g.triangles)], cell_data={"label": [np.full(g.n_triangles, 0.5)]}).write(
        tmp_path / "c.vtu")
    back = read_mesh(tmp_path / "c.vtu")
    assert not back.has_labels
    assert (back.cell_data["label"] == 0.5).all()


def test_labels_beyond_32_bits_are_refused_in_gmsh(tmp_path):
    mesh = labelled().relabel(cells={1: 2**40})
    with pytest.raises(ValueError, match="Gmsh stores labels as 32-bit integers, cell_labels are in"):
        write_mesh(mesh, tmp_path / "m.msh")
    write_mesh(mesh, tmp_path / "m.vtu")
    assert read_mesh(tmp_path / "m.vtu").cell_labels.max() == 2**40


def test_gmsh22_with_edges_drops_the_cell_data(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="anisoadapt"):
        write_mesh(labelled(), tmp_path / "m.msh", file_format="gmsh22")
    assert "written without the cell data error, n" in caplog.text
    assert (tmp_path / "m.msh").read_bytes().startswith(b"$MeshFormat\n2.2 1 8\n")


@pytest.mark.parametrize("version", [4.1, 2.2])
def test_reads_gmsh_meshes_physical_groups(tmp_path, version):
    gmsh = pytest.importorskip("gmsh")
    gmsh.initialize(interruptible=False)  # gmsh would leave SIGINT at its default action
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("plate")
        occ = gmsh.model.occ
        occ.cut([(2, occ.addRectangle(-2, -1, 0, 4, 2))], [(2, occ.addDisk(0, 0, 0, 0.5, 0.5))])
        occ.synchronize()
        curves = [tag for _, tag in gmsh.model.getEntities(1)]
        hole = [c for c in curves if gmsh.model.getType(1, c) == "Circle" or gmsh.model.getType(1, c) == "Ellipse"]
        gmsh.model.addPhysicalGroup(1, [c for c in curves if c not in hole], 1)
        gmsh.model.addPhysicalGroup(1, hole, 2)
        gmsh.model.addPhysicalGroup(2, [tag for _, tag in gmsh.model.getEntities(2)], 3)
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.3)
        gmsh.model.mesh.generate(2)
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.write(str(tmp_path / "plate.msh"))
    finally:
        gmsh.finalize()
    mesh = read_mesh(tmp_path / "plate.msh")
    mesh.check()
    assert (mesh.cell_labels == 3).all()
    m = 0.5 * (mesh.points[mesh.boundary_edges[:, 0]] + mesh.points[mesh.boundary_edges[:, 1]])
    on_hole = np.hypot(m[:, 0], m[:, 1]) < 0.6
    np.testing.assert_array_equal(mesh.boundary_labels, np.where(on_hole, 2, 1))
    assert len(mesh.interface_edges) == 0


def test_mmg2d_keeps_the_labels(tmp_path):
    """A labelled Medit pair through mmg2d_O3: every output boundary edge carries its
    side's label, every interface edge (x = 0.5) the interface's, every triangle its
    region's.

    What mmg2d needs: nothing beyond the labels in the file. It keeps the triangles'
    references, treats an edge between triangles of different references as an interface
    it keeps (and writes it in Edges, with reference 0 if we gave it none), takes the
    edge references from the Edges section (without one, its boundary edges come back
    with reference 0) and gives them to the edges it splits, and makes the vertices where
    an edge reference changes required vertices. No RequiredEdges, no -nosurf (that
    would freeze the boundary and the interface: neither would be refined).
    """
    mesh = two_regions(8)
    x = mesh.points[:, 0]
    h = 0.01 + 0.1 * np.abs(x - 0.3)  # fine near x = 0.3, so the left region is refined
    metric = np.zeros((mesh.n_points, 2, 2))
    metric[:, 0, 0], metric[:, 1, 1] = 1.0 / h**2, 1.0 / 0.05**2
    write_mesh(mesh, tmp_path / "in.mesh")
    write_metric(tmp_path / "in.sol", metric)
    p = subprocess.run([mmg2d(), "-v", "-1", "-in", "in.mesh", "-sol", "in.sol", "-out", "out.mesh"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60, check=False)
    assert p.returncode == 0, p.stdout + p.stderr
    out = read_mesh(tmp_path / "out.mesh")
    out.check()
    assert out.n_triangles > 5 * mesh.n_triangles
    pts = out.points
    np.testing.assert_array_equal(out.cell_labels, np.where(pts[out.triangles].mean(axis=1)[:, 0] < 0.5, 1, 2))
    np.testing.assert_array_equal(out.boundary_labels, side_of(pts, out.boundary_edges) + 10)
    on_interface = (pts[out.edges, 0] == 0.5).all(axis=1)
    assert len(out.interface_edges) == on_interface.sum() > len(mesh.interface_edges)  # refined, kept
    assert (pts[out.interface_edges, 0] == 0.5).all()
    assert (out.interface_labels == 20).all()


@pytest.mark.parametrize("suffix", [".msh", ".mesh", ".vtu"])
def test_mesh_write_carries_the_labels_through_meshio(tmp_path, suffix):
    mesh = labelled()
    mesh.write(tmp_path / f"m{suffix}")  # meshio's writers: Gmsh 2.2 for a labelled .msh
    if suffix == ".msh":
        assert (tmp_path / "m.msh").read_bytes().startswith(b"$MeshFormat\n2.2 1 8\n")
    assert_same_labels(read_mesh(tmp_path / f"m{suffix}"), mesh)
    assert_same_labels(Mesh.read(tmp_path / f"m{suffix}"), mesh)
