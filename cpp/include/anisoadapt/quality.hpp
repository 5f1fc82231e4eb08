// Element measures under one metric per element.
//
// Quality and the interpolation-error constant of a triangle are measured under a
// single metric for the whole element: the vertex metric of largest determinant
// ("maxdet", as Omega_h does). It is the most demanding of the three, so a triangle is
// judged against the finest size asked for at any of its corners, and it costs no
// log/exp per evaluation.
#pragma once

#include <algorithm>
#include <cmath>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

inline const Metric2& maxdet(const Metric2& a, const Metric2& b, const Metric2& c) {
  const double da = det(a), db = det(b), dc = det(c);
  if (da >= db && da >= dc) return a;
  return db >= dc ? b : c;
}

// Mean-ratio quality 4*sqrt(3)*A_M / sum(l_i^2) in metric m: 1 for a triangle that is
// equilateral in m, 0 for a degenerate one, negative for an inverted one.
inline double quality(Vec2 p0, Vec2 p1, Vec2 p2, const Metric2& m) {
  const Vec2 e0 = p2 - p1, e1 = p0 - p2, e2 = p1 - p0;
  const double area = 0.5 * cross(e2, p2 - p0);
  const double s = quad(m, e0) + quad(m, e1) + quad(m, e2);
  if (s <= 0.0) return 0.0;
  return 4.0 * std::sqrt(3.0) * area * std::sqrt(std::max(0.0, det(m))) / s;
}

// Maximum of |q - Pi_h q| over the triangle for q = 1/2 x^T M x, M SPD (ERRATA item 1):
// half the squared circumradius in M when the M-circumcentre is inside the triangle
// (prod_i v_i^T M v_i / (32 det M A^2)), else 1/8 v^T M v for the longest edge.
inline double element_error(Vec2 p0, Vec2 p1, Vec2 p2, const Metric2& m) {
  const Vec2 e0 = p2 - p1, e1 = p0 - p2, e2 = p1 - p0;
  const double q0 = quad(m, e0), q1 = quad(m, e1), q2 = quad(m, e2);
  // The circumcentre is inside iff no angle is obtuse in the metric.
  const bool acute = inner(m, e2, -1.0 * e1) >= 0.0 && inner(m, e0, -1.0 * e2) >= 0.0 &&
                     inner(m, e1, -1.0 * e0) >= 0.0;
  if (!acute) return 0.125 * std::max(q0, std::max(q1, q2));
  const double area = 0.5 * cross(e2, p2 - p0);
  const double d = det(m) * area * area;
  if (d <= 0.0) return 0.125 * std::max(q0, std::max(q1, q2));
  return q0 * q1 * q2 / (32.0 * d);
}

// The smallest angle of triangle (a, b, c), radians (Euclidean: the floor of the
// operations that must not make slivers, whatever the metric).
inline double smallest_angle(Vec2 a, Vec2 b, Vec2 c) {
  auto angle = [](Vec2 p, Vec2 q, Vec2 r) {
    const Vec2 u = q - p, v = r - p;
    return std::atan2(std::fabs(cross(u, v)), dot(u, v));
  };
  return std::min(angle(a, b, c), std::min(angle(b, c, a), angle(c, a, b)));
}

// True where the boundary turns at b (a -> b -> c): a corner. Straight up to a relative
// tolerance, so that a vertex put on a slanted segment by a floating-point projection is
// still recognised as lying on it the next time the mesh is read.
inline bool boundary_turns(Vec2 a, Vec2 b, Vec2 c) {
  const Vec2 u = b - a, v = c - b;
  return std::fabs(cross(u, v)) > 1e-10 * norm(u) * norm(v) || dot(u, v) <= 0.0;
}

}  // namespace anisoadapt
