"""The C++ pass loop of polishing (_core.Polisher): same results as the numpy loop it
replaced, the invariants (valid mesh, angle floor, inactive vertices and corners fixed,
boundary vertices on their segment), the propose/accept protocol and input validation."""

import re

import numpy as np
import pytest
import scipy.sparse as sp
from anisoadapt import _core
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import grid
from anisoadapt.mesh import Mesh
from anisoadapt.options import PolishOptions
from anisoadapt.polish import _step_shape, error_estimator, polish

F = Expression(F2)


@pytest.fixture(scope="module")
def f2_mesh():
    """A 2000-triangle adapted mesh of the paper's f2 (with its metric), unpolished."""
    return adapt(F, domain=PAPER_DOMAIN, elements=2000, iterations=8, polish_options=None).mesh


def reference_polish(mesh, f, opts, seed=0):
    """The numpy pass loop that _core.Polisher replaced (ties between equal triangle
    errors broken by index, as Polisher does); returns (points, moves, passes)."""
    points, tris, n = mesh.points.copy(), mesh.triangles, mesh.n_points
    kind, direction = _core.boundary_info(points, tris)
    fv = np.array(f(points[:, 0], points[:, 1]), dtype=np.float64)
    nodes, b = error_estimator(opts.order, opts.fit_order)
    lt = np.ascontiguousarray(nodes.T)
    _, err = interpolation_error(points, tris, f, order=opts.order, vertex_values=fv)
    cols = np.repeat(np.arange(len(tris)), 3)
    ones = np.ones(3 * len(tris), dtype=np.int8)
    inc = sp.csr_matrix((ones, (tris.ravel(), cols)), shape=(n, len(tris)))
    shape = _step_shape(mesh)
    step = np.full(n, 0.15)
    rng = np.random.default_rng(seed)
    d, moves, passes = opts.directions, 0, 0
    top = max(10, len(tris) // 100)
    best, best_it = np.inf, 0
    for it in range(opts.iterations):
        progress = float(np.partition(err, len(err) - min(top, len(err)))[-top:].mean())
        if progress < best * (1.0 - 1e-4):
            best, best_it = progress, it
        elif it - best_it >= opts.patience:
            break
        passes = it + 1
        in_tail = int(np.count_nonzero(err >= opts.tail * err.max()))
        k = max(1, min(int(opts.fraction * len(tris)), in_tail))
        worst = np.lexsort((np.arange(len(err)), -err))[:k]
        order = tris[worst].ravel()
        _, first = np.unique(order, return_index=True)
        order = order[np.sort(first)]
        order = order[(kind[order] != 2) & (step[order] > 1e-4)]
        if order.size == 0:
            break
        verts = _core.independent_vertices(n, tris, kind, order)
        theta = 2.0 * np.pi * (np.arange(d) + rng.random()) / d
        dv = np.einsum("vij,dj->vdi", shape[verts], np.column_stack([np.cos(theta), np.sin(theta)]))
        slide = kind[verts] == 1
        if slide.any():
            u = direction[verts[slide]]
            s = shape[verts[slide]]
            m = np.linalg.inv(s @ np.swapaxes(s, 1, 2))
            unit = 1.0 / np.sqrt(np.einsum("vi,vij,vj->v", u, m, u))
            j = np.arange(d)
            sign = np.where(j % 2 == 0, 1.0, -1.0) * (j // 2 + 1) / ((d + 1) // 2)
            dv[slide] = (u * unit[:, None])[:, None, :] * sign[:, None]
        scale = np.array([1.0, 0.5])[None, :, None, None] * step[verts][:, None, None, None]
        disp = dv[:, None, :, :] * scale
        cand = (points[verts][:, None, None, :] + disp).reshape(len(verts), -1, 2)
        cv, cp = np.repeat(verts, cand.shape[1]), cand.reshape(-1, 2)
        ok = _core.check_moves(points, tris, cv, cp, opts.min_angle)
        ok &= (cp != points[cv]).any(axis=1)  # Polisher skips candidates that do not move
        cv, cp = cv[ok], cp[ok]
        improved = np.zeros(len(verts), dtype=bool)
        if cv.size:
            counts = np.diff(inc.indptr)[cv]
            pair_cand = np.repeat(np.arange(len(cv)), counts)
            offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
            pair_tri = inc.indices[np.repeat(inc.indptr[cv], counts) + offsets]
            coords, vals = points[tris[pair_tri]], fv[tris[pair_tri]]
            moving = tris[pair_tri] == cv[pair_cand][:, None]
            fp = np.asarray(f(cp[:, 0], cp[:, 1]), dtype=np.float64)
            coords[moving], vals[moving] = cp[pair_cand], fp[pair_cand]
            e = np.asarray(f(coords[:, :, 0] @ lt, coords[:, :, 1] @ lt)) - vals @ lt
            pair_err = np.abs(e @ b.T).max(axis=1)
            ball = np.full(len(cv), -np.inf)
            np.maximum.at(ball, pair_cand, pair_err)
            current = np.zeros(n)
            np.maximum.at(current, tris.ravel(), np.repeat(err, 3))
            order_c = np.lexsort((ball, cv))
            first_c = order_c[np.r_[True, cv[order_c][1:] != cv[order_c][:-1]]]
            chosen = first_c[ball[first_c] < current[cv[first_c]] * (1.0 - 1e-6)]
            if chosen.size:
                points[cv[chosen]], fv[cv[chosen]] = cp[chosen], fp[chosen]
                sel = np.isin(pair_cand, chosen)
                err[pair_tri[sel]] = pair_err[sel]
                moves += len(chosen)
                improved = np.isin(verts, cv[chosen])
        step[verts[improved]] *= 1.5
        step[verts[~improved]] *= 0.5
    return points, moves, passes


def make_polisher(mesh, f=F, opts=None, active=None):
    opts = opts or PolishOptions()
    fv = f(mesh.points[:, 0], mesh.points[:, 1])
    nodes, fit = error_estimator(opts.order, opts.fit_order)
    _, err = interpolation_error(mesh.points, mesh.triangles, f, order=opts.order, vertex_values=fv)
    return _core.Polisher(mesh.points, mesh.triangles, fv, err, _step_shape(mesh), nodes, fit,
                          active, min_angle=opts.min_angle, fraction=opts.fraction,
                          tail=opts.tail, directions=opts.directions, iterations=opts.iterations,
                          patience=opts.patience)


def test_first_passes_match_the_numpy_loop(f2_mesh):
    # Same candidates, same f values, same choices: the same points (the estimator's
    # sums run in another order, so later passes may part on near-ties).
    opts = PolishOptions(iterations=8, restarts=0)  # the reference loop has no restarts
    ref, ref_moves, ref_passes = reference_polish(f2_mesh, F, opts, seed=3)
    out, rep = polish(f2_mesh, F, opts, seed=3)
    assert rep.moves == ref_moves > 0 and rep.iterations == ref_passes == 8
    np.testing.assert_allclose(out.points, ref, rtol=0, atol=1e-12)


def test_polish_as_good_as_the_numpy_loop(f2_mesh):
    opts = PolishOptions(iterations=60, restarts=0)  # one round, as the reference loop
    ref, _, _ = reference_polish(f2_mesh, F, opts)
    ref_err, _ = interpolation_error(ref, f2_mesh.triangles, F, order=opts.order)
    _out, rep = polish(f2_mesh, F, opts)
    assert rep.error_after <= rep.error_before and rep.moves > 0
    assert abs(rep.error_after / ref_err - 1.0) <= 0.05
    # Restarting the steps once a round has stalled goes further (measured here: 11% lower).
    _out, again = polish(f2_mesh, F, PolishOptions(iterations=60))
    assert again.error_after <= 0.97 * rep.error_after and again.moves > rep.moves
    assert _core.check_mesh(_out.points, _out.triangles) == []


def test_polished_mesh_valid_and_above_the_angle_floor(f2_mesh):
    opts = PolishOptions(iterations=80, min_angle=12.0)
    out, rep = polish(f2_mesh, F, opts)
    assert _core.check_mesh(out.points, out.triangles) == []
    np.testing.assert_array_equal(out.triangles, f2_mesh.triangles)
    assert out.min_angles.min() >= min(12.0, f2_mesh.min_angles.min()) - 1e-9
    assert rep.moves > 0 and rep.error_after < rep.error_before
    after, _ = interpolation_error(out.points, out.triangles, F, order=opts.order)
    assert after == pytest.approx(rep.error_after, rel=1e-12)


def test_inactive_vertices_and_corners_never_move(f2_mesh):
    rng = np.random.default_rng(0)
    active = rng.random(f2_mesh.n_points) < 0.5
    kind, _ = _core.boundary_info(f2_mesh.points, f2_mesh.triangles)
    p = make_polisher(f2_mesh, opts=PolishOptions(iterations=40), active=active)
    while True:
        x, y = p.propose(rng.random())
        if x.size == 0:
            break
        cv = p.candidate_vertices
        assert active[cv].all() and (kind[cv] != 2).all()
        p.accept(F(x, y))
    moved = (p.points != f2_mesh.points).any(axis=1)
    assert moved.any() and not moved[~active].any() and not moved[kind == 2].any()


def test_boundary_vertices_slide_along_their_segment():
    # A slanted rectangle, so that the segments are not axis-aligned.
    c, s = np.cos(0.5), np.sin(0.5)
    base = grid(0.0, 2.0, 0.0, 1.0, 24, 12)
    rot = np.array([[c, -s], [s, c]])
    mesh = Mesh(base.points @ rot.T, base.triangles)

    def f(x, y):  # f2-like bumps in the rectangle's own frame, steep towards its sides
        u, v = c * x + s * y, -s * x + c * y
        return (np.exp(-8 * ((u - 1.9) ** 2 + (v - 0.5) ** 2))
                + np.exp(-8 * ((u - 1.0) ** 2 + (v - 0.05) ** 2)))

    kind, _ = _core.boundary_info(mesh.points, mesh.triangles)
    out, _rep = polish(mesh, f, PolishOptions(iterations=40, tail=0.3))
    frame = out.points @ rot  # back to the rectangle's frame
    orig = base.points
    moved = (out.points != mesh.points).any(axis=1)
    side = kind == 1
    assert moved[side].sum() >= 3 and not moved[kind == 2].any()
    for axis, value in [(0, 0.0), (0, 2.0), (1, 0.0), (1, 1.0)]:
        on = side & np.isclose(orig[:, axis], value)
        np.testing.assert_allclose(frame[on, axis], value, atol=1e-12)
        along = frame[on, 1 - axis]  # inside the side
        assert (along > 0.0).all() and (along < (2.0, 1.0)[1 - axis]).all()
    assert _core.check_mesh(out.points, out.triangles) == []


def test_deterministic_per_seed(f2_mesh):
    opts = PolishOptions(iterations=15)
    a, _ = polish(f2_mesh, F, opts, seed=5)
    b, _ = polish(f2_mesh, F, opts, seed=5)
    c, _ = polish(f2_mesh, F, opts, seed=6)
    np.testing.assert_array_equal(a.points, b.points)
    assert (a.points != c.points).any()


def test_direct_sampling_without_a_fit(f2_mesh):
    opts = PolishOptions(iterations=10, order=6, fit_order=0)
    _out, rep = polish(f2_mesh, F, opts)
    assert rep.moves > 0 and rep.error_after <= rep.error_before


def test_stop_reasons(f2_mesh):
    p = make_polisher(f2_mesh, opts=PolishOptions(iterations=0))
    x, y = p.propose(0.5)
    assert x.size == y.size == 0 and p.passes == 0 and p.stop_reason == "iterations"
    assert p.propose(0.5)[0].size == 0  # and stays over
    # A linear f: no error to lower; steps shrink until the vertices stop or patience ends.
    lin = lambda x, y: 2.0 * x - y  # noqa: E731
    p = make_polisher(f2_mesh, f=lin)
    while (q := p.propose(0.25))[0].size:
        p.accept(lin(*q))
    assert p.stop_reason in ("patience", "steps below the floor") and 1 <= p.passes < 200


def test_proposal_layout(f2_mesh):
    p = make_polisher(f2_mesh)
    x, y = p.propose(0.0)
    cv = p.candidate_vertices
    assert p.pending and 0 < cv.size < x.size and x.dtype == np.float64
    # the first entries are the candidate positions, near (within a step of) their vertex
    h = np.linalg.norm(_step_shape(f2_mesh)[cv], ord=2, axis=(1, 2)) * 0.15
    dist = np.hypot(x[: cv.size] - f2_mesh.points[cv, 0], y[: cv.size] - f2_mesh.points[cv, 1])
    assert (dist > 0).all() and (dist <= h * (1 + 1e-12)).all()
    # every point lies in the domain (nodes of ball triangles)
    x0, x1, y0, y1 = PAPER_DOMAIN
    assert (x >= x0 - 1e-12).all() and (x <= x1 + 1e-12).all()
    assert (y >= y0 - 1e-12).all() and (y <= y1 + 1e-12).all()
    assert p.accept(F(x, y)) >= 0 and not p.pending


def test_protocol_errors(f2_mesh):
    p = make_polisher(f2_mesh)
    with pytest.raises(ValueError, match="without a pending proposal"):
        p.accept(np.zeros(3))
    with pytest.raises(ValueError, match="theta_offset must be finite"):
        p.propose(np.nan)
    x, y = p.propose(0.1)
    with pytest.raises(ValueError, match="called again before accept"):
        p.propose(0.2)
    shapes = rf"values has shape \({x.size - 1},\), expected \({x.size},\)"
    with pytest.raises(ValueError, match=shapes):
        p.accept(F(x, y)[:-1])
    with pytest.raises(ValueError, match="values has shape"):
        p.accept(F(x, y)[None, :])
    bad = F(x, y)
    bad[7] = np.nan
    with pytest.raises(ValueError, match="values has a non-finite entry at flat index 7"):
        p.accept(bad)
    with pytest.raises(ValueError, match="values must be a real array"):
        p.accept(np.array(["a"] * x.size))
    assert p.pending and p.accept(F(x, y)) >= 0  # still pending after the refusals


def _args(mesh):
    opts = PolishOptions()
    fv = F(mesh.points[:, 0], mesh.points[:, 1])
    nodes, fit = error_estimator(opts.order, opts.fit_order)
    _, err = interpolation_error(mesh.points, mesh.triangles, F, order=opts.order, vertex_values=fv)
    return dict(points=mesh.points, triangles=mesh.triangles, vertex_values=fv, errors=err,
                shapes=_step_shape(mesh), nodes=nodes, fit=fit)


def _with(mesh, **change):
    args = _args(mesh)
    for key, value in change.items():
        args[key] = value(args.get(key)) if callable(value) else value
    return args


def _set(a, index, value):
    a = np.array(a, dtype=np.result_type(a, type(value)))
    a[index] = value
    return a


BAD = [
    (dict(points=lambda p: p[:, :1]), r"points has shape \(\d+, 1\), expected \(N, 2\)"),
    (dict(points=lambda p: _set(p, (3, 0), np.inf)), "point 3 is not finite"),
    (dict(triangles=lambda t: t.astype(float)), "triangles must be an integer array"),
    (dict(triangles=lambda t: _set(t, (2, 1), 10**6)),
     "triangle 2 has vertex index 1000000 out of range"),
    (dict(triangles=lambda t: _set(t, (2, 1), -1)), "triangle 2 has vertex index -1 out of range"),
    (dict(triangles=lambda t: t[:, :2]), r"triangles has shape \(\d+, 2\), expected \(M, 3\)"),
    (dict(vertex_values=lambda v: v[:-1]), r"vertex_values has shape \(\d+,\), expected \(\d+,\)"),
    (dict(vertex_values=lambda v: _set(v, 5, np.nan)),
     "vertex_values has a non-finite entry at flat index 5"),
    (dict(errors=lambda e: e[:-1]), r"errors has shape"),
    (dict(errors=lambda e: _set(e, 4, -1.0)), "errors of triangle 4 is -1"),
    (dict(errors=lambda e: _set(e, 4, np.inf)), "errors of triangle 4 is inf"),
    (dict(shapes=lambda s: s[:, 0]), r"shapes has shape \(\d+, 2\), expected \(\d+, 2, 2\)"),
    (dict(shapes=lambda s: _set(s, (1, 0, 1), np.nan)),
     "shapes has a non-finite entry at flat index 5"),
    (dict(nodes=lambda n: n[:, :2]), r"nodes has shape \(12, 2\), expected \(N, 3\)"),
    (dict(nodes=lambda n: _set(n, (0, 0), np.nan)), "estimator node 0 is not finite"),
    (dict(fit=lambda b: b[:, :5]), r"fit has shape \(\d+, 5\), expected \(N, 12\)"),
    (dict(fit=lambda b: _set(b, (0, 0), np.inf)), "the estimator matrix has a non-finite entry"),
    (dict(active=np.ones(3, dtype=bool)), r"active has shape \(3,\), expected"),
    (dict(active=np.full(5, 1.5)), "active must be a boolean array"),
    (dict(min_angle=60.0), r"min_angle must be in \[0, 60\) degrees"),
    (dict(fraction=0.0), r"fraction must be in \(0, 1\]"),
    (dict(tail=1.0), r"tail must be in \[0, 1\)"),
    (dict(directions=1), r"directions must be in \[2, 1024\]"),
    (dict(iterations=-1), "iterations must be >= 0"),
    (dict(patience=0), "patience must be >= 1"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_bad_input_raises(f2_mesh, change, message):
    args = _with(f2_mesh, **change)
    with pytest.raises(ValueError, match=message):
        _core.Polisher(**args)


def test_fit_order_one_estimates_zero(f2_mesh):
    # The linear fit of an error that vanishes at the vertices is 0: every move looks
    # good, and the final guard of polish() keeps the maximum from rising.
    _out, rep = polish(f2_mesh, F, PolishOptions(iterations=5, order=4, fit_order=1))
    assert rep.error_after <= rep.error_before


def test_empty_mesh_stops_at_once():
    p = _core.Polisher(np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros(0), np.zeros(0),
                       np.zeros((0, 2, 2)), *error_estimator(12, 4))
    assert p.propose(0.0)[0].size == 0 and p.passes == 0 and p.moves == 0


def test_binding_defaults_are_polish_options_defaults():
    # the keyword defaults of _core.Polisher come from the C++ PolishSettings, which mirror
    # PolishOptions (min_angle was 5.0 in the binding, 1.0 everywhere else)
    doc = _core.Polisher.__init__.__doc__
    opts = PolishOptions()
    for name in ("min_angle", "fraction", "tail", "directions", "iterations", "patience"):
        found = re.search(rf"{name}: [^=]*= ([0-9.]+)", doc)
        assert found and float(found.group(1)) == getattr(opts, name), name
