"""Mesh and metric files.

Meshes go through meshio (``.vtu``, Gmsh ``.msh``, Medit ``.meshb`` and the other
formats meshio knows), with these exceptions:

* Medit ASCII ``.mesh`` is read and written here (`anisoadapt.io_medit`): meshio 5.3
  formats it one row at a time in Python, far too slow for large meshes (the C++ core's
  `_core.text_rows` formats each block of rows, shortest round-trip reals, as ``repr``),
  and its reader drops the ``Corners`` and ``RequiredVertices`` and refuses
  ``RequiredEdges``.
* Gmsh ``.msh`` is written as Gmsh 4.1 *binary*: meshio 5.3.5's ASCII Gmsh writers
  format point and cell data with ``repr`` and write ``np.float64(1.0)`` under numpy 2,
  which no reader can parse back. A mesh with labels is written here (meshio 5.3's 4.1
  writer derives the entities from the nodes' classification, which cannot give each
  label an entity on a coarse mesh). The physical names ($PhysicalNames) are read here
  (`anisoadapt.io_gmsh`), all of them: meshio's ``field_data`` keeps one label a name.

Labels (`Mesh.cell_labels`, `Mesh.labelled_edges`/`edge_labels`), by format:

* Medit ``.mesh``/``.meshb``: the triangles' references and an ``Edges`` section of the
  labelled edges with their references (what MMG reads and writes). ``.mesh`` also
  holds `Mesh.corners` and `Mesh.required_vertices` (``Corners``, ``RequiredVertices``).
* Gmsh ``.msh`` 4.1: one surface entity per triangle label and one curve entity per
  edge label, each in the physical group of its label (``gmsh:physical``; entity tags
  1, 2, ... per dimension are ``gmsh:geometrical``), line elements for the labelled
  edges. Elements are grouped by label, as Gmsh writes them: a mesh whose labels are
  not sorted reads back with its triangles (and their cell data) reordered, stably.
  Gmsh 2.2 (``file_format="gmsh22"``, meshio's binary writer): ``gmsh:physical`` and
  ``gmsh:geometrical`` both the label, per element, in the mesh's order; with labelled
  edges, without the cell data fields (meshio 5.3.5 cannot read those back). Both
  versions store `Mesh.label_names` as the physical groups' names ($PhysicalNames), for
  the labels the mesh has.
* ``.vtu`` and the other formats: the cell-data field ``"label"`` on the triangles and
  on "line" cells of the labelled edges.

A mesh without labels (`Mesh.has_labels` false) is written as before labels existed.

Metrics are (n, 2, 2) symmetric positive definite arrays in the API; in files they are
packed (n, 3) in the order (xx, xy, yy), Medit's symmetric-tensor order (m11, m12, m22).
A metric file is one of

* Medit ``.sol`` (``SolAtVertices``, one solution per vertex: a symmetric tensor, type 3,
  or, as MMG accepts, a scalar size h, type 1, read as the isotropic metric I / h^2);
* ``.npy``: an (n, 3) packed or (n, 2, 2) array;
* any mesh file whose point data has a field ``"metric"`` of shape (n, 3).
"""

from __future__ import annotations

import contextlib
import io as _io
import logging
from pathlib import Path

import meshio
import numpy as np

from anisoadapt.io_gmsh import physical_names, write_gmsh41
from anisoadapt.io_medit import read_medit, read_numbers, tokens, write_medit, write_rows
from anisoadapt.mesh import Mesh
from anisoadapt.metric import validate_metric
from anisoadapt.tensor import pack

log = logging.getLogger("anisoadapt")

__all__ = ["read_mesh", "write_mesh", "read_metric", "write_metric", "read_sol", "write_sol"]


def _suffix(path) -> str:
    return Path(path).suffix.lower()


def _existing(path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    return p


def _meshio_read(path):
    """meshio.read, with what meshio prints (warnings, and its reasons before it calls
    sys.exit on an unreadable file) captured: logged, or made the ValueError's message."""
    p = _existing(path)
    printed = _io.StringIO()
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
            m = meshio.read(p)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - ReadError, ValueError, KeyError, exit(1)...
        said = " ".join(printed.getvalue().split())
        detail = " ".join(str(exc).split()) if not isinstance(exc, SystemExit) else ""
        detail = "; ".join(d for d in (detail, said) if d) or type(exc).__name__
        raise ValueError(f"cannot read {p}: {detail}") from None
    said = " ".join(printed.getvalue().split())
    if said:
        log.warning("meshio, reading %s: %s", p, said)
    return m


# ------------------------------------------------------------------ meshes
def read_mesh(path) -> Mesh:
    """Read the triangles of a mesh file (any meshio format) as a `Mesh`.

    Points with a third coordinate must all lie in one plane z = constant (VTK files
    store z = 0). Clockwise triangles are turned counter-clockwise (formats do not agree
    on orientation); point and cell data of the triangles are kept (fields such as
    ``"metric"`` or ``"error"``, the vertices' ``medit:ref``). The labels are read into
    `Mesh.cell_labels` and `Mesh.labelled_edges`/`edge_labels` from the first of
    ``medit:ref``, ``gmsh:physical``, ``gmsh:geometrical``, ``label`` in the file's
    cell data (see `Mesh.from_meshio`), the line elements giving the labelled edges.
    Medit ``.mesh``: ``Corners`` and ``RequiredVertices`` give `Mesh.corners` and
    `Mesh.required_vertices` (the ends of ``RequiredEdges`` join the required vertices:
    `anisoadapt.io_medit`). Gmsh ``.msh`` with physical groups: their $PhysicalNames
    give `Mesh.label_names`.

    Raises FileNotFoundError for a missing file and ValueError for a file meshio (or the
    Medit reader) cannot read, one without triangles, a non-planar mesh, or a corner,
    required vertex or required edge that indexes no vertex or edge of the file.
    """
    suffix, extra = _suffix(path), {}
    if suffix == ".mesh":
        m, extra = read_medit(_existing(path))
    else:
        m = _meshio_read(path)
    if suffix == ".msh" and "gmsh:physical" in m.cell_data:
        extra = {"label_names": physical_names(_existing(path))}
    if m.points.ndim != 2 or m.points.shape[1] not in (2, 3):
        raise ValueError(f"{path}: points have shape {m.points.shape}, expected (N, 2) or (N, 3)")
    if m.points.shape[1] == 3 and len(m.points):
        z = m.points[:, 2]
        if not np.all(z == z[0]):
            raise ValueError(
                f"{path}: the mesh is not planar (z in [{z.min():.6g}, {z.max():.6g}]); "
                "only 2D meshes in a plane z = constant are supported"
            )
    try:
        mesh = Mesh.from_meshio(m)
        mesh = mesh.replace(**extra) if extra else mesh
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    clockwise = mesh.areas < 0.0
    if clockwise.any():
        t = mesh.triangles.copy()
        t[clockwise, 1], t[clockwise, 2] = mesh.triangles[clockwise, 2], mesh.triangles[clockwise, 1]
        mesh = mesh.replace(triangles=t)
    return mesh


def write_mesh(mesh: Mesh, path, file_format: str | None = None, *, threads: int = 1, **kwargs) -> None:
    """Write `mesh` with its point and cell data and labels; the format follows the
    suffix unless `file_format` (a meshio format name) is given.

    ``.mesh``: Medit ASCII (vertex references from ``point_data["medit:ref"]``, 1 where
    absent; triangle references the `cell_labels` for a mesh with labels, else
    ``cell_data["medit:ref"]`` or 1; an ``Edges`` section of the labelled edges; other
    fields cannot be stored in Medit, write the metric with `write_metric`; ``Corners``
    and ``RequiredVertices`` sections of `Mesh.corners` and `required_vertices`).
    ``.msh``: Gmsh 4.1 binary (``file_format="gmsh22"``: Gmsh 2.2 binary), with the
    `label_names` of its labels as $PhysicalNames. `threads` (Medit only): format the text
    on that many threads (0: every core; the same bytes). Anything else:
    meshio's writer for the suffix (``.vtu`` and other VTK formats with z = 0), labels
    as the cell data ``"label"``. `kwargs` go to meshio's writer. The module docstring
    says how each format stores the labels.
    """
    suffix = _suffix(path)
    if file_format is None and suffix == ".mesh":
        write_medit(Path(path), mesh, threads)
        return
    if file_format is None and suffix == ".msh":
        file_format = "gmsh"
        kwargs.setdefault("binary", True)
    if file_format == "gmsh" and kwargs.get("binary", True) and mesh.has_labels:
        write_gmsh41(Path(path), mesh)
        return
    m = mesh.to_meshio_for(Path(path).suffix, file_format)
    try:
        m.write(path, file_format=file_format, **kwargs)
    except OSError:
        raise
    except Exception as exc:  # noqa: BLE001 - meshio: ReadError for an unknown suffix, KeyError, ValueError
        detail = " ".join(str(exc).split())
        raise ValueError(f"cannot write {path}: {detail}") from None








# ------------------------------------------------------------------ Medit .sol
def write_sol(path, packed: np.ndarray, threads: int = 1) -> None:
    """Medit .sol with one symmetric 2x2 tensor per vertex (type 3), order m11 m12 m22.

    `packed` is the (n, 3) metric (xx, xy, yy), written as is (see `write_metric` for
    a validated write); `threads` as for `write_mesh`.
    """
    packed = np.asarray(packed, dtype=np.float64)
    if packed.ndim != 2 or packed.shape[1] != 3:
        raise ValueError(f"packed metric has shape {packed.shape}, expected (N, 3)")
    with open(path, "wb") as fh:
        fh.write(f"MeshVersionFormatted 2\n\nDimension 2\n\nSolAtVertices\n{len(packed)}\n1 3\n\n".encode())
        write_rows(fh, packed, np.zeros((len(packed), 0), dtype=np.int64), threads)
        fh.write(b"\nEnd\n")






_SOL_SIZE = {1: 1, 2: 2, 3: 3}  # scalar, vector, symmetric tensor (2D)


def _sol_section(p: Path, fh):
    """(n, values per vertex, data (n * values,)) of the open .sol file's SolAtVertices
    section, after checking the header before it."""
    dim = None
    words = tokens(fh)

    def integer(what: str) -> int:
        tok = next(words, None)
        try:
            return int(tok)
        except (TypeError, ValueError):
            raise ValueError(f"{p}: expected {what}, got {tok!r}") from None

    for tok in words:
        key = tok.decode(errors="replace")
        if key == "MeshVersionFormatted":
            integer("the format version")
        elif key == "Dimension":
            dim = integer("the dimension")
            if dim != 2:
                raise ValueError(f"{p}: dimension {dim}, only 2D solutions are supported")
        elif key == "SolAtVertices":
            n = integer("the number of vertices")
            kinds = [integer("a solution type") for _ in range(integer("the number of solutions"))]
            if len(kinds) != 1 or kinds[0] not in (1, 3):
                raise ValueError(
                    f"{p}: solution types {kinds}; expected one symmetric tensor (type 3) "
                    "or one scalar size (type 1) per vertex"
                )
            size = _SOL_SIZE[kinds[0]]
            data = read_numbers(fh, n * size)
            if data.size != n * size:
                raise ValueError(
                    f"{p}: SolAtVertices announces {n} vertices x {size} values, "
                    f"found {data.size} numbers"
                )
            break
        elif key == "End":
            break
        else:
            raise ValueError(f"{p}: unexpected keyword {key!r} (expected SolAtVertices)")
    else:
        key = None
    if key != "SolAtVertices":
        raise ValueError(f"{p}: no SolAtVertices section")
    if dim is None:
        raise ValueError(f"{p}: no Dimension before SolAtVertices")
    return n, size, data


def read_sol(path) -> np.ndarray:
    """Read a Medit .sol file of one solution per vertex as a packed (n, 3) metric.

    A symmetric tensor (type 3) is returned as is, (m11, m12, m22) = (xx, xy, yy); a
    scalar (type 1) is a size h, returned as the isotropic metric I / h^2 (MMG's
    reading). Not validated for SPD-ness (see `read_metric`).

    Raises ValueError for a file that is not a 2D ``SolAtVertices`` file with one
    tensor or scalar per vertex, for a data count different from the announced one,
    and for scalar sizes that are not positive.
    """
    p = _existing(path)
    with open(p, "rb") as fh:
        n, size, data = _sol_section(p, fh)
    if size == 3:
        return data.reshape(n, 3)
    h = data
    bad = np.flatnonzero(~(np.isfinite(h) & (h > 0.0)))
    if bad.size:
        raise ValueError(f"{p}: size at vertex {int(bad[0])} is {h[bad[0]]}, sizes must be > 0")
    inv = 1.0 / (h * h)
    return np.column_stack([inv, np.zeros(n), inv])


# ------------------------------------------------------------------ metrics
def read_metric(path, n_points: int | None = None) -> np.ndarray:
    """Read a metric file (``.sol``, ``.npy`` or a mesh file with point data ``"metric"``).

    Parameters
    ----------
    path : str or Path
    n_points : int, optional
        Number of vertices of the mesh the metric belongs to; a file with another count
        is refused.

    Returns
    -------
    metric : (n, 2, 2) float64, validated symmetric positive definite.

    Raises
    ------
    FileNotFoundError, or ValueError naming the file and the problem (count, shape, the
    first vertex whose tensor is not finite, symmetric or positive definite).
    """
    suffix = _suffix(path)
    if suffix == ".sol":
        m = read_sol(path)
    elif suffix == ".npy":
        try:
            m = np.load(_existing(path), allow_pickle=False)
        except ValueError as exc:
            raise ValueError(f"cannot read {path}: {exc}") from None
    else:
        data = _meshio_read(path).point_data
        if "metric" not in data:
            fields = ", ".join(data) or "none"
            raise ValueError(f"{path} has no point data 'metric' (point data: {fields})")
        m = data["metric"]
    m = np.asarray(m, dtype=np.float64)
    if n_points is not None and len(m) != n_points:
        raise ValueError(f"{path} has a metric for {len(m)} vertices, the mesh has {n_points}")
    try:
        return validate_metric(m, len(m))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def write_metric(path, metric: np.ndarray, mesh: Mesh | None = None, *, threads: int = 1) -> None:
    """Write a metric (validated first): ``.sol`` (Medit, type 3; `threads` as for
    `write_mesh`), ``.npy`` (packed (n, 3)), or a mesh file carrying it as point data
    ``"metric"`` (needs `mesh`)."""
    n = len(metric) if mesh is None else mesh.n_points
    packed = pack(validate_metric(metric, n))
    suffix = _suffix(path)
    if suffix == ".sol":
        write_sol(path, packed, threads)
    elif suffix == ".npy":
        np.save(path, packed)
    else:
        if mesh is None:
            raise ValueError(f"writing a metric to {path} needs the mesh (.sol or .npy do not)")
        if suffix == ".mesh":
            raise ValueError(f"{path}: a Medit .mesh cannot hold a metric; use a .sol file")
        write_mesh(mesh.replace(point_data={**mesh.point_data, "metric": packed}), path)
