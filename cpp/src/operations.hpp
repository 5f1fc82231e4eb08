// Internal: one entry point per mesh operation (split.cpp, collapse.cpp, swap.cpp,
// smooth.cpp); each returns the number of changes it made. `since` is a tick of
// Mesh::last_change: only edges / vertices changed after it are candidates (0: all).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "tds.hpp"

namespace anisoadapt {

// Throws std::invalid_argument unless every pair holds two indices below n joined by an
// edge of `mesh` (the listed-edge operations split_edges and collapse_edges).
void require_edges(const Mesh& mesh, int64_t n, const std::vector<std::array<int64_t, 2>>& edges);

// The parameter t in [0, 1] along an edge of end lengths la, lb (in its end metrics) that
// cuts it into halves of equal length in `formula`, the metric varying linearly (mean) or
// its unit length geometrically (geometric) along it: where the splits put a new vertex.
double split_parameter(EdgeLength formula, double la, double lb);

long long split_long_edges(Mesh& mesh, const RemeshOptions& opts, long long since);
// After the loop: splits the longest side of every triangle of size (3 rho^2 in the metric,
// rho the radius of its smallest enclosing disc) above opts.max_size, in up to 3 waves.
long long split_large_triangles(Mesh& mesh, const RemeshOptions& opts);
long long collapse_short_edges(Mesh& mesh, const RemeshOptions& opts, long long since);
long long swap_edges(Mesh& mesh, const RemeshOptions& opts, long long since);
// Smoothing makes no move shorter than min_move (metric length); `steps` sweeps.
long long smooth_vertices(Mesh& mesh, const RemeshOptions& opts, long long since, double min_move,
                          int steps);

}  // namespace anisoadapt
