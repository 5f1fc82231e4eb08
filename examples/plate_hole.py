#!/usr/bin/env python3
"""Adapt the mesh to a PDE solution computed with scikit-fem on a curved domain whose
boundary conditions come from the mesh's labels: a plate with a hole, a boundary layer
on the hole, against uniform refinement.

Problem: -Laplace(u) = f on the plate [-2, 2] x [-1, 1] minus the disc of radius 1/2 at
the origin, with the manufactured solution

    u = exp(-(r - 1/2) / eps) + x (1 + y) / 4,    r = |(x, y)|,

a layer of width ~eps around the hole on a harmonic background, so f = -Laplace(u) =
exp(-(r - 1/2) / eps) (1 / (eps r) - 1 / eps^2). The domain is a `Domain` of five
labelled curves (`Domain.from_curves`: four Lines and `Arc.circle`), and the labels pick
the boundary conditions: u = u_exact (Dirichlet) on the hole (label HOLE) and on the left
and right sides (LEFT, RIGHT), du/dn = grad(u_exact) . n (Neumann) on the top and bottom
(TOP, BOTTOM). Each scikit-fem boundary facet gets the label of the mesh's labelled edge
with the same two vertices, and the facets of each label become a named boundary of the
skfem mesh. P1 Galerkin.

For each budget N the adaptive run starts from `mesh_domain(domain, N)` (about N
near-equilateral triangles, the hole's vertices on the circle) and repeats, `--cycles`
times: solve on the current mesh; adapt the mesh to the nodal solution
(`anisoadapt.nodal.NodalFunction`) for `--iterations` iterations at N triangles, on the
`Domain` (the boundary vertices stay on its curves, the result keeps the labels), without
the final polishing (it would fit the mesh to this cycle's solution). The last mesh is
solved on once more. The uniform column solves on `mesh_domain(domain, N)`.

The meshes' edges on the hole are chords of the circle, so a new mesh covers slivers
between its chords and the circle that the previous one does not: the nodal function of a
mesh on a Domain takes there the value at the nearest point of the previous mesh (its
default snapping tolerance covers the chords' distance to the curves, `NodalFunction`).

The error against the exact solution is the maximum of |u_h - u| over the vertices and
the order-4 barycentric lattice of every triangle (L-inf), and the L2 norm of u_h - u by
scikit-fem's quadrature (order 6) over the triangles (L2); in the slivers between the
hole's chords and the circle u is its formula continued into the disc.

    python examples/plate_hole.py                    # eps = 0.02, N = 1000 2000 4000 (~20 s)
    python examples/plate_hole.py --eps 0.005 --elements 4000 --cycles 5
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from anisoadapt.adapt import adapt
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain
from anisoadapt.error import lattice
from anisoadapt.mesh import Mesh
from anisoadapt.meshing import mesh_domain
from anisoadapt.nodal import NodalFunction

#: Curve labels (the boundary-condition tags).
BOTTOM, RIGHT, TOP, LEFT, HOLE = 1, 2, 3, 4, 5
RADIUS = 0.5
DIRICHLET = {"hole": HOLE, "left": LEFT, "right": RIGHT}
NEUMANN = {"top": TOP, "bottom": BOTTOM}


def plate_with_hole() -> Domain:
    """[-2, 2] x [-1, 1] minus the disc of radius RADIUS at the origin; sides labelled
    BOTTOM, RIGHT, TOP, LEFT, the hole HOLE."""
    a, b, c, d = (-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)
    return Domain.from_curves([[Line(a, b), Line(b, c), Line(c, d), Line(d, a)], [Arc.circle((0.0, 0.0), RADIUS)]],
                              labels=[BOTTOM, RIGHT, TOP, LEFT, HOLE], subdomain_label=1)


def exact(x, y, eps: float):
    """u at points (x, y) (arrays of any shape)."""
    return np.exp(-(np.hypot(x, y) - RADIUS) / eps) + 0.25 * x * (1.0 + y)


def exact_gradient(x, y, eps: float):
    """(du/dx, du/dy) at points (x, y)."""
    r = np.hypot(x, y)
    layer = -np.exp(-(r - RADIUS) / eps) / (eps * r)  # g'(r) / r
    return layer * x + 0.25 * (1.0 + y), layer * y + 0.25 * x


def source(x, y, eps: float):
    """f = -Laplace(u) = -(g'' + g' / r) for g = exp(-(r - RADIUS) / eps) (the rest is harmonic)."""
    r = np.hypot(x, y)
    return np.exp(-(r - RADIUS) / eps) * (1.0 / (eps * r) - 1.0 / eps**2)


def skfem_mesh(mesh: Mesh):
    """The skfem MeshTri of `mesh` with its labelled boundary as named boundaries (DIRICHLET,
    NEUMANN): each boundary facet takes the label of the labelled edge with its two vertices."""
    from skfem import MeshTri

    m = MeshTri(mesh.points.T.copy(), mesh.triangles.T.copy())
    n = np.int64(mesh.n_points)
    facets = m.boundary_facets()
    ends = np.sort(m.facets[:, facets].T.astype(np.int64), axis=1)
    edges = np.sort(mesh.labelled_edges, axis=1)
    labels = dict(zip((edges[:, 0] * n + edges[:, 1]).tolist(), mesh.edge_labels.tolist(), strict=True))
    facet_labels = np.array([labels.get(k, 0) for k in (ends[:, 0] * n + ends[:, 1]).tolist()], dtype=np.int64)
    if np.any(facet_labels == 0):
        raise ValueError(f"{int(np.sum(facet_labels == 0))} boundary facets carry no label")
    named = {name: facets[facet_labels == lab] for name, lab in {**DIRICHLET, **NEUMANN}.items()}
    if sum(len(v) for v in named.values()) != len(facets):
        raise ValueError(f"boundary labels {sorted(set(facet_labels.tolist()))}, expected {sorted(named.values())}")
    return m.with_boundaries(named)


def solve(mesh: Mesh, eps: float) -> np.ndarray:
    """Nodal P1 Galerkin solution on `mesh` (scikit-fem): Dirichlet on the DIRICHLET labels,
    Neumann on the NEUMANN labels."""
    from skfem import Basis, BilinearForm, ElementTriP1, FacetBasis, LinearForm, condense
    from skfem import solve as fem_solve
    from skfem.helpers import dot, grad

    m = skfem_mesh(mesh)
    basis = Basis(m, ElementTriP1())

    @BilinearForm
    def a(u, v, _):
        return dot(grad(u), grad(v))

    @LinearForm
    def rhs(v, w):
        return source(w.x[0], w.x[1], eps) * v

    @LinearForm
    def flux(v, w):
        gx, gy = exact_gradient(w.x[0], w.x[1], eps)
        return (gx * w.n[0] + gy * w.n[1]) * v

    b = rhs.assemble(basis)
    for name in NEUMANN:
        b += flux.assemble(FacetBasis(m, ElementTriP1(), facets=name))
    dofs = basis.get_dofs(list(DIRICHLET)).all()
    u = np.zeros(mesh.n_points)
    u[dofs] = exact(mesh.points[dofs, 0], mesh.points[dofs, 1], eps)
    return fem_solve(*condense(a.assemble(basis), b, x=u, D=dofs))


def max_error(mesh: Mesh, uh: np.ndarray, eps: float) -> float:
    """max |u_h - u| over the vertices and the order-4 lattice of every triangle."""
    lam = lattice(4)  # (12, 3) barycentric coordinates, vertices excluded
    corners = mesh.points[mesh.triangles]  # (m, 3, 2)
    pts = np.concatenate([mesh.points, np.einsum("sk,mkd->msd", lam, corners).reshape(-1, 2)])
    vals = np.concatenate([uh, np.einsum("sk,mk->ms", lam, uh[mesh.triangles]).ravel()])
    return float(np.abs(vals - exact(pts[:, 0], pts[:, 1], eps)).max())


def l2_error(mesh: Mesh, uh: np.ndarray, eps: float) -> float:
    """||u_h - u||_L2 over the triangles (scikit-fem quadrature of order 6)."""
    from skfem import Basis, ElementTriP1, Functional, MeshTri

    basis = Basis(MeshTri(mesh.points.T.copy(), mesh.triangles.T.copy()), ElementTriP1(), intorder=6)

    @Functional
    def square(w):
        return (w["uh"] - exact(w.x[0], w.x[1], eps)) ** 2

    return float(np.sqrt(square.assemble(basis, uh=basis.interpolate(uh))))


def adaptive(domain: Domain, n: int, eps: float, cycles: int, iterations: int):
    mesh = mesh_domain(domain, n)
    history = []
    for _ in range(cycles):
        uh = solve(mesh, eps)
        history.append(max_error(mesh, uh, eps))
        res = adapt(NodalFunction(mesh, uh), mesh=mesh, elements=n, iterations=iterations, polish_options=None,
                    domain=domain)
        mesh = res.mesh
    uh = solve(mesh, eps)
    return mesh, uh, max_error(mesh, uh, eps), l2_error(mesh, uh, eps), history


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--eps", type=float, default=0.02, help="width of the layer on the hole (default 0.02)")
    ap.add_argument("--elements", type=int, nargs="+", default=[1000, 2000, 4000], help="budgets N (triangles)")
    ap.add_argument("--cycles", type=int, default=4, help="solve-adapt cycles per budget (default 4)")
    ap.add_argument("--iterations", type=int, default=3, help="adaptation iterations per cycle (default 3)")
    ap.add_argument("--output", default="plate_hole.vtu",
                    help="the largest adapted mesh with the solution as point data and its labels (.vtu)")
    args = ap.parse_args(argv)
    if not args.eps > 0 or min(args.elements) < 2 or args.cycles < 1 or args.iterations < 1:
        print("error: need --eps > 0, --elements >= 2, --cycles >= 1, --iterations >= 1", file=sys.stderr)
        return 2

    domain = plate_with_hole()
    print(f"-Laplace u = f on [-2, 2] x [-1, 1] minus the disc r < {RADIUS}, u = exp(-(r - {RADIUS})/eps) "
          f"+ x (1 + y)/4, eps = {args.eps:g}; Dirichlet on the hole and the sides x = +-2, Neumann on y = +-1 "
          f"(from the labels); P1 Galerkin (scikit-fem)")
    print("L-inf and L2 errors against the exact solution")
    print(f"{'N':>6} | {'uniform tris':>12} | {'uniform L-inf':>13} | {'adapted tris':>12} | "
          f"{'adapted L-inf':>13} | {'ratio':>6} | {'uniform L2':>10} | {'adapted L2':>10} | {'seconds':>7} | "
          f"L-inf per cycle")
    last = None
    for n in sorted(args.elements):
        uniform = mesh_domain(domain, n)
        uh = solve(uniform, args.eps)
        e_uniform, l2_uniform = max_error(uniform, uh, args.eps), l2_error(uniform, uh, args.eps)
        t0 = time.perf_counter()
        mesh, uh, e_adapted, l2_adapted, history = adaptive(domain, n, args.eps, args.cycles, args.iterations)
        seconds = time.perf_counter() - t0
        cycles = " ".join(f"{e:.3g}" for e in history + [e_adapted])
        print(f"{n:>6} | {uniform.n_triangles:>12} | {e_uniform:>13.4e} | {mesh.n_triangles:>12} | "
              f"{e_adapted:>13.4e} | {e_adapted / e_uniform:>6.3f} | {l2_uniform:>10.3e} | {l2_adapted:>10.3e} | "
              f"{seconds:>7.1f} | {cycles}")
        last = mesh.replace(point_data={"u": uh})
    last.write(args.output)
    print(f"wrote {Path(args.output)} ({last.n_triangles} triangles, point data 'u', edge labels "
          f"{sorted(set(last.edge_labels.tolist()))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
