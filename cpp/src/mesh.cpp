// Building the TDS from a caller's triangle list (the way CGAL's own file_input does:
// vertices, one face per triangle, one ghost face per boundary half-edge, then
// adjacency across matching half-edges), exporting it, and the primitives shared by
// the operations: edge split, edge collapse, edge lookup and the link condition.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "tds.hpp"

namespace anisoadapt {
namespace {

struct HalfEdgeKey {
  size_t operator()(const std::pair<int64_t, int64_t>& k) const {
    return std::hash<int64_t>()(k.first * 0x9E3779B97F4A7C15LL ^ k.second);
  }
};
using HalfEdgeMap = std::unordered_map<std::pair<int64_t, int64_t>, std::pair<FH, int>, HalfEdgeKey>;

template <class Poll>
void validate_input(const MeshArrays& in, Poll&& poll) {
  const int64_t n = (int64_t)in.points.size();
  if (n < 3) throw std::invalid_argument("mesh has " + std::to_string(n) + " points, needs at least 3");
  if (in.triangles.empty()) throw std::invalid_argument("mesh has no triangles");
  if ((int64_t)in.metric.size() != n)
    throw std::invalid_argument("metric has " + std::to_string(in.metric.size()) + " entries for " +
                                std::to_string(n) + " points");
  for (int64_t i = 0; i < n; ++i) {
    poll(i);
    if (!std::isfinite(in.points[i].x) || !std::isfinite(in.points[i].y))
      throw std::invalid_argument("point " + std::to_string(i) + " is not finite");
    if (!is_spd(in.metric[i])) {
      std::ostringstream s;
      s << "metric at point " << i << " is not symmetric positive definite: (xx, xy, yy) = ("
        << in.metric[i].xx << ", " << in.metric[i].xy << ", " << in.metric[i].yy << ")";
      throw std::invalid_argument(s.str());
    }
  }
  std::vector<char> used(n, 0);
  for (size_t t = 0; t < in.triangles.size(); ++t) {
    poll((int64_t)t);
    const auto& tri = in.triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || tri[k] >= n)
        throw std::invalid_argument("triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(tri[k]) + " out of range [0, " +
                                    std::to_string(n) + ")");
      used[tri[k]] = 1;
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2])
      throw std::invalid_argument("triangle " + std::to_string(t) + " repeats a vertex");
    if (!positive(in.points[tri[0]], in.points[tri[1]], in.points[tri[2]]))
      throw std::invalid_argument("triangle " + std::to_string(t) +
                                  " is clockwise or has zero area");
  }
  for (int64_t i = 0; i < n; ++i)
    if (!used[i]) throw std::invalid_argument("point " + std::to_string(i) + " is in no triangle");
  std::vector<int64_t> order(n);
  for (int64_t i = 0; i < n; ++i) order[i] = i;
  auto key = [&](int64_t i) { return std::make_pair(in.points[i].x, in.points[i].y); };
  std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return key(a) < key(b); });
  for (int64_t i = 1; i < n; ++i)
    if (key(order[i]) == key(order[i - 1]))
      throw std::invalid_argument("points " + std::to_string(order[i - 1]) + " and " +
                                  std::to_string(order[i]) + " coincide");
}

}  // namespace

// Local injectivity: the triangles around each vertex v cover each direction from v at
// most once (all are counter-clockwise already, so an overlap shows as a fan that winds
// twice or more around an inner vertex, or by 2 pi or more around a boundary vertex,
// which the topology checks accept). Counts the triangles (v, a, b) whose half-open
// angular sector [a, b) holds a reference direction r(v) from v: the first boundary
// edge v -> next[v] at a boundary vertex, any neighbour at an inner one; exactly one
// must. Exact: orientation predicates and coordinate comparisons only.
void check_fan_windings(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                        const std::unordered_map<int64_t, int64_t>& next) {
  const int64_t n = (int64_t)points.size();
  std::vector<int64_t> ref(n, -1);
  for (const auto& tri : triangles)
    for (int k = 0; k < 3; ++k)
      if (ref[tri[k]] < 0) ref[tri[k]] = tri[(k + 1) % 3];
  for (const auto& [a, b] : next) ref[a] = b;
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
    if (next.count(v))
      throw std::invalid_argument("point " + std::to_string(v) +
                                  " is a boundary vertex whose triangles turn around it by 360 "
                                  "degrees or more: the mesh overlaps itself there");
    throw std::invalid_argument("point " + std::to_string(v) + ": its triangles wind " +
                                std::to_string(count[v]) +
                                " times around it: the mesh overlaps itself there");
  }
}

// Global injectivity: the number of triangles over a point x is the winding number of
// the boundary chain around x (interior half-edges cancel in pairs), so the mesh covers
// no point twice iff (1) boundary edges sharing no vertex do not meet and (2) next to
// each loop, on the mesh side, the other loops wind 0 times around it (outer loops,
// counter-clockwise) or once (holes, clockwise). Stacked meshes and strips that curl
// over themselves fail one of them. Exact predicates; a bucket grid of about one
// boundary edge a cell keeps both tests local.
void check_boundary_embedding(const std::vector<Vec2>& P, const std::unordered_map<int64_t, int64_t>& next) {
  std::vector<std::pair<int64_t, int64_t>> edges(next.begin(), next.end());
  std::sort(edges.begin(), edges.end());
  const size_t ne = edges.size();
  if (ne == 0) return;
  double x0 = P[edges[0].first].x, x1 = x0, y0 = P[edges[0].first].y, y1 = y0;
  for (const auto& e : edges) {
    x0 = std::min(x0, P[e.first].x), x1 = std::max(x1, P[e.first].x);
    y0 = std::min(y0, P[e.first].y), y1 = std::max(y1, P[e.first].y);
  }
  const int g = std::max(1, (int)std::ceil(std::sqrt((double)ne)));
  auto cell = [&](double v, double lo, double hi) {
    const double t = hi > lo ? (v - lo) / (hi - lo) * g : 0.0;
    return std::min(g - 1, std::max(0, (int)t));
  };
  std::vector<std::vector<int64_t>> grid((size_t)g * g);
  for (size_t k = 0; k < ne; ++k) {
    const Vec2 a = P[edges[k].first], b = P[edges[k].second];
    const int i0 = cell(std::min(a.x, b.x), x0, x1), i1 = cell(std::max(a.x, b.x), x0, x1);
    const int j0 = cell(std::min(a.y, b.y), y0, y1), j1 = cell(std::max(a.y, b.y), y0, y1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) grid[(size_t)j * g + i].push_back((int64_t)k);
  }
  auto pt = [&](int64_t v) { return Point(P[v].x, P[v].y); };
  const auto meet = Kernel().do_intersect_2_object();
  for (const auto& bucket : grid)
    for (size_t u = 0; u < bucket.size(); ++u)
      for (size_t w = u + 1; w < bucket.size(); ++w) {
        const auto &e = edges[bucket[u]], &f = edges[bucket[w]];
        if (e.first == f.first || e.first == f.second || e.second == f.first || e.second == f.second)
          continue;  // neighbours along the boundary: check_fan_windings covers them
        if (meet(Kernel::Segment_2(pt(e.first), pt(e.second)), Kernel::Segment_2(pt(f.first), pt(f.second))))
          throw std::invalid_argument("boundary edges (" + std::to_string(e.first) + ", " +
                                      std::to_string(e.second) + ") and (" + std::to_string(f.first) +
                                      ", " + std::to_string(f.second) +
                                      ") meet: the mesh overlaps itself");
      }
  // Loops: the label of each boundary vertex, and per loop its vertex with the smallest
  // id, and its lowest (then leftmost) vertex, where it turns the way it is oriented.
  std::unordered_map<int64_t, int64_t> loop_of;
  std::vector<int64_t> first, lowest;
  for (const auto& e : edges) {
    if (loop_of.count(e.first)) continue;
    const int64_t id = (int64_t)first.size();
    first.push_back(e.first);
    lowest.push_back(e.first);
    for (int64_t a = e.first; !loop_of.count(a); a = next.at(a)) {
      loop_of[a] = id;
      const Vec2 p = P[a], q = P[lowest[id]];
      if (p.y < q.y || (p.y == q.y && p.x < q.x)) lowest[id] = a;
    }
  }
  std::unordered_map<int64_t, int64_t> prev;
  for (const auto& e : edges) prev[e.second] = e.first;
  std::vector<int64_t> stamp(ne, -1);
  for (int64_t l = 0; l < (int64_t)first.size(); ++l) {
    const int64_t v = lowest[l];
    const auto turn = CGAL::orientation(pt(prev.at(v)), pt(v), pt(next.at(v)));
    const int expected = turn == CGAL::LEFT_TURN ? 0 : 1;  // outer loop : hole
    // winding of the other loops around p = first[l]: Sunday's crossing rule along the
    // ray from p towards +x, over the edges in p's row of cells, right of p
    const Point p = pt(first[l]);
    const int j = cell(p.y(), y0, y1);
    int wind = 0;
    for (int i = cell(p.x(), x0, x1); i < g; ++i)
      for (int64_t k : grid[(size_t)j * g + i]) {
        if (stamp[k] == l || loop_of.at(edges[k].first) == l) continue;
        stamp[k] = l;
        const Point a = pt(edges[k].first), b = pt(edges[k].second);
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

// Both overlap checks (for a mesh that passed the topology checks; `next` maps each
// boundary half-edge's tail to its head). Throws std::invalid_argument.
void check_no_overlap(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                      const std::unordered_map<int64_t, int64_t>& next) {
  check_fan_windings(points, triangles, next);
  check_boundary_embedding(points, next);
}

Mesh::Mesh(const MeshArrays& in, std::function<bool()> stop) {
  should_stop = std::move(stop);
  validate_input(in, [this](int64_t i) { construction_poll(i); });
  poll_now();  // the duplicate-point sort
  if (stopped) throw ConstructionInterrupted{};
  const int64_t n = (int64_t)in.points.size();
  tds.set_dimension(2);
  for (int64_t i = 0; i < n; ++i) {
    VH v = tds.create_vertex();
    v->set_point(Point(in.points[i].x, in.points[i].y));
    v->info().id = i;
    set_metric(v, in.metric[i]);
    by_id.push_back(v);
  }
  n_real_vertices = n;
  // Real faces and their half-edges.
  HalfEdgeMap half;
  half.reserve(in.triangles.size() * 4);
  for (size_t t = 0; t < in.triangles.size(); ++t) {
    construction_poll((int64_t)t);
    const auto& tri = in.triangles[t];
    FH f = tds.create_face(by_id[tri[0]], by_id[tri[1]], by_id[tri[2]]);
    for (int k = 0; k < 3; ++k) {
      by_id[tri[k]]->set_face(f);
      // half-edge vertex(ccw(k)) -> vertex(cw(k)) is opposite to k
      auto key = std::make_pair(tri[ccw(k)], tri[cw(k)]);
      if (!half.emplace(key, std::make_pair(f, k)).second)
        throw std::invalid_argument("edge (" + std::to_string(key.first) + ", " +
                                    std::to_string(key.second) +
                                    ") is used twice in the same direction: the mesh is "
                                    "non-manifold or not consistently oriented");
    }
  }
  // Boundary half-edges: those without a twin. next[a] = b for boundary edge a -> b.
  std::unordered_map<int64_t, int64_t> next;
  int64_t visited = 0;
  for (const auto& [key, fi] : half) {
    construction_poll(++visited);
    if (half.count({key.second, key.first})) continue;
    if (!next.emplace(key.first, key.second).second)
      throw std::invalid_argument("point " + std::to_string(key.first) +
                                  " is a non-manifold boundary vertex (two boundary fans meet)");
  }
  // Trace the loops; one ghost vertex per loop, one ghost face per boundary edge.
  std::vector<char> seen(n, 0);
  std::vector<int64_t> starts;
  for (const auto& [a, b] : next) starts.push_back(a);
  std::sort(starts.begin(), starts.end());
  for (int64_t start : starts) {
    if (seen[start]) continue;
    std::vector<int64_t> loop;
    for (int64_t a = start; !seen[a]; a = next.at(a)) {
      seen[a] = 1;
      loop.push_back(a);
      if (!next.count(next.at(a))) throw std::invalid_argument("boundary is not closed");
    }
    VH g = tds.create_vertex();
    g->info().ghost = true;
    g->info().id = (int64_t)by_id.size();
    by_id.push_back(g);
    for (size_t k = 0; k < loop.size(); ++k) {
      const int64_t a = loop[k], b = next.at(a);
      FH f = tds.create_face(by_id[b], by_id[a], g);
      g->set_face(f);
      half.emplace(std::make_pair(b, a), std::make_pair(f, 2));
      half.emplace(std::make_pair(a, g->info().id), std::make_pair(f, 0));
      half.emplace(std::make_pair(g->info().id, b), std::make_pair(f, 1));
    }
    // Corners: boundary vertices where the boundary turns (exact predicate).
    const size_t m = loop.size();
    std::vector<size_t> corner_pos;
    for (size_t k = 0; k < m; ++k) {
      const Vec2 p = in.points[loop[(k + m - 1) % m]], q = in.points[loop[k]],
                 r = in.points[loop[(k + 1) % m]];
      if (boundary_turns(p, q, r)) {
        by_id[loop[k]]->info().corner = true;
        corner_pos.push_back(k);
      }
    }
    if (corner_pos.empty()) throw std::invalid_argument("boundary loop has no corner");
    for (size_t c = 0; c < corner_pos.size(); ++c) {
      const size_t k0 = corner_pos[c], k1 = corner_pos[(c + 1) % corner_pos.size()];
      const int seg = (int)segments.size();
      segments.push_back({in.points[loop[k0]], in.points[loop[k1]]});
      corner_pairs_.push_back({loop[k0], loop[k1]});
      for (size_t k = (k0 + 1) % m; k != k1; k = (k + 1) % m) by_id[loop[k]]->info().segment = seg;
    }
  }
  // Adjacency across every half-edge.
  for (const auto& [key, fi] : half) {
    construction_poll(++visited);
    auto it = half.find({key.second, key.first});
    if (it == half.end()) throw MeshTopologyError("internal: unmatched half-edge");
    fi.first->set_neighbor(fi.second, it->second.first);
  }
  alive.assign(by_id.size(), 1);
  last_change.assign(by_id.size(), tick);
  // Every vertex must have a single fan of faces.
  std::vector<int> count(by_id.size(), 0);
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f)
    for (int k = 0; k < 3; ++k) ++count[f->vertex(k)->info().id];
  for (int64_t i = 0; i < n; ++i) {
    construction_poll(i);
    int deg = 0;
    TDS::Face_circulator fc(by_id[i]), done = fc;
    do {
      if (++deg > count[i]) break;
    } while (++fc != done);
    if (deg != count[i])
      throw std::invalid_argument("point " + std::to_string(i) +
                                  " is a non-manifold vertex (its triangles form several fans)");
  }
  check_no_overlap(in.points, in.triangles, next);
}

void Mesh::export_to(const OutputAllocator& allocate) const {
  std::vector<int64_t> index(by_id.size(), -1);
  size_t n_points = 0, n_triangles = 0;
  for (size_t id = 0; id < by_id.size(); ++id)
    if (alive[id] && !by_id[id]->info().ghost) index[id] = (int64_t)n_points++;
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f) n_triangles += !is_ghost(f);
  const OutputBuffers out = allocate(n_points, n_triangles);
  for (size_t id = 0; id < by_id.size(); ++id) {
    if (index[id] < 0) continue;
    const VH v = by_id[id];
    const Metric2& m = v->info().m;
    double* p = out.points + 2 * index[id];
    double* mm = out.metric + 3 * index[id];
    p[0] = v->point().x(), p[1] = v->point().y();
    mm[0] = m.xx, mm[1] = m.xy, mm[2] = m.yy;
  }
  int64_t* t = out.triangles;
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f) {
    if (is_ghost(f)) continue;
    for (int k = 0; k < 3; ++k) *t++ = index[f->vertex(k)->info().id];
  }
}

OutputAllocator into_arrays(MeshArrays& out) {
  return [&out](size_t n_points, size_t n_triangles) {
    out.points.resize(n_points);
    out.triangles.resize(n_triangles);
    out.metric.resize(n_points);
    return OutputBuffers{reinterpret_cast<double*>(out.points.data()),
                         reinterpret_cast<int64_t*>(out.triangles.data()),
                         reinterpret_cast<double*>(out.metric.data())};
  };
}

MeshArrays Mesh::to_arrays() const {
  MeshArrays out;
  export_to(into_arrays(out));
  return out;
}

int Mesh::edge_segment(VH a, VH b) const {
  if (a->info().segment >= 0) return a->info().segment;
  if (b->info().segment >= 0) return b->info().segment;
  const int64_t ia = a->info().id, ib = b->info().id;
  for (size_t s = 0; s < corner_pairs_.size(); ++s) {
    const auto& [c0, c1] = corner_pairs_[s];
    if ((c0 == ia && c1 == ib) || (c0 == ib && c1 == ia)) return (int)s;
  }
  return -1;
}

Vec2 Mesh::project(int segment, Vec2 p) const {
  const Segment& s = segments[segment];
  if (s.a.x == s.b.x) return {s.a.x, p.y};
  if (s.a.y == s.b.y) return {p.x, s.a.y};
  const Vec2 d = s.b - s.a;
  const double t = dot(p - s.a, d) / dot(d, d);
  return s.a + t * d;
}

VH Mesh::split_edge(FH f, int i, Vec2 p, const Metric2& m, int segment) {
  // ids are never reused; queues store them as 32-bit integers
  if (by_id.size() >= (size_t)UINT32_MAX) throw MeshTopologyError("more than 2^32 vertices created");
  VH v = tds.insert_in_edge(f, i);
  v->set_point(Point(p.x, p.y));
  v->info().id = (int64_t)by_id.size();
  v->info().segment = segment;
  set_metric(v, m);
  by_id.push_back(v);
  alive.push_back(1);
  last_change.push_back(++tick);
  ++n_real_vertices;
  TDS::Vertex_circulator vc(v), done = vc;  // the split edge's ends and apexes
  do touch(vc); while (++vc != done);
  return v;
}

void Mesh::collapse_edge(VH gone, VH keep) {
  FH f;
  int i;
  if (!find_edge(tds, keep, gone, f, i)) throw MeshTopologyError("collapse of a non-edge");
  alive[gone->info().id] = 0;
  tds.join_vertices(f, i);  // keeps f->vertex(ccw(i)) == keep
  --n_real_vertices;
  // keep's ball changed, and so did each neighbour's
  touch(keep);
  TDS::Vertex_circulator vc(keep), done = vc;
  do touch(vc); while (++vc != done);
}

double Mesh::ball_min_quality(VH v) {
  double q = 1e300;
  TDS::Face_circulator fc(v), done = fc;
  do {
    if (!is_ghost(fc)) q = std::min(q, face_quality(fc));
  } while (++fc != done);
  return q;
}

bool find_edge(const TDS& tds, VH a, VH b, FH& f, int& i) {
  if (!tds.is_edge(a, b, f, i)) return false;
  // is_edge gives the edge opposite to i in f; orient it so that a == vertex(ccw(i)).
  if (f->vertex(ccw(i)) != a) {
    FH g = f->neighbor(i);
    i = tds.mirror_index(f, i);
    f = g;
  }
  return f->vertex(ccw(i)) == a;
}

bool link_condition(VH a, VH b) {
  // a's neighbours on the stack (a valence above kMax fails the test: no collapse)
  constexpr int kMax = 128;
  VH na[kMax];
  int n = 0;
  TDS::Vertex_circulator vc(a), done = vc;
  do {
    if (n == kMax) return false;
    na[n++] = vc;
  } while (++vc != done);
  int common = 0;
  vc = TDS::Vertex_circulator(b);
  done = vc;
  do {
    if (std::find(na, na + n, VH(vc)) != na + n) ++common;
  } while (++vc != done);
  return common == 2;
}

}  // namespace anisoadapt
