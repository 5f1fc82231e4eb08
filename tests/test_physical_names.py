"""Label names: Gmsh's physical names from a .geo (Domain.from_gmsh), carried by the meshes
of the domain, written as $PhysicalNames in .msh 4.1 and 2.2, read back by read_mesh, by
meshio and by Gmsh itself."""

import logging
from pathlib import Path

import meshio
import numpy as np
import pytest
from anisoadapt.domain import Domain
from anisoadapt.io import read_mesh, write_mesh
from anisoadapt.mesh import Mesh
from anisoadapt.meshing import mesh_domain
from anisoadapt.remesh import remesh
from test_labels import two_regions

DATA = Path(__file__).parent / "data"
PLATE = {(1, 1): "outer", (1, 2): "hole", (2, 10): "plate"}


def gmsh_names(path) -> dict:
    """{(dim, tag): name} of the physical groups Gmsh sees in a file."""
    gmsh = pytest.importorskip("gmsh")
    gmsh.initialize(interruptible=False)  # gmsh would leave SIGINT at its default action
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(path))
        return {(dim, tag): gmsh.model.getPhysicalName(dim, tag) for dim, tag in gmsh.model.getPhysicalGroups()}
    finally:
        gmsh.finalize()


def test_from_gmsh_keeps_the_names_and_meshes_carry_them():
    pytest.importorskip("gmsh")
    d = Domain.from_gmsh(DATA / "plate_hole.geo")
    assert d.label_names == PLATE
    assert Domain.from_gmsh(DATA / "square_disc.geo").label_names == {
        (1, 3): "sides", (1, 4): "interface", (2, 1): "matrix", (2, 2): "inclusion"}
    mesh = mesh_domain(d, 300)
    assert mesh.label_names == PLATE
    metric = np.tile(np.eye(2) / 0.3**2, (mesh.n_points, 1, 1))
    assert remesh(mesh, metric)[0].label_names == PLATE
    assert Domain.from_mesh(mesh).label_names == PLATE
    assert Domain.rectangle(0, 1, 0, 1).label_names == {}


@pytest.mark.parametrize("version", ["4.1", "2.2"])
def test_msh_names_are_what_gmsh_meshio_and_read_mesh_see(tmp_path, version):
    pytest.importorskip("gmsh")
    mesh = mesh_domain(Domain.from_gmsh(DATA / "plate_hole.geo"), 300)
    path = tmp_path / "plate.msh"
    write_mesh(mesh, path, **({} if version == "4.1" else {"file_format": "gmsh22"}))
    assert path.read_bytes().startswith(f"$MeshFormat\n{version} 1 8\n".encode())
    assert gmsh_names(path) == PLATE
    back = read_mesh(path)
    assert back.label_names == PLATE
    np.testing.assert_array_equal(np.sort(back.edge_labels), np.sort(mesh.edge_labels))
    field = {k: v.tolist() for k, v in meshio.read(path).field_data.items()}
    assert field == {"outer": [1, 1], "hole": [2, 1], "plate": [10, 2]}
    assert Mesh.read(path).label_names == PLATE  # meshio's reading, through field_data


def test_only_the_names_of_present_labels_are_written_and_a_name_may_repeat(tmp_path, caplog):
    mesh = two_regions(4).replace(label_names={(2, 1): "left", (2, 2): "right", (1, 20): "left",
                                               (1, 11): "bottom", (1, 99): "absent", (2, 7): "absent too"})
    write_mesh(mesh, tmp_path / "m.msh")
    want = {(2, 1): "left", (2, 2): "right", (1, 20): "left", (1, 11): "bottom"}
    assert read_mesh(tmp_path / "m.msh").label_names == want  # both "left"s
    seen = gmsh_names(tmp_path / "m.msh")
    assert {k: v for k, v in seen.items() if v} == want  # the other groups are unnamed
    assert {k for k in seen} == {(2, 1), (2, 2), (1, 11), (1, 12), (1, 13), (1, 14), (1, 20)}
    with caplog.at_level(logging.WARNING, logger="anisoadapt"):  # meshio's field_data: one label a name
        write_mesh(mesh, tmp_path / "m22.msh", file_format="gmsh22")
    assert "the name 'left' of several labels is written for label 20 (dim 1) only" in caplog.text
    assert read_mesh(tmp_path / "m22.msh").label_names == {k: v for k, v in want.items() if k != (2, 1)}


def test_relabel_moves_the_names():
    mesh = two_regions(2).replace(label_names={(2, 1): "left", (2, 2): "right", (1, 20): "interface"})
    out = mesh.relabel(cells={1: 5, 2: 5}, edges={20: 0})
    assert out.label_names == {(2, 5): "left"}
    assert not out.interface_edges.size


def test_names_without_labels_and_in_other_formats(tmp_path):
    named = two_regions(4).replace(label_names={(2, 1): "left"})
    write_mesh(named, tmp_path / "m.vtu")  # no place for names: the labels only
    back = read_mesh(tmp_path / "m.vtu")
    assert back.has_labels
    assert back.label_names == {}
    plain = Mesh(named.points, named.triangles, label_names={(2, 0): "all"})
    write_mesh(plain, tmp_path / "p.msh")  # no labels: written as before labels existed
    assert b"$PhysicalNames" not in (tmp_path / "p.msh").read_bytes()


@pytest.mark.parametrize(
    ("names", "message"),
    [
        ({(3, 1): "volume"}, r"key \(3, 1\) is not a \(dim, label\) pair of integers with dim 1 or 2"),
        ({1: "x"}, r"key 1 is not a \(dim, label\) pair"),
        ({(2, 1): 'say "hi"'}, r"label_names\[\(2, 1\)\] is 'say \"hi\"': a name is a non-empty string"),
        ({(2, 1): ""}, "a name is a non-empty string"),
        ({(1, 1): 5}, "a name is a non-empty string"),
    ],
)
def test_names_validation(names, message):
    mesh = two_regions(2)
    with pytest.raises(ValueError, match=message):
        mesh.replace(label_names=names)
    with pytest.raises(ValueError, match=message):
        Domain(*_rectangle_parts(), label_names=names)
    with pytest.raises(TypeError, match="label_names must be a dict"):
        mesh.replace(label_names=[((2, 1), "a")])


def _rectangle_parts():
    d = Domain.rectangle(0, 1, 0, 1)
    return d.curves, d.curve_labels, d.subdomains


def test_malformed_physical_names_are_refused(tmp_path):
    mesh = two_regions(2).replace(label_names={(2, 1): "left"})
    write_mesh(mesh, tmp_path / "m.msh")
    data = (tmp_path / "m.msh").read_bytes().replace(b'2 1 "left"', b"2 1 left")
    (tmp_path / "bad.msh").write_bytes(data)
    with pytest.raises(ValueError, match=r"\$PhysicalNames entry 1 of 1 is b'2 1 left\\n', expected dim tag"):
        read_mesh(tmp_path / "bad.msh")
