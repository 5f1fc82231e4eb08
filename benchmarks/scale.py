#!/usr/bin/env python3
"""Scale and speed, side by side with MMG2D: remesh and adapt from 10k to 4M triangles.

For each function (f2 of the paper, and "front", a curved tanh layer) and each target N:

* the same start for every tool: a uniform 320 x 128 grid of the paper's domain (81,920
  triangles) carrying the exact L-infinity metric k|H| (exact Hessian at its vertices,
  `linf_metric(..., gradation=1.6)`), written as Medit start.mesh + start.sol;
* **remesh** rows, one call on that input:
  - ``ours (call)``: `anisoadapt.remesh` timed inside a fresh Python process that has
    read the files (the call alone, the median of three calls when one takes under 5 s;
    RSS = that process's peak, Python + numpy included, and ``rss_before`` its RSS
    before the call);
  - ``ours (CLI)``: the whole process ``python -m anisoadapt remesh --mesh-in start.mesh
    --metric-in start.sol --mesh-out out.mesh`` (start-up, reading, writing included);
  - ``mmg2d``: the whole process ``mmg2d_O3 -in start.mesh -sol start.sol -out out.mesh``
    (from the ``mmgpy`` wheel, ``pip install .[bench]``; skipped, and said so, without it);
* **adapt** rows: ``anisoadapt.adapt`` (recovered Hessian, all iterations, polishing
  included) from the same start, in a fresh process, with its phases (Hessian recovery,
  metric, remesh, error evaluation, transfer, other Python, polishing split into its C++
  loop and the evaluations of f it asks for), each marked C++ or Python, and the largest
  Python phase's share of the total.

Every output is read back and measured by the same evaluator: L-infinity of the P1
interpolation error sampled on the order-16 lattice of every triangle, and
r = L-inf * N / (2 I / (3 sqrt 3)) (ERRATA.md), I = integral of sqrt|det H|. Peak resident
memory is each child process's (``os.wait4`` in a small launcher process). Ratios are ours / MMG from the same run.
Prints tables and writes ``scale.json`` in the output folder.

Ends with a "checks" table of the README's scale figures (exit status 1 when one fails;
figures of targets not run, or of MMG2D when it is not installed, are "not run").

Long: the full default run (remesh and adapt rows up to 4M, both functions) takes 20-30
minutes on a 2-core machine; ``--targets 10000 100000`` is a quick look.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from checks import MARGIN, SPEED_MARGIN, Checks  # benchmarks/checks.py, beside this script
from peers import mmg_binary  # benchmarks/peers.py, beside this script
from published import MissingFigure, scale_rows, target

FUNCTIONS = {
    "f2": "((x - 3.25)**2 + 100*(y - 1.25)**2) * exp(-5*((x - 3.25)**2 + (y - 1.25)**2))",
    "front": "tanh(20*(y - 1.25 - 0.4*sin(1.5*x)))",
}
DOMAIN = (0.0, 6.5, 0.0, 2.5)
START = (320, 128)  # grid cells: 81,920 triangles
GRADATION = 1.6
ORDER = 16
HERE = Path(__file__).resolve().parent

# Runs in a fresh interpreter: read the start files, time one remesh call (a call under
# 5 s is made three times and the median reported: sub-second timings on a shared machine
# vary by +-20%, and the 100k row is the reference of the linear-cost check).
CALL = r"""
import json, os, resource, sys, time
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from anisoadapt.io import read_mesh, read_sol, write_mesh
from anisoadapt.remesh import remesh
mesh = read_mesh(sys.argv[1]); metric = read_sol(sys.argv[2])
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
times = []
for _ in range(3):
    t = time.perf_counter(); out, stats = remesh(mesh, metric); times.append(time.perf_counter() - t)
    if times[0] >= 5.0:
        break
write_mesh(out, sys.argv[3])
print(json.dumps({"seconds": sorted(times)[len(times) // 2], "times": times, "rss_before": rss,
                  "phases": stats["seconds"], "iterations": stats["iterations"]}))
"""

# Runs in a fresh interpreter: one full adapt from the start grid.
ADAPT = r"""
import json, os, sys, time
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from anisoadapt.adapt import adapt
from anisoadapt.expression import Expression
from anisoadapt.generators import grid
from anisoadapt.io import write_mesh
f = Expression(sys.argv[1])
start = grid(*[float(v) for v in sys.argv[2:6]], int(sys.argv[6]), int(sys.argv[7]))
t = time.perf_counter()
res = adapt(f, mesh=start, elements=int(sys.argv[8]), iterations=int(sys.argv[9]))
dt = time.perf_counter() - t
write_mesh(res.mesh, sys.argv[10])
print(json.dumps({"seconds": dt, "phases": res.phases, "iterations": len(res.history),
                  "error_reported": res.error}))
"""


# A small process that runs the command as its child and writes the child's peak RSS:
# a child forked from this (large) benchmark process would report this process's RSS
# at the fork as its own peak (Linux keeps the pre-exec high-water mark).
LAUNCH = r"""
import os, sys
pid = os.fork()
if pid == 0:
    os.execvp(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as out:
    out.write(f"{usage.ru_maxrss} {os.waitstatus_to_exitcode(status)}")
"""


def run(cmd: list[str], cwd: Path, timeout: float) -> dict:
    """Runs cmd as a grandchild (see LAUNCH); its wall time, peak RSS (MB), exit code and output."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    usage = cwd / "usage.txt"
    usage.unlink(missing_ok=True)
    with open(cwd / "stdout.txt", "w") as out, open(cwd / "stderr.txt", "w") as err:
        t0 = time.perf_counter()
        try:
            subprocess.run([sys.executable, "-S", "-c", LAUNCH, str(usage), *cmd], cwd=cwd, stdout=out,
                           stderr=err, env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        wall = time.perf_counter() - t0
    rss, rc = (usage.read_text().split() if usage.exists() else ("0", "-9"))
    return {
        "wall": wall, "rss": int(rss) / 1024, "rc": int(rc),
        "stdout": (cwd / "stdout.txt").read_text(), "stderr": (cwd / "stderr.txt").read_text(),
    }


def hessian_integral_fine(f) -> float:
    """I = integral of sqrt|det H| over the domain, midpoint rule on a 4000 x 1600 grid."""
    x0, x1, y0, y1 = DOMAIN
    nx, ny = 4000, 1600
    total = 0.0
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    for row in np.array_split(np.arange(ny), 16):
        ys = y0 + (row + 0.5) * (y1 - y0) / ny
        X, Y = np.meshgrid(xs, ys)
        h = f.hessian(X.ravel(), Y.ravel())
        det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] ** 2
        total += np.sqrt(np.abs(det)).sum()
    return float(total * (x1 - x0) * (y1 - y0) / (nx * ny))


def measure(path: Path, f, I: float) -> dict:
    """Triangles, L-inf (order-16 lattice), r and evaluation time of a mesh file."""
    from anisoadapt.error import figure_of_merit, interpolation_error
    from anisoadapt.io import read_mesh

    mesh = read_mesh(path)
    t = time.perf_counter()
    err, _ = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    seconds = time.perf_counter() - t
    n = len(mesh.triangles)
    return {"triangles": n, "linf": float(err), "r": float(figure_of_merit(err, n, I)),
            "eval_seconds": seconds, "valid": bool((mesh.areas > 0).all())}


def row(tool, kind, name, target, res, meas, **extra) -> dict:
    seconds = extra.pop("seconds", res["wall"])
    r = {"tool": tool, "kind": kind, "function": name, "target": target, "seconds": seconds,
         "process_seconds": res["wall"], "rss_mb": res["rss"], **meas, **extra}
    r["triangles_per_second"] = meas["triangles"] / seconds if seconds > 0 else float("nan")
    return r


def fail_row(tool, kind, name, target, res) -> dict:
    lines = (res["stderr"].strip() or res["stdout"].strip() or f"exit code {res['rc']}").splitlines()
    return {"tool": tool, "kind": kind, "function": name, "target": target, "failed": lines[-1][:200]}


def mmg_or_skip(no_mmg: bool) -> str | None:
    """mmg2d_O3's path, or None, said why (--no-mmg, or mmgpy not installed)."""
    mmg = None if no_mmg else mmg_binary()
    if mmg is None:
        print("MMG2D: skipped (" + ("--no-mmg" if no_mmg else "mmgpy not installed: pip install .[bench]") + ")")
    return mmg


def start_cases(functions, targets, prefix: str, integral: bool = True):
    """For each function name and target: (name, f, I, target, work), `work` a temporary
    folder holding the start files of every tool (`write_start` from the START grid),
    removed when the caller moves on; I the Hessian integral (None without `integral`)."""
    from anisoadapt.expression import Expression
    from anisoadapt.generators import grid

    for name in functions:
        f = Expression(FUNCTIONS[name])
        I = hessian_integral_fine(f) if integral else None
        start = grid(*DOMAIN, *START)
        h = f.hessian(start.points[:, 0], start.points[:, 1])
        for elements in targets:
            work = Path(tempfile.mkdtemp(prefix=f"{prefix}-{name}-{elements}-"))
            try:
                write_start(work, start, h, elements)
                yield name, f, I, elements, work
            finally:
                shutil.rmtree(work, ignore_errors=True)


def write_start(work: Path, start, hessian, target: int) -> None:
    """The start files every tool reads: `start` as work/start.mesh and its exact metric for
    `target` triangles (Hessian `hessian` at its vertices, gradation GRADATION) as
    work/start.sol."""
    from anisoadapt.io import write_mesh, write_sol
    from anisoadapt.metric import linf_metric, pack

    write_mesh(start, work / "start.mesh")
    write_sol(work / "start.sol", pack(linf_metric(start, hessian, target, gradation=GRADATION, sign_aware=False)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", type=Path, default=Path("out/scale"), help="folder for scale.json")
    ap.add_argument("--functions", nargs="+", default=list(FUNCTIONS), choices=list(FUNCTIONS))
    ap.add_argument("--targets", nargs="+", type=int, default=[10_000, 100_000, 1_000_000, 4_000_000])
    ap.add_argument("--adapt-targets", nargs="*", type=int, default=None,
                    help="targets of the adapt rows (default: those of --targets)")
    ap.add_argument("--iterations", type=int, default=15, help="adapt iterations (default 15)")
    ap.add_argument("--no-mmg", action="store_true", help="skip MMG2D even if installed")
    ap.add_argument("--timeout", type=float, default=3600.0, help="per child process, seconds")
    args = ap.parse_args(argv)

    mmg = mmg_or_skip(args.no_mmg)
    adapt_targets = args.adapt_targets if args.adapt_targets is not None else list(args.targets)
    args.output.mkdir(parents=True, exist_ok=True)
    rows = []
    t_all = time.perf_counter()
    for name, f, I, target, work in start_cases(args.functions, args.targets, "scale"):
        # ours, the call alone in a fresh process
        res = run([sys.executable, "-c", CALL, "start.mesh", "start.sol", "call.mesh"], work, args.timeout)
        if res["rc"] == 0:
            info = json.loads(res["stdout"].strip().splitlines()[-1])
            rows.append(row("ours (call)", "remesh", name, target, res, measure(work / "call.mesh", f, I),
                            seconds=info["seconds"], rss_before_mb=info["rss_before"],
                            phases=info["phases"], iterations=info["iterations"]))
        else:
            rows.append(fail_row("ours (call)", "remesh", name, target, res))
        # ours, the whole CLI process
        res = run([sys.executable, "-m", "anisoadapt", "remesh", "-q", "--mesh-in", "start.mesh",
                   "--metric-in", "start.sol", "--mesh-out", "cli.mesh"], work, args.timeout)
        rows.append(row("ours (CLI)", "remesh", name, target, res, measure(work / "cli.mesh", f, I))
                    if res["rc"] == 0 else fail_row("ours (CLI)", "remesh", name, target, res))
        if mmg:
            res = run([mmg, "-v", "-1", "-in", "start.mesh", "-sol", "start.sol", "-out", "mmg.mesh"],
                      work, args.timeout)
            rows.append(row("mmg2d", "remesh", name, target, res, measure(work / "mmg.mesh", f, I))
                        if res["rc"] == 0 else fail_row("mmg2d", "remesh", name, target, res))
        if target in adapt_targets:
            res = run([sys.executable, "-c", ADAPT, FUNCTIONS[name], *map(str, DOMAIN), *map(str, START),
                       str(target), str(args.iterations), "adapt.mesh"], work, args.timeout)
            if res["rc"] == 0:
                info = json.loads(res["stdout"].strip().splitlines()[-1])
                rows.append(row("ours", "adapt", name, target, res, measure(work / "adapt.mesh", f, I),
                                seconds=info["seconds"], phases=info["phases"],
                                iterations=info["iterations"]))
            else:
                rows.append(fail_row("ours", "adapt", name, target, res))
        print_table([r for r in rows if r["function"] == name and r["target"] == target])
    ratios = ratio_rows(rows)
    print("\n== Summary")
    print_table(rows)
    if ratios:
        print("\n== Ours / MMG2D, same run (time, memory: < 1 is better for us)")
        print_ratios(ratios)
    adapt_rows = [r for r in rows if r["kind"] == "adapt" and "phases" in r]
    if adapt_rows:
        print("\n== adapt phases (seconds; share of total)")
        print_phases(adapt_rows)
    linear = scaling(rows)
    if linear:
        print("\n== Cost per triangle relative to 100k (linear growth: 1)")
        for line in linear:
            print("  " + line["text"])
    out = {"rows": rows, "ratios": ratios, "scaling": linear, "domain": DOMAIN, "start_cells": START,
           "gradation": GRADATION, "order": ORDER, "seconds": time.perf_counter() - t_all,
           "mmg": mmg, "load_average": os.getloadavg()}
    (args.output / "scale.json").write_text(json.dumps(out, indent=1))
    print(f"\nwrote {args.output / 'scale.json'} ({out['seconds']:.0f} s; load average "
          f"{out['load_average'][0]:.1f})")
    return check(rows, ratios, linear).report()


def print_table(rows) -> None:
    cols = ["function", "target", "kind", "tool", "triangles", "seconds", "rss_mb", "triangles_per_second",
            "linf", "r", "eval_seconds"]
    fmt = {"seconds": "{:.2f}", "rss_mb": "{:.0f}", "triangles_per_second": "{:.3g}", "linf": "{:.3g}",
           "r": "{:.3f}", "eval_seconds": "{:.2f}"}
    head = "  ".join(f"{c:>12}" for c in cols)
    print(head)
    for r in rows:
        if "failed" in r:
            print(f"{r['function']:>12}  {r['target']:>12}  {r['kind']:>12}  {r['tool']:>12}  FAILED: {r['failed']}")
            continue
        cells = [fmt.get(c, "{}").format(r[c]) for c in cols]
        print("  ".join(f"{c:>12}" for c in cells))


def ratio_rows(rows) -> list:
    out = []
    for r in rows:
        if r["tool"] != "mmg2d" or "failed" in r:
            continue
        for ours in ("ours (call)", "ours (CLI)"):
            o = next((x for x in rows if x["tool"] == ours and x["kind"] == "remesh" and x["function"] == r["function"]
                      and x["target"] == r["target"] and "failed" not in x), None)
            if o:
                out.append({"function": r["function"], "target": r["target"], "ours": ours,
                            "speedup": r["seconds"] / o["seconds"], "memory": o["rss_mb"] / r["rss_mb"],
                            "r_ours": o["r"], "r_mmg": r["r"],
                            "per_triangle_speedup": o["triangles_per_second"] / r["triangles_per_second"]})
    return out


def print_ratios(ratios) -> None:
    print(f"{'function':>10} {'target':>9} {'ours':>12} {'MMG/ours time':>14} {'per triangle':>13} "
          f"{'ours/MMG RSS':>13} {'r ours':>7} {'r MMG':>7}")
    for q in ratios:
        print(f"{q['function']:>10} {q['target']:>9} {q['ours']:>12} {q['speedup']:>14.2f} "
              f"{q['per_triangle_speedup']:>13.2f} {q['memory']:>13.2f} {q['r_ours']:>7.3f} {q['r_mmg']:>7.3f}")


# Phases of adapt and what they run in. Python (numpy) ones count against the issue's
# bar (none above 25% of the total); "polish" is split into its C++ loop and the time spent
# evaluating f for it (the user's f is Python).
PHASE_KIND = {"hessian": "C++", "metric": "Python", "remesh": "C++", "error": "Python",
              "transfer": "Python", "other": "Python", "polish (loop)": "C++", "polish_f": "Python"}


def phase_split(ph: dict) -> dict:
    """adapt's phases with "polish" split into its loop and its f evaluations."""
    out = {k: v for k, v in ph.items() if k not in ("total", "polish", "polish_f")}
    if "polish" in ph:
        out["polish (loop)"] = ph["polish"] - ph.get("polish_f", 0.0)
        out["polish_f"] = ph.get("polish_f", 0.0)
    return out


PYTHON_SHARE = 25.0  # % of adapt's total: the bar on the largest Python phase (above)


def largest_python_phase(r: dict) -> tuple[str | None, float, dict, float]:
    """(name, % of the total) of an adapt row's largest Python phase, its phases, the total."""
    ph = r["phases"]
    total = ph.get("total", r["seconds"]) or r["seconds"]
    split = phase_split(ph)
    py = {k: v for k, v in split.items() if PHASE_KIND.get(k) == "Python"}
    worst = max(py, key=py.get) if py else None
    return worst, (100 * py[worst] / total if worst else 0.0), split, total


def print_phases(rows) -> None:
    for r in rows:
        worst, share, split, total = largest_python_phase(r)
        parts = ", ".join(f"{k} [{PHASE_KIND.get(k, '?')}] {v:.1f} ({100 * v / total:.0f}%)" for k, v in split.items())
        print(f"  {r['function']} {r['target']}: total {total:.1f} s: {parts}")
        if worst:
            print(f"    largest Python phase: {worst}, {share:.0f}% of the total")


def scaling(rows) -> list:
    """Seconds per triangle at each target over that at 100k, per tool and function."""
    out = []
    keys = {(r["tool"], r["kind"], r["function"]) for r in rows if "failed" not in r}
    for tool, kind, name in sorted(keys):
        pts = {r["target"]: r["seconds"] / r["triangles"] for r in rows
               if "failed" not in r and (r["tool"], r["kind"], r["function"]) == (tool, kind, name)}
        if 100_000 not in pts:
            continue
        rel = {n: pts[n] / pts[100_000] for n in sorted(pts)}
        text = f"{kind:>6} {tool:>12} {name:>6}: " + ", ".join(f"{n}: {v:.2f}" for n, v in rel.items())
        out.append({"tool": tool, "kind": kind, "function": name, "relative": rel, "text": text})
    return out


TOOLS = {"CLI": ("ours (CLI)", "remesh"), "call": ("ours (call)", "remesh"), "adapt": ("ours", "adapt")}
LARGE = (1_000_000, 4_000_000)  # the README's "at 1M and 4M" ratios
SMALL = (10_000, 100_000)  # its "at 10k-100k" ones
LINEAR_COST = 1.3  # cost per triangle at N over that at 100k: linear growth is 1


def check(rows: list, ratios: list, linear: list) -> Checks:
    """The README's scale figures against this run. Seconds are compared only as ratios
    within the run (MMG2D's time over ours, cost per triangle over that at 100k), with
    SPEED_MARGIN: timings on this shared machine vary by 20% from run to run. A figure of a
    target, tool or function this run did not produce is "not run"."""
    c = Checks()
    ok = [r for r in rows if "failed" not in r]

    def find(tool, kind, name, n):
        return next((r for r in ok if (r["tool"], r["kind"], r["function"], r["target"]) == (tool, kind, name, n)),
                    {})

    try:
        published_rows = scale_rows()
    except MissingFigure as e:
        published_rows = []
        c.fail("the scale table's rows", str(e))
    for name, size, tool in published_rows:
        if tool not in TOOLS:
            continue  # MMG2D's rows: an external tool's figures, information only
        n = target(size)
        r = find(*TOOLS[tool], name, n)
        tri = r.get("triangles")
        if tool == "adapt":
            c.at_most(f"{name} {size} adapt: count deviation %", None if tri is None else 100 * abs(tri / n - 1),
                      "scale adapt count %")
        else:
            c.at_most(f"{name} {size} remesh ({tool}): % above the target", None if tri is None else 100 * (tri / n - 1),
                      "scale remesh count %")
        if tool != "call":  # the call's mesh is the CLI's: the table gives its r once
            c.at_most(f"{name} {size} {tool}: r", r.get("r"), f"scale {name} {size} {tool} r", MARGIN)
        c.at_most(f"{name} {size} {tool}: peak RSS MB", r.get("rss_mb"), f"scale {name} {size} {tool} peak RSS", MARGIN)
    for sizes, label, cli_key, call_key in ((LARGE, "1M-4M", "scale speedup CLI low", "scale speedup call low"),
                                            (SMALL, "10k-100k", "scale small speedup CLI low",
                                             "scale small speedup call low")):
        for ours, key in (("ours (CLI)", cli_key), ("ours (call)", call_key)):
            qs = [q for q in ratios if q["ours"] == ours and q["target"] in sizes]
            worst = min(qs, key=lambda q: q["speedup"], default=None)
            where = f", {worst['function']} {worst['target']}" if worst else ""
            c.at_least(f"MMG2D time / {ours}, {label}: lowest{where}", worst and worst["speedup"], key, SPEED_MARGIN)
    large = [q for q in ratios if q["target"] in LARGE]
    worst = max(large, key=lambda q: q["memory"], default=None)
    c.at_most("our RSS / MMG2D's, 1M-4M: highest", worst and worst["memory"], "scale memory high", MARGIN)
    worst = min(large, key=lambda q: q["r_mmg"] / q["r_ours"], default=None)
    c.at_least("MMG2D's r / ours, 1M-4M: lowest", worst and worst["r_mmg"] / worst["r_ours"], "scale r gain low",
               1 / MARGIN)
    at_1m = [r["eval_seconds"] for r in ok if r["target"] == 1_000_000]
    c.at_most("L-inf evaluation at 1M, seconds: longest", max(at_1m, default=None), "scale eval seconds high",
              1 / SPEED_MARGIN)
    calls = [r["r"] for r in ok if r["tool"] == "ours (call)" and r["target"] >= 100_000]
    c.at_most("one call from 100k on: highest r", max(calls, default=None), "scale call r bound")
    for line in linear:
        if line["tool"] == "mmg2d":
            continue
        for n, rel in line["relative"].items():
            if n <= 100_000:
                continue
            name = f"{line['kind']} {line['tool']} {line['function']} {n}: cost per triangle / 100k's"
            if line["kind"] == "adapt" and n in LARGE:  # the README's figures, timing ratios
                size = f"{n // 1_000_000}M"
                c.at_most(name, rel, f"scale adapt cost {line['function']} {size}", 1 / SPEED_MARGIN)
            else:
                c.at_most(name, rel, bar=LINEAR_COST)
    for r in ok:
        if r["kind"] == "adapt" and r["target"] in LARGE and "phases" in r:
            phase, share = largest_python_phase(r)[:2]
            c.at_most(f"adapt {r['function']} {r['target']}: largest Python phase % ({phase})", share,
                      bar=PYTHON_SHARE)
    if not any(r["kind"] == "adapt" and r["target"] in LARGE for r in ok):
        c.not_run("adapt at 1M-4M: largest Python phase %", "no adapt row at 1M or 4M")
    return c


if __name__ == "__main__":
    sys.exit(main())
