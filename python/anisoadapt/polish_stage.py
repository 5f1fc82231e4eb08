"""The polishing stage of `adapt`: measured-error vertex moves (`anisoadapt.polish`), then
splits of the worst triangles and redistribution rounds that move triangles from the best
to the worst, each kept only if the measured maximum drops. Large meshes are polished on
the window around their worst triangles (`anisoadapt.polish.window`), stitched back.
For an Lp norm or the H1 seminorm only the vertex moves run, on the whole mesh, judged on
the sum of the triangles' contributions (`anisoadapt.polish.polish(norm=...)`): the
splits and the redistribution rounds judge the maximum. The count does not change."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from anisoadapt.error import interpolation_error
from anisoadapt.mesh import Mesh
from anisoadapt.options import PolishOptions
from anisoadapt.polish import coarsen_best, neighbourhood, polish, polish_threads, refine_worst, window
from anisoadapt.sampling import SplitCalls

log = logging.getLogger("anisoadapt")
# The polished count stays within this of the target (splits never go above, rounds of
# collapses never below).
COUNT_TOLERANCE = 0.02


def run_polish(mesh: Mesh, f, elements: int, options: PolishOptions, order: int, err: float,
               tri_err: np.ndarray, norm=np.inf, threads: int = 1):
    """`polish_stage`, timed, stopped by Ctrl-C: (mesh, report, error, per-triangle error,
    interrupted, seconds, seconds spent evaluating f), the errors in `norm` (as
    `interpolation_error` gives them). Interrupted, the input mesh is returned with its
    error `err`, `tri_err` (`report` None). The passes run on ``options.threads`` threads,
    or `threads` when that is 0; a thread-safe f (``f.thread_safe``) is evaluated on as many
    where its batches are large (`anisoadapt.sampling.SplitCalls`; the same values)."""
    tic = time.perf_counter()
    log.info("polishing %d triangles", mesh.n_triangles)
    threads = options.threads or threads
    options = dataclasses.replace(options, threads=threads)
    if getattr(f, "thread_safe", False) is not True:
        threads = 1
    with ThreadPoolExecutor(threads) if threads > 1 else contextlib.nullcontext() as pool:
        timed = Timed(SplitCalls(f, pool, threads) if pool else f)
        try:
            mesh, report, err, tri_err = polish_stage(mesh, timed, elements, options, order, tri_err, norm)
            interrupted = False
        except KeyboardInterrupt:
            log.warning("interrupted while polishing: returning the unpolished mesh")
            report, interrupted = None, True
    return mesh, report, err, tri_err, interrupted, time.perf_counter() - tic, timed.seconds


def polish_stage(mesh: Mesh, f, elements: int, po: PolishOptions, order: int, tri_err=None, norm=np.inf):
    """Polish; then split the worst triangles' edges (spikes, and the budget left) and
    polish around them, kept only if the maximum drops and no angle falls below the
    floor (min_angle, or the mesh's smallest if already below); then a last global polish.

    Above `po.window` triangles (with their per-triangle error `tri_err`) this is done on
    the `anisoadapt.polish.window` of the `po.window` worst triangles, stitched back.

    For an Lp `norm` (p >= 1) or "h1": the vertex moves only, on the whole mesh (see the
    module), and above `po.window` triangles one round of them, no restarts (as on the
    L-infinity windows); returns (mesh, report, error in that norm, per-triangle
    contributions)."""
    if norm != np.inf:
        if po.window and mesh.n_triangles > po.window:
            # Every triangle counts in the sum, so no window; but restarts cost about 2.5
            # times the first round for little: L2 adapt of f1 at 100k (8 directions),
            # polishing 78.5 s and L2 x 0.946 with restarts, 23.0 s and x 0.964 without.
            # With lp_directions 4 as well the whole adapt took 1.03 times the L-infinity
            # one (21.8 s against 21.1 s; benchmarks/norms.py --time 100000).
            po = dataclasses.replace(po, restarts=0)
        mesh, report = polish(mesh, f, po, norm=norm)
        err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=order, norm=norm)
        return mesh, report, err, tri_err
    if po.window and tri_err is not None and mesh.n_triangles > po.window:
        # Restarts are for whole meshes: on a window they cost about as much again as the
        # rest of the polishing for a gain under 1%.
        po = dataclasses.replace(po, restarts=0)
        part = window(mesh, tri_err, po.window)
        outside = mesh.n_triangles - part.sub.n_triangles
        level = float(np.quantile(tri_err, 0.99))  # the spikes' reference: the whole mesh's
        sub, report, _, sub_err, origin = _redistribute(part.sub, f, elements, po, order, part.active, level,
                                                        outside, local=True)
        mesh, tri_err = part.stitch(sub, sub_err, origin)
        return mesh, report, float(tri_err.max()), tri_err
    return _redistribute(mesh, f, elements, po, order)[:4]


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
    A round is kept only if the maximum drops and the count stays within COUNT_TOLERANCE
    of `elements` (or no further below than before the round): where the error is zero
    (f linear on part of the domain) collapses are free and splits gain nothing.
    With `local` (adapt's window), a round polishes only around its collapses and splits
    (polishing a whole window every round costs several times more for little gain; on
    whole meshes the global polish is worth it).
    Returns `_polish_part`'s tuple and `origin`: each final vertex's index in the input
    mesh, or -1 for a new one."""
    origin = np.arange(mesh.n_points)
    mesh, report, err, tri_err = _polish_part(mesh, f, elements, po, order, active, level, outside)
    origin, active = _grown(origin, mesh.n_points, -1), _grown(active, mesh.n_points, True)
    for _ in range(po.redistribute):
        coarse, done, kept, keeps = coarsen_best(mesh, f, tri_err, err, min_angle=po.min_angle, order=order,
                                                 movable=active, threads=polish_threads(po))
        if done == 0:
            break
        c_active = None if active is None else active[kept]
        near = None  # local: polished around the collapses and the splits only
        if local:
            near = neighbourhood(coarse, keeps)
            if c_active is not None:
                near &= c_active
        cand, rep, c_err, c_tri = _polish_part(coarse, f, elements, po, order, c_active, level, outside, near)
        floor = min(outside + mesh.n_triangles, (1.0 - COUNT_TOLERANCE) * elements)
        if not (c_err < err and outside + cand.n_triangles >= floor):
            break
        origin = _grown(origin[kept], cand.n_points, -1)
        active = _grown(c_active, cand.n_points, True)
        mesh, err, tri_err = cand, c_err, c_tri
        report = report.then(rep, collapses=done)
    return mesh, report, err, tri_err, origin


def _polish_part(mesh: Mesh, f, elements: int, po: PolishOptions, order: int, active=None, level=None,
                 outside: int = 0, focus=None):
    """`polish_stage` on a mesh whose `active` vertices (default: all) may move; spikes
    are measured against `level` (default: the 99% quantile of the mesh's errors). The
    mesh is part of one with `outside` more triangles, whose target count is `elements`.
    With `focus` ((n,) bool, within `active`), the first and last polish move only those
    vertices and the ones around the splits (the splits may be anywhere in `active`)."""
    mesh, report = polish(mesh, f, po, active=active if focus is None else focus)
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=order, threads=polish_threads(po))
    refined_any = False
    for _ in range(po.spike_rounds):
        budget = int(max(0, elements - outside - mesh.n_triangles) // 2)  # a split adds 2 triangles
        refined, splits = refine_worst(mesh, tri_err, budget, min_angle=po.min_angle, movable=active, level=level)
        if splits == 0 or outside + refined.n_triangles > (1.0 + COUNT_TOLERANCE) * elements:
            break
        # Polish only around the new vertices (appended after the old ones).
        near = neighbourhood(refined, np.arange(mesh.n_points, refined.n_points))
        # the new vertices may move: their balls are inside the (sub-)mesh
        grown = _grown(active, refined.n_points, True)
        if grown is not None:
            near &= grown
        candidate, rep = polish(refined, f, po, active=near)
        cand_err, cand_tri = interpolation_error(candidate.points, candidate.triangles, f, order=order,
                                                 threads=polish_threads(po))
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
        cand_err, cand_tri = interpolation_error(candidate.points, candidate.triangles, f, order=order,
                                                 threads=polish_threads(po))
        if cand_err < err:
            mesh, err, tri_err = candidate, cand_err, cand_tri
            report = report.then(rep)
    return mesh, report, err, tri_err


class Timed:
    """f, adding the wall time of its calls to `seconds`."""

    def __init__(self, f):
        self.f, self.seconds = f, 0.0

    def __call__(self, x, y):
        tic = time.perf_counter()
        try:
            return self.f(x, y)
        finally:
            self.seconds += time.perf_counter() - tic

    def __getattr__(self, name):
        # f's other attributes (an Expression's exact gradient, for the H1 error), untimed
        return getattr(self.f, name)
