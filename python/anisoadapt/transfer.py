"""P1 interpolation of nodal fields at arbitrary points, by point location in the mesh.

The C++ locator (`anisoadapt._core.Locator`, a uniform bucket grid over the triangles)
finds for each point the triangle that contains it and its barycentric coordinates; the
value there is the barycentric combination of the triangle's three nodal values. Points on
edges, and points off the boundary by rounding (within `tolerance` times the mesh's
bounding-box diagonal), are snapped to the nearest triangle. Non-convex domains and holes
are handled: the mesh's own triangles are used, never a convex triangulation of its
vertices.
"""

from __future__ import annotations

import numpy as np

from anisoadapt import _core
from anisoadapt.mesh import Mesh

__all__ = ["interpolate", "locator", "transfer"]

#: Snapping distance of the locator, relative to the mesh's bounding-box diagonal.
TOLERANCE = 1e-9
_OUTSIDE = ("nearest", "nan", "raise")


def locator(mesh: Mesh, tolerance: float = TOLERANCE) -> _core.Locator:
    """The point locator of `mesh` (build once, query many times).

    Raises ValueError if a triangle is not counter-clockwise with positive area.
    """
    return _core.Locator(mesh.points, mesh.triangles, tolerance)


def _nodal_values(mesh: Mesh, values) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 0 or len(values) != mesh.n_points:
        shape = values.shape
        raise ValueError(f"values has shape {shape}, expected ({mesh.n_points}, ...): one row per mesh point")
    return values


def interpolate(
    mesh: Mesh,
    values,
    points,
    outside: str = "nearest",
    locate: _core.Locator | None = None,
) -> np.ndarray:
    """P1 interpolant of nodal `values` of `mesh`, evaluated at `points`.

    Parameters
    ----------
    mesh : Mesh
        The mesh the values live on (counter-clockwise triangles).
    values : (n_points, ...) array_like
        One row per mesh point; trailing dimensions are interpolated componentwise.
    points : (k, 2) array_like
        Where to evaluate.
    outside : {"nearest", "nan", "raise"}
        Points farther than the locator's tolerance from every triangle take the value at
        the closest point of the mesh ("nearest", i.e. the interpolant clamped to the
        domain), NaN ("nan"), or raise ValueError ("raise").
    locate : _core.Locator, optional
        A locator of `mesh` built beforehand (see `locator`), to skip rebuilding it.

    Returns
    -------
    (k, ...) float64 array.
    """
    if outside not in _OUTSIDE:
        raise ValueError(f"outside must be one of {_OUTSIDE}, got {outside!r}")
    values = _nodal_values(mesh, values)
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points has shape {points.shape}, expected (k, 2)")
    loc = locator(mesh) if locate is None else locate
    tri, bary, _ = loc.locate(points, nearest=outside == "nearest")
    missing = tri < 0
    if missing.any() and outside == "raise":
        k = int(np.flatnonzero(missing)[0])
        raise ValueError(
            f"{int(missing.sum())} of {len(points)} points lie outside the mesh, "
            f"e.g. point {k} at {points[k].tolist()}"
        )
    tri = np.where(missing, 0, tri)
    corner_values = values[mesh.triangles[tri]]  # (k, 3, ...)
    bary = bary.reshape(bary.shape + (1,) * (values.ndim - 1))
    out = (bary * corner_values).sum(axis=1)
    if missing.any():
        out[missing] = np.nan
    return out


def transfer(old: Mesh, values: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Interpolate nodal `values` (n_old, ...) of `old` at `points` (k, 2).

    P1 interpolation in the triangle of `old` that contains each point; points outside
    `old` (beyond rounding) take the value at the nearest point of `old`.
    """
    return interpolate(old, values, points, outside="nearest")
