// Bookkeeping for the measured-error polishing stage: a greedy independent set of the
// vertices to move (so each triangle has at most one moving vertex and ball errors can be
// evaluated independently), and validation of candidate moves with the exact orientation
// predicate and a minimum-angle floor (move_is_valid, shared with the Polisher of
// polish.cpp). Also the exact mesh checker.
#include <algorithm>
#include <cmath>
#include <map>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include "anisoadapt/quality.hpp"
#include "anisoadapt/remesh.hpp"
#include "boundary.hpp"
#include "relocate.hpp"

namespace anisoadapt {
namespace {

using Point = CGAL::Exact_predicates_inexact_constructions_kernel::Point_2;

CGAL::Orientation orient(Vec2 a, Vec2 b, Vec2 c) {
  return CGAL::orientation(Point(a.x, a.y), Point(b.x, b.y), Point(c.x, c.y));
}

}  // namespace

void check_points_and_indices(const std::vector<Vec2>& points,
                              const std::vector<std::array<int64_t, 3>>& triangles) {
  const size_t n = points.size();
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(points[i].x) || !std::isfinite(points[i].y))
      throw std::invalid_argument("point " + std::to_string(i) + " is not finite");
  for (size_t t = 0; t < triangles.size(); ++t) {
    const auto& tri = triangles[t];
    for (int64_t v : tri)
      if (v < 0 || v >= (int64_t)n)
        throw std::invalid_argument("triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(v) + " out of range");
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2])
      throw std::invalid_argument("triangle " + std::to_string(t) + " repeats a vertex");
  }
}

Incidence::Incidence(size_t n, const std::vector<std::array<int64_t, 3>>& triangles)
    : start(n + 1, 0) {
  for (const auto& t : triangles)
    for (int64_t v : t) ++start[v + 1];
  for (size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  tri.resize(start[n]);
  std::vector<int64_t> fill(start.begin(), start.end() - 1);
  for (size_t t = 0; t < triangles.size(); ++t)
    for (int64_t v : triangles[t]) tri[fill[v]++] = (int64_t)t;
}

double ball_min_angle(const std::vector<Vec2>& points,
                      const std::vector<std::array<int64_t, 3>>& triangles, const int64_t* ball,
                      size_t count) {
  double smallest = 1e300;
  for (size_t j = 0; j < count; ++j) {
    const auto& t = triangles[ball[j]];
    smallest = std::min(smallest, smallest_angle(points[t[0]], points[t[1]], points[t[2]]));
  }
  return smallest;
}

bool move_is_valid(const std::vector<Vec2>& points,
                   const std::vector<std::array<int64_t, 3>>& triangles, const int64_t* ball,
                   size_t count, int64_t v, Vec2 p, double floor, double old_min) {
  // An angle atan2(|u x w|, u . w) is at least t (in [0, pi)) iff (u . w, |u x w|) is at
  // least t from the x-axis: cos t |u x w| - sin t (u . w) >= 0. No atan2 per candidate.
  const double t = std::min(floor, old_min), ct = std::cos(t), st = std::sin(t);
  auto wide = [ct, st](Vec2 a, Vec2 b, Vec2 c) {
    const Vec2 u = b - a, w = c - a;
    return ct * std::fabs(cross(u, w)) - st * dot(u, w) >= 0.0;
  };
  for (size_t j = 0; j < count; ++j) {
    const auto& tri = triangles[ball[j]];
    Vec2 q[3] = {points[tri[0]], points[tri[1]], points[tri[2]]};
    for (int i = 0; i < 3; ++i)
      if (tri[i] == v) q[i] = p;
    if (orient(q[0], q[1], q[2]) != CGAL::LEFT_TURN) return false;
    if (!wide(q[0], q[1], q[2]) || !wide(q[1], q[2], q[0]) || !wide(q[2], q[0], q[1])) return false;
  }
  return true;
}

std::vector<int64_t> independent_vertices(size_t n,
                                          const std::vector<std::array<int64_t, 3>>& triangles,
                                          const std::vector<int8_t>& kind,
                                          const std::vector<int64_t>& order) {
  for (size_t t = 0; t < triangles.size(); ++t)
    for (int64_t v : triangles[t])
      if (v < 0 || v >= (int64_t)n)
        throw std::invalid_argument("triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(v) + " out of range");
  if (kind.size() != n)
    throw std::invalid_argument("kind has " + std::to_string(kind.size()) + " entries for " +
                                std::to_string(n) + " points");
  const Incidence inc(n, triangles);
  std::vector<char> blocked(n, 0);
  std::vector<int64_t> chosen;
  for (int64_t v : order) {
    if (v < 0 || v >= (int64_t)n) throw std::invalid_argument("vertex index out of range");
    if (blocked[v] || kind[v] == 2) continue;
    chosen.push_back(v);
    for (int64_t k = inc.start[v]; k < inc.start[v + 1]; ++k)
      for (int64_t u : triangles[inc.tri[k]]) blocked[u] = 1;
  }
  return chosen;
}

std::vector<uint8_t> check_moves(const std::vector<Vec2>& points,
                                 const std::vector<std::array<int64_t, 3>>& triangles,
                                 const std::vector<int64_t>& vertices,
                                 const std::vector<Vec2>& candidates, double min_angle_deg) {
  const size_t n = points.size();
  check_points_and_indices(points, triangles);
  if (vertices.size() != candidates.size())
    throw std::invalid_argument("vertices and candidates differ in length");
  const Incidence inc(n, triangles);
  const double floor = min_angle_deg * M_PI / 180.0;
  std::vector<uint8_t> ok(vertices.size(), 0);
  for (size_t k = 0; k < vertices.size(); ++k) {
    const int64_t v = vertices[k];
    if (v < 0 || v >= (int64_t)n) throw std::invalid_argument("vertex index out of range");
    const Vec2 p = candidates[k];
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    const int64_t* ball = inc.tri.data() + inc.start[v];
    const size_t count = inc.start[v + 1] - inc.start[v];
    ok[k] = move_is_valid(points, triangles, ball, count, v, p, floor,
                          ball_min_angle(points, triangles, ball, count));
  }
  return ok;
}

std::vector<std::string> check_mesh(const std::vector<Vec2>& points,
                                    const std::vector<std::array<int64_t, 3>>& triangles) {
  std::vector<std::string> problems;
  const size_t n = points.size();
  for (size_t t = 0; t < triangles.size(); ++t)
    for (int64_t v : triangles[t])
      if (v < 0 || v >= (int64_t)n)
        throw std::invalid_argument("triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(v) + " out of range");
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(points[i].x) || !std::isfinite(points[i].y)) {
      problems.push_back("point " + std::to_string(i) + " is not finite");
      return problems;
    }
  std::vector<char> used(n, 0);
  std::map<std::pair<int64_t, int64_t>, int> half;
  for (size_t t = 0; t < triangles.size(); ++t) {
    const auto& tri = triangles[t];
    for (int64_t v : tri) used[v] = 1;
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      problems.push_back("triangle " + std::to_string(t) + " repeats a vertex");
      continue;
    }
    if (orient(points[tri[0]], points[tri[1]], points[tri[2]]) != CGAL::LEFT_TURN)
      problems.push_back("triangle " + std::to_string(t) + " is not counter-clockwise");
    for (int k = 0; k < 3; ++k)
      if (++half[{tri[k], tri[(k + 1) % 3]}] > 1)
        problems.push_back("half-edge (" + std::to_string(tri[k]) + ", " +
                           std::to_string(tri[(k + 1) % 3]) + ") is used twice");
  }
  for (size_t v = 0; v < n; ++v)
    if (!used[v]) problems.push_back("point " + std::to_string(v) + " is in no triangle");
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  auto key = [&](size_t i) { return std::make_pair(points[i].x, points[i].y); };
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
  for (size_t i = 1; i < n; ++i)
    if (key(order[i]) == key(order[i - 1]))
      problems.push_back("points " + std::to_string(order[i - 1]) + " and " +
                         std::to_string(order[i]) + " coincide");
  if (!problems.empty()) return problems;
  // Overlaps (a fan winding twice, boundary edges that meet, stacked parts): the checks
  // the remesher runs on its input, on the boundary half-edges (those without a twin).
  const Boundary boundary = classify_boundary(points, triangles);
  if (boundary.non_manifold >= 0) {
    problems.push_back("point " + std::to_string(boundary.non_manifold) + " is a non-manifold boundary vertex");
    return problems;
  }
  try {
    check_no_overlap(points, triangles, boundary.next);
  } catch (const std::invalid_argument& e) {
    problems.push_back(e.what());
  }
  return problems;
}

}  // namespace anisoadapt
