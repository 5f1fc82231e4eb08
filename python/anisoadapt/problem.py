"""The function `adapt` adapts to, and how its Hessian is had at a mesh's vertices."""

from __future__ import annotations

import os

import numpy as np

from anisoadapt.error import interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.mesh import Mesh
from anisoadapt.norms import check_norm
from anisoadapt.recovery import METHODS, recover_hessian


class Problem:
    """f(x, y) (a callable, or an expression string parsed as an `Expression`) with its
    Hessian: "recovered" from the nodal values of f (`recovery` method), "exact" (the
    `hessian` method of f, e.g. an `Expression`), or a callable hessian(x, y) -> (n, 2, 2);
    its interpolation error is measured in `norm` (`anisoadapt.interpolation_error`, sampling
    order `order` for L-infinity, on `threads` threads when f is thread-safe: 0 every
    core; the quadratic recovery on as many). Raises ValueError for a bad argument."""

    def __init__(self, f, hessian="recovered", recovery: str = "quadratic", norm=np.inf, order: int = 16,
                 threads: int = 1):
        if isinstance(f, str):
            f = Expression(f)
        if not callable(f):
            raise ValueError(f"f must be a callable f(x, y) or an expression string, got {type(f).__name__}")
        if isinstance(hessian, str) and hessian == "exact":
            exact = getattr(f, "hessian", None)
            if not callable(exact):
                raise ValueError(
                    "hessian='exact' needs f with a hessian(x, y) method (an Expression); "
                    f"{type(f).__name__} has none"
                )
            hessian = exact
        if not callable(hessian) and not (isinstance(hessian, str) and hessian == "recovered"):
            raise ValueError(f"hessian must be 'recovered', 'exact' or a callable, got {hessian!r}")
        if recovery not in METHODS:
            raise ValueError(f"recovery must be one of {', '.join(map(repr, METHODS))}, got {recovery!r}")
        self.f, self.exact, self.recovery = f, hessian if callable(hessian) else None, recovery
        self.norm, self.order = check_norm(norm), order
        self.threads = threads if threads > 0 else os.cpu_count() or 1

    def error(self, mesh: Mesh) -> tuple[float, np.ndarray]:
        """(global error, (m,) per-triangle contributions) of f's interpolant on `mesh`."""
        return interpolation_error(mesh.points, mesh.triangles, self.f, self.order, norm=self.norm,
                                   threads=self.threads)

    def values(self, mesh: Mesh) -> np.ndarray:
        """(n,) float64 values of f at the vertices; ValueError where they are not real and finite."""
        x, y = mesh.points[:, 0], mesh.points[:, 1]
        values = np.asarray(self.f(x, y))
        if np.iscomplexobj(values):
            raise ValueError("f returned complex values at the mesh points; real values are required")
        values = values.astype(np.float64)
        if values.shape != x.shape:
            if values.size != 1:
                raise ValueError(f"f(x, y) returned shape {values.shape} for {x.shape[0]} points")
            values = np.full(x.shape, values.item())  # a constant
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"f is not finite at {bad.size} of the {len(values)} vertices, first at "
                             f"({x[i]:.6g}, {y[i]:.6g}): {values[i]}")
        return values

    def hessian(self, mesh: Mesh) -> np.ndarray:
        """(n, 2, 2) Hessian of f at the vertices of `mesh`."""
        if self.exact is not None:
            h = np.asarray(self.exact(mesh.points[:, 0], mesh.points[:, 1]), dtype=np.float64)
            if h.shape != (mesh.n_points, 2, 2):
                raise ValueError(f"hessian(x, y) returned shape {h.shape}, expected ({mesh.n_points}, 2, 2)")
            return h
        return recover_hessian(mesh.points, mesh.triangles, self.values(mesh), method=self.recovery,
                               threads=self.threads)
