// Split: every edge longer than max_length_desired (sqrt 2) in the metric is cut at its
// metric midpoint, in waves (all long edges in vertex-id order, then the long edges those
// splits made) until the iteration has grown the vertex count by half, each re-checked
// when its turn comes (it may be gone by then). The new vertex gets the interpolation
// (RemeshOptions::metric_interpolation) of the end metrics; a constrained edge's midpoint is
// put on its curve (projected with the parameters between the ends'), and a constrained
// edge whose chord is farther than RemeshOptions::hausdorff from its curve is split even
// if it is short.
// A split is skipped if a new triangle would not be positively oriented (exact predicate).
// After the loop, split_large_triangles cuts the longest side of every triangle whose size
// 3 rho^2 in the metric exceeds RemeshOptions::max_size (rho: radius of its smallest
// enclosing disc), largest first, in up to 3 waves.
// Refs: CGAL PMP split_long_edges; Alauzet & Loseille (2016) for the metric midpoint.
#include <algorithm>
#include <cmath>

#include "operations.hpp"

namespace anisoadapt {
namespace {

struct Candidate {  // 12 bytes: queues hold up to about one per edge
  float length;
  uint32_t a, b;
  bool operator<(const Candidate& o) const {
    return length < o.length || (length == o.length && (a > o.a || (a == o.a && b > o.b)));
  }
};

// A constrained edge whose chord is too far from its curve (RemeshOptions::hausdorff).
bool too_far(const Mesh& mesh, VH a, VH b) {
  if (!(mesh.hausdorff > 0.0) || !mesh.curved) return false;
  const EdgeConstraint* c = mesh.constraint(a, b);
  return c && mesh.chord_deviation(*c) > mesh.hausdorff;
}

// Candidates are keyed by (smaller id, larger id): CGAL's edge iterator picks an edge's
// face by address, and the split point must not depend on that (determinism).
void push_if_long(const Mesh& mesh, std::vector<Candidate>& queue, VH a, VH b, double max_length) {
  if (a->info().ghost || b->info().ghost) return;
  if (a->info().id > b->info().id) std::swap(a, b);
  const double l = mesh.edge_length(a, b);
  if (l > max_length || too_far(mesh, a, b))
    queue.push_back({(float)l, (uint32_t)a->info().id, (uint32_t)b->info().id});
}

// Puts the split point p (parameter t along the chord) of constrained edge (a, b) on its
// curve; false for a frozen edge.
bool onto_curve(const Mesh& mesh, const EdgeConstraint& on, VH a, VH b, double t, Vec2& p, double& tp) {
  if (on.curve < 0) return false;
  const Curve& curve = mesh.curves[on.curve];
  if (curve.kind() == Curve::line) {
    p = curve.line_projection(p);
    return true;
  }
  const auto [ta, tb] = Mesh::params(on, a, b);
  tp = curve.project_local(p, ta, tb, ta + t * (tb - ta));
  p = curve.evaluate(tp);
  return true;
}

// Splits edge (a, b); with min_angle > 0, only if no new triangle has an angle below
// min(min_angle, the smallest angle of the triangles it replaces) (radians).
bool try_split(Mesh& mesh, VH a, VH b, std::vector<Candidate>* next, double max_len = 0.0,
               double min_angle = 0.0) {
  FH f;
  int i;
  if (!find_edge(mesh.tds, a, b, f, i)) return false;
  FH g = f->neighbor(i);
  const bool boundary = Mesh::is_ghost(f) || Mesh::is_ghost(g);
  const Vec2 pa = Mesh::pos(a), pb = Mesh::pos(b), e = pb - pa;
  const double la = length(a->info().m, e), lb = length(b->info().m, e);
  const double t = split_parameter(mesh.edge_formula, la, lb);
  Vec2 p = pa + t * e;
  const EdgeConstraint* on = boundary || mesh.interfaces ? mesh.constraint(a, b) : nullptr;
  double tp = 0.0;
  if (boundary && !on) return false;
  if (on && !onto_curve(mesh, *on, a, b, t, p, tp)) return false;
  // New triangles (a, p, c) and (p, b, c) for each real side with apex c.
  for (FH h : {f, g}) {
    if (Mesh::is_ghost(h)) continue;
    const int k = (h == f) ? i : mesh.tds.mirror_index(f, i);
    const Vec2 c = Mesh::pos(h->vertex(k));
    const Vec2 u = Mesh::pos(h->vertex(ccw(k))), w = Mesh::pos(h->vertex(cw(k)));
    if (!positive(u, p, c) || !positive(p, w, c)) return false;
    if (min_angle > 0.0 &&
        std::min(smallest_angle(u, p, c), smallest_angle(p, w, c)) <
            std::min(min_angle, smallest_angle(u, w, c)))
      return false;
  }
  const double wts[2] = {1.0 - t, t};
  const Metric2 ends[2] = {a->info().m, b->info().m};
  const VH apex_f = f->vertex(i), apex_g = g->vertex(mesh.tds.mirror_index(f, i));
  VH v = mesh.split_edge(f, i, p, interpolate_metric(mesh.metric_interpolation, ends, wts, 2), on, tp);
  if (next)  // the new edges that are still long, for the next wave
    for (VH x : {a, b, apex_f, apex_g}) push_if_long(mesh, *next, v, x, max_len);
  return true;
}

}  // namespace

// Parameter t in [0, 1] that cuts the edge into halves of equal length (edge_length) when
// v^T M v varies linearly from la^2 to lb^2 along it (the linear interpolation of the end
// metrics): at t it is q = la^2 + (lb^2 - la^2) t, the first half measures
// t sqrt((la^2 + q) / 2) and the second (1 - t) sqrt((q + lb^2) / 2). Bisection: the
// difference of the halves grows with t.
static double metric_midpoint_mean(double la, double lb) {
  const double A = la * la, B = lb * lb;
  if (!(A > 0.0 || B > 0.0) || std::fabs(A - B) <= 1e-12 * (A + B)) return 0.5;
  double lo = 0.0, hi = 1.0;
  for (int k = 0; k < 40; ++k) {
    const double t = 0.5 * (lo + hi), q = A + (B - A) * t;
    if (t * t * (A + q) < (1.0 - t) * (1.0 - t) * (q + B)) lo = t;
    else hi = t;
  }
  return 0.5 * (lo + hi);
}

// The same for the geometric formula: the unit length varies geometrically from la to lb.
static double metric_midpoint_geometric(double la, double lb) {
  if (la <= 0.0 || lb <= 0.0) return 0.5;
  const double r = lb / la;
  if (std::fabs(r - 1.0) < 1e-6) return 0.5;
  return std::log(0.5 * (1.0 + r)) / std::log(r);
}

double split_parameter(EdgeLength formula, double la, double lb) {
  return formula == EdgeLength::mean ? metric_midpoint_mean(la, lb) : metric_midpoint_geometric(la, lb);
}


MeshArrays split_edges(const MeshArrays& in, const std::vector<std::array<int64_t, 2>>& edges,
                       double min_angle_deg, long long& count, const Geometry* geometry,
                       GeometryOut* geometry_out) {
  Mesh mesh(in, {}, geometry);
  count = 0;
  // Every listed pair must be an edge of the input; one that an earlier split in this
  // call already cut (or a duplicate) is skipped.
  require_edges(mesh, (int64_t)in.points.size(), edges);
  for (const auto& e : edges) {
    VH a = mesh.by_id[std::min(e[0], e[1])], b = mesh.by_id[std::max(e[0], e[1])];
    // false if gone, if it would invert or if it breaks the angle floor
    if (try_split(mesh, a, b, nullptr, 0.0, min_angle_deg * M_PI / 180.0)) ++count;
  }
  return mesh.to_arrays(geometry_out);
}

void require_edges(const Mesh& mesh, int64_t n, const std::vector<std::array<int64_t, 2>>& edges) {
  for (const auto& e : edges) {
    if (e[0] < 0 || e[1] < 0 || e[0] >= n || e[1] >= n)
      throw std::invalid_argument("pair (" + std::to_string(e[0]) + ", " + std::to_string(e[1]) +
                                  ") has an index out of range");
    FH f;
    int i;
    if (!find_edge(mesh.tds, mesh.by_id[e[0]], mesh.by_id[e[1]], f, i))
      throw std::invalid_argument("(" + std::to_string(e[0]) + ", " + std::to_string(e[1]) +
                                  ") is not an edge of the mesh");
  }
}

long long split_long_edges(Mesh& mesh, const RemeshOptions& opts, long long since) {
  // In waves: every long edge in vertex-id order, then the long edges those splits made,
  // in the order they were made, so new vertices sit in memory next to their parent
  // edge's. Once the iteration has grown the vertex count by half, the rest waits for the
  // next iteration, after collapse, swap and smoothing: refining far in one go overshoots
  // the count (1M triangles of f2 from an 82k start: 270k collapses undoing splits,
  // peak memory +209 MB; with this bound 140k and +175 MB).
  std::vector<Candidate> wave, next;
  mesh.for_each_edge_changed_since(since, [&](VH a, VH b) {
    push_if_long(mesh, wave, a, b, opts.max_length_desired);
  });
  const long long bound = mesh.n_real_vertices + mesh.n_real_vertices / 2;
  long long count = 0;
  while (!wave.empty() && mesh.n_real_vertices < bound) {
    for (const Candidate& c : wave) {
      if (mesh.at_vertex_cap(opts) || mesh.poll()) return count;
      VH a = mesh.by_id[c.a], b = mesh.by_id[c.b];
      // Re-check: the edge may have been split already.
      if (try_split(mesh, a, b, &next, opts.max_length_desired)) ++count;
    }
    wave.swap(next);
    next.clear();
  }
  return count;
}

namespace {

// 3 rho^2 of a triangle whose sides measure la, lb, lc in the metric, rho the radius of its
// smallest enclosing disc: the circumradius if it is acute, half its longest side if not
// (or if the lengths make no triangle). 1 for the unit equilateral, L^2 for the
// equilateral of side L; for M = k|H| with H constant and definite, the triangle's
// interpolation error over that of the unit triangle.
double size_of(double la, double lb, double lc) {
  const double a = la * la, b = lb * lb, c = lc * lc, longest = std::max(a, std::max(b, c));
  const double area16 = 2.0 * (a * b + b * c + c * a) - (a * a + b * b + c * c);  // 16 area^2
  if (2.0 * longest >= a + b + c || !(area16 > 0.0)) return 0.75 * longest;
  return 3.0 * a * b * c / area16;
}

struct Large {
  double size;
  uint32_t a, b;  // the longest side, smaller id first
  bool operator<(const Large& o) const {
    return size > o.size || (size == o.size && (a < o.a || (a == o.a && b < o.b)));
  }
};

// The size of real face f and its longest side.
Large face_size(const Mesh& mesh, FH f) {
  VH v[3] = {f->vertex(0), f->vertex(1), f->vertex(2)};
  double l[3];
  for (int k = 0; k < 3; ++k) l[k] = mesh.edge_length(v[(k + 1) % 3], v[(k + 2) % 3]);
  const int k = (l[0] >= l[1] && l[0] >= l[2]) ? 0 : (l[1] >= l[2] ? 1 : 2);
  uint32_t a = (uint32_t)v[(k + 1) % 3]->info().id, b = (uint32_t)v[(k + 2) % 3]->info().id;
  if (a > b) std::swap(a, b);
  return {size_of(l[0], l[1], l[2]), a, b};
}

}  // namespace

long long split_large_triangles(Mesh& mesh, const RemeshOptions& opts) {
  if (!(opts.max_size > 0.0)) return 0;
  long long count = 0;
  std::vector<Large> large;
  for (int wave = 0; wave < 3; ++wave) {
    large.clear();
    for (auto f = mesh.tds.faces_begin(); f != mesh.tds.faces_end(); ++f) {
      if (Mesh::is_ghost(f)) continue;
      const Large t = face_size(mesh, f);
      if (t.size > opts.max_size) large.push_back(t);
    }
    if (large.empty()) break;
    std::sort(large.begin(), large.end());  // largest first, ties by ids (determinism)
    long long made = 0;
    for (const Large& t : large) {
      if (mesh.at_vertex_cap(opts) || mesh.poll()) return count + made;
      VH a = mesh.by_id[t.a], b = mesh.by_id[t.b];
      // Re-check: an earlier split may have cut the edge or the triangles on it.
      FH f;
      int i;
      if (!find_edge(mesh.tds, a, b, f, i)) continue;
      FH g = f->neighbor(i);
      const bool still = (!Mesh::is_ghost(f) && face_size(mesh, f).size > opts.max_size) ||
                         (!Mesh::is_ghost(g) && face_size(mesh, g).size > opts.max_size);
      if (still && try_split(mesh, a, b, nullptr)) ++made;
    }
    count += made;
    if (made == 0) break;
  }
  return count;
}

}  // namespace anisoadapt
