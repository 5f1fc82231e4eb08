// The constrained edges of a mesh built with a Geometry (remesh.hpp): the caller's curves
// and edge list, checked against the mesh (every listed pair an edge, every boundary edge
// listed, every label change on a listed edge, every vertex of a listed edge within a
// tolerance of its curve) and the vertices snapped onto their curves exactly (refused if
// that turns a triangle); or, with labels and no curves, the label interfaces as straight
// segments between the corners they make, as the boundary's are (mesh.cpp close_loop).
// Corners: curve ends, vertices on two curves or on other than two constrained edges.
// Each constrained edge keeps its curve's parameters at its ends: the piece of the curve
// between them is the one holding no other vertex of that curve (for the ends of a closed
// curve, which have two parameters).
#include <algorithm>
#include <cmath>
#include <sstream>

#include "tds.hpp"

namespace anisoadapt {
namespace {

std::string edge_text(int64_t a, int64_t b) { return "(" + std::to_string(a) + ", " + std::to_string(b) + ")"; }

// The boundary edges (a, b), a < b, sorted: the real edges of the ghost vertices' faces.
std::vector<std::pair<int64_t, int64_t>> boundary_edges(const Mesh& mesh) {
  std::vector<std::pair<int64_t, int64_t>> out;
  for (int64_t id = mesh.n_real_vertices; id < (int64_t)mesh.by_id.size(); ++id) {
    TDS::Face_circulator fc(mesh.by_id[id]), done = fc;
    do {
      const int g = fc->index(mesh.by_id[id]);
      const int64_t a = fc->vertex(ccw(g))->info().id, b = fc->vertex(cw(g))->info().id;
      out.push_back({std::min(a, b), std::max(a, b)});
    } while (++fc != done);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The listed edges into mesh.constrained (checked); true if one is interior.
bool add_listed_edges(Mesh& mesh, const Geometry& g) {
  const int64_t n = mesh.n_real_vertices, nc = (int64_t)g.curves.size();
  bool interior = false;
  for (size_t k = 0; k < g.edge_curves.size(); ++k) {
    const auto& [a, b, c] = g.edge_curves[k];
    const std::string row = "edge_curves row " + std::to_string(k) + " " + edge_text(a, b) + ": ";
    if (a < 0 || b < 0 || a >= n || b >= n)
      throw std::invalid_argument(row + "vertex index out of range [0, " + std::to_string(n) + ")");
    if (c < 0 || c >= nc)
      throw std::invalid_argument(row + "curve index " + std::to_string(c) + " out of range [0, " +
                                  std::to_string(nc) + ")");
    FH f;
    int i;
    if (a == b || !find_edge(mesh.tds, mesh.by_id[a], mesh.by_id[b], f, i))
      throw std::invalid_argument(row + "not an edge of the mesh");
    if (!mesh.constrained.emplace(Mesh::edge_key(a, b), EdgeConstraint{(int)c}).second)
      throw std::invalid_argument(row + "the edge is listed twice");
    interior |= !Mesh::is_ghost(f) && !Mesh::is_ghost(f->neighbor(i));
  }
  return interior;
}

// Every boundary edge listed (complete), or the unlisted ones frozen; every edge between
// differently labelled triangles listed.
void check_coverage(Mesh& mesh, const Geometry& g) {
  for (const auto& [a, b] : boundary_edges(mesh)) {
    if (mesh.constrained.count(Mesh::edge_key(a, b))) continue;
    if (g.complete)
      throw std::invalid_argument("boundary edge " + edge_text(a, b) +
                                  " is not in edge_curves: with curves every boundary edge must be "
                                  "listed once, with its curve");
    mesh.constrained[Mesh::edge_key(a, b)] = EdgeConstraint{-1};
  }
  if (!mesh.labelled) return;
  for (auto e = mesh.tds.edges_begin(); e != mesh.tds.edges_end(); ++e) {
    const FH f = e->first, h = f->neighbor(e->second);
    if (Mesh::is_ghost(f) || Mesh::is_ghost(h) || f->info() == h->info()) continue;
    const int64_t a = f->vertex(ccw(e->second))->info().id, b = f->vertex(cw(e->second))->info().id;
    if (!mesh.constrained.count(Mesh::edge_key(a, b)))
      throw std::invalid_argument("triangles labelled " + std::to_string(f->info()) + " and " +
                                  std::to_string(h->info()) + " meet at edge " + edge_text(a, b) +
                                  ", which is not in edge_curves (an interface must be listed)");
  }
}

// One (vertex, curve) incidence: where the vertex projects on the curve and the
// parameters it may have there (both ends of a closed curve at its seam).
struct OnCurve {
  int64_t v;
  int curve;
  double t = 0.0, dist = 0.0;
  double cand[2] = {0.0, 0.0};
  int n_cand = 0;
  bool at_end = false;
};

std::vector<OnCurve> incidences(const Mesh& mesh, double mesh_size) {
  std::vector<std::pair<int64_t, int>> pairs;
  for (const auto& [key, c] : mesh.constrained) {
    const auto [a, b] = Mesh::edge_ends(key);
    pairs.push_back({a, c.curve});
    pairs.push_back({b, c.curve});
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<OnCurve> out;
  for (const auto& [v, c] : pairs) {
    OnCurve o{v, c};
    if (c >= 0) {
      const Curve& cv = mesh.curves[c];
      const Vec2 p = Mesh::pos(mesh.by_id[v]);
      const double tol = 1e-6 * cv.size() + 1e-9 * mesh_size;
      o.t = cv.project(p);
      o.dist = norm(cv.evaluate(o.t) - p);
      if (!(o.dist <= tol)) {
        std::ostringstream s;
        s << "vertex " << v << " of a constrained edge is at distance " << o.dist << " from its curve " << c
          << " (tolerance " << tol << ")";
        throw std::invalid_argument(s.str());
      }
      for (double te : {cv.t_start(), cv.t_end()})
        if (norm(cv.evaluate(te) - p) <= tol) o.cand[o.n_cand++] = te;
      // the seam of a periodic curve is no curve end: a vertex there slides (parameter
      // t_start; its two edges hold t_start or t_end, assign_parameters says which)
      o.at_end = o.n_cand > 0 && !cv.periodic();
      if (o.n_cand > 0 && cv.periodic()) o.t = o.cand[0];
      if (o.n_cand == 0) o.cand[o.n_cand++] = o.t;
    }
    out.push_back(o);
  }
  return out;
}

// The parameters of each constrained edge's ends: of the candidates, those whose piece of
// curve holds the fewest other vertices of the curve (none, in a consistent input), then
// the shortest. On a periodic curve the piece may also run across the seam, from the
// larger parameter to the smaller one plus a period.
void assign_parameters(Mesh& mesh, const std::vector<OnCurve>& on) {
  std::vector<std::vector<double>> inside(mesh.curves.size());  // single parameters, sorted
  for (const OnCurve& o : on)
    if (o.curve >= 0 && o.n_cand == 1) inside[o.curve].push_back(o.cand[0]);
  for (auto& v : inside) std::sort(v.begin(), v.end());
  auto find = [&](int64_t v, int c) {
    return *std::lower_bound(on.begin(), on.end(), std::make_pair(v, c), [](const OnCurve& o, const auto& k) {
      return std::make_pair(o.v, o.curve) < k;
    });
  };
  for (auto& [key, ec] : mesh.constrained) {
    if (ec.curve < 0) continue;
    const auto [a, b] = Mesh::edge_ends(key);
    const OnCurve &oa = find(a, ec.curve), &ob = find(b, ec.curve);
    const auto& ts = inside[ec.curve];
    const Curve& curve = mesh.curves[ec.curve];
    long best_count = -1;
    double best_span = 0.0;
    for (int i = 0; i < oa.n_cand; ++i)
      for (int j = 0; j < ob.n_cand; ++j) {
        const double lo = std::min(oa.cand[i], ob.cand[j]), hi = std::max(oa.cand[i], ob.cand[j]);
        if (!(hi > lo)) continue;
        const auto below = std::upper_bound(ts.begin(), ts.end(), lo), above = std::lower_bound(ts.begin(), ts.end(), hi);
        auto offer = [&](long count, double span, double ta, double tb) {
          if (best_count < 0 || count < best_count || (count == best_count && span < best_span))
            best_count = count, best_span = span, ec.t_lo = ta, ec.t_hi = tb;
        };
        offer(above - below, hi - lo, oa.cand[i], ob.cand[j]);
        if (!curve.periodic()) continue;
        // across the seam: from hi to lo + period (the end at lo takes the shifted value)
        const double P = curve.period();
        const long outside = (long)(ts.end() - std::upper_bound(ts.begin(), ts.end(), hi)) +
                             (long)(std::lower_bound(ts.begin(), ts.end(), lo) - ts.begin());
        const bool a_low = oa.cand[i] == lo;
        offer(outside, lo + P - hi, a_low ? lo + P : oa.cand[i], a_low ? ob.cand[j] : lo + P);
      }
    if (best_count != 0)
      throw std::invalid_argument("edge " + edge_text(a, b) + " of curve " + std::to_string(ec.curve) +
                                  ": no piece of the curve between its ends is free of the curve's other "
                                  "vertices (a closed curve that is not periodic needs a vertex at its start)");
  }
}

}  // namespace

void Mesh::apply_curves(const Geometry& g) {
  curves = g.curves;
  interfaces = add_listed_edges(*this, g);
  check_coverage(*this, g);
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (int64_t id = 0; id < n_real_vertices; ++id) {
    const Vec2 p = pos(by_id[id]);
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  const std::vector<OnCurve> on = incidences(*this, std::hypot(x1 - x0, y1 - y0));
  for (const Curve& c : curves) curved |= c.kind() != Curve::line;
  if (curved) param.assign(by_id.size(), 0.0);
  std::vector<int> count(n_real_vertices, 0);
  for (const auto& [key, c] : constrained) {
    const auto [a, b] = edge_ends(key);
    ++count[a], ++count[b];
  }
  // corners and snapped positions, per vertex (its incidences are consecutive in `on`)
  std::vector<std::pair<int64_t, Vec2>> moves;
  for (size_t k = 0, e = 0; k < on.size(); k = e) {
    bool at_end = false, frozen = false;
    for (e = k; e < on.size() && on[e].v == on[k].v; ++e) at_end |= on[e].at_end, frozen |= on[e].curve < 0;
    VH v = by_id[on[k].v];
    const bool corner = count[on[k].v] != 2 || e - k > 1 || at_end || frozen;
    v->info().corner = corner;
    v->info().curve = corner ? -1 : on[k].curve;
    if (!corner && curved) param[on[k].v] = on[k].t;
    if (frozen) continue;  // a frozen vertex stays where it is
    // a corner goes to the first curve end it is at, else onto its first curve
    // (a line's inner vertex by its orthogonal projection, exact on axis-aligned lines: a
    // vertex on such a side does not move)
    const Curve& first = curves[on[k].curve];
    Vec2 target = first.kind() == Curve::line ? first.line_projection(pos(v)) : first.evaluate(on[k].t);
    for (size_t j = k; j < e; ++j)
      if (on[j].at_end) {
        target = curves[on[j].curve].evaluate(on[j].cand[0]);
        break;
      }
    if (target.x != pos(v).x || target.y != pos(v).y) moves.push_back({on[k].v, target});
  }
  assign_parameters(*this, on);
  for (const auto& [id, p] : moves) by_id[id]->set_point(Point(p.x, p.y));
  for (const auto& [id, p] : moves) {
    TDS::Face_circulator fc(by_id[id]), done = fc;
    do {
      if (is_ghost(fc) || positive(pos(fc->vertex(0)), pos(fc->vertex(1)), pos(fc->vertex(2)))) continue;
      throw std::invalid_argument("snapping vertex " + std::to_string(id) + " onto its curve turns the triangle (" +
                                  std::to_string(fc->vertex(0)->info().id) + ", " +
                                  std::to_string(fc->vertex(1)->info().id) + ", " +
                                  std::to_string(fc->vertex(2)->info().id) + ") clockwise or flat");
    } while (++fc != done);
  }
}

void Mesh::derive_interfaces() {
  // the interface edges, (a, b) and (b, a), sorted: adjacency rows per vertex
  std::vector<std::pair<int64_t, int64_t>> half;
  for (auto e = tds.edges_begin(); e != tds.edges_end(); ++e) {
    const FH f = e->first, h = f->neighbor(e->second);
    if (is_ghost(f) || is_ghost(h) || f->info() == h->info()) continue;
    const int64_t a = f->vertex(ccw(e->second))->info().id, b = f->vertex(cw(e->second))->info().id;
    half.push_back({a, b});
    half.push_back({b, a});
  }
  if (half.empty()) return;
  interfaces = true;
  std::sort(half.begin(), half.end());
  std::vector<int64_t> start(n_real_vertices + 1, 0);
  for (const auto& [a, b] : half) ++start[a + 1];
  for (int64_t v = 0; v < n_real_vertices; ++v) start[v + 1] += start[v];
  // corners: on the boundary too, on other than two interface edges, or where it turns
  auto degree = [&](int64_t v) { return start[v + 1] - start[v]; };
  for (int64_t v = 0; v < n_real_vertices; ++v) {
    if (degree(v) == 0) continue;
    VertexInfo& iv = by_id[v]->info();
    const bool turns = degree(v) == 2 && boundary_turns(pos(by_id[half[start[v]].second]), pos(by_id[v]),
                                                        pos(by_id[half[start[v] + 1].second]));
    if (on_curve(by_id[v]) || degree(v) != 2 || turns) iv.corner = true, iv.curve = -1;
  }
  // chains between corners, from each corner in id order; then loops with no corner,
  // from their smallest vertex (made a corner)
  std::vector<char> done(half.size(), 0);
  auto walk = [&](int64_t from, size_t h) {
    std::vector<int64_t> chain{from};
    for (int64_t prev = from, cur = half[h].second;; ) {
      done[h] = 1;
      const auto back = std::lower_bound(half.begin(), half.end(), std::make_pair(cur, prev));
      done[back - half.begin()] = 1;
      chain.push_back(cur);
      if (by_id[cur]->info().corner) break;
      h = half[start[cur]].second == prev ? start[cur] + 1 : start[cur];
      prev = cur, cur = half[h].second;
    }
    const int c = (int)curves.size();
    curves.push_back(Curve::make_line(pos(by_id[chain.front()]), pos(by_id[chain.back()])));
    for (size_t k = 0; k + 1 < chain.size(); ++k) {
      set_constraint(by_id[chain[k]], by_id[chain[k + 1]], c, 0.0, 0.0);
      if (k > 0) by_id[chain[k]]->info().curve = c;
    }
  };
  for (int pass = 0; pass < 2; ++pass)
    for (int64_t v = 0; v < n_real_vertices; ++v)
      for (int64_t h = start[v]; h < start[v + 1]; ++h) {
        if (done[h]) continue;
        if (pass == 1) by_id[v]->info().corner = true, by_id[v]->info().curve = -1;
        if (by_id[v]->info().corner) walk(v, (size_t)h);
      }
}

}  // namespace anisoadapt
