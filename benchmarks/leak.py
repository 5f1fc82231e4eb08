"""Memory across repeated remesh calls: resident memory (VmRSS of /proc/self/status) of
the last 10 of 100 calls must be that of the first 10, up to allocator noise.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=python python benchmarks/leak.py --output out/leak

Each call remeshes the same 5k-triangle mesh of the paper's domain to the anisotropic
L-infinity metric of f1 for 20k triangles (all four operations busy), so a per-call leak of
the core (TDS, vectors, numpy results not released) shows as growth. Prints the RSS
table and the verdict, writes leak.json.

With `--lsan LIBS` (what `make sanitize` runs, with PYTHONPATH on the sanitizer build)
the loop runs twice more in child processes under LeakSanitizer (LD_PRELOAD=LIBS,
PYTHONMALLOC=malloc), for 10 and for --calls calls: python's and numpy's own leaks at
exit are the same in both, so the verdict is no growth between them and no leak record
whose stack passes through the core; writes leak-lsan.json.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np


def rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def lsan_report(stderr: str) -> tuple[int, list[str]]:
    """Bytes leaked (LeakSanitizer's SUMMARY line) and the leak records whose stack passes
    through the core (_core*.so or the cpp/ sources)."""
    m = re.search(r"SUMMARY: AddressSanitizer: (\d+) byte\(s\) leaked", stderr)
    blocks = re.split(r"\n\s*\n", stderr)
    # (not any pybind11 frame: other pybind11 modules, e.g. scipy.spatial's, which the
    # geometry layer imports, leave records of their own at exit; ours name our .so)
    ours = re.compile(r"anisoadapt/_core|anisoadapt::|/cpp/(src|bindings|include)/")
    core = [b.strip() for b in blocks if "leak of" in b and ours.search(b)]
    return (int(m.group(1)) if m else 0), core


def lsan(preload: str, calls: int, reference: int, elements: int, output: Path) -> int:
    """Run this script under LeakSanitizer for `reference` and for `calls` remesh calls
    (children with `preload` in LD_PRELOAD, PYTHONMALLOC=malloc): python's own leaks at
    exit are the same in both, so any growth, or any leak from the core, is the core's."""
    env = {**os.environ, "LD_PRELOAD": preload, "PYTHONMALLOC": "malloc",
           "ASAN_OPTIONS": "detect_leaks=1:halt_on_error=1:malloc_context_size=40:fast_unwind_on_malloc=0",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    result = {}
    for n in (reference, calls):
        # LeakSanitizer's own tracer sometimes dies ("Tracer caught signal 11 ... has
        # encountered a fatal error": seen once in CI, not reproduced): no verdict, so the
        # run is made again, at most twice, and the failures are counted in the report
        tracer_failures = 0
        while True:
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                cmd = [sys.executable, __file__, "--calls", str(n), "--reference", str(max(1, n // 10)),
                       "--elements", str(elements), "--output", tmp]
                run = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
                seconds = time.perf_counter() - t0
            if "LeakSanitizer has encountered a fatal error" not in run.stderr or tracer_failures == 2:
                break
            tracer_failures += 1
            print(f"{n} remesh calls: LeakSanitizer's tracer failed (no verdict); running again")
        leaked, core = lsan_report(run.stderr)
        other = [line for line in run.stderr.splitlines()
                 if "runtime error" in line or "ERROR: AddressSanitizer" in line]
        core_file = re.search(r"^core: (.*)$", run.stdout, re.MULTILINE)
        result[n] = dict(returncode=run.returncode, leaked_bytes=leaked, core_leaks=core, other_reports=other,
                         seconds=seconds, core=core_file.group(1) if core_file else None,
                         finished="wrote " in run.stdout, tracer_failures=tracer_failures)
        print(f"{n} remesh calls under ASan: exit {run.returncode}, {leaked} bytes leaked at exit, "
              f"{len(core)} leak records from the core, {len(other)} other reports, {seconds:.0f} s "
              f"(core {result[n]['core']})")
        for block in core[:3] + other[:3]:
            print(block)
        if run.returncode not in (0, 1) or (run.returncode == 1 and not leaked):  # 1: leaks found
            print(run.stdout[-2000:], run.stderr[-5000:])
    # the set-up can see a leak: 1234567 bytes malloc'ed through ctypes and dropped
    probe = subprocess.run([sys.executable, "-c", "import ctypes; ctypes.CDLL(None).malloc(1234567)"],
                           env=env, capture_output=True, text=True, check=False)
    seen = "1234567 byte(s) in 1 object(s)" in probe.stderr
    print(f"self-test: a dropped 1234567-byte malloc is {'reported' if seen else 'NOT reported'} by LeakSanitizer")
    a, b = result[reference], result[calls]
    growth = b["leaked_bytes"] - a["leaked_bytes"]
    clean = not any(r["core_leaks"] or r["other_reports"] for r in result.values())
    exits = all(r["finished"] and (r["returncode"] == 0 or (r["returncode"] == 1 and r["leaked_bytes"]))
                for r in result.values())
    # the core that ran is the sanitized one (it needs libasan)
    sanitized = all(r["core"] and b"libasan" in Path(r["core"]).read_bytes() for r in result.values())
    ok = clean and exits and sanitized and seen and abs(growth) <= 64 * 1024
    print(f"leaked at exit after {reference} calls: {a['leaked_bytes']} bytes, after {calls}: "
          f"{b['leaked_bytes']} bytes ({growth:+d}); "
          f"{'OK, no leak from the core' if ok else 'LEAK OR SANITIZER REPORT'}")
    output.mkdir(parents=True, exist_ok=True)
    report = dict(runs=result, growth_bytes=growth, sanitized_core=sanitized, self_test_leak_seen=seen, ok=ok)
    (output / "leak-lsan.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {output / 'leak-lsan.json'}")
    return 0 if ok else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=100)
    ap.add_argument("--lsan", metavar="PRELOAD",
                    help="run under LeakSanitizer instead, preloading these libraries (libasan:libubsan)")
    ap.add_argument("--elements", type=int, default=20000)
    ap.add_argument("--reference", type=int, default=10,
                    help="the call whose RSS is the baseline (and the width of the peak windows)")
    ap.add_argument("--tolerance", type=float, default=1.0,
                    help="allowed growth in MiB (allocator noise; ~11 KiB per call over 90 calls)")
    ap.add_argument("--output", default="out/leak")
    args = ap.parse_args(argv)
    if not 1 <= args.reference <= args.calls // 2:
        ap.error("need 1 <= --reference <= --calls / 2")
    if args.lsan:
        return lsan(args.lsan, args.calls, args.reference, args.elements, Path(args.output))
    sanitized = "LD_PRELOAD" in os.environ
    # imported here: with --lsan this process must not load a sanitized core itself
    from anisoadapt import _core
    from anisoadapt.expression import F1, PAPER_DOMAIN, Expression
    from anisoadapt.generators import rectangle
    from anisoadapt.metric import linf_metric
    from anisoadapt.remesh import remesh

    print(f"core: {os.path.realpath(_core.__file__)}")
    f = Expression(F1)
    mesh = rectangle(*PAPER_DOMAIN, elements=args.elements // 4)
    metric = linf_metric(mesh, f.hessian(*mesh.points.T), args.elements, sign_aware=False)
    rss, seconds = [rss_kib()], []
    out = None
    for _ in range(args.calls):
        t0 = time.perf_counter()
        out, _ = remesh(mesh, metric)
        seconds.append(time.perf_counter() - t0)
        del out
        gc.collect()
        rss.append(rss_kib())
    out, _ = remesh(mesh, metric)
    base, last = rss[args.reference], rss[-1]
    # RSS after a call swings with what malloc keeps of the freed blocks (at 200k
    # triangles it jumps between levels up to 15 MiB apart), so the verdict is on floors
    # and peaks, which a leak lifts call after call: those of the second half of the calls
    # against those of the first (after call 0), and the trend (least-squares slope) of the
    # floors of windows of `reference` calls, not single samples.
    k = args.reference
    half = args.calls // 2
    peak_growth = max(rss[half + 1 :]) - max(rss[1 : half + 1])
    floor_growth = min(rss[half + 1 :]) - min(rss[1 : half + 1])
    starts = np.arange(1, args.calls - k + 2, k)
    floors = [min(rss[i : i + k]) for i in starts]
    slope = float(np.polyfit(starts, floors, 1)[0]) if len(starts) > 1 else 0.0  # KiB per call
    trend = slope * (args.calls - k)
    tol = args.tolerance * 1024
    ok = peak_growth <= tol and floor_growth <= tol and trend <= tol
    print(f"remesh of {mesh.n_triangles} triangles -> {out.n_triangles}, {args.calls} calls, "
          f"{np.median(seconds):.2f} s per call (median)")
    print("| after call | VmRSS (MiB) |\n|---|---|")
    for call in sorted({0, 1, args.reference, args.calls // 2, args.calls}):
        print(f"| {call} | {rss[call] / 1024:.1f} |")
    print(f"call {k} -> call {args.calls}: {(last - base) / 1024:+.2f} MiB; calls {half + 1}-{args.calls} "
          f"against 1-{half}: peak {peak_growth / 1024:+.2f} MiB, floor {floor_growth / 1024:+.2f} MiB; "
          f"trend of the floors of {k} calls {slope:+.2f} KiB per call ({trend / 1024:+.2f} MiB over "
          f"{args.calls - k} calls); allowed {args.tolerance:g} MiB: "
          f"{'OK, no growth' if ok else 'GROWS'}"
          + (" (not judged under ASan: its quarantine holds freed memory)" if sanitized else ""))
    report = dict(core=os.path.realpath(_core.__file__), calls=args.calls, reference=args.reference,
                  triangles_in=mesh.n_triangles,
                  triangles_out=out.n_triangles, median_seconds=float(np.median(seconds)),
                  rss_kib=rss, growth_kib=last - base, peak_growth_kib=peak_growth,
                  floor_growth_kib=floor_growth, floor_slope_kib_per_call=slope,
                  tolerance_mib=args.tolerance, ok=bool(ok), sanitizer=sanitized)
    path = Path(args.output)
    path.mkdir(parents=True, exist_ok=True)
    (path / "leak.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {path / 'leak.json'}")
    return 0 if ok or sanitized else 1


if __name__ == "__main__":
    sys.exit(main())
