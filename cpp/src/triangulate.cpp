// Triangulate a planar straight-line graph and refine it: the start mesh of a Domain.
//
// The segments are inserted into CGAL's constrained Delaunay triangulation (exact
// predicates), the faces marked inside or outside from the regions the segments give
// their sides (or by nesting parity, CGAL's "mark_domains" example), and the inside
// refined by Delaunay_mesher_2 (Ruppert 1995, Shewchuk 2002: every angle above
// asin(sqrt(B)), every edge below the size bound). The segments split by the mesher come
// back as chains of pieces, each tagged with its segment, so the caller can move the
// new points onto its curves. Acceptance: every returned triangle counter-clockwise,
// every segment exactly covered by its pieces, bad input a std::invalid_argument.
#include "anisoadapt/triangulate.hpp"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesher_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/spatial_sort.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <queue>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <unordered_set>

namespace anisoadapt {
namespace {

struct VertexId {
  int64_t id = -1;  // input index; Steiner points are numbered after the refinement
};
struct FaceRegion {
  int64_t region = -2;  // -2: not yet labelled, -1: outside
};

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<VertexId, K>;
using Fbi = CGAL::Triangulation_face_base_with_info_2<FaceRegion, K>;
using Cfb = CGAL::Constrained_triangulation_face_base_2<K, Fbi>;
using Fb = CGAL::Delaunay_mesh_face_base_2<K, Cfb>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using CDT = CGAL::Constrained_Delaunay_triangulation_2<K, Tds>;
using Criteria = CGAL::Delaunay_mesh_size_criteria_2<CDT>;
using Mesher = CGAL::Delaunay_mesher_2<CDT, Criteria>;
using VH = CDT::Vertex_handle;
using FH = CDT::Face_handle;
using Point = K::Point_2;
using Segment = std::array<int64_t, 2>;

constexpr int64_t kUnlabelled = -2;
constexpr int64_t kPending = -3;  // in a part whose region is not known yet

std::string point_text(Vec2 p) { return "(" + std::to_string(p.x) + ", " + std::to_string(p.y) + ")"; }

void check_input(const std::vector<Vec2>& points, const std::vector<Segment>& segments,
                 const std::vector<Segment>& regions, const TriangulateOptions& o) {
  const auto n = (int64_t)points.size();
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(points[i].x) || !std::isfinite(points[i].y))
      throw std::invalid_argument("point " + std::to_string(i) + " is not finite");
  std::unordered_map<uint64_t, size_t> seen;
  for (size_t s = 0; s < segments.size(); ++s) {
    const auto [a, b] = segments[s];
    if (a < 0 || b < 0 || a >= n || b >= n)
      throw std::invalid_argument("segment " + std::to_string(s) + " indexes points [" + std::to_string(a) +
                                  ", " + std::to_string(b) + "], expected [0, " + std::to_string(n - 1) + "]");
    if (a == b) throw std::invalid_argument("segment " + std::to_string(s) + " has both ends at point " +
                                            std::to_string(a));
    const uint64_t key = (uint64_t)std::min(a, b) * (uint64_t)n + (uint64_t)std::max(a, b);
    auto [it, fresh] = seen.emplace(key, s);
    if (!fresh)
      throw std::invalid_argument("segment " + std::to_string(s) + " repeats segment " + std::to_string(it->second));
  }
  if (!regions.empty() && regions.size() != segments.size())
    throw std::invalid_argument("segment_regions has " + std::to_string(regions.size()) + " rows, expected " +
                                std::to_string(segments.size()) + " (one per segment)");
  for (const auto& r : regions)
    if (r[0] < -1 || r[1] < -1) throw std::invalid_argument("segment regions must be >= -1 (-1: outside)");
  if (!(o.size >= 0.0) || !std::isfinite(o.size))
    throw std::invalid_argument("size must be finite and >= 0, got " + std::to_string(o.size));
  if (!(o.aspect_bound >= 0.0 && o.aspect_bound <= 0.125))
    throw std::invalid_argument("aspect_bound must be in [0, 0.125] (refinement ends), got " +
                                std::to_string(o.aspect_bound));
  if (o.max_points < 0) throw std::invalid_argument("max_points must be >= 0");
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  auto less = [&](int64_t i, int64_t j) {
    return points[i].x < points[j].x || (points[i].x == points[j].x && points[i].y < points[j].y);
  };
  std::sort(order.begin(), order.end(), less);
  for (int64_t k = 1; k < n; ++k)
    if (!less(order[k - 1], order[k]))
      throw std::invalid_argument("points " + std::to_string(std::min(order[k - 1], order[k])) + " and " +
                                  std::to_string(std::max(order[k - 1], order[k])) + " coincide at " +
                                  point_text(points[order[k]]));
}

Point to_point(Vec2 p) { return Point(p.x, p.y); }

// Closed segments pq and rs share a point (exact predicates).
bool segments_meet(const Point& p, const Point& q, const Point& r, const Point& s) {
  return CGAL::do_intersect(K::Segment_2(p, q), K::Segment_2(r, s));
}

// The message for a segment CGAL could not insert or that did not become one edge.
[[noreturn]] void explain_segment(const std::vector<Vec2>& points, const std::vector<Segment>& segments,
                                  size_t s) {
  const Point a = to_point(points[segments[s][0]]), b = to_point(points[segments[s][1]]);
  const std::string name = "segment " + std::to_string(s) + " (points " + std::to_string(segments[s][0]) +
                           " to " + std::to_string(segments[s][1]) + ")";
  for (size_t j = 0; j < points.size(); ++j) {
    if ((int64_t)j == segments[s][0] || (int64_t)j == segments[s][1]) continue;
    const Point c = to_point(points[j]);
    if (CGAL::collinear(a, b, c) && CGAL::collinear_are_strictly_ordered_along_line(a, c, b))
      throw std::invalid_argument(name + " passes through point " + std::to_string(j) + " " +
                                  point_text(points[j]));
  }
  for (size_t t = 0; t < segments.size(); ++t) {
    if (t == s) continue;
    const auto [c, d] = segments[t];
    if (c == segments[s][0] || c == segments[s][1] || d == segments[s][0] || d == segments[s][1]) continue;
    if (segments_meet(a, b, to_point(points[c]), to_point(points[d])))
      throw std::invalid_argument(name + " crosses segment " + std::to_string(t));
  }
  throw std::invalid_argument(name + " could not be inserted (it crosses another segment)");
}

std::vector<VH> build(CDT& cdt, const std::vector<Vec2>& points, const std::vector<Segment>& segments) {
  std::vector<std::pair<Point, VertexId>> input(points.size());
  for (size_t i = 0; i < points.size(); ++i) input[i] = {to_point(points[i]), VertexId{(int64_t)i}};
  cdt.insert(input.begin(), input.end());
  std::vector<VH> handle(points.size());
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) handle[v->info().id] = v;
  for (size_t s = 0; s < segments.size(); ++s) {
    try {
      cdt.insert_constraint(handle[segments[s][0]], handle[segments[s][1]]);
    } catch (const CDT::Intersection_of_constraints_exception&) {
      explain_segment(points, segments, s);
    }
  }
  for (size_t s = 0; s < segments.size(); ++s)
    if (!cdt.is_edge(handle[segments[s][0]], handle[segments[s][1]])) explain_segment(points, segments, s);
  return handle;
}

// The region on the left of each directed constrained edge (a, b), keyed a * n + b, with
// the segment it comes from.
struct Side {
  int64_t region;
  int64_t segment;
};
using SideMap = std::unordered_map<uint64_t, Side>;

// Labels every face with its region: breadth-first over the faces of one connected part
// (not crossing constrained edges), the part taking the region its constrained edges give
// it; the unbounded part is outside (-1).
void label_regions(CDT& cdt, const SideMap& sides, uint64_t n_ids) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info().region = kUnlabelled;
  auto flood = [&](FH start, int64_t region, int64_t from_segment) {
    std::vector<FH> part{start};
    start->info().region = region == kUnlabelled ? kPending : region;
    for (size_t k = 0; k < part.size(); ++k) {
      const FH f = part[k];
      for (int i = 0; i < 3; ++i) {
        const FH g = f->neighbor(i);
        if (f->is_constrained(i)) {
          const VH a = f->vertex(CDT::ccw(i)), b = f->vertex(CDT::cw(i));
          const auto it = sides.find((uint64_t)a->info().id * n_ids + (uint64_t)b->info().id);
          if (it == sides.end()) throw std::logic_error("internal: a constrained edge has no segment");
          if (region == kUnlabelled) {
            region = it->second.region, from_segment = it->second.segment;
            for (const FH& h : part) h->info().region = region;
          } else if (it->second.region != region) {
            const std::string r0 = region < 0 ? "outside" : "region " + std::to_string(region);
            const std::string r1 = it->second.region < 0 ? "outside" : "region " + std::to_string(it->second.region);
            throw std::invalid_argument(
                "the segments' regions disagree: one connected part is " + r0 + (from_segment >= 0 ? " by segment " + std::to_string(from_segment) : std::string(" (unbounded)")) +
                " and " + r1 + " by segment " + std::to_string(it->second.segment) +
                " (an open loop, crossing loops, or a loop oriented the wrong way)");
          }
        } else if (g->info().region == kUnlabelled) {
          g->info().region = region == kUnlabelled ? kPending : region;
          part.push_back(g);
        }
      }
    }
    if (region == kUnlabelled)  // no segment bounds it (cannot happen for a bounded part)
      for (const FH& h : part) h->info().region = -1;
  };
  flood(cdt.infinite_face(), -1, -1);
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f)
    if (f->info().region == kUnlabelled) flood(f, kUnlabelled, -1);
}

// Nesting parity: the unbounded part is level 0, crossing a constrained edge adds one;
// odd levels are inside (region 0).
void label_parity(CDT& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info().region = kUnlabelled;
  std::queue<std::pair<FH, int>> border;
  border.push({cdt.infinite_face(), 0});
  while (!border.empty()) {
    auto [start, level] = border.front();
    border.pop();
    if (start->info().region != kUnlabelled) continue;
    std::vector<FH> part{start};
    const int64_t region = level % 2 ? 0 : -1;
    start->info().region = region;
    for (size_t k = 0; k < part.size(); ++k) {
      for (int i = 0; i < 3; ++i) {
        const FH g = part[k]->neighbor(i);
        if (g->info().region != kUnlabelled) continue;
        if (part[k]->is_constrained(i)) {
          border.push({g, level + 1});
        } else {
          g->info().region = region;
          part.push_back(g);
        }
      }
    }
  }
}

SideMap sides_of(const std::vector<Segment>& segments, const std::vector<Segment>& regions, uint64_t n_ids) {
  SideMap sides;
  sides.reserve(2 * segments.size());
  for (size_t s = 0; s < segments.size(); ++s) {
    const uint64_t a = segments[s][0], b = segments[s][1];
    sides[a * n_ids + b] = {regions[s][0], (int64_t)s};
    sides[b * n_ids + a] = {regions[s][1], (int64_t)s};
  }
  return sides;
}

// The constrained neighbours of v.
std::vector<VH> constrained_neighbours(const CDT& cdt, VH v) {
  std::vector<VH> out;
  auto e = cdt.incident_edges(v), end = e;
  if (e == nullptr) return out;
  do {
    if (cdt.is_constrained(*e)) {
      const VH a = e->first->vertex(CDT::ccw(e->second)), b = e->first->vertex(CDT::cw(e->second));
      out.push_back(a == v ? b : a);
    }
  } while (++e != end);
  return out;
}

// Walks each segment from a to b through the Steiner points the mesher put on it.
void chain_segments(const CDT& cdt, const std::vector<VH>& handle, const std::vector<Segment>& segments,
                    Triangulation& out) {
  const int64_t n_input = (int64_t)handle.size();
  for (size_t s = 0; s < segments.size(); ++s) {
    const VH a = handle[segments[s][0]], b = handle[segments[s][1]];
    const Point pa = a->point(), pb = b->point();
    const K::Vector_2 ab = pb - pa;
    const double len2 = ab.squared_length();
    VH prev = a, cur = nullptr;
    double best = 1e-9;  // |cross| / |ab|^2 of the first piece's far end
    for (const VH& c : constrained_neighbours(cdt, a)) {
      if (c == b) { cur = b; break; }
      if (c->info().id < n_input) continue;
      const K::Vector_2 ac = c->point() - pa;
      const double t = (ac * ab) / len2, off = std::abs(ab.x() * ac.y() - ab.y() * ac.x()) / len2;
      if (t > 0.0 && t < 1.0 && off < best) best = off, cur = c;
    }
    if (cur == nullptr) throw std::logic_error("internal: segment " + std::to_string(s) + " lost after refinement");
    out.edges.push_back({a->info().id, cur->info().id});
    out.edge_segment.push_back((int64_t)s);
    while (cur != b) {
      VH next = nullptr;
      for (const VH& c : constrained_neighbours(cdt, cur))
        if (c != prev) next = c;
      if (next == nullptr || (next != b && next->info().id < n_input))
        throw std::logic_error("internal: the pieces of segment " + std::to_string(s) + " do not chain");
      out.edges.push_back({cur->info().id, next->info().id});
      out.edge_segment.push_back((int64_t)s);
      prev = cur, cur = next;
    }
  }
}

// Inserts the interior points that fall inside a region (located in spatial order, each
// search starting from the previous face), with one spatially sorted bulk insertion.
void insert_interior(CDT& cdt, const std::vector<Vec2>& interior) {
  std::vector<Point> candidates;
  candidates.reserve(interior.size());
  for (size_t i = 0; i < interior.size(); ++i) {
    if (!std::isfinite(interior[i].x) || !std::isfinite(interior[i].y))
      throw std::invalid_argument("interior point " + std::to_string(i) + " is not finite");
    candidates.push_back(to_point(interior[i]));
  }
  CGAL::spatial_sort(candidates.begin(), candidates.end());
  std::vector<Point> kept;
  kept.reserve(candidates.size());
  FH hint = FH();
  for (const Point& q : candidates) {
    CDT::Locate_type lt;
    int li;
    const FH f = cdt.locate(q, lt, li, hint);
    hint = f;
    // inside a face or on an unconstrained edge (both faces in one region), not on a
    // vertex or a segment
    const bool free = lt == CDT::FACE || (lt == CDT::EDGE && !f->is_constrained(li));
    if (free && !cdt.is_infinite(f) && f->info().region >= 0) kept.push_back(q);
  }
  cdt.insert(kept.begin(), kept.end());
}

void refine(CDT& cdt, const TriangulateOptions& options, Triangulation& out) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->set_in_domain(f->info().region >= 0);
  Mesher mesher(cdt, Criteria(options.aspect_bound, options.size));
  mesher.init(true);  // keep the in_domain marks set above
  while (!mesher.is_refinement_done()) {
    if (options.max_points > 0 && (int64_t)cdt.number_of_vertices() >= options.max_points) {
      out.complete = false;
      break;
    }
    mesher.step_by_step_refine_mesh();
  }
}

}  // namespace

Triangulation triangulate(const std::vector<Vec2>& points, const std::vector<Segment>& segments,
                          const std::vector<Segment>& segment_regions, const TriangulateOptions& options,
                          const std::vector<Vec2>& interior) {
  check_input(points, segments, segment_regions, options);
  Triangulation out;
  if (points.size() < 3) throw std::invalid_argument("triangulate needs at least 3 points");
  CDT cdt;
  const std::vector<VH> handle = build(cdt, points, segments);
  if (cdt.dimension() < 2) throw std::invalid_argument("the points are collinear");
  const bool parity = segment_regions.empty();
  const std::vector<Segment>& regions = segment_regions;
  auto label = [&] {
    if (parity) {
      label_parity(cdt);
    } else {
      label_regions(cdt, sides_of(segments, regions, points.size()), points.size());
    }
  };
  label();
  if (!interior.empty()) {
    insert_interior(cdt, interior);
    for (size_t s = 0; s < segments.size(); ++s)  // a point on a segment would have split it
      if (!cdt.is_edge(handle[segments[s][0]], handle[segments[s][1]]))
        throw std::invalid_argument("an interior point lies on segment " + std::to_string(s));
    label();
  }
  refine(cdt, options, out);

  int64_t next_id = (int64_t)points.size();
  out.points = points;
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v)
    if (v->info().id < 0) {
      v->info().id = next_id++;
      out.points.push_back({v->point().x(), v->point().y()});
    }
  chain_segments(cdt, handle, segments, out);
  if (parity) {
    label_parity(cdt);
  } else {
    // The pieces inherit their segment's sides.
    SideMap sides;
    const auto n_ids = (uint64_t)next_id;
    sides.reserve(2 * out.edges.size());
    for (size_t e = 0; e < out.edges.size(); ++e) {
      const auto s = out.edge_segment[e];
      sides[(uint64_t)out.edges[e][0] * n_ids + out.edges[e][1]] = {regions[s][0], s};
      sides[(uint64_t)out.edges[e][1] * n_ids + out.edges[e][0]] = {regions[s][1], s};
    }
    label_regions(cdt, sides, n_ids);
  }
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (f->info().region < 0) continue;
    out.triangles.push_back({f->vertex(0)->info().id, f->vertex(1)->info().id, f->vertex(2)->info().id});
    out.regions.push_back(f->info().region);
  }
  return out;
}

}  // namespace anisoadapt
