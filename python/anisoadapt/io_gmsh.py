"""Gmsh ``.msh`` files written and read here beside meshio: the 4.1 binary writer for a
mesh with labels, and the physical names ($PhysicalNames) of a file.

$PhysicalNames (``dim tag "name"`` lines) stands after $MeshFormat, in text in binary
files too, in both 2.2 and 4.1. meshio's readers keep it as ``field_data`` {name: [tag,
dim]}, which keeps one (dim, tag) per name: `physical_names` reads every line.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from meshio.gmsh.common import _write_data  # meshio's $NodeData / $ElementData writer

from anisoadapt.mesh import present_names
from anisoadapt.mesh_arrays import padding

_C_INT, _C_SIZE = np.dtype(np.int32), np.dtype(np.uint64)
_NAME = re.compile(rb'\s*(-?\d+)\s+(-?\d+)\s+"([^"]*)"\s*')
#: Sections after which a file has no $PhysicalNames any more.
_BODY = (b"$Entities", b"$PartitionedEntities", b"$Nodes", b"$Elements")


def physical_names(path: Path) -> dict:
    """{(dim, tag): name} of the $PhysicalNames of a Gmsh file, curves and surfaces (dims 1
    and 2); empty without the section. Raises ValueError naming a line that is not
    ``dim tag "name"`` or a section shorter than its count."""
    with open(path, "rb") as fh:
        for line in fh:
            line = line.strip()
            if line in _BODY:
                return {}
            if line == b"$PhysicalNames":
                break
        else:
            return {}
        count = fh.readline().strip()
        if not count.isdigit():
            raise ValueError(f"{path}: $PhysicalNames: expected the number of names, got {count[:40]!r}")
        names = {}
        for k in range(int(count)):
            line = fh.readline()
            match = _NAME.fullmatch(line)
            if match is None:
                raise ValueError(f"{path}: $PhysicalNames entry {k + 1} of {int(count)} is {line[:80]!r}, "
                                 'expected dim tag "name"')
            dim, tag = int(match[1]), int(match[2])
            if dim in (1, 2):
                names[dim, tag] = match[3].decode("utf-8", errors="replace")
    return names


def names_block(mesh) -> bytes:
    """The $PhysicalNames section of the names of the labels `mesh` has (empty without)."""
    names = sorted(present_names(mesh).items())
    if not names:
        return b""
    rows = "".join(f'{dim} {label} "{name}"\n' for (dim, label), name in names)
    return f"$PhysicalNames\n{len(names)}\n{rows}$EndPhysicalNames\n".encode()


def write_gmsh41(path: Path, mesh) -> None:
    """Gmsh 4.1 binary (8-byte size_t) with one entity per label and dimension, in the
    physical group of its label, the elements grouped by label (element tags in file
    order, so that the ElementData of Gmsh and of meshio agree), the names of the
    labels as $PhysicalNames (`names_block`). All nodes in one block on the first
    surface; point and cell data as NodeData / ElementData (cell data padded on the
    lines, as in `Mesh.to_meshio`)."""
    for name, labels in (("cell_labels", mesh.cell_labels), ("edge_labels", mesh.edge_labels)):
        if len(labels) and (labels.min() < -(2**31) or labels.max() >= 2**31):
            raise ValueError(f"cannot write {path}: Gmsh stores labels as 32-bit integers, {name} "
                             f"are in [{labels.min()}, {labels.max()}]")
    blocks = []  # (dim, entity tag, gmsh element type, label, element indices)
    for dim, kind, labels in ((2, 2, mesh.cell_labels), (1, 1, mesh.edge_labels)):
        order = np.argsort(labels, kind="stable")
        values, starts = np.unique(labels[order], return_index=True)
        for tag, (value, rows) in enumerate(zip(values, np.split(order, starts[1:]), strict=True), start=1):
            blocks.append((dim, tag, kind, int(value), rows))
    conn = {2: mesh.triangles, 1: mesh.labelled_edges}
    p3 = np.column_stack([mesh.points, np.zeros(mesh.n_points)])
    with open(path, "wb") as fh:
        fh.write(b"$MeshFormat\n4.1 1 8\n")
        np.array([1], dtype=_C_INT).tofile(fh)
        fh.write(b"\n$EndMeshFormat\n" + names_block(mesh) + b"$Entities\n")
        curves = [b for b in blocks if b[0] == 1]
        np.array([0, len(curves), len(blocks) - len(curves), 0], dtype=_C_SIZE).tofile(fh)
        for dim, tag, _, label, rows in curves + [b for b in blocks if b[0] == 2]:
            box = p3[conn[dim][rows].ravel()]
            np.array([tag], dtype=_C_INT).tofile(fh)
            np.concatenate([box.min(axis=0), box.max(axis=0)]).tofile(fh)
            np.array([1], dtype=_C_SIZE).tofile(fh)
            np.array([label], dtype=_C_INT).tofile(fh)
            np.array([0], dtype=_C_SIZE).tofile(fh)  # no bounding entities
        n = mesh.n_points
        fh.write(b"\n$EndEntities\n$Nodes\n")
        np.array([1, n, 1, n], dtype=_C_SIZE).tofile(fh)
        np.array([2, 1, 0], dtype=_C_INT).tofile(fh)
        np.array([n], dtype=_C_SIZE).tofile(fh)
        np.arange(1, n + 1, dtype=_C_SIZE).tofile(fh)
        p3.tofile(fh)
        total = mesh.n_triangles + len(mesh.labelled_edges)
        fh.write(b"\n$EndNodes\n$Elements\n")
        np.array([len(blocks), total, 1, total], dtype=_C_SIZE).tofile(fh)
        first = 1
        for dim, tag, kind, _, rows in blocks:
            np.array([dim, tag, kind], dtype=_C_INT).tofile(fh)
            np.array([len(rows)], dtype=_C_SIZE).tofile(fh)
            tags = np.arange(first, first + len(rows))
            np.column_stack([tags, conn[dim][rows] + 1]).astype(_C_SIZE).tofile(fh)
            first += len(rows)
        fh.write(b"\n$EndElements\n")
        for name, values in mesh.point_data.items():
            if not name.startswith("gmsh:"):
                _write_data(fh, "NodeData", name, np.asarray(values), True)
        file_order = [(dim, rows) for dim, _, _, _, rows in blocks]
        k = len(mesh.labelled_edges)
        for name, values in mesh.cell_data.items():
            if name in ("gmsh:physical", "gmsh:geometrical", "cell_tags"):
                continue
            values = np.asarray(values)
            rows = {2: values, 1: padding(values, k)}
            _write_data(fh, "ElementData", name, np.concatenate([rows[d][r] for d, r in file_order]), True)
