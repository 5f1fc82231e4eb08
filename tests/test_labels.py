"""Labels on the Mesh: defaults, validation, boundary_labels alignment, interfaces, relabel,
the generators' side labels."""

import hashlib

import numpy as np
import pytest
from anisoadapt.generators import SIDES, grid, rectangle, rows
from anisoadapt.mesh import Mesh

SQUARE_POINTS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
SQUARE_TRIS = np.array([[0, 1, 2], [0, 2, 3]])


def side_of(points: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Side label of edges of the unit square by their midpoints: 1 bottom, 2 right, 3 top,
    4 left, 0 inside."""
    m = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]])
    return np.select([m[:, 1] == 0, m[:, 0] == 1, m[:, 1] == 1, m[:, 0] == 0], [1, 2, 3, 4], 0)


def two_regions(nx: int = 4) -> Mesh:
    """Unit square, triangles labelled 1 left and 2 right of x = 0.5, sides 11..14,
    interface edges on x = 0.5 labelled 20."""
    g = grid(0.0, 1.0, 0.0, 1.0, nx, nx)
    p, t = g.points, g.triangles
    cells = np.where(p[t].mean(axis=1)[:, 0] < 0.5, 1, 2)
    b = g.boundary_edges
    e = g.edges
    iface = e[(p[e, 0] == 0.5).all(axis=1)]
    return Mesh(p, t, cell_labels=cells, labelled_edges=np.vstack([b, iface]),
                edge_labels=np.r_[side_of(p, b) + 10, np.full(len(iface), 20)])


def test_unlabelled_defaults():
    mesh = Mesh(SQUARE_POINTS, SQUARE_TRIS, {"u": np.arange(4.0)}, {"e": np.ones(2)})  # positional, as before
    assert mesh.point_data["u"][3] == 3.0
    assert mesh.cell_data["e"].shape == (2,)
    assert mesh.cell_labels.dtype == np.int64
    assert mesh.cell_labels.shape == (2,)
    assert not mesh.cell_labels.any()
    assert mesh.labelled_edges.dtype == np.int64
    assert mesh.labelled_edges.shape == (0, 2)
    assert mesh.edge_labels.dtype == np.int64
    assert mesh.edge_labels.shape == (0,)
    assert not mesh.has_labels
    np.testing.assert_array_equal(mesh.boundary_labels, np.zeros(4))
    assert mesh.interface_edges.shape == (0, 2)
    assert mesh.interface_labels.shape == (0,)
    empty = Mesh(np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64))
    assert empty.cell_labels.shape == (0,)
    assert empty.boundary_labels.shape == (0,)


def test_labels_are_normalised():
    mesh = Mesh(SQUARE_POINTS, SQUARE_TRIS, cell_labels=[3, 4.0], labelled_edges=[[1, 0], [2, 3]],
                edge_labels=np.array([7, 8], dtype=np.int8))
    for a in (mesh.cell_labels, mesh.labelled_edges, mesh.edge_labels):
        assert a.dtype == np.int64
        assert a.flags.c_contiguous
    assert mesh.cell_labels.tolist() == [3, 4]
    assert mesh.has_labels
    assert mesh.labelled_edges.tolist() == [[1, 0], [2, 3]]  # orientation as given
    assert Mesh(SQUARE_POINTS, SQUARE_TRIS, cell_labels=[0, 0], labelled_edges=[], edge_labels=[]).has_labels is False
    assert Mesh(SQUARE_POINTS, SQUARE_TRIS, cell_labels=[0, 0], labelled_edges=[[0, 1]], edge_labels=[0]).has_labels


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cell_labels": [1, 2, 3]}, r"cell_labels has shape \(3,\), expected \(2,\)"),
        ({"cell_labels": [[1, 2]]}, r"cell_labels has shape \(1, 2\), expected \(2,\)"),
        ({"cell_labels": [1.0, 2.5]}, r"cell_labels must hold integers, row 1 is 2.5"),
        ({"cell_labels": [True, False]}, "cell_labels must hold integers, got dtype bool"),
        ({"cell_labels": ["a", "b"]}, "cell_labels must hold integers, got dtype <U1"),
        ({"labelled_edges": [[0, 1]]}, "labelled_edges given without edge_labels"),
        ({"edge_labels": [1]}, "edge_labels given without labelled_edges"),
        ({"labelled_edges": [[0, 1, 2]], "edge_labels": [1]}, r"labelled_edges has shape \(1, 3\), expected \(k, 2\)"),
        ({"labelled_edges": [[0, 1], [1, 2]], "edge_labels": [1]}, r"edge_labels has shape \(1,\), expected \(2,\)"),
        ({"labelled_edges": [[0, 1.5]], "edge_labels": [1]}, r"labelled_edges must hold integers, row 0 is \[0.0, 1.5\]"),
        ({"labelled_edges": [[0, 1]], "edge_labels": [0.5]}, "edge_labels must hold integers"),
        ({"labelled_edges": [[0, 4]], "edge_labels": [1]}, r"labelled edge 0 \[0, 4\] indexes points outside \[0, 3\]"),
        ({"labelled_edges": [[0, 1], [-1, 2]], "edge_labels": [1, 1]}, r"labelled edge 1 \[-1, 2\] indexes points"),
        ({"labelled_edges": [[0, 1], [1, 3]], "edge_labels": [1, 2]},
         r"labelled edge 1 \[1, 3\] is not an edge of the mesh"),  # the other diagonal
        ({"labelled_edges": [[2, 2]], "edge_labels": [1]}, r"labelled edge 0 \[2, 2\] is not an edge of the mesh"),
        ({"labelled_edges": [[0, 1], [1, 2], [1, 0]], "edge_labels": [1, 2, 3]},
         r"edge \[1, 0\] is labelled twice \(labelled edges 0 and 2\)"),
        ({"labelled_edges": [[0, 2], [0, 2]], "edge_labels": [1, 1]}, r"edge \[0, 2\] is labelled twice"),
    ],
)
def test_label_validation_names_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Mesh(SQUARE_POINTS, SQUARE_TRIS, **kwargs)


def test_stale_labels_are_refused_by_replace():
    mesh = two_regions()
    with pytest.raises(ValueError, match="cell_labels has shape"):
        mesh.replace(triangles=mesh.triangles[:-1])
    other = grid(0.0, 1.0, 0.0, 1.0, 4, 4).triangles[:, [0, 1, 2]].copy()
    other[:, [1, 2]] = other[:, [2, 1]]  # same vertices, other orientation: same edges
    assert mesh.replace(triangles=other).edge_labels.shape == mesh.edge_labels.shape
    moved = mesh.replace(points=mesh.points * 2.0)  # labels travel with replace
    np.testing.assert_array_equal(moved.edge_labels, mesh.edge_labels)
    np.testing.assert_array_equal(moved.cell_labels, mesh.cell_labels)


def test_boundary_labels_follow_the_edges_under_reordering():
    mesh = two_regions(5)
    p = mesh.points
    np.testing.assert_array_equal(mesh.boundary_labels, side_of(p, mesh.boundary_edges) + 10)
    rng = np.random.default_rng(1)
    for _ in range(3):
        t = mesh.triangles[rng.permutation(mesh.n_triangles)]
        t = np.roll(t, rng.integers(3), axis=1)  # another first vertex, same orientation
        rows = rng.permutation(len(mesh.labelled_edges))
        edges = mesh.labelled_edges[rows]
        flip = rng.random(len(edges)) < 0.5
        edges[flip] = edges[flip, ::-1]
        shuffled = Mesh(p, t, labelled_edges=edges, edge_labels=mesh.edge_labels[rows])
        b = shuffled.boundary_edges
        assert not np.array_equal(b, mesh.boundary_edges)
        np.testing.assert_array_equal(shuffled.boundary_labels, side_of(p, b) + 10)
    # only the bottom labelled: the other boundary edges read 0
    bottom = mesh.labelled_edges[mesh.edge_labels == 11]
    partial = Mesh(p, mesh.triangles, labelled_edges=bottom, edge_labels=np.full(len(bottom), 5))
    np.testing.assert_array_equal(partial.boundary_labels, np.where(side_of(p, partial.boundary_edges) == 1, 5, 0))
    assert partial.interface_edges.shape == (0, 2)


def test_interface_edges_are_the_labelled_interior_edges():
    mesh = two_regions(6)
    p = mesh.points
    assert len(mesh.interface_edges) == 6
    assert (mesh.interface_labels == 20).all()
    assert (p[mesh.interface_edges, 0] == 0.5).all()
    b = {tuple(sorted(e)) for e in mesh.boundary_edges.tolist()}
    assert not b & {tuple(sorted(e)) for e in mesh.interface_edges.tolist()}
    # each interface edge has a triangle of label 1 on one side and of label 2 on the other
    for a, c in mesh.interface_edges:
        sides = mesh.cell_labels[np.flatnonzero((mesh.triangles == a).any(axis=1) & (mesh.triangles == c).any(axis=1))]
        assert sorted(sides.tolist()) == [1, 2]


def test_relabel_maps_and_drops_unlabelled_edges():
    mesh = two_regions()
    out = mesh.relabel(cells={1: 7}, edges={11: 0, 20: 21, 99: 5})
    np.testing.assert_array_equal(out.cell_labels, np.where(mesh.cell_labels == 1, 7, 2))
    keep = mesh.edge_labels != 11
    np.testing.assert_array_equal(out.labelled_edges, mesh.labelled_edges[keep])
    np.testing.assert_array_equal(out.edge_labels, np.where(mesh.edge_labels == 20, 21, mesh.edge_labels)[keep])
    np.testing.assert_array_equal(out.boundary_labels, np.where(mesh.boundary_labels == 11, 0, mesh.boundary_labels))
    assert np.array_equal(mesh.relabel().edge_labels, mesh.edge_labels)  # nothing to drop
    zero = mesh.replace(edge_labels=np.where(mesh.edge_labels == 12, 0, mesh.edge_labels)).relabel()
    assert len(zero.labelled_edges) == len(mesh.labelled_edges) - (mesh.edge_labels == 12).sum()
    assert not zero.relabel(edges={11: 0, 13: 0, 14: 0, 20: 0}, cells={1: 0, 2: 0}).has_labels


@pytest.mark.parametrize(
    ("make", "digest"),
    [
        (lambda: rectangle(-1.0, 1.0, -1.0, 1.0, 2000), "bdd787861c2bb0e9"),
        (lambda: rectangle(0.0, 3.0, 0.0, 1.0, 5000, cells="equilateral"), "d506a8688fae8251"),
        (lambda: rows(0.0, 1.0, 0.0, 1.0, 3, 3), "755a9753561fbb69"),
        (lambda: grid(0.0, 1.0, 0.0, 1.0, 1, 1), None),
        (lambda: rows(0.0, 1.0, 0.0, 1.0, 1, 2), None),
    ],
)
def test_generators_label_the_sides(make, digest):
    mesh = make()
    if digest is not None:  # the points and triangles of the generators before labels
        assert hashlib.sha256(mesh.points.tobytes() + mesh.triangles.tobytes()).hexdigest()[:16] == digest
    p = mesh.points
    x0, y0 = p.min(axis=0)
    x1, y1 = p.max(axis=0)
    m = 0.5 * (p[mesh.boundary_edges[:, 0]] + p[mesh.boundary_edges[:, 1]])
    want = np.select([m[:, 1] == y0, m[:, 0] == x1, m[:, 1] == y1, m[:, 0] == x0],
                     [SIDES["bottom"], SIDES["right"], SIDES["top"], SIDES["left"]], 0)
    np.testing.assert_array_equal(mesh.boundary_labels, want)
    assert len(mesh.labelled_edges) == len(mesh.boundary_edges)  # only boundary edges, each oriented as the boundary
    assert {tuple(e) for e in mesh.labelled_edges.tolist()} == {tuple(e) for e in mesh.boundary_edges.tolist()}
    assert not mesh.cell_labels.any()
