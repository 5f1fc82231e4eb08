// Internal: one entry point per mesh operation (split.cpp, collapse.cpp, swap.cpp,
// smooth.cpp); each returns the number of changes it made. `since` is a tick of
// Mesh::last_change: only edges / vertices changed after it are candidates (0: all).
#pragma once

#include "tds.hpp"

namespace anisoadapt {

long long split_long_edges(Mesh& mesh, const RemeshOptions& opts, long long since);
long long collapse_short_edges(Mesh& mesh, const RemeshOptions& opts, long long since);
long long swap_edges(Mesh& mesh, const RemeshOptions& opts, long long since);
// Smoothing makes no move shorter than min_move (metric length); `steps` sweeps.
long long smooth_vertices(Mesh& mesh, const RemeshOptions& opts, long long since, double min_move,
                          int steps);

}  // namespace anisoadapt
