#!/usr/bin/env python3
"""Adapt the mesh to a PDE solution computed with scikit-fem: a convection-diffusion
boundary layer, against uniform refinement.

Problem: -eps Laplace(u) + b . grad(u) = 1 on the unit square, u = 0 on the boundary,
b = (1, 0). The solution is close to u = x away from the boundary, with an exponential
outflow layer of width ~eps at x = 1 and parabolic layers of width ~sqrt(eps x) along
y = 0 and y = 1. It is solved with plain (unstabilised) P1 Galerkin, which is only
accurate where the mesh resolves the layers; the adapted meshes do. On the uniform meshes
of the default sizes the mesh Peclet number h |b| / (2 eps) is 2.2 to 1.1 and their
solutions oscillate near the outflow layer, which is most of their error.

For each budget N the adaptive run starts from the uniform mesh of about N triangles and
repeats, `--cycles` times: solve on the current mesh; adapt the mesh to the nodal solution
(`anisoadapt.nodal.NodalFunction`: P1 interpolation of the solution, Hessian recovered
from it) for `--iterations` iterations at N triangles, without the final polishing (it
would fit the mesh to this cycle's solution). The last mesh is solved on once more. The uniform column solves on the uniform mesh of about N triangles.

The error is measured against the exact solution, a Fourier sine series in y whose
modes solve -eps X'' + X' + eps (k pi)^2 X = 4 / (k pi) exactly (odd k), truncated where
the tail is below 1e-6, as the maximum of |u_h - u| over the vertices and the order-4
barycentric lattice of every triangle.

    python examples/boundary_layer.py                 # eps = 1e-2, N = 1000 2000 4000 (~40 s)
    python examples/boundary_layer.py --eps 1e-3 --elements 2000 --cycles 5
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from anisoadapt.adapt import adapt
from anisoadapt.error import lattice
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.nodal import NodalFunction

B = (1.0, 0.0)
TAIL = 1e-6


def exact(x: np.ndarray, y: np.ndarray, eps: float) -> np.ndarray:
    """The exact solution at points (x, y) (1-D arrays), for b = (1, 0).

    u = sum over odd k of X_k(x) sin(k pi y), with X_k = c/mu (1 - a e^(l- x) - b e^(l+ (x-1)))
    solving -eps X'' + X' + mu X = c, X(0) = X(1) = 0, c = 4/(k pi), mu = eps (k pi)^2; every
    exponent is <= 0. |X_k| <= c/mu, so the tail after K is below 1/(eps pi^3 K^2).
    """
    kmax = int(np.ceil(np.sqrt(1.0 / (eps * np.pi**3 * TAIL))))
    k = np.arange(1, kmax + 1, 2, dtype=np.float64)
    c = 4.0 / (k * np.pi)
    mu = eps * (k * np.pi) ** 2
    s = np.sqrt(1.0 + 4.0 * eps * mu)
    lp = (1.0 + s) / (2.0 * eps)
    lm = -2.0 * mu / (1.0 + s)  # (1 - s) / (2 eps) without the cancellation
    beta = -np.expm1(lm) / -np.expm1(lm - lp)
    alpha = 1.0 - beta * np.exp(-lp)
    out = np.empty(len(x))
    chunk = max(1, 2_000_000 // len(k))  # points per block: blocks of ~2M mode values
    for i in range(0, len(x), chunk):
        xs, ys = x[i : i + chunk, None], y[i : i + chunk, None]
        modes = c / mu * (1.0 - alpha * np.exp(lm * xs) - beta * np.exp(lp * (xs - 1.0)))
        out[i : i + chunk] = (modes * np.sin(k * np.pi * ys)).sum(axis=1)
    return out


def solve(mesh: Mesh, eps: float) -> np.ndarray:
    """Nodal P1 Galerkin solution on `mesh` (scikit-fem), u = 0 on the boundary."""
    from skfem import Basis, BilinearForm, ElementTriP1, LinearForm, MeshTri, condense
    from skfem import solve as fem_solve
    from skfem.helpers import dot, grad

    basis = Basis(MeshTri(mesh.points.T.copy(), mesh.triangles.T.copy()), ElementTriP1())

    @BilinearForm
    def a(u, v, _):
        return eps * dot(grad(u), grad(v)) + (B[0] * grad(u)[0] + B[1] * grad(u)[1]) * v

    @LinearForm
    def rhs(v, _):
        return 1.0 * v

    return fem_solve(*condense(a.assemble(basis), rhs.assemble(basis), D=basis.get_dofs()))


def max_error(mesh: Mesh, uh: np.ndarray, eps: float) -> float:
    """max |u_h - u| over the vertices and the order-4 lattice of every triangle."""
    lam = lattice(4)  # (12, 3) barycentric coordinates, vertices excluded
    corners = mesh.points[mesh.triangles]  # (m, 3, 2)
    pts = np.concatenate([mesh.points, np.einsum("sk,mkd->msd", lam, corners).reshape(-1, 2)])
    vals = np.concatenate([uh, np.einsum("sk,mk->ms", lam, uh[mesh.triangles]).ravel()])
    return float(np.abs(vals - exact(pts[:, 0], pts[:, 1], eps)).max())


def adaptive(n: int, eps: float, cycles: int, iterations: int):
    mesh = rectangle(0.0, 1.0, 0.0, 1.0, elements=n)
    history = []
    for _ in range(cycles):
        uh = solve(mesh, eps)
        history.append(max_error(mesh, uh, eps))
        res = adapt(NodalFunction(mesh, uh), mesh=mesh, elements=n, iterations=iterations, polish_options=None)
        mesh = res.mesh
    uh = solve(mesh, eps)
    return mesh, uh, max_error(mesh, uh, eps), history


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--eps", type=float, default=1e-2, help="diffusion coefficient (default 1e-2)")
    ap.add_argument("--elements", type=int, nargs="+", default=[1000, 2000, 4000], help="budgets N (triangles)")
    ap.add_argument("--cycles", type=int, default=4, help="solve-adapt cycles per budget (default 4)")
    ap.add_argument("--iterations", type=int, default=3, help="adaptation iterations per cycle (default 3)")
    ap.add_argument("--output", default="boundary_layer.vtu",
                    help="the largest adapted mesh with the solution as point data (.vtu)")
    args = ap.parse_args(argv)
    if not args.eps > 0 or min(args.elements) < 2 or args.cycles < 1 or args.iterations < 1:
        print("error: need --eps > 0, --elements >= 2, --cycles >= 1, --iterations >= 1", file=sys.stderr)
        return 2

    print(f"-eps Laplace u + b.grad u = 1, u = 0 on the boundary of the unit square, eps = {args.eps:g}, "
          f"b = {B}; P1 Galerkin (scikit-fem)")
    print("L-inf error against the exact (Fourier series) solution")
    print(f"{'N':>6} | {'uniform tris':>12} | {'uniform L-inf':>13} | {'adapted tris':>12} | "
          f"{'adapted L-inf':>13} | {'ratio':>6} | {'seconds':>7} | error per cycle")
    last = None
    for n in sorted(args.elements):
        uniform = rectangle(0.0, 1.0, 0.0, 1.0, elements=n)
        e_uniform = max_error(uniform, solve(uniform, args.eps), args.eps)
        t0 = time.perf_counter()
        mesh, uh, e_adapted, history = adaptive(n, args.eps, args.cycles, args.iterations)
        seconds = time.perf_counter() - t0
        cycles = " ".join(f"{e:.3g}" for e in history + [e_adapted])
        print(f"{n:>6} | {uniform.n_triangles:>12} | {e_uniform:>13.4e} | {mesh.n_triangles:>12} | "
              f"{e_adapted:>13.4e} | {e_adapted / e_uniform:>6.3f} | {seconds:>7.1f} | {cycles}")
        last = mesh.replace(point_data={"u": uh})
    last.write(args.output)
    print(f"wrote {Path(args.output)} ({last.n_triangles} triangles, point data 'u')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
