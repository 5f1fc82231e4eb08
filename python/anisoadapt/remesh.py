"""The Python face of the C++ remesher."""

from __future__ import annotations

import numpy as np

from anisoadapt import _core
from anisoadapt.mesh import Mesh
from anisoadapt.metric import predicted_triangles, validate_metric
from anisoadapt.tensor import pack, unpack
from anisoadapt.options import RemeshOptions


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during `remesh`: the C++ loop stopped at the next safe point (within
    about 20 ms). `mesh` is the valid, unfinished mesh reached and `stats` its report."""

    def __init__(self, mesh: Mesh, stats: dict):
        super().__init__("remesh interrupted")
        self.mesh = mesh
        self.stats = stats


def remesh(mesh: Mesh, metric: np.ndarray, options: RemeshOptions | None = None):
    """Adapt `mesh` to `metric` (split, collapse, swap, smooth until nothing changes).

    Parameters
    ----------
    mesh : Mesh
    metric : (n, 2, 2) or packed (n, 3) SPD metric at the vertices.
    options : RemeshOptions

    Raises ValueError for an invalid metric, or one that asks for more than
    4 * options.max_vertices triangles (about twice the vertex cap); `Interrupted`
    (a KeyboardInterrupt carrying the valid mesh reached so far) on Ctrl-C.

    Returns
    -------
    mesh : Mesh
        The new mesh; ``point_data["metric"]`` holds the packed (n, 3) metric carried
        by its vertices (interpolated at new vertices as options.metric_interpolation
        says: linear by default).
    stats : dict
        Operation counts (and "history": per iteration [splits, collapses, swaps,
        smooths]), seconds per operation, iterations, "converged", "stalled", "capped"
        (True when the vertex cap, options.max_vertices, stopped a split: the mesh may be
        coarser than the metric asks, and "converged" is then False), metric edge-length
        histogram (bins of 0.25 over [0, 3)), quality histogram (bins of 0.1), fraction
        of lengths in range.
    """
    options = options or RemeshOptions()
    m = validate_metric(metric, mesh.n_points)
    t = mesh.triangles
    in_range = t.size and t.min() >= 0 and t.max() < mesh.n_points  # else C++ says what is wrong
    expected = predicted_triangles(mesh, m) if in_range else 0.0
    if not expected <= 4.0 * options.max_vertices:
        raise ValueError(
            f"the metric asks for about {expected:.3g} triangles, more than the "
            f"{options.max_vertices} vertices allowed (RemeshOptions.max_vertices)"
        )
    p, t, mm, stats = _core.remesh(mesh.points, mesh.triangles, pack(m), options.to_core())
    out = Mesh(p, t, point_data={"metric": mm})
    if stats["interrupted"]:
        raise Interrupted(out, stats)
    return out, stats


__all__ = ["Interrupted", "remesh", "unpack"]
