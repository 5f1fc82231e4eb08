// Internal: one entry point per mesh operation (split.cpp, collapse.cpp, swap.cpp,
// smooth.cpp); each returns the number of changes it made.
#pragma once

#include "tds.hpp"

namespace anisoadapt {

long long split_long_edges(Mesh& mesh, const RemeshOptions& opts);
long long collapse_short_edges(Mesh& mesh, const RemeshOptions& opts);
long long swap_edges(Mesh& mesh, const RemeshOptions& opts);
long long smooth_vertices(Mesh& mesh, const RemeshOptions& opts);

}  // namespace anisoadapt
