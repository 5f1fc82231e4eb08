#!/usr/bin/env python3
"""Side by side with MMG2D and BAMG on the paper's functions, exact metric, same evaluator.

For f1 and f2 at each N, MMG2D (``mmg2d_O3`` from the ``mmgpy`` wheel; install with
``pip install .[bench]``) is given the same start as ours: a uniform grid of about N
triangles with the L-infinity metric k|H| (exact Hessian) at its vertices, written as
Medit ``.mesh`` + ``.sol`` (symmetric tensor m11 m12 m22). It runs with its default
options (including its gradation ``-hgrad 1.3``); k is rescaled from run to run so its
count lands within 3% of N. A second MMG row iterates: the exact metric is recomputed at
the vertices of MMG's output and MMG is rerun on it, 5 times (its adaptation loop). Ours is ``anisoadapt.adapt`` with the exact Hessian and
default options. BAMG (``ffbamg`` of Debian's freefem++, `bamg.run_bamg`: no metric
smoothing, ``-ratio 0``) gets the same start and metric, by count within 3% the same
way, one call and 5 iterations. Every mesh is evaluated by the same order-20 lattice
sampler and r = L-inf * N / (2I/(3 sqrt 3)) (ERRATA.md).

Prints a table and writes ``peers.json`` in the output folder, and ends with a "checks"
table of the README's figures and the peers' counts (exit status 1 when one fails). Skips
MMG (and says so, and its checks are "not run") when mmgpy is not installed, BAMG when
ffbamg is not.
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
from anisoadapt.adapt import adapt
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.io import read_mesh, write_mesh, write_sol
from anisoadapt.mesh import Mesh
from anisoadapt.metric import linf_metric, pack
from bamg import bamg_binary, run_bamg  # benchmarks/bamg.py, beside this script
from checks import MARGIN, Checks  # benchmarks/checks.py, beside this script

I_EXACT = {"f1": 14.74, "f2": 95.29}
FUNCTIONS = {"f1": F1, "f2": F2}
ORDER = 20


def mmg_binary() -> str | None:
    try:
        import mmgpy
    except ImportError:
        return None
    path = Path(mmgpy.__file__).parent / "bin" / "mmg2d_O3"
    return str(path) if path.exists() else shutil.which("mmg2d_O3")


MMG_ONE = "mmg2d 5.8, 1 call"
BAMG_ONE = "bamg, 1 call"
#: The peers' counts are rescaled until within this of the target (percent).
PEER_COUNT = 3.0
#: r of one BAMG call, as the README's prose quotes it (checked within 5%: its output is
#: deterministic, so a change means the comparison changed).
BAMG_R = {("f1", 1000): 1.90, ("f1", 4000): 2.33, ("f2", 1000): 2.36, ("f2", 4000): 2.41}


def run_mmg(binary: str, start: Mesh, packed: np.ndarray, workdir: Path) -> tuple[Mesh, float]:
    write_mesh(start, workdir / "start.mesh")
    write_sol(workdir / "start.sol", packed)
    t0 = time.perf_counter()
    p = subprocess.run(
        [binary, "-v", "-1", "-in", "start.mesh", "-sol", "start.sol", "-out", "out.mesh"],
        cwd=workdir, capture_output=True, text=True, timeout=600,
    )
    seconds = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"mmg2d failed: {p.stderr.strip()[:200]}")
    return read_mesh(workdir / "out.mesh"), seconds


def r_of(err: float, n: int, name: str) -> float:
    return float(figure_of_merit(err, n, I_EXACT[name]))


def count_loop(run, binary: str, mesh: Mesh, metric_at, n: int, calls: int) -> tuple[Mesh, float]:
    """A peer's adaptation to `n` triangles from `mesh`: run(binary, start, packed metric,
    folder) with the metric metric_at(start, target), the target rescaled by n / count after
    each call until the count is within 3% of n; with calls > 1 each call starts from the
    previous output (the peer's adaptation loop), and at least `calls` calls are made.
    Returns the last output and the seconds of all the calls."""
    target, seconds = float(n), 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for call in range(calls + 4):
            out, dt = run(binary, mesh, pack(metric_at(mesh, target)), Path(tmp))
            seconds += dt
            target *= n / out.n_triangles
            if calls > 1:
                mesh = out
            if call + 1 >= calls and abs(out.n_triangles / n - 1.0) <= 0.03:
                break
    return out, seconds


def mmg_row(binary: str, name: str, n: int, iterations: int) -> dict:
    """MMG2D from the uniform start; with iterations > 1 the exact metric is recomputed
    at the vertices of MMG's own output and MMG is rerun on it (its adaptation loop)."""
    tool = MMG_ONE if iterations == 1 else f"mmg2d 5.8, {iterations} iterations"
    return peer_row(tool, run_mmg, binary, name, n, iterations)


def bamg_row(binary: str, name: str, n: int, iterations: int) -> dict:
    """BAMG the same way (`bamg.run_bamg`, no metric smoothing)."""
    tool = BAMG_ONE if iterations == 1 else f"bamg, {iterations} iterations"
    return peer_row(tool, run_bamg, binary, name, n, iterations)


def peer_row(tool: str, run, binary: str, name: str, n: int, iterations: int) -> dict:
    f = Expression(FUNCTIONS[name])
    # k|H| for `target` triangles, no gradation of ours (MMG applies its own)
    out, seconds = count_loop(run, binary, rectangle(*PAPER_DOMAIN, elements=n),
                              lambda mesh, target: linf_metric(mesh, f.hessian(*mesh.points.T), elements=target,
                                                               gradation=None, sign_aware=False), n, iterations)
    err, _ = interpolation_error(out.points, out.triangles, f, order=ORDER)
    return {"tool": tool, "function": name, "target": n, "triangles": out.n_triangles,
            "error": err, "r": r_of(err, out.n_triangles, name), "seconds": seconds}


def ours_row(name: str, n: int) -> dict:
    f = Expression(FUNCTIONS[name])
    t0 = time.perf_counter()
    res = adapt(f, domain=PAPER_DOMAIN, elements=n, hessian=f.hessian)
    seconds = time.perf_counter() - t0
    err, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=ORDER)
    return {"tool": "anisoadapt (adapt, defaults)", "function": name, "target": n,
            "triangles": res.mesh.n_triangles, "error": err, "r": r_of(err, res.mesh.n_triangles, name),
            "seconds": seconds}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", default="out/peers")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000])
    args = ap.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    binary, bamg = mmg_binary(), bamg_binary()
    if binary is None:
        print("mmg2d_O3 not found (pip install .[bench] installs mmgpy): MMG rows skipped")
    if bamg is None:
        print("ffbamg not found (apt-get install freefem++): BAMG rows skipped")
    rows = []
    for name in ("f1", "f2"):
        for n in args.sizes:
            rows.append(ours_row(name, n))
            for peer, make in ((binary, mmg_row), (bamg, bamg_row)):
                if peer:
                    rows += [make(peer, name, n, 1), make(peer, name, n, 5)]
    cols = ["function", "target", "tool", "triangles", "error", "r", "seconds"]
    print("  ".join(f"{c:>28}" if c == "tool" else f"{c:>10}" for c in cols))
    for r in rows:
        print("  ".join(
            f"{r[c]:>28}" if c == "tool" else (f"{r[c]:>10.4g}" if isinstance(r[c], float) else f"{r[c]:>10}")
            for c in cols))
    (out / "peers.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {out / 'peers.json'}")
    return check(rows).report()


def check(rows: list) -> Checks:
    """The README's MMG2D table against this run: ours within 5% (r <= 1.05x), MMG2D's r
    reproduced within 5% either way (its output is deterministic, so a change means the
    comparison changed), its count within the README's tolerance, our error's share of MMG's."""
    c = Checks()
    by = {(r["tool"], r["function"], r["target"]): r for r in rows}
    for name in FUNCTIONS:
        for n in (1000, 4000):
            ours = by.get(("anisoadapt (adapt, defaults)", name, n), {})
            c.at_most(f"ours {name} {n}: L-inf", ours.get("error"), f"peers adapt error {name} {n}", MARGIN)
            c.at_most(f"ours {name} {n}: r", ours.get("r"), f"peers adapt r {name} {n}", MARGIN)
            for tool, row in ((MMG_ONE, "mmg2d one call"), ("mmg2d 5.8, 5 iterations", "mmg2d iterated")):
                mmg = by.get((tool, name, n), {})
                c.within(f"{row} {name} {n}: r", mmg.get("r"), f"peers {row} r {name} {n}", rel=0.05)
                c.at_most(f"{row} {name} {n}: count deviation %",
                          100 * abs(mmg["triangles"] / n - 1) if mmg else None, "peers mmg count %")
                c.at_most(f"{row} {name} {n}: our error / MMG's %",
                          100 * ours["error"] / mmg["error"] if mmg and ours else None, "peers error share high %",
                          MARGIN)
            for tool in (BAMG_ONE, "bamg, 5 iterations"):
                peer = by.get((tool, name, n), {})
                c.at_most(f"{tool} {name} {n}: count deviation %",
                          100 * abs(peer["triangles"] / n - 1) if peer else None, bar=PEER_COUNT)
            c.within(f"{BAMG_ONE} {name} {n}: r", by.get((BAMG_ONE, name, n), {}).get("r"), rel=0.05,
                     bar=BAMG_R[name, n])
    return c


if __name__ == "__main__":
    sys.exit(main())
