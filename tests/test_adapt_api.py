"""The scripting API of adapt(): error budget, phase timings, callback, Ctrl-C, validation, exports."""

import dataclasses
import importlib
import logging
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
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F1, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import hessian_integral
from anisoadapt.options import PolishOptions, RemeshOptions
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
    assert set(res.phases) == set(PHASES) | {"polish", "polish_f", "total"}
    assert 0 < res.phases["polish_f"] < res.phases["polish"]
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
    from anisoadapt.plot import to_pyvista

    grid = to_pyvista(res.mesh)  # pictures live in the plot layer, above adapt
    assert grid.n_cells == res.mesh.n_triangles and grid.n_points == res.mesh.n_points
    np.testing.assert_array_equal(grid.cell_data["error"], res.triangle_error)


def test_result_error_is_the_measured_error_of_its_mesh(f1, f1_error_run):
    res = f1_error_run
    err, per_triangle = interpolation_error(res.mesh.points, res.mesh.triangles, f1, order=16)
    np.testing.assert_array_equal(res.triangle_error, per_triangle)
    np.testing.assert_array_equal(res.mesh.cell_data["error"], per_triangle)
    assert res.error == err == per_triangle.max()
    assert res.polish is not None and res.error <= res.unpolished.cell_data["error"].max()  # polishing helped
    # the mesh polished is one of the iterates (the last, or the best of a run that oscillates)
    unpolished = (res.unpolished.n_triangles, res.unpolished.n_points, res.unpolished.cell_data["error"].max())
    assert unpolished in [(r.triangles, r.vertices, r.error) for r in res.history]


def test_callback_sees_each_row_logs_and_can_stop(f1, caplog):
    seen = []

    def callback(row):
        seen.append(row)
        assert set(row.phases) == set(PHASES) and row.target == 300
        return row.iteration == 2

    with caplog.at_level(logging.INFO, logger="anisoadapt"):
        res = adapt(f1, domain=PAPER_DOMAIN, elements=300, iterations=10, hessian="exact",
                    polish_options=None, callback=callback)
    assert [r.iteration for r in seen] == [0, 1, 2] and res.history == seen
    assert not res.interrupted and res.mesh.n_triangles == seen[-1].triangles
    logged = [r.getMessage() for r in caplog.records if r.getMessage().startswith("iteration")]
    assert [m.split(":")[0] for m in logged] == ["iteration 0", "iteration 1", "iteration 2"]
    assert all(f"{row.triangles} triangles (target 300), L-inf {row.error:.4g}" in m for m, row in zip(logged, seen))


@pytest.mark.parametrize(
    ("kind", "good", "bad", "message"),
    [
        (MetricOptions, {"h_min": 0.01, "h_max": 1.0}, {"h_min": 1.0, "h_max": 0.5}, "need h_min < h_max"),
        (MetricOptions, {"max_aspect": 50.0}, {"max_aspect": 0.5}, "max_aspect must be >= 1"),
        (MetricOptions, {"gradation": None}, {"gradation": 1.0}, "gradation must be > 1 or None"),
        (MetricOptions, {"h_max": 2}, {"h_max": "2"}, "h_max must be a number or None, got str"),
        (MetricOptions, {"h_min": 0.1}, {"h_min": float("nan")}, "h_min must be a finite number > 0"),
        (RemeshOptions, {"max_iterations": 5}, {"max_iterations": -1}, "max_iterations \\(-1\\)"),
        (RemeshOptions, {"swap_criterion": "error"}, {"swap_criterion": "angle"}, "swap_criterion must be"),
        (RemeshOptions, {"min_length_desired": 0.5}, {"min_length_desired": 2.0}, "min_length_desired < max"),
        (PolishOptions, {"min_angle": 10.0}, {"min_angle": 75.0}, "min_angle must be in \\[0, 60\\)"),
        (PolishOptions, {"iterations": 0}, {"iterations": -3}, "iterations must be >= 0"),
    ],
)
def test_options_are_frozen_and_validated(kind, good, bad, message):
    options = kind(**good)
    assert all(getattr(options, k) == v for k, v in good.items())
    name = next(iter(good))
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(options, name, good[name])
    with pytest.raises(ValueError, match=message):
        kind(**bad)
    with pytest.raises(ValueError, match=message):  # replace() validates too
        dataclasses.replace(options, **bad)
    assert hash(options) == hash(kind(**good))  # frozen: hashable, equal by value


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
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_sigint_during_a_long_remesh_returns_the_mesh_reached(f1, monkeypatch):
    # One remesh from 2,000 to 300,000 triangles takes seconds: SIGINT is sent 0.1 s into it.
    adapt_module = importlib.import_module("anisoadapt.adapt")  # the module, not the function
    real = adapt_module.remesh
    calls = []

    def remesh_then_signal(*args, **kwargs):
        calls.append(_sigint_after(0.1))
        return real(*args, **kwargs)

    monkeypatch.setattr(adapt_module, "remesh", remesh_then_signal)
    start = rectangle(*PAPER_DOMAIN, elements=2000)
    try:
        # no polishing: should the signal be missed, the test fails instead of polishing
        # 300,000 triangles for an hour
        res = adapt(f1, mesh=start, elements=300_000, iterations=3, hessian="exact", polish_options=None)
    finally:
        for timer in calls:
            timer.cancel()
    assert len(calls) == 1  # interrupted inside the first remesh
    assert res.interrupted and res.history == []
    res.mesh.check()  # the valid mesh the remesher had reached
    assert abs(res.mesh.areas.sum() - start.areas.sum()) < 1e-9
    assert res.mesh.n_triangles > start.n_triangles  # part of the way ...
    assert res.stats["interrupted"] is True  # ... where the C++ loop saw the signal and stopped
    assert math.isnan(res.error) and np.isnan(res.triangle_error).all()


def test_sigint_in_the_python_phases_returns_the_last_iterate():
    # A slow f (a sleep per call of the error sampler): SIGINT lands in the numpy phases.
    def f(x, y):
        time.sleep(0.01)
        return np.sin(x) * np.cos(y)

    timers = []

    def callback(row):
        if row.iteration == 0:  # signal during the next iteration
            timers.append(_sigint_after(0.05))

    try:
        res = adapt(f, domain=(0, 3, 0, 3), elements=20_000, iterations=5, callback=callback)
    finally:
        for timer in timers:
            timer.cancel()
    assert res.interrupted and timers and 1 <= len(res.history) < 5 and res.polish is None
    assert res.mesh.n_triangles == res.history[-1].triangles and res.error == res.history[-1].error
    np.testing.assert_array_equal(res.triangle_error, res.mesh.cell_data["error"])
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
        (dict(f=f1, mesh=square, domain=PAPER_DOMAIN), "give a starting mesh or a rectangle domain, not both"),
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
    # 3 iterations are all settling ones (count correction frozen): the count is the
    # normalisation's alone, 225 from adapt's rows start (202 from right triangles; 191
    # and 198 after 8 iterations)
    assert isinstance(res, AdaptResult) and abs(res.mesh.n_triangles / 200 - 1) <= 0.15
    assert_valid_rectangle(res.mesh, 0, 1, 0, 1)
    assert isinstance(res.mesh, Mesh)


def test_package_exports_and_light_import():
    code = ("import sys, anisoadapt as a\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'pyvista', 'matplotlib', 'vtk'})\n"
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
    # imports are top-level (issue 14) and the package's names load at their first use
    # (issue 18, tests/test_imports.py): loading all of them loads their dependencies, but
    # not the optional picture libraries, which anisoadapt.plot imports when it draws
    assert p.stdout.strip() == "[]"


def test_sigint_while_the_core_reads_a_large_input_returns_the_input(monkeypatch):
    # Building the core's mesh from 720,000 triangles takes about a second: SIGINT 0.05 s
    # into the C++ call lands there, before any sweep; the valid mesh to return is the
    # input itself.
    from anisoadapt import _core
    from anisoadapt.generators import grid
    from anisoadapt.remesh import Interrupted, remesh

    real = _core.remesh
    timers = []

    def signal_then_remesh(*args, **kwargs):
        timers.append(_sigint_after(0.05))
        return real(*args, **kwargs)

    monkeypatch.setattr(_core, "remesh", signal_then_remesh)
    start = grid(0.0, 1.0, 0.0, 1.0, 600, 600)
    metric = np.tile(np.eye(2) * 1e4, (start.n_points, 1, 1))
    try:
        with pytest.raises(Interrupted) as caught:
            remesh(start, metric)
    finally:
        for timer in timers:
            timer.cancel()
    out, stats = caught.value.mesh, caught.value.stats
    assert stats["interrupted"] is True and stats["iterations"] == 0
    np.testing.assert_array_equal(out.points, start.points)
    np.testing.assert_array_equal(out.triangles, start.triangles)
