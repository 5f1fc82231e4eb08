"""The core's curves (issue 16): `_core.remesh` with curves, constrained edges and labels.

A unit disc meshed by a polar grid (rings of vertices, the boundary ring exactly on the
circle) with its boundary given as four quarter arcs and an interface circle of radius 0.5
between two labelled regions; a Hermite-spline ellipse; the listed-edge operations and the
Polisher with a geometry; every validation; and the no-geometry path pinned to the hashes
it gave before curves existed.
"""

import hashlib

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.generators import grid, rectangle
from anisoadapt.mesh import Mesh

QUARTERS = 4  # curves 0-3: the quarter arcs of the unit circle; curve 4: the interface


def polar_disc(rings=8, per_ring=32, radius=1.0):
    """A disc meshed by `rings` rings of `per_ring` vertices around its centre: (points,
    triangles, curves, edge_curves, labels); label 1 inside r = radius / 2 (the interface,
    ring rings / 2, a full circle starting at angle 0), label 2 outside."""
    theta = 2 * np.pi * np.arange(per_ring) / per_ring
    points = [np.zeros((1, 2))]
    for k in range(1, rings + 1):
        r = radius * k / rings
        points.append(np.column_stack([r * np.cos(theta), r * np.sin(theta)]))
    points = np.concatenate(points)

    def at(k, j):
        return 0 if k == 0 else 1 + (k - 1) * per_ring + j % per_ring

    tris = [[0, at(1, j), at(1, j + 1)] for j in range(per_ring)]
    for k in range(1, rings):
        for j in range(per_ring):
            a, b, c, d = at(k, j), at(k, j + 1), at(k + 1, j), at(k + 1, j + 1)
            tris += [[a, c, d], [a, d, b]]
    tris = np.array(tris, dtype=np.int64)
    curves = [(1, np.array([0.0, 0.0, radius, q * np.pi / 2, (q + 1) * np.pi / 2])) for q in range(QUARTERS)]
    curves.append((1, np.array([0.0, 0.0, radius / 2, 0.0, 2 * np.pi])))
    q = per_ring // QUARTERS
    edges = [[at(rings, j), at(rings, j + 1), j // q] for j in range(per_ring)]
    edges += [[at(rings // 2, j), at(rings // 2, j + 1), QUARTERS] for j in range(per_ring)]
    c = points[tris].mean(axis=1)
    labels = np.where(np.hypot(c[:, 0], c[:, 1]) < radius / 2, 1, 2).astype(np.int64)
    return points, tris, curves, np.array(edges, dtype=np.int64), labels


def radial_metric(points, h_radial, h_tangential):
    """Anisotropic metric, size h_radial across the rings and h_tangential along them."""
    th = np.arctan2(points[:, 1], points[:, 0])
    c, s = np.cos(th), np.sin(th)
    l1, l2 = 1 / h_radial ** 2, 1 / h_tangential ** 2
    return np.column_stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])


def options(hausdorff=0.0, **kw):
    o = _core.RemeshOptions()
    o.hausdorff = hausdorff
    for k, v in kw.items():
        setattr(o, k, v)
    return o


def edges_with_triangles(triangles):
    """Unique edges (a < b) and, per edge, its triangles (second -1 on the boundary)."""
    e = np.sort(np.concatenate([triangles[:, [1, 2]], triangles[:, [2, 0]], triangles[:, [0, 1]]]), axis=1)
    t = np.tile(np.arange(len(triangles)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, t = e[order], t[order]
    first = np.r_[True, (e[1:] != e[:-1]).any(axis=1)]
    start = np.flatnonzero(first)
    count = np.diff(np.r_[start, len(e)])
    second = np.where(count == 2, t[np.minimum(start + 1, len(t) - 1)], -1)
    return e[start], t[start], second


def sagittas(points, edges, radius):
    ang = np.arctan2(points[:, 1], points[:, 0])
    d = np.abs(np.angle(np.exp(1j * (ang[edges[:, 0]] - ang[edges[:, 1]]))))
    return radius * (1 - np.cos(d / 2))


def inside_chords(q, points, edges):
    """Whether each point of q is inside the polygon of `edges` (crossing number)."""
    a, b = points[edges[:, 0]], points[edges[:, 1]]
    x, y = q[:, :1], q[:, 1:]
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (straddle & (at > x)).sum(axis=1) % 2 == 1


def check_disc(points, triangles, labels, edge_curves, hausdorff=0.0):
    """Every property the issue asks of a remeshed disc (see polar_disc)."""
    Mesh(points, triangles).check()
    r = np.hypot(points[:, 0], points[:, 1])
    boundary = edge_curves[edge_curves[:, 2] < QUARTERS]
    interface = edge_curves[edge_curves[:, 2] == QUARTERS]
    assert np.abs(r[boundary[:, :2]] - 1.0).max() <= 1e-12
    assert np.abs(r[interface[:, :2]] - 0.5).max() <= 1e-12
    # each quarter arc's edges lie in its quadrant
    mid = points[boundary[:, 0]] + points[boundary[:, 1]]
    quadrant = np.floor(np.mod(np.arctan2(mid[:, 1], mid[:, 0]), 2 * np.pi) / (np.pi / 2))
    assert np.array_equal(quadrant, boundary[:, 2])
    c = points[triangles].mean(axis=1)  # the region of its centroid: inside the interface's chords
    assert np.array_equal(labels, np.where(inside_chords(c, points, interface), 1, 2))
    edges, t0, t1 = edges_with_triangles(triangles)
    listed = {tuple(e) for e in edge_curves[:, :2].tolist()}
    assert len(listed) == len(edge_curves)
    on_boundary = {tuple(e) for e in edges[t1 < 0].tolist()}
    assert on_boundary == {tuple(e) for e in boundary[:, :2].tolist()}
    between = t1 >= 0
    changes = {tuple(e) for e in edges[between][labels[t0[between]] != labels[t1[between]]].tolist()}
    assert changes == {tuple(e) for e in interface[:, :2].tolist()}  # conforming, all listed
    for corner in [(1, 0), (0, 1), (-1, 0), (0, -1)]:  # curve ends stay (the interface's seam may slide)
        assert np.hypot(points[:, 0] - corner[0], points[:, 1] - corner[1]).min() <= 1e-15
    area = Mesh(points, triangles).areas.sum()
    s = sagittas(points, boundary, 1.0)
    assert 0 < np.pi - area <= 2 * np.pi * s.max()  # what the chords' sagittas allow
    if hausdorff:
        assert s.max() <= hausdorff
        assert sagittas(points, interface, 0.5).max() <= hausdorff
    return s.max()


@pytest.mark.parametrize("scale", [1.0, 4.0])
def test_disc_keeps_circles_labels_and_interface(scale):
    p, t, curves, e, lab = polar_disc()
    m = scale * radial_metric(p, 0.02, 0.08)  # scale 4: twice as fine, 4x the triangles
    po, to, mo, stats, lo, eo = _core.remesh(p, t, m, options(), curves=curves, edge_curves=e,
                                             triangle_labels=lab)
    assert len(to) > (2000 if scale == 1 else 8000)
    assert len(mo) == len(po) and stats["splits"] > 0
    check_disc(po, to, lo, eo)


@pytest.mark.parametrize("h", [1e-3, 1e-4])
def test_hausdorff_splits_chords_even_under_a_coarse_metric(h):
    p, t, curves, e, lab = polar_disc()
    coarse = radial_metric(p, 0.6, 0.6)
    _, free, *_ = _core.remesh(p, t, coarse, options(), curves=curves, edge_curves=e, triangle_labels=lab)
    po, to, _, _, lo, eo = _core.remesh(p, t, coarse, options(h), curves=curves, edge_curves=e,
                                        triangle_labels=lab)
    worst = check_disc(po, to, lo, eo, hausdorff=h)
    assert worst > h / 8  # not much finer than asked
    assert len(to) > len(free)
    # and under a fine anisotropic metric
    po, to, _, _, lo, eo = _core.remesh(p, t, radial_metric(p, 0.01, 0.2), options(h), curves=curves,
                                        edge_curves=e, triangle_labels=lab)
    check_disc(po, to, lo, eo, hausdorff=h)


def test_without_hausdorff_a_coarse_metric_coarsens_the_circle():
    p, t, curves, e, lab = polar_disc()
    po, to, _, _, lo, eo = _core.remesh(p, t, radial_metric(p, 0.6, 0.6), options(), curves=curves,
                                        edge_curves=e, triangle_labels=lab)
    assert check_disc(po, to, lo, eo) > 1e-2  # chords of a 0.6 metric


def annulus(rings=6, per_ring=48):
    """Unit disc with a hole of radius 0.4: polar rings from 0.4 to 1, two full circles."""
    theta = 2 * np.pi * np.arange(per_ring) / per_ring
    radii = 0.4 + 0.6 * np.arange(rings + 1) / rings
    p = np.concatenate([np.column_stack([r * np.cos(theta), r * np.sin(theta)]) for r in radii])
    tris = []
    for k in range(rings):
        for j in range(per_ring):
            a, b = k * per_ring + j, k * per_ring + (j + 1) % per_ring
            c, d = a + per_ring, b + per_ring
            tris += [[a, c, d], [a, d, b]]
    ring = np.arange(per_ring)
    e = np.concatenate([np.column_stack([rings * per_ring + ring, rings * per_ring + (ring + 1) % per_ring,
                                         np.zeros(per_ring, int)]),
                        np.column_stack([ring, (ring + 1) % per_ring, np.ones(per_ring, int)])])
    curves = [(1, np.array([0, 0, 1.0, 0, 2 * np.pi])), (1, np.array([0, 0, 0.4, 0, 2 * np.pi]))]
    return p, np.array(tris, dtype=np.int64), curves, e.astype(np.int64)


@pytest.mark.parametrize("h", [0.0, 2e-4])
def test_a_hole_keeps_its_circle(h):
    p, t, curves, e = annulus()
    po, to, _, _, lo, eo = _core.remesh(p, t, radial_metric(p, 0.01, 0.05), options(h), curves=curves,
                                        edge_curves=e)
    Mesh(po, to).check()
    assert (lo == 0).all()
    r = np.hypot(po[:, 0], po[:, 1])
    for curve, radius in [(0, 1.0), (1, 0.4)]:
        ends = eo[eo[:, 2] == curve][:, :2]
        assert np.abs(r[ends] - radius).max() <= 1e-12
        if h:
            assert sagittas(po, ends, radius).max() <= h
    area = Mesh(po, to).areas.sum()
    assert abs(area - np.pi * (1 - 0.16)) < 2e-3


def ellipse_spline(a=1.5, b=1.0, pieces=64):
    s = 2 * np.pi * np.arange(pieces + 1) / pieces
    pts = np.column_stack([a * np.cos(s), b * np.sin(s)])
    der = np.column_stack([-a * np.sin(s), b * np.cos(s)])
    pts[-1], der[-1] = pts[0], der[0]  # closed
    return np.concatenate([[pieces], s, pts.ravel(), der.ravel()])


def test_hermite_ellipse_boundary():
    p, t, *_ = polar_disc()
    p[:, 0] *= 1.5
    outer = 1 + 7 * 32 + np.arange(32)
    e = np.column_stack([outer, np.roll(outer, -1), np.zeros(32, int)]).astype(np.int64)
    data = ellipse_spline()
    h = 1e-4
    po, to, _, _, _, eo = _core.remesh(p, t, 4 * radial_metric(p, 0.02, 0.08), options(h),
                                       curves=[(2, data)], edge_curves=e)
    Mesh(po, to).check()
    v = np.unique(eo[:, :2])
    assert len(v) > 64
    dist = _core.curve_project(2, data, po[v])[2]
    assert dist.max() <= 1e-12
    # the spline is within 1e-6 of the ellipse: so are the vertices
    assert np.abs((po[v, 0] / 1.5) ** 2 + po[v, 1] ** 2 - 1).max() < 1e-5
    # chords within h of the spline: sampled at their midpoints' projections
    mid = 0.5 * (po[eo[:, 0]] + po[eo[:, 1]])
    assert _core.curve_project(2, data, mid)[2].max() <= 1.01 * h
    area = Mesh(po, to).areas.sum()
    assert 0 < 1.5 * np.pi - area < 2 * np.pi * 1.5 * h


def one_curve_disc(kind):
    """polar_disc with its boundary as one periodic curve starting at angle 0 (a full
    circle, or a closed Hermite spline through 64 points of it) and no interface."""
    p, t, *_ = polar_disc()
    outer = 1 + 7 * 32 + np.arange(32)
    e = np.column_stack([outer, np.roll(outer, -1), np.zeros(32, int)]).astype(np.int64)
    if kind == "arc":
        return p, t, (1, np.array([0.0, 0.0, 1.0, 0.0, 2 * np.pi])), e
    return p, t, (2, ellipse_spline(1.0, 1.0)), e


def seam_metric(points):
    """Coarse along the circle near angle 0.6, fine opposite: the boundary vertices near
    the seam (angle 0) must move, and nothing holds one there by symmetry."""
    th = np.arctan2(points[:, 1], points[:, 0])
    return radial_metric(points, 0.05, 0.03 + 0.25 * (1 + np.cos(th - 0.6)) / 2)


@pytest.mark.parametrize("kind", ["arc", "hermite"])
def test_the_seam_of_a_periodic_curve_is_no_corner(kind):
    p, t, curve, e = one_curve_disc(kind)
    # the outer ring turned by half a step but for its vertex at the seam (angle 0), whose
    # curve neighbours are then at -1/2 and 3/2 steps: smoothing alone moves it off the seam
    outer = e[:, 0]
    th = 2 * np.pi * (np.arange(32) + 0.5) / 32
    th[0] = 0.0
    p[outer] = np.column_stack([np.cos(th), np.sin(th)])
    if kind == "hermite":
        p[outer] = _core.curve_project(2, curve[1], p[outer])[0]
        p[outer[0]] = [1.0, 0.0]
    smooth = options(0.0, should_split=False, should_collapse=False, should_swap=False)
    po, to, *_ = _core.remesh(p, t, radial_metric(p, 0.125, 0.2), smooth, curves=[curve], edge_curves=e)
    Mesh(po, to).check()
    assert np.hypot(po[:, 0] - 1, po[:, 1]).min() > 0.02  # moved by about half a step (0.1)
    assert _core.curve_project(curve[0], curve[1], po[outer])[2].max() <= 1e-12
    po, to, mo, _, _, eo = _core.remesh(p, t, seam_metric(p), options(1e-3), curves=[curve], edge_curves=e)
    Mesh(po, to).check()
    v = np.unique(eo[:, :2])
    assert np.abs(np.hypot(*po[v].T) - 1).max() <= (1e-12 if kind == "arc" else 1e-5)
    assert _core.curve_project(curve[0], curve[1], po[v])[2].max() <= 1e-12
    # again from that mesh, whatever stands at the seam now (an edge may cross it: its
    # piece of curve is then the one across the seam), and the chords stay near the curve
    po2, to2, _, _, _, eo2 = _core.remesh(po, to, seam_metric(po) * 4, options(1e-3), curves=[curve], edge_curves=eo)
    Mesh(po2, to2).check()
    v2 = np.unique(eo2[:, :2])
    assert _core.curve_project(curve[0], curve[1], po2[v2])[2].max() <= 1e-12
    mid = 0.5 * (po2[eo2[:, 0]] + po2[eo2[:, 1]])
    assert _core.curve_project(curve[0], curve[1], mid)[2].max() <= 1.01e-3
    assert len(v2) > len(v)


def test_a_full_circle_needs_no_vertex_at_its_start():
    """The boundary as one full circle starting at angle 0.1, between two vertices: the
    edge across the seam takes the piece of the circle across it (the other piece holds
    every other vertex; before periodic curves this was refused)."""
    p, t, curves, e, lab = polar_disc()
    curves = [(1, np.array([0.0, 0.0, 1.0, 0.1, 0.1 + 2 * np.pi]))] + curves[QUARTERS:]
    e = np.column_stack([e[:, :2], np.where(e[:, 2] < QUARTERS, 0, 1)])
    po, to, _, _, lo, eo = _core.remesh(p, t, radial_metric(p, 0.05, 0.1), options(1e-3), curves=curves,
                                        edge_curves=e, triangle_labels=lab)
    Mesh(po, to).check()
    outer = eo[eo[:, 2] == 0]
    assert np.abs(np.hypot(*po[np.unique(outer[:, :2])].T) - 1).max() <= 1e-12
    assert sagittas(po, outer, 1.0).max() <= 1e-3
    assert 0 < np.pi - Mesh(po, to).areas.sum() <= 2 * np.pi * 1e-3


def test_periodic_spline_evaluates_and_projects_across_its_seam():
    data = ellipse_spline(1.0, 1.0)
    period = 2 * np.pi
    t = np.array([-0.3, 0.1, 2.0, 6.5, 7.0])
    assert np.allclose(_core.curve_evaluate(2, data, t), _core.curve_evaluate(2, data, np.mod(t, period)),
                       rtol=0, atol=1e-13)
    q = np.array([[1.2, 0.05], [1.2, -0.05]])
    proj, tq, dist = _core.curve_project(2, data, q)
    assert np.allclose(proj, q / np.hypot(*q.T)[:, None], atol=1e-6)


def test_curve_helpers_match_the_formulas():
    t = np.linspace(0.2, 1.3, 7)
    arc = np.array([1.0, -2.0, 0.5, 0.0, 2.0])
    assert np.allclose(_core.curve_evaluate(1, arc, t), np.column_stack([1 + 0.5 * np.cos(t), -2 + 0.5 * np.sin(t)]),
                       atol=1e-15)
    q = np.array([[3.0, -2.0], [1.0, 0.0], [0.0, -3.0], [1.0, -2.0]])
    proj, tq, dist = _core.curve_project(1, arc, q)
    assert np.allclose(tq, [0.0, np.pi / 2, 2.0, 0.0])  # (0, -3) is nearest the end at angle 2
    assert np.allclose(dist[:2], [1.5, 1.5])
    line = [0.0, 0.0, 2.0, 1.0]
    proj, tq, dist = _core.curve_project(0, line, np.array([[1.0, 3.0], [-1.0, 0.0]]))
    assert np.allclose(proj, [[2.0, 1.0], [0.0, 0.0]]) and np.allclose(tq, [1.0, 0.0])
    data = ellipse_spline(pieces=16)
    s = np.linspace(0, 2 * np.pi, 50)
    onit = _core.curve_evaluate(2, data, s)
    assert np.abs((onit[:, 0] / 1.5) ** 2 + onit[:, 1] ** 2 - 1).max() < 1e-3
    assert np.array_equal(_core.curve_evaluate(2, data, data[1:18])[:-1], data[18:50].reshape(-1, 2))
    tangent = _core.curve_evaluate(2, data, s + 1e-7) - _core.curve_evaluate(2, data, s - 1e-7)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]]) / np.hypot(*tangent.T)[:, None]
    proj, tq, dist = _core.curve_project(2, data, onit + 0.2 * normal)  # 0.2 outside, along the normal
    assert np.allclose(proj, onit, atol=1e-8) and np.allclose(dist, 0.2)
    assert np.allclose(np.exp(1j * tq), np.exp(1j * s), atol=1e-8)


def disc_args():
    p, t, curves, e, lab = polar_disc(rings=4, per_ring=16)
    return dict(points=p, triangles=t, metric=radial_metric(p, 0.2, 0.2), options=options(),
                curves=curves, edge_curves=e, triangle_labels=lab)


def _with(args, **change):
    return {**args, **change}


BAD = [
    (lambda a: _with(a, curves=[(5, [0, 0, 1, 1])] + a["curves"][1:]), r"curve 0: kind 5, expected 0"),
    (lambda a: _with(a, curves=[(1.5, [0, 0, 1, 0, 1])] + a["curves"][1:]), r"curve 0 kind must be an integer"),
    (lambda a: _with(a, curves=[(1, [0, 0, 1, 0])] + a["curves"][1:]), r"curve 0: an arc needs 5 numbers"),
    (lambda a: _with(a, curves=[(0, [0, 0, 1])] + a["curves"][1:]), r"curve 0: a line needs 4 numbers"),
    (lambda a: _with(a, curves=[(1, [0, np.nan, 1, 0, 1])] + a["curves"][1:]), r"curve 0: data entry 1 is not finite"),
    (lambda a: _with(a, curves=[(1, [0, 0, -1, 0, 1])] + a["curves"][1:]), r"radius must be > 0"),
    (lambda a: _with(a, curves=[(1, [0, 0, 1, 0, 7])] + a["curves"][1:]), r"at most 2 pi"),
    (lambda a: _with(a, curves=[(2, [0.0])] + a["curves"][1:]), r"piece count K >= 1"),
    (lambda a: _with(a, curves=[(2, [1, 0, 1, 0, 0, 1, 0, 1, 0])] + a["curves"][1:]), r"needs 5 K \+ 6 = 11"),
    (lambda a: _with(a, curves=[(2, [1, 1, 0, 0, 0, 1, 0, 1, 0, 1, 0])] + a["curves"][1:]),
     r"knots must increase strictly"),
    (lambda a: _with(a, curves="arcs"), r"curves must be a list"),
    (lambda a: _with(a, curves=[(1, [0, 0, 1, 0, 1], 3)]), r"curve 0 must be a \(kind, data\) pair"),
    (lambda a: _with(a, edge_curves=None), r"curves and edge_curves go together"),
    (lambda a: _with(a, curves=None), r"curves and edge_curves go together"),
    (lambda a: _with(a, edge_curves=a["edge_curves"][:, :2]), r"edge_curves has shape \(32, 2\), expected \(K, 3\)"),
    (lambda a: _with(a, edge_curves=a["edge_curves"].astype(float)), r"edge_curves must be an integer array"),
    (lambda a: _with(a, edge_curves=np.r_[a["edge_curves"], [[0, 99, 1]]]), r"row 32 \(0, 99\): vertex index out"),
    (lambda a: _with(a, edge_curves=np.r_[a["edge_curves"], [[0, 1, 9]]]), r"row 32 \(0, 1\): curve index 9 out"),
    (lambda a: _with(a, edge_curves=np.r_[a["edge_curves"], [[0, 50, 1]]]), r"row 32 \(0, 50\): not an edge"),
    (lambda a: _with(a, edge_curves=np.r_[a["edge_curves"], a["edge_curves"][:1, [1, 0, 2]]]),
     r"row 32 \(50, 49\): the edge is listed twice"),
    (lambda a: _with(a, edge_curves=a["edge_curves"][1:]), r"boundary edge \(49, 50\) is not in edge_curves"),
    (lambda a: _with(a, edge_curves=a["edge_curves"][a["edge_curves"][:, 2] < QUARTERS]),
     r"triangles labelled [12] and [12] meet at edge \(\d+, \d+\), which is not in edge_curves"),
    (lambda a: _with(a, triangle_labels=a["triangle_labels"][1:]), r"triangle_labels has 111 entries for 112"),
    (lambda a: _with(a, triangle_labels=a["triangle_labels"].astype(float)),
     r"triangle_labels must be an integer array"),
    (lambda a: _with(a, curves=a["curves"][:4] + [(1, np.array([0, 0, 0.5001, 0, 2 * np.pi]))]),
     r"vertex \d+ of a constrained edge is at distance 0.0001\d* from its curve 4 \(tolerance"),
    (lambda a: _with(a, curves=[], edge_curves=np.zeros((0, 3), np.int64)), r"curves is empty"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_bad_geometry_is_refused(change, message):
    args = change(disc_args())
    with pytest.raises(ValueError, match=message):
        _core.remesh(**args)


def test_snapping_that_turns_a_triangle_is_refused():
    # a strip whose top vertex 1 lies 1e-7 above the line y = 1e-7 ... snapped down onto
    # y = 0 it lands below the flat triangle (0, 2, 1)'s base line through 0 and 2
    p = np.array([[0.0, 0.0], [0.5, 1e-9], [1.0, 0.0], [0.5, -1.0]])
    t = np.array([[0, 3, 2], [0, 2, 1]], dtype=np.int64)
    curves = [(0, [0.0, 0.0, 1.0, 0.0]), (0, [1.0, 0.0, 0.5, -1.0]), (0, [0.5, -1.0, 0.0, 0.0])]
    e = np.array([[0, 1, 0], [1, 2, 0], [2, 3, 1], [3, 0, 2]], dtype=np.int64)
    with pytest.raises(ValueError, match=r"snapping vertex 1 onto its curve turns the triangle \(0, 2, 1\)"):
        _core.remesh(p, t, np.tile([1.0, 0.0, 1.0], (4, 1)), options(), curves=curves, edge_curves=e)


def test_vertex_far_from_its_curve_is_named():
    args = disc_args()
    p = args["points"].copy()
    p[49] *= 1.01  # a boundary vertex (ring 4)
    with pytest.raises(ValueError, match=r"vertex 49 of a constrained edge is at distance 0.01\d* from its curve 0"):
        _core.remesh(**_with(args, points=p))


def test_labels_without_curves_keep_straight_interfaces():
    m = grid(0, 1, 0, 1, 12, 12)
    c = m.points[m.triangles].mean(axis=1)
    lab = (c[:, 0] > 0.5).astype(np.int64) + 2 * (c[:, 1] > 0.25)
    metric = np.tile([1e4, 0.0, 400.0], (m.n_points, 1))
    po, to, _, _, lo, eo = _core.remesh(m.points, m.triangles, metric, options(), triangle_labels=lab)
    Mesh(po, to).check()
    c = po[to].mean(axis=1)
    assert np.array_equal(lo, (c[:, 0] > 0.5).astype(np.int64) + 2 * (c[:, 1] > 0.25))
    edges, t0, t1 = edges_with_triangles(to)
    inner = t1 >= 0
    change = edges[inner][lo[t0[inner]] != lo[t1[inner]]]
    x, y = po[change, 0], po[change, 1]
    assert ((x[:, 0] == 0.5) & (x[:, 1] == 0.5) | (y[:, 0] == 0.25) & (y[:, 1] == 0.25)).all()
    listed = {tuple(e) for e in eo[:, :2].tolist()}
    assert {tuple(e) for e in change.tolist()} <= listed
    assert {tuple(e) for e in edges[~inner].tolist()} <= listed
    assert len(to) > 4 * m.n_triangles


def test_listed_operations_keep_curves_and_labels():
    p, t, curves, e, lab = polar_disc(rings=4, per_ring=16)
    m = radial_metric(p, 0.2, 0.2)
    edges = edges_with_triangles(t)[0]
    geo = {"curves": curves, "edge_curves": e, "triangle_labels": lab}
    ps, ts, ms, count, ls, es = _core.split_edges(p, t, m, edges, 0.0, **geo)
    assert count > len(edges) // 2
    check_disc(ps, ts, ls, es)
    # without the geometry the boundary splits would be chord midpoints
    assert len(_core.split_edges(p, t, m, edges, 0.0)) == 4
    pc, tc, _, done, _, lc, ec = _core.collapse_edges(ps, ts, ms, edges_with_triangles(ts)[0], 0.0,
                                                      curves=curves, edge_curves=es, triangle_labels=ls)
    assert done > 0
    check_disc(pc, tc, lc, ec)
    # with a Hausdorff bound no collapse lengthens a chord beyond it
    h = 0.02
    pc, tc, _, _, _, lc, ec = _core.collapse_edges(ps, ts, ms, edges_with_triangles(ts)[0], 0.0,
                                                   curves=curves, edge_curves=es, triangle_labels=ls, hausdorff=h)
    assert check_disc(pc, tc, lc, ec) <= h


def test_listed_operations_on_a_window_freeze_unlisted_boundary_edges():
    p, t, curves, e, lab = polar_disc(rings=4, per_ring=16)
    keep = np.hypot(*p[t].mean(axis=1).T) < 0.75  # the disc without its outer ring: a window
    used, inv = np.unique(t[keep], return_inverse=True)
    sub_p, sub_t = p[used], inv.reshape(-1, 3).astype(np.int64)
    index = -np.ones(len(p), np.int64)
    index[used] = np.arange(len(used))
    sub_e = e[(index[e[:, 0]] >= 0) & (index[e[:, 1]] >= 0)]
    sub_e = np.column_stack([index[sub_e[:, :2]], sub_e[:, 2]])
    m = radial_metric(sub_p, 0.2, 0.2)
    edges = edges_with_triangles(sub_t)[0]
    ps, ts, _, _, _, es = _core.split_edges(sub_p, sub_t, m, edges, 0.0, curves=curves, edge_curves=sub_e,
                                            triangle_labels=lab[keep])
    Mesh(ps, ts).check()
    outer = np.hypot(*sub_p.T) > 0.7
    r = np.hypot(*ps.T)
    # the window's outer ring (r = 0.75) gained no vertex; the interface stays a circle
    assert np.isclose(r, 0.75).sum() == outer.sum()
    assert np.abs(r[es[:, :2]] - 0.5).max() <= 1e-12
    with pytest.raises(ValueError, match="boundary edge .* not in edge_curves"):
        _core.remesh(sub_p, sub_t, m, options(), curves=curves, edge_curves=sub_e)


def test_polisher_slides_arc_vertices_along_arcs_and_line_vertices_along_lines():
    # a half disc: the arc (curve 0) and the diameter on y = 0 (curve 1)
    p, t, _, e, lab = polar_disc(rings=4, per_ring=16)
    c = p[t].mean(axis=1)
    up = c[:, 1] > 0
    used, inv = np.unique(t[up], return_inverse=True)
    hp, ht = p[used], inv.reshape(-1, 3).astype(np.int64)
    hp[np.abs(hp[:, 1]) < 1e-12, 1] = 0.0
    b = Mesh(hp, ht).boundary_edges
    on_arc = np.isclose(np.hypot(*hp[b].transpose(2, 0, 1)), 1.0).all(axis=1)
    index = -np.ones(len(p), np.int64)
    index[used] = np.arange(len(used))
    ie = index[e[e[:, 2] == QUARTERS, :2]]
    ie = ie[(ie >= 0).all(axis=1)]
    he = np.concatenate([np.column_stack([b, np.where(on_arc, 0, 1)]),
                         np.column_stack([ie, np.full(len(ie), 2)])]).astype(np.int64)
    half = [(1, np.array([0, 0, 1.0, 0, np.pi])), (0, np.array([-1.0, 0, 1.0, 0])),
            (1, np.array([0, 0, 0.5, 0, np.pi]))]

    def f(x, y):
        return np.sin(5 * x) * np.cos(3 * y)

    n, m = len(hp), len(ht)
    shapes = np.tile(0.2 * np.eye(2), (n, 1, 1))
    nodes = np.array([[1 / 3, 1 / 3, 1 / 3], [0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]])
    pol = _core.Polisher(hp, ht, f(hp[:, 0], hp[:, 1]), np.ones(m), shapes, nodes, iterations=20, fraction=1.0,
                         tail=0.0, curves=half, edge_curves=he, triangle_labels=lab[up])
    while (q := pol.propose(0.3))[0].size:
        pol.accept(f(*q))
    out = pol.points
    assert pol.moves > 0
    arc_v = np.unique(he[he[:, 2] != 1, :2])
    line_v = np.setdiff1d(np.unique(he[he[:, 2] == 1, :2]), arc_v)
    r0 = np.hypot(hp[arc_v, 0], hp[arc_v, 1])  # on their arcs (radius 1 or 0.5), to 1e-12
    np.testing.assert_allclose(np.hypot(out[arc_v, 0], out[arc_v, 1]), r0, rtol=0.0, atol=1e-12)
    ends = arc_v[np.abs(hp[arc_v, 1]) == 0.0]  # the arcs' ends (corners) held
    assert np.array_equal(out[ends], hp[ends])
    assert (out[line_v, 1] == 0.0).all()  # on the diameter, exactly
    assert not np.array_equal(out[line_v], hp[line_v])  # and they slid along it
    Mesh(out, ht).check()


# The no-geometry path, bit for bit: sha1 of the remesh results before curves existed
# (/work/notes/core16_baseline.py, the unmodified core of main b275ed4).
def _sha(*arrays):
    h = hashlib.sha1()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return h.hexdigest()


def _field(points, kind):
    x, y = points[:, 0], points[:, 1]
    if kind == "shock":
        theta = np.full_like(x, np.pi / 4)
        h1, h2 = 0.002 + 0.05 * np.abs(np.tanh(8 * (x + y - 1.0))), np.full_like(x, 0.06)
    else:  # circle
        r = np.hypot(x - 0.5, y - 0.5)
        theta = np.arctan2(y - 0.5, x - 0.5)
        h1, h2 = 0.003 + 0.08 * np.abs(r - 0.3), np.full_like(x, 0.04)
    c, s = np.cos(theta), np.sin(theta)
    l1, l2 = 1.0 / h1 ** 2, 1.0 / h2 ** 2
    return np.column_stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])


def _cut(mesh, drop):
    c = mesh.points[mesh.triangles].mean(axis=1)
    tri = mesh.triangles[~drop(c[:, 0], c[:, 1])]
    used, inv = np.unique(tri, return_inverse=True)
    return mesh.points[used], inv.reshape(-1, 3).astype(np.int64)


NO_GEOMETRY = {
    "rect-shock": "23a6884a6ce0f287a1012beefdda2d603606819c",
    "lshape-circle": "4584ec4e0227132333f611815baf9893876a2d5d",
    "holed-shock": "99a36a1b1c78d5332d251394eaa8b238ff0aab07",
}


@pytest.mark.parametrize("name", sorted(NO_GEOMETRY))
def test_no_geometry_path_is_unchanged(name):
    g = grid(0, 1, 0, 1, 24, 24)
    if name == "rect-shock":
        r = rectangle(0, 1, 0, 1, elements=2000)
        p, t = r.points, r.triangles
    elif name == "lshape-circle":
        p, t = _cut(g, lambda cx, cy: (cx > 0.5) & (cy > 0.5))
    else:
        p, t = _cut(g, lambda cx, cy: (np.abs(cx - 0.5) < 0.2) & (np.abs(cy - 0.5) < 0.15))
    out = _core.remesh(p, t, _field(p, name.split("-")[1]), _core.RemeshOptions())
    assert len(out) == 4
    assert _sha(*out[:3]) == NO_GEOMETRY[name]
