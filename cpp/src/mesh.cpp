// Building the TDS from a caller's triangle list (as CGAL's own file_input does:
// vertices, one face per triangle, one ghost face per boundary half-edge; the adjacency
// across each half-edge found in the ball of its tail, with no hash table), exporting
// it, and the primitives shared by the operations: edge split, edge collapse, edge
// lookup and the link condition.
#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "boundary.hpp"
#include "relocate.hpp"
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

Mesh::Mesh(const MeshArrays& in, std::function<bool()> stop, const Geometry* geometry) {
  should_stop = std::move(stop);
  validate_input(in, [this](int64_t i) { construction_poll(i); });
  poll_now();  // the duplicate-point sort
  if (stopped) throw ConstructionInterrupted{};
  const int64_t n = (int64_t)in.points.size();
  labelled = geometry && !geometry->labels.empty();
  if (geometry && geometry->with_curves && geometry->curves.empty())
    throw std::invalid_argument("curves is empty: a geometry needs the curves of the boundary");
  const std::vector<FH> faces = create_faces(in, labelled ? &geometry->labels : nullptr);
  const Incidence inc((size_t)n, in.triangles);
  std::vector<std::pair<int64_t, int64_t>> half;  // the boundary half-edges
  const std::vector<std::pair<FH, int>> leaving = link_faces(in, faces, inc, half);
  const bool derive = !(geometry && geometry->with_curves);  // the straight boundary segments
  // Corners and sliding vertices: boundary.cpp's classification of those half-edges.
  const Boundary boundary = classify_boundary_edges(in.points, half);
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
    close_loop(loop, boundary, in.points, leaving, derive);
  }
  alive.assign(by_id.size(), 1);
  last_change.assign(by_id.size(), tick);
  check_single_fans(n);
  check_no_overlap(in.points, in.triangles, next);
  if (geometry && geometry->with_curves) apply_curves(*geometry);
  else if (labelled) derive_interfaces();
}

std::vector<FH> Mesh::create_faces(const MeshArrays& in, const std::vector<int64_t>* labels) {
  if (labels && labels->size() != in.triangles.size())
    throw std::invalid_argument("triangle_labels has " + std::to_string(labels->size()) + " entries for " +
                                std::to_string(in.triangles.size()) + " triangles");
  tds.set_dimension(2);
  for (int64_t i = 0; i < (int64_t)in.points.size(); ++i) {
    VH v = tds.create_vertex();
    v->set_point(Point(in.points[i].x, in.points[i].y));
    v->info().id = i;
    set_metric(v, in.metric[i]);
    by_id.push_back(v);
  }
  n_real_vertices = n_input = (int64_t)in.points.size();
  std::vector<FH> faces;
  faces.reserve(in.triangles.size());
  for (size_t t = 0; t < in.triangles.size(); ++t) {
    construction_poll((int64_t)t);
    const auto& tri = in.triangles[t];
    FH f = tds.create_face(by_id[tri[0]], by_id[tri[1]], by_id[tri[2]]);
    f->info() = labels ? (*labels)[t] : 0;
    for (int k = 0; k < 3; ++k) by_id[tri[k]]->set_face(f);
    faces.push_back(f);
  }
  return faces;
}

std::vector<std::pair<FH, int>> Mesh::link_faces(const MeshArrays& in, const std::vector<FH>& faces,
                                                 const Incidence& inc,
                                                 std::vector<std::pair<int64_t, int64_t>>& boundary_half) {
  const auto& tris = in.triangles;
  const size_t n = in.points.size();
  std::vector<std::pair<FH, int>> leaving(n, {FH(), -1});
  struct End {  // a half-edge at vertex a: its other end, its triangle, the index opposite it
    int64_t v, t;
    int k;
    bool operator<(const End& o) const { return v < o.v || (v == o.v && t < o.t); }
  };
  std::vector<End> outs, ins;
  // a half-edge used twice in the same direction: the first (triangle, index) in triangle
  // order that repeats one of an earlier triangle
  std::array<int64_t, 4> repeat{INT64_MAX, 0, 0, 0};  // (t, k, a, b)
  for (size_t a = 0; a < n; ++a) {
    construction_poll((int64_t)a);
    outs.clear(), ins.clear();
    for (int64_t j = inc.start[a]; j < inc.start[a + 1]; ++j) {
      const int64_t u = inc.tri[j];
      const auto& t = tris[u];
      const int i = t[0] == (int64_t)a ? 0 : t[1] == (int64_t)a ? 1 : 2;
      outs.push_back({t[ccw(i)], u, cw(i)});  // a -> t[ccw(i)], opposite cw(i)
      ins.push_back({t[cw(i)], u, ccw(i)});   // t[cw(i)] -> a, opposite ccw(i)
    }
    std::sort(outs.begin(), outs.end());
    std::sort(ins.begin(), ins.end());
    bool twice = false;
    for (size_t i = 1; i < outs.size(); ++i)
      if (outs[i].v == outs[i - 1].v) {
        twice = true;
        if (std::make_pair(outs[i].t, (int64_t)outs[i].k) < std::make_pair(repeat[0], repeat[1]))
          repeat = {outs[i].t, outs[i].k, (int64_t)a, outs[i].v};
      }
    if (twice) continue;
    // the twin of a -> h is h -> a, in the same ball
    size_t w = 0;
    for (const End& o : outs) {
      while (w < ins.size() && ins[w].v < o.v) ++w;
      if (w < ins.size() && ins[w].v == o.v) {
        faces[o.t]->set_neighbor(o.k, faces[ins[w].t]);
        continue;
      }
      if (leaving[a].second < 0) leaving[a] = {faces[o.t], o.k};
      boundary_half.push_back({(int64_t)a, o.v});
    }
  }
  if (repeat[0] != INT64_MAX)
    throw std::invalid_argument("edge (" + std::to_string(repeat[2]) + ", " + std::to_string(repeat[3]) +
                                ") is used twice in the same direction: the mesh is "
                                "non-manifold or not consistently oriented");
  return leaving;
}

void Mesh::close_loop(const std::vector<int64_t>& loop, const Boundary& boundary,
                      const std::vector<Vec2>& points, const std::vector<std::pair<FH, int>>& leaving,
                      bool derive) {
  VH g = tds.create_vertex();
  g->info().ghost = true;
  g->info().id = (int64_t)by_id.size();
  by_id.push_back(g);
  // ghost face k = (b, a, g) on boundary edge a -> b = loop[k] -> loop[k + 1]: across
  // b -> a the real face, across a -> g ghost face k - 1, across g -> b ghost face k + 1
  const size_t m = loop.size();
  std::vector<FH> ghosts(m);
  for (size_t k = 0; k < m; ++k) {
    const int64_t a = loop[k], b = boundary.next[a];
    ghosts[k] = tds.create_face(by_id[b], by_id[a], g);
    ghosts[k]->info() = -1;
    const auto [real, i] = leaving[a];
    if (i < 0 || real->vertex(cw(i)) != by_id[b]) throw MeshTopologyError("internal: unmatched half-edge");
    ghosts[k]->set_neighbor(2, real);
    real->set_neighbor(i, ghosts[k]);
  }
  g->set_face(ghosts[m - 1]);  // the last one made, as the circulators always began
  for (size_t k = 0; k < m; ++k) {
    ghosts[k]->set_neighbor(0, ghosts[(k + m - 1) % m]);
    ghosts[k]->set_neighbor(1, ghosts[(k + 1) % m]);
  }
  if (!derive) return;  // apply_curves classifies the boundary vertices
  // Corners: boundary vertices where the boundary turns; the segments run between them.
  std::vector<size_t> corner_pos;
  for (size_t k = 0; k < m; ++k)
    if (boundary.kind[loop[k]] == 2) {
      by_id[loop[k]]->info().corner = true;
      corner_pos.push_back(k);
    }
  if (corner_pos.empty()) throw std::invalid_argument("boundary loop has no corner");
  for (size_t c = 0; c < corner_pos.size(); ++c) {
    const size_t k0 = corner_pos[c], k1 = corner_pos[(c + 1) % corner_pos.size()];
    const int seg = (int)curves.size();
    curves.push_back(Curve::make_line(points[loop[k0]], points[loop[k1]]));
    for (size_t k = k0;; k = (k + 1) % m) {
      constrained[edge_key(loop[k], loop[(k + 1) % m])] = EdgeConstraint{seg};
      if ((k + 1) % m == k1) break;
      by_id[loop[(k + 1) % m]]->info().curve = seg;
    }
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

std::vector<int64_t> Mesh::output_numbering(bool space_order) const {
  std::vector<int64_t> index(by_id.size(), -1);
  std::vector<size_t> real;
  for (size_t id = 0; id < by_id.size(); ++id)
    if (alive[id] && !by_id[id]->info().ghost) real.push_back(id);
  if (!space_order || real.size() < kSpaceOrderMinVertices) {
    for (size_t k = 0; k < real.size(); ++k) index[real[k]] = (int64_t)k;
    return index;
  }
  const std::vector<size_t> ordered = along_hilbert(real);
  for (size_t k = 0; k < ordered.size(); ++k) index[ordered[k]] = (int64_t)k;
  return index;
}

void Mesh::export_to(const OutputAllocator& allocate, GeometryOut* geometry, bool space_order,
                     std::vector<int64_t>* numbering) const {
  const std::vector<int64_t> index = output_numbering(space_order);
  size_t n_points = 0;
  for (int64_t i : index) n_points += i >= 0;
  // The real faces: in the TDS's order, or by their first vertex (a counting sort).
  std::vector<FH> faces;
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f)
    if (!is_ghost(f)) faces.push_back(f);
  if (space_order && n_points >= kSpaceOrderMinVertices) {
    auto first = [&index](FH f) {
      return std::min({index[f->vertex(0)->info().id], index[f->vertex(1)->info().id], index[f->vertex(2)->info().id]});
    };
    std::vector<size_t> start(n_points + 1, 0);
    for (FH f : faces) ++start[first(f) + 1];
    for (size_t i = 0; i < n_points; ++i) start[i + 1] += start[i];
    std::vector<FH> sorted(faces.size());
    for (FH f : faces) sorted[start[first(f)]++] = f;
    faces.swap(sorted);
  }
  const OutputBuffers out = allocate(n_points, faces.size());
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
  for (FH f : faces)
    for (int k = 0; k < 3; ++k) *t++ = index[f->vertex(k)->info().id];
  if (geometry) export_geometry(index, faces, *geometry);
  if (numbering) *numbering = index;
}

void Mesh::export_geometry(const std::vector<int64_t>& index, const std::vector<FH>& faces, GeometryOut& out) const {
  out.labels.clear();
  out.labels.reserve(faces.size());
  for (FH f : faces) out.labels.push_back(labelled ? f->info() : 0);
  out.edge_curves.clear();
  for (const auto& [key, c] : constrained) {
    if (c.curve < 0) continue;  // frozen: not the caller's
    const auto [lo, hi] = edge_ends(key);
    const int64_t a = index[lo], b = index[hi];
    out.edge_curves.push_back({std::min(a, b), std::max(a, b), (int64_t)c.curve});
  }
  std::sort(out.edge_curves.begin(), out.edge_curves.end());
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

MeshArrays Mesh::to_arrays(GeometryOut* geometry, bool space_order, std::vector<int64_t>* numbering) const {
  MeshArrays out;
  export_to(into_arrays(out), geometry, space_order, numbering);
  return out;
}

VH Mesh::split_edge(FH f, int i, Vec2 p, const Metric2& m, const EdgeConstraint* on, double t) {
  // ids are never reused; queues store them as 32-bit integers
  if (by_id.size() >= (size_t)UINT32_MAX) throw MeshTopologyError("more than 2^32 vertices created");
  const VH a = f->vertex(ccw(i)), b = f->vertex(cw(i)), apex_f = f->vertex(i);
  const int64_t label_f = f->info(), label_g = f->neighbor(i)->info();
  const EdgeConstraint c = on ? *on : EdgeConstraint{};  // a copy: its entry goes
  VH v = tds.insert_in_edge(f, i);
  v->set_point(Point(p.x, p.y));
  v->info().id = (int64_t)by_id.size();
  v->info().curve = on ? c.curve : -1;
  set_metric(v, m);
  by_id.push_back(v);
  alive.push_back(1);
  last_change.push_back(++tick);
  if (curved) param.push_back(t);
  if (!origin.empty()) origin.push_back(-1);
  ++n_real_vertices;
  if (on) {
    const auto [ta, tb] = params(c, a, b);
    constrained.erase(edge_key(a->info().id, b->info().id));
    set_constraint(a, v, c.curve, ta, t);
    set_constraint(v, b, c.curve, t, tb);
  }
  if (labelled) {  // insert_in_edge's new faces have no label: each side keeps its own
    TDS::Face_circulator fc(v), done = fc;
    do fc->info() = fc->has_vertex(apex_f) ? label_f : label_g; while (++fc != done);
  }
  TDS::Vertex_circulator vc(v), done = vc;  // the split edge's ends and apexes
  do touch(vc); while (++vc != done);
  return v;
}

void Mesh::collapse_edge(VH gone, VH keep) {
  FH f;
  int i;
  if (!find_edge(tds, keep, gone, f, i)) throw MeshTopologyError("collapse of a non-edge");
  if (gone->info().curve >= 0) {  // along its curve: (keep, gone, x) becomes (keep, x)
    VH nb[2];
    double t[2];
    if (!curve_neighbours(gone, nb, t) || (nb[0] != keep && nb[1] != keep))
      throw MeshTopologyError("collapse of a sliding vertex off its curve");
    const int j = nb[0] == keep ? 1 : 0;
    const int curve = gone->info().curve;
    constrained.erase(edge_key(gone->info().id, keep->info().id));
    constrained.erase(edge_key(gone->info().id, nb[j]->info().id));
    set_constraint(keep, nb[j], curve, t[1 - j], t[j]);
  }
  alive[gone->info().id] = 0;
  tds.join_vertices(f, i);  // keeps f->vertex(ccw(i)) == keep
  --n_real_vertices;
  // keep's ball changed, and so did each neighbour's
  touch(keep);
  TDS::Vertex_circulator vc(keep), done = vc;
  do touch(vc); while (++vc != done);
}

void Mesh::set_constraint(VH a, VH b, int curve, double ta, double tb) {
  const bool a_first = a->info().id < b->info().id;
  constrained[edge_key(a->info().id, b->info().id)] = EdgeConstraint{curve, a_first ? ta : tb, a_first ? tb : ta};
}

bool Mesh::curve_neighbours(VH v, VH nb[2], double t[2]) const {
  int found = 0;
  TDS::Vertex_circulator vc(v), done = vc;
  do {
    if (vc->info().ghost) continue;
    const EdgeConstraint* c = constraint(v, vc);
    if (!c) continue;
    if (found == 2) return false;
    nb[found] = vc;
    const auto [tv, tn] = params(*c, v, vc);
    // on a periodic curve the edge may hold v's parameter a period off v's own: the
    // neighbour's is seen from v (in v's period)
    const bool shift = curved && v->info().curve >= 0 && c->curve >= 0 && curves[c->curve].periodic();
    t[found++] = shift ? tn + (param[v->info().id] - tv) : tn;
  } while (++vc != done);
  return found == 2;
}

bool Mesh::collapse_keeps_curves(VH gone, VH keep) const {
  VH nb[2];
  double t[2];
  if (!curve_neighbours(gone, nb, t) || (nb[0] != keep && nb[1] != keep)) return false;
  const int j = nb[0] == keep ? 1 : 0;
  if (constraint(keep, nb[j])) return false;  // two constrained edges would merge
  if (hausdorff > 0.0 && curved &&
      curves[gone->info().curve].chord_deviation(t[1 - j], t[j]) > hausdorff)
    return false;
  return true;
}

void Mesh::slide(VH v, Vec2 p, double t) {
  v->set_point(Point(p.x, p.y));
  if (!curved) return;
  VH nb[2];
  double tn[2];
  const bool found = curve_neighbours(v, nb, tn);  // seen from v's old parameter
  param[v->info().id] = t;
  if (!found) return;
  for (int k = 0; k < 2; ++k) set_constraint(v, nb[k], v->info().curve, t, tn[k]);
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
