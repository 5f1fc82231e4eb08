"""Options as frozen, validated dataclasses (field names follow Omega_h's AdaptOpts)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from anisoadapt import _core


@dataclass(frozen=True)
class RemeshOptions:
    """Options of one call of the C++ remesher.

    Edges are split above `max_length_desired` and collapsed below
    `min_length_desired` (metric lengths); no collapse may leave a triangle below
    `min_quality_allowed` (mean-ratio quality in the metric, 1 = equilateral).
    `swap_criterion` is "quality" (maximise the worse metric quality) or "error"
    (the paper's: minimise the larger interpolation-error constant).
    """

    min_length_desired: float = 1.0 / math.sqrt(2.0)
    max_length_desired: float = math.sqrt(2.0)
    min_quality_allowed: float = 0.30
    should_split: bool = True
    should_collapse: bool = True
    should_swap: bool = True
    should_smooth: bool = True
    max_iterations: int = 30
    smoothing_steps: int = 2
    swap_criterion: str = "quality"
    max_vertices: int = 50_000_000

    def __post_init__(self):
        if not (0.0 < self.min_length_desired < self.max_length_desired):
            raise ValueError(
                "need 0 < min_length_desired < max_length_desired, got "
                f"{self.min_length_desired} and {self.max_length_desired}"
            )
        if not (0.0 <= self.min_quality_allowed < 1.0):
            raise ValueError(f"min_quality_allowed must be in [0, 1), got {self.min_quality_allowed}")
        if self.max_iterations < 0 or self.smoothing_steps < 0:
            raise ValueError(
                f"max_iterations ({self.max_iterations}) and smoothing_steps "
                f"({self.smoothing_steps}) must be >= 0"
            )
        if self.swap_criterion not in ("quality", "error"):
            raise ValueError(f"swap_criterion must be 'quality' or 'error', got {self.swap_criterion!r}")
        if self.max_vertices < 3:
            raise ValueError(f"max_vertices must be >= 3, got {self.max_vertices}")

    def to_core(self) -> _core.RemeshOptions:
        core = _core.RemeshOptions()
        for name, value in asdict(self).items():
            if name == "swap_criterion":
                value = getattr(_core.SwapCriterion, value)
            setattr(core, name, value)
        return core


@dataclass(frozen=True)
class PolishOptions:
    """Measured-error polishing: vertices of the worst triangles are relocated to lower
    the measured maximum error over their ball; the global maximum never rises.

    `min_angle` (degrees) is the quality floor: no move may create an angle below it
    (or below the ball's current worst, if already smaller). `order` is the sampling
    order of the error evaluation used to judge moves.
    """

    iterations: int = 60
    min_angle: float = 5.0
    order: int = 10
    fraction: float = 0.15
    directions: int = 8

    def __post_init__(self):
        if self.iterations < 0:
            raise ValueError(f"iterations must be >= 0, got {self.iterations}")
        if not (0.0 <= self.min_angle < 60.0):
            raise ValueError(f"min_angle must be in [0, 60) degrees, got {self.min_angle}")
        if self.order < 2:
            raise ValueError(f"order must be >= 2, got {self.order}")
        if not (0.0 < self.fraction <= 1.0):
            raise ValueError(f"fraction must be in (0, 1], got {self.fraction}")
        if self.directions < 2:
            raise ValueError(f"directions must be >= 2, got {self.directions}")
