#!/usr/bin/env python3
"""The sign-aware L-infinity metric (issue 6) against the |H| metric, side by side.

Every run is `anisoadapt.adapt.adapt` (15 iterations, its measured-error correction and
polishing), once with the |H| metric (``MetricOptions(sign_aware=False)``) and once with
the defaults (``MetricOptions()``: the sign-aware metric, robust saddle shape; where the
Hessian is one saddle along the axes, x^2 - y^2 here, the start of rows of optimal saddle
triangles, `MetricOptions.saddle_start`). Prints a table and writes ``saddle.json``, and
ends with a "checks" table of the README's figures of these runs and issue 6's acceptance
bars (on the sign-aware metric's rows): exit status 1 when one fails.

    r = L-inf * N / ((2 / (3 sqrt 3)) I),  I = integral of sqrt|det H|     (ERRATA)

(1 = continuous optimum of the |H| metric where H is definite); r* = (I_+ + 0.581 I_-) / I
is the continuous optimum once saddles are known. Errors: order-20 lattice sampling.

The direct measurement: for every triangle of the final mesh, e = its measured error /
(area sqrt|det H| at its centroid) / (2 / (3 sqrt 3)) — 1 for the optimal definite
triangle, 0.581 for the optimal saddle triangle, 0.65 for a right triangle with a null
edge, 0.72 on average for an |H|-equilateral one at a random rotation — and q = its error
over the mesh's maximum (1 = equidistributed). The table gives their medians in
det H < 0 and det H > 0 (triangles with e > 1.5, where sqrt|det H| -> 0 across a sign
change, are counted apart as "flat"). Then r is about 1 / mean(q / e).

Examples::

    PYTHONPATH=python python benchmarks/saddle.py --out /tmp/saddle
    PYTHONPATH=python python benchmarks/saddle.py --quick          # 1000/2000 only
    PYTHONPATH=python python benchmarks/saddle.py --constants      # shape optimisation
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
from anisoadapt.adapt import MetricOptions, adapt
from anisoadapt.error import figure_of_merit, interpolation_error, lattice
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.saddle import DEFINITE_CONSTANT, SADDLE_CONSTANT, SADDLE_DENSITY
from checks import MARGIN, Checks  # benchmarks/checks.py, beside this script

ORDER = 20
SQUARE = (-1.0, 1.0, -1.0, 1.0)
# name: (expression, domain, I from ERRATA or None for our quadrature)
FUNCTIONS = {
    "f1": (F1, PAPER_DOMAIN, 14.74),
    "f2": (F2, PAPER_DOMAIN, 95.29),
    "saddle": ("x**2 - y**2", SQUARE, None),
    "bowl": ("x**2 + y**2", SQUARE, None),
    "quartic": ("(x**2 + y**2)**2 + x", SQUARE, None),
}
# (function, N, hessian, acceptance item of issue 6, bar on the sign-aware metric's r or None)
SWEEP = (
    [(f, n, "exact", 1, 0.95) for f in ("f1", "f2") for n in (1000, 2000, 4000, 16000)]
    + [(f, n, "recovered", 2, 1.0) for f in ("f1", "f2") for n in (1000, 4000)]
    + [("saddle", 2000, "exact", 3, 0.68), ("saddle", 2000, "recovered", 3, 0.68), ("bowl", 2000, "exact", 3, 1.1)]
    + [(f, n, "exact", 4, None) for f in ("bowl", "quartic") for n in (2000, 8000)]
)
METRICS = ("|H|", "new")


def integrals(text: str, domain, n: int = 1200) -> tuple[float, float]:
    """(I_+, I_-): midpoint rule of sqrt|det H| where det H > 0 / < 0."""
    x0, x1, y0, y1 = domain
    hx, hy = (x1 - x0) / n, (y1 - y0) / n
    x, y = np.meshgrid(x0 + hx * (np.arange(n) + 0.5), y0 + hy * (np.arange(n) + 0.5))
    h = Expression(text).hessian(x, y)
    det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] ** 2
    root = np.sqrt(np.abs(det)) * hx * hy
    return float(root[det > 0].sum()), float(root[det < 0].sum())


def constants(order: int = 40, starts: int = 40, seed: int = 0) -> dict:
    """Least lattice-sampled max error per area / sqrt|det H| over triangle shapes."""
    from scipy.optimize import minimize

    lam = lattice(order)
    rng = np.random.default_rng(seed)

    def ratio(p, h):
        v = np.array([[0.0, 0.0], [p[0], p[1]], [p[2], p[3]]])
        area = 0.5 * abs(p[0] * p[3] - p[1] * p[2])
        if area < 1e-9:
            return 1e9
        q = 0.5 * np.einsum("ni,ij,nj->n", v, h, v)
        x = lam @ v
        e = np.abs(lam @ q - 0.5 * np.einsum("ni,ij,nj->n", x, h, x)).max()
        return e / area / np.sqrt(abs(np.linalg.det(h)))

    out = {}
    for name, h in (("definite", np.diag([1.0, 1.0])), ("saddle", np.diag([1.0, -1.0]))):
        best = min(
            minimize(ratio, rng.normal(size=4), args=(h,), method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 6000}).fun for _ in range(starts)
        )
        out[name] = float(best)
    out["definite_formula"] = float(DEFINITE_CONSTANT)
    out["saddle_formula"] = float(SADDLE_CONSTANT)
    return out


def shifted_rows(x0: float, x1: float, y0: float, y1: float, elements: int, height: float):
    """Start mesh of rows of triangles with bases along x, every other row shifted by half a
    base, rows `height` bases high (sqrt(3)/2: equilateral; sqrt(5)/2: the optimal saddle
    triangle of x^2 - y^2), Delaunay-triangulated (scipy); for ``--start``."""
    from anisoadapt.mesh import Mesh
    from scipy.spatial import Delaunay

    w, h = x1 - x0, y1 - y0
    base = np.sqrt(w * h / (elements / 2) / height)
    nx, ny = max(1, round(w / base)), max(1, round(h / (height * base)))
    hx = w / nx
    rows = []
    for j in range(ny + 1):
        y = y0 + j * h / ny if j < ny else y1
        if j % 2 == 0:
            xs = x0 + hx * np.arange(nx + 1)
            xs[-1] = x1
        else:
            xs = np.r_[x0, x0 + hx * (np.arange(nx) + 0.5), x1]
        rows.append(np.column_stack([xs, np.full(len(xs), y)]))
    p = np.concatenate(rows)
    t = Delaunay(p).simplices.astype(np.int64)
    a = p[t]
    cross = (a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0])
    t[cross < 0] = t[cross < 0][:, [0, 2, 1]]
    return Mesh(p, t[np.abs(cross) > 1e-12 * w * h])


START_HEIGHT = {"rows-equilateral": np.sqrt(3.0) / 2.0, "rows-saddle": np.sqrt(5.0) / 2.0}


def triangle_efficiency(mesh, f, triangle_error: np.ndarray, err: float) -> dict:
    """Medians of e (error per area over sqrt|det H|, in units of the definite constant)
    and q (error over the maximum), per region: saddle, definite, flat (e > 1.5)."""
    c = mesh.points[mesh.triangles].mean(axis=1)
    h = f.hessian(c[:, 0], c[:, 1])
    det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] * h[:, 1, 0]
    ia = mesh.areas * np.sqrt(np.abs(det))
    e = triangle_error / np.maximum(ia, 1e-300) / DEFINITE_CONSTANT
    out = {}
    for name, sel in (("saddle", (det < 0) & (e <= 1.5)), ("definite", (det > 0) & (e <= 1.5)), ("flat", e > 1.5)):
        if sel.any():
            out[name] = {"triangles": int(sel.sum()), "I_share": float(ia[sel].sum() / ia.sum()),
                         "e_median": float(np.median(e[sel])), "e_p90": float(np.percentile(e[sel], 90)),
                         "q_median": float(np.median(triangle_error[sel] / err))}
    return out


def run(name: str, n: int, hessian: str, metric: str, iterations: int, start: str = "default") -> dict:
    text, domain, _ = FUNCTIONS[name]
    f = Expression(text)
    if start == "default":
        mesh0 = None
    elif start == "right":
        mesh0 = rectangle(*domain, n, cells="right")
    else:
        mesh0 = shifted_rows(*domain, n, START_HEIGHT[start])
    t0 = time.perf_counter()
    res = adapt(f, mesh=mesh0, domain=domain if mesh0 is None else None, elements=n, iterations=iterations,
                hessian=f.hessian if hessian == "exact" else "recovered",
                metric_options=MetricOptions(sign_aware=metric == "new"))
    seconds = time.perf_counter() - t0
    mesh = res.mesh
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    uerr, _ = interpolation_error(res.unpolished.points, res.unpolished.triangles, f, order=ORDER)
    try:
        mesh.check()
        valid = True
    except Exception:  # noqa: BLE001 - reported as invalid
        valid = False
    return {"function": name, "n": n, "hessian": hessian, "metric": metric,
            "triangles": mesh.n_triangles, "count_deviation": mesh.n_triangles / n - 1.0,
            "error": err, "unpolished_error": uerr, "unpolished_triangles": res.unpolished.n_triangles,
            "valid": valid, "min_angle": float(mesh.min_angles.min()), "seconds": seconds,
            "regions": triangle_efficiency(mesh, f, tri_err, err)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N <= 2000 only")
    ap.add_argument("--functions", nargs="+", choices=list(FUNCTIONS), default=list(FUNCTIONS))
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--constants", action="store_true", help="also optimise the constants over shapes")
    ap.add_argument("--start", choices=["default", "right", *START_HEIGHT], default="default",
                    help="start mesh: adapt's (rows of near-equilateral triangles), a grid of right "
                         "triangles (rectangle(cells='right'), adapt's former start), or shifted rows of equilateral "
                         "or optimal-saddle triangles (bases along x)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("."))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    result: dict = {"iterations": args.iterations, "order": ORDER, "start": args.start}
    if args.constants:
        result["constants"] = c = constants()
        print(f"least error/area/sqrt|det H|: definite {c['definite']:.5f} (formula {c['definite_formula']:.5f}), "
              f"saddle {c['saddle']:.5f} (formula {c['saddle_formula']:.5f})")
    sweep = [s for s in SWEEP if s[0] in args.functions and (not args.quick or s[1] <= 2000)]
    info = {}
    for name in sorted({s[0] for s in sweep}):
        text, domain, given = FUNCTIONS[name]
        ip, im = integrals(text, domain)
        info[name] = {"I": given if given is not None else ip + im, "I_quadrature": ip + im, "I_plus": ip,
                      "I_minus": im, "r_star": (ip + SADDLE_DENSITY * im) / (ip + im)}
    result["integrals"] = info
    jobs = sorted({(f, n, h, m) for f, n, h, _, _ in sweep for m in METRICS}, key=lambda j: (-j[1], j))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        done = dict(zip(jobs, pool.map(run, *zip(*jobs), [args.iterations] * len(jobs), [args.start] * len(jobs))))
    rows = []
    for f, n, h, item, bar in sweep:
        for m in METRICS:
            row = dict(done[(f, n, h, m)])
            i = info[f]["I"]
            row["r"] = float(figure_of_merit(row["error"], row["triangles"], i))
            row["r_unpolished"] = float(figure_of_merit(row["unpolished_error"], row["unpolished_triangles"], i))
            row["item"], row["bar"] = item, bar
            rows.append(row)
    # item 4: the new metric within 5% of the |H| metric's r
    by = {(r["function"], r["n"], r["hessian"], r["metric"]): r for r in rows}
    for r in rows:
        ref = by[(r["function"], r["n"], r["hessian"], "|H|")]["r"]
        r["r_over_absH"] = r["r"] / ref
        ok = r["valid"] and abs(r["count_deviation"]) <= 0.03
        if r["bar"] is not None and r["metric"] == "new":  # the bars are the sign-aware metric's
            ok = ok and r["r"] <= r["bar"]
        if r["item"] == 4:
            ok = ok and r["r_over_absH"] <= 1.05
        r["pass"] = bool(ok)
    result["runs"] = rows
    result["seconds"] = time.perf_counter() - t0

    head = (f"{'item':>4} {'function':8} {'N':>5} {'hessian':9} {'metric':>6} {'tris':>6} {'L-inf':>10} {'r':>6} "
            f"{'r unpol':>7} {'r*':>5} {'bar':>5} {'/|H|':>5} {'pass':>4}  saddle e, q | definite e, q | flat N")
    print(head)
    print("-" * len(head))
    for r in rows:
        reg = r["regions"]
        s = reg.get("saddle", {})
        d = reg.get("definite", {})
        bar = "" if r["bar"] is None else f"{r['bar']:.2f}"
        print(f"{r['item']:4d} {r['function']:8} {r['n']:5d} {r['hessian']:9} {r['metric']:>6} {r['triangles']:6d} "
              f"{r['error']:10.4e} {r['r']:6.3f} {r['r_unpolished']:7.3f} {info[r['function']]['r_star']:5.3f} "
              f"{bar:>5} {r['r_over_absH']:5.3f} {'yes' if r['pass'] else 'NO':>4}  "
              f"{s.get('e_median', np.nan):.3f}, {s.get('q_median', np.nan):.2f} | "
              f"{d.get('e_median', np.nan):.3f}, {d.get('q_median', np.nan):.2f} | "
              f"{reg.get('flat', {}).get('triangles', 0)}")
    print("e: error / (area sqrt|det H|) / 0.3849 (optimal: 1 definite, 0.581 saddle); q: error / max")
    path = args.out / "saddle.json"
    path.write_text(json.dumps(result, indent=1))
    print(f"wrote {path} ({result['seconds']:.0f} s)")
    return check(by, rows).report()


# README figures of this script: key -> (function, N, hessian, metric)
README_RUNS = {
    "saddle r": ("saddle", 2000, "exact", "new"),
    "saddle rows r": ("saddle", 2000, "recovered", "new"),
    "saddle |H| r": ("saddle", 2000, "exact", "|H|"),
    "bowl r": ("bowl", 2000, "exact", "new"),
    "quartic r 2000": ("quartic", 2000, "exact", "new"),
    "quartic r 8000": ("quartic", 8000, "exact", "new"),
}


def check(by: dict, rows: list) -> Checks:
    """The README's saddle figures and issue 6's acceptance bars against this run's `rows`
    (`by`: (function, N, hessian, metric) -> row); a row not run is "not run"."""
    c = Checks()
    for key, run in README_RUNS.items():
        c.at_most(f"{' '.join(map(str, run))}: r", by.get(run, {}).get("r"), key, MARGIN)
    for metric, key in (("new", "paper functions r high"), ("|H|", "paper functions |H| r high")):
        paper = [r for k, r in by.items() if k[0] in ("f1", "f2") and k[3] == metric]
        worst = max(paper, key=lambda r: r["r"], default=None)
        name = "none" if worst is None else f"{worst['function']} {worst['n']} {worst['hessian']}"
        c.at_most(f"paper functions, {metric}: largest r ({name})", worst and worst["r"], key, MARGIN)
    for r in rows:
        if r["metric"] == "new" and (r["bar"] is not None or r["item"] == 4):
            c.at_least(f"issue 6 item {r['item']}: {r['function']} {r['n']} {r['hessian']} (valid, count, bar)",
                       float(r["pass"]), bar=1.0)
    return c


if __name__ == "__main__":
    sys.exit(main())
