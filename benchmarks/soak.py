"""Long soak of the remesher: thousands of random cases from the generators of
tests/test_properties.py (random starting meshes, metric kinds, options; parameters drawn
from numpy with fixed seeds instead of hypothesis), each checked with the same invariants;
failures are collected, not raised.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=python python benchmarks/soak.py --cases 2000 --output out/soak

prints a table per metric kind and per starting shape and writes out/soak/soak.json
(summary, every failure with the parameters that reproduce it, per-case records).
`--replay out/soak/soak.json --index K` reruns failure K with the error raised. (The
hypothesis variant of a long run: ANISOADAPT_HYPOTHESIS_EXAMPLES=2000 pytest
tests/test_properties.py; hypothesis favours small examples, hence this script.)
"""

from __future__ import annotations

import argparse
import collections
import faulthandler
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import numpy as np
import test_properties as props

RUNNERS = {
    "remesh": props.run_remesh_case,
    "split_edges": props.run_split_case,
    "gradate": props.run_gradate_case,
    "polish": props.run_polish_case,
}


def soak(op: str, kind: str, cases: int, records: list, large=False, progress_every: int = 100) -> None:
    """Cases 0..cases-1 of one operation and metric kind; each record keeps its parameters."""
    run = RUNNERS[op]
    t_start = time.perf_counter()
    slot = list(RUNNERS).index(op) * len(props.KINDS) + props.KINDS.index(kind) + 100 * large
    offset = 1_000_003 * slot
    name = op + (" (large)" if large else "")
    for i in range(cases):
        p = props.random_case(offset + i, kinds=(kind,), op=op, large=large)
        t0 = time.perf_counter()
        rec = dict(op=name, kind=kind, shape=p["shape"], seed=offset + i, params=p)
        try:
            rec.update(ok=True, **run(p))
        except Exception as e:
            text = str(e).strip().splitlines()
            rec.update(ok=False, error=type(e).__name__, message=text[0][:300] if text else "")
        rec["seconds"] = time.perf_counter() - t0
        records.append(rec)
        if (i + 1) % progress_every == 0 or i + 1 == cases:
            fails = sum(not r["ok"] for r in records if r["op"] == name and r["kind"] == kind)
            print(f"  {name} {kind}: {i + 1}/{cases} cases, {fails} failures, "
                  f"{time.perf_counter() - t_start:.0f} s", flush=True)


def table(records: list, key: str) -> list[str]:
    rows = collections.defaultdict(list)
    for r in records:
        rows[(r["op"], r[key])].append(r)
    out = [(f"| op | {key} | cases | failures | refused | stalled | at max_iterations | mean s | max s "
           "| max triangles |"), "|---|---|---|---|---|---|---|---|---|---|"]
    for (op, k), rs in sorted(rows.items()):
        secs = [r["seconds"] for r in rs]
        fails = sum(not r["ok"] for r in rs)
        refused = sum(bool(r.get("refused")) for r in rs)
        stalled = sum(bool(r.get("stalled")) for r in rs)
        uncon = sum(r.get("converged") is False and not r.get("stalled") for r in rs)
        tri = max((r.get("triangles", 0) for r in rs), default=0)
        out.append(f"| {op} | {k} | {len(rs)} | {fails} | {refused} | {stalled} | {uncon} | {np.mean(secs):.3f} | "
                   f"{max(secs):.2f} | {tri} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000, help="remesh cases on small meshes")
    ap.add_argument("--large", type=int, default=500,
                    help="remesh cases on large meshes (targets of 1000 to 30000 triangles)")
    ap.add_argument("--other", type=int, default=250, help="cases of each of split_edges, gradate, polish")
    ap.add_argument("--output", default="out/soak")
    ap.add_argument("--replay", help="a soak.json: rerun one of its failures with the error raised")
    ap.add_argument("--index", type=int, default=0, help="which failure to replay")
    args = ap.parse_args(argv)
    if args.replay:
        failure = json.loads(Path(args.replay).read_text())["failures"][args.index]
        print(json.dumps(failure["params"], indent=1))
        RUNNERS[failure["op"].split()[0]](failure["params"])
        print("passed")
        return 0
    faulthandler.enable()
    records: list = []
    t0 = time.perf_counter()
    # the same number of cases of each metric kind
    plan = [("remesh", args.cases, False), ("remesh", args.large, True), ("split_edges", args.other, False),
            ("gradate", args.other, False), ("polish", args.other, False)]
    for op, n, large in plan:
        for i, kind in enumerate(props.KINDS):
            share = n // len(props.KINDS) + (i < n % len(props.KINDS))
            if share > 0:
                soak(op, kind, share, records, large)
    total = time.perf_counter() - t0
    failures = [r for r in records if not r["ok"]]
    messages = collections.Counter(f"{r['op']}: {r['error']}: {r['message'][:90]}" for r in failures)
    lines = [f"# soak: {len(records)} cases, {len(failures)} failures, {total:.0f} s on 1 core", ""]
    lines += table(records, "kind") + [""] + table(records, "shape") + [""]
    if messages:
        lines += ["| failures | count |", "|---|---|"] + [f"| {m} | {c} |" for m, c in messages.most_common()]
    print("\n".join(lines))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    summary = dict(cases=len(records), failures=len(failures), seconds=total,
                   by_op=dict(collections.Counter(r["op"] for r in records)),
                   failure_messages=dict(messages))
    (out / "soak.json").write_text(json.dumps(dict(summary=summary, failures=failures, records=[
        {k: v for k, v in r.items() if k != "params"} for r in records]), indent=1, default=str))
    (out / "soak.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'soak.json'}")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
