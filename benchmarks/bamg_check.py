#!/usr/bin/env python3
"""BAMG beside MMG2D on the paper's f1 and f2: the same metric at the same start's vertices.

For f1 and f2 at each N, both tools get the start ``rectangle(*PAPER_DOMAIN, elements=N)``
and the L-infinity metric ``linf_metric(mesh, exact Hessian, target, gradation=None,
sign_aware=False)`` at its vertices (packed xx, xy, yy: MMG2D's ``.sol``, bamg's ``-M``
file); target starts at N and is rescaled, target *= N / triangles, from call to call
until the output count is within 3% of N (the count loop of ``peers.py``). With
``--iterations 5`` (default: both 1 and 5) the exact metric is recomputed at the vertices
of the tool's own output and the tool is rerun on it, 5 times. MMG2D runs with its
defaults (its gradation -hgrad 1.3 included), bamg as ``benchmarks/bamg.py`` says (no
gradation of its own: -ratio 0, its default). Both outputs are evaluated by the same
order-20 lattice sampler; r = L-inf * N / (2I/(3 sqrt 3)), I = 14.74 (f1), 95.29 (f2).

Columns: seconds is the wall time of all the calls of the row's loop (count retries
included, as in peers.py), calls their number, "3%" whether the last count landed within
3% of N; for bamg, dmetric is the largest relative change between the metric given and
the one bamg used (its -oM file, 6 digits: ~5e-6 is none). Every bamg output is checked
(valid, area, corners, boundary: `bamg.check_output`). Writes ``bamg_check.json``.

    PYTHONPATH=python python benchmarks/bamg_check.py --output out/bamg
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported

import argparse
import functools
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from anisoadapt.error import figure_of_merit, interpolation_error  # noqa: E402
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression  # noqa: E402
from anisoadapt.generators import rectangle  # noqa: E402
from anisoadapt.metric import linf_metric  # noqa: E402
from anisoadapt.tensor import pack  # noqa: E402
from bamg import bamg_binary, bamg_version, metric_change, run_bamg, why_no_bamg  # noqa: E402
from peers import mmg_binary, run_mmg  # noqa: E402

I_EXACT = {"f1": 14.74, "f2": 95.29}
FUNCTIONS = {"f1": F1, "f2": F2}
ORDER = 20
TOLERANCE = 0.03


def row(tool: str, run, binary: str, name: str, n: int, iterations: int, is_bamg: bool) -> dict:
    """The count loop of peers.py's mmg_row, for either runner."""
    f = Expression(FUNCTIONS[name])
    mesh = rectangle(*PAPER_DOMAIN, elements=n)
    target = float(n)
    seconds, calls, dmetric = 0.0, 0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for it in range(iterations + 4):
            hessian = f.hessian(*mesh.points.T)
            packed = pack(linf_metric(mesh, hessian, target, gradation=None, sign_aware=False))
            out, dt = run(binary, mesh, packed, Path(tmp))
            seconds += dt
            calls += 1
            if is_bamg:
                dmetric = max(dmetric, metric_change(Path(tmp), packed))
            target *= n / out.n_triangles
            if iterations > 1:
                mesh = out
            if it + 1 >= iterations and abs(out.n_triangles / n - 1.0) <= TOLERANCE:
                break
    err, _ = interpolation_error(out.points, out.triangles, f, order=ORDER)
    return {"tool": f"{tool}, {'1 call' if iterations == 1 else f'{iterations} iterations'}",
            "function": name, "target": n, "triangles": out.n_triangles,
            "within_3pct": abs(out.n_triangles / n - 1.0) <= TOLERANCE,
            "error": float(err), "r": float(figure_of_merit(err, out.n_triangles, I_EXACT[name])),
            "seconds": seconds, "calls": calls, "dmetric": dmetric if is_bamg else None}


HEADER = (f"{'f':>3} {'N':>6}  {'tool':<30} {'tri':>6} {'3%':>3} {'L-inf error':>11} {'r':>6} "
          f"{'seconds':>8} {'calls':>5} {'dmetric':>8}")


def line(r: dict) -> str:
    dmetric = "" if r["dmetric"] is None else f"{r['dmetric']:.1g}"
    return (f"{r['function']:>3} {r['target']:>6}  {r['tool']:<30} {r['triangles']:>6} "
            f"{'yes' if r['within_3pct'] else 'NO':>3} {r['error']:>11.4g} {r['r']:>6.3g} "
            f"{r['seconds']:>8.3f} {r['calls']:>5} {dmetric:>8}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", default="out/bamg")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000])
    ap.add_argument("--iterations", type=int, nargs="+", default=[1, 5])
    ap.add_argument("--bamg-ratios", type=float, nargs="+", default=[0.0, 1.3],
                    help="bamg -ratio values (0: no gradation, the comparison's setting; "
                         "1.3: as MMG's -hgrad)")
    args = ap.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    tools = []
    bamg = bamg_binary()
    if bamg:
        print(f"{bamg_version()}: {bamg}")
        for ratio in args.bamg_ratios:
            run = functools.partial(run_bamg, ratio=ratio)
            tools.append((f"bamg -ratio {ratio:g}", run, bamg, True, bamg_version()))
    else:
        print(f"bamg rows skipped: {why_no_bamg()}")
    mmg = mmg_binary()
    if mmg:
        print(f"mmg2d: {mmg}")
        tools.append(("mmg2d 5.8", run_mmg, mmg, False, "mmg2d 5.8 (mmgpy)"))
    else:
        print("mmg2d_O3 not found (pip install .[bench] installs mmgpy): MMG rows skipped")
    rows = []
    print(HEADER)
    for name in ("f1", "f2"):
        for n in args.sizes:
            for tool, run, binary, is_bamg, version in tools:
                for iterations in args.iterations:
                    r = row(tool, run, binary, name, n, iterations, is_bamg)
                    rows.append({**r, "version": version})
                    print(line(r), flush=True)
    (out / "bamg_check.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {out / 'bamg_check.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
