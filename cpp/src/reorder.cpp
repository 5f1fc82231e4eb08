// Mesh::reorder: the TDS rebuilt with its vertices along a Hilbert curve (CGAL's
// hilbert_sort) and its faces in the order their vertices are first met, the vertex ids
// renumbered in that order. The loop visits vertices in id order and walks their balls;
// refinement appends new vertices and faces wherever a free slot is, so after a few
// sweeps consecutive ids are far apart in memory and every ball walk misses the cache
// (benchmarks/cache_order.py measures it). The mesh is the same mesh; only the order of
// the loop's visits (ids) changes, so results stay deterministic.
// Refs: CGAL Spatial_sorting (hilbert_sort); Omega_h's reorder_by_hilbert.
#include <CGAL/Spatial_sort_traits_adapter_2.h>
#include <CGAL/hilbert_sort.h>
#include <CGAL/property_map.h>

#include <array>
#include <cstdint>
#include <stdexcept>

#include "tds.hpp"

namespace anisoadapt {

std::vector<std::size_t> hilbert_order(const std::vector<Point>& points) {
  std::vector<std::size_t> rank(points.size());  // the property map's key type
  for (size_t k = 0; k < rank.size(); ++k) rank[k] = k;
  using Traits = CGAL::Spatial_sort_traits_adapter_2<Kernel, CGAL::Pointer_property_map<Point>::const_type>;
  CGAL::hilbert_sort(rank.begin(), rank.end(), Traits(CGAL::make_property_map(points)));
  return rank;
}

std::vector<size_t> Mesh::along_hilbert(const std::vector<size_t>& ids) const {
  std::vector<Point> points;
  points.reserve(ids.size());
  for (size_t id : ids) points.push_back(by_id[id]->point());
  const std::vector<std::size_t> rank = hilbert_order(points);
  std::vector<size_t> out;
  out.reserve(ids.size());
  for (std::size_t k : rank) out.push_back(ids[k]);
  return out;
}

bool Mesh::in_space_order() const {
  size_t far = 0, all = 0;
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f) {
    if (is_ghost(f)) continue;
    const int64_t a = f->vertex(0)->info().id, b = f->vertex(1)->info().id, c = f->vertex(2)->info().id;
    far += std::max({a, b, c}) - std::min({a, b, c}) > kFarIds;
    ++all;
  }
  return (double)far <= kFarFraction * (double)all;
}

void Mesh::reorder() {
  // Memory: the old TDS is copied into arrays (about 0.8 of its size), cleared, and the
  // new one built from them; indices are 32-bit (ids stay below 2^32, split_edge).
  const size_t n_ids = by_id.size();
  const size_t n_faces = tds.number_of_faces();
  if (n_faces >= (size_t)UINT32_MAX) throw MeshTopologyError("reorder: more than 2^32 faces");
  // The new order: the real vertices along the curve, then the ghosts (as they were).
  std::vector<size_t> order;  // new id -> old id
  {
    std::vector<size_t> real, ghosts;
    real.reserve((size_t)n_real_vertices);
    for (size_t id = 0; id < n_ids; ++id)
      if (alive[id]) (by_id[id]->info().ghost ? ghosts : real).push_back(id);
    order = along_hilbert(real);
    order.insert(order.end(), ghosts.begin(), ghosts.end());
  }
  const size_t n = order.size();
  std::vector<uint32_t> new_id(n_ids, UINT32_MAX);
  for (size_t k = 0; k < n; ++k) new_id[order[k]] = (uint32_t)k;
  // The constrained edges under the new ids (swapped in at the end).
  std::unordered_map<uint64_t, EdgeConstraint> edges;
  edges.reserve(constrained.size());
  for (const auto& [key, c] : constrained) {
    const auto [a, b] = edge_ends(key);
    if (new_id[a] == UINT32_MAX || new_id[b] == UINT32_MAX) throw MeshTopologyError("internal: a constrained edge ends at a removed vertex");
    const int64_t na = new_id[a], nb = new_id[b];
    EdgeConstraint e = c;
    if (na > nb) std::swap(e.t_lo, e.t_hi);  // t_lo belongs to the end of smaller id
    edges.emplace(edge_key(na, nb), e);
  }

  // Number the old faces through their info (the labels kept aside), then rank them by
  // their first vertex in the new order. Asked to stop (Ctrl-C) before the old TDS is
  // cleared: its labels are given back and it stays as it was.
  std::vector<int64_t> labels;
  labels.reserve(n_faces);
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f) {
    labels.push_back(f->info());
    f->info() = (int64_t)labels.size() - 1;
  }
  auto abandon = [&] {
    size_t k = 0;
    for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f) f->info() = labels[k++];
  };
  std::vector<uint32_t> face_rank(n_faces, UINT32_MAX);
  uint32_t ranked = 0;
  for (size_t old : order) {
    if (poll()) return abandon();
    TDS::Face_circulator fc(by_id[old]), done = fc;
    do {
      const int64_t k = fc->info();
      if (face_rank[k] == UINT32_MAX) face_rank[k] = ranked++;
    } while (++fc != done);
  }
  if (ranked != n_faces) {
    abandon();
    throw MeshTopologyError("internal: a face without a live vertex");
  }
  // The mesh as arrays, in the new order.
  std::vector<Point> points(n);
  std::vector<VertexInfo> infos(n);
  std::vector<uint32_t> vertex_face(n);
  for (size_t k = 0; k < n; ++k) {
    const VH v = by_id[order[k]];
    points[k] = v->point();
    infos[k] = v->info();
    infos[k].id = (int64_t)k;
    vertex_face[k] = face_rank[v->face()->info()];
  }
  std::vector<std::array<uint32_t, 3>> corners(n_faces), neighbours(n_faces);
  std::vector<int64_t> face_labels(n_faces);
  for (auto f = tds.faces_begin(); f != tds.faces_end(); ++f) {
    const uint32_t q = face_rank[f->info()];
    face_labels[q] = labels[f->info()];
    for (int i = 0; i < 3; ++i) {
      corners[q][i] = new_id[f->vertex(i)->info().id];
      neighbours[q][i] = face_rank[f->neighbor(i)->info()];
    }
  }
  std::vector<int64_t>().swap(labels);
  std::vector<uint32_t>().swap(face_rank);
  tds.clear();
  // The new TDS.
  tds.set_dimension(2);
  std::vector<VH> next_by_id(n);
  for (size_t k = 0; k < n; ++k) {
    VH v = tds.create_vertex();
    v->set_point(points[k]);
    v->info() = infos[k];
    next_by_id[k] = v;
  }
  std::vector<Point>().swap(points);
  std::vector<VertexInfo>().swap(infos);
  std::vector<FH> faces(n_faces);
  for (size_t q = 0; q < n_faces; ++q) {
    const auto& c = corners[q];
    faces[q] = tds.create_face(next_by_id[c[0]], next_by_id[c[1]], next_by_id[c[2]]);
    faces[q]->info() = face_labels[q];
  }
  std::vector<std::array<uint32_t, 3>>().swap(corners);
  std::vector<int64_t>().swap(face_labels);
  for (size_t q = 0; q < n_faces; ++q)
    for (int i = 0; i < 3; ++i) faces[q]->set_neighbor(i, faces[neighbours[q][i]]);
  for (size_t k = 0; k < n; ++k) next_by_id[k]->set_face(faces[vertex_face[k]]);

  // Everything kept by id follows.
  auto remap = [&order](auto& by_old, auto fill) {
    std::remove_reference_t<decltype(by_old)> out(order.size(), fill);
    for (size_t k = 0; k < order.size(); ++k)
      if ((size_t)order[k] < by_old.size()) out[k] = by_old[order[k]];
    by_old.swap(out);
  };
  remap(last_change, 0LL);
  remap(last_smoothed, 0LL);
  if (curved) remap(param, 0.0);
  if (origin.empty()) {
    origin.resize(n_ids);
    for (size_t id = 0; id < n_ids; ++id) origin[id] = (int64_t)id < n_input ? (int64_t)id : -1;
  }
  remap(origin, (int64_t)-1);
  constrained.swap(edges);
  by_id.swap(next_by_id);
  alive.assign(by_id.size(), 1);
}

}  // namespace anisoadapt
