// Internal: the vertex -> triangle incidence and the move check of vertex relocation,
// shared by check_moves (relocate.cpp) and the Polisher (polish.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

// Vertex -> triangles, compressed rows: the ball of v is tri[start[v] .. start[v + 1]).
struct Incidence {
  std::vector<int64_t> start, tri;
  Incidence() = default;
  Incidence(size_t n, const std::vector<std::array<int64_t, 3>>& triangles);
};

// Throws std::invalid_argument unless every point is finite and every triangle has
// three distinct vertex indices in range.
void check_points_and_indices(const std::vector<Vec2>& points,
                              const std::vector<std::array<int64_t, 3>>& triangles);

// Smallest angle (radians) of the triangles ball[0 .. count).
double ball_min_angle(const std::vector<Vec2>& points,
                      const std::vector<std::array<int64_t, 3>>& triangles, const int64_t* ball,
                      size_t count);

// True iff moving v to p (finite) keeps every triangle of its ball (ball[0 .. count),
// old_min its smallest angle now) counter-clockwise by the exact predicate, with no angle
// below min(floor, old_min) (radians).
bool move_is_valid(const std::vector<Vec2>& points,
                   const std::vector<std::array<int64_t, 3>>& triangles, const int64_t* ball,
                   size_t count, int64_t v, Vec2 p, double floor, double old_min);

}  // namespace anisoadapt
