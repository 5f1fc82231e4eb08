"""Functions with no curvature anywhere, or on part of the domain, are legal input: any
mesh of the asked count is optimal where the Hessian vanishes, so `adapt` must return a
valid mesh of that count (by error=, a coarse valid mesh), never an exception."""

import numpy as np
import pytest

import anisoadapt as aa
from anisoadapt.expression import Expression
from helpers import assert_valid_rectangle


def _half_linear(x, y):
    """Linear for x < 0.5, (x - 0.5)^3 added beyond: C^2, Hessian zero on half the domain."""
    return 0.3 * x - y + np.where(x > 0.5, (x - 0.5) ** 3, 0.0)


def _half_linear_hessian(x, y):
    h = np.zeros((len(x), 2, 2))
    h[:, 0, 0] = np.where(x > 0.5, 6.0 * (x - 0.5), 0.0)
    return h


FUNCTIONS = {
    "zero": (lambda x, y: np.zeros_like(x), lambda x, y: np.zeros((len(x), 2, 2))),
    "constant": (Expression("3 + 0*x"), "exact"),
    "linear": (Expression("2*x - 3*y + 1"), "exact"),
    "half-linear": (_half_linear, _half_linear_hessian),
}


@pytest.mark.parametrize("name", FUNCTIONS)
@pytest.mark.parametrize("which", ["recovered", "exact"])
@pytest.mark.parametrize("start", ["mesh", "domain"])
def test_degenerate_function_by_count(name, which, start):
    f, exact = FUNCTIONS[name]
    hessian = "recovered" if which == "recovered" else exact
    where = dict(mesh=aa.rectangle(0, 1, 0, 1, elements=400)) if start == "mesh" else dict(domain=(0, 1, 0, 1))
    r = aa.adapt(f, elements=800, iterations=6, hessian=hessian, **where)
    assert_valid_rectangle(r.mesh, 0, 1, 0, 1)
    assert abs(r.mesh.n_triangles / 800 - 1) <= 0.03, r.mesh.n_triangles
    assert np.isfinite(r.error) and r.error >= 0.0
    assert np.all(np.isfinite(r.triangle_error))


@pytest.mark.parametrize("name", FUNCTIONS)
@pytest.mark.parametrize("which", ["recovered", "exact"])
def test_degenerate_function_by_error(name, which):
    f, exact = FUNCTIONS[name]
    hessian = "recovered" if which == "recovered" else exact
    r = aa.adapt(f, domain=(0, 1, 0, 1), error=1e-3, iterations=6, hessian=hessian)
    assert_valid_rectangle(r.mesh, 0, 1, 0, 1)
    # a coarse mesh: the curvature there is (f''' ~ 6 on half the domain) or is not at all
    assert r.mesh.n_triangles <= 400, r.mesh.n_triangles
    assert r.error <= 1e-3 * 1.5 or name == "half-linear"  # half-linear: r ~ 1 with a few triangles


def test_zero_error_settles_without_division():
    """The settling test compares errors relatively; a zero error must not divide by zero
    (the first report of issue 14)."""
    r = aa.adapt(lambda x, y: np.zeros_like(x), aa.rectangle(0, 1, 0, 1, elements=400), elements=800,
                 iterations=4)
    assert r.error == 0.0 and r.stopped in ("iterations", "settled")


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_concave_ridge_is_meshed_like_a_convex_one(sign):
    """|H| of -x^2 lists its eigenvalues (2, 0) in the order of the signed ones (-2, 0): the
    aspect cap must raise the smaller one whichever comes first, or the metric takes the
    ridge for a linear function (a uniform mesh, 500x the error of x^2's)."""
    f = Expression(f"{sign} * x**2")
    mesh = aa.rectangle(0, 1, 0, 1, elements=400)
    m = aa.linf_metric(mesh, f.hessian(*mesh.points.T), 1000)
    lam = np.linalg.eigvalsh(m)
    assert (lam[:, 1] / lam[:, 0]).max() <= 1e6 * (1 + 1e-9)  # aspect capped at 1e3 in size
    r = aa.adapt(f, domain=(0, 1, 0, 1), elements=1000, hessian="exact", polish_options=None)
    assert_valid_rectangle(r.mesh, 0, 1, 0, 1)
    assert r.error < 1e-5  # x^2 at 1000 triangles: 1.46e-6; treated as linear: 7.3e-4
