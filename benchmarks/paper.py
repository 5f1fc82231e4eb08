#!/usr/bin/env python3
"""The paper's experiments, reproduced, and the acceptance sweep of the core issue.

Prints tables and writes ``results.json``, the adapted meshes (``.vtu``) and the paper's
figures (PNG, see `figures`) in the output folder:

1. Figure 1: f1 = y cos x + sin y + 1 on [0, 6.5] x [0, 2.5] at 500/1000/2000 elements,
   uniform (aspect-matched structured grid) against the exact-Hessian adapted mesh,
   beside the paper's numbers.
2. The f2 experiment: uniform grid of ~1000 triangles against 15 iterations with the
   recovered Hessian, with the per-iteration history (Figure 7).
3. Exact-Hessian sweep: f1 and f2 at N = 500 ... 16000.
4. Recovered-Hessian runs: f1 and f2 at 1000 and 4000, 15 iterations.

Sweeps 3 and 4 run twice, with the default sign-aware metric of issue 6
(``MetricOptions()``) and with the |H| metric (``MetricOptions(sign_aware=False)``), printed
side by side with
r* = (I_+ + 0.581 I_-) / I, the continuous optimum once saddles are known (0.692 for f1,
0.700 for f2); the other tables and the pictures are the defaults'.

r = L-inf * N / (2 I / (3 sqrt 3)) as in ERRATA.md (1 = continuous optimum for an SPD
Hessian). Errors are measured by order-20 lattice sampling of every triangle.

Ends with a "checks" table of the README's Results figures against this run (`check`):
exit status 1 when one fails; the figures of runs not made (``--quick``, ``--metrics``)
are "not run".
"""

from __future__ import annotations

import os

# Runs go in parallel processes: one BLAS thread each, or they fight over the 2 cores.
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
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import F1, F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.saddle import SADDLE_DENSITY
from checks import MARGIN, Checks  # benchmarks/checks.py, beside this script
from published import figure  # benchmarks/published.py
from saddle import integrals  # benchmarks/saddle.py

ORDER = 20
I_EXACT = {"f1": 14.74, "f2": 95.29}  # ERRATA.md, fine quadrature of the exact Hessian
FUNCTIONS = {"f1": F1, "f2": F2}
PAPER_FIG1 = {500: (4.63e-2, 3.05e-2), 1000: (2.15e-2, 9.13e-3), 2000: (9.77e-3, 9.60e-3)}
PAPER_F2 = (1.292, 0.048)
METRICS = ("sign-aware", "|H|")  # the default (issue 6's sign-aware metric) and k|H|


def r_star(name: str) -> float:
    """(I_+ + 0.581 I_-) / I by the midpoint rule of sqrt|det H| of the exact Hessian."""
    plus, minus = integrals(FUNCTIONS[name], PAPER_DOMAIN)
    return (plus + SADDLE_DENSITY * minus) / (plus + minus)


def r_of(err: float, n: int, name: str) -> float:
    return float(figure_of_merit(err, n, I_EXACT[name]))


def domain_ok(mesh: Mesh) -> bool:
    """Valid by exact predicates, area kept to 1e-12, corners kept, boundary on the sides."""
    x0, x1, y0, y1 = PAPER_DOMAIN
    try:
        mesh.check()
    except Exception:  # noqa: BLE001 - reported as invalid
        return False
    area = (x1 - x0) * (y1 - y0)
    p = mesh.points
    corners = all(np.any((p[:, 0] == cx) & (p[:, 1] == cy)) for cx in (x0, x1) for cy in (y0, y1))
    b = np.unique(mesh.boundary_edges)
    on = ((p[b, 0] == x0) | (p[b, 0] == x1) | (p[b, 1] == y0) | (p[b, 1] == y1)).all()
    return bool(abs(mesh.areas.sum() - area) <= 1e-12 * area and corners and on)


def uniform(name: str, n: int) -> dict:
    f = Expression(FUNCTIONS[name])
    mesh = rectangle(*PAPER_DOMAIN, elements=n)
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    return {"triangles": mesh.n_triangles, "error": err, "r": r_of(err, mesh.n_triangles, name),
            "mesh": mesh.replace(cell_data={"error": tri_err})}


def run(name: str, n: int, hessian: str, iterations: int, metric: str = "sign-aware") -> dict:
    f = Expression(FUNCTIONS[name])
    t0 = time.perf_counter()
    res = adapt(
        f,
        domain=PAPER_DOMAIN,
        elements=n,
        iterations=iterations,
        hessian=f.hessian if hessian == "exact" else "recovered",
        metric_options=MetricOptions(sign_aware=metric == "sign-aware"),
    )
    seconds = time.perf_counter() - t0
    mesh = res.mesh
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    pre = res.unpolished
    pre_err, _ = interpolation_error(pre.points, pre.triangles, f, order=ORDER)
    bt = mesh.boundary_triangles
    hist = [h.error for h in res.history]
    last5 = hist[-5:]
    return {
        "function": name,
        "target": n,
        "hessian": hessian,
        "metric": metric,
        "triangles": mesh.n_triangles,
        "count_deviation": mesh.n_triangles / n - 1.0,
        "error": err,
        "r": r_of(err, mesh.n_triangles, name),
        "r_before_polish": r_of(pre_err, pre.n_triangles, name),
        "boundary_over_interior": float(tri_err[bt].max() / tri_err[~bt].max()),
        "lengths_in_range": res.stats["fraction_lengths_in_range"],
        "length_histogram": res.stats["length_histogram"],
        "quality_histogram": res.stats["quality_histogram"],
        "min_angle_before": float(pre.min_angles.min()),
        "min_angle_after": float(mesh.min_angles.min()),
        "valid": domain_ok(mesh) and domain_ok(pre),
        "last5_variation": (max(last5) - min(last5)) / min(last5),
        "history": [
            {"iteration": h.iteration, "triangles": h.triangles, "error": h.error, "gamma": h.gamma}
            for h in res.history
        ],
        "seconds": seconds,
        "mesh": mesh,
        "triangle_error": tri_err,
    }


# Figure 6: a 4x enlargement at the centre of the domain, where f2's features are.
ZOOM = (3.25 - 6.5 / 8, 3.25 + 6.5 / 8, 1.25 - 2.5 / 8, 1.25 + 2.5 / 8)


def figures(out: Path, uniform_f1: dict, uniform_f2: dict, exact: dict, rec: dict) -> list:
    """The paper's Figures 2, 4, 5, 6, 7 (and the f2 metric) as PNG; returns the paths.

    Errors are the order-20 per-triangle errors of the tables; the uniform and adapted
    pictures of one function share one log colour range (3 decades under the larger
    maximum) so their colours compare.
    """
    from anisoadapt import plot

    written = []

    def error_pair(pairs):
        top = max(float(np.max(e)) for _, _, e in pairs)
        for fname, mesh, e in pairs:
            written.append(plot.plot_error(mesh, out / fname, error=e, clim=(top * 1e-3, top)))

    e1, r1, r2 = exact[("f1", 1000)], rec[("f1", 1000)], rec[("f2", 1000)]
    # Figure 2: f1, uniform and exact-metric grids; Figure 4: f1 with the estimated metric.
    error_pair([
        ("fig2_f1_uniform_1000_error.png", uniform_f1["mesh"], uniform_f1["mesh"].cell_data["error"]),
        ("fig2_f1_exact_1000_error.png", e1["mesh"], e1["triangle_error"]),
        ("fig4_f1_recovered_1000_error.png", r1["mesh"], r1["triangle_error"]),
    ])
    # Figure 5: f2, uniform and adapted (recovered Hessian, 15 iterations).
    error_pair([
        ("fig5_f2_uniform_1000_error.png", uniform_f2["mesh"], uniform_f2["mesh"].cell_data["error"]),
        ("fig5_f2_recovered_1000_error.png", r2["mesh"], r2["triangle_error"]),
    ])
    written.append(plot.plot_mesh(r2["mesh"], out / "fig5_f2_recovered_1000_mesh.png"))
    written.append(plot.plot_mesh(r2["mesh"], out / "fig6_f2_recovered_1000_zoom.png", window=ZOOM))
    written.append(plot.plot_metric(r2["mesh"], out / "f2_recovered_1000_metric.png"))
    # Figure 7: convergence history of the two functions (recovered Hessian).
    # The stars: the returned meshes, after polishing (the tables' errors).
    written.append(plot.plot_history(
        {"f1": r1["history"], "f2": r2["history"]}, out / "fig7_history.png",
        final={"f1": (r1["triangles"], r1["error"]), "f2": (r2["triangles"], r2["error"])},
    ))
    return written


def table(rows, columns):
    widths = [max(len(c), *(len(fmt(r.get(c))) for r in rows)) for c in columns]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths)))
    for r in rows:
        print("  ".join(fmt(r.get(c)).rjust(w) for c, w in zip(columns, widths)))


def fmt(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e-2 or abs(v) >= 1e3 else f"{v:.3f}"
    return "" if v is None else str(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--output", default="out/paper", help="folder for results.json and meshes")
    ap.add_argument("--quick", action="store_true", help="N = 1000 only")
    ap.add_argument("--jobs", type=int, default=2, help="runs in parallel (default 2)")
    ap.add_argument("--metrics", choices=["both", *METRICS], default="both",
                    help="the sign-aware metric (the default), the |H| one, or both side by side")
    args = ap.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    sizes = [1000] if args.quick else [500, 1000, 2000, 4000, 16000]
    recovered_sizes = [1000] if args.quick else [1000, 4000]
    iterations_rec = 15
    results: dict = {"order": ORDER, "I": I_EXACT}
    t_start = time.perf_counter()

    # All adaptation runs, largest first, on `--jobs` processes.
    metrics = METRICS if args.metrics == "both" else (args.metrics,)
    jobs = [(name, n, "exact", 15, m) for name in ("f1", "f2") for n in sizes for m in metrics]
    jobs += [(name, n, "recovered", iterations_rec, m) for name in ("f2", "f1") for n in recovered_sizes for m in metrics]
    jobs.sort(key=lambda j: -j[1])
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        done = dict(zip(jobs, pool.map(run, *zip(*jobs))))
    main_metric = metrics[0]
    exact = {(name, n): done[(name, n, "exact", 15, main_metric)] for name in ("f1", "f2") for n in sizes}
    rec = {(name, n): done[(name, n, "recovered", iterations_rec, main_metric)]
           for name in ("f2", "f1") for n in recovered_sizes}
    stars = {name: r_star(name) for name in ("f1", "f2")}
    results["r_star"] = stars

    print("== Figure 1: f1, uniform vs exact-metric adapted (L-inf error)")
    fig1 = []
    uniform_f1 = None
    for n in (500, 1000, 2000):
        if ("f1", n) not in exact:
            continue
        u = uniform("f1", n)
        if n == 1000:
            uniform_f1 = u
        a = exact[("f1", n)]
        fig1.append({
            "elements": n, "uniform_tris": u["triangles"], "uniform": u["error"],
            "paper_uniform": PAPER_FIG1[n][0], "adapted_tris": a["triangles"], "adapted": a["error"],
            "paper_optimal": PAPER_FIG1[n][1], "r": a["r"],
        })
    table(fig1, list(fig1[0]))
    print("uniform grids: rectangle(elements=N), cells as square as the rectangle allows, one diagonal each")
    results["figure1"] = fig1

    print("\n== f2: uniform vs 15 iterations with the recovered Hessian (paper: 1.292 -> 0.048)")
    u2 = uniform("f2", 1000)
    a2 = rec[("f2", 1000)]
    f2row = [{"uniform_tris": u2["triangles"], "uniform": u2["error"], "paper_uniform": PAPER_F2[0],
              "adapted_tris": a2["triangles"], "adapted": a2["error"], "paper_adapted": PAPER_F2[1],
              "r": a2["r"]}]
    table(f2row, list(f2row[0]))
    print("history (Figure 7):")
    table(a2["history"], ["iteration", "triangles", "error", "gamma"])
    results["f2_experiment"] = {**f2row[0], "history": a2["history"]}

    cols = ["function", "target", "triangles", "count_deviation", "error", "r", "r_before_polish",
            "boundary_over_interior", "lengths_in_range", "min_angle_before", "min_angle_after",
            "valid", "seconds"]
    print(f"\n== Exact Hessian (15 iterations + polishing), {main_metric} metric")
    table(list(exact.values()), cols)
    print(f"\n== Recovered Hessian (15 iterations + polishing), {main_metric} metric")
    table(list(rec.values()), cols + ["last5_variation"])
    print("\n== the default (sign-aware) metric against |H|, r* = (I_+ + 0.581 I_-) / I")
    side = []
    for name, n, hess, _, m in sorted(done, key=lambda k: (k[2], k[0], k[1])):
        if m != main_metric:
            continue
        entry = {"function": name, "target": n, "hessian": hess}
        for mm in metrics:
            other = done[(name, n, hess, 15 if hess == "exact" else iterations_rec, mm)]
            entry[f"r {mm}"] = other["r"]
            entry[f"tris {mm}"] = other["triangles"]
            entry[f"valid {mm}"] = other["valid"]
        entry["r*"] = stars[name]
        side.append(entry)
    table(side, list(side[0]))
    results["side_by_side"] = side
    print("\n== Figures")
    t_fig = time.perf_counter()
    try:
        written = figures(out, uniform_f1, u2, exact, rec)
    except ImportError as e:  # pyvista/matplotlib are optional
        written = []
        print(f"pictures skipped: {e}")
    for path in written:
        print(path)
    if written:
        print(f"({len(written)} pictures, {time.perf_counter() - t_fig:.1f} s)")
    results["figures"] = [p.name for p in written]
    for r in done.values():
        r.pop("triangle_error")
        tag = "" if r["metric"] == "sign-aware" else "_absH"
        r.pop("mesh").write(out / f"{r['function']}_{r['target']}_{r['hessian']}{tag}.vtu")
    results["exact"] = [r for k, r in done.items() if k[2] == "exact"]
    results["recovered"] = [r for k, r in done.items() if k[2] == "recovered"]
    results["seconds"] = time.perf_counter() - t_start
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    print(f"\nwrote {out / 'results.json'} ({results['seconds']:.0f} s)")
    return check(done, metrics).report()


def check(done: dict, metrics) -> Checks:
    """The README's Results figures against this run (`done`: the adapt runs by
    (function, N, hessian, iterations, metric)); a run not made is "not run"."""
    c = Checks()
    for name in FUNCTIONS:
        plus, minus = integrals(FUNCTIONS[name], PAPER_DOMAIN)
        c.within(f"I {name} (midpoint quadrature)", plus + minus, f"I {name}", rel=1e-3)
        c.within(f"r* {name}", (plus + SADDLE_DENSITY * minus) / (plus + minus), f"r* {name}", rel=1.5e-3)
        share = 100 * minus / (plus + minus)  # the README rounds to whole percent
        c.at_least(f"{name}: % of I where det H < 0", share, "saddle share low %", offset=-0.5)
        c.at_most(f"{name}: % of I where det H < 0", share, "saddle share high %", offset=0.5)
    for n in (500, 1000, 2000):  # deterministic: within the README's rounding
        c.within(f"Figure 1: uniform f1 {n}, L-inf", uniform("f1", n)["error"], f"fig1 uniform {n}", rel=5e-3)
    u2 = uniform("f2", 1000)
    c.within("f2 uniform (1000): L-inf", u2["error"], "f2 uniform", rel=5e-3)
    c.within("f2 uniform (1000): triangles", float(u2["triangles"]), "f2 uniform triangles", rel=0.0)

    def get(name, n, hessian, metric="sign-aware"):
        return done.get((name, n, hessian, 15, metric), {})

    for n in (500, 1000, 2000):
        a = get("f1", n, "exact")
        c.at_most(f"Figure 1: f1 exact {n}, L-inf", a.get("error"), f"fig1 adapted {n}", MARGIN)
        c.within(f"Figure 1: f1 exact {n}, triangles", a.get("triangles"), f"fig1 triangles {n}",
                 rel=figure("count tolerance %") / 100)
    for name in FUNCTIONS:
        for n in (500, 1000, 2000, 4000, 16000):
            for metric, key in (("sign-aware", "exact r"), ("|H|", "exact |H| r")):
                c.at_most(f"exact {name} {n} {metric}: r", get(name, n, "exact", metric).get("r"),
                          f"{key} {name} {n}", MARGIN)
    rec = get("f2", 1000, "recovered")
    c.at_most("f2 recovered 1000: L-inf", rec.get("error"), "f2 recovered error", MARGIN)
    for name in ("f2", "f1"):
        for n in (1000, 4000):
            for metric, key in (("sign-aware", "recovered r"), ("|H|", "recovered |H| r")):
                c.at_most(f"recovered {name} {n} {metric}: r", get(name, n, "recovered", metric).get("r"),
                          f"{key} {name} {n}", MARGIN)
        variation = get(name, 1000, "recovered").get("last5_variation")
        c.at_most(f"recovered {name} 1000: last-5 variation %", None if variation is None else 100 * variation,
                  "last-5 variation %", MARGIN)
    runs = list(done.values())
    c.at_least("meshes valid (fraction of the runs)", float(np.mean([r["valid"] for r in runs])), bar=1.0)
    for metric, key in (("sign-aware", "count tolerance %"), ("|H|", "count tolerance |H| %")):
        worst = max((r for r in runs if r["metric"] == metric), key=lambda r: abs(r["count_deviation"]), default=None)
        c.at_most(f"count deviation % ({metric}, worst: {label(worst)})",
                  None if worst is None else 100 * abs(worst["count_deviation"]), key)
    worst = min(runs, key=lambda r: r["lengths_in_range"])
    c.at_least(f"% of edges in range (worst: {label(worst)})", 100 * worst["lengths_in_range"], "edges in range %")
    for hessian, key in (("exact", "boundary/interior exact"), ("recovered", "boundary/interior recovered")):
        worst = max((r for r in runs if r["hessian"] == hessian), key=lambda r: r["boundary_over_interior"],
                    default=None)
        c.at_most(f"worst boundary / interior error ({hessian}, worst: {label(worst)})",
                  None if worst is None else worst["boundary_over_interior"], key)
    return c


def label(run: dict | None) -> str:
    return "none" if run is None else f"{run['function']} {run['target']} {run['hessian']} {run['metric']}"


if __name__ == "__main__":
    sys.exit(main())
