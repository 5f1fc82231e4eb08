"""Edge lengths in the mean of the end metrics, the split point that halves them, and the
final size splits (RemeshOptions.max_size) of the one-call remesher."""

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.generators import grid
from anisoadapt.mesh import Mesh
from anisoadapt.metric import linf_metric, pack, unpack
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh
from helpers import assert_valid_rectangle

# The second function of benchmarks/scale.py: a curved tanh layer whose |H| vanishes on its
# centre line (and, at x = 0, everywhere on it), so the metric jumps across a unit edge.
FRONT = "tanh(20*(y - 1.25 - 0.4*sin(1.5*x)))"
DOMAIN = (0.0, 6.5, 0.0, 2.5)


def mean_metric_lengths(mesh: Mesh) -> np.ndarray:
    """Each edge's length in the mean of its end metrics (the core's edge length)."""
    m = unpack(mesh.point_data["metric"])
    e = mesh.edges
    v = mesh.points[e[:, 1]] - mesh.points[e[:, 0]]
    return np.sqrt(np.einsum("ni,nij,nj->n", v, 0.5 * (m[e[:, 0]] + m[e[:, 1]]), v))


def sizes(mesh: Mesh) -> np.ndarray:
    """3 rho^2 of every triangle from its three mean-metric side lengths (rho: radius of the
    smallest enclosing disc), computed independently of the core's code."""
    m = unpack(mesh.point_data["metric"])
    t = mesh.triangles
    sq = []
    for a, b in ((1, 2), (2, 0), (0, 1)):
        v = mesh.points[t[:, b]] - mesh.points[t[:, a]]
        sq.append(np.einsum("ni,nij,nj->n", v, 0.5 * (m[t[:, a]] + m[t[:, b]]), v))
    a, b, c = sq
    longest = np.maximum(a, np.maximum(b, c))
    area16 = 2 * (a * b + b * c + c * a) - (a * a + b * b + c * c)
    obtuse = (2 * longest >= a + b + c) | (area16 <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(obtuse, 0.75 * longest, 3 * a * b * c / area16)


@pytest.fixture(scope="module")
def front_call():
    f = Expression(FRONT)
    start = grid(*DOMAIN, 320, 128)
    metric = linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 100_000, gradation=1.6,
                         sign_aware=False)
    xs = np.linspace(0, 6.5, 2001)[:-1] + 6.5 / 4000
    ys = np.linspace(0, 2.5, 801)[:-1] + 2.5 / 1600
    X, Y = np.meshgrid(xs, ys)
    h = f.hessian(X.ravel(), Y.ravel())
    integral = np.sqrt(np.abs(h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] ** 2)).mean() * 6.5 * 2.5
    return f, start, metric, integral


def figure(f, mesh, integral):
    err, _ = interpolation_error(mesh.points, mesh.triangles, f, order=16)
    return figure_of_merit(err, mesh.n_triangles, integral)


def test_front_edges_are_short_in_the_mean_metric(front_call):
    # With the geometric formula (la - lb) / ln(la / lb) the edges from the sides x = 0 and
    # x = 6.5 into the front keep mean-metric lengths up to 1.65 (one end on the centre
    # line, where |H| vanishes: la 0.1-0.8 against lb 2.1). Before gradation graded the
    # fine direction of anisotropic metrics, 16 edges were above 1.5 (up to 1.76), r 2.47;
    # now 5, r 2.07. The mean formula left 1 edge of 165k above 1.5 (1.67: the loop
    # stalled, a few edges cycling between split and collapse by the side x = 0), r 2.05;
    # since the loop keeps large meshes in space order (Mesh::reorder: other visiting
    # orders) 2 (up to 1.57), r 1.98, and the geometric formula about as many, r 1.96:
    # here the two formulas' results differ by what the visiting order moves them.
    # parts=1: the serial loop's edges (a partitioned remesh, tests/test_parallel.py, leaves
    # one edge of 1.71 here)
    f, start, metric, integral = front_call
    out, st = remesh(start, metric, RemeshOptions(max_size=0.0, parts=1))
    assert_valid_rectangle(out, *DOMAIN)
    assert st["size_splits"] == 0
    lengths = mean_metric_lengths(out)
    assert (lengths > 1.5).sum() <= 2 and lengths.max() <= 1.7, lengths.max()
    assert st["max_length"] == pytest.approx(lengths.max(), rel=1e-6)
    assert figure(f, out, integral) <= 2.05  # measured 1.98
    # the geometric formula (adapt's): its edges in the mean metric, and r
    old, _ = remesh(start, metric, RemeshOptions(max_size=0.0, edge_length="geometric", parts=1))
    assert mean_metric_lengths(old).max() <= 1.7  # measured 1.59
    assert figure(f, old, integral) <= 2.05  # measured 1.96


def test_size_splits_bound_the_triangles(front_call):
    f, start, metric, integral = front_call
    # parts=1: one loop, so that its counts compare exactly
    plain, st0 = remesh(start, metric, RemeshOptions(max_size=0.0, parts=1))
    out, st = remesh(start, metric, RemeshOptions(parts=1))  # default max_size 1.5
    assert_valid_rectangle(out, *DOMAIN)
    # the loop is the same; the size splits come after it, one vertex each
    assert st["splits"] == st0["splits"] and st["collapses"] == st0["collapses"]
    assert out.n_points == plain.n_points + st["size_splits"]
    assert 0.001 * plain.n_triangles < st["size_splits"] < 0.05 * plain.n_triangles  # measured 332
    assert (sizes(plain) > 1.5).sum() > st["size_splits"] / 2
    assert (sizes(out) > 1.5).sum() <= 0.001 * (sizes(plain) > 1.5).sum() + 2
    assert mean_metric_lengths(out).max() <= np.sqrt(2) * 1.01  # measured 1.414
    r0, r = figure(f, plain, integral), figure(f, out, integral)
    assert r <= 1.95 and r <= 0.97 * r0  # measured 1.89 against 1.97 (2.06 before the loop's reorder)


@pytest.mark.parametrize("how", ["mean", "geometric"])
@pytest.mark.parametrize("la, lb", [(1.6, 1.6), (1.2, 2.5), (2.5, 1.2), (0.9, 2.6), (0.1, 2.1), (2.1, 0.1), (1e-4, 2.2)])
def test_split_point_halves_the_length(la, lb, how):
    # A flat two-triangle mesh whose one long edge, (0,0)-(1,0), measures la and lb in its
    # end metrics: one split cuts it where the halves measure the same by the formula in
    # use, the new vertex's metric being the linear interpolation of the ends'.
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.1], [0.5, -0.1]])
    tri = np.array([[0, 1, 2], [1, 0, 3]])
    m = np.tile([[1.0, 0.0, 1.0]], (4, 1))
    m[0, 0], m[1, 0] = la**2, lb**2
    opts = RemeshOptions(should_collapse=False, should_swap=False, should_smooth=False, max_iterations=1,
                         max_size=0.0, edge_length=how)
    out, st = remesh(Mesh(p, tri), m, opts)
    if how == "geometric" and min(la, lb) < 0.5:  # 0.66 and 0.22 by that formula: not split
        assert st["splits"] == 0 and out.n_points == 4
        return
    assert st["splits"] == 1 and out.n_points == 5
    new = np.flatnonzero((out.points[:, 1] == 0.0) & (out.points[:, 0] > 0) & (out.points[:, 0] < 1))
    assert len(new) == 1
    s = out.points[new[0], 0]
    q = out.point_data["metric"][new[0], 0]
    assert q == pytest.approx((1 - s) * la**2 + s * lb**2, rel=1e-12)
    a, mid, b = la, np.sqrt(q), lb
    if how == "mean":
        first, second = s * np.sqrt(0.5 * (a * a + mid * mid)), (1 - s) * np.sqrt(0.5 * (mid * mid + b * b))
        assert first == pytest.approx(second, rel=1e-9)
    else:  # the point where the unit length, varying geometrically, is half-way
        r = b / a
        assert s == pytest.approx(0.5 if la == lb else np.log(0.5 * (1 + r)) / np.log(r), rel=1e-12)
    if la == lb:
        assert s == 0.5


def test_constant_metric_sizes_after_remesh():
    # A constant anisotropic metric on the unit square: the loop alone leaves sizes up to
    # 1.31 (1410 of 5090 triangles above 1.2). With max_size 1.2 none is left above it
    # (the halves of a split triangle are far below); with 1.5 there is nothing to split.
    mesh = grid(0.0, 1.0, 0.0, 1.0, 8, 8)
    m = np.tile(pack(np.diag([1 / 0.01**2, 1 / 0.05**2])[None])[0], (mesh.n_points, 1))
    plain, _ = remesh(mesh, m, RemeshOptions(max_size=0.0))
    assert (sizes(plain) > 1.2).sum() > 0.1 * plain.n_triangles
    out, st = remesh(mesh, m, RemeshOptions(max_size=1.2))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["size_splits"] > 0 and out.n_points == plain.n_points + st["size_splits"]
    assert sizes(out).max() <= 1.2 * (1 + 1e-9)
    same, st = remesh(mesh, m, RemeshOptions(max_size=1.5))
    assert st["size_splits"] == 0 and np.array_equal(same.points, plain.points)


def test_max_size_is_validated():
    with pytest.raises(ValueError, match="max_size"):
        RemeshOptions(max_size=-1.0)
    with pytest.raises(ValueError, match="max_size"):
        RemeshOptions(max_size=float("nan"))
    with pytest.raises(ValueError, match="edge_length"):
        RemeshOptions(edge_length="harmonic")
    core = RemeshOptions().to_core()
    core.max_size = -1.0
    mesh = grid(0.0, 1.0, 0.0, 1.0, 2, 2)
    with pytest.raises(ValueError, match="max_size"):
        _core.remesh(mesh.points, mesh.triangles, np.tile([[4.0, 0.0, 4.0]], (mesh.n_points, 1)), core)


def test_adapt_remeshes_with_the_geometric_length_and_no_size_splits():
    from anisoadapt.adapt import ADAPT_REMESH_OPTIONS

    assert ADAPT_REMESH_OPTIONS.edge_length == "geometric" and ADAPT_REMESH_OPTIONS.max_size == 0.0
    assert ADAPT_REMESH_OPTIONS.to_core().edge_length == _core.EdgeLength.geometric
    assert RemeshOptions().to_core().edge_length == _core.EdgeLength.mean
