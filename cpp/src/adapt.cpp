// The remeshing loop: split -> collapse -> swap -> smooth, until an iteration makes no
// topological change (smoothing alone does not count; up to convergence_fraction of the
// vertex count is tolerated) or max_iterations is reached,
// then the metric edge-length and quality histograms of the result.
// Refs: Omega_h adapt()/satisfy_lengths(); CGAL isotropic_remeshing's iteration loop.
#include <algorithm>
#include <cmath>

#include "operations.hpp"

namespace anisoadapt {
namespace {

void fill_histograms(const Mesh& mesh, const RemeshOptions& opts, RemeshStats& stats) {
  stats.length_histogram.fill(0);
  stats.quality_histogram.fill(0);
  long long in_range = 0, edges = 0;
  stats.min_length = 1e300;
  stats.max_length = 0.0;
  stats.min_quality = 1e300;
  for (auto e = mesh.tds.edges_begin(); e != mesh.tds.edges_end(); ++e) {
    VH a = e->first->vertex(ccw(e->second)), b = e->first->vertex(cw(e->second));
    if (a->info().ghost || b->info().ghost) continue;
    const double l = Mesh::edge_length(a, b);
    ++edges;
    in_range += (l >= opts.min_length_desired && l <= opts.max_length_desired);
    stats.min_length = std::min(stats.min_length, l);
    stats.max_length = std::max(stats.max_length, l);
    const int bin = std::min(kHistogramBins - 1, (int)std::floor(l / 0.25));
    ++stats.length_histogram[bin];
  }
  for (auto f = mesh.tds.faces_begin(); f != mesh.tds.faces_end(); ++f) {
    if (Mesh::is_ghost(f)) continue;
    const double q = Mesh::face_quality(f);
    stats.min_quality = std::min(stats.min_quality, q);
    ++stats.quality_histogram[std::clamp((int)std::floor(q * 10.0), 0, 9)];
  }
  stats.fraction_lengths_in_range = edges ? (double)in_range / edges : 1.0;
}

}  // namespace

MeshArrays remesh(const MeshArrays& in, const RemeshOptions& opts, RemeshStats& stats) {
  if (!(opts.min_length_desired > 0.0 && opts.min_length_desired < opts.max_length_desired))
    throw std::invalid_argument("need 0 < min_length_desired < max_length_desired");
  if (opts.max_iterations < 0 || opts.smoothing_steps < 0)
    throw std::invalid_argument("max_iterations and smoothing_steps must be >= 0");
  Mesh mesh(in);
  stats = RemeshStats{};
  for (int it = 0; it < opts.max_iterations; ++it) {
    const long long s = opts.should_split ? split_long_edges(mesh, opts) : 0;
    const long long c = opts.should_collapse ? collapse_short_edges(mesh, opts) : 0;
    const long long w = opts.should_swap ? swap_edges(mesh, opts) : 0;
    const long long m = opts.should_smooth ? smooth_vertices(mesh, opts) : 0;
    stats.splits += s;
    stats.collapses += c;
    stats.swaps += w;
    stats.smooths += m;
    stats.iterations = it + 1;
    // Done when an iteration changes (almost) nothing: a few edges can cycle between
    // split and collapse where the metric varies fast, so a tiny fraction is tolerated.
    if ((double)(s + c + w) <= opts.convergence_fraction * (double)mesh.n_real_vertices) {
      stats.converged = true;
      break;
    }
  }
  fill_histograms(mesh, opts, stats);
  return mesh.to_arrays();
}

}  // namespace anisoadapt
