"""adapt(norm=...): the loop controls the error in the norm asked for (issue 17)."""

import numpy as np
import pytest
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.options import MetricOptions
from helpers import assert_valid_rectangle


@pytest.fixture(scope="module")
def f2_runs():
    f = Expression(F2)
    return f, {norm: adapt(f, domain=PAPER_DOMAIN, elements=4000, hessian="exact", norm=norm,
                           polish_options=None) for norm in (np.inf, 2, "h1")}


def _errors(f, mesh):
    return {n: interpolation_error(mesh.points, mesh.triangles, f, 16, norm=n)[0] for n in (np.inf, 2, "h1")}


def test_each_norm_gets_the_mesh_that_is_best_in_it(f2_runs):
    f, runs = f2_runs
    errors = {norm: _errors(f, res.mesh) for norm, res in runs.items()}
    for norm, res in runs.items():
        assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
        assert abs(res.mesh.n_triangles / 4000 - 1) <= 0.03
        assert res.error == pytest.approx(errors[norm][norm], rel=1e-12)  # measured in its own norm
    # unpolished: the L2 mesh beats the L-infinity one in L2 by a clear margin (measured
    # 0.85), and the L-infinity mesh keeps the lower maximum (0.84)
    assert errors[2][2] <= 0.9 * errors[np.inf][2]
    assert errors[np.inf][np.inf] <= 0.9 * errors[2][np.inf]
    assert errors["h1"]["h1"] < errors[np.inf]["h1"] and errors["h1"]["h1"] < errors[2]["h1"]


def test_history_predicts_the_integral_error(f2_runs):
    _, runs = f2_runs
    for norm in (2, "h1"):
        last = runs[norm].history[-1]
        assert 0.7 <= last.error / last.gamma <= 1.4  # the continuous model (docs/norms.md)


def test_h1_is_polished_in_h1():
    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, elements=800, iterations=5, hessian="exact", norm="h1")
    unpolished = adapt(f, domain=PAPER_DOMAIN, elements=800, iterations=5, hessian="exact",
                       metric_options=MetricOptions(norm="h1"), polish_options=None)
    assert res.polish is not None and "polish_options" not in res.overrides
    assert res.mesh.n_triangles == unpolished.mesh.n_triangles
    assert res.error < unpolished.error


def test_l2_is_polished_in_l2():
    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, elements=800, iterations=5, hessian="exact", norm=2)
    unpolished = adapt(f, domain=PAPER_DOMAIN, elements=800, iterations=5, hessian="exact", norm=2,
                       polish_options=None)
    assert res.polish is not None and "polish_options" not in res.overrides
    assert res.mesh.n_triangles == unpolished.mesh.n_triangles
    assert res.error <= unpolished.error


@pytest.mark.parametrize(("norm", "target"), [(2, 1e-2), ("h1", 1.0)])
def test_error_target_in_the_norm(norm, target):
    f = Expression(F2)
    res = adapt(f, domain=PAPER_DOMAIN, error=target, hessian="exact", norm=norm, iterations=8)
    assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
    assert 0.7 * target <= res.error <= 1.35 * target, res.error


def test_bad_norm_is_refused():
    with pytest.raises(ValueError, match="norm must be"):
        adapt(Expression(F2), domain=PAPER_DOMAIN, elements=500, norm="h2")
