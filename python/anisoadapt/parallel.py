"""Partitioned remeshing across processes with MPI (issue 18), through mpi4py.

The scheme is the threaded one of `RemeshOptions(parts=...)` (ParMmg's): the mesh is cut
into parts of equal predicted output, every part is remeshed by the serial loop with the
edges where it was cut frozen, the parts are merged, and the zone around the former cuts
is cut out and remeshed again, so that no cut survives (the interfaces move into mesh
already adapted). Here the parts are remeshed on the ranks of an MPI communicator: the
root rank reads, cuts and merges (`_core.Partition`), each rank remeshes the parts given
to it (`_core.remesh_part`), and parts and results travel as pickled arrays.

The cut, the parts and the merge are the same code as the threads', so with P parts the
mesh is the one ``remesh(mesh, metric, RemeshOptions(parts=P))`` gives, bit for bit,
whatever the number of ranks (a test checks it). By default P is the number of ranks.

Run every rank through the same call::

    from mpi4py import MPI
    import anisoadapt as aa
    from anisoadapt import parallel
    comm = MPI.COMM_WORLD
    mesh = metric = None
    if comm.rank == 0:
        mesh = aa.read_mesh("in.mesh"); metric = aa.read_metric("in.sol", mesh.n_points)
    out, stats = parallel.remesh(mesh, metric, comm=comm)   # (None, None) off the root

or from the command line: ``mpirun -n 4 anisoadapt remesh --mesh-in in.mesh --mesh-out
out.mesh`` (the CLI sees that it runs under MPI).
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from anisoadapt import _core
from anisoadapt.domain import Domain
from anisoadapt.mesh import Mesh
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import (
    _remesh_core,
    check_request,
    core_geometry,
    core_mesh,
    core_options,
    finished,
    geometry_of,
)
from anisoadapt.tensor import pack

#: The launchers' variables that give a process's world size (Open MPI, PMI/MPICH/Slurm).
_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS")

_TAG_WORK, _TAG_RESULT = 11, 12


def launched_by_mpi() -> int:
    """The world size that an MPI launcher (mpirun, mpiexec, srun) gave this process, from
    its environment; 0 when it was not started by one. Imports nothing."""
    for name in _SIZE_VARIABLES:
        value = os.environ.get(name, "")
        if value.isdigit():
            return int(value)
    return 0


def _mpi():
    try:
        from mpi4py import MPI
    except ImportError as exc:
        raise ImportError("anisoadapt.parallel needs mpi4py and an MPI library "
                          "(pip install mpi4py; Debian: apt-get install openmpi-bin)") from exc
    return MPI


def world():
    """mpi4py's COMM_WORLD (ImportError naming what to install if mpi4py is missing)."""
    return _mpi().COMM_WORLD


def release(comm, root: int = 0) -> None:
    """On the root, instead of `remesh` when it fails before the call (a file that does not
    read): the other ranks, waiting in `remesh`, return (None, None)."""
    comm.bcast(None, root=root)


def spread(weights, ranks: int) -> list[list[int]]:
    """The parts (by their predicted triangles `weights`) given to `ranks` ranks: the
    heaviest first, each to the least loaded rank (lowest rank on ties); each rank's parts
    in increasing order. Deterministic."""
    load = [0.0] * ranks
    given: list[list[int]] = [[] for _ in range(ranks)]
    for k in sorted(range(len(weights)), key=lambda k: (-weights[k], k)):
        r = min(range(ranks), key=lambda r: (load[r], r))
        given[r].append(k)
        load[r] += weights[k]
    return [sorted(g) for g in given]


class _Failed(RuntimeError):
    pass


def _remesh_parts(parts, core):
    """[(k, PartInput)] -> [(k, PartResult)], or the error as text."""
    try:
        return [(k, _core.remesh_part(p, core)) for k, p in parts]
    except Exception as exc:  # noqa: BLE001 - sent to the root, which raises it
        return f"{type(exc).__name__}: {exc}"


def _serve(comm, root: int, core) -> None:
    """A worker rank: remesh what the root sends until it sends None."""
    while True:
        work = comm.recv(source=root, tag=_TAG_WORK)
        if work is None:
            return
        comm.send(_remesh_parts(work, core), dest=root, tag=_TAG_RESULT)


def _run_round(comm, root: int, plan: _core.Partition, core, seconds: dict) -> None:
    """The pending parts of `plan` remeshed on the ranks and set back."""
    t0 = time.perf_counter()
    given = spread([plan.weight(k) for k in range(plan.pending)], comm.size)
    for r in range(comm.size):
        if r != root:
            comm.send([(k, plan.input(k)) for k in given[r]], dest=r, tag=_TAG_WORK)
            for k in given[r]:
                plan.release_input(k)
    seconds["send"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    mine = _remesh_parts([(k, plan.input(k)) for k in given[root]], core)
    seconds["root_parts"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    # every rank's answer first, so that none is left blocked on its send
    answers = [mine if r == root else comm.recv(source=r, tag=_TAG_RESULT) for r in range(comm.size)]
    seconds["receive"] += time.perf_counter() - t0
    errors = [f"rank {r}: {a}" for r, a in enumerate(answers) if isinstance(a, str)]
    if errors:
        raise _Failed("a part's remesh failed on " + "; ".join(errors))
    for results in answers:
        for k, result in results:
            plan.set_result(k, result)


def remesh(mesh: Mesh | None, metric: np.ndarray | None, options: RemeshOptions | None = None, *,
           comm=None, domain: Domain | None = None, root: int = 0):
    """`anisoadapt.remesh` with its parts remeshed on the ranks of `comm` (every rank calls
    it; only the root's `mesh`, `metric`, `options` and `domain` are read, the others may
    pass None).

    Parameters
    ----------
    mesh, metric, options, domain : as for `anisoadapt.remesh`, on the root. The number of
        parts is ``options.parts`` if given (> 1), else the number of ranks; with one part
        (one rank and no parts asked) the root remeshes serially.
    comm : an mpi4py communicator (default ``MPI.COMM_WORLD``).
    root : the rank that cuts, merges and returns the mesh.

    Each rank remeshes the parts given to it one after the other (the heaviest parts first
    to the least loaded rank); the root remeshes its share too. ``options.threads`` only
    counts for the root's histograms.

    Returns
    -------
    On the root, (mesh, stats) as `anisoadapt.remesh` returns them, the stats with "ranks"
    (the communicator's size) and the root's wall seconds of its "send", its own parts
    ("root_parts") and "receive" added to "seconds". On the other ranks (None, None).

    Raises on the root what `anisoadapt.remesh` raises for bad input (the other ranks are
    released and return (None, None)), and RuntimeError naming the rank when a part's
    remesh failed there. `Interrupted` if Ctrl-C reached the root during its own parts.
    """
    if comm is None:
        comm = _mpi().COMM_WORLD
    if comm.rank != root:
        resolved = comm.bcast(None, root=root)
        if resolved is not None:
            _serve(comm, root, resolved.to_core())
        return None, None
    options = options or RemeshOptions()
    plan = None
    try:
        domain, packed = _check(mesh, metric, options, domain)
        core = core_options(options, domain)
        core.parts = 1  # (the parts' own loops)
        parts = options.parts if options.parts > 1 else comm.size
        if parts > 1:
            geometry = core_geometry(mesh, domain) if domain is not None else {}
            plan = _core.Partition(mesh.points, mesh.triangles, packed, core, **geometry)
            if not plan.cut(parts):
                plan = None
    except BaseException:
        release(comm, root)
        raise
    # the workers' options: the root's, its domain's hausdorff resolved
    comm.bcast(dataclasses.replace(options, hausdorff=core.hausdorff, parts=1) if plan is not None else None,
               root=root)
    if plan is None:  # one part: the serial loop, on the root
        out, stats = _remesh_core(mesh, packed, dataclasses.replace(options, parts=1), domain)
        stats["ranks"] = comm.size
        return finished(mesh, out, stats)
    seconds = {"send": 0.0, "root_parts": 0.0, "receive": 0.0}
    try:
        _run_round(comm, root, plan, core, seconds)
        plan.merge()
        if plan.cut_zone():
            _run_round(comm, root, plan, core, seconds)
            plan.merge()
    finally:
        for r in range(comm.size):
            if r != root:
                comm.send(None, dest=r, tag=_TAG_WORK)
    out, stats = core_mesh(plan.finish(threads=max(1, options.threads), with_geometry=domain is not None), domain)
    stats["ranks"] = comm.size
    stats["seconds"].update(seconds)
    return finished(mesh, out, stats)


def _check(mesh, metric, options, domain):
    """remesh's checks: (the geometry the mesh is remeshed on, the packed metric)."""
    if not isinstance(mesh, Mesh):
        raise ValueError(f"mesh must be an anisoadapt Mesh on the root rank, got {type(mesh).__name__}")
    m = check_request(mesh, metric, options)
    return geometry_of(mesh, domain), pack(m)


__all__ = ["launched_by_mpi", "release", "remesh", "spread", "world"]
