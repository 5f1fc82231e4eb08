"""Run under mpirun by tests/test_mpi.py: `anisoadapt.parallel.remesh` on every rank of
COMM_WORLD for one case, and on rank 0 the same remesh with the parts on threads; rank 0
writes both results to an .npz. Usage: mpi_script.py CASE PARTS OUT.npz"""

from __future__ import annotations

import sys

import numpy as np
from mpi4py import MPI

from anisoadapt import parallel
from anisoadapt.curves import Arc, Line
from anisoadapt.domain import Domain
from anisoadapt.expression import Expression
from anisoadapt.generators import grid
from anisoadapt.meshing import mesh_domain
from anisoadapt.metric import linf_metric
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh

F2 = "((x - 3.25)**2 + 100*(y - 1.25)**2) * exp(-5*((x - 3.25)**2 + (y - 1.25)**2))"


def plate() -> Domain:
    c = [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
    return Domain.from_curves([[Line(c[i], c[(i + 1) % 4]) for i in range(4)], [Arc.circle((0.0, 0.0), 0.5)]],
                              labels=[1, 2, 3, 4, 5], subdomain_label=7)


def case(name: str):
    """(start mesh, metric, domain) of a case."""
    if name == "f2":
        f = Expression(F2)
        start = grid(0.0, 6.5, 0.0, 2.5, 80, 32)
        return start, linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 20000), None
    if name == "plate":
        domain = plate()
        start = mesh_domain(domain, elements=2000)
        f = Expression("exp(-(sqrt(x**2 + y**2) - 0.5) / 0.05) + 0.1*x")
        return start, linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 20000), domain
    if name == "bad":  # a metric of the wrong length: ValueError on the root, every rank released
        start = grid(0.0, 1.0, 0.0, 1.0, 10, 10)
        return start, np.tile(np.eye(2), (5, 1, 1)), None
    raise SystemExit(f"unknown case {name}")


def main() -> None:
    name, parts, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    comm = MPI.COMM_WORLD
    start = metric = domain = None
    if comm.rank == 0:
        start, metric, domain = case(name)
    options = RemeshOptions(parts=parts) if comm.rank == 0 else None
    try:
        out, stats = parallel.remesh(start, metric, options, comm=comm, domain=domain)
    except ValueError as exc:
        assert comm.rank == 0
        np.savez(path, error=str(exc))
        return
    if comm.rank != 0:
        assert out is None and stats is None
        return
    threads, t_stats = remesh(start, metric, RemeshOptions(parts=stats["parts"], threads=2), domain=domain)
    np.savez(path, points=out.points, triangles=out.triangles, metric=out.point_data["metric"],
             labels=out.cell_labels if out.has_labels else np.zeros(0, int),
             boundary_labels=out.boundary_labels if out.has_labels else np.zeros(0, int),
             t_points=threads.points, t_triangles=threads.triangles,
             t_labels=threads.cell_labels if threads.has_labels else np.zeros(0, int),
             parts=stats["parts"], ranks=stats["ranks"], t_parts=t_stats["parts"],
             zone_triangles=stats["zone_triangles"], converged=stats["converged"] or stats["stalled"])


if __name__ == "__main__":
    main()
