// Bindings of the partitioned remesh step by step (anisoadapt/partition.hpp), for the MPI
// driver (anisoadapt.parallel): _core.Partition cuts and merges on one rank,
// _core.remesh_part remeshes a part anywhere, and the PartInput / PartResult objects
// pickle (numpy arrays and numbers, checked again when unpickled) so that mpi4py can send
// them between ranks.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <memory>
#include <string>

#include "anisoadapt/partition.hpp"
#include "arrays.hpp"
#include "geometry.hpp"

namespace py = pybind11;
using namespace anisoadapt;

namespace {

using bindings::F64;
using bindings::I64;

using Tri = std::array<int64_t, 3>;

I64 int_rows(const std::vector<std::array<int64_t, 3>>& v) { return bindings::rows(v, 3); }

py::array_t<int64_t> int_vector(const std::vector<int64_t>& v) {
  py::array_t<int64_t> a((py::ssize_t)v.size());
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(int64_t));
  return a;
}

std::vector<int64_t> int_vector_from(const py::handle& obj, const char* name) {
  const py::array a = py::array::ensure(obj);
  if (!a || a.ndim() != 1) throw std::invalid_argument(std::string(name) + " must be a one-dimensional array");
  bindings::require_kind(a, name, "iu", "an integer");
  const I64 v = I64::ensure(a);
  return std::vector<int64_t>(v.data(), v.data() + v.size());
}

// The counts, flags and seconds of a part's stats that the merge adds up.
py::tuple stats_state(const RemeshStats& s) {
  py::array_t<int64_t> history({(py::ssize_t)s.history.size(), (py::ssize_t)4});
  if (!s.history.empty()) std::memcpy(history.mutable_data(), s.history.data(), s.history.size() * 32);
  return py::make_tuple(std::vector<long long>{s.splits, s.collapses, s.swaps, s.smooths, s.size_splits, s.iterations,
                                               s.converged, s.stalled, s.capped, s.interrupted, s.vertex_slots,
                                               s.face_slots, s.side_bytes, s.vertex_bytes, s.face_bytes},
                        std::vector<double>{s.seconds_split, s.seconds_collapse, s.seconds_swap, s.seconds_smooth,
                                            s.seconds_size_split, s.seconds_reorder},
                        history);
}

RemeshStats stats_from(const py::handle& state) {
  const py::tuple t = py::reinterpret_borrow<py::object>(state).cast<py::tuple>();
  if (t.size() != 3) throw std::invalid_argument("part stats must be (counts, seconds, history)");
  const auto c = t[0].cast<std::vector<long long>>();
  const auto sec = t[1].cast<std::vector<double>>();
  if (c.size() != 15 || sec.size() != 6) throw std::invalid_argument("part stats have the wrong length");
  RemeshStats s;
  s.splits = c[0], s.collapses = c[1], s.swaps = c[2], s.smooths = c[3], s.size_splits = c[4];
  s.iterations = (int)c[5];
  s.converged = c[6], s.stalled = c[7], s.capped = c[8], s.interrupted = c[9];
  s.vertex_slots = c[10], s.face_slots = c[11], s.side_bytes = c[12];
  s.vertex_bytes = (int)c[13], s.face_bytes = (int)c[14];
  s.seconds_split = sec[0], s.seconds_collapse = sec[1], s.seconds_swap = sec[2], s.seconds_smooth = sec[3];
  s.seconds_size_split = sec[4], s.seconds_reorder = sec[5];
  const I64 h = I64::ensure(t[2]);
  if (!h || h.ndim() != 2 || h.shape(1) != 4) throw std::invalid_argument("part stats history must be (k, 4)");
  s.history.resize(h.shape(0));
  if (h.size()) std::memcpy(s.history.data(), h.data(), h.size() * sizeof(int64_t));
  return s;
}

template <class F>
auto released(F&& f) {
  py::gil_scoped_release release;
  return f();
}

}  // namespace

void bind_partition(py::module_& m) {
  py::class_<PartInput>(m, "PartInput",
                        "A part cut out of a mesh by Partition: its arrays (own vertex numbering), the\n"
                        "curves, its constrained edges and labels, its vertex cap. Pickles.")
      .def_property_readonly("n_points", [](const PartInput& p) { return p.mesh.points.size(); })
      .def_property_readonly("n_triangles", [](const PartInput& p) { return p.mesh.triangles.size(); })
      .def(py::pickle(
          [](const PartInput& p) {
            const Geometry& g = p.geometry;
            return py::make_tuple(bindings::vec2_rows(p.mesh.points), int_rows(p.mesh.triangles),
                                  bindings::metric_rows(p.mesh.metric), bindings::curves_result(g.curves),
                                  int_rows(g.edge_curves), g.labels.empty() ? py::object(py::none()) : int_vector(g.labels),
                                  p.max_vertices);
          },
          [](const py::tuple& t) {
            if (t.size() != 7) throw std::invalid_argument("PartInput state must have 7 entries");
            PartInput p;
            p.mesh = bindings::mesh_arrays(F64::ensure(t[0]), I64::ensure(t[1]), F64::ensure(t[2]));
            auto g = bindings::geometry_from(t[3], t[4], t[5], p.mesh.triangles.size(), false);
            if (!g || !g->with_curves) throw std::invalid_argument("PartInput state has no curves");
            p.geometry = std::move(*g);
            p.max_vertices = t[6].cast<long long>();
            if (p.max_vertices < 0) throw std::invalid_argument("PartInput max_vertices must be >= 0");
            return p;
          }));

  py::class_<PartResult>(m, "PartResult", "What remesh_part gives for a part. Pickles.")
      .def_property_readonly("n_points", [](const PartResult& r) { return r.mesh.points.size(); })
      .def_property_readonly("n_triangles", [](const PartResult& r) { return r.mesh.triangles.size(); })
      .def_property_readonly("stats", [](const PartResult& r) { return bindings::stats_dict(r.stats); })
      .def(py::pickle(
          [](const PartResult& r) {
            return py::make_tuple(bindings::vec2_rows(r.mesh.points), int_rows(r.mesh.triangles),
                                  bindings::metric_rows(r.mesh.metric), int_vector(r.geometry.labels),
                                  int_rows(r.geometry.edge_curves), int_vector(r.index), stats_state(r.stats));
          },
          [](const py::tuple& t) {
            if (t.size() != 7) throw std::invalid_argument("PartResult state must have 7 entries");
            PartResult r;
            r.mesh = bindings::mesh_arrays(F64::ensure(t[0]), I64::ensure(t[1]), F64::ensure(t[2]));
            r.geometry.labels = int_vector_from(t[3], "labels");
            r.geometry.edge_curves = bindings::to_vector<Tri>(I64::ensure(t[4]), "edge_curves", 3);
            r.index = int_vector_from(t[5], "index");
            r.stats = stats_from(t[6]);
            return r;
          }));

  m.def(
      "remesh_part",
      [](PartInput& part, const RemeshOptions& opts) {
        return released([&] { return remesh_part(part, opts, bindings::python_interrupted); });
      },
      py::arg("part"), py::arg("options"),
      "remesh_part(part: PartInput, options) -> PartResult: the part remeshed by the serial\n"
      "loop, the edges where it was cut from its mesh frozen. Consumes the part's arrays.\n"
      "Ctrl-C stops it at the next safe point (result.stats['interrupted']).");

  py::class_<PartitionedRemesh>(
      m, "Partition",
      "Partition(points, triangles, metric, options, curves=None, edge_curves=None,\n"
      "triangle_labels=None): a partitioned remesh step by step (remesh's arguments; the\n"
      "input is checked and built once). cut(parts), then for each pending part input(k)\n"
      "remeshed anywhere (remesh_part) and given back by set_result(k, result), merge();\n"
      "then the same after cut_zone(); then finish(). With the same parts, the result is\n"
      "remesh's with options.parts = parts.")
      .def(py::init([](const F64& points, const I64& triangles, const F64& metric, const RemeshOptions& opts,
                       const py::object& curves, const py::object& edge_curves, const py::object& triangle_labels) {
             MeshArrays in = bindings::mesh_arrays(points, triangles, metric);
             const auto geometry =
                 bindings::geometry_from(curves, edge_curves, triangle_labels, in.triangles.size(), true);
             return released([&] { return std::make_unique<PartitionedRemesh>(in, opts, geometry.get()); });
           }),
           py::arg("points"), py::arg("triangles"), py::arg("metric"), py::arg("options"),
           py::arg("curves") = py::none(), py::arg("edge_curves") = py::none(),
           py::arg("triangle_labels") = py::none())
      .def(
          "cut", [](PartitionedRemesh& r, int parts) {
            if (parts < 2) throw std::invalid_argument("cut needs at least 2 parts, got " + std::to_string(parts));
            return released([&] { return r.cut(parts); });
          },
          py::arg("parts"),
          "The first cut into `parts` parts (fewer, halving, while the cuts would be too long;\n"
          "each connected piece of a part is a part of its own). False: no partition was found\n"
          "and the caller remeshes serially.")
      .def("cut_zone", [](PartitionedRemesh& r) { return released([&] { return r.cut_zone(); }); },
           "After the first merge: cut out the zone around the former cuts. False: none to do.")
      .def_property_readonly("pending", &PartitionedRemesh::pending, "The number of parts of the last cut.")
      .def("weight", &PartitionedRemesh::weight, py::arg("k"), "Part k's predicted output triangles.")
      .def("input", [](const PartitionedRemesh& r, size_t k) { return r.input(k); }, py::arg("k"),
           "A copy of part k's input.")
      .def("release_input", &PartitionedRemesh::release_input, py::arg("k"), "Frees part k's input.")
      .def(
          "set_result", [](PartitionedRemesh& r, size_t k, PartResult& result) { r.set_result(k, std::move(result)); },
          py::arg("k"), py::arg("result"), "Part k's result (checked against its input; moved out of `result`).")
      .def("merge", [](PartitionedRemesh& r) { released([&] { r.merge(); return 0; }); },
           "Merge the pending parts' results into the mesh.")
      .def(
          "finish",
          [](PartitionedRemesh& r, int threads, bool with_geometry) {
            bindings::OutputArrays out;
            GeometryOut geometry_out;
            released([&] {
              r.finish(std::max(1, threads), out.allocator(), with_geometry ? &geometry_out : nullptr);
              return 0;
            });
            py::tuple base = py::make_tuple(out.points, out.triangles, out.metric, bindings::stats_dict(r.stats()));
            if (!with_geometry) return base;
            return py::tuple(base + bindings::geometry_result(geometry_out));
          },
          py::arg("threads") = 1, py::arg("with_geometry") = false,
          "-> (points, triangles, metric, stats[, triangle_labels, edge_curves]) as remesh returns.");
}
