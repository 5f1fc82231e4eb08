// Building the TDS from a caller's triangle list (the way CGAL's own file_input does:
// vertices, one face per triangle, one ghost face per boundary half-edge, then
// adjacency across matching half-edges), exporting it, and the primitives shared by
// the operations: edge split, edge collapse, edge lookup and the link condition.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "boundary.hpp"
#include "tds.hpp"

namespace anisoadapt {
namespace {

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

Mesh::Mesh(const MeshArrays& in, std::function<bool()> stop) {
  should_stop = std::move(stop);
  validate_input(in, [this](int64_t i) { construction_poll(i); });
  poll_now();  // the duplicate-point sort
  if (stopped) throw ConstructionInterrupted{};
  const int64_t n = (int64_t)in.points.size();
  HalfEdgeMap half = create_faces(in);
  // Boundary half-edges, corners and sliding vertices: boundary.cpp's classification.
  const Boundary boundary = classify_boundary(in.points, in.triangles, [this](int64_t i) { construction_poll(i); });
  if (boundary.non_manifold >= 0)
    throw std::invalid_argument("point " + std::to_string(boundary.non_manifold) +
                                " is a non-manifold boundary vertex (two boundary fans meet)");
  const std::vector<int64_t>& next = boundary.next;  // next[a] = b for boundary edge a -> b
  // Trace the loops, from their smallest vertex, in increasing order (determinism).
  std::vector<char> seen(n, 0);
  for (int64_t start = 0; start < n; ++start) {
    if (next[start] < 0 || seen[start]) continue;
    std::vector<int64_t> loop;
    for (int64_t a = start; !seen[a]; a = next[a]) {
      seen[a] = 1;
      loop.push_back(a);
      if (next[next[a]] < 0) throw std::invalid_argument("boundary is not closed");
    }
    close_loop(loop, boundary, in.points, half);
  }
  // Adjacency across every half-edge.
  int64_t visited = 0;
  for (const auto& [key, fi] : half) {
    construction_poll(++visited);
    auto it = half.find({key.second, key.first});
    if (it == half.end()) throw MeshTopologyError("internal: unmatched half-edge");
    fi.first->set_neighbor(fi.second, it->second.first);
  }
  alive.assign(by_id.size(), 1);
  last_change.assign(by_id.size(), tick);
  check_single_fans(n);
  check_no_overlap(in.points, in.triangles, next);
}

HalfEdgeMap Mesh::create_faces(const MeshArrays& in) {
  tds.set_dimension(2);
  for (int64_t i = 0; i < (int64_t)in.points.size(); ++i) {
    VH v = tds.create_vertex();
    v->set_point(Point(in.points[i].x, in.points[i].y));
    v->info().id = i;
    set_metric(v, in.metric[i]);
    by_id.push_back(v);
  }
  n_real_vertices = (int64_t)in.points.size();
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
  return half;
}

void Mesh::close_loop(const std::vector<int64_t>& loop, const Boundary& boundary,
                      const std::vector<Vec2>& points, HalfEdgeMap& half) {
  VH g = tds.create_vertex();
  g->info().ghost = true;
  g->info().id = (int64_t)by_id.size();
  by_id.push_back(g);
  for (size_t k = 0; k < loop.size(); ++k) {
    const int64_t a = loop[k], b = boundary.next[a];
    FH f = tds.create_face(by_id[b], by_id[a], g);
    g->set_face(f);
    half.emplace(std::make_pair(b, a), std::make_pair(f, 2));
    half.emplace(std::make_pair(a, g->info().id), std::make_pair(f, 0));
    half.emplace(std::make_pair(g->info().id, b), std::make_pair(f, 1));
  }
  // Corners: boundary vertices where the boundary turns; the segments run between them.
  const size_t m = loop.size();
  std::vector<size_t> corner_pos;
  for (size_t k = 0; k < m; ++k)
    if (boundary.kind[loop[k]] == 2) {
      by_id[loop[k]]->info().corner = true;
      corner_pos.push_back(k);
    }
  if (corner_pos.empty()) throw std::invalid_argument("boundary loop has no corner");
  for (size_t c = 0; c < corner_pos.size(); ++c) {
    const size_t k0 = corner_pos[c], k1 = corner_pos[(c + 1) % corner_pos.size()];
    const int seg = (int)segments.size();
    segments.push_back({points[loop[k0]], points[loop[k1]]});
    corner_pairs_.push_back({loop[k0], loop[k1]});
    for (size_t k = (k0 + 1) % m; k != k1; k = (k + 1) % m) by_id[loop[k]]->info().segment = seg;
  }
}

void Mesh::check_single_fans(int64_t n) {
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
