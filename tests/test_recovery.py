"""Tests for anisoadapt.recovery (Hessian recovery from nodal values)."""

import numpy as np
import pytest
import scipy.sparse as sp
from anisoadapt.recovery import (
    METHODS,
    recover_hessian,
    recover_hessian_lsq,
    recover_hessian_quadratic,
    vertex_adjacency,
)

# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def rect_mesh(nx, ny, lx=2.0, ly=1.0, perturb=0.0, seed=0):
    """Structured mesh of [0, lx] x [0, ly], each cell split into 2 CCW triangles.

    ``perturb`` moves interior points by up to ``perturb * h`` per coordinate.
    """
    x = np.linspace(0.0, lx, nx + 1)
    y = np.linspace(0.0, ly, ny + 1)
    xx, yy = np.meshgrid(x, y, indexing="xy")
    points = np.column_stack([xx.ravel(), yy.ravel()])
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    p00, p10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    p11, p01 = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    triangles = np.concatenate(
        [np.column_stack([p00, p10, p11]), np.column_stack([p00, p11, p01])]
    ).astype(np.int64)
    if perturb:
        rng = np.random.default_rng(seed)
        shift = rng.uniform(-perturb, perturb, size=points.shape) * [lx / nx, ly / ny]
        inner = boundary_distance(points, lx, ly) > 0
        points[inner] += shift[inner]
    e1 = points[triangles[:, 1]] - points[triangles[:, 0]]
    e2 = points[triangles[:, 2]] - points[triangles[:, 0]]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0), "mesh not CCW"
    return points, triangles


def boundary_distance(points, lx=2.0, ly=1.0):
    x, y = points[:, 0], points[:, 1]
    return np.minimum.reduce([x, lx - x, y, ly - y])


H_QUAD = np.array([[6.0, -2.0], [-2.0, 1.0]])


def quad(points):
    x, y = points[:, 0], points[:, 1]
    return 1 + 2 * x - y + 3 * x**2 - 2 * x * y + 0.5 * y**2


def smooth(points):
    x, y = points[:, 0], points[:, 1]
    return np.sin(x) * np.cos(2 * y) + np.exp(x * y / 2)


def smooth_hessian(points):
    x, y = points[:, 0], points[:, 1]
    e = np.exp(x * y / 2)
    s = np.sin(x) * np.cos(2 * y)
    out = np.empty((len(points), 2, 2))
    out[:, 0, 0] = -s + y * y / 4 * e
    out[:, 0, 1] = out[:, 1, 0] = -2 * np.cos(x) * np.sin(2 * y) + (0.5 + x * y / 4) * e
    out[:, 1, 1] = -4 * s + x * x / 4 * e
    return out


def errors(method, ny, perturb=0.0):
    """Per-node Frobenius errors, boundary distance and h for f = smooth."""
    points, triangles = rect_mesh(2 * ny, ny, perturb=perturb)
    rec = recover_hessian(points, triangles, smooth(points), method=method)
    err = np.linalg.norm(rec - smooth_hessian(points), axis=(1, 2))
    return err, boundary_distance(points), 1.0 / ny


LEVELS = (8, 16, 32)

# ---------------------------------------------------------------------------
# adjacency
# ---------------------------------------------------------------------------


def test_vertex_adjacency_structure():
    points, triangles = rect_mesh(4, 3)
    n = len(points)
    adj = vertex_adjacency(triangles, n)
    assert isinstance(adj, sp.csr_matrix)
    assert adj.shape == (n, n)
    dense = adj.toarray().astype(int)
    assert np.array_equal(dense, dense.T)
    assert np.all(np.diag(dense) == 0)
    assert set(np.unique(dense)) <= {0, 1}
    # Euler for a disk: E = V + F - 1
    assert dense.sum() // 2 == n + len(triangles) - 1
    deg = dense.sum(axis=1)
    assert np.all(deg[boundary_distance(points) > 0] == 6)
    # a duplicate triangle and a degenerate one add nothing / no self-loops
    extra = np.vstack([triangles, triangles[:1], [[0, 0, 1]]])
    assert (vertex_adjacency(extra, n) != adj).nnz == 0


def test_vertex_adjacency_isolated_vertex_and_errors():
    adj = vertex_adjacency(np.array([[0, 1, 2]]), 4)
    assert adj.shape == (4, 4)
    assert adj[3].nnz == 0
    with pytest.raises(ValueError, match="indices"):
        vertex_adjacency(np.array([[0, 1, 4]]), 4)
    with pytest.raises(ValueError, match=r"expected \(m, 3\)"):
        vertex_adjacency(np.array([[0, 1]]), 4)


# ---------------------------------------------------------------------------
# exactness on quadratics
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("perturb", [0.0, 0.2])
def test_quadratic_method_exact_everywhere(perturb):
    points, triangles = rect_mesh(8, 4, perturb=perturb)
    rec = recover_hessian_quadratic(points, triangles, quad(points))
    assert rec.shape == (len(points), 2, 2)
    assert rec.dtype == np.float64
    np.testing.assert_allclose(rec, np.broadcast_to(H_QUAD, rec.shape), rtol=0, atol=1e-8 * 6)


def test_lsq_exact_at_interior_nodes_of_structured_mesh():
    # interior 1-rings of the structured mesh are centrally symmetric, so the
    # one-ring gradient is exact and the Hessian fit reproduces H exactly
    points, triangles = rect_mesh(8, 4)
    rec = recover_hessian_lsq(points, triangles, quad(points))
    inner = boundary_distance(points) > 0
    np.testing.assert_allclose(rec[inner], np.broadcast_to(H_QUAD, rec[inner].shape), atol=6e-8)
    # ... but not at the boundary (one-sided gradient)
    assert np.abs(rec[~inner] - H_QUAD).max() > 1.0


def test_lsq_not_exact_on_perturbed_mesh_but_bounded():
    # on non-symmetric stencils the 1-ring gradient of a quadratic is only
    # O(h) accurate, which pollutes the Hessian by O(perturbation)
    points, triangles = rect_mesh(16, 8, perturb=0.05, seed=1)
    rec = recover_hessian_lsq(points, triangles, quad(points))
    inner = boundary_distance(points) > 0
    err = np.linalg.norm(rec[inner] - H_QUAD, axis=(1, 2))
    assert err.max() > 1e-6
    assert err.max() < 0.15 * np.linalg.norm(H_QUAD)


@pytest.mark.parametrize("method", METHODS)
def test_symmetric_and_finite_on_tiny_meshes(method):
    meshes = [
        (np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.array([[0, 1, 2]])),
        rect_mesh(1, 1),
        rect_mesh(2, 1),
        rect_mesh(3, 2, perturb=0.2),
    ]
    for points, triangles in meshes:
        rec = recover_hessian(points, triangles, quad(points), method=method)
        assert np.all(np.isfinite(rec))
        np.testing.assert_array_equal(rec, np.transpose(rec, (0, 2, 1)))
    # isolated vertex gets a zero Hessian; empty mesh gives an empty result
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]])
    rec = recover_hessian(points, np.array([[0, 1, 2]]), quad(points), method=method)
    assert np.all(np.isfinite(rec))
    np.testing.assert_array_equal(rec[3], 0.0)
    empty = recover_hessian(np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros(0), method)
    assert empty.shape == (0, 2, 2)


def test_quadratic_exact_on_3x3_grid():
    # every 3-ring covers the whole 9-point mesh: unisolvent, hence exact
    points, triangles = rect_mesh(2, 2, lx=1.0, ly=1.0)
    rec = recover_hessian_quadratic(points, triangles, quad(points))
    np.testing.assert_allclose(rec, np.broadcast_to(H_QUAD, rec.shape), atol=1e-8)


# ---------------------------------------------------------------------------
# convergence
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("perturb", [0.0, 0.2])
def test_quadratic_method_converges_at_all_nodes(perturb):
    maxima = [errors("quadratic", ny, perturb)[0].max() for ny in LEVELS]
    for coarse, fine in zip(maxima[:-1], maxima[1:]):
        assert coarse / fine >= 1.6, maxima


def test_lsq_converges_in_interior_and_in_mean():
    max_inner, mean_all = [], []
    for ny in LEVELS:
        err, dist, h = errors("lsq", ny)
        max_inner.append(err[dist >= 2 * h - 1e-12].max())
        mean_all.append(err.mean())
    for coarse, fine in zip(max_inner[:-1], max_inner[1:]):
        assert coarse / fine >= 1.6, max_inner
    for coarse, fine in zip(mean_all[:-1], mean_all[1:]):
        assert fine < coarse, mean_all


def test_lsq_boundary_error_does_not_vanish():
    err, dist, _ = errors("lsq", LEVELS[-1])
    assert err[dist == 0].max() > 1.0


def test_quadratic_beats_lsq_at_boundary():
    ny = LEVELS[-1]
    err_q, dist, _ = errors("quadratic", ny)
    err_l, _, _ = errors("lsq", ny)
    bnd = dist == 0
    assert err_q[bnd].max() < err_l[bnd].max()


# ---------------------------------------------------------------------------
# dispatch and validation
# ---------------------------------------------------------------------------


def test_dispatch_matches_direct_calls():
    points, triangles = rect_mesh(4, 2, perturb=0.2)
    f = smooth(points)
    np.testing.assert_array_equal(
        recover_hessian(points, triangles, f), recover_hessian_quadratic(points, triangles, f)
    )
    np.testing.assert_array_equal(
        recover_hessian(points, triangles, f, method="lsq"),
        recover_hessian_lsq(points, triangles, f),
    )


def test_accepts_lists_and_int32():
    points, triangles = rect_mesh(2, 2)
    ref = recover_hessian(points, triangles, quad(points))
    rec = recover_hessian(points.tolist(), triangles.astype(np.int32), list(quad(points)))
    np.testing.assert_allclose(rec, ref)


@pytest.mark.parametrize("method", METHODS)
def test_validation_errors(method):
    points, triangles = rect_mesh(2, 2)
    n = len(points)
    f = quad(points)
    with pytest.raises(ValueError, match=rf"values has shape \(8,\), expected \({n},\)"):
        recover_hessian(points, triangles, f[:-1], method=method)
    with pytest.raises(ValueError, match=r"values has shape"):
        recover_hessian(points, triangles, f[:, None], method=method)
    with pytest.raises(ValueError, match=r"points has shape \(9, 3\)"):
        recover_hessian(np.zeros((n, 3)), triangles, f, method=method)
    with pytest.raises(ValueError, match=r"triangles has shape \(8, 2\)"):
        recover_hessian(points, triangles[:, :2], f, method=method)
    with pytest.raises(ValueError, match="integer dtype"):
        recover_hessian(points, triangles.astype(float), f, method=method)
    with pytest.raises(ValueError, match="indices"):
        recover_hessian(points, triangles + 1, f, method=method)
    bad = f.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        recover_hessian(points, triangles, bad, method=method)
    bad[3] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        recover_hessian(points, triangles, bad, method=method)
    bad_points = points.copy()
    bad_points[0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        recover_hessian(bad_points, triangles, f, method=method)


def test_unknown_method():
    points, triangles = rect_mesh(2, 2)
    with pytest.raises(ValueError, match="unknown Hessian recovery method 'zz'"):
        recover_hessian(points, triangles, quad(points), method="zz")
    with pytest.raises(ValueError, match="unknown Hessian recovery method"):
        recover_hessian(points, triangles, quad(points), method=None)
