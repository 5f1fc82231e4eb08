// Internal: the CGAL triangulation data structure that holds the mesh during remeshing.
//
// The mesh is a CGAL Triangulation_data_structure_2 built from the caller's triangles.
// Each boundary loop is closed by a "ghost" vertex of its own, coned to the loop, so the
// TDS is a topological sphere for any polygonal domain (L-shapes, holes): faces with a
// ghost vertex are ghost faces and edges between a real and a ghost face are boundary
// edges. Constrained edges (every boundary edge, and the interface edges of a geometry)
// lie on curves (curve.hpp): the caller's, or without a geometry the straight boundary
// segments between corners derived from the mesh. A vertex inside a curve slides along
// it; corners (curve ends, vertices on two curves) never move. Faces carry a label.
// CGAL types stay in this header and the .cpp files.
#pragma once

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_data_structure_2.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <chrono>
#include <functional>
#include <unordered_map>
#include <vector>

#include "anisoadapt/curve.hpp"
#include "anisoadapt/metric.hpp"
#include "anisoadapt/quality.hpp"
#include "anisoadapt/remesh.hpp"

namespace anisoadapt {

struct VertexInfo {
  int64_t id = -1;
  Metric2 m;  // its logarithm is computed where needed (memory: 24 bytes a vertex)
  int curve = -1;  // the curve a sliding vertex (not a corner) lies inside, else -1
  bool corner = false;
  bool ghost = false;
};

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<VertexInfo, Kernel>;
using Fb = CGAL::Triangulation_face_base_with_info_2<int64_t, Kernel>;  // info: the label
using TDS = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using VH = TDS::Vertex_handle;
using FH = TDS::Face_handle;
using Point = Kernel::Point_2;

// A constrained edge: its curve (-1: a frozen edge, see Geometry::complete) and the
// curve's parameters at its ends, t_lo at the end of smaller id (kept for curves that
// are not lines; a line projects without them).
struct EdgeConstraint {
  int curve = -1;
  double t_lo = 0.0, t_hi = 0.0;
};

inline int ccw(int i) { return (i + 1) % 3; }
inline int cw(int i) { return (i + 2) % 3; }

// From this many vertices on, the loop keeps its mesh in space order (Mesh::reorder) and
// writes its result in that order (Mesh::export_to); smaller meshes fit the cache.
constexpr size_t kSpaceOrderMinVertices = 32768;

// The order of `points` along a Hilbert curve (CGAL's hilbert_sort, median policy):
// rank[k] is the index of the k-th point (reorder.cpp).
std::vector<std::size_t> hilbert_order(const std::vector<Point>& points);

struct Boundary;  // boundary.hpp
struct Incidence;  // relocate.hpp

// Thrown by the Mesh constructor when its should_stop callback asks to stop (Ctrl-C while a
// large input is being read): no mesh was built.
struct ConstructionInterrupted {};

class Mesh {
 public:
  // Validates (throws std::invalid_argument); polls should_stop while it works and throws
  // ConstructionInterrupted if it returns true.
  // With `geometry` (curves, constrained edges, labels; checked, vertices snapped onto
  // their curves) or without: straight segments between the corners the boundary makes.
  explicit Mesh(const MeshArrays& in, std::function<bool()> should_stop = {},
                const Geometry* geometry = nullptr);
  // Real vertices and faces; with `geometry`, also the labels and constrained edges. In
  // id order (the listed-edge operations: vertices keep their numbers, new ones come
  // last), or with `space_order` (the loop's result) from kSpaceOrderMinVertices vertices on
  // in a Hilbert order, the triangles by their first vertex. `numbering`, if given,
  // receives the output number of each id (-1: dead or ghost).
  MeshArrays to_arrays(GeometryOut* geometry = nullptr, bool space_order = false,
                       std::vector<int64_t>* numbering = nullptr) const;
  void export_to(const OutputAllocator& allocate, GeometryOut* geometry = nullptr, bool space_order = false,
                 std::vector<int64_t>* numbering = nullptr) const;

  TDS tds;
  std::vector<Curve> curves;
  // Every constrained edge by edge_key: the boundary edges, and a geometry's interfaces.
  std::unordered_map<uint64_t, EdgeConstraint> constrained;
  std::vector<double> param;  // by id, when `curved`: a sliding vertex's curve parameter
  bool curved = false;      // some curve is not a line (parameters are kept)
  bool interfaces = false;  // some constrained edge is interior
  bool labelled = false;    // faces carry the caller's labels
  double hausdorff = 0.0;   // RemeshOptions::hausdorff (0: off)
  std::vector<VH> by_id;  // vertex handle by id; ghosts included
  std::vector<char> alive;
  long long n_real_vertices = 0;
  int64_t n_input = 0;  // the input's vertex count
  // Empty until the first reorder: then, by id, the input vertex it is (-1: created).
  std::vector<int64_t> origin;
  // The input vertex that vertex `id` is, or -1 for one created by the remesh.
  int64_t input_index(size_t id) const {
    if (!origin.empty()) return origin[id];
    return (int64_t)id < n_input ? (int64_t)id : -1;
  }
  // reorder.cpp: the TDS rebuilt in a Hilbert order of its vertices, ids renumbered in
  // that order (dead ids dropped; every by-id array, the constraints and `origin` follow).
  // Polls should_stop: stopped, it leaves the mesh as it was.
  void reorder();
  // Whether the ids already follow space (an input that a remesh wrote, in Hilbert
  // order): at most kFarFraction of the faces have ids more than kFarIds apart.
  bool in_space_order() const;
  // The vertices `ids` sorted along a Hilbert curve of their positions (hilbert_order).
  std::vector<size_t> along_hilbert(const std::vector<size_t>& ids) const;
  static constexpr int64_t kFarIds = 4096;
  static constexpr double kFarFraction = 0.2;

  // Change tracking, so that a sweep visits only what may have changed: every change of
  // a vertex's position, metric or ball stamps it with a new tick.
  std::vector<long long> last_change;  // by id
  std::vector<long long> last_smoothed;  // by id: tick of the last smoothing visit
  long long tick = 1;
  long long smooth_pass_start = 0;  // tick at which the last smoothing pass began
  MetricInterpolation metric_interpolation = MetricInterpolation::linear;
  // How edges are measured: the listed-edge operations (polishing's splits and collapses)
  // keep the geometric formula; remesh sets RemeshOptions::edge_length.
  EdgeLength edge_formula = EdgeLength::geometric;
  void touch(VH v) { last_change[v->info().id] = ++tick; }
  bool changed_since(VH v, long long since) const { return last_change[v->info().id] > since; }
  // Calls f(fh, i) once for every real edge with an endpoint changed after `since`, the
  // edge opposite to i in fh, in vertex-id order (deterministic: independent of face
  // addresses): from each changed vertex v, its edges (v, w) in CCW order around v.
  template <class F>
  void for_each_face_edge_changed_since(long long since, F&& f) const {
    for (size_t id = 0; id < by_id.size(); ++id) {
      if (!alive[id] || last_change[id] <= since) continue;
      VH v = by_id[id];
      if (v->info().ghost) continue;
      TDS::Face_circulator fc(v), done = fc;
      do {
        const int j = fc->index(v);
        VH w = fc->vertex(ccw(j));  // edge (v, w) is opposite to cw(j) in fc
        if (w->info().ghost) continue;
        if (last_change[w->info().id] <= since || (int64_t)id < w->info().id) f(FH(fc), cw(j));
      } while (++fc != done);
    }
  }

  // The same edges as their end vertices (v, w).
  template <class F>
  void for_each_edge_changed_since(long long since, F&& f) const {
    for_each_face_edge_changed_since(since, [&f](FH fh, int i) { f(fh->vertex(ccw(i)), fh->vertex(cw(i))); });
  }

  // Cooperative stop (Ctrl-C): `should_stop` is polled at most every 20 ms; once it
  // returns true, `stopped` stays true and the operations return at the next safe point.
  std::function<bool()> should_stop;
  bool stopped = false;
  // Set by the splits that found a candidate with the vertex count at max_vertices.
  bool capped = false;
  bool at_vertex_cap(const RemeshOptions& opts) {
    capped |= n_real_vertices >= opts.max_vertices;
    return n_real_vertices >= opts.max_vertices;
  }
  bool poll() {
    if (stopped || !should_stop) return stopped;
    if (++polls_ % 1024 != 0) return false;
    return poll_now();
  }

  // The same check, for loops of few or slow iterations: the clock is read on every call.
  bool poll_now() {
    if (stopped || !should_stop) return stopped;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_poll_ < std::chrono::milliseconds(20)) return false;
    last_poll_ = now;
    stopped = should_stop();
    return stopped;
  }
  // Throws ConstructionInterrupted every 16384th i if asked to stop.
  void construction_poll(int64_t i) {
    if ((i & 0x3FFF) == 0 && poll_now()) throw ConstructionInterrupted{};
  }

  static Vec2 pos(VH v) { return {v->point().x(), v->point().y()}; }
  static bool is_ghost(FH f) {
    return f->vertex(0)->info().ghost || f->vertex(1)->info().ghost || f->vertex(2)->info().ghost;
  }
  // Whether v may end a constrained edge (it is a corner or slides on a curve).
  static bool on_curve(VH v) { return v->info().corner || v->info().curve >= 0; }
  static uint64_t edge_key(int64_t a, int64_t b) {
    return a < b ? ((uint64_t)a << 32) | (uint64_t)b : ((uint64_t)b << 32) | (uint64_t)a;
  }
  // The ends (a < b) of the edge of key `key`.
  static std::pair<int64_t, int64_t> edge_ends(uint64_t key) {
    return {(int64_t)(key >> 32), (int64_t)(key & 0xFFFFFFFFu)};
  }
  // The constraint of edge (a, b), or null if it is not constrained.
  const EdgeConstraint* constraint(VH a, VH b) const {
    if (!on_curve(a) || !on_curve(b)) return nullptr;
    auto it = constrained.find(edge_key(a->info().id, b->info().id));
    return it == constrained.end() ? nullptr : &it->second;
  }
  // The parameters of the constrained edge's ends, a's first.
  static std::pair<double, double> params(const EdgeConstraint& c, VH a, VH b) {
    return a->info().id < b->info().id ? std::make_pair(c.t_lo, c.t_hi) : std::make_pair(c.t_hi, c.t_lo);
  }
  // How far the chord (a, b) of constraint c is from its curve (0 for lines).
  double chord_deviation(const EdgeConstraint& c) const {
    if (c.curve < 0 || curves[c.curve].kind() == Curve::line) return 0.0;
    return curves[c.curve].chord_deviation(c.t_lo, c.t_hi);
  }
  bool valid(int64_t id) const { return id >= 0 && id < (int64_t)by_id.size() && alive[id]; }

  void set_metric(VH v, const Metric2& m) const {
    v->info().m = m;
  }
  // Metric length of the edge between a and b.
  double edge_length(VH a, VH b) const {
    const Vec2 e = pos(b) - pos(a);
    return anisoadapt::edge_length(edge_formula, a->info().m, b->info().m, e);
  }
  static double face_quality(FH f) {
    return quality(pos(f->vertex(0)), pos(f->vertex(1)), pos(f->vertex(2)),
                   maxdet(f->vertex(0)->info().m, f->vertex(1)->info().m, f->vertex(2)->info().m));
  }
  // Splits edge (f, i) at p with metric m; on a constrained edge, `on` is its constraint
  // and t the parameter of p on its curve (p on the curve). Returns the new vertex; its
  // faces take the labels of the faces they split.
  VH split_edge(FH f, int i, Vec2 p, const Metric2& m, const EdgeConstraint* on = nullptr, double t = 0.0);
  // Removes vertex `gone` by collapsing it onto `keep` (they must share an edge; a
  // sliding `gone` along its constrained edge, collapse_keeps_curves).
  void collapse_edge(VH gone, VH keep);
  // For a sliding vertex v: its constrained neighbours along its curve, and their
  // parameters (false if it has not exactly two).
  bool curve_neighbours(VH v, VH nb[2], double t[2]) const;
  // Whether merging the sliding vertex `gone` into `keep` keeps the constrained edges on
  // their curve: along a constrained edge, with no chord farther than `hausdorff` (if > 0)
  // from the curve and no constrained edge merged into another.
  bool collapse_keeps_curves(VH gone, VH keep) const;
  // Moves the sliding vertex v to P(t) of its curve (parameters updated).
  void slide(VH v, Vec2 p, double t);

  // Minimum quality of the real faces around v.
  static double ball_min_quality(VH v);

 private:
  // The constructor's steps: the vertices and real faces (their half-edges returned), one
  // boundary loop closed by a ghost vertex (corners and segments marked), and the check
  // that each of the n real vertices has a single fan of faces.
  std::vector<FH> create_faces(const MeshArrays& in, const std::vector<int64_t>* labels);
  // Each real face's neighbours across the half-edges whose twin is another triangle's
  // (both are in the ball of the tail, `inc`); throws if a half-edge is used twice in the
  // same direction. Returns, per vertex, the face and index of the boundary half-edge
  // leaving it (index -1: none), and the boundary half-edges (tail, head) sorted.
  std::vector<std::pair<FH, int>> link_faces(const MeshArrays& in, const std::vector<FH>& faces,
                                             const Incidence& inc,
                                             std::vector<std::pair<int64_t, int64_t>>& boundary_half);
  void export_geometry(const std::vector<int64_t>& index, const std::vector<FH>& faces, GeometryOut& out) const;
  // The output number of each id: export_to's (see there).
  std::vector<int64_t> output_numbering(bool space_order) const;
  // The ghost vertex of a boundary loop, its faces and their adjacency.
  void close_loop(const std::vector<int64_t>& loop, const Boundary& boundary, const std::vector<Vec2>& points,
                  const std::vector<std::pair<FH, int>>& leaving, bool derive);
  void check_single_fans(int64_t n);
  // constraints.cpp: the caller's geometry (checked, vertices snapped), or without curves
  // the label interfaces as straight segments between the corners they make.
  void apply_curves(const Geometry& geometry);
  void derive_interfaces();
  void set_constraint(VH a, VH b, int curve, double ta, double tb);

  long long polls_ = 0;
  std::chrono::steady_clock::time_point last_poll_ = std::chrono::steady_clock::now();
};

inline bool positive(Vec2 a, Vec2 b, Vec2 c) {
  return CGAL::orientation(Point(a.x, a.y), Point(b.x, b.y), Point(c.x, c.y)) == CGAL::LEFT_TURN;
}

// Finds the face f and index i such that the edge (a, b) is opposite to i in f and
// a == f->vertex(ccw(i)). Returns false if a and b are not adjacent.
bool find_edge(const TDS& tds, VH a, VH b, FH& f, int& i);

// Common neighbours of a and b must be exactly the opposite vertices of the edge.
bool link_condition(VH a, VH b);

}  // namespace anisoadapt
