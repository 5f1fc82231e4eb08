// pybind11 bindings of the core: take C-contiguous float64/int64 arrays, check shapes,
// run with the GIL released, return fresh numpy arrays. std::invalid_argument becomes
// ValueError; anisoadapt::MeshTopologyError becomes anisoadapt.MeshTopologyError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <charconv>
#include <cstring>
#include <string>

#include "arrays.hpp"
#include "geometry.hpp"
#include "anisoadapt/quality.hpp"
#include "anisoadapt/recovery.hpp"
#include "anisoadapt/remesh.hpp"

namespace py = pybind11;
using namespace anisoadapt;
void bind_locate(py::module_& m);
void bind_partition(py::module_& m);
void bind_polish(py::module_& m);
void bind_triangulate(py::module_& m);

namespace {

using bindings::F64;
using bindings::I64;
using bindings::shape_of;
using bindings::require_shape;
using bindings::to_vector;
using bindings::rows;
using bindings::vec2_rows;
using bindings::metric_rows;
using bindings::mesh_arrays;
using bindings::stats_dict;
using Tri = std::array<int64_t, 3>;

template <class T>
std::vector<T> to_vector1(const py::array_t<T, py::array::c_style | py::array::forcecast>& a,
                          const char* name) {
  if (a.ndim() != 1)
    throw std::invalid_argument(std::string(name) + " must be one-dimensional, got " +
                                std::to_string(a.ndim()) + " dimensions");
  return std::vector<T>(a.data(), a.data() + a.size());
}

using I8 = py::array_t<int8_t, py::array::c_style | py::array::forcecast>;

// A real (float or integer) array as C-contiguous float64; other dtypes are refused
// rather than cast (forcecast would drop the imaginary part of a complex array).
F64 as_float(const py::array& a, const char* name) {
  bindings::require_kind(a, name, "fiu", "a real");
  F64 out = F64::ensure(a);
  if (!out) throw std::invalid_argument(std::string(name) + " could not be converted to float64");
  return out;
}

// An integer array as C-contiguous int64 (a float array is refused, not truncated).
I64 as_int(const py::array& a, const char* name) {
  const char kind = a.dtype().kind();
  if (kind != 'i' && kind != 'u')
    throw std::invalid_argument(std::string(name) + " must be an integer array, got dtype " +
                                std::string(py::str(a.dtype())));
  I64 out = I64::ensure(a);
  if (!out) throw std::invalid_argument(std::string(name) + " could not be converted to int64");
  return out;
}

py::array_t<double> recover_hessian_quadratic_binding(const py::array& points_in,
                                                      const py::array& triangles_in,
                                                      const py::array& values_in, int threads) {
  if (threads < 0) throw std::invalid_argument("threads must be >= 0 (0: every core), got " + std::to_string(threads));
  const F64 points = as_float(points_in, "points");
  const I64 triangles = as_int(triangles_in, "triangles");
  const F64 values = as_float(values_in, "values");
  require_shape(points, "points", 2);
  require_shape(triangles, "triangles", 3);
  const py::ssize_t n = points.shape(0);
  if (values.ndim() != 1 || values.shape(0) != n)
    throw std::invalid_argument("values has shape " + shape_of(values) + ", expected (" +
                                std::to_string(n) + ",)");
  static_assert(sizeof(Hessian2) == 4 * sizeof(double));
  py::array_t<double> out({n, (py::ssize_t)2, (py::ssize_t)2});
  const Vec2* p = reinterpret_cast<const Vec2*>(points.data());
  const auto* t = reinterpret_cast<const std::array<int64_t, 3>*>(triangles.data());
  const double* f = values.data();
  Hessian2* hessian = reinterpret_cast<Hessian2*>(out.mutable_data());
  {
    py::gil_scoped_release release;
    recover_hessian_quadratic(p, (size_t)n, t, (size_t)triangles.shape(0), f, hessian, threads);
  }
  return out;
}

// Rows of text: the k doubles of each row of `reals` (n, k), shortest round-trip form
// (std::to_chars, as Python's repr), then the j integers of `integers` (n, j), separated by
// spaces, one row a line: the body of a Medit ASCII section. Python's % formatting took
// 1.7 s for a million triangles and their vertices.
py::bytes text_rows(const F64& reals, const I64& integers) {
  if (reals.ndim() != 2 || integers.ndim() != 2 || reals.shape(0) != integers.shape(0))
    throw std::invalid_argument("text_rows needs reals (n, k) and integers (n, j), got " + shape_of(reals) +
                                " and " + shape_of(integers));
  const py::ssize_t n = reals.shape(0), k = reals.shape(1), j = integers.shape(1);
  const double* r = reals.data();
  const int64_t* z = integers.data();
  std::string out;
  {
    py::gil_scoped_release release;  // blocks are formatted on threads (io_medit.write_rows)
    out.reserve((size_t)n * (size_t)(25 * k + 12 * j + 1));
    char buf[32];
    for (py::ssize_t row = 0; row < n; ++row) {
      for (py::ssize_t c = 0; c < k + j; ++c) {
        if (c) out.push_back(' ');
        const auto res = c < k ? std::to_chars(buf, buf + sizeof buf, r[row * k + c])
                               : std::to_chars(buf, buf + sizeof buf, z[row * j + (c - k)]);
        out.append(buf, res.ptr);
      }
      out.push_back('\n');
    }
  }
  return py::bytes(out);
}

// Up to `count` whitespace-separated numbers of `data` from byte `offset` (std::from_chars,
// a leading '+' allowed): the reading stops at the end, at a word, or at a number glued
// to other text. -> (float64 array of the numbers read, the offset just after the last).
// numpy.fromfile(sep=" ") took 0.35 s for the 600k numbers of an 82k-triangle mesh.
py::tuple parse_numbers(const py::buffer& data, py::ssize_t offset, py::ssize_t count) {
  const py::buffer_info info = data.request();
  if (info.ndim != 1 || info.itemsize != 1) throw std::invalid_argument("parse_numbers needs a buffer of bytes");
  if (offset < 0 || offset > info.size) throw std::invalid_argument("parse_numbers: offset out of range");
  if (count < 0) throw std::invalid_argument("parse_numbers: count must be >= 0");
  const char* const begin = static_cast<const char*>(info.ptr);
  const char* const end = begin + info.size;
  // at most one number per two bytes: no need to allocate `count` for a short buffer
  std::vector<double> out((size_t)std::min<py::ssize_t>(count, (info.size - offset + 1) / 2));
  size_t k = 0;
  const char* last = begin + offset;
  {
    py::gil_scoped_release release;
    auto space = [](char c) { return c == ' ' || c == '\n' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
    const char* p = last;
    while (k < out.size()) {
      while (p < end && space(*p)) ++p;
      if (p == end) break;
      const char* q = (*p == '+' && p + 1 < end) ? p + 1 : p;
      double v;
      const auto res = std::from_chars(q, end, v);
      if (res.ec != std::errc() || (res.ptr < end && !space(*res.ptr))) break;
      out[k++] = v;
      p = last = res.ptr;
    }
  }
  py::array_t<double> values((py::ssize_t)k);
  if (k) std::memcpy(values.mutable_data(), out.data(), k * sizeof(double));
  return py::make_tuple(values, (py::ssize_t)(last - begin));
}

}  // namespace

namespace anisoadapt::bindings {

py::dict stats_dict(const RemeshStats& s) {
  py::dict d;
  d["splits"] = s.splits;
  d["collapses"] = s.collapses;
  d["swaps"] = s.swaps;
  d["smooths"] = s.smooths;
  d["size_splits"] = s.size_splits;
  d["iterations"] = s.iterations;
  d["converged"] = s.converged;
  d["stalled"] = s.stalled;
  d["capped"] = s.capped;
  d["length_histogram"] = std::vector<long long>(s.length_histogram.begin(), s.length_histogram.end());
  d["quality_histogram"] =
      std::vector<long long>(s.quality_histogram.begin(), s.quality_histogram.begin() + 10);
  d["min_length"] = s.min_length;
  d["max_length"] = s.max_length;
  d["min_quality"] = s.min_quality;
  d["fraction_lengths_in_range"] = s.fraction_lengths_in_range;
  py::dict seconds = py::dict(py::arg("split") = s.seconds_split, py::arg("collapse") = s.seconds_collapse,
                          py::arg("swap") = s.seconds_swap, py::arg("smooth") = s.seconds_smooth,
                          py::arg("size_split") = s.seconds_size_split,
                          py::arg("reorder") = s.seconds_reorder);
  d["seconds"] = seconds;
  d["interrupted"] = s.interrupted;
  d["history"] = s.history;  // per iteration: [splits, collapses, swaps, smooths]
  d["parts"] = s.parts;
  if (s.vertex_slots > 0)
    d["memory"] = py::dict(py::arg("vertex_slots") = s.vertex_slots, py::arg("face_slots") = s.face_slots,
                           py::arg("vertex_bytes") = s.vertex_bytes, py::arg("face_bytes") = s.face_bytes,
                           py::arg("side_bytes") = s.side_bytes);
  if (s.parts > 1) {
    seconds["partition"] = s.seconds_partition;
    seconds["parts"] = s.seconds_parts;
    seconds["zone"] = s.seconds_zone;
    seconds["merge"] = s.seconds_merge;
    d["zone_triangles"] = s.zone_triangles;
    auto segments = [](const std::vector<std::array<double, 4>>& v) {
      py::array_t<double> a({(py::ssize_t)v.size(), (py::ssize_t)4});
      if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(v[0]));
      return a;
    };
    d["cut_edges"] = segments(s.cut_edges);
    d["zone_edges"] = segments(s.zone_edges);
  }
  return d;
}

}  // namespace anisoadapt::bindings

PYBIND11_MODULE(_core, m) {
  m.doc() = "anisoadapt C++ core: metric-based remeshing on CGAL's TDS_2";
  static py::exception<MeshTopologyError> topo(m, "MeshTopologyError", PyExc_RuntimeError);
  static_assert(sizeof(Vec2) == 2 * sizeof(double) && sizeof(Metric2) == 3 * sizeof(double));
  bind_locate(m);
  bind_partition(m);
  bind_polish(m);
  bindings::bind_curves(m);
  bind_triangulate(m);

  py::enum_<SwapCriterion>(m, "SwapCriterion")
      .value("quality", SwapCriterion::quality)
      .value("error", SwapCriterion::error);
  py::enum_<MetricInterpolation>(m, "MetricInterpolation")
      .value("linear", MetricInterpolation::linear)
      .value("log", MetricInterpolation::log);
  py::enum_<EdgeLength>(m, "EdgeLength")
      .value("mean", EdgeLength::mean)
      .value("geometric", EdgeLength::geometric);

  py::class_<RemeshOptions>(m, "RemeshOptions")
      .def(py::init<>())
      .def_readwrite("min_length_desired", &RemeshOptions::min_length_desired)
      .def_readwrite("max_length_desired", &RemeshOptions::max_length_desired)
      .def_readwrite("min_quality_allowed", &RemeshOptions::min_quality_allowed)
      .def_readwrite("min_quality_smoothing", &RemeshOptions::min_quality_smoothing)
      .def_readwrite("should_split", &RemeshOptions::should_split)
      .def_readwrite("should_collapse", &RemeshOptions::should_collapse)
      .def_readwrite("should_swap", &RemeshOptions::should_swap)
      .def_readwrite("should_smooth", &RemeshOptions::should_smooth)
      .def_readwrite("max_iterations", &RemeshOptions::max_iterations)
      .def_readwrite("convergence_fraction", &RemeshOptions::convergence_fraction)
      .def_readwrite("smoothing_steps", &RemeshOptions::smoothing_steps)
      .def_readwrite("min_move", &RemeshOptions::min_move)
      .def_readwrite("swap_criterion", &RemeshOptions::swap_criterion)
      .def_readwrite("metric_interpolation", &RemeshOptions::metric_interpolation)
      .def_readwrite("max_vertices", &RemeshOptions::max_vertices)
      .def_readwrite("max_size", &RemeshOptions::max_size)
      .def_readwrite("edge_length", &RemeshOptions::edge_length)
      .def_readwrite("hausdorff", &RemeshOptions::hausdorff)
      .def_readwrite("threads", &RemeshOptions::threads)
      .def_readwrite("parts", &RemeshOptions::parts)
      .def_readwrite("reorder", &RemeshOptions::reorder);

  m.def(
      "remesh",
      [](const F64& points, const I64& triangles, const F64& metric, const RemeshOptions& opts,
         const py::object& curves, const py::object& edge_curves, const py::object& triangle_labels) {
        MeshArrays in = mesh_arrays(points, triangles, metric);
        const auto geometry = bindings::geometry_from(curves, edge_curves, triangle_labels, in.triangles.size(), true);
        GeometryOut geometry_out;
        RemeshStats stats;
        bindings::OutputArrays out;  // the result is written straight into the arrays returned
        {
          py::gil_scoped_release release;
          // Ctrl-C: stats["interrupted"]
          const std::function<bool()> stop = bindings::python_interrupted;
          remesh_into(in, opts, stats, stop, out.allocator(), geometry.get(), geometry ? &geometry_out : nullptr);
        }
        py::tuple base = py::make_tuple(out.points, out.triangles, out.metric, stats_dict(stats));
        if (!geometry) return base;
        return py::tuple(base + bindings::geometry_result(geometry_out));
      },
      py::arg("points"), py::arg("triangles"), py::arg("metric"), py::arg("options"),
      py::arg("curves") = py::none(), py::arg("edge_curves") = py::none(),
      py::arg("triangle_labels") = py::none(),
      "remesh(points (n,2), triangles (m,3) CCW, metric (n,3) packed (xx, xy, yy), options,\n"
      "curves=None, edge_curves=None, triangle_labels=None)\n"
      "-> (points, triangles, metric, stats), or with a geometry\n"
      "-> (points, triangles, metric, stats, triangle_labels (m',) int64, edge_curves (k',3) int64).\n\n"
      "curves: list of (kind, data) (0 line [ax, ay, bx, by], 1 arc [cx, cy, r, t0, t1],\n"
      "2 cubic Hermite [K, s_0..s_K, x_0, y_0, .., dx_0, dy_0, ..]); edge_curves (k,3) int:\n"
      "rows (a, b, curve), every boundary edge once and every interface edge; triangle_labels\n"
      "(m,) int. Vertices of listed edges must lie within 1e-6 of the curve's size (plus 1e-9 of\n"
      "the mesh's) of their curve and are snapped onto it; vertices inside a curve slide along\n"
      "it, curve ends and vertices on two curves are corners and never move; listed edges are\n"
      "never swapped, their splits land on the curve; options.hausdorff > 0 splits listed edges\n"
      "whose chord is farther than that from the curve and refuses collapses making one.\n"
      "With triangle_labels and no curves, the edges between different labels are kept as\n"
      "straight interfaces, and the returned edge_curves give the straight segments the core\n"
      "derived (its own numbering: boundary segments, then interfaces). The returned\n"
      "edge_curves rows are (a < b, curve), sorted.");

  m.def(
      "split_edges",
      [](const F64& points, const I64& triangles, const F64& metric, const I64& edges,
         double min_angle_deg, const py::object& curves, const py::object& edge_curves,
         const py::object& triangle_labels) {
        long long count = 0;
        MeshArrays in = mesh_arrays(points, triangles, metric);
        const auto geometry = bindings::geometry_from(curves, edge_curves, triangle_labels, in.triangles.size(), false);
        GeometryOut g;
        MeshArrays out = split_edges(in, to_vector<std::array<int64_t, 2>>(edges, "edges", 2), min_angle_deg,
                                     count, geometry.get(), &g);
        py::tuple base = py::make_tuple(vec2_rows(out.points), rows(out.triangles, 3), metric_rows(out.metric), count);
        return geometry ? py::tuple(base + bindings::geometry_result(g)) : base;
      },
      py::arg("points"), py::arg("triangles"), py::arg("metric"), py::arg("edges"),
      py::arg("min_angle_deg") = 0.0, py::kw_only(), py::arg("curves") = py::none(),
      py::arg("edge_curves") = py::none(), py::arg("triangle_labels") = py::none(),
      "Split the listed edges at their metric midpoints, skipping those that are gone, would\n"
      "invert or would make an angle below min(min_angle_deg, the replaced triangles' smallest)\n"
      "-> (points, triangles, metric, count), or with a geometry (as remesh's, but edge_curves\n"
      "need not list every boundary edge: an unlisted one is frozen, never split)\n"
      "-> (points, triangles, metric, count, triangle_labels, edge_curves): a listed edge is\n"
      "split at a point of its curve.");

  m.def(
      "collapse_edges",
      [](const F64& points, const I64& triangles, const F64& metric, const I64& pairs,
         double min_angle_deg, const py::object& curves, const py::object& edge_curves,
         const py::object& triangle_labels, double hausdorff) {
        long long count = 0;
        std::vector<int64_t> kept;
        MeshArrays in = mesh_arrays(points, triangles, metric);
        const auto geometry = bindings::geometry_from(curves, edge_curves, triangle_labels, in.triangles.size(), false);
        GeometryOut g;
        MeshArrays out = collapse_edges(in, to_vector<std::array<int64_t, 2>>(pairs, "pairs", 2), min_angle_deg,
                                        count, kept, geometry.get(), &g, hausdorff);
        py::array_t<int64_t> kept_out((py::ssize_t)kept.size());
        std::copy(kept.begin(), kept.end(), kept_out.mutable_data());
        py::tuple base = py::make_tuple(vec2_rows(out.points), rows(out.triangles, 3), metric_rows(out.metric),
                                        count, kept_out);
        return geometry ? py::tuple(base + bindings::geometry_result(g)) : base;
      },
      py::arg("points"), py::arg("triangles"), py::arg("metric"), py::arg("pairs"),
      py::arg("min_angle_deg") = 0.0, py::kw_only(), py::arg("curves") = py::none(),
      py::arg("edge_curves") = py::none(), py::arg("triangle_labels") = py::none(),
      py::arg("hausdorff") = 0.0,
      "Merge the first vertex of each (gone, keep) pair into the second, in order, skipping\n"
      "collapses whose ends are gone, that would move a corner or leave the boundary, fail the\n"
      "link condition, invert, or make an angle below min(min_angle_deg, the ball's smallest)\n"
      "-> (points, triangles, metric, count, kept): the survivors keep their order, kept lists\n"
      "their input indices. With a geometry (as split_edges') a vertex inside a curve goes only\n"
      "along its listed edge onto a vertex of the same curve, and not if the new chord would be\n"
      "farther than hausdorff (> 0) from the curve\n"
      "-> (points, triangles, metric, count, kept, triangle_labels, edge_curves).");

  m.def(
      "gradate",
      [](const F64& points, const I64& edges, const F64& metric, double beta, int max_sweeps) {
        auto p = to_vector<Vec2>(points, "points", 2);
        auto e = to_vector<std::array<int64_t, 2>>(edges, "edges", 2);
        auto mm = to_vector<Metric2>(metric, "metric", 3);
        std::vector<Metric2> out;
        {
          py::gil_scoped_release release;
          out = gradate(p, e, std::move(mm), beta, max_sweeps);
        }
        return metric_rows(out);
      },
      py::arg("points"), py::arg("edges"), py::arg("metric"), py::arg("beta"),
      py::arg("max_sweeps") = 100, "Anisotropic metric gradation; returns the new (n,3) metric.");

  m.def(
      "boundary_info",
      [](const F64& points, const I64& triangles) {
        std::vector<int8_t> kind;
        std::vector<Vec2> dir;
        boundary_info(to_vector<Vec2>(points, "points", 2), to_vector<Tri>(triangles, "triangles", 3),
                      kind, dir);
        py::array_t<int8_t> k(kind.size());
        if (!kind.empty()) std::memcpy(k.mutable_data(), kind.data(), kind.size());
        return py::make_tuple(k, vec2_rows(dir));
      },
      py::arg("points"), py::arg("triangles"),
      "-> (kind (n,) int8: 0 interior, 1 sliding boundary, 2 corner; direction (n,2))");

  m.def(
      "independent_vertices",
      [](py::ssize_t n, const I64& triangles, const I8& kind, const I64& order) {
        auto k = to_vector1<int8_t>(kind, "kind");
        auto o = to_vector1<int64_t>(order, "order");
        auto chosen = independent_vertices(n, to_vector<Tri>(triangles, "triangles", 3), k, o);
        py::array_t<int64_t> out(chosen.size());
        if (!chosen.empty()) std::memcpy(out.mutable_data(), chosen.data(), chosen.size() * 8);
        return out;
      },
      py::arg("n_points"), py::arg("triangles"), py::arg("kind"), py::arg("order"));

  m.def(
      "check_moves",
      [](const F64& points, const I64& triangles, const I64& vertices, const F64& candidates,
         double min_angle_deg) {
        auto v = to_vector1<int64_t>(vertices, "vertices");
        auto ok = check_moves(to_vector<Vec2>(points, "points", 2),
                              to_vector<Tri>(triangles, "triangles", 3), v,
                              to_vector<Vec2>(candidates, "candidates", 2), min_angle_deg);
        py::array_t<bool> out(ok.size());
        if (!ok.empty()) std::memcpy(out.mutable_data(), ok.data(), ok.size());
        return out;
      },
      py::arg("points"), py::arg("triangles"), py::arg("vertices"), py::arg("candidates"),
      py::arg("min_angle_deg"));

  m.def(
      "check_mesh",
      [](const F64& points, const I64& triangles) {
        return check_mesh(to_vector<Vec2>(points, "points", 2), to_vector<Tri>(triangles, "triangles", 3));
      },
      py::arg("points"), py::arg("triangles"),
      "Exact validity check; returns a list of problems (empty when valid).");

  m.def("text_rows", &text_rows, py::arg("reals"), py::arg("integers"),
        "text_rows(reals (n, k) float64, integers (n, j) int64) -> bytes: each row's reals in\n"
        "shortest round-trip form, then its integers, space-separated, one line per row.");

  m.def("parse_numbers", &parse_numbers, py::arg("data"), py::arg("offset"), py::arg("count"),
        "parse_numbers(data: bytes-like, offset, count) -> (float64 array, end offset): up to count\n"
        "whitespace-separated numbers from data[offset:], stopping at the end or at a word.");

  m.def("recover_hessian_quadratic", &recover_hessian_quadratic_binding, py::arg("points"),
        py::arg("triangles"), py::arg("values"), py::arg("threads") = 1,
        "recover_hessian_quadratic(points (n,2), triangles (m,3), values (n,), threads=1) -> (n,2,2)\n"
        "Hessians by a weighted least-squares quadratic fit on each vertex's 2-ring (3-ring\n"
        "where that is too small or ill-conditioned); see anisoadapt.recovery.");

  // Vectorised access to the metric and element math, for tests and Python helpers.
  m.def(
      "metric_map",
      [](const F64& a, const std::string& op) {
        auto v = to_vector<Metric2>(a, "metric", 3);
        for (auto& x : v) {
          if (op == "log") x = log(x);
          else if (op == "exp") x = exp(x);
          else throw std::invalid_argument("unknown op " + op);
        }
        return metric_rows(v);
      },
      py::arg("metric"), py::arg("op"), "Apply 'log' or 'exp' to each packed metric.");
  m.def(
      "metric_intersect",
      [](const F64& a, const F64& b) {
        auto va = to_vector<Metric2>(a, "a", 3), vb = to_vector<Metric2>(b, "b", 3);
        if (va.size() != vb.size()) throw std::invalid_argument("a and b differ in length");
        for (size_t i = 0; i < va.size(); ++i) {
          if (!is_spd(va[i]) || !is_spd(vb[i])) throw std::invalid_argument("metric is not SPD");
          va[i] = intersect(va[i], vb[i]);
        }
        return metric_rows(va);
      },
      py::arg("a"), py::arg("b"));
  m.def(
      "element_measures",
      [](const F64& corners, const F64& metric) {
        // corners (m, 6): x0 y0 x1 y1 x2 y2; metric (m, 3) -> (quality (m,), error (m,))
        auto c = to_vector<std::array<double, 6>>(corners, "corners", 6);
        auto mm = to_vector<Metric2>(metric, "metric", 3);
        if (c.size() != mm.size()) throw std::invalid_argument("corners and metric differ in length");
        py::array_t<double> q(c.size()), e(c.size());
        auto qd = q.mutable_unchecked<1>();
        auto ed = e.mutable_unchecked<1>();
        for (size_t i = 0; i < c.size(); ++i) {
          const Vec2 p0{c[i][0], c[i][1]}, p1{c[i][2], c[i][3]}, p2{c[i][4], c[i][5]};
          qd(i) = quality(p0, p1, p2, mm[i]);
          ed(i) = element_error(p0, p1, p2, mm[i]);
        }
        return py::make_tuple(q, e);
      },
      py::arg("corners"), py::arg("metric"),
      "Metric quality and interpolation-error constant E_K of each triangle.");
}
