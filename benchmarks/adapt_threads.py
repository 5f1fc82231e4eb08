#!/usr/bin/env python3
"""adapt on 1 thread against 2 (issue 18, item 5): the whole `adapt` loop (recovered
Hessian, 15 iterations, polishing) from scale.py's start (the 82k grid of the paper's
domain) to N triangles, with ``RemeshOptions(threads=1)`` and ``threads=2`` (the remeshes'
parts; everything else is serial), each in this process one after the other. Prints the
seconds, counts and L-infinity errors (order 16), the speed-up and the error ratio, and
writes ``adapt_threads.json``. Seconds move with the machine's load: compare the ratio.
Long: about 100 s at 1M on 2 cores.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported

import argparse
import dataclasses
import json
import time
from pathlib import Path

from scale import DOMAIN, FUNCTIONS, START  # benchmarks/scale.py, beside this script


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--function", default="f2", choices=list(FUNCTIONS))
    ap.add_argument("--elements", type=int, default=1_000_000)
    ap.add_argument("--output", type=Path, default=Path("out/adapt_threads"), help="folder for adapt_threads.json")
    args = ap.parse_args(argv)

    import anisoadapt as aa
    from anisoadapt.expression import Expression
    from anisoadapt.generators import grid
    from anisoadapt.options import ADAPT_REMESH_OPTIONS

    f = Expression(FUNCTIONS[args.function])
    rows = []
    for threads in (1, 2):
        opts = dataclasses.replace(ADAPT_REMESH_OPTIONS, threads=threads)
        t = time.perf_counter()
        res = aa.adapt(f, mesh=grid(*DOMAIN, *START), elements=args.elements, iterations=15, remesh_options=opts)
        rows.append({"threads": threads, "seconds": time.perf_counter() - t, "triangles": res.mesh.n_triangles,
                     "error": res.error})
        print(f"{args.function} {args.elements}: threads {threads}: {rows[-1]['seconds']:.1f} s, "
              f"{res.mesh.n_triangles} triangles, L-inf {res.error:.4g}", flush=True)
    speedup, ratio = rows[0]["seconds"] / rows[1]["seconds"], rows[1]["error"] / rows[0]["error"]
    print(f"speed-up 2 threads / 1: {speedup:.2f} (issue 18 asks 1.6 at 4M); error 2 / 1: {ratio:.3f}")
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "adapt_threads.json").write_text(json.dumps(
        {"function": args.function, "elements": args.elements, "rows": rows, "speedup": speedup,
         "error_ratio": ratio, "load_average": os.getloadavg()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
