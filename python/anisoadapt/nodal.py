"""Functions given by nodal values on a mesh (data with no formula, e.g. a PDE solution).

`NodalFunction(mesh, values)` is a callable f(x, y), the piecewise-linear (P1) interpolant
of the values, evaluated by point location in `mesh` (the C++ bucket-grid locator). It can
be passed wherever a function is expected, in particular to `anisoadapt.adapt.adapt`:

    >>> from anisoadapt.adapt import adapt
    >>> from anisoadapt.nodal import NodalFunction
    >>> u = NodalFunction(data_mesh, data_values)            # doctest: +SKIP
    >>> res = adapt(u, mesh=start_mesh, elements=4000)       # doctest: +SKIP

`start_mesh` is any mesh of the data's domain: the data mesh itself when it is of the
size of the target (a PDE solution, as in examples/boundary_layer.py), a coarser one when
the data mesh is much finer (remeshing starts from it). Each adaptation iteration then
takes as nodal values on the new mesh the P1 interpolant of the data at the new vertices,
recovers the Hessian from them, and measures the error against the data's interpolant.
"""

from __future__ import annotations

import numpy as np

from anisoadapt.mesh import Mesh
from anisoadapt.transfer import _OUTSIDE, TOLERANCE, interpolate, locator

__all__ = ["NodalFunction"]


def _tolerance(mesh: Mesh) -> float:
    """The default snapping tolerance of a data mesh (see `NodalFunction`)."""
    if mesh.domain is None:
        return TOLERANCE
    chord = mesh.domain.fit(mesh)["hausdorff"]
    diagonal = float(np.hypot(*np.ptp(mesh.points, axis=0)))
    return max(TOLERANCE, 1.01 * chord / diagonal)


class NodalFunction:
    """The P1 interpolant of nodal `values` on `mesh`, as a callable f(x, y).

    Parameters
    ----------
    mesh : Mesh
        The data mesh (counter-clockwise triangles, any polygonal domain, holes allowed).
    values : (n_points,) array_like
        Finite nodal values, one per mesh point.
    outside : {"raise", "nearest", "nan"}
        What a point outside the data mesh (farther than `tolerance` times its
        bounding-box diagonal) gets: ValueError (default), the value at the nearest point
        of the mesh, or NaN.
    tolerance : float, optional
        Relative snapping distance of the point locator (points on edges or off the
        boundary by rounding are snapped to the nearest triangle). Default: 1e-9; for a
        mesh on a curved `Domain` (``mesh.domain``), at least the largest distance of its
        boundary chords to the curves (`Domain.fit`) relative to the bounding-box
        diagonal, so that the points of the true domain between a chord and its curve,
        which finer meshes of the domain reach, get the value at the nearest point of the
        chord.

    Notes
    -----
    Transfer error. The data is known only through its interpolant u_h on the data mesh,
    so everything downstream (the Hessian recovered on each new mesh, the measured error,
    the polishing) sees u_h, not the underlying u. On a data mesh of size h, u - u_h is of
    order h^2 |H(u)|: at most max |H| r_K^2 / 2 on a triangle K, r_K the radius of its
    smallest enclosing circle (|H| h^2 / 4 on a structured grid of right triangles with
    legs h). It adds to the adapted mesh's own error: the error against u is at most the
    error against u_h plus max |u - u_h|, and the adaptation also steers by u_h's Hessian.

    ``benchmarks/nodal.py`` measures that bias on data grids of several sizes; beyond it
    the outcome is sensitive to rounding (which of two triangles sharing an edge the
    locator returns for a point on it). Rule of thumb: keep max |u - u_h| below about 15%
    of the error aimed at, i.e. the data mesh a few times finer than the adapted mesh
    where u varies most.
    """

    def __init__(self, mesh: Mesh, values, outside: str = "raise", tolerance: float | None = None):
        if not isinstance(mesh, Mesh):
            raise ValueError(f"mesh must be an anisoadapt.mesh.Mesh, got {type(mesh).__name__}")
        if outside not in _OUTSIDE:
            raise ValueError(f"outside must be one of {_OUTSIDE}, got {outside!r}")
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (mesh.n_points,):
            raise ValueError(f"values has shape {v.shape}, expected ({mesh.n_points},): one per mesh point")
        if not np.isfinite(v).all():
            bad = int(np.flatnonzero(~np.isfinite(v))[0])
            raise ValueError(f"values[{bad}] is not finite: {v[bad]}")
        v = v.copy()
        v.setflags(write=False)
        self.mesh = mesh
        self.values = v
        self.outside = outside
        self._locator = locator(mesh, _tolerance(mesh) if tolerance is None else tolerance)

    def __call__(self, x, y) -> np.ndarray:
        """Evaluate at points (x, y): arrays of any (broadcastable) shape -> that shape."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        points = np.column_stack([x.ravel(), y.ravel()])
        out = interpolate(self.mesh, self.values, points, outside=self.outside, locate=self._locator)
        return out.reshape(x.shape)

    def __repr__(self) -> str:
        return f"NodalFunction({self.mesh.n_points} points, {self.mesh.n_triangles} triangles)"
