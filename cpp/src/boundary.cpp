// The boundary of a triangle mesh, classified once (classify_boundary) for everything
// that needs it: the remesher's TDS (mesh.cpp: ghost loops, corners, segments), the mesh
// checker (relocate.cpp), the Polisher and Python (_core.boundary_info: Mesh.boundary_kind,
// the metric's boundary tangents). Boundary half-edges are those without a twin; a corner
// is a boundary vertex where the boundary turns (boundary_turns, exact up to a relative
// 1e-10) or that is not a simple boundary vertex. Also the overlap checks run on that
// boundary: local fan windings and the global embedding of the boundary loops.
#include <algorithm>
#include <cmath>

#include "boundary.hpp"
#include "relocate.hpp"
#include "tds.hpp"

namespace anisoadapt {

Boundary classify_boundary(const std::vector<Vec2>& points,
                           const std::vector<std::array<int64_t, 3>>& triangles,
                           const std::function<void(int64_t)>& poll) {
  const size_t n = points.size();
  // Each distinct half-edge a -> b is visited once, in increasing (a, b) order; the twin
  // is looked up in the ball of b.
  const Incidence inc(n, triangles);
  auto head = [&](int64_t j, int64_t from) {  // the half-edge leaving `from` in ball triangle j
    const auto& t = triangles[inc.tri[j]];
    return t[0] == from ? t[1] : t[1] == from ? t[2] : t[0];
  };
  std::vector<std::pair<int64_t, int64_t>> half;  // the boundary half-edges, by tail
  std::vector<int64_t> heads;
  for (size_t a = 0; a < n; ++a) {
    if (poll) poll((int64_t)a);
    heads.clear();
    for (int64_t j = inc.start[a]; j < inc.start[a + 1]; ++j) heads.push_back(head(j, (int64_t)a));
    std::sort(heads.begin(), heads.end());
    heads.erase(std::unique(heads.begin(), heads.end()), heads.end());
    for (int64_t b : heads) {
      bool twin = false;
      for (int64_t j = inc.start[b]; j < inc.start[b + 1] && !twin; ++j) twin = head(j, b) == (int64_t)a;
      if (!twin) half.push_back({(int64_t)a, b});
    }
  }
  return classify_boundary_edges(points, half);
}

Boundary classify_boundary_edges(const std::vector<Vec2>& points,
                                 const std::vector<std::pair<int64_t, int64_t>>& half) {
  const size_t n = points.size();
  Boundary out;
  out.next.assign(n, -1);
  std::vector<int64_t> prev(n, -1);
  std::vector<int> count(n, 0);
  for (const auto& [a, b] : half) {
    out.next[a] = b;
    prev[b] = a;
    if (++count[a] == 2 && (out.non_manifold < 0 || a < out.non_manifold)) out.non_manifold = a;
  }
  out.kind.assign(n, 0);
  out.direction.assign(n, Vec2{0.0, 0.0});
  for (size_t v = 0; v < n; ++v) {
    if (out.next[v] < 0) continue;
    out.kind[v] = 2;
    if (prev[v] < 0 || count[v] > 1) continue;  // not a simple boundary vertex
    const Vec2 a = points[prev[v]], b = points[v], c = points[out.next[v]];
    if (boundary_turns(a, b, c)) continue;
    out.kind[v] = 1;
    const Vec2 d = c - a;
    out.direction[v] = (1.0 / norm(d)) * d;
  }
  return out;
}

void boundary_info(const std::vector<Vec2>& points,
                   const std::vector<std::array<int64_t, 3>>& triangles,
                   std::vector<int8_t>& kind, std::vector<Vec2>& direction) {
  check_points_and_indices(points, triangles);
  Boundary b = classify_boundary(points, triangles);
  kind = std::move(b.kind);
  direction = std::move(b.direction);
}

namespace {

// Local injectivity: the triangles around each vertex v cover each direction from v at
// most once (all are counter-clockwise already, so an overlap shows as a fan that winds
// twice or more around an inner vertex, or by 2 pi or more around a boundary vertex,
// which the topology checks accept). Counts the triangles (v, a, b) whose half-open
// angular sector [a, b) holds a reference direction r(v) from v: the first boundary
// edge v -> next[v] at a boundary vertex, any neighbour at an inner one; exactly one
// must. Exact: orientation predicates and coordinate comparisons only.
void check_fan_windings(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                        const std::vector<int64_t>& next) {
  const int64_t n = (int64_t)points.size();
  std::vector<int64_t> ref(n, -1);
  for (const auto& tri : triangles)
    for (int k = 0; k < 3; ++k)
      if (ref[tri[k]] < 0) ref[tri[k]] = tri[(k + 1) % 3];
  for (int64_t a = 0; a < n; ++a)
    if (next[a] >= 0) ref[a] = next[a];
  auto orient = [&](int64_t a, int64_t b, int64_t c) {
    const Vec2 p = points[a], q = points[b], r = points[c];
    return CGAL::orientation(Point(p.x, p.y), Point(q.x, q.y), Point(r.x, r.y));
  };
  auto sign = [](double d) { return (d > 0.0) - (d < 0.0); };
  std::vector<int> count(n, 0);
  for (const auto& tri : triangles)
    for (int k = 0; k < 3; ++k) {
      const int64_t v = tri[k], a = tri[(k + 1) % 3], b = tri[(k + 2) % 3], w = ref[v];
      const auto s1 = orient(v, a, w);
      bool holds = s1 == CGAL::LEFT_TURN && orient(v, w, b) == CGAL::LEFT_TURN;
      if (s1 == CGAL::COLLINEAR) {  // along a: counted if on the same side of v as a
        const Vec2 pv = points[v], pa = points[a], pw = points[w];
        holds = sign(pa.x - pv.x) == sign(pw.x - pv.x) && sign(pa.y - pv.y) == sign(pw.y - pv.y);
      }
      count[v] += holds;
    }
  for (int64_t v = 0; v < n; ++v) {
    if (count[v] == 1) continue;
    if (next[v] >= 0)
      throw std::invalid_argument("point " + std::to_string(v) +
                                  " is a boundary vertex whose triangles turn around it by 360 "
                                  "degrees or more: the mesh overlaps itself there");
    throw std::invalid_argument("point " + std::to_string(v) + ": its triangles wind " +
                                std::to_string(count[v]) +
                                " times around it: the mesh overlaps itself there");
  }
}

// A bucket grid of about one boundary edge per cell over the boundary's bounding box:
// cells(i, j) lists the edges (indices into `edges`) whose bounding boxes meet cell (i, j).
struct EdgeGrid {
  double x0, x1, y0, y1;
  int g;
  std::vector<std::vector<int64_t>> cells;

  EdgeGrid(const std::vector<Vec2>& P, const std::vector<std::pair<int64_t, int64_t>>& edges) {
    x0 = x1 = P[edges[0].first].x, y0 = y1 = P[edges[0].first].y;
    for (const auto& e : edges) {
      x0 = std::min(x0, P[e.first].x), x1 = std::max(x1, P[e.first].x);
      y0 = std::min(y0, P[e.first].y), y1 = std::max(y1, P[e.first].y);
    }
    g = std::max(1, (int)std::ceil(std::sqrt((double)edges.size())));
    cells.resize((size_t)g * g);
    for (size_t k = 0; k < edges.size(); ++k) {
      const Vec2 a = P[edges[k].first], b = P[edges[k].second];
      const int i0 = cell(std::min(a.x, b.x), x0, x1), i1 = cell(std::max(a.x, b.x), x0, x1);
      const int j0 = cell(std::min(a.y, b.y), y0, y1), j1 = cell(std::max(a.y, b.y), y0, y1);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) cells[(size_t)j * g + i].push_back((int64_t)k);
    }
  }
  int cell(double v, double lo, double hi) const {
    const double t = hi > lo ? (v - lo) / (hi - lo) * g : 0.0;
    return std::min(g - 1, std::max(0, (int)t));
  }
};

Point point(const std::vector<Vec2>& P, int64_t v) { return Point(P[v].x, P[v].y); }

// (1): boundary edges that share no vertex do not meet (exact).
void check_edges_disjoint(const std::vector<Vec2>& P, const std::vector<std::pair<int64_t, int64_t>>& edges,
                          const EdgeGrid& grid) {
  const auto meet = Kernel().do_intersect_2_object();
  for (const auto& bucket : grid.cells)
    for (size_t u = 0; u < bucket.size(); ++u)
      for (size_t w = u + 1; w < bucket.size(); ++w) {
        const auto &e = edges[bucket[u]], &f = edges[bucket[w]];
        if (e.first == f.first || e.first == f.second || e.second == f.first || e.second == f.second)
          continue;  // neighbours along the boundary: check_fan_windings covers them
        if (meet(Kernel::Segment_2(point(P, e.first), point(P, e.second)),
                 Kernel::Segment_2(point(P, f.first), point(P, f.second))))
          throw std::invalid_argument("boundary edges (" + std::to_string(e.first) + ", " +
                                      std::to_string(e.second) + ") and (" + std::to_string(f.first) +
                                      ", " + std::to_string(f.second) +
                                      ") meet: the mesh overlaps itself");
      }
}

// (2): the other loops wind 0 times (outer loop) or once (hole) around each loop.
void check_loop_windings(const std::vector<Vec2>& P, const std::vector<int64_t>& next,
                         const std::vector<std::pair<int64_t, int64_t>>& edges, const EdgeGrid& grid) {
  // Loops: the label of each boundary vertex, and per loop its vertex with the smallest
  // id, and its lowest (then leftmost) vertex, where it turns the way it is oriented.
  std::vector<int64_t> loop_of(next.size(), -1), first, lowest;
  for (const auto& e : edges) {
    if (loop_of[e.first] >= 0) continue;
    const int64_t id = (int64_t)first.size();
    first.push_back(e.first);
    lowest.push_back(e.first);
    for (int64_t a = e.first; loop_of[a] < 0; a = next[a]) {
      loop_of[a] = id;
      const Vec2 p = P[a], q = P[lowest[id]];
      if (p.y < q.y || (p.y == q.y && p.x < q.x)) lowest[id] = a;
    }
  }
  std::vector<int64_t> prev(next.size(), -1);
  for (const auto& e : edges) prev[e.second] = e.first;
  std::vector<int64_t> stamp(edges.size(), -1);
  for (int64_t l = 0; l < (int64_t)first.size(); ++l) {
    const int64_t v = lowest[l];
    const auto turn = CGAL::orientation(point(P, prev[v]), point(P, v), point(P, next[v]));
    const int expected = turn == CGAL::LEFT_TURN ? 0 : 1;  // outer loop : hole
    // winding of the other loops around p = first[l]: Sunday's crossing rule along the
    // ray from p towards +x, over the edges in p's row of cells, right of p
    const Point p = point(P, first[l]);
    const int j = grid.cell(p.y(), grid.y0, grid.y1);
    int wind = 0;
    for (int i = grid.cell(p.x(), grid.x0, grid.x1); i < grid.g; ++i)
      for (int64_t k : grid.cells[(size_t)j * grid.g + i]) {
        if (stamp[k] == l || loop_of[edges[k].first] == l) continue;
        stamp[k] = l;
        const Point a = point(P, edges[k].first), b = point(P, edges[k].second);
        if (a.y() <= p.y()) {
          if (b.y() > p.y() && CGAL::orientation(a, b, p) == CGAL::LEFT_TURN) ++wind;
        } else if (b.y() <= p.y() && CGAL::orientation(a, b, p) == CGAL::RIGHT_TURN) {
          --wind;
        }
      }
    if (wind != expected)
      throw std::invalid_argument("the boundary loop through point " + std::to_string(first[l]) +
                                  " lies inside another part of the mesh: the mesh overlaps itself");
  }
}

// Global injectivity: the number of triangles over a point x is the winding number of
// the boundary chain around x (interior half-edges cancel in pairs), so the mesh covers
// no point twice iff (1) boundary edges sharing no vertex do not meet and (2) next to
// each loop, on the mesh side, the other loops wind 0 times around it (outer loops,
// counter-clockwise) or once (holes, clockwise). Stacked meshes and strips that curl
// over themselves fail one of them. Exact predicates; a bucket grid of about one
// boundary edge a cell keeps both tests local.
void check_boundary_embedding(const std::vector<Vec2>& P, const std::vector<int64_t>& next) {
  std::vector<std::pair<int64_t, int64_t>> edges;  // in increasing order
  for (int64_t a = 0; a < (int64_t)next.size(); ++a)
    if (next[a] >= 0) edges.push_back({a, next[a]});
  if (edges.empty()) return;
  const EdgeGrid grid(P, edges);
  check_edges_disjoint(P, edges, grid);
  check_loop_windings(P, next, edges, grid);
}

}  // namespace

void check_no_overlap(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                      const std::vector<int64_t>& next) {
  check_fan_windings(points, triangles, next);
  check_boundary_embedding(points, next);
}

}  // namespace anisoadapt
