// pybind11 binding of the constrained Delaunay mesher: anisoadapt._core.triangulate(points,
// segments, size, ...) -> (points, triangles, regions, edges, edge_segment, complete).
// Shapes and dtypes are checked here, values by anisoadapt::triangulate; both raise
// ValueError. The triangulation runs with the GIL released.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstring>
#include <string>

#include "arrays.hpp"
#include "anisoadapt/triangulate.hpp"

namespace py = pybind11;
using namespace anisoadapt;

namespace {

using bindings::F64;
using bindings::I64;
using bindings::shape_of;

template <class T, class A>
std::vector<T> row_vector(const py::array& raw, const char* name, py::ssize_t cols, const char* kinds,
                          const char* what) {
  bindings::require_kind(raw, name, kinds, what);
  const A a = A::ensure(raw);
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw std::invalid_argument(std::string(name) + " has shape " + shape_of(a) + ", expected (N, " +
                                std::to_string(cols) + ")");
  static_assert(sizeof(T) % sizeof(typename A::value_type) == 0);
  std::vector<T> out(a.shape(0));
  if (!out.empty()) std::memcpy(out.data(), a.data(), a.size() * sizeof(typename A::value_type));
  return out;
}

template <class T>
py::array_t<T> array_of(const std::vector<T>& v) {
  py::array_t<T> out((py::ssize_t)v.size());
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(T));
  return out;
}

template <class T, size_t N>
py::array_t<T> rows_of(const std::vector<std::array<T, N>>& v) {
  py::array_t<T> out({(py::ssize_t)v.size(), (py::ssize_t)N});
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(T) * N);
  return out;
}

py::tuple triangulate_binding(const py::array& points, const py::array& segments, double size,
                              const py::object& segment_regions, double aspect_bound,
                              int64_t max_points, const py::object& interior_points) {
  using Segment = std::array<int64_t, 2>;
  auto p = row_vector<Vec2, F64>(points, "points", 2, "fiu", "a real");
  auto s = row_vector<Segment, I64>(segments, "segments", 2, "iu", "an integer");
  std::vector<Segment> r;
  if (!segment_regions.is_none()) {
    const py::array a = py::array::ensure(segment_regions);
    if (!a) throw std::invalid_argument("segment_regions must be an array of shape (k, 2) or None");
    r = row_vector<Segment, I64>(a, "segment_regions", 2, "iu", "an integer");
  }
  std::vector<Vec2> interior;
  if (!interior_points.is_none()) {
    const py::array a = py::array::ensure(interior_points);
    if (!a) throw std::invalid_argument("interior_points must be an array of shape (q, 2) or None");
    interior = row_vector<Vec2, F64>(a, "interior_points", 2, "fiu", "a real");
  }
  TriangulateOptions options{size, aspect_bound, max_points};
  Triangulation out;
  {
    py::gil_scoped_release release;
    out = triangulate(p, s, r, options, interior);
  }
  py::array_t<double> p_out({(py::ssize_t)out.points.size(), (py::ssize_t)2});
  if (!out.points.empty()) std::memcpy(p_out.mutable_data(), out.points.data(), out.points.size() * sizeof(Vec2));
  return py::make_tuple(p_out, rows_of(out.triangles), array_of(out.regions), rows_of(out.edges),
                        array_of(out.edge_segment), out.complete);
}

}  // namespace

void bind_triangulate(py::module_& m) {
  static_assert(sizeof(Vec2) == 2 * sizeof(double));
  m.def("triangulate", &triangulate_binding, py::arg("points"), py::arg("segments"), py::arg("size") = 0.0,
        py::kw_only(), py::arg("segment_regions") = py::none(), py::arg("aspect_bound") = 0.125,
        py::arg("max_points") = 0, py::arg("interior_points") = py::none(),
        "triangulate(points (n,2), segments (k,2), size=0, *, segment_regions=None (k,2),\n"
        "            aspect_bound=0.125, max_points=0, interior_points=None (q,2))\n"
        "-> (points (n',2), triangles (m,3) CCW, regions (m,), edges (k',2), edge_segment (k',),\n"
        "    complete)\n\n"
        "Constrained Delaunay triangulation of the points and segments, refined (CGAL's\n"
        "Delaunay_mesher_2) until every edge is at most `size` long (0: no bound) and every\n"
        "triangle's sin^2(smallest angle) is at least aspect_bound (0.125: 20.7 degrees).\n"
        "segment_regions[s] = (left, right): the regions on either side of segment s from a\n"
        "to b, -1 outside; None: nesting parity (inside = region 0). The input points come\n"
        "first in the output, Steiner points after. edges are the pieces of the segments,\n"
        "each oriented as its segment, along each segment in order; edge_segment their\n"
        "segment. complete is False if max_points (0: none) stopped the refinement.\n"
        "interior_points seed the refinement (e.g. a lattice): those strictly inside a region\n"
        "are inserted first (after the input points, before the refinement's), the others\n"
        "dropped; none may lie on a segment.\n"
        "Raises ValueError on bad input (coincident points, crossing segments, a segment\n"
        "through a point, regions that disagree: an open loop or a wrongly oriented one).");
}
