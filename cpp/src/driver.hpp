// Internal: the pieces of a remesh call that the serial entry (adapt.cpp) and the
// partitioned one (parallel.cpp) share.
#pragma once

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

// How many parts remesh_into cuts `in` into: options.parts, or with parts = 0 one per
// thread once the metric asks for kMinPartTriangles a part (1: the serial loop).
int remesh_parts_count(const MeshArrays& in, const RemeshOptions& opts);

// remesh_into for parts > 1 (parallel.cpp): remesh_parts_count's answer.
void remesh_parallel(const MeshArrays& in, const RemeshOptions& opts, int parts, RemeshStats& stats,
                     const std::function<bool()>& should_stop, const OutputAllocator& allocate,
                     const Geometry* geometry, GeometryOut* geometry_out);

}  // namespace anisoadapt
