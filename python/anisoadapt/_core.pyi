"""Type stubs of the C++ core (cpp/bindings/module.cpp)."""

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

class MeshTopologyError(RuntimeError): ...

class SwapCriterion:
    quality: SwapCriterion
    error: SwapCriterion

class MetricInterpolation:
    linear: MetricInterpolation
    log: MetricInterpolation

class EdgeLength:
    mean: EdgeLength
    geometric: EdgeLength

class RemeshOptions:
    min_length_desired: float
    max_length_desired: float
    min_quality_allowed: float
    min_quality_smoothing: float
    should_split: bool
    should_collapse: bool
    should_swap: bool
    should_smooth: bool
    max_iterations: int
    convergence_fraction: float
    smoothing_steps: int
    min_move: float
    swap_criterion: SwapCriterion
    metric_interpolation: MetricInterpolation
    max_vertices: int
    max_size: float
    edge_length: EdgeLength
    def __init__(self) -> None: ...

def remesh(points: F64, triangles: I64, metric: F64, options: RemeshOptions) -> tuple[F64, I64, F64, dict]:
    """-> (points, triangles, metric, stats); stats: splits, collapses, swaps, smooths,
    size_splits, iterations, converged, stalled, capped (the vertex cap stopped a split;
    converged is then False), length_histogram, quality_histogram, min_length, max_length,
    min_quality, fraction_lengths_in_range, seconds, interrupted, history."""
def split_edges(points: F64, triangles: I64, metric: F64, edges: I64, min_angle_deg: float = 0.0) -> tuple[F64, I64, F64, int]: ...
def collapse_edges(points: F64, triangles: I64, metric: F64, pairs: I64, min_angle_deg: float = 0.0) -> tuple[F64, I64, F64, int, I64]: ...
def gradate(points: F64, edges: I64, metric: F64, beta: float, max_sweeps: int = 100) -> F64: ...
def boundary_info(points: F64, triangles: I64) -> tuple[NDArray[np.int8], F64]: ...
def independent_vertices(n_points: int, triangles: I64, kind: NDArray[np.int8], order: I64) -> I64: ...
def check_moves(points: F64, triangles: I64, vertices: I64, candidates: F64, min_angle_deg: float) -> NDArray[np.bool_]: ...
def text_rows(reals: F64, integers: I64) -> bytes: ...
def check_mesh(points: F64, triangles: I64) -> list[str]: ...
def metric_map(metric: F64, op: str) -> F64: ...
def metric_intersect(a: F64, b: F64) -> F64: ...
def element_measures(corners: F64, metric: F64) -> tuple[F64, F64]: ...
def recover_hessian_quadratic(points: F64, triangles: I64, values: F64) -> F64:
    """(n, 2) points, (m, 3) triangles, (n,) values -> (n, 2, 2) symmetric Hessians."""

class Locator:
    """Point location in a triangle mesh (bucket grid); see anisoadapt.transfer."""

    tolerance: float
    n_triangles: int
    grid_shape: tuple[int, int]
    bucket_entries: int
    def __init__(self, points: F64, triangles: I64, tolerance: float = 1e-9) -> None: ...
    def locate(self, queries: F64, nearest: bool = False) -> tuple[I64, F64, F64]: ...

class Polisher:
    """The pass loop of measured-error polishing (see anisoadapt.polish.polish)."""

    points: F64
    vertex_values: F64
    errors: F64
    steps: F64
    candidate_vertices: I64
    moves: int
    passes: int
    pending: bool
    stop_reason: str
    def __init__(self, points: F64, triangles: I64, vertex_values: F64, errors: F64, shapes: F64,
                 nodes: F64, fit: F64 | None = None, active: NDArray[np.bool_] | None = None, *,
                 min_angle: float = 1.0, fraction: float = 0.3, tail: float = 0.8, directions: int = 8,
                 iterations: int = 200, patience: int = 15, norm: float = ...,
                 weights: F64 | None = None) -> None: ...
    def propose(self, theta_offset: float) -> tuple[F64, F64]: ...
    def accept(self, values: F64) -> int: ...

def triangulate(points: F64, segments: I64, size: float = 0.0, *, segment_regions: I64 | None = None,
                aspect_bound: float = 0.125, max_points: int = 0) -> tuple[F64, I64, I64, I64, I64, bool]:
    """(n, 2) points, (k, 2) segments -> (points, triangles CCW, regions (m,), edges (k', 2),
    edge_segment (k',), complete): CGAL's constrained Delaunay mesher; see anisoadapt.meshing."""
