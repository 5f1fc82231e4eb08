"""Each C++ operation on two- to five-triangle hand-built meshes, checked after the call:
valid TDS export, every triangle CCW by the exact predicate, area preserved, corners kept."""

import numpy as np
import pytest
from anisoadapt.generators import grid
from anisoadapt.mesh import Mesh
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh
from helpers import assert_valid_rectangle

ONLY = dict(should_split=False, should_collapse=False, should_swap=False, should_smooth=False)


def only(op, **kw):
    return RemeshOptions(**{**ONLY, f"should_{op}": True, **kw})


def iso(n, h):
    """Isotropic metric asking for edge size h at n vertices."""
    return np.tile(np.eye(2) / h**2, (n, 1, 1))


SQUARE = Mesh(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), np.array([[0, 1, 2], [0, 2, 3]]))


def test_split_long_edges_until_short():
    # one wave of splits per iteration: the edges it makes are split in the next ones
    out, st = remesh(SQUARE, iso(4, 0.3), only("split", max_iterations=10))
    assert st["converged"] and st["iterations"] > 1
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["splits"] > 0 and st["collapses"] == st["swaps"] == st["smooths"] == 0
    assert st["max_length"] <= np.sqrt(2) + 1e-12
    # all four corners still there and the boundary vertices exactly on the sides
    assert out.n_points == 4 + st["splits"] + st["size_splits"]


def test_split_of_boundary_edge_lands_on_boundary():
    # Metric short along x only: only horizontal edges (incl. the boundary) are long.
    m = np.tile(np.diag([1 / 0.2**2, 1.0]), (4, 1, 1))
    out, st = remesh(SQUARE, m, only("split", max_iterations=1))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    bottom = out.points[out.points[:, 1] == 0.0]
    assert len(bottom) > 2  # the bottom side was split, exactly on y = 0


def test_collapse_removes_interior_vertex_and_keeps_corners():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.4, 0.45]])
    tris = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    out, st = remesh(Mesh(pts, tris), iso(5, 10.0), only("collapse", min_quality_allowed=0.0))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["collapses"] == 1 and out.n_points == 4 and out.n_triangles == 2


def test_collapse_refused_when_it_would_invert():
    # A star-shaped hexagon around an interior vertex whose kernel holds no ring vertex:
    # merging the centre onto any neighbour inverts a triangle, so nothing may collapse.
    ring = np.array([[0.6, 0.8], [0.3, 0.5], [-0.5, 0.4], [-1.6, 1.1], [-0.4, 0.2], [0.1, -0.6]])
    pts = np.vstack([ring, [0.0, 0.0]])
    tris = np.array([[i, (i + 1) % 6, 6] for i in range(6)])
    area = Mesh(pts, tris).areas.sum()
    out, st = remesh(Mesh(pts, tris), iso(7, 100.0), only("collapse", min_quality_allowed=0.0))
    assert st["collapses"] == 0 and out.n_points == 7
    out.check()
    assert abs(out.areas.sum() - area) <= 1e-12 * area


def test_collapse_never_removes_corners():
    out, st = remesh(SQUARE, iso(4, 100.0), only("collapse", min_quality_allowed=0.0))
    assert st["collapses"] == 0 and out.n_points == 4


def test_swap_improves_worst_quality():
    # Diagonal 0-2 is long in a metric that shrinks the (1, 1) direction... swap to 1-3.
    r = np.array([[1, -1], [1, 1]]) / np.sqrt(2)
    m = r @ np.diag([25.0, 1.0]) @ r.T  # short unit length along (1,1)/sqrt2 => 0-2 is long
    out, st = remesh(SQUARE, np.tile(m, (4, 1, 1)), only("swap"))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["swaps"] == 1
    assert sorted(map(sorted, out.edges.tolist())) == [[0, 1], [0, 3], [1, 2], [1, 3], [2, 3]]
    # and swapping back is never better: a second call does nothing
    _, st2 = remesh(out, np.tile(m, (4, 1, 1)), only("swap"))
    assert st2["swaps"] == 0


def test_swap_refuses_non_convex_quadrilateral():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.3], [0.0, 1.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    r = np.array([[1, -1], [1, 1]]) / np.sqrt(2)
    m = r @ np.diag([25.0, 1.0]) @ r.T
    out, st = remesh(Mesh(pts, tris), np.tile(m, (4, 1, 1)), only("swap"))
    assert st["swaps"] == 0
    out.check()


@pytest.mark.parametrize("criterion", ["quality", "error"])
def test_swap_criteria_on_grid(criterion):
    mesh = grid(0, 1, 0, 1, 4, 4)
    r = np.array([[1, -1], [1, 1]]) / np.sqrt(2)
    m = r @ np.diag([25.0, 1.0]) @ r.T
    out, st = remesh(mesh, np.tile(m, (mesh.n_points, 1, 1)), only("swap", swap_criterion=criterion))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["swaps"] == 16  # every cell's diagonal flips to the metric's short direction


def test_smooth_moves_interior_vertex_to_centre_and_boundary_stays_on_side():
    mesh = grid(0, 1, 0, 1, 2, 2)
    p = mesh.points.copy()
    p[4] = [0.7, 0.62]  # interior vertex off centre
    p[1] = [0.8, 0.0]  # bottom-side vertex off its midpoint
    mesh = Mesh(p, mesh.triangles)
    out, st = remesh(mesh, iso(9, 0.5), only("smooth", smoothing_steps=20))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["smooths"] > 0
    assert np.linalg.norm(out.points[4] - [0.5, 0.5]) < np.linalg.norm(p[4] - [0.5, 0.5]) / 3
    assert out.points[1, 1] == 0.0 and abs(out.points[1, 0] - 0.5) < 0.1


def test_l_shape_is_not_convexified():
    # L-shaped domain: the reflex corner must survive and no triangle may cover the notch.
    pts = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2], [1, 0], [0, 1]], dtype=float)
    tris = np.array([[0, 6, 3], [0, 3, 7], [6, 1, 2], [6, 2, 3], [7, 3, 4], [7, 4, 5]])
    mesh = Mesh(pts, tris)
    out, st = remesh(mesh, iso(8, 0.15), RemeshOptions())
    out.check()
    assert abs(out.areas.sum() - 3.0) < 1e-12
    c = out.points[out.triangles].mean(axis=1)
    assert not np.any((c[:, 0] > 1) & (c[:, 1] > 1))
    assert np.any((out.points == [1.0, 1.0]).all(axis=1))


def test_square_with_hole():
    outer = grid(0, 3, 0, 3, 3, 3)
    keep = ~np.all(np.isin(outer.triangles, [5, 6, 9, 10]), axis=1)  # drop the centre cell
    mesh = Mesh(outer.points, outer.triangles[keep])
    out, _ = remesh(mesh, iso(16, 0.2), RemeshOptions())
    out.check()
    assert abs(out.areas.sum() - 8.0) < 1e-12


BAD = [
    (np.array([[0, 2, 1]]), "clockwise"),
    (np.array([[0, 1, 1]]), "repeats a vertex"),
    (np.array([[0, 1, 7]]), "out of range"),
]


@pytest.mark.parametrize(("tris", "message"), BAD)
def test_bad_triangles_raise(tris, message):
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=message):
        remesh(Mesh(pts, tris) if "range" not in message else _raw(pts, tris), iso(3, 1.0))


def _raw(pts, tris):
    m = Mesh(pts, np.array([[0, 1, 2]]))
    object.__setattr__(m, "triangles", tris)
    return m


def test_bad_metric_and_points_raise():
    with pytest.raises(ValueError, match="not positive definite"):
        remesh(SQUARE, np.tile(np.diag([1.0, -1.0]), (4, 1, 1)))
    with pytest.raises(ValueError, match="shape"):
        remesh(SQUARE, np.ones((3, 3)))
    with pytest.raises(ValueError, match="not finite"):
        Mesh(np.array([[0.0, np.nan], [1, 0], [0, 1]]), np.array([[0, 1, 2]]))
    dup = Mesh(np.array([[0.0, 0], [1, 0], [0, 1], [1, 1], [1, 0]]), np.array([[0, 1, 2], [4, 3, 2]]))
    with pytest.raises(ValueError, match="coincide"):
        remesh(dup, iso(5, 1.0))
    # two triangles sharing only a vertex: a non-manifold "bow tie"
    bow = Mesh(np.array([[0.0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]]), np.array([[0, 1, 2], [0, 3, 4]]))
    with pytest.raises(ValueError, match="non-manifold"):
        remesh(bow, iso(5, 1.0))


def test_split_edges_splits_exactly_the_listed_edges():
    from anisoadapt import _core
    from anisoadapt.metric import pack

    mesh = grid(0, 1, 0, 1, 3, 3)
    metric = pack(iso(mesh.n_points, 0.3))
    edges = np.array([[0, 1], [5, 10]])  # a boundary edge and an interior diagonal
    p, t, m, count = _core.split_edges(mesh.points, mesh.triangles, metric, edges)
    out = Mesh(p, t)
    assert count == 2 and out.n_points == mesh.n_points + 2 and out.n_triangles == mesh.n_triangles + 3
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert np.any((p == [1 / 6, 0.0]).all(axis=1))  # the boundary midpoint, exactly on y = 0
    with pytest.raises(ValueError, match="not an edge"):
        _core.split_edges(mesh.points, mesh.triangles, metric, np.array([[0, 15]]))
    with pytest.raises(ValueError, match="out of range"):
        _core.split_edges(mesh.points, mesh.triangles, metric, np.array([[0, 99]]))


def test_remesh_is_deterministic():
    import hashlib

    mesh = grid(0, 2, 0, 1, 12, 6)
    x, y = mesh.points.T
    lam1 = 1.0 / (0.02 + 0.5 * (y - 0.5 - 0.2 * np.sin(3 * x)) ** 2) ** 2
    m = np.zeros((mesh.n_points, 2, 2))
    m[:, 0, 0], m[:, 1, 1] = 100.0, lam1
    digests = set()
    for _ in range(3):
        out, _ = remesh(mesh, m)
        digests.add(hashlib.sha256(out.points.tobytes() + out.triangles.tobytes()).hexdigest())
    assert len(digests) == 1


def test_core_helpers_reject_bad_arrays():
    from anisoadapt import _core

    mesh = grid(0, 1, 0, 1, 2, 2)
    kind, _ = _core.boundary_info(mesh.points, mesh.triangles)
    with pytest.raises(ValueError, match="one-dimensional"):
        _core.independent_vertices(mesh.n_points, mesh.triangles, kind, np.zeros((2, 2), dtype=np.int64))
    with pytest.raises(ValueError, match="entries for"):
        _core.independent_vertices(mesh.n_points, mesh.triangles, kind[:4], np.arange(3))
    # a strided view of kind is read as the values it shows
    wide = np.repeat(kind, 2)
    a = _core.independent_vertices(mesh.n_points, mesh.triangles, wide[::2], np.arange(9))
    b = _core.independent_vertices(mesh.n_points, mesh.triangles, kind.copy(), np.arange(9))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="repeats a vertex"):
        _core.boundary_info(mesh.points, np.array([[0, 1, 4], [1, 0, 0]]))
    bad = mesh.points.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        _core.check_moves(bad, mesh.triangles, np.array([4]), np.array([[0.5, 0.5]]), 5.0)
    assert _core.check_mesh(bad, mesh.triangles) == ["point 3 is not finite"]
    with pytest.raises(ValueError, match="differ in length"):
        _core.check_moves(mesh.points, mesh.triangles, np.array([4, 4]), np.array([[0.5, 0.5]]), 5.0)


def test_collapse_edges_merges_exactly_the_listed_pairs():
    from anisoadapt import _core
    from anisoadapt.metric import pack

    mesh = grid(0, 1, 0, 1, 3, 3)  # vertex j * 4 + i at (i / 3, j / 3)
    metric = pack(iso(mesh.n_points, 0.3))

    def collapse(pairs, min_angle=0.0):
        return _core.collapse_edges(mesh.points, mesh.triangles, metric, np.array(pairs), min_angle)

    # interior 5 into 6; then 5 again (gone: skipped)
    p, t, m, count, kept = collapse([[5, 6], [5, 9]])
    out = Mesh(p, t)
    assert count == 1 and out.n_points == 15 and out.n_triangles == mesh.n_triangles - 2
    np.testing.assert_array_equal(kept, np.delete(np.arange(16), 5))
    np.testing.assert_array_equal(p, mesh.points[kept])  # the survivors keep their order
    assert_valid_rectangle(out, 0, 1, 0, 1)
    # that collapse makes an 18.4-degree angle: refused under a 30-degree floor (the ball's
    # smallest now is 45), allowed under 15
    assert collapse([[5, 6]], 30.0)[3] == 0 and collapse([[5, 6]], 15.0)[3] == 1
    # a corner never goes; a boundary vertex goes along its boundary only
    assert collapse([[0, 1]])[3] == 0 and collapse([[1, 5]])[3] == 0
    p, t, _, count, kept = collapse([[1, 2]])
    assert count == 1 and 1 not in kept
    assert_valid_rectangle(Mesh(p, t), 0, 1, 0, 1)
    with pytest.raises(ValueError, match="not an edge"):
        collapse([[0, 15]])
    with pytest.raises(ValueError, match="out of range"):
        collapse([[0, 99]])
    with pytest.raises(ValueError, match="min_angle_deg"):
        collapse([[5, 6]], 75.0)


def test_collapse_edges_refuses_an_inversion():
    from anisoadapt import _core
    from anisoadapt.metric import pack

    # a fan around vertex 0 at the centre of a hexagon with vertex 2 pushed inwards: 0
    # cannot go into 1 without inverting triangle (1, 2, 3); into 2 it can
    ang = np.arange(6) * np.pi / 3
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    ring[1] *= 0.2
    p = np.vstack([[0.0, 0.0], ring])
    t = np.array([[0, 1 + k, 1 + (k + 1) % 6] for k in range(6)])
    metric = pack(iso(7, 0.3))
    assert _core.collapse_edges(p, t, metric, np.array([[0, 1]]), 0.0)[3] == 0
    out = _core.collapse_edges(p, t, metric, np.array([[0, 2]]), 0.0)
    assert out[3] == 1 and len(out[1]) == 4


def test_split_edges_skips_duplicates():
    from anisoadapt import _core
    from anisoadapt.metric import pack

    mesh = grid(0, 1, 0, 1, 2, 2)
    p, t, _, count = _core.split_edges(mesh.points, mesh.triangles, pack(iso(9, 0.3)), np.array([[0, 1], [1, 0]]))
    assert count == 1 and len(p) == 10


def test_slanted_boundary_keeps_its_corners():
    # A right triangle with a slanted hypotenuse: repeated remeshing must not freeze the
    # vertices put on the hypotenuse as new corners.
    n = 8
    pts, tris = [], []
    idx = {}
    for j in range(n + 1):
        for i in range(n + 1 - j):
            idx[i, j] = len(pts)
            pts.append((i / n, j / n))
    for j in range(n):
        for i in range(n - j):
            tris.append((idx[i, j], idx[i + 1, j], idx[i, j + 1]))
            if i + j + 1 < n:
                tris.append((idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]))
    mesh = Mesh(np.array(pts), np.array(tris))
    for h in (0.05, 0.08, 0.04):
        mesh, _ = remesh(mesh, iso(mesh.n_points, h))
        mesh.check()
        assert abs(mesh.areas.sum() - 0.5) <= 1e-12
        assert np.count_nonzero(mesh.boundary_kind == 2) == 3


def test_split_edges_respects_the_angle_floor():
    from anisoadapt import _core
    from anisoadapt.metric import pack

    mesh = grid(0, 1, 0, 1, 3, 3)
    metric = pack(iso(mesh.n_points, 0.3))
    # halving the bottom edge of a right isosceles triangle makes a ~27 degree angle
    *_, loose = _core.split_edges(mesh.points, mesh.triangles, metric, np.array([[0, 1]]), 0.0)
    *_, strict = _core.split_edges(mesh.points, mesh.triangles, metric, np.array([[0, 1]]), 30.0)
    assert loose == 1 and strict == 0


def test_absurd_metrics_are_refused_not_run():
    mesh = grid(0, 1, 0, 1, 2, 2)
    with pytest.raises(ValueError, match="too large"):
        remesh(mesh, np.tile(np.eye(2) * 1e200, (9, 1, 1)))
    with pytest.raises(ValueError, match="asks for about"):
        remesh(mesh, iso(9, 1e-6), RemeshOptions(max_vertices=1000))
