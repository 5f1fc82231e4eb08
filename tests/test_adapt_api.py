"""The scripting API of adapt(): error budget, phase timings, callback, Ctrl-C, validation, exports."""

import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from anisoadapt.adapt import PHASES, AdaptResult, MetricOptions, adapt, count_for_error
from anisoadapt.expression import F1, PAPER_DOMAIN, Expression
from anisoadapt.mesh import Mesh, rectangle
from anisoadapt.metric import hessian_integral
from anisoadapt.options import PolishOptions
from helpers import assert_valid_rectangle

I_F1 = 14.74  # integral of sqrt|det H| of f1 on the paper's domain (ERRATA.md)


@pytest.fixture(scope="module")
def f1():
    return Expression(F1)


@pytest.fixture(scope="module")
def f1_error_run(f1):
    return adapt(f1, domain=PAPER_DOMAIN, error=0.01, iterations=6, hessian="exact",
                 polish_options=PolishOptions(iterations=40))


def test_error_budget_sets_the_count_and_lands_near_the_target(f1, f1_error_run):
    res = f1_error_run
    assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)
    expected = 2 * I_F1 / (3 * math.sqrt(3) * 0.01)  # N with gamma(N) = 0.01: about 567
    assert abs(res.elements / expected - 1) < 0.02
    assert all(abs(row.target / expected - 1) < 0.03 for row in res.history)
    assert all(abs(row.gamma / 0.01 - 1) < 0.03 for row in res.history)  # gamma(target) = the target
    assert abs(res.mesh.n_triangles / res.elements - 1) <= 0.03
    # the continuous optimum is a lower bound in practice: the error lands a little above
    assert 0.9 * 0.01 <= res.error <= 1.4 * 0.01
    h = f1.hessian(*res.mesh.points.T)
    assert abs(count_for_error(res.mesh, h, 0.01) / (2 * hessian_integral(res.mesh, h) / (3 * math.sqrt(3) * 0.01))
               - 1) < 1e-3


def test_phase_timings_add_up(f1_error_run):
    res = f1_error_run
    for row in res.history:
        assert set(row.phases) == set(PHASES)
        assert all(v >= 0 for v in row.phases.values())
        assert math.isclose(sum(row.phases.values()), row.seconds, rel_tol=1e-9, abs_tol=1e-9)
        assert row.phases["remesh"] > 0 and row.phases["error"] > 0 and row.phases["metric"] > 0
    assert set(res.phases) == set(PHASES) | {"polish", "total"}
    for k in PHASES:
        assert math.isclose(res.phases[k], sum(r.phases[k] for r in res.history), rel_tol=1e-9)
    assert res.phases["polish"] > 0  # polishing ran
    assert res.phases["total"] >= sum(r.seconds for r in res.history) + res.phases["polish"] - 1e-6
    assert not res.interrupted


def test_to_meshio_and_to_pyvista(f1_error_run):
    res = f1_error_run
    m = res.to_meshio()
    np.testing.assert_array_equal(m.cells_dict["triangle"], res.mesh.triangles)
    np.testing.assert_array_equal(m.cell_data["error"][0], res.triangle_error)
    assert m.point_data["metric"].shape == (res.mesh.n_points, 3)
    pytest.importorskip("pyvista")
    grid = res.to_pyvista()
    assert grid.n_cells == res.mesh.n_triangles and grid.n_points == res.mesh.n_points
    np.testing.assert_array_equal(grid.cell_data["error"], res.triangle_error)


def test_callback_sees_each_row_and_can_stop(f1):
    seen = []

    def callback(row):
        seen.append(row)
        assert set(row.phases) == set(PHASES) and row.target == 300
        return row.iteration == 2

    res = adapt(f1, domain=PAPER_DOMAIN, elements=300, iterations=10, hessian="exact",
                polish_options=None, callback=callback)
    assert [r.iteration for r in seen] == [0, 1, 2] and res.history == seen
    assert not res.interrupted


def test_keyboard_interrupt_in_the_loop_returns_the_last_iterate(f1):
    def callback(row):
        if row.iteration == 1:
            raise KeyboardInterrupt

    res = adapt(f1, domain=PAPER_DOMAIN, elements=400, iterations=10, hessian="exact", callback=callback)
    assert res.interrupted and len(res.history) == 2
    assert res.mesh.n_triangles == res.history[-1].triangles and res.error == res.history[-1].error
    assert res.polish is None  # not polished after Ctrl-C
    assert_valid_rectangle(res.mesh, *PAPER_DOMAIN)


def _sigint_after(seconds):
    sent = []

    def fire():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(seconds, fire)
    timer.start()
    return timer, sent


def test_sigint_during_a_long_remesh_returns_within_a_second(f1):
    # One remesh from 2,000 to 300,000 triangles takes several seconds: SIGINT lands in it.
    start = rectangle(*PAPER_DOMAIN, elements=2000)
    timer, sent = _sigint_after(0.5)
    try:
        res = adapt(f1, mesh=start, elements=300_000, iterations=3, hessian="exact")
    finally:
        timer.cancel()
    returned = time.perf_counter()
    assert sent, "adapt finished before the signal"
    assert returned - sent[0] < 1.0
    assert res.interrupted and res.history == []
    res.mesh.check()  # the valid mesh the remesher had reached
    assert abs(res.mesh.areas.sum() - start.areas.sum()) < 1e-9
    assert res.mesh.n_triangles > start.n_triangles
    assert math.isnan(res.error) and np.isnan(res.triangle_error).all()


def test_sigint_in_the_python_phases_returns_the_last_iterate():
    # A slow f (a sleep per call of the error sampler): SIGINT lands in the numpy phases.
    def f(x, y):
        time.sleep(0.01)
        return np.sin(x) * np.cos(y)

    rows = []
    timer = [None]
    sent = []

    def callback(row):
        rows.append(row)
        if row.iteration == 0:  # signal during the next iteration
            timer[0], got = _sigint_after(0.05)
            sent.append(got)

    try:
        res = adapt(f, domain=(0, 3, 0, 3), elements=20_000, iterations=5, callback=callback)
    finally:
        if timer[0] is not None:
            timer[0].cancel()
    returned = time.perf_counter()
    assert res.interrupted and sent and sent[0]
    assert returned - sent[0][0] < 1.0
    assert res.mesh.n_triangles == res.history[-1].triangles and res.error == res.history[-1].error
    assert_valid_rectangle(res.mesh, 0, 3, 0, 3)


def test_argument_errors(f1):
    square = rectangle(0, 1, 0, 1, 50)
    cases = [
        (dict(f=f1, domain=PAPER_DOMAIN, elements=500, error=0.01), "give elements or error, not both"),
        (dict(f=f1, domain=PAPER_DOMAIN, error=-1.0), "error must be a finite number > 0, got -1.0"),
        (dict(f=f1, domain=PAPER_DOMAIN, error=float("nan")), "error must be a finite number > 0"),
        (dict(f=f1, domain=PAPER_DOMAIN, error=1e-12), r"error=1e-12 asks for about .* triangles"),
        (dict(f=f1, domain=PAPER_DOMAIN, elements=-5), "elements must be an integer >= 2, got -5"),
        (dict(f=f1, domain=PAPER_DOMAIN, iterations=0), "iterations must be >= 1, got 0"),
        (dict(f=f1, domain=PAPER_DOMAIN, iterations=2.5), "iterations must be an integer >= 1, got 2.5"),
        (dict(f=42, domain=PAPER_DOMAIN), "f must be a callable f\\(x, y\\) or an expression string, got int"),
        (dict(f=lambda x, y: x, domain=PAPER_DOMAIN, hessian="exact"), "hessian='exact' needs f with a hessian"),
        (dict(f=f1, domain=PAPER_DOMAIN, hessian="analytic"), "hessian must be 'recovered', 'exact' or a callable"),
        (dict(f=f1, mesh=square, domain=PAPER_DOMAIN), "give a starting mesh or a domain, not both"),
        (dict(f=f1, mesh=square.points), "mesh must be an anisoadapt Mesh, got ndarray"),
        (dict(f=f1, domain=(0, 1, 0)), r"domain must be \(x0, x1, y0, y1\)"),
        (dict(f=f1, domain=PAPER_DOMAIN, recovery="spline"), "recovery must be one of 'quadratic', 'lsq'"),
        (dict(f=f1, domain=PAPER_DOMAIN, order=0), "order must be an integer >= 1, got 0"),
        (dict(f=f1, domain=PAPER_DOMAIN, callback="print"), "callback must be callable or None, got str"),
        (dict(f=f1, domain=PAPER_DOMAIN, metric_options=PolishOptions()),
         "metric_options must be a MetricOptions or None, got PolishOptions"),
        (dict(f=f1, domain=PAPER_DOMAIN, polish_options=MetricOptions()),
         "polish_options must be a PolishOptions or None, got MetricOptions"),
        (dict(f="x*y + z", domain=PAPER_DOMAIN), "unknown names: z"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            adapt(**kwargs)


def test_expression_string_and_exact_hessian():
    res = adapt("x**2 + 3*y**2", domain=(0, 1, 0, 1), elements=200, iterations=3, hessian="exact",
                polish_options=None)
    assert isinstance(res, AdaptResult) and abs(res.mesh.n_triangles / 200 - 1) <= 0.1
    assert_valid_rectangle(res.mesh, 0, 1, 0, 1)
    assert isinstance(res.mesh, Mesh)


def test_package_exports_and_light_import():
    code = ("import sys, anisoadapt as a\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'sympy', 'meshio', 'pyvista', "
            "'matplotlib'})\n"
            "from anisoadapt.remesh import Interrupted, remesh\n"
            "from anisoadapt.adapt import adapt\n"
            "assert a.adapt is adapt and a.remesh is remesh and a.Interrupted is Interrupted\n"
            "assert issubclass(a.Interrupted, KeyboardInterrupt)\n"
            "assert issubclass(a.MeshTopologyError, RuntimeError)\n"
            "for name in a.__all__: getattr(a, name)\n"
            "print(heavy)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"  # import anisoadapt loads no scipy, sympy, meshio or pyvista
