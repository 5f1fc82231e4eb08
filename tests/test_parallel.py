"""Partitioned remeshing on threads (issue 18): RemeshOptions(parts=, threads=). The parts
stay conforming, the result depends on the number of parts and not on the threads, the
quality and count are the serial ones within a few percent, nothing of the cuts shows in
the triangles around them, and curves, corners and labels are kept as the serial loop
keeps them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anisoadapt import _core
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain
from anisoadapt.error import interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.generators import grid
from anisoadapt.meshing import mesh_domain
from anisoadapt.metric import linf_metric, unpack
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh

F2 = "((x - 3.25)**2 + 100*(y - 1.25)**2) * exp(-5*((x - 3.25)**2 + (y - 1.25)**2))"
TARGET = 30000


def qualities(mesh) -> np.ndarray:
    """Mean-ratio quality of every triangle in the largest-determinant metric of its
    vertices (the core's measure)."""
    m = unpack(mesh.point_data["metric"])[mesh.triangles]  # (t, 3, 2, 2)
    pick = np.argmax(np.linalg.det(m), axis=1)
    M = m[np.arange(len(m)), pick]
    p = mesh.points[mesh.triangles]
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]], axis=1)
    l2 = np.einsum("tki,tij,tkj->t", e, M, e)
    cross = e[:, 0, 0] * (-e[:, 2, 1]) - e[:, 0, 1] * (-e[:, 2, 0])
    return 2.0 * np.sqrt(3.0) * cross * np.sqrt(np.linalg.det(M)) / l2


def areas(mesh) -> np.ndarray:
    p = mesh.points[mesh.triangles]
    u, v = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


def near_segments(mesh, segments: np.ndarray, layers: int = 2) -> np.ndarray:
    """Triangles within `layers` vertex rings of the segments (x0, y0, x1, y1): those
    holding a sample point of a segment, then their neighbours through vertices."""
    t = np.linspace(0.0, 1.0, 9)
    pts = (segments[:, None, :2] * (1.0 - t)[None, :, None] + segments[:, None, 2:] * t[None, :, None]).reshape(-1, 2)
    found = _core.Locator(mesh.points, mesh.triangles).locate(pts)[0]
    near = np.zeros(len(mesh.triangles), bool)
    near[found[found >= 0]] = True
    for _ in range(layers - 1):
        v = np.zeros(mesh.n_points, bool)
        v[mesh.triangles[near]] = True
        near |= v[mesh.triangles].any(axis=1)
    return near


@pytest.fixture(scope="module")
def f2_input():
    f = Expression(F2)
    start = grid(0.0, 6.5, 0.0, 2.5, 80, 32)
    h = f.hessian(start.points[:, 0], start.points[:, 1])
    return f, start, linf_metric(start, h, TARGET, gradation=1.6, sign_aware=False)


@pytest.fixture(scope="module")
def f2_runs(f2_input):
    f, start, metric = f2_input
    return {(parts, threads): remesh(start, metric, RemeshOptions(parts=parts, threads=threads))
            for parts, threads in [(1, 1), (2, 2), (3, 1), (3, 2)]}


def test_parts_are_conforming_and_valid(f2_runs):
    for (parts, _), (mesh, stats) in f2_runs.items():
        assert _core.check_mesh(mesh.points, mesh.triangles) == []
        mesh.check()
        assert stats["parts"] == parts
        assert stats["converged"] or stats["stalled"]  # small parts may end on a few cycling edges
        # every edge is shared by at most two triangles and the boundary is the rectangle's
        b = mesh.points[np.unique(mesh.boundary_edges)]
        on_side = np.isclose(b[:, 0], 0) | np.isclose(b[:, 0], 6.5) | np.isclose(b[:, 1], 0) | np.isclose(b[:, 1], 2.5)
        assert on_side.all()
        assert abs(areas(mesh).sum() - 6.5 * 2.5) < 1e-9


def test_result_depends_on_parts_not_threads(f2_runs):
    a, _ = f2_runs[(3, 1)]
    b, _ = f2_runs[(3, 2)]
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)
    c, _ = f2_runs[(2, 2)]
    assert c.n_triangles != a.n_triangles or not np.array_equal(c.points, a.points)


def test_quality_and_count_match_the_serial_loop(f2_input, f2_runs):
    f = f2_input[0]
    serial, s_stats = f2_runs[(1, 1)]
    e_serial = interpolation_error(serial.points, serial.triangles, f, order=12)[0]
    q_serial = qualities(serial)
    for key in [(2, 2), (3, 2)]:
        mesh, stats = f2_runs[key]
        assert abs(mesh.n_triangles / serial.n_triangles - 1.0) <= 0.01 * (key[0] - 1)
        e = interpolation_error(mesh.points, mesh.triangles, f, order=12)[0]
        assert e <= 1.03 * e_serial, (key, e, e_serial)
        q = qualities(mesh)
        assert q.min() >= 0.9 * q_serial.min()
        assert q.mean() >= 0.99 * q_serial.mean()
        assert stats["fraction_lengths_in_range"] >= s_stats["fraction_lengths_in_range"] - 0.01


def test_no_seam_at_the_cuts(f2_runs):
    """The triangles within two layers of a former cut (and of the zone's frozen border)
    have the quality and metric-length spread of the rest."""
    for key in [(2, 2), (3, 2)]:
        mesh, stats = f2_runs[key]
        assert len(stats["cut_edges"]) > 20 and len(stats["zone_edges"]) > 20
        q = qualities(mesh)
        for segments in (stats["cut_edges"], stats["zone_edges"]):
            near = near_segments(mesh, segments)
            assert near.sum() > 100
            assert q[near].mean() >= 0.98 * q[~near].mean(), (key, q[near].mean(), q[~near].mean())
            assert np.quantile(q[near], 0.01) >= 0.9 * np.quantile(q[~near], 0.01)


def test_automatic_parts_stay_serial_for_small_meshes(f2_input):
    _, start, metric = f2_input
    _, stats = remesh(start, metric, RemeshOptions(threads=2))  # 30000 < 2 * 40000 asked
    assert stats["parts"] == 1 and "cut_edges" not in stats


def test_automatic_parts_stay_serial_for_a_touch_up():
    # 100k triangles asked: two parts when the count grows (every edge out of the length
    # band); a remesh of that result with its own metric is a touch-up (a few % of its
    # edges out of band): the serial loop
    f = Expression(F2)
    start = grid(0.0, 6.5, 0.0, 2.5, 80, 32)
    metric = linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 100_000, gradation=1.6,
                         sign_aware=False)
    grown, st = remesh(start, metric, RemeshOptions(threads=2))
    assert st["parts"] == 2
    again, st2 = remesh(grown, grown.point_data["metric"], RemeshOptions(threads=2))
    assert st2["parts"] == 1 and "cut_edges" not in st2
    assert again.n_triangles == pytest.approx(grown.n_triangles, rel=0.01)
    _, st3 = remesh(grown, grown.point_data["metric"], RemeshOptions(threads=2, parts=2))  # asked: kept
    assert st3["parts"] == 2


def test_bad_thread_options():
    for kw in ({"threads": -1}, {"parts": -2}):
        with pytest.raises(ValueError, match="threads"):
            RemeshOptions(**kw)


def plate() -> Domain:
    c = [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
    return Domain.from_curves([[Line(c[i], c[(i + 1) % 4]) for i in range(4)], [Arc.circle((0.0, 0.0), 0.5)]],
                              labels=[1, 2, 3, 4, 5], subdomain_label=7)


def serial_and_parts(domain: Domain, expression: str, parts: int):
    """A 2,000-triangle start of `domain` and the metric of `expression` for 20,000
    triangles, remeshed serially and in `parts` parts on 2 threads."""
    start = mesh_domain(domain, elements=2000)
    f = Expression(expression)
    metric = linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 20000)
    serial, _ = remesh(start, metric, RemeshOptions(parts=1), domain=domain)
    return serial, *remesh(start, metric, RemeshOptions(parts=parts, threads=2), domain=domain)


def test_curved_domain_keeps_curves_corners_and_labels():
    serial, mesh, stats = serial_and_parts(plate(), "exp(-(sqrt(x**2 + y**2) - 0.5) / 0.05) + 0.1*x", 3)
    assert stats["parts"] == 3
    mesh.check()
    assert abs(mesh.n_triangles / serial.n_triangles - 1.0) <= 0.02
    assert np.all(mesh.cell_labels == 7)
    # every boundary edge labelled by its curve; hole vertices on the circle
    e, lab = mesh.boundary_edges, mesh.boundary_labels
    mid = mesh.points[e].mean(axis=1)
    on_hole = np.hypot(mid[:, 0], mid[:, 1]) < 0.6
    assert np.all(lab[on_hole] == 5)
    expected = np.select([mid[:, 1] <= -1 + 1e-12, mid[:, 0] >= 2 - 1e-12, mid[:, 1] >= 1 - 1e-12,
                          mid[:, 0] <= -2 + 1e-12], [1, 2, 3, 4], 0)
    assert np.array_equal(lab[~on_hole], expected[~on_hole])
    r = np.hypot(*mesh.points[np.unique(e[on_hole])].T)
    assert np.abs(r - 0.5).max() <= 1e-12 * 0.5
    # the four corners are vertices
    for c in [(-2, -1), (2, -1), (2, 1), (-2, 1)]:
        assert np.any(np.all(mesh.points == c, axis=1))
    area = 8.0 - np.pi * 0.25
    assert abs(areas(mesh).sum() - area) < 0.01 * area


def test_stats_histograms_count_every_edge_and_triangle_once(f2_runs):
    """The partitioned driver's histograms (on arrays, boundary edges found without a
    TDS) are those of its output: every edge once (boundary edges of the outer loop and
    of a hole, in either direction), every triangle once."""
    _, mesh_plate, stats_plate = serial_and_parts(plate(), "exp(-(sqrt(x**2 + y**2) - 0.5) / 0.05) + 0.1*x", 3)
    mesh_f2, stats_f2 = f2_runs[(2, 2)]
    for mesh, stats in ((mesh_f2, stats_f2), (mesh_plate, stats_plate)):
        assert stats["parts"] > 1
        e = np.sort(mesh.edges, axis=1)
        m = mesh.point_data["metric"]
        v = mesh.points[e[:, 1]] - mesh.points[e[:, 0]]

        def length(q):
            return np.sqrt(q[:, 0] * v[:, 0] * v[:, 0] + 2.0 * q[:, 1] * v[:, 0] * v[:, 1] + q[:, 2] * v[:, 1] * v[:, 1])

        lengths = np.sqrt(0.5 * (length(m[e[:, 0]]) ** 2 + length(m[e[:, 1]]) ** 2))
        expected = np.bincount(np.minimum(len(stats["length_histogram"]) - 1, (lengths / 0.25).astype(int)),
                               minlength=len(stats["length_histogram"]))
        assert np.abs(np.array(stats["length_histogram"]) - expected).max() <= 1
        assert sum(stats["length_histogram"]) == len(e)
        assert stats["min_length"] == pytest.approx(lengths.min(), rel=1e-9)
        assert stats["max_length"] == pytest.approx(lengths.max(), rel=1e-9)
        q = qualities(mesh)
        expected = np.bincount(np.clip((q * 10.0).astype(int), 0, 9), minlength=10)
        assert np.abs(np.array(stats["quality_histogram"][:10]) - expected).max() <= 1
        assert sum(stats["quality_histogram"]) == mesh.n_triangles
        assert stats["min_quality"] == pytest.approx(q.min(), rel=1e-9)


def square_disc():
    pytest.importorskip("gmsh")
    return Domain.from_gmsh(Path(__file__).parent / "data" / "square_disc.geo")


def test_interface_between_subdomains_stays_conforming():
    _, mesh, stats = serial_and_parts(square_disc(), "sin(2*x + y) + 0.5*(x**2 + 2*y**2)", 4)
    assert stats["parts"] == 4
    mesh.check()
    inner = mesh.interface_edges
    assert len(inner) > 50 and np.all(mesh.interface_labels == 4)
    assert np.abs(np.hypot(*mesh.points[np.unique(inner)].T) - 1.0).max() <= 1e-12
    c = mesh.points[mesh.triangles].mean(axis=1)
    assert np.array_equal(mesh.cell_labels, np.where(np.hypot(c[:, 0], c[:, 1]) < 1.0, 2, 1))
    # the interface is closed: every vertex on it has exactly two interface edges
    counts = np.bincount(inner.ravel(), minlength=mesh.n_points)
    assert set(np.unique(counts[np.unique(inner)])) == {2}
    assert qualities(mesh).min() > 0.3


def test_too_coarse_an_input_falls_back_to_the_serial_loop():
    """A 2,000-triangle start across a sharp front asked for 20,000: the cuts would have to
    be split into thousands of frozen vertices, the parts would cost far more than they
    save, so the core takes fewer parts (here one) and the result is the serial one."""
    serial, mesh, stats = serial_and_parts(square_disc(), "tanh(8*(x - 0.3*y))", 4)
    assert stats["parts"] == 1 and "cut_edges" not in stats
    assert np.array_equal(mesh.points, serial.points) and np.array_equal(mesh.triangles, serial.triangles)


def test_sigint_during_a_partitioned_remesh_returns_a_valid_mesh():
    import os
    import signal
    import threading

    from anisoadapt.remesh import Interrupted

    f = Expression(F2)
    start = grid(0.0, 6.5, 0.0, 2.5, 80, 32)
    h = f.hessian(start.points[:, 0], start.points[:, 1])
    metric = linf_metric(start, h, 400_000, gradation=1.6, sign_aware=False)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever an earlier test left
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(Interrupted) as info:
            remesh(start, metric, RemeshOptions(parts=2, threads=2))
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    mesh, stats = info.value.mesh, info.value.stats
    assert stats["interrupted"] and stats["parts"] == 2
    mesh.check()
    assert _core.check_mesh(mesh.points, mesh.triangles) == []
    assert abs(areas(mesh).sum() - 6.5 * 2.5) < 1e-9
    assert start.n_triangles < mesh.n_triangles < 300_000
