// Point location by a uniform bucket grid: each triangle is rasterised, row by row of
// cells, into the cells its (tolerance-dilated) area meets, so long thin triangles fill
// only the cells along them, not their whole bounding box. A query tests the triangles
// of its cell for containment by the three orientations of the point against the edges;
// failing that (on an edge by rounding, just outside the boundary, in a hole), the
// closest point of those triangles, then of rings of cells around, gives the snap or the
// nearest triangle. About one cell per triangle: build and query are O(1) per item for
// meshes of bounded anisotropy.
#include "anisoadapt/locate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace anisoadapt {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Cells per triangle of the bucket grid (see benchmarks/nodal.py for the trade-off).
constexpr double kCellsPerTriangle = 1.0;
// Dilation of the rasterised triangles beyond the tolerance, relative to the bounding-box
// diagonal: covers the rounding of the row clipping.
constexpr double kRasterSlack = 1e-12;

double orient(Vec2 a, Vec2 b, Vec2 q) { return cross(b - a, q - a); }

}  // namespace

PointLocator::PointLocator(const std::vector<Vec2>& points,
                           const std::vector<std::array<int64_t, 3>>& triangles,
                           double relative_tolerance) {
  if (!(relative_tolerance >= 0.0) || !std::isfinite(relative_tolerance))
    throw std::invalid_argument("tolerance must be finite and >= 0, got " +
                                std::to_string(relative_tolerance));
  if (triangles.empty()) throw std::invalid_argument("mesh has no triangles");
  if (triangles.size() > (size_t)std::numeric_limits<int32_t>::max())
    throw std::invalid_argument("mesh has more than 2^31 - 1 triangles");
  const int64_t n = (int64_t)points.size();
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(points[i].x) || !std::isfinite(points[i].y))
      throw std::invalid_argument("point " + std::to_string(i) + " is not finite");
  const int32_t m = (int32_t)triangles.size();
  corners_.resize(m);
  double xmin = kInf, xmax = -kInf, ymin = kInf, ymax = -kInf;
  for (int32_t t = 0; t < m; ++t) {
    const auto& v = triangles[t];
    for (int k = 0; k < 3; ++k)
      if (v[k] < 0 || v[k] >= n) {
        std::ostringstream s;
        s << "triangle " << t << " has vertex index " << v[k] << ", expected [0, " << n - 1 << "]";
        throw std::invalid_argument(s.str());
      }
    corners_[t] = {points[v[0]], points[v[1]], points[v[2]]};
    const auto& p = corners_[t];
    const double area2 = orient(p[0], p[1], p[2]);
    if (!(area2 > 0.0)) {
      std::ostringstream s;
      s << "triangle " << t << " (" << v[0] << ", " << v[1] << ", " << v[2] << ") has signed area "
        << 0.5 * area2 << ": triangles must be counter-clockwise and non-degenerate";
      throw std::invalid_argument(s.str());
    }
    for (const Vec2& c : p) {
      xmin = std::min(xmin, c.x), xmax = std::max(xmax, c.x);
      ymin = std::min(ymin, c.y), ymax = std::max(ymax, c.y);
    }
  }
  const double w = xmax - xmin, hgt = ymax - ymin;
  const double target = kCellsPerTriangle * (double)m;
  // Square cells; the second term bounds nx and ny by `target` on very elongated boxes.
  h_ = std::max(std::sqrt(w * hgt / target), std::max(w, hgt) / target);
  x0_ = xmin, y0_ = ymin;
  nx_ = std::max<int64_t>(1, (int64_t)std::ceil(w / h_));
  ny_ = std::max<int64_t>(1, (int64_t)std::ceil(hgt / h_));
  tol_ = relative_tolerance * std::hypot(w, hgt);
  pad_ = tol_ + kRasterSlack * std::hypot(w, hgt);

  // Triangles renumbered by the cell of their centroid (a counting sort), so that those of
  // neighbouring cells are neighbours in memory; then two passes (count, fill) give the
  // buckets in compressed-row form.
  const size_t cells = (size_t)(nx_ * ny_);
  {
    std::vector<int64_t> home(m), start(cells + 1, 0);
    for (int32_t t = 0; t < m; ++t) {
      const auto& p = corners_[t];
      home[t] = cell_y((p[0].y + p[1].y + p[2].y) / 3.0) * nx_ + cell_x((p[0].x + p[1].x + p[2].x) / 3.0);
      ++start[home[t] + 1];
    }
    for (size_t c = 1; c <= cells; ++c) start[c] += start[c - 1];
    original_.resize(m);
    for (int32_t t = 0; t < m; ++t) original_[start[home[t]]++] = t;
    std::vector<std::array<Vec2, 3>> sorted(m);
    for (int32_t t = 0; t < m; ++t) sorted[t] = corners_[original_[t]];
    corners_.swap(sorted);
  }
  offsets_.assign(cells + 1, 0);
  for (int32_t t = 0; t < m; ++t) rasterize(corners_[t], [&](int64_t c) { ++offsets_[c + 1]; });
  for (size_t c = 1; c <= cells; ++c) offsets_[c] += offsets_[c - 1];
  entries_.resize((size_t)offsets_.back());
  std::vector<int64_t> cursor(offsets_.begin(), offsets_.end() - 1);
  for (int32_t t = 0; t < m; ++t)
    rasterize(corners_[t], [&](int64_t c) { entries_[cursor[c]++] = t; });
}

int64_t PointLocator::cell_x(double x) const {
  const double u = (x - x0_) / h_;
  if (!(u > 0.0)) return 0;
  if (u >= (double)nx_) return nx_ - 1;
  return std::min<int64_t>((int64_t)u, nx_ - 1);
}

int64_t PointLocator::cell_y(double y) const {
  const double u = (y - y0_) / h_;
  if (!(u > 0.0)) return 0;
  if (u >= (double)ny_) return ny_ - 1;
  return std::min<int64_t>((int64_t)u, ny_ - 1);
}

// Calls visit(cell) for each cell met by triangle t dilated by the tolerance (a superset:
// per row of cells, the x-range of the triangle clipped to the row's dilated strip).
template <class Visit>
void PointLocator::rasterize(const std::array<Vec2, 3>& p, Visit&& visit) const {
  const double ymin = std::min({p[0].y, p[1].y, p[2].y}), ymax = std::max({p[0].y, p[1].y, p[2].y});
  const double xmin = std::min({p[0].x, p[1].x, p[2].x}), xmax = std::max({p[0].x, p[1].x, p[2].x});
  const double pad = pad_;
  const int64_t j0 = cell_y(ymin - pad), j1 = cell_y(ymax + pad);
  for (int64_t j = j0; j <= j1; ++j) {
    const double lo = std::max(y0_ + (double)j * h_ - pad, ymin);
    const double hi = std::min(y0_ + (double)(j + 1) * h_ + pad, ymax);
    double a = kInf, b = -kInf;
    for (int k = 0; k < 3; ++k) {
      const Vec2 e0 = p[k], e1 = p[(k + 1) % 3];
      if (e0.y == e1.y) {
        if (e0.y >= lo && e0.y <= hi) a = std::min({a, e0.x, e1.x}), b = std::max({b, e0.x, e1.x});
        continue;
      }
      double s0 = (lo - e0.y) / (e1.y - e0.y), s1 = (hi - e0.y) / (e1.y - e0.y);
      if (s0 > s1) std::swap(s0, s1);
      s0 = std::max(s0, 0.0), s1 = std::min(s1, 1.0);
      if (s0 > s1) continue;
      const double xa = e0.x + s0 * (e1.x - e0.x), xb = e0.x + s1 * (e1.x - e0.x);
      a = std::min({a, xa, xb}), b = std::max({b, xa, xb});
    }
    if (a > b) a = xmin, b = xmax;  // rounding left the strip empty: take the whole width
    const int64_t i0 = cell_x(a - pad), i1 = cell_x(b + pad);
    for (int64_t i = i0; i <= i1; ++i) visit(j * nx_ + i);
  }
}

bool PointLocator::contains(int32_t t, Vec2 q, double b[3]) const {
  const Vec2 p0 = corners_[t][0], p1 = corners_[t][1], p2 = corners_[t][2];
  const double w0 = orient(p1, p2, q);
  if (w0 < 0.0) return false;
  const double w1 = orient(p2, p0, q);
  if (w1 < 0.0) return false;
  const double w2 = orient(p0, p1, q);
  if (w2 < 0.0) return false;
  const double s = w0 + w1 + w2;
  if (!(s > 0.0)) return false;
  b[0] = w0 / s, b[1] = w1 / s, b[2] = w2 / s;
  return true;
}

// Closest point of triangle t's boundary to q (q is outside t, or on it up to rounding).
void PointLocator::closest(int32_t t, Vec2 q, Hit& best) const {
  const auto& p = corners_[t];
  for (int k = 0; k < 3; ++k) {
    const Vec2 a = p[k], e = p[(k + 1) % 3] - a;
    const double s = std::clamp(dot(q - a, e) / dot(e, e), 0.0, 1.0);
    const Vec2 d = q - (a + s * e);
    const double d2 = dot(d, d);
    if (d2 < best.d2 || best.triangle < 0) {  // the second: distances that overflow to inf
      best.triangle = t, best.d2 = d2;
      best.b[k] = 1.0 - s, best.b[(k + 1) % 3] = s, best.b[(k + 2) % 3] = 0.0;
    }
  }
}

void PointLocator::scan_cell(int64_t i, int64_t j, Vec2 q, Hit& best) const {
  const int64_t c = j * nx_ + i;
  for (int64_t e = offsets_[c]; e < offsets_[c + 1]; ++e) closest(entries_[e], q, best);
}

// Rings of cells at Chebyshev distance r = 1, 2, ... around (ci, cj); every cell of ring
// r + 1 is at least r h from q, which bounds the search.
PointLocator::Hit PointLocator::nearest_by_rings(Vec2 q, int64_t ci, int64_t cj, Hit best) const {
  const int64_t reach = std::max({ci, nx_ - 1 - ci, cj, ny_ - 1 - cj});
  for (int64_t r = 1; r <= reach; ++r) {
    const int64_t ia = std::max<int64_t>(0, ci - r), ib = std::min<int64_t>(nx_ - 1, ci + r);
    for (int64_t j : {cj - r, cj + r})
      if (j >= 0 && j < ny_)
        for (int64_t i = ia; i <= ib; ++i) scan_cell(i, j, q, best);
    const int64_t ja = std::max<int64_t>(0, cj - r + 1), jb = std::min<int64_t>(ny_ - 1, cj + r - 1);
    for (int64_t i : {ci - r, ci + r})
      if (i >= 0 && i < nx_)
        for (int64_t j = ja; j <= jb; ++j) scan_cell(i, j, q, best);
    if (best.triangle >= 0 && std::sqrt(best.d2) <= (double)r * h_) break;
  }
  return best;
}

void PointLocator::locate_one(Vec2 q, bool nearest, int64_t& triangle, double* b,
                              double& distance) const {
  const int64_t ci = cell_x(q.x), cj = cell_y(q.y), c = cj * nx_ + ci;
  for (int64_t e = offsets_[c]; e < offsets_[c + 1]; ++e) {
    if (contains(entries_[e], q, b)) {
      triangle = original_[entries_[e]], distance = 0.0;
      return;
    }
  }
  Hit best;
  best.d2 = kInf;
  scan_cell(ci, cj, q, best);
  if (!(best.d2 <= tol_ * tol_)) {
    if (nearest) best = nearest_by_rings(q, ci, cj, best);
    else best.triangle = -1;
  }
  if (best.triangle < 0) {
    triangle = -1;
    b[0] = b[1] = b[2] = distance = kNaN;
    return;
  }
  triangle = original_[best.triangle];
  b[0] = best.b[0], b[1] = best.b[1], b[2] = best.b[2];
  distance = std::sqrt(best.d2);
}

void PointLocator::locate(const Vec2* queries, size_t n, bool nearest, int64_t* triangle,
                          double* bary, double* distance) const {
  for (size_t k = 0; k < n; ++k)
    if (!std::isfinite(queries[k].x) || !std::isfinite(queries[k].y))
      throw std::invalid_argument("query point " + std::to_string(k) + " is not finite");
  // Queries are answered in bucket order for memory locality: a counting sort by cell,
  // or a comparison sort when there are far fewer queries than cells.
  const size_t cells = offsets_.size() - 1;
  std::vector<int64_t> cell(n);
  for (size_t k = 0; k < n; ++k) cell[k] = cell_y(queries[k].y) * nx_ + cell_x(queries[k].x);
  std::vector<size_t> order(n);
  if (n < cells / 16) {
    for (size_t k = 0; k < n; ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return cell[a] < cell[b]; });
  } else {
    std::vector<size_t> start(cells + 1, 0);
    for (size_t k = 0; k < n; ++k) ++start[cell[k] + 1];
    for (size_t c = 1; c <= cells; ++c) start[c] += start[c - 1];
    for (size_t k = 0; k < n; ++k) order[start[cell[k]]++] = k;
  }
  for (size_t k : order) locate_one(queries[k], nearest, triangle[k], bary + 3 * k, distance[k]);
}

}  // namespace anisoadapt
