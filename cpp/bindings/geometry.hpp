// The geometry arguments shared by the bindings of remesh, split_edges, collapse_edges and
// the Polisher (issue 16): curves as (kind, data) pairs, edge_curves (k, 3) and
// triangle_labels (m,), checked here for types and shapes (the values by the core).
#pragma once

#include <pybind11/pybind11.h>

#include "anisoadapt/remesh.hpp"

namespace anisoadapt::bindings {

namespace py = pybind11;

// Throws std::invalid_argument (ValueError) naming the argument. Null if all three are
// None. `complete`: see Geometry.
std::unique_ptr<Geometry> geometry_from(const py::object& curves, const py::object& edge_curves,
                                        const py::object& triangle_labels, size_t n_triangles, bool complete);

// (triangle_labels (m,) int64, edge_curves (k, 3) int64)
py::tuple geometry_result(const GeometryOut& out);

// The curves as the list of (kind, data (d,) float64) pairs that geometry_from reads.
py::list curves_result(const std::vector<Curve>& curves);

// _core.curve_evaluate and _core.curve_project.
void bind_curves(py::module_& m);

}  // namespace anisoadapt::bindings
