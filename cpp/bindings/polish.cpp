// pybind11 binding of the polishing pass loop: anisoadapt._core.Polisher(...), then
// `while (q := p.propose(offset))[0].size: p.accept(f(*q))`. Shapes and dtypes are
// checked here, values (finiteness, indices, ranges, lengths) by Polisher; both raise
// ValueError. The GIL stays held: a pass is short, and the object is not thread-safe.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include "arrays.hpp"
#include "geometry.hpp"
#include "anisoadapt/polish.hpp"

namespace py = pybind11;
using namespace anisoadapt;

namespace {

using bindings::F64;
using bindings::I64;
using bindings::require_kind;
using bindings::shape_of;

py::array as_array(const py::object& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string(name) + " must be an array, got " +
                                std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  return a;
}

// A C-contiguous float64 copy of a real array of the given shape (-1: any length).
F64 real_array(const py::object& obj, const char* name, std::vector<py::ssize_t> shape) {
  const py::array a = as_array(obj, name);
  require_kind(a, name, "fiub", "a real");
  bool ok = a.ndim() == (py::ssize_t)shape.size();
  std::string expected = "(";
  for (size_t d = 0; d < shape.size(); ++d) {
    if (ok && shape[d] >= 0 && a.shape(d) != shape[d]) ok = false;
    expected += (d ? ", " : "") + (shape[d] < 0 ? std::string(d ? "K" : "N") : std::to_string(shape[d]));
  }
  expected += shape.size() == 1 ? ",)" : ")";
  if (!ok) throw std::invalid_argument(std::string(name) + " has shape " + shape_of(a) + ", expected " + expected);
  return F64::ensure(a);
}

template <class T>
std::vector<T> rows_of(const F64& a) {
  std::vector<T> out(a.shape(0));
  if (!out.empty()) std::memcpy(out.data(), a.data(), a.size() * sizeof(double));
  return out;
}

std::unique_ptr<Polisher> make_polisher(const py::object& points, const py::object& triangles,
                                        const py::object& vertex_values, const py::object& errors,
                                        const py::object& shapes, const py::object& nodes,
                                        const py::object& fit, const py::object& active,
                                        PolishSettings s, double norm, const py::object& weights,
                                        const py::object& gradient, const py::object& curves, const py::object& edge_curves,
                                        const py::object& triangle_labels) {
  const F64 p = real_array(points, "points", {-1, 2});
  const py::ssize_t n = p.shape(0);
  const py::array tri = as_array(triangles, "triangles");
  require_kind(tri, "triangles", "iu", "an integer");
  if (tri.ndim() != 2 || tri.shape(1) != 3)
    throw std::invalid_argument("triangles has shape " + shape_of(tri) + ", expected (M, 3)");
  const I64 t = I64::ensure(tri);
  const F64 fv = real_array(vertex_values, "vertex_values", {n});
  const F64 err = real_array(errors, "errors", {t.shape(0)});
  const F64 sh = real_array(shapes, "shapes", {n, 2, 2});
  const F64 nd = real_array(nodes, "nodes", {-1, 3});
  ErrorEstimator est;
  est.nodes = rows_of<std::array<double, 3>>(nd);
  if (!fit.is_none()) {
    const F64 b = real_array(fit, "fit", {-1, nd.shape(0)});
    est.rows = (size_t)b.shape(0);
    est.fit.assign(b.data(), b.data() + b.size());
  }
  est.p = norm;  // checked by Polisher (>= 1, inf for L-infinity)
  if (!gradient.is_none()) {
    const F64 g = real_array(gradient, "gradient", {-1, nd.shape(0)});
    est.gradient.assign(g.data(), g.data() + g.size());
  }
  if (!weights.is_none()) {
    const F64 w = real_array(weights, "weights", {-1});
    est.weights.assign(w.data(), w.data() + w.size());
  }
  std::vector<uint8_t> act;
  if (!active.is_none()) {
    const py::array a = as_array(active, "active");
    require_kind(a, "active", "biu", "a boolean");
    if (a.ndim() != 1 || a.shape(0) != n)
      throw std::invalid_argument("active has shape " + shape_of(a) + ", expected (" +
                                  std::to_string(n) + ",)");
    const auto b = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(a);
    act.assign(b.data(), b.data() + n);
  }
  std::vector<std::array<int64_t, 3>> tv(t.shape(0));
  if (!tv.empty()) std::memcpy(tv.data(), t.data(), t.size() * sizeof(int64_t));
  const auto geometry = bindings::geometry_from(curves, edge_curves, triangle_labels, tv.size(), false);
  return std::make_unique<Polisher>(rows_of<Vec2>(p), std::move(tv),
                                    std::vector<double>(fv.data(), fv.data() + n),
                                    std::vector<double>(err.data(), err.data() + err.size()),
                                    rows_of<std::array<double, 4>>(sh), std::move(act), std::move(est), s,
                                    geometry.get());
}

py::tuple propose(Polisher& self, double theta_offset) {
  const size_t n = self.propose(theta_offset);
  py::array_t<double> x(n), y(n);
  if (n) self.write_queries(x.mutable_data(), y.mutable_data());
  return py::make_tuple(x, y);
}

size_t accept(Polisher& self, const py::object& values) {
  if (!self.pending()) throw std::invalid_argument("accept() called without a pending proposal");
  const F64 v = real_array(values, "values", {(py::ssize_t)self.proposed()});
  return self.accept(v.data(), (size_t)v.size());
}

template <class T>
py::array_t<T> copy_of(const std::vector<T>& v) {
  py::array_t<T> out(v.size());
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(T));
  return out;
}

}  // namespace

void bind_polish(py::module_& m) {
  static_assert(sizeof(Vec2) == 2 * sizeof(double));
  const PolishSettings defaults{};  // the keyword defaults are PolishSettings' (min_angle 1.0)
  py::class_<Polisher>(m, "Polisher",
                       "The pass loop of measured-error polishing (anisoadapt.polish.polish); the\n"
                       "caller evaluates f at the points each pass proposes.\n\n"
                       "Polisher(points (n,2), triangles (m,3) CCW, vertex_values (n,), errors (m,),\n"
                       "shapes (n,2,2) M^-1/2 per vertex, nodes (k,3) barycentric, fit (d,k) or None,\n"
                       "active (n,) bool or None, *, min_angle, fraction, tail, directions,\n"
                       "iterations, patience, norm=inf, weights=None, gradient=None)\n\n"
                       "norm: inf judges moves on the ball's maximum error; a finite p >= 1 on the sum\n"
                       "of its triangles' Lp contributions area x sum_r weights[r] |e_r|^p over the\n"
                       "estimator's samples (weights (d,), or (k,) without a fit: required), with the\n"
                       "errors given in those units. gradient (2d, k), with norm=2 and a fit: the H1\n"
                       "seminorm's contributions area x sum_r weights[r] |grad e_r|^2 instead, rows 2r and\n"
                       "2r + 1 the fitted error's derivatives along barycentric b0 and b1 at sample r.\n\n"
                       "curves, edge_curves, triangle_labels (keywords, as _core.remesh's; edge_curves\n"
                       "need not list every boundary edge, and an unlisted boundary edge's vertices stay):\n"
                       "a vertex inside a line curve (boundary or interface) slides along the line, one\n"
                       "inside an arc or spline along the curve between its two curve neighbours (no\n"
                       "chord to them farther than hausdorff > 0 from the curve); corners stay.\n"
                       "Without curves but with triangle_labels, the label interfaces are\n"
                       "straight curves of their own. The triangles never change, nor do their labels.\n"
                       "threads: the threads of each pass (candidates, estimates, queries); the result\n"
                       "does not depend on them.")
      .def(py::init([](const py::object& points, const py::object& triangles, const py::object& fv,
                       const py::object& errors, const py::object& shapes, const py::object& nodes,
                       const py::object& fit, const py::object& active, double min_angle,
                       double fraction, double tail, int directions, int iterations, int patience,
                       double norm, const py::object& weights, const py::object& gradient,
                       const py::object& curves, const py::object& edge_curves,
                       const py::object& triangle_labels, double hausdorff, int threads) {
             if (threads < 1) throw std::invalid_argument("threads must be >= 1, got " + std::to_string(threads));
             return make_polisher(points, triangles, fv, errors, shapes, nodes, fit, active,
                                  PolishSettings{min_angle, fraction, tail, directions, iterations, patience,
                                                 hausdorff, threads},
                                  norm, weights, gradient, curves, edge_curves, triangle_labels);
           }),
           py::arg("points"), py::arg("triangles"), py::arg("vertex_values"), py::arg("errors"),
           py::arg("shapes"), py::arg("nodes"), py::arg("fit") = py::none(),
           py::arg("active") = py::none(), py::kw_only(), py::arg("min_angle") = defaults.min_angle,
           py::arg("fraction") = defaults.fraction, py::arg("tail") = defaults.tail,
           py::arg("directions") = defaults.directions, py::arg("iterations") = defaults.iterations,
           py::arg("patience") = defaults.patience,
           py::arg("norm") = std::numeric_limits<double>::infinity(), py::arg("weights") = py::none(),
           py::arg("gradient") = py::none(), py::arg("curves") = py::none(), py::arg("edge_curves") = py::none(),
           py::arg("triangle_labels") = py::none(), py::arg("hausdorff") = 0.0, py::arg("threads") = 1)
      .def("propose", &propose, py::arg("theta_offset"),
           "propose(theta_offset) -> (x (q,), y (q,)): where f is needed for the next pass, its\n"
           "directions rotated by theta_offset (in [0, 1): a fraction of the angle between two):\n"
           "the candidate positions (candidate_vertices gives their vertices), then the\n"
           "estimator nodes of their ball triangles, each distinct point once. Empty when done\n"
           "(stop_reason says why).")
      .def("accept", &accept, py::arg("values"),
           "accept(values (q,)) -> number of vertices moved: f at the points of the last proposal.")
      .def_property_readonly("points",
                             [](const Polisher& s) {
                               const auto& p = s.points();
                               py::array_t<double> out({(py::ssize_t)p.size(), (py::ssize_t)2});
                               if (!p.empty()) std::memcpy(out.mutable_data(), p.data(), p.size() * sizeof(Vec2));
                               return out;
                             })
      .def_property_readonly("vertex_values", [](const Polisher& s) { return copy_of(s.vertex_values()); })
      .def_property_readonly("errors", [](const Polisher& s) { return copy_of(s.errors()); },
                             "Current per-triangle errors (estimated where a move changed them).")
      .def_property_readonly("steps", [](const Polisher& s) { return copy_of(s.steps()); },
                             "Per-vertex steps, in units of metric length.")
      .def_property_readonly("candidate_vertices",
                             [](const Polisher& s) { return copy_of(s.candidate_vertices()); },
                             "The vertex of each candidate of the pending proposal (empty if none).")
      .def_property_readonly("moves", &Polisher::moves)
      .def_property_readonly("passes", &Polisher::passes)
      .def_property_readonly("pending", &Polisher::pending)
      .def_property_readonly("stop_reason", &Polisher::stop_reason,
                             "Empty while polishing; else 'iterations', 'patience', 'no vertex to move'\n"
                             "or 'steps below the floor'.");
}
