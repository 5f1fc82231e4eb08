// Internal: the pieces of a remesh call that the serial entry (adapt.cpp) and the
// partitioned one (parallel.cpp) share.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>

#include "tds.hpp"

namespace anisoadapt {

// Throws std::invalid_argument for options out of range.
void check_remesh_options(const RemeshOptions& opts);

// The remeshing loop on a built mesh (split, collapse, swap, smooth until nothing
// changes, then the size splits); fills `stats` except the histograms. Frees the change
// stamps at the end.
void run_loop(Mesh& mesh, const RemeshOptions& opts, RemeshStats& stats);

// Stopped while reading the input: writes the input itself as the result.
void return_input(const MeshArrays& in, RemeshStats& stats, const OutputAllocator& allocate,
                  const Geometry* geometry, GeometryOut* geometry_out);

// The mesh of `in` (checked), or null when should_stop stopped its construction: then the
// input has been written as the result (return_input).
std::unique_ptr<Mesh> build_or_return_input(const MeshArrays& in, const std::function<bool()>& should_stop,
                                            const Geometry* geometry, RemeshStats& stats,
                                            const OutputAllocator& allocate, GeometryOut* geometry_out);

// remesh's stats histograms, accumulated an edge length and a triangle quality at a time
// (the serial loop's on its TDS, the partitioned call's on its arrays, a thread per range).
struct Histograms {
  std::array<long long, kHistogramBins> lengths{}, qualities{};
  long long edges = 0, in_range = 0;
  double min_length = 1e300, max_length = 0.0, min_quality = 1e300;
  void add_length(double l, const RemeshOptions& opts) {
    ++edges;
    in_range += (l >= opts.min_length_desired && l <= opts.max_length_desired);
    min_length = std::min(min_length, l);
    max_length = std::max(max_length, l);
    ++lengths[std::min(kHistogramBins - 1, (int)std::floor(l / 0.25))];
  }
  void add_quality(double q) {
    min_quality = std::min(min_quality, q);
    ++qualities[std::clamp((int)std::floor(q * 10.0), 0, 9)];
  }
  void add(const Histograms& o) {
    for (int b = 0; b < kHistogramBins; ++b) lengths[b] += o.lengths[b], qualities[b] += o.qualities[b];
    edges += o.edges, in_range += o.in_range;
    min_length = std::min(min_length, o.min_length);
    max_length = std::max(max_length, o.max_length);
    min_quality = std::min(min_quality, o.min_quality);
  }
  void write(RemeshStats& stats) const {
    stats.length_histogram = lengths;
    stats.quality_histogram = qualities;
    stats.min_length = min_length, stats.max_length = max_length, stats.min_quality = min_quality;
    stats.fraction_lengths_in_range = edges ? (double)in_range / edges : 1.0;
  }
};

// The labels (0 if none) and constrained edges (a < b, curve; sorted) of an input left as
// it was: what a call stopped before it began returns.
GeometryOut unchanged_geometry(const Geometry& geometry, size_t n_triangles);

// How many parts remesh_into cuts `in` into: options.parts, or with parts = 0 one per
// thread once the metric asks for kMinPartTriangles a part (1: the serial loop).
int remesh_parts_count(const MeshArrays& in, const RemeshOptions& opts);

// remesh_into for parts > 1 (parallel.cpp): remesh_parts_count's answer.
void remesh_parallel(const MeshArrays& in, const RemeshOptions& opts, int parts, RemeshStats& stats,
                     const std::function<bool()>& should_stop, const OutputAllocator& allocate,
                     const Geometry* geometry, GeometryOut* geometry_out);

}  // namespace anisoadapt
