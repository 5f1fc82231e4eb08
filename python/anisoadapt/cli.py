"""Command line: ``anisoadapt {adapt,remesh,error,paper} ...`` (``anisoadapt --help``).

It only wires the library together. Exit status: 0 on success; 2 on bad input, with one
line ``anisoadapt <command>: error: <problem>`` on stderr and no traceback; 1 on an
internal error (a bug, or an invariant of the C++ core that broke: `MeshTopologyError`),
with one line ``anisoadapt <command>: internal error: <problem>`` that says where the
traceback was written (a temporary file; with ``-v`` it is printed above the line); 130
after Ctrl-C, once what was reached has been written (``adapt`` and ``remesh``). A
remesh that stopped at its vertex cap (stats ``capped``) is reported by a one-line
warning and in ``--report``.

The options of `RemeshOptions` (``remesh``), `MetricOptions` and `PolishOptions`
(``adapt``, the latter as ``--polish-*``) are flags generated from the dataclasses'
fields (`anisoadapt.options.field_specs`): names, defaults, types and help come from
there. Floating-point warnings are not silenced here (`Expression` computes its values
with them off: a point where f is undefined is reported as bad input instead).

What a command imports is what it runs: ``remesh`` (and ``--help``) the remesher, the
mesh files and the geometry (numpy, meshio, the C++ core); ``adapt`` and ``error`` also
the adaptation loop and `Expression` (sympy), which this module reaches as the package's
lazily loaded names (``anisoadapt.adapt``, ``anisoadapt.Expression``: see `anisoadapt`);
pyvista and matplotlib only for ``--pictures``.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import meshio
import numpy as np

import anisoadapt  # its names adapt and Expression load at their first use (sympy with them)
from anisoadapt import _core, parallel, plot
from anisoadapt.domain import Domain
from anisoadapt.error import interpolation_error
from anisoadapt.io import read_mesh, read_metric, write_mesh, write_metric
from anisoadapt.metric import validate_metric
from anisoadapt.nodal import NodalFunction
from anisoadapt.options import (
    ADAPT_REMESH_OPTIONS,
    DEFAULT_ELEMENTS,
    MetricOptions,
    PolishOptions,
    RemeshOptions,
    field_specs,
)
from anisoadapt.remesh import Interrupted, remesh

log = logging.getLogger("anisoadapt")

EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

# Errors that are the input's fault (exit 2). LinAlgError is a ValueError but a numerical
# failure inside the library; MeshTopologyError (a RuntimeError) is a broken invariant.
INTERNAL_ERRORS = (np.linalg.LinAlgError, _core.MeshTopologyError)
BAD_INPUT = (ValueError, OSError)


class UsageError(ValueError):
    """Bad command-line input (reported like a ValueError)."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ------------------------------------------------------------------ helpers
def _check(condition: bool, message: str) -> None:
    if not condition:
        raise UsageError(message)


def _jsonable(obj):
    """Plain JSON types from numpy scalars/arrays, dataclasses, paths, tuples."""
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
    Path(path).write_text(json.dumps(_jsonable(data), indent=1) + "\n")


def _mesh_suffix_known(path) -> bool:
    """Whether `write_mesh` can deduce a format from the file name (as meshio does, with
    multi-part suffixes such as .vol.gz)."""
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
    keys = ("iterations", "converged", "capped", "stalled", "interrupted", "fraction_lengths_in_range",
            "splits", "collapses", "swaps", "smooths", "size_splits", "min_length", "max_length", "min_quality")
    return {k: stats[k] for k in keys if k in stats}


def _warn_if_capped(command: str, stats: dict, cap: str = "RemeshOptions.max_vertices") -> bool:
    """One warning line when the remesher stopped refining at its vertex cap (stats
    "capped"; a core without that key never warns). Returns whether it was capped."""
    capped = bool(stats.get("capped", False))
    if capped:
        log.warning("anisoadapt %s: warning: the remesher stopped refining at its vertex cap (%s): "
                    "the mesh is coarser than the metric asks (%.1f%% of edge lengths in range)",
                    command, cap, 100 * stats.get("fraction_lengths_in_range", math.nan))
    return capped


# ------------------------------------------------------------------ option flags
_METAVARS = {int: "N", float: "X", str: "TEXT"}


def _or_none(kind):
    """An argparse type: `kind`, or None for the text 'none'."""
    def parse(text: str):
        return None if text.strip().lower() == "none" else kind(text)

    parse.__name__ = kind.__name__  # argparse's message: "invalid float value: ..."
    return parse


def _converter(spec):
    """An argparse type for a field with a `convert` function: its value for the text, or
    an error naming what the field accepts (and 'none' for None if it is optional)."""
    def parse(text: str):
        if spec.optional and text.strip().lower() == "none":
            return None
        value = spec.convert(text)
        if value is None:
            raise argparse.ArgumentTypeError(f"{spec.requirement or 'a valid value'} expected, got {text!r}")
        return value

    parse.__name__ = spec.name
    return parse


def _shown(value) -> str:
    return "none" if value is None else str(value)


def _add_option_flags(group, cls, prefix: str = "") -> None:
    """One flag per field of the options dataclass `cls` (`field_specs`): --NAME (the
    field's name with dashes, after `prefix`, unless its metadata names the flag), dest
    prefix + name, its default, type and help; a bool is --NAME/--no-NAME."""
    dash = prefix.replace("_", "-")
    for spec in field_specs(cls):
        flag = f"--{dash}{spec.flag[2:]}" if spec.flag else "--" + (dash + spec.name).replace("_", "-")
        text = spec.help.replace("%", "%%")
        if spec.type is bool:
            group.add_argument(flag, dest=prefix + spec.name, action=argparse.BooleanOptionalAction,
                               default=spec.default, help=f"{text} (default: {'on' if spec.default else 'off'})")
            continue
        if spec.convert is not None:
            kind = _converter(spec)
            shape = {"metavar": spec.metavar or "VALUE"}
        else:
            kind = _or_none(spec.type) if spec.optional else spec.type
            shape = ({"choices": spec.choices} if spec.choices else
                     {"metavar": _METAVARS[spec.type] + ("|none" if spec.optional else "")})
        group.add_argument(flag, dest=prefix + spec.name, type=kind, default=spec.default,
                           help=f"{text} (default: {_shown(spec.default)})", **shape)


def _options_of(args, cls, prefix: str = ""):
    """The `cls` options set by the flags of `_add_option_flags`."""
    return cls(**{spec.name: getattr(args, prefix + spec.name) for spec in field_specs(cls)})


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
    mesh = read_mesh(args.mesh_in) if args.mesh_in is not None else None
    if args.field is None:
        return anisoadapt.Expression(args.function), mesh, args.function
    _check(mesh is not None, "--field needs --mesh-in (the mesh that carries the field)")
    _check(args.hessian == "recovered", "--hessian exact needs --function (a field has no formula)")
    if args.field not in mesh.point_data:
        fields = ", ".join(mesh.point_data) or "none"
        raise UsageError(f"no point-data field {args.field!r} in {args.mesh_in} (point data: {fields})")
    values = np.asarray(mesh.point_data[args.field])
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    _check(values.shape == (mesh.n_points,),
           f"field {args.field!r} has shape {values.shape}; --field needs one value per vertex")
    return NodalFunction(mesh, values), mesh, f"field {args.field} of {args.mesh_in}"


def _check_adapt_args(args):
    """Refuse bad flags before any work; returns (MetricOptions, PolishOptions or None)."""
    _check(args.iterations >= 1, f"--iterations must be >= 1, got {args.iterations}")
    _check(args.order >= 1, f"--order must be >= 1, got {args.order}")
    if args.error is None:
        _check(args.elements >= 2, f"--elements must be >= 2, got {args.elements}")
    else:
        _check(args.error > 0, f"--error must be > 0, got {args.error}")
    _check(args.domain is not None or args.domain_file is not None or args.mesh_in is not None,
           "give --domain, --domain-file or --mesh-in")
    _check(args.domain is None or (args.domain_file is None and args.mesh_in is None),
           "--domain (a rectangle) goes alone: not with --domain-file or --mesh-in")
    if args.domain is not None:
        x0, x1, y0, y1 = args.domain
        _check(x1 > x0 and y1 > y0, f"--domain needs X0 < X1 and Y0 < Y1, got {x0:g} {x1:g} {y0:g} {y1:g}")
    _check(args.hausdorff is None or args.hausdorff >= 0, f"--hausdorff must be >= 0, got {args.hausdorff}")
    metric_options = _options_of(args, MetricOptions)
    polish_options = None if args.no_polish else _options_of(args, PolishOptions, "polish_")
    _check_output(args.output, "mesh")
    if args.metric_out is None and args.output and Path(args.output).suffix.lower() == ".mesh":
        args.metric_out = str(Path(args.output).with_suffix(".sol"))  # the pair mmg2d reads
    _check_output(args.metric_out, "metric")
    _check_output(args.report, "report")
    if args.pictures is not None:
        pictures = Path(args.pictures)
        _check(not pictures.exists() or pictures.is_dir(), f"--pictures {pictures}: not a folder")
        missing = [m for m in ("pyvista", "matplotlib") if importlib.util.find_spec(m) is None]
        _check(not missing, f"--pictures needs {' and '.join(missing)} (pip install 'anisoadapt[plot]')")
    return metric_options, polish_options


def _domain_of(args, mesh):
    """The Domain of --domain-file (a gmsh geometry, or a mesh whose boundary becomes
    smooth curves between ridges, `Domain.from_mesh`), or of --mesh-in with --ridge-angle;
    None otherwise (a rectangle --domain, or the polygon of --mesh-in)."""
    path = getattr(args, "domain_file", None)
    if path is not None:
        if Path(path).suffix.lower() in GEOMETRY_SUFFIXES:
            return Domain.from_gmsh(path)
        return Domain.from_mesh(read_mesh(path), ridge_angle=45.0 if args.ridge_angle is None else args.ridge_angle)
    if args.ridge_angle is not None and mesh is not None:
        return Domain.from_mesh(mesh, ridge_angle=args.ridge_angle)
    return None


def _run_adapt(args, f, mesh, metric_options, polish_options):
    """`adapt` with the progress line (on a terminal) as its callback."""
    domain = _domain_of(args, mesh)
    if domain is None and mesh is None:
        domain = tuple(args.domain)
    progress = _Progress(args.iterations, sys.stderr.isatty() and not args.quiet and not args.verbose)
    log.handlers.insert(0, progress)  # before the stderr handler, so that it can clear the line
    if progress.enabled and log.getEffectiveLevel() > logging.INFO:
        log.setLevel(logging.INFO)  # the stderr handler keeps its own level
    try:
        return anisoadapt.adapt(
            f,
            mesh=mesh,
            domain=domain,
            elements=None if args.error is not None else args.elements,
            error=args.error,
            iterations=args.iterations,
            hessian=args.hessian,
            recovery=args.recovery,
            order=args.order,
            metric_options=metric_options,
            polish_options=polish_options,
            ramp=not args.no_ramp,
            callback=progress,
            remesh_options=dataclasses.replace(ADAPT_REMESH_OPTIONS, hausdorff=args.hausdorff),
        )
    finally:
        progress.close()
        log.removeHandler(progress)


def _write_adapt_outputs(args, res) -> list:
    """Write the mesh and the metric asked for; the paths written."""
    written = []
    if args.output:
        write_mesh(res.mesh, args.output)
        written.append(args.output)
    if args.metric_out:
        write_metric(args.metric_out, res.mesh.point_data["metric"], res.mesh)
        written.append(args.metric_out)
    return written


def _adapt_pictures(args, res) -> list:
    """The pictures of --pictures (none after Ctrl-C)."""
    if args.pictures is None or res.interrupted:
        return []
    folder = Path(args.pictures)
    folder.mkdir(parents=True, exist_ok=True)
    return [
        plot.plot_mesh(res.mesh, folder / "mesh.png"),
        plot.plot_error(res.mesh, folder / "error.png"),
        plot.plot_metric(res.mesh, folder / "metric.png"),
        plot.plot_history(res.history, folder / "history.png",
                          final=None if res.polish is None else (res.mesh.n_triangles, res.error)),
    ]


def _adapt_report(args, res, what: str, capped: bool, timings: dict, pictures: list) -> dict:
    unpolished = res.unpolished
    return {
        "command": "adapt",
        "options": _options(args),
        "function": what,
        "interrupted": res.interrupted,
        "capped": capped,
        "triangles": res.mesh.n_triangles,
        "vertices": res.mesh.n_points,
        "error": res.error,
        "elements": res.elements,
        "error_target": args.error,
        "unpolished": {"triangles": unpolished.n_triangles,
                       "error": float(unpolished.cell_data["error"].max()) if unpolished.n_triangles else 0.0},
        "polish": res.polish,
        "remesh": _remesh_summary(res.stats),
        "history": [
            {"iteration": r.iteration, "target": r.target, "triangles": r.triangles,
             "vertices": r.vertices, "error": r.error, "gamma": r.gamma, "seconds": r.seconds,
             "phases": r.phases, "remesh": _remesh_summary(r.stats)}
            for r in res.history
        ],
        "phases": res.phases,
        "timings": timings,
        "pictures": [str(p) for p in pictures],
    }


def _print_adapt_summary(args, res, written: list) -> None:
    target = f", target {args.error:g}" if args.error is not None else ""
    state = f"interrupted after {len(res.history)} iterations: " if res.interrupted else ""
    print(f"{state}{res.mesh.n_triangles} triangles, {res.mesh.n_points} vertices, "
          f"L-inf error {res.error:.4g}{target}"
          + (f", written to {', '.join(map(str, written))}" if written else ""))
    ph = res.phases
    print(f"{len(res.history)} iterations in {ph['total']:.3g} s: "
          + ", ".join(f"{k} {ph[k]:.3g} s" for k in ("hessian", "metric", "remesh", "error",
                                                     "transfer", "other", "polish")))


def _adapt(args) -> int:
    t_start = time.perf_counter()
    metric_options, polish_options = _check_adapt_args(args)
    f, mesh, what = _adapt_function(args)
    t_read = time.perf_counter() - t_start
    res = _run_adapt(args, f, mesh, metric_options, polish_options)
    t_adapt = time.perf_counter() - t_start - t_read
    capped = _warn_if_capped("adapt", res.stats)
    t0 = time.perf_counter()
    written = _write_adapt_outputs(args, res)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    pictures = _adapt_pictures(args, res)
    t_pictures = time.perf_counter() - t0
    if pictures:
        written.append(str(args.pictures))
    if args.report:
        timings = {"read": t_read, "adapt": t_adapt, "write": t_write, "pictures": t_pictures,
                   "total": time.perf_counter() - t_start}
        _write_json(args.report, _adapt_report(args, res, what, capped, timings, pictures))
        written.append(args.report)
    if not args.quiet:
        _print_adapt_summary(args, res, written)
    return EXIT_INTERRUPTED if res.interrupted else 0


# ------------------------------------------------------------------ remesh
def _remesh_input(args):
    """(mesh, metric) from --mesh-in and --metric-in (default: the .sol beside a .mesh,
    else the input's point data 'metric')."""
    mesh = read_mesh(args.mesh_in)
    medit = Path(args.mesh_in).suffix.lower() == ".mesh"
    metric_in = args.metric_in
    if metric_in is None and medit:
        sol = Path(args.mesh_in).with_suffix(".sol")
        metric_in = sol if sol.is_file() else None
    if metric_in is not None:
        return mesh, read_metric(metric_in, mesh.n_points)
    if "metric" not in mesh.point_data:
        raise UsageError(f"no metric: give --metric-in (no point data 'metric' in {args.mesh_in}"
                         + (", no .sol beside it)" if medit else ")"))
    try:
        return mesh, validate_metric(mesh.point_data["metric"], mesh.n_points)
    except ValueError as exc:
        raise ValueError(f"{args.mesh_in}: {exc}") from None


def _print_remesh_summary(mesh, out, stats, options, interrupted, written, timings) -> None:
    state = "interrupted: " if interrupted else ""
    print(f"{state}{mesh.n_triangles} -> {out.n_triangles} triangles, {out.n_points} vertices, "
          f"written to {', '.join(map(str, written))}")
    conv = "converged" if stats["converged"] else "not converged"
    print(f"remesh {timings['remesh']:.3g} s ({stats['iterations']} iterations, {conv}, "
          f"{100 * stats['fraction_lengths_in_range']:.1f}% of edge lengths in "
          f"[{options.min_length_desired:.3g}, {options.max_length_desired:.3g}]); "
          f"read {timings['read']:.3g} s, write {timings['write']:.3g} s, total {timings['total']:.3g} s")


class _WorkerSteps:
    """Rank 0's side of what the other ranks do under mpirun (`_remesh_worker`), in order:
    "read" (--distributed-in), "remesh" (`parallel.remesh`), "write" (--distributed-out).
    Rank 0 starts each step it reaches; the steps it does not reach are called off, so
    that no rank is left waiting. Without MPI (comm None) nothing is sent."""

    def __init__(self, comm, args):
        self.comm = comm
        self.pending = ["read"] * bool(args.distributed_in) + ["remesh"] + ["write"] * bool(args.distributed_out)

    def start(self, step: str) -> None:
        while self.pending and self.pending[0] != step:
            self._call_off(self.pending.pop(0))
        self.pending.pop(0)
        if self.comm is not None and step != "remesh":  # (parallel.remesh says its own)
            self.comm.bcast(True, root=0)

    def failed_everywhere(self) -> None:
        """A collective step raised on every rank: the workers have stopped."""
        self.pending.clear()

    def call_off(self) -> None:
        for step in self.pending:
            self._call_off(step)
        self.pending.clear()

    def _call_off(self, step: str) -> None:
        if self.comm is not None:
            if step == "remesh":
                parallel.release(self.comm)
            else:
                self.comm.bcast(False, root=0)


def _remesh_worker(args, comm, options) -> int:
    """A rank other than 0 under mpirun: its share of the steps that rank 0 starts
    (`_WorkerSteps`); rank 0 reports what fails."""
    try:
        if args.distributed_in and comm.bcast(None, root=0):
            parallel.read_parts(args.mesh_in, comm, args.metric_in)
        parallel.remesh(None, None, comm=comm)
        if args.distributed_out and comm.bcast(None, root=0):
            parallel.write_parts(None, args.mesh_out, comm, args.metric_out, threads=options.threads)
    except ValueError:  # (raised on every rank alike: rank 0 says it)
        return EXIT_USAGE
    return 0


def _distributed_input(args, comm, steps: _WorkerSteps):
    """--distributed-in: (mesh, metric) of the parts of --mesh-in, joined (under mpirun each
    rank reads its own; one process reads every part on disk)."""
    if comm is None:
        mesh, metric = parallel.read_all_parts(args.mesh_in, args.metric_in)
    else:
        steps.start("read")
        try:
            mesh, metric = parallel.read_parts(args.mesh_in, comm, args.metric_in)
        except ValueError:
            steps.failed_everywhere()
            raise
    if metric is None:
        raise UsageError(f"no metric: give --metric-in (no .sol beside every part of {args.mesh_in})")
    return mesh, metric


def _write_parts(out, args, comm, steps: _WorkerSteps, threads: int) -> None:
    """--distributed-out: the parts of `out` beside --mesh-out, one per rank (one process:
    one part)."""
    if comm is None:
        parallel.write_part(parallel.split(out, 1)[0], args.mesh_out, 0, 1, out.n_points, args.metric_out, threads)
        return
    steps.start("write")
    try:
        parallel.write_parts(out, args.mesh_out, comm, args.metric_out, threads=threads)
    except ValueError:
        steps.failed_everywhere()
        raise


def _remesh(args) -> int:
    t_start = time.perf_counter()
    options = _options_of(args, RemeshOptions)
    comm = None
    if parallel.launched_by_mpi() > 1:  # under mpirun: the parts on the ranks, the files on rank 0
        comm = parallel.world()
        if comm.rank != 0:
            return _remesh_worker(args, comm, options)
    steps = _WorkerSteps(comm, args)
    try:
        return _remesh_root(args, comm, options, steps, t_start)
    finally:
        steps.call_off()


def _remesh_root(args, comm, options, steps: _WorkerSteps, t_start: float) -> int:
    _check_output(args.mesh_out, "mesh")
    _check_output(args.metric_out, "metric")
    _check_output(args.report, "report")
    if args.distributed_in:
        mesh, metric = _distributed_input(args, comm, steps)
    else:
        mesh, metric = _remesh_input(args)
    domain = _domain_of(args, mesh)
    timings = {"read": time.perf_counter() - t_start}
    t0 = time.perf_counter()
    interrupted = False
    try:
        if comm is None:
            out, stats = remesh(mesh, metric, options, domain=domain)
        else:
            steps.start("remesh")
            out, stats = parallel.remesh(mesh, metric, options, comm=comm, domain=domain)
    except Interrupted as exc:
        out, stats, interrupted = exc.mesh, exc.stats, True
    timings["remesh"] = time.perf_counter() - t0
    for k, (splits, collapses, swaps, smooths) in enumerate(stats.get("history", [])):
        log.info("sweep %d: %d splits, %d collapses, %d swaps, %d smooths", k, splits, collapses, swaps, smooths)
    capped = _warn_if_capped("remesh", stats, f"--max-vertices {options.max_vertices}")
    t0 = time.perf_counter()
    metric_out = args.metric_out
    if metric_out is None and Path(args.mesh_out).suffix.lower() == ".mesh":
        metric_out = Path(args.mesh_out).with_suffix(".sol")  # as mmg2d writes it
    write_mesh(out, args.mesh_out, threads=options.threads)  # --threads also formats the text
    if metric_out is not None:
        write_metric(metric_out, out.point_data["metric"], out, threads=options.threads)
    written = [p for p in (args.mesh_out, metric_out) if p is not None]
    if args.distributed_out:
        _write_parts(out, args, comm, steps, options.threads)
        size = 1 if comm is None else comm.size
        written.append(f"{size} part{'s' if size > 1 else ''} "
                       f"{parallel.part_path(args.mesh_out, 0).name}" + (" ..." if size > 1 else ""))
    timings["write"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    if args.report:
        _write_json(args.report, {
            "command": "remesh", "options": _options(args), "interrupted": interrupted, "capped": capped,
            "triangles_in": mesh.n_triangles, "vertices_in": mesh.n_points,
            "triangles": out.n_triangles, "vertices": out.n_points, "stats": stats, "timings": timings,
        })
    if not args.quiet:
        _print_remesh_summary(mesh, out, stats, options, interrupted, written, timings)
    return EXIT_INTERRUPTED if interrupted else 0


# ------------------------------------------------------------------ error
def _error(args) -> int:
    _check(args.order >= 1, f"--order must be >= 1, got {args.order}")
    _check_output(args.output, "mesh")
    f = anisoadapt.Expression(args.function)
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


def _add_adapt_inputs(a) -> None:
    what = a.add_mutually_exclusive_group(required=True)
    what.add_argument("--function", "--expression", dest="function", metavar="EXPR",
                      help='f as an expression in x, y, e.g. "y*cos(x)+sin(y)+1" (numbers, x, y, pi, E, '
                           "+ - * / ** ^, and functions such as sin, exp, log, sqrt, tanh, atan2, abs)")
    what.add_argument("--field", metavar="NAME",
                      help="adapt to the point-data field NAME of --mesh-in (nodal values, no formula; "
                           "evaluated as their P1 interpolant)")
    start = a.add_argument_group("start (one of --domain, --domain-file, --mesh-in; --mesh-in may come with "
                                 "--domain-file)")
    start.add_argument("--domain", nargs=4, type=float, metavar=("X0", "X1", "Y0", "Y1"),
                       help="start from a uniform mesh of the rectangle [X0, X1] x [Y0, Y1]")
    start.add_argument("--mesh-in", metavar="FILE",
                       help="start from this mesh (.vtu, .msh, .mesh, ... any meshio format); its labels are "
                            "kept, its boundary is its polygon unless --domain-file or --ridge-angle says")
    _add_geometry_flags(start)
    a.add_argument("--hausdorff", type=float, default=None, metavar="D",
                   help="largest distance of a boundary chord to its curve (default 0.01 x the domain's "
                        "diameter; 0: off)")
    budget = a.add_mutually_exclusive_group()
    budget.add_argument("--elements", type=int, default=DEFAULT_ELEMENTS, metavar="N",
                        help=f"target number of triangles (default {DEFAULT_ELEMENTS})")
    budget.add_argument("--error", type=float, metavar="GAMMA",
                        help="target L-infinity error instead of --elements: the count N = 2I/(3 sqrt(3) GAMMA) "
                             "whose continuous optimum is GAMMA (I = integral of sqrt|det H|, re-estimated "
                             "each iteration); the result's error lands near GAMMA, usually somewhat above")


GEOMETRY_SUFFIXES = (".geo", ".geo_unrolled", ".brep", ".step", ".stp")


def _add_geometry_flags(group) -> None:
    group.add_argument("--domain-file", metavar="FILE",
                       help="the geometry: a gmsh file (" + ", ".join(GEOMETRY_SUFFIXES) + "; physical groups "
                            "become the labels), or a mesh file whose boundary becomes smooth curves between "
                            "its ridges and label changes (Domain.from_mesh); the start is meshed from it "
                            "unless --mesh-in is given. Boundary vertices stay on its curves.")
    group.add_argument("--ridge-angle", type=float, default=None, metavar="DEG",
                       help="with a mesh as the geometry (--domain-file, or --mesh-in alone): corners where "
                            "the boundary turns by more than DEG degrees or its label changes, smooth curves "
                            "between (default for --domain-file meshes: 45; without it --mesh-in keeps its "
                            "polygon)")


def _add_adapt_outputs(a) -> None:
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
    _add_adapt_inputs(a)
    a.add_argument("--iterations", type=int, default=15, metavar="K", help="adaptation iterations (default 15)")
    a.add_argument("--hessian", choices=["recovered", "exact"], default="recovered",
                   help="recovered from nodal values (default), or exact (symbolic differentiation "
                        "of --function)")
    a.add_argument("--recovery", choices=["quadratic", "lsq"], default="quadratic",
                   help="Hessian recovery: 2-ring quadratic fit (default) or the paper's two-step "
                        "least squares")
    a.add_argument("--no-polish", action="store_true", help="skip the measured-error polishing")
    a.add_argument("--no-ramp", action="store_true",
                   help="above 20,000 triangles, run every iteration at the full count instead of "
                        "the coarse ones at 1/16 and 1/4 of it first")
    a.add_argument("--order", type=int, default=16, metavar="P",
                   help="sampling order of the L-infinity error evaluation (default 16)")
    _add_adapt_outputs(a)
    _add_option_flags(a.add_argument_group("metric options (MetricOptions; 'none' for None)"), MetricOptions)
    _add_option_flags(a.add_argument_group("polishing options (PolishOptions)"), PolishOptions, "polish_")
    a.set_defaults(run=_adapt)


def _add_remesh(sub) -> None:
    r = sub.add_parser(
        "remesh", parents=[_common("log the operation counts of each sweep", "print nothing but errors")],
        help="remesh a mesh to a given metric (like mmg2d -in -sol -out)",
        description="Remesh --mesh-in until its edges have unit length in the metric (split, collapse, "
                    "swap, smooth), and write --mesh-out. Prints the counts, the time and the remesher's "
                    "summary. A .mesh output is Medit, with the metric written as a .sol beside it, as "
                    "mmg2d does. Under mpirun (mpirun -n N anisoadapt remesh ...) the parts are remeshed "
                    "on the N ranks (anisoadapt.parallel; --parts default: N), rank 0 reading and "
                    "writing the files (each rank its own part with --distributed-in, --distributed-out). "
                    "--threads also formats the Medit output text on that many threads.",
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
    r.add_argument("--distributed-in", action="store_true",
                   help="--mesh-in is a distributed mesh: read its parts STEM.<k>.mesh, as many as part 0 "
                        "says (Medit with DistributedPart and GlobalVertexIds sections, the metric in "
                        "STEM.<k>.sol or the parts of --metric-in), part k on rank k mod N under mpirun (one "
                        "process reads them all)")
    r.add_argument("--distributed-out", action="store_true",
                   help="also write the result as a distributed mesh beside a .mesh --mesh-out: one part per "
                        "rank (one process: one part), STEM.<rank>.mesh with DistributedPart and "
                        "GlobalVertexIds sections, its metric in STEM.<rank>.sol (or the parts of --metric-out)")
    _add_geometry_flags(r.add_argument_group("geometry (default: the polygon of --mesh-in; its labels are kept)"))
    _add_option_flags(r.add_argument_group("remesher options (RemeshOptions)"), RemeshOptions)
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
                   help="f as an expression in x, y (as for adapt --function)")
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
        epilog="Exit status: 0 on success, 2 on bad input (one line on stderr), 1 on an internal error "
               "(one line; the traceback in a temporary file, or on stderr with -v), 130 after Ctrl-C.",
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


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _internal_error(command: str, exc: BaseException, verbose: int) -> int:
    """Report an exception that is not the input's fault: one line, and the traceback
    on stderr (-v) or in a temporary file."""
    text = "".join(traceback.format_exception(exc))
    where = "traceback above"
    if verbose:
        sys.stderr.write(text)
    else:
        try:
            fd, path = tempfile.mkstemp(prefix=f"anisoadapt-{command}-", suffix=".txt")
            with os.fdopen(fd, "w") as out:
                out.write(text)
            where = f"traceback in {path}"
        except OSError as failed:  # no temporary folder: show it after all
            sys.stderr.write(text)
            where = f"traceback above; it could not be written to a file: {_one_line(failed)}"
    print(f"anisoadapt {command}: internal error: {type(exc).__name__}: {_one_line(exc)} ({where})",
          file=sys.stderr)
    return EXIT_INTERNAL


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.verbose = getattr(args, "verbose", 0)
    args.quiet = getattr(args, "quiet", False)
    _configure_logging(args.verbose, args.quiet)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print(f"anisoadapt {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except INTERNAL_ERRORS as exc:
        return _internal_error(args.command, exc, args.verbose)
    except BAD_INPUT as exc:
        print(f"anisoadapt {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - any other exception is a bug: say so, keep the traceback
        return _internal_error(args.command, exc, args.verbose)


if __name__ == "__main__":
    sys.exit(main())
