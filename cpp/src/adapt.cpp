// The remeshing loop: split -> collapse -> swap -> smooth, until an iteration makes no
// topological change (smoothing alone does not count; up to convergence_fraction of the
// vertex count is tolerated) or max_iterations is reached,
// then the metric edge-length and quality histograms of the result. A run that met the
// vertex cap (stats.capped) is never reported converged.
// Refs: Omega_h adapt()/satisfy_lengths(); CGAL isotropic_remeshing's iteration loop.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <cmath>

#include "driver.hpp"
#include "operations.hpp"

namespace anisoadapt {
namespace {

// The loop also ends when the changes, below kStallFraction of the vertex count, have
// not fallen by 10% in kStallIterations iterations.
constexpr double kStallFraction = 0.01;
constexpr int kStallIterations = 3;

// An iteration begins with Mesh::reorder (cache locality of the ball walks) once the mesh
// has kSpaceOrderMinVertices ids and kReorderGrowth times those of the last reorder (the
// first: the input, unless it is in space order already).
constexpr double kReorderGrowth = 1.5;

void fill_histograms(const Mesh& mesh, const RemeshOptions& opts, RemeshStats& stats) {
  Histograms h;
  for (auto e = mesh.tds.edges_begin(); e != mesh.tds.edges_end(); ++e) {
    VH a = e->first->vertex(ccw(e->second)), b = e->first->vertex(cw(e->second));
    if (a->info().ghost || b->info().ghost) continue;
    // the geometric formula's near-equal branch is not exactly symmetric: measure each edge
    // from its smaller id, not in the direction CGAL's edge iterator (face addresses) gives
    if (a->info().id > b->info().id) std::swap(a, b);
    h.add_length(mesh.edge_length(a, b), opts);
  }
  for (auto f = mesh.tds.faces_begin(); f != mesh.tds.faces_end(); ++f)
    if (!Mesh::is_ghost(f)) h.add_quality(Mesh::face_quality(f));
  h.write(stats);
}

template <class F>
long long timed(double& seconds, F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  const long long n = f();
  seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return n;
}

}  // namespace

// Stopped while reading the input: the valid mesh to return is the input itself.
// (With a geometry, its labels and edges, as given.)
void return_input(const MeshArrays& in, RemeshStats& stats, const OutputAllocator& allocate,
                  const Geometry* geometry, GeometryOut* geometry_out) {
  stats = RemeshStats{};
  stats.interrupted = true;
  const OutputBuffers out = allocate(in.points.size(), in.triangles.size());
  std::memcpy(out.points, in.points.data(), in.points.size() * sizeof(Vec2));
  std::memcpy(out.triangles, in.triangles.data(), in.triangles.size() * 3 * sizeof(int64_t));
  std::memcpy(out.metric, in.metric.data(), in.metric.size() * sizeof(Metric2));
  if (geometry && geometry_out) *geometry_out = unchanged_geometry(*geometry, in.triangles.size());
}

GeometryOut unchanged_geometry(const Geometry& geometry, size_t n_triangles) {
  GeometryOut out;
  out.labels = geometry.labels;
  if (out.labels.empty()) out.labels.assign(n_triangles, 0);
  for (auto e : geometry.edge_curves) {
    if (e[0] > e[1]) std::swap(e[0], e[1]);
    out.edge_curves.push_back(e);
  }
  std::sort(out.edge_curves.begin(), out.edge_curves.end());
  return out;
}

std::unique_ptr<Mesh> build_or_return_input(const MeshArrays& in, const std::function<bool()>& should_stop,
                                            const Geometry* geometry, RemeshStats& stats,
                                            const OutputAllocator& allocate, GeometryOut* geometry_out) {
  try {
    return std::make_unique<Mesh>(in, should_stop, geometry);
  } catch (const ConstructionInterrupted&) {
    return_input(in, stats, allocate, geometry, geometry_out);
    return nullptr;
  }
}

void run_loop(Mesh& mesh, const RemeshOptions& opts, RemeshStats& stats) {
  mesh.hausdorff = opts.hausdorff;
  mesh.metric_interpolation = opts.metric_interpolation;
  mesh.edge_formula = opts.edge_length;
  stats = RemeshStats{};
  // Each iteration looks only at what changed since the start of the previous one
  // (0: everything).
  long long since = 0;
  size_t sorted_ids = 0;  // by_id's size after the last reorder
  for (int it = 0; it < opts.max_iterations && !mesh.stopped; ++it) {
    if (opts.reorder && mesh.by_id.size() >= kSpaceOrderMinVertices &&
        (double)mesh.by_id.size() >= kReorderGrowth * (double)sorted_ids) {
      timed(stats.seconds_reorder, [&] {
        if (it > 0 || !mesh.in_space_order()) mesh.reorder();
        return 0LL;
      });
      sorted_ids = mesh.by_id.size();
    }
    const long long start = mesh.tick;
    const long long s = timed(stats.seconds_split, [&] { return opts.should_split && !mesh.stopped ? split_long_edges(mesh, opts, since) : 0; });
    const long long c = timed(stats.seconds_collapse, [&] { return opts.should_collapse && !mesh.stopped ? collapse_short_edges(mesh, opts, since) : 0; });
    const long long w = timed(stats.seconds_swap, [&] { return opts.should_swap && !mesh.stopped ? swap_edges(mesh, opts, since) : 0; });
    const long long m = timed(stats.seconds_smooth, [&] { return opts.should_smooth && !mesh.stopped ? smooth_vertices(mesh, opts, since, opts.min_move, opts.smoothing_steps) : 0; });
    since = start;
    stats.splits += s;
    stats.collapses += c;
    stats.swaps += w;
    stats.smooths += m;
    stats.iterations = it + 1;
    stats.history.push_back({s, c, w, m});
    // Done when an iteration changes (almost) nothing: a few edges can cycle between
    // split and collapse where the metric varies fast, so a tiny fraction is tolerated.
    const double changes = (double)(s + c + w), n = (double)mesh.n_real_vertices;
    if (changes <= opts.convergence_fraction * n) {
      stats.converged = !mesh.stopped;
      break;
    }
    // Stalled: a few hundred edges cycling between split and collapse (where the metric
    // varies fast) keep the count from falling for kStallIterations iterations.
    if (changes <= kStallFraction * n && it >= kStallIterations) {
      bool falling = false;
      for (int k = 1; k <= kStallIterations; ++k) {
        const auto& h = stats.history[it - k];
        falling |= changes < 0.9 * (double)(h[0] + h[1] + h[2]);
      }
      if (!falling) {
        stats.stalled = true;
        break;
      }
    }
  }
  if (opts.should_split && !mesh.stopped)
    stats.size_splits = timed(stats.seconds_size_split, [&] { return split_large_triangles(mesh, opts); });
  stats.interrupted = mesh.stopped;
  stats.capped = mesh.capped;
  // At the vertex cap the splits stop, so an iteration without change does not mean done
  // (in the loop or in the size splits).
  stats.converged = stats.converged && !mesh.capped;
  stats.vertex_slots = (long long)mesh.tds.vertices().capacity();
  stats.face_slots = (long long)mesh.tds.faces().capacity();
  stats.vertex_bytes = (int)sizeof(TDS::Vertex);
  stats.face_bytes = (int)sizeof(TDS::Face);
  stats.side_bytes = (long long)(mesh.by_id.capacity() * sizeof(VH) + mesh.alive.capacity() +
                                 mesh.param.capacity() * sizeof(double) +
                                 (mesh.last_change.capacity() + mesh.last_smoothed.capacity()) * sizeof(long long));
  // The change stamps are done with: freed before the output arrays are allocated (the
  // peak memory of a large call).
  std::vector<long long>().swap(mesh.last_change);
  std::vector<long long>().swap(mesh.last_smoothed);
}

void check_remesh_options(const RemeshOptions& opts) {
  if (!(opts.min_length_desired > 0.0 && opts.min_length_desired < opts.max_length_desired))
    throw std::invalid_argument("need 0 < min_length_desired < max_length_desired");
  if (opts.max_iterations < 0 || opts.smoothing_steps < 0)
    throw std::invalid_argument("max_iterations and smoothing_steps must be >= 0");
  if (!(opts.min_move >= 0.0)) throw std::invalid_argument("min_move must be >= 0");
  if (!(opts.max_size >= 0.0)) throw std::invalid_argument("max_size must be >= 0");
  if (!(opts.hausdorff >= 0.0) || !std::isfinite(opts.hausdorff))
    throw std::invalid_argument("hausdorff must be finite and >= 0");
  if (opts.threads < 0 || opts.parts < 0) throw std::invalid_argument("threads and parts must be >= 0");
}

void remesh_into(const MeshArrays& in, const RemeshOptions& opts, RemeshStats& stats,
                 const std::function<bool()>& should_stop, const OutputAllocator& allocate,
                 const Geometry* geometry, GeometryOut* geometry_out) {
  check_remesh_options(opts);
  if (const int parts = remesh_parts_count(in, opts); parts > 1) {
    remesh_parallel(in, opts, parts, stats, should_stop, allocate, geometry, geometry_out);
    return;
  }
  const std::unique_ptr<Mesh> built = build_or_return_input(in, should_stop, geometry, stats, allocate, geometry_out);
  if (!built) return;
  Mesh& mesh = *built;
  run_loop(mesh, opts, stats);
  fill_histograms(mesh, opts, stats);
  mesh.export_to(allocate, geometry_out, opts.reorder);
}

MeshArrays remesh(const MeshArrays& in, const RemeshOptions& opts, RemeshStats& stats,
                  const std::function<bool()>& should_stop) {
  MeshArrays out;
  remesh_into(in, opts, stats, should_stop, into_arrays(out));
  return out;
}

}  // namespace anisoadapt
