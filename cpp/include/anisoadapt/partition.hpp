// Partitioned remeshing step by step (issue 18, parallel.cpp): the driver behind
// remesh_into's threads, and behind the MPI driver (anisoadapt.parallel), which sends
// the parts to other processes and brings their results back. The parts, their order and
// the merge are the same for both, so a given number of parts gives the same mesh
// whether its parts ran on threads or on ranks.
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "anisoadapt/remesh.hpp"

namespace anisoadapt {

// What a part's remesh takes: its mesh (its own vertex numbering), its geometry (the
// whole mesh's curves, its constrained edges, its labels; complete = false: the edges
// where it was cut from the mesh, unlisted boundary edges, are frozen) and its vertex cap.
struct PartInput {
  MeshArrays mesh;
  Geometry geometry;
  long long max_vertices = 0;
};

// What it gives: the remeshed part, its labels and constrained edges, where each input
// vertex went (index[i]: its output vertex, -1 if collapsed away) and its stats.
struct PartResult {
  MeshArrays mesh;
  GeometryOut geometry;
  std::vector<int64_t> index;
  RemeshStats stats;
};

// One part remeshed by the serial loop (frozen cut edges); `in.mesh` is consumed. Stopped
// while its mesh was being built: the input unchanged, stats.interrupted set. Throws
// std::invalid_argument for an input that is not a valid mesh, as remesh does.
PartResult remesh_part(PartInput& in, const RemeshOptions& opts, const std::function<bool()>& should_stop);

// The partitioned remesh of one mesh: cut, run the parts (`run_pending` on threads, or
// elsewhere: `input`, then `set_result`), merge; then the same for the zone around the
// former cuts; then `finish`.
class PartitionedRemesh {
 public:
  // Checks and builds `in` once (std::invalid_argument for bad input, as remesh): its
  // vertices snapped onto their curves, its straight boundary segments derived when no
  // curves are given. If should_stop stopped that, built() is false and nothing else may
  // be called.
  PartitionedRemesh(const MeshArrays& in, const RemeshOptions& opts, const Geometry* geometry,
                    const std::function<bool()>& should_stop = {});
  ~PartitionedRemesh();
  PartitionedRemesh(const PartitionedRemesh&) = delete;
  PartitionedRemesh& operator=(const PartitionedRemesh&) = delete;

  bool built() const;
  // The curves every part's geometry holds (the given ones, or the derived segments).
  const std::vector<Curve>& curves() const;
  // The first cut, into `parts` parts of equal predicted output (fewer, halving, while the
  // cuts would need more than 4 sqrt(parts * predicted) frozen vertices). False: no
  // partition was found, and the caller runs the serial loop instead.
  bool cut(int parts);
  // After the first merge: cuts out the zone within 3 vertex rings of the former cuts (one
  // part per connected piece). False if there is none, or the run was interrupted, or the
  // zone could not be cut (then stats().converged is false).
  bool cut_zone();
  // The pending parts of the last cut, in their fixed order; their predicted output
  // triangles (for spreading them over workers).
  size_t pending() const;
  const PartInput& input(size_t k) const;
  double weight(size_t k) const;
  // Frees part k's input (once it was sent elsewhere).
  void release_input(size_t k);
  // Part k's result from elsewhere, checked against its input (std::invalid_argument).
  void set_result(size_t k, PartResult result);
  // Runs every pending part on up to `threads` threads; this thread polls should_stop.
  void run_pending(int threads, const std::function<bool()>& should_stop);
  // Merges the pending parts' results into the mesh (all must be set).
  void merge();
  // The result: histograms, then the arrays through `allocate` and, if asked, the labels
  // and constrained edges.
  void finish(int threads, const OutputAllocator& allocate, GeometryOut* geometry_out);
  const RemeshStats& stats() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace anisoadapt
