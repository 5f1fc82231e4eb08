"""The adaptation loop: Hessian -> metric -> remesh, iterated, then polishing."""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from anisoadapt import _core
from anisoadapt.error import interpolation_error
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import (
    abs_eigen,
    gamma_of_n,
    hessian_integral,
    integral_sqrt_det,
    linf_metric,
    pack,
    unpack,
)
from anisoadapt.metric import error_correction as error_factor
from anisoadapt.options import MetricOptions, PolishOptions, RemeshOptions
from anisoadapt.remesh import Interrupted, remesh

if TYPE_CHECKING:
    from anisoadapt.polish import PolishReport

# polish, recovery and transfer (scipy) are imported where used, so that importing this
# module (and `anisoadapt`, which exports `adapt`) loads numpy and the C++ core only.

log = logging.getLogger("anisoadapt")
DEFAULT_POLISH = PolishOptions()
# adapt's remeshes keep the geometric edge length and make no size splits
# (RemeshOptions.edge_length, max_size): its measured-error loop and polishing place the
# triangles. Measured with them: the size splits' few percent of extra triangles added
# noise (f2 at 1000 triangles, recovered: 0.0360 against 0.0344; x^2 - y^2's rows: 2060
# triangles for 2000), and the mean length made the ramp's coarse iterates cost more
# (unpolished f2 at 8000: 1.84x the error without ramp, against 1.52x) and the front's
# polishing at 1M longer (85.5 s in all against 66.5 s, r 1.29 against 1.30, one run each).
ADAPT_REMESH_OPTIONS = RemeshOptions(max_size=0.0, edge_length="geometric")
DEFAULT_ELEMENTS = 1000
# In error= mode without a start mesh, the count is first estimated on a grid this size.
START_ELEMENTS = 1000
# Cells of the start rectangle: rows of near-equilateral triangles. From right-triangle
# cells the remesher keeps the right triangles wherever the metric is uniform enough
# (x^2 + y^2 at 2000 triangles: r 1.31, the right triangle's error constant; 1.02 from
# rows).
START_CELLS = "equilateral"
# In the last SETTLE_ITERATIONS iterations each new metric enters with this weight
# (log-Euclidean) and the error correction is frozen.
SETTLE_WEIGHT = 0.3
SETTLE_ITERATIONS = 5
# Above RAMP_FLOOR the loop stops early once a settling iteration changes neither the
# count nor the error by more than this (relative) from the previous iteration.
SETTLED = 1e-3
# Above RAMP_FLOOR triangles the iterations before the settling ones run at coarser
# counts, elements / RAMP_RATIOS[0], then for the last RAMP_SECOND of them elements /
# RAMP_RATIOS[1] (never below RAMP_FLOOR): see `ramp_target`.
RAMP_FLOOR = 20_000
RAMP_RATIOS = (16.0, 4.0)
RAMP_SECOND = 3


#: Phases of an iteration timed in `Iteration.phases` (seconds).
PHASES = ("hessian", "metric", "remesh", "error", "transfer", "other")


@dataclass
class Iteration:
    """One row of the adaptation history.

    `target` is the triangle count the iteration's metric was built for, `gamma` the
    continuous optimum gamma(target) = 2 I / (3 sqrt(3) target) with I the Hessian
    integral on the new mesh, `seconds` the iteration's wall time and `phases` its split
    (seconds, keys `PHASES`): "hessian" (the Hessian on the new mesh, and in iteration 0
    also on the start mesh), "metric" (the metric, relaxation included), "remesh",
    "error" (the L-infinity evaluation), "transfer" (the error-correction factor carried
    to the new vertices) and "other" (the rest).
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
    (the wall time of the whole call).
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

    def to_meshio(self):
        """The mesh as a meshio.Mesh (point data "metric", cell data "error")."""
        return self.mesh.to_meshio()

    def to_pyvista(self):
        """The mesh as a pyvista.UnstructuredGrid at z = 0 (needs pyvista)."""
        from anisoadapt.plot import to_pyvista

        return to_pyvista(self.mesh)


def _count_off(mesh: Mesh, elements: int) -> float:
    """Relative distance of the triangle count from the target."""
    return abs(mesh.n_triangles / elements - 1.0)


def _polish_stage(mesh: Mesh, f, elements: int, po: PolishOptions, order: int, tri_err=None):
    """Polish; then split the worst triangles' edges (spikes, and the budget left) and
    polish around them, kept only if the maximum drops and no angle falls below the
    floor (min_angle, or the mesh's smallest if already below); then a last global polish.

    Above `po.window` triangles (with their per-triangle error `tri_err`) this is done on
    the `anisoadapt.polish.window` of the `po.window` worst triangles, stitched back."""
    from anisoadapt.polish import window

    if po.window and tri_err is not None and mesh.n_triangles > po.window:
        # Restarts are for whole meshes: on a window they doubled the time of a 1M-triangle
        # f2 run for r 1.232 -> 1.224.
        po = dataclasses.replace(po, restarts=0)
        part = window(mesh, tri_err, po.window)
        outside = mesh.n_triangles - part.sub.n_triangles
        level = float(np.quantile(tri_err, 0.99))  # the spikes' reference: the whole mesh's
        sub, report, _, sub_err, origin = _redistribute(part.sub, f, elements, po, order, part.active, level,
                                                        outside, local=True)
        mesh, tri_err = part.stitch(sub, sub_err, origin)
        return mesh, report, float(tri_err.max()), tri_err
    return _redistribute(mesh, f, elements, po, order)[:4]


def _coherent_saddle(mesh: Mesh, h: np.ndarray):
    """`anisoadapt.saddle.coherent_saddle` of the Hessian `h` at the vertices of `mesh`
    (the start rectangle), each weighted by its lumped area: (axis, ratio) or None."""
    from anisoadapt.saddle import coherent_saddle

    lumped = np.bincount(mesh.triangles.ravel(), np.repeat(np.abs(mesh.areas) / 3.0, 3), mesh.n_points)
    found = coherent_saddle(h, lumped)
    if found is not None:
        log.info("the Hessian is one saddle (positive eigenvector along %s, ratio %.3g): starting from "
                 "rows of optimal saddle triangles", "xy"[found[0]], found[1])
    return found


def _grown(mask, to: int, fill):
    """`mask` (a per-vertex array, or None) extended to `to` entries with `fill`: the
    vertices that splits appended."""
    if mask is None:
        return None
    return np.concatenate([mask, np.full(to - len(mask), fill, dtype=mask.dtype)])


def _redistribute(mesh: Mesh, f, elements: int, po: PolishOptions, order: int, active=None, level=None,
                  outside: int = 0, local: bool = False):
    """`_polish_part`, then up to `po.redistribute` rounds, while the maximum drops, of:
    collapse edges of the triangles whose error is lowest (`anisoadapt.polish.coarsen_best`)
    and `_polish_part` again, whose splits spend the freed triangles on the worst ones.
    With `local` (adapt's window), a round polishes only around its collapses and splits
    (polishing all of a 40k window each round cost 4x the polishing for r 1.09 -> 1.00 on
    f2 at 100k; on whole meshes the global polish is worth it: f2 at 1000, r 0.93
    against 0.99 with local rounds).
    Returns `_polish_part`'s tuple and `origin`: each final vertex's index in the input
    mesh, or -1 for a new one."""
    from anisoadapt.polish import coarsen_best, neighbourhood

    origin = np.arange(mesh.n_points)
    mesh, report, err, tri_err = _polish_part(mesh, f, elements, po, order, active, level, outside)
    origin, active = _grown(origin, mesh.n_points, -1), _grown(active, mesh.n_points, True)
    for _ in range(po.redistribute):
        coarse, done, kept, keeps = coarsen_best(mesh, f, tri_err, err, min_angle=po.min_angle, order=order,
                                                 movable=active)
        if done == 0:
            break
        c_active = None if active is None else active[kept]
        near = None  # local: polished around the collapses and the splits only
        if local:
            near = neighbourhood(coarse, keeps)
            if c_active is not None:
                near &= c_active
        cand, rep, c_err, c_tri = _polish_part(coarse, f, elements, po, order, c_active, level, outside, near)
        if not c_err < err:
            break
        origin = _grown(origin[kept], cand.n_points, -1)
        active = _grown(c_active, cand.n_points, True)
        mesh, err, tri_err = cand, c_err, c_tri
        report = report.then(rep, collapses=done)
    return mesh, report, err, tri_err, origin


def _polish_part(mesh: Mesh, f, elements: int, po: PolishOptions, order: int, active=None, level=None,
                 outside: int = 0, focus=None):
    """`_polish_stage` on a mesh whose `active` vertices (default: all) may move; spikes
    are measured against `level` (default: the 99% quantile of the mesh's errors). The
    mesh is part of one with `outside` more triangles, whose target count is `elements`.
    With `focus` ((n,) bool, within `active`), the first and last polish move only those
    vertices and the ones around the splits (the splits may be anywhere in `active`)."""
    from anisoadapt.polish import neighbourhood, polish, refine_worst

    mesh, report = polish(mesh, f, po, active=active if focus is None else focus)
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=order)
    refined_any = False
    for _ in range(po.spike_rounds):
        budget = int(max(0, elements - outside - mesh.n_triangles) // 2)  # a split adds 2 triangles
        refined, splits = refine_worst(mesh, tri_err, budget, min_angle=po.min_angle, movable=active, level=level)
        if splits == 0 or outside + refined.n_triangles > (1.0 + 0.02) * elements:
            break
        # Polish only around the new vertices (appended after the old ones).
        near = neighbourhood(refined, np.arange(mesh.n_points, refined.n_points))
        # the new vertices may move: their balls are inside the (sub-)mesh
        grown = _grown(active, refined.n_points, True)
        if grown is not None:
            near &= grown
        candidate, rep = polish(refined, f, po, active=near)
        cand_err, cand_tri = interpolation_error(candidate.points, candidate.triangles, f, order=order)
        # Kept only if better and within the quality floor (splits can make small angles).
        floor = min(po.min_angle, float(mesh.min_angles.min()))
        if cand_err >= err or candidate.min_angles.min() < floor:
            break
        refined_any = True
        active = grown
        if focus is not None:
            focus = _grown(focus, len(near), False) | near
        mesh, err, tri_err = candidate, cand_err, cand_tri
        report = report.then(rep, splits)
    if refined_any:
        candidate, rep = polish(mesh, f, po, active=active if focus is None else focus)
        cand_err, cand_tri = interpolation_error(candidate.points, candidate.triangles, f, order=order)
        if cand_err < err:
            mesh, err, tri_err = candidate, cand_err, cand_tri
            report = report.then(rep)
    return mesh, report, err, tri_err


def _hessian(f, hessian, mesh: Mesh, recovery: str) -> np.ndarray:
    from anisoadapt.recovery import recover_hessian

    x, y = mesh.points[:, 0], mesh.points[:, 1]
    if callable(hessian):
        h = np.asarray(hessian(x, y), dtype=np.float64)
        if h.shape != (mesh.n_points, 2, 2):
            raise ValueError(f"hessian(x, y) returned shape {h.shape}, expected ({mesh.n_points}, 2, 2)")
        return h
    values = np.asarray(f(x, y))
    if np.iscomplexobj(values):
        raise ValueError("f returned complex values at the mesh points; real values are required")
    values = values.astype(np.float64)
    if values.shape != x.shape:
        if values.size != 1:
            raise ValueError(f"f(x, y) returned shape {values.shape} for {x.shape[0]} points")
        values = np.full(x.shape, values.item())  # a constant
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"f is not finite at {bad.size} of the {len(values)} vertices, first at "
                         f"({x[i]:.6g}, {y[i]:.6g}): {values[i]}")
    return recover_hessian(mesh.points, mesh.triangles, values, method=recovery)


def _check_function(f, hessian):
    """(f, hessian) with an expression string parsed and hessian="exact" resolved."""
    if isinstance(f, str):
        from anisoadapt.expression import Expression

        f = Expression(f)
    if not callable(f):
        raise ValueError(f"f must be a callable f(x, y) or an expression string, got {type(f).__name__}")
    if isinstance(hessian, str) and hessian == "exact":
        exact = getattr(f, "hessian", None)
        if not callable(exact):
            raise ValueError(
                "hessian='exact' needs f with a hessian(x, y) method (an Expression); "
                f"{type(f).__name__} has none"
            )
        hessian = exact
    if not callable(hessian) and not (isinstance(hessian, str) and hessian == "recovered"):
        raise ValueError(f"hessian must be 'recovered', 'exact' or a callable, got {hessian!r}")
    return f, hessian


def _check_arguments(elements, error, iterations, mesh, domain, recovery, order, callback,
                     metric_options, remesh_options, polish_options) -> int | None:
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
        if domain is not None:
            raise ValueError("give a starting mesh or a domain, not both")
    elif domain is None:
        raise ValueError("give a starting mesh or a domain (x0, x1, y0, y1)")
    elif np.ndim(domain) != 1 or len(domain) != 4:
        raise ValueError(f"domain must be (x0, x1, y0, y1), got {domain!r}")
    from anisoadapt.recovery import METHODS

    if recovery not in METHODS:
        raise ValueError(f"recovery must be one of {', '.join(map(repr, METHODS))}, got {recovery!r}")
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


def count_for_error(mesh: Mesh, hessian: np.ndarray, error: float, max_aspect: float = 1.0e3) -> float:
    """Triangle count N whose equidistributed error gamma(N) = 2 I / (3 sqrt(3) N) is `error`.

    I is the integral of sqrt(lambda_1 lambda_2) of |H| on `mesh` with the smaller
    eigenvalue raised to lambda_2 / max_aspect^2, as `linf_metric` caps it (so that a
    rank-one Hessian, a 1D feature, does not give I = 0).
    """
    lam, _ = abs_eigen(hessian)
    capped = np.maximum(lam[:, 0], lam[:, 1] / max_aspect**2)
    integral = integral_sqrt_det(mesh, np.sqrt(capped * lam[:, 1]))
    return 2.0 * integral / (3.0 * np.sqrt(3.0) * error)


def _target_for_error(mesh, h, error, mo: MetricOptions, ro: RemeshOptions, density: float = 1.0) -> int:
    """`count_for_error` times `density` (`anisoadapt.saddle.SADDLE_DENSITY` for the rows of
    optimal saddle triangles, whose error per triangle is that fraction of the definite
    optimum's), rounded, within the remesher's limit."""
    n = density * count_for_error(mesh, h, error, mo.max_aspect)
    if not n <= 2.0 * ro.max_vertices:
        raise ValueError(
            f"error={error:g} asks for about {n:.3g} triangles, more than the "
            f"{ro.max_vertices} vertices allowed (RemeshOptions.max_vertices)"
        )
    return max(2, int(round(n)))


def ramp_target(elements: int, it: int, iterations: int) -> int:
    """Target count of iteration `it` of `iterations` on the way to `elements` triangles.

    The last SETTLE_ITERATIONS iterations (and any extra ones) are at `elements`; of the
    ones before, the last RAMP_SECOND run at elements / 4 and the others at elements / 16
    (RAMP_RATIOS), never below RAMP_FLOOR nor above `elements`: at or below RAMP_FLOOR
    every iteration is at `elements`. The metric's structure and the measured-error
    correction are found on the cheap coarse iterates (where a triangle's error reflects
    f more than the remesher's scatter of shapes), and only the settling iterations
    remesh at full size. Refining by 4 then 4 gave thinner error tails than one jump
    by 16 or steps of 2 (f2 at 100k triangles, unpolished: 256 triangles above 1.3 times
    the optimum, against 795 and 3490).
    """
    steps = iterations - SETTLE_ITERATIONS - it
    if steps <= 0 or elements <= RAMP_FLOOR:
        return elements
    ratio = RAMP_RATIOS[1] if steps <= RAMP_SECOND else RAMP_RATIOS[0]
    return int(round(max(RAMP_FLOOR, elements / ratio)))


class _Timed:
    """f, adding the wall time of its calls to `seconds`."""

    def __init__(self, f):
        self.f, self.seconds = f, 0.0

    def __call__(self, x, y):
        tic = time.perf_counter()
        try:
            return self.f(x, y)
        finally:
            self.seconds += time.perf_counter() - tic


def _lap(phases: dict, name: str, tic: float) -> float:
    """Add the time since `tic` to phases[name]; return the new tic."""
    now = time.perf_counter()
    phases[name] += now - tic
    return now


def _new_phases() -> dict:
    return dict.fromkeys(PHASES[:-1], 0.0)


def adapt(
    f,
    mesh: Mesh | None = None,
    elements: int | None = None,
    iterations: int = 15,
    hessian="recovered",
    *,
    error: float | None = None,
    domain=None,
    recovery: str = "quadratic",
    metric_options: MetricOptions | None = None,
    remesh_options: RemeshOptions | None = None,
    polish_options: PolishOptions | None = DEFAULT_POLISH,
    order: int = 16,
    error_correction: bool = True,
    ramp: bool = True,
    callback=None,
) -> AdaptResult:
    """Adapt a mesh to f for the L-infinity norm of its P1 interpolation error.

    Parameters
    ----------
    f : callable or str
        f(x, y) on numpy arrays of any shape (e.g. an `Expression`, or a
        `NodalFunction` for nodal data); a string is parsed as an `Expression`.
    mesh : Mesh, optional
        Starting mesh; default: ``rectangle(*domain, elements, cells="equilateral")``
        (rows of near-equilateral triangles; at the first ramp level above 20,000
        triangles). Give `mesh` or `domain`, not both.
    elements : int, optional
        Target number of triangles (default 1000); the metric constant k is rescaled
        each iteration so the final count lands on it.
    iterations : int
        Hessian -> metric -> remesh cycles.
    hessian : "recovered", "exact" or callable
        "recovered": from the nodal values of f (`recovery` method: "quadratic" or the
        paper's "lsq"); "exact": ``f.hessian`` (f an `Expression`); a callable
        hessian(x, y) -> (n, 2, 2) gives the exact Hessian.
    error : float, optional
        Target L-infinity error instead of a count (give `elements` or `error`): each
        iteration's target count is N = 2 I / (3 sqrt(3) error), the count whose
        equidistributed error gamma(N) is `error` (`count_for_error`, I re-estimated
        from the Hessian on the current mesh). The measured error of the result lands
        near, not on, the target: gamma(N) is the continuous optimum, and a mesh's
        error is r * gamma(N) with r about 1 to 1.4 (see the README's r column).
        Without `mesh`, the start is ``rectangle(*domain, N, cells="equilateral")``
        with N estimated on the same rectangle of 1000 triangles. From the saddle start
        (`MetricOptions.saddle_start`) N is `anisoadapt.saddle.SADDLE_DENSITY` (0.581)
        times that: the optimal saddle triangles reach the error with fewer.
    domain : (x0, x1, y0, y1), optional
        The rectangle meshed for the start when `mesh` is not given.
    metric_options, remesh_options : MetricOptions, RemeshOptions, optional
        Default remesh options: `ADAPT_REMESH_OPTIONS`, RemeshOptions() with the
        geometric edge length and without the final size splits.
    polish_options : PolishOptions or None
        Final measured-error polishing (vertex moves, splits of the worst triangles and
        collapses in the best ones, count within 2% of the target); None skips it.
    order : int
        Sampling order of the reported L-infinity error.
    error_correction : bool
        From the second iteration on, rescale the metric where the measured error is
        above or below its mean (error scales like size squared, so the metric is
        multiplied by the square root of the error ratio), so that the budget moves to
        where the error is, whatever the cause (boundary, saddles, third derivatives):
        `anisoadapt.metric.error_correction` (damping 0.5, factors within [0.8, 1.4] per
        iteration, [0.5, 4] accumulated). In the last 5 iterations the correction is frozen and each new metric is
        averaged (log-Euclidean, weight 0.3) with the previous one, so that the run
        settles.
    ramp : bool
        Above 20,000 triangles (RAMP_FLOOR), run the iterations before the last five at
        coarser counts, elements / 16 then elements / 4, never below 20,000
        (`ramp_target`; to 1M with the default 15 iterations: seven at 62,500, three at
        250,000, then up to five at 1M): the metric's structure and the error correction
        are found on cheap coarse iterates and only the settling iterations remesh at
        full size. At or below 20,000 triangles it changes nothing.
    callback : callable, optional
        Called with each `Iteration`; returning True stops the loop early.

    Returns
    -------
    AdaptResult
        With ``interrupted=True`` after Ctrl-C (KeyboardInterrupt) anywhere in the loop
        or the polishing: then the last iterate whose error was measured is returned
        at once, unpolished.

    Raises
    ------
    ValueError
        For a bad argument (named in the message), or an `error` that asks for more
        triangles than ``2 * remesh_options.max_vertices``.

    Notes
    -----
    The mesh that is polished and returned is the last iterate, unless the last is off
    the count by more than 3% or another full-size iterate with a count within 3% has an error
    times triangle count below 0.8 times the last's: then that best iterate (a safety
    net for runs that oscillate). After the requested iterations, up to 5 more run
    while the count is more than 2% off the target. Above 20,000 triangles (with `ramp`)
    the loop stops before the requested iterations once a settling iteration (one of the
    last five) leaves the count and the error within 0.1% of the previous iteration's
    (SETTLED): nothing is left to change; from the saddle start (`MetricOptions.saddle_start`)
    the loop stops at the first iteration that leaves them so.
    """
    from anisoadapt.transfer import transfer

    t_start = time.perf_counter()
    f, hessian = _check_function(f, hessian)
    elements = _check_arguments(elements, error, iterations, mesh, domain, recovery, order, callback,
                                metric_options, remesh_options, polish_options)
    for name, flag in (("error_correction", error_correction), ("ramp", ramp)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    mo = metric_options or MetricOptions()
    ro = remesh_options or ADAPT_REMESH_OPTIONS
    correction = 1.0
    history = []
    stats: dict = {}
    it = 0
    extra = 0
    scale = None
    best = None
    done = None  # (mesh, error, per-triangle error, stats) of the last row of the history
    interrupted = False
    phases = _new_phases()
    t_iter = tic = time.perf_counter()
    try:
        def schedule(n: int, k: int) -> int:
            return ramp_target(n, k, iterations) if ramp else n

        if mesh is None:
            mesh = rectangle(*domain, elements=schedule(elements, 0) if elements else START_ELEMENTS, cells=START_CELLS)
        h = _hessian(f, hessian, mesh, recovery)
        if error is not None:
            elements = _target_for_error(mesh, h, error, mo, ro)
            if domain is not None:  # start as a count budget would: from a grid of that size
                mesh = rectangle(*domain, elements=schedule(elements, 0), cells=START_CELLS)
                h = _hessian(f, hessian, mesh, recovery)
                elements = _target_for_error(mesh, h, error, mo, ro)
        saddle_metric = {}  # linf_metric's saddle options beyond MetricOptions'
        aligned = False
        density = 1.0  # the error per triangle of the mesh asked for, over the definite optimum's
        if domain is not None and mo.sign_aware and mo.saddle_start:
            found = _coherent_saddle(mesh, h)
            if found is not None:
                from anisoadapt.saddle import BOUNDARY_ERROR, SADDLE_DENSITY, saddle_rows

                density = SADDLE_DENSITY
                if error is not None:  # the count at which the optimal saddle triangles reach it
                    elements = _target_for_error(mesh, h, error, mo, ro, density)
                mesh, ramp, error_correction, aligned = saddle_rows(*domain, elements, *found), False, False, True
                h = _hessian(f, hessian, mesh, recovery)
                mo = dataclasses.replace(mo, saddle_shape=1.0)
                ro = dataclasses.replace(ro, should_smooth=False)
                saddle_metric = {"saddle_base": "positive", "boundary_error": BOUNDARY_ERROR}
        tic = _lap(phases, "hessian", tic)
        previous = None  # the previous iteration's target
        last_full = None  # (count, error) of the previous iteration if it was full-size
        while True:
            target = schedule(elements, it)
            # A count correction learnt at another ramp level does not carry over. (Compared
            # for the same budget: in error= mode the budget moves a little every iteration.)
            if it > 0 and target != schedule(elements, it - 1):
                correction = 1.0
            m = linf_metric(
                mesh, h, target * correction, mo.h_min, mo.h_max, mo.max_aspect, mo.gradation, scale=scale,
                sign_aware=mo.sign_aware, saddle_shape=mo.saddle_shape, saddle_boost=mo.saddle_boost,
                **saddle_metric,
            )
            settling = it >= iterations - SETTLE_ITERATIONS
            carried = mesh.point_data.get("metric")  # the previous metric, carried by remesh
            if settling and it > 0 and carried is not None:
                # Relaxation: weighted log-Euclidean mean with the previous metric, so that the
                # noise of a recovered Hessian does not keep reshaping the mesh at the end.
                # The previous metric is rescaled to this target first (a metric's count is
                # proportional to it), so that a ramp step is not averaged away.
                grow = target / previous if previous else 1.0
                mean_log = SETTLE_WEIGHT * _core.metric_map(pack(m), "log") + (
                    1.0 - SETTLE_WEIGHT) * _core.metric_map(carried * grow, "log")
                m = unpack(_core.metric_map(mean_log, "exp"))
            tic = _lap(phases, "metric", tic)
            old = mesh
            mesh, stats = remesh(mesh, m, ro)
            tic = _lap(phases, "remesh", tic)
            if not aligned:
                correction *= target / mesh.n_triangles
            err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=order)
            tic = _lap(phases, "error", tic)
            if error_correction and it >= 1 and not settling:
                carried = np.ones(mesh.n_points) if scale is None else transfer(old, scale, mesh.points)
                scale = np.clip(carried * error_factor(mesh, tri_err), 0.5, 4.0)
            elif scale is not None:
                scale = transfer(old, scale, mesh.points)
            tic = _lap(phases, "transfer", tic)
            h = _hessian(f, hessian, mesh, recovery)  # on the new mesh: for gamma and the next metric
            tic = _lap(phases, "hessian", tic)
            gamma = gamma_of_n(hessian_integral(mesh, h), target)
            next_elements = elements if error is None else _target_for_error(mesh, h, error, mo, ro, density)
            seconds = time.perf_counter() - t_iter
            row_phases = {**phases, "other": max(0.0, seconds - sum(phases.values()))}
            row = Iteration(it, mesh.n_triangles, mesh.n_points, err, gamma, seconds, stats, row_phases, target)
            history.append(row)
            done = (mesh, err, tri_err, stats)
            log.info("iteration %d: %d triangles (target %d), L-inf %.4g, %.3g s", it, row.triangles,
                     target, err, seconds)
            log.debug("iteration %d phases: %s", it, ", ".join(f"{k} {v:.3g} s" for k, v in row_phases.items()))
            # Remember the best iterate with the count within 3% (error x count, lower is
            # better): a safety net for functions whose recovered Hessian makes the loop oscillate.
            # Only full-size iterates count (not those of the ramp).
            score = err * mesh.n_triangles
            full = target == elements
            if full and _count_off(mesh, target) <= 0.03 and (best is None or score < best[0]):
                best = (score, mesh, err, tri_err, stats)
            previous = target
            it += 1
            if callback is not None and callback(row):
                break
            # The requested iterations, then at most 5 more while the count is off by > 2%.
            on_target = _count_off(mesh, target) <= 0.02
            if it >= iterations and (on_target or extra >= 5):
                break
            # Settled: a settling iteration (with the saddle start, any iteration) left the
            # count and the error where the previous full-size one had them (the remesher
            # found nothing to change).
            unchanged = last_full is not None and abs(mesh.n_triangles / last_full[0] - 1.0) <= SETTLED and \
                abs(err / last_full[1] - 1.0) <= SETTLED
            if full and on_target and unchanged and (aligned or (ramp and elements > RAMP_FLOOR and settling)):
                log.info("settled after %d iterations", it)
                break
            last_full = (mesh.n_triangles, err) if full else None
            if it >= iterations:
                extra += 1
            elements = next_elements
            phases = _new_phases()
            t_iter = tic = time.perf_counter()
    except KeyboardInterrupt as exc:
        interrupted = True
        if done is not None:
            mesh, err, tri_err, stats = done
        else:  # nothing measured yet: the valid mesh reached, errors unknown
            if isinstance(exc, Interrupted):
                mesh, stats = exc.mesh, exc.stats
            if mesh is None:
                raise
            err, tri_err = float("nan"), np.full(mesh.n_triangles, np.nan)
        log.warning("interrupted: returning the mesh of %d triangles reached", mesh.n_triangles)
    if not interrupted:
        last_score = err * mesh.n_triangles if _count_off(mesh, elements) <= 0.03 else np.inf
        if best is not None and best[1] is not mesh and best[0] < 0.8 * last_score:
            _, mesh, err, tri_err, stats = best
            log.info("keeping the best iterate: %d triangles, L-inf %.4g", mesh.n_triangles, err)
    report = None
    unpolished = mesh.replace(cell_data={**mesh.cell_data, "error": tri_err})
    t_polish = time.perf_counter()
    timed = _Timed(f)
    if polish_options is not None and not interrupted:
        log.info("polishing %d triangles", mesh.n_triangles)
        try:
            mesh, report, err, tri_err = _polish_stage(mesh, timed, elements, polish_options, order, tri_err)
        except KeyboardInterrupt:
            interrupted = True  # keep the unpolished iterate
            log.warning("interrupted while polishing: returning the unpolished mesh")
    summary = {k: float(sum(row.phases[k] for row in history)) for k in PHASES}
    summary["polish"] = time.perf_counter() - t_polish
    summary["polish_f"] = timed.seconds
    summary["total"] = time.perf_counter() - t_start
    mesh = mesh.replace(cell_data={**mesh.cell_data, "error": tri_err})
    return AdaptResult(mesh, history, float(err), tri_err, report, stats, unpolished, elements, summary,
                       interrupted)
