// Bindings of the geometry arguments (geometry.hpp) and of the curve helpers
// _core.curve_evaluate(kind, data, t) and _core.curve_project(kind, data, points).
#include "geometry.hpp"

#include <pybind11/numpy.h>

#include <cstring>
#include <memory>
#include <string>

#include "arrays.hpp"

namespace anisoadapt::bindings {
namespace {

// An integer array as C-contiguous int64 of ndim dimensions (cols columns if 2).
I64 int_array(const py::object& obj, const char* name, int ndim, py::ssize_t cols) {
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string(name) + " must be an array");
  }
  require_kind(a, name, "iu", "an integer");
  if (a.ndim() != ndim || (ndim == 2 && a.shape(1) != cols))
    throw std::invalid_argument(std::string(name) + " has shape " + shape_of(a) + ", expected " +
                                (ndim == 2 ? "(K, " + std::to_string(cols) + ")" : std::string("(M,)")));
  return I64::ensure(a);
}

F64 real_vector(const py::object& obj, const std::string& name) {
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(name + " must be an array of numbers");
  }
  require_kind(a, name.c_str(), "fiu", "a real");
  if (a.ndim() != 1) throw std::invalid_argument(name + " has shape " + shape_of(a) + ", expected (N,)");
  return F64::ensure(a);
}

long kind_of(const py::handle& obj, const std::string& name) {
  if (PyBool_Check(obj.ptr())) throw std::invalid_argument(name + " must be an integer, got a bool");
  PyObject* index = PyNumber_Index(obj.ptr());
  if (!index) {
    PyErr_Clear();
    throw std::invalid_argument(name + " must be an integer (0 line, 1 arc, 2 Hermite), got " +
                                std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  const long k = PyLong_AsLong(index);
  Py_DECREF(index);
  if (k == -1 && PyErr_Occurred()) {
    PyErr_Clear();
    throw std::invalid_argument(name + " is out of range");
  }
  return k;
}

Curve curve_from(const py::handle& kind, const py::object& data, size_t index) {
  const std::string name = "curve " + std::to_string(index);
  const F64 d = real_vector(data, name + " data");
  return Curve::from_data(kind_of(kind, name + " kind"), d.data(), (size_t)d.size(), index);
}

std::vector<Curve> curves_from(const py::object& curves) {
  if (!py::isinstance<py::sequence>(curves) || py::isinstance<py::str>(curves))
    throw std::invalid_argument("curves must be a list of (kind, data) pairs");
  std::vector<Curve> out;
  const py::sequence seq = curves.cast<py::sequence>();
  for (size_t k = 0; k < seq.size(); ++k) {
    const py::object item = seq[k];
    if (!py::isinstance<py::sequence>(item) || py::len(item) != 2)
      throw std::invalid_argument("curve " + std::to_string(k) + " must be a (kind, data) pair");
    const py::sequence pair = item.cast<py::sequence>();
    out.push_back(curve_from(pair[0], pair[1], k));
  }
  return out;
}

}  // namespace

std::unique_ptr<Geometry> geometry_from(const py::object& curves, const py::object& edge_curves,
                                        const py::object& triangle_labels, size_t n_triangles, bool complete) {
  if (curves.is_none() && edge_curves.is_none() && triangle_labels.is_none()) return nullptr;
  if (curves.is_none() != edge_curves.is_none())
    throw std::invalid_argument("curves and edge_curves go together: give both or neither");
  auto g = std::make_unique<Geometry>();
  g->complete = complete;
  if (!curves.is_none()) {
    g->with_curves = true;
    g->curves = curves_from(curves);
    const I64 e = int_array(edge_curves, "edge_curves", 2, 3);
    g->edge_curves.resize(e.shape(0));
    if (e.size()) std::memcpy(g->edge_curves.data(), e.data(), e.size() * sizeof(int64_t));
  }
  if (!triangle_labels.is_none()) {
    const I64 l = int_array(triangle_labels, "triangle_labels", 1, 0);
    if ((size_t)l.shape(0) != n_triangles)
      throw std::invalid_argument("triangle_labels has " + std::to_string(l.shape(0)) + " entries for " +
                                  std::to_string(n_triangles) + " triangles");
    g->labels.assign(l.data(), l.data() + l.shape(0));
  }
  return g;
}

py::tuple geometry_result(const GeometryOut& out) {
  py::array_t<int64_t> labels((py::ssize_t)out.labels.size());
  if (!out.labels.empty()) std::memcpy(labels.mutable_data(), out.labels.data(), out.labels.size() * 8);
  py::array_t<int64_t> edges({(py::ssize_t)out.edge_curves.size(), (py::ssize_t)3});
  if (!out.edge_curves.empty())
    std::memcpy(edges.mutable_data(), out.edge_curves.data(), out.edge_curves.size() * 24);
  return py::make_tuple(labels, edges);
}

py::list curves_result(const std::vector<Curve>& curves) {
  py::list out;
  for (const Curve& c : curves) {
    const std::vector<double> d = c.data();
    py::array_t<double> a((py::ssize_t)d.size());
    if (!d.empty()) std::memcpy(a.mutable_data(), d.data(), d.size() * sizeof(double));
    out.append(py::make_tuple((int)c.kind(), a));
  }
  return out;
}

void bind_curves(py::module_& m) {
  m.def(
      "curve_evaluate",
      [](const py::object& kind, const py::object& data, const py::object& t) {
        const Curve c = curve_from(kind, data, 0);
        const F64 ts = real_vector(t, "t");
        py::array_t<double> out({ts.shape(0), (py::ssize_t)2});
        double* o = out.mutable_data();
        for (py::ssize_t i = 0; i < ts.shape(0); ++i) {
          const Vec2 p = c.evaluate(ts.data()[i]);
          o[2 * i] = p.x, o[2 * i + 1] = p.y;
        }
        return out;
      },
      py::arg("kind"), py::arg("data"), py::arg("t"),
      "curve_evaluate(kind, data (d,), t (n,)) -> points (n, 2): P(t) of the curve (kind, data)\n"
      "(0 line [ax, ay, bx, by], 1 arc [cx, cy, r, t0, t1], 2 Hermite [K, knots, points,\n"
      "derivatives]); t outside the curve's range extrapolates (a Hermite spline its end piece).");
  m.def(
      "curve_project",
      [](const py::object& kind, const py::object& data, const F64& points) {
        const Curve c = curve_from(kind, data, 0);
        if (points.ndim() != 2 || points.shape(1) != 2)
          throw std::invalid_argument("points has shape " + shape_of(points) + ", expected (N, 2)");
        const py::ssize_t n = points.shape(0);
        py::array_t<double> proj({n, (py::ssize_t)2}), t(n), dist(n);
        const double* p = points.data();
        for (py::ssize_t i = 0; i < n; ++i) {
          const Vec2 q{p[2 * i], p[2 * i + 1]};
          if (!std::isfinite(q.x) || !std::isfinite(q.y))
            throw std::invalid_argument("point " + std::to_string(i) + " is not finite");
          const double ti = c.project(q);
          const Vec2 r = c.evaluate(ti);
          proj.mutable_data()[2 * i] = r.x, proj.mutable_data()[2 * i + 1] = r.y;
          t.mutable_data()[i] = ti;
          dist.mutable_data()[i] = norm(r - q);
        }
        return py::make_tuple(proj, t, dist);
      },
      py::arg("kind"), py::arg("data"), py::arg("points"),
      "curve_project(kind, data (d,), points (n, 2)) -> (projected (n, 2), t (n,), distance (n,)):\n"
      "the closest point of the whole curve to each point, its parameter and distance.");
}

}  // namespace anisoadapt::bindings
