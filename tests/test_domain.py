"""Curves (anisoadapt.curves) and domains (anisoadapt.domain): the maths against closed
forms, the core's encoding, exact areas, every validation error, and the readers (gmsh,
shapely, a mesh)."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from anisoadapt.curves import Arc, Line, Spline
from anisoadapt.domain import Domain, Subdomain
from anisoadapt.mesh import Mesh

DATA = Path(__file__).parent / "data"
RNG = np.random.default_rng(16)


def ngon(n, radius=1.0, center=(0.0, 0.0)):
    th = 2 * np.pi * np.arange(n) / n
    return np.asarray(center) + radius * np.column_stack([np.cos(th), np.sin(th)])


def plate_with_hole():
    sides = [Line((-2, -1), (2, -1)), Line((2, -1), (2, 1)), Line((2, 1), (-2, 1)), Line((-2, 1), (-2, -1))]
    return Domain.from_curves([sides, [Arc.circle((0, 0), 0.5)]], labels=[1, 2])


def square_with_disc():
    """Two subdomains sharing the circle: the square minus the disc (1) and the disc (2)."""
    sides = [Line((-2, -2), (2, -2)), Line((2, -2), (2, 2)), Line((2, 2), (-2, 2)), Line((-2, 2), (-2, -2))]
    outer = Subdomain(1, (((0, False), (1, False), (2, False), (3, False)), ((4, True),)))
    return Domain(sides + [Arc.circle((0, 0), 1.0)], [3, 3, 3, 3, 4], [outer, Subdomain(2, (((4, False),),))])


# ----------------------------------------------------------------------------- curves
def test_line_evaluate_derivative_project():
    c = Line((1, 2), (4, 6))
    t = np.array([0.0, 0.25, 1.0])
    np.testing.assert_allclose(c.evaluate(t), [[1, 2], [1.75, 3], [4, 6]])
    np.testing.assert_allclose(c.derivative(t), [[3, 4]] * 3)
    _p, s, d = c.project([[1 + 3 * 0.5 - 4, 2 + 4 * 0.5 + 3], [0, 0], [10, 10]])
    np.testing.assert_allclose(s, [0.5, 0.0, 1.0])
    np.testing.assert_allclose(d, [5.0, np.sqrt(5), np.hypot(6, 4)])
    assert c.length == 5.0 and c.t_start == 0.0 and c.t_end == 1.0
    np.testing.assert_array_equal(c.reversed().start, c.end)


@pytest.mark.parametrize(("t0", "t1"), [(0.3, 2.0), (2.0, 0.3), (-1.0, 5.0)])
def test_arc_against_closed_forms(t0, t1):
    c = Arc((1.0, -2.0), 0.7, t0, t1)
    t = np.linspace(t0, t1, 9)
    np.testing.assert_allclose(c.evaluate(t), np.column_stack([1 + 0.7 * np.cos(t), -2 + 0.7 * np.sin(t)]))
    np.testing.assert_allclose(c.derivative(t), 0.7 * np.column_stack([-np.sin(t), np.cos(t)]))
    q = c.center + RNG.normal(size=(200, 2))
    p, s, d = c.project(q)
    # against the closed form: |q - c| - r where q's angle falls in the sweep, else the nearer end
    v = q - c.center
    lo, hi = min(t0, t1), max(t0, t1)
    inside = np.mod(np.arctan2(v[:, 1], v[:, 0]) - lo, 2 * np.pi) <= hi - lo
    ends = np.minimum(np.linalg.norm(q - c.start, axis=1), np.linalg.norm(q - c.end, axis=1))
    expected = np.where(inside, np.abs(np.linalg.norm(v, axis=1) - 0.7), ends)
    np.testing.assert_allclose(d, np.minimum(expected, ends), atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(p - q, axis=1), d)
    np.testing.assert_allclose(c.evaluate(s), p, atol=1e-15)
    assert np.all((s >= lo - 1e-15) & (s <= hi + 1e-15))
    assert c.length == pytest.approx(0.7 * abs(t1 - t0))
    np.testing.assert_allclose(c.chord_deviation(t0, t1), 0.7 * (1 - np.cos((t1 - t0) / 2)))


def test_arc_circle_and_green():
    c = Arc.circle((3.0, 1.0), 2.0)
    assert c.closed and c.green() == pytest.approx(4 * np.pi, abs=1e-14)
    assert c.reversed().green() == pytest.approx(-4 * np.pi, abs=1e-14)
    np.testing.assert_allclose(c.start, c.end, atol=1e-15)


def test_spline_through_64gon_reproduces_the_circle():
    s = Spline.through(ngon(64), closed=True)
    t = np.linspace(s.t_start, s.t_end, 200001)
    assert np.abs(np.linalg.norm(s.evaluate(t), axis=1) - 1).max() < 1e-4
    assert s.closed and s.n_pieces == 64
    assert s.green() == pytest.approx(np.pi, abs=1e-4)
    assert s.length == pytest.approx(2 * np.pi, abs=1e-4)
    # derivative against a central difference
    t = 0.5 * (s.knots[:-1] + s.knots[1:]) + 0.01  # away from the knots (P'' jumps there)
    fd = (s.evaluate(t + 1e-6) - s.evaluate(t - 1e-6)) / 2e-6
    np.testing.assert_allclose(s.derivative(t), fd, atol=1e-6)
    fd2 = (s.derivative(t + 1e-6) - s.derivative(t - 1e-6)) / 2e-6
    np.testing.assert_allclose(s.second_derivative(t), fd2, atol=1e-4)


def test_spline_interpolates_its_data_and_projects():
    s = Spline.through(ngon(64)[:20])  # an open arc of the unit circle
    np.testing.assert_allclose(s.evaluate(s.knots), ngon(64)[:20], atol=1e-15)
    q = RNG.uniform(-1.5, 1.5, size=(500, 2))
    p, t, d = s.project(q)
    dense = s.evaluate(np.linspace(s.t_start, s.t_end, 100001))
    brute = np.min(np.linalg.norm(q[:, None, :] - dense[None, :, :], axis=2), axis=1)
    assert np.all(d <= brute + 1e-12) and np.all(brute - d <= 1e-8)
    np.testing.assert_allclose(s.evaluate(t), p)
    # a closed spline projects across its seam
    c = Spline.through(ngon(64), closed=True)
    q = np.array([[1.3, -1e-3], [0.7, 1e-3], [1.0, -0.02]])
    np.testing.assert_allclose(c.project(q)[2], np.abs(np.linalg.norm(q, axis=1) - 1), atol=2e-6)


def test_spline_reversed():
    s = Spline.through(ngon(7)[:5])
    r = s.reversed()
    t = np.linspace(s.t_start, s.t_end, 11)
    np.testing.assert_allclose(r.evaluate(r.t_start + r.t_end - t), s.evaluate(t), atol=1e-14)
    assert r.green() == pytest.approx(-s.green())


def test_core_layout():
    assert Line((1, 2), (3, 4)).core()[0] == 0
    np.testing.assert_array_equal(Line((1, 2), (3, 4)).core()[1], [1, 2, 3, 4])
    kind, data = Arc((1, 2), 3, 0.5, -1.0).core()
    assert kind == 1
    np.testing.assert_array_equal(data, [1, 2, 3, 0.5, -1.0])
    p, d, k = np.array([[0, 0], [1, 0], [1, 1]]), np.array([[1, 0], [1, 1], [0, 1]]), np.array([0.0, 1, 2])
    kind, data = Spline(p, d, k).core()
    assert kind == 2 and data.dtype == np.float64 and data.ndim == 1
    np.testing.assert_array_equal(data, np.concatenate([[2], k, p.ravel(), d.ravel()]))


@pytest.mark.parametrize(("make", "match"), [
    (lambda: Line((0, 0), (0, 0)), "degenerate Line"),
    (lambda: Arc((0, 0), 0.0, 0, 1), "radius"),
    (lambda: Arc((0, 0), 1.0, 0, 0), "sweep"),
    (lambda: Spline.through([(0, 0), (1, 0), (1, 0), (2, 1)]), "repeated points"),
    (lambda: Spline([(0, 0), (1, 0)], [(1, 0), (1, 0)], [0, 0]), "increasing"),
])
def test_degenerate_curves(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# ----------------------------------------------------------------------------- domains
def test_polygon_with_holes_area_exact_and_labels():
    d = Domain.polygon([(0, 0), (4, 0), (4, 2), (0, 2)],
                       holes=[[(1, 0.5), (1, 1.5), (2, 1.5), (2, 0.5)], [(2.5, 0.5), (3.5, 0.5), (3, 1.5)]])
    assert abs(d.area - (8 - 1 - 0.5)) <= 1e-12
    np.testing.assert_array_equal(d.curve_labels, [1] * 4 + [2] * 4 + [3] * 3)
    assert d.bounds == (0.0, 4.0, 0.0, 2.0)
    assert d.diameter == pytest.approx(np.sqrt(20))
    outer, *holes = d.subdomains[0].loops
    assert d._loop_area(outer) > 0 and all(d._loop_area(h) < 0 for h in holes)
    per_segment = Domain.polygon([(0, 0), (1, 0), (1, 1), (0, 1)], labels=[5, 6, 7, 8])
    np.testing.assert_array_equal(per_segment.curve_labels, [5, 6, 7, 8])


def test_polygon_clockwise_shell_keeps_segment_labels():
    d = Domain.polygon([(0, 0), (0, 1), (1, 1), (1, 0)], labels=[1, 2, 3, 4])
    assert d.area == 1.0
    assert np.all(d.curves[1].start == [0, 1]) and d.curve_labels[1] == 2


def test_disc_rectangle_and_curves():
    assert abs(Domain.disc(radius=1.0).area - np.pi) <= 1e-12
    assert Domain.disc((1, 1), 2.0).diameter == pytest.approx(4.0, rel=1e-5)
    r = Domain.rectangle(-2, 2, -1, 1)
    assert r.area == 8.0 and r.curve_labels.tolist() == [1, 2, 3, 4]
    p = plate_with_hole()
    assert abs(p.area - (8 - np.pi / 4)) <= 1e-12
    assert p.curve_labels.tolist() == [1, 1, 1, 1, 2]
    assert p.subdomains[0].loops[1] == ((4, True),)
    kinds = [k for k, _ in p.core_curves()]
    assert kinds == [0, 0, 0, 0, 1]


def test_two_subdomains_with_an_interface():
    d = square_with_disc()
    assert d.area == pytest.approx(16.0, abs=1e-12)
    assert d.subdomain_area(1) == pytest.approx(np.pi, abs=1e-12)
    assert d.interface_curves.tolist() == [4]
    np.testing.assert_array_equal(d.curve_sides()[4], [1, 0])
    np.testing.assert_array_equal(d.curve_sides()[0], [0, -1])


SQUARE = [(0, 0), (4, 0), (4, 4), (0, 4)]


@pytest.mark.parametrize(("make", "match"), [
    (lambda: Domain.polygon([(0, 0), (1, 1), (1, 0), (0, 1)]), "self-intersecting"),
    (lambda: Domain.polygon([(0, 0), (2, 0), (2, 2), (1, 0.0), (0, 2)]), "self-intersecting"),
    (lambda: Domain.polygon(SQUARE, holes=[[(5, 5), (6, 5), (6, 6)]]), "outside the shell"),
    (lambda: Domain.polygon(SQUARE, holes=[[(3, 1), (5, 1), (3, 2)]]), "outside the shell"),
    (lambda: Domain.polygon(SQUARE, holes=[[(1, 1), (2, 1), (2, 2), (1, 2)], [(1.5, 1.5), (3, 1.5), (3, 3)]]),
     "overlap"),
    (lambda: Domain.polygon(SQUARE, holes=[[(1, 1), (3, 1), (3, 3), (1, 3)], [(1.5, 1.5), (2, 1.5), (2, 2)]]),
     "overlap"),
    (lambda: Domain.from_curves([Line((0, 0), (1, 0)), Line((1, 0), (1, 1)), Line((1, 1), (0, 1.1))]), "open loop"),
    (lambda: Domain([Line((0, 0), (1, 0)), Line((1, 0), (0, 1))], [1, 1], [(1, (((0, False), (1, False)),))]),
     "open loop"),
    (lambda: Domain.polygon(SQUARE, labels=[1, 2, 3]), "labels has shape"),
    (lambda: Domain.from_curves([Arc.circle()], labels=[1, 2]), "labels has shape"),
    (lambda: Domain([Arc.circle()], [1, 2], [(1, (((0, False),),))]), "curve_labels has shape"),
    (lambda: Domain.polygon([(0, 0), (1, 0), (1, 0), (0, 1)]), "repeated points"),
    (lambda: Domain.disc(radius=0.0), "radius"),
    (lambda: Domain([Arc.circle()], [1], [(1, (((0, True),),))]), "counter-clockwise"),
    (lambda: Domain([Arc.circle(), Arc.circle(radius=0.5)], [1, 2], [(1, (((0, False),),)), (2, (((1, False),),))]),
     "subdomains 0 and 1 overlap"),
])
def test_validation_names_the_problem(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_hole_touching_the_shell_is_refused():
    with pytest.raises(ValueError, match="crosses the shell"):
        Domain.polygon(SQUARE, holes=[[(0, 0), (1, 1), (1, 2)]])


def test_sample_and_spacing():
    pts = Domain.disc().sample(0.1)[0]
    assert len(pts) >= 63 and np.allclose(np.linalg.norm(pts, axis=1), 1.0)


# ----------------------------------------------------------------------------- assign_curves
def test_assign_curves_on_a_hand_made_mesh():
    d = Domain.rectangle(0, 2, 0, 1, labels=(1, 2, 3, 4))
    p = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]], float)
    t = np.array([[0, 1, 4], [0, 4, 5], [1, 2, 3], [1, 3, 4]])
    mesh = Mesh(p, t)
    ec = d.assign_curves(mesh)
    got = {(a, b): c for a, b, c in ec}
    assert got == {(0, 1): 0, (1, 2): 0, (2, 3): 1, (3, 4): 2, (4, 5): 2, (5, 0): 3}
    np.testing.assert_array_equal(d.assign_curves(p, mesh.boundary_edges)[:, :2], mesh.boundary_edges)
    with pytest.raises(ValueError, match=r"edge 0 \(points 0 to 4"):
        d.assign_curves(p, [[0, 4]])
    with pytest.raises(ValueError, match="labelled 3"):
        d.assign_curves(p, [[0, 1]], labels=[3])


def test_assign_curves_direction_decides_between_two_arcs():
    # a circle of two half arcs, the edge between their common ends: the loop's direction decides
    top, bottom = Arc((0, 0), 1, 0, np.pi), Arc((0, 0), 1, np.pi, 2 * np.pi)
    d = Domain.from_curves([top, bottom])
    p = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert d.assign_curves(p, [[0, 1]])[0, 2] == 0
    assert d.assign_curves(p, [[1, 0]])[0, 2] == 1


# ----------------------------------------------------------------------------- readers
def test_from_shapely_polygon_and_multipolygon():
    shapely = pytest.importorskip("shapely")
    poly = shapely.Polygon([(0, 0), (6, 0), (6, 3), (0, 3)],
                           holes=[[(1, 1), (2, 1), (2, 2), (1, 2)], [(4, 1), (5, 1), (4.5, 2)]])
    d = Domain.from_shapely(poly)
    assert abs(d.area - poly.area) <= 1e-12
    np.testing.assert_array_equal(d.curve_labels, [1] * 4 + [2] * 4 + [3] * 3)
    multi = shapely.MultiPolygon([shapely.box(0, 0, 1, 1), shapely.box(2, 0, 3, 2)])
    m = Domain.from_shapely(multi)
    assert m.subdomain_labels.tolist() == [1, 2] and abs(m.area - 3.0) <= 1e-12
    with pytest.raises(ValueError, match="self-intersecting"):
        Domain.from_shapely(shapely.Polygon([(0, 0), (1, 1), (1, 0), (0, 1)]))
    with pytest.raises(ValueError, match="Polygon or MultiPolygon"):
        Domain.from_shapely(shapely.Point(0, 0))


def test_from_gmsh_plate_with_hole():
    pytest.importorskip("gmsh")
    d = Domain.from_gmsh(DATA / "plate_hole.geo")
    arcs = [i for i, c in enumerate(d.curves) if isinstance(c, Arc)]
    assert len(arcs) == 1 and d.curves[arcs[0]].radius == pytest.approx(0.5, rel=1e-14)
    assert sum(isinstance(c, Line) for c in d.curves) == 4
    assert d.curve_labels[arcs[0]] == 2
    assert sorted(d.curve_labels.tolist()) == [1, 1, 1, 1, 2]
    assert d.subdomain_labels.tolist() == [10]
    assert abs(d.area - (8 - np.pi / 4)) <= 1e-12


def test_from_gmsh_two_surfaces_share_the_interface():
    pytest.importorskip("gmsh")
    d = Domain.from_gmsh(DATA / "square_disc.geo")
    assert sorted(d.subdomain_labels.tolist()) == [1, 2]
    (iface,) = d.interface_curves
    assert isinstance(d.curves[iface], Arc) and d.curve_labels[iface] == 4
    inner = int(np.flatnonzero(d.subdomain_labels == 2)[0])
    assert d.subdomain_area(inner) == pytest.approx(np.pi, abs=1e-12)
    assert d.area == pytest.approx(16.0, abs=1e-12)


def test_from_gmsh_current_model_and_splines():
    gmsh = pytest.importorskip("gmsh")
    gmsh.initialize(interruptible=False)  # gmsh would leave SIGINT at its default action
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("user")
        gmsh.model.occ.addEllipse(0, 0, 0, 2.0, 1.0)
        gmsh.model.occ.addCurveLoop([1])
        gmsh.model.occ.addPlaneSurface([1])
        gmsh.model.occ.synchronize()
        d = Domain.from_gmsh()
        assert isinstance(d.curves[0], Spline)  # a true ellipse is not an Arc
        assert d.area == pytest.approx(2 * np.pi, rel=1e-8)
        Domain.from_gmsh(DATA / "plate_hole.geo")  # a file read beside the user's model
        assert gmsh.isInitialized() and gmsh.model.getCurrent() == "user"
    finally:
        gmsh.finalize()


def test_from_gmsh_errors(tmp_path):
    pytest.importorskip("gmsh")
    bad = tmp_path / "bad.geo"
    bad.write_text('SetFactory("OpenCASCADE");\nRectangle(1) = {0, 0, 0, 1, 1;\n')
    with pytest.raises(ValueError, match="could not load"):
        Domain.from_gmsh(bad)
    lines = tmp_path / "lines.geo"
    lines.write_text("Point(1) = {0, 0, 0};\nPoint(2) = {1, 0, 0};\nLine(1) = {1, 2};\n")
    with pytest.raises(ValueError, match="has no surface"):
        Domain.from_gmsh(lines)
    with pytest.raises(ValueError, match="does not exist"):
        Domain.from_gmsh(tmp_path / "missing.geo")


def test_from_mesh_64gon_is_a_smooth_closed_curve():
    p = np.vstack([[0, 0], ngon(64)])
    i = np.arange(64)
    mesh = Mesh(p, np.column_stack([np.zeros(64, int), 1 + i, 1 + (i + 1) % 64]))
    d = Domain.from_mesh(mesh)
    assert len(d.curves) == 1 and isinstance(d.curves[0], Spline) and d.curves[0].closed
    t = np.linspace(d.curves[0].t_start, d.curves[0].t_end, 50001)
    assert np.abs(np.linalg.norm(d.curves[0].evaluate(t), axis=1) - 1).max() < 1e-4
    # a ridge angle below the turn makes every vertex a corner: 64 lines
    assert len(Domain.from_mesh(mesh, ridge_angle=5.0).curves) == 64


def test_from_mesh_corners_and_labels():
    d = Domain.polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    p = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2], [0, 1]], float)
    t = np.array([[0, 1, 4], [1, 2, 3], [1, 3, 4], [0, 4, 7], [7, 4, 5], [7, 5, 6]])
    mesh = Mesh(p, t)
    e = Domain.from_mesh(mesh)
    assert len(e.curves) == 6 and all(isinstance(c, Line) for c in e.curves)
    assert e.area == pytest.approx(d.area)
    # a label change where the boundary is straight makes a corner
    labels = np.where(np.all(p[mesh.boundary_edges][:, :, 1] == 0, axis=1) & (p[mesh.boundary_edges][:, 0, 0] < 1), 7, 1)
    f = Domain.from_mesh(mesh, labels=labels)
    assert len(f.curves) == 7 and sorted(f.curve_labels.tolist()) == [1] * 6 + [7]
    with pytest.raises(ValueError, match="one per boundary edge"):
        Domain.from_mesh(mesh, labels=[1, 2])


def test_from_mesh_cell_labels_make_subdomains_and_interfaces():
    p = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]], float)
    t = np.array([[0, 1, 4], [0, 4, 5], [1, 2, 3], [1, 3, 4]])
    plain = Mesh(p, t)
    labelled = SimpleNamespace(points=p, triangles=t, boundary_edges=plain.boundary_edges,
                               cell_labels=np.array([1, 1, 2, 2]))
    d = Domain.from_mesh(labelled)
    assert sorted(d.subdomain_labels.tolist()) == [1, 2]
    (iface,) = d.interface_curves
    ends = sorted(map(tuple, [d.curves[iface].start.tolist(), d.curves[iface].end.tolist()]))
    assert ends == [(1.0, 0.0), (1.0, 1.0)]
    for k in range(2):
        assert d.subdomain_area(k) == pytest.approx(1.0)


def test_from_gmsh_keeps_python_sigint_handler():
    """gmsh.initialize(interruptible=True), its default, sets SIGINT to the default action and
    leaves it so: Ctrl-C in a later remesh would kill the process instead of returning the
    mesh reached (`remesh.Interrupted`)."""
    import signal

    pytest.importorskip("gmsh")
    before = signal.getsignal(signal.SIGINT)
    Domain.from_gmsh(Path(__file__).parent / "data" / "square_disc.geo")
    assert signal.getsignal(signal.SIGINT) is before
