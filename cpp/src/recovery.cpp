// Hessian recovery by a local weighted least-squares quadratic fit: the "quadratic" method
// of anisoadapt.recovery (its numpy version stays there as the tests' reference). At vertex
// i, with dx_k = (x_k - x_i) / h_i (h_i the mean 1-ring edge length) and df_k = f_k - f_i,
// the five unknowns (g, H) minimise sum_k w_k (g . dx_k + dx_k^T H dx_k / 2 - df_k)^2,
// w_k = 1 / (1 + |dx_k|^2), over the 2-ring. A stencil with fewer than 8 points at nonzero
// distance, or whose 5x5 normal matrix has lambda_min <= 1e-8 lambda_max, is widened to the
// 3-ring; a system still rank-deficient there gets a Tikhonov term 1e-10 lambda_max (1 for
// a zero matrix), so the result is always finite. Exact for quadratics on unisolvent
// stencils. Cf. polynomial preserving recovery (Zhang & Naga, SIAM J. Sci. Comput. 2005).
#include "anisoadapt/recovery.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace anisoadapt {
namespace {

// The constants of anisoadapt/recovery.py.
constexpr double kRcondFallback = 1e-8;     // lambda_min <= this * lambda_max: widen the ring
constexpr double kRcondRegularise = 1e-10;  // Tikhonov term, relative to lambda_max
constexpr int kMinStencil = 8;              // fewer stencil points: widen the ring
constexpr size_t kVerticesPerThread = 20000;  // fewer: one thread (start-up costs more)
constexpr int kUnknowns = 5;                // design row (x, y, x^2/2, x y, y^2/2)
constexpr int kMaxJacobiSweeps = 50;        // 2-6 are typical

using Matrix5 = std::array<std::array<double, kUnknowns>, kUnknowns>;
using Vector5 = std::array<double, kUnknowns>;
using Triangle = std::array<int64_t, 3>;

// Edge graph as CSR: the neighbours of v, sorted and distinct, are
// neighbours[start[v] .. start[v + 1]).
struct Adjacency {
  std::vector<int64_t> start;
  std::vector<int32_t> neighbours;
};

// Sort-based: the directed half-edges are bucketed by tail (counting sort), then each
// row is sorted and deduplicated in place. Degenerate triangles make no self-loops.
Adjacency vertex_adjacency(const Triangle* triangles, size_t n_triangles, size_t n) {
  auto each_half_edge = [&](auto&& visit) {
    for (size_t t = 0; t < n_triangles; ++t)
      for (int k = 0; k < 3; ++k) {
        const int64_t a = triangles[t][k], b = triangles[t][(k + 1) % 3];
        if (a != b) visit(a, b), visit(b, a);
      }
  };
  Adjacency adj;
  adj.start.assign(n + 1, 0);
  each_half_edge([&](int64_t a, int64_t) { ++adj.start[a + 1]; });
  for (size_t v = 0; v < n; ++v) adj.start[v + 1] += adj.start[v];
  adj.neighbours.resize(adj.start[n]);
  std::vector<int64_t> fill(adj.start.begin(), adj.start.end() - 1);
  each_half_edge([&](int64_t a, int64_t b) { adj.neighbours[fill[a]++] = (int32_t)b; });
  int32_t* nb = adj.neighbours.data();
  int64_t out = 0;  // rows are compacted towards the front: out <= start[v] always
  for (size_t v = 0; v < n; ++v) {
    const int64_t lo = adj.start[v], hi = adj.start[v + 1];
    std::sort(nb + lo, nb + hi);
    const int64_t end = std::unique(nb + lo, nb + hi) - nb;
    adj.start[v] = out;
    for (int64_t k = lo; k < end; ++k) nb[out++] = nb[k];
  }
  adj.start[n] = out;
  adj.neighbours.resize(out);
  return adj;
}

// Mean 1-ring edge length per vertex; 1 where undefined (isolated, all neighbours coincident).
std::vector<double> local_lengths(const Vec2* points, const Adjacency& adj, size_t n) {
  std::vector<double> h(n, 1.0);
  for (size_t v = 0; v < n; ++v) {
    const int64_t lo = adj.start[v], hi = adj.start[v + 1];
    double total = 0.0;
    for (int64_t k = lo; k < hi; ++k) total += norm(points[adj.neighbours[k]] - points[v]);
    if (hi > lo && total / (double)(hi - lo) > 0.0) h[v] = total / (double)(hi - lo);
  }
  return h;
}

// The rings around one centre, gathered breadth-first into one reused buffer: the 1-ring
// first, then each widen() appends the vertices at the next graph distance. mark[v] ==
// centre marks v as gathered (the centre itself included, so it is never a member); the
// centres are visited once each, so the marker array is never reset.
class Rings {
 public:
  explicit Rings(size_t n) : mark_(n, -1) {}

  void start(const Adjacency& adj, int32_t centre) {
    centre_ = centre;
    members_.clear();
    layer_ = 0;
    mark_[centre] = centre;
    append_neighbours(adj, centre);
  }

  void widen(const Adjacency& adj) {
    const size_t end = members_.size();
    for (size_t k = layer_; k < end; ++k) append_neighbours(adj, members_[k]);
    layer_ = end;
  }

  const std::vector<int32_t>& members() const { return members_; }

 private:
  void append_neighbours(const Adjacency& adj, int32_t v) {
    for (int64_t k = adj.start[v]; k < adj.start[v + 1]; ++k) {
      const int32_t w = adj.neighbours[k];
      if (mark_[w] != centre_) mark_[w] = centre_, members_.push_back(w);
    }
  }

  std::vector<int32_t> mark_;
  std::vector<int32_t> members_;
  size_t layer_ = 0;  // first member of the outermost layer
  int32_t centre_ = -1;
};

// Weighted normal equations of one vertex's fit, in coordinates scaled by h.
struct NormalEquations {
  Matrix5 a{};  // sum w d d^T (upper triangle accumulated, then mirrored)
  Vector5 b{};  // sum w d df
  int points = 0;  // stencil points at nonzero distance
};

void accumulate(const Vec2* points, const double* values, int32_t centre, double h,
                const int32_t* first, const int32_t* last, NormalEquations& eq) {
  const Vec2 c = points[centre];
  const double fc = values[centre];
  for (const int32_t* it = first; it != last; ++it) {
    const double x = (points[*it].x - c.x) / h, y = (points[*it].y - c.y) / h;
    const double d2 = x * x + y * y;
    const double w = 1.0 / (1.0 + d2);
    const double df = values[*it] - fc;
    const Vector5 d{x, y, 0.5 * (x * x), x * y, 0.5 * (y * y)};
    for (int k = 0; k < kUnknowns; ++k) {
      const double wd = w * d[k];
      eq.b[k] += wd * df;
      for (int l = k; l < kUnknowns; ++l) eq.a[k][l] += wd * d[l];
    }
    eq.points += d2 > 0.0;
  }
  for (int k = 0; k < kUnknowns; ++k)
    for (int l = k + 1; l < kUnknowns; ++l) eq.a[l][k] = eq.a[k][l];
}

// True iff the Cholesky factorisation of a - shift I runs with positive pivots.
bool positive_definite(const Matrix5& a, double shift) {
  Matrix5 l{};
  for (int j = 0; j < kUnknowns; ++j) {
    double d = a[j][j] - shift;
    for (int k = 0; k < j; ++k) d -= l[j][k] * l[j][k];
    if (!(d > 0.0)) return false;
    l[j][j] = std::sqrt(d);
    for (int i = j + 1; i < kUnknowns; ++i) {
      double s = a[i][j];
      for (int k = 0; k < j; ++k) s -= l[i][k] * l[j][k];
      l[i][j] = s / l[j][j];
    }
  }
  return true;
}

struct EigenRange {
  double min, max;
};

// Extreme eigenvalues of a symmetric matrix by cyclic Jacobi rotations (Golub & Van Loan,
// 8.5), until the off-diagonal part is below 1e-16 of the whole in Frobenius norm, which
// bounds the eigenvalue error by about 1e-16 lambda_max (like LAPACK's eigvalsh).
EigenRange eigenvalue_range(Matrix5 a) {
  for (int sweep = 0; sweep < kMaxJacobiSweeps; ++sweep) {
    double off = 0.0, all = 0.0;
    for (int p = 0; p < kUnknowns; ++p)
      for (int q = 0; q < kUnknowns; ++q) (p == q ? all : off) += a[p][q] * a[p][q];
    if (off <= 1e-32 * (all + off)) break;
    for (int p = 0; p < kUnknowns; ++p)
      for (int q = p + 1; q < kUnknowns; ++q) {
        const double apq = a[p][q];
        if (apq == 0.0) continue;
        const double theta = (a[q][q] - a[p][p]) / (2.0 * apq);
        const double t = std::copysign(1.0, theta) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        a[p][p] -= t * apq;
        a[q][q] += t * apq;
        a[p][q] = a[q][p] = 0.0;
        for (int r = 0; r < kUnknowns; ++r) {
          if (r == p || r == q) continue;
          const double arp = a[r][p], arq = a[r][q];
          a[r][p] = a[p][r] = c * arp - s * arq;
          a[r][q] = a[q][r] = s * arp + c * arq;
        }
      }
  }
  EigenRange range{a[0][0], a[0][0]};
  for (int k = 1; k < kUnknowns; ++k)
    range.min = std::min(range.min, a[k][k]), range.max = std::max(range.max, a[k][k]);
  return range;
}

// lambda_min > kRcondFallback * lambda_max, the numpy reference's test on eigvalsh. One
// Cholesky factorisation usually decides it: lambda_max <= trace for a semi-definite
// matrix, so a - 1e-8 trace I positive definite implies it. Only when that fails
// (lambda_min <= 1e-8 trace: the ill-conditioned systems and those just above the
// threshold; none of the 2-ring systems of a 1M-triangle adapted mesh, whose
// lambda_min / lambda_max >= 2e-6) do the Jacobi eigenvalues decide; `range` gets them.
// Both tests err by about 1e-16 lambda_max, so they flag the same systems as eigvalsh
// except within a relative 1e-7 of the threshold.
bool well_conditioned(const Matrix5& a, EigenRange& range) {
  double trace = 0.0;
  for (int k = 0; k < kUnknowns; ++k) trace += a[k][k];
  if (positive_definite(a, kRcondFallback * trace)) return true;
  range = eigenvalue_range(a);
  return range.min > kRcondFallback * range.max;
}

// Solves a x = b by Gaussian elimination with partial pivoting; a is positive definite
// here (well conditioned, or regularised), a zero pivot would give a zero component.
Vector5 solve(Matrix5 a, Vector5 b) {
  for (int col = 0; col < kUnknowns; ++col) {
    int pivot = col;
    for (int r = col + 1; r < kUnknowns; ++r)
      if (std::fabs(a[r][col]) > std::fabs(a[pivot][col])) pivot = r;
    std::swap(a[col], a[pivot]);
    std::swap(b[col], b[pivot]);
    if (a[col][col] == 0.0) continue;
    for (int r = col + 1; r < kUnknowns; ++r) {
      const double factor = a[r][col] / a[col][col];
      for (int k = col + 1; k < kUnknowns; ++k) a[r][k] -= factor * a[col][k];
      b[r] -= factor * b[col];
    }
  }
  Vector5 x{};
  for (int col = kUnknowns - 1; col >= 0; --col) {
    double s = b[col];
    for (int k = col + 1; k < kUnknowns; ++k) s -= a[col][k] * x[k];
    x[col] = a[col][col] != 0.0 ? s / a[col][col] : 0.0;
  }
  return x;
}

// Spread the low 16 bits of v to the even bits.
uint64_t spread_bits(uint64_t v) {
  v &= 0xffff;
  v = (v | (v << 8)) & 0x00ff00ff;
  v = (v | (v << 4)) & 0x0f0f0f0f;
  v = (v | (v << 2)) & 0x33333333;
  v = (v | (v << 1)) & 0x55555555;
  return v;
}

// The vertices sorted by the Morton (Z-order) code of their position on a 2^16 x 2^16
// grid over the bounding box. Visiting the centres in this order keeps the data of their
// stencils in cache whatever the numbering of the mesh (1M triangles numbered at random:
// 0.8 s instead of 1.7 s; about 0.05 s more on an already ordered grid). Each vertex's
// result does not depend on the order.
std::vector<int32_t> spatial_order(const Vec2* points, size_t n) {
  if (n == 0) return {};
  Vec2 lo = points[0], hi = points[0];
  for (size_t v = 1; v < n; ++v) {
    lo = {std::min(lo.x, points[v].x), std::min(lo.y, points[v].y)};
    hi = {std::max(hi.x, points[v].x), std::max(hi.y, points[v].y)};
  }
  const double extent = std::max(hi.x - lo.x, hi.y - lo.y);
  const double scale = extent > 0.0 ? 65535.0 / extent : 0.0;
  std::vector<uint64_t> keys(n);
  for (size_t v = 0; v < n; ++v) {
    const uint64_t qx = (uint64_t)((points[v].x - lo.x) * scale);
    const uint64_t qy = (uint64_t)((points[v].y - lo.y) * scale);
    keys[v] = ((spread_bits(qx) | (spread_bits(qy) << 1)) << 32) | v;
  }
  std::sort(keys.begin(), keys.end());
  std::vector<int32_t> order(n);
  for (size_t k = 0; k < n; ++k) order[k] = (int32_t)(keys[k] & 0xffffffffu);
  return order;
}

void check_input(const Vec2* points, size_t n, const Triangle* triangles, size_t n_triangles,
                 const double* values) {
  if (n > (size_t)std::numeric_limits<int32_t>::max())
    throw std::invalid_argument("more than 2^31 - 1 points: " + std::to_string(n));
  for (size_t v = 0; v < n; ++v)
    if (!std::isfinite(points[v].x) || !std::isfinite(points[v].y))
      throw std::invalid_argument("points contains non-finite (NaN or inf) coordinates, first at vertex " +
                                  std::to_string(v));
  for (size_t v = 0; v < n; ++v)
    if (!std::isfinite(values[v]))
      throw std::invalid_argument("values contains non-finite (NaN or inf) entries, first at vertex " +
                                  std::to_string(v));
  for (size_t t = 0; t < n_triangles; ++t)
    for (int64_t v : triangles[t])
      if (v < 0 || (uint64_t)v >= n)
        throw std::invalid_argument("triangles[" + std::to_string(t) + "] contains vertex index " +
                                    std::to_string(v) + ", expected indices in [0, " +
                                    std::to_string((int64_t)n - 1) + "]");
}

}  // namespace

void recover_hessian_quadratic(const Vec2* points, size_t n_points, const Triangle* triangles,
                               size_t n_triangles, const double* values, Hessian2* hessian, int threads) {
  check_input(points, n_points, triangles, n_triangles, values);
  const Adjacency adj = vertex_adjacency(triangles, n_triangles, n_points);
  const std::vector<double> h = local_lengths(points, adj, n_points);
  const std::vector<int32_t> order = spatial_order(points, n_points);
  // Each vertex's fit reads only its rings: a range of the (spatial) order per thread.
  auto fit = [&](size_t lo, size_t hi) {
    Rings rings(n_points);
    for (size_t j = lo; j < hi; ++j) {
      const int32_t i = order[j];
      const size_t v = (size_t)i;
      rings.start(adj, i);
      rings.widen(adj);  // the 2-ring
      NormalEquations eq;
      const int32_t* members = rings.members().data();
      const size_t in_2ring = rings.members().size();
      accumulate(points, values, i, h[v], members, members + in_2ring, eq);
      EigenRange range{0.0, 0.0};
      bool well = eq.points >= kMinStencil && well_conditioned(eq.a, range);
      if (!well) {
        rings.widen(adj);  // the 3-ring: its outer layer is added to the 2-ring's sums
        members = rings.members().data();
        accumulate(points, values, i, h[v], members + in_2ring, members + rings.members().size(), eq);
        well = well_conditioned(eq.a, range);
      }
      if (!well) {
        const double reg = range.max > 0.0 ? kRcondRegularise * range.max : 1.0;
        for (int k = 0; k < kUnknowns; ++k) eq.a[k][k] += reg;
      }
      const Vector5 x = solve(eq.a, eq.b);
      const double s = 1.0 / (h[v] * h[v]);  // back from scaled coordinates
      hessian[v] = {x[2] * s, x[3] * s, x[3] * s, x[4] * s};
    }
  };
  const size_t wanted = threads > 0 ? (size_t)threads : std::max(1u, std::thread::hardware_concurrency());
  const size_t n = std::max<size_t>(1, std::min(wanted, n_points / kVerticesPerThread));
  std::vector<std::thread> pool;
  for (size_t t = 1; t < n; ++t) pool.emplace_back(fit, n_points * t / n, n_points * (t + 1) / n);
  fit(0, n_points / n);
  for (auto& th : pool) th.join();
}

}  // namespace anisoadapt
