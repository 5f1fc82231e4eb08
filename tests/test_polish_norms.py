"""Polishing for the Lp norms and the H1 seminorm (issue 17): vertex moves judged on the
ball's sum of the triangles' contributions lower the global L2 (H1) error at the same count
and never raise it; the H1 contributions come from the fitted error's gradient (exact for
quadratics); the L-infinity polish is unchanged; the norm argument is validated."""

import hashlib

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.options import PolishOptions
from anisoadapt.polish import (_step_shape, error_estimator, gradient_estimator, lattice_contributions,
                               lattice_weights, polish)

from helpers import assert_valid_rectangle

F = Expression(F2)


@pytest.fixture(scope="module")
def l2_mesh():
    """An L2-adapted mesh of f2 at 1500 triangles, unpolished (with its metric)."""
    return adapt(F, domain=PAPER_DOMAIN, elements=1500, norm=2, polish_options=None).mesh


@pytest.fixture(scope="module")
def l2_polished(l2_mesh):
    return polish(l2_mesh, F, norm=2)


def l2(mesh):
    return interpolation_error(mesh.points, mesh.triangles, F, norm=2)[0]


def test_l2_polish_lowers_the_l2_error(l2_mesh, l2_polished):
    out, rep = l2_polished
    before, after = l2(l2_mesh), l2(out)
    assert rep.moves > 0
    assert rep.error_before == pytest.approx(before) and rep.error_after == pytest.approx(after)
    assert after <= 0.85 * before, after / before  # measured: 0.76 (f2, 1500 triangles)


def test_l2_polish_keeps_the_mesh_valid_and_the_count(l2_mesh, l2_polished):
    out, _ = l2_polished
    assert_valid_rectangle(out, *PAPER_DOMAIN)
    assert np.array_equal(out.triangles, l2_mesh.triangles)
    assert out.min_angles.min() >= min(PolishOptions().min_angle, l2_mesh.min_angles.min())


@pytest.mark.parametrize("p", [1.0, 2.0, 3.5])
def test_lp_polish_never_raises_the_lp_error(l2_mesh, p):
    # a short polish, and one judged on a fit that sees no error at all (fit_order 1:
    # every move looks free): the global guard keeps the Lp error from rising
    for opts in (PolishOptions(iterations=10, restarts=0), PolishOptions(iterations=5, order=4, fit_order=1)):
        out, rep = polish(l2_mesh, F, opts, norm=p)
        before = interpolation_error(l2_mesh.points, l2_mesh.triangles, F, norm=p)[0]
        after = interpolation_error(out.points, out.triangles, F, norm=p)[0]
        assert after <= before and rep.error_after <= rep.error_before


def test_lattice_contributions_estimate_the_integral(l2_mesh):
    # area x the composite vertex rule of the lattice's sub-triangles on the fitted |e|^2:
    # close to the quadrature's int_K |e|^2 in total and on the triangles that matter
    assert lattice_weights(12).sum() == pytest.approx(1.0 - 1.0 / 144)  # the vertices: 3 / (3 * 144)
    p, t = l2_mesh.points, l2_mesh.triangles
    fv = F(p[:, 0], p[:, 1])
    est = lattice_contributions(p, t, F, fv, 2.0, 12, 4)
    _, exact = interpolation_error(p, t, F, norm=2)
    # measured: +2.2% in total, 0.99 .. 1.075 per triangle (the vertex rule's O(h^2) bias;
    # the fit adds nothing: fit_order 0 gives the same to 1e-5)
    assert est.sum() == pytest.approx(exact.sum(), rel=0.04)
    big = exact > np.quantile(exact, 0.5)
    ratio = est[big] / exact[big]
    assert ratio.min() > 0.97 and ratio.max() < 1.1


def test_polisher_lowers_the_sum_of_its_contributions(l2_mesh):
    opts = PolishOptions(iterations=20)
    p, t = l2_mesh.points, l2_mesh.triangles
    fv = F(p[:, 0], p[:, 1])
    nodes, fit = error_estimator(opts.order, opts.fit_order)
    err = lattice_contributions(p, t, F, fv, 2.0, opts.order, opts.fit_order)
    pol = _core.Polisher(p, t, fv, err, _step_shape(l2_mesh), nodes, fit, norm=2.0,
                         weights=lattice_weights(opts.order), iterations=opts.iterations, fraction=1.0, tail=0.0)
    while (q := pol.propose(0.25))[0].size:
        pol.accept(F(*q))
    assert pol.moves > 0
    assert pol.errors.sum() < 0.97 * err.sum()
    # the polisher's errors are its estimates of the new contributions
    new = lattice_contributions(pol.points, t, F, pol.vertex_values, 2.0, opts.order, opts.fit_order)
    assert pol.errors.sum() == pytest.approx(new.sum(), rel=1e-9)


# sha1 (first 12 hex digits) of points + triangles of polish(mesh) on the L2 mesh above,
# L-infinity, measured before the Lp criterion was added (commit 345bae0): it must not change.
LINF_HASH = "f25c90dd5992"


def test_linf_polish_is_unchanged(l2_mesh):
    opts = PolishOptions(iterations=30, restarts=0)
    out, _ = polish(l2_mesh, F, opts)
    same, _ = polish(l2_mesh, F, opts, norm=np.inf)
    assert np.array_equal(out.points, same.points)
    digest = hashlib.sha1(out.points.tobytes() + out.triangles.tobytes()).hexdigest()[:12]
    assert digest == LINF_HASH


@pytest.mark.parametrize("norm", [0.5, 0, -1, np.nan, "max", None])
def test_polish_refuses_a_bad_norm(l2_mesh, norm):
    with pytest.raises(ValueError, match="norm|H1"):
        polish(l2_mesh, F, PolishOptions(iterations=1), norm=norm)


def _args(mesh, **change):
    fv = F(mesh.points[:, 0], mesh.points[:, 1])
    nodes, fit = error_estimator(12, 4)
    args = dict(points=mesh.points, triangles=mesh.triangles, vertex_values=fv,
                errors=np.zeros(mesh.n_triangles), shapes=_step_shape(mesh), nodes=nodes, fit=fit,
                norm=2.0, weights=lattice_weights(12))
    args.update(change)
    return args


@pytest.mark.parametrize(("change", "message"), [
    (dict(norm=0.5), r"the norm p must be >= 1"),
    (dict(norm=np.nan), r"the norm p must be >= 1"),
    (dict(weights=None), r"weights has 0 entries, expected 88"),
    (dict(weights=np.ones(5)), r"weights has 5 entries, expected 88"),
    (dict(weights=-lattice_weights(12)), r"weight 0 is -"),
    (dict(weights=np.full(88, np.inf)), r"weight 0 is inf"),
    (dict(norm=np.inf), r"weights are for a finite p only"),
    (dict(weights=np.ones((88, 1))), r"weights has shape \(88, 1\)"),
])
def test_polisher_refuses_a_bad_norm_or_weights(l2_mesh, change, message):
    with pytest.raises(ValueError, match=message):
        _core.Polisher(**_args(l2_mesh, **change))


def test_adapt_l2_polishes_at_the_same_count():
    res = adapt(F, domain=PAPER_DOMAIN, elements=1000, norm=2)
    assert res.polish is not None and res.polish.spike_splits == 0 and res.polish.collapses == 0
    assert res.mesh.n_triangles == res.unpolished.n_triangles
    assert res.error <= l2(res.unpolished)
    assert res.error == pytest.approx(l2(res.mesh))


def h1(mesh):
    return interpolation_error(mesh.points, mesh.triangles, F, norm="h1")[0]


@pytest.fixture(scope="module")
def h1_mesh():
    """An H1-adapted mesh of f2 at 1500 triangles, unpolished."""
    return adapt(F, domain=PAPER_DOMAIN, elements=1500, norm="h1", polish_options=None).mesh


def test_h1_contributions_are_exact_for_a_quadratic(h1_mesh):
    # for a quadratic f the fitted error is the error: the gradient estimate differs from the
    # exact int_K |grad e|^2 only by the lattice's vertex rule (|grad e|^2 is quadratic)
    q = Expression("0.3*x**2 - 1.7*x*y + 2.5*y**2 + x")
    p, t = h1_mesh.points, h1_mesh.triangles
    fv = q(p[:, 0], p[:, 1])
    _, exact = interpolation_error(p, t, q, norm="h1")
    for order, tol in ((12, 0.01), (24, 0.0025)):  # O(1 / order^2)
        est = lattice_contributions(p, t, q, fv, "h1", order, 4)
        assert np.abs(est / exact - 1).max() <= tol
    g = gradient_estimator(6, 2)  # the degree-2 fit's derivatives: exact too
    assert g.shape == (2 * 28 - 6, 3)
    with pytest.raises(ValueError, match="fit_order >= 2"):
        gradient_estimator(6, 1)


def test_h1_polish_lowers_the_h1_error_and_keeps_the_mesh(h1_mesh):
    out, rep = polish(h1_mesh, F, norm="h1")
    before, after = h1(h1_mesh), h1(out)
    assert rep.moves > 0
    assert rep.error_before == pytest.approx(before) and rep.error_after == pytest.approx(after)
    assert after <= 0.97 * before, after / before
    assert_valid_rectangle(out, *PAPER_DOMAIN)
    assert np.array_equal(out.triangles, h1_mesh.triangles)
    # a polish judged on a fit that sees no error (fit_order 1 would be refused: order 2
    # with a 3-point lattice) never raises the measured H1 error either
    short, _ = polish(h1_mesh, F, PolishOptions(iterations=5, restarts=0), norm="h1")
    assert h1(short) <= before


def test_h1_polisher_estimates_match_its_contributions(h1_mesh):
    opts = PolishOptions(iterations=10)
    p, t = h1_mesh.points, h1_mesh.triangles
    fv = F(p[:, 0], p[:, 1])
    nodes, fit = error_estimator(opts.order, opts.fit_order)
    grad = gradient_estimator(opts.order, opts.fit_order)
    err = lattice_contributions(p, t, F, fv, "h1", opts.order, opts.fit_order)
    pol = _core.Polisher(p, t, fv, err, _step_shape(h1_mesh), nodes, fit, norm=2.0, gradient=grad,
                         weights=lattice_weights(opts.order), iterations=opts.iterations, fraction=1.0, tail=0.0)
    while (q := pol.propose(0.25))[0].size:
        pol.accept(F(*q))
    assert pol.moves > 0 and pol.errors.sum() < err.sum()
    new = lattice_contributions(pol.points, t, F, pol.vertex_values, "h1", opts.order, opts.fit_order)
    assert pol.errors.sum() == pytest.approx(new.sum(), rel=1e-9)
    for bad, message in ((dict(norm=3.0, gradient=grad), "needs p = 2"), (dict(norm=2.0, gradient=grad[:-1]),
                                                                            "gradient")):
        with pytest.raises(ValueError, match=message):
            _core.Polisher(p, t, fv, err, _step_shape(h1_mesh), nodes, fit, weights=lattice_weights(opts.order),
                           **bad)
