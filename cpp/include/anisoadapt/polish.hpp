// The pass loop of measured-error polishing (anisoadapt.polish.polish), with the
// evaluation of f left to the caller: propose() lists the points where f is needed for
// one pass, accept() takes f there and applies the pass. No CGAL type appears here.
#pragma once

#include <array>
#include <cmath>
#include <limits>
#include <cstdint>
#include <string>
#include <vector>

#include "anisoadapt/curve.hpp"
#include "anisoadapt/metric.hpp"

namespace anisoadapt {

struct Geometry;  // remesh.hpp

// Mirrors the pass-loop fields of anisoadapt.options.PolishOptions.
struct PolishSettings {
  double min_angle = 1.0;  // degrees: no move makes an angle below min(this, the ball's smallest)
  double fraction = 0.3;   // at most this fraction of the triangles are worked on per pass
  double tail = 0.8;       // ... those with an error of at least tail x the maximum
  int directions = 8;      // candidate directions per vertex (each at a full and a half step)
  int iterations = 200;    // passes at most
  int patience = 15;       // passes without the top-1% mean error dropping before stopping
  // With a geometry: no move along a curve that is not a line makes a chord to a curve
  // neighbour farther than this from the curve (absolute; 0: no bound).
  double hausdorff = 0.0;
  // Threads of each pass's candidates, estimates and queries (the vertices of a pass are
  // independent; the result does not depend on the count).
  int threads = 1;
};

// Per-vertex steps, in units of metric length: initial value, growth on an accepted move,
// shrinking on a rejected one, and the floor below which a vertex is no longer moved.
constexpr double kInitialStep = 0.15;
constexpr double kStepGrowth = 1.5;
constexpr double kStepShrink = 0.5;
constexpr double kMinStep = 1e-4;

// The error estimate of a triangle from f at `nodes` (k barycentric triples). Let
// ê_r = sum_j fit[r][j] e_j over the e_j = f - Pi_h f at the nodes (with `fit`, d x k
// row-major: the fitted error at the d points of a dense lattice), or ê_r = e_r without
// (empty; then the nodes are the samples, d = k). With p = inf (L-infinity) the estimate
// is max_r |ê_r|; with a finite p >= 1 (Lp) it is the triangle's contribution
// area x sum_r weights[r] |ê_r|^p, an estimate of int_K |f - Pi_h f|^p when the weights
// are a quadrature rule on the samples for a triangle of area 1 (anisoadapt.polish uses
// the composite vertex rule of the dense lattice's sub-triangles; the triangle's own
// vertices, where the error is 0, carry the rest of the weight).
// For the H1 seminorm (`gradient`, 2d x k row-major: rows 2r and 2r + 1 the derivatives
// of the fitted error at dense point r along the first two barycentric coordinates, b0
// and b1 with b2 = 1 - b0 - b1): the contribution is area x sum_r weights[r] |grad ê_r|^2,
// the physical gradient from those two by the triangle's Jacobian; p is then 2.
struct ErrorEstimator {
  std::vector<std::array<double, 3>> nodes;
  std::vector<double> fit;
  size_t rows = 0;  // d; 0 without a fit
  double p = std::numeric_limits<double>::infinity();
  std::vector<double> weights;  // d entries (k without a fit) for a finite p, else empty
  std::vector<double> gradient;  // H1: 2d x k, else empty
  bool integral() const { return !std::isinf(p); }
  bool h1() const { return !gradient.empty(); }
};

class Polisher {
 public:
  // points (n), triangles (m, counter-clockwise), fv = f at the points, errors (m) the
  // current per-triangle errors (in the estimator's units: maxima, or Lp contributions),
  // shape (n, row-major 2x2) the step shape M^-1/2 per
  // vertex, active (n, or empty for all) the vertices that may move. Boundary vertices
  // slide along their straight segment, corners stay (boundary_info). With a `geometry`
  // (struct Geometry, remesh.hpp; edge_curves need not list every boundary edge) the
  // vertices are classified by curve_kinds instead: a vertex inside a line curve
  // (boundary or interface) slides along it, its candidates projected onto the line; a
  // vertex inside a curve that is not a line slides along its tangent, its candidates
  // projected onto the piece of the curve between its two curve neighbours (so it cannot
  // pass them); corners and vertices of unlisted boundary edges stay where they are. Throws std::invalid_argument naming the first bad value.
  Polisher(std::vector<Vec2> points, std::vector<std::array<int64_t, 3>> triangles,
           std::vector<double> fv, std::vector<double> errors,
           std::vector<std::array<double, 4>> shape, std::vector<uint8_t> active,
           ErrorEstimator estimator, PolishSettings settings, const Geometry* geometry = nullptr);

  // Starts the next pass with its directions rotated by theta_offset (a fraction of the
  // angle between two directions) and returns how many points f is needed at:
  // write_queries() gives them. 0 once polishing is over (stop_reason() says why). A pass
  // whose candidates all fail the geometric check needs no f: it is applied at once and
  // the next pass is tried, with the offset advanced by the golden ratio.
  size_t propose(double theta_offset);
  // The points of the pending proposal, x[0 .. proposed()) and y: the candidate
  // positions, then the estimator nodes of their ball triangles (each distinct point
  // once per candidate; those that do not move with it once per vertex).
  void write_queries(double* x, double* y) const;
  // f at the points of the last proposal (values[i] for point i): moves each vertex to
  // its candidate of least estimated ball error if that lowers the ball's error (its
  // maximum for p = inf, the sum of its triangles' contributions for a finite p), and
  // updates errors and steps. Returns the number of vertices moved.
  size_t accept(const double* values, size_t count);

  bool pending() const { return pending_; }
  size_t proposed() const { return n_queries_; }
  // The vertex of each candidate of the pending proposal (its first entries).
  std::vector<int64_t> candidate_vertices() const;
  const std::vector<Vec2>& points() const { return points_; }
  const std::vector<double>& vertex_values() const { return fv_; }
  const std::vector<double>& errors() const { return err_; }
  const std::vector<double>& steps() const { return step_; }
  long long moves() const { return moves_; }
  int passes() const { return passes_; }
  const std::string& stop_reason() const { return stop_; }

 private:
  bool stop(const char* why) {  // ends polishing; false
    stop_ = why;
    return false;
  }
  bool start_pass();
  void refresh_pool();
  void rebuild_pool();
  bool select_vertices();
  void make_candidates(double theta_offset);
  void make_queries();
  void prepare_estimator();
  void index_nodes(size_t i);
  double pair_error(size_t c, int64_t bp, const double* values, double bound, double* scratch) const;
  // Threads for a pass over `work` items (1 below a few thousand: not worth starting them).
  int workers(size_t work) const;
  void finish_pass(const std::vector<uint8_t>& improved);

  std::vector<Vec2> points_;
  std::vector<std::array<int64_t, 3>> tris_;
  std::vector<double> fv_, err_, step_;
  std::vector<std::array<double, 4>> shape_;
  std::vector<uint8_t> active_;
  std::vector<int8_t> kind_;
  std::vector<Vec2> slide_;  // per sliding vertex: its segment direction in unit metric length
  std::vector<int> line_;    // with a geometry: per vertex the line it slides on, or -1
  std::vector<Curve> lines_;
  std::vector<CurveSlide> curve_;  // with a geometry: per vertex sliding along a curve that is not a line (kind 3)
  std::vector<int64_t> ball_start_, ball_;  // vertex -> triangles, compressed rows
  ErrorEstimator est_;
  PolishSettings opts_;

  // The triangles with an error of at least threshold_ (and possibly some that dropped
  // below it since): every triangle above it is listed, so selections need not scan all.
  std::vector<int64_t> pool_;
  std::vector<uint8_t> in_pool_;
  double threshold_ = 0.0;

  // The current pass.
  std::vector<int64_t> worst_, order_, verts_;  // triangles, vertices, the independent set
  std::vector<double> ball_max_;                // per vertex of verts_: its ball's maximum (sum for Lp)
  std::vector<int64_t> ball_first_;             // ... and where in its ball that is
  std::vector<uint32_t> seen_, blocked_;        // per vertex: stamp_ when seen / blocked this pass
  uint32_t stamp_ = 0;
  std::vector<int32_t> cand_slot_;  // per candidate: its vertex's index in verts_
  std::vector<Vec2> cand_;
  std::vector<std::pair<int64_t, double>> cand_t_;  // (candidate, curve parameter) of the candidates of kind-3 vertices
  std::vector<int64_t> cand_base_;   // per candidate: the query of its first moving node
  std::vector<int64_t> cand_pairs_;  // candidate c's (candidate, ball triangle) pairs: [c] .. [c + 1]
  std::vector<double> pair_err_;     // per pair: its estimated error
  // Per vertex slot i: for each (ball triangle, node) the query it reads, relative to the
  // vertex's fixed nodes (-1 - f) or to the candidate's moving nodes (>= 0), in
  // node_ref_[node_ref_start_[i] ..]; its fixed nodes fixed_pts_[fixed_start_[i] ..], and
  // its moving nodes moving_[moving_start_[i] ..] as the terms of node_point but the
  // moving corner's.
  std::vector<int64_t> node_ref_start_, fixed_start_, moving_start_;
  std::vector<int32_t> node_ref_;
  std::vector<Vec2> fixed_pts_;
  struct MovingNode {
    double tx[3], ty[3];  // q_i.x b_i, q_i.y b_i
    double weight;        // b of the moving corner
    int corner;
  };
  std::vector<MovingNode> moving_;
  // While indexing one vertex: per neighbour u (stamped), its row of n_spoke_ids_ slots
  // in spoke_refs_ for the moving nodes on the edge to u.
  std::vector<uint32_t> neighbour_stamp_;
  std::vector<int32_t> neighbour_slot_, spoke_refs_;
  uint32_t spoke_stamp_ = 0;
  std::vector<int32_t> node_class_, spoke_to_;  // per (corner, node): see prepare_estimator
  size_t n_spoke_ids_ = 1;
  std::vector<std::vector<double>> node_err_;  // per thread: f - Pi_h f at the estimator nodes of one pair
  std::vector<double> fit_blocks_;  // est_.fit in blocks of rows, transposed (see pair_error)
  // p = 2 and H1 with a fit: the contributions as quadratic forms in the nodes' errors e
  // (sum_r w_r (B e)_r^2 = e^T Q e, Q = B^T diag(w) B, k x k row-major; for H1 the three of
  // the two barycentric derivative rows, Q00, sym(Q01), Q11), instead of the rows one by one
  std::vector<double> quad_;
  size_t n_queries_ = 0;
  std::vector<double> scratch_;
  std::vector<int64_t> scratch_index_;
  bool pending_ = false;

  double best_progress_;
  int best_pass_ = 0;
  int passes_ = 0;
  long long moves_ = 0;
  std::string stop_;
};

}  // namespace anisoadapt
