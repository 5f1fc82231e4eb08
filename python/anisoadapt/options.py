"""Options as frozen, validated dataclasses (field names follow Omega_h's AdaptOpts)."""

from __future__ import annotations

import math

import numpy as np
from dataclasses import asdict, dataclass

from anisoadapt import _core


# RemeshOptions' string fields: the core enum each selects, and its values.
_CHOICES = {
    "swap_criterion": ("SwapCriterion", ("quality", "error")),
    "metric_interpolation": ("MetricInterpolation", ("linear", "log")),
    "edge_length": ("EdgeLength", ("mean", "geometric")),
}


@dataclass(frozen=True)
class RemeshOptions:
    """Options of one call of the C++ remesher.

    Edges are split above `max_length_desired` and collapsed below
    `min_length_desired` (metric lengths); no collapse may leave a triangle below
    `min_quality_allowed` (mean-ratio quality in the metric, 1 = equilateral).
    Smoothing moves a vertex if that improves the worst quality of its ball, or lowers
    the spring energy sum (L - 1)^2 of its edges while keeping the worst quality above
    `min_quality_smoothing` (or no lower than before); moves shorter than `min_move`
    (metric length) are not made (below it nearly every vertex creeps at every sweep).
    Each sweep visits only what changed since the previous one. The loop ends when a sweep makes
    at most `convergence_fraction` topological changes per vertex, when the changes
    (below 1% of the vertices) have not fallen for 3 sweeps ("stalled"), or after
    `max_iterations` sweeps.
    `swap_criterion` is "quality" (maximise the worse metric quality) or "error"
    (the paper's: minimise the larger interpolation-error constant).
    `metric_interpolation` gives a new or moved vertex the "linear" (default: the P1
    interpolant of the tensors, that of the Hessian for M = k|H|) or the "log"
    (log-Euclidean) mean of the metrics around it. The log mean underestimates a
    Hessian that grows across an element (a geometric mean of its eigenvalues): at 1M
    triangles from a 320x128 start, by up to 1.8 for f2.
    `edge_length` "mean" (default) measures an edge in the mean of its end metrics,
    sqrt((la^2 + lb^2) / 2) from its lengths la, lb in them: for M = k|H| that is its
    interpolation error even where |H| vanishes at one end (on the centre line of a tanh
    front the "geometric" formula (la - lb) / ln(la / lb) of Alauzet & Loseille, MMG's,
    measured such edges 0.66 for 1.49 and left r 2.54 at 1M triangles). Splits cut edges
    where the two halves measure the same in that formula.
    After the loop, every triangle whose size 3 rho^2 (rho: radius of its smallest
    enclosing disc in the metric) exceeds `max_size` has its longest side split (up to 3
    waves; 0 turns this off). The unit equilateral has size 1 and the equilateral of side
    sqrt(2), which the length band allows, size 2; for M = k|H| the size is the triangle's
    error over the unit triangle's. The default 1.5 splits the longest side of 0.4-2% of
    the triangles of `benchmarks/scale.py`'s 1M calls (tanh front r 2.105 -> 1.91,
    f2 1.83 -> 1.66).
    """

    min_length_desired: float = 1.0 / math.sqrt(2.0)
    max_length_desired: float = math.sqrt(2.0)
    min_quality_allowed: float = 0.30
    min_quality_smoothing: float = 0.50
    should_split: bool = True
    should_collapse: bool = True
    should_swap: bool = True
    should_smooth: bool = True
    max_iterations: int = 30
    convergence_fraction: float = 1e-3
    smoothing_steps: int = 2
    min_move: float = 0.02
    swap_criterion: str = "quality"
    metric_interpolation: str = "linear"
    max_vertices: int = 50_000_000
    max_size: float = 1.5
    edge_length: str = "mean"

    def __post_init__(self):
        if not (0.0 < self.min_length_desired < self.max_length_desired):
            raise ValueError(
                "need 0 < min_length_desired < max_length_desired, got "
                f"{self.min_length_desired} and {self.max_length_desired}"
            )
        for name in ("min_quality_allowed", "min_quality_smoothing"):
            if not (0.0 <= getattr(self, name) < 1.0):
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        if self.max_iterations < 0 or self.smoothing_steps < 0:
            raise ValueError(
                f"max_iterations ({self.max_iterations}) and smoothing_steps "
                f"({self.smoothing_steps}) must be >= 0"
            )
        if not (self.max_size >= 0.0):
            raise ValueError(f"max_size must be >= 0 (0: no size splits), got {self.max_size}")
        if not (self.min_move >= 0.0):
            raise ValueError(f"min_move must be >= 0, got {self.min_move}")
        if not (0.0 <= self.convergence_fraction < 1.0):
            raise ValueError(f"convergence_fraction must be in [0, 1), got {self.convergence_fraction}")
        for name, (_, allowed) in _CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"{name} must be {' or '.join(map(repr, allowed))}, got {value!r}")
        if self.max_vertices < 3:
            raise ValueError(f"max_vertices must be >= 3, got {self.max_vertices}")

    def to_core(self) -> _core.RemeshOptions:
        core = _core.RemeshOptions()
        for name, value in asdict(self).items():
            if name in _CHOICES:
                value = getattr(getattr(_core, _CHOICES[name][0]), value)
            setattr(core, name, value)
        return core


@dataclass(frozen=True)
class PolishOptions:
    """Measured-error polishing: vertices of the worst triangles are relocated to lower
    the measured maximum error over their ball; the global maximum never rises.

    `min_angle` (degrees) is the quality floor: no move may create an angle below it
    (or below the ball's current worst, if already smaller). It is 1 degree because
    anisotropic meshes need thin triangles: with 5 degrees the tanh front of
    `benchmarks/scale.py` at 1M triangles kept its worst triangles (r 1.54, against 1.30
    with 1 degree), and at 100k 1.52 against 1.15-1.21. `order` is the sampling
    order of the error evaluation used to judge moves; with `fit_order` > 0 the error
    there is interpolated from f at the `fit_order` lattice (12 evaluations per triangle
    for 4) instead of evaluating f at every sample. Each pass moves vertices of the
    triangles whose error is at least `tail` times the maximum (at most a `fraction`
    of all triangles), in `directions` directions; polishing stops after `iterations`
    passes, or once the mean of the top 1% of errors has not dropped for `patience`
    passes; then, while that lowered the sampled maximum by 1% or more, up to `restarts`
    fresh rounds start again from full steps (`adapt` makes none on a window, below).
    Then up to
    `spike_rounds` times, the longest edges of isolated error spikes (which relocation
    cannot lower) and, while the count is below the target, of the worst triangles are
    split (never more than 2% above the target count) and the mesh is polished around
    them, kept only if the maximum drops; a last polish then covers the whole mesh.
    On a mesh of more than `window` triangles all this is done on the sub-mesh of the
    balls of the vertices of its `window` worst triangles (0: the whole mesh always), so
    that polishing costs the same at any size: the maximum can then fall to about the
    level of the window's best triangles (20,000: at 1M triangles f2 r 1.228 and the front
    1.300 as with 40,000, in half the polishing time; at 100k 1.107 and 1.21 against
    1.052 and 1.15). Then up to `redistribute` times, while the
    maximum drops, edges of the triangles whose error is lowest (below 0.9 of the
    maximum) are collapsed where the triangles they make stay below 0.95 of it, and the
    splits and polishing above are run again: the freed triangles go to the worst ones
    (count within 2% of the target).
    """

    iterations: int = 200
    min_angle: float = 1.0
    order: int = 12
    fit_order: int = 4
    fraction: float = 0.3
    tail: float = 0.8
    directions: int = 8
    patience: int = 15
    spike_rounds: int = 3
    window: int = 20_000
    restarts: int = 3
    redistribute: int = 4

    def __post_init__(self):
        if self.iterations < 0:
            raise ValueError(f"iterations must be >= 0, got {self.iterations}")
        if not (0.0 <= self.min_angle < 60.0):
            raise ValueError(f"min_angle must be in [0, 60) degrees, got {self.min_angle}")
        if self.fit_order < 0 or self.fit_order > self.order:
            raise ValueError(f"fit_order must be in [0, order], got {self.fit_order}")
        if self.order < 2:
            raise ValueError(f"order must be >= 2, got {self.order}")
        if not (0.0 <= self.tail < 1.0):
            raise ValueError(f"tail must be in [0, 1), got {self.tail}")
        if not (0.0 < self.fraction <= 1.0):
            raise ValueError(f"fraction must be in (0, 1], got {self.fraction}")
        if self.spike_rounds < 0:
            raise ValueError(f"spike_rounds must be >= 0, got {self.spike_rounds}")
        for name in ("restarts", "redistribute", "window"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
        if self.patience < 1:
            raise ValueError(f"patience must be >= 1, got {self.patience}")
        if self.directions < 2:
            raise ValueError(f"directions must be >= 2, got {self.directions}")


@dataclass(frozen=True)
class MetricOptions:
    """Options of the L-infinity metric (`anisoadapt.metric.linf_metric`).

    `h_min`, `h_max` bound the sizes asked for (default: 1e-7 times the domain's
    diameter, and the diameter), `max_aspect` the ratio of a unit triangle's largest to
    smallest size, `gradation` the growth of sizes per unit of metric length along an
    edge (MMG's ``hgrad``; None: no gradation).

    With `sign_aware` (default), where det H < 0 the eigenvalues of |H| are multiplied
    by `anisoadapt.saddle.saddle_factors`: `saddle_shape` 0 (default) gives the
    rotation-robust saddle triangle (3/4 of both), 1 the optimal saddle triangle (base
    factor 3/4, the other 9/20), whose base follows the eigenvector chosen by
    `saddle_base` ("dominant": the larger |eigenvalue|; "positive"); the factors blend
    in over `saddle_transition` of the eigenvalue ratio. Where H is definite the metric
    is k|H|; ``sign_aware=False`` is k|H| everywhere. `saddle_boost` rotates the saddle
    metric hyperbolically (same error, same count) towards the metric in which the
    current mesh is unit, so that a well-oriented mesh is kept.

    `boundary_error`: along straight boundary segments the metric is raised so that a
    boundary edge at the split length has a midpoint error of at most that multiple of
    the unit triangle's error (None: no constraint).

    `saddle_start` (for `adapt` given a `domain`): where the Hessian on the start
    rectangle is one nearly constant saddle with its eigenvectors along the axes
    (`anisoadapt.saddle.coherent_saddle`), `adapt` starts from rows of optimal saddle
    triangles (`anisoadapt.saddle.saddle_rows`) and asks for them (see
    `anisoadapt.start`, which lists the options it overrides in
    `AdaptResult.overrides`).
    """

    h_min: float | None = None
    h_max: float | None = None
    max_aspect: float = 1.0e3
    gradation: float | None = 1.6
    sign_aware: bool = True
    saddle_shape: float = 0.0
    saddle_boost: bool = False
    saddle_start: bool = True
    saddle_base: str = "dominant"
    saddle_transition: float = 0.1
    boundary_error: float | None = None

    def __post_init__(self):
        for name in ("sign_aware", "saddle_boost", "saddle_start"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if isinstance(self.saddle_shape, bool) or not (
                isinstance(self.saddle_shape, (int, float, np.integer, np.floating)) and 0.0 <= self.saddle_shape <= 1.0):
            raise ValueError(f"saddle_shape must be a number in [0, 1], got {self.saddle_shape!r}")
        for name in ("h_min", "h_max", "max_aspect", "gradation"):
            v = getattr(self, name)
            optional = name != "max_aspect"
            if (v is None and not optional) or (v is not None and (
                    isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)))):
                raise ValueError(f"{name} must be a number{' or None' if optional else ''}, "
                                 f"got {type(v).__name__}")
        if not self.max_aspect >= 1.0:
            raise ValueError(f"max_aspect must be >= 1, got {self.max_aspect}")
        if self.gradation is not None and not self.gradation > 1.0:
            raise ValueError(f"gradation must be > 1 or None, got {self.gradation}")
        for name in ("h_min", "h_max"):
            v = getattr(self, name)
            if v is not None and not (v > 0.0 and np.isfinite(v)):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if self.saddle_base not in ("dominant", "positive"):
            raise ValueError(f"saddle_base must be 'dominant' or 'positive', got {self.saddle_base!r}")
        if isinstance(self.saddle_transition, bool) or not (
                isinstance(self.saddle_transition, (int, float, np.integer, np.floating))
                and 0.0 <= self.saddle_transition < 1.0):
            raise ValueError(f"saddle_transition must be in [0, 1), got {self.saddle_transition!r}")
        if self.boundary_error is not None and (isinstance(self.boundary_error, bool) or not (
                isinstance(self.boundary_error, (int, float, np.integer, np.floating))
                and np.isfinite(self.boundary_error) and self.boundary_error > 0.0)):
            raise ValueError(f"boundary_error must be a finite number > 0 or None, got {self.boundary_error!r}")
        if self.h_min is not None and self.h_max is not None and not self.h_min < self.h_max:
            raise ValueError(f"need h_min < h_max, got h_min={self.h_min}, h_max={self.h_max}")
