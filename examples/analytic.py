#!/usr/bin/env python3
"""Adapt a mesh to an analytic function and compare with uniform meshes of the same size.

For each budget N, the L-infinity error of P1 interpolation of f on an aspect-matched
uniform mesh of about N triangles and on the adapted mesh (15 iterations by default,
Hessian recovered from the nodal values, then polishing) are printed side by side; errors
are sampled on an order-16 barycentric lattice of every triangle. The largest adapted
mesh is written as .vtu (cell data "error": each triangle's maximum error).

Default: the paper's f2 = (x*^2 + 100 y*^2) exp(-5 (x*^2 + y*^2)), x* = x - 3.25,
y* = y - 1.25, on [0, 6.5] x [0, 2.5].

    python examples/analytic.py --elements 500 1000 2000
    python examples/analytic.py --function "tanh(20*(x + y - 1))" --domain 0 1 0 1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.generators import rectangle


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--function", default=F2, help="expression in x and y (default: the paper's f2)")
    ap.add_argument("--domain", type=float, nargs=4, default=list(PAPER_DOMAIN), metavar=("X0", "X1", "Y0", "Y1"))
    ap.add_argument("--elements", type=int, nargs="+", default=[500, 1000, 2000], help="budgets N (triangles)")
    ap.add_argument("--iterations", type=int, default=15, help="adaptation iterations (default 15)")
    ap.add_argument("--hessian", choices=["recovered", "exact"], default="recovered")
    ap.add_argument("--output", default="analytic.vtu", help="the largest adapted mesh (.vtu; default analytic.vtu)")
    args = ap.parse_args(argv)
    try:
        f = Expression(args.function)
        if min(args.elements) < 2 or args.iterations < 1:
            raise ValueError("--elements must be >= 2 and --iterations >= 1")
        rectangle(*args.domain, elements=2)  # validates the domain
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    print(f"f = {args.function} on {args.domain}, {args.hessian} Hessian, {args.iterations} iterations")
    print(f"{'N':>6} | {'uniform tris':>12} | {'uniform L-inf':>13} | {'adapted tris':>12} | "
          f"{'adapted L-inf':>13} | {'ratio':>6} | {'seconds':>7}")
    best = None
    for n in sorted(args.elements):
        uniform = rectangle(*args.domain, elements=n)
        e_uniform, _ = interpolation_error(uniform.points, uniform.triangles, f, order=16)
        t0 = time.perf_counter()
        hessian = f.hessian if args.hessian == "exact" else "recovered"
        res = adapt(f, domain=tuple(args.domain), elements=n, iterations=args.iterations, hessian=hessian)
        seconds = time.perf_counter() - t0
        e_adapted, _ = interpolation_error(res.mesh.points, res.mesh.triangles, f, order=16)
        print(f"{n:>6} | {uniform.n_triangles:>12} | {e_uniform:>13.4e} | {res.mesh.n_triangles:>12} | "
              f"{e_adapted:>13.4e} | {e_adapted / e_uniform:>6.3f} | {seconds:>7.1f}")
        best = res
    best.mesh.write(args.output)
    print(f"wrote {Path(args.output)} ({best.mesh.n_triangles} triangles, cell data 'error')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
