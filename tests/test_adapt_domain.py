"""adapt and remesh on a Domain (issue 16): boundary vertices stay on their curves, the
Hausdorff bound holds, labels come back, counts hold; and the polygon of a labelled mesh."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import anisoadapt as aa
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain
from anisoadapt.generators import rectangle
from anisoadapt.meshing import mesh_domain
from anisoadapt.remesh import remesh

SMOOTH = "sin(2*x + y) + 0.5*(x**2 + 2*y**2)"
LAYER = "exp(-(sqrt(x**2 + y**2) - 0.5) / 0.05) + 0.1*x"


def plate() -> Domain:
    c = [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
    return Domain.from_curves([[Line(c[i], c[(i + 1) % 4]) for i in range(4)], [Arc.circle((0.0, 0.0), 0.5)]],
                              labels=[1, 1, 1, 1, 2], subdomain_label=7)


def boundary_radii(mesh, center=(0.0, 0.0)):
    v = np.unique(mesh.boundary_edges)
    return v, np.hypot(mesh.points[v, 0] - center[0], mesh.points[v, 1] - center[1])


def max_sagitta(mesh, radius: float, center=(0.0, 0.0), on=None) -> float:
    """Largest distance of a chord's midpoint to the circle, over the boundary edges whose
    ends are on it."""
    e = mesh.boundary_edges
    r = np.hypot(*(mesh.points[e] - np.asarray(center)).transpose(2, 0, 1))
    on_circle = np.abs(r - radius).max(axis=1) <= 1e-9 * radius
    mid = mesh.points[e[on_circle]].mean(axis=1) - np.asarray(center)
    return float(np.max(radius - np.hypot(mid[:, 0], mid[:, 1]), initial=0.0))


@pytest.fixture(scope="module")
def disc_result():
    f = aa.Expression(SMOOTH)
    return aa.adapt(f, domain=Domain.disc(), elements=2000, hessian=f.hessian, iterations=8)


@pytest.fixture(scope="module")
def plate_result():
    f = aa.Expression(LAYER)
    return aa.adapt(f, domain=plate(), elements=2000, hessian=f.hessian, iterations=8)


def test_disc_boundary_on_circle(disc_result):
    for mesh in (disc_result.mesh, disc_result.unpolished):
        mesh.check()
        _, r = boundary_radii(mesh)
        assert np.abs(r - 1.0).max() <= 1e-12
        hausdorff = 0.01 * 2.0  # the default: 0.01 x the diameter
        assert max_sagitta(mesh, 1.0) <= hausdorff * (1 + 1e-9)
        # the chords cut off at most the segments the bound allows
        perimeter = 2 * np.pi
        assert 0.0 < np.pi - mesh.areas.sum() <= hausdorff * perimeter
    assert abs(disc_result.mesh.n_triangles / 2000 - 1) <= 0.03


def test_disc_labels(disc_result):
    mesh = disc_result.mesh
    assert mesh.domain is not None
    assert np.all(mesh.boundary_labels == 1)
    assert np.all(mesh.cell_labels == 1)


def test_plate_boundary_and_labels(plate_result):
    mesh = plate_result.mesh
    mesh.check()
    v, r = boundary_radii(mesh)
    hole = r < 1.0
    assert np.abs(r[hole] - 0.5).max() <= 1e-12 * 0.5
    p = mesh.points[v[~hole]]
    on_sides = np.isclose(np.abs(p[:, 0]), 2.0, rtol=0, atol=0) | np.isclose(np.abs(p[:, 1]), 1.0, rtol=0, atol=0)
    assert on_sides.all()
    for corner in ((-2, -1), (2, -1), (2, 1), (-2, 1)):
        assert np.any((mesh.points == corner).all(axis=1))
    # hole edges labelled 2, outer edges 1; every triangle the subdomain's label
    mid = mesh.points[mesh.boundary_edges].mean(axis=1)
    want = np.where(np.hypot(mid[:, 0], mid[:, 1]) < 1.0, 2, 1)
    assert np.array_equal(mesh.boundary_labels, want)
    assert np.all(mesh.cell_labels == 7)
    assert max_sagitta(mesh, 0.5) <= 0.01 * plate().diameter * (1 + 1e-9)
    assert abs(mesh.n_triangles / 2000 - 1) <= 0.03


def test_start_mesh_with_its_domain():
    """A start mesh given with the Domain it lies on is kept on it."""
    domain = Domain.disc(radius=2.0, label=5)
    start = mesh_domain(domain, elements=300)
    f = aa.Expression("x**2 + 3*y**2")
    res = aa.adapt(f, start, elements=1500, hessian=f.hessian, iterations=5, domain=domain)
    _, r = boundary_radii(res.mesh)
    assert np.abs(r - 2.0).max() <= 1e-12 * 2.0
    assert np.all(res.mesh.boundary_labels == 5)


def test_hausdorff_option_refines_the_boundary():
    """A tighter Hausdorff bound splits boundary edges that the metric finds short."""
    domain = Domain.disc()
    start = mesh_domain(domain, elements=400)
    coarse = np.tile([4.0, 0.0, 4.0], (start.n_points, 1))  # edges of length ~0.5
    for bound in (0.05, 0.002):
        out, _ = remesh(start, coarse, aa.RemeshOptions(hausdorff=bound), domain=domain)
        assert max_sagitta(out, 1.0) <= bound * (1 + 1e-9)
        _, r = boundary_radii(out)
        assert np.abs(r - 1.0).max() <= 1e-12


def test_labelled_rectangle_keeps_labels_without_domain():
    """A labelled mesh with no domain is remeshed on its own polygon: side labels and
    corners kept, boundary vertices on the sides."""
    mesh = rectangle(0.0, 2.0, 0.0, 1.0, elements=800)
    assert mesh.has_labels
    metric = np.tile([400.0, 0.0, 40.0], (mesh.n_points, 1))
    out, _ = remesh(mesh, metric)
    out.check()
    mid = out.points[out.boundary_edges].mean(axis=1)
    side = np.select([mid[:, 1] == 0.0, mid[:, 0] == 2.0, mid[:, 1] == 1.0, mid[:, 0] == 0.0], [1, 2, 3, 4], 0)
    assert np.all(side > 0)
    assert np.array_equal(out.boundary_labels, side)
    assert abs(out.areas.sum() - 2.0) <= 1e-12


def test_bad_domain_arguments():
    f = aa.Expression("x**2")
    with pytest.raises(ValueError, match="Domain"):
        aa.adapt(f, domain="disc", elements=100)
    off = mesh_domain(Domain.disc(radius=1.0), elements=200)
    with pytest.raises(ValueError, match="curve"):
        remesh(off, np.tile([100.0, 0.0, 100.0], (off.n_points, 1)), domain=Domain.disc(radius=1.5))


def test_cli_domain_file_keeps_curves_and_labels(tmp_path):
    """`adapt --domain-file plate.geo` (gmsh physical groups as labels), then `remesh` of
    its output: the hole's vertices on the circle, the labels through .msh and .mesh."""
    geo = Path(__file__).parent / "data" / "plate_hole.geo"
    out = tmp_path / "plate.msh"
    cmd = [sys.executable, "-m", "anisoadapt"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "OPENBLAS_NUM_THREADS": "1"}
    run = subprocess.run([*cmd, "adapt", "--function", LAYER, "--domain-file", geo, "--elements", "1500",
                          "--iterations", "5", "--hessian", "exact", "--no-polish", "-o", out],
                         capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr
    again = tmp_path / "again.mesh"
    run = subprocess.run([*cmd, "remesh", "--mesh-in", out, "--metric-in", out, "--mesh-out", again,
                          "--domain-file", geo], capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr
    for path in (out, again):
        mesh = aa.read_mesh(path)
        v, r = boundary_radii(mesh)
        hole = r < 1.0
        assert np.abs(r[hole] - 0.5).max() <= 1e-12 * 0.5
        mid = mesh.points[mesh.boundary_edges].mean(axis=1)
        assert np.array_equal(mesh.boundary_labels, np.where(np.hypot(mid[:, 0], mid[:, 1]) < 1.0, 2, 1))
        assert np.all(mesh.cell_labels == 10)
    bad = subprocess.run([*cmd, "adapt", "--function", "x", "--domain-file", tmp_path / "missing.geo"],
                         capture_output=True, text=True, timeout=300, env=env)
    assert bad.returncode == 2 and "missing.geo" in bad.stderr


@pytest.fixture(scope="module")
def inclusion_result():
    """square_disc.geo: the square [-2, 2]^2 (surface 1) with the inner disc of radius 1
    (surface 2) sharing the circle (curve label 4), a front across the interface."""
    pytest.importorskip("gmsh")
    domain = Domain.from_gmsh(Path(__file__).parent / "data" / "square_disc.geo")
    f = aa.Expression("tanh(8*(x - 0.3*y))")
    return domain, aa.adapt(f, domain=domain, elements=3000, hessian=f.hessian, iterations=6)


def test_interface_kept_on_its_circle_and_labelled(inclusion_result, tmp_path):
    domain, res = inclusion_result
    mesh = res.mesh
    mesh.check()
    # the interface: edges labelled 4, their vertices on the unit circle, both sides labelled
    inner = mesh.interface_edges
    assert len(inner) > 20 and np.all(mesh.interface_labels == 4)
    r = np.hypot(*mesh.points[np.unique(inner)].T)
    assert np.abs(r - 1.0).max() <= 1e-12
    c = mesh.points[mesh.triangles].mean(axis=1)
    assert np.array_equal(mesh.cell_labels, np.where(np.hypot(c[:, 0], c[:, 1]) < 1.0, 2, 1))
    # every triangle edge on the circle is an interface edge (the interface is conforming)
    e = mesh.edges
    on = (np.abs(np.hypot(*mesh.points[e].transpose(2, 0, 1)) - 1.0) <= 1e-12).all(axis=1)
    mid = mesh.points[e[on]].mean(axis=1)
    chords = e[on][1.0 - np.hypot(mid[:, 0], mid[:, 1]) <= 0.01 * domain.diameter]
    assert len(chords) == len(inner)
    assert np.all(mesh.boundary_labels == 3)
    for suffix in (".msh", ".mesh"):
        path = tmp_path / f"inclusion{suffix}"
        aa.write_mesh(mesh, path)
        back = aa.read_mesh(path)
        assert np.array_equal(back.cell_labels, mesh.cell_labels) or suffix == ".msh"
        assert np.array_equal(np.sort(back.cell_labels), np.sort(mesh.cell_labels))
        key = lambda m, e: np.sort(e, axis=1) @ np.array([m.n_points, 1])  # noqa: E731
        assert set(zip(key(back, back.interface_edges), back.interface_labels)) == \
            set(zip(key(mesh, mesh.interface_edges), mesh.interface_labels))


def test_polygon_with_holes_adapted_area_exact_labels_per_segment():
    shell = [(0, 0), (3, 0), (3, 2), (0, 2)]
    holes = [[(0.5, 0.5), (1.0, 0.5), (1.0, 1.5), (0.5, 1.5)], [(2.0, 0.5), (2.5, 1.0), (2.0, 1.5)]]
    labels = np.arange(1, 4 + 4 + 3 + 1)  # one per segment
    domain = Domain.polygon(shell, holes, labels=labels)
    f = aa.Expression("exp(-4*((x - 1.5)**2 + (y - 1)**2))")
    res = aa.adapt(f, domain=domain, elements=2500, hessian=f.hessian, iterations=6)
    mesh = res.mesh
    mesh.check()
    assert abs(mesh.areas.sum() - domain.area) <= 1e-12 * domain.area
    # each boundary edge carries the label of the segment it lies on
    ec = domain.assign_curves(mesh.points, mesh.boundary_edges)
    assert np.array_equal(mesh.boundary_labels, domain.curve_labels[ec[:, 2]])
    assert set(mesh.boundary_labels.tolist()) == set(labels.tolist())
    assert abs(mesh.n_triangles / 2500 - 1) <= 0.03


def test_shapely_polygon_adapted():
    shapely = pytest.importorskip("shapely")
    poly = shapely.Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], [[(0.2, 0.2), (0.6, 0.2), (0.4, 0.6)]])
    domain = Domain.from_shapely(poly)
    f = aa.Expression("x**2 + 3*y**2")
    res = aa.adapt(f, domain=domain, elements=1500, hessian=f.hessian, iterations=5)
    res.mesh.check()
    assert abs(res.mesh.areas.sum() - poly.area) <= 1e-12 * poly.area
    assert set(res.mesh.boundary_labels.tolist()) == {1, 2}


def test_polish_slides_disc_boundary_vertices_along_the_circle(disc_result):
    # The polisher moves the vertices inside the circle along it: they stay on it to
    # 1e-12, keep their order around it (none passes a neighbour), and some moved.
    from anisoadapt.polish import polish

    before = disc_result.unpolished
    after, _ = polish(before, aa.Expression(SMOOTH))
    assert np.array_equal(before.triangles, after.triangles)
    r0 = np.hypot(before.points[:, 0], before.points[:, 1])
    on = np.abs(r0 - 1.0) <= 1e-12
    assert on.sum() >= 50
    moved = on & (after.points != before.points).any(axis=1)
    assert moved.sum() >= 5
    r1 = np.hypot(after.points[on, 0], after.points[on, 1])
    np.testing.assert_allclose(r1, 1.0, rtol=0.0, atol=1e-12)
    a0 = np.arctan2(before.points[on, 1], before.points[on, 0])
    a1 = np.arctan2(after.points[on, 1], after.points[on, 0])
    order = np.argsort(a0)
    steps = np.angle(np.exp(1j * (np.roll(a1[order], -1) - a1[order])))
    assert (steps > 0.0).all()
    after.check()
