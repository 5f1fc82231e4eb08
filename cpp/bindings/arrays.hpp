// What the binding files share: the numpy array types they take and the shape text of
// their error messages.
#pragma once

#include <pybind11/numpy.h>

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

}  // namespace anisoadapt::bindings
