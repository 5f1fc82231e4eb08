// Smooth: each vertex but corners moves towards the point where its edges have unit
// metric length (the average over its neighbours x_j of x_j + (v - x_j) / L_j, a
// metric-weighted spring relaxation), with relaxation 1, 1/2, 1/4. A move is accepted
// only if every triangle of the ball stays positively oriented (exact predicate) and
// either the worst quality of the ball improves or the spring energy sum (L - 1)^2 of its
// edges (the paper's objective) decreases with the worst quality kept above
// min_quality_smoothing. Vertices inside a curve slide along it (slide_on_curve); the
// moved vertex's metric is interpolated (RemeshOptions::metric_interpolation) in the old
// ball, or along the curve.
// Refs: Bossen & Heckbert (1996) spring smoothing; Omega_h/CGAL tangential relaxation.
#include <vector>

#include "operations.hpp"

namespace anisoadapt {
namespace {

constexpr double kMinGain = 1e-3;  // smallest quality gain / relative energy drop
constexpr int kMaxValence = 64;    // vertices with more neighbours are left in place

// v's neighbours in CCW order, copied once per visit; face k is (v, x[k], x[k + 1]),
// real unless one of the two is a ghost.
struct Ball {
  int n = 0;
  Vec2 x[kMaxValence];
  const VertexInfo* info[kMaxValence];
  bool real(int k) const { return !info[k]->ghost && !info[(k + 1) % n]->ghost; }
};

bool gather(VH v, Ball& ball) {
  TDS::Vertex_circulator vc(v), done = vc;
  do {
    if (ball.n == kMaxValence) return false;
    ball.x[ball.n] = Mesh::pos(vc);
    ball.info[ball.n++] = &vc->info();
  } while (++vc != done);
  return ball.n >= 2;
}

// Interpolation (linear or log-Euclidean) of the metric at p inside the (unmoved) ball of v at pv.
Metric2 metric_in_ball(const Ball& ball, Vec2 pv, const VertexInfo& iv, Vec2 p,
                       MetricInterpolation how) {
  for (int k = 0; k < ball.n; ++k) {
    if (!ball.real(k)) continue;
    const int k1 = (k + 1) % ball.n;
    const Vec2 a = pv, b = ball.x[k], c = ball.x[k1];
    const double area = cross(b - a, c - a);
    double w[3] = {cross(b - p, c - p) / area, cross(c - p, a - p) / area, 0.0};
    w[2] = 1.0 - w[0] - w[1];
    if (w[0] < -1e-12 || w[1] < -1e-12 || w[2] < -1e-12) continue;
    const Metric2 m[3] = {iv.m, ball.info[k]->m, ball.info[k1]->m};
    return interpolate_metric(how, m, w, 3);
  }
  return iv.m;
}

// Sum over v's edges of (L - 1)^2 with v at p and metric m: the paper's spring energy.
double ball_energy_at(const Ball& ball, Vec2 p, const Metric2& m, EdgeLength how) {
  double e = 0.0;
  for (int k = 0; k < ball.n; ++k) {
    if (ball.info[k]->ghost) continue;
    const Vec2 d = ball.x[k] - p;
    const double l = anisoadapt::edge_length(how, m, ball.info[k]->m, d);
    e += (l - 1.0) * (l - 1.0);
  }
  return e;
}

// Worst quality of v's ball with v at p and metric m, or -1 if a triangle inverts
// (with `check`: exact orientation predicate).
double ball_quality_at(const Ball& ball, Vec2 p, const Metric2& m, bool check) {
  double q = 1e300;
  for (int k = 0; k < ball.n; ++k) {
    if (!ball.real(k)) continue;
    const int k1 = (k + 1) % ball.n;
    const Vec2 pu = ball.x[k], pw = ball.x[k1];
    if (check && !positive(p, pu, pw)) return -1.0;
    q = std::min(q, quality(p, pu, pw, maxdet(m, ball.info[k]->m, ball.info[k1]->m)));
  }
  return q;
}

// The first of the moves towards the target, relaxation omega = 1, 1/2, 1/4, worth making
// (see the file's header). `at(omega, c, t)` gives the candidate position c (and its
// curve parameter t; false: not allowed), `metric_at(c, t)` its metric, `apply(c, t, m)`
// makes the move.
template <class At, class MetricAt, class Apply>
bool first_good_move(const Mesh& mesh, VH v, const Ball& ball, double floor_q, double min_move, At&& at,
                     MetricAt&& metric_at, Apply&& apply) {
  const VertexInfo& iv = v->info();
  const Vec2 p = Mesh::pos(v);
  double old_q = -2.0, old_e = -1.0;  // computed when first needed
  for (double omega : {1.0, 0.5, 0.25}) {
    Vec2 c;
    double t = 0.0;
    if (!at(omega, c, t)) continue;
    // Moves shorter than min_move in the metric, or gaining less than kMinGain, are not
    // worth it: without these bounds nearly every vertex creeps at every sweep.
    if (length(iv.m, c - p) < min_move) break;
    const Metric2 m = metric_at(c, t);
    const double q = ball_quality_at(ball, c, m, true);
    if (q < 0.0) continue;
    if (old_q < -1.0) old_q = ball_quality_at(ball, p, iv.m, false);
    // Accept a better worst quality, or a lower length energy that keeps the worst
    // quality above the floor (so that a change of size alone moves vertices too).
    bool accept = q > old_q + kMinGain;
    if (!accept && q >= std::min(old_q, floor_q)) {
      if (old_e < 0.0) old_e = ball_energy_at(ball, p, iv.m, mesh.edge_formula);
      accept = ball_energy_at(ball, c, m, mesh.edge_formula) < old_e * (1.0 - kMinGain);
    }
    if (accept) {
      apply(c, t, m);
      return true;
    }
  }
  return false;
}

// A vertex sliding on a curve that is not a line: the target projected onto the piece of
// the curve between its two curve neighbours, the moves made in the curve's parameter,
// the metric interpolated between the vertex's and that of the neighbour it moves
// towards; no move makes a chord deviate more than RemeshOptions::hausdorff (or more than
// before).
bool slide_on_curve(Mesh& mesh, VH v, const Ball& ball, Vec2 target, double floor_q, double min_move) {
  VH nb[2];
  double tn[2];
  if (!mesh.curve_neighbours(v, nb, tn)) return false;
  const Curve& curve = mesh.curves[v->info().curve];
  const double tv = mesh.param[v->info().id], tt = curve.project_local(target, tn[0], tn[1], tv);
  auto deviation = [&](double t) {
    return std::max(curve.chord_deviation(tn[0], t), curve.chord_deviation(t, tn[1]));
  };
  const double old_dev = mesh.hausdorff > 0.0 ? deviation(tv) : 0.0;
  auto at = [&](double omega, Vec2& c, double& t) {
    t = tv + omega * (tt - tv);
    c = curve.evaluate(t);
    if (!(mesh.hausdorff > 0.0)) return true;
    const double dev = deviation(t);
    return dev <= mesh.hausdorff || dev <= old_dev;
  };
  auto metric_at = [&](Vec2, double t) {
    const int k = (tn[1] - tv) * (t - tv) > 0.0 ? 1 : 0;  // the neighbour it moves towards
    const double w = std::clamp((t - tv) / (tn[k] - tv), 0.0, 1.0);
    const Metric2 m[2] = {v->info().m, nb[k]->info().m};
    const double wts[2] = {1.0 - w, w};
    return interpolate_metric(mesh.metric_interpolation, m, wts, 2);
  };
  auto apply = [&](Vec2 c, double t, const Metric2& m) {
    mesh.slide(v, c, t);
    mesh.set_metric(v, m);
  };
  return first_good_move(mesh, v, ball, floor_q, min_move, at, metric_at, apply);
}

bool smooth_vertex(Mesh& mesh, VH v, double floor_q, double min_move) {
  Ball ball;
  if (!gather(v, ball)) return false;
  const VertexInfo& iv = v->info();
  const Vec2 p = Mesh::pos(v);
  Vec2 target{0.0, 0.0};
  int n = 0;
  for (int k = 0; k < ball.n; ++k) {
    if (ball.info[k]->ghost) continue;
    const Vec2 d = ball.x[k] - p;
    const double l = anisoadapt::edge_length(mesh.edge_formula, iv.m, ball.info[k]->m, d);
    if (!(l > 0.0)) continue;
    target = target + (ball.x[k] + (-1.0 / l) * d);
    ++n;
  }
  if (n == 0) return false;
  target = (1.0 / n) * target;
  const Curve* line = nullptr;  // the line a sliding vertex projects onto
  if (iv.curve >= 0) {
    line = &mesh.curves[iv.curve];
    if (line->kind() != Curve::line) return slide_on_curve(mesh, v, ball, target, floor_q, min_move);
    target = line->line_projection(target);
  }
  auto at = [&](double omega, Vec2& c, double&) {
    c = p + omega * (target - p);
    if (line) c = line->line_projection(c);
    return true;
  };
  auto metric_at = [&](Vec2 c, double) { return metric_in_ball(ball, p, iv, c, mesh.metric_interpolation); };
  auto apply = [&](Vec2 c, double, const Metric2& m) {
    v->set_point(Point(c.x, c.y));
    mesh.set_metric(v, m);
  };
  return first_good_move(mesh, v, ball, floor_q, min_move, at, metric_at, apply);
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
  // Each vertex keeps its own stamp (last_smoothed) and is visited only if its ball
  // changed after it (ball_changed). Scanning every ball for that is a random walk over
  // the whole mesh, so candidates are first marked from the vertices changed since the
  // previous pass began (a superset: any change the exact test sees is that recent),
  // then filtered by the exact test; a move marks its own ball for the rest of the pass.
  long long count = 0;
  const size_t n = mesh.by_id.size();
  mesh.last_smoothed.resize(n, 0);
  std::vector<char> mark(n, 0);
  for (int step = 0; step < steps; ++step) {
    const long long since = mesh.smooth_pass_start;
    mesh.smooth_pass_start = mesh.tick;
    for (size_t id = 0; id < n; ++id) {
      if (!mesh.alive[id] || mesh.last_change[id] <= since) continue;
      mark[id] = 1;
      TDS::Vertex_circulator vc(mesh.by_id[id]), done = vc;
      do mark[vc->info().id] = 1; while (++vc != done);
    }
    for (size_t id = 0; id < n && !mesh.poll(); ++id) {
      if (!mark[id]) continue;
      mark[id] = 0;
      if (!mesh.alive[id]) continue;
      VH v = mesh.by_id[id];
      if (v->info().ghost || v->info().corner) continue;
      if (!ball_changed(mesh, v)) continue;
      mesh.last_smoothed[id] = mesh.tick;  // before the move: a moved vertex is visited again
      if (smooth_vertex(mesh, v, opts.min_quality_smoothing, min_move)) {
        mesh.touch(v);
        ++count;
        mark[id] = 1;  // for the next pass (it was just moved)
        TDS::Vertex_circulator vc(v), done = vc;
        do mark[vc->info().id] = 1; while (++vc != done);
      }
    }
  }
  return count;
}

}  // namespace anisoadapt
