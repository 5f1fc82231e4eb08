#!/usr/bin/env python3
"""Adapting to nodal data (no formula), and the point locator that it needs.

Prints tables and writes ``results.json`` in the output folder:

1. Locator: build and query times of ``anisoadapt._core.Locator`` at ~1M triangles and 1M
   random queries (uniform grid in mesh order and shuffled, a rotated anisotropic grid of
   aspect 100), bucket entries per triangle, and scipy's Delaunay ``find_simplex`` (the transfer
   this replaces) at 100k for reference.
2. Acceptance (issue 4, item 4): f2 on PAPER_DOMAIN at 4000 triangles, adapted from the
   same uniform start (recovered Hessian, 15 iterations, polishing) given the function
   itself and given only its nodal values on fixed uniform grids of several sizes
   (`NodalFunction`). All errors are against the true f2, by order-16 lattice sampling
   (``interpolation_error``); ``data_error`` is max |f2 - P1 interpolant of the data|
   (order 8). The acceptance grid is the 1000 x 385 one (770,000 triangles): the error
   must be within 1.25x of the formula run's.

Ends with a "checks" table of the README's figures of the acceptance run (exit status 1
when one fails; "not run" with ``--quick``, which does not make it).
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
from anisoadapt import _core
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import grid
from anisoadapt.mesh import Mesh
from anisoadapt.nodal import NodalFunction
from checks import MARGIN, Checks  # benchmarks/checks.py, beside this script

ELEMENTS = 4000
ACCEPTANCE_GRID = (1000, 385)
DATA_GRIDS = [(650, 250), ACCEPTANCE_GRID, (1300, 500)]
QUICK_GRIDS = [(325, 125), (650, 250)]
RATIO = 1.25  # issue 4's acceptance bar, as the README states it (checked against it below)


def _best_of(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def locator_row(name: str, mesh: Mesh, queries: np.ndarray, scipy_too: bool) -> dict:
    t_build, loc = _best_of(lambda: _core.Locator(mesh.points, mesh.triangles), repeat=2)
    t_query, (tri, bary, _) = _best_of(lambda: loc.locate(queries))
    order = np.lexsort((queries[:, 0], queries[:, 1]))
    t_sorted, _ = _best_of(lambda: loc.locate(queries[order]))
    rebuilt = (bary[:, :, None] * mesh.points[mesh.triangles[np.maximum(tri, 0)]]).sum(axis=1)
    row = {
        "mesh": name, "triangles": mesh.n_triangles, "queries": len(queries),
        "grid": "x".join(map(str, loc.grid_shape)),
        "entries_per_triangle": loc.bucket_entries / mesh.n_triangles,
        "build_s": t_build, "query_s": t_query, "query_sorted_s": t_sorted,
        "outside": int((tri < 0).sum()), "max_rebuild_error": float(np.abs(rebuilt - queries)[tri >= 0].max()),
    }
    if scipy_too:
        from scipy.spatial import Delaunay

        t0 = time.perf_counter()
        dl = Delaunay(mesh.points)
        row["scipy_delaunay_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        dl.find_simplex(queries)
        row["scipy_find_simplex_s"] = time.perf_counter() - t0
    return row


def locator_section(quick: bool) -> list:
    rng = np.random.default_rng(0)
    nx, ny = (360, 140) if quick else (1140, 440)  # 100,800 / 1,003,200 triangles
    x0, x1, y0, y1 = PAPER_DOMAIN
    uniform = grid(x0, x1, y0, y1, nx, ny)
    n_q = uniform.n_triangles
    queries = rng.uniform([x0, y0], [x1, y1], (n_q, 2))
    shuffled = Mesh(uniform.points, uniform.triangles[rng.permutation(uniform.n_triangles)])
    # Cells 100 times longer than high, rotated by 30 degrees: long thin diagonal triangles
    # (the bucket grid's worst case: their bounding boxes are much larger than they are).
    ny_a = int(round(np.sqrt(nx * ny / 100)))
    aniso = grid(0.0, 1.0, 0.0, 1.0, 100 * ny_a, ny_a)
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    aniso = Mesh(aniso.points @ np.array([[c, s], [-s, c]]), aniso.triangles)
    q_unit = rng.uniform(0.0, 1.0, (n_q, 2)) @ np.array([[c, s], [-s, c]])
    small = grid(x0, x1, y0, y1, 360, 140)
    rows = [
        locator_row("uniform", uniform, queries, False),
        locator_row("uniform, shuffled", shuffled, queries, False),
        locator_row("anisotropic (aspect 100, rotated 30 deg)", aniso, q_unit, False),
        locator_row("uniform 100k", small, queries[:100_800], True),
    ]
    return rows


def adapt_run(nx: int, ny: int, elements: int) -> dict:
    """nx = 0: given f2 itself; otherwise f2's nodal values on an nx x ny uniform grid."""
    f = Expression(F2)
    row = {"data": "formula" if nx == 0 else f"{nx}x{ny} grid"}
    if nx == 0:
        target, row["data_triangles"], row["data_error"] = f, 0, 0.0
    else:
        data = grid(*PAPER_DOMAIN, nx, ny)
        target = NodalFunction(data, f(data.points[:, 0], data.points[:, 1]))
        row["data_triangles"] = data.n_triangles
        row["data_error"] = float(interpolation_error(data.points, data.triangles, f, order=8)[0])
    t0 = time.perf_counter()
    res = adapt(target, domain=PAPER_DOMAIN, elements=elements)
    row["seconds"] = time.perf_counter() - t0
    res.mesh.check()
    row["triangles"] = res.mesh.n_triangles
    row["error"] = float(interpolation_error(res.mesh.points, res.mesh.triangles, f, order=16)[0])
    row["error_vs_data"] = float(res.error)  # what adapt measured (against the data's interpolant)
    return row


def table(rows, columns):
    print(" | ".join(columns))
    for r in rows:
        print(" | ".join(fmt(r.get(c, "")) for c in columns))


def fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", default="out/nodal", help="folder for results.json")
    ap.add_argument("--quick", action="store_true", help="100k-triangle locator, 1000 elements, coarse data")
    ap.add_argument("--jobs", type=int, default=2, help="adaptation runs in parallel (default 2)")
    args = ap.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {}
    t_start = time.perf_counter()

    print("== Point locator (1 thread; best of 3 queries, 2 builds)")
    loc_rows = locator_section(args.quick)
    table(loc_rows, ["mesh", "triangles", "queries", "grid", "entries_per_triangle", "build_s", "query_s",
                     "query_sorted_s", "outside", "max_rebuild_error", "scipy_delaunay_s", "scipy_find_simplex_s"])
    results["locator"] = loc_rows

    elements = 1000 if args.quick else ELEMENTS
    grids = QUICK_GRIDS if args.quick else DATA_GRIDS
    jobs = [(0, 0)] + list(reversed(grids))
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(adapt_run, *zip(*jobs, strict=True), [elements] * len(jobs)))
    formula = rows[0]
    for r in rows:
        r["ratio"] = r["error"] / formula["error"]
    rows = [formula] + sorted(rows[1:], key=lambda r: r["data_triangles"])
    print(f"\n== f2 at {elements} triangles: given the function vs given nodal values on a grid")
    print("errors against the true f2 (order-16 sampling); ratio = error / formula run's error")
    table(rows, ["data", "data_triangles", "data_error", "triangles", "error", "ratio", "error_vs_data", "seconds"])
    results["adapt"] = {"elements": elements, "rows": rows}
    if not args.quick:
        acc = next(r for r in rows if r["data"] == "{}x{} grid".format(*ACCEPTANCE_GRID))
        ok = acc["ratio"] <= RATIO
        print(f"acceptance ({acc['data']}, {acc['data_triangles']} triangles): ratio {acc['ratio']:.3f} "
              f"{'<=' if ok else '>'} {RATIO}: {'PASS' if ok else 'FAIL'}")
        results["acceptance"] = {"grid": acc["data"], "ratio": acc["ratio"], "limit": RATIO, "pass": ok}
    results["seconds"] = time.perf_counter() - t_start
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    print(f"\nwrote {out / 'results.json'} ({results['seconds']:.0f} s)")
    return check(rows if elements == ELEMENTS else []).report()


def check(rows: list) -> Checks:
    """The README's nodal-data figures against the acceptance run (not run without it)."""
    c = Checks()
    acc = next((r for r in rows if r["data"] == "{}x{} grid".format(*ACCEPTANCE_GRID)), {})
    grid_name = "{} x {} data".format(*ACCEPTANCE_GRID)
    c.within(f"{grid_name}: triangles", acc.get("data_triangles"), "nodal data triangles", rel=0.0)
    # deterministic; the README gives two digits
    c.within(f"{grid_name}: max |u - u_h|", acc.get("data_error"), "nodal data error", rel=0.05)
    c.at_most(f"{grid_name}: error / formula run's (acceptance)", acc.get("ratio"), "nodal acceptance")
    c.at_most(f"{grid_name}: error / formula run's", acc.get("ratio"), "nodal ratio", MARGIN)
    return c


if __name__ == "__main__":
    sys.exit(main())
