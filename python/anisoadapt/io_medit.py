"""Medit ASCII ``.mesh`` files, read and written here (`anisoadapt.io.read_mesh` and
`write_mesh` call these), and the text helpers the ``.sol`` files share.

The sections, as MMG reads and writes them (MMG's ``MMG2D_loadMesh``/``MMG2D_saveMesh``):
``Vertices`` (coordinates and a reference a row), ``Corners`` and ``RequiredVertices``
(one 1-based vertex index a row), ``Edges`` and ``Triangles`` (1-based vertices and a
reference a row), ``RequiredEdges`` (one 1-based index into ``Edges`` a row: MMG keeps
those edges and makes their ends required vertices). Corners and required vertices become
`Mesh.corners` and `Mesh.required_vertices`; a required edge is read as its two ends'
required vertices (nothing in anisoadapt holds an edge fixed; logged), and is not
written. The other element sections (Quadrilaterals, Tetrahedra, ...) are read as meshio
cells (`Mesh.from_meshio` keeps only the triangles and edges), the remaining known
sections (Ridges, Normals, RequiredTriangles, ...) skipped.

Two sections are anisoadapt's own, those of a part of a distributed mesh
(`anisoadapt.parallel.write_part`): ``DistributedPart`` (one row: the part's 1-based
number, the number of parts, the vertices of the whole mesh; written when asked, read by
`part_header`) and ``GlobalVertexIds`` (one integer a row, each vertex's 1-based number
in the whole mesh, 1 to n over all parts), written for ``point_data["global_id"]``
(0-based) and read back into it. Other Medit readers skip or refuse the keywords.
"""

from __future__ import annotations

import io
import logging
import mmap
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import meshio
import numpy as np

from anisoadapt import _core

log = logging.getLogger("anisoadapt")

#: Rows formatted per `_core.text_rows` call by the Medit writers (bounds the temporary
#: string size).
ROWS_PER_BLOCK = 100_000

#: Element sections: keyword -> (meshio cell type, vertices per row; a reference follows).
ELEMENTS = {"Edges": ("line", 2), "Triangles": ("triangle", 3), "Quadrilaterals": ("quad", 4),
            "Tetrahedra": ("tetra", 4), "Prisms": ("wedge", 6), "Pyramids": ("pyramid", 5),
            "Hexahedra": ("hexahedron", 8), "Hexaedra": ("hexahedron", 8)}
#: Sections of one index a row that are read.
INDEX_LISTS = ("Corners", "RequiredVertices", "RequiredEdges")
#: anisoadapt's section of the vertices' 1-based numbers in the whole mesh (a part's file).
GLOBAL_IDS = "GlobalVertexIds"
#: anisoadapt's section of a part's place: one row, its 1-based number, the parts, the vertices in all.
PART = "DistributedPart"
#: Sections skipped: keyword -> numbers a row (0: the dimension).
SKIPPED = {"Ridges": 1, "RequiredTriangles": 1, "RequiredQuadrilaterals": 1, "RequiredTetrahedra": 1,
           "RequiredHexahedra": 1, "Normals": 0, "Tangents": 0, "NormalAtVertices": 2,
           "TangentAtVertices": 2, "NormalAtTriangleVertices": 3, "VertexOnGeometricVertex": 2,
           "VertexOnGeometricEdge": 3, "EdgeOnGeometricEdge": 2, "SubDomainFromMesh": 4}


def write_rows(fh, reals: np.ndarray, integers: np.ndarray, threads: int = 1) -> None:
    """Rows of `reals` (n, k) then `integers` (n, j) to the binary file `fh`, one line a
    row (`_core.text_rows`), a block at a time; with `threads` > 1 (0: every core) that
    many blocks are formatted at once, and written in order."""
    if not (isinstance(threads, (int, np.integer)) and threads >= 0):
        raise ValueError(f"threads must be an int >= 0 (0: every core), got {threads!r}")
    reals = np.ascontiguousarray(reals, dtype=np.float64)
    integers = np.ascontiguousarray(integers, dtype=np.int64)
    starts = range(0, len(reals), ROWS_PER_BLOCK)

    def block(start: int) -> bytes:
        return _core.text_rows(reals[start:start + ROWS_PER_BLOCK], integers[start:start + ROWS_PER_BLOCK])

    workers = min(len(starts), threads if threads > 0 else os.cpu_count() or 1)
    if workers <= 1:
        for start in starts:
            fh.write(block(start))
        return
    with ThreadPoolExecutor(workers) as pool:
        for wave in range(0, len(starts), workers):  # at most `workers` blocks held at once
            for text in pool.map(block, starts[wave:wave + workers]):
                fh.write(text)


def tokens(fh):
    """Whitespace-separated header tokens, line by line ('#' starts a comment)."""
    while True:
        line = fh.readline()
        if not line:
            return
        yield from line.split(b"#", 1)[0].split()


def read_numbers(fh, count: int, dtype=np.float64) -> np.ndarray:
    """Up to `count` whitespace-separated numbers from the binary file's position (fewer
    if the file or its numbers end first: at a word, the file is left at that word),
    parsed by the core (`_core.parse_numbers`) from a memory map of the file."""
    start = fh.tell()
    try:
        data = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except (ValueError, OSError, io.UnsupportedOperation):  # an empty file, a pipe, an in-memory file
        data, base = fh.read(), start
    else:
        base = 0
    try:
        values, end = _core.parse_numbers(data, start - base, count)
    finally:
        if isinstance(data, mmap.mmap):
            data.close()
    fh.seek(base + end)
    return values.astype(dtype)


def _refs(data: dict, name: str, n: int) -> np.ndarray:
    ref = data.get(name)
    if ref is not None:
        ref = np.asarray(ref)
        if ref.shape == (n,) and np.issubdtype(ref.dtype, np.integer):
            return ref.astype(np.int64)
    return np.ones(n, dtype=np.int64)


def write_medit(path: Path, mesh, threads: int = 1, part: tuple[int, int, int] | None = None) -> None:
    """Medit ASCII: coordinates in shortest exact round-trip form, 1-based indices; the
    corners and required vertices after the vertices (MMG's order), the labels as the
    triangles' references and an Edges section. `threads`: see `write_rows`. `part`
    (k, parts, vertices): the file is part k (0-based) of a distributed mesh of `parts`
    parts and `vertices` vertices in all, said in a ``DistributedPart`` section (one row:
    k + 1, parts, vertices) before the vertices (`part_header` reads it back)."""
    n, m, k = mesh.n_points, mesh.n_triangles, len(mesh.labelled_edges)
    refs = mesh.cell_labels if mesh.has_labels else _refs(mesh.cell_data, "medit:ref", m)
    with open(path, "wb") as fh:
        fh.write(b"MeshVersionFormatted 2\n\nDimension 2\n\n")
        if part is not None:
            fh.write(f"{PART}\n1\n{part[0] + 1} {part[1]} {part[2]}\n\n".encode())
        fh.write(f"Vertices\n{n}\n".encode())
        write_rows(fh, mesh.points, _refs(mesh.point_data, "medit:ref", n)[:, None], threads)
        for keyword, vertices in (("Corners", mesh.corners), ("RequiredVertices", mesh.required_vertices)):
            if len(vertices):
                fh.write(f"\n{keyword}\n{len(vertices)}\n".encode())
                write_rows(fh, np.zeros((len(vertices), 0)), vertices[:, None] + 1)
        if "global_id" in mesh.point_data:
            fh.write(f"\n{GLOBAL_IDS}\n{n}\n".encode())
            write_rows(fh, np.zeros((n, 0)), np.asarray(mesh.point_data["global_id"], np.int64)[:, None] + 1, threads)
        fh.write(f"\nTriangles\n{m}\n".encode())
        write_rows(fh, np.zeros((m, 0)), np.column_stack([mesh.triangles + 1, refs]), threads)
        if k:
            fh.write(f"\nEdges\n{k}\n".encode())
            write_rows(fh, np.zeros((k, 0)), np.column_stack([mesh.labelled_edges + 1, mesh.edge_labels]))
        fh.write(b"\nEnd\n")


class _Reader:
    """The tokens of a Medit file: words and integers from its lines, blocks of numbers
    read straight from the file (`read_numbers`)."""

    def __init__(self, fh, path: Path):
        self.fh, self.path, self.pending = fh, path, []

    def word(self) -> str | None:
        while not self.pending:
            line = self.fh.readline()
            if not line:
                return None
            self.pending = line.split(b"#", 1)[0].split()[::-1]
        return self.pending.pop().decode(errors="replace")

    def integer(self, what: str) -> int:
        tok = self.word()
        try:
            return int(tok)
        except (TypeError, ValueError):
            raise ValueError(f"{self.path}: expected {what}, got {tok!r}") from None

    def rows(self, keyword: str, width: int, dtype=np.int64) -> np.ndarray:
        """The (n, width) rows of a section whose count comes next."""
        n = self.integer(f"the number of {keyword}")
        if n < 0:
            raise ValueError(f"{self.path}: {keyword} announces {n} rows")
        head = [self.pending.pop() for _ in range(min(len(self.pending), n * width))]
        try:
            head = [float(tok) for tok in head]
        except ValueError:
            raise ValueError(f"{self.path}: {keyword}: expected numbers, got {b' '.join(head)!r}") from None
        data = np.concatenate([np.asarray(head).astype(dtype), read_numbers(self.fh, n * width - len(head), dtype)])
        if data.size != n * width:
            raise ValueError(f"{self.path}: {keyword} announces {n} rows of {width} numbers, found "
                             f"{data.size} numbers")
        return data.reshape(n, width)


def read_medit(path: Path) -> tuple[meshio.Mesh, dict]:
    """(meshio.Mesh, {"corners", "required_vertices"}: 0-based vertex indices) of an ASCII
    Medit file; the ends of its required edges join its required vertices.

    Raises ValueError naming the problem: an unknown keyword, a section shorter than it
    announces, no Vertices, a corner, required vertex or required edge that indexes no
    vertex or edge of the file."""
    with open(path, "rb") as fh:
        r = _Reader(fh, path)
        dim, points, cells, cell_refs, lists = None, None, [], [], {}
        while (keyword := r.word()) not in (None, "End"):
            if keyword == "MeshVersionFormatted":
                r.integer("the format version")
            elif keyword == "Dimension":
                dim = r.integer("the dimension")
            elif keyword == "Vertices":
                if dim not in (2, 3):
                    raise ValueError(f"{path}: Vertices before a Dimension of 2 or 3 (got {dim})")
                points = r.rows(keyword, dim + 1, np.float64)
            elif keyword in ELEMENTS:
                kind, width = ELEMENTS[keyword]
                rows = r.rows(keyword, width + 1)
                cells.append((kind, rows[:, :width] - 1))
                cell_refs.append(rows[:, width])
            elif keyword == GLOBAL_IDS:
                ids = r.rows(keyword, 1, np.float64)[:, 0]
                if not np.all(ids == np.floor(ids)):
                    raise ValueError(f"{path}: {GLOBAL_IDS} has a number that is not an integer")
                lists[keyword] = ids.astype(np.int64) - 1
            elif keyword in INDEX_LISTS:
                lists[keyword] = r.rows(keyword, 1)[:, 0] - 1
            elif keyword == PART:
                r.rows(keyword, 3)  # (read by part_header)
            elif keyword in SKIPPED:
                r.rows(keyword, SKIPPED[keyword] or (dim or 2), np.float64)
            elif keyword in ("Identifier", "Geometry"):
                if r.pending:  # the rest of its line, else the next line
                    r.pending.clear()
                else:
                    fh.readline()
            else:
                raise ValueError(f"{path}: unknown Medit keyword {keyword!r}")
    if points is None:
        raise ValueError(f"{path}: no Vertices section")
    n = len(points)
    for keyword in ("Corners", "RequiredVertices"):
        _check_indices(path, keyword, lists.get(keyword, np.zeros(0, np.int64)), n, "vertex")
    required = [lists.get("RequiredVertices", np.zeros(0, np.int64))]
    if "RequiredEdges" in lists:
        edges = next((c for kind, c in cells if kind == "line"), np.zeros((0, 2), np.int64))
        _check_indices(path, "RequiredEdges", lists["RequiredEdges"], len(edges), "edge")
        required.append(edges[lists["RequiredEdges"]].ravel())
        log.warning("%s: %d required edges read as their ends' required vertices (the edges themselves "
                    "are not kept)", path, len(lists["RequiredEdges"]))
    point_data = {"medit:ref": points[:, dim].astype(np.int64)}
    if GLOBAL_IDS in lists:
        ids = lists[GLOBAL_IDS]
        if len(ids) != n:
            raise ValueError(f"{path}: {GLOBAL_IDS} has {len(ids)} rows for {n} vertices")
        if n and ids.min() < 0:
            raise ValueError(f"{path}: {GLOBAL_IDS} has a number below 1")
        point_data["global_id"] = ids
    m = meshio.Mesh(points[:, :dim], cells, point_data=point_data, cell_data={"medit:ref": cell_refs})
    return m, {"corners": lists.get("Corners", np.zeros(0, np.int64)),
               "required_vertices": np.concatenate(required)}


def part_header(path: Path) -> tuple[int, int, int] | None:
    """(k, parts, vertices) of a part's ``DistributedPart`` section (k 0-based), read from
    the file's first lines (the section comes before the vertices); None if it has none.
    ValueError for a section that is not one row of three positive integers, k <= parts."""
    with open(path, "rb") as fh:
        r = _Reader(fh, path)
        while (keyword := r.word()) not in (None, "End", "Vertices"):
            if keyword == PART:
                row = r.rows(keyword, 3)
                if len(row) != 1 or row.min() < 1 or row[0, 0] > row[0, 1]:
                    raise ValueError(f"{path}: {PART} must be one row: the part's number (1 to the parts), "
                                     f"the parts, the vertices in all; got {row.tolist()}")
                return int(row[0, 0]) - 1, int(row[0, 1]), int(row[0, 2])
            if keyword in ("MeshVersionFormatted", "Dimension"):
                r.integer(keyword)
    return None


def _check_indices(path: Path, keyword: str, indices: np.ndarray, count: int, what: str) -> None:
    bad = np.flatnonzero((indices < 0) | (indices >= count))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{path}: {keyword} entry {i + 1} is {what} {indices[i] + 1}, expected 1 to {count} "
                         f"(the file's {what} count)")
