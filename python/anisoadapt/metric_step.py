"""The metric step of `adapt`: Hessian -> metric -> corrections -> relaxation.

Each iteration's metric is `linf_metric` for the iteration's target count times two
corrections learnt from the previous remeshes:

- the count correction: the remesher's count over the target, so that the next metric
  asks for what lands on the target (reset at each new ramp level);
- the measured-error correction (`anisoadapt.metric.error_correction`): a per-vertex
  factor that moves the size budget to where the measured error is above its mean,
  whatever the cause (boundary, saddles, third derivatives). It accumulates over the
  iterations before the settling ones (within [0.5, 4]) and is carried to each new mesh
  by P1 interpolation.

In the settling iterations the new metric is relaxed: its weighted log-Euclidean mean
with the previous one (weight `SETTLE_WEIGHT` for the new), so that the noise of a
recovered Hessian does not keep reshaping the mesh at the end.
"""

from __future__ import annotations

import numpy as np

from anisoadapt import _core
from anisoadapt.mesh import Mesh
from anisoadapt.metric import (
    error_correction,
    gamma_of_n,
    hessian_integral,
    linf_metric,
    pack,
    predicted_error,
    predicted_triangles,
    unpack,
)
from anisoadapt.norms import size_error
from anisoadapt.options import MetricOptions
from anisoadapt.schedule import SETTLE_WEIGHT, Schedule
from anisoadapt.transfer import transfer

SCALE_BOUNDS = (0.5, 4.0)  # the accumulated measured-error correction


class MetricStep:
    """The metric of each iteration and the corrections fed back by each remesh.

    `count_correction` and `error_correction` turn the two corrections on."""

    def __init__(self, options: MetricOptions, schedule: Schedule, count_correction: bool = True,
                 error_correction: bool = True):
        self.options, self.schedule = options, schedule
        self.count_correction, self.error_correction = count_correction, error_correction
        self.correction = 1.0  # count correction
        self.scale = None  # per-vertex measured-error correction, or None
        self.previous = None  # the previous iteration's target

    def metric(self, mesh: Mesh, hessian: np.ndarray, elements: int, it: int) -> np.ndarray:
        """(n, 2, 2) metric of iteration `it` on `mesh` (its Hessian `hessian`)."""
        target = self.schedule.target(elements, it)
        if self.schedule.new_level(elements, it):
            self.correction = 1.0  # learnt at another ramp level: does not carry over
        # (a count correction learnt on a noise Hessian may ask for less than a triangle or two)
        asked = max(2.0, target * self.correction)
        m = linf_metric(mesh, hessian, asked, self.options, scale=self.scale)
        carried = mesh.point_data.get("metric")  # the previous metric, carried by remesh
        if self.schedule.settling(it) and it > 0 and carried is not None:
            # The previous metric is rescaled to this target first (a metric's count is
            # proportional to it), so that a ramp step is not averaged away.
            grow = target / self.previous if self.previous else 1.0
            mean_log = SETTLE_WEIGHT * _core.metric_map(pack(m), "log") + (
                1.0 - SETTLE_WEIGHT) * _core.metric_map(carried * grow, "log")
            m = unpack(_core.metric_map(mean_log, "exp"))
            # The mean keeps the new metric's count: relaxation changes the shape and the
            # distribution of sizes, not how many triangles are asked for (the carried
            # metric's count lags the count correction, and the lag made the count oscillate
            # where f is linear on part of the domain).
            m *= asked / predicted_triangles(mesh, m)
        self.previous = target
        return m

    def predicted_error(self, mesh: Mesh, hessian: np.ndarray, target: int) -> float:
        """The continuous model's error for `target` triangles (gamma(target) for L-infinity)."""
        if self.options.norm == np.inf:
            return gamma_of_n(hessian_integral(mesh, hessian), target)
        return predicted_error(mesh, hessian, target, options=self.options)

    def count_feedback(self, target: int, triangles: int) -> None:
        """The remesh made `triangles` for `target`."""
        if self.count_correction:
            self.correction *= target / triangles

    def error_feedback(self, old: Mesh, mesh: Mesh, triangle_error: np.ndarray, it: int) -> None:
        """Iteration `it` remeshed `old` into `mesh`, whose measured error per triangle is
        `triangle_error` (contributions, for an integral norm): update the measured-error
        correction and carry it to `mesh`."""
        if self.error_correction and it >= 1 and not self.schedule.settling(it):
            carried = np.ones(mesh.n_points) if self.scale is None else transfer(old, self.scale, mesh.points)
            factor = error_correction(mesh, size_error(triangle_error, self.options.norm))
            self.scale = np.clip(carried * factor, *SCALE_BOUNDS)
        elif self.scale is not None:
            self.scale = transfer(old, self.scale, mesh.points)
