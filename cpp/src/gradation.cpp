// Gradation: bounds how fast the metric may coarsen along edges, like MMG's hgrad and
// BAMG's ratio, in Alauzet's metric-space form (Ref: Alauzet, "Size gradation control of
// anisotropic meshes", FEAD 46 (2010), section 3). Vertex a's metric, carried to b along
// edge e, is scaled by eta = (1 + l_a(e) ln beta)^-2 (sizes grow by at most a factor beta
// per unit of metric length), and b's metric becomes its intersection with it. The bound
// it enforces, along every edge a -> b and in every direction u:
//   u^T M_b u >= eta u^T M_a u / (1 + kTolerance),  l_a(e) = sqrt(e^T M_a e).
// A worklist of the vertices whose metric changed, finest first, runs until it is empty;
// each vertex propagates at most max_sweeps times (only then can the bound fail).
#include <cmath>
#include <queue>
#include <vector>

#include "anisoadapt/remesh.hpp"

namespace anisoadapt {
namespace {

// A vertex's metric is replaced only when the spread metric is finer by more than this
// factor in some direction: the largest eigenvalue of M_to^{-1/2} grown M_to^{-1/2}, per
// eigen-direction and scale-free. (A test on the change of the entries, relative to the
// trace, misses the fine direction of an anisotropic metric: xx = 1e-4 stays beside
// xx = 100 when yy = 1e6.) For an isotropic metric it is the relative change of its size.
constexpr double kTolerance = 1e-3;

// Intersects metric[to] with metric[from] grown along e; true if metric[to] changed.
bool propagate(std::vector<Metric2>& metric, int64_t from, int64_t to, Vec2 e, double log_beta) {
  const double l = length(metric[from], e);
  const double eta = 1.0 / ((1.0 + l * log_beta) * (1.0 + l * log_beta));
  const Reduced r = reduce(metric[to], eta * metric[from]);
  const Eigen2 mu = eigen(r.b_in_a);
  if (mu.l1 <= 1.0 + kTolerance) return false;
  metric[to] = intersect_reduced(r, mu);
  return true;
}

}  // namespace

std::vector<Metric2> gradate(const std::vector<Vec2>& points,
                             const std::vector<std::array<int64_t, 2>>& edges,
                             std::vector<Metric2> metric, double beta, int max_sweeps) {
  if (!(beta > 1.0)) throw std::invalid_argument("gradation must be > 1");
  const int64_t n = (int64_t)points.size();
  if ((int64_t)metric.size() != n) throw std::invalid_argument("metric and points differ in length");
  for (const auto& e : edges)
    if (e[0] < 0 || e[0] >= n || e[1] < 0 || e[1] >= n)
      throw std::invalid_argument("edge index out of range");
  for (const auto& m : metric)
    if (!is_spd(m)) throw std::invalid_argument("metric is not symmetric positive definite");
  const double log_beta = std::log(beta);
  // Vertex adjacency (CSR), then a worklist: a vertex whose metric changed propagates
  // to its neighbours again, so unchanged regions are not swept over and over.
  std::vector<int64_t> start(n + 1, 0), adj(2 * edges.size());
  for (const auto& e : edges) ++start[e[0] + 1], ++start[e[1] + 1];
  for (int64_t v = 0; v < n; ++v) start[v + 1] += start[v];
  std::vector<int64_t> fill(start.begin(), start.end() - 1);
  for (const auto& e : edges) adj[fill[e[0]]++] = e[1], adj[fill[e[1]]++] = e[0];
  // Finest metrics first (largest determinant, as in a Dijkstra sweep): most vertices
  // then receive their final metric before they propagate, and propagate once.
  std::priority_queue<std::pair<double, int64_t>> queue;
  for (int64_t v = 0; v < n; ++v) queue.push({det(metric[v]), v});
  std::vector<int> visits(n, 0);  // a vertex propagates at most max_sweeps times
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d != det(metric[v]) || visits[v]++ >= max_sweeps) continue;  // stale or done
    for (int64_t k = start[v]; k < start[v + 1]; ++k) {
      const int64_t u = adj[k];
      if (propagate(metric, v, u, points[u] - points[v], log_beta)) queue.push({det(metric[u]), u});
    }
  }
  return metric;
}

}  // namespace anisoadapt
