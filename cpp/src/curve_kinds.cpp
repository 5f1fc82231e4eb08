// The Polisher's view of a geometry (curve_kinds, remesh.hpp): the mesh is built with it
// as the remesher builds it (the same checks; unlisted boundary edges frozen), and each
// vertex is classified: free, sliding along a line (its curve index given), sliding along
// a curve that is not a line (its parameter and its two curve neighbours given: the
// Polisher projects its candidates onto the piece of the curve between them), or fixed
// (corners, vertices on frozen edges).
#include <cmath>
#include <limits>

#include "tds.hpp"

namespace anisoadapt {

void curve_kinds(const std::vector<Vec2>& points, const std::vector<std::array<int64_t, 3>>& triangles,
                 const Geometry& geometry, std::vector<int8_t>& kind, std::vector<int>& line,
                 std::vector<Curve>& curves, std::vector<CurveSlide>* slides) {
  MeshArrays in{points, triangles, std::vector<Metric2>(points.size())};
  Geometry g = geometry;
  g.complete = false;
  const Mesh mesh(in, {}, &g);
  const size_t n = points.size();
  kind.assign(n, 0);
  line.assign(n, -1);
  if (slides) slides->assign(n, CurveSlide{});
  for (size_t v = 0; v < n; ++v) {
    const VertexInfo& info = mesh.by_id[v]->info();
    if (info.corner) kind[v] = 2;
    if (info.curve < 0) continue;
    const bool straight = mesh.curves[info.curve].kind() == Curve::line;
    kind[v] = straight ? 1 : 2;
    if (straight) {
      line[v] = info.curve;
      continue;
    }
    VH nb[2];
    double tn[2];
    if (!slides || !mesh.curved || !mesh.curve_neighbours(mesh.by_id[v], nb, tn)) continue;
    CurveSlide& s = (*slides)[v];
    s.curve = info.curve;
    s.t = mesh.param[v];
    for (int k = 0; k < 2; ++k) {
      const VertexInfo& ni = nb[k]->info();
      s.nb[k] = ni.id;
      s.tn[k] = tn[k];
      s.off[k] = !ni.corner && ni.curve == info.curve ? tn[k] - mesh.param[ni.id]
                                                      : std::numeric_limits<double>::quiet_NaN();
    }
    kind[v] = 3;
  }
  curves = mesh.curves;
}

}  // namespace anisoadapt
