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

Distributed files (one part per rank, as ParMmg's distributed input and output): a part is
a Medit file with two more sections (`anisoadapt.io_medit`), ``DistributedPart`` (its
number, the number of parts, the vertices in all) and ``GlobalVertexIds`` (its vertices'
numbers in the whole mesh, ``point_data["global_id"]``), named ``stem.<k>.mesh`` for a
``stem.mesh`` (`part_path`), its metric in ``stem.<k>.sol``. `read_parts` (the ranks read
the parts, the root joins them) and `write_parts` (the root cuts the mesh into one part
per rank in space order, every rank writes its own) are collective, and any rank's
failure is raised on every rank; `split`, `join`, `read_part`, `write_part` and
`read_all_parts` work without MPI. From the command line:
``mpirun -n 4 anisoadapt remesh --mesh-in in.mesh --distributed-in --mesh-out out.mesh
--distributed-out`` reads in.0.mesh ... in.3.mesh and writes out.0.mesh ... out.3.mesh
plus the merged out.mesh.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from anisoadapt import _core
from anisoadapt.domain import Domain
from anisoadapt.io import read_mesh, read_metric, write_metric
from anisoadapt.io_medit import part_header, write_medit
from anisoadapt.mesh import Mesh
from anisoadapt.mesh_arrays import edge_keys, half_edges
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


# ------------------------------------------------------------------ distributed files
def part_path(path, rank: int) -> Path:
    """The file of part `rank` of a distributed mesh written as `path`: ``stem.<rank>.suffix``
    (``out.mesh`` -> ``out.3.mesh``, ``in.sol`` -> ``in.3.sol``)."""
    p = Path(path)
    if not (isinstance(rank, (int, np.integer)) and rank >= 0):
        raise ValueError(f"rank must be an int >= 0, got {rank!r}")
    return p.with_name(f"{p.stem}.{int(rank)}{p.suffix}")


def _morton(points: np.ndarray) -> np.ndarray:
    """(n,) uint64 Morton (Z-order) codes of points on a 2^21 grid over their bounding box."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    q = ((points - lo) / np.where(hi > lo, hi - lo, 1.0) * (2 ** 21 - 1)).astype(np.uint64)
    code = np.zeros(len(points), np.uint64)
    for bit in range(21):
        for axis in (0, 1):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(2 * bit + axis)
    return code


def split(mesh: Mesh, parts: int) -> list[Mesh]:
    """`mesh` cut into `parts` meshes of consecutive triangles in Z order of their centroids
    (equal counts within one), each with ``point_data["global_id"]``: its vertices'
    indices in `mesh` (in increasing order, the other point data sliced alike), its
    triangles' labels, the labelled edges that are edges of its triangles, and the
    corners and required vertices among its vertices. `join` gives `mesh` back."""
    if not isinstance(mesh, Mesh):
        raise ValueError(f"mesh must be an anisoadapt Mesh, got {type(mesh).__name__}")
    if not (isinstance(parts, (int, np.integer)) and 1 <= parts <= max(1, mesh.n_triangles)):
        raise ValueError(f"parts must be an int in [1, {max(1, mesh.n_triangles)}] (one triangle a part at "
                         f"least), got {parts!r}")
    order = np.argsort(_morton(mesh.points[mesh.triangles].mean(axis=1)), kind="stable")
    n = mesh.n_points
    keys = edge_keys(mesh.labelled_edges, n)
    out = []
    for chunk in np.array_split(order, parts):
        chunk = np.sort(chunk)
        t = mesh.triangles[chunk]
        ids = np.unique(t)
        local = np.full(n, -1, np.int64)
        local[ids] = np.arange(len(ids))
        mine = np.isin(keys, edge_keys(half_edges(t), n))
        point_data = {k: np.asarray(v)[ids] for k, v in mesh.point_data.items() if k != "global_id"}
        point_data["global_id"] = ids
        out.append(Mesh(mesh.points[ids], local[t], point_data,
                        {k: np.asarray(v)[chunk] for k, v in mesh.cell_data.items()},
                        mesh.cell_labels[chunk] if mesh.has_labels else None,
                        local[mesh.labelled_edges[mine]] if mesh.has_labels else None,
                        mesh.edge_labels[mine] if mesh.has_labels else None,
                        corners=local[mesh.corners[local[mesh.corners] >= 0]],
                        required_vertices=local[mesh.required_vertices[local[mesh.required_vertices] >= 0]],
                        label_names=mesh.label_names))
    return out


def join(parts: list[Mesh], vertices: int | None = None) -> Mesh:
    """The one mesh of the parts of a distributed mesh (`split`'s, or files' read back):
    the vertices numbered by their ``point_data["global_id"]`` in increasing order (the
    vertices of `split`'s mesh come back in its order), the triangles sorted by their
    vertices (so the mesh does not depend on how it was cut into parts), the
    labels, labelled edges, corners and required vertices of every part, the point data
    every part has (from the first part with the vertex).

    The ids of all parts together must be 0 to n - 1 for n vertices (as `split` gives
    them), n = `vertices` if given (a part's file says it): a lost part is then found by
    the ids it alone had.

    Raises ValueError naming the part: one without global ids, ids that repeat within a
    part, ids that do not cover 0 to n - 1 (a part missing), a vertex whose coordinates
    differ between two parts, a triangle in two parts."""
    if not parts:
        raise ValueError("no parts to join")
    gids = []
    for k, m in enumerate(parts):
        if not isinstance(m, Mesh):
            raise ValueError(f"part {k} is not an anisoadapt Mesh ({type(m).__name__})")
        g = m.point_data.get("global_id")
        if g is None or np.shape(g) != (m.n_points,) or not np.issubdtype(np.asarray(g).dtype, np.integer):
            raise ValueError(f"part {k} has no point_data['global_id'] of one integer a vertex")
        g = np.asarray(g, np.int64)
        if len(np.unique(g)) != len(g):
            raise ValueError(f"part {k}: a global vertex id is given to two of its vertices")
        gids.append(g)
    every, first, where = np.unique(np.concatenate(gids), return_index=True, return_inverse=True)
    n = len(every) if vertices is None else int(vertices)
    missing, outside = np.setdiff1d(np.arange(n), every), every[(every < 0) | (every >= n)]
    if missing.size or outside.size:
        what = f"{missing[0] + 1} is missing" if missing.size else f"{outside[0] + 1} is outside them"
        raise ValueError(f"the parts' global vertex ids are not 1 to {n} (1-based; {n} vertices): {what} "
                         f"(a part is missing, or the ids have gaps)")
    offsets = np.cumsum([0] + [len(g) for g in gids])
    to_global = [where[offsets[k]:offsets[k + 1]] for k in range(len(parts))]
    points = np.concatenate([m.points for m in parts])
    for k, m in enumerate(parts):
        other = points[first[to_global[k]]]
        bad = np.flatnonzero(np.any(other != m.points, axis=1))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"part {k}: vertex {i} (global id {gids[k][i]}) is at {m.points[i].tolist()}, "
                             f"another part has it at {other[i].tolist()}")
    triangles = np.concatenate([tg[m.triangles] for tg, m in zip(to_global, parts)])
    corner = np.sort(triangles, axis=1)
    order = np.lexsort(corner.T[::-1])  # by their vertices: the same mesh however it was cut
    same = np.flatnonzero(np.all(corner[order[1:]] == corner[order[:-1]], axis=1))
    if same.size:
        twice = np.sort(order[same[0]:same[0] + 2])
        owner = np.searchsorted(np.cumsum([m.n_triangles for m in parts]), twice, side="right")
        raise ValueError(f"parts {owner[0]} and {owner[1]} both have the triangle of global vertices "
                         f"{every[triangles[twice[0]]].tolist()}")
    names = set.intersection(*(set(m.point_data) for m in parts)) - {"global_id"}
    point_data = {k: np.concatenate([np.asarray(m.point_data[k]) for m in parts])[first] for k in sorted(names)}
    cells = set.intersection(*(set(m.cell_data) for m in parts))
    cell_data = {k: np.concatenate([np.asarray(m.cell_data[k]) for m in parts])[order] for k in sorted(cells)}
    labelled = any(m.has_labels for m in parts)
    kw = {}
    if labelled:
        edges = np.concatenate([tg[m.labelled_edges] for tg, m in zip(to_global, parts)])
        values = np.concatenate([m.edge_labels for m in parts])
        _, once = np.unique(edge_keys(edges, len(every)), return_index=True)
        kw = {"cell_labels": np.concatenate([m.cell_labels for m in parts])[order], "labelled_edges": edges[once],
              "edge_labels": values[once]}
    corners = np.unique(np.concatenate([tg[m.corners] for tg, m in zip(to_global, parts)]))
    required = np.unique(np.concatenate([tg[m.required_vertices] for tg, m in zip(to_global, parts)]))
    names_of = {}
    for m in parts:
        names_of.update(m.label_names)
    return Mesh(points[first], triangles[order], point_data, cell_data, corners=corners, required_vertices=required,
                label_names=names_of, **kw)


def _agree(comm, error: str | None) -> None:
    """Collective: if any rank has an error, raises on every rank ValueError naming each
    rank that has one, so that none is left waiting."""
    errors = comm.allgather(error)
    bad = [f"rank {r}: {e}" for r, e in enumerate(errors) if e is not None]
    if bad:
        raise ValueError("; ".join(bad))


def _on_root(comm, root: int, work):
    """Collective: `work()` on the root, its result broadcast; any exception it raises is
    raised on every rank as ValueError (the same text), so that none is left waiting."""
    value, error = None, None
    if comm.rank == root:
        try:
            value = work()
        except Exception as exc:  # noqa: BLE001 - every rank raises it
            error = str(exc) or type(exc).__name__
    value, error = comm.bcast((value, error), root=root)
    if error is not None:
        raise ValueError(error)
    return value


def _sol_path(path, metric_path):
    """The metric file beside a mesh file: `metric_path`, else the .sol of a .mesh, else None."""
    if metric_path is not None:
        return Path(metric_path)
    return Path(path).with_suffix(".sol") if Path(path).suffix.lower() == ".mesh" else None


def part_count(path) -> tuple[int, int]:
    """(parts, vertices in all) of the distributed mesh `path`, from its part 0's
    ``DistributedPart`` section. FileNotFoundError if part 0 is missing, ValueError if it
    is not a part (no such section)."""
    first = part_path(path, 0)
    if not first.is_file():
        raise FileNotFoundError(f"{first}: no such file (the first part of the distributed mesh {path})")
    header = part_header(first)
    if header is None:
        raise ValueError(f"{first}: no DistributedPart section (not a part of a distributed mesh)")
    return header[1], header[2]


def read_part(path, k: int, metric_path=None, parts: tuple[int, int] | None = None) -> Mesh:
    """Part `k` of the distributed mesh `path`: ``part_path(path, k)`` read
    (`anisoadapt.io.read_mesh`) with its metric in ``point_data["metric"]`` (n, 2, 2) from
    ``part_path(metric_path, k)`` (default: the .sol beside a .mesh part, if there is
    one). `parts` (parts, vertices), as `part_count` gives them: the file must say the
    same. Raises FileNotFoundError, or ValueError for a file that does not read, is not
    part k of such a mesh or has no global vertex ids."""
    file = part_path(path, k)
    if not file.is_file():
        raise FileNotFoundError(f"{file}: no such file (part {k} of the distributed mesh {path})")
    header = part_header(file)
    if header is None or header[0] != k or (parts is not None and header[1:] != tuple(parts)):
        raise ValueError(f"{file}: its DistributedPart section says {header}, expected part {k}"
                         + (f" of {parts[0]} parts and {parts[1]} vertices" if parts is not None else ""))
    part = read_mesh(file)
    if "global_id" not in part.point_data:
        raise ValueError(f"{file}: no GlobalVertexIds section (not a part of a distributed mesh)")
    sol = _sol_path(path, metric_path)
    if sol is not None and (metric_path is not None or part_path(sol, k).is_file()):
        part.point_data["metric"] = read_metric(part_path(sol, k), part.n_points)
    return part


def read_all_parts(path, metric_path=None) -> tuple[Mesh, np.ndarray | None]:
    """`read_parts` in this process alone: every part of the distributed mesh `path` read
    and joined; (mesh, metric or None) as `read_parts` returns them on its root."""
    count = part_count(path)
    return without_metric(join([read_part(path, k, metric_path, count) for k in range(count[0])],
                               vertices=count[1]))


def write_part(part: Mesh, path, k: int, parts: int, vertices: int, metric_path=None, threads: int = 1) -> None:
    """`part` (with ``point_data["global_id"]``, as `split` gives it) written as part `k` of
    `parts` of a distributed mesh of `vertices` vertices: ``part_path(path, k)`` (Medit, with
    its DistributedPart and GlobalVertexIds sections) and its ``point_data["metric"]`` in
    ``part_path(metric_path, k)`` (default: the .sol beside it)."""
    if Path(path).suffix.lower() != ".mesh":
        raise ValueError(f"{path}: the parts of a distributed mesh are Medit .mesh files")
    write_medit(part_path(path, k), part, threads, part=(k, parts, vertices))
    sol = _sol_path(path, metric_path)
    if sol is not None and "metric" in part.point_data:
        write_metric(part_path(sol, k), part.point_data["metric"], part, threads=threads)


def without_metric(mesh: Mesh) -> tuple[Mesh, np.ndarray | None]:
    """(the mesh without ``point_data["metric"]``, that metric or None)."""
    rest = {k: v for k, v in mesh.point_data.items() if k != "metric"}
    return mesh.replace(point_data=rest), mesh.point_data.get("metric")


def read_parts(path, comm=None, metric_path=None, root: int = 0) -> tuple[Mesh | None, np.ndarray | None]:
    """Collective: the parts of a distributed mesh (as many as its part 0 says,
    `part_count`) read by the ranks, part k by rank k modulo the number of ranks
    (`read_part`: with its metric), and joined on the root (`join`).

    Returns on the root (mesh, metric (n, 2, 2), or None unless every part has one),
    elsewhere (None, None). Any failure (a missing or unreadable part, one that is not
    what part 0 says, what `join` raises) is raised on every rank as ValueError: naming
    the ranks that failed to read, else with the root's message."""
    comm = comm if comm is not None else world()
    count = _on_root(comm, root, lambda: part_count(path))
    mine, error = [], None
    try:
        mine = [read_part(path, k, metric_path, count) for k in range(comm.rank, count[0], comm.size)]
    except Exception as exc:  # noqa: BLE001 - every rank raises it
        error = str(exc) or type(exc).__name__
    _agree(comm, error)
    gathered = comm.gather(mine, root=root)
    joined = []

    def join_on_root():  # (kept on the root: only the verdict is broadcast)
        joined.append(join([gathered[k % comm.size][k // comm.size] for k in range(count[0])], vertices=count[1]))

    _on_root(comm, root, join_on_root)
    return without_metric(joined[0]) if comm.rank == root else (None, None)


def write_parts(mesh: Mesh | None, path, comm=None, metric_path=None, root: int = 0, threads: int = 1) -> None:
    """Collective: the root's `mesh` cut into one part per rank (`split`), every rank writing
    its own (`write_part`: ``part_path(path, rank)``, its metric from
    ``point_data["metric"]`` in ``part_path(metric_path, rank)``, default the .sol beside
    it). Other ranks pass None for `mesh`. Any failure (the cut, a write) is raised on
    every rank as ValueError naming the rank."""
    comm = comm if comm is not None else world()
    pieces = []

    def cut():  # (the pieces stay on the root until the scatter; the vertex count is broadcast)
        pieces.extend(split(mesh, comm.size))
        return mesh.n_points

    vertices = _on_root(comm, root, cut)
    part = comm.scatter(pieces if comm.rank == root else None, root=root)
    error = None
    try:
        write_part(part, path, comm.rank, comm.size, vertices, metric_path, threads)
    except Exception as exc:  # noqa: BLE001 - every rank raises it
        error = str(exc) or type(exc).__name__
    _agree(comm, error)


__all__ = ["join", "launched_by_mpi", "part_count", "part_path", "read_all_parts", "read_part", "read_parts",
           "release", "remesh", "split", "spread", "without_metric", "world", "write_part", "write_parts"]
