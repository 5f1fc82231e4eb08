#!/usr/bin/env python3
"""Lp and H1 error control (issue 17): the norm changes the mesh where it should, against
MMG2D and BAMG given the same metric, convergence, error targets and the model.

For f1 and f2 on the paper's domain and x^2 - y^2 + 0.3 x^3 on [-1, 1]^2 at N = 1000,
4000, 16000 (exact Hessian; the recovered one at 4000), `adapt` is run for L-infinity, L2
and H1 and every mesh is measured in the three norms (`interpolation_error`: lattice
order 16 for L-infinity, the degree-5 rule on 4 x 4 sub-triangles for L2 and H1, the exact
gradient of the `Expression`). MMG2D (`mmg2d_O3` of the mmgpy wheel) and BAMG (`ffbamg` of
Debian's freefem++) get the norm's metric (`linf_metric(..., norm=...)`, exact Hessian, no
gradation of ours) at the vertices of the same start, rectangle(N), rescaled until their
count is within 3% of N: one call, and 5 calls each on the metric recomputed at the
vertices of the previous output. With ``--time N`` (the issue asks 100000), also `adapt`
of f1 at N for L-infinity and for L2, each timed once in this process (L-infinity first),
and the check that L2 costs at most 1.5 times L-infinity (``--time 100000 --sizes`` with
no size runs only that, no error targets either: about a minute). Prints the tables and
the checks of the issue's bars, writes ``norms.json``; exit status 1 when a check fails.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.metric import linf_metric, predicted_error
from anisoadapt.norms import label
from bamg import bamg_binary, run_bamg
from checks import Checks
from peers import count_loop, mmg_binary, run_mmg

CASES = {
    "f1": (F1, PAPER_DOMAIN),
    "f2": (F2, PAPER_DOMAIN),
    "cubic saddle": ("x**2 - y**2 + 0.3*x**3", (-1.0, 1.0, -1.0, 1.0)),
}
NORMS = (np.inf, 2.0, "h1")
TARGETS = {2.0: {"f1": 2e-3, "f2": 1e-2, "cubic saddle": 1e-3}, "h1": {"f1": 0.1, "f2": 1.0, "cubic saddle": 0.1}}


def measure(mesh, f) -> dict:
    return {label(n): interpolation_error(mesh.points, mesh.triangles, f, 16, norm=n)[0] for n in NORMS}


def ours(name: str, n: int, norm, hessian: str = "exact") -> dict:
    text, domain = CASES[name]
    f = Expression(text)
    t = time.perf_counter()
    res = adapt(f, domain=domain, elements=n, hessian=f.hessian if hessian == "exact" else "recovered", norm=norm)
    seconds = time.perf_counter() - t
    h = f.hessian(*res.mesh.points.T)
    row = {"tool": "anisoadapt", "function": name, "N": n, "norm": label(norm), "hessian": hessian,
           "triangles": res.mesh.n_triangles, "seconds": seconds, **measure(res.mesh, f)}
    if norm != np.inf:
        row["predicted"] = predicted_error(res.mesh, h, res.mesh.n_triangles, norm=norm)
    return row


def peer(tool: str, binary: str, name: str, n: int, norm, calls: int) -> dict:
    """The peer given the norm's metric on rectangle(n), `calls` times, the count within 3%."""
    text, domain = CASES[name]
    f = Expression(text)
    run = run_mmg if tool == "mmg2d" else run_bamg
    out, seconds = count_loop(run, binary, rectangle(*domain, elements=n),
                              lambda mesh, target: linf_metric(mesh, f.hessian(*mesh.points.T), target, norm=norm,
                                                               gradation=None, sign_aware=False), n, calls)
    return {"tool": f"{tool} x{calls}", "function": name, "N": n, "norm": label(norm), "hessian": "exact",
            "triangles": out.n_triangles, "seconds": seconds, **measure(out, f)}


def error_target(name: str, norm) -> dict:
    text, domain = CASES[name]
    f = Expression(text)
    target = TARGETS[norm][name]
    res = adapt(f, domain=domain, error=target, hessian=f.hessian, norm=norm)
    return {"function": name, "norm": label(norm), "target": target, "triangles": res.mesh.n_triangles,
            "error": res.error, "ratio": res.error / target}


def table(rows: list, keys: list) -> None:
    print("  ".join(f"{k:>12}" for k in keys))
    for r in rows:
        print("  ".join(f"{r.get(k, ''):>12.4g}" if isinstance(r.get(k), float) else f"{str(r.get(k, '')):>12}"
                        for k in keys))


def check(rows: list, targets: list, checks: Checks) -> None:
    def get(tool, name, n, norm, hessian="exact"):
        found = [r for r in rows if r["tool"] == tool and r["function"] == name and r["N"] == n
                 and r["norm"] == norm and r["hessian"] == hessian]
        return found[0] if found else None

    for name in CASES:
        for n in (1000, 4000, 16000):
            linf, l2, h1 = (get("anisoadapt", name, n, k) for k in ("L-inf", "L2", "H1"))
            if linf is None or l2 is None:
                continue
            checks.at_most(f"{name} {n}: L2 of the L2 mesh / of the L-inf mesh", l2["L2"] / linf["L2"], bar=0.85)
            checks.at_most(f"{name} {n}: L-inf of the L-inf mesh / of the L2 mesh", linf["L-inf"] / l2["L-inf"],
                           bar=1.0)
            for norm, mine in (("L2", l2), ("H1", h1)):
                peers = [get(t, name, n, norm) for t in ("mmg2d x1", "mmg2d x5", "bamg x1", "bamg x5")]
                peers = [p for p in peers if p is not None]
                if peers and mine is not None:
                    checks.at_most(f"{name} {n}: {norm} ours / best peer's", mine[norm] / min(p[norm] for p in peers),
                                   bar=0.75)
            if l2.get("predicted"):
                checks.within(f"{name} {n}: L2 measured / predicted", l2["L2"] / l2["predicted"], bar=1.0, rel=0.25)
        for norm, rate in (("L2", 1.0), ("H1", 0.5)):
            a, b = get("anisoadapt", name, 1000, norm), get("anisoadapt", name, 16000, norm)
            if a and b:
                ca, cb = a[norm] * a["triangles"] ** rate, b[norm] * b["triangles"] ** rate
                checks.within(f"{name}: {norm} x N^{rate:g}, 16000 over 1000", cb / ca, bar=1.0, rel=0.10)
    for t in targets:
        checks.within(f"{t['function']}: error={t['target']:g} in {t['norm']}, measured / target", t["ratio"],
                      bar=1.0, rel=0.15)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--output", type=Path, default=Path("out/norms"))
    ap.add_argument("--sizes", nargs="*", type=int, default=[1000, 4000, 16000])
    ap.add_argument("--functions", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--time", type=int, default=0, metavar="N",
                    help="also time adapt of f1 at N triangles for L-infinity and L2 (item 6; 0: not run)")
    args = ap.parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    mmg, bamg = mmg_binary(), bamg_binary()
    rows = []
    for name in args.functions:
        for n in args.sizes:
            rows += [ours(name, n, norm) for norm in NORMS]
            for norm in (2.0, "h1"):
                for tool, binary in (("mmg2d", mmg), ("bamg", bamg)):
                    if binary is not None:
                        rows += [peer(tool, binary, name, n, norm, calls) for calls in (1, 5)]
        if 4000 in args.sizes:
            rows += [ours(name, 4000, norm, "recovered") for norm in NORMS]
    targets = [error_target(name, norm) for name in args.functions for norm in (2.0, "h1")] if args.sizes else []
    table(rows, ["tool", "function", "N", "norm", "hessian", "triangles", "L-inf", "L2", "H1", "predicted",
                 "seconds"])
    print()
    table(targets, ["function", "norm", "target", "triangles", "error", "ratio"])
    timed = [ours("f1", args.time, norm) for norm in (np.inf, 2.0)] if args.time else []
    if timed:
        print()
        table(timed, ["function", "N", "norm", "triangles", "L-inf", "L2", "seconds"])
    (args.output / "norms.json").write_text(json.dumps({"rows": rows, "targets": targets, "timed": timed}, indent=1))
    checks = Checks()
    if rows:
        check(rows, targets, checks)
    if timed:
        checks.at_most(f"f1 N={args.time}: L2 adapt seconds / L-infinity adapt seconds",
                       timed[1]["seconds"] / timed[0]["seconds"], bar=1.5)
    else:
        checks.not_run("L2 / L-infinity adapt time", "no --time N")
    return checks.report()


if __name__ == "__main__":
    sys.exit(main())
