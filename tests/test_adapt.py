"""Whole adaptation runs: validity, count on target, error bounds, polishing invariants."""

import numpy as np
import pytest
from anisoadapt.adapt import MetricOptions, adapt
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.options import PolishOptions
from anisoadapt.polish import polish
from helpers import assert_valid_rectangle

I = {"f1": 14.74, "f2": 95.29}


def r_of(err, n, name):
    return figure_of_merit(err, n, I[name])


@pytest.fixture(scope="module")
def f1_exact():
    f = Expression(F1)
    return adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=8, hessian=f.hessian)


def test_exact_f1_valid_on_target_and_below_peers(f1_exact):
    res = f1_exact
    assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
    assert_valid_rectangle(res.unpolished, *PAPER_DOMAIN)
    assert abs(res.mesh.n_triangles / 1000 - 1) <= 0.03
    r = r_of(res.error, res.mesh.n_triangles, "f1")
    assert r <= 1.3  # best peer (MMG2D/BAMG) measured 1.44-1.63 for f1
    bt = res.mesh.boundary_triangles
    assert res.triangle_error[bt].max() <= 1.3 * res.triangle_error[~bt].max()
    assert res.stats["fraction_lengths_in_range"] >= 0.9
    floor = PolishOptions().min_angle  # the polishing's angle floor, or the unpolished mesh's
    assert res.mesh.min_angles.min() >= min(floor, res.unpolished.min_angles.min()) - 1e-9


def test_history_records_each_iteration(f1_exact):
    h = f1_exact.history
    assert len(h) >= 8 and [row.iteration for row in h] == list(range(len(h)))
    assert all(row.error > 0 and row.gamma > 0 and row.seconds >= 0 for row in h)
    assert "error" in f1_exact.mesh.cell_data


def test_polishing_never_raises_the_maximum_and_keeps_the_floor():
    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, elements=600, iterations=4, hessian=f.hessian, polish_options=None)
    before, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=10)
    out, rep = polish(res.mesh, f, PolishOptions(iterations=30, min_angle=10.0))
    after, _ = interpolation_error(out.points, out.triangles, f, order=10)
    assert after <= before * (1 + 1e-12) and rep.moves > 0 and after < 0.95 * before
    assert_valid_rectangle(out, *PAPER_DOMAIN)
    np.testing.assert_array_equal(out.triangles, res.mesh.triangles)
    old_floor = min(10.0, res.mesh.min_angles.min())
    assert out.min_angles.min() >= old_floor - 1e-9


def test_callback_stops_early():
    f = Expression(F1)
    seen = []
    res = adapt(f, domain=PAPER_DOMAIN, elements=300, iterations=10, hessian=f.hessian,
                polish_options=None, callback=lambda row: seen.append(row) or len(seen) == 2)
    assert len(res.history) == 2 == len(seen)


def test_adapt_argument_errors():
    f = Expression(F1)
    with pytest.raises(ValueError, match="elements"):
        adapt(f, domain=PAPER_DOMAIN, elements=1)
    with pytest.raises(ValueError, match="hessian"):
        adapt(f, domain=PAPER_DOMAIN, elements=100, hessian="analytic")
    with pytest.raises(ValueError, match="domain"):
        adapt(f, elements=100)
    with pytest.raises(ValueError, match="returned shape"):
        adapt(f, mesh=rectangle(0, 1, 0, 1, 50), elements=100, hessian=lambda x, y: np.zeros((3, 2, 2)))
    with pytest.raises(ValueError, match="gradation"):
        MetricOptions(gradation=1.0)


def _without(mesh, drop):
    """Sub-mesh keeping the triangles whose centroid is not in `drop`, renumbered."""
    from anisoadapt.mesh import Mesh

    c = mesh.points[mesh.triangles].mean(axis=1)
    tris = mesh.triangles[~drop(c[:, 0], c[:, 1])]
    used = np.unique(tris)
    remap = np.full(mesh.n_points, -1)
    remap[used] = np.arange(len(used))
    return Mesh(mesh.points[used], remap[tris])


@pytest.mark.parametrize(
    ("name", "expr"),
    [("lshape", "(x**2 + y**2)**(1/3.)*sin(2/3.*(atan2(y, x) + pi/2))"), ("hole", "sin(3*x)*cos(2*y)")],
)
def test_non_convex_domains_stay_valid_and_on_target(name, expr):
    from anisoadapt.generators import grid

    if name == "lshape":  # re-entrant corner at the origin, singular solution there
        mesh = _without(grid(-1, 1, -1, 1, 16, 16), lambda x, y: (x < 0) & (y < 0))
    else:  # a square hole in the middle
        mesh = _without(grid(0, 3, 0, 3, 18, 18), lambda x, y: (x > 1) & (x < 2) & (y > 1) & (y < 2))
    f = Expression(expr)
    res = adapt(f, mesh=mesh, elements=1500, iterations=8)
    res.mesh.check()
    assert abs(res.mesh.areas.sum() - mesh.areas.sum()) <= 1e-12 * mesh.areas.sum()
    assert abs(res.mesh.n_triangles / 1500 - 1) <= 0.03
    assert res.mesh.boundary_kind.tolist().count(2) >= (6 if name == "lshape" else 8)  # corners kept
    uniform, _ = interpolation_error(mesh.points, mesh.triangles, f, order=16)
    assert res.error < 0.3 * uniform


def test_ramp_schedule():
    from anisoadapt.schedule import RAMP_FLOOR, SETTLE_ITERATIONS, ramp_target

    for n in (1000, RAMP_FLOOR):  # at or below the floor: every iteration at full size
        assert [ramp_target(n, k, 15) for k in range(20)] == [n] * 20
    s = [ramp_target(1_000_000, k, 15) for k in range(20)]
    assert s[:7] == [62_500] * 7 and s[7:10] == [250_000] * 3 and s[10:] == [1_000_000] * 10
    assert [ramp_target(100_000, k, 15) for k in range(15)] == [20_000] * 7 + [25_000] * 3 + [100_000] * 5
    # few iterations: the settling ones stay at full size
    assert [ramp_target(10**6, k, 4) for k in range(4)] == [10**6] * 4
    assert [ramp_target(10**6, k, SETTLE_ITERATIONS + 1) for k in range(2)] == [250_000, 10**6]


def test_ramp_runs_coarse_then_lands_on_target(monkeypatch):
    import importlib

    module = importlib.import_module("anisoadapt.schedule")
    f = Expression(F2)
    plain = adapt(f, domain=PAPER_DOMAIN, elements=8000, iterations=15, polish_options=None, ramp=False)
    monkeypatch.setattr(module, "RAMP_FLOOR", 2000)
    res = adapt(f, domain=PAPER_DOMAIN, elements=8000, iterations=15, polish_options=None)
    targets = [row.target for row in res.history]
    assert targets[:10] == [2000] * 10 and set(targets[10:]) == {8000}
    assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
    assert abs(res.mesh.n_triangles / 8000 - 1) <= 0.03
    assert [row.triangles for row in res.history[1:10]] == pytest.approx([2000] * 9, rel=0.1)
    # Coarse iterates at a quarter of the count cost little in quality, unpolished
    # (measured at this small size: 1.52x the full-size run's error with the default
    # sign-aware metric, 1.14x with |H|; polished, at 1M triangles, f2 reaches r 1.23
    # either way).
    assert res.error <= 1.6 * plain.error
    assert [row.target for row in plain.history] == [8000] * len(plain.history)


@pytest.mark.parametrize("domain", [(0.0, 6.5, 0.0, 2.5), (-1.0, 1.0, -1.0, 1.0), (0.0, 1.0, 0.0, 10.0)])
@pytest.mark.parametrize("n", [1000, 20000])
def test_equilateral_rectangle(domain, n):
    from anisoadapt.generators import rows

    mesh = rectangle(*domain, n, cells="equilateral")
    assert_valid_rectangle(mesh, *domain)
    assert abs(mesh.n_triangles / n - 1) <= 0.03
    ang = mesh.min_angles
    # the rows are stretched to fit the height; half triangles (30-60-90) close them
    assert ang.min() >= 25.0 and np.median(ang) >= 55.0
    m = rows(0.0, 1.0, 0.0, np.sqrt(3.0) / 2, 4, 4)  # exactly equilateral rows (base 1/4)
    assert m.n_triangles == 4 * 9 and np.isclose(np.sort(m.min_angles)[-20:], 60.0).all()


def test_bowl_is_meshed_with_equilateral_triangles():
    # x^2 + y^2 (constant H): the optimum is the equilateral triangle (r = 1 in the limit).
    # From a grid of right triangles the remesher kept them (every edge within its unit
    # range; measured r 1.31, the right triangle's constant); adapt starts from rows.
    f = Expression("x**2 + y**2")
    res = adapt(f, domain=(-1.0, 1.0, -1.0, 1.0), elements=2000, iterations=8, hessian=f.hessian)
    err = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=20)[0]
    r = figure_of_merit(err, res.mesh.n_triangles, 8.0)  # sqrt(det H) = 2 on an area of 4
    assert r <= 1.1
    right = adapt(f, mesh=rectangle(-1.0, 1.0, -1.0, 1.0, 2000, cells="right"), elements=2000, iterations=8,
                  hessian=f.hessian)
    r_right = figure_of_merit(interpolation_error(right.mesh.points, right.mesh.triangles, f, order=20)[0],
                              right.mesh.n_triangles, 8.0)
    assert r_right > 1.2  # the trap the rows avoid (so that this test can fail)


def test_coarsen_best_keeps_the_new_triangles_below_the_level():
    from anisoadapt.polish import coarsen_best

    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=8, hessian=f.hessian,
                polish_options=PolishOptions(redistribute=0))
    mesh = res.mesh
    level, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=12)
    out, done, kept, keeps = coarsen_best(mesh, f, tri_err, level, ratio=0.9, accept=0.95, min_angle=5.0, order=12)
    gone = np.setdiff1d(np.arange(mesh.n_points), kept)
    on_boundary = int((mesh.boundary_kind[gone] > 0).sum())  # a boundary collapse removes one triangle
    assert done > 5 and out.n_points == mesh.n_points - done
    assert out.n_triangles == mesh.n_triangles - 2 * done + on_boundary
    np.testing.assert_array_equal(out.points, mesh.points[kept])
    assert_valid_rectangle(out, *PAPER_DOMAIN)
    assert out.min_angles.min() >= min(5.0, mesh.min_angles.min()) - 1e-9
    _, err = interpolation_error(out.points, out.triangles, f, order=12)
    old = {tuple(sorted(map(tuple, mesh.points[t]))) for t in mesh.triangles}
    new = np.array([tuple(sorted(map(tuple, out.points[t]))) not in old for t in out.triangles])
    assert new.sum() >= 2 * done and err[new].max() < 0.95 * level  # as predicted
    # only triangles below 0.9 of the level lost a vertex: each gone vertex had one
    for v in gone:
        assert tri_err[(mesh.triangles == v).any(axis=1)].min() < 0.9 * level
    # nothing below the ratio: nothing to do
    assert len(keeps) >= done and np.isin(keeps, np.arange(out.n_points)).all()
    same, none, every, _ = coarsen_best(mesh, f, tri_err, level, ratio=0.0)
    assert none == 0 and same is mesh and len(every) == mesh.n_points
    # A window of the mesh, coarsened inside (its active vertices only) and refined,
    # stitches back: conforming, the outside unchanged, only window vertices gone.
    from anisoadapt.polish import refine_worst, window

    part = window(mesh, tri_err, 500)
    sub_err = interpolation_error(part.sub.points, part.sub.triangles, f, order=12)[1]
    sub, done, kept, _ = coarsen_best(part.sub, f, sub_err, level, ratio=0.9, movable=part.active)
    assert done > 0 and part.active[np.setdiff1d(np.arange(part.sub.n_points), kept)].all()
    sub_err = interpolation_error(sub.points, sub.triangles, f, order=12)[1]
    sub, splits = refine_worst(sub, sub_err, budget=3, movable=part.active[kept])
    origin = np.concatenate([kept, np.full(sub.n_points - len(kept), -1)])
    sub_err = interpolation_error(sub.points, sub.triangles, f, order=12)[1]
    whole, whole_err = part.stitch(sub, sub_err, origin)
    assert splits > 0 and whole.n_points == mesh.n_points - done + splits
    assert_valid_rectangle(whole, *PAPER_DOMAIN)
    n_far = int((~part.inside).sum())
    np.testing.assert_array_equal(whole.points[whole.triangles[:n_far]], mesh.points[mesh.triangles[~part.inside]])
    np.testing.assert_allclose(interpolation_error(whole.points, whole.triangles, f, order=12)[1], whole_err,
                               rtol=1e-12)
    with pytest.raises(ValueError, match="frozen vertex"):
        part.stitch(sub, sub_err, np.where(origin == np.flatnonzero(~part.active)[0], -1, origin))


def test_redistribution_moves_triangles_to_the_worst():
    # f2 at 1000 triangles, exact Hessian (the paper's first row): the rounds of
    # collapses where the error is lowest and splits where it is highest bring r from
    # 1.08 (none, measured) below the 0.95 (0.929 measured).
    f = Expression(F2)
    runs = {k: adapt(f, domain=PAPER_DOMAIN, elements=1000, iterations=15, hessian=f.hessian,
                     polish_options=PolishOptions(redistribute=k)) for k in (0, 4)}
    r = {k: r_of(interpolation_error(v.mesh.points, v.mesh.triangles, f, order=20)[0], v.mesh.n_triangles, "f2")
         for k, v in runs.items()}
    assert runs[4].polish.collapses > 0 and runs[0].polish.collapses == 0
    assert r[4] <= 0.95 and r[4] < 0.95 * r[0]
    assert abs(runs[4].mesh.n_triangles / 1000 - 1) <= 0.03
    assert_valid_rectangle(runs[4].mesh, *PAPER_DOMAIN)


def test_window_polish_stitches_back_conformingly():
    from anisoadapt.polish_stage import polish_stage
    from anisoadapt.polish import window

    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, elements=3000, iterations=6, hessian=f.hessian, polish_options=None)
    mesh, tri_err = res.mesh, res.triangle_error
    po = PolishOptions(window=300)
    out, rep, err, out_err = polish_stage(mesh, f, 3000, po, 16, tri_err)
    assert_valid_rectangle(out, *PAPER_DOMAIN)
    assert err <= res.error and err < 0.95 * res.error and rep.moves > 0
    check, per = interpolation_error(out.points, out.triangles, f, order=16)
    assert check == pytest.approx(err, rel=1e-12)
    np.testing.assert_allclose(per, out_err, rtol=1e-12)
    # Only the window changed: the triangles outside it are kept as they were, first
    # (vertex numbers change where window vertices were merged away).
    part = window(mesh, tri_err, 300)
    far = ~part.inside
    assert part.inside.sum() < 0.5 * mesh.n_triangles
    np.testing.assert_array_equal(out.points[out.triangles[: int(far.sum())]], mesh.points[mesh.triangles[far]])
    movable = np.zeros(mesh.n_points, dtype=bool)
    movable[part.vertices[part.active]] = True
    worst = np.argsort(-tri_err)[:300]
    assert movable[mesh.triangles[worst]].all()  # every vertex of the 300 worst may move
    still = {tuple(x) for x in out.points}
    changed = np.flatnonzero([tuple(x) not in still for x in mesh.points])  # moved or merged away
    assert changed.size and movable[changed].all()  # only the window's own vertices changed
    # the redistribution rounds bring a count above the target back to it
    assert 0.98 * 3000 <= out.n_triangles <= 1.02 * 3000
    # Below the target count the window spends the rest on splits of its worst triangles,
    # the whole mesh's count staying within 2% of the target.
    more, rep, err_more, _ = polish_stage(mesh, f, 3100, po, 16, tri_err)
    assert rep.spike_splits > 0 and mesh.n_triangles < more.n_triangles <= 1.02 * 3100
    assert err_more <= res.error
    assert_valid_rectangle(more, *PAPER_DOMAIN)
