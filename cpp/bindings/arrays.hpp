// What the binding files share: the numpy array types they take and the shape text of
// their error messages.
#pragma once

#include <pybind11/numpy.h>

#include <array>
#include <cstring>
#include <vector>

#include "anisoadapt/remesh.hpp"

#include <stdexcept>
#include <string>

namespace anisoadapt::bindings {

namespace py = pybind11;

using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;
using I64 = py::array_t<int64_t, py::array::c_style | py::array::forcecast>;

// "(3, 2)", "(5,)": a numpy-style shape for messages.
inline std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s += (d ? ", " : "") + std::to_string(a.shape(d));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// Throws std::invalid_argument("<name> must be <what> array, got dtype ...") unless the
// dtype kind of `a` is one of `kinds` (numpy's letters: "fiu" real, "fiub" real or bool).
inline void require_kind(const py::array& a, const char* name, const std::string& kinds, const char* what) {
  if (kinds.find(a.dtype().kind()) == std::string::npos)
    throw std::invalid_argument(std::string(name) + " must be " + what + " array, got dtype " +
                                std::string(py::str(a.dtype())));
}

// Throws std::invalid_argument unless `a` has shape (N, cols).
inline void require_shape(const py::array& a, const char* name, py::ssize_t cols) {
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw std::invalid_argument(std::string(name) + " has shape " + shape_of(a) + ", expected (N, " +
                                std::to_string(cols) + ")");
}

// The rows of `a` (N, cols) as T, each row one T (Vec2, Metric2, a triangle).
template <class T, class A>
std::vector<T> to_vector(const A& a, const char* name, py::ssize_t cols) {
  require_shape(a, name, cols);
  if (sizeof(T) != (size_t)cols * sizeof(typename A::value_type))
    throw std::logic_error(std::string("internal: row type does not match ") + name);
  std::vector<T> out(a.shape(0));
  if (!out.empty()) std::memcpy(out.data(), a.data(), a.size() * sizeof(typename A::value_type));
  return out;
}

// Fresh numpy arrays of rows.
template <class T>
py::array_t<typename T::value_type> rows(const std::vector<T>& v, py::ssize_t cols) {
  py::array_t<typename T::value_type> out({(py::ssize_t)v.size(), cols});
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(T));
  return out;
}

inline py::array_t<double> vec2_rows(const std::vector<Vec2>& v) {
  py::array_t<double> out({(py::ssize_t)v.size(), (py::ssize_t)2});
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(Vec2));
  return out;
}

inline py::array_t<double> metric_rows(const std::vector<Metric2>& v) {
  py::array_t<double> out({(py::ssize_t)v.size(), (py::ssize_t)3});
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(Metric2));
  return out;
}

// The arrays of a mesh and its per-vertex metric (packed xx, xy, yy), checked.
inline MeshArrays mesh_arrays(const F64& points, const I64& triangles, const F64& metric) {
  return MeshArrays{to_vector<Vec2>(points, "points", 2), to_vector<std::array<int64_t, 3>>(triangles, "triangles", 3),
                    to_vector<Metric2>(metric, "metric", 3)};
}

// A should_stop for a call running with the GIL released: takes the GIL briefly to let
// Python run its signal handlers; a raised KeyboardInterrupt (Ctrl-C) is cleared and
// answered true (the call reports stats["interrupted"]).
inline bool python_interrupted() {
  py::gil_scoped_acquire acquire;
  if (PyErr_CheckSignals() == 0) return false;
  PyErr_Clear();
  return true;
}

// The numpy arrays a remesh writes its result into (points (n, 2), triangles (m, 3),
// metric (n, 3)): `allocator()` makes them, taking the GIL, when the core knows the sizes.
// (Hidden, as pybind11's own types are: it holds them.)
struct __attribute__((visibility("hidden"))) OutputArrays {
  py::array_t<double> points, metric;
  py::array_t<int64_t> triangles;
  OutputAllocator allocator() {
    return [this](size_t n_points, size_t n_triangles) {
      py::gil_scoped_acquire acquire;
      points = py::array_t<double>({(py::ssize_t)n_points, (py::ssize_t)2});
      triangles = py::array_t<int64_t>({(py::ssize_t)n_triangles, (py::ssize_t)3});
      metric = py::array_t<double>({(py::ssize_t)n_points, (py::ssize_t)3});
      return OutputBuffers{points.mutable_data(), triangles.mutable_data(), metric.mutable_data()};
    };
  }
};

// remesh's stats as the dict the Python side reads (module.cpp).
py::dict stats_dict(const RemeshStats& s);

}  // namespace anisoadapt::bindings
