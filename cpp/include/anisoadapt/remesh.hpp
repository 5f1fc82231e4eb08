// Public entry points of the remeshing core. No CGAL type appears here.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "anisoadapt/curve.hpp"
#include "anisoadapt/metric.hpp"

namespace anisoadapt {

// Thrown when a mesh invariant breaks (registered as anisoadapt.MeshTopologyError).
struct MeshTopologyError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class SwapCriterion { quality = 0, error = 1 };
// How a new or moved vertex gets its metric from the vertices around it.
enum class MetricInterpolation { linear = 0, log = 1 };

// Mirrors anisoadapt.options.RemeshOptions; defaults are Omega_h's 2D ones.
struct RemeshOptions {
  double min_length_desired = 0.7071067811865476;  // 1/sqrt(2)
  double max_length_desired = 1.4142135623730951;  // sqrt(2)
  double min_quality_allowed = 0.30;
  double min_quality_smoothing = 0.50;  // smoothing for lengths keeps quality above this
  bool should_split = true;
  bool should_collapse = true;
  bool should_swap = true;
  bool should_smooth = true;
  int max_iterations = 30;
  double convergence_fraction = 1e-3;  // topological changes per vertex that count as none
  int smoothing_steps = 2;
  double min_move = 0.02;  // smallest smoothing move (metric length) worth making
  SwapCriterion swap_criterion = SwapCriterion::quality;
  MetricInterpolation metric_interpolation = MetricInterpolation::linear;
  long long max_vertices = 50000000;  // no split once reached (RemeshStats::capped)
  // After the loop, the longest side of every triangle whose size 3 rho^2 in the metric
  // (rho: radius of its smallest enclosing disc; 1 for the unit equilateral, 2 for the
  // equilateral of side sqrt 2 that the length band allows) exceeds this is split
  // (0: never).
  double max_size = 1.5;
  // sqrt((la^2 + lb^2) / 2) (mean) or (la - lb) / ln(la / lb) (geometric), la and lb the
  // edge's lengths in its end metrics; the split point halves the length measured so.
  EdgeLength edge_length = EdgeLength::mean;
  // With a geometry: a constrained edge whose chord is farther than this from its curve
  // is split (also when short), and no collapse makes such a chord (absolute length; 0:
  // off).
  double hausdorff = 0.0;
  // Partitioned remeshing (parallel.cpp): the mesh is cut into `parts` parts remeshed on
  // up to `threads` threads (0: every core of the machine); parts = 0 chooses one part per
  // thread once the metric asks for at least kMinPartTriangles triangles a part (fewer
  // parts below, one: the serial loop) unless the input is a touch-up
  // (kMinChangeFraction). The result depends on the number of parts, not on
  // the threads.
  int threads = 0;
  int parts = 0;
  // From kSpaceOrderMinVertices on, the loop keeps its mesh in a Hilbert order
  // (Mesh::reorder) and writes its result in that order; false: the id order.
  bool reorder = true;
};

// The automatic partition (parts = 0) keeps the serial loop for an input with fewer than
// this fraction of its edges outside [min_length_desired, max_length_desired] (a
// touch-up, as adapt's later remeshes: 0.1-4% there, against 92-100% when the count
// grows).
constexpr double kMinChangeFraction = 0.25;

// The automatic partition's smallest part (predicted output triangles). A partitioned
// call also takes fewer parts (down to one) when the cuts through its input would have to
// be split into more than 4 sqrt(parts * predicted triangles) frozen vertices: an input
// far coarser than its metric across an anisotropic layer (parallel.cpp).
constexpr double kMinPartTriangles = 40000.0;

constexpr int kHistogramBins = 12;

struct RemeshStats {
  long long splits = 0, collapses = 0, swaps = 0, smooths = 0;
  long long size_splits = 0;  // by split_large_triangles, after the loop (not in history)
  int iterations = 0;
  bool converged = false;  // never when capped or interrupted
  bool stalled = false;  // stopped because the (few) changes no longer fell
  // The vertex cap (max_vertices) stopped a split at some point of the call (in the loop
  // or in the size splits after it): the mesh may be coarser than the metric asks.
  bool capped = false;
  // edge lengths in the metric, bins of width 0.25 over [0, 3) (last bin: >= 2.75)
  std::array<long long, kHistogramBins> length_histogram{};
  // element qualities, bins of width 0.1 over [0, 1] (last two bins unused)
  std::array<long long, kHistogramBins> quality_histogram{};
  double min_length = 0, max_length = 0, min_quality = 0;
  double fraction_lengths_in_range = 0;
  double seconds_split = 0, seconds_collapse = 0, seconds_swap = 0, seconds_smooth = 0;
  double seconds_size_split = 0;
  double seconds_reorder = 0;  // Mesh::reorder, at the start of some iterations
  bool interrupted = false;  // should_stop returned true: the mesh is valid but unfinished
  // per iteration: splits, collapses, swaps, smooths
  std::vector<std::array<long long, 4>> history;
  // Partitioned runs (parts > 1; counts and operation seconds are summed over the parts
  // and the zone, iterations is the most any part took and history the parts' sums per
  // iteration; converged: every part and the zone converged): the wall-clock seconds of the
  // partition, of the parts, of the zone around the cuts and of the merges; the zone's
  // triangle count; the cuts between the parts (x0, y0, x1, y1: edges of the input,
  // frozen while the parts ran) and the border of the zone (frozen while it ran).
  int parts = 1;
  double seconds_partition = 0, seconds_parts = 0, seconds_zone = 0, seconds_merge = 0;
  long long zone_triangles = 0;
  std::vector<std::array<double, 4>> cut_edges, zone_edges;
  // Where the memory of the loop's mesh goes: the TDS's vertex and face slots at the end
  // (its containers never shrink: the most ever in use, ghosts included), the bytes of
  // one slot, and the bytes of the per-vertex arrays beside it (their capacity). Summed
  // over the parts and the zone of a partitioned call.
  long long vertex_slots = 0, face_slots = 0, side_bytes = 0;
  int vertex_bytes = 0, face_bytes = 0;
};

struct MeshArrays {
  std::vector<Vec2> points;
  std::vector<std::array<int64_t, 3>> triangles;
  std::vector<Metric2> metric;
};

// The geometry a mesh lives on (issue 16): curves, the constrained edges (a, b, curve)
// that lie on them (every boundary edge, and interfaces between subdomains) and a label
// per triangle. Vertices inside a curve slide along it; vertices at a curve's end or on
// two curves are corners and never move; constrained edges are never swapped; labels
// travel with the triangles. Without curves but with labels, the edges between
// differently labelled triangles are interfaces made of straight segments (derived like
// the boundary's: corners where they turn or meet). With `complete` every boundary edge
// must be listed; without (the listed-edge operations, on a window of a larger mesh) an
// unlisted boundary edge is frozen: never split, its ends corners.
struct Geometry {
  std::vector<Curve> curves;
  std::vector<std::array<int64_t, 3>> edge_curves;
  std::vector<int64_t> labels;  // one per triangle, or empty
  bool with_curves = false;
  bool complete = true;
};

// What a mesh built with a Geometry gives back beside its arrays: the label of each
// triangle and its constrained edges (a < b, curve), sorted. Without curves the curve
// index is that of the straight segment the core derived (boundary segments first).
struct GeometryOut {
  std::vector<int64_t> labels;
  std::vector<std::array<int64_t, 3>> edge_curves;
};

// Adapts the mesh so that every edge has metric length in
// [min_length_desired, max_length_desired]. Validates the input (throws
// std::invalid_argument naming the problem). `should_stop`, if given, is polled every
// few tens of milliseconds; when it returns true the loop stops at the next operation
// boundary and returns the (valid) mesh reached, with stats.interrupted set.
MeshArrays remesh(const MeshArrays& in, const RemeshOptions& opts, RemeshStats& stats,
                  const std::function<bool()>& should_stop = {});

// Where remesh_into writes its result: `allocate(n_points, n_triangles)` returns buffers
// of n_points * 2 doubles, n_triangles * 3 int64 and n_points * 3 doubles (packed
// metric), so that a caller (the Python binding) can hand out its own arrays and the
// result is written once, with no intermediate copy.
struct OutputBuffers {
  double* points;
  int64_t* triangles;
  double* metric;
};
using OutputAllocator = std::function<OutputBuffers(size_t n_points, size_t n_triangles)>;
// An allocator that resizes the vectors of `out`.
OutputAllocator into_arrays(MeshArrays& out);
// With `geometry` (and `geometry_out` for the labels and constrained edges of the result).
void remesh_into(const MeshArrays& in, const RemeshOptions& opts, RemeshStats& stats,
                 const std::function<bool()>& should_stop, const OutputAllocator& allocate,
                 const Geometry* geometry = nullptr, GeometryOut* geometry_out = nullptr);

// Splits each listed edge (pairs of vertex indices of `in`) at its metric midpoint;
// `count` is the number actually split. A split is skipped if its edge is already gone,
// if it would invert a triangle, or if a new angle would fall below
// min(min_angle_deg, the smallest angle of the triangles it replaces).
// With `geometry`, a constrained edge is split at a point of its curve (a frozen one
// never), the labels are kept and `geometry_out` filled.
MeshArrays split_edges(const MeshArrays& in, const std::vector<std::array<int64_t, 2>>& edges,
                       double min_angle_deg, long long& count, const Geometry* geometry = nullptr,
                       GeometryOut* geometry_out = nullptr);

// Merges the first vertex of each listed pair (indices of `in`) into the second, in
// order; `count` is the number done. A collapse is skipped if an end is already gone or
// they are no longer joined, if the first vertex is a corner or would leave its boundary
// segment, if the link condition fails, if a triangle would invert, or if a new angle
// would fall below min(min_angle_deg, the smallest angle of the first vertex's ball).
// Vertices keep their order (the merged ones are dropped); `kept` lists the input
// indices of the survivors, ascending.
// With `geometry`, the remesher's rules for curves: a sliding vertex goes only along its
// constrained edge, onto a vertex of the same curve, and not if the new chord would be
// farther than `hausdorff` (> 0) from the curve; corners never go.
MeshArrays collapse_edges(const MeshArrays& in, const std::vector<std::array<int64_t, 2>>& pairs,
                          double min_angle_deg, long long& count, std::vector<int64_t>& kept,
                          const Geometry* geometry = nullptr, GeometryOut* geometry_out = nullptr,
                          double hausdorff = 0.0);

// Bounds the growth of the metric along edges (anisotropic gradation, Alauzet 2010,
// "Size gradation control of anisotropic meshes"): sizes may grow by at most `beta`
// per unit of metric length, in every direction, up to a relative 1e-3 (gradation.cpp
// states the bound), unless a vertex reaches max_sweeps propagations.
std::vector<Metric2> gradate(const std::vector<Vec2>& points,
                             const std::vector<std::array<int64_t, 2>>& edges,
                             std::vector<Metric2> metric, double beta, int max_sweeps);

// Boundary classification of a triangle mesh: kind 0 interior, 1 boundary vertex that
// may slide along its straight boundary segment (direction returned), 2 corner. The
// remesher's TDS takes its corners and segments from the same classification.
void boundary_info(const std::vector<Vec2>& points,
                   const std::vector<std::array<int64_t, 3>>& triangles,
                   std::vector<int8_t>& kind, std::vector<Vec2>& direction);

// The Polisher's classification of the vertices of a mesh with a geometry (complete or
// not; checked as the remesher checks it): kind 0 free, 1 sliding along the line
// curves[line[v]], 2 fixed (corners, frozen vertices, and vertices inside a curve that is
// not a line when `slides` is null or they lack two curve neighbours), 3 sliding along
// the curve (*slides)[v].curve that is not a line. `curves` receives the curves (the
// caller's, or the derived straight segments).
void curve_kinds(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                 const Geometry& geometry, std::vector<int8_t>& kind, std::vector<int>& line,
                 std::vector<Curve>& curves, std::vector<CurveSlide>* slides = nullptr);

// Greedy independent set of `order` (vertices in priority order) in the vertex graph
// of the mesh, skipping corners.
std::vector<int64_t> independent_vertices(size_t n_points,
                                          const std::vector<std::array<int64_t, 3>>& triangles,
                                          const std::vector<int8_t>& kind,
                                          const std::vector<int64_t>& order);

// For each (vertex, candidate position) pair: true iff moving the vertex there keeps
// every triangle of its ball positively oriented (exact predicate) with all angles of at
// least min_angle_deg (or no worse than before if already below).
std::vector<uint8_t> check_moves(const std::vector<Vec2>& points,
                                 const std::vector<std::array<int64_t, 3>>& triangles,
                                 const std::vector<int64_t>& vertices,
                                 const std::vector<Vec2>& candidates, double min_angle_deg);

// Exact validity report of a triangle mesh; returns a list of problems (empty if valid).
std::vector<std::string> check_mesh(const std::vector<Vec2>& points,
                                    const std::vector<std::array<int64_t, 3>>& triangles);

}  // namespace anisoadapt
