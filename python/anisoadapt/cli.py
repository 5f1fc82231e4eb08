"""Command line: ``anisoadapt {adapt,remesh,error,paper} ...`` (``anisoadapt --help``).

It only wires the library together. Exit status: 0 on success; 2 on bad input, with one
line ``anisoadapt <command>: error: <problem>`` on stderr and no traceback; 130 after
Ctrl-C, once what was reached has been written (``adapt`` and ``remesh``).

Imports are lazy: ``remesh`` loads numpy, meshio and the C++ core only (no scipy, sympy
or pyvista), and ``--help`` loads nothing of the package.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

log = logging.getLogger("anisoadapt")

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(ValueError):
    """Bad command-line input (reported like a ValueError)."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ------------------------------------------------------------------ helpers
def _gradation(text: str):
    if text.lower() == "none":
        return None
    return float(text)


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise UsageError(message)


def _jsonable(obj):
    """Plain JSON types from numpy scalars/arrays, dataclasses, paths, tuples."""
    import dataclasses

    import numpy as np

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):  # NaN and inf are not JSON
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _write_json(path, data) -> None:
    import json

    Path(path).write_text(json.dumps(_jsonable(data), indent=1) + "\n")


def _mesh_suffix_known(path) -> bool:
    """Whether `write_mesh` can deduce a format from the file name (as meshio does, with
    multi-part suffixes such as .vol.gz)."""
    import meshio

    suffixes = Path(path).suffixes
    return any("".join(suffixes[k:]).lower() in meshio.extension_to_filetypes for k in range(len(suffixes)))


def _check_output(path, what: str) -> None:
    """Refuse, before any work, an output path that cannot be written: a missing folder, a
    folder in its place, or (what = "mesh", "metric") a file name with no known format."""
    if path is None:
        return
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    _check(parent.is_dir(), f"cannot write {p}: no folder {parent}")
    _check(not p.is_dir(), f"cannot write {p}: it is a folder")
    suffix = p.suffix.lower()
    if what == "metric":
        _check(suffix in (".sol", ".npy") or (suffix != ".mesh" and _mesh_suffix_known(p)),
               f"cannot write the metric to {p}: use .sol (Medit), .npy, or a mesh format "
               "that holds point data (.vtu, .msh, ...)")
    elif what == "mesh":
        _check(_mesh_suffix_known(p), f"cannot write {p}: unknown mesh format {suffix or '(no suffix)'!r} "
                                      "(use .vtu, .msh, .mesh or another meshio format)")


def _options(args) -> dict:
    return {k: v for k, v in vars(args).items() if k not in ("run", "parser")}


def _remesh_summary(stats: dict) -> dict:
    keys = ("iterations", "converged", "stalled", "interrupted", "fraction_lengths_in_range",
            "splits", "collapses", "swaps", "smooths", "size_splits", "min_length", "max_length", "min_quality")
    return {k: stats[k] for k in keys if k in stats}


class _Progress(logging.Handler):
    """One self-overwriting status line on stderr: the iteration (from adapt's callback)
    and the other INFO messages of adapt (polishing). Enabled only on a terminal."""

    def __init__(self, total: int, enabled: bool):
        super().__init__(logging.INFO)
        self.total = total
        self.enabled = enabled
        self.width = 0
        self.last = None

    def show(self, text: str) -> None:
        if self.enabled:
            sys.stderr.write("\r" + text.ljust(self.width))
            sys.stderr.flush()
            self.width = len(text)

    def __call__(self, row) -> bool:
        self.last = row
        k = row.iteration + 1
        step = f"{k}/{self.total}" if k <= self.total else f"{k} (past {self.total}: the count settles)"
        self.show(f"adapt: iteration {step}, {row.triangles} triangles, L-inf {row.error:.4g}")
        return False  # never stops the run

    def emit(self, record) -> None:
        if record.levelno > logging.INFO:  # printed by the stderr handler next: clear the line
            self.clear()
            return
        message = record.getMessage()
        if not message.startswith("iteration"):
            self.show(f"adapt: {message}")

    def clear(self) -> None:
        if self.enabled and self.width:
            sys.stderr.write("\r" + " " * self.width + "\r")
            sys.stderr.flush()
            self.width = 0

    def close(self) -> None:
        self.clear()
        super().close()


# ------------------------------------------------------------------ adapt
def _adapt_function(args):
    """(f, start mesh or None, description) from --function/--field and --mesh-in."""
    mesh = None
    if args.mesh_in is not None:
        from anisoadapt.io import read_mesh

        mesh = read_mesh(args.mesh_in)
    if args.field is not None:
        _check(mesh is not None, "--field needs --mesh-in (the mesh that carries the field)")
        _check(args.hessian == "recovered", "--hessian exact needs --function (a field has no formula)")
        import numpy as np

        if args.field not in mesh.point_data:
            fields = ", ".join(mesh.point_data) or "none"
            raise UsageError(f"no point-data field {args.field!r} in {args.mesh_in} (point data: {fields})")
        values = np.asarray(mesh.point_data[args.field])
        if values.ndim == 2 and values.shape[1] == 1:
            values = values[:, 0]
        _check(values.shape == (mesh.n_points,),
               f"field {args.field!r} has shape {values.shape}; --field needs one value per vertex")
        from anisoadapt.nodal import NodalFunction

        return NodalFunction(mesh, values), mesh, f"field {args.field} of {args.mesh_in}"
    from anisoadapt.expression import Expression

    return Expression(args.function), mesh, args.function


def _adapt(args) -> int:
    t_start = time.perf_counter()
    _check(args.iterations >= 1, f"--iterations must be >= 1, got {args.iterations}")
    _check(args.order >= 1, f"--order must be >= 1, got {args.order}")
    if args.error is None:
        _check(args.elements >= 2, f"--elements must be >= 2, got {args.elements}")
    else:
        _check(args.error > 0, f"--error must be > 0, got {args.error}")
    for flag, value in (("--h-min", args.h_min), ("--h-max", args.h_max)):
        _check(value is None or value > 0, f"{flag} must be > 0, got {value}")
    _check(args.max_aspect >= 1, f"--max-aspect must be >= 1, got {args.max_aspect}")
    _check(args.gradation is None or args.gradation > 1,
           f"--gradation must be > 1 or 'none', got {args.gradation}")
    if args.domain is not None:
        x0, x1, y0, y1 = args.domain
        _check(x1 > x0 and y1 > y0, f"--domain needs X0 < X1 and Y0 < Y1, got {x0:g} {x1:g} {y0:g} {y1:g}")
    _check_output(args.output, "mesh")
    if args.metric_out is None and args.output and Path(args.output).suffix.lower() == ".mesh":
        args.metric_out = str(Path(args.output).with_suffix(".sol"))  # the pair mmg2d reads
    _check_output(args.metric_out, "metric")
    _check_output(args.report, "report")
    if args.pictures is not None:
        import importlib.util

        pictures = Path(args.pictures)
        _check(not pictures.exists() or pictures.is_dir(), f"--pictures {pictures}: not a folder")

        missing = [m for m in ("pyvista", "matplotlib") if importlib.util.find_spec(m) is None]
        _check(not missing, f"--pictures needs {' and '.join(missing)} (pip install 'anisoadapt[plot]')")

    from anisoadapt.adapt import MetricOptions, adapt
    from anisoadapt.options import PolishOptions

    f, mesh, what = _adapt_function(args)
    t_read = time.perf_counter() - t_start
    progress = _Progress(args.iterations, sys.stderr.isatty() and not args.quiet and not args.verbose)
    log.handlers.insert(0, progress)  # before the stderr handler, so that it can clear the line
    if progress.enabled and log.getEffectiveLevel() > logging.INFO:
        log.setLevel(logging.INFO)  # the stderr handler keeps its own level
    try:
        res = adapt(
            f,
            mesh=mesh,
            domain=None if mesh is not None else tuple(args.domain),
            elements=None if args.error is not None else args.elements,
            error=args.error,
            iterations=args.iterations,
            hessian=args.hessian,
            recovery=args.recovery,
            order=args.order,
            metric_options=MetricOptions(
                h_min=args.h_min, h_max=args.h_max, max_aspect=args.max_aspect, gradation=args.gradation,
                sign_aware=args.sign_aware, saddle_start=args.saddle_start,
            ),
            polish_options=None if args.no_polish else PolishOptions(),
            ramp=not args.no_ramp,
            callback=progress,
        )
    finally:
        progress.close()
        log.removeHandler(progress)
    t_adapt = time.perf_counter() - t_start - t_read

    from anisoadapt.io import write_mesh, write_metric

    t0 = time.perf_counter()
    written = []
    if args.output:
        write_mesh(res.mesh, args.output)
        written.append(args.output)
    if args.metric_out:
        write_metric(args.metric_out, res.mesh.point_data["metric"], res.mesh)
        written.append(args.metric_out)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    pictures = []
    if args.pictures is not None and not res.interrupted:
        from anisoadapt import plot

        folder = Path(args.pictures)
        folder.mkdir(parents=True, exist_ok=True)
        pictures = [
            plot.plot_mesh(res.mesh, folder / "mesh.png"),
            plot.plot_error(res.mesh, folder / "error.png"),
            plot.plot_metric(res.mesh, folder / "metric.png"),
            plot.plot_history(res.history, folder / "history.png",
                              final=None if res.polish is None else (res.mesh.n_triangles, res.error)),
        ]
        written.append(str(folder))
    t_pictures = time.perf_counter() - t0
    if args.report:
        _write_json(args.report, {
            "command": "adapt",
            "options": _options(args),
            "function": what,
            "interrupted": res.interrupted,
            "triangles": res.mesh.n_triangles,
            "vertices": res.mesh.n_points,
            "error": res.error,
            "elements": res.elements,
            "error_target": args.error,
            "unpolished": {"triangles": res.unpolished.n_triangles,
                           "error": float(res.unpolished.cell_data["error"].max())
                           if res.unpolished.n_triangles else 0.0},
            "polish": res.polish,
            "remesh": _remesh_summary(res.stats),
            "history": [
                {"iteration": r.iteration, "target": r.target, "triangles": r.triangles,
                 "vertices": r.vertices, "error": r.error, "gamma": r.gamma, "seconds": r.seconds,
                 "phases": r.phases, "remesh": _remesh_summary(r.stats)}
                for r in res.history
            ],
            "phases": res.phases,
            "timings": {"read": t_read, "adapt": t_adapt, "write": t_write, "pictures": t_pictures,
                        "total": time.perf_counter() - t_start},
            "pictures": [str(p) for p in pictures],
        })
        written.append(args.report)
    if not args.quiet:
        target = f", target {args.error:g}" if args.error is not None else ""
        state = f"interrupted after {len(res.history)} iterations: " if res.interrupted else ""
        print(f"{state}{res.mesh.n_triangles} triangles, {res.mesh.n_points} vertices, "
              f"L-inf error {res.error:.4g}{target}"
              + (f", written to {', '.join(map(str, written))}" if written else ""))
        ph = res.phases
        print(f"{len(res.history)} iterations in {ph['total']:.3g} s: "
              + ", ".join(f"{k} {ph[k]:.3g} s" for k in ("hessian", "metric", "remesh", "error",
                                                         "transfer", "other", "polish")))
    return EXIT_INTERRUPTED if res.interrupted else 0


# ------------------------------------------------------------------ remesh
# RemeshOptions fields set by `remesh` flags: flag, type, metavar, default, help. The
# defaults are RemeshOptions' (written out so that --help imports nothing; a test checks them).
SWAP_CRITERIA = ("quality", "error")
CHOICES = {"swap_criterion": SWAP_CRITERIA, "metric_interpolation": ("linear", "log"),
           "edge_length": ("mean", "geometric")}
REMESH_FLAGS = {
    "max_iterations": ("--max-iterations", int, "K", 30, "sweeps at most"),
    "min_length_desired": ("--min-length", float, "L", 0.7071067811865475,
                           "collapse edges shorter than this metric length"),
    "max_length_desired": ("--max-length", float, "L", 1.4142135623730951,
                           "split edges longer than this metric length"),
    "min_quality_allowed": ("--min-quality", float, "Q", 0.30,
                            "no collapse may leave a triangle below this quality"),
    "smoothing_steps": ("--smoothing-steps", int, "S", 2, "smoothing passes per sweep"),
    "min_move": ("--min-move", float, "D", 0.02, "smoothing makes no move shorter than this metric length"),
    "swap_criterion": ("--swap-criterion", str, None, "quality",
                       "swap to raise the worse metric quality, or to lower the error constant"),
    "metric_interpolation": ("--metric-interpolation", str, None, "linear",
                             "a new or moved vertex's metric: the linear or the log-Euclidean mean around it"),
    "max_vertices": ("--max-vertices", int, "N", 50_000_000, "refuse metrics that ask for more vertices"),
    "max_size": ("--max-size", float, "S", 1.5,
                 "at the end, split the longest side of triangles of metric size above S (0: never)"),
    "edge_length": ("--edge-length", str, None, "mean",
                    "measure an edge in the mean of its end metrics, or by the geometric formula"),
}


def _remesh(args) -> int:
    t_start = time.perf_counter()
    from anisoadapt.io import read_mesh, read_metric, write_mesh, write_metric
    from anisoadapt.options import RemeshOptions
    from anisoadapt.remesh import Interrupted, remesh

    fields = [*REMESH_FLAGS, "should_split", "should_collapse", "should_swap", "should_smooth"]
    options = RemeshOptions(**{name: getattr(args, name) for name in fields})
    _check_output(args.mesh_out, "mesh")
    _check_output(args.metric_out, "metric")
    _check_output(args.report, "report")
    mesh = read_mesh(args.mesh_in)
    metric_in = args.metric_in
    if metric_in is None and Path(args.mesh_in).suffix.lower() == ".mesh":
        sol = Path(args.mesh_in).with_suffix(".sol")
        metric_in = sol if sol.is_file() else None
    if metric_in is not None:
        metric = read_metric(metric_in, mesh.n_points)
    elif "metric" in mesh.point_data:
        from anisoadapt.metric import validate_metric

        try:
            metric = validate_metric(mesh.point_data["metric"], mesh.n_points)
        except ValueError as exc:
            raise ValueError(f"{args.mesh_in}: {exc}") from None
    else:
        raise UsageError(f"no metric: give --metric-in (no point data 'metric' in {args.mesh_in}"
                         + (", no .sol beside it)" if Path(args.mesh_in).suffix.lower() == ".mesh" else ")"))
    t_read = time.perf_counter() - t_start
    t0 = time.perf_counter()
    interrupted = False
    try:
        out, stats = remesh(mesh, metric, options)
    except Interrupted as exc:
        out, stats, interrupted = exc.mesh, exc.stats, True
    t_remesh = time.perf_counter() - t0
    for k, (splits, collapses, swaps, smooths) in enumerate(stats.get("history", [])):
        log.info("sweep %d: %d splits, %d collapses, %d swaps, %d smooths", k, splits, collapses, swaps, smooths)
    t0 = time.perf_counter()
    metric_out = args.metric_out
    if metric_out is None and Path(args.mesh_out).suffix.lower() == ".mesh":
        metric_out = Path(args.mesh_out).with_suffix(".sol")  # as mmg2d writes it
    write_mesh(out, args.mesh_out)
    if metric_out is not None:
        write_metric(metric_out, out.point_data["metric"], out)
    t_write = time.perf_counter() - t0
    total = time.perf_counter() - t_start
    if args.report:
        _write_json(args.report, {
            "command": "remesh", "options": _options(args), "interrupted": interrupted,
            "triangles_in": mesh.n_triangles, "vertices_in": mesh.n_points,
            "triangles": out.n_triangles, "vertices": out.n_points, "stats": stats,
            "timings": {"read": t_read, "remesh": t_remesh, "write": t_write, "total": total},
        })
    if not args.quiet:
        state = "interrupted: " if interrupted else ""
        written = ", ".join(str(p) for p in (args.mesh_out, metric_out) if p is not None)
        print(f"{state}{mesh.n_triangles} -> {out.n_triangles} triangles, {out.n_points} vertices, "
              f"written to {written}")
        conv = "converged" if stats["converged"] else "not converged"
        print(f"remesh {t_remesh:.3g} s ({stats['iterations']} iterations, {conv}, "
              f"{100 * stats['fraction_lengths_in_range']:.1f}% of edge lengths in "
              f"[{options.min_length_desired:.3g}, {options.max_length_desired:.3g}]); "
              f"read {t_read:.3g} s, write {t_write:.3g} s, total {total:.3g} s")
    return EXIT_INTERRUPTED if interrupted else 0


# ------------------------------------------------------------------ error
def _error(args) -> int:
    _check(args.order >= 1, f"--order must be >= 1, got {args.order}")
    _check_output(args.output, "mesh")
    from anisoadapt.error import interpolation_error
    from anisoadapt.expression import Expression
    from anisoadapt.io import read_mesh, write_mesh

    f = Expression(args.function)
    mesh = read_mesh(args.mesh)
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=args.order)
    if args.output:
        write_mesh(mesh.replace(cell_data={**mesh.cell_data, "error": tri_err}), args.output)
    if not args.quiet:
        worst = int(tri_err.argmax()) if mesh.n_triangles else 0
        x, y = mesh.points[mesh.triangles[worst]].mean(axis=0) if mesh.n_triangles else (0.0, 0.0)
        print(f"L-inf error {err:.6g} on {mesh.n_triangles} triangles, {mesh.n_points} vertices "
              f"(order {args.order}); largest on triangle {worst} at ({x:.6g}, {y:.6g})"
              + (f", written to {args.output}" if args.output else ""))
    return 0


# ------------------------------------------------------------------ paper
def _paper_script() -> Path | None:
    """benchmarks/paper.py of the source checkout this package runs from (python/anisoadapt/
    -> ../../benchmarks), else of the current directory (an installed package run from a
    checkout)."""
    for root in (Path(__file__).resolve().parents[2], Path.cwd()):
        path = root / "benchmarks" / "paper.py"
        if path.is_file():
            return path
    return None


def _paper(args) -> int:
    import os
    import subprocess

    script = _paper_script()
    if script is None:
        raise UsageError("benchmarks/paper.py is not part of the installed package; "
                         "run it from a source checkout: python benchmarks/paper.py --help "
                         "(or anisoadapt paper from the checkout's top folder)")
    rest = args.args[1:] if args.args[:1] == ["--"] else args.args
    env = dict(os.environ)
    package_root = str(Path(__file__).resolve().parents[1])  # so the script imports this package
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    return subprocess.call([sys.executable, str(script), *rest], env=env)


# ------------------------------------------------------------------ parser
def _common(verbose: str = "more messages on stderr",
            quiet: str = "print nothing but errors (no progress line, no summary)") -> argparse.ArgumentParser:
    """-v/-q, accepted before and after the command (SUPPRESS: a later parser does not
    reset what an earlier one set)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS, help=verbose)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help=quiet)
    return common


def _add_adapt(sub) -> None:
    a = sub.add_parser(
        "adapt", parents=[_common("log each iteration on stderr instead of the progress line "
                                  "(-vv: also the time of each phase)")],
        help="adapt a mesh to a function (expression, or nodal data of a mesh file)",
        description="Adapt a mesh to f(x, y) for the L-infinity norm of its P1 interpolation error: "
                    "Hessian -> metric -> remesh, iterated, then polished against the measured error. "
                    "f is an expression in x and y (--function) or a point-data field of --mesh-in "
                    "(--field); the start is a uniform mesh of --domain or the --mesh-in mesh.",
    )
    what = a.add_mutually_exclusive_group(required=True)
    what.add_argument("--function", "--expression", dest="function", metavar="EXPR",
                      help='f as an expression in x, y (sympy syntax), e.g. "y*cos(x)+sin(y)+1"')
    what.add_argument("--field", metavar="NAME",
                      help="adapt to the point-data field NAME of --mesh-in (nodal values, no formula; "
                           "evaluated as their P1 interpolant)")
    start = a.add_mutually_exclusive_group(required=True)
    start.add_argument("--domain", nargs=4, type=float, metavar=("X0", "X1", "Y0", "Y1"),
                       help="start from a uniform mesh of the rectangle [X0, X1] x [Y0, Y1]")
    start.add_argument("--mesh-in", metavar="FILE",
                       help="start from this mesh (.vtu, .msh, .mesh, ... any meshio format)")
    budget = a.add_mutually_exclusive_group()
    budget.add_argument("--elements", type=int, default=1000, metavar="N",
                        help="target number of triangles (default 1000)")
    budget.add_argument("--error", type=float, metavar="GAMMA",
                        help="target L-infinity error instead of --elements: the count N = 2I/(3 sqrt(3) GAMMA) "
                             "whose continuous optimum is GAMMA (I = integral of sqrt|det H|, re-estimated "
                             "each iteration); the result's error lands near GAMMA, usually somewhat above")
    a.add_argument("--iterations", type=int, default=15, metavar="K", help="adaptation iterations (default 15)")
    a.add_argument("--hessian", choices=["recovered", "exact"], default="recovered",
                   help="recovered from nodal values (default), or exact (symbolic differentiation "
                        "of --function)")
    a.add_argument("--recovery", choices=["quadratic", "lsq"], default="quadratic",
                   help="Hessian recovery: 2-ring quadratic fit (default) or the paper's two-step "
                        "least squares")
    a.add_argument("--h-min", type=float, default=None, metavar="H",
                   help="smallest edge size the metric asks for (default: no bound)")
    a.add_argument("--h-max", type=float, default=None, metavar="H",
                   help="largest edge size the metric asks for (default: no bound)")
    a.add_argument("--max-aspect", type=float, default=1.0e3, metavar="A", help="largest anisotropy ratio (default 1000)")
    a.add_argument("--sign-aware", action=argparse.BooleanOptionalAction, default=True,
                   help="size saddles (det H < 0) for their own optimal triangle; --no-sign-aware: "
                        "by |H| everywhere (MetricOptions.sign_aware; default: on)")
    a.add_argument("--saddle-start", action=argparse.BooleanOptionalAction, default=True,
                   help="with --domain, when the Hessian is one saddle with its eigenvectors along "
                        "the axes (e.g. x^2 - y^2), start from rows of optimal saddle triangles and "
                        "keep them (MetricOptions.saddle_start; default: on)")
    a.add_argument("--gradation", type=_gradation, default=1.6, metavar="G",
                   help="metric gradation, > 1 (default 1.6), or 'none'")
    a.add_argument("--no-polish", action="store_true", help="skip the measured-error polishing")
    a.add_argument("--no-ramp", action="store_true",
                   help="above 20,000 triangles, run every iteration at the full count instead of "
                        "the coarse ones at 1/16 and 1/4 of it first")
    a.add_argument("--order", type=int, default=16, metavar="P",
                   help="sampling order of the L-infinity error evaluation (default 16)")
    a.add_argument("--output", "-o", metavar="FILE",
                   help="mesh file to write, with point data 'metric' and cell data 'error' "
                        "(.vtu, .msh = Gmsh 4.1 binary, ...); a .mesh is Medit, which holds no data: "
                        "the metric goes to the .sol of the same name unless --metric-out is given")
    a.add_argument("--metric-out", metavar="FILE",
                   help="the final mesh's metric: .sol (Medit), .npy, or a mesh file with point data 'metric'")
    a.add_argument("--report", metavar="FILE.json",
                   help="JSON report: options, history, final error and counts, phase timings")
    a.add_argument("--pictures", metavar="DIR",
                   help="write mesh.png, error.png, metric.png and history.png in DIR (needs pyvista, matplotlib)")
    a.set_defaults(run=_adapt)


def _add_remesh(sub) -> None:
    r = sub.add_parser(
        "remesh", parents=[_common("log the operation counts of each sweep", "print nothing but errors")],
        help="remesh a mesh to a given metric (like mmg2d -in -sol -out)",
        description="Remesh --mesh-in until its edges have unit length in the metric (split, collapse, "
                    "swap, smooth), and write --mesh-out. Prints the counts, the time and the remesher's "
                    "summary. A .mesh output is Medit, with the metric written as a .sol beside it, as "
                    "mmg2d does.",
    )
    r.add_argument("--mesh-in", required=True, metavar="FILE", help="mesh file (.mesh, .vtu, .msh, ...)")
    r.add_argument("--metric-in", metavar="FILE",
                   help="metric: Medit .sol (symmetric tensor m11 m12 m22, or a scalar size), .npy (N, 3) "
                        "packed xx xy yy, or a mesh file with point data 'metric'. Default: the .sol of "
                        "the same name as a .mesh input, else the input's point data 'metric'")
    r.add_argument("--mesh-out", required=True, metavar="FILE", help="mesh file to write")
    r.add_argument("--metric-out", metavar="FILE",
                   help="the metric at the output vertices (default for a .mesh output: the .sol of "
                        "the same name; other formats carry it as point data 'metric')")
    r.add_argument("--report", metavar="FILE.json", help="JSON report: counts, remesher stats, timings")
    o = r.add_argument_group("remesher options (RemeshOptions)")
    for field, (flag, kind, metavar, default, text) in REMESH_FLAGS.items():
        extra = {"choices": CHOICES[field]} if field in CHOICES else {"metavar": metavar}
        o.add_argument(flag, dest=field, type=kind, default=default, help=f"{text} (default %(default)s)", **extra)
    for op in ("split", "collapse", "swap", "smooth"):
        o.add_argument(f"--no-{op}", dest=f"should_{op}", action="store_false", help=f"do not {op}")
    r.set_defaults(run=_remesh)


def _add_error(sub) -> None:
    e = sub.add_parser(
        "error", parents=[_common("no effect (accepted for uniformity)", "print nothing but errors")],
        help="L-infinity interpolation error of a function on a mesh",
        description="Print the L-infinity error of the P1 interpolant of f on a mesh, sampled on an "
                    "order-P barycentric lattice of every triangle, and where it is largest.",
    )
    e.add_argument("--mesh", "--mesh-in", dest="mesh", required=True, metavar="FILE",
                   help="mesh file (.vtu, .msh, .mesh, ... any meshio format)")
    e.add_argument("--function", "--expression", dest="function", required=True, metavar="EXPR",
                   help="f as an expression in x, y (sympy syntax)")
    e.add_argument("--order", type=int, default=16, metavar="P", help="sampling order (default 16)")
    e.add_argument("--output", "-o", metavar="FILE", help="write the mesh with cell data 'error' (per triangle)")
    e.set_defaults(run=_error)


def _add_paper(sub) -> None:
    script = _paper_script()
    where = str(script) if script else "not found: it is in the source repository, not in the installed package"
    p = sub.add_parser(
        "paper", parents=[_common("no effect (give the script's own options after --)",
                                  "no effect (give the script's own options after --)")],
        help="run the paper's experiments (benchmarks/paper.py of a source checkout)",
        description=f"Run benchmarks/paper.py ({where}) with the arguments after --, e.g. "
                    "'anisoadapt paper -- --quick --output out/paper'; 'anisoadapt paper -- --help' "
                    "lists them.",
    )
    p.add_argument("args", nargs=argparse.REMAINDER, help="arguments of benchmarks/paper.py (after --)")
    p.set_defaults(run=_paper)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="anisoadapt", parents=[_common("more messages on stderr (-vv: more still)")],
        description="Anisotropic mesh adaptation for L-infinity optimal P1 interpolation. "
                    "'anisoadapt COMMAND --help' describes each command.",
        epilog="Exit status: 0 on success, 2 on bad input (one line on stderr), 130 after Ctrl-C.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_adapt(sub)
    _add_remesh(sub)
    _add_error(sub)
    _add_paper(sub)
    return ap


def _configure_logging(verbose: int, quiet: bool) -> None:
    level = logging.ERROR if quiet else (logging.DEBUG if verbose >= 2 else
                                         logging.INFO if verbose else logging.WARNING)
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter("%(message)s"))
    log.addHandler(handler)
    log.setLevel(level)
    log.propagate = False


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.verbose = getattr(args, "verbose", 0)
    args.quiet = getattr(args, "quiet", False)
    _configure_logging(args.verbose, args.quiet)
    try:
        import numpy as np

        with np.errstate(all="ignore"):
            return args.run(args)
    except KeyboardInterrupt:
        print(f"anisoadapt {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, OSError, RuntimeError, ImportError) as exc:  # RuntimeError: MeshTopologyError
        message = " ".join(str(exc).split())
        print(f"anisoadapt {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
