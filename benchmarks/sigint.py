"""Ctrl-C during a long run: SIGINT a 1-million-triangle remesh (and a full adapt) 2 s
into the call, measure how long until control is back in Python and check the mesh left.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=python python benchmarks/sigint.py --output out/sigint

Each run is a child process (this script with --child): it builds its input, prints
READY and calls `remesh` (or `adapt`); the parent sends SIGINT --delay seconds after
READY. The child notes the time (CLOCK_MONOTONIC, shared by both processes) at which the
exception reaches its `except` clause: the latency is that minus the time the signal was
sent. `remesh` raises `Interrupted` (a KeyboardInterrupt) carrying the mesh reached; the
child runs the exact checker on it (`Mesh.check()`), compares its area and boundary with
the input's (area conserved to 1e-12, boundary edges on the rectangle's sides, the four
corners kept) and writes the result. `adapt` has no mesh to give back when the signal
lands in one of its Python phases (then a plain KeyboardInterrupt): the table says which.
(Newer adapt catches the interrupt and returns its last measured iterate with
`interrupted=True`; the table's "sweeps" column then counts adapt iterations.)

remesh input: f2 of the paper on its domain, a uniform start of --start triangles and
the exact-Hessian L-infinity metric for --elements triangles (so every operation is busy
from the first sweep). With --start 1000000 the input itself has 1M triangles: its
validation and the building of the TDS (seconds at that size) are not interruptible
yet, so the signal is seen at the first sweep. Prints a table and writes sigint.json.
The acceptance: latency under 1 s, mesh valid. ("child exit" includes the child's own
checks of the mesh, after control came back.)
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _mesh_report(mesh, domain) -> dict:
    """Validity of an interrupted mesh: exact checker, area, boundary on the sides, corners."""
    import numpy as np
    from anisoadapt import MeshTopologyError

    x0, x1, y0, y1 = domain
    rep = dict(triangles=int(mesh.n_triangles), points=int(mesh.n_points))
    try:
        mesh.check()
        rep["check"] = "ok"
    except MeshTopologyError as e:
        rep["check"] = f"FAILED: {e}"
    area = float(mesh.areas.sum())
    rep["area_error"] = abs(area - (x1 - x0) * (y1 - y0)) / ((x1 - x0) * (y1 - y0))
    p = mesh.points[mesh.boundary_edges]  # (b, 2, 2)
    on_side = (np.all(p[:, :, 0] == x0, axis=1) | np.all(p[:, :, 0] == x1, axis=1)
               | np.all(p[:, :, 1] == y0, axis=1) | np.all(p[:, :, 1] == y1, axis=1))
    rep["boundary_edges_off_the_sides"] = int(np.count_nonzero(~on_side))
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    rep["corners_kept"] = int(sum(np.any((mesh.points[:, 0] == cx) & (mesh.points[:, 1] == cy))
                                  for cx, cy in corners))
    rep["valid"] = (rep["check"] == "ok" and rep["area_error"] <= 1e-12
                    and rep["boundary_edges_off_the_sides"] == 0 and rep["corners_kept"] == 4)
    return rep


def child(args) -> int:
    """One interrupted run; writes its JSON record to args.result."""
    from anisoadapt.adapt import adapt
    from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
    from anisoadapt.generators import rectangle
    from anisoadapt.metric import linf_metric
    from anisoadapt.remesh import Interrupted, remesh

    f = Expression(F2)
    rec = dict(what=args.child, elements=args.elements)
    if args.child == "remesh":
        mesh = rectangle(*PAPER_DOMAIN, elements=args.start)
        metric = linf_metric(mesh, f.hessian(*mesh.points.T), args.elements, sign_aware=False)
        rec["start_triangles"] = mesh.n_triangles

        def call():
            return remesh(mesh, metric)
    else:
        def call():
            return adapt(f, domain=PAPER_DOMAIN, elements=args.elements, hessian=f.hessian)
    print("READY", flush=True)
    t_start = time.monotonic()
    try:
        out = call()
        t = time.monotonic()
        if getattr(out, "interrupted", False):  # adapt catches Ctrl-C and returns its best mesh
            rec.update(outcome="returned, interrupted=True (mesh returned)", t_caught=t,
                       iterations=len(out.history))
        else:
            rec.update(outcome="finished before the signal", t_caught=t)
        mesh_out = out[0] if isinstance(out, tuple) else out.mesh
    except Interrupted as e:
        rec.update(outcome="Interrupted (mesh returned)", t_caught=time.monotonic(),
                   iterations=e.stats["iterations"], interrupted_flag=bool(e.stats["interrupted"]))
        mesh_out = e.mesh
    except KeyboardInterrupt as e:
        rec.update(outcome="KeyboardInterrupt (no mesh)", t_caught=time.monotonic())
        tb = e.__traceback__
        while tb.tb_next is not None:
            tb = tb.tb_next
        rec["where"] = f"{Path(tb.tb_frame.f_code.co_filename).name}:{tb.tb_lineno} {tb.tb_frame.f_code.co_name}"
        mesh_out = None
    rec["t_start"] = t_start
    if mesh_out is not None:
        rec["mesh"] = _mesh_report(mesh_out, PAPER_DOMAIN)
    Path(args.result).write_text(json.dumps(rec))
    return 0


def run_one(what: str, elements: int, start: int, delay: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "result.json"
        cmd = [sys.executable, __file__, "--child", what, "--elements", str(elements), "--start", str(start),
               "--result", str(result)]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        line = proc.stdout.readline()
        if line.strip() != "READY":
            proc.kill()
            raise RuntimeError(f"child did not start: {line!r}")
        t_ready = time.monotonic()
        time.sleep(delay)
        t_signal = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.stdout.read()
        code = proc.wait(timeout=600)
        t_exit = time.monotonic()
        rec = json.loads(result.read_text())
    rec.update(delay=delay, returncode=code, ran_for=t_signal - rec["t_start"],
               latency=rec["t_caught"] - t_signal, exit_after_signal=t_exit - t_signal,
               ready_to_start=rec["t_start"] - t_ready)
    return rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=1_000_000, help="target triangles")
    ap.add_argument("--start", type=int, default=250_000, help="triangles of the uniform start (remesh)")
    ap.add_argument("--delay", type=float, default=2.0, help="seconds between the call and SIGINT")
    ap.add_argument("--repeat", type=int, default=3, help="interrupted remesh runs")
    ap.add_argument("--adapt-delays", type=float, nargs="*", default=[2.0, 6.0, 12.0],
                    help="interrupted adapt runs, one per delay (none: skip adapt)")
    ap.add_argument("--output", default="out/sigint")
    ap.add_argument("--child", choices=["remesh", "adapt"], help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args)
    runs = [run_one("remesh", args.elements, args.start, args.delay) for _ in range(args.repeat)]
    runs += [run_one("adapt", args.elements, args.start, d) for d in args.adapt_delays]
    print("| run | SIGINT after (s) | outcome | sweeps (remesh) / iterations (adapt) done | control back after (s) "
          "| child exit after (s) | triangles | Mesh.check | area error | valid |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        m = r.get("mesh", {})
        where = f" at {r['where']}" if "where" in r else ""
        print(f"| {r['what']} {r['elements']} | {r['ran_for']:.2f} | {r['outcome']}{where} "
              f"| {r.get('iterations', '-')} | {r['latency']:.3f} "
              f"| {r['exit_after_signal']:.2f} | {m.get('triangles', '-')} | {m.get('check', '-')} "
              f"| {m.get('area_error', float('nan')):.1e} | {m.get('valid', '-')} |")
    verdicts = {}
    for what in ("remesh", "adapt"):
        mine = [r for r in runs if r["what"] == what]
        if not mine:
            continue
        interrupted = [r for r in mine if r["outcome"] != "finished before the signal"]
        worst = max((r["latency"] for r in interrupted), default=float("nan"))
        ok = bool(interrupted) and worst < 1.0 and all(r.get("mesh", {}).get("valid", True) for r in mine)
        verdicts[what] = dict(worst_latency=worst, interrupted_runs=len(interrupted), ok=ok)
        print(f"{what}: worst latency {worst:.3f} s over {len(interrupted)} interrupted runs; "
              f"{'OK' if ok else 'NOT OK'} (acceptance: < 1 s, every mesh returned valid)")
    ok = all(v["ok"] for v in verdicts.values())
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sigint.json").write_text(json.dumps(dict(runs=runs, verdicts=verdicts, ok=ok), indent=1))
    print(f"wrote {out / 'sigint.json'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
