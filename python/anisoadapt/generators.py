"""Structured meshes of a rectangle: the start meshes of `adapt` and the tests' meshes.

`rectangle` picks the cell counts for about a given number of triangles; `grid` (right
triangles) and `rows` (rows of triangles, equilateral when the rows have the right
height) build the mesh from the counts. Their boundary edges are labelled by side
(`SIDES`: 1 bottom, 2 right, 3 top, 4 left, oriented counter-clockwise); the triangles
are unlabelled (0).
"""

from __future__ import annotations

import numpy as np

from anisoadapt.mesh import Mesh

__all__ = ["MAX_ELEMENTS", "SIDES", "grid", "rectangle", "rows"]

#: Edge labels of the sides of the generators' rectangles.
SIDES = {"bottom": 1, "right": 2, "top": 3, "left": 4}

#: Largest `elements` that `rectangle` accepts: beyond it the arrays on the way need
#: more memory than a workstation has.
MAX_ELEMENTS = 100_000_000


def rectangle(x0: float, x1: float, y0: float, y1: float, elements: int = 1000,
              cells: str = "right") -> Mesh:
    """Uniform structured mesh of [x0, x1] x [y0, y1] with about `elements` triangles.

    cells="right": square-ish cells (nx/ny close to the aspect ratio), each split into two
    right triangles by one diagonal (`grid`). cells="equilateral": rows of triangles with
    their bases along x, every other row shifted by half a base, the rows stretched to
    fit the height (`rows`); half triangles close the rows at x0 and x1.
    """
    if not (np.isfinite([x0, x1, y0, y1]).all() and x1 > x0 and y1 > y0):
        raise ValueError(f"rectangle needs x0 < x1 and y0 < y1, got {x0}, {x1}, {y0}, {y1}")
    if not elements >= 2:
        raise ValueError(f"elements must be >= 2, got {elements}")
    if not elements <= MAX_ELEMENTS:
        raise ValueError(f"elements must be <= {MAX_ELEMENTS} (memory), got {elements}")
    if cells not in ("right", "equilateral"):
        raise ValueError(f"cells must be 'right' or 'equilateral', got {cells!r}")
    if cells == "equilateral":
        base = np.sqrt(4.0 * (x1 - x0) * (y1 - y0) / (np.sqrt(3.0) * elements))
        ny = max(1, int(round((y1 - y0) / (0.5 * np.sqrt(3.0) * base))))
        nx = max(1, int(round((elements / ny - 1.0) / 2.0)))
        return rows(x0, x1, y0, y1, nx, ny)
    aspect = (x1 - x0) / (y1 - y0)
    ny = max(1, int(round(np.sqrt(elements / (2.0 * aspect)))))
    nx = max(1, int(round(elements / (2.0 * ny))))
    return grid(x0, x1, y0, y1, nx, ny)


def rows(x0: float, x1: float, y0: float, y1: float, nx: int, ny: int) -> Mesh:
    """ny rows of triangles, nx bases along x per row: even rows of points at the nx + 1
    base ends, odd rows at the nx base midpoints plus x0 and x1 (every other row shifted
    by half a base); ny (2 nx + 1) triangles, equilateral when the row height is
    sqrt(3)/2 of the base."""
    if nx < 1 or ny < 1:
        raise ValueError(f"rows needs nx, ny >= 1, got {nx}, {ny}")
    hx = (x1 - x0) / nx
    even = x0 + hx * np.arange(nx + 1)
    odd = np.r_[x0, x0 + hx * (np.arange(nx) + 0.5), x1]
    even[-1] = odd[-1] = x1
    ys = y0 + (y1 - y0) * np.arange(ny + 1) / ny
    ys[-1] = y1
    xs = [even if j % 2 == 0 else odd for j in range(ny + 1)]
    first = np.cumsum([0] + [len(x) for x in xs])
    points = np.column_stack([np.concatenate(xs), np.repeat(ys, [len(x) for x in xs])])
    i, k = np.arange(nx), np.arange(nx + 1)
    strips = []
    for j in range(ny):
        lo, hi = first[j], first[j + 1]
        if j % 2 == 0:  # even row below (a: nx + 1 points), odd above (b: nx + 2)
            up = np.column_stack([lo + i, lo + i + 1, hi + i + 1])
            down = np.column_stack([lo + k, hi + k + 1, hi + k])
        else:  # odd row below (b), even above (a)
            up = np.column_stack([lo + k, lo + k + 1, hi + k])
            down = np.column_stack([lo + i + 1, hi + i + 1, hi + i])
        strips += [up, down]
    last = first[1:] - 1  # each row's last point, at x1
    bottom = np.arange(first[0], first[1])
    top = np.arange(first[ny], first[ny + 1])[::-1]
    return _labelled(points, np.concatenate(strips), bottom, last, top, first[:-1][::-1])


def grid(x0: float, x1: float, y0: float, y1: float, nx: int, ny: int) -> Mesh:
    """Structured mesh of nx x ny cells, each split by its (0,0)-(1,1) diagonal."""
    if nx < 1 or ny < 1:
        raise ValueError(f"grid needs nx, ny >= 1, got {nx}, {ny}")
    x = np.linspace(x0, x1, nx + 1)
    y = np.linspace(y0, y1, ny + 1)
    x[0], x[-1], y[0], y[-1] = x0, x1, y0, y1
    X, Y = np.meshgrid(x, y)
    points = np.column_stack([X.ravel(), Y.ravel()])
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v00 = (j * (nx + 1) + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + nx + 1, v00 + nx + 2
    tris = np.concatenate([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])])
    row = np.arange(ny + 1) * (nx + 1)
    return _labelled(points, tris, np.arange(nx + 1), row + nx, row[-1] + np.arange(nx, -1, -1), row[::-1])


def _labelled(points, triangles, bottom, right, top, left) -> Mesh:
    """Mesh with its boundary edges labelled by side; each side is its chain of vertex
    indices, counter-clockwise (bottom from x0, right from y0, top from x1, left from y1)."""
    chains = [bottom, right, top, left]
    edges = np.concatenate([np.column_stack([c[:-1], c[1:]]) for c in chains])
    labels = np.repeat([SIDES["bottom"], SIDES["right"], SIDES["top"], SIDES["left"]], [len(c) - 1 for c in chains])
    return Mesh(points, triangles, labelled_edges=edges, edge_labels=labels)
