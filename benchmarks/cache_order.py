#!/usr/bin/env python3
"""The loop's cache order (issue 18; cpp/src/reorder.cpp): the same remesh from the same
mesh given in three vertex orders, with `RemeshOptions(reorder=True)` (the default) and
`reorder=False` (the id order, as before the cache order existed).

The mesh: scale.py's f2 start (the 320 x 128 grid of the paper's domain, exact metric for
N triangles, default 1M) remeshed once; then that result, in its own (written) order, in
a random order (vertices and triangles shuffled, seed 0) and in a Morton order, is
remeshed serially (parts=1, threads=1) to twice its count (its carried metric times 2).
Each row is one call in this process: seconds, triangles, and the reorder's own seconds.
Prints the table, writes ``cache_order.json``; checks that with reorder the three orders
cost about the same (worst / best <= 1.5) and that reorder=False on the random order
costs at least 1.5 times reorder=True on it. Exit status 1 when a check fails. Seconds
move with the machine's load: compare the ratios of one run. About 3 minutes at 1M.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import time
from pathlib import Path

import numpy as np
from checks import Checks
from scale import DOMAIN, FUNCTIONS, GRADATION, START


def morton_order(points: np.ndarray) -> np.ndarray:
    q = ((points - points.min(0)) / np.ptp(points, axis=0).max() * 65535).astype(np.uint64)

    def spread(x):
        x = (x | (x << 8)) & 0x00FF00FF
        x = (x | (x << 4)) & 0x0F0F0F0F
        x = (x | (x << 2)) & 0x33333333
        return (x | (x << 1)) & 0x55555555

    return np.argsort(spread(q[:, 0]) | (spread(q[:, 1]) << 1), kind="stable")


def renumbered(mesh, order: np.ndarray, tri_order=None):
    """`mesh` with vertex k being old vertex order[k]; triangles by their first vertex, or
    in `tri_order`."""
    from anisoadapt.mesh import Mesh

    inv = np.empty_like(order)
    inv[order] = np.arange(len(order))
    t = inv[mesh.triangles]
    t = t[np.argsort(t.min(axis=1), kind="stable") if tri_order is None else tri_order]
    return Mesh(mesh.points[order], t, point_data={"metric": mesh.point_data["metric"][order]})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--elements", type=int, default=1_000_000, help="the first remesh's target (default 1M)")
    ap.add_argument("--output", type=Path, default=Path("out/cache_order"), help="folder for cache_order.json")
    args = ap.parse_args(argv)

    import anisoadapt as aa
    from anisoadapt.expression import Expression
    from anisoadapt.generators import grid
    from anisoadapt.metric import linf_metric

    f = Expression(FUNCTIONS["f2"])
    start = grid(*DOMAIN, *START)
    metric = linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), args.elements,
                         gradation=GRADATION, sign_aware=False)
    base, _ = aa.remesh(start, metric, aa.RemeshOptions(threads=1, parts=1))
    rng = np.random.default_rng(0)
    orders = {
        "written": base,
        "random": renumbered(base, rng.permutation(base.n_points), rng.permutation(base.n_triangles)),
        "Morton": renumbered(base, morton_order(base.points)),
    }
    rows = []
    print(f"input: {base.n_triangles} triangles, {base.n_points} vertices; remeshed to twice the count")
    print(f"{'order':>8} {'reorder':>7} {'triangles':>10} {'seconds':>8} {'reorder s':>9}")
    for reorder in (True, False):
        for name, mesh in orders.items():
            options = aa.RemeshOptions(threads=1, parts=1, reorder=reorder)
            t0 = time.perf_counter()
            out, st = aa.remesh(mesh, 2.0 * mesh.point_data["metric"], options)
            seconds = time.perf_counter() - t0
            rows.append({"order": name, "reorder": reorder, "triangles": out.n_triangles, "seconds": seconds,
                         "reorder_seconds": st["seconds"]["reorder"]})
            print(f"{name:>8} {str(reorder):>7} {out.n_triangles:>10} {seconds:>8.2f} "
                  f"{st['seconds']['reorder']:>9.2f}", flush=True)

    def sec(name, reorder):
        return next(r["seconds"] for r in rows if r["order"] == name and r["reorder"] == reorder)

    c = Checks()
    on = [sec(n, True) for n in orders]
    c.at_most("reorder on: slowest order / fastest", max(on) / min(on), bar=1.5)
    c.at_least("random order: reorder off / on", sec("random", False) / sec("random", True), bar=1.5)
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "cache_order.json").write_text(json.dumps({"rows": rows, "checks": c.rows}, indent=1))
    print(f"wrote {args.output / 'cache_order.json'}")
    return c.report()


if __name__ == "__main__":
    raise SystemExit(main())
