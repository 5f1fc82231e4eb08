"""Pictures: meshes, per-triangle errors, metrics and convergence histories, as PNG.

Meshes are drawn with pyvista off-screen (the plane z = 0 seen from above with a
parallel projection, no lighting so colours are exact); histories with matplotlib's
Agg canvas. Both are optional dependencies (``pip install anisoadapt[plot]``) imported
only when a function here is called, the one exception to the package's top-level
imports, so that the rest of the package works without them.

`to_pyvista(mesh)` converts a mesh and `show(mesh)` displays it interactively; they are
functions here, not `Mesh` methods, so that the mesh stays plain data below this layer.

Every ``plot_*`` function takes the mesh (or history) and a PNG path and returns the
path. ``size=(width, height)`` in pixels; by default the width is 1200 and the height
follows the aspect ratio of the drawn box (the whole mesh or ``window``), so that a wide
domain such as the paper's [0, 6.5] x [0, 2.5] does not float in a tall empty frame.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from anisoadapt.metric import validate_metric
from anisoadapt.tensor import sym_eigen

DEFAULT_WIDTH = 1200
MAX_HEIGHT = 1200
_MARGIN = 20  # pixels around the drawn box
_BAR = 120  # pixels reserved under the box for a horizontal colour bar
_TITLE = 50  # pixels reserved above the box for a title


def _pyvista():
    # EGL renders without a display; must be set before vtk creates its first window.
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    try:
        import pyvista
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("pictures need pyvista: pip install 'anisoadapt[plot]'") from e
    return pyvista


def to_pyvista(mesh):
    """pyvista.UnstructuredGrid of triangles at z = 0, with the mesh's point and cell data.

    Fields with more than two dimensions (e.g. an (n, 2, 2) metric) are flattened to
    (n, k) rows, as VTK arrays are at most two-dimensional.
    """
    pv = _pyvista()
    points = np.column_stack([mesh.points, np.zeros(mesh.n_points)])
    m = mesh.n_triangles
    cells = np.column_stack([np.full(m, 3, dtype=np.int64), mesh.triangles]).ravel()
    celltypes = np.full(m, pv.CellType.TRIANGLE, dtype=np.uint8)
    grid = pv.UnstructuredGrid(cells, celltypes, points)
    for target, data, n in ((grid.point_data, mesh.point_data, mesh.n_points),
                            (grid.cell_data, mesh.cell_data, m)):
        for name, value in data.items():
            a = np.asarray(value)
            if a.shape[:1] != (n,):
                raise ValueError(f"field {name!r} has shape {a.shape}, expected {n} rows")
            target[name] = a.reshape(n, -1) if a.ndim > 2 else a
    return grid


# ---------------------------------------------------------------- framing
def _box(mesh, window):
    """(x0, x1, y0, y1) to draw: the mesh's bounding box or a validated window."""
    if window is None:
        lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])
    if len(window) != 4:
        raise ValueError(f"window must be (x0, x1, y0, y1), got {window!r}")
    x0, x1, y0, y1 = (float(v) for v in window)
    if not (np.isfinite([x0, x1, y0, y1]).all() and x1 > x0 and y1 > y0):
        raise ValueError(f"window needs x0 < x1 and y0 < y1, got {x0}, {x1}, {y0}, {y1}")
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    if x1 <= lo[0] or x0 >= hi[0] or y1 <= lo[1] or y0 >= hi[1]:
        raise ValueError(
            f"window {x0}, {x1}, {y0}, {y1} does not meet the mesh's bounding box "
            f"{lo[0]}, {hi[0]}, {lo[1]}, {hi[1]}"
        )
    return x0, x1, y0, y1


def _layout(box, size, bar: bool, title: bool):
    """Image size and the camera (focal point, parallel scale) that fit `box` in the frame."""
    x0, x1, y0, y1 = box
    bw, bh = x1 - x0, y1 - y0
    top = _MARGIN + (_TITLE if title else 0)
    bottom = _MARGIN + (_BAR if bar else 0)
    if size is None:
        width = DEFAULT_WIDTH
        height = int(np.ceil(bh * (width - 2 * _MARGIN) / bw)) + top + bottom
        height = min(max(height, 300), MAX_HEIGHT)
    else:
        width, height = (int(v) for v in size)
        if width < 100 or height < 100 + top + bottom - 2 * _MARGIN:
            raise ValueError(f"size {size} is too small for the picture")
    scale = min((width - 2 * _MARGIN) / bw, (height - top - bottom) / bh)  # pixels per unit
    # Centre the box in the pixels left between the title and the colour bar.
    cx = 0.5 * (x0 + x1)
    cy = 0.5 * (y0 + y1) - 0.5 * (bottom - top) / scale
    return (width, height), (cx, cy), 0.5 * height / scale, bottom / height


def _crop(mesh, grid, box):
    """The part of the grid inside `box`, triangles cut at its sides (a zoom draws only
    what it shows, and nothing spills into the margins or under the colour bar)."""
    x0, x1, y0, y1 = box
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    if x0 <= lo[0] and x1 >= hi[0] and y0 <= lo[1] and y1 >= hi[1]:
        return grid
    return grid.clip_box((x0, x1, y0, y1, -1.0, 1.0), invert=False)


def _colour_bar(pl, actor, title, size, bar_frac):
    """Horizontal bar in the band under the box: bar, labels under it, title at the bottom."""
    w, h = size
    band = bar_frac * h  # pixels
    bar = pl.add_scalar_bar(
        title="", mapper=actor.mapper, vertical=False, color="black",
        position_x=0.2, position_y=(0.40 * band) / h, width=0.6, height=(0.42 * band) / h,
        label_font_size=18, n_labels=5, fmt="%.2g", unconstrained_font_size=True,
    )
    bar.SetTextPositionToPrecedeScalarBar()  # labels under the bar
    if title:
        text = pl.add_text(title, position=(w // 2, int(0.12 * band)), font_size=12, color="black")
        text.GetTextProperty().SetJustificationToCentered()


def _render(mesh, path, *, scalars=None, log_scale=False, clim=None, cmap="viridis",
            bar_title=None, window=None, size=None, title=None, show_edges=True,
            edge_color="black", line_width=None, color="white", overlays=(), **kwargs):
    pv = _pyvista()
    box = _box(mesh, window)
    grid = to_pyvista(mesh)
    has_bar = scalars is not None
    (w, h), (cx, cy), pscale, bar_frac = _layout(box, size, has_bar, title is not None)
    if line_width is None:  # thinner edges when they are dense on screen
        line_width = 2.0 if mesh.n_triangles / (w * h) * 1e6 < 3000 else 1.0
    pl = pv.Plotter(off_screen=True, window_size=(w, h))
    try:
        pl.set_background("white")
        pl.enable_anti_aliasing("ssaa")  # supersampling: line widths count twice
        args = {"show_edges": show_edges, "edge_color": edge_color, "line_width": line_width,
                "lighting": False, "show_scalar_bar": False}
        if has_bar:
            grid.cell_data["_scalars"] = scalars
            args.update(scalars="_scalars", cmap=cmap, clim=clim, log_scale=log_scale)
        else:
            args.update(color=color)
        args.update(kwargs)
        actor = pl.add_mesh(_crop(mesh, grid, box), **args)
        if has_bar:
            _colour_bar(pl, actor, bar_title, (w, h), bar_frac)
        for poly, style in overlays:  # cut at the box too, so nothing spills into the margins
            pl.add_mesh(poly.clip_box((*box, -1.0, 1.0), invert=False), lighting=False, **style)
        if window is not None:  # frame the zoom
            x0, x1, y0, y1 = box
            corners = [[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0], [x0, y0, 0]]
            frame = pv.MultipleLines(points=corners)
            pl.add_mesh(frame, color=edge_color, line_width=line_width, lighting=False)
        if title is not None:
            pl.add_text(title, position="upper_edge", font_size=14, color="black")
        pl.enable_parallel_projection()
        cam = pl.camera
        cam.focal_point = (cx, cy, 0.0)
        cam.position = (cx, cy, 1.0)
        cam.up = (0.0, 1.0, 0.0)
        cam.parallel_scale = pscale
        cam.clipping_range = (0.5, 1.5)
        pl.screenshot(str(path))
    finally:
        pl.close()
    return Path(path)


def _cell_field(mesh, values, default: str):
    if values is None:
        if default not in mesh.cell_data:
            raise ValueError(f"the mesh has no cell_data[{default!r}]; pass the values")
        values = mesh.cell_data[default]
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (mesh.n_triangles,):
        raise ValueError(f"values have shape {values.shape}, expected ({mesh.n_triangles},)")
    if not np.isfinite(values).all():
        raise ValueError("values must be finite")
    return values


# ---------------------------------------------------------------- pictures
def plot_mesh(mesh, path, *, window=None, size=None, title=None, **kwargs):
    """The triangles with their edges, white on white (the paper's grids).

    Parameters
    ----------
    mesh : Mesh
    path : str or Path
        PNG file to write.
    window : (x0, x1, y0, y1), optional
        Draw only this box (a zoom, like the paper's Figure 6); default: the whole mesh.
    size : (width, height), optional
        Pixels; default 1200 wide, height from the box's aspect ratio.
    title : str, optional
    **kwargs
        Passed to ``pyvista.Plotter.add_mesh`` (e.g. ``color``, ``edge_color``, ``line_width``).

    Returns
    -------
    Path
    """
    return _render(mesh, path, window=window, size=size, title=title, **kwargs)


def plot_error(mesh, path, error=None, *, clim=None, log_scale=True, decades=3.0, cmap="inferno",
               window=None, size=None, title=None, show_edges=True, **kwargs):
    """Per-triangle error on a log colour scale with a colour bar (paper's Figures 2, 4, 5).

    Dark is small error, bright is large, as in the paper ("darker colors indicate small
    error"). Edges are drawn in grey so the grid stays visible.

    Parameters
    ----------
    mesh : Mesh
    path : str or Path
    error : (m,) array, optional
        Error per triangle; default ``mesh.cell_data["error"]`` (set by `adapt`).
    clim : (low, high), optional
        Colour range; give the same one to pictures meant to be compared (uniform
        against adapted). Default: the range of `error`; on a log scale at most
        `decades` decades under the largest error.
    log_scale : bool
    decades : float
        Depth of the default log colour range; errors below its bottom (zeros included)
        are drawn in the bottom colour.
    window, size, title, **kwargs
        As for `plot_mesh`.
    """
    e = _cell_field(mesh, error, "error")
    if log_scale:
        if (e < 0).any():
            raise ValueError("a log colour scale needs errors >= 0")
        if not decades > 0:
            raise ValueError(f"decades must be > 0, got {decades}")
        positive = e[e > 0]
        if clim is None:
            top = positive.max() if positive.size else 1.0
            clim = (max(positive.min() if positive.size else top, top * 10.0**-decades), top)
        if clim[0] > 0:
            e = np.maximum(e, clim[0])  # zeros have no logarithm
    elif clim is None:
        clim = (float(e.min()), float(e.max()))
    lo, hi = float(clim[0]), float(clim[1])
    if not (np.isfinite([lo, hi]).all() and hi >= lo and (lo > 0 or not log_scale)):
        raise ValueError(f"clim must be finite, low <= high (low > 0 on a log scale), got {clim}")
    if hi == lo:  # a constant field still needs a colour range
        lo, hi = (lo / 2, hi * 2) if log_scale else (lo - 1, hi + 1)
    kwargs.setdefault("edge_color", "#808080")
    return _render(mesh, path, scalars=e, log_scale=log_scale, clim=(lo, hi), cmap=cmap,
                   bar_title=kwargs.pop("bar_title", "L-inf interpolation error per triangle"),
                   window=window, size=size, title=title, show_edges=show_edges, **kwargs)


def metric_ellipses(points, metric, resolution: int = 48, scale: float = 1.0):
    """Unit ellipses {x : (x - p)^T M (x - p) = scale^2} as a pyvista.PolyData of lines.

    Parameters
    ----------
    points : (k, 2)
    metric : (k, 2, 2) or packed (k, 3)
    resolution : int
        Points per ellipse.
    scale : float
        1 draws the unit ellipse, whose radius in a direction is the edge length the
        metric prescribes there.
    """
    pv = _pyvista()
    p = np.asarray(points, dtype=np.float64)
    m = validate_metric(metric, len(p))
    lam, vec = sym_eigen(m)
    if not (lam > 0).all():
        raise ValueError("metric must be positive definite")
    t = np.linspace(0.0, 2.0 * np.pi, resolution, endpoint=False)
    circle = np.stack([np.cos(t), np.sin(t)])  # (2, r)
    # x = p + scale * V diag(lambda^-1/2) [cos t, sin t]
    xy = p[:, :, None] + scale * np.einsum("kij,kj,jr->kir", vec, lam**-0.5, circle)
    k = len(p)
    pts = np.zeros((k * resolution, 3))
    pts[:, :2] = xy.transpose(0, 2, 1).reshape(-1, 2)
    ring = np.arange(resolution)
    start = (np.arange(k) * resolution)[:, None]
    seg = np.stack([start + ring, start + np.roll(ring, -1)], axis=2).reshape(-1, 2)
    lines = np.column_stack([np.full(len(seg), 2), seg]).ravel()
    return pv.PolyData(pts, lines=lines)


def _spread(points, count: int, box) -> np.ndarray:
    """Indices of about `count` points, at most one per cell of a grid over `box`."""
    x0, x1, y0, y1 = box
    inside = np.flatnonzero((points[:, 0] >= x0) & (points[:, 0] <= x1)
                            & (points[:, 1] >= y0) & (points[:, 1] <= y1))
    if len(inside) <= count:
        return inside
    aspect = (x1 - x0) / (y1 - y0)
    ny = max(1, round(np.sqrt(count / aspect)))
    nx = max(1, round(count / ny))
    q = points[inside]
    i = np.minimum(((q[:, 0] - x0) / (x1 - x0) * nx).astype(np.int64), nx - 1)
    j = np.minimum(((q[:, 1] - y0) / (y1 - y0) * ny).astype(np.int64), ny - 1)
    _, first = np.unique(j * nx + i, return_index=True)
    return inside[np.sort(first)]


def plot_metric(mesh, path, metric=None, *, count: int = 300, scale: float = 0.4,
                window=None, size=None, title=None, ellipse_color="red", **kwargs):
    """The metric's unit ellipses at about `count` vertices, drawn over the mesh.

    Vertices are picked one per cell of a regular grid over the drawn box, so the
    ellipses cover the picture evenly however the mesh is graded.

    Parameters
    ----------
    mesh : Mesh
    path : str or Path
    metric : (n, 2, 2) or packed (n, 3), optional
        Default ``mesh.point_data["metric"]`` (set by `remesh`/`adapt`).
    count : int
        About how many ellipses.
    scale : float
        Radius factor: 1 draws the unit ellipse (radii = the prescribed edge lengths),
        the default 0.4 keeps the ellipses of neighbouring vertices apart.
    window, size, title, **kwargs
        As for `plot_mesh` (kwargs go to the mesh's ``add_mesh``).
    """
    if metric is None:
        if "metric" not in mesh.point_data:
            raise ValueError("the mesh has no point_data['metric']; pass the metric")
        metric = mesh.point_data["metric"]
    m = validate_metric(metric, mesh.n_points)
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if not scale > 0:
        raise ValueError(f"scale must be > 0, got {scale}")
    idx = _spread(mesh.points, count, _box(mesh, window))
    ellipses = metric_ellipses(mesh.points[idx], m[idx], scale=scale)
    kwargs.setdefault("edge_color", "#a0a0a0")
    overlays = [(ellipses, {"color": ellipse_color, "line_width": 3.0})]
    return _render(mesh, path, window=window, size=size, title=title, overlays=overlays, **kwargs)


def _rows(history):
    """(iterations, triangles, errors, gammas or None) from Iteration objects or dicts."""
    def get(row, key):
        return row[key] if isinstance(row, dict) else getattr(row, key)

    if len(history) == 0:
        raise ValueError("history is empty")
    try:
        it = np.array([get(r, "iteration") for r in history], dtype=np.float64)
        tri = np.array([get(r, "triangles") for r in history], dtype=np.float64)
        err = np.array([get(r, "error") for r in history], dtype=np.float64)
    except (KeyError, AttributeError) as e:
        raise ValueError(f"history rows need iteration, triangles and error: {e}") from None
    try:
        gam = np.array([get(r, "gamma") for r in history], dtype=np.float64)
    except (KeyError, AttributeError):
        gam = None
    if not (err > 0).all():
        raise ValueError("history errors must be > 0 for a log axis")
    return it, tri, err, gam


def plot_history(history, path, *, final=None, size=(1200, 900), title=None):
    """Convergence history (the paper's Figure 7): error (log axis) and triangles per iteration.

    Parameters
    ----------
    history : list of Iteration or dict, or dict of label -> such a list
        `AdaptResult.history` (rows with ``iteration``, ``triangles``, ``error`` and
        optionally ``gamma``); a dict draws several runs, one colour each. ``gamma``, the
        continuous optimum of the error for the target count, is drawn dashed.
    path : str or Path
    final : (triangles, error) or dict of label -> (triangles, error), optional
        The returned mesh after polishing (``AdaptResult.mesh.n_triangles``,
        ``AdaptResult.error``), drawn as a star one step after the last iteration.
    size : (width, height)
        Pixels (at 100 dpi).
    title : str, optional
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    runs = history if isinstance(history, dict) else {None: history}
    if not runs:
        raise ValueError("history is empty")
    if final is not None and not isinstance(final, dict):
        final = {None: final}
    if final is not None and not set(final) <= set(runs):
        raise ValueError(f"final has labels {sorted(map(str, final))}, history {sorted(map(str, runs))}")
    width, height = (int(v) for v in size)
    if width < 200 or height < 200:
        raise ValueError(f"size {size} is too small for the picture")
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    FigureCanvasAgg(fig)
    ax_err, ax_tri = fig.subplots(2, 1, sharex=True)
    for k, (label, rows) in enumerate(runs.items()):
        it, tri, err, gam = _rows(rows)
        colour = f"C{k}"
        name = "" if label is None else f"{label}: "
        ax_err.semilogy(it, err, "o-", color=colour, label=f"{name}L-inf error")
        if gam is not None:
            ax_err.semilogy(it, gam, "--", color=colour, alpha=0.7, label=f"{name}gamma(N) optimum")
        ax_tri.plot(it, tri, "o-", color=colour, label=f"{name}triangles")
        if final is not None and label in final:
            n_final, e_final = (float(v) for v in final[label])
            if not (e_final > 0 and n_final > 0):
                raise ValueError(f"final needs triangles > 0 and error > 0, got {final[label]}")
            x = it[-1] + 1
            ax_err.semilogy([x], [e_final], "*", color=colour, markersize=14,
                            label=f"{name}after polishing")
            ax_tri.plot([x], [n_final], "*", color=colour, markersize=14)
    ax_err.set_ylabel("L-inf interpolation error")
    ax_tri.set_ylabel("triangles")
    ax_tri.set_xlabel("iteration")
    for ax in (ax_err, ax_tri):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if title:
        ax_err.set_title(title)
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    return Path(path)


def show(mesh, scalars=None, show_edges=True, off_screen=None, screenshot=None, **kwargs):
    """Interactive pyvista display (notebooks included); off-screen when `screenshot` is given.

    `scalars` is a field name of the mesh's point or cell data, or an array; the rest
    goes to ``pyvista.plot``. Returns what ``pyvista``'s ``plot`` returns.
    """
    grid = to_pyvista(mesh)
    if off_screen is None:
        off_screen = screenshot is not None
    kwargs.setdefault("cpos", "xy")
    return grid.plot(scalars=scalars, show_edges=show_edges, off_screen=off_screen,
                     screenshot=screenshot, **kwargs)
