// Meshing a planar straight-line graph: CGAL's constrained Delaunay triangulation refined
// by Delaunay_mesher_2 (Ruppert/Shewchuk refinement), the regions of its faces given by
// the sides of the input segments. No CGAL type appears here.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

struct TriangulateOptions {
  // Upper bound on the longest edge of every triangle; 0: no size bound (shape only).
  double size = 0.0;
  // Upper bound on the circumradius-to-shortest-edge ratio as CGAL's B = sin^2 of the
  // smallest angle: 0.125 is 20.7 degrees, the largest bound for which refinement ends.
  double aspect_bound = 0.125;
  // Stop refining when the triangulation has this many vertices (0: no limit).
  int64_t max_points = 0;
};

struct Triangulation {
  std::vector<Vec2> points;  // the input points first, in order, then the Steiner points
  std::vector<std::array<int64_t, 3>> triangles;  // counter-clockwise, faces of a region >= 0
  std::vector<int64_t> regions;                   // the region of each triangle
  // The pieces of the input segments after refinement, each oriented as its segment
  // (a to b), in the order of the segments and along each one; and which segment it is.
  std::vector<std::array<int64_t, 2>> edges;
  std::vector<int64_t> edge_segment;
  bool complete = true;  // false if max_points stopped the refinement
};

// Triangulates `points` with the `segments` (index pairs) as constrained edges and refines
// the triangulation to `options`. `segment_regions[s]` = {left, right}: the regions on the
// left and on the right of segment s from a to b, -1 for outside; the faces of a
// connected part (not crossing a segment) take the region its segments give it. Empty:
// the regions are given by nesting parity (crossing a segment toggles inside/outside,
// starting outside; inside is region 0). Outside faces are neither refined nor returned.
// `interior` points (optional: a lattice that seeds the refinement) are inserted, before
// refining, where they fall strictly inside a region (the others are dropped); they must
// not lie on a segment. Throws std::invalid_argument naming the problem: non-finite or coincident points,
// indices out of range, repeated or degenerate segments, segments that cross or pass
// through a point, and regions that disagree (an open loop, a loop oriented the wrong way).
Triangulation triangulate(const std::vector<Vec2>& points,
                          const std::vector<std::array<int64_t, 2>>& segments,
                          const std::vector<std::array<int64_t, 2>>& segment_regions,
                          const TriangulateOptions& options, const std::vector<Vec2>& interior = {});

}  // namespace anisoadapt
