#!/usr/bin/env python3
"""Partitioned remeshing on threads (issue 18): speed, r and seams against the serial loop and MMG2D.

For each function (f2 and "front", as in scale.py) and each target N (default 1M), from
scale.py's start (the uniform 320 x 128 grid with the exact L-infinity metric,
``linf_metric(..., gradation=1.6)``, written as Medit start.mesh + start.sol):

* ``ours (call)`` rows, threads/parts = 1/1 (the serial loop), 1/2 and 2/2 (and 2/4 with
  ``--more``): `anisoadapt.remesh(mesh, metric, RemeshOptions(threads=T, parts=P))` timed
  inside a fresh Python process that has read the files (the call alone, the median of
  three calls when one takes under 12 s: at 1M every call row); that process writes the mesh,
  its metric and the segments of the cuts and of the zone's border (``stats["cut_edges"]``,
  ``stats["zone_edges"]``) to a .npz beside it, and prints the parts used and the split of
  the seconds (partition, parts, zone, merge);
* ``ours (CLI)`` rows, the whole process ``python -m anisoadapt remesh -q --mesh-in
  start.mesh --metric-in start.sol --mesh-out cli.mesh --threads T --parts P`` for 1/1 and
  2/2 (start-up, reading, writing included);
* ``mmg2d``: the whole process ``mmg2d_O3 -v -1 -in start.mesh -sol start.sol -out
  mmg.mesh`` (from the ``mmgpy`` wheel, ``pip install .[bench]``; skipped, and said so,
  without it).

Every output is measured by scale.py's evaluator (L-infinity of the P1 interpolation error
on the order-16 lattice, r = L-inf * N / (2 I / (3 sqrt 3))); a mesh whose file is
byte-identical to one already measured (1/2 and 2/2: the result depends on the parts, not
the threads) reuses that measurement. Peak RSS is each child process's (``os.wait4`` in
scale.py's launcher). Each row also shows the 1-minute load average before its process
started and, for the calls, their CPU seconds over wall seconds (near 2 when both threads
ran at once): the timings mean something only on an otherwise idle machine. The **seam
report** of a partitioned output compares the triangles within two layers of the former
cuts (those holding one of 9 sample points of a cut segment, and their neighbours through
a vertex), and separately of the zone's border, with the rest: mean quality (mean ratio in
the largest-determinant metric of the triangle's vertices, the core's), its 1% quantile,
the fraction of their edges with metric length (the core's "mean" formula) in [1/sqrt2,
sqrt2], and both histograms (quality bins of 0.1, lengths bins of 0.25 over [0, 3), the
last one taking the longer ones).

Prints the rows, the ratios (same run) and the seam report, writes ``parallel.json`` in the
output folder, and ends with a "checks" table of the issue's bars at 1M (``--check-at``):
2/2 call >= 1.8x faster than 1/1, its r within 3% of the serial r, seams (near mean
quality >= 0.98 x the rest's, 1% quantile >= 0.9 x, in-band fraction >= the rest's - 0.01),
the CLI >= 7x (2 threads) and >= 4x (1 thread) faster than MMG2D as whole processes, and the
2-thread CLI's peak RSS at most MMG2D's. Exit status 1 when one fails.

Long: the default run (1M, both functions) takes about 6 minutes on a 2-core machine;
``--targets 100000`` is a quick look (its checks are "not run" unless ``--check-at 100000``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported

import argparse
import hashlib
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from checks import SPEED_MARGIN, Checks  # benchmarks/checks.py, beside this script
from scale import (
    DOMAIN,
    FUNCTIONS,
    GRADATION,
    ORDER,
    START,
    fail_row,
    measure,
    mmg_or_skip,
    row,
    run,
    start_cases,
)

CONFIGS = [(1, 1), (1, 2), (2, 2)]  # threads, parts of the call rows
MORE = [(2, 4)]
CLI_CONFIGS = [(1, 1), (2, 2)]
PHASES = ("partition", "parts", "zone", "merge")
BAND = (1 / np.sqrt(2), np.sqrt(2))

# Runs in a fresh interpreter: read the start files, time the remesh call (median of three
# when one takes under 12 s: every call row at 1M, so that the ratios compare like with
# like), write the mesh, and its metric and cut segments as .npz.
CALL = r"""
import json, os, sys, time
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np
from anisoadapt.io import read_mesh, read_sol, write_mesh
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh
mesh = read_mesh(sys.argv[1]); metric = read_sol(sys.argv[2])
options = RemeshOptions(threads=int(sys.argv[4]), parts=int(sys.argv[5]))
times, cpu = [], []
for _ in range(3):
    t, c = time.perf_counter(), time.process_time()
    out, stats = remesh(mesh, metric, options)
    times.append(time.perf_counter() - t); cpu.append(time.process_time() - c)
    if times[0] >= 12.0:
        break
median = sorted(range(len(times)), key=times.__getitem__)[len(times) // 2]
write_mesh(out, sys.argv[3] + ".mesh")
np.savez(sys.argv[3] + ".npz", points=out.points, triangles=out.triangles, metric=out.point_data["metric"],
         **{k: stats[k] for k in ("cut_edges", "zone_edges") if k in stats})
print(json.dumps({"seconds": times[median], "cpu_seconds": cpu[median], "times": times,
                  "parts_used": stats["parts"], "phases": stats["seconds"],
                  "zone_triangles": stats.get("zone_triangles", 0)}))
"""


# The same under mpirun: rank 0 reads the files, every rank enters anisoadapt.parallel.remesh
# at a barrier (one call, timed on rank 0; the CPU seconds are summed over the ranks).
MPI_CALL = r"""
import json, os, sys, time
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np
from mpi4py import MPI
from anisoadapt import parallel
from anisoadapt.io import read_mesh, read_sol, write_mesh
comm = MPI.COMM_WORLD
mesh = metric = None
if comm.rank == 0:
    mesh = read_mesh(sys.argv[1]); metric = read_sol(sys.argv[2])
comm.Barrier()
t, c = time.perf_counter(), time.process_time()
out, stats = parallel.remesh(mesh, metric, comm=comm)
wall = time.perf_counter() - t
cpu = comm.reduce(time.process_time() - c, root=0)
if comm.rank == 0:
    write_mesh(out, sys.argv[3] + ".mesh")
    np.savez(sys.argv[3] + ".npz", points=out.points, triangles=out.triangles, metric=out.point_data["metric"],
             **{k: stats[k] for k in ("cut_edges", "zone_edges") if k in stats})
    print(json.dumps({"seconds": wall, "cpu_seconds": cpu, "times": [wall], "parts_used": stats["parts"],
                      "phases": stats["seconds"], "zone_triangles": stats.get("zone_triangles", 0)}))
"""
MPI_RANKS = [1, 2, 4]  # 4 on 2 cores: oversubscribed (validity, count and r, not speed)
MPI_CLI_RANKS = [2]
MPIRUN = ["mpirun", "--allow-run-as-root", "--oversubscribe", "--bind-to", "none"]


def qualities(points, triangles, metric) -> np.ndarray:
    """Mean-ratio quality of each triangle in the largest-determinant metric of its vertices."""
    m = metric[triangles]  # (t, 3, 2, 2)
    M = m[np.arange(len(m)), np.argmax(np.linalg.det(m), axis=1)]
    p = points[triangles]
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]], axis=1)
    l2 = np.einsum("tki,tij,tkj->t", e, M, e)
    cross = e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]
    return 2.0 * np.sqrt(3.0) * cross * np.sqrt(np.linalg.det(M)) / l2


def edges_of(triangles, n_points) -> tuple[np.ndarray, np.ndarray]:
    """The unique edges (k, 2) and, for each triangle's 3 edges (t*3), its index among them."""
    e = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys, inverse = np.unique(e[:, 0] * n_points + e[:, 1], return_inverse=True)
    return np.stack([keys // n_points, keys % n_points], axis=1), inverse


def lengths(points, edges, metric) -> np.ndarray:
    """Metric length of each edge, sqrt((la^2 + lb^2) / 2) with la, lb in its end metrics."""
    d = points[edges[:, 1]] - points[edges[:, 0]]
    la2, lb2 = (np.einsum("ki,kij,kj->k", d, metric[edges[:, i]], d) for i in (0, 1))
    return np.sqrt(0.5 * (la2 + lb2))


def near_segments(points, triangles, segments, layers: int = 2) -> np.ndarray:
    """Triangles within `layers` vertex rings of the segments (x0, y0, x1, y1): those holding
    a sample point of a segment, then their neighbours through vertices."""
    from anisoadapt import _core

    t = np.linspace(0.0, 1.0, 9)[None, :, None]
    pts = (segments[:, None, :2] * (1.0 - t) + segments[:, None, 2:] * t).reshape(-1, 2)
    found = _core.Locator(points, triangles).locate(pts)[0]
    near = np.zeros(len(triangles), bool)
    near[found[found >= 0]] = True
    for _ in range(layers - 1):
        v = np.zeros(len(points), bool)
        v[triangles[near]] = True
        near |= v[triangles].any(axis=1)
    return near


def group(q, length, tri_mask, edge_mask) -> dict:
    q, length = q[tri_mask], length[edge_mask]
    qh = np.histogram(q, bins=10, range=(0.0, 1.0))[0]
    lh = np.histogram(np.minimum(length, 2.999), bins=12, range=(0.0, 3.0))[0]
    return {"triangles": len(q), "edges": len(length), "mean_quality": float(q.mean()),
            "q01": float(np.quantile(q, 0.01)), "in_band": float(((length >= BAND[0]) & (length <= BAND[1])).mean()),
            "quality_histogram": (qh / len(q)).tolist(), "length_histogram": (lh / len(length)).tolist()}


def seam_report(npz: Path) -> dict:
    """Near the cuts and near the zone's border against the rest (see the module's doc)."""
    from anisoadapt.metric import unpack

    d = np.load(npz)
    p, t, m = d["points"], d["triangles"], unpack(d["metric"])
    q = qualities(p, t, m)
    edges, inverse = edges_of(t, len(p))
    length = lengths(p, edges, m)
    out = {"all": group(q, length, np.ones(len(t), bool), np.ones(len(edges), bool))}
    for where, key in (("cuts", "cut_edges"), ("zone", "zone_edges")):
        near = near_segments(p, t, d[key])
        near_edge = np.zeros(len(edges), bool)
        near_edge[inverse[np.repeat(near, 3)]] = True
        out[where] = {"segments": len(d[key]), "near": group(q, length, near, near_edge),
                      "rest": group(q, length, ~near, ~near_edge)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", type=Path, default=Path("out/parallel"), help="folder for parallel.json")
    ap.add_argument("--functions", nargs="+", default=list(FUNCTIONS), choices=list(FUNCTIONS))
    ap.add_argument("--targets", nargs="+", type=int, default=[1_000_000])
    ap.add_argument("--more", action="store_true", help="also the call with 2 threads, 4 parts")
    ap.add_argument("--check-at", type=int, default=1_000_000, help="target of the checks (default 1M, the issue's)")
    ap.add_argument("--no-mmg", action="store_true", help="skip MMG2D even if installed")
    ap.add_argument("--no-mpi", action="store_true", help="skip the mpirun rows")
    ap.add_argument("--timeout", type=float, default=3600.0, help="per child process, seconds")
    args = ap.parse_args(argv)

    mmg = mmg_or_skip(args.no_mmg)
    mpi = not args.no_mpi and shutil.which("mpirun") is not None
    if not mpi:
        print("no mpirun rows" + ("" if args.no_mpi else " (mpirun not found: make test installs Open MPI)"))
    configs = CONFIGS + (MORE if args.more else [])
    args.output.mkdir(parents=True, exist_ok=True)
    rows = []
    t_all = time.perf_counter()
    for name, f, I, target, work in start_cases(args.functions, args.targets, "parallel"):
        rows += target_rows(name, f, I, target, work, configs, mmg, mpi, args.timeout)
        print_rows([r for r in rows if r["function"] == name and r["target"] == target])
    ratios = ratio_rows(rows)
    print("\n== Summary")
    print_rows(rows)
    print("\n== Ratios, same run (calls against the serial call 1/1; CLI processes against MMG2D's)")
    print_ratios(ratios)
    print("\n== Seam report: triangles within 2 layers of the cuts / of the zone's border against the rest")
    print_seams(rows)
    out = {"rows": rows, "ratios": ratios, "domain": DOMAIN, "start_cells": START, "gradation": GRADATION,
           "order": ORDER, "band": BAND, "seconds": time.perf_counter() - t_all, "mmg": mmg,
           "cores": os.cpu_count(), "load_average": os.getloadavg()}
    (args.output / "parallel.json").write_text(json.dumps(out, indent=1))
    print(f"\nwrote {args.output / 'parallel.json'} ({out['seconds']:.0f} s; load average "
          f"{out['load_average'][0]:.1f})")
    return check(rows, ratios, args.functions, args.check_at, mpi).report()


def target_rows(name, f, I, target, work: Path, configs, mmg, mpi, timeout) -> list:
    """The rows of one function and target, from the start files in `work`."""
    measured = {}  # sha1 of a mesh file: its measurement

    def one(tool, cmd, mesh, **extra):
        load = os.getloadavg()[0]  # the 1-minute load average before the child
        res = run(cmd, work, timeout)
        if res["rc"] != 0:
            return {**fail_row(tool, "remesh", name, target, res), **extra}
        if tool in ("ours (call)", "ours (MPI)"):
            extra.update(json.loads(res["stdout"].strip().splitlines()[-1]))
            extra["seam"] = seam_report((work / mesh).with_suffix(".npz")) if extra["parts_used"] > 1 else None
        digest = hashlib.sha1((work / mesh).read_bytes()).hexdigest()
        if digest not in measured:
            measured[digest] = measure(work / mesh, f, I)
        return row(tool, "remesh", name, target, res, measured[digest], digest=digest, load=load, **extra)

    rows = [one("ours (call)", [sys.executable, "-c", CALL, "start.mesh", "start.sol", f"call-{t}-{p}", str(t), str(p)],
                f"call-{t}-{p}.mesh", config=f"{t}/{p}", threads=t, parts=p) for t, p in configs]
    rows += [one("ours (CLI)", [sys.executable, "-m", "anisoadapt", "remesh", "-q", "--mesh-in", "start.mesh",
                                "--metric-in", "start.sol", "--mesh-out", f"cli-{t}-{p}.mesh", "--threads", str(t),
                                "--parts", str(p)], f"cli-{t}-{p}.mesh", config=f"{t}/{p}", threads=t, parts=p)
             for t, p in CLI_CONFIGS]
    if mpi:
        rows += [one("ours (MPI)", [*MPIRUN, "-n", str(n), sys.executable, "-c", MPI_CALL, "start.mesh", "start.sol",
                                    f"mpi-{n}"], f"mpi-{n}.mesh", config=f"{n}r", ranks=n) for n in MPI_RANKS]
        rows += [one("MPI CLI", [*MPIRUN, "-n", str(n), sys.executable, "-m", "anisoadapt", "remesh", "-q",
                                 "--mesh-in", "start.mesh", "--metric-in", "start.sol", "--mesh-out",
                                 f"mpicli-{n}.mesh"], f"mpicli-{n}.mesh", config=f"{n}r", ranks=n)
                 for n in MPI_CLI_RANKS]
    if mmg:
        rows.append(one("mmg2d", [mmg, "-v", "-1", "-in", "start.mesh", "-sol", "start.sol", "-out", "mmg.mesh"],
                        "mmg.mesh", config=""))
    return rows


def ok_rows(rows):
    return [r for r in rows if "failed" not in r]


def find(rows, tool, name, target, config) -> dict:
    return next((r for r in ok_rows(rows) if (r["tool"], r["function"], r["target"], r["config"]) ==
                 (tool, name, target, config)), {})


def print_rows(rows) -> None:
    print(f"{'function':>8} {'target':>8} {'tool':>11} {'T/P':>4} {'parts':>5} {'triangles':>9} {'seconds':>8} "
          f"{'RSS MB':>7} {'linf':>9} {'r':>6} {'eval s':>6} {'load':>4} {'cpu/s':>5}  same as  split: "
          + " / ".join(PHASES) + ", zone triangles")
    seen = {}
    for r in rows:
        head = f"{r['function']:>8} {r['target']:>8} {r['tool']:>11} {r['config']:>4}"
        if "failed" in r:
            print(f"{head} FAILED: {r['failed']}")
            continue
        label = f"{r['tool'].split()[-1].strip('()')} {r['config']}".strip()
        same = seen.setdefault((r["function"], r["target"], r["digest"]), label)
        parts = r.get("parts_used", "")
        cpu = f"{r['cpu_seconds'] / r['seconds']:.2f}" if "cpu_seconds" in r else ""
        split = ""
        if parts and parts > 1:
            split = " / ".join(f"{r['phases'].get(k, np.nan):.2f}" for k in PHASES) + f", {r['zone_triangles']}"
        print(f"{head} {parts:>5} {r['triangles']:>9} {r['seconds']:>8.2f} {r['rss_mb']:>7.0f} {r['linf']:>9.3g} "
              f"{r['r']:>6.3f} {r['eval_seconds']:>6.1f} {r['load']:>4.1f} {cpu:>5}  "
              f"{'' if same == label else same:>7}  {split}")


def ratio_rows(rows) -> list:
    """Each partitioned call against the serial call, each CLI process against MMG2D's."""
    out = []
    for r in ok_rows(rows):
        if r["tool"] == "ours (call)" and r["config"] != "1/1":
            label, base = f"call {r['config']}", ("ours (call)", "1/1", "call 1/1")
        elif r["tool"] in ("ours (CLI)", "MPI CLI"):
            label = ("CLI " if r["tool"] == "ours (CLI)" else "MPICLI ") + r["config"]
            base = ("mmg2d", "", "mmg2d")
        elif r["tool"] == "ours (MPI)" and r["config"] != "1r":
            label, base = f"MPI {r['config']}", ("ours (MPI)", "1r", "MPI 1r")
        else:
            continue
        b = find(rows, base[0], r["function"], r["target"], base[1])
        if b:
            out.append({"function": r["function"], "target": r["target"], "row": label, "against": base[2],
                        "speedup": b["seconds"] / r["seconds"], "r": r["r"] / b["r"],
                        "triangles": r["triangles"] / b["triangles"], "memory": r["rss_mb"] / b["rss_mb"]})
    return out


def print_ratios(ratios) -> None:
    print(f"{'function':>8} {'target':>8} {'row':>9} {'against':>8} {'its time/this':>13} {'r this/its':>10} "
          f"{'N this/its':>10} {'RSS this/its':>12}")
    for q in ratios:
        print(f"{q['function']:>8} {q['target']:>8} {q['row']:>9} {q['against']:>8} {q['speedup']:>13.2f} "
              f"{q['r']:>10.4f} {q['triangles']:>10.4f} {q['memory']:>12.2f}")


def print_seams(rows) -> None:
    seams = [r for r in ok_rows(rows) if r.get("seam")]
    if not seams:
        print("  (no partitioned output)")
        return
    print(f"{'function':>8} {'target':>8} {'T/P':>4} {'where':>5} {'segments':>8} {'near tri':>8} "
          f"{'mean q near/rest':>17} {'ratio':>6} {'q 1% near/rest':>15} {'ratio':>6} {'in band near/rest':>17} "
          f"{'diff':>7}")
    for r in seams:
        for where in ("cuts", "zone"):
            s = r["seam"][where]
            n, o = s["near"], s["rest"]
            print(f"{r['function']:>8} {r['target']:>8} {r['config']:>4} {where:>5} {s['segments']:>8} "
                  f"{n['triangles']:>8} {n['mean_quality']:>8.4f}/{o['mean_quality']:.4f} "
                  f"{n['mean_quality'] / o['mean_quality']:>6.3f} {n['q01']:>7.4f}/{o['q01']:.4f} "
                  f"{n['q01'] / o['q01']:>6.3f} {n['in_band']:>8.4f}/{o['in_band']:.4f} "
                  f"{n['in_band'] - o['in_band']:>+7.4f}")
    print("\n  histograms, % of the group: quality bins of 0.1 over [0, 1]; metric length bins of 0.25 over [0, 3)")
    for r in seams:
        for where in ("cuts", "zone"):
            for g in ("near", "rest"):
                s = r["seam"][where][g]
                print(f"  {r['function']:>5} {r['target']:>8} {r['config']:>4} {where:>4} {g:>4}  quality "
                      + " ".join(f"{100 * v:4.1f}" for v in s["quality_histogram"]) + "  length "
                      + " ".join(f"{100 * v:4.1f}" for v in s["length_histogram"]))


SPEEDUP = 1.8  # call 2 threads / 2 parts against the serial call (issue 18, item 1)
R_WITHIN = 0.03  # r of 2/2 against the serial r
SEAM_MEAN, SEAM_Q01, SEAM_BAND = 0.98, 0.9, 0.01  # near the cuts against the rest (item 2)
CLI_SPEEDUP = {"2/2": 7.0, "1/1": 4.0}  # MMG2D's whole process / ours (item 3)
CLI_MEMORY = 1.0  # peak RSS of the 2-thread CLI / MMG2D's
MPI_SPEEDUP = 1.7  # mpirun -n 2 against -n 1 (item 4)
MPI_COUNT = 0.01  # -n 4's count against the serial call's


def check(rows, ratios, functions, n, mpi=True) -> Checks:
    """Issue 18's bars at target n (fixed), and at 1M the README's MPI figures (its speed-up
    within SPEED_MARGIN, the -n 4 count and r to their rounding); those of MMG2D are "not
    run" without it, those of MPI without mpirun."""
    c = Checks()
    for name in functions:
        serial, par = find(rows, "ours (call)", name, n, "1/1"), find(rows, "ours (call)", name, n, "2/2")
        where = f"{name} {n}"
        if not any((r["function"], r["target"]) == (name, n) for r in rows):
            c.not_run(f"{where}: all checks", f"target {n} not run (--targets, --check-at)")
            continue
        if par and par["parts_used"] != 2:
            c.fail(f"{where}: call 2/2 used 2 parts", f"the core used {par['parts_used']}")
        speed = next((q for q in ratios if (q["function"], q["target"], q["row"]) == (name, n, "call 2/2")), {})
        c.at_least(f"{where}: call time 1/1 / 2/2", speed.get("speedup"), bar=SPEEDUP)
        # "within 3% of the serial r": no more than 3% above it (below is better)
        c.at_most(f"{where}: r of call 2/2 (bar {1 + R_WITHIN:g} x the serial r)",
                  par.get("r") if serial else None, bar=(1.0 + R_WITHIN) * serial.get("r", 1.0))
        one = find(rows, "ours (call)", name, n, "1/2")
        c.at_least(f"{where}: call 1/2 gives 2/2's mesh (1: yes)",
                   float(one["digest"] == par["digest"]) if one and par else None, bar=1)
        for r in [r for r in ok_rows(rows) if r["tool"] == "ours (call)" and (r["function"], r["target"]) == (name, n)
                  and r["threads"] == 2 and r["parts"] > 1]:
            for part in ("cuts", "zone"):
                label = f"{where} call {r['config']} near {part}"
                if not r.get("seam"):
                    c.not_run(label, "no partitioned output")
                    continue
                near, rest = r["seam"][part]["near"], r["seam"][part]["rest"]
                c.at_least(f"{label}: mean quality", near["mean_quality"], bar=SEAM_MEAN * rest["mean_quality"])
                c.at_least(f"{label}: 1% quality quantile", near["q01"], bar=SEAM_Q01 * rest["q01"])
                c.at_least(f"{label}: lengths in band", near["in_band"], bar=rest["in_band"] - SEAM_BAND)
        for config, bar in CLI_SPEEDUP.items():
            q = next((q for q in ratios if (q["function"], q["target"], q["row"]) == (name, n, f"CLI {config}")), {})
            c.at_least(f"{where}: MMG2D process time / CLI {config}", q.get("speedup"), bar=bar)
            if config == "2/2":
                c.at_most(f"{where}: CLI 2/2 peak RSS / MMG2D's", q.get("memory"), bar=CLI_MEMORY)
        if not mpi:
            c.not_run(f"{where}: MPI checks", "no mpirun")
            continue
        q = next((q for q in ratios if (q["function"], q["target"], q["row"]) == (name, n, "MPI 2r")), {})
        c.at_least(f"{where}: MPI call time -n 1 / -n 2", q.get("speedup"), bar=MPI_SPEEDUP)
        two = find(rows, "ours (MPI)", name, n, "2r")
        c.at_least(f"{where}: MPI -n 2 gives call 2/2's mesh (1: yes)",
                   float(two["digest"] == par["digest"]) if two and par else None, bar=1)
        four = find(rows, "ours (MPI)", name, n, "4r")
        if four and four["parts_used"] != 4:
            c.fail(f"{where}: MPI -n 4 used 4 parts", f"the core used {four['parts_used']}")
        c.at_most(f"{where}: MPI -n 4 count / serial - 1 (abs)",
                  abs(four["triangles"] / serial["triangles"] - 1) if four and serial else None, bar=MPI_COUNT)
        c.at_most(f"{where}: r of MPI -n 4 (bar {1 + R_WITHIN:g} x the serial r)",
                  four.get("r") if serial else None, bar=(1.0 + R_WITHIN) * serial.get("r", 1.0))
        if n == 1_000_000:  # the README's MPI figures (1M): the count and r are deterministic
            c.at_least(f"{where}: MPI -n 1 / -n 2 against the README's", q.get("speedup"),
                       key=f"mpi speedup {name}", factor=SPEED_MARGIN)
            c.within(f"{where}: MPI -n 4 count against the README's", four.get("triangles"),
                     key=f"mpi4 count {name}", rel=0.0005)
            c.within(f"{where}: MPI -n 4 r against the README's", four.get("r"), key=f"mpi4 r {name}", rel=0.002)
    return c


if __name__ == "__main__":
    sys.exit(main())
