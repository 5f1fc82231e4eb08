"""Command line: ``anisoadapt adapt --function EXPR --domain X0 X1 Y0 Y1 --elements N ...``."""

from __future__ import annotations

import argparse
import logging
import sys

import numpy as np


def _adapt(args) -> int:
    from anisoadapt.adapt import MetricOptions, adapt
    from anisoadapt.expression import Expression
    from anisoadapt.options import PolishOptions

    f = Expression(args.function)
    x0, x1, y0, y1 = args.domain
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"--domain needs X0 < X1 and Y0 < Y1, got {x0} {x1} {y0} {y1}")
    if args.elements < 2:
        raise ValueError(f"--elements must be >= 2, got {args.elements}")
    if args.iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {args.iterations}")
    res = adapt(
        f,
        domain=(x0, x1, y0, y1),
        elements=args.elements,
        iterations=args.iterations,
        hessian=f.hessian if args.hessian == "exact" else "recovered",
        metric_options=MetricOptions(
            h_min=args.h_min, h_max=args.h_max, max_aspect=args.max_aspect, gradation=args.gradation
        ),
        polish_options=None if args.no_polish else PolishOptions(),
    )
    if args.output:
        res.mesh.write(args.output)
    print(
        f"{res.mesh.n_triangles} triangles, {res.mesh.n_points} vertices, "
        f"L-inf error {res.error:.4g}" + (f", written to {args.output}" if args.output else "")
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="anisoadapt",
        description="Anisotropic mesh adaptation for L-infinity optimal P1 interpolation.",
    )
    ap.add_argument("-v", "--verbose", action="store_true", help="log each iteration")
    sub = ap.add_subparsers(dest="command", required=True)
    a = sub.add_parser(
        "adapt",
        help="adapt a mesh of a rectangle to a function given as an expression",
        description="Adapt a mesh of a rectangle to f(x, y) given as an expression in x and y.",
    )
    a.add_argument("--function", required=True, help='expression in x, y, e.g. "y*cos(x)+sin(y)+1"')
    a.add_argument("--domain", nargs=4, type=float, required=True, metavar=("X0", "X1", "Y0", "Y1"))
    a.add_argument("--elements", type=int, default=1000, help="target number of triangles (default 1000)")
    a.add_argument("--iterations", type=int, default=15, help="adaptation iterations (default 15)")
    a.add_argument(
        "--hessian", choices=["recovered", "exact"], default="recovered",
        help="recovered from nodal values, or exact (symbolic differentiation)",
    )
    a.add_argument("--h-min", type=float, default=None, help="smallest edge size asked for")
    a.add_argument("--h-max", type=float, default=None, help="largest edge size asked for")
    a.add_argument("--max-aspect", type=float, default=1.0e3, help="largest anisotropy ratio")
    a.add_argument("--gradation", type=float, default=1.6, help="metric gradation (> 1)")
    a.add_argument("--no-polish", action="store_true", help="skip the measured-error polishing")
    a.add_argument("--output", "-o", help="mesh file to write (any meshio format, e.g. mesh.vtu)")
    a.set_defaults(run=_adapt)
    return ap


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    try:
        with np.errstate(all="ignore"):
            return args.run(args)
    except (ValueError, OSError, RuntimeError) as exc:  # RuntimeError: MeshTopologyError
        message = " ".join(str(exc).split())
        print(f"anisoadapt {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
