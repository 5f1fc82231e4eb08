"""Meshing: the core's constrained Delaunay mesher (_core.triangulate)."""


import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.mesh import Mesh

SQUARE_WITH_HOLE = (
    np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]], float),
    np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 7], [7, 6], [6, 5], [5, 4]]),
)


# ----------------------------------------------------------------------------- _core.triangulate
def _check_pieces(points, segments, edges, edge_segment):
    """The pieces of each segment chain from its first point to its second, on its chord."""
    for s, (a, b) in enumerate(segments):
        chain = edges[edge_segment == s]
        assert chain[0, 0] == a and chain[-1, 1] == b
        np.testing.assert_array_equal(chain[1:, 0], chain[:-1, 1])
        d = points[b] - points[a]
        q = points[chain[:, 1]] - points[a]
        off = (d[0] * q[:, 1] - d[1] * q[:, 0]) / np.linalg.norm(d)
        assert np.abs(off).max() <= 1e-12


@pytest.mark.parametrize("regions", [None, np.array([[0, -1]] * 8)])
def test_triangulate_square_with_a_hole(regions):
    p, s = SQUARE_WITH_HOLE
    P, T, R, E, ES, complete = _core.triangulate(p, s, 0.05, segment_regions=regions)
    mesh = Mesh(P, T)
    mesh.check()
    assert complete and np.all(R == 0)
    assert mesh.areas.sum() == pytest.approx(0.96, abs=1e-12)
    np.testing.assert_array_equal(P[: len(p)], p)
    _check_pieces(P, s, E, ES)
    lengths = np.linalg.norm(P[mesh.edges[:, 0]] - P[mesh.edges[:, 1]], axis=1)
    assert lengths.max() <= 0.05 * (1 + 1e-9)
    assert mesh.min_angles.min() >= 20.7


def test_triangulate_regions_on_both_sides_of_an_interface():
    p, s = SQUARE_WITH_HOLE
    regions = np.array([[0, -1]] * 4 + [[0, 1]] * 4)  # the inner square is region 1
    P, T, R, _E, _ES, _ = _core.triangulate(p, s, 0.05, segment_regions=regions)
    areas = Mesh(P, T).areas
    assert areas[R == 1].sum() == pytest.approx(0.04, abs=1e-12)
    assert areas[R == 0].sum() == pytest.approx(0.96, abs=1e-12)


def test_triangulate_interior_points_inside_only():
    p, s = SQUARE_WITH_HOLE
    seeds = np.array([[0.2, 0.2], [0.5, 0.5], [1.5, 0.5], [0.8, 0.3]])  # in, in the hole, out, in
    P, T, _R, _E, _ES, _ = _core.triangulate(p, s, 0.0, aspect_bound=0.0, interior_points=seeds)
    Mesh(P, T).check()
    kept = {tuple(q) for q in P[len(p):].tolist()}
    assert {(0.2, 0.2), (0.8, 0.3)} <= kept
    assert (0.5, 0.5) not in kept and (1.5, 0.5) not in kept


def test_triangulate_stops_at_max_points():
    p, s = SQUARE_WITH_HOLE
    P, T, _R, _E, _ES, complete = _core.triangulate(p, s, 0.001, max_points=500)
    assert not complete and len(P) <= 501
    Mesh(P, T).check()


@pytest.mark.parametrize(("points", "segments", "kwargs", "match"), [
    (SQUARE_WITH_HOLE[0], np.array([[0, 2], [1, 3]]), {}, "passes through point|crosses"),
    (np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float), np.array([[0, 2], [1, 3]]), {}, "crosses segment 0"),
    (np.vstack([SQUARE_WITH_HOLE[0], [[0.5, 0.0]]]), SQUARE_WITH_HOLE[1], {}, "passes through point 8"),
    (np.vstack([SQUARE_WITH_HOLE[0], [[1.0, 0.0]]]), SQUARE_WITH_HOLE[1], {}, "points 1 and 8 coincide"),
    (SQUARE_WITH_HOLE[0], np.array([[0, 1], [1, 9]]), {}, "indexes points"),
    (SQUARE_WITH_HOLE[0], np.array([[0, 1], [1, 0]]), {}, "repeats segment 0"),
    (SQUARE_WITH_HOLE[0], np.array([[0, 0]]), {}, "both ends"),
    (SQUARE_WITH_HOLE[0], SQUARE_WITH_HOLE[1][:7], {"segment_regions": np.array([[0, -1]] * 7)}, "disagree"),
    (*SQUARE_WITH_HOLE, {"segment_regions": np.array([[0, -1]] * 4 + [[-1, 0]] * 4)}, "disagree"),
    (*SQUARE_WITH_HOLE, {"segment_regions": np.array([[0, -1]] * 3)}, "one per segment"),
    (*SQUARE_WITH_HOLE, {"size": -1.0}, "size"),
    (*SQUARE_WITH_HOLE, {"aspect_bound": 0.2}, "aspect_bound"),
    (SQUARE_WITH_HOLE[0][:, :1], SQUARE_WITH_HOLE[1], {}, r"points has shape \(8, 1\)"),
    (SQUARE_WITH_HOLE[0], SQUARE_WITH_HOLE[1].astype(float), {}, "integer"),
    (np.array([[0, 0], [np.nan, 0], [1, 1]]), np.array([[0, 1]]), {}, "not finite"),
    (*SQUARE_WITH_HOLE, {"interior_points": np.array([[np.inf, 0.0]])}, "interior point 0 is not finite"),
    (*SQUARE_WITH_HOLE, {"interior_points": np.zeros((2, 3))}, r"interior_points has shape \(2, 3\)"),
])
def test_triangulate_rejects_bad_input(points, segments, kwargs, match):
    with pytest.raises(ValueError, match=match):
        _core.triangulate(points, segments, **kwargs)
