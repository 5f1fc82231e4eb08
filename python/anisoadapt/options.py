"""Options as frozen, validated dataclasses (field names follow Omega_h's AdaptOpts).

Every field declares its type by its annotation (bool, int, float or str, optionally
``| None``) and one line of help in ``field(metadata={"help": ...})``; `field_specs`
reads both, and `check_fields` checks every value against them when an options object
is built: a wrong type raises `OptionTypeError` naming the field and the value. Numpy
integer and float scalars are accepted (and stored as Python ints and floats), bool is
not an int, an int is a float, and a float field is finite unless its metadata says
``"finite": False``. Each class's ``__post_init__`` then checks the ranges and the
relations between fields. The command line builds its flags from the same specs
(`anisoadapt.cli`), with the optional metadata ``"flag"`` (the flag's name when it is not
the field's) and ``"choices"`` (the values a str field allows).

A field may also be a union of scalars (``float | str``) if its metadata gives a
``"convert"`` function: it maps an accepted value (or its text, for the command line) to
the stored one and returns None for anything else, and ``"requirement"`` says what is
accepted (for the messages). `MetricOptions.norm` is one.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import asdict, dataclass, field

import numpy as np

from anisoadapt import _core
from anisoadapt.norms import H1, parse_norm

_SCALARS = (bool, int, float, str)
_KINDS = {bool: "True or False", int: "an integer", float: "a number", str: "a string"}


class OptionTypeError(TypeError, ValueError):
    """An option field given a value of the wrong type. Also a ValueError, so that it is
    bad input like the range errors (the command line reports both in one line)."""


@dataclass(frozen=True)
class FieldSpec:
    """One option field as `field_specs` reads it: `type` is bool, int, float or str,
    `optional` whether None is allowed; the other attributes come from its metadata."""

    name: str
    type: type | tuple[type, ...]
    optional: bool
    default: object
    help: str
    flag: str | None = None
    choices: tuple | None = None
    minimum: int | None = None
    finite: bool = True
    convert: typing.Callable | None = None
    requirement: str | None = None
    metavar: str | None = None


def _opt(default, help: str, **metadata):
    """A dataclass field with its help line (and any other metadata of `FieldSpec`)."""
    return field(default=default, metadata={"help": help, **metadata})


def _scalar_type(hint) -> tuple[type | tuple[type, ...], bool] | None:
    """(bool/int/float/str, optional) for an annotation such as ``float | None``, a tuple of
    them for a union of scalars (``float | str``), else None."""
    args = typing.get_args(hint) or (hint,)
    optional = type(None) in args
    rest = tuple(a for a in args if a is not type(None))
    if rest and all(a in _SCALARS for a in rest):
        return (rest[0] if len(rest) == 1 else rest), optional
    return None


@functools.cache
def field_specs(cls) -> tuple[FieldSpec, ...]:
    """The `FieldSpec` of every field of an options dataclass with a scalar annotation,
    in declaration order (a field of another type is left to its class's checks)."""
    hints = typing.get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        kind = _scalar_type(hints[f.name])
        if kind is None:
            continue
        meta = f.metadata
        if isinstance(kind[0], tuple) and "convert" not in meta:
            raise TypeError(f"{cls.__name__}.{f.name}: a union of scalars needs a 'convert' function")
        specs.append(FieldSpec(f.name, kind[0], kind[1], f.default, meta.get("help", ""), meta.get("flag"),
                               meta.get("choices"), meta.get("minimum"), meta.get("finite", True),
                               meta.get("convert"), meta.get("requirement"), meta.get("metavar")))
    return tuple(specs)


def _converted(spec: FieldSpec, value):
    """`value` as the field's type (numpy scalars to Python ones), or None if it is not one."""
    if spec.convert is not None:
        return spec.convert(value)
    if spec.type is bool:
        return bool(value) if isinstance(value, (bool, np.bool_)) else None
    if isinstance(value, (bool, np.bool_)):
        return None  # bool is not a number here
    if spec.type is int:
        return int(value) if isinstance(value, (int, np.integer)) else None
    if spec.type is float:
        return float(value) if isinstance(value, (int, float, np.integer, np.floating)) else None
    return value if isinstance(value, str) else None


def _show(value) -> str:
    """repr, but a numpy scalar as its number (numpy 2 writes np.float64(1.0))."""
    return str(value) if isinstance(value, np.generic) else repr(value)


def _requirement(spec: FieldSpec) -> str:
    if spec.requirement is not None:
        text = spec.requirement
    elif spec.choices is not None:
        text = " or ".join(map(repr, spec.choices))
    else:
        text = _KINDS[spec.type] + ("" if spec.minimum is None else f" >= {spec.minimum}")
    return text + (" or None" if spec.optional else "")


def _of_types(spec: FieldSpec, value) -> bool:
    """Whether `value` is of one of a union field's types (a numpy number counts as one)."""
    kinds = spec.type if isinstance(spec.type, tuple) else (spec.type,)
    numeric = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    return (numeric and (float in kinds or int in kinds)) or (str in kinds and isinstance(value, str))


def check_fields(options) -> None:
    """Check (and normalise in place) the type of every field of a frozen options object,
    its `choices` and `minimum`; raise `OptionTypeError` or ValueError naming the field
    and the value. Finiteness is checked apart, by `check_finite`, after the class's own
    range checks (whose messages say more)."""
    for spec in field_specs(type(options)):
        value = getattr(options, spec.name)
        if value is None and spec.optional:
            continue
        converted = _converted(spec, value)
        if converted is None and spec.convert is not None and _of_types(spec, value):
            raise ValueError(f"{spec.name} must be {_requirement(spec)}, got {_show(value)}")
        if converted is None:
            raise OptionTypeError(f"{spec.name} must be {_requirement(spec)}, "
                                  f"got {type(value).__name__} {_show(value)}")
        if (spec.choices is not None and converted not in spec.choices) or (
                spec.minimum is not None and converted < spec.minimum):
            raise ValueError(f"{spec.name} must be {_requirement(spec)}, got {_show(value)}")
        object.__setattr__(options, spec.name, converted)


def check_finite(options) -> None:
    """Refuse NaN and infinity in the float fields that must be finite."""
    for spec in field_specs(type(options)):
        value = getattr(options, spec.name)
        if spec.type is float and spec.finite and value is not None and not math.isfinite(value):
            raise ValueError(f"{spec.name} must be finite, got {value}")


# RemeshOptions' string fields: the core enum each selects (the values are the fields' choices).
_CORE_ENUMS = {"swap_criterion": "SwapCriterion", "metric_interpolation": "MetricInterpolation",
               "edge_length": "EdgeLength"}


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
    Hessian that grows across an element (a geometric mean of its eigenvalues).
    `edge_length` "mean" (default) measures an edge in the mean of its end metrics,
    sqrt((la^2 + lb^2) / 2) from its lengths la, lb in them: for M = k|H| that is its
    interpolation error even where |H| vanishes at one end (on the centre line of a tanh
    front the "geometric" formula (la - lb) / ln(la / lb) of Alauzet & Loseille, MMG's,
    measures an edge of end lengths 0.1 and 2.1 as 0.66 when its error is that of a
    length 1.49). Splits cut edges where the two halves measure the same in that formula.
    After the loop, every triangle whose size 3 rho^2 (rho: radius of its smallest
    enclosing disc in the metric) exceeds `max_size` has its longest side split (up to 3
    waves; 0 turns this off). The unit equilateral has size 1 and the equilateral of side
    sqrt(2), which the length band allows, size 2; for M = k|H| the size is the triangle's
    error over the unit triangle's, so the default 1.5 splits only the triangles whose
    error is well above the unit triangle's (a few percent of them).
    With a geometry (curves and constrained edges, `anisoadapt.remesh`), a boundary or
    interface edge whose chord is farther than `hausdorff` (an absolute length; 0 turns it
    off) from its curve is split even where the metric finds it short, and no collapse may
    create such a chord (MMG's ``-hausd``); None, the default, is 0.01 times the domain's
    diameter (MMG's default).
    Partitioned remeshing (ParMmg's scheme): with `parts` > 1 the mesh is cut into that
    many parts of equal predicted output (Hilbert order of the triangles), each remeshed by
    the loop above on one of `threads` threads with the edges where it was cut frozen, then
    the zone within 3 vertex rings of those cuts is remeshed again with its own border
    frozen, so no cut remains. The result depends on `parts`, never on `threads`; parts=0
    (default) takes one part per thread (all cores unless `threads` says otherwise) when
    the metric asks for at least 40000 triangles a part, else fewer (one: the serial loop),
    and the serial loop for a touch-up: an input with fewer than a quarter of its edges
    outside the length band, where the partitioned driver's own serial work (about that
    of a serial touch-up) outweighs what the threads save.
    Any `parts` is lowered (down to one) when the cuts through the input would have to be
    split into more than 4 sqrt(parts * N) frozen vertices, N the triangles asked for (an
    input far coarser than its metric across an anisotropic layer); the stats' "parts"
    says how many were used.
    """

    min_length_desired: float = _opt(1.0 / math.sqrt(2.0), "collapse edges shorter than this metric length",
                                     flag="--min-length")
    max_length_desired: float = _opt(math.sqrt(2.0), "split edges longer than this metric length",
                                     flag="--max-length")
    min_quality_allowed: float = _opt(0.30, "no collapse may leave a triangle below this metric quality "
                                            "(mean ratio, 1 = equilateral)", flag="--min-quality")
    min_quality_smoothing: float = _opt(0.50, "a smoothing move that only lowers the spring energy must keep "
                                              "its ball's worst quality above this (or no lower than before)")
    should_split: bool = _opt(True, "split long edges", flag="--split")
    should_collapse: bool = _opt(True, "collapse short edges", flag="--collapse")
    should_swap: bool = _opt(True, "swap edges", flag="--swap")
    should_smooth: bool = _opt(True, "move vertices (smoothing)", flag="--smooth")
    max_iterations: int = _opt(30, "sweeps at most")
    convergence_fraction: float = _opt(1e-3, "stop after a sweep that makes at most this many topological "
                                             "changes per vertex")
    smoothing_steps: int = _opt(2, "smoothing passes per sweep")
    min_move: float = _opt(0.02, "smoothing makes no move shorter than this metric length")
    swap_criterion: str = _opt("quality", "swap to raise the worse metric quality, or to lower the larger "
                                          "interpolation-error constant", choices=("quality", "error"))
    metric_interpolation: str = _opt("linear", "a new or moved vertex's metric: the linear or the "
                                               "log-Euclidean mean of the metrics around it",
                                     choices=("linear", "log"))
    max_vertices: int = _opt(50_000_000, "refinement stops at this many vertices; a metric that asks for "
                                         "more than 4 times as many triangles is refused")
    max_size: float = _opt(1.5, "after the loop, split the longest side of triangles of metric size above "
                                "this (0: never)")
    edge_length: str = _opt("mean", "measure an edge in the mean of its end metrics, or by the geometric "
                                    "formula (MMG's)", choices=("mean", "geometric"))
    hausdorff: float | None = _opt(None, "with a geometry: split boundary and interface edges whose chord is "
                                         "farther than this from their curve, also when short, and make no "
                                         "collapse that creates one (absolute length; 0: off; default: 0.01 "
                                         "times the domain's diameter)")
    reorder: bool = _opt(True, "from 32768 vertices on, keep the mesh in a Hilbert order for the cache and "
                               "write the result in that order (off: the id order, slower)", flag="--reorder")
    threads: int = _opt(0, "remesh the parts on this many threads (0: every core of the machine)")
    parts: int = _opt(0, "cut the mesh into this many parts, remeshed concurrently (0: one per thread once "
                         "the metric asks for 40000 triangles a part and a quarter of the edges are out of "
                         "the length band; 1: one part, the serial loop)")

    def __post_init__(self):
        check_fields(self)
        if self.threads < 0 or self.parts < 0:
            raise ValueError(f"threads ({self.threads}) and parts ({self.parts}) must be >= 0 (0: automatic)")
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
        if self.hausdorff is not None and not (self.hausdorff >= 0.0):
            raise ValueError(f"hausdorff must be >= 0 (0: off), got {self.hausdorff}")
        if not (0.0 <= self.convergence_fraction < 1.0):
            raise ValueError(f"convergence_fraction must be in [0, 1), got {self.convergence_fraction}")
        if self.max_vertices < 3:
            raise ValueError(f"max_vertices must be >= 3, got {self.max_vertices}")
        check_finite(self)

    def to_core(self) -> _core.RemeshOptions:
        core = _core.RemeshOptions()
        for name, value in asdict(self).items():
            if name == "hausdorff" and value is None:
                continue  # the domain's default: remesh sets it
            if name in _CORE_ENUMS:
                value = getattr(getattr(_core, _CORE_ENUMS[name]), value)
            setattr(core, name, value)
        return core


@dataclass(frozen=True)
class PolishOptions:
    """Measured-error polishing: vertices of the worst triangles are relocated to lower
    the measured maximum error over their ball; the global maximum never rises.

    `min_angle` (degrees) is the quality floor: no move may create an angle below it
    (or below the ball's current worst, if already smaller). It is 1 degree because
    anisotropic meshes need thin triangles: with a higher floor the worst triangles of
    a sharp front can be neither moved nor split. `order` is the sampling
    order of the error evaluation used to judge moves; with `fit_order` > 0 the error
    there is interpolated from f at the `fit_order` lattice (12 evaluations per triangle
    for 4) instead of evaluating f at every sample. Each pass moves vertices of the
    triangles whose error is at least `tail` times the maximum (at most a `fraction`
    of all triangles), in `directions` directions (`lp_directions` for an Lp norm or H1);
    polishing stops after `iterations`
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
    level of the window's best triangles. Then up to `redistribute` times, while the
    maximum drops, edges of the triangles whose error is lowest (below 0.9 of the
    maximum) are collapsed where the triangles they make stay below 0.95 of it, and the
    splits and polishing above are run again: the freed triangles go to the worst ones
    (count within 2% of the target). For an Lp norm or H1 (`adapt(norm=...)`) only the
    relocation runs, on the whole mesh (every triangle counts in the sum), and above
    `window` triangles without restarts. All of it runs on `threads` threads (0: in `adapt`,
    ``remesh_options.threads``; a `polish` call alone, every core): each pass's
    candidates, queries and error estimates over vertex ranges, the error measurements,
    and f in slices where a batch is large and f is thread-safe; the result is the same
    on any count.
    """

    iterations: int = _opt(200, "relocation passes at most (per round)")
    min_angle: float = _opt(1.0, "no move may create an angle below this, in degrees (or below its ball's "
                                 "current worst)")
    order: int = _opt(12, "sampling order of the error evaluation that judges moves")
    fit_order: int = _opt(4, "judge moves on f interpolated from its values on this lattice order "
                             "(0: f evaluated at every sample)")
    fraction: float = _opt(0.3, "move the vertices of at most this fraction of the triangles per pass "
                                "(L-infinity; Lp passes rank all triangles)")
    tail: float = _opt(0.8, "move the vertices of the triangles whose error is at least this times the "
                            "maximum (L-infinity; Lp passes rank all triangles)")
    directions: int = _opt(8, "directions tried for each vertex move")
    lp_directions: int = _opt(4, "directions tried for each vertex move for an Lp norm or H1 (their sum is "
                                 "smoother than a maximum: 4 lower it as much as 8, in 0.6 of the time)")
    patience: int = _opt(15, "stop a round once the mean of the top 1% of errors has not dropped for this "
                             "many passes")
    spike_rounds: int = _opt(3, "rounds of splitting the longest edges of error spikes and of the worst "
                                "triangles")
    window: int = _opt(20_000, "on a larger mesh, polish the balls of the vertices of this many worst "
                               "triangles only (0: the whole mesh); for an Lp norm or H1, the whole mesh in "
                               "one round, no restarts", minimum=0)
    restarts: int = _opt(3, "fresh rounds from full steps, while a round lowers the maximum by 1% or more",
                         minimum=0)
    redistribute: int = _opt(4, "rounds of collapsing edges of the lowest-error triangles to give the "
                                "triangles to the worst ones, while the maximum drops", minimum=0)
    threads: int = _opt(0, "threads of each relocation pass and of the large evaluations of a thread-safe f "
                           "(0: adapt's remesh threads; a polish call alone, every core); the result does "
                           "not depend on them", minimum=0)

    def __post_init__(self):
        check_fields(self)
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
        if self.patience < 1:
            raise ValueError(f"patience must be >= 1, got {self.patience}")
        if self.directions < 2:
            raise ValueError(f"directions must be >= 2, got {self.directions}")
        if self.lp_directions < 2:
            raise ValueError(f"lp_directions must be >= 2, got {self.lp_directions}")
        check_finite(self)


@dataclass(frozen=True)
class MetricOptions:
    """Options of the metric (`anisoadapt.metric.linf_metric`).

    `norm` is the norm of the interpolation error the metric minimises for its count:
    inf (default, L-infinity: k|H|), a number p >= 1 (Lp: D det|H|^(-1/(2p+2)) |H|) or
    "h1" (the H1 seminorm: D (tr|H| / (2 sqrt det|H|))^(1/2) |H|); see docs/norms.md. It
    is stored as a float (inf included) or "h1"; the text of a number is accepted.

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
    current mesh is unit, so that a well-oriented mesh is kept. For a finite p the
    sign-aware saddle metric is the Lp one times `anisoadapt.norms.saddle_weight` (1/2 for
    L2; the L-infinity shape factors and `saddle_shape`, `saddle_base` do not apply); for
    "h1" sign_aware changes nothing (measured: no factor helps) and `saddle_boost` is
    refused (a boost does not preserve the gradient error).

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

    norm: float | str = _opt(math.inf, "the norm of the interpolation error to minimise: inf, a number p >= 1 "
                                       "(Lp) or h1 (the H1 seminorm)", convert=parse_norm,
                             requirement="inf, a number p >= 1 or 'h1'", metavar="inf|P|h1")
    h_min: float | None = _opt(None, "smallest edge size the metric asks for (None: 1e-7 times the "
                                     "diagonal of the mesh's bounding box)")
    h_max: float | None = _opt(None, "largest edge size the metric asks for (None: the diagonal of the "
                                     "mesh's bounding box)")
    max_aspect: float = _opt(1.0e3, "largest ratio of the largest to the smallest size of a unit triangle "
                                    "(inf: no bound)", finite=False)
    gradation: float | None = _opt(1.6, "size growth allowed per unit of metric length along an edge "
                                        "(None: no gradation)")
    sign_aware: bool = _opt(True, "where det H < 0, size the unit triangle for the saddle (3/4 of |H|'s "
                                  "eigenvalues); False: k|H| everywhere")
    saddle_shape: float = _opt(0.0, "with sign_aware, the saddle triangle's shape: 0 the robust one, 1 the "
                                    "optimal one")
    saddle_boost: bool = _opt(False, "with sign_aware, rotate the saddle metric hyperbolically towards the "
                                     "current mesh")
    saddle_start: bool = _opt(True, "with sign_aware and a domain, start a saddle with axis-aligned "
                                    "eigenvectors from rows of optimal saddle triangles, and keep them")
    saddle_base: str = _opt("dominant", "with sign_aware, the eigenvector the optimal saddle triangle's base "
                                        "follows: of the larger |eigenvalue|, or of the positive one",
                            choices=("dominant", "positive"))
    saddle_transition: float = _opt(0.1, "with sign_aware, the eigenvalue ratio over which the saddle factors "
                                          "blend in from 1 (0: a jump at det H = 0)")
    boundary_error: float | None = _opt(None, "raise the metric along straight boundary segments so that a "
                                              "boundary edge at the split length has at most this multiple "
                                              "of the unit triangle's error (None: no constraint)")

    def __post_init__(self):
        check_fields(self)
        if not (0.0 <= self.saddle_shape <= 1.0):
            raise ValueError(f"saddle_shape must be a number in [0, 1], got {self.saddle_shape!r}")
        if not self.max_aspect >= 1.0:
            raise ValueError(f"max_aspect must be >= 1, got {self.max_aspect}")
        if self.gradation is not None and not self.gradation > 1.0:
            raise ValueError(f"gradation must be > 1 or None, got {self.gradation}")
        for name in ("h_min", "h_max"):
            v = getattr(self, name)
            if v is not None and not (v > 0.0 and np.isfinite(v)):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if not (0.0 <= self.saddle_transition < 1.0):
            raise ValueError(f"saddle_transition must be in [0, 1), got {self.saddle_transition!r}")
        if self.boundary_error is not None and not self.boundary_error > 0.0:
            raise ValueError(f"boundary_error must be a finite number > 0 or None, got {self.boundary_error!r}")
        if self.h_min is not None and self.h_max is not None and not self.h_min < self.h_max:
            raise ValueError(f"need h_min < h_max, got h_min={self.h_min}, h_max={self.h_max}")
        if self.norm == H1 and self.sign_aware and self.saddle_boost:
            raise ValueError("saddle_boost does not apply to norm='h1' (a boost does not preserve the "
                             "gradient error), got saddle_boost=True")
        check_finite(self)


# The defaults of `anisoadapt.adapt` (which re-exports them) that the command line needs to
# build its flags, here so that it does not import the adaptation loop to show them.
#: adapt's target number of triangles (``elements=``).
DEFAULT_ELEMENTS = 1000
#: adapt's remeshes keep the geometric edge length and make no size splits
#: (RemeshOptions.edge_length, max_size): its measured-error loop and polishing place the
#: triangles, and with them the size splits' extra triangles only added noise.
ADAPT_REMESH_OPTIONS = RemeshOptions(max_size=0.0, edge_length="geometric")
