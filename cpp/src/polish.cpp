// Measured-error polishing, the pass loop (the caller evaluates f). Each pass takes the
// worst triangles (error within `tail` of the maximum, at most `fraction` of all), their
// vertices worst first, a greedy independent set of those (no two in one triangle, so
// each ball is judged on its own), and 2 x `directions` candidate moves per vertex
// shaped by M^-1/2 (boundary vertices slide along their segment; with a geometry, vertices
// inside line curves along the line, and vertices inside other curves along their tangent,
// projected back onto the curve between their two curve neighbours). A candidate must keep
// its ball counter-clockwise (exact predicate) above the angle floor; the best one is
// taken if it lowers the ball's estimated maximum error. Steps grow on success and shrink
// on failure; polishing stops after `iterations` passes, when the top-1% mean error has
// not dropped for `patience` passes, or when no vertex is left to move.
// For an Lp norm (ErrorEstimator::p finite) the errors are the triangles' contributions
// (estimates of int_K |f - Pi_h f|^p): the worst triangles are those of the largest
// contributions, a move is taken if it lowers the sum of its ball's contributions (by
// kSumAcceptMargin), and the progress measured for `patience` is their total.
#include "anisoadapt/polish.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "anisoadapt/remesh.hpp"
#include "relocate.hpp"
#include "threads.hpp"

namespace anisoadapt {
namespace {

constexpr double kAcceptMargin = 1e-6;   // a move must lower the ball maximum by this fraction
constexpr double kSumAcceptMargin = 1e-4;  // ... the ball's sum of Lp contributions by this
constexpr double kProgressMargin = 1e-4;  // ... and the top-1% mean (Lp: the total) must drop by this to count
// After a rebuild the pool holds the triangles within this factor of what the passes
// need, so that it lasts while the errors fall by as much.
constexpr double kPoolSlack = 0.9;
constexpr double kGoldenFraction = 0.6180339887498949;

std::string at(const char* what, size_t i) { return std::string(what) + " " + std::to_string(i); }

template <class T>
void require_size(const std::vector<T>& v, size_t n, const char* name, const char* per) {
  if (v.size() != n)
    throw std::invalid_argument(std::string(name) + " has " + std::to_string(v.size()) +
                                " entries, expected " + std::to_string(n) + " (one per " + per + ")");
}

template <class It>
void require_finite(It begin, It end, const char* name) {
  for (It it = begin; it != end; ++it)
    if (!std::isfinite(*it))
      throw std::invalid_argument(std::string(name) + " has a non-finite entry at flat index " +
                                  std::to_string(it - begin));
}

void check_settings(const PolishSettings& s) {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  if (!(s.min_angle >= 0.0 && s.min_angle < 60.0))
    fail("min_angle must be in [0, 60) degrees, got " + std::to_string(s.min_angle));
  if (!(s.fraction > 0.0 && s.fraction <= 1.0))
    fail("fraction must be in (0, 1], got " + std::to_string(s.fraction));
  if (!(s.tail >= 0.0 && s.tail < 1.0)) fail("tail must be in [0, 1), got " + std::to_string(s.tail));
  if (s.directions < 2 || s.directions > 1024)
    fail("directions must be in [2, 1024], got " + std::to_string(s.directions));
  if (s.iterations < 0) fail("iterations must be >= 0, got " + std::to_string(s.iterations));
  if (s.patience < 1) fail("patience must be >= 1, got " + std::to_string(s.patience));
  if (!(s.hausdorff >= 0.0 && std::isfinite(s.hausdorff)))
    fail("hausdorff must be finite and >= 0, got " + std::to_string(s.hausdorff));
}

void check_estimator(const ErrorEstimator& e) {
  const size_t k = e.nodes.size();  // 0 (fit_order 1: the fitted error is 0) is allowed
  for (size_t j = 0; j < k; ++j) {
    const auto& b = e.nodes[j];
    if (!std::isfinite(b[0]) || !std::isfinite(b[1]) || !std::isfinite(b[2]))
      throw std::invalid_argument(at("estimator node", j) + " is not finite");
  }
  if (e.fit.size() != e.rows * k)
    throw std::invalid_argument("the estimator matrix has " + std::to_string(e.fit.size()) +
                                " entries, expected " + std::to_string(e.rows) + " x " +
                                std::to_string(k));
  require_finite(e.fit.begin(), e.fit.end(), "the estimator matrix");
  if (!(e.p >= 1.0))  // also NaN
    throw std::invalid_argument("the norm p must be >= 1 (inf for L-infinity), got " + std::to_string(e.p));
  const size_t d = e.rows ? e.rows : k;
  if (e.h1()) {
    if (e.p != 2.0) throw std::invalid_argument("the H1 estimator (gradient) needs p = 2, got " + std::to_string(e.p));
    if (e.rows == 0) throw std::invalid_argument("the H1 estimator needs a fit (its gradient rows go with it)");
    if (e.gradient.size() != 2 * e.rows * k)
      throw std::invalid_argument("the gradient matrix has " + std::to_string(e.gradient.size()) +
                                  " entries, expected 2 x " + std::to_string(e.rows) + " x " + std::to_string(k));
    require_finite(e.gradient.begin(), e.gradient.end(), "the gradient matrix");
  }
  if (!e.integral()) {
    if (!e.weights.empty())
      throw std::invalid_argument("weights are for a finite p only (L-infinity takes the maximum)");
    return;
  }
  if (e.weights.size() != d)
    throw std::invalid_argument("weights has " + std::to_string(e.weights.size()) + " entries, expected " +
                                std::to_string(d) + " (one per sample)");
  for (size_t r = 0; r < d; ++r)
    if (!(e.weights[r] >= 0.0) || !std::isfinite(e.weights[r]))
      throw std::invalid_argument(at("weight", r) + " is " + std::to_string(e.weights[r]) +
                                  ", expected finite and >= 0");
}

// The segment direction of a sliding vertex scaled to unit length in M = (S S^T)^-1;
// zero when S is singular (the vertex then cannot slide).
Vec2 unit_slide(const std::array<double, 4>& s, Vec2 u) {
  const double a = s[0] * s[0] + s[1] * s[1], b = s[0] * s[2] + s[1] * s[3];
  const double c = s[2] * s[2] + s[3] * s[3], d = a * c - b * b;
  const double q = quad(Metric2{c, -b, a}, u) / d;  // u^T (S S^T)^-1 u: adj(S S^T) / det
  if (!(d > 0.0) || !(q > 0.0) || !std::isfinite(q)) return Vec2{0.0, 0.0};
  return (1.0 / std::sqrt(q)) * u;
}

}  // namespace

Polisher::Polisher(std::vector<Vec2> points, std::vector<std::array<int64_t, 3>> triangles,
                   std::vector<double> fv, std::vector<double> errors,
                   std::vector<std::array<double, 4>> shape, std::vector<uint8_t> active,
                   ErrorEstimator estimator, PolishSettings settings, const Geometry* geometry)
    : points_(std::move(points)), tris_(std::move(triangles)), fv_(std::move(fv)),
      err_(std::move(errors)), shape_(std::move(shape)), active_(std::move(active)),
      est_(std::move(estimator)), opts_(settings),
      best_progress_(std::numeric_limits<double>::infinity()) {
  const size_t n = points_.size(), m = tris_.size();
  check_settings(opts_);
  check_estimator(est_);
  std::vector<Vec2> direction;
  boundary_info(points_, tris_, kind_, direction);  // also checks points and indices
  if (geometry) {
    curve_kinds(points_, tris_, *geometry, kind_, line_, lines_, &curve_);
    for (size_t v = 0; v < points_.size(); ++v)
      if (line_[v] >= 0) {
        const Vec2 d = lines_[line_[v]].evaluate(1.0) - lines_[line_[v]].evaluate(0.0);
        direction[v] = (1.0 / norm(d)) * d;
      }
  }
  require_size(fv_, n, "vertex_values", "point");
  require_finite(fv_.begin(), fv_.end(), "vertex_values");
  require_size(err_, m, "errors", "triangle");
  for (size_t t = 0; t < m; ++t)
    if (!(err_[t] >= 0.0) || !std::isfinite(err_[t]))
      throw std::invalid_argument(at("errors of triangle", t) + " is " + std::to_string(err_[t]) +
                                  ", expected finite and >= 0");
  require_size(shape_, n, "shapes", "point");
  if (n > 0) require_finite(shape_.front().data(), shape_.front().data() + 4 * n, "shapes");
  if (active_.empty()) active_.assign(n, 1);
  require_size(active_, n, "active", "point");
  slide_.assign(n, Vec2{0.0, 0.0});
  for (size_t v = 0; v < n; ++v)
    if (kind_[v] == 1) slide_[v] = unit_slide(shape_[v], direction[v]);
  Incidence inc(n, tris_);
  ball_start_ = std::move(inc.start);
  ball_ = std::move(inc.tri);
  step_.assign(n, kInitialStep);
  seen_.assign(n, 0);
  blocked_.assign(n, 0);
  neighbour_stamp_.assign(n, 0);
  neighbour_slot_.assign(n, 0);
  in_pool_.assign(m, 0);
  prepare_estimator();
  rebuild_pool();
}

// Every triangle with err_ >= threshold_ is in the pool. It is valid while it holds the
// `need` largest errors (top-1% mean) and all those within `tail` of the maximum.
void Polisher::refresh_pool() {
  const size_t need = std::min(tris_.size(), std::max<size_t>(10, tris_.size() / 100));
  size_t kept = 0;
  double top = 0.0;
  for (int64_t t : pool_) {
    if (err_[t] >= threshold_) {
      pool_[kept++] = t;
      top = std::max(top, err_[t]);
    } else {
      in_pool_[t] = 0;
    }
  }
  pool_.resize(kept);
  if (kept < need || opts_.tail * top < threshold_) rebuild_pool();
}

void Polisher::rebuild_pool() {
  const size_t m = tris_.size();
  const size_t need = std::min(m, std::max<size_t>(10, m / 100));
  std::fill(in_pool_.begin(), in_pool_.end(), 0);
  pool_.clear();
  if (m == 0) return;
  scratch_.assign(err_.begin(), err_.end());
  std::nth_element(scratch_.begin(), scratch_.begin() + (need - 1), scratch_.end(),
                   std::greater<double>());
  const double kth = scratch_[need - 1];
  const double top = *std::max_element(err_.begin(), err_.end());
  threshold_ = need == m ? -std::numeric_limits<double>::infinity()
                         : kPoolSlack * std::min(opts_.tail * top, kth);
  for (size_t t = 0; t < m; ++t)
    if (err_[t] >= threshold_) {
      pool_.push_back((int64_t)t);
      in_pool_[t] = 1;
    }
}

// Progress test and the worst triangles of this pass (worst_, by decreasing error).
bool Polisher::start_pass() {
  if (passes_ >= opts_.iterations) return stop("iterations");
  if (tris_.empty()) return stop("no vertex to move");
  refresh_pool();
  const size_t m = tris_.size();
  const size_t need = std::min(m, std::max<size_t>(10, m / 100));
  scratch_.resize(pool_.size());
  double top = 0.0;
  for (size_t i = 0; i < pool_.size(); ++i) top = std::max(top, scratch_[i] = err_[pool_[i]]);
  const size_t in_tail = std::count_if(scratch_.begin(), scratch_.end(),
                                       [&](double e) { return e >= opts_.tail * top; });
  std::nth_element(scratch_.begin(), scratch_.begin() + (need - 1), scratch_.end(),
                   std::greater<double>());
  // L-infinity: the top-1% mean error; Lp: the total of the contributions (the objective)
  const double progress = est_.integral() ? std::accumulate(err_.begin(), err_.end(), 0.0)
                                          : std::accumulate(scratch_.begin(), scratch_.begin() + need, 0.0) / need;
  if (progress < best_progress_ * (1.0 - kProgressMargin)) {
    best_progress_ = progress;
    best_pass_ = passes_;
  } else if (passes_ - best_pass_ >= opts_.patience) {
    return stop("patience");
  }
  ++passes_;
  const size_t cap = (size_t)(opts_.fraction * (double)m);
  const size_t k = std::max<size_t>(1, std::min(cap, in_tail));
  auto worse = [this](int64_t a, int64_t b) { return err_[a] > err_[b] || (err_[a] == err_[b] && a < b); };
  worst_.assign(pool_.begin(), pool_.end());
  if (k < worst_.size()) {
    std::nth_element(worst_.begin(), worst_.begin() + k, worst_.end(), worse);
    worst_.resize(k);
  }
  std::sort(worst_.begin(), worst_.end(), worse);
  return true;
}

// The movable vertices of the worst triangles, worst first, then a greedy independent
// set of them (verts_), with each one's current ball maximum.
bool Polisher::select_vertices() {
  if (++stamp_ == 0) {  // wrapped: clear the stamps
    std::fill(seen_.begin(), seen_.end(), 0);
    std::fill(blocked_.begin(), blocked_.end(), 0);
    stamp_ = 1;
  }
  order_.clear();
  size_t at_floor = 0;
  for (int64_t t : worst_)
    for (int64_t v : tris_[t]) {
      if (seen_[v] == stamp_) continue;
      seen_[v] = stamp_;
      if (kind_[v] == 2 || !active_[v]) continue;
      if (step_[v] > kMinStep) order_.push_back(v);
      else ++at_floor;
    }
  if (order_.empty()) return stop(at_floor ? "steps below the floor" : "no vertex to move");
  verts_.clear();
  ball_max_.clear();
  ball_first_.clear();
  for (int64_t v : order_) {
    if (blocked_[v] == stamp_) continue;
    double current = -1.0, sum = 0.0;
    int64_t first = 0;
    for (int64_t j = ball_start_[v]; j < ball_start_[v + 1]; ++j) {
      const auto& tri = tris_[ball_[j]];
      for (int64_t u : tri) blocked_[u] = stamp_;
      if (err_[ball_[j]] > current) current = err_[ball_[j]], first = j - ball_start_[v];
      sum += err_[ball_[j]];
    }
    verts_.push_back(v);
    ball_max_.push_back(est_.integral() ? sum : current);
    ball_first_.push_back(first);
  }
  return true;
}

// 2 x directions candidates per vertex (full and half step), kept if they move the
// vertex and pass the geometric check.
void Polisher::make_candidates(double theta_offset) {
  const int d = opts_.directions;
  std::vector<Vec2> dirs(d);
  std::vector<double> signs(d);
  for (int j = 0; j < d; ++j) {
    const double theta = 2.0 * M_PI * (j + theta_offset) / d;
    dirs[j] = Vec2{std::cos(theta), std::sin(theta)};
    // sliding: both ways along the segment, at d/2 different lengths (not d copies of two)
    signs[j] = (j % 2 == 0 ? 1.0 : -1.0) * (j / 2 + 1) / ((d + 1) / 2);
  }
  const double floor = opts_.min_angle * M_PI / 180.0;
  const double scales[2] = {1.0, 0.5};
  // vertex ranges on the threads, each listing its candidates; joined in vertex order
  struct Found {
    std::vector<int32_t> slot;
    std::vector<Vec2> cand;
    std::vector<std::pair<int64_t, double>> t;  // (index in cand, curve parameter)
  };
  const size_t nv = verts_.size();
  const int n = workers(nv);
  std::vector<Found> found(n);
  on_threads(n, [&](int k) {
    Found& out = found[k];
    for (size_t i = nv * k / n; i < nv * (k + 1) / n; ++i) {
      const int64_t v = verts_[i];
      const int64_t* ball = ball_.data() + ball_start_[v];
      const size_t count = ball_start_[v + 1] - ball_start_[v];
      const double old_min = ball_min_angle(points_, tris_, ball, count);
      const auto& s = shape_[v];
      // inside a curve that is not a line: the tangent direction, the neighbours' parameters
      const bool on_curve = kind_[v] == 3;
      const Curve* curve = on_curve ? &lines_[curve_[v].curve] : nullptr;
      double tn[2] = {0.0, 0.0};
      Vec2 tangent_slide{0.0, 0.0};
      if (on_curve) {
        const CurveSlide& cs = curve_[v];
        for (int j = 0; j < 2; ++j) {
          const int64_t u = cs.nb[j];
          tn[j] = kind_[u] == 3 && std::isfinite(cs.off[j]) ? curve_[u].t + cs.off[j] : cs.tn[j];
        }
        const Vec2 dt = curve->derivative(cs.t);
        const double len = norm(dt);
        if (len > 0.0) tangent_slide = unit_slide(s, (1.0 / len) * dt);
      }
      for (double scale : scales)
        for (int j = 0; j < d; ++j) {
          const Vec2 dv = kind_[v] == 1 ? signs[j] * slide_[v]
                          : on_curve    ? signs[j] * tangent_slide
                                        : Vec2{s[0] * dirs[j].x + s[1] * dirs[j].y,
                                               s[2] * dirs[j].x + s[3] * dirs[j].y};
          Vec2 p = points_[v] + (scale * step_[v]) * dv;
          if (!line_.empty() && line_[v] >= 0) p = lines_[line_[v]].line_projection(p);
          double t = 0.0;
          if (on_curve) {
            if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
            t = curve->project_local(p, tn[0], tn[1], curve_[v].t);
            if (t == tn[0] || t == tn[1]) continue;  // onto a neighbour
            if (opts_.hausdorff > 0.0 && (curve->chord_deviation(tn[0], t) > opts_.hausdorff ||
                                          curve->chord_deviation(t, tn[1]) > opts_.hausdorff))
              continue;  // a chord beyond the Hausdorff bound
            p = curve->evaluate(t);
          }
          if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
          if (p.x == points_[v].x && p.y == points_[v].y) continue;  // no move
          if (!move_is_valid(points_, tris_, ball, count, v, p, floor, old_min)) continue;
          out.slot.push_back((int32_t)i);
          out.cand.push_back(p);
          if (on_curve) out.t.push_back({(int64_t)(out.cand.size() - 1), t});
        }
    }
  });
  cand_slot_.clear();
  cand_.clear();
  cand_t_.clear();
  for (const Found& f : found) {
    const int64_t offset = (int64_t)cand_.size();
    cand_slot_.insert(cand_slot_.end(), f.slot.begin(), f.slot.end());
    cand_.insert(cand_.end(), f.cand.begin(), f.cand.end());
    for (const auto& [c, t] : f.t) cand_t_.push_back({c + offset, t});
  }
}

int Polisher::workers(size_t work) const {
  constexpr size_t kMinWorkPerThread = 1024;
  return (int)std::max<size_t>(1, std::min<size_t>(std::max(1, opts_.threads), work / kMinWorkPerThread));
}

size_t Polisher::propose(double theta_offset) {
  if (pending_)
    throw std::invalid_argument("propose() called again before accept() took f at the " +
                                std::to_string(n_queries_) + " points of the last proposal");
  if (!std::isfinite(theta_offset))
    throw std::invalid_argument("theta_offset must be finite, got " + std::to_string(theta_offset));
  n_queries_ = 0;
  while (stop_.empty()) {
    if (!start_pass() || !select_vertices()) break;
    make_candidates(theta_offset);
    if (!cand_.empty()) {
      make_queries();
      pending_ = true;
      break;
    }
    finish_pass(std::vector<uint8_t>(verts_.size(), 0));  // nothing to evaluate
    theta_offset = std::fmod(theta_offset + kGoldenFraction, 1.0);
  }
  return n_queries_;
}

size_t Polisher::accept(const double* values, size_t count) {
  if (!pending_) throw std::invalid_argument("accept() called without a pending proposal");
  if (count != n_queries_)
    throw std::invalid_argument("values has " + std::to_string(count) + " entries, expected " +
                                std::to_string(n_queries_) + " (one per point proposed)");
  require_finite(values, values + count, "values");
  pending_ = false;
  // Best candidate per vertex (the first of the least ball error: its maximum, or for Lp
  // the sum of its contributions), if below the margin.
  const size_t nv = verts_.size();
  const bool sum = est_.integral();
  std::vector<int64_t> best(nv, -1);
  std::vector<double> bound(nv);
  for (size_t i = 0; i < nv; ++i) bound[i] = ball_max_[i] * (1.0 - (sum ? kSumAcceptMargin : kAcceptMargin));
  // candidates in ranges of whole vertices (their candidates are listed together, in
  // vertex order) on the threads
  const size_t nc = cand_.size();
  const int n = workers(nc);
  std::vector<size_t> first(n + 1, nc);
  for (int k = 0; k < n; ++k)
    first[k] = std::lower_bound(cand_slot_.begin(), cand_slot_.end(), (int32_t)(nv * k / n)) - cand_slot_.begin();
  on_threads(n, [&](int k) {
    double* scratch = node_err_[k].data();
    for (size_t c = first[k]; c < first[k + 1]; ++c) {
      const int32_t i = cand_slot_[c];
      const int64_t pairs = cand_pairs_[c + 1] - cand_pairs_[c];
      double ball = sum ? 0.0 : -std::numeric_limits<double>::infinity();
      // from the ball's worst triangle on: a candidate that does not lower it stops there
      // (for a sum, once the partial sum reaches the bound: contributions are >= 0)
      for (int64_t t = 0, bp = ball_first_[i]; t < pairs && ball < bound[i]; ++t, bp = (bp + 1) % pairs) {
        const double e = pair_err_[cand_pairs_[c] + bp] = pair_error(c, bp, values, bound[i], scratch);
        ball = sum ? ball + e : std::max(ball, e);
      }
      if (ball < bound[i]) {
        best[i] = (int64_t)c;
        bound[i] = ball;
      }
    }
  });
  std::vector<uint8_t> improved(nv, 0);
  size_t moved = 0;
  for (size_t i = 0; i < nv; ++i) {
    const int64_t c = best[i];
    if (c < 0) continue;
    const int64_t v = verts_[i];
    points_[v] = cand_[c];
    fv_[v] = values[c];
    if (kind_[v] == 3) {  // its parameter: the candidates on curves are listed in order
      const auto it = std::lower_bound(cand_t_.begin(), cand_t_.end(), std::make_pair(c, -1e300));
      curve_[v].t = it->second;
    }
    for (int64_t bp = 0; bp < ball_start_[v + 1] - ball_start_[v]; ++bp) {
      const int64_t t = ball_[ball_start_[v] + bp];
      err_[t] = pair_err_[cand_pairs_[c] + bp];
      if (err_[t] >= threshold_ && !in_pool_[t]) {
        in_pool_[t] = 1;
        pool_.push_back(t);
      }
    }
    improved[i] = 1;
    ++moved;
  }
  moves_ += (long long)moved;
  finish_pass(improved);
  return moved;
}

std::vector<int64_t> Polisher::candidate_vertices() const {
  std::vector<int64_t> out;
  if (!pending_) return out;
  for (int32_t i : cand_slot_) out.push_back(verts_[i]);
  return out;
}

void Polisher::finish_pass(const std::vector<uint8_t>& improved) {
  for (size_t i = 0; i < verts_.size(); ++i) step_[verts_[i]] *= improved[i] ? kStepGrowth : kStepShrink;
}

}  // namespace anisoadapt
