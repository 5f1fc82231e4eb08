"""Interpolation error of P1 (piecewise-linear) interpolation on triangle meshes.

This module measures and predicts the error ``f - Pi_h f`` of the piecewise-linear
interpolant ``Pi_h f`` on a triangulation:

* :func:`interpolation_error` samples the error on a barycentric lattice of every triangle
  (vectorised, chunked over triangles) for the L-infinity norm, and integrates it by
  quadrature for the Lp norms and the H1 seminorm (`anisoadapt.error_norms`);
* :func:`element_error_constant` gives the exact maximum of ``|q - Pi_h q|`` on each triangle
  for the quadratic ``q = 1/2 x^T |H| x`` (the per-element error predicted by the Hessian);
* :func:`gamma_continuous` and :func:`figure_of_merit` relate a mesh's error to the
  continuous optimum for ``N`` elements.

All formulas follow the corrected forms of ``ERRATA.md`` (items 1 and 3): the element error
constant has ``32`` (not the paper's ``16``) in the denominator, and the equidistributed error
of an optimal ``N``-element mesh is ``gamma(N) = 2 I / (3 sqrt(3) N)`` with
``I = integral of sqrt(lambda_1 lambda_2)``.

Meshes are given as ``points`` of shape ``(n, 2)`` (float64) and ``triangles`` of shape
``(m, 3)`` (int64, counter-clockwise). A function ``f(x, y)`` takes two float64 arrays of the
same (arbitrary) shape and returns an array of that shape.
"""
from __future__ import annotations

import contextlib
import functools
import math
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np

from anisoadapt.error_norms import check_norm, integral_error
from anisoadapt.sampling import call_f, check_mesh, checked_vertex_values, chunk_size
from anisoadapt.tensor import abs_eigen

__all__ = [
    "lattice",
    "interpolation_error",
    "element_error_constant",
    "gamma_continuous",
    "figure_of_merit",
]

def _check_order(order) -> int:
    if isinstance(order, (bool, np.bool_)) or not isinstance(order, (int, np.integer)):
        raise ValueError(f"order must be an int >= 1, got {order!r}")
    order = int(order)
    if order < 1:
        raise ValueError(f"order must be an int >= 1, got {order}")
    return order


@functools.lru_cache(maxsize=64)
def _lattice_cached(order: int) -> np.ndarray:
    i, j = np.meshgrid(np.arange(order + 1), np.arange(order + 1), indexing="ij")
    i = i.ravel()
    j = j.ravel()
    keep = i + j <= order
    i = i[keep]
    j = j[keep]
    k = order - i - j
    # drop the three vertices (one index equal to `order`)
    not_vertex = (i != order) & (j != order) & (k != order)
    ijk = np.stack([i[not_vertex], j[not_vertex], k[not_vertex]], axis=1)
    lam = ijk.astype(np.float64) / order
    lam.setflags(write=False)
    return lam


def lattice(order: int) -> np.ndarray:
    """Barycentric coordinates of the order-``order`` triangular lattice, without vertices.

    The lattice consists of the points with barycentric coordinates
    ``(i/order, j/order, (order-i-j)/order)`` for integers ``i, j >= 0`` with
    ``i + j <= order``. The three triangle vertices are excluded because the P1
    interpolation error vanishes there.

    Parameters
    ----------
    order : int
        Lattice order, ``>= 1``.

    Returns
    -------
    lam : ndarray, shape (k, 3), float64
        Barycentric coordinates, ``k = (order+1)(order+2)/2 - 3`` (``k = 0`` for
        ``order = 1``). Each row is non-negative and sums to 1. The array is cached per
        order and read-only.

    Raises
    ------
    ValueError
        If ``order`` is not an integer ``>= 1``.
    """
    return _lattice_cached(_check_order(order))


def interpolation_error(
    points,
    triangles,
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    order: int = 16,
    chunk: int | None = None,
    vertex_values=None,
    norm: float | str = np.inf,
    gradient: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    subdivisions: int | None = None,
    threads: int | None = None,
) -> tuple[float, np.ndarray]:
    """Norm of the P1 interpolation error ``f - Pi_h f``: L-infinity (sampled), Lp or H1.

    ``norm=np.inf`` (default): on every triangle, ``f`` is evaluated at the points of the
    barycentric lattice of order ``order`` (see :func:`lattice`) and compared with the
    linear interpolant ``sum_i lambda_i f(v_i)`` of its vertex values. The per-triangle
    maximum of the absolute difference is returned, together with its maximum over the mesh.

    ``norm=p`` (a number ``p >= 1``, e.g. 2) and ``norm="h1"``: integrals by the composite
    degree-5 rule on ``subdivisions^2`` sub-triangles of every triangle
    (`anisoadapt.error_norms`); the per-triangle contributions are ``int_K |f - Pi_h f|^p``
    (resp. ``int_K |grad f - grad Pi_h f|^2``) and the global error is their sum to the power
    ``1/p`` (resp. its square root); `anisoadapt.error_norms.error_norm` gives the global
    error of any set of contributions. For H1, ``grad f`` is ``gradient`` if given, else
    ``f.gradient`` if f has one (an `Expression` has the exact gradient), else the gradient of
    the quadratic through f at the 6 P2 nodes of each sub-triangle (exact for quadratics).

    ``f`` is called once at the mesh vertices (unless ``vertex_values`` is given) and once
    per chunk of triangles, with arrays of shape ``(triangles in chunk, k)``: the lattice
    points (L-infinity), the quadrature points (Lp) or the P2 nodes (H1 by the fit;
    ``gradient`` is called instead at the quadrature points when there is one).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Vertex coordinates (float64).
    triangles : array_like, shape (m, 3)
        Vertex indices of each triangle (int64).
    f : callable
        ``f(x, y) -> z``, vectorised: ``x``, ``y`` are float64 arrays of equal shape and
        ``z`` must be a finite real array of the same shape.
    order : int, optional
        Lattice order (``>= 1``); each triangle gets ``(order+1)(order+2)/2 - 3`` sample
        points. Default 16.
    chunk : int, optional
        Number of triangles per call of ``f``. Default: about 262 144 sample points per
        chunk (``262_144 // k`` triangles, e.g. 1747 at order 16).
    vertex_values : array_like, shape (n,), optional
        Values of ``f`` at the vertices, used for the interpolant instead of evaluating
        ``f(points[:, 0], points[:, 1])``.
    norm : float or str, optional
        ``np.inf`` (default), a number ``p >= 1`` (Lp) or ``"h1"`` (H1 seminorm); see
        `anisoadapt.error_norms.check_norm`.
    gradient : callable, optional
        ``gradient(x, y) -> (n, 2)`` array of ``(df/dx, df/dy)`` at the ``n`` points of the
        1-D float64 arrays ``x``, ``y``. Used for ``norm="h1"`` only.
    subdivisions : int, optional
        Sub-triangles per edge of the composite rule (``>= 1``; ``7 subdivisions^2`` points
        per triangle), for the integral norms only. Default
        `anisoadapt.error_norms.DEFAULT_SUBDIVISIONS` (4).
    threads : int, optional
        L-infinity only: the chunks are evaluated on this many threads at once (default
        1) if ``f`` says it may be called from several threads at once (a true attribute
        ``f.thread_safe``, as `anisoadapt.Expression` has: numpy releases the GIL in its
        loops); a plain callable is always called from one thread. The result is the same
        for any count. BLAS is kept on one thread meanwhile (threadpoolctl), and for any
        evaluation of a million samples or more: the chunks' small matrix products gain
        nothing from OpenBLAS's own threads, which contend with these.

    Returns
    -------
    error : float
        The global error: ``max(per_triangle)`` (L-infinity), ``sum(per_triangle)^(1/p)``
        (Lp) or ``sqrt(sum(per_triangle))`` (H1), in the units of f (of f / length for H1);
        0.0 for an empty mesh.
    per_triangle : ndarray, shape (m,), float64
        Per triangle: the sampled ``max |f - Pi_h f|`` (L-infinity), ``int_K |f - Pi_h f|^p dx``
        (Lp, units of f^p times area) or ``int_K |grad(f - Pi_h f)|^2 dx`` (H1).

    Raises
    ------
    ValueError
        If ``order`` is not an int ``>= 1``, ``chunk`` or ``subdivisions`` is not a positive
        int, ``norm`` is not a valid norm, the mesh arrays have wrong shapes or out-of-range
        indices, ``vertex_values`` has the wrong shape or non-finite entries, ``f`` (or
        ``gradient``) returns an array of the wrong shape or NaN/inf values, or ``gradient``
        is not callable.
    """
    order = _check_order(order)
    norm = check_norm(norm)
    points, triangles = check_mesh(points, triangles)
    fvert = checked_vertex_values(f, points, vertex_values)
    if norm != math.inf:
        return integral_error(points, triangles, f, fvert, norm, subdivisions, chunk, gradient)
    m = triangles.shape[0]
    per_triangle = np.zeros(m, dtype=np.float64)
    lam = lattice(order)
    k = lam.shape[0]
    if m == 0 or k == 0:  # order 1: only the vertices, where the error vanishes
        return 0.0, per_triangle
    chunk = chunk_size(chunk, k, m)
    starts = list(range(0, m, chunk))
    threads = 1 if threads is None else threads
    if not (isinstance(threads, (int, np.integer)) and not isinstance(threads, bool) and threads >= 1):
        raise ValueError(f"threads must be an int >= 1, got {threads!r}")
    if getattr(f, "thread_safe", False) is not True:
        threads = 1
    groups = [starts[i::threads] for i in range(min(threads, len(starts)))]
    with _blas_on_one_thread(m * k >= BLAS_LIMIT_SAMPLES or len(groups) > 1):
        if len(groups) == 1:
            _sample_errors(points, triangles, f, fvert, lam, chunk, per_triangle, starts)
        else:  # disjoint slices of per_triangle; the first error in chunk order is raised
            with ThreadPoolExecutor(len(groups)) as pool:
                jobs = [pool.submit(_sample_errors, points, triangles, f, fvert, lam, chunk, per_triangle, g)
                        for g in groups]
                for job in jobs:
                    job.result()
    return float(per_triangle.max()), per_triangle


#: From this many lattice samples on, the L-infinity evaluation keeps BLAS on one thread.
BLAS_LIMIT_SAMPLES = 1_000_000
_BLAS = []  # threadpoolctl's controller, made at the first use


def _blas_on_one_thread(wanted: bool):
    """A context in which BLAS (OpenBLAS, MKL: threadpoolctl) runs on one thread, if
    `wanted`. The lattice products are (c, 3) @ (3, k): OpenBLAS's own threads gain nothing
    there and cost much, and they contend with our chunk threads (at 1M triangles, order 16,
    2 cores: 2.9 s with them, 2.5 s without; on 2 chunk threads 5.2 s against 1.4 s). The
    values do not change: each entry is the same 3-term dot product."""
    if not wanted:
        return contextlib.nullcontext()
    if not _BLAS:
        from threadpoolctl import ThreadpoolController  # (30 ms: not in the remesh CLI's start-up)

        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


def _sample_errors(points, triangles, f, fvert, lam, chunk: int, per_triangle, starts) -> None:
    """max |f - Pi_h f| over the lattice `lam` (k, 3) of each triangle, into `per_triangle`
    (m,), for the chunks of `chunk` triangles beginning at `starts`, one call of f each."""
    m = triangles.shape[0]
    k = lam.shape[0]
    lam_t = np.ascontiguousarray(lam.T)  # (3, k)
    # Per-triangle vertex coordinates / values, gathered per chunk: (c, 3) @ (3, k) -> (c, k).
    px = np.ascontiguousarray(points[:, 0])
    py = np.ascontiguousarray(points[:, 1])
    # Reused buffers for the sample coordinates (avoids re-faulting large fresh pages per chunk).
    xbuf = np.empty((chunk, k), dtype=np.float64)
    ybuf = np.empty((chunk, k), dtype=np.float64)

    for start in starts:
        stop = min(start + chunk, m)
        c = stop - start
        tri = triangles[start:stop]
        x = xbuf[:c]
        y = ybuf[:c]
        np.matmul(px[tri], lam_t, out=x)
        np.matmul(py[tri], lam_t, out=y)
        fv = call_f(f, x, y, "the lattice sample points")
        # Interpolant in a fresh array we own, then |f - Pi f| in place.
        diff = np.matmul(fvert[tri], lam_t)
        np.subtract(fv, diff, out=diff)
        np.abs(diff, out=diff)
        err = diff.max(axis=1)
        # NaN propagates through max, +-inf gives inf: one cheap (c,) check per chunk.
        if not np.all(np.isfinite(err)):
            raise ValueError(
                "f returned NaN/inf at lattice sample points of "
                f"{int(np.count_nonzero(~np.isfinite(err)))} triangles; finite values are required"
            )
        per_triangle[start:stop] = err
        del fv, diff


def element_error_constant(points, triangles, hessian) -> np.ndarray:
    """Exact maximum of ``|q - Pi_h q|`` per triangle for the quadratic ``q = 1/2 x^T |H| x``.

    ``|H| = R |Lambda| R^T`` is obtained from the eigen-decomposition of the (symmetric)
    per-triangle Hessian ``H``. With ``q_i = v_i^T |H| v_i`` for the three edge vectors
    ``v_i``:

    * if the |H|-circumcentre lies inside the triangle (no obtuse angle measured in |H|,
      i.e. ``max q_i <= sum of the other two``), the maximum is half the squared
      |H|-circumradius, ``prod_i q_i / (32 det|H| A^2)`` with ``A`` the Euclidean area
      (ERRATA item 1; the paper prints 16);
    * otherwise it is attained at the midpoint of the longest |H|-edge: ``max_i q_i / 8``.

    For a non-obtuse triangle the first value lies mathematically in
    ``[max q_i / 8, max q_i / 6]``; it is clipped to that range to absorb round-off, and
    degenerate cases (singular ``|H|`` or zero area) use the edge formula.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Vertex coordinates.
    triangles : array_like, shape (m, 3)
        Vertex indices of each triangle.
    hessian : array_like, shape (m, 2, 2)
        Symmetric Hessian per triangle (symmetrised as ``(H + H^T)/2``).

    Returns
    -------
    e : ndarray, shape (m,), float64
        Predicted element error ``max_K |q - Pi_h q|``.

    Raises
    ------
    ValueError
        If the array shapes do not match.
    """
    points, triangles = check_mesh(points, triangles)
    m = triangles.shape[0]
    h = np.asarray(hessian, dtype=np.float64)
    if h.shape != (m, 2, 2):
        raise ValueError(f"hessian must have shape ({m}, 2, 2), got {h.shape}")
    if m == 0:
        return np.zeros(0, dtype=np.float64)
    aw, r = abs_eigen(h)  # |eigenvalues| (m, 2), eigenvectors as the columns of r (m, 2, 2)
    q, area = _edge_norms(points, triangles, aw, r)
    return _quadratic_max(q, area, aw[:, 0] * aw[:, 1])


def _edge_norms(points, triangles, aw, r):
    """(q (m, 3), area (m,)): q_i = v_i^T |H| v_i for the edge v_i opposite vertex i, with
    |H| = r diag(aw) r^T per triangle, and the Euclidean area."""
    px = points[:, 0][triangles]  # (m, 3)
    py = points[:, 1][triangles]
    # edge opposite vertex i: v_i = p[i+2] - p[i+1]  -> components (m, 3)
    ex = px[:, [2, 0, 1]] - px[:, [1, 2, 0]]
    ey = py[:, [2, 0, 1]] - py[:, [1, 2, 0]]
    # q_i = v_i^T |H| v_i = sum_k |w_k| (r_k . v_i)^2, r_k = k-th eigenvector (column of r)
    c0 = ex * r[:, 0, 0:1] + ey * r[:, 1, 0:1]
    c1 = ex * r[:, 0, 1:2] + ey * r[:, 1, 1:2]
    q = aw[:, 0:1] * (c0 * c0) + aw[:, 1:2] * (c1 * c1)  # (m, 3)
    # Euclidean area from edges v_2 = p1 - p0 and -v_1 = p2 - p0
    area = 0.5 * np.abs(ex[:, 2] * (-ey[:, 1]) - ey[:, 2] * (-ex[:, 1]))
    return q, area


def _quadratic_max(q, area, det_abs):
    """max |q - Pi_h q| per triangle from the |H|-norms q (m, 3) of its edges: half the
    squared |H|-circumradius if the circumcentre is inside, else the longest edge's / 8."""
    qmax = q.max(axis=1)
    edge_value = qmax / 8.0
    denom = 32.0 * det_abs * area * area
    inside = (2.0 * qmax <= q.sum(axis=1)) & (denom > 0.0)
    out = edge_value.copy()
    if np.any(inside):
        qi = q[inside]
        circ = qi.prod(axis=1) / denom[inside]
        out[inside] = np.clip(circ, edge_value[inside], qmax[inside] / 6.0)
    return out


def gamma_continuous(I: float, n_elements) -> float | np.ndarray:
    """Equidistributed L-infinity error of the continuous optimal mesh with ``N`` elements.

    ``gamma(N) = 2 I / (3 sqrt(3) N)`` (ERRATA item 3), where
    ``I = integral over Omega of sqrt(lambda_1 lambda_2)`` of ``|H|``.

    Parameters
    ----------
    I : float
        The integral ``I`` (``> 0``).
    n_elements : int or array_like
        Number of triangles ``N`` (``> 0``); arrays broadcast.

    Returns
    -------
    gamma : float or ndarray
        Target element error; a float for scalar input, else an array of ``n_elements``'s
        shape.
    """
    n = np.asarray(n_elements, dtype=np.float64)
    if np.any(n <= 0):
        raise ValueError("n_elements must be positive")
    g = 2.0 * float(I) / (3.0 * math.sqrt(3.0) * n)
    return float(g) if g.ndim == 0 else g


def figure_of_merit(linf, n_triangles, I: float) -> float | np.ndarray:
    """Figure of merit ``r = linf * N / (2 I / (3 sqrt(3)))`` of a mesh (ERRATA item 3).

    ``r = linf / gamma_continuous(I, N)``: 1 at the continuous optimum for an SPD Hessian,
    larger for worse meshes (well-aligned meshes can beat 1 where ``H`` is indefinite).

    Parameters
    ----------
    linf : float or array_like
        Measured L-infinity interpolation error of the mesh.
    n_triangles : int or array_like
        Number of triangles ``N`` of the mesh.
    I : float
        ``integral over Omega of sqrt(lambda_1 lambda_2)`` (``> 0``).

    Returns
    -------
    r : float or ndarray
        The figure of merit (broadcast shape of ``linf`` and ``n_triangles``).
    """
    if not float(I) > 0.0:
        raise ValueError(f"I must be positive, got {I!r}")
    r = np.asarray(linf, dtype=np.float64) * np.asarray(n_triangles, dtype=np.float64)
    r = r / (2.0 * float(I) / (3.0 * math.sqrt(3.0)))
    return float(r) if r.ndim == 0 else r
