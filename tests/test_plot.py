"""Pictures rendered off-screen: files of the right size, with content where it should be."""

import numpy as np
import pytest

pv = pytest.importorskip("pyvista", reason="pictures need pyvista")
pytest.importorskip("matplotlib", reason="pictures need matplotlib")

from anisoadapt import plot
from anisoadapt.adapt import Iteration
from anisoadapt.generators import rectangle
from matplotlib.image import imread

SIZE = (600, 400)


@pytest.fixture(scope="module", autouse=True)
def _can_render(tmp_path_factory):
    path = tmp_path_factory.mktemp("probe") / "probe.png"
    try:
        plot.plot_mesh(rectangle(0, 1, 0, 1, 2), path, size=(200, 200))
    except Exception as e:  # noqa: BLE001 - no OpenGL here: skip, say why
        pytest.skip(f"pyvista cannot render off-screen: {e}")


def rgb(path) -> np.ndarray:
    """(h, w, 3) uint8 pixels of a PNG."""
    return np.round(imread(str(path))[..., :3] * 255).astype(np.uint8)


def assert_nontrivial(path, size, min_bytes=5_000, min_colours=3):
    assert path.exists()
    img = rgb(path)
    assert img.shape == (size[1], size[0], 3)
    assert path.stat().st_size > min_bytes
    assert len(np.unique(img.reshape(-1, 3), axis=0)) >= min_colours
    return img


def pixel(mesh, xy, size, bar, window=None):
    """Image (row, column) of the point xy, from the framing the pictures use."""
    (w, h), (cx, cy), half_height, _ = plot._layout(plot._box(mesh, window), size, bar, False)
    s = 0.5 * h / half_height
    return round(h / 2 - (xy[1] - cy) * s), round(w / 2 + (xy[0] - cx) * s)


@pytest.fixture(scope="module")
def mesh():
    return rectangle(0.0, 2.0, 0.0, 1.0, 200)


def hot(mesh, k, value=1.0, background=1e-4):
    e = np.full(mesh.n_triangles, background)
    e[k] = value
    return e


def test_to_pyvista_copies_geometry_and_data(mesh):
    metric = np.tile(np.eye(2), (mesh.n_points, 1, 1)) * 3.0
    m = mesh.replace(point_data={"metric": metric, "u": mesh.points[:, 0]},
                     cell_data={"error": np.arange(mesh.n_triangles, dtype=float)})
    g = plot.to_pyvista(m)
    assert isinstance(g, pv.UnstructuredGrid)
    assert (g.n_points, g.n_cells) == (mesh.n_points, mesh.n_triangles)
    np.testing.assert_array_equal(g.points[:, :2], mesh.points)
    assert np.all(g.points[:, 2] == 0)
    np.testing.assert_array_equal(g.cells_dict[pv.CellType.TRIANGLE], mesh.triangles)
    assert g.point_data["metric"].shape == (mesh.n_points, 4)
    np.testing.assert_array_equal(g.point_data["u"], mesh.points[:, 0])
    np.testing.assert_array_equal(g.cell_data["error"], np.arange(mesh.n_triangles))
    with pytest.raises(ValueError, match="field 'bad' has shape"):
        plot.to_pyvista(mesh.replace(cell_data={"bad": np.zeros(3)}))


def test_mesh_picture_default_size_follows_aspect(mesh, tmp_path):
    path = plot.plot_mesh(mesh, tmp_path / "mesh.png")
    # width 1200, the 2:1 box fills the 1160 pixels inside the margins
    img = assert_nontrivial(path, (1200, 20 + 580 + 20), min_bytes=10_000, min_colours=2)
    dark = img.astype(int).sum(axis=2) < 600  # edge pixels, anti-aliased
    assert 0.01 < dark.mean() < 0.3  # edges drawn, not a black blob
    # the mesh fills the frame inside the 20-pixel margins: every row and column of the box
    # crosses an edge, the margins are white
    assert dark[22:-22, 22:-22].any(axis=1).all()
    assert dark[22:-22, 22:-22].any(axis=0).all()
    assert (img[:18] == 255).all()
    assert (img[:, -18:] == 255).all()


def test_error_picture_shows_the_hot_triangle(mesh, tmp_path):
    k = 57
    centroid = mesh.points[mesh.triangles[k]].mean(axis=0)
    cold = mesh.points[mesh.triangles[k + 20]].mean(axis=0)
    flat = plot.plot_error(mesh.replace(cell_data={"error": np.full(mesh.n_triangles, 1e-3)}),
                           tmp_path / "flat.png", size=SIZE)
    spot = plot.plot_error(mesh.replace(cell_data={"error": hot(mesh, k)}), tmp_path / "hot.png",
                           size=SIZE)
    a, b = assert_nontrivial(flat, SIZE), assert_nontrivial(spot, SIZE)
    r, c = pixel(mesh, centroid, SIZE, bar=True)
    r2, c2 = pixel(mesh, cold, SIZE, bar=True)
    # inferno: the hot triangle is bright, the rest dark; uniform error: one colour
    assert np.abs(b[r, c].astype(int) - [252, 255, 164]).max() < 12
    assert int(b[r2, c2].sum()) < 100
    assert np.abs(a[r, c].astype(int) - a[r2, c2]).max() <= 2
    assert (np.abs(a.astype(int) - b) > 30).any(axis=2).mean() > 0.002


def test_error_picture_log_scale_and_shared_range(mesh, tmp_path):
    e = np.geomspace(1e-6, 1e-1, mesh.n_triangles)
    m = mesh.replace(cell_data={"error": e})
    full = rgb(plot.plot_error(m, tmp_path / "a.png", size=SIZE, decades=5))
    lin = rgb(plot.plot_error(m, tmp_path / "b.png", size=SIZE, log_scale=False))
    k = mesh.n_triangles // 2  # error 3e-4: mid-range on the log scale, bottom on a linear one
    r, c = pixel(mesh, mesh.points[mesh.triangles[k]].mean(axis=0), SIZE, bar=True)
    assert int(full[r, c].sum()) > 150
    assert int(lin[r, c].sum()) < 60
    # a common clim: the same error gets the same colour in both pictures
    half = mesh.replace(cell_data={"error": np.minimum(e, 1e-2)})
    p = rgb(plot.plot_error(half, tmp_path / "c.png", size=SIZE, clim=(1e-6, 1e-1)))
    q = rgb(plot.plot_error(m, tmp_path / "d.png", size=SIZE, clim=(1e-6, 1e-1)))
    assert np.abs(p[r, c].astype(int) - q[r, c]).max() <= 2


def test_error_picture_rejects_bad_input(mesh, tmp_path):
    with pytest.raises(ValueError, match="no cell_data"):
        plot.plot_error(mesh, tmp_path / "x.png")
    with pytest.raises(ValueError, match="values have shape"):
        plot.plot_error(mesh, tmp_path / "x.png", error=np.ones(3))
    with pytest.raises(ValueError, match="errors >= 0"):
        plot.plot_error(mesh, tmp_path / "x.png", error=-np.ones(mesh.n_triangles))
    with pytest.raises(ValueError, match="clim"):
        plot.plot_error(mesh, tmp_path / "x.png", error=np.ones(mesh.n_triangles), clim=(0, 1))
    assert not (tmp_path / "x.png").exists()


def test_zoom_magnifies_the_window(mesh, tmp_path):
    k = 57
    m = mesh.replace(cell_data={"error": hot(mesh, k)})
    cx, cy = mesh.points[mesh.triangles[k]].mean(axis=0)
    window = (cx - 0.25, cx + 0.25, cy - 0.125, cy + 0.125)  # 4x zoom, same aspect
    full = rgb(plot.plot_error(m, tmp_path / "full.png", size=SIZE))
    zoom = assert_nontrivial(plot.plot_error(m, tmp_path / "zoom.png", size=SIZE, window=window),
                             SIZE)
    top = np.array([252, 255, 164])  # the top of inferno
    bright = [(np.abs(img.astype(int) - top).max(axis=2) < 12).sum() for img in (full, zoom)]
    assert 10 < bright[1] / bright[0] < 22  # area x 16, give or take the edge lines
    # nothing drawn outside the window: the margins stay white
    assert (zoom[:15] == 255).all()
    assert (zoom[:, :15] == 255).all()
    with pytest.raises(ValueError, match="x0 < x1"):
        plot.plot_mesh(mesh, tmp_path / "z.png", window=(1, 0, 0, 1))
    with pytest.raises(ValueError, match="does not meet"):
        plot.plot_mesh(mesh, tmp_path / "z.png", window=(5, 6, 0, 1))


def test_metric_ellipses_are_unit_ellipses():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 2, 2))
    metric = a @ a.transpose(0, 2, 1) + 0.1 * np.eye(2)
    p = rng.normal(size=(5, 2))
    poly = plot.metric_ellipses(p, metric, resolution=40, scale=0.5)
    d = poly.points[:, :2].reshape(5, 40, 2) - p[:, None]
    np.testing.assert_allclose(np.einsum("kri,kij,krj->kr", d, metric, d), 0.25, rtol=1e-12)
    assert poly.n_lines == 5 * 40
    with pytest.raises(ValueError, match="metric"):
        plot.metric_ellipses(p, -metric)


def test_metric_picture_draws_ellipses(mesh, tmp_path):
    metric = np.tile(np.diag([1 / 0.1**2, 1 / 0.05**2]), (mesh.n_points, 1, 1))
    m = mesh.replace(point_data={"metric": metric})
    path = plot.plot_metric(m, tmp_path / "m.png", size=SIZE, count=40, scale=1.0)
    img = assert_nontrivial(path, SIZE)
    red = (img[..., 0] > 180) & (img[..., 1] < 120) & (img[..., 2] < 120)
    plain = rgb(plot.plot_mesh(m, tmp_path / "p.png", size=SIZE))
    assert red.mean() > 0.01
    assert not ((plain[..., 0] > 180) & (plain[..., 1] < 120)).any()
    # perimeter, so red pixels, shrink with the scale
    small = rgb(plot.plot_metric(m, tmp_path / "s.png", size=SIZE, count=40, scale=0.5))
    ratio = ((small[..., 0] > 180) & (small[..., 1] < 120) & (small[..., 2] < 120)).sum() / red.sum()
    assert 0.3 < ratio < 0.7
    with pytest.raises(ValueError, match="no point_data"):
        plot.plot_metric(mesh, tmp_path / "n.png")
    with pytest.raises(ValueError, match="metric has shape"):
        plot.plot_metric(mesh, tmp_path / "n.png", metric=np.ones((3, 3)))


def test_ellipse_sites_spread_evenly():
    rng = np.random.default_rng(0)
    dense = rng.uniform(0, 0.1, size=(5000, 2))  # a crowded corner
    sparse = rng.uniform(0, 1, size=(200, 2))
    pts = np.concatenate([dense, sparse])
    idx = plot._spread(pts, 100, (0.0, 1.0, 0.0, 1.0))
    assert 60 <= len(idx) <= 100
    assert len(np.unique(idx)) == len(idx)
    assert (idx >= 5000).mean() > 0.5  # most sites outside the crowded corner
    assert len(plot._spread(pts[:50], 100, (0.0, 1.0, 0.0, 1.0))) == 50


def test_history_picture_from_iterations_and_dicts(tmp_path):
    rows = [Iteration(i, 1000 + 50 * (-1) ** i, 520, 0.1 / (i + 1), 0.03, 0.1) for i in range(8)]
    a = plot.plot_history(rows, tmp_path / "a.png")
    assert_nontrivial(a, (1200, 900), min_bytes=20_000)
    dicts = [{"iteration": r.iteration, "triangles": r.triangles, "error": r.error} for r in rows]
    b = plot.plot_history({"f1": rows, "f2": dicts}, tmp_path / "b.png", size=(800, 600))
    img = assert_nontrivial(b, (800, 600))
    orange = (img[..., 0] > 220) & (img[..., 1] > 100) & (img[..., 1] < 160) & (img[..., 2] < 60)
    assert orange.sum() > 100  # the second run has its own colour (C1)
    # the final (polished) point as a star after the last iteration
    plain = rgb(plot.plot_history(rows, tmp_path / "p.png", size=(800, 600)))
    star = rgb(plot.plot_history(rows, tmp_path / "s.png", size=(800, 600), final=(1000, 0.005)))
    assert (np.abs(plain.astype(int) - star) > 40).any(axis=2).sum() > 200
    with pytest.raises(ValueError, match="final has labels"):
        plot.plot_history({"f1": rows}, tmp_path / "c.png", final={"f3": (1000, 0.1)})
    with pytest.raises(ValueError, match="empty"):
        plot.plot_history([], tmp_path / "c.png")
    with pytest.raises(ValueError, match="need iteration, triangles and error"):
        plot.plot_history([{"iteration": 0, "error": 1.0}], tmp_path / "c.png")
    with pytest.raises(ValueError, match="> 0 for a log axis"):
        plot.plot_history([{"iteration": 0, "triangles": 5, "error": 0.0}], tmp_path / "c.png")


def test_show_screenshot(mesh, tmp_path):
    path = tmp_path / "shot.png"
    plot.show(mesh.replace(cell_data={"error": hot(mesh, 3)}), scalars="error", screenshot=str(path),
              window_size=[500, 300])
    assert_nontrivial(path, (500, 300))


def test_the_mesh_has_no_plotting_methods(mesh):
    # pictures are anisoadapt.plot's: the mesh is plain data, below the picture layer
    assert not hasattr(mesh, "plot") and not hasattr(mesh, "to_pyvista")
