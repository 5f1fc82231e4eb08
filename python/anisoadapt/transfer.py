"""Transfer of nodal fields between meshes by P1 interpolation."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

from anisoadapt.mesh import Mesh


def transfer(old: Mesh, values: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Interpolate nodal `values` (n_old, ...) of `old` at `points` (k, 2).

    P1 interpolation on a Delaunay triangulation of the old vertices, nearest vertex
    outside its hull.
    """
    values = np.asarray(values, dtype=np.float64)
    if len(values) != old.n_points:
        raise ValueError(f"values has {len(values)} rows for {old.n_points} points")
    lin = LinearNDInterpolator(old.points, values)
    out = lin(points)
    bad = ~np.isfinite(out)
    if bad.any():
        if out.ndim > 1:
            bad = bad.any(axis=tuple(range(1, out.ndim)))
        out[bad] = NearestNDInterpolator(old.points, values)(points[bad])
    return out
