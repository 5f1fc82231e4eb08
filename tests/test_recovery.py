"""Tests for anisoadapt.recovery (Hessian recovery from nodal values)."""

import numpy as np
import pytest
import scipy.sparse as sp
from anisoadapt import _core
from anisoadapt import recovery as rec_module
from anisoadapt.recovery import (
    METHODS,
    recover_hessian,
    recover_hessian_lsq,
    recover_hessian_quadratic,
    vertex_adjacency,
)
from scipy.spatial import Delaunay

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


# ---------------------------------------------------------------------------
# the C++ core against the numpy reference
# ---------------------------------------------------------------------------


def delaunay_mesh(n, seed, lx=2.0, ly=1.0):
    """Delaunay mesh of n random points in [0, lx] x [0, ly] plus the 4 corners (CCW)."""
    rng = np.random.default_rng(seed)
    points = np.vstack([[[0, 0], [lx, 0], [lx, ly], [0, ly]], rng.random((n, 2)) * [lx, ly]])
    triangles = Delaunay(points).simplices.astype(np.int64)
    e1 = points[triangles[:, 1]] - points[triangles[:, 0]]
    e2 = points[triangles[:, 2]] - points[triangles[:, 0]]
    cw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    triangles[cw] = triangles[cw][:, [0, 2, 1]]
    return points, triangles


def strip_mesh(nx, delta, seed):
    """One row of cells of [0, 2] x [0, 1], vertices moved by up to delta in y.

    With delta = 0 every vertex lies on the conic y (y - 1) = 0, so every stencil is
    rank-deficient; small delta makes its systems nearly so.
    """
    points, triangles = rect_mesh(nx, 1)
    points = points + np.column_stack([np.zeros(len(points)),
                                       np.random.default_rng(seed).uniform(-delta, delta, len(points))])
    return points, triangles


def stencil_conditioning(points, triangles, ring):
    """Per vertex: lambda_min / lambda_max and lambda_min / trace of its normal matrix,
    and its number of stencil points at nonzero distance (numpy reference's internals)."""
    n = len(points)
    adj = vertex_adjacency(triangles, n)
    h = rec_module._local_length(points, adj)
    nodes = np.arange(n)
    rows, cols = rec_module._ring_pairs(adj, nodes, ring)
    dx, df = rec_module._scaled_offsets(points, points[:, 0], h, nodes, rows, cols)
    d2 = np.einsum("ij,ij->i", dx, dx)
    design = np.column_stack((dx, rec_module._quadratic_design(dx)))
    mat, _ = rec_module._normal_equations(rows, design, 1.0 / (1.0 + d2), df, n)
    lam = np.linalg.eigvalsh(mat)
    trace = np.trace(mat, axis1=1, axis2=2)
    return lam[:, 0] / lam[:, -1], lam[:, 0] / trace, np.bincount(rows[d2 > 0], minlength=n)


def assert_matches_reference(points, triangles, values, rtol):
    ref = rec_module._recover_hessian_quadratic_numpy(points, triangles, values)
    out = _core.recover_hessian_quadratic(points, triangles, values)
    assert out.shape == ref.shape == (len(points), 2, 2)
    assert out.dtype == np.float64
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out, np.transpose(out, (0, 2, 1)))
    np.testing.assert_allclose(out, ref, rtol=0, atol=rtol * np.abs(ref).max())
    return out


MESHES = {
    "delaunay": lambda: delaunay_mesh(400, seed=1),
    "delaunay-coarse": lambda: delaunay_mesh(30, seed=2),
    "structured": lambda: rect_mesh(16, 8),
    "perturbed": lambda: rect_mesh(16, 8, perturb=0.2, seed=3),
    "3x3-grid": lambda: rect_mesh(2, 2, lx=1.0, ly=1.0),
}


@pytest.mark.parametrize("mesh", list(MESHES))
@pytest.mark.parametrize("field", ["smooth", "quad", "random"])
def test_core_matches_numpy_reference(mesh, field):
    points, triangles = MESHES[mesh]()
    values = {"smooth": smooth, "quad": quad,
              "random": lambda p: np.random.default_rng(4).standard_normal(len(p))}[field](points)
    assert_matches_reference(points, triangles, values, rtol=1e-9)


def test_core_matches_reference_where_3_ring_is_needed():
    # corners of a structured mesh have fewer than 8 points in their 2-ring, and so do
    # several vertices of a coarse Delaunay mesh; the whole result must still agree
    for points, triangles in (rect_mesh(6, 3), delaunay_mesh(4, seed=5)):
        _, _, count = stencil_conditioning(points, triangles, ring=2)
        assert np.any(count < 8)
        out = assert_matches_reference(points, triangles, smooth(points), rtol=1e-9)
        assert_matches_reference(points, triangles, quad(points), rtol=1e-9)
        np.testing.assert_allclose(
            recover_hessian_quadratic(points, triangles, quad(points)),
            np.broadcast_to(H_QUAD, out.shape), rtol=0, atol=1e-8 * 6)


@pytest.mark.parametrize(("delta", "seed"), [(1.5e-4, 0), (2e-4, 0), (2e-4, 4), (3e-4, 2)])
def test_core_matches_reference_near_the_conditioning_threshold(delta, seed):
    # nearly rank-deficient strips: some 2-ring and 3-ring systems are ill-conditioned
    # (lambda_min <= 1e-8 lambda_max), and some lie just above that threshold but below
    # 1e-8 trace, where one Cholesky factorisation cannot decide and the core computes the
    # eigenvalues (Jacobi). A flag that differed from numpy's eigvalsh would change that
    # vertex's result completely; the rest differs by rounding amplified by condition
    # numbers up to 1e10 (regularised systems), hence the tolerance.
    points, triangles = strip_mesh(20, delta, seed)
    in_band = 0
    for ring in (2, 3):
        ratio, to_trace, _ = stencil_conditioning(points, triangles, ring)
        assert np.all(np.abs(ratio / 1e-8 - 1) > 1e-3), "a system sits on the threshold"
        assert np.any(ratio <= 1e-8)
        in_band += np.count_nonzero((ratio > 1e-8) & (to_trace <= 1e-8))
    assert in_band > 0
    assert_matches_reference(points, triangles, smooth(points), rtol=1e-5)


@pytest.mark.parametrize(
    "mesh",
    [
        (np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), np.array([[0, 1, 2], [0, 2, 3]])),
        (np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.array([[0, 1, 2]])),
        strip_mesh(10, 0.0, 0),
    ],
    ids=["2-triangles", "1-triangle", "strip"],
)
def test_core_matches_reference_when_rank_deficient(mesh):
    # every system is still rank-deficient on the 3-ring and is regularised by
    # 1e-10 lambda_max: rounding (1e-16) in its null space is amplified 1e10 times, in
    # either implementation, so they agree to about 1e-6 only
    points, triangles = mesh
    ratio, _, _ = stencil_conditioning(points, triangles, ring=3)
    assert np.all(ratio <= 1e-8)
    for values in (quad(points), smooth(points)):
        assert_matches_reference(points, triangles, values, rtol=1e-5)


def test_core_exact_for_quadratics_on_unstructured_mesh():
    points, triangles = delaunay_mesh(300, seed=6)
    out = _core.recover_hessian_quadratic(points, triangles, quad(points))
    np.testing.assert_allclose(out, np.broadcast_to(H_QUAD, out.shape), rtol=0, atol=1e-8 * 6)


def test_core_isolated_vertices_duplicates_and_empty():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]])
    # a repeated and a degenerate triangle change nothing; vertex 3 is isolated
    triangles = np.array([[0, 1, 2], [0, 1, 2], [1, 1, 2]])
    values = quad(points)
    out = _core.recover_hessian_quadratic(points, triangles, values)
    np.testing.assert_array_equal(out[3], 0.0)
    np.testing.assert_allclose(out, rec_module._recover_hessian_quadratic_numpy(points, triangles, values),
                               rtol=0, atol=1e-5 * np.abs(out).max())
    assert np.all(_core.recover_hessian_quadratic(points, np.zeros((0, 3), np.int64), values) == 0.0)
    empty = _core.recover_hessian_quadratic(np.zeros((0, 2)), np.zeros((0, 3), np.int64), np.zeros(0))
    assert empty.shape == (0, 2, 2)


def test_core_validation_errors():
    points, triangles = rect_mesh(2, 2)
    f = quad(points)
    call = _core.recover_hessian_quadratic
    with pytest.raises(ValueError, match=r"points has shape \(9, 3\)"):
        call(np.zeros((9, 3)), triangles, f)
    with pytest.raises(ValueError, match=r"points has shape \(18,\)"):
        call(points.ravel(), triangles, f)
    with pytest.raises(ValueError, match=r"triangles has shape \(8, 2\)"):
        call(points, triangles[:, :2], f)
    with pytest.raises(ValueError, match=r"values has shape \(8,\), expected \(9,\)"):
        call(points, triangles, f[:-1])
    with pytest.raises(ValueError, match=r"values has shape \(9, 1\), expected \(9,\)"):
        call(points, triangles, f[:, None])
    with pytest.raises(ValueError, match="triangles must be an integer array"):
        call(points, triangles.astype(float), f)
    with pytest.raises(ValueError, match="values must be a real array"):
        call(points, triangles, f.astype(complex))
    for bad_index in (9, -1):
        bad = triangles.copy()
        bad[5, 1] = bad_index
        with pytest.raises(ValueError, match=rf"triangles\[5\] contains vertex index {bad_index}, "
                                             r"expected indices in \[0, 8\]"):
            call(points, bad, f)
    for bad_value in (np.nan, np.inf):
        bad = f.copy()
        bad[4] = bad_value
        with pytest.raises(ValueError, match="values contains non-finite .* at vertex 4"):
            call(points, triangles, bad)
        bad_points = points.copy()
        bad_points[7, 1] = bad_value
        with pytest.raises(ValueError, match="points contains non-finite .* at vertex 7"):
            call(bad_points, triangles, f)
    # non-contiguous and int32 / float32 inputs are converted
    np.testing.assert_array_equal(
        call(np.asfortranarray(points), triangles.astype(np.int32), f),
        call(points, triangles, f))


def test_quadratic_recovery_is_the_same_on_threads():
    """The fits are spread over threads by vertex ranges (from 20,000 vertices a thread):
    bit-identical to one thread."""
    from anisoadapt.generators import grid
    from anisoadapt.recovery import recover_hessian

    mesh = grid(0.0, 1.0, 0.0, 1.0, 220, 220)  # 48,841 vertices: 2 threads
    x, y = mesh.points[:, 0], mesh.points[:, 1]
    values = np.sin(3 * x) * np.cos(2 * y) + x * y**2
    one = recover_hessian(mesh.points, mesh.triangles, values, threads=1)
    for threads in (2, 0):
        assert np.array_equal(recover_hessian(mesh.points, mesh.triangles, values, threads=threads), one)
    with pytest.raises(ValueError, match="threads"):
        recover_hessian(mesh.points, mesh.triangles, values, threads=-1)
