// Small fixed-size types for 2D Riemannian metrics.
//
// A metric is a 2x2 symmetric positive definite matrix stored as (xx, xy, yy):
// this packed order is the one of MMG/medit `.sol` files (m11 m12 m22), so metric
// files compare directly. Interpolation is linear by default (the P1 interpolant of the
// tensor field, RemeshOptions::metric_interpolation) or log-Euclidean (Arsigny et al.
// 2006; Alauzet & Loseille, "A decade of progress on anisotropic mesh adaptation", 2016);
// intersection by simultaneous reduction (Frey & George, ch. 10).
#pragma once

#include <algorithm>
#include <cmath>

namespace anisoadapt {

struct Vec2 {
  double x = 0.0, y = 0.0;
};

inline Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(double s, Vec2 a) { return {s * a.x, s * a.y}; }
inline double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
inline double cross(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
inline double norm(Vec2 a) { return std::sqrt(dot(a, a)); }

struct Metric2 {
  double xx = 1.0, xy = 0.0, yy = 1.0;
};

inline Metric2 operator+(Metric2 a, Metric2 b) { return {a.xx + b.xx, a.xy + b.xy, a.yy + b.yy}; }
inline Metric2 operator*(double s, Metric2 a) { return {s * a.xx, s * a.xy, s * a.yy}; }

inline double det(const Metric2& m) { return m.xx * m.yy - m.xy * m.xy; }

// v^T M v, the squared length of v in M (the one formula for it in the core)
inline double quad(const Metric2& m, Vec2 v) {
  return m.xx * v.x * v.x + 2.0 * m.xy * v.x * v.y + m.yy * v.y * v.y;
}

// a^T M b (quad(m, v) is inner(m, v, v) up to the rounding of the cross term)
inline double inner(const Metric2& m, Vec2 a, Vec2 b) {
  return m.xx * a.x * b.x + m.xy * (a.x * b.y + a.y * b.x) + m.yy * a.y * b.y;
}

// |v|_M, the length of v in the constant metric M
inline double length(const Metric2& m, Vec2 v) { return std::sqrt(std::max(0.0, quad(m, v))); }

// Eigen decomposition M = R diag(l1, l2) R^T, l1 >= l2, R = [[c, -s], [s, c]].
struct Eigen2 {
  double l1, l2;  // eigenvalues, l1 >= l2
  double c, s;    // first eigenvector (c, s); the second is (-s, c)
};

inline Eigen2 eigen(const Metric2& m) {
  const double half_tr = 0.5 * (m.xx + m.yy);
  const double half_diff = 0.5 * (m.xx - m.yy);
  const double r = std::sqrt(half_diff * half_diff + m.xy * m.xy);
  Eigen2 e{half_tr + r, half_tr - r, 1.0, 0.0};
  if (r > 0.0) {
    // first eigenvector, from whichever column of M - l2 I is larger (no trigonometry)
    const double x = half_diff >= 0.0 ? r + half_diff : m.xy;
    const double y = half_diff >= 0.0 ? m.xy : r - half_diff;
    const double n = std::sqrt(x * x + y * y);
    e.c = x / n;
    e.s = y / n;
  }
  return e;
}

inline Metric2 from_eigen(double l1, double l2, double c, double s) {
  return {l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c};
}

template <class F>
inline Metric2 map_eigenvalues(const Metric2& m, F f) {
  const Eigen2 e = eigen(m);
  return from_eigen(f(e.l1), f(e.l2), e.c, e.s);
}

inline Metric2 log(const Metric2& m) {
  return map_eigenvalues(m, [](double l) { return std::log(l); });
}
inline Metric2 exp(const Metric2& m) {
  return map_eigenvalues(m, [](double l) { return std::exp(l); });
}

// Log-Euclidean weighted mean of metrics given by their logarithms.
inline Metric2 interpolate_log(const Metric2* logs, const double* w, int n) {
  Metric2 acc{0.0, 0.0, 0.0};
  for (int i = 0; i < n; ++i) acc = acc + w[i] * logs[i];
  return exp(acc);
}

// Weighted mean of metrics (weights >= 0 summing to 1): SPD, and on a mesh the P1
// interpolant of the tensor field, which for M = k |H| is that of the Hessian.
inline Metric2 interpolate_linear(const Metric2* m, const double* w, int n) {
  Metric2 acc{0.0, 0.0, 0.0};
  for (int i = 0; i < n; ++i) acc = acc + w[i] * m[i];
  return acc;
}

// The weighted mean chosen by `how`: linear, or log-Euclidean exp(sum w_i log m_i).
template <class How>
inline Metric2 interpolate_metric(How how, const Metric2* m, const double* w, int n) {
  if (how == How::linear) return interpolate_linear(m, w, n);
  Metric2 logs[3];
  for (int i = 0; i < n; ++i) logs[i] = log(m[i]);
  return interpolate_log(logs, w, n);
}

// Simultaneous reduction of b against a (Frey & George, ch. 10): with S = a^{-1/2},
// b_in_a = S b S, whose eigenvalues mu are b's sizes relative to a's along the common
// eigenvectors (b contains a, in every direction, iff all mu >= 1); half = a^{1/2}, to go back.
struct Reduced {
  Metric2 half;    // a^{1/2}
  Metric2 b_in_a;  // a^{-1/2} b a^{-1/2}
};

// h c h, for symmetric h and c.
inline Metric2 congruence(const Metric2& h, const Metric2& c) {
  const double u_xx = h.xx * c.xx + h.xy * c.xy, u_xy = h.xx * c.xy + h.xy * c.yy;
  const double u_yx = h.xy * c.xx + h.yy * c.xy, u_yy = h.xy * c.xy + h.yy * c.yy;
  return {u_xx * h.xx + u_xy * h.xy, u_xx * h.xy + u_xy * h.yy, u_yx * h.xy + u_yy * h.yy};
}

inline Reduced reduce(const Metric2& a, const Metric2& b) {
  const Eigen2 ea = eigen(a);
  const Metric2 s = from_eigen(1.0 / std::sqrt(ea.l1), 1.0 / std::sqrt(ea.l2), ea.c, ea.s);
  return {from_eigen(std::sqrt(ea.l1), std::sqrt(ea.l2), ea.c, ea.s), congruence(s, b)};
}

// The intersection of a and b from their reduction r = reduce(a, b) and the eigen
// decomposition e of r.b_in_a: a^{1/2} R diag(max(1, mu)) R^T a^{1/2}.
inline Metric2 intersect_reduced(const Reduced& r, const Eigen2& e) {
  return congruence(r.half, from_eigen(std::max(1.0, e.l1), std::max(1.0, e.l2), e.c, e.s));
}

// Largest metric contained in both (the intersection of their unit balls' dual).
inline Metric2 intersect(const Metric2& a, const Metric2& b) {
  const Reduced r = reduce(a, b);
  return intersect_reduced(r, eigen(r.b_in_a));
}

inline bool is_spd(const Metric2& m) {
  return std::isfinite(m.xx) && std::isfinite(m.xy) && std::isfinite(m.yy) && m.xx > 0.0 &&
         m.yy > 0.0 && det(m) > 0.0;
}

// Length of edge a->b from its lengths la = |v|_Ma and lb = |v|_Mb in the end metrics: its
// length in their mean, sqrt((la^2 + lb^2) / 2). For M = k|H| with H linear along the edge
// that is the edge's interpolation error (h^2 / 8 times the mean second derivative, within
// 3%: 0.0642 against 0.0625 when one end's is 0). The geometric formula of Alauzet & Loseille
// ((la - lb) / ln(la / lb)) is for sizes that vary geometrically: where |H| vanishes at one
// end (the centre line of a tanh front), it reports a short edge whose error is that of a
// long one (la 0.1, lb 2.1: 0.66 against 1.49).
inline double edge_length_mean(double la, double lb) { return std::sqrt(0.5 * (la * la + lb * lb)); }

// The geometric formula, (la - lb) / ln(la / lb).
inline double edge_length_geometric(double la, double lb) {
  if (la <= 0.0 || lb <= 0.0) return 0.5 * (la + lb);
  const double r = la / lb;
  if (std::fabs(r - 1.0) < 1e-3) return 0.5 * (la + lb);
  return (la - lb) / std::log(r);
}

// Which of the two an edge is measured with (RemeshOptions::edge_length).
enum class EdgeLength { mean = 0, geometric = 1 };

inline double edge_length(EdgeLength how, double la, double lb) {
  return how == EdgeLength::mean ? edge_length_mean(la, lb) : edge_length_geometric(la, lb);
}

// The metric length of edge e = b - a whose ends carry metrics ma and mb: every edge
// length of the remesher (Mesh::edge_length, smoothing's trial positions) is this.
inline double edge_length(EdgeLength how, const Metric2& ma, const Metric2& mb, Vec2 e) {
  return edge_length(how, length(ma, e), length(mb, e));
}

}  // namespace anisoadapt
