// Hessian recovery from the nodal values of a P1 field. No CGAL type appears here.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "anisoadapt/metric.hpp"

namespace anisoadapt {

// A recovered Hessian: a symmetric 2x2 matrix stored row-major (xx, xy, xy, yy), so that
// an array of them is a numpy (n, 2, 2) array. Not necessarily definite.
using Hessian2 = std::array<double, 4>;

// The "quadratic" recovery of anisoadapt.recovery: at each vertex a weighted least-squares
// fit of a full quadratic over its 2-ring (3-ring where that is too small or
// ill-conditioned); see recovery.cpp. Reads n_points points and values and n_triangles
// triangles (vertex indices, any orientation), writes n_points Hessians, the vertices
// spread over `threads` threads (0: every core; the same result on any count).
// Throws std::invalid_argument naming the problem for non-finite points or values,
// indices outside [0, n_points) or more than 2^31 - 1 points.
void recover_hessian_quadratic(const Vec2* points, size_t n_points,
                               const std::array<int64_t, 3>* triangles, size_t n_triangles,
                               const double* values, Hessian2* hessian, int threads = 1);

}  // namespace anisoadapt
