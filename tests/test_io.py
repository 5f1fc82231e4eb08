"""Mesh and metric files: exact round trips through meshio, Medit .sol, validation, MMG2D."""

import functools
import importlib.util
import shutil
import subprocess
from pathlib import Path

import meshio
import numpy as np
import pytest
from anisoadapt.generators import grid
from anisoadapt.io import read_mesh, read_metric, read_sol, write_mesh, write_metric, write_sol
from anisoadapt.mesh import Mesh
from anisoadapt.tensor import pack, unpack


def _mesh() -> Mesh:
    """A small grid with full-precision coordinates and point/cell fields."""
    m = grid(0.0, 2.0, 0.0, 1.0, 4, 3)
    rng = np.random.default_rng(0)
    p = m.points.copy()
    inner = (p[:, 0] > 0) & (p[:, 0] < 2) & (p[:, 1] > 0) & (p[:, 1] < 1)
    p[inner] += rng.uniform(-0.05, 0.05, (inner.sum(), 2))
    n, t = len(p), m.n_triangles
    metric = np.column_stack([rng.uniform(1, 5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(1, 5, n)])
    return Mesh(p, m.triangles, point_data={"metric": metric, "u": rng.random(n)},
                cell_data={"error": rng.random(t)})


@functools.cache
def _mmg2d_or_reason() -> tuple[str | None, str]:
    """(path of mmg2d_O3, "") from the mmgpy wheel (a `test` extra), else (None, why not)."""
    spec = importlib.util.find_spec("mmgpy")  # located, not imported (its import is slow)
    if spec is None or not spec.origin:
        return None, "mmgpy is not installed: pip install -e '.[test]' installs it"
    folder = Path(spec.origin).parent
    path = folder / "bin" / "mmg2d_O3"
    if path.is_file():
        return str(path), ""
    found = shutil.which("mmg2d_O3")
    return (found, "") if found else (None, f"the mmgpy wheel in {folder} ships no bin/mmg2d_O3")


def mmg2d() -> str:
    """The mmg2d_O3 executable; fails the test (not a skip) without it, so that the MMG
    round trips cannot silently stop running."""
    path, reason = _mmg2d_or_reason()
    if path is None:
        pytest.fail(reason)
    return path


@pytest.mark.parametrize("suffix", [".vtu", ".msh"])
def test_meshio_reads_back_what_we_write(tmp_path, suffix):
    mesh = _mesh()
    path = tmp_path / f"m{suffix}"
    write_mesh(mesh, path)
    if suffix == ".msh":
        assert path.read_bytes().startswith(b"$MeshFormat\n4.1 1 8\n")  # Gmsh 4.1, binary, 8-byte reals
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points[:, :2], mesh.points)
    assert not m.points[:, 2:].any()
    np.testing.assert_array_equal(m.cells_dict["triangle"], mesh.triangles)
    for name in ("metric", "u"):
        np.testing.assert_array_equal(m.point_data[name], mesh.point_data[name])
    np.testing.assert_array_equal(m.cell_data_dict["error"]["triangle"], mesh.cell_data["error"])
    back = read_mesh(path)
    np.testing.assert_array_equal(back.points, mesh.points)
    np.testing.assert_array_equal(back.triangles, mesh.triangles)
    np.testing.assert_array_equal(back.point_data["metric"], mesh.point_data["metric"])


def test_medit_mesh_and_sol_round_trip(tmp_path):
    mesh = _mesh()
    mesh = mesh.replace(cell_data={"medit:ref": np.arange(mesh.n_triangles) % 3 + 1})
    write_mesh(mesh, tmp_path / "m.mesh")
    m = meshio.read(tmp_path / "m.mesh")
    np.testing.assert_array_equal(m.points, mesh.points)  # shortest repr: exact
    np.testing.assert_array_equal(m.cells_dict["triangle"], mesh.triangles)
    np.testing.assert_array_equal(m.cell_data_dict["medit:ref"]["triangle"], mesh.cell_data["medit:ref"])
    np.testing.assert_array_equal(m.point_data["medit:ref"], np.ones(mesh.n_points))
    metric = _mesh().point_data["metric"]
    write_metric(tmp_path / "m.sol", metric)
    np.testing.assert_array_equal(read_sol(tmp_path / "m.sol"), metric)
    got = read_metric(tmp_path / "m.sol", mesh.n_points)
    assert got.shape == (mesh.n_points, 2, 2)
    np.testing.assert_array_equal(pack(got), metric)


def test_metric_in_npy_and_point_data(tmp_path):
    mesh = _mesh()
    metric = unpack(mesh.point_data["metric"])
    write_metric(tmp_path / "m.npy", metric)
    np.testing.assert_array_equal(read_metric(tmp_path / "m.npy"), metric)
    write_metric(tmp_path / "m.vtu", metric, mesh.replace(point_data={}))
    np.testing.assert_array_equal(read_metric(tmp_path / "m.vtu", mesh.n_points), metric)
    with pytest.raises(ValueError, match="needs the mesh"):
        write_metric(tmp_path / "x.vtu", metric)
    with pytest.raises(ValueError, match="cannot hold a metric"):
        write_metric(tmp_path / "x.mesh", metric, mesh)


def test_mmg_style_sol_header_and_scalar_sizes(tmp_path):
    # mmg2d writes the keyword and its value on separate lines
    (tmp_path / "t.sol").write_text("MeshVersionFormatted\n 2\n\nDimension\n 2\n\nSolAtVertices\n2\n1 3\n"
                                    " 2.5 0.5 3\n 1e2 -1 4e1\n\nEnd\n")
    np.testing.assert_array_equal(read_sol(tmp_path / "t.sol"), [[2.5, 0.5, 3.0], [100.0, -1.0, 40.0]])
    (tmp_path / "s.sol").write_text("MeshVersionFormatted 2\nDimension 2\nSolAtVertices\n3\n1 1\n0.5\n0.25\n2\nEnd\n")
    np.testing.assert_allclose(read_sol(tmp_path / "s.sol"), [[4, 0, 4], [16, 0, 16], [0.25, 0, 0.25]])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("MeshVersionFormatted 2\nDimension 2\nSolAtVertices\n3\n1 3\n1 0 1\n1 0 1\nEnd\n",
         "SolAtVertices announces 3 vertices x 3 values, found 6 numbers"),
        ("MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n1\n1 3\n1 0 1\nEnd\n", "dimension 3"),
        ("MeshVersionFormatted 2\nDimension 2\nSolAtVertices\n1\n2 1 3\n1 1 0 1\nEnd\n", "solution types [1, 3]"),
        ("MeshVersionFormatted 2\nDimension 2\nSolAtTriangles\n1\n1 3\n1 0 1\nEnd\n",
         "unexpected keyword 'SolAtTriangles'"),
        ("MeshVersionFormatted 2\nDimension 2\nEnd\n", "no SolAtVertices section"),
        ("MeshVersionFormatted 2\nDimension 2\nSolAtVertices\nmany\n", "expected the number of vertices, got b'many'"),
        ("MeshVersionFormatted 2\nDimension 2\nSolAtVertices\n2\n1 1\n0.5 -1\nEnd\n", "size at vertex 1 is -1.0"),
    ],
)
def test_bad_sol_files(tmp_path, text, message):
    (tmp_path / "bad.sol").write_text(text)
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        read_sol(tmp_path / "bad.sol")


def test_metric_validation_names_the_problem(tmp_path):
    metric = np.tile([2.0, 0.0, 3.0], (9, 1))
    write_sol(tmp_path / "ok.sol", metric)
    with pytest.raises(ValueError, match="has a metric for 9 vertices, the mesh has 12"):
        read_metric(tmp_path / "ok.sol", 12)
    metric[4] = [1.0, -2.0, 1.0]  # det < 0
    write_sol(tmp_path / "indefinite.sol", metric)
    with pytest.raises(ValueError, match=r"indefinite\.sol: metric at point 4 is not positive definite"):
        read_metric(tmp_path / "indefinite.sol", 9)
    metric[4] = [-1.0, 0.0, 1.0]
    write_sol(tmp_path / "negative.sol", metric)
    with pytest.raises(ValueError, match="metric at point 4 is not positive definite"):
        read_metric(tmp_path / "negative.sol")
    with pytest.raises(ValueError, match="has no point data 'metric'"):
        write_mesh(grid(0, 1, 0, 1, 2, 2), tmp_path / "plain.vtu")
        read_metric(tmp_path / "plain.vtu")
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_metric(tmp_path / "missing.sol")


def test_read_mesh_errors_and_orientation(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.vtu: no such file"):
        read_mesh(tmp_path / "missing.vtu")
    (tmp_path / "junk.vtu").write_text("not xml at all")
    with pytest.raises(ValueError, match="cannot read"):
        read_mesh(tmp_path / "junk.vtu")
    p3 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.5]], dtype=float)
    meshio.Mesh(p3, [("triangle", [[0, 1, 2]])]).write(tmp_path / "tilted.vtu")
    with pytest.raises(ValueError, match="not planar"):
        read_mesh(tmp_path / "tilted.vtu")
    meshio.Mesh(p3[:, :2], [("line", [[0, 1]])]).write(tmp_path / "lines.vtu")
    with pytest.raises(ValueError, match="no triangle cells"):
        read_mesh(tmp_path / "lines.vtu")
    # clockwise triangles in a file are turned counter-clockwise
    m = grid(0, 1, 0, 1, 3, 3)
    meshio.Mesh(m.points, [("triangle", m.triangles[:, ::-1])]).write(tmp_path / "cw.vtu")
    back = read_mesh(tmp_path / "cw.vtu")
    assert (back.areas > 0).all()
    back.check()
    with pytest.raises(ValueError, match="cannot write"):
        write_mesh(m, tmp_path / "m.unknown-format")


def test_mmg2d_accepts_our_medit_pair(tmp_path):
    binary = mmg2d()
    mesh = grid(0, 2, 0, 1, 8, 4)
    x = mesh.points[:, 0]
    h = 0.02 + 0.2 * np.abs(x - 1.0)  # graded across x = 1
    metric = np.column_stack([1 / h**2, np.zeros_like(h), np.full_like(h, 1 / 0.1**2)])
    write_mesh(mesh, tmp_path / "in.mesh")
    write_metric(tmp_path / "in.sol", metric)
    p = subprocess.run([binary, "-v", "-1", "-in", "in.mesh", "-sol", "in.sol", "-out", "out.mesh"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    out = read_mesh(tmp_path / "out.mesh")
    out.check()
    assert out.n_triangles > 2 * mesh.n_triangles  # it refined to the metric we gave
    assert abs(out.areas.sum() - 2.0) < 1e-9
    back = read_metric(tmp_path / "out.sol", out.n_points)  # mmg2d's own .sol reads back
    assert back.shape == (out.n_points, 2, 2)


def test_text_rows_round_trip_and_shape_check():
    from anisoadapt import _core

    rng = np.random.default_rng(3)
    reals = np.concatenate([rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-300, 300, size=(50, 3)),
                            [[0.0, -0.0, 5e-324], [1.0, 1e16, -123456789.125]]])
    ints = rng.integers(-(2**62), 2**62, size=(len(reals), 2))
    lines = _core.text_rows(reals, ints).decode().splitlines()
    assert len(lines) == len(reals)
    for line, r, z in zip(lines, reals, ints):
        fields = line.split(" ")
        back = np.array([float(v) for v in fields[:3]])
        assert np.array_equal(back, r) and np.array_equal(np.signbit(back), np.signbit(r))
        assert [int(v) for v in fields[3:]] == z.tolist()
    assert _core.text_rows(np.zeros((2, 0)), np.array([[7], [8]])) == b"7\n8\n"
    with pytest.raises(ValueError, match="text_rows needs"):
        _core.text_rows(np.zeros((3, 2)), np.zeros((2, 1), dtype=np.int64))


def test_medit_text_is_the_same_on_threads_and_parses_back(tmp_path, monkeypatch):
    """The Medit writers format blocks on threads (write_mesh(..., threads=)) and the reader
    parses numbers in the core (_core.parse_numbers): the bytes do not depend on the
    threads, and what is read back is exactly what was written."""
    import anisoadapt.io_medit as io_medit
    from anisoadapt import _core

    monkeypatch.setattr(io_medit, "ROWS_PER_BLOCK", 37)  # many blocks on a small mesh
    mesh = grid(0.0, 1.0, 0.0, 1.0, 13, 9)
    rng = np.random.default_rng(3)
    mesh = mesh.replace(points=mesh.points + rng.normal(scale=1e-3, size=mesh.points.shape) * [[0, 1]])
    metric = pack(np.tile(np.diag([3.0, 1.0 / 7.0]), (mesh.n_points, 1, 1)))
    for threads in (1, 3):
        write_mesh(mesh, tmp_path / f"m{threads}.mesh", threads=threads)
        write_metric(tmp_path / f"m{threads}.sol", metric, mesh, threads=threads)
    for suffix in (".mesh", ".sol"):
        assert (tmp_path / f"m1{suffix}").read_bytes() == (tmp_path / f"m3{suffix}").read_bytes()
    back = read_mesh(tmp_path / "m3.mesh")
    assert np.array_equal(back.points, mesh.points) and np.array_equal(back.triangles, mesh.triangles)
    assert np.array_equal(pack(read_metric(tmp_path / "m3.sol", mesh.n_points)), metric)
    # the parser: signs, exponents, a word or a number glued to text ends the numbers
    values, end = _core.parse_numbers(b" 1 +2\n-3e2\t4.5e-1 5x 6", 0, 10)
    assert values.tolist() == [1.0, 2.0, -300.0, 0.45] and end == len(b" 1 +2\n-3e2\t4.5e-1")
    assert _core.parse_numbers(b"1 2 3", 2, 1)[0].tolist() == [2.0]
    assert _core.parse_numbers(b"", 0, 5)[0].size == 0
    with pytest.raises(ValueError, match="offset"):
        _core.parse_numbers(b"1 2", 9, 1)
    with pytest.raises(ValueError, match="threads"):
        write_mesh(mesh, tmp_path / "bad.mesh", threads=-1)
