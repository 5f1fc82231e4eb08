// The error estimate of polishing's candidate moves (members of Polisher, see
// polish.cpp for the pass loop): where f is needed for the balls of a pass's candidates,
// and each ball triangle's estimated error max_r |sum_j B[r][j] e_j| from f there, where
// e = f - Pi_h f at the estimator nodes (the error of the fitted degree-`fit_order`
// interpolant on the dense lattice; anisoadapt.polish.error_estimator), or for Lp its
// contribution area x sum_r w_r |ê_r|^p (ErrorEstimator). Each distinct
// point is asked for once per candidate; the coordinates are those a per-triangle
// evaluation would give, bit for bit.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "anisoadapt/polish.hpp"
#include "threads.hpp"

namespace anisoadapt {
namespace {

constexpr size_t kBlock = 8;  // estimator rows evaluated together
constexpr int32_t kFixedNode = -2, kInteriorNode = -1;  // Polisher::node_class_

int corner_of(const std::array<int64_t, 3>& tri, int64_t v) { return tri[0] == v ? 0 : tri[1] == v ? 1 : 2; }

// An estimator node of a triangle with its corners q: the same expression for every
// triangle, so that a node on an edge shared by two triangles (the other weight exactly
// 0) gets the same coordinates, bit for bit, from both.
Vec2 node_point(const Vec2 q[3], const std::array<double, 3>& b) {
  return Vec2{q[0].x * b[0] + q[1].x * b[1] + q[2].x * b[2], q[0].y * b[0] + q[1].y * b[1] + q[2].y * b[2]};
}

// out[r] = sum_j bt[j][r] e[j] over a block of kBlock rows stored transposed (bt[j][r]):
// each sum in the order of the plain loop over j, two rows per vector operation.
void block_rows(const double* bt, const double* e, size_t k, double out[]) {
  static_assert(kBlock == 8);
#if defined(__GNUC__)
  typedef double v2d __attribute__((vector_size(16)));
  v2d s[4] = {};
  for (size_t j = 0; j < k; ++j) {
    const v2d ej = {e[j], e[j]};
    for (int i = 0; i < 4; ++i) {
      v2d b;
      std::memcpy(&b, bt + j * kBlock + 2 * i, sizeof b);
      s[i] += b * ej;
    }
  }
  std::memcpy(out, s, kBlock * sizeof(double));
#else
  for (size_t r = 0; r < kBlock; ++r) out[r] = 0.0;
  for (size_t j = 0; j < k; ++j)
    for (size_t r = 0; r < kBlock; ++r) out[r] += bt[j * kBlock + r] * e[j];
#endif
}

// max_r |sum_j bt[j][r] e[j]| over a block (block_rows).
double block_max(const double* bt, const double* e, size_t k) {
  double out[kBlock];
  block_rows(bt, e, k, out);
  double worst = 0.0;
  for (double x : out) worst = std::max(worst, std::fabs(x));
  return worst;
}

// |x|^p, exactly x * x for p = 2.
double power(double x, double p) {
  x = std::fabs(x);
  return p == 2.0 ? x * x : p == 1.0 ? x : std::pow(x, p);
}

// e^T Q e for a k x k row-major Q, signed.
double e_form(const double* q, const double* e, size_t k) {
  double sum = 0.0;
  for (size_t i = 0; i < k; ++i) {
    double row = 0.0;
    for (size_t j = 0; j < k; ++j) row += q[i * k + j] * e[j];
    sum += e[i] * row;
  }
  return sum;
}

// e^T Q e for a k x k row-major Q (not below 0: rounding of a positive semi-definite form).
double quadratic(const double* q, const double* e, size_t k) { return std::max(e_form(q, e, k), 0.0); }

}  // namespace

// The estimator matrix in blocks, and per corner c and node j whether the node is fixed
// (no weight on c), on a spoke edge (one other weight 0: the edge from c to spoke_to_;
// the id numbers the distinct weight pairs on such edges) or interior.
void Polisher::prepare_estimator() {
  const size_t k = est_.nodes.size(), blocks = (est_.rows + kBlock - 1) / kBlock;
  node_err_.assign(std::max(1, opts_.threads), std::vector<double>(k));
  fit_blocks_.assign(blocks * k * kBlock, 0.0);  // zero rows pad the last block
  for (size_t r = 0; r < est_.rows; ++r)
    for (size_t j = 0; j < k; ++j)
      fit_blocks_[(r / kBlock) * k * kBlock + j * kBlock + r % kBlock] = est_.fit[r * k + j];
  // p = 2 (and H1): the quadratic forms of the contributions (quad_), the same sums with
  // k x k multiply-adds a triangle instead of rows x k
  quad_.clear();
  const bool h1 = est_.h1(), squares = est_.integral() && est_.p == 2.0 && est_.rows > 0;
  if (h1 || squares) {
    const size_t forms = h1 ? 3 : 1;
    quad_.assign(forms * k * k, 0.0);
    for (size_t r = 0; r < est_.rows; ++r) {
      const double w = est_.weights[r];
      for (size_t f = 0; f < forms; ++f) {
        // rows (a, b): the fit's row r, or the derivative rows (0, 0), (0, 1), (1, 1)
        const double* ra = h1 ? &est_.gradient[(2 * r + (f == 2)) * k] : &est_.fit[r * k];
        const double* rb = h1 ? &est_.gradient[(2 * r + (f >= 1)) * k] : ra;
        double* q = quad_.data() + f * k * k;
        for (size_t i = 0; i < k; ++i)
          for (size_t j = 0; j < k; ++j) q[i * k + j] += w * 0.5 * (ra[i] * rb[j] + rb[i] * ra[j]);
      }
    }
  }
  node_class_.assign(3 * k, kInteriorNode);
  spoke_to_.assign(3 * k, 0);
  std::vector<std::pair<double, double>> pairs;  // (weight on c, weight on the other end)
  auto spoke_end = [](const std::array<double, 3>& b, int c) {  // -1: not on a spoke edge of c
    const int c1 = (c + 1) % 3, c2 = (c + 2) % 3;
    if (b[c] == 0.0 || (b[c1] != 0.0 && b[c2] != 0.0)) return -1;
    return b[c1] == 0.0 ? c2 : c1;
  };
  for (int c = 0; c < 3; ++c)
    for (const auto& b : est_.nodes)
      if (spoke_end(b, c) >= 0) pairs.emplace_back(b[c], b[spoke_end(b, c)]);
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  n_spoke_ids_ = std::max<size_t>(1, pairs.size());
  for (int c = 0; c < 3; ++c)
    for (size_t j = 0; j < k; ++j) {
      const auto& b = est_.nodes[j];
      const int to = spoke_end(b, c);
      if (b[c] == 0.0) {
        node_class_[c * k + j] = kFixedNode;
      } else if (to >= 0) {
        const std::pair<double, double> w{b[c], b[to]};
        node_class_[c * k + j] = (int32_t)(std::lower_bound(pairs.begin(), pairs.end(), w) - pairs.begin());
        spoke_to_[c * k + j] = to;
      }
    }
}

// Which query holds each estimator node of each ball triangle of vertex slot i: nodes
// with no weight on the moving vertex are "fixed" (one query per vertex), the others
// "moving" (one query per candidate); a moving node on a spoke edge, shared by the two
// triangles on either side, is asked for once (same other vertex, same two weights, so
// the same coordinates bit for bit: the third term of node_point is an exact 0).
void Polisher::index_nodes(size_t i) {
  const int64_t v = verts_[i];
  const size_t k = est_.nodes.size();
  const int64_t fixed0 = (int64_t)fixed_pts_.size(), moving0 = (int64_t)moving_.size();
  if (++spoke_stamp_ == 0) {  // wrapped: clear the stamps
    std::fill(neighbour_stamp_.begin(), neighbour_stamp_.end(), 0);
    spoke_stamp_ = 1;
  }
  spoke_refs_.clear();
  for (int64_t bp = 0; bp < ball_start_[v + 1] - ball_start_[v]; ++bp) {
    const auto& tri = tris_[ball_[ball_start_[v] + bp]];
    const int c = corner_of(tri, v);
    const Vec2 q[3] = {points_[tri[0]], points_[tri[1]], points_[tri[2]]};
    const int32_t* cls = node_class_.data() + c * k;
    for (size_t j = 0; j < k; ++j) {
      const auto& b = est_.nodes[j];
      if (cls[j] == kFixedNode) {
        node_ref_.push_back(-1 - (int32_t)((int64_t)fixed_pts_.size() - fixed0));
        fixed_pts_.push_back(node_point(q, b));
        continue;
      }
      int32_t* spoke = nullptr;  // the slot of this spoke node, shared with the other side
      if (cls[j] >= 0) {         // on the spoke edge to corner spoke_to_[c * k + j]
        const int64_t u = tri[spoke_to_[c * k + j]];
        if (neighbour_stamp_[u] != spoke_stamp_) {
          neighbour_stamp_[u] = spoke_stamp_;
          neighbour_slot_[u] = (int32_t)(spoke_refs_.size() / n_spoke_ids_);
          spoke_refs_.resize(spoke_refs_.size() + n_spoke_ids_, -1);
        }
        spoke = &spoke_refs_[neighbour_slot_[u] * n_spoke_ids_ + cls[j]];
      }
      int32_t ref = spoke ? *spoke : -1;
      if (ref < 0) {
        ref = (int32_t)((int64_t)moving_.size() - moving0);
        if (spoke) *spoke = ref;
        moving_.push_back(MovingNode{{q[0].x * b[0], q[1].x * b[1], q[2].x * b[2]},
                                     {q[0].y * b[0], q[1].y * b[1], q[2].y * b[2]}, b[c], c});
      }
      node_ref_.push_back(ref);
    }
  }
}

// The layout of the queries: the candidate positions; the fixed nodes of each vertex
// with a candidate; then, per candidate, its moving nodes.
void Polisher::make_queries() {
  const size_t nc = cand_.size(), nv = verts_.size();
  node_ref_start_.assign(nv + 1, 0);
  fixed_start_.assign(nv + 1, 0);
  moving_start_.assign(nv + 1, 0);
  node_ref_.clear();
  fixed_pts_.clear();
  moving_.clear();
  for (size_t i = 0, c = 0; i < nv; ++i) {
    const bool used = c < nc && cand_slot_[c] == (int32_t)i;
    while (c < nc && cand_slot_[c] == (int32_t)i) ++c;
    if (used) index_nodes(i);
    node_ref_start_[i + 1] = (int64_t)node_ref_.size();
    fixed_start_[i + 1] = (int64_t)fixed_pts_.size();
    moving_start_[i + 1] = (int64_t)moving_.size();
  }
  size_t total = nc + fixed_pts_.size();
  cand_base_.resize(nc);
  cand_pairs_.assign(1, 0);
  for (size_t c = 0; c < nc; ++c) {
    const size_t i = cand_slot_[c];
    const int64_t v = verts_[i];
    cand_base_[c] = (int64_t)total;
    total += moving_start_[i + 1] - moving_start_[i];
    cand_pairs_.push_back(cand_pairs_.back() + (ball_start_[v + 1] - ball_start_[v]));
  }
  n_queries_ = total;
  pair_err_.resize(cand_pairs_.back());
}

void Polisher::write_queries(double* x, double* y) const {
  if (!pending_) throw std::invalid_argument("write_queries() called without a pending proposal");
  size_t at = 0;
  for (const Vec2& p : cand_) x[at] = p.x, y[at++] = p.y;
  for (const Vec2& p : fixed_pts_) x[at] = p.x, y[at++] = p.y;
  // each candidate's moving nodes from cand_base_[c] on: candidate ranges on the threads
  const size_t nc = cand_.size();
  const int n = workers(nc);
  on_threads(n, [&](int k) {
    for (size_t c = nc * k / n; c < nc * (k + 1) / n; ++c) {
      const size_t i = cand_slot_[c];
      const Vec2 p = cand_[c];
      int64_t to = cand_base_[c];
      for (int64_t s = moving_start_[i]; s < moving_start_[i + 1]; ++s) {
        // node_point with the moving corner at p: the same sum in the same order
        const MovingNode& node = moving_[s];
        double tx[3] = {node.tx[0], node.tx[1], node.tx[2]}, ty[3] = {node.ty[0], node.ty[1], node.ty[2]};
        tx[node.corner] = p.x * node.weight;
        ty[node.corner] = p.y * node.weight;
        x[to] = tx[0] + tx[1] + tx[2];
        y[to++] = ty[0] + ty[1] + ty[2];
      }
    }
  });
}

// The estimated error of ball triangle bp of candidate c from f at its nodes: for
// L-infinity its maximum, stopping early (returning a value >= bound) once it reaches
// `bound`; for Lp its contribution area x sum_r w_r |ê_r|^p (see ErrorEstimator), in full.
double Polisher::pair_error(size_t c, int64_t bp, const double* values, double bound, double* scratch) const {
  const size_t k = est_.nodes.size(), i = cand_slot_[c];
  const int64_t v = verts_[i];
  const auto& tri = tris_[ball_[ball_start_[v] + bp]];
  double fq[3] = {fv_[tri[0]], fv_[tri[1]], fv_[tri[2]]};
  fq[corner_of(tri, v)] = values[c];
  const int32_t* ref = node_ref_.data() + node_ref_start_[i] + bp * k;
  const double* fixed = values + cand_.size() + fixed_start_[i];
  const double* moving = values + cand_base_[c];
  double* e = scratch;
  double worst = 0.0;
  for (size_t j = 0; j < k; ++j) {
    const auto& b = est_.nodes[j];
    const double fj = ref[j] >= 0 ? moving[ref[j]] : fixed[-1 - ref[j]];
    e[j] = fj - (fq[0] * b[0] + fq[1] * b[1] + fq[2] * b[2]);
    if (est_.rows == 0) worst = std::max(worst, std::fabs(e[j]));
  }
  if (est_.integral()) {
    Vec2 q[3] = {points_[tri[0]], points_[tri[1]], points_[tri[2]]};
    q[corner_of(tri, v)] = cand_[c];
    const double area = 0.5 * ((q[1].x - q[0].x) * (q[2].y - q[0].y) - (q[1].y - q[0].y) * (q[2].x - q[0].x));
    const double p = est_.p, *w = est_.weights.data();
    double sum = 0.0;
    if (est_.h1()) {
      // the barycentric derivatives (g0, g1) mapped by the inverse transpose of the
      // Jacobian J = [a b] = [q0 - q2, q1 - q2]:
      // |J^-T (g0, g1)|^2 = (|b|^2 g0^2 - 2 a.b g0 g1 + |a|^2 g1^2) / det^2
      const Vec2 a = q[0] - q[2], b = q[1] - q[2];
      const double det = a.x * b.y - b.x * a.y;
      if (det == 0.0) return std::numeric_limits<double>::infinity();
      const double s00 = quadratic(quad_.data(), e, k), s01 = e_form(quad_.data() + k * k, e, k),
                   s11 = quadratic(quad_.data() + 2 * k * k, e, k);
      const double g = ((b.x * b.x + b.y * b.y) * s00 - 2.0 * (a.x * b.x + a.y * b.y) * s01 +
                        (a.x * a.x + a.y * a.y) * s11) / (det * det);
      return std::fabs(area) * std::max(g, 0.0);
    }
    if (!quad_.empty()) return std::fabs(area) * quadratic(quad_.data(), e, k);
    if (est_.rows == 0) {
      for (size_t j = 0; j < k; ++j) sum += w[j] * power(e[j], p);
    } else {
      double out[kBlock];
      for (size_t blk = 0; blk * kBlock < est_.rows; ++blk) {
        block_rows(fit_blocks_.data() + blk * k * kBlock, e, k, out);
        for (size_t r = blk * kBlock; r < std::min(est_.rows, (blk + 1) * kBlock); ++r)
          sum += w[r] * power(out[r - blk * kBlock], p);
      }
    }
    return std::fabs(area) * sum;
  }
  for (size_t blk = 0; blk * kBlock < est_.rows && worst < bound; ++blk)
    worst = std::max(worst, block_max(fit_blocks_.data() + blk * k * kBlock, e, k));
  return worst;
}

}  // namespace anisoadapt
