// The curve maths (curve.hpp): evaluation, closest points and chord deviations of lines,
// circular arcs and cubic Hermite splines. The closest point on a Hermite piece minimises
// |P(t) - p|^2 (a degree-6 polynomial) from the best of a few samples by Newton steps on
// its derivative kept inside a shrinking bracket (bisection when a step leaves it); the
// pieces are visited nearest box first, and skipped once their control polygon's box is
// farther than the best point found (the convex hull property of the Bezier form).
#include "anisoadapt/curve.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace anisoadapt {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr int kSamples = 8;         // samples per Hermite piece before the Newton steps
constexpr int kNewtonSteps = 60;
constexpr int kDeviationSamples = 16;  // per piece spanned, for a Hermite chord deviation
constexpr int kGoldenSteps = 40;

double dist2(Vec2 a, Vec2 b) { return dot(a - b, a - b); }

// Distance from p to the segment [a, b].
double segment_distance(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 d = b - a;
  const double dd = dot(d, d);
  const double t = dd > 0.0 ? std::clamp(dot(p - a, d) / dd, 0.0, 1.0) : 0.0;
  return norm(p - (a + t * d));
}

// Squared distance from p to the box (x0, y0, x1, y1).
double box_dist2(Vec2 p, const double* b) {
  const double dx = std::max({b[0] - p.x, 0.0, p.x - b[2]});
  const double dy = std::max({b[1] - p.y, 0.0, p.y - b[3]});
  return dx * dx + dy * dy;
}

[[noreturn]] void bad(size_t index, const std::string& what) {
  throw std::invalid_argument("curve " + std::to_string(index) + ": " + what);
}

}  // namespace

Curve Curve::make_line(Vec2 a, Vec2 b) {
  Curve c;
  c.kind_ = line;
  c.a_ = a;
  c.b_ = b;
  c.finish();
  return c;
}

Curve Curve::from_data(long kind, const double* data, size_t n, size_t index) {
  for (size_t k = 0; k < n; ++k)
    if (!std::isfinite(data[k])) bad(index, "data entry " + std::to_string(k) + " is not finite");
  Curve c;
  if (kind == line) {
    if (n != 4) bad(index, "a line needs 4 numbers [ax, ay, bx, by], got " + std::to_string(n));
    c.a_ = {data[0], data[1]};
    c.b_ = {data[2], data[3]};
    if (c.a_.x == c.b_.x && c.a_.y == c.b_.y) bad(index, "the line's ends coincide");
  } else if (kind == arc) {
    if (n != 5) bad(index, "an arc needs 5 numbers [cx, cy, r, t0, t1], got " + std::to_string(n));
    c.kind_ = arc;
    c.c_ = {data[0], data[1]};
    c.r_ = data[2], c.t0_ = data[3], c.t1_ = data[4];
    if (!(c.r_ > 0.0)) bad(index, "the arc's radius must be > 0, got " + std::to_string(c.r_));
    const double span = std::fabs(c.t1_ - c.t0_);
    if (!(span > 0.0) || span > kTwoPi * (1.0 + 1e-12))
      bad(index, "the arc's angles must differ by more than 0 and at most 2 pi, got t0 = " +
                     std::to_string(c.t0_) + ", t1 = " + std::to_string(c.t1_));
  } else if (kind == hermite) {
    const double kk = n ? data[0] : 0.0;
    if (!(kk >= 1.0) || kk != std::floor(kk) || kk > (double)n)
      bad(index, "a Hermite spline's first number is its piece count K >= 1, got " +
                     (n ? std::to_string(kk) : std::string("nothing")));
    const size_t K = (size_t)kk;
    if (n != 5 * K + 6)
      bad(index, "a Hermite spline of " + std::to_string(K) + " pieces needs 5 K + 6 = " +
                     std::to_string(5 * K + 6) + " numbers, got " + std::to_string(n));
    c.kind_ = hermite;
    c.s_.assign(data + 1, data + K + 2);
    for (size_t i = 0; i <= K; ++i) {
      c.p_.push_back({data[K + 2 + 2 * i], data[K + 3 + 2 * i]});
      c.d_.push_back({data[3 * K + 4 + 2 * i], data[3 * K + 5 + 2 * i]});
    }
    for (size_t i = 0; i < K; ++i)
      if (!(c.s_[i + 1] > c.s_[i]))
        bad(index, "the Hermite knots must increase strictly, got s_" + std::to_string(i) + " = " +
                       std::to_string(c.s_[i]) + " and s_" + std::to_string(i + 1) + " = " +
                       std::to_string(c.s_[i + 1]));
  } else {
    bad(index, "kind " + std::to_string(kind) + ", expected 0 (line), 1 (arc) or 2 (Hermite)");
  }
  c.finish();
  return c;
}

std::vector<double> Curve::data() const {
  if (kind_ == line) return {a_.x, a_.y, b_.x, b_.y};
  if (kind_ == arc) return {c_.x, c_.y, r_, t0_, t1_};
  std::vector<double> d{(double)(s_.size() - 1)};
  d.insert(d.end(), s_.begin(), s_.end());
  for (const Vec2& q : p_) d.push_back(q.x), d.push_back(q.y);
  for (const Vec2& q : d_) d.push_back(q.x), d.push_back(q.y);
  return d;
}

void Curve::finish() {
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  auto add = [&](Vec2 q) { x0 = std::min(x0, q.x), y0 = std::min(y0, q.y), x1 = std::max(x1, q.x), y1 = std::max(y1, q.y); };
  if (kind_ == line) {
    add(a_), add(b_);
  } else if (kind_ == arc) {
    for (int k = 0; k <= 64; ++k) add(evaluate(t0_ + (t1_ - t0_) * k / 64.0));
  } else {
    for (size_t i = 0; i + 1 < s_.size(); ++i) {
      const double h = s_[i + 1] - s_[i];
      const Vec2 q[4] = {p_[i], p_[i] + (h / 3.0) * d_[i], p_[i + 1] - (h / 3.0) * d_[i + 1], p_[i + 1]};
      double b[4] = {q[0].x, q[0].y, q[0].x, q[0].y};
      for (const Vec2& v : q) {
        b[0] = std::min(b[0], v.x), b[1] = std::min(b[1], v.y);
        b[2] = std::max(b[2], v.x), b[3] = std::max(b[3], v.y);
        add(v);
      }
      box_.insert(box_.end(), b, b + 4);
    }
  }
  size_ = std::hypot(x1 - x0, y1 - y0);
  // periodic: closed, and the tangent does not turn at the seam (within 1e-9 rad)
  if (kind_ == arc && std::fabs(t1_ - t0_) >= kTwoPi * (1.0 - 1e-12)) period_ = std::fabs(t1_ - t0_);
  if (kind_ == hermite) {
    const Vec2 d0 = d_.front(), dk = d_.back();
    const double nd = norm(d0) * norm(dk);
    if (norm(p_.back() - p_.front()) <= 1e-14 * size_ && nd > 0.0 && dot(d0, dk) > 0.0 &&
        std::fabs(cross(d0, dk)) <= 1e-9 * nd)
      period_ = s_.back() - s_.front();
  }
}

double Curve::wrap(double t) const {
  if (kind_ != hermite || !periodic()) return t;
  const double u = t - period_ * std::floor((t - s_.front()) / period_);
  return std::min(u, s_.back());
}

double Curve::t_start() const { return kind_ == line ? 0.0 : kind_ == arc ? t0_ : s_.front(); }
double Curve::t_end() const { return kind_ == line ? 1.0 : kind_ == arc ? t1_ : s_.back(); }

size_t Curve::piece(double t) const {
  const size_t K = s_.size() - 1;
  const size_t i = (size_t)(std::upper_bound(s_.begin(), s_.end(), t) - s_.begin());
  return std::min(K - 1, i == 0 ? 0 : i - 1);
}

void Curve::hermite_at(size_t i, double t, Vec2* p, Vec2* d1, Vec2* d2) const {
  const double h = s_[i + 1] - s_[i], u = (t - s_[i]) / h, u2 = u * u, u3 = u2 * u;
  const Vec2 P0 = p_[i], P1 = p_[i + 1], T0 = h * d_[i], T1 = h * d_[i + 1];
  if (p)
    *p = (2 * u3 - 3 * u2 + 1) * P0 + (u3 - 2 * u2 + u) * T0 + (-2 * u3 + 3 * u2) * P1 + (u3 - u2) * T1;
  if (d1)
    *d1 = (1.0 / h) * ((6 * u2 - 6 * u) * P0 + (3 * u2 - 4 * u + 1) * T0 + (6 * u - 6 * u2) * P1 +
                       (3 * u2 - 2 * u) * T1);
  if (d2)
    *d2 = (1.0 / (h * h)) * ((12 * u - 6) * P0 + (6 * u - 4) * T0 + (6 - 12 * u) * P1 + (6 * u - 2) * T1);
}

Vec2 Curve::evaluate(double t) const {
  if (kind_ == line) return t == 1.0 ? b_ : a_ + t * (b_ - a_);  // the ends exactly
  if (kind_ == arc) return {c_.x + r_ * std::cos(t), c_.y + r_ * std::sin(t)};
  Vec2 p;
  t = wrap(t);
  hermite_at(piece(t), t, &p, nullptr, nullptr);
  return p;
}

Vec2 Curve::derivative(double t) const {
  if (kind_ == line) return b_ - a_;
  if (kind_ == arc) return {-r_ * std::sin(t), r_ * std::cos(t)};
  Vec2 d;
  t = wrap(t);
  hermite_at(piece(t), t, nullptr, &d, nullptr);
  return d;
}

Vec2 Curve::line_projection(Vec2 p) const {
  if (a_.x == b_.x) return {a_.x, p.y};
  if (a_.y == b_.y) return {p.x, a_.y};
  const Vec2 d = b_ - a_;
  const double t = dot(p - a_, d) / dot(d, d);
  return a_ + t * d;
}

double Curve::project(Vec2 p) const { return project_local(p, t_start(), t_end(), t_start()); }

double Curve::project_local(Vec2 p, double ta, double tb, double hint) const {
  const double lo = std::min(ta, tb), hi = std::max(ta, tb);
  if (kind_ == line) {
    const Vec2 d = b_ - a_;
    return std::clamp(dot(p - a_, d) / dot(d, d), lo, hi);
  }
  if (kind_ == arc) {
    const Vec2 e = p - c_;
    if (e.x == 0.0 && e.y == 0.0) return std::clamp(hint, lo, hi);  // every point is closest
    double th = std::atan2(e.y, e.x);
    th += kTwoPi * std::round((0.5 * (lo + hi) - th) / kTwoPi);  // within pi of the middle
    if (th >= lo && th <= hi) return th;
    return dist2(evaluate(lo), p) <= dist2(evaluate(hi), p) ? lo : hi;
  }
  if (!periodic()) return hermite_local(p, lo, hi, hint);
  // a periodic spline: [lo, hi] moved by whole periods to start in [s_0, s_K], then
  // split at s_K if it runs past it
  const double P = period_, s0 = s_.front(), sk = s_.back();
  if (hi - lo >= P) {
    const double t = hermite_local(p, s0, sk, wrap(hint));
    return t + P * std::ceil((lo - t) / P);  // the same point, in [lo, lo + P)
  }
  const double k = std::floor((lo - s0) / P), a = lo - k * P, b = hi - k * P;
  if (b <= sk) return hermite_local(p, a, b, wrap(hint)) + k * P;
  const double t1 = hermite_local(p, a, sk, wrap(hint)), t2 = hermite_local(p, s0, b - P, wrap(hint));
  return dist2(evaluate(t1), p) <= dist2(evaluate(t2), p) ? t1 + k * P : t2 + (k + 1.0) * P;
}

double Curve::hermite_local(Vec2 p, double lo, double hi, double hint) const {
  hint = std::clamp(hint, lo, hi);
  return hermite_project(p, lo, hi, hint, dist2(evaluate(hint), p));
}

double Curve::hermite_project(Vec2 p, double lo, double hi, double hint, double best_d2) const {
  // pieces overlapping [lo, hi], nearest box first
  const size_t first = piece(lo), last = piece(hi);
  std::vector<std::pair<double, size_t>> order;
  for (size_t i = first; i <= last; ++i) order.push_back({box_dist2(p, &box_[4 * i]), i});
  std::sort(order.begin(), order.end());
  double best = hint;
  for (const auto& [box, i] : order) {
    if (box > best_d2) break;
    double d2;
    const double t = piece_minimum(p, i, std::max(lo, s_[i]), std::min(hi, s_[i + 1]), d2);
    if (d2 < best_d2) best_d2 = d2, best = t;
  }
  return best;
}

double Curve::piece_minimum(Vec2 p, size_t i, double lo, double hi, double& d2) const {
  auto g = [&](double t) {
    Vec2 q;
    hermite_at(i, t, &q, nullptr, nullptr);
    return dist2(q, p);
  };
  int k = 0;
  double gk = std::numeric_limits<double>::infinity();
  for (int j = 0; j <= kSamples; ++j) {
    const double gj = g(lo + (hi - lo) * j / kSamples);
    if (gj < gk) gk = gj, k = j;
  }
  const double tk = lo + (hi - lo) * k / kSamples, step = (hi - lo) / kSamples;
  double a = std::max(lo, tk - step), b = std::min(hi, tk + step), t = tk;
  for (int it = 0; it < kNewtonSteps && b - a > 1e-15 * std::max(1.0, std::fabs(t)); ++it) {
    Vec2 q, d1, dd;
    hermite_at(i, t, &q, &d1, &dd);
    const Vec2 e = q - p;
    const double g1 = dot(e, d1), g2 = dot(d1, d1) + dot(e, dd);
    if (g1 == 0.0) break;
    (g1 > 0.0 ? b : a) = t;  // the minimum of the bracket lies on the descending side
    double tn = g2 > 0.0 ? t - g1 / g2 : 0.5 * (a + b);
    if (!(tn > a && tn < b)) tn = 0.5 * (a + b);
    if (std::fabs(tn - t) <= 1e-16 * std::max(1.0, std::fabs(t))) break;
    t = tn;
  }
  d2 = g(t);
  if (gk < d2) d2 = gk, t = tk;
  return t;
}

double Curve::chord_deviation(double ta, double tb) const {
  if (kind_ == line || ta == tb) return 0.0;
  if (kind_ == arc) return r_ * (1.0 - std::cos(0.5 * std::fabs(tb - ta)));
  const double lo = std::min(ta, tb), hi = std::max(ta, tb);
  const Vec2 A = evaluate(lo), B = evaluate(hi);
  auto dev = [&](double t) { return segment_distance(evaluate(t), A, B); };
  // pieces spanned (on a periodic spline, counted across the seam)
  const double wlo = wrap(lo), whi = wlo + (hi - lo);
  const size_t K = s_.size() - 1;
  const size_t pieces = !periodic() || whi <= s_.back() ? piece(whi) - piece(wlo) + 1
                        : (K - piece(wlo)) + piece(std::min(whi - period_, s_.back())) + 1;
  const int n = kDeviationSamples * (int)std::min<size_t>(pieces, 2 * K + 1);
  int k = 0;
  double best = 0.0;
  for (int j = 1; j < n; ++j) {
    const double d = dev(lo + (hi - lo) * j / n);
    if (d > best) best = d, k = j;
  }
  if (k == 0) return best;
  // golden-section search for the maximum between the neighbouring samples
  double a = lo + (hi - lo) * (k - 1) / n, b = lo + (hi - lo) * (k + 1) / n;
  const double phi = 0.6180339887498949;
  double x1 = b - phi * (b - a), x2 = a + phi * (b - a), f1 = dev(x1), f2 = dev(x2);
  for (int it = 0; it < kGoldenSteps; ++it) {
    if (f1 > f2) b = x2, x2 = x1, f2 = f1, x1 = b - phi * (b - a), f1 = dev(x1);
    else a = x1, x1 = x2, f1 = f2, x2 = a + phi * (b - a), f2 = dev(x2);
  }
  return std::max({best, f1, f2});
}

}  // namespace anisoadapt
