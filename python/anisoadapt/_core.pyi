"""Type stubs of the C++ core (cpp/bindings/module.cpp)."""

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
#: A curve across the binding: (kind, data); kind 0 line [ax, ay, bx, by] (t in [0, 1]),
#: 1 circular arc [cx, cy, r, t0, t1] (t between t0 and t1), 2 cubic Hermite spline
#: [K, s_0..s_K, x_0, y_0, .., x_K, y_K, dx_0, dy_0, .., dx_K, dy_K] (t in [s_0, s_K]).
CurveData = tuple[int, ArrayLike]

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
    hausdorff: float
    threads: int  # 0: every core
    parts: int  # 0: automatic (one per thread from 40000 triangles a part), 1: serial
    reorder: bool  # keep large meshes in a Hilbert order (Mesh::reorder)
    def __init__(self) -> None: ...

def remesh(points: F64, triangles: I64, metric: F64, options: RemeshOptions,
           curves: Sequence[CurveData] | None = None, edge_curves: I64 | None = None,
           triangle_labels: I64 | None = None) -> tuple:
    """-> (points, triangles, metric, stats) without a geometry (bit for bit today's), or
    -> (points, triangles, metric, stats, triangle_labels (m,) int64, edge_curves (k, 3) int64)
    with `curves` + `edge_curves` and/or `triangle_labels`.

    stats: splits, collapses, swaps, smooths, size_splits, iterations, converged, stalled,
    capped (the vertex cap stopped a split; converged is then False), length_histogram,
    quality_histogram, min_length, max_length, min_quality, fraction_lengths_in_range,
    seconds (per operation, and "reorder"), interrupted, history. From 32768 vertices on
    the output is in a Hilbert order of its vertices, the triangles by their first vertex.

    edge_curves rows (a, b, curve): every boundary edge exactly once, and every interface
    edge (between triangles of different labels, or any interior edge to keep on a curve).
    Every vertex of a listed edge must lie within 1e-6 x its curve's size + 1e-9 x the
    mesh's of the curve (ValueError naming vertex, curve and distance) and is snapped onto
    it (ValueError if that turns a triangle). Vertices inside a curve slide along it; curve
    ends, vertices on two curves or on other than two listed edges are corners and never
    move; listed edges are never swapped, their split points lie on the curve; labels go
    with the triangles. options.hausdorff > 0: listed edges whose chord is farther than that
    from the curve are split (also when short) and no collapse makes such a chord.
    With `triangle_labels` and no curves, the edges between different labels are kept as
    straight interfaces and the returned edge_curves number the straight segments the core
    derived (boundary segments first). Returned edge_curves rows are (a < b, curve), sorted."""
class PartInput:
    """A part cut out by Partition (own vertex numbering, curves, constrained edges, labels,
    vertex cap); pickles, and is checked again when unpickled."""
    n_points: int
    n_triangles: int
class PartResult:
    """What remesh_part gives; pickles; Partition.set_result checks it against its part."""
    n_points: int
    n_triangles: int
    stats: dict
def remesh_part(part: PartInput, options: RemeshOptions) -> PartResult:
    """The part remeshed by the serial loop, its cut edges frozen; consumes its arrays."""
class Partition:
    """A partitioned remesh step by step (remesh's arguments): cut(parts); for k in
    range(pending): set_result(k, remesh_part(input(k), options)); merge(); the same after
    cut_zone(); finish(). With P parts: remesh's result with options.parts = P, bit for bit."""
    def __init__(self, points: F64, triangles: I64, metric: F64, options: RemeshOptions,
                 curves: Sequence[CurveData] | None = None, edge_curves: I64 | None = None,
                 triangle_labels: I64 | None = None) -> None: ...
    def cut(self, parts: int) -> bool: ...
    def cut_zone(self) -> bool: ...
    @property
    def pending(self) -> int: ...
    def weight(self, k: int) -> float: ...
    def input(self, k: int) -> PartInput: ...
    def release_input(self, k: int) -> None: ...
    def set_result(self, k: int, result: PartResult) -> None: ...
    def merge(self) -> None: ...
    def finish(self, threads: int = 1, with_geometry: bool = False) -> tuple: ...
def split_edges(points: F64, triangles: I64, metric: F64, edges: I64, min_angle_deg: float = 0.0, *,
                curves: Sequence[CurveData] | None = None, edge_curves: I64 | None = None,
                triangle_labels: I64 | None = None) -> tuple:
    """-> (points, triangles, metric, count), or with a geometry (as `remesh`'s, except that
    edge_curves need not list every boundary edge: an unlisted boundary edge is frozen, never
    split, its ends fixed) -> (points, triangles, metric, count, triangle_labels, edge_curves);
    a listed edge is split at a point of its curve."""
def collapse_edges(points: F64, triangles: I64, metric: F64, pairs: I64, min_angle_deg: float = 0.0, *,
                   curves: Sequence[CurveData] | None = None, edge_curves: I64 | None = None,
                   triangle_labels: I64 | None = None, hausdorff: float = 0.0) -> tuple:
    """-> (points, triangles, metric, count, kept), or with a geometry (as `split_edges`')
    -> (points, triangles, metric, count, kept, triangle_labels, edge_curves): a vertex inside a
    curve goes only along its listed edge onto a vertex of the same curve, never if the new
    chord would be farther than `hausdorff` (> 0) from the curve; corners never go."""
def curve_evaluate(kind: int, data: ArrayLike, t: ArrayLike) -> F64:
    """P(t) of the curve (kind, data) -> (n, 2)."""
def curve_project(kind: int, data: ArrayLike, points: F64) -> tuple[F64, F64, F64]:
    """Closest point of the whole curve to each of points (n, 2) -> (projected (n, 2), t (n,),
    distance (n,))."""
def gradate(points: F64, edges: I64, metric: F64, beta: float, max_sweeps: int = 100) -> F64: ...
def boundary_info(points: F64, triangles: I64) -> tuple[NDArray[np.int8], F64]: ...
def independent_vertices(n_points: int, triangles: I64, kind: NDArray[np.int8], order: I64) -> I64: ...
def check_moves(points: F64, triangles: I64, vertices: I64, candidates: F64, min_angle_deg: float) -> NDArray[np.bool_]: ...
def text_rows(reals: F64, integers: I64) -> bytes: ...
def check_mesh(points: F64, triangles: I64) -> list[str]: ...
def metric_map(metric: F64, op: str) -> F64: ...
def metric_intersect(a: F64, b: F64) -> F64: ...
def element_measures(corners: F64, metric: F64) -> tuple[F64, F64]: ...
def recover_hessian_quadratic(points: F64, triangles: I64, values: F64, threads: int = 1) -> F64:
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
    """The pass loop of measured-error polishing (see anisoadapt.polish.polish).

    With `curves` + `edge_curves` (as `remesh`'s, but edge_curves need not list every boundary
    edge: an unlisted one's vertices stay) and/or `triangle_labels`: a vertex inside a line
    curve (boundary or interface) slides along the line, one inside an arc or spline along the
    curve between its two curve neighbours (no chord to them farther than `hausdorff` > 0 from
    the curve); corners stay. The triangles (and labels) never change. `threads`: the threads
    of each pass (candidates, estimates, queries); the result does not depend on them."""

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
                 weights: F64 | None = None, gradient: F64 | None = None,
                 curves: Sequence[CurveData] | None = None,
                 edge_curves: I64 | None = None, triangle_labels: I64 | None = None,
                 hausdorff: float = 0.0, threads: int = 1) -> None: ...
    def propose(self, theta_offset: float) -> tuple[F64, F64]: ...
    def accept(self, values: F64) -> int: ...

def triangulate(points: F64, segments: I64, size: float = 0.0, *, segment_regions: I64 | None = None,
                aspect_bound: float = 0.125, max_points: int = 0) -> tuple[F64, I64, I64, I64, I64, bool]:
    """(n, 2) points, (k, 2) segments -> (points, triangles CCW, regions (m,), edges (k', 2),
    edge_segment (k',), complete): CGAL's constrained Delaunay mesher; see anisoadapt.meshing."""
