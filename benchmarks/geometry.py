#!/usr/bin/env python3
"""Real domains (issue 16): curved boundaries kept, labels carried, accuracy and cost.

Domains: the unit disc and the plate [-2, 2] x [-1, 1] with a circular hole of radius 0.5,
each built from curves (`Domain.disc`, `Domain.from_curves`) and from a .geo file through
gmsh (`Domain.from_gmsh`, tests/data/); and the 64-gon mesh of the unit disc with no CAD
(`Domain.from_mesh`). For each, `adapt` (exact Hessian, default options) at N = 2000 and
8000 is measured by `Domain.fit` (distance of the boundary vertices to their curves,
relative to the circle's radius; Hausdorff distance of the boundary chords to the curves;
area against the true area and what the Hausdorff bound allows) and by the figure of merit
r = L-inf N / (2 I / (3 sqrt 3)) with I integrated over the true domain (a fine mesh of
it), L-inf sampled on the order-20 lattice (beside it, r before polishing and, for the
disc, r of the same function on its bounding square), and the boundary triangles' worst
error over the interior ones'; for the 64-gon, the boundary vertices' distance to the
true unit circle. Labels: every boundary edge's label is its curve's, every triangle's
its subdomain's, also after writing and reading .msh and .mesh. Cost: one remesh call at
1M triangles on the plate against the rectangle, per triangle.

Start independence, on the disc and the plate (curves) at N = 2000 and 8000: `adapt` from
(a) its default start, (b) a coarser start ``mesh_domain(D, elements=N // 4)`` and (c) a
jittered start (`jittered`: mesh_domain(D, elements=N) with its interior vertices moved by
`JITTER` of their mean edge length in random directions, seed `JITTER_SEED`, a move that
would invert a triangle rejected, boundary vertices kept), each with ``elements=N``: r and
r before polishing per start and the spread of each (worst / best - 1), both checked
against 5% (issue 15's bar on the square).

Prints the tables and the checks of the issue's bars, writes ``geometry.json``; exit
status 1 when a check fails. ``--quick`` runs N = 2000 only and 100k for the cost rows;
``--only adapt|cost|starts`` runs one part (the others' checks are then not run).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from anisoadapt.adapt import adapt
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain
from anisoadapt.error import figure_of_merit, interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.generators import rectangle
from anisoadapt.io import read_mesh, write_mesh
from anisoadapt.meshing import mesh_domain
from anisoadapt.metric import linf_metric
from anisoadapt.remesh import remesh
from checks import Checks

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
ORDER = 20
SMOOTH = "sin(2*x + y) + 0.5*(x**2 + 2*y**2)"  # on the disc
LAYER = "exp(-(sqrt(x**2 + y**2) - 0.5) / 0.05) + 0.1*x"  # boundary layer on the plate's hole
POLYGON_SIDES = 64
STARTS_CASES = ("disc (curves)", "plate (curves)")
JITTER = 0.3  # of a vertex's mean edge length
JITTER_SEED = 16
STARTS_SPREAD = 0.05  # worst r / best r - 1 (issue 15's bar on the square)


def plate() -> Domain:
    c = [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
    sides = [Line(c[i], c[(i + 1) % 4]) for i in range(4)]
    return Domain.from_curves([sides, [Arc.circle((0.0, 0.0), 0.5)]], labels=[1, 1, 1, 1, 2])


def polygon_disc_mesh(sides: int = POLYGON_SIDES):
    """A mesh of the unit disc whose boundary is the regular `sides`-gon (its vertices on
    the circle, its chords inside), with no boundary vertex but the polygon's."""
    a = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    return mesh_domain(Domain.polygon(np.column_stack([np.cos(a), np.sin(a)])), elements=4 * sides)


def cases(quick: bool) -> dict:
    """name -> (domain, f, the radius and centre of the circle every vertex on the curved
    part of the boundary must lie on (the true geometry, for the 64-gon's smooth curve))."""
    out = {
        "disc (curves)": (Domain.disc(), SMOOTH),
        "plate (curves)": (plate(), LAYER),
    }
    try:
        import gmsh  # noqa: F401 - optional: the .geo rows need it
        out["plate (.geo)"] = (Domain.from_gmsh(DATA / "plate_hole.geo"), LAYER)
    except ImportError:
        pass
    out["disc (64-gon mesh)"] = (Domain.from_mesh(polygon_disc_mesh()), SMOOTH)
    return out


def hessian_integral(domain: Domain, f: Expression, elements: int = 400_000) -> float:
    """I = integral of sqrt|det H| over the true domain: the midpoint rule on a fine mesh."""
    mesh = mesh_domain(domain, elements=elements)
    c = mesh.points[mesh.triangles].mean(axis=1)
    h = f.hessian(c[:, 0], c[:, 1])
    return float(np.sum(np.abs(mesh.areas) * np.sqrt(np.abs(np.linalg.det(h)))))


def labels_ok(mesh, domain: Domain) -> dict:
    """Every boundary edge carries its curve's label, every triangle its subdomain's; the
    same after a .msh and a .mesh round trip."""
    def check(m) -> bool:
        ec = domain.assign_curves(m)
        want = domain.curve_labels[ec[:, 2]]
        lookup = {tuple(sorted(e)): lab for e, lab in zip(m.labelled_edges.tolist(), m.edge_labels.tolist())}
        got = np.array([lookup.get(tuple(sorted(e)), -1) for e in ec[:, :2].tolist()])
        c = m.points[m.triangles].mean(axis=1)
        return bool(np.array_equal(got, want) and np.array_equal(m.cell_labels, domain.subdomain_of(c)))
    out = {"adapted": check(mesh)}
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".msh", ".mesh"):
            path = Path(tmp) / f"out{suffix}"
            write_mesh(mesh, path)
            out[suffix] = check(read_mesh(path))
    return out


def circle_distance(mesh, radius: float = 1.0) -> float:
    """Largest | |p| - radius | over the boundary vertices (the unit disc's true circle)."""
    v = np.unique(mesh.boundary_edges)
    return float(np.abs(np.hypot(*mesh.points[v].T) - radius).max())


def square_r(text: str, n: int) -> float:
    """r of the same function on the disc's bounding square [-1, 1]^2 (the rectangle path),
    for comparison."""
    f = Expression(text)
    res = adapt(f, domain=(-1.0, 1.0, -1.0, 1.0), elements=n, hessian=f.hessian)
    I = hessian_integral(Domain.rectangle(-1.0, 1.0, -1.0, 1.0), f)
    err, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=ORDER)
    return float(figure_of_merit(err, res.mesh.n_triangles, I))


def run_case(name: str, domain: Domain, text: str, n: int, I: float) -> dict:
    f = Expression(text)
    t0 = time.perf_counter()
    res = adapt(f, domain=domain, elements=n, hessian=f.hessian)
    seconds = time.perf_counter() - t0
    mesh = res.mesh
    fit = domain.fit(mesh)
    err, tri_err = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
    pre = res.unpolished
    pre_err, _ = interpolation_error(pre.points, pre.triangles, f, order=ORDER)
    bt = mesh.boundary_triangles
    try:
        mesh.check()
        valid = True
    except Exception:  # noqa: BLE001 - reported as invalid
        valid = False
    return {
        "case": name, "target": n, "triangles": mesh.n_triangles, "count_deviation": mesh.n_triangles / n - 1,
        "valid": valid, "on_curve": fit["on_curve"], "hausdorff": fit["hausdorff"],
        "hausdorff_bound": fit["hausdorff_bound"], "area_error": fit["area_error"],
        "area_allowance": fit["area_allowance"], "corners": fit["corners"],
        "error": err, "r": figure_of_merit(err, mesh.n_triangles, I),
        "r_before_polish": figure_of_merit(pre_err, pre.n_triangles, I),
        "boundary_over_interior": float(tri_err[bt].max() / tri_err[~bt].max()),
        "labels": labels_ok(mesh, domain), "seconds": seconds,
        "circle_distance": circle_distance(mesh) if "disc" in name else float("nan"),
        "r_square": square_r(text, n) if "disc" in name else float("nan"),
    }


def jittered(mesh, fraction: float = JITTER, seed: int = JITTER_SEED):
    """`mesh` with each interior vertex moved by `fraction` of its mean edge length in a
    random direction (one vertex after the other, in index order; a move that would leave
    one of its triangles with area <= 0 is rejected), boundary and interface vertices
    kept. Returns (mesh, fraction of the interior vertices moved)."""
    rng = np.random.default_rng(seed)
    p, t, n = mesh.points.copy(), mesh.triangles, mesh.n_points
    e = mesh.edges
    length = np.linalg.norm(p[e[:, 1]] - p[e[:, 0]], axis=1)
    local = np.bincount(e.ravel(), np.repeat(length, 2), n) / np.maximum(np.bincount(e.ravel(), minlength=n), 1)
    fixed = np.zeros(n, dtype=bool)
    fixed[mesh.boundary_edges.ravel()] = True
    if len(mesh.interface_edges):
        fixed[mesh.interface_edges.ravel()] = True
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    step = fraction * local[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    order = np.argsort(t.ravel(), kind="stable")  # the star of each vertex: its triangles
    first = np.searchsorted(t.ravel()[order], np.arange(n + 1))
    moved = 0
    for v in np.flatnonzero(~fixed):
        star = t[order[first[v]:first[v + 1]] // 3]
        old = p[v].copy()
        p[v] = old + step[v]
        a, b, c = p[star[:, 0]], p[star[:, 1]], p[star[:, 2]]
        area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        if np.all(area > 0.0):
            moved += 1
        else:
            p[v] = old
    return mesh.replace(points=p), moved / max(int((~fixed).sum()), 1)


def is_valid(mesh) -> bool:
    try:
        mesh.check()
        return True
    except Exception:  # noqa: BLE001 - reported as invalid
        return False


def start_rows(name: str, domain: Domain, text: str, n: int, I: float) -> list[dict]:
    """adapt from the three starts (see the module's docstring) at N = n: one row a start."""
    f = Expression(text)
    jitter, moved = jittered(mesh_domain(domain, elements=n))
    starts = {"default": None, "coarse N/4": mesh_domain(domain, elements=n // 4), "jittered": jitter}
    rows = []
    for label, start in starts.items():
        t0 = time.perf_counter()
        if start is None:
            res = adapt(f, domain=domain, elements=n, hessian=f.hessian)
        else:
            res = adapt(f, mesh=start, domain=domain, elements=n, hessian=f.hessian)
        seconds = time.perf_counter() - t0
        mesh, pre = res.mesh, res.unpolished
        err, _ = interpolation_error(mesh.points, mesh.triangles, f, order=ORDER)
        pre_err, _ = interpolation_error(pre.points, pre.triangles, f, order=ORDER)
        rows.append({
            "case": name, "target": n, "start": label,
            "start_triangles": start.n_triangles if start is not None else "adapt's",
            "start_valid": is_valid(start) if start is not None else True,
            "moved": moved if label == "jittered" else float("nan"),
            "triangles": mesh.n_triangles, "valid": is_valid(mesh) and is_valid(pre),
            "on_curve": max(domain.fit(mesh)["on_curve"], domain.fit(pre)["on_curve"]),
            "r": figure_of_merit(err, mesh.n_triangles, I),
            "r_before_polish": figure_of_merit(pre_err, pre.n_triangles, I), "seconds": seconds,
        })
        print(f"  starts {name} N={n} {label}: r {rows[-1]['r']:.3f} "
              f"(before polish {rows[-1]['r_before_polish']:.3f}), {seconds:.1f} s", flush=True)
    return rows


def spreads(rows: list[dict]) -> list[dict]:
    """Per case and N: worst / best - 1 of r and of r before polishing over the starts."""
    out = []
    for key in dict.fromkeys((r["case"], r["target"]) for r in rows):
        group = [r for r in rows if (r["case"], r["target"]) == key]
        r, pre = [g["r"] for g in group], [g["r_before_polish"] for g in group]
        out.append({"case": key[0], "target": key[1], "best_r": min(r), "worst_r": max(r),
                    "spread": max(r) / min(r) - 1.0, "spread_before_polish": max(pre) / min(pre) - 1.0})
    return out


def cost_rows(n: int) -> list[dict]:
    """One remesh call to about n triangles (a uniform isotropic metric) from a start of
    n / 16 triangles on the plate and on the rectangle [-2, 2] x [-1, 1]."""
    rows = []
    for name, start in (("rectangle", rectangle(-2.0, 2.0, -1.0, 1.0, elements=n // 16)),
                        ("plate", mesh_domain(plate(), elements=n // 16))):
        area = float(np.abs(start.areas).sum())
        h = np.sqrt(4.0 * area / (np.sqrt(3.0) * n))
        metric = np.broadcast_to(np.array([1.0 / h**2, 0.0, 1.0 / h**2]), (start.n_points, 3)).copy()
        domain = plate() if name == "plate" else Domain.rectangle(-2.0, 2.0, -1.0, 1.0)
        t0 = time.perf_counter()
        out, _ = remesh(start, metric, domain=domain)
        seconds = time.perf_counter() - t0
        rows.append({"domain": name, "target": n, "triangles": out.n_triangles, "seconds": seconds,
                     "us_per_triangle": 1e6 * seconds / out.n_triangles})
    return rows


def print_table(rows, columns) -> None:
    print("  ".join(f"{c:>14}" for c in columns))
    for r in rows:
        cells = []
        for c in columns:
            v = r[c]
            cells.append(f"{v:>14.4g}" if isinstance(v, float) else f"{str(v):>14}")
        print("  ".join(cells))


def check(rows: list, cost: list, starts: list | None = None, parts=("adapt", "cost", "starts")) -> Checks:
    ch = Checks()
    for part in ("adapt", "cost", "starts"):
        if part not in parts:
            ch.not_run(f"{part} checks", f"--only {', '.join(parts)}")
    for r in rows:
        tag = f"{r['case']} N={r['target']}"
        ch.at_least(f"{tag}: valid", float(r["valid"]), bar=1.0)
        ch.at_most(f"{tag}: boundary vertices on their curves (relative)", r["on_curve"], bar=1e-12)
        if "64-gon" in r["case"]:  # on the smooth curve through the polygon: within 1e-4 of the circle
            ch.at_most(f"{tag}: boundary vertices' distance to the unit circle", r["circle_distance"], bar=1e-4)
        ch.at_most(f"{tag}: Hausdorff / bound", r["hausdorff"] / r["hausdorff_bound"], bar=1.0)
        ch.at_most(f"{tag}: area error / allowance", r["area_error"] / r["area_allowance"], bar=1.0)
        ch.at_most(f"{tag}: |count - N| / N", abs(r["count_deviation"]), bar=0.03)
        ch.at_most(f"{tag}: r", r["r"], bar=1.0)
        ch.at_most(f"{tag}: boundary / interior worst error", r["boundary_over_interior"], bar=1.1)
        ch.at_least(f"{tag}: labels kept (adapt, .msh, .mesh)", float(all(r["labels"].values())), bar=1.0)
    if cost:
        rect = next(c for c in cost if c["domain"] == "rectangle")
        plat = next(c for c in cost if c["domain"] == "plate")
        ch.at_most(f"remesh cost per triangle, plate / rectangle at {rect['target']}",
                   plat["us_per_triangle"] / rect["us_per_triangle"], bar=1.3)
    for r in starts or ():
        tag = f"start {r['start']}, {r['case']} N={r['target']}"
        if r["start"] == "jittered":
            ch.at_least(f"{tag}: the start valid", float(r["start_valid"]), bar=1.0)
        ch.at_least(f"{tag}: valid (polished and before)", float(r["valid"]), bar=1.0)
        ch.at_most(f"{tag}: boundary vertices on their curves (relative)", r["on_curve"], bar=1e-12)
    for s in spreads(starts or []):
        tag = f"starts {s['case']} N={s['target']}"
        ch.at_most(f"{tag}: r spread (worst / best - 1)", s["spread"], bar=STARTS_SPREAD)
        ch.at_most(f"{tag}: r before polish spread", s["spread_before_polish"], bar=STARTS_SPREAD)
    return ch


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--output", type=Path, default=Path("out/geometry"), help="folder for geometry.json")
    ap.add_argument("--quick", action="store_true", help="N = 2000 only; cost rows at 100k")
    ap.add_argument("--cost", type=int, default=None, help="triangles of the cost rows (default 1M)")
    ap.add_argument("--only", action="append", choices=("adapt", "cost", "starts"),
                    help="run this part only (repeatable; default all)")
    args = ap.parse_args(argv)
    parts = tuple(args.only or ("adapt", "cost", "starts"))
    targets = (2000,) if args.quick else (2000, 8000)
    rows, cost, starts, integrals = [], [], [], {}
    all_cases = cases(args.quick)
    if "adapt" in parts:
        for name, (domain, text) in all_cases.items():
            I = integrals[name] = hessian_integral(domain, Expression(text))
            for n in targets:
                rows.append(run_case(name, domain, text, n, I))
                print(f"{name} N={n}: r {rows[-1]['r']:.3f}, {rows[-1]['seconds']:.1f} s", flush=True)
        print("\n== adapt on curved domains")
        print_table(rows, ["case", "target", "triangles", "on_curve", "hausdorff", "hausdorff_bound", "area_error",
                           "r", "r_before_polish", "r_square", "boundary_over_interior", "corners",
                           "circle_distance"])
    if "cost" in parts:
        cost = cost_rows(args.cost or (100_000 if args.quick else 1_000_000))
        print("\n== one remesh call: cost per triangle")
        print_table(cost, ["domain", "target", "triangles", "seconds", "us_per_triangle"])
    if "starts" in parts:
        for name in STARTS_CASES:
            domain, text = all_cases[name]
            I = integrals.get(name) or hessian_integral(domain, Expression(text))
            for n in targets:
                starts += start_rows(name, domain, text, n, I)
        print("\n== start independence: adapt from three starts")
        print_table(starts, ["case", "target", "start", "start_triangles", "moved", "triangles", "on_curve",
                             "r", "r_before_polish"])
        print_table(spreads(starts), ["case", "target", "best_r", "worst_r", "spread", "spread_before_polish"])
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "geometry.json").write_text(json.dumps(
        {"parts": parts, "adapt": rows, "cost": cost, "starts": starts, "starts_spread": spreads(starts)},
        indent=1, default=str))
    return check(rows, cost, starts, parts).report()


if __name__ == "__main__":
    sys.exit(main())
