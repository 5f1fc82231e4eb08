// A curve of the geometry a mesh lives on (issue 16): a straight line, a circular arc or a
// cubic Hermite spline, the value type shared by the remesher, the listed-edge operations
// and the Polisher. Its encoding across the binding, `(kind, data)`, is the Python side's
// (anisoadapt.curves, Curve.core()):
//   kind 0, line:    data = [ax, ay, bx, by]; t in [0, 1], P(t) = a + t (b - a);
//   kind 1, arc:     data = [cx, cy, r, t0, t1]; t between t0 and t1 (t1 < t0: clockwise),
//                    P(t) = c + r (cos t, sin t); |t1 - t0| = 2 pi is a full circle;
//   kind 2, Hermite: data = [K, s_0 .. s_K, x_0, y_0 .. x_K, y_K, dx_0, dy_0 .. dx_K, dy_K]:
//                    K >= 1 pieces over strictly increasing knots s_i, on [s_i, s_i+1] the
//                    cubic Hermite interpolant of (P_i, D_i, P_i+1, D_i+1), D = dP/dt.
// A curve is periodic when it is closed with a continuous tangent (a full circle; a
// spline with P_K = P_0 and D_K along D_0): its parameter then runs on past its ends
// (t and t + period() are the same point), so that a vertex may sit at or slide across
// the seam, which is no corner.
// No CGAL type appears here.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

class Curve {
 public:
  enum Kind { line = 0, arc = 1, hermite = 2 };

  // Validates (std::invalid_argument naming `index`, the curve's position in its list):
  // kind, data length, finiteness, radius > 0, 0 < |t1 - t0| <= 2 pi, K >= 1 and
  // increasing knots.
  static Curve from_data(long kind, const double* data, size_t n, size_t index);
  static Curve make_line(Vec2 a, Vec2 b);
  // The numbers from_data takes for this curve (with kind(): the curve again, bit for bit).
  std::vector<double> data() const;

  Kind kind() const { return kind_; }
  double t_start() const;
  double t_end() const;
  bool periodic() const { return period_ > 0.0; }
  double period() const { return period_; }  // |t_end - t_start| if periodic, else 0
  Vec2 evaluate(double t) const;
  Vec2 derivative(double t) const;
  // Parameter of the closest point of the whole curve to p.
  double project(Vec2 p) const;
  // Parameter of the closest point to p of the piece between ta and tb (either order; on
  // a periodic curve they may lie beyond its ends, within one period of each other):
  // analytic for lines and arcs; for a Hermite spline sampled, then Newton steps kept in
  // the bracket around the best sample (`hint` is one more sample).
  double project_local(Vec2 p, double ta, double tb, double hint) const;
  // Largest distance of the curve between ta and tb from the chord P(ta) P(tb): 0 for a
  // line, the exact sagitta r (1 - cos(dt / 2)) for an arc, sampled (then refined) for a
  // Hermite spline.
  double chord_deviation(double ta, double tb) const;
  // Diagonal of a box that holds the curve (the distance tolerances' scale).
  double size() const { return size_; }
  // The line's orthogonal projection onto its (unbounded) line, exact for axis-aligned
  // lines: the remesher's no-geometry projection, kept bit for bit.
  Vec2 line_projection(Vec2 p) const;

 private:
  Curve() = default;
  void finish();  // size_, period_
  // Hermite: t moved by whole periods into [s_0, s_K] (t itself if not periodic).
  double wrap(double t) const;
  double hermite_local(Vec2 p, double lo, double hi, double hint) const;
  // Hermite: the piece holding t (clamped) and its cubic's value, first and second
  // derivatives at t.
  size_t piece(double t) const;
  void hermite_at(size_t i, double t, Vec2* p, Vec2* d1, Vec2* d2) const;
  double hermite_project(Vec2 p, double lo, double hi, double hint, double best_d2) const;
  double piece_minimum(Vec2 p, size_t i, double lo, double hi, double& d2) const;

  Kind kind_ = line;
  Vec2 a_, b_;                 // line
  Vec2 c_;                     // arc: centre, radius, angles
  double r_ = 0.0, t0_ = 0.0, t1_ = 1.0;
  std::vector<double> s_;      // Hermite: knots, points, derivatives
  std::vector<Vec2> p_, d_;
  std::vector<double> box_;    // Hermite: per piece its control polygon's box (x0, y0, x1, y1)
  double size_ = 0.0;
  double period_ = 0.0;
};

// A vertex inside a curve that is not a line, as the Polisher slides it: its curve, its
// parameter t, its two neighbours on the curve and their parameters tn seen from it; off[k]
// is tn[k] minus the neighbour's own parameter when the neighbour is inside the same curve
// (so a neighbour that slides too keeps the bound up to date), NaN when it is a corner.
struct CurveSlide {
  int curve = -1;
  double t = 0.0;
  int64_t nb[2] = {-1, -1};
  double tn[2] = {0.0, 0.0};
  double off[2] = {0.0, 0.0};
};

}  // namespace anisoadapt
