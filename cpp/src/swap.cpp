// Swap: an interior edge, the diagonal of the quadrilateral made by its two triangles,
// is flipped to the other diagonal when the quadrilateral is strictly convex (exact
// predicate) and the flip improves the criterion: the worse of the two metric qualities
// (default), or the paper's criterion, the larger interpolation-error constant
// max(E_K1, E_K2) of ERRATA item 1, both triangles measured under the mean metric of the
// quadrilateral's four vertices. Flipped edges' neighbours are re-queued. Constrained
// edges (interfaces) are never flipped.
// Refs: the paper, section 4; CGAL TDS flip; Omega_h swap2d.
#include <algorithm>
#include <deque>
#include <vector>

#include "operations.hpp"

namespace anisoadapt {
namespace {

struct Quad {
  VH c, u, d, w;  // CCW; the current diagonal is u-w, the other c-d
};

// Positive score improvement of flipping, or <= 0 if the flip is not worth it.
double flip_gain(const Quad& q, const RemeshOptions& opts) {
  const Vec2 c = Mesh::pos(q.c), u = Mesh::pos(q.u), d = Mesh::pos(q.d), w = Mesh::pos(q.w);
  if (!positive(c, u, d) || !positive(c, d, w)) return -1.0;
  const Metric2 &mc = q.c->info().m, &mu = q.u->info().m, &md = q.d->info().m,
                &mw = q.w->info().m;
  const double old_q = std::min(quality(c, u, w, maxdet(mc, mu, mw)), quality(d, w, u, maxdet(md, mw, mu)));
  const double new_q = std::min(quality(c, u, d, maxdet(mc, mu, md)), quality(c, d, w, maxdet(mc, md, mw)));
  if (opts.swap_criterion == SwapCriterion::quality) return new_q - old_q - 1e-9;
  if (new_q < std::min(opts.min_quality_allowed, old_q)) return -1.0;
  const Metric2 m = 0.25 * (mc + mu + md + mw);
  const double old_e = std::max(element_error(c, u, w, m), element_error(d, w, u, m));
  const double new_e = std::max(element_error(c, u, d, m), element_error(c, d, w, m));
  return (old_e - new_e) / old_e - 1e-9;
}

}  // namespace

long long swap_edges(Mesh& mesh, const RemeshOptions& opts, long long since) {
  // Edges in vertex-id order, not CGAL's edge order (face addresses): determinism. Only
  // edges worth flipping now are queued: a flip changes the gain of its quadrilateral's
  // four sides only, and those are re-queued.
  std::deque<std::pair<int64_t, int64_t>> queue;
  mesh.for_each_face_edge_changed_since(since, [&](FH f, int i) {
    FH g = f->neighbor(i);
    if (Mesh::is_ghost(f) || Mesh::is_ghost(g)) return;
    VH u = f->vertex(ccw(i)), w = f->vertex(cw(i));
    if (mesh.interfaces && mesh.constraint(u, w)) return;
    const Quad q{f->vertex(i), u, g->vertex(mesh.tds.mirror_index(f, i)), w};
    if (flip_gain(q, opts) <= 0.0) return;
    queue.push_back({std::min(u->info().id, w->info().id), std::max(u->info().id, w->info().id)});
  });
  long long count = 0;
  const long long budget = 20 * (long long)queue.size() + 1000;
  for (long long step = 0; !queue.empty() && step < budget && !mesh.poll(); ++step) {
    const auto [ia, ib] = queue.front();
    queue.pop_front();
    if (!mesh.valid(ia) || !mesh.valid(ib)) continue;
    FH f;
    int i;
    VH u = mesh.by_id[ia], w = mesh.by_id[ib];
    if (!find_edge(mesh.tds, u, w, f, i)) continue;
    FH g = f->neighbor(i);
    if (Mesh::is_ghost(f) || Mesh::is_ghost(g)) continue;
    if (mesh.interfaces && mesh.constraint(u, w)) continue;
    const int j = mesh.tds.mirror_index(f, i);
    const Quad q{f->vertex(i), u, g->vertex(j), w};
    if (flip_gain(q, opts) <= 0.0) continue;
    FH fd;
    int id;
    if (mesh.tds.is_edge(q.c, q.d, fd, id)) continue;
    mesh.tds.flip(f, i);
    for (VH x : {q.c, q.u, q.d, q.w}) mesh.touch(x);
    ++count;
    for (auto [x, y] : {std::pair{q.c, q.u}, {q.u, q.d}, {q.d, q.w}, {q.w, q.c}})
      queue.push_back({std::min(x->info().id, y->info().id), std::max(x->info().id, y->info().id)});
  }
  return count;
}

}  // namespace anisoadapt
