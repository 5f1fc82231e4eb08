// The Polisher's view of a geometry (curve_kinds, remesh.hpp): the mesh is built with it
// as the remesher builds it (the same checks; unlisted boundary edges frozen), and each
// vertex is classified: free, sliding along a line (its curve index given), or fixed
// (corners, vertices on frozen edges, and vertices inside a curve that is not a line:
// relocation moves vertices by steps in the plane, which would leave such a curve).
#include "tds.hpp"

namespace anisoadapt {

void curve_kinds(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                 const Geometry& geometry, std::vector<int8_t>& kind, std::vector<int>& line,
                 std::vector<Curve>& curves) {
  MeshArrays in{points, triangles, std::vector<Metric2>(points.size())};
  Geometry g = geometry;
  g.complete = false;
  const Mesh mesh(in, {}, &g);
  const size_t n = points.size();
  kind.assign(n, 0);
  line.assign(n, -1);
  for (size_t v = 0; v < n; ++v) {
    const VertexInfo& info = mesh.by_id[v]->info();
    if (info.corner) kind[v] = 2;
    if (info.curve < 0) continue;
    const bool straight = mesh.curves[info.curve].kind() == Curve::line;
    kind[v] = straight ? 1 : 2;
    if (straight) line[v] = info.curve;
  }
  curves = mesh.curves;
}

}  // namespace anisoadapt
