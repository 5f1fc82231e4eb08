"""Checked inputs shared by the error measurements (`anisoadapt.error`, `anisoadapt.error_norms`).

Mesh arrays (``points`` (n, 2) float64, ``triangles`` (m, 3) int64), calls of a user
function ``f(x, y)`` checked for shape and real values, vertex values checked for
finiteness, and the number of triangles per call of ``f``.
"""
from __future__ import annotations

import threading
from concurrent.futures import Executor

import numpy as np

__all__ = ["SAMPLES_PER_CHUNK", "SplitCalls", "check_mesh", "call_f", "checked_vertex_values", "chunk_size"]

#: Target number of sample points evaluated per call of ``f`` (per chunk of triangles).
#: Chunks of a few hundred thousand samples keep the working arrays (a few MB each) in
#: cache, faster than chunks of millions, while calls of ``f`` stay few enough for their
#: overhead not to count.
SAMPLES_PER_CHUNK = 262_144


def check_mesh(points, triangles) -> tuple[np.ndarray, np.ndarray]:
    """(points (n, 2) float64, triangles (m, 3) int64), checked: shapes, integer indices in range."""
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {points.shape}")
    if triangles.ndim != 2 or triangles.shape[1] != 3:
        raise ValueError(f"triangles must have shape (m, 3), got {triangles.shape}")
    if triangles.size and not np.issubdtype(triangles.dtype, np.integer):
        raise ValueError(f"triangles must be an integer array, got dtype {triangles.dtype}")
    triangles = triangles.astype(np.int64, copy=False)
    if triangles.size:
        lo, hi = int(triangles.min()), int(triangles.max())
        if lo < 0 or hi >= points.shape[0]:
            raise ValueError(
                f"triangle vertex indices must lie in [0, {points.shape[0] - 1}], "
                f"got range [{lo}, {hi}]"
            )
    return points, triangles


def call_f(f, x, y, what: str) -> np.ndarray:
    """f(x, y) as float64 of x's shape; ValueError (naming `what`) for another shape or complex values."""
    out = np.asarray(f(x, y))
    if out.shape != x.shape:
        raise ValueError(
            f"f returned an array of shape {out.shape} when evaluated at {what} "
            f"of shape {x.shape}; f(x, y) must return an array of the same shape as x"
        )
    if np.iscomplexobj(out):
        raise ValueError(f"f returned complex values at {what}; real values are required")
    return out.astype(np.float64, copy=False)


def checked_vertex_values(f, points: np.ndarray, vertex_values) -> np.ndarray:
    """(n,) finite values of f at the points: `vertex_values` checked, or f evaluated."""
    n = points.shape[0]
    if vertex_values is None:
        px = np.ascontiguousarray(points[:, 0])
        py = np.ascontiguousarray(points[:, 1])
        fvert = call_f(f, px, py, "the mesh vertices")
    else:
        fvert = np.asarray(vertex_values)
        if fvert.shape != (n,):
            raise ValueError(f"vertex_values must have shape ({n},), got {fvert.shape}")
        if np.iscomplexobj(fvert):
            raise ValueError("vertex_values must be real")
        fvert = fvert.astype(np.float64, copy=False)
    if not np.all(np.isfinite(fvert)):
        bad = int(np.count_nonzero(~np.isfinite(fvert)))
        src = "f returned" if vertex_values is None else "vertex_values contain"
        raise ValueError(f"{src} NaN/inf at {bad} mesh vertices; finite values are required")
    return fvert


def chunk_size(chunk, k: int, m: int) -> int:
    """Triangles per call of f: `chunk` checked (default: `SAMPLES_PER_CHUNK` samples of
    k per triangle), at most the m triangles."""
    if chunk is None:
        chunk = max(1, SAMPLES_PER_CHUNK // k)
    elif isinstance(chunk, (bool, np.bool_)) or not isinstance(chunk, (int, np.integer)):
        raise ValueError(f"chunk must be a positive int, got {chunk!r}")
    elif chunk < 1:
        raise ValueError(f"chunk must be a positive int, got {chunk}")
    return int(min(chunk, m))


class SplitCalls:
    """f, each call of which on at least `min_points` points is made as calls on slices of
    them (along the first axis) run at once on `pool`'s threads, their results joined: for
    an f that may be called from several threads at once (a true ``f.thread_safe``, as an
    `anisoadapt.Expression` has: numpy releases the GIL in its loops). The values are those
    of one call for an elementwise f. A result whose shape is not its slice's (an f that
    returns a constant) is redone as one call. Only calls from the thread that made it are
    split (those from other threads, e.g. the chunk threads of `interpolation_error`, are
    already parallel). Below about 131,072 points a split call is slower than one call
    (2 cores, the paper's f2: 0.7x at 20,000 points, 1.5x at 200,000): the slices' ufuncs
    wait on each other for the GIL. Other attributes are f's."""

    def __init__(self, f, pool: Executor, slices: int, min_points: int = 131_072):
        self.f, self.pool, self.slices, self.min_points = f, pool, slices, min_points
        self.owner = threading.get_ident()

    def __call__(self, x, y):
        x, y = np.asarray(x), np.asarray(y)
        n = x.shape[0] if x.ndim else 0
        if (self.slices < 2 or x.size < self.min_points or y.shape != x.shape
                or threading.get_ident() != self.owner):
            return self.f(x, y)
        bounds = np.linspace(0, n, self.slices + 1).astype(int)
        jobs = [self.pool.submit(self.f, x[a:b], y[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
        parts = [np.asarray(job.result()) for job in jobs]
        if any(part.shape != (b - a,) + x.shape[1:] for part, a, b in zip(parts, bounds[:-1], bounds[1:])):
            return self.f(x, y)
        return np.concatenate(parts)

    def __getattr__(self, name):
        return getattr(self.f, name)
