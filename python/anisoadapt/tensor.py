"""Symmetric 2x2 tensors (metrics, Hessians): packing and eigen-decomposition.

The bottom layer of the package (numpy only), so that every module decomposes a
symmetric 2x2 matrix the same way and gets the same bits.

Tensors are (n, 2, 2) arrays in the Python API. The packed form, used only at the C++
and file boundary, is (n, 3) in the order **(xx, xy, yy)**: the order of MMG/medit
``.sol`` files (m11, m12, m22), so that packed metrics and files compare directly.
"""

from __future__ import annotations

import contextlib
import contextvars
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["abs_eigen", "capped_eigenvalues", "eigen_threads", "eigh", "from_eigen", "pack", "sym_eigen",
           "unpack"]

_THREADS = contextvars.ContextVar("anisoadapt_eigen_threads", default=1)
#: Stacks of at least this many matrices are decomposed in slices on `eigen_threads`' threads.
THREADED_EIGH_MIN = 65_536


@contextlib.contextmanager
def eigen_threads(n: int):
    """Within it (in this context), `eigh` decomposes large stacks on `n` threads at once
    (LAPACK's loop releases the GIL; each matrix alone, so the same bits)."""
    token = _THREADS.set(max(1, int(n)))
    try:
        yield
    finally:
        _THREADS.reset(token)


def eigh(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`numpy.linalg.eigh` of an (n, 2, 2) stack: (eigenvalues (n, 2), vectors (n, 2, 2)),
    in slices on `eigen_threads`' threads when n >= THREADED_EIGH_MIN."""
    threads = _THREADS.get()
    if threads < 2 or len(m) < THREADED_EIGH_MIN:
        return tuple(np.linalg.eigh(m))
    bounds = np.linspace(0, len(m), threads + 1).astype(int)
    with ThreadPoolExecutor(threads) as pool:
        parts = list(pool.map(np.linalg.eigh, [m[a:b] for a, b in zip(bounds[:-1], bounds[1:])]))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def pack(m: np.ndarray) -> np.ndarray:
    """(n, 2, 2) -> (n, 3) packed; xy is the mean of the two off-diagonal entries."""
    m = np.asarray(m, dtype=np.float64)
    return np.ascontiguousarray(np.stack([m[:, 0, 0], 0.5 * (m[:, 0, 1] + m[:, 1, 0]), m[:, 1, 1]], axis=1))


def unpack(m: np.ndarray) -> np.ndarray:
    """(n, 3) packed -> (n, 2, 2) symmetric."""
    m = np.asarray(m, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"packed metric has shape {m.shape}, expected (N, 3)")
    out = np.empty((len(m), 2, 2))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = m[:, 0], m[:, 1], m[:, 1], m[:, 2]
    return out


def sym_eigen(m: np.ndarray):
    """Eigen-decomposition of the symmetric part (M + M^T) / 2 of each (n, 2, 2) matrix.

    Returns (lambda (n, 2) ascending, vectors (n, 2, 2) with the eigenvectors as columns),
    as `numpy.linalg.eigh` does. Symmetrising first makes the result independent of which
    triangle of the matrix eigh would read.
    """
    m = np.asarray(m, dtype=np.float64)
    return eigh(0.5 * (m + np.swapaxes(m, 1, 2)))


def abs_eigen(h: np.ndarray):
    """Eigen-decomposition of |H| = R |Lambda| R^T: (|lambda| (n, 2), vectors (n, 2, 2)).

    The eigenvalues are those of `sym_eigen` in absolute value (so in the order of the
    signed ones, not necessarily ascending); the vectors are its columns.
    """
    lam, vec = sym_eigen(h)
    return np.abs(lam), vec


def from_eigen(lam: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """R diag(lam) R^T for lam (n, 2) and R (n, 2, 2) (eigenvectors as columns)."""
    return np.einsum("nij,nj,nkj->nik", vec, lam, vec)


def capped_eigenvalues(lam: np.ndarray, max_aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """(smaller, larger) of each row of `lam` (n, 2), in either order (as `abs_eigen` returns
    them: |H|'s eigenvalues in the order of the signed ones), the smaller raised to
    larger / max_aspect^2: the eigenvalues of a metric whose aspect ratio is capped."""
    big = np.maximum(lam[:, 0], lam[:, 1])
    return np.maximum(np.minimum(lam[:, 0], lam[:, 1]), big / max_aspect**2), big
