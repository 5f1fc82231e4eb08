"""Shared checks for the tests: mesh validity on a rectangle domain."""

import numpy as np
from anisoadapt.mesh import Mesh


def assert_valid_rectangle(mesh: Mesh, x0, x1, y0, y1, rtol_area=1e-12):
    """Valid (exact predicates), area conserved, corners kept, boundary on the boundary."""
    mesh.check()
    area = (x1 - x0) * (y1 - y0)
    assert abs(mesh.areas.sum() - area) <= rtol_area * area
    p = mesh.points
    for c in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]:
        assert np.any((p[:, 0] == c[0]) & (p[:, 1] == c[1])), f"corner {c} lost"
    b = np.unique(mesh.boundary_edges)
    on = (p[b, 0] == x0) | (p[b, 0] == x1) | (p[b, 1] == y0) | (p[b, 1] == y1)
    assert on.all(), f"boundary vertices off the boundary: {p[b[~on]]}"
    inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
    assert inside.all()


def f1(x, y):
    return y * np.cos(x) + np.sin(y) + 1.0


def f1_hessian(x, y):
    h = np.empty((np.size(x), 2, 2))
    h[:, 0, 0] = -y * np.cos(x)
    h[:, 0, 1] = h[:, 1, 0] = -np.sin(x)
    h[:, 1, 1] = -np.sin(y)
    return h
