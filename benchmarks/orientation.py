#!/usr/bin/env python3
"""Start independence (issue 15's acceptance): every case adapted from three start meshes.

Starts (``--starts``): ``domain`` (``adapt(f, domain=box, ...)``, adapt's own start),
``rectangle`` (``mesh=rectangle(*box, elements=N)``: its default ``cells="right"``, square-ish
cells cut by one diagonal into right triangles) and ``jittered`` (`jittered`: a grid of the
box's points, interior points moved 0.3 of the spacing in a random direction, boundary points
along their side, corners kept, seed 0, Delaunay-triangulated by scipy, counter-clockwise,
about N triangles). Every run: ``adapt`` with default options, 15 iterations, the exact Hessian
(``hessian=f.hessian``) or, for the paper's functions at 1000, the recovered one.

Functions (``--functions``): f1, f2 (the paper's, on PAPER_DOMAIN, I = 14.74 / 95.29 from
ERRATA); on [-1, 1]^2 (I by `saddle.integrals`' midpoint quadrature): xy = x*y, saddle =
x**2 - y**2, mixed = (x + 0.5*y)**2 - 2*(0.5*x - y)**2 + 0.3*x**3 (saddles), bowl = x**2 + y**2
and quartic = (x**2 + y**2)**2 + x (definite).

    r = L-inf * N / (2 I / (3 sqrt 3)),   r* = (I_+ + 0.581 I_-) / I   (its optimum)

with L-inf by order-20 lattice sampling (`interpolation_error`). The first table, per function:
expression, I (the r's), I_quadrature (midpoint rule), I_minus (its part where det H < 0),
r_star. The runs' table: function, N (the target), hessian (exact / recovered), start,
triangles (of the result), r (the polished result), r_unpolished (``res.unpolished``, before
polishing), valid (``check()`` of both meshes passes), seconds (adapt's wall time, `--jobs`
runs sharing the cores). The spread table, per case (function, N, hessian): r*, best and worst
r over the starts and which start gave them, spread % = 100 (worst - best) / best. Writes
``orientation.json`` (every row, with the L-inf errors) to ``--out``. Ends with `Checks` of
issue 15's items on each case's worst start, exit status 1 when one fails (a case not run, or
run without all three starts, is "not run"):

1. f1, f2 at 1000, 4000, 16000 (exact): r <= 0.85 from every start (r* 0.692 / 0.700);
   f2 recovered at 1000: L-inf <= 0.032 from every start.
2. xy, saddle, mixed at 2000 and 16000: r <= 0.66 from every start.
3. every case: spread <= 5%.
4. bowl, quartic at 2000 and 8000: r <= 1.02 x `BASELINE` from every start; BASELINE is r of
   the default start on the code of commit 18e1ba7 (not worse by more than 2%).
5. is benchmarks/scale.py's (1M triangles), not run here.
6. is the r_unpolished column.
Every mesh valid is checked too. ``--quick``: N = 1000 and 2000 only (on 18e1ba7: 6 of its 18
checks pass, ~100 s on 2 cores).

    PYTHONPATH=python python benchmarks/orientation.py --quick
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from anisoadapt.adapt import adapt
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.saddle import SADDLE_DENSITY
from checks import Checks  # benchmarks/checks.py, beside this script
from paper import table  # benchmarks/paper.py
from saddle import FUNCTIONS as SADDLE_FUNCTIONS  # benchmarks/saddle.py
from saddle import ORDER, SQUARE, integrals

# name: (expression, domain, I from ERRATA or None for the quadrature): saddle.py's, and
# two saddles whose eigenvectors are off the axes
FUNCTIONS = {**SADDLE_FUNCTIONS, "xy": ("x*y", SQUARE, None),
             "mixed": ("(x + 0.5*y)**2 - 2*(0.5*x - y)**2 + 0.3*x**3", SQUARE, None)}
STARTS = ("domain", "rectangle", "jittered")
# (function, N, hessian, item)
CASES = ([(f, n, "exact", 1) for f in ("f1", "f2") for n in (1000, 4000, 16000)]
         + [(f, 1000, "recovered", 1) for f in ("f1", "f2")]
         + [(f, n, "exact", 2) for f in ("xy", "saddle", "mixed") for n in (2000, 16000)]
         + [(f, n, "exact", 4) for f in ("bowl", "quartic") for n in (2000, 8000)])
PAPER_R, SADDLE_R, RECOVERED_F2_LINF, SPREAD, DEFINITE_SLACK = 0.85, 0.66, 0.032, 0.05, 1.02
# item 4's baseline: r from the domain start, this script on the code of commit 18e1ba7
BASELINE = {("bowl", 2000): 1.0201, ("bowl", 8000): 1.0149, ("quartic", 2000): 1.1447, ("quartic", 8000): 1.1554}
JITTER, SEED = 0.3, 0


def jittered(x0: float, x1: float, y0: float, y1: float, elements: int, seed: int = SEED) -> Mesh:
    """Delaunay mesh of the points of `rectangle`'s grid (2 nx ny ~ `elements` triangles), its
    interior points moved JITTER x the spacing in a random direction, its boundary points
    JITTER x the spacing along their side (corners fixed); counter-clockwise triangles."""
    from scipy.spatial import Delaunay

    grid = rectangle(x0, x1, y0, y1, elements=elements)
    xs, ys = np.unique(grid.points[:, 0]), np.unique(grid.points[:, 1])
    nx, ny, hx, hy = len(xs) - 1, len(ys) - 1, xs[1] - xs[0], ys[1] - ys[0]
    i, j = (a.ravel() for a in np.meshgrid(np.arange(nx + 1), np.arange(ny + 1)))
    x, y = xs[i], ys[j]
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0.0, 2.0 * np.pi, len(x))
    ix, iy = (i > 0) & (i < nx), (j > 0) & (j < ny)  # not on a vertical / horizontal side
    c, s = np.cos(angle), np.sin(angle)
    x = x + JITTER * hx * np.where(ix & iy, c, np.where(ix, np.sign(c), 0.0))
    y = y + JITTER * hy * np.where(ix & iy, s, np.where(iy, np.sign(s), 0.0))
    p = np.column_stack([x, y])
    t = Delaunay(p).simplices.astype(np.int64)
    a = p[t]
    cross = (a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0])
    t[cross < 0] = t[cross < 0][:, [0, 2, 1]]
    return Mesh(p, t[np.abs(cross) > 1e-12 * (x1 - x0) * (y1 - y0)])


def start_mesh(start: str, domain, n: int) -> Mesh | None:
    if start == "domain":
        return None
    return rectangle(*domain, elements=n) if start == "rectangle" else jittered(*domain, n)


def valid(mesh: Mesh) -> bool:
    try:
        mesh.check()
    except Exception:  # noqa: BLE001 - reported as invalid
        return False
    return True


def run(name: str, n: int, hessian: str, start: str, iterations: int) -> dict:
    text, domain, _ = FUNCTIONS[name]
    f = Expression(text)
    mesh0 = start_mesh(start, domain, n)
    t0 = time.perf_counter()
    res = adapt(f, mesh=mesh0, domain=domain if mesh0 is None else None, elements=n, iterations=iterations,
                hessian=f.hessian if hessian == "exact" else "recovered")
    seconds = time.perf_counter() - t0
    mesh, pre = res.mesh, res.unpolished
    err, _ = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    pre_err, _ = interpolation_error(pre.points, pre.triangles, f, order=ORDER)
    return {"function": name, "N": n, "hessian": hessian, "start": start, "triangles": mesh.n_triangles,
            "error": float(err), "unpolished_triangles": pre.n_triangles, "unpolished_error": float(pre_err),
            "start_triangles": None if mesh0 is None else mesh0.n_triangles,
            "valid": valid(mesh) and valid(pre), "seconds": seconds}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N = 1000 and 2000 only")
    ap.add_argument("--functions", nargs="+", choices=list(FUNCTIONS), default=list(FUNCTIONS))
    ap.add_argument("--starts", nargs="+", choices=STARTS, default=list(STARTS))
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--jobs", type=int, default=2, help="runs in parallel processes (default 2)")
    ap.add_argument("--out", type=Path, default=Path("out/orientation"), help="folder for orientation.json")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    cases = [c for c in CASES if c[0] in args.functions and (not args.quick or c[1] <= 2000)]
    info = {}
    for name in sorted({c[0] for c in cases}, key=list(FUNCTIONS).index):
        text, domain, given = FUNCTIONS[name]
        ip, im = integrals(text, domain)
        info[name] = {"function": name, "expression": text, "I": given if given is not None else ip + im,
                      "I_quadrature": ip + im, "I_plus": ip, "I_minus": im,
                      "r_star": (ip + SADDLE_DENSITY * im) / (ip + im)}
    jobs = sorted(((f, n, h, s) for f, n, h, _ in cases for s in args.starts), key=lambda j: (-j[1], j))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        done = dict(zip(jobs, pool.map(run, *zip(*jobs, strict=True), [args.iterations] * len(jobs)),
                        strict=True))
    rows, spreads = [], []
    for f, n, h, item in cases:
        case = []
        for s in args.starts:
            row = dict(done[(f, n, h, s)])
            row["r"] = float(figure_of_merit(row["error"], row["triangles"], info[f]["I"]))
            row["r_unpolished"] = float(figure_of_merit(row["unpolished_error"], row["unpolished_triangles"],
                                                        info[f]["I"]))
            row["item"] = item
            case.append(row)
        rows += case
        best, worst = min(case, key=lambda r: r["r"]), max(case, key=lambda r: r["r"])
        spreads.append({"function": f, "N": n, "hessian": h, "item": item, "r*": info[f]["r_star"],
                        "best": best["r"], "best start": best["start"], "worst": worst["r"],
                        "worst start": worst["start"], "spread %": 100 * (worst["r"] / best["r"] - 1),
                        "worst L-inf": max(r["error"] for r in case)})
    seconds = time.perf_counter() - t0
    print("== I and r* = (I_+ + 0.581 I_-) / I")
    table(list(info.values()), ["function", "expression", "I", "I_quadrature", "I_minus", "r_star"])
    print(f"\n== runs ({args.iterations} iterations, default options)")
    table(rows, ["function", "N", "hessian", "start", "triangles", "r", "r_unpolished", "valid", "seconds"])
    print("\n== spread between the starts")
    table(spreads, ["function", "N", "hessian", "r*", "best", "best start", "worst", "worst start", "spread %"])
    path = args.out / "orientation.json"
    path.write_text(json.dumps({"iterations": args.iterations, "order": ORDER, "starts": args.starts,
                                "jitter": JITTER, "seed": SEED, "integrals": info, "runs": rows,
                                "spreads": spreads, "seconds": seconds}, indent=1))
    print(f"wrote {path} ({seconds:.0f} s)")
    return check(rows, spreads, len(args.starts) == len(STARTS)).report()


def check(rows: list, spreads: list, all_starts: bool) -> Checks:
    """Issue 15's items 1-4 on the worst start of each case (`spreads`), and every mesh valid;
    without all three starts the items are "not run"."""
    c = Checks()
    for s in spreads:
        case = f"{s['function']} {s['N']} {s['hessian']}"
        if not all_starts:
            c.not_run(f"item {s['item']}: {case}", "not every start")
            continue
        worst = f"worst start {s['worst start']}"
        if s["item"] == 1 and s["hessian"] == "exact":
            c.at_most(f"item 1: {case}, r ({worst})", s["worst"], bar=PAPER_R)
        elif s["item"] == 1 and s["function"] == "f2":
            c.at_most(f"item 1: {case}, L-inf (worst start)", s["worst L-inf"], bar=RECOVERED_F2_LINF)
        elif s["item"] == 2:
            c.at_most(f"item 2: {case}, r ({worst})", s["worst"], bar=SADDLE_R)
        elif s["item"] == 4:
            base = BASELINE[(s["function"], s["N"])]
            c.at_most(f"item 4: {case}, r ({worst}; baseline {base})", s["worst"], bar=DEFINITE_SLACK * base)
        c.at_most(f"item 3: {case}, spread %", s["spread %"], bar=100 * SPREAD)
    bad = [f"{r['function']} {r['N']} {r['hessian']} {r['start']}" for r in rows if not r["valid"]]
    c.at_least(f"every mesh valid{' (not: ' + ', '.join(bad) + ')' if bad else ''}",
               float(not bad) if rows else None, bar=1.0)
    return c


if __name__ == "__main__":
    sys.exit(main())
