// Point location in a triangle mesh: for each query point, the triangle that contains
// it and its barycentric coordinates. No CGAL type appears here.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

// A uniform grid of buckets over the mesh's bounding box (about one cell per triangle);
// each bucket lists the triangles that meet the cell, dilated by the tolerance. Works on
// any triangle soup of positively oriented triangles: non-convex domains, holes, several
// components.
class PointLocator {
 public:
  // Validates the input (throws std::invalid_argument naming the problem): finite points,
  // indices in range, every triangle of positive signed area (counter-clockwise).
  // `relative_tolerance` times the bounding-box diagonal is the distance within which a
  // point outside every triangle (rounding just off an edge or the boundary) is snapped
  // to the nearest triangle.
  PointLocator(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
               double relative_tolerance);

  // For each of the n queries: triangle[i] = index of a triangle containing it (within the
  // tolerance), bary[3 i + k] its barycentric coordinates (>= 0, summing to 1; those of the
  // closest point of the triangle when snapped). Queries farther than the tolerance from
  // every triangle get -1 and NaN coordinates, unless `nearest`: then the nearest triangle
  // and the coordinates of its closest point. distance[i] is the distance to the returned
  // triangle (0 inside, NaN for -1). Queries must be finite (throws otherwise).
  void locate(const Vec2* queries, size_t n, bool nearest, int64_t* triangle, double* bary,
              double* distance) const;

  double tolerance() const { return tol_; }
  size_t n_triangles() const { return corners_.size(); }
  std::array<int64_t, 2> grid_shape() const { return {nx_, ny_}; }
  size_t bucket_entries() const { return entries_.size(); }

 private:
  struct Hit {
    int64_t triangle = -1;
    double d2 = 0.0;
    double b[3] = {0.0, 0.0, 0.0};
  };
  int64_t cell_x(double x) const;
  int64_t cell_y(double y) const;
  template <class Visit>
  void rasterize(const std::array<Vec2, 3>& p, Visit&& visit) const;
  void locate_one(Vec2 q, bool nearest, int64_t& triangle, double* bary, double& distance) const;
  bool contains(int32_t t, Vec2 q, double b[3]) const;
  void closest(int32_t t, Vec2 q, Hit& best) const;
  void scan_cell(int64_t i, int64_t j, Vec2 q, Hit& best) const;
  Hit nearest_by_rings(Vec2 q, int64_t ci, int64_t cj, Hit best) const;

  // Triangle corners in bucket order (for locality); original_[t] is the caller's index.
  std::vector<std::array<Vec2, 3>> corners_;
  std::vector<int32_t> original_;
  double x0_ = 0, y0_ = 0, h_ = 1, tol_ = 0, pad_ = 0;
  int64_t nx_ = 1, ny_ = 1;
  std::vector<int64_t> offsets_;  // bucket c holds entries_[offsets_[c] .. offsets_[c+1])
  std::vector<int32_t> entries_;
};

}  // namespace anisoadapt
