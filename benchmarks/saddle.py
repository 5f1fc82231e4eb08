#!/usr/bin/env python3
"""The sign-aware L-infinity metric (issue 6) against the |H| metric, side by side.

For each case: 15 iterations of `anisoadapt.adapt.adapt` with the exact Hessian
(``Expression(...).hessian``) and the default polishing, once with the |H| metric and
once with ``linf_metric(..., sign_aware=True)`` (wired in by replacing the
``linf_metric`` that `adapt` calls). Prints a table and writes ``saddle.json``.

    r = L-inf * N / ((2 / (3 sqrt 3)) I),  I = integral of sqrt|det H|

(1 = continuous optimum of the |H| metric where H is definite); r* = (I_+ + 0.581 I_-) / I
is the continuous optimum once saddles are known (0.581 for a pure saddle). Errors are
measured by order-20 lattice sampling. First, the constants: a numerical optimisation over
triangle shapes of the lattice-sampled error per area (``--constants``).

Examples::

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=python python benchmarks/saddle.py --out /tmp/saddle
    PYTHONPATH=python python benchmarks/saddle.py --cases saddle bowl --sizes 2000
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import functools
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from anisoadapt import adapt as adapt_module
from anisoadapt.error import figure_of_merit, interpolation_error, lattice
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.metric import linf_metric
from anisoadapt.saddle import DEFINITE_CONSTANT, SADDLE_CONSTANT, SADDLE_DENSITY

ORDER = 20
SQUARE = (-1.0, 1.0, -1.0, 1.0)
# name: (expression, domain, sizes, I from ERRATA or None for our quadrature)
CASES = {
    "saddle": ("x**2 - y**2", SQUARE, (2000,), None),
    "bowl": ("x**2 + y**2", SQUARE, (2000,), None),
    "quartic": ("(x**2 + y**2)**2 + x", SQUARE, (2000, 8000), None),
    "f1": (F1, PAPER_DOMAIN, (1000, 2000, 4000), 14.74),
    "f2": (F2, PAPER_DOMAIN, (1000, 2000, 4000), 95.29),
}
ACCEPT = {"saddle": 0.68, "bowl": 1.1, "f1": 0.95, "f2": 0.95}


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
            (minimize(ratio, rng.normal(size=4), args=(h,), method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 6000}).fun for _ in range(starts))
        )
        out[name] = float(best)
    out["definite_formula"] = float(DEFINITE_CONSTANT)
    out["saddle_formula"] = float(SADDLE_CONSTANT)
    return out


def run(case: str, n: int, sign_aware: bool, options: dict, iterations: int, adapt_options: dict | None = None) -> dict:
    text, domain, _, _ = CASES[case]
    f = Expression(text)
    if sign_aware:
        adapt_module.linf_metric = functools.partial(linf_metric, sign_aware=True, **options)
    else:
        adapt_module.linf_metric = linf_metric
    t0 = time.perf_counter()
    res = adapt_module.adapt(f, domain=domain, elements=n, iterations=iterations, hessian=f.hessian,
                              **(adapt_options or {}))
    seconds = time.perf_counter() - t0
    mesh = res.mesh
    err, _ = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    uerr, _ = interpolation_error(res.unpolished.points, res.unpolished.triangles, f, order=ORDER)
    try:
        mesh.check()
        valid = True
    except Exception:  # noqa: BLE001 - reported as invalid
        valid = False
    return {"case": case, "n": n, "metric": "sign-aware" if sign_aware else "|H|",
            "triangles": mesh.n_triangles, "error": err, "unpolished_error": uerr,
            "unpolished_triangles": res.unpolished.n_triangles, "valid": valid,
            "min_angle": float(np.degrees(mesh.min_angles.min())), "seconds": seconds}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--sizes", nargs="+", type=int, help="override every case's sizes")
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--shape", type=float, default=1.0, help="saddle_shape (1 optimal, 0 robust)")
    ap.add_argument("--base", default="dominant", choices=["dominant", "positive"])
    ap.add_argument("--transition", type=float, default=0.1)
    ap.add_argument("--only", choices=["|H|", "sign-aware"], help="run one metric only")
    ap.add_argument("--constants", action="store_true", help="also optimise the constants over shapes")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("."))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    options = {"saddle_shape": args.shape, "saddle_base": args.base, "saddle_transition": args.transition}
    result = {"options": options, "iterations": args.iterations}
    if args.constants:
        result["constants"] = constants()
        c = result["constants"]
        print(f"least error/area/sqrt|det H|: definite {c['definite']:.5f} (formula {c['definite_formula']:.5f}), "
              f"saddle {c['saddle']:.5f} (formula {c['saddle_formula']:.5f})")
    info = {}
    for case in args.cases:
        text, domain, _, given = CASES[case]
        ip, im = integrals(text, domain)
        info[case] = {"I": given if given is not None else ip + im, "I_quadrature": ip + im, "I_plus": ip,
                      "I_minus": im, "r_star": (ip + SADDLE_DENSITY * im) / (ip + im)}
    result["integrals"] = info
    metrics = [False, True] if args.only is None else [args.only == "sign-aware"]
    jobs = [(c, n, s) for c in args.cases for n in (args.sizes or CASES[c][2]) for s in metrics]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(run, c, n, s, options, args.iterations) for c, n, s in jobs]
        rows = [fu.result() for fu in futures]
    for row in rows:
        i = info[row["case"]]["I"]
        row["r"] = float(figure_of_merit(row["error"], row["triangles"], i))
        row["r_unpolished"] = float(figure_of_merit(row["unpolished_error"], row["unpolished_triangles"], i))
    result["runs"] = rows
    head = f"{'case':8} {'N':>5} {'metric':>10} {'tris':>5} {'L-inf':>10} {'r':>6} {'r unpol':>7} {'r*':>6} {'bar':>5} {'valid':>5} {'s':>5}"
    print(head)
    print("-" * len(head))
    for row in rows:
        bar = ACCEPT.get(row["case"], float("nan"))
        print(f"{row['case']:8} {row['n']:5d} {row['metric']:>10} {row['triangles']:5d} {row['error']:10.4e} "
              f"{row['r']:6.3f} {row['r_unpolished']:7.3f} {info[row['case']]['r_star']:6.3f} {bar:5.2f} "
              f"{str(row['valid']):>5} {row['seconds']:5.0f}")
    # within 5% of the |H| metric (definite cases)
    by = {(r["case"], r["n"], r["metric"]): r for r in rows}
    for (case, n, m), r in by.items():
        if m == "sign-aware" and (case, n, "|H|") in by:
            print(f"{case} {n}: sign-aware r / |H| r = {r['r'] / by[(case, n, '|H|')]['r']:.3f}")
    path = args.out / "saddle.json"
    path.write_text(json.dumps(result, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
