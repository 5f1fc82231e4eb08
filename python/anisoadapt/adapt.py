"""The adaptation loop: Hessian -> metric -> remesh, iterated, then polishing.

`adapt` is the paper's loop over named stages, each in its own module: the start
(`anisoadapt.start`: which mesh, budget and option overrides), the schedule and stop rule
(`anisoadapt.schedule`: ramp levels, settling, when to stop, the best iterate), the metric
step (`anisoadapt.metric_step`: Hessian -> metric -> corrections -> relaxation), the
remesher (`anisoadapt.remesh`) and the polishing stage (`anisoadapt.polish_stage`).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from anisoadapt.domain import Domain
from anisoadapt.mesh import Mesh
from anisoadapt.metric_step import MetricStep
from anisoadapt.norms import count_rate, label
from anisoadapt.options import (
    ADAPT_REMESH_OPTIONS,
    DEFAULT_ELEMENTS,
    MetricOptions,
    PolishOptions,
    RemeshOptions,
)
from anisoadapt.polish import PolishReport
from anisoadapt.polish_stage import run_polish
from anisoadapt.problem import Problem
from anisoadapt.remesh import Interrupted, remesh
from anisoadapt.schedule import BestIterate, Schedule, StopRule, ramp_target  # noqa: F401 (re-export)
from anisoadapt.start import Budget, choose_start, count_for_error  # noqa: F401 (re-export)
from anisoadapt.tensor import eigen_threads

log = logging.getLogger("anisoadapt")
DEFAULT_POLISH = PolishOptions()

#: Phases of an iteration timed in `Iteration.phases` (seconds).
PHASES = ("hessian", "metric", "remesh", "error", "transfer", "other")


@dataclass
class Iteration:
    """One row of the adaptation history.

    `target` is the triangle count the iteration's metric was built for, `gamma` the
    continuous optimum gamma(target) = 2 I / (3 sqrt(3) target) with I the Hessian
    integral on the new mesh, `seconds` the iteration's wall time and `phases` its split
    (seconds, keys `PHASES`): "hessian" (the Hessian on the new mesh, and in iteration 0
    also the start), "metric" (the metric, relaxation included), "remesh", "error" (the
    L-infinity evaluation), "transfer" (the error correction carried to the new
    vertices) and "other" (the rest).
    """

    iteration: int
    triangles: int
    vertices: int
    error: float
    gamma: float
    seconds: float
    stats: dict = field(default_factory=dict, repr=False)
    phases: dict = field(default_factory=dict, repr=False)
    target: int = 0


@dataclass
class AdaptResult:
    """What `adapt` returns: the final mesh, its per-triangle error and the history.

    `stats` are the last remesh call's (operation counts, metric edge-length and quality
    histograms); `unpolished` is the mesh before polishing, with its per-triangle error.
    `elements` is the final target count (computed from the error in ``error=`` mode).
    `phases` sums `Iteration.phases` over the history and adds "polish", "polish_f" (the
    part of "polish" spent evaluating f, in Python; the rest is the C++ loop) and "total"
    (the wall time of the whole call). `overrides` lists the options a stage changed
    (``{"remesh_options.should_smooth": False, ...}``; empty when none did) and
    `stopped` why the loop ended ("iterations", "settled", "callback" or "interrupted").
    `interrupted` is True when Ctrl-C stopped the run: then `mesh` is the last iterate
    whose error was measured, unpolished (or, interrupted before the first, the valid
    mesh the remesher had reached, with NaN errors).
    """

    mesh: Mesh
    history: list
    error: float
    triangle_error: np.ndarray
    polish: PolishReport | None = None
    stats: dict = field(default_factory=dict)
    unpolished: Mesh | None = None
    elements: int | None = None
    phases: dict = field(default_factory=dict)
    interrupted: bool = False
    overrides: dict = field(default_factory=dict)
    stopped: str = "iterations"

    def to_meshio(self):
        """The mesh as a meshio.Mesh (point data "metric", cell data "error")."""
        return self.mesh.to_meshio()


class _Clock:
    """Wall time of the call, of each iteration and of its phases (`PHASES`)."""

    def __init__(self):
        self.start = self.row_start = self.tic = time.perf_counter()
        self.phases = dict.fromkeys(PHASES[:-1], 0.0)

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.phases[name] += now - self.tic
        self.tic = now

    def timed(self, name: str, work, *args):
        """work(*args), its time added to phase `name` (with the time since the last lap)."""
        out = work(*args)
        self.lap(name)
        return out

    def row(self) -> tuple[float, dict]:
        """(seconds, phases) of the iteration ending now; the next one starts."""
        now = time.perf_counter()
        seconds = now - self.row_start
        phases = {**self.phases, "other": max(0.0, seconds - sum(self.phases.values()))}
        self.phases, self.row_start, self.tic = dict.fromkeys(PHASES[:-1], 0.0), now, now
        return seconds, phases


def adapt(f, mesh: Mesh | None = None, elements: int | None = None, iterations: int = 15, hessian="recovered",
          *, error: float | None = None, domain=None, recovery: str = "quadratic",
          metric_options: MetricOptions | None = None, remesh_options: RemeshOptions | None = None,
          polish_options: PolishOptions | None = DEFAULT_POLISH, order: int = 16, error_correction: bool = True,
          ramp: bool = True, callback=None, norm=None) -> AdaptResult:
    """Adapt a mesh to f for the L-infinity norm of its P1 interpolation error.

    Parameters
    ----------
    f : callable f(x, y) on numpy arrays (an `Expression`, a `NodalFunction`...) or a string.
    mesh, domain : the start mesh, or the domain to mesh for the start (`anisoadapt.start`):
        a rectangle (x0, x1, y0, y1) or a `Domain` (`anisoadapt.domain`: curved boundaries,
        holes, labelled subdomains; boundary vertices stay on its curves, the result keeps
        its labels, ``RemeshOptions.hausdorff`` bounds the chords' distance to the curves).
        Give one, or a start mesh and the `Domain` it lies on.
    elements, error : the budget: a triangle count (default 1000), or a target L-infinity
        error whose count N = 2 I / (3 sqrt(3) error) is re-estimated each iteration (the
        result's error is r * error with r the figure of merit, about 1).
    iterations : Hessian -> metric -> remesh cycles (`anisoadapt.schedule`).
    hessian : "recovered" (from the nodal values of f, `recovery` "quadratic" or the
        paper's "lsq"), "exact" (``f.hessian``) or a callable hessian(x, y) -> (n, 2, 2).
    metric_options, remesh_options : default ``MetricOptions()``, `ADAPT_REMESH_OPTIONS`.
        ``remesh_options.threads`` (0: every core) also sets the threads of the L-infinity
        error evaluation of each iterate and of the polishing's evaluations of f, for a
        thread-safe f (an `Expression`; same result on any count).
    polish_options : the final polishing (`anisoadapt.polish_stage`); None skips it.
    order : sampling order of the measured L-infinity error.
    error_correction : the measured-error correction of the metric (`anisoadapt.metric_step`).
    ramp : above 20,000 triangles, iterate at coarser counts first (`anisoadapt.schedule`).
    callback : called with each `Iteration`; returning True stops the loop.
    norm : the norm of the error controlled (default ``metric_options.norm``, L-infinity):
        ``np.inf``, p >= 1 (Lp) or "h1"; its metric, measured error, error target and
        correction (docs/norms.md). The polishing judges the maximum for L-infinity, the
        sum of the triangles' contributions for Lp and H1 (vertex moves only,
        `polish_stage`).

    Returns an `AdaptResult`; after Ctrl-C (``interrupted=True``) the last measured iterate,
    unpolished. Raises ValueError for a bad argument, named in the message.
    """
    clock = _Clock()
    elements = _check_arguments(elements, error, iterations, mesh, domain, order, callback, metric_options,
                                remesh_options, polish_options, error_correction, ramp)
    mo, ro = metric_options or MetricOptions(), remesh_options or ADAPT_REMESH_OPTIONS
    mo = mo if norm is None else dataclasses.replace(mo, norm=norm)
    problem = Problem(f, hessian, recovery, mo.norm, order, threads=ro.threads)  # the remeshes' threads
    # eigen-decompositions of large stacks (metric, polishing) on the same threads
    with eigen_threads(problem.threads):
        budget = Budget(elements, error, mo, ro.max_vertices)
        history, best, last, stopped, overrides = [], BestIterate(count_rate(mo.norm)), None, "callback", {}
        try:
            start = choose_start(problem, mesh, domain, budget, Schedule(iterations, ramp), mo, ro, error_correction)
            mesh, h, elements, schedule = start.mesh, start.hessian, start.elements, start.schedule
            step = MetricStep(start.metric_options, schedule, not start.aligned, start.error_correction)
            stop, overrides = StopRule(schedule, any_iteration=start.aligned), start.overrides
            clock.lap("hessian")
            for it in itertools.count():
                target = schedule.target(elements, it)
                m = clock.timed("metric", step.metric, mesh, h, elements, it)
                old, (mesh, stats) = mesh, remesh(mesh, m, start.remesh_options, domain=start.domain)
                clock.lap("remesh")
                step.count_feedback(target, mesh.n_triangles)
                err, tri_err = clock.timed("error", problem.error, mesh)
                clock.timed("transfer", step.error_feedback, old, mesh, tri_err, it)
                h = clock.timed("hessian", problem.hessian, mesh)  # for gamma and the next metric
                gamma, next_elements = step.predicted_error(mesh, h, target), start.budget.count(mesh, h)
                seconds, phases = clock.row()
                history.append(row := Iteration(it, mesh.n_triangles, mesh.n_points, err, gamma, seconds, stats, phases,
                                                target))
                last = (mesh, err, tri_err, stats)
                _log_row(row, problem.norm)
                best.offer(last, err, mesh.n_triangles, target, elements)
                if callback is not None and callback(row):
                    break
                if stop.done(it, mesh.n_triangles, err, target, elements):
                    stopped = stop.reason
                    break
                elements = next_elements
        except KeyboardInterrupt as exc:
            (mesh, err, tri_err, stats), stopped = _reached(exc, last, mesh), "interrupted"
        if stopped != "interrupted":
            mesh, err, tri_err, stats = best.pick(last, err, mesh.n_triangles, elements)
        return _finish(problem, mesh, err, tri_err, stats, history, elements, polish_options, overrides, stopped,
                       clock)


def _finish(problem: Problem, mesh: Mesh, err: float, tri_err: np.ndarray, stats: dict, history: list,
            elements: int, polish_options: PolishOptions | None, overrides: dict, stopped: str,
            clock: _Clock) -> AdaptResult:
    """The polishing stage (in the problem's norm), then the result."""
    unpolished, report, seconds, seconds_f = _with_error(mesh, tri_err), None, 0.0, 0.0
    if polish_options is not None and stopped != "interrupted":
        mesh, report, err, tri_err, interrupted, seconds, seconds_f = run_polish(
            mesh, problem.f, elements, polish_options, problem.order, err, tri_err, problem.norm, problem.threads)
        mesh = mesh.carry_from(unpolished)  # the windows and splits rebuild the Mesh
        stopped = "interrupted" if interrupted else stopped
    summary = {k: float(sum(row.phases[k] for row in history)) for k in PHASES}
    summary.update(polish=seconds, polish_f=seconds_f, total=time.perf_counter() - clock.start)
    return AdaptResult(_with_error(mesh, tri_err), history, float(err), tri_err, report, stats, unpolished,
                       elements, summary, stopped == "interrupted", overrides, stopped)


def _log_row(row: Iteration, norm) -> None:
    log.info("iteration %d: %d triangles (target %d), %s %.4g, %.3g s", row.iteration, row.triangles,
             row.target, label(norm), row.error, row.seconds)
    log.debug("iteration %d phases: %s", row.iteration, ", ".join(f"{k} {v:.3g} s" for k, v in row.phases.items()))


def _with_error(mesh: Mesh, tri_err: np.ndarray) -> Mesh:
    return mesh.replace(cell_data={**mesh.cell_data, "error": tri_err})


def _reached(exc: KeyboardInterrupt, last, mesh):
    """(mesh, error, per-triangle error, stats) to return after Ctrl-C: the last measured
    iterate, else the valid mesh the remesher had reached (NaN errors)."""
    if last is not None:
        mesh, err, tri_err, stats = last
    else:
        stats = {}
        if isinstance(exc, Interrupted):
            mesh, stats = exc.mesh, exc.stats
        if mesh is None:
            raise exc
        err, tri_err = float("nan"), np.full(mesh.n_triangles, np.nan)
    log.warning("interrupted: returning the mesh of %d triangles reached", mesh.n_triangles)
    return mesh, err, tri_err, stats


def _check_arguments(elements, error, iterations, mesh, domain, order, callback, metric_options,
                     remesh_options, polish_options, error_correction, ramp) -> int | None:
    """Raise ValueError for a bad argument of `adapt`; return elements as an int (None
    when the budget is `error`)."""
    if error is not None:
        if elements is not None:
            raise ValueError("give elements or error, not both")
        if isinstance(error, bool) or not isinstance(error, (int, float, np.number)) \
                or not (np.isfinite(error) and error > 0):
            raise ValueError(f"error must be a finite number > 0, got {error!r}")
    else:
        elements = DEFAULT_ELEMENTS if elements is None else elements
        if isinstance(elements, bool) or not isinstance(elements, (int, float, np.number)) \
                or not float(elements).is_integer() or elements < 2:
            raise ValueError(f"elements must be an integer >= 2, got {elements}")
        elements = int(elements)
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)):
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    if mesh is not None:
        if not isinstance(mesh, Mesh):
            raise ValueError(f"mesh must be an anisoadapt Mesh, got {type(mesh).__name__}")
        if domain is not None and not isinstance(domain, Domain):
            raise ValueError("give a starting mesh or a rectangle domain, not both (a start mesh may come "
                             "with the Domain it lies on)")
    elif domain is None:
        raise ValueError("give a starting mesh or a domain (x0, x1, y0, y1) or Domain")
    elif not isinstance(domain, Domain) and (np.ndim(domain) != 1 or len(domain) != 4):
        raise ValueError(f"domain must be (x0, x1, y0, y1) or a Domain, got {domain!r}")
    for name, flag in (("error_correction", error_correction), ("ramp", ramp)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    if callback is not None and not callable(callback):
        raise ValueError(f"callback must be callable or None, got {type(callback).__name__}")
    for name, value, kind in (("metric_options", metric_options, MetricOptions),
                              ("remesh_options", remesh_options, RemeshOptions),
                              ("polish_options", polish_options, PolishOptions)):
        if value is not None and not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__} or None, got {type(value).__name__}")
    return elements
