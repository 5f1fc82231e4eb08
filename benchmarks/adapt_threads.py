#!/usr/bin/env python3
"""adapt on 1 thread against 2 (issue 18, item 5): the whole `adapt` loop (recovered
Hessian, 15 iterations, polishing) from scale.py's start (the 82k grid of the paper's
domain) to N triangles, with ``RemeshOptions(threads=1)`` and ``threads=2``, each in this
process one after the other. The threads go to what adapt runs on them: the remeshes that
raise the count (in parts), the error evaluation, the Hessian recovery, the large
eigen-decompositions of the metric, and the polishing (its passes, its error measurements,
large batches of f); the metric's gradation, the touch-up remeshes and the numpy glue stay
serial. Prints the seconds of each phase, counts and L-infinity errors (order 16), the
speed-up, the error and r ratios, writes ``adapt_threads.json``, and ends with a checks
table at 4M (``--check-at``): the speed-up at least 1.6 (issue 18) and at least 0.8 x the
README's, r within 3% of the 1-thread one; exit status 1 when one fails. Seconds move with
the machine's load: compare the ratio. Long: about 60 s at 1M on 2 cores, 3.5 minutes at
4M.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported

import argparse
import dataclasses
import json
import time
from pathlib import Path

from checks import SPEED_MARGIN, Checks  # benchmarks/checks.py, beside this script
from scale import DOMAIN, FUNCTIONS, START  # benchmarks/scale.py, beside this script

SPEEDUP = 1.6  # issue 18: adapt to 4M, 2 threads against 1
R_WITHIN = 0.03  # ... with the same r within 3%


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--function", default="f2", choices=list(FUNCTIONS))
    ap.add_argument("--elements", type=int, default=1_000_000)
    ap.add_argument("--output", type=Path, default=Path("out/adapt_threads"), help="folder for adapt_threads.json")
    ap.add_argument("--check-at", type=int, default=4_000_000,
                    help="the count of the checks (default 4M, the issue's; other counts: 'not run')")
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
                     "error": res.error, "phases": res.phases})
        print(f"{args.function} {args.elements}: threads {threads}: {rows[-1]['seconds']:.1f} s, "
              f"{res.mesh.n_triangles} triangles, L-inf {res.error:.4g}; phases (s): "
              + ", ".join(f"{k} {v:.2f}" for k, v in res.phases.items() if k != "total"), flush=True)
    speedup, ratio = rows[0]["seconds"] / rows[1]["seconds"], rows[1]["error"] / rows[0]["error"]
    # r = L-inf N / (2 I / (3 sqrt 3)), I the same for both: the r ratio is error x count's
    r_ratio = ratio * rows[1]["triangles"] / rows[0]["triangles"]
    print(f"speed-up 2 threads / 1: {speedup:.2f} (issue 18 asks 1.6 at 4M); error 2 / 1: {ratio:.3f}, "
          f"r 2 / 1: {r_ratio:.3f}")
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "adapt_threads.json").write_text(json.dumps(
        {"function": args.function, "elements": args.elements, "rows": rows, "speedup": speedup,
         "error_ratio": ratio, "r_ratio": r_ratio, "load_average": os.getloadavg()}, indent=1))
    checks = Checks()
    at = f"{args.function} {args.check_at}"
    if args.elements != args.check_at or args.function != "f2":
        for name in ("speed-up 2 threads / 1", "speed-up against the README's", "|r 2 threads / r 1 - 1|"):
            checks.not_run(f"{at}: {name}", f"this run: {args.function} at {args.elements}")
    else:
        checks.at_least(f"{at}: speed-up 2 threads / 1", speedup, bar=SPEEDUP)
        checks.at_least(f"{at}: speed-up against the README's", speedup, key="adapt threads speedup 4M",
                        factor=SPEED_MARGIN)
        checks.at_most(f"{at}: |r 2 threads / r 1 - 1|", abs(r_ratio - 1.0), bar=R_WITHIN)
    return checks.report()


if __name__ == "__main__":
    raise SystemExit(main())
