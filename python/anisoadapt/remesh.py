"""The Python face of the C++ remesher."""

from __future__ import annotations

import numpy as np

from anisoadapt import _core
from anisoadapt.domain import Domain
from anisoadapt.mesh import Mesh
from anisoadapt.metric import predicted_triangles, validate_metric
from anisoadapt.options import RemeshOptions
from anisoadapt.tensor import pack, unpack


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during `remesh`: the C++ loop stopped at the next safe point (within
    about 20 ms). `mesh` is the valid, unfinished mesh reached and `stats` its report."""

    def __init__(self, mesh: Mesh, stats: dict):
        super().__init__("remesh interrupted")
        self.mesh = mesh
        self.stats = stats


def remesh(mesh: Mesh, metric: np.ndarray, options: RemeshOptions | None = None, *,
           domain: Domain | None = None):
    """Adapt `mesh` to `metric` (split, collapse, swap, smooth until nothing changes).

    Parameters
    ----------
    mesh : Mesh
    metric : (n, 2, 2) or packed (n, 3) SPD metric at the vertices.
    options : RemeshOptions
    domain : the `Domain` the mesh lives on (`anisoadapt.domain`): its boundary vertices
        slide along their curves (corners stay), new ones are placed on the curves, edges
        whose chord strays from the curve by more than ``options.hausdorff`` (default 0.01
        times the domain's diameter) are split, interfaces between subdomains are kept, and
        the result carries the domain's labels (`Mesh.cell_labels`, `labelled_edges`,
        `edge_labels`) and the domain (`Mesh.domain`). Default: the mesh's own domain;
        without one, a mesh with labels is remeshed on the polygon of its boundary
        (`geometry_of`: straight curves between the vertices where it turns or its label
        changes) and keeps them; a mesh without labels slides its boundary vertices along
        its straight boundary segments, as the same polygon would. The result keeps the
        mesh's `Mesh.label_names`, and its `corners` and `required_vertices` that stay
        vertices (`Mesh.carry_from`: those on the boundary are corners of the polygon).

    Raises ValueError for an invalid metric, or one that asks for more than
    4 * options.max_vertices triangles (about twice the vertex cap); `Interrupted`
    (a KeyboardInterrupt carrying the valid mesh reached so far) on Ctrl-C.

    Returns
    -------
    mesh : Mesh
        The new mesh; ``point_data["metric"]`` holds the packed (n, 3) metric carried
        by its vertices (interpolated at new vertices as options.metric_interpolation
        says: linear by default).
    stats : dict
        Operation counts (and "history": per iteration [splits, collapses, swaps,
        smooths]), seconds per operation (and "reorder": from 32768 vertices on, the loop
        keeps its mesh in a Hilbert order for the cache and writes the result in that
        order; smaller meshes keep the id order), iterations, "converged", "stalled", "capped"
        (True when the vertex cap, options.max_vertices, stopped a split: the mesh may be
        coarser than the metric asks, and "converged" is then False), metric edge-length
        histogram (bins of 0.25 over [0, 3)), quality histogram (bins of 0.1), fraction
        of lengths in range; "parts", the number of parts remeshed (RemeshOptions.parts:
        1 for the serial loop). A partitioned call (parts > 1) sums the counts and
        operation seconds over its parts, and adds the wall-clock "seconds" of the
        "partition", the "parts", the "zone" and the "merge", "zone_triangles", and the
        segments (k, 4) (x0, y0, x1, y1) of its "cut_edges" (frozen while the parts ran)
        and "zone_edges" (the zone's border, frozen while it ran). "memory": the loop's
        mesh at its end, {"vertex_slots", "face_slots"} (CGAL's TDS keeps the most slots
        ever in use, ghosts included), "vertex_bytes", "face_bytes" (one slot's) and
        "side_bytes" (the per-vertex arrays beside it), summed over the parts and the zone.
    """
    options = options or RemeshOptions()
    m = check_request(mesh, metric, options)
    return finished(mesh, *_remesh_core(mesh, pack(m), options, domain))


def finished(mesh: Mesh, out: Mesh, stats: dict) -> tuple[Mesh, dict]:
    """remesh's (out, stats), `out` carrying what `mesh` keeps (`Mesh.carry_from`);
    `Interrupted` if the core was stopped by Ctrl-C."""
    out = out.carry_from(mesh)
    if stats["interrupted"]:
        raise Interrupted(out, stats)
    return out, stats


def check_request(mesh: Mesh, metric: np.ndarray, options: RemeshOptions) -> np.ndarray:
    """The metric (n, 2, 2) checked for `mesh` (`validate_metric`); ValueError if it asks for
    more than 4 * options.max_vertices triangles."""
    m = validate_metric(metric, mesh.n_points)
    t = mesh.triangles
    in_range = t.size and t.min() >= 0 and t.max() < mesh.n_points  # else C++ says what is wrong
    expected = predicted_triangles(mesh, m) if in_range else 0.0
    if not expected <= 4.0 * options.max_vertices:
        raise ValueError(
            f"the metric asks for about {expected:.3g} triangles, more than the "
            f"{options.max_vertices} vertices allowed (RemeshOptions.max_vertices)"
        )
    return m


def geometry_of(mesh: Mesh, domain: Domain | None = None) -> Domain | None:
    """The `Domain` that `remesh` keeps the mesh on: `domain`, else the mesh's own
    (`Mesh.domain`), else for a mesh with labels the polygon of its boundary and label
    interfaces (`Domain.from_mesh` with ridge angle 0: a corner wherever the boundary turns
    or the label changes, a Line between); None for a mesh with neither (the core then
    finds the same straight segments itself). A mesh with `Mesh.corners` or
    `required_vertices` counts as one with labels: they are corners of that polygon."""
    domain = mesh.domain if domain is None else domain
    if domain is None:
        kept = mesh.has_labels or len(mesh.kept_vertices)
        return Domain.from_mesh(mesh, ridge_angle=0.0) if kept else None
    if not isinstance(domain, Domain):
        raise ValueError(f"domain must be an anisoadapt Domain, got {type(domain).__name__}")
    return domain


def core_geometry(mesh: Mesh, domain: Domain, constrained: np.ndarray | None = None) -> dict:
    """The geometry arguments of the core's calls (`_core.remesh`, `split_edges`,
    `collapse_edges`, `Polisher`): the domain's curves, the constrained edges with their
    curves and the triangle labels. `constrained` (k, 2): the edges to keep on curves
    (default: the boundary edges, with the domain on their left, and the interface
    edges); a part of a mesh (a polishing window) passes its labelled edges, so that the
    edges where it was cut from the mesh stay frozen."""
    if constrained is None:
        constrained = mesh.boundary_edges
        if len(mesh.interface_edges):
            constrained = np.vstack([constrained, mesh.interface_edges])
    edge_curves = domain.assign_curves(mesh.points, constrained)
    return {"curves": domain.core_curves(), "edge_curves": edge_curves, "triangle_labels": mesh.cell_labels}


def labelled(points, triangles, metric, cell_labels, edge_curves, domain: Domain, point_data=None) -> Mesh:
    """The Mesh of a core call's output on `domain`: its labels from the returned triangle
    labels and (a, b, curve) rows."""
    return Mesh(points, triangles, point_data={**(point_data or {}), "metric": metric}, cell_labels=cell_labels,
                labelled_edges=edge_curves[:, :2], edge_labels=domain.curve_labels[edge_curves[:, 2]],
                domain=domain, label_names=domain.label_names)


def core_options(options: RemeshOptions, domain: Domain | None) -> _core.RemeshOptions:
    """`options` for the core; on a domain, hausdorff defaults to 0.01 times its diameter."""
    core = options.to_core()
    if domain is not None:
        core.hausdorff = 0.01 * domain.diameter if options.hausdorff is None else options.hausdorff
    return core


def core_mesh(result: tuple, domain: Domain | None) -> tuple[Mesh, dict]:
    """(Mesh, stats) of a core remesh's result: (points, triangles, metric, stats), and on a
    domain its (triangle labels, edge_curves) after them."""
    p, t, mm, stats, *geometry = result
    return (Mesh(p, t, point_data={"metric": mm}) if domain is None else labelled(p, t, mm, *geometry, domain)), stats


def _remesh_core(mesh: Mesh, packed: np.ndarray, options: RemeshOptions, domain: Domain | None):
    domain = geometry_of(mesh, domain)
    geometry = core_geometry(mesh, domain) if domain is not None else {}
    result = _core.remesh(mesh.points, mesh.triangles, packed, core_options(options, domain), **geometry)
    return core_mesh(result, domain)


__all__ = ["Interrupted", "check_request", "core_geometry", "core_mesh", "core_options", "finished", "geometry_of",
           "labelled", "remesh", "unpack"]
