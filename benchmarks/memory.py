#!/usr/bin/env python3
"""Memory and size (issue 18, item 3): where a large remesh's memory goes, and 10M triangles in one process.

From scale.py's start (the 320 x 128 grid of the paper's domain with the exact L-infinity
metric of f2 for N triangles, Medit start.mesh + start.sol), for each target N (default
1M and 10M):

* ``CLI T/P`` rows: the whole process ``python -m anisoadapt remesh -q --mesh-in start.mesh
  --metric-in start.sol --mesh-out out.mesh --threads T --parts P`` (1/1, the serial loop,
  and 2/0, two threads with the automatic parts), its wall seconds and peak RSS
  (``os.wait4`` in scale.py's launcher), the triangles written, seconds and bytes per
  triangle;
* ``mmg2d`` at the targets up to ``--mmg-max`` (default 1M): ``mmg2d_O3 -v -1 -in
  start.mesh -sol start.sol -out mmg.mesh`` (the ``mmgpy`` wheel; skipped without it);
* the **breakdown** of the serial call at each N, in a fresh process: its RSS after the
  imports (Python, numpy, meshio, the core), after reading the files, and the peak of the
  call (VmHWM), beside what the core reports (``stats["memory"]``): the TDS's vertex and
  face slots times their bytes (CGAL's containers keep the most slots ever in use), the
  per-vertex arrays beside it, and the output arrays (40 bytes a vertex, 24 a triangle),
  which are allocated while the TDS is alive.

Prints the tables, writes ``memory.json`` in the output folder and ends with the issue's
bars as checks: the 10M serial process completes, its seconds per triangle within 1.2 x and
its bytes per triangle within 1.1 x those of the 1M process (the same for 2 threads), and
the 1M process's peak RSS at most MMG2D's (1 thread and 2). Exit status 1 when one fails.

Long: about 10 minutes on a 2-core machine (the 10M rows take most of it).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported

import argparse
import json
import sys
import time
from pathlib import Path

from checks import MARGIN, Checks  # benchmarks/checks.py, beside this script
from scale import DOMAIN, FUNCTIONS, GRADATION, START, mmg_or_skip, run, start_cases

CONFIGS = [(1, 1), (2, 0)]  # threads, parts of the CLI rows
TIME_RATIO, MEMORY_RATIO = 1.2, 1.1  # 10M's per-triangle cost against 1M's (issue 18, item 3)
MB = 1024 * 1024

# Runs in a fresh interpreter: RSS after the imports and the read, then one serial call.
BREAKDOWN = r"""
import json, os, sys
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
def rss(key):
    return next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith(key))
import anisoadapt.cli  # what the CLI process imports
from anisoadapt import _core
from anisoadapt.io import read_mesh, read_sol
from anisoadapt.options import RemeshOptions
imports = rss("VmRSS")
mesh = read_mesh(sys.argv[1]); metric = read_sol(sys.argv[2])
read = rss("VmRSS")
p, t, m, stats = _core.remesh(mesh.points, mesh.triangles, metric, RemeshOptions(threads=1, parts=1).to_core())
print(json.dumps({"imports": imports, "read": read, "peak": rss("VmHWM"), "points": len(p), "triangles": len(t),
                  "memory": stats["memory"]}))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", type=Path, default=Path("out/memory"), help="folder for memory.json")
    ap.add_argument("--function", default="f2", choices=list(FUNCTIONS))
    ap.add_argument("--targets", nargs="+", type=int, default=[1_000_000, 10_000_000])
    ap.add_argument("--mmg-max", type=int, default=1_000_000, help="run MMG2D up to this target")
    ap.add_argument("--no-mmg", action="store_true", help="skip MMG2D even if installed")
    ap.add_argument("--timeout", type=float, default=3600.0, help="per child process, seconds")
    args = ap.parse_args(argv)

    mmg = mmg_or_skip(args.no_mmg)
    args.output.mkdir(parents=True, exist_ok=True)
    rows, breakdowns = [], []
    t_all = time.perf_counter()
    for _, _, _, target, work in start_cases([args.function], args.targets, "memory", integral=False):
        for threads, parts in CONFIGS:
            rows.append(process_row(work, target, f"CLI {threads}/{parts}", [
                sys.executable, "-m", "anisoadapt", "remesh", "-q", "--mesh-in", "start.mesh", "--metric-in",
                "start.sol", "--mesh-out", "out.mesh", "--report", "report.json", "--threads", str(threads),
                "--parts", str(parts)], args.timeout, report=True))
        if mmg and target <= args.mmg_max:
            rows.append(process_row(work, target, "mmg2d", [mmg, "-v", "-1", "-in", "start.mesh", "-sol", "start.sol",
                                                            "-out", "mmg.mesh"], args.timeout, report=False))
        res = run([sys.executable, "-c", BREAKDOWN, "start.mesh", "start.sol"], work, args.timeout)
        if res["rc"] == 0:
            breakdowns.append({"target": target, **json.loads(res["stdout"].strip().splitlines()[-1])})
        else:
            breakdowns.append({"target": target, "failed": (res["stderr"] or res["stdout"]).strip()[-200:]})
        print_rows([r for r in rows if r["target"] == target])
    print("\n== Summary")
    print_rows(rows)
    print("\n== Breakdown of the serial call (MB)")
    print_breakdowns(breakdowns)
    out = {"function": args.function, "rows": rows, "breakdowns": breakdowns, "domain": DOMAIN,
           "start_cells": START, "gradation": GRADATION, "seconds": time.perf_counter() - t_all, "mmg": mmg,
           "cores": os.cpu_count(), "load_average": os.getloadavg()}
    (args.output / "memory.json").write_text(json.dumps(out, indent=1))
    print(f"\nwrote {args.output / 'memory.json'} ({out['seconds']:.0f} s)")
    return check(rows, breakdowns, args.targets, args.function).report()


def process_row(work: Path, target: int, tool: str, cmd: list, timeout: float, report: bool) -> dict:
    load = os.getloadavg()[0]
    res = run(cmd, work, timeout)
    row = {"tool": tool, "target": target, "seconds": res["wall"], "rss_mb": res["rss"], "rc": res["rc"], "load": load}
    if res["rc"] != 0:
        row["failed"] = (res["stderr"].strip() or res["stdout"].strip() or f"exit code {res['rc']}")[-200:]
        return row
    if report:
        rep = json.loads((work / "report.json").read_text())
        row.update(triangles=rep["triangles"], parts=rep["stats"]["parts"], remesh_seconds=rep["timings"]["remesh"])
    else:
        from anisoadapt.io import read_mesh

        row["triangles"] = read_mesh(work / "mmg.mesh").n_triangles
    row["us_per_triangle"] = 1e6 * row["seconds"] / row["triangles"]
    row["bytes_per_triangle"] = row["rss_mb"] * MB / row["triangles"]
    return row


def print_rows(rows) -> None:
    print(f"{'target':>9} {'tool':>9} {'parts':>5} {'triangles':>10} {'seconds':>8} {'RSS MB':>8} "
          f"{'us/tri':>7} {'B/tri':>6} {'load':>4}")
    for r in rows:
        head = f"{r['target']:>9} {r['tool']:>9}"
        if "failed" in r:
            print(f"{head} FAILED: {r['failed']}")
            continue
        print(f"{head} {r.get('parts', ''):>5} {r['triangles']:>10} {r['seconds']:>8.2f} {r['rss_mb']:>8.0f} "
              f"{r['us_per_triangle']:>7.2f} {r['bytes_per_triangle']:>6.0f} {r['load']:>4.1f}")


def parts_of(b: dict) -> dict:
    """The breakdown of a serial call's peak in MB."""
    m = b["memory"]
    tds = (m["vertex_slots"] * m["vertex_bytes"] + m["face_slots"] * m["face_bytes"]) / MB
    out = (40 * b["points"] + 24 * b["triangles"]) / MB
    known = {"Python and imports": b["imports"] / MB, "input (read)": (b["read"] - b["imports"]) / MB,
             "TDS slots": tds, "per-vertex arrays": m["side_bytes"] / MB, "output arrays": out}
    return {**known, "other": b["peak"] / MB - sum(known.values()), "peak": b["peak"] / MB}


def print_breakdowns(breakdowns) -> None:
    for b in breakdowns:
        if "failed" in b:
            print(f"  {b['target']}: FAILED: {b['failed']}")
            continue
        m = b["memory"]
        print(f"  {b['target']}: {b['triangles']} triangles, {b['points']} vertices; TDS {m['vertex_slots']} vertex "
              f"slots x {m['vertex_bytes']} B + {m['face_slots']} face slots x {m['face_bytes']} B")
        print("    " + ", ".join(f"{k} {v:.1f}" for k, v in parts_of(b).items()))


def find(rows, tool, target) -> dict:
    return next((r for r in rows if r["tool"] == tool and r["target"] == target and "failed" not in r), {})


def check(rows, breakdowns, targets, function) -> Checks:
    """The issue's bars, and for f2 the README's figures: the TDS at 1M (to its rounding),
    the 10M serial count (0.1%) and peak memory (within MARGIN)."""
    c = Checks()
    small, big = 1_000_000, 10_000_000
    if function == "f2":
        b = next((b for b in breakdowns if b["target"] == small and "failed" not in b), None)
        c.within("1M serial call: TDS MB against the README's", parts_of(b)["TDS slots"] if b else None,
                 key="memory TDS 1M MB", rel=0.001)
        ten = find(rows, "CLI 1/1", big)
        c.within("10M serial CLI: triangles against the README's", ten.get("triangles"), key="memory 10M triangles",
                 rel=0.001)
        c.at_most("10M serial CLI: peak GB against the README's", ten["rss_mb"] / 1024 if ten else None,
                  key="memory 10M peak GB", factor=MARGIN)
    for threads, parts in CONFIGS:
        tool = f"CLI {threads}/{parts}"
        if big not in targets or small not in targets:
            c.not_run(f"{tool}: 10M against 1M", "--targets lacks 1000000 or 10000000")
        else:
            a, b = find(rows, tool, small), find(rows, tool, big)
            if not b:
                c.fail(f"{tool}: 10M completes", next((r.get("failed", "") for r in rows
                                                      if r["tool"] == tool and r["target"] == big), ""))
            ok = bool(a and b)
            c.at_most(f"{tool}: seconds per triangle 10M / 1M",
                      b["us_per_triangle"] / a["us_per_triangle"] if ok else None, bar=TIME_RATIO)
            c.at_most(f"{tool}: bytes per triangle 10M / 1M",
                      b["bytes_per_triangle"] / a["bytes_per_triangle"] if ok else None, bar=MEMORY_RATIO)
        ours, mmg = find(rows, tool, small), find(rows, "mmg2d", small)
        if not mmg:
            c.not_run(f"{tool}: 1M peak RSS / MMG2D's", "MMG2D not run at 1M")
        else:
            c.at_most(f"{tool}: 1M peak RSS / MMG2D's", ours["rss_mb"] / mmg["rss_mb"] if ours else None, bar=1.0)
    return c


if __name__ == "__main__":
    sys.exit(main())
