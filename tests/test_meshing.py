"""Meshing: the core's constrained Delaunay mesher (_core.triangulate) and mesh_domain on
discs, holes, L-shapes, shapely polygons, interfaces and gmsh files: valid meshes, counts,
every boundary vertex on its curve, labels per subdomain, areas those of the chords."""

from pathlib import Path

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain, Subdomain
from anisoadapt.mesh import Mesh
from anisoadapt.meshing import DomainMesh, discretise, mesh_domain

DATA = Path(__file__).parent / "data"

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


# ----------------------------------------------------------------------------- mesh_domain
def plate():
    sides = [Line((-2, -1), (2, -1)), Line((2, -1), (2, 1)), Line((2, 1), (-2, 1)), Line((-2, 1), (-2, -1))]
    return Domain.from_curves([sides, [Arc.circle((0, 0), 0.5)]], labels=[1, 2])


def narrow_gap():
    """The hole 0.02 from the bottom side: the mesher splits segments there (encroached)."""
    sides = [Line((-2, -0.52), (2, -0.52)), Line((2, -0.52), (2, 1)), Line((2, 1), (-2, 1)), Line((-2, 1), (-2, -0.52))]
    return Domain.from_curves([sides, [Arc.circle((0, 0), 0.5)]])


def square_with_disc():
    sides = [Line((-2, -2), (2, -2)), Line((2, -2), (2, 2)), Line((2, 2), (-2, 2)), Line((-2, 2), (-2, -2))]
    outer = Subdomain(1, (((0, False), (1, False), (2, False), (3, False)), ((4, True),)))
    return Domain(sides + [Arc.circle((0, 0), 1.0)], [3, 3, 3, 3, 4], [outer, Subdomain(2, (((4, False),),))])


def shapely_two_holes():
    shapely = pytest.importorskip("shapely")
    poly = shapely.Polygon([(0, 0), (6, 0), (6, 3), (0, 3)],
                           holes=[[(1, 1), (2, 1), (2, 2), (1, 2)], [(4, 1), (5, 1), (4.5, 2)]])
    return Domain.from_shapely(poly)


def gmsh_file(name):
    def make():
        pytest.importorskip("gmsh")
        return Domain.from_gmsh(DATA / name)
    return make


DOMAINS = {
    "disc": Domain.disc,
    "plate": plate,
    "narrow-gap": narrow_gap,
    "L": lambda: Domain.polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]),
    "shapely-two-holes": shapely_two_holes,
    "disc-in-square": square_with_disc,
    "plate_hole.geo": gmsh_file("plate_hole.geo"),
    "square_disc.geo": gmsh_file("square_disc.geo"),
}


def _segment_area(curve, a, b):
    """Signed area between the curve from a to b and its chord: positive where the curve
    bulges to the right of a -> b (counter-clockwise about an arc's centre), out of the
    region on the left."""
    if not isinstance(curve, Arc):
        return 0.0
    _, (ta, tb), _ = curve.project(np.array([a, b]))
    dt = np.mod(tb - ta + np.pi, 2 * np.pi) - np.pi  # the short way
    return 0.5 * curve.radius ** 2 * (dt - np.sin(dt))


@pytest.mark.parametrize("name", sorted(DOMAINS))
@pytest.mark.parametrize("elements", [2000, 8000])
def test_mesh_domain(name, elements):
    domain = DOMAINS[name]()
    out = mesh_domain(domain, elements, return_arrays=True)
    assert isinstance(out, DomainMesh) and isinstance(out.mesh, Mesh)
    mesh = out.mesh
    mesh.check()
    assert abs(len(mesh.triangles) / elements - 1) <= 0.10
    # every labelled edge's vertices on its curve, to 1e-12 of the domain's size
    scale = domain.diameter
    for c in np.unique(out.edge_curves[:, 2]):
        v = np.unique(out.edge_curves[out.edge_curves[:, 2] == c, :2])
        assert domain.curves[c].project(mesh.points[v])[2].max() <= 1e-12 * scale, f"curve {c}"
    # the boundary edges are all labelled, with the domain on their left
    key = {tuple(e) for e in out.labelled_edges.tolist()}
    assert all(tuple(e) in key for e in mesh.boundary_edges.tolist())
    np.testing.assert_array_equal(out.edge_labels, domain.curve_labels[out.edge_curves[:, 2]])
    np.testing.assert_array_equal(out.labelled_edges, out.edge_curves[:, :2])
    assert np.all(np.isin(out.corners, out.labelled_edges))
    # each subdomain's triangles: its label, its area up to the chords of its curves
    for k, sub in enumerate(domain.subdomains):
        mine = out.cell_labels == sub.label
        chords = 0.0
        for a, b, c in out.edge_curves:
            side = domain.curve_sides()[c]
            if k in side:
                area = _segment_area(domain.curves[c], mesh.points[a], mesh.points[b])
                # edge a->b has region side[0] on its left when it runs with the curve
                left = k == (side[0] if _runs_with(domain.curves[c], mesh.points[a], mesh.points[b]) else side[1])
                chords += area if left else -area
        assert mesh.areas[mine].sum() == pytest.approx(domain.subdomain_area(k) - chords, abs=1e-11)


def _runs_with(curve, a, b):
    _, (ta, tb), _ = curve.project(np.array([a, b]))
    dt = tb - ta
    if curve.closed:
        period = abs(curve.t_end - curve.t_start)
        dt = np.mod(dt + period / 2, period) - period / 2
    return dt * np.sign(curve.t_end - curve.t_start) > 0


def test_mesh_domain_interface_is_kept_and_labelled():
    domain = square_with_disc()
    out = mesh_domain(domain, 3000, return_arrays=True)
    on_circle = out.edge_curves[:, 2] == 4
    assert on_circle.sum() >= 8 and np.all(out.edge_labels[on_circle] == 4)
    # interface edges are interior edges of the mesh, with label 1 on one side and 2 on the other
    mesh = out.mesh
    half = np.concatenate([mesh.triangles[:, [0, 1]], mesh.triangles[:, [1, 2]], mesh.triangles[:, [2, 0]]])
    owner = np.tile(out.cell_labels, 3)
    left = {tuple(h): o for h, o in zip(half.tolist(), owner.tolist(), strict=True)}
    for a, b in out.labelled_edges[on_circle]:
        assert {left[a, b], left[b, a]} == {1, 2}
    centroids = mesh.points[mesh.triangles].mean(axis=1)
    inside = np.linalg.norm(centroids, axis=1) < 1.0
    np.testing.assert_array_equal(out.cell_labels == 2, inside)


def test_mesh_domain_labels_the_hole():
    out = mesh_domain(plate(), 2000, return_arrays=True)
    hole = out.edge_curves[:, 2] == 4
    assert np.all(out.edge_labels[hole] == 2) and np.all(out.edge_labels[~hole] == 1)
    r = np.linalg.norm(out.points[np.unique(out.labelled_edges[hole])], axis=1)
    np.testing.assert_allclose(r, 0.5, rtol=1e-12)
    assert len(out.corners) == 5


def test_points_the_mesher_puts_on_a_curve_are_moved_onto_it():
    domain = narrow_gap()
    n_boundary = len(discretise(domain, np.sqrt(4 * domain.area / (np.sqrt(3) * 500))).points)
    out = mesh_domain(domain, 500, return_arrays=True)
    on_hole = np.unique(out.edge_curves[out.edge_curves[:, 2] == 4, :2])
    steiner = on_hole[on_hole >= n_boundary]
    assert len(steiner) >= 3
    np.testing.assert_allclose(np.linalg.norm(out.points[steiner], axis=1), 0.5, rtol=1e-14)
    out.mesh.check()


def test_mesh_domain_is_deterministic_and_plain_mesh_by_default():
    a, b = mesh_domain(plate(), 1000), mesh_domain(plate(), 1000)
    assert isinstance(a, Mesh)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.triangles, b.triangles)


def test_mesh_domain_validates():
    with pytest.raises(ValueError, match="elements"):
        mesh_domain(Domain.disc(), 1)
    with pytest.raises(TypeError, match="Domain"):
        mesh_domain((0, 1, 0, 1), 100)


def test_mesh_domain_of_a_mesh_domain_assigns_the_same_curves():
    domain = square_with_disc()
    out = mesh_domain(domain, 2000, return_arrays=True)
    np.testing.assert_array_equal(domain.assign_curves(out.points, out.labelled_edges), out.edge_curves)
