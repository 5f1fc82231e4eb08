"""The adaptation loop: Hessian -> metric -> remesh, iterated, then polishing."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from anisoadapt import _core
from anisoadapt.error import interpolation_error
from anisoadapt.mesh import Mesh, rectangle
from anisoadapt.metric import gamma_of_n, hessian_integral, linf_metric, pack, unpack
from anisoadapt.options import PolishOptions, RemeshOptions
from anisoadapt.polish import PolishReport, neighbourhood, polish, refine_worst
from anisoadapt.recovery import recover_hessian
from anisoadapt.remesh import remesh
from anisoadapt.transfer import transfer

log = logging.getLogger("anisoadapt")
DEFAULT_POLISH = PolishOptions()
# In the last 5 iterations each new metric enters with this weight (log-Euclidean).
SETTLE_WEIGHT = 0.3


@dataclass(frozen=True)
class MetricOptions:
    """Options of the L-infinity metric (see `linf_metric`)."""

    h_min: float | None = None
    h_max: float | None = None
    max_aspect: float = 1.0e3
    gradation: float | None = 1.6

    def __post_init__(self):
        if not self.max_aspect >= 1.0:
            raise ValueError(f"max_aspect must be >= 1, got {self.max_aspect}")
        if self.gradation is not None and not self.gradation > 1.0:
            raise ValueError(f"gradation must be > 1 or None, got {self.gradation}")
        for name in ("h_min", "h_max"):
            v = getattr(self, name)
            if v is not None and not v > 0.0:
                raise ValueError(f"{name} must be > 0, got {v}")


@dataclass
class Iteration:
    """One row of the adaptation history."""

    iteration: int
    triangles: int
    vertices: int
    error: float
    gamma: float
    seconds: float
    stats: dict = field(default_factory=dict, repr=False)


@dataclass
class AdaptResult:
    """What `adapt` returns: the final mesh, its per-triangle error and the history.

    `stats` are the last remesh call's (operation counts, metric edge-length and quality
    histograms); `unpolished` is the mesh before polishing, with its per-triangle error.
    """

    mesh: Mesh
    history: list
    error: float
    triangle_error: np.ndarray
    polish: PolishReport | None = None
    stats: dict = field(default_factory=dict)
    unpolished: Mesh | None = None

    def to_meshio(self):
        return self.mesh.to_meshio()


def _error_factor(mesh: Mesh, tri_err: np.ndarray, damping: float = 0.5) -> np.ndarray:
    """Per-vertex metric factor (e_v / geometric mean of e)^damping, e_v the vertex's worst
    triangle error averaged with its neighbours', clipped to [0.8, 1.4]."""
    n = mesh.n_points
    ev = np.zeros(n)
    np.maximum.at(ev, mesh.triangles.ravel(), np.repeat(tri_err, 3))
    e = mesh.edges
    deg = np.bincount(e.ravel(), minlength=n) + 1.0
    smooth = ev + np.bincount(e[:, 0], ev[e[:, 1]], n) + np.bincount(e[:, 1], ev[e[:, 0]], n)
    ev = smooth / deg
    ref = np.exp(np.mean(np.log(np.maximum(ev, 1e-300))))
    return np.clip((np.maximum(ev, 1e-300) / ref) ** damping, 0.8, 1.4)


def _count_off(mesh: Mesh, elements: int) -> float:
    """Relative distance of the triangle count from the target."""
    return abs(mesh.n_triangles / elements - 1.0)


def _polish_stage(mesh: Mesh, f, elements: int, po: PolishOptions, order: int):
    """Polish; then split the worst triangles' edges (spikes, and the budget left) and
    polish around them, kept only if the maximum drops and no angle falls below the
    floor (min_angle, or the mesh's smallest if already below); then a last global polish."""
    mesh, report = polish(mesh, f, po)
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=order)
    refined_any = False
    for _ in range(po.spike_rounds):
        budget = int(max(0, elements - mesh.n_triangles) // 2)  # a split adds 2 triangles
        refined, splits = refine_worst(mesh, tri_err, budget, min_angle=po.min_angle)
        if splits == 0 or refined.n_triangles > (1.0 + 0.02) * elements:
            break
        # Polish only around the new vertices (appended after the old ones).
        near = neighbourhood(refined, np.arange(mesh.n_points, refined.n_points))
        candidate, rep = polish(refined, f, po, active=near)
        cand_err, cand_tri = interpolation_error(candidate.points, candidate.triangles, f, order=order)
        # Kept only if better and within the quality floor (splits can make small angles).
        floor = min(po.min_angle, float(mesh.min_angles.min()))
        if cand_err >= err or candidate.min_angles.min() < floor:
            break
        refined_any = True
        mesh, err, tri_err = candidate, cand_err, cand_tri
        report = report.then(rep, splits)
    if refined_any:
        candidate, rep = polish(mesh, f, po)
        cand_err, cand_tri = interpolation_error(candidate.points, candidate.triangles, f, order=order)
        if cand_err < err:
            mesh, err, tri_err = candidate, cand_err, cand_tri
            report = report.then(rep)
    return mesh, report, err, tri_err


def _hessian(f, hessian, mesh: Mesh, recovery: str) -> np.ndarray:
    x, y = mesh.points[:, 0], mesh.points[:, 1]
    if callable(hessian):
        h = np.asarray(hessian(x, y), dtype=np.float64)
        if h.shape != (mesh.n_points, 2, 2):
            raise ValueError(f"hessian(x, y) returned shape {h.shape}, expected ({mesh.n_points}, 2, 2)")
        return h
    if hessian != "recovered":
        raise ValueError(f"hessian must be 'recovered' or a callable, got {hessian!r}")
    return recover_hessian(mesh.points, mesh.triangles, np.asarray(f(x, y), dtype=np.float64), method=recovery)


def adapt(
    f,
    mesh: Mesh | None = None,
    elements: int = 1000,
    iterations: int = 15,
    hessian="recovered",
    *,
    domain=None,
    recovery: str = "quadratic",
    metric_options: MetricOptions | None = None,
    remesh_options: RemeshOptions | None = None,
    polish_options: PolishOptions | None = DEFAULT_POLISH,
    order: int = 16,
    error_correction: bool = True,
    callback=None,
) -> AdaptResult:
    """Adapt a mesh to f for the L-infinity norm of its P1 interpolation error.

    Parameters
    ----------
    f : callable
        f(x, y) on numpy arrays of any shape.
    mesh : Mesh, optional
        Starting mesh; default: ``rectangle(*domain, elements)``.
    elements : int
        Target number of triangles; the metric constant k is rescaled each iteration so
        the final count lands on it.
    iterations : int
        Hessian -> metric -> remesh cycles.
    hessian : "recovered" or callable
        "recovered": from the nodal values of f (`recovery` method: "quadratic" or the
        paper's "lsq"); a callable hessian(x, y) -> (n, 2, 2) gives the exact Hessian.
    polish_options : PolishOptions or None
        Final measured-error polishing at fixed count; None skips it.
    order : int
        Sampling order of the reported L-infinity error.
    error_correction : bool
        From the second iteration on, rescale the metric where the measured error is
        above or below its mean (error scales like size squared, so the metric is
        multiplied by the square root of the error ratio), so that the budget moves to
        where the error is, whatever the cause (boundary, saddles, third derivatives).
        In the last 5 iterations the correction is frozen and each new metric is
        averaged (log-Euclidean, weight 0.3) with the previous one, so that the run
        settles.
    callback : callable, optional
        Called with each `Iteration`; returning True stops the loop early.

    Returns
    -------
    AdaptResult

    Notes
    -----
    The mesh that is polished and returned is the last iterate, unless the last is off
    the count by more than 3% or another iterate with a count within 3% has an error
    times triangle count below 0.8 times the last's: then that best iterate (a safety
    net for runs that oscillate). After the requested iterations, up to 5 more run
    while the count is more than 2% off the target.
    """
    if not (isinstance(elements, (int, np.integer)) or float(elements).is_integer()) or elements < 2:
        raise ValueError(f"elements must be an integer >= 2, got {elements}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    if mesh is None:
        if domain is None:
            raise ValueError("give a starting mesh or a domain (x0, x1, y0, y1)")
        mesh = rectangle(*domain, elements=elements)
    mo = metric_options or MetricOptions()
    ro = remesh_options or RemeshOptions()
    correction = 1.0
    history = []
    stats: dict = {}
    it = 0
    extra = 0
    scale = None
    old = mesh
    best = None
    h = _hessian(f, hessian, mesh, recovery)
    while True:
        t0 = time.perf_counter()
        m = linf_metric(
            mesh, h, elements * correction, mo.h_min, mo.h_max, mo.max_aspect, mo.gradation, scale=scale
        )
        settling = it >= iterations - 5
        carried = mesh.point_data.get("metric")  # the previous metric, carried by remesh
        if settling and it > 0 and carried is not None:
            # Relaxation: weighted log-Euclidean mean with the previous metric, so that the
            # noise of a recovered Hessian does not keep reshaping the mesh at the end.
            mean_log = SETTLE_WEIGHT * _core.metric_map(pack(m), "log") + (1.0 - SETTLE_WEIGHT) * _core.metric_map(
                carried, "log"
            )
            m = unpack(_core.metric_map(mean_log, "exp"))
        old = mesh
        mesh, stats = remesh(mesh, m, ro)
        correction *= elements / mesh.n_triangles
        err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=order)
        if error_correction and it >= 1 and not settling:
            carried = np.ones(mesh.n_points) if scale is None else transfer(old, scale, mesh.points)
            scale = np.clip(carried * _error_factor(mesh, tri_err), 0.5, 4.0)
        elif scale is not None:
            scale = transfer(old, scale, mesh.points)
        h = _hessian(f, hessian, mesh, recovery)  # on the new mesh: for gamma and the next metric
        gamma = gamma_of_n(hessian_integral(mesh, h), elements)
        row = Iteration(it, mesh.n_triangles, mesh.n_points, err, gamma, time.perf_counter() - t0, stats)
        history.append(row)
        log.info("iteration %d: %d triangles, L-inf %.4g", it, row.triangles, err)
        # Remember the best iterate with the count within 3% (error x count, lower is
        # better): a safety net for functions whose recovered Hessian makes the loop oscillate.
        score = err * mesh.n_triangles
        if _count_off(mesh, elements) <= 0.03 and (best is None or score < best[0]):
            best = (score, mesh, err, tri_err, stats)
        it += 1
        if callback is not None and callback(row):
            break
        # The requested iterations, then at most 5 more while the count is off by > 2%.
        on_target = _count_off(mesh, elements) <= 0.02
        if it >= iterations and (on_target or extra >= 5):
            break
        if it >= iterations:
            extra += 1
    last_score = err * mesh.n_triangles if _count_off(mesh, elements) <= 0.03 else np.inf
    if best is not None and best[1] is not mesh and best[0] < 0.8 * last_score:
        _, mesh, err, tri_err, stats = best
        log.info("keeping the best iterate: %d triangles, L-inf %.4g", mesh.n_triangles, err)
    report = None
    unpolished = mesh.replace(cell_data={**mesh.cell_data, "error": tri_err})
    if polish_options is not None:
        mesh, report, err, tri_err = _polish_stage(mesh, f, elements, polish_options, order)
    mesh = mesh.replace(cell_data={**mesh.cell_data, "error": tri_err})
    return AdaptResult(mesh, history, float(err), tri_err, report, stats, unpolished)
