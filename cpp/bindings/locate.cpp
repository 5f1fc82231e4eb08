// pybind11 binding of the point locator: anisoadapt._core.Locator(points, triangles,
// tolerance).locate(queries, nearest) -> (triangle, bary, distance). Shapes and dtypes are
// checked here, values (finiteness, indices, orientation) by PointLocator; both raise
// ValueError. The grid is built and queried with the GIL released.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstring>
#include <memory>
#include <string>

#include "arrays.hpp"
#include "anisoadapt/locate.hpp"

namespace py = pybind11;
using namespace anisoadapt;

namespace {

using bindings::F64;
using bindings::I64;
using bindings::shape_of;

F64 as_float_rows(const py::array& a, const char* name) {
  bindings::require_kind(a, name, "fiu", "a real");
  return F64::ensure(a);
}

std::unique_ptr<PointLocator> make_locator(const py::array& points, const py::array& triangles,
                                           double tolerance) {
  const F64 p = as_float_rows(points, "points");
  bindings::require_kind(triangles, "triangles", "iu", "an integer");
  const I64 t = I64::ensure(triangles);
  auto pv = bindings::to_vector<Vec2>(p, "points", 2);
  auto tv = bindings::to_vector<std::array<int64_t, 3>>(t, "triangles", 3);
  py::gil_scoped_release release;
  return std::make_unique<PointLocator>(std::move(pv), std::move(tv), tolerance);
}

py::tuple locate(const PointLocator& self, const py::array& queries, bool nearest) {
  const F64 q = as_float_rows(queries, "queries");
  bindings::require_shape(q, "queries", 2);
  const py::ssize_t n = q.shape(0);
  py::array_t<int64_t> tri(n);
  py::array_t<double> bary({n, (py::ssize_t)3}), dist(n);
  const Vec2* qv = reinterpret_cast<const Vec2*>(q.data());
  int64_t* tp = tri.mutable_data();
  double* bp = bary.mutable_data();
  double* dp = dist.mutable_data();
  {
    py::gil_scoped_release release;
    self.locate(qv, (size_t)n, nearest, tp, bp, dp);
  }
  return py::make_tuple(tri, bary, dist);
}

}  // namespace

void bind_locate(py::module_& m) {
  static_assert(sizeof(Vec2) == 2 * sizeof(double));
  py::class_<PointLocator>(m, "Locator",
                           "Point location in a triangle mesh by a uniform bucket grid.\n\n"
                           "Locator(points (n,2), triangles (m,3) counter-clockwise, tolerance=1e-9):\n"
                           "points outside every triangle by at most tolerance times the bounding-box\n"
                           "diagonal are snapped to the nearest triangle.")
      .def(py::init(&make_locator), py::arg("points"), py::arg("triangles"),
           py::arg("tolerance") = 1e-9)
      .def("locate", &locate, py::arg("queries"), py::arg("nearest") = false,
           "locate(queries (k,2), nearest=False) -> (triangle (k,) int64, bary (k,3), distance (k,))\n"
           "triangle -1 (bary and distance NaN) outside the mesh beyond the tolerance, unless\n"
           "nearest: then the nearest triangle and the barycentric coordinates of its closest\n"
           "point; distance is from the query to the returned triangle (0 inside).")
      .def_property_readonly("tolerance", &PointLocator::tolerance,
                             "Absolute snapping distance (relative tolerance x bounding-box diagonal).")
      .def_property_readonly("n_triangles", &PointLocator::n_triangles)
      .def_property_readonly("grid_shape",
                             [](const PointLocator& s) {
                               auto g = s.grid_shape();
                               return py::make_tuple(g[0], g[1]);
                             })
      .def_property_readonly("bucket_entries", &PointLocator::bucket_entries,
                             "Total number of (cell, triangle) entries of the bucket grid.");
}
