"""When `adapt` iterates at which count, and when it stops.

The last `SETTLE_ITERATIONS` iterations are the settling ones: each new metric enters
with weight `SETTLE_WEIGHT` (`anisoadapt.metric_step`) and the measured-error correction
is frozen. Above `RAMP_FLOOR` triangles the iterations before them run at coarser
counts (`ramp_target`): the metric's structure and the error correction are found on
cheap coarse iterates, and only the settling iterations remesh at full size.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

log = logging.getLogger("anisoadapt")

SETTLE_ITERATIONS = 5
SETTLE_WEIGHT = 0.3
RAMP_FLOOR = 20_000
RAMP_RATIOS = (16.0, 4.0)
RAMP_SECOND = 3
# A settling iteration that leaves the count and the error within this (relative) of the
# previous full-size iteration's has settled: the remesher found nothing to change.
SETTLED = 1e-3
# After the requested iterations, up to EXTRA_ITERATIONS more while the count is more
# than ON_TARGET off the target.
EXTRA_ITERATIONS = 5
ON_TARGET = 0.02
# The best full-size iterate is kept instead of the last when the last is more than
# BEST_COUNT off the count, or when its error times count is below BEST_MARGIN times
# the last's (a safety net for runs that oscillate).
BEST_COUNT = 0.03
BEST_MARGIN = 0.8


def ramp_target(elements: int, it: int, iterations: int) -> int:
    """Target count of iteration `it` of `iterations` on the way to `elements` triangles.

    The last SETTLE_ITERATIONS iterations (and any extra ones) are at `elements`; of the
    ones before, the last RAMP_SECOND run at elements / 4 and the others at elements / 16
    (RAMP_RATIOS), never below RAMP_FLOOR nor above `elements`: at or below RAMP_FLOOR
    every iteration is at `elements`. Refining by 4 then 4 leaves thinner error tails
    than one jump by 16 or steps of 2 (benchmarks/scale.py).
    """
    steps = iterations - SETTLE_ITERATIONS - it
    if steps <= 0 or elements <= RAMP_FLOOR:
        return elements
    ratio = RAMP_RATIOS[1] if steps <= RAMP_SECOND else RAMP_RATIOS[0]
    return int(round(max(RAMP_FLOOR, elements / ratio)))


def count_off(triangles: int, target: int) -> float:
    """Relative distance of a triangle count from the target."""
    return abs(triangles / target - 1.0)


def _relative_change(new: float, old: float) -> float:
    """|new / old - 1|, with 0 for 0 -> 0 and inf for 0 -> nonzero (a zero error is legal)."""
    if old != 0.0:
        return abs(new / old - 1.0)
    return 0.0 if new == 0.0 else math.inf


@dataclass(frozen=True)
class Schedule:
    """The target count of each iteration: `iterations` of them, ramped with `ramp`."""

    iterations: int
    ramp: bool = True

    def target(self, elements: int, it: int) -> int:
        return ramp_target(elements, it, self.iterations) if self.ramp else elements

    def settling(self, it: int) -> bool:
        return it >= self.iterations - SETTLE_ITERATIONS

    def new_level(self, elements: int, it: int) -> bool:
        """Whether iteration `it` runs at another ramp level than the one before (compared
        for the same budget: in error= mode the budget moves a little every iteration)."""
        return it > 0 and self.target(elements, it) != self.target(elements, it - 1)


class StopRule:
    """Ends the loop after the requested iterations once the count is within ON_TARGET
    (at most EXTRA_ITERATIONS more), or earlier once an iteration has settled: with
    `any_iteration` any full-size iteration, otherwise (with the ramp, above RAMP_FLOOR)
    a settling one. `reason` says which."""

    def __init__(self, schedule: Schedule, any_iteration: bool = False):
        self.schedule, self.any_iteration = schedule, any_iteration
        self.extra, self.last_full, self.reason = 0, None, None

    def done(self, it: int, triangles: int, error: float, target: int, elements: int) -> bool:
        done_iterations = it + 1
        on_target = count_off(triangles, target) <= ON_TARGET
        if done_iterations >= self.schedule.iterations and (on_target or self.extra >= EXTRA_ITERATIONS):
            self.reason = "iterations"
            return True
        full = target == elements
        unchanged = self.last_full is not None and count_off(triangles, self.last_full[0]) <= SETTLED and \
            _relative_change(error, self.last_full[1]) <= SETTLED
        may_settle = self.any_iteration or (
            self.schedule.ramp and elements > RAMP_FLOOR and self.schedule.settling(it))
        if full and on_target and unchanged and may_settle:
            self.reason = "settled"
            return True
        self.last_full = (triangles, error) if full else None
        if done_iterations >= self.schedule.iterations:
            self.extra += 1
        return False


class BestIterate:
    """The full-size iterate with the count within BEST_COUNT and the least error times
    count^rate (the invariant of an optimal mesh: `anisoadapt.norms.count_rate`): returned
    instead of the last iterate when that one is off the count, or when it beats the
    last's by the BEST_MARGIN factor."""

    def __init__(self, rate: float = 1.0):
        self.score, self.iterate, self.rate = math.inf, None, rate

    def offer(self, iterate: tuple, error: float, triangles: int, target: int, elements: int) -> None:
        score = error * triangles**self.rate
        if target == elements and count_off(triangles, target) <= BEST_COUNT and \
                (self.iterate is None or score < self.score):
            self.score, self.iterate = score, iterate

    def pick(self, last: tuple, error: float, triangles: int, elements: int) -> tuple:
        last_score = error * triangles**self.rate if count_off(triangles, elements) <= BEST_COUNT else math.inf
        if self.iterate is not None and self.iterate[0] is not last[0] and self.score < BEST_MARGIN * last_score:
            log.info("keeping the best iterate: %d triangles, L-inf %.4g", self.iterate[0].n_triangles,
                     self.iterate[1])
            return self.iterate
        return last
