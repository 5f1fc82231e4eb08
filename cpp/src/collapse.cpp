// Collapse: every edge shorter than min_length_desired (1/sqrt 2) in the metric is
// removed by merging one end into the other, shortest first, re-checked when popped.
// A collapse is accepted only if it passes the link condition, keeps every new triangle
// positively oriented (exact predicate) with quality at least min_quality_allowed (or
// no worse than the ball's current worst), and creates no edge longer than
// max_length_desired. Corners never go; a vertex sliding on a curve goes only along its
// constrained edge, onto a vertex of the same curve, and not if the new chord would be
// farther than RemeshOptions::hausdorff from the curve.
// collapse_edges carries out a given list of collapses (polishing's coarsening of the
// triangles whose measured error is lowest) under the same topological rules, with an
// angle floor in place of the metric criteria.
// Refs: CGAL PMP collapse_short_edges (collapse_would_invert_face); Omega_h coarsen.
#include <cmath>
#include <queue>
#include <stdexcept>
#include <string>

#include "operations.hpp"

namespace anisoadapt {
namespace {

struct Candidate {  // 12 bytes: queues hold up to about one per edge
  float length;
  uint32_t a, b;
  bool operator<(const Candidate& o) const {  // shortest first, ties by ids
    return length > o.length || (length == o.length && (a > o.a || (a == o.a && b > o.b)));
  }
};

// The topological rules of merging `gone` into `keep`: corners never go, a sliding
// vertex goes only along its curve (Mesh::collapse_keeps_curves), and the link condition
// holds.
bool topology_allows(const Mesh& mesh, VH gone, VH keep) {
  if (gone->info().corner || gone->info().ghost || keep->info().ghost) return false;
  if (gone->info().curve >= 0 && !mesh.collapse_keeps_curves(gone, keep)) return false;
  return link_condition(gone, keep);
}

// Worst quality after merging `gone` into `keep`, or -1 if the collapse is not allowed.
double collapse_quality(const Mesh& mesh, VH gone, VH keep, const RemeshOptions& opts) {
  if (!topology_allows(mesh, gone, keep)) return -1.0;
  const Vec2 pk = Mesh::pos(keep);
  double old_q = 1e300, new_q = 1e300;
  TDS::Face_circulator fc(gone), done = fc;
  do {
    if (Mesh::is_ghost(fc)) continue;
    old_q = std::min(old_q, Mesh::face_quality(fc));
    if (fc->has_vertex(keep)) continue;
    const int j = fc->index(gone);
    VH u = fc->vertex(ccw(j)), w = fc->vertex(cw(j));
    if (!positive(pk, Mesh::pos(u), Mesh::pos(w))) return -1.0;
    new_q = std::min(new_q, quality(pk, Mesh::pos(u), Mesh::pos(w),
                                    maxdet(keep->info().m, u->info().m, w->info().m)));
    for (VH x : {u, w})
      if (!x->info().ghost && x != keep && mesh.edge_length(keep, x) > opts.max_length_desired)
        return -1.0;
  } while (++fc != done);
  if (new_q < std::min(opts.min_quality_allowed, old_q)) return -1.0;
  return new_q;
}

// Whether merging `gone` into `keep` is allowed with the angle floor `min_angle`
// (radians): topology_allows, every new triangle positively oriented, and no angle below
// min(min_angle, the smallest of gone's ball now).
bool collapse_allowed(const Mesh& mesh, VH gone, VH keep, double min_angle) {
  if (!topology_allows(mesh, gone, keep)) return false;
  const Vec2 pk = Mesh::pos(keep), pg = Mesh::pos(gone);
  double old_a = 1e300, new_a = 1e300;
  TDS::Face_circulator fc(gone), done = fc;
  do {
    if (Mesh::is_ghost(fc)) continue;
    const int j = fc->index(gone);
    const Vec2 u = Mesh::pos(fc->vertex(ccw(j))), w = Mesh::pos(fc->vertex(cw(j)));
    old_a = std::min(old_a, smallest_angle(pg, u, w));
    if (fc->has_vertex(keep)) continue;
    if (!positive(pk, u, w)) return false;
    new_a = std::min(new_a, smallest_angle(pk, u, w));
  } while (++fc != done);
  return new_a >= std::min(min_angle, old_a);
}

void push_short_edges(const Mesh& mesh, std::priority_queue<Candidate>& queue, VH v, double min_length) {
  TDS::Vertex_circulator vc(v), done = vc;
  do {
    if (vc->info().ghost) continue;
    const double l = mesh.edge_length(v, vc);
    const int64_t a = std::min(v->info().id, vc->info().id), b = std::max(v->info().id, vc->info().id);
    if (l < min_length) queue.push({(float)l, (uint32_t)a, (uint32_t)b});
  } while (++vc != done);
}

}  // namespace

long long collapse_short_edges(Mesh& mesh, const RemeshOptions& opts, long long since) {
  std::priority_queue<Candidate> queue;
  mesh.for_each_edge_changed_since(since, [&](VH a, VH b) {
    if (a->info().id > b->info().id) std::swap(a, b);  // keyed by ids, not face addresses
    const double l = mesh.edge_length(a, b);
    if (l < opts.min_length_desired) queue.push({(float)l, (uint32_t)a->info().id, (uint32_t)b->info().id});
  });
  long long count = 0;
  while (!queue.empty() && !mesh.poll()) {
    const Candidate c = queue.top();
    queue.pop();
    if (!mesh.valid(c.a) || !mesh.valid(c.b)) continue;
    VH a = mesh.by_id[c.a], b = mesh.by_id[c.b];
    FH f;
    int i;
    if (!find_edge(mesh.tds, a, b, f, i)) continue;
    if (mesh.edge_length(a, b) >= opts.min_length_desired) continue;
    const double qa = collapse_quality(mesh, a, b, opts);  // a goes
    const double qb = collapse_quality(mesh, b, a, opts);  // b goes
    if (qa < 0.0 && qb < 0.0) continue;
    VH gone = qa >= qb ? a : b, keep = qa >= qb ? b : a;
    mesh.collapse_edge(gone, keep);
    ++count;
    push_short_edges(mesh, queue, keep, opts.min_length_desired);
  }
  return count;
}

MeshArrays collapse_edges(const MeshArrays& in, const std::vector<std::array<int64_t, 2>>& pairs,
                          double min_angle_deg, long long& count, std::vector<int64_t>& kept,
                          const Geometry* geometry, GeometryOut* geometry_out, double hausdorff) {
  if (!(min_angle_deg >= 0.0 && min_angle_deg < 60.0))
    throw std::invalid_argument("min_angle_deg must be in [0, 60), got " + std::to_string(min_angle_deg));
  if (!(hausdorff >= 0.0) || !std::isfinite(hausdorff))
    throw std::invalid_argument("hausdorff must be finite and >= 0, got " + std::to_string(hausdorff));
  Mesh mesh(in, {}, geometry);
  mesh.hausdorff = hausdorff;
  count = 0;
  const int64_t n = (int64_t)in.points.size();
  require_edges(mesh, n, pairs);
  for (const auto& e : pairs) {
    if (!mesh.valid(e[0]) || !mesh.valid(e[1])) continue;  // an end went in an earlier collapse
    VH gone = mesh.by_id[e[0]], keep = mesh.by_id[e[1]];
    FH f;
    int i;
    if (!find_edge(mesh.tds, gone, keep, f, i)) continue;
    if (!collapse_allowed(mesh, gone, keep, min_angle_deg * M_PI / 180.0)) continue;
    mesh.collapse_edge(gone, keep);
    ++count;
  }
  kept.clear();
  for (int64_t id = 0; id < n; ++id)
    if (mesh.valid(id)) kept.push_back(id);
  return mesh.to_arrays(geometry_out);
}

}  // namespace anisoadapt
