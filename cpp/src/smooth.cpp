// Smooth: each vertex but corners moves towards the point where its edges have unit
// metric length (the average over its neighbours x_j of x_j + (v - x_j) / L_j, a
// metric-weighted spring relaxation), with relaxation 1, 1/2, 1/4. A move is accepted
// only if every triangle of the ball stays positively oriented (exact predicate) and
// either the worst quality of the ball improves or the spring energy sum (L - 1)^2 of its
// edges (the paper's objective) decreases with the worst quality kept above
// min_quality_smoothing. Boundary vertices slide along their segment. The
// moved vertex's metric is the log-Euclidean interpolation in the old ball.
// Refs: Bossen & Heckbert (1996) spring smoothing; Omega_h/CGAL tangential relaxation.
#include <vector>

#include "operations.hpp"

namespace anisoadapt {
namespace {

constexpr double kMinGain = 1e-3;  // smallest quality gain / relative energy drop

// Log-Euclidean interpolation of the metric at p inside v's (unmoved) ball.
Metric2 metric_in_ball(VH v, Vec2 p) {
  TDS::Face_circulator fc(v), done = fc;
  do {
    if (Mesh::is_ghost(fc)) continue;
    const Vec2 a = Mesh::pos(fc->vertex(0)), b = Mesh::pos(fc->vertex(1)), c = Mesh::pos(fc->vertex(2));
    const double area = cross(b - a, c - a);
    double w[3] = {cross(b - p, c - p) / area, cross(c - p, a - p) / area, 0.0};
    w[2] = 1.0 - w[0] - w[1];
    if (w[0] < -1e-12 || w[1] < -1e-12 || w[2] < -1e-12) continue;
    const Metric2 logs[3] = {fc->vertex(0)->info().logm, fc->vertex(1)->info().logm,
                             fc->vertex(2)->info().logm};
    return interpolate_log(logs, w, 3);
  } while (++fc != done);
  return v->info().m;
}

// Sum over v's edges of (L - 1)^2 with v at p and metric m: the paper's spring energy.
double ball_energy_at(VH v, Vec2 p, const Metric2& m) {
  double e = 0.0;
  TDS::Vertex_circulator vc(v), done = vc;
  do {
    if (vc->info().ghost) continue;
    const Vec2 d = Mesh::pos(vc) - p;
    const double l = anisoadapt::edge_length(length(m, d), length(vc->info().m, d));
    e += (l - 1.0) * (l - 1.0);
  } while (++vc != done);
  return e;
}

// Worst quality of v's ball with v at p and metric m, or -1 if a triangle inverts.
double ball_quality_at(VH v, Vec2 p, const Metric2& m) {
  double q = 1e300;
  TDS::Face_circulator fc(v), done = fc;
  do {
    if (Mesh::is_ghost(fc)) continue;
    const int j = fc->index(v);
    VH u = fc->vertex(ccw(j)), w = fc->vertex(cw(j));
    const Vec2 pu = Mesh::pos(u), pw = Mesh::pos(w);
    if (!positive(p, pu, pw)) return -1.0;
    q = std::min(q, quality(p, pu, pw, maxdet(m, u->info().m, w->info().m)));
  } while (++fc != done);
  return q;
}

bool smooth_vertex(Mesh& mesh, VH v, double floor_q, double min_move) {
  const Vec2 p = Mesh::pos(v);
  Vec2 target{0.0, 0.0};
  int n = 0;
  TDS::Vertex_circulator vc(v), done = vc;
  do {
    if (vc->info().ghost) continue;
    const double l = Mesh::edge_length(v, vc);
    if (!(l > 0.0)) continue;
    const Vec2 x = Mesh::pos(vc);
    target = target + (x + (1.0 / l) * (p - x));
    ++n;
  } while (++vc != done);
  if (n == 0) return false;
  target = (1.0 / n) * target;
  const int segment = v->info().segment;
  if (segment >= 0) target = mesh.project(segment, target);
  const double old_q = Mesh::ball_min_quality(v);
  const double old_e = ball_energy_at(v, p, v->info().m);
  for (double omega : {1.0, 0.5, 0.25}) {
    Vec2 c = p + omega * (target - p);
    if (segment >= 0) c = mesh.project(segment, c);
    // Moves shorter than min_move in the metric, or gaining less than kMinGain, are not
    // worth it: without these bounds nearly every vertex creeps at every sweep.
    if (length(v->info().m, c - p) < min_move) break;
    const Metric2 m = metric_in_ball(v, c);
    const double q = ball_quality_at(v, c, m);
    // Accept a better worst quality, or a lower length energy that keeps the worst
    // quality above the floor (so that a change of size alone moves vertices too).
    const bool better_q = q > old_q + kMinGain;
    const bool better_e = q >= std::min(old_q, floor_q) && ball_energy_at(v, c, m) < old_e * (1.0 - kMinGain);
    if (better_q || better_e) {
      v->set_point(Point(c.x, c.y));
      mesh.set_metric(v, m);
      return true;
    }
  }
  return false;
}

// True if v or a neighbour changed since v was last visited: otherwise the result of
// smoothing v would be the same as last time (no move).
bool ball_changed(const Mesh& mesh, VH v) {
  const long long seen = mesh.last_smoothed[v->info().id];
  if (mesh.changed_since(v, seen)) return true;
  TDS::Vertex_circulator vc(v), done = vc;
  do {
    if (mesh.changed_since(vc, seen)) return true;
  } while (++vc != done);
  return false;
}

}  // namespace

long long smooth_vertices(Mesh& mesh, const RemeshOptions& opts, long long /*since*/,
                          double min_move, int steps) {
  // Each vertex keeps its own stamp (last_smoothed): a finer test than `since`.
  long long count = 0;
  mesh.last_smoothed.resize(mesh.by_id.size(), 0);
  for (int step = 0; step < steps; ++step) {
    for (size_t id = 0; id < mesh.by_id.size() && !mesh.poll(); ++id) {
      if (!mesh.alive[id]) continue;
      VH v = mesh.by_id[id];
      if (v->info().ghost || v->info().corner) continue;
      if (!ball_changed(mesh, v)) continue;
      mesh.last_smoothed[id] = mesh.tick;  // before the move: a moved vertex is visited again
      if (smooth_vertex(mesh, v, opts.min_quality_smoothing, min_move)) {
        mesh.touch(v);
        ++count;
      }
    }
  }
  return count;
}

}  // namespace anisoadapt
