"""BAMG (Hecht's bidimensional anisotropic mesh generator) as a peer, run like MMG2D.

The same shape as MMG's runner in ``benchmarks/peers.py``: `bamg_binary` finds the
executable (None when missing, `why_no_bamg` says why), `run_bamg(binary, start, packed,
folder)` adapts `start` to the packed metric (xx, xy, yy) given at its vertices and
returns (Mesh, wall seconds of the call).

The executable is ``ffbamg``, the command-line bamg of Debian's ``freefem++`` package
(FreeFem++ 4.11, bamg v1.02; ``apt-get install freefem++``); upstream builds name it
``bamg``, looked for second. It is called as

    ffbamg -v 0 -b start.mesh -M start.mtr -ratio 0 -nbv NBV -o out.mesh -omsh out.msh

* ``-b start.mesh``: the start as the background mesh, in bamg's own "DB mesh" format
  (``MeshVersionFormatted 0``, ``Dimension 2``, ``Vertices`` x y ref, ``Edges`` i j ref
  (the boundary edges, stated rather than inferred), ``Triangles`` i j k ref, 1-based,
  ``End``; numbers in shortest round-trip form). Without a ``Geometry`` section bamg
  builds the geometry from the mesh's boundary (straight segments, the four corners of
  a rectangle kept: checked on the output).
* ``-M start.mtr``: the metric at the background's vertices, bamg's metric file:
  a first line ``nbv 3`` then one line ``m11 m12 m22`` per vertex, in the vertex order
  of start.mesh: the same tensor MMG2D reads from its ``.sol``.
* ``-ratio 0``: no smoothing (gradation) of the metric; bamg's default already, passed
  so that the call says it. MMG2D, in contrast, runs with its default ``-hgrad 1.3``.
* ``-nbv NBV``: bamg's cap on the vertex count (default 50000); set to
  max(50000, 4 x the metric's predicted triangle count) so it never binds (checked).
* ``-o out.mesh``: bamg's DB output. It is only written because this bamg writes no
  mesh unless one of -o/-oam/-oamdba/... is given (-omsh alone does not count in its
  test for an output file); the file read back is
* ``-omsh out.msh``: FreeFem's .msh (``nbv nbt nbe``, vertices x y ref, triangles
  i j k ref, boundary edges i j ref, 1-based), coordinates with 12 significant digits
  (bamg's precision for every text format). Triangles are turned counter-clockwise
  where needed and indices made int64.

What bamg does to the metric and cannot be told not to (left at its defaults, the way
MMG2D keeps its own):

* ``IntersectGeomMetric(errg=0.1)``: intersection with a metric from the boundary's
  curvature (no change seen on the rectangle's straight sides).
* ``MaxSubDivision(10)``: an edge of the background mesh is cut in at most 10 (the
  bound 10 is hard-wired; ``-maxsubdiv`` may only lower it).
* ``BoundAnisotropy(anisomax=1e6)``, and sizes clipped to [hmin, hmax] with hmin =
  the background's coordinate resolution (~1e-8 of its extent) and hmax = its extent.
* its mesh optimisation: 3 iterations of vertex smoothing (``-NbSmooth 3``, omega 1.8)
  after the mesh is built, and ``KeepBackVertices`` (it reuses the background's vertices
  where they fit the metric): both bamg's defaults, kept as MMG's are.
* on reading, a tensor whose eigenvalues are within a relative ~0.45% of each other
  (discriminant below 1e-5 of the sum of squared entries, `MatVVP2x2`) is made
  isotropic at their mean: relative changes of an entry up to ~2e-3 (1.6e-3 seen on f1).
* between vertices bamg interpolates sizes h (not the tensor) along the eigen-directions;
  so where the given metric is tiny (h clipped at the domain's extent where the Hessian
  vanishes, f1's corner (0, 0)) a coarse background edge next to that vertex gets long.
  Iterated on its own output without gradation, bamg's boundary edge at f1's corner
  grows call after call (0.48, 0.67, 0.81, 0.93, 1.04 at N = 1000, target fixed) and its
  error with it (r 1.75, 3.4, 5.8, 8.6, 11.9); with ``-ratio 1.3`` (MMG2D's -hgrad
  value) it stays at 0.35 (r 1.86-1.88). The same on f2 in the transition from the
  bump (fine) to the far field (h = 7): iterated at -ratio 0 the triangles there grow
  and the maximum error moves there (r 2.4 -> 4.8 at N = 1000); at -ratio 1.3 not.
  So bamg's iterated rows at -ratio 0 say more about this than about bamg's best.
* with a coarse background (its own output) bamg raises the metric at the domain's
  corners: f2's corners, given h = 7, are used with h = 2.9 on the second call (a bound
  from the background's long boundary edges there, the step not pinned down; -errg
  does not change it). Four vertices; seen in dmetric of the iterated rows.

`metric_change` compares the metric bamg actually used (its ``-oM`` file, 6 significant
digits, after all the steps above) with the one given, per call (``bamg_check.py``
prints the largest).

`check_output` validates what comes back (run by `run_bamg`): a valid mesh (exact
predicates, `Mesh.check`), the start's area within 1e-10 (relative), the start's corners
kept, every boundary vertex on the start's boundary (within 1e-12 of its extent).
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
from anisoadapt.mesh import Mesh
from anisoadapt.metric import predicted_triangles
from anisoadapt.tensor import unpack

__all__ = ["bamg_binary", "why_no_bamg", "bamg_version", "run_bamg", "check_output",
           "metric_change", "write_bamg_mesh", "write_bamg_metric", "read_freefem_msh"]

#: Executable names tried in turn: Debian's (freefem++ package), then upstream's.
NAMES = ("ffbamg", "bamg")
#: bamg's own default cap on the vertex count.
DEFAULT_NBV = 50000
AREA_RTOL = 1e-10
BOUNDARY_RTOL = 1e-12


def bamg_binary() -> str | None:
    """Path of the bamg executable, or None (`why_no_bamg` gives the reason)."""
    for name in NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def why_no_bamg() -> str:
    """Why `bamg_binary` is None ("" when it is not)."""
    if bamg_binary():
        return ""
    return (f"none of {', '.join(NAMES)} on PATH: BAMG comes with Debian's freefem++ package "
            "(apt-get install freefem++)")


def bamg_version() -> str:
    """"bamg v1.02 (freefem++ <Debian version>)", or "bamg" when dpkg cannot say."""
    try:
        p = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "freefem++"],
                           capture_output=True, text=True, timeout=30)
        if p.returncode == 0 and p.stdout.strip():
            return f"bamg v1.02 (freefem++ {p.stdout.strip()})"
    except (OSError, subprocess.SubprocessError):
        pass
    return "bamg"


# ------------------------------------------------------------------ files
def _rows(fh, fmt: str, rows: np.ndarray) -> None:
    fh.write("".join(fmt % tuple(r) for r in rows.tolist()))


def write_bamg_mesh(mesh: Mesh, path) -> None:
    """bamg's DB mesh: vertices, boundary edges, triangles (1-based, references 1)."""
    be = mesh.boundary_edges
    with open(path, "w") as fh:
        fh.write(f"MeshVersionFormatted 0\nDimension 2\nVertices\n{mesh.n_points}\n")
        # repr of a Python float: the shortest string that reads back to the same double
        fh.write("".join(f"{x!r} {y!r} 1\n" for x, y in mesh.points.tolist()))
        fh.write(f"Edges\n{len(be)}\n")
        _rows(fh, "%d %d 1\n", be + 1)
        fh.write(f"Triangles\n{mesh.n_triangles}\n")
        _rows(fh, "%d %d %d 1\n", mesh.triangles + 1)
        fh.write("End\n")


def write_bamg_metric(path, packed: np.ndarray) -> None:
    """bamg's metric file: ``nbv 3`` then m11 m12 m22 (= xx xy yy) a vertex."""
    packed = np.asarray(packed, dtype=np.float64)
    if packed.ndim != 2 or packed.shape[1] != 3:
        raise ValueError(f"packed metric has shape {packed.shape}, expected (N, 3)")
    with open(path, "w") as fh:
        fh.write(f"{len(packed)} 3\n")
        fh.write("".join(f"{a!r} {b!r} {c!r}\n" for a, b, c in packed.tolist()))


def read_freefem_msh(path) -> Mesh:
    """FreeFem .msh (``nbv nbt nbe``; x y ref; i j k ref; i j ref) as a Mesh with
    counter-clockwise int64 triangles."""
    numbers = np.array(Path(path).read_text().split(), dtype=np.float64)
    if numbers.size < 3:
        raise ValueError(f"{path}: not a FreeFem .msh file (no header)")
    nbv, nbt, nbe = (int(v) for v in numbers[:3])
    expected = 3 + 3 * nbv + 4 * nbt + 3 * nbe
    if numbers.size != expected:
        raise ValueError(f"{path}: {numbers.size} numbers, the header ({nbv} {nbt} {nbe}) "
                         f"announces {expected}")
    points = numbers[3:3 + 3 * nbv].reshape(nbv, 3)[:, :2]
    tri = numbers[3 + 3 * nbv:3 + 3 * nbv + 4 * nbt].reshape(nbt, 4)[:, :3].astype(np.int64) - 1
    mesh = Mesh(points, tri)
    cw = mesh.areas < 0.0
    if cw.any():
        tri = tri.copy()
        tri[cw, 1], tri[cw, 2] = mesh.triangles[cw, 2], mesh.triangles[cw, 1]
        mesh = Mesh(points, tri)
    return mesh


# ------------------------------------------------------------------ checks
def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(p),) distance of each point to the nearest of the segments a[i]-b[i]."""
    d = b - a
    best = np.full(len(p), np.inf)
    for start in range(0, len(a), 256):  # blocks of segments bound the (points x segments) arrays
        aa, dd = a[start:start + 256], d[start:start + 256]
        w = p[:, None, :] - aa[None, :, :]
        t = np.clip((w * dd).sum(-1) / np.maximum((dd * dd).sum(-1), 1e-300), 0.0, 1.0)
        gap = w - t[..., None] * dd
        best = np.minimum(best, np.sqrt((gap * gap).sum(-1)).min(axis=1))
    return best


def check_output(start: Mesh, out: Mesh) -> dict:
    """Raise RuntimeError unless `out` is a valid mesh of the start's domain (see the
    module docstring); returns the measured area gap, boundary gap and corner count."""
    try:
        out.check()
    except Exception as exc:  # noqa: BLE001 - MeshTopologyError
        raise RuntimeError(f"bamg's mesh is not valid: {exc}") from None
    area0, area = float(start.areas.sum()), float(out.areas.sum())
    area_gap = abs(area - area0) / area0
    if area_gap > AREA_RTOL:
        raise RuntimeError(f"bamg's mesh has area {area!r}, the start {area0!r} "
                           f"(relative gap {area_gap:.3g})")
    extent = float(np.ptp(start.points, axis=0).max())
    be = start.boundary_edges
    ob = np.unique(out.boundary_edges)
    gap = _segment_distance(out.points[ob], start.points[be[:, 0]], start.points[be[:, 1]])
    if gap.max(initial=0.0) > BOUNDARY_RTOL * extent:
        worst = int(ob[np.argmax(gap)])
        raise RuntimeError(f"bamg's boundary vertex {worst} at {out.points[worst].tolist()} is "
                           f"{gap.max():.3g} off the start's boundary")
    corners = start.points[start.boundary_kind == 2]
    for c in corners:
        if not np.any(np.all(out.points == c, axis=1)):
            raise RuntimeError(f"bamg lost the corner {c.tolist()}")
    return {"area_gap": area_gap, "boundary_gap": float(gap.max(initial=0.0)),
            "corners": len(corners)}


# ------------------------------------------------------------------ run
def run_bamg(binary: str, start: Mesh, packed: np.ndarray, workdir: Path, *,
             ratio: float = 0.0) -> tuple[Mesh, float]:
    """Adapt `start` to the packed metric (xx, xy, yy) at its vertices with bamg, in
    `workdir`; returns (the checked output mesh, wall seconds of the bamg call).

    `ratio` is bamg's ``-ratio``: 0 (default) no smoothing of the metric; in [1.1, 10]
    bamg smooths it so that sizes grow by at most that factor (its gradation, for
    comparison with MMG2D's -hgrad only)."""
    workdir = Path(workdir)
    packed = np.asarray(packed, dtype=np.float64)
    if packed.shape != (start.n_points, 3):
        raise ValueError(f"packed metric has shape {packed.shape}, expected ({start.n_points}, 3)")
    write_bamg_mesh(start, workdir / "start.mesh")
    write_bamg_metric(workdir / "start.mtr", packed)
    for stale in ("out.mesh", "out.msh", "used.mtr"):
        (workdir / stale).unlink(missing_ok=True)
    predicted = predicted_triangles(start, unpack(packed))
    nbv = int(max(DEFAULT_NBV, 4 * predicted))
    cmd = [binary, "-v", "0", "-b", "start.mesh", "-M", "start.mtr",
           "-ratio", repr(float(ratio)), "-nbv", str(nbv),
           "-o", "out.mesh", "-omsh", "out.msh", "-oM", "used.mtr"]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, timeout=600)
    seconds = time.perf_counter() - t0
    if p.returncode != 0 or not (workdir / "out.msh").is_file():
        said = " ".join((p.stdout + " " + p.stderr).split())
        raise RuntimeError(f"bamg failed (exit {p.returncode}): {said[-300:]}")
    out = read_freefem_msh(workdir / "out.msh")
    if out.n_points >= nbv:
        raise RuntimeError(f"bamg reached its vertex cap -nbv {nbv}")
    check_output(start, out)
    return out, seconds


def metric_change(workdir: Path, packed: np.ndarray) -> float:
    """Largest relative change (per vertex, max |entry| scale) between the metric given
    to the last `run_bamg` in `workdir` and the one bamg used (its ``-oM`` file, printed
    with 6 significant digits, so ~5e-6 is no change)."""
    used = np.loadtxt(Path(workdir) / "used.mtr", skiprows=1, ndmin=2)
    packed = np.asarray(packed, dtype=np.float64)
    if used.shape != packed.shape:
        raise ValueError(f"bamg's metric has shape {used.shape}, the given {packed.shape}")
    return float((np.abs(used - packed).max(axis=1) / np.abs(packed).max(axis=1)).max())


if __name__ == "__main__":  # a smoke test: f2, 1000 triangles, one call
    import tempfile

    from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
    from anisoadapt.generators import rectangle
    from anisoadapt.metric import linf_metric
    from anisoadapt.tensor import pack

    binary = bamg_binary()
    if binary is None:
        raise SystemExit(why_no_bamg())
    f = Expression(F2)
    mesh = rectangle(*PAPER_DOMAIN, elements=1000)
    hessian = f.hessian(*mesh.points.T)
    packed = pack(linf_metric(mesh, hessian, 1000.0, gradation=None, sign_aware=False))
    with tempfile.TemporaryDirectory() as tmp:
        out, s = run_bamg(binary, mesh, packed, Path(tmp))
        print(f"{bamg_version()}: {out.n_triangles} triangles in {s:.3f} s, "
              f"metric change {metric_change(Path(tmp), packed):.2g}, {check_output(mesh, out)}")
