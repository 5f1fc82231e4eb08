// Internal: the one boundary classification of a triangle mesh (boundary.cpp) and the
// overlap checks that run on its boundary half-edges.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

struct Boundary {
  std::vector<int64_t> next;     // by vertex: head of its boundary half-edge, -1 if none
  std::vector<int8_t> kind;      // 0 interior, 1 slides along a straight segment, 2 corner
  std::vector<Vec2> direction;   // unit direction of a sliding vertex's segment, else 0
  int64_t non_manifold = -1;     // smallest vertex starting two boundary half-edges, if any
};

// For triangles with indices in range and three distinct vertices each (callers check);
// `poll(v)`, if given, is called once per vertex (Ctrl-C during a large construction).
Boundary classify_boundary(const std::vector<Vec2>& points,
                           const std::vector<std::array<int64_t, 3>>& triangles,
                           const std::function<void(int64_t)>& poll = {});

// The same from the boundary half-edges (tail, head), in increasing order of (tail, head)
// (which of two half-edges leaving a vertex is kept in `next` follows that order).
Boundary classify_boundary_edges(const std::vector<Vec2>& points,
                                 const std::vector<std::pair<int64_t, int64_t>>& half);

// Both overlap checks of a mesh that passed the topology checks (`next` from
// classify_boundary, with no non-manifold vertex); throw std::invalid_argument naming
// the problem.
void check_no_overlap(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                      const std::vector<int64_t>& next);

}  // namespace anisoadapt
