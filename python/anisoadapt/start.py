"""The start of `adapt`: which mesh, which budget, and which options the start overrides.

Without a start mesh `adapt` meshes its `domain` at the first ramp level's count: a
rectangle (x0, x1, y0, y1) with rows of near-equilateral triangles (`START_CELLS`; from
right-triangle cells the remesher keeps right triangles wherever the metric is uniform
enough), a `Domain` with `anisoadapt.meshing.mesh_domain` (CGAL's constrained Delaunay
mesher, boundary vertices on the curves). A start mesh given with a `Domain` is used as it
is; the loop keeps it on the domain's curves (`Start.domain`).

The saddle start (`MetricOptions.saddle_start`, with a `domain`): where the Hessian on the
start rectangle is one nearly constant saddle with its eigenvectors along the axes
(`anisoadapt.saddle.coherent_saddle`), the start is rows of the optimal saddle triangle
(`anisoadapt.saddle.saddle_rows`) and the metric asks for that triangle (`saddle_shape`
1, bases along the positive eigenvector, `boundary_error` keeping the rows' sides as
built). The mesh is then unit in the metric, and the stages that would move it away from
the optimum are off: metric smoothing (it moves vertices towards metric-equilateral
triangles, not least-error ones), the measured-error and count corrections and the ramp;
the loop stops at the first iteration that changes nothing. Every option it overrides
is logged and listed in `Start.overrides` (`AdaptResult.overrides`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from anisoadapt.domain import Domain
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.meshing import mesh_domain
from anisoadapt.metric import abs_eigen, capped_eigenvalues, integral_sqrt_det, predicted_error
from anisoadapt.norms import H1, check_norm
from anisoadapt.options import MetricOptions, RemeshOptions
from anisoadapt.problem import Problem
from anisoadapt.saddle import BOUNDARY_ERROR, SADDLE_DENSITY, coherent_saddle, saddle_rows
from anisoadapt.schedule import Schedule

log = logging.getLogger("anisoadapt")

# In error= mode without a start mesh, the count is first estimated on a grid this size.
START_ELEMENTS = 1000
START_CELLS = "equilateral"


def count_for_error(mesh: Mesh, hessian: np.ndarray, error: float, max_aspect: float | None = None, *,
                    norm=None, options: MetricOptions | None = None) -> float:
    """Triangle count N whose predicted error in `norm` is `error`.

    For L-infinity (the default, or `options.norm`) the equidistributed error
    gamma(N) = 2 I / (3 sqrt(3) N), with I the integral of sqrt(lambda_1 lambda_2) of |H| on
    `mesh` with the smaller eigenvalue raised to the larger / max_aspect^2, as `linf_metric`
    caps it (so that a rank-one Hessian, a 1D feature, does not give I = 0). For Lp and H1,
    `anisoadapt.metric.predicted_error`, which falls as 1/N (Lp) and 1/sqrt(N) (H1).

    Parameters
    ----------
    mesh : Mesh
    hessian : (n, 2, 2) at the vertices
    error : float > 0
        The target, in `norm`.
    max_aspect : float, optional
        Overrides `options.max_aspect` (default 1e3).
    norm : inf, p >= 1 or "h1", optional
        Default `options.norm`.
    options : MetricOptions, optional
        Default ``MetricOptions()``.

    Returns
    -------
    count : float
    """
    opts = options or MetricOptions()
    if max_aspect is not None:
        opts = dataclasses.replace(opts, max_aspect=max_aspect)
    norm = opts.norm if norm is None else check_norm(norm)
    if not (np.isfinite(error) and error > 0.0):
        raise ValueError(f"error must be a finite number > 0, got {error}")
    if norm != math.inf:
        at_one = predicted_error(mesh, hessian, 1.0, norm, opts)
        return (at_one / error) ** 2 if norm == H1 else at_one / error
    lam, _ = abs_eigen(hessian)
    small, big = capped_eigenvalues(lam, opts.max_aspect)
    integral = integral_sqrt_det(mesh, np.sqrt(small * big))
    return 2.0 * integral / (3.0 * np.sqrt(3.0) * error)


@dataclass(frozen=True)
class Budget:
    """The count asked for: `elements`, or (with `error`) the count whose predicted error in
    the norm of `options` is `error` (`count_for_error`), times `density` (the error per
    triangle of the triangles asked for over the definite optimum's), re-estimated on each
    mesh, within the remesher's limit."""

    elements: int | None
    error: float | None
    options: MetricOptions
    max_vertices: int
    density: float = 1.0

    def count(self, mesh: Mesh, hessian: np.ndarray) -> int:
        if self.error is None:
            return self.elements
        n = self.density * count_for_error(mesh, hessian, self.error, options=self.options)
        if not n <= 2.0 * self.max_vertices:
            raise ValueError(
                f"error={self.error:g} asks for about {n:.3g} triangles, more than the "
                f"{self.max_vertices} vertices allowed (RemeshOptions.max_vertices)"
            )
        return max(2, int(round(n)))


@dataclass
class Start:
    """What the loop starts from: the mesh and its Hessian, the budget and its first
    count, the options and schedule in force, and what the start changed."""

    mesh: Mesh
    hessian: np.ndarray
    budget: Budget
    elements: int
    metric_options: MetricOptions
    remesh_options: RemeshOptions
    schedule: Schedule
    error_correction: bool
    aligned: bool = False  # rows of optimal saddle triangles: kept as built
    overrides: dict = field(default_factory=dict)
    domain: Domain | None = None  # the geometry the remesher keeps the mesh on


def start_mesh(domain, elements: int) -> Mesh:
    """The start mesh of `domain` (a rectangle (x0, x1, y0, y1) or a `Domain`) at about
    `elements` triangles."""
    if isinstance(domain, Domain):
        return mesh_domain(domain, elements=elements)
    return rectangle(*domain, elements=elements, cells=START_CELLS)


def choose_start(problem: Problem, mesh: Mesh | None, domain, budget: Budget, schedule: Schedule,
                 mo: MetricOptions, ro: RemeshOptions, error_correction: bool) -> Start:
    """The start of `adapt` (see the module's docstring)."""
    given = mesh is not None
    if not given:
        first = schedule.target(budget.elements, 0) if budget.elements else START_ELEMENTS
        mesh = start_mesh(domain, first)
    h = problem.hessian(mesh)
    elements = budget.count(mesh, h)
    if budget.error is not None and not given:  # start as a count budget would
        mesh = start_mesh(domain, schedule.target(elements, 0))
        h = problem.hessian(mesh)
        elements = budget.count(mesh, h)
    geometry = domain if isinstance(domain, Domain) else None
    start = Start(mesh, h, budget, elements, mo, ro, schedule, error_correction, domain=geometry)
    if not given and geometry is None and mo.sign_aware and mo.saddle_start:
        lumped = np.bincount(mesh.triangles.ravel(), np.repeat(np.abs(mesh.areas) / 3.0, 3), mesh.n_points)
        found = coherent_saddle(h, lumped)
        if found is not None:
            start = _saddle_start(start, problem, domain, found)
    return start


def _saddle_start(start: Start, problem: Problem, domain, found: tuple[int, float]) -> Start:
    axis, ratio = found
    log.info("the Hessian is one saddle (positive eigenvector along %s, ratio %.3g): starting from "
             "rows of optimal saddle triangles", "xy"[axis], ratio)
    budget = dataclasses.replace(start.budget, density=SADDLE_DENSITY)
    elements = budget.count(start.mesh, start.hessian)  # where the optimal triangles reach the error
    mesh = saddle_rows(*domain, elements, axis, ratio)
    metric = {"saddle_shape": 1.0, "saddle_base": "positive", "boundary_error": BOUNDARY_ERROR}
    overrides = {"start": "saddle rows", "ramp": False, "error_correction": False, "count_correction": False,
                 "stop": "first unchanged iteration", "remesh_options.should_smooth": False,
                 **{f"metric_options.{k}": v for k, v in metric.items()}}
    log.info("the saddle start overrides: %s", ", ".join(f"{k}={v}" for k, v in overrides.items()))
    return Start(mesh, problem.hessian(mesh), budget, elements, dataclasses.replace(start.metric_options, **metric),
                 dataclasses.replace(start.remesh_options, should_smooth=False),
                 dataclasses.replace(start.schedule, ramp=False), False, True, overrides)
