"""Point location, P1 transfer and adaptation to nodal data (no formula)."""

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F1, PAPER_DOMAIN, Expression
from anisoadapt.generators import grid, rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.nodal import NodalFunction
from anisoadapt.transfer import interpolate, locator, transfer
from helpers import assert_valid_rectangle


def _perturbed(mesh: Mesh, amount: float, seed: int) -> Mesh:
    """Interior vertices moved by up to `amount` cell sizes (keeps every triangle CCW)."""
    rng = np.random.default_rng(seed)
    p = mesh.points.copy()
    interior = np.ones(len(p), bool)
    interior[np.unique(mesh.boundary_edges)] = False
    h = np.sqrt(2.0 * np.abs(mesh.areas).mean())
    p[interior] += rng.uniform(-amount * h, amount * h, (interior.sum(), 2))
    out = Mesh(p, mesh.triangles)
    assert (out.areas > 0).all()
    return out


def _without(mesh: Mesh, drop) -> Mesh:
    """The mesh without the triangles whose centroid satisfies drop(x, y), unused points removed."""
    c = mesh.points[mesh.triangles].mean(axis=1)
    tris = mesh.triangles[~drop(c[:, 0], c[:, 1])]
    used, inverse = np.unique(tris, return_inverse=True)
    return Mesh(mesh.points[used], inverse.reshape(tris.shape))


def l_shape() -> Mesh:
    return _perturbed(_without(grid(0, 2, 0, 2, 12, 12), lambda x, y: (x > 1) & (y > 1)), 0.2, 1)


def with_hole() -> Mesh:
    base = grid(0, 3, 0, 2, 15, 10)
    m = _without(base, lambda x, y: (np.abs(x - 1.5) < 0.6) & (np.abs(y - 1.0) < 0.4))
    return _perturbed(m, 0.2, 2)


def anisotropic() -> Mesh:
    """Long thin triangles (aspect ~100), shuffled order."""
    m = grid(0, 1, 0, 1, 200, 2)
    perm = np.random.default_rng(3).permutation(m.n_triangles)
    return Mesh(m.points, m.triangles[perm])


MESHES = {"l_shape": l_shape, "hole": with_hole, "anisotropic": anisotropic,
          "square": lambda: _perturbed(grid(0, 1, 0, 1, 9, 7), 0.25, 4)}


def brute_force(mesh: Mesh, q: np.ndarray):
    """Per query: min barycentric coordinate over triangles (k, m) and distance to each (k, m)."""
    p = mesh.points[mesh.triangles]  # (m, 3, 2)
    a, b, c = p[:, 0], p[:, 1], p[:, 2]

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    qq = q[:, None, :]
    w = np.stack([orient(b, c, qq), orient(c, a, qq), orient(a, b, qq)], axis=-1)
    lam_min = (w / w.sum(axis=-1, keepdims=True)).min(axis=-1)
    d = np.full(lam_min.shape, np.inf)
    for s, e in ((a, b), (b, c), (c, a)):
        t = np.clip(((qq - s) * (e - s)).sum(-1) / ((e - s) ** 2).sum(-1), 0, 1)
        d = np.minimum(d, np.linalg.norm(qq - (s + t[..., None] * (e - s)), axis=-1))
    d[lam_min >= 0] = 0.0
    return lam_min, d


def _bbox_points(mesh: Mesh, k: int, seed: int, margin: float = 0.1):
    rng = np.random.default_rng(seed)
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    span = hi - lo
    return rng.uniform(lo - margin * span, hi + margin * span, (k, 2))


@pytest.mark.parametrize("name", sorted(MESHES))
def test_locate_matches_brute_force(name):
    mesh = MESHES[name]()
    q = _bbox_points(mesh, 3000, seed=len(name))
    lam_min, dist = brute_force(mesh, q)
    inside = (lam_min >= -1e-12).any(axis=1)
    assert 0.2 < inside.mean() < 0.95  # both kinds are exercised
    tri, bary, d = locator(mesh).locate(q)
    assert np.array_equal(tri >= 0, inside)
    # Found: a containing triangle, coordinates that rebuild the point.
    k = np.flatnonzero(inside)
    assert (lam_min[k, tri[k]] >= -1e-12).all()
    assert (bary[k] >= 0).all()
    assert np.allclose(bary[k].sum(axis=1), 1, atol=1e-14)
    rebuilt = (bary[k, :, None] * mesh.points[mesh.triangles[tri[k]]]).sum(axis=1)
    assert np.abs(rebuilt - q[k]).max() < 1e-13
    assert (d[k] == 0).all()
    # Outside: -1 and NaN.
    out = np.flatnonzero(~inside)
    assert np.isnan(bary[out]).all()
    assert np.isnan(d[out]).all()
    # nearest=True: the nearest triangle, at the brute-force distance, at its closest point.
    tri_n, bary_n, d_n = locator(mesh).locate(q, nearest=True)
    assert np.array_equal(tri_n[k], tri[k])
    assert np.allclose(d_n[out], dist[out].min(axis=1), rtol=1e-12, atol=1e-15)
    assert np.allclose(d_n[out], dist[out, tri_n[out]], rtol=1e-12, atol=1e-15)
    closest = (bary_n[out, :, None] * mesh.points[mesh.triangles[tri_n[out]]]).sum(axis=1)
    assert np.allclose(np.linalg.norm(closest - q[out], axis=1), d_n[out], rtol=1e-9, atol=1e-14)
    assert (bary_n[out] >= 0).all()
    assert np.allclose(bary_n[out].sum(axis=1), 1)


def test_holes_and_missing_quadrant_are_outside():
    hole = with_hole()
    tri, _, _ = locator(hole).locate(np.array([[1.5, 1.0], [1.2, 0.9], [0.5, 0.5]]))
    assert tri[0] == -1
    assert tri[1] == -1
    assert tri[2] >= 0
    ell = l_shape()
    tri, _, d = locator(ell).locate(np.array([[1.5, 1.5], [1.9, 1.9]]), nearest=True)
    assert tri.min() >= 0
    assert np.allclose(d, [0.5, 0.9])


def test_vertices_edges_and_boundary_points():
    mesh = with_hole()
    loc = locator(mesh)
    # Every vertex: found, with a unit coordinate at that vertex.
    tri, bary, d = loc.locate(mesh.points)
    assert (tri >= 0).all()
    assert (d <= loc.tolerance).all()
    corner = mesh.triangles[tri]
    hit = np.take_along_axis(bary, np.argmax(corner == np.arange(mesh.n_points)[:, None], axis=1)[:, None], 1)
    assert np.allclose(hit, 1.0, atol=1e-12)
    # Every edge midpoint (interior, boundary and hole edges): found.
    e = mesh.edges
    mid = 0.5 * (mesh.points[e[:, 0]] + mesh.points[e[:, 1]])
    tri, bary, d = loc.locate(mid)
    assert (tri >= 0).all()
    rebuilt = (bary[:, :, None] * mesh.points[mesh.triangles[tri]]).sum(axis=1)
    assert np.abs(rebuilt - mid).max() < 1e-12
    # Just outside the outer boundary by rounding (1e-12 of the size): snapped.
    # By 1e-6: outside.
    for eps, found in ((1e-12, True), (1e-6, False)):
        q = np.array([[1.3, -eps * 2], [3 + eps * 3, 0.7], [0.2, 2 + eps * 2], [-eps * 3, 1.1]])
        tri, bary, d = loc.locate(q)
        assert ((tri >= 0) == found).all(), eps
        if found:
            assert (bary >= 0).all()
            assert (d > 0).all()
            assert (d <= loc.tolerance).all()


def test_far_points_and_nearest():
    mesh = l_shape()
    loc = locator(mesh)
    q = np.array([[1e6, 1e6], [-50.0, 1.0], [3.0, 0.5]])
    tri, _, _ = loc.locate(q)
    assert (tri == -1).all()
    tri, bary, d = loc.locate(q, nearest=True)
    closest = (bary[:, :, None] * mesh.points[mesh.triangles[tri]]).sum(axis=1)
    # Nearest points: the corner (2, 1) of the L, the left side, the right side.
    assert np.allclose(closest, [[2.0, 1.0], [0.0, 1.0], [2.0, 0.5]], atol=1e-12)
    assert np.allclose(d, np.linalg.norm(q - closest, axis=1))


def test_locator_validation():
    m = grid(0, 1, 0, 1, 2, 2)
    p, t = m.points, m.triangles
    cases = [
        ((p[:, :1], t), "points has shape"),
        ((p, t[:, :2]), "triangles has shape"),
        ((p, t.astype(float)), "integer"),
        ((p, np.where(t == 8, 9, t)), "vertex index 9"),
        ((p, t[:, ::-1]), "counter-clockwise"),
        ((np.where(np.arange(9)[:, None] == 4, np.nan, p), t), "point 4 is not finite"),
        ((p, t[:0]), "no triangles"),
        ((np.array([[0, 0], [1, 0], [2, 0.0]]), np.array([[0, 1, 2]])), "non-degenerate"),
    ]
    for args, msg in cases:
        with pytest.raises(ValueError, match=msg):
            _core.Locator(*args)
    with pytest.raises(ValueError, match="tolerance"):
        _core.Locator(p, t, -1.0)
    loc = _core.Locator(p, t)
    with pytest.raises(ValueError, match="queries has shape"):
        loc.locate(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="query point 1 is not finite"):
        loc.locate(np.array([[0.5, 0.5], [np.inf, 0.0]]))
    tri, bary, _d = loc.locate(np.zeros((0, 2)))
    assert tri.shape == (0,)
    assert bary.shape == (0, 3)


def _linear(x, y):
    return 2.0 + 3.0 * x - 5.0 * y


@pytest.mark.parametrize("name", ["l_shape", "hole"])
def test_nodal_function_reproduces_linear_functions(name):
    mesh = MESHES[name]()
    u = NodalFunction(mesh, _linear(mesh.points[:, 0], mesh.points[:, 1]))
    q = _bbox_points(mesh, 4000, seed=7, margin=0.0)
    inside = locator(mesh).locate(q)[0] >= 0
    q = q[inside][:2400].reshape(80, 30, 2)  # any array shape
    val = u(q[..., 0], q[..., 1])
    assert val.shape == (80, 30)
    assert np.abs(val - _linear(q[..., 0], q[..., 1])).max() < 1e-12
    assert np.isclose(u(0.1, 0.1), _linear(0.1, 0.1))
    assert np.shape(u(0.1, 0.1)) == ()
    # The values at the data vertices are returned exactly.
    assert np.array_equal(u(mesh.points[:, 0], mesh.points[:, 1]), u.values)


def test_nodal_function_outside_and_validation():
    mesh = l_shape()
    vals = _linear(mesh.points[:, 0], mesh.points[:, 1])
    with pytest.raises(ValueError, match="outside the mesh"):
        NodalFunction(mesh, vals)(np.array([0.5, 1.5]), np.array([0.5, 1.5]))
    assert np.isnan(NodalFunction(mesh, vals, outside="nan")(1.5, 1.5))
    assert np.isclose(NodalFunction(mesh, vals, outside="nearest")(3.0, 0.5), _linear(2.0, 0.5))
    with pytest.raises(ValueError, match="values has shape"):
        NodalFunction(mesh, vals[:-1])
    with pytest.raises(ValueError, match=r"values\[3\] is not finite"):
        NodalFunction(mesh, np.where(np.arange(len(vals)) == 3, np.nan, vals))
    with pytest.raises(ValueError, match="outside must be one of"):
        NodalFunction(mesh, vals, outside="clamp")
    with pytest.raises(ValueError, match="mesh must be"):
        NodalFunction(mesh.points, vals)


def test_transfer_is_exact_for_linear_fields():
    old = with_hole()
    new = _perturbed(grid(0, 3, 0, 2, 23, 17), 0.3, 5)  # its points also fall in the hole
    x, y = old.points[:, 0], old.points[:, 1]
    vals = np.column_stack([_linear(x, y), x * 0 + 1.0, x - y])
    out = transfer(old, vals, new.points)
    assert out.shape == (new.n_points, 3)
    qx, qy = new.points[:, 0], new.points[:, 1]
    tri = locator(old).locate(new.points)[0]
    inside = tri >= 0
    assert inside.mean() > 0.7
    assert (~inside).any()
    assert np.abs(out[inside, 0] - _linear(qx, qy)[inside]).max() < 1e-12
    assert np.abs(out[inside, 2] - (qx - qy)[inside]).max() < 1e-12
    assert np.allclose(out[:, 1], 1.0)
    # In the hole: the linear field at the nearest point of the hole's boundary.
    _, bary, _ = locator(old).locate(new.points[~inside], nearest=True)
    t_near = locator(old).locate(new.points[~inside], nearest=True)[0]
    nearest = (bary[:, :, None] * old.points[old.triangles[t_near]]).sum(axis=1)
    assert np.allclose(out[~inside, 0], _linear(nearest[:, 0], nearest[:, 1]), atol=1e-12)
    # One-dimensional values and the interpolate() error paths.
    assert np.allclose(transfer(old, vals[:, 0], new.points), out[:, 0])
    with pytest.raises(ValueError, match="values has shape"):
        transfer(old, vals[:-1], new.points)
    with pytest.raises(ValueError, match="points has shape"):
        interpolate(old, vals, new.points[:, :1])
    with pytest.raises(ValueError, match="lie outside the mesh"):
        interpolate(old, vals, new.points, outside="raise")


def test_adapt_to_nodal_data_close_to_formula():
    """f1 sampled on a 150 x 58 grid (17k triangles), adapted to 500 triangles: the error
    against the true f1 is within 25% of the run given f1 itself (measured: 1.04)."""
    f = Expression(F1)
    data = grid(*PAPER_DOMAIN, 150, 58)
    u = NodalFunction(data, f(data.points[:, 0], data.points[:, 1]))
    kw = {"domain": PAPER_DOMAIN, "elements": 500, "iterations": 6}
    by_formula = adapt(f, **kw)
    by_data = adapt(u, **kw)
    assert_valid_rectangle(by_data.mesh, *PAPER_DOMAIN)
    assert abs(by_data.mesh.n_triangles - 500) <= 15
    e_formula, _ = interpolation_error(by_formula.mesh.points, by_formula.mesh.triangles, f, order=16)
    e_data, _ = interpolation_error(by_data.mesh.points, by_data.mesh.triangles, f, order=16)
    assert e_data <= 1.25 * e_formula
    # And the adapted mesh beats the uniform one of the same count by far.
    uniform = rectangle(*PAPER_DOMAIN, elements=500)
    e_uniform, _ = interpolation_error(uniform.points, uniform.triangles, f, order=16)
    assert e_data < 0.6 * e_uniform
