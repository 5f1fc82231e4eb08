"""Property-based tests (hypothesis): random starting meshes, random SPD metric fields and
random options; after every remesh / split_edges / gradate / polish the invariants hold.

Invariants checked after each run (``check_invariants``): the exact checker
(``Mesh.check()``), Euler's formula of the domain, area conserved, every boundary edge on
one boundary segment of the domain (exactly on axis-aligned sides), every corner kept
exactly and no new corner, the carried metric SPD, the report consistent with the mesh
(histogram totals, edge-length extremes recomputed in numpy) and termination
(``iterations <= max_iterations``, vertex cap kept).

Cases are built by plain functions (``build_domain``, ``metric_field``) of a dict of
parameters (``draw_case``), so a failing case is reproduced from its parameters, and
``benchmarks/soak.py`` runs the same generators at a larger budget. The CI budget is a
fixed seed (``derandomize=True``) and ANISOADAPT_HYPOTHESIS_EXAMPLES examples (default 1000, about 30 s)
for the remesh property, split over the metric kinds; the other properties get a fraction
of it, and EXAMPLES / 5 of the soak's cases (numpy-drawn, larger than hypothesis'
examples) run as well.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np
import pytest
from anisoadapt import MeshTopologyError, _core
from anisoadapt.generators import grid
from anisoadapt.mesh import Mesh
from anisoadapt.metric import (
    gradate,
    linf_metric,
    pack,
    predicted_triangles,
    unpack,
    validate_metric,
)
from anisoadapt.options import PolishOptions, RemeshOptions
from anisoadapt.polish import polish
from anisoadapt.recovery import recover_hessian
from anisoadapt.remesh import remesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

# hypothesis reports a failure through libcst, whose import raises a DeprecationWarning
# (mypy_extensions.TypedDict) that filterwarnings = ["error"] turns into a pytest
# INTERNALERROR hiding the falsifying example; importing it here, warnings off, avoids that
# (the lasting fix: an ignore for that warning in pyproject's filterwarnings).
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    try:
        import hypothesis.extra._patching
    except ImportError:
        pass

EXAMPLES = int(os.environ.get("ANISOADAPT_HYPOTHESIS_EXAMPLES", "1000"))

SHAPES = ("rectangle", "jittered", "lshape", "hole", "quad")
KINDS = ("smooth", "discontinuous", "anisotropic", "degenerate", "noisy")


# ------------------------------------------------------------------ starting meshes
def _cell_mesh(nx, ny, keep, rng):
    """Unit-square grid of nx x ny cells, keeping the cells keep[j, i], each cut by a
    random diagonal. Returns (points (n, 2), triangles (m, 3), old-to-new point index)."""
    x, y = np.linspace(0.0, 1.0, nx + 1), np.linspace(0.0, 1.0, ny + 1)
    X, Y = np.meshgrid(x, y)
    points = np.column_stack([X.ravel(), Y.ravel()])
    j, i = np.nonzero(keep)
    v00 = j * (nx + 1) + i
    v10, v01, v11 = v00 + 1, v00 + nx + 1, v00 + nx + 2
    diag = rng.random(len(v00)) < 0.5
    t1 = np.where(diag[:, None], np.column_stack([v00, v10, v11]), np.column_stack([v00, v10, v01]))
    t2 = np.where(diag[:, None], np.column_stack([v00, v11, v01]), np.column_stack([v10, v11, v01]))
    tris = np.concatenate([t1, t2])
    used = np.unique(tris)
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    return points[used], remap[tris], remap


def _grid_index(nx, i, j):
    return j * (nx + 1) + i


def _domain(shape, nx, ny, rng):
    """Mesh of the unit square (or an L / a square with a hole in it) and its boundary
    loops as point indices (outer counter-clockwise, holes clockwise)."""
    keep = np.ones((ny, nx), dtype=bool)
    g = lambda i, j: _grid_index(nx, i, j)
    outer = [g(0, 0), g(nx, 0), g(nx, ny), g(0, ny)]
    loops = [outer]
    if shape == "lshape":  # the top-right quarter removed
        hx, hy = nx // 2, ny // 2
        keep[hy:, hx:] = False
        loops = [[g(0, 0), g(nx, 0), g(nx, hy), g(hx, hy), g(hx, ny), g(0, ny)]]
    elif shape == "hole":  # a block of cells removed, at least one cell from the sides
        i0 = int(rng.integers(1, nx - 1))
        i1 = int(rng.integers(i0 + 1, nx))
        j0 = int(rng.integers(1, ny - 1))
        j1 = int(rng.integers(j0 + 1, ny))
        keep[j0:j1, i0:i1] = False
        loops.append([g(i0, j0), g(i0, j1), g(i1, j1), g(i1, j0)])
    points, tris, remap = _cell_mesh(nx, ny, keep, rng)
    return points, tris, [remap[np.array(loop)] for loop in loops]


def _boundary_neighbours(points, tris):
    """prev, next along the boundary (-1 inside) from the half-edges without twins."""
    half = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    key = np.sort(half, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    b = half[counts[inv.ravel()] == 1]
    nxt = np.full(len(points), -1)
    prv = np.full(len(points), -1)
    nxt[b[:, 0]], prv[b[:, 1]] = b[:, 1], b[:, 0]
    return prv, nxt


def _jitter(points, tris, corners, amount, nx, ny, rng):
    """Move interior points by up to `amount` cells and side points along their side,
    halving the amount until every triangle stays counter-clockwise."""
    prv, nxt = _boundary_neighbours(points, tris)
    on_b = nxt >= 0
    free = np.ones((len(points), 2), dtype=bool)
    side = on_b.copy()
    side[corners] = False
    # a side point keeps the coordinate its side is constant in (axis-aligned here)
    const_x = side & (points[prv, 0] == points[:, 0]) & (points[nxt, 0] == points[:, 0])
    const_y = side & (points[prv, 1] == points[:, 1]) & (points[nxt, 1] == points[:, 1])
    free[const_x, 0] = False
    free[const_y, 1] = False
    free[corners] = False
    step = rng.uniform(-1.0, 1.0, points.shape) * np.array([1.0 / nx, 1.0 / ny]) * free
    while amount > 1e-3:
        moved = points + amount * step
        if (_signed_areas(moved, tris) > 0).all():
            return moved
        amount *= 0.5
    return points


def _signed_areas(points, tris):
    a, b, c = (points[tris[:, k]] for k in range(3))
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def _bilinear(points, corners):
    """Map the unit square onto the quadrilateral `corners` (4, 2)."""
    u, v = points[:, :1], points[:, 1:]
    p0, p1, p2, p3 = corners
    return (1 - u) * (1 - v) * p0 + u * (1 - v) * p1 + u * v * p2 + (1 - u) * v * p3


QUARTER = [np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[0.0, -1.0], [1.0, 0.0]]),
           np.array([[-1.0, 0.0], [0.0, -1.0]]), np.array([[0.0, 1.0], [-1.0, 0.0]])]


@dataclass
class Domain:
    """A starting mesh and what the checks need to know about its domain."""

    mesh: Mesh
    loops: list  # corner coordinates of each boundary loop, (k, 2) arrays
    slanted: bool  # some side is not axis-aligned (boundary checks get a tolerance)
    area: float
    center: np.ndarray
    diameter: float


def build_domain(p: dict) -> Domain:
    """The starting mesh described by the parameters `p` (see `case_params`)."""
    rng = np.random.default_rng(p["seed"])
    shape = p["shape"]
    aspect = 10.0 ** p["aspect_exp"]
    n = p["cells"]
    nx = max(1, round(n * math.sqrt(aspect)))
    ny = max(1, round(n / math.sqrt(aspect)))
    if shape == "lshape":
        nx, ny = max(2, nx + nx % 2), max(2, ny + ny % 2)
    if shape == "hole":
        nx, ny = max(3, nx), max(3, ny)
    nx, ny = min(nx, 80), min(ny, 80)
    points, tris, loops = _domain("rectangle" if shape in ("jittered", "quad") else shape, nx, ny, rng)
    corners = np.concatenate(loops)
    jitter = p["jitter"] if shape != "jittered" else max(p["jitter"], 0.15)
    if jitter > 0:
        points = _jitter(points, tris, corners, jitter, nx, ny, rng)
    slanted = False
    if shape == "quad":  # a random convex quadrilateral (all sides slanted)
        square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        warp = rng.uniform(-0.3, 0.3, (4, 2))
        while not (_signed_areas(_bilinear(points, square + warp), tris) > 0).all():
            warp *= 0.5  # a jittered triangle may invert under a strong warp
        points = _bilinear(points, square + warp)
        slanted = True
    points = points * np.array([math.sqrt(aspect), 1.0 / math.sqrt(aspect)])
    if p["angle"] is None:
        rot = QUARTER[p["quarter"]]
    else:
        c, s = math.cos(p["angle"]), math.sin(p["angle"])
        rot = np.array([[c, -s], [s, c]])
        slanted = True
    scale = 10.0 ** p["scale_exp"]
    points = points @ rot.T * scale + scale * np.array(p["offset"])
    # random numbering of points and triangles, random first vertex of each triangle
    perm = rng.permutation(len(points))
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(perm))
    points = points[perm]
    tris = inverse[tris][rng.permutation(len(tris))]
    shift = rng.integers(0, 3, len(tris))
    tris = np.take_along_axis(tris, (np.arange(3)[None, :] + shift[:, None]) % 3, axis=1)
    loops = [inverse[loop] for loop in loops]
    mesh = Mesh(points, tris)
    mesh.check()
    lo, hi = points.min(axis=0), points.max(axis=0)
    return Domain(mesh, [points[loop] for loop in loops], slanted, _area(mesh, 0.5 * (lo + hi)),
                  0.5 * (lo + hi), float(np.linalg.norm(hi - lo)))


def _area(mesh: Mesh, center) -> float:
    """Total area, with coordinates taken relative to `center` (less round-off)."""
    return float(_signed_areas(mesh.points - center, mesh.triangles).sum())


# ------------------------------------------------------------------ metric fields
def _spd(l1, l2, theta):
    """(n, 2, 2) R(theta) diag(l1, l2) R(theta)^T."""
    c, s = np.cos(theta), np.sin(theta)
    r = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    lam = np.stack(np.broadcast_arrays(l1, l2, theta)[:2], -1)
    return np.einsum("nij,nj,nkj->nik", r, lam, r)


def _scaled(mesh: Mesh, m: np.ndarray, elements: float) -> np.ndarray:
    """m scaled so that a unit mesh of it has about `elements` triangles."""
    return m * (elements / predicted_triangles(mesh, m))


def _smooth_hessian(x, rng):
    """Hessian of a random quadratic plus a random sine wave, at normalised points x."""
    a, b, c = rng.normal(size=3) * 10.0 ** rng.uniform(-2, 2, 3)
    d = rng.normal() * 10.0 ** rng.uniform(-1, 2)
    k = rng.normal(0.0, 4.0, 2)
    phase = rng.uniform(0, 2 * np.pi)
    h = np.tile(np.array([[2 * a, b], [b, 2 * c]]), (len(x), 1, 1))
    return h - (d * np.sin(x @ k + phase))[:, None, None] * np.outer(k, k)


def metric_field(mesh: Mesh, dom: Domain, p: dict) -> np.ndarray:
    """(n, 2, 2) metric of kind p["kind"] on `mesh` (a function of position and of the
    parameters, so it can be evaluated again on the remeshed points)."""
    rng = np.random.default_rng(p["metric_seed"])
    x = (mesh.points - dom.center) / dom.diameter  # normalised coordinates
    n = len(x)
    scale2 = dom.diameter**2
    elements = p["elements"]
    kind = p["kind"]
    if kind == "smooth":  # the L-infinity metric of a smooth function
        h = _smooth_hessian(x, rng) / scale2
        return linf_metric(mesh, h, elements, max_aspect=10.0 ** rng.uniform(0, 4),
                           gradation=None if rng.random() < 0.3 else rng.uniform(1.1, 3.0))
    if kind == "discontinuous":  # two anisotropic metrics, one `jump` times the other
        jump = 10.0 ** p["jump_exp"]
        m_a = _spd(1.0, 10.0 ** -rng.uniform(0, 4), np.full(n, rng.uniform(0, np.pi)))
        m_b = jump * _spd(1.0, 10.0 ** -rng.uniform(0, 4), np.full(n, rng.uniform(0, np.pi)))
        layout = rng.integers(3)
        if layout == 0:  # a straight interface
            normal = rng.normal(size=2)
            side = x @ normal > rng.uniform(-0.3, 0.3) * np.linalg.norm(normal)
        elif layout == 1:  # a checkerboard
            k = rng.uniform(2, 12, 2)
            side = (np.floor(x[:, 0] * k[0]) + np.floor(x[:, 1] * k[1])) % 2 == 1
        else:  # isolated vertices (position-hashed, so re-evaluation agrees)
            side = np.sin(1e3 * x[:, 0] + 1.7e3 * x[:, 1] + rng.uniform(0, 6)) > 0.8
        return _scaled(mesh, np.where(side[:, None, None], m_b, m_a), elements)
    if kind == "anisotropic":  # aspect ratio up to 1e6, rotations of three sorts
        aspect = 10.0 ** p["aspect_metric_exp"]
        rotation = rng.integers(3)
        if rotation == 0:
            theta = np.full(n, rng.uniform(0, np.pi))
        elif rotation == 1:
            w = rng.normal(0, 5, 2)
            theta = x @ w + 3.0 * np.sum(x**2, axis=1)
        else:  # uncorrelated between neighbours (hashed from the position)
            theta = 1e4 * np.sin(1e3 * x[:, 0] - 2.3e3 * x[:, 1])
        size = np.exp(rng.uniform(-1, 1) * np.sin(x @ rng.normal(0, 3, 2)))
        return _scaled(mesh, _spd(1.0 / size**2, 1.0 / (aspect * size) ** 2, theta), elements)
    if kind == "degenerate":  # zero and rank-one Hessians, through linf_metric's clamps
        which = rng.integers(4)
        if which == 0:
            h = np.zeros((n, 2, 2))
        else:
            if which == 1:  # a fixed direction: a 1D feature
                d = np.tile(rng.normal(size=2), (n, 1))
            else:  # radial: the Hessian of g(|x|)
                d = x + 1e-3
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            g = 10.0 ** rng.uniform(-3, 3) * (1.0 + 0.9 * np.sin(x @ rng.normal(0, 4, 2)))
            h = g[:, None, None] * np.einsum("ni,nj->nij", d, d)
            if which == 3:  # flat on one side
                h[x @ rng.normal(size=2) > 0] = 0.0
        return linf_metric(mesh, h / scale2, elements, max_aspect=10.0 ** p["aspect_metric_exp"],
                           gradation=None if rng.random() < 0.5 else rng.uniform(1.05, 3.0))
    if kind == "noisy":
        sigma = p["noise"]
        if rng.random() < 0.5:  # Hessian recovered from noisy samples of a smooth f
            k = rng.normal(0, 3, 2)
            f = np.sin(x @ k) + rng.normal() * x[:, 0] ** 2 + 0.1 * sigma * rng.normal(size=n)
            h = recover_hessian(mesh.points, mesh.triangles, f, method=str(rng.choice(["quadratic", "lsq"])))
            return linf_metric(mesh, h, elements, max_aspect=10.0 ** rng.uniform(0, 3))
        # a smooth anisotropic metric with log-normal noise on its sizes and angles
        base = np.exp(rng.uniform(-1, 1) * np.sin(x @ rng.normal(0, 3, 2)))
        l1 = base * np.exp(sigma * rng.normal(size=n))
        l2 = base * 10.0 ** -rng.uniform(0, 3) * np.exp(sigma * rng.normal(size=n))
        theta = rng.uniform(0, np.pi) + sigma * rng.normal(size=n)
        return _scaled(mesh, _spd(l1, l2, theta), elements)
    raise ValueError(f"unknown metric kind {kind!r}")


# ------------------------------------------------------------------ parameters
# The parameters are drawn through a small interface with two implementations: hypothesis
# (the tests: shrinking, edge values) and a numpy Generator (the soak: a fixed
# distribution, ends of ranges 5% of the time each), so both draw the same cases.
def finite(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


class HypothesisDraw:
    def __init__(self, draw):
        self.draw = draw

    def integer(self, lo, hi):
        return self.draw(st.integers(lo, hi))

    def real(self, lo, hi):
        return self.draw(finite(lo, hi))

    def choice(self, options):
        return self.draw(st.sampled_from(options))

    def boolean(self, p_true=0.5):
        return self.draw(st.booleans())


class RandomDraw:
    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def integer(self, lo, hi):
        return int(self.rng.integers(lo, hi + 1))

    def real(self, lo, hi):
        u = self.rng.random()
        return float(lo if u < 0.05 else hi if u < 0.1 else self.rng.uniform(lo, hi))

    def choice(self, options):
        return options[int(self.rng.integers(len(options)))]

    def boolean(self, p_true=0.5):
        return bool(self.rng.random() < p_true)


def draw_options(d) -> dict:
    lo = d.real(0.2, 0.95)
    return dict(
        min_length_desired=lo,
        max_length_desired=lo * d.real(1.05, 6.0),
        min_quality_allowed=d.real(0.0, 0.9),
        min_quality_smoothing=d.real(0.0, 0.9),
        should_split=d.boolean(0.8),
        should_collapse=d.boolean(0.8),
        should_swap=d.boolean(0.8),
        should_smooth=d.boolean(0.8),
        max_iterations=d.integer(0, 40),
        convergence_fraction=d.real(0.0, 0.05),
        smoothing_steps=d.integer(0, 4),
        swap_criterion=d.choice(["quality", "error"]),
        # the vertex cap, as a multiple of the target count (below it: the cap is hit)
        max_vertices_factor=d.real(0.3, 4.0),
    )


def draw_case(d, kinds=KINDS, large=False) -> dict:
    """All parameters of one remesh case (see build_domain, metric_field, remesh_options_of);
    `large`: starting meshes of up to 6400 cells and targets up to 30000 triangles."""
    return dict(
        shape=d.choice(SHAPES),
        cells=d.integer(10, 40) if large else d.integer(1, 14),
        aspect_exp=d.real(-1.3, 1.3),  # aspect ratio of the domain up to 20
        jitter=d.real(0.0, 0.35) if d.boolean() else 0.0,
        quarter=d.integer(0, 3),
        angle=d.real(0.0, 2 * math.pi) if d.boolean(0.3) else None,
        scale_exp=d.real(-3.0, 3.0),
        offset=[d.real(-10.0, 10.0), d.real(-10.0, 10.0)],
        seed=d.integer(0, 2**32 - 1),
        kind=d.choice(kinds),
        elements=round(10.0 ** (d.real(3.0, 4.5) if large else d.real(0.6, 3.4))),  # 4 to 2500
        jump_exp=d.real(0.0, 8.0),  # discontinuous: jump up to 1e8
        aspect_metric_exp=d.real(0.0, 6.0),  # anisotropic/degenerate: up to 1e6
        noise=d.real(0.0, 3.0),
        metric_seed=d.integer(0, 2**32 - 1),
        passes=d.integer(1, 2),  # remesh the result again (a remeshed mesh as input)
        options=draw_options(d),
    )


def draw_polish_options(d) -> dict:
    order = d.integer(2, 8)
    return dict(iterations=d.integer(0, 6), min_angle=d.real(0.0, 30.0), order=order,
                fit_order=d.integer(0, min(order, 4)), fraction=d.real(0.01, 1.0),
                tail=d.real(0.0, 0.99), directions=d.integer(2, 8), patience=d.integer(1, 5))


# extra parameters of the other operations' cases
EXTRA = {
    "split_edges": lambda d: dict(fraction=d.real(0.0, 1.0),
                                  min_angle=d.real(0.0, 40.0) if d.boolean() else 0.0),
    "gradate": lambda d: dict(beta=d.real(1.05, 4.0)),
    "polish": lambda d: dict(polish=draw_polish_options(d)),
    "remesh": lambda d: {},
}


@st.composite
def case_params(draw, kinds=KINDS, op="remesh"):
    d = HypothesisDraw(draw)
    p = draw_case(d, kinds)
    p.update(EXTRA[op](d))
    return p


def random_case(seed: int, kinds=KINDS, op="remesh", large=False) -> dict:
    """The soak's case number `seed`: the same parameters, drawn from numpy."""
    d = RandomDraw(np.random.default_rng(seed))
    p = draw_case(d, kinds, large)
    p.update(EXTRA[op](d))
    return p


# ------------------------------------------------------------------ checks
def check_invariants(out: Mesh, dom: Domain, holes: int, what: str = "") -> None:
    """Validity and domain invariants of a result mesh; AssertionError says which failed."""
    out.check()
    # Euler: V - E + F = 1 - holes for a triangulated planar domain
    chi = out.n_points - len(out.edges) + out.n_triangles
    assert chi == 1 - holes, f"{what}Euler characteristic {chi}, expected {1 - holes}"
    area = _area(out, dom.center)
    rtol = 1e-10 if dom.slanted else 1e-12
    assert abs(area - dom.area) <= rtol * dom.area, f"{what}area {area!r} != {dom.area!r}"
    # every boundary edge on one side of the domain, oriented like it
    tol = 1e-12 * dom.diameter if dom.slanted else 0.0
    segments = np.concatenate([np.stack([loop, np.roll(loop, -1, axis=0)], axis=1) for loop in dom.loops])
    a, b = segments[:, 0], segments[:, 1]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    be = out.boundary_edges
    p, q = out.points[be[:, 0]], out.points[be[:, 1]]

    def dist(x):  # (k, s) distance of each point to each segment's line, and along-parameter
        rel = x[:, None, :] - a[None]
        t = np.einsum("ksi,si->ks", rel, d) / length**2
        off = np.abs(rel[..., 0] * d[:, 1] - rel[..., 1] * d[:, 0]) / length
        return off, t

    op, tp = dist(p)
    oq, tq = dist(q)
    e = np.einsum("ki,si->ks", q - p, d)  # same direction as the side
    slack = 1e-12
    inside = (tp >= -slack) & (tp <= 1 + slack) & (tq >= -slack) & (tq <= 1 + slack)
    on = (op <= tol) & (oq <= tol) & inside & (e > 0)
    bad = np.flatnonzero(~on.any(axis=1))
    assert bad.size == 0, (f"{what}boundary edge {be[bad[0]].tolist()} "
                           f"{p[bad[0]].tolist()}->{q[bad[0]].tolist()} is on no side")
    perimeter = float(np.linalg.norm(q - p, axis=1).sum())
    assert abs(perimeter - length.sum()) <= 1e-10 * length.sum(), (
        f"{what}perimeter {perimeter} != {length.sum()}")
    corners = np.concatenate(dom.loops)
    for c in corners:
        kept = np.any((out.points[:, 0] == c[0]) & (out.points[:, 1] == c[1]))
        assert kept, f"{what}corner {c.tolist()} lost"
    kinds = out.boundary_kind
    assert np.count_nonzero(kinds == 2) == len(corners), (
        f"{what}{np.count_nonzero(kinds == 2)} corners, expected {len(corners)}")


def _edge_lengths(mesh: Mesh, packed: np.ndarray, how: str = "mean") -> tuple[np.ndarray, np.ndarray]:
    """Metric edge lengths with the core's formula (RemeshOptions.edge_length: "mean",
    sqrt((la^2 + lb^2) / 2), or "geometric", (la - lb) / ln(la / lb)) and order of
    operations (with aspect ratios of 1e6, v^T M v loses half its digits to cancellation, so
    the order matters), taken a -> b and b -> a: the geometric formula is not symmetric (its
    |la / lb - 1| < 1e-3 switch to the mean flips with the direction, up to 1e-7 relative)
    and the direction the core's report takes an edge in follows the TDS's face addresses,
    so either may be reported."""
    e = mesh.edges
    v = mesh.points[e[:, 1]] - mesh.points[e[:, 0]]

    def length(m, v):
        q = m[:, 0] * v[:, 0] * v[:, 0] + 2.0 * m[:, 1] * v[:, 0] * v[:, 1] + m[:, 2] * v[:, 1] * v[:, 1]
        return np.sqrt(np.maximum(0.0, q))

    def combine(la, lb):
        if how == "mean":
            return np.sqrt(0.5 * (la * la + lb * lb))
        r = la / lb
        with np.errstate(divide="ignore", invalid="ignore"):
            geo = (la - lb) / np.log(r)
        return np.where(np.abs(r - 1.0) < 1e-3, 0.5 * (la + lb), geo)

    ma, mb = packed[e[:, 0]], packed[e[:, 1]]
    return combine(length(ma, v), length(mb, v)), combine(length(mb, -v), length(ma, -v))


def check_report(out: Mesh, stats: dict, opts: RemeshOptions, n_in: int, what: str = "") -> None:
    """Termination and the report's consistency with the mesh it describes."""
    assert 0 <= stats["iterations"] <= opts.max_iterations, f"{what}iterations {stats['iterations']}"
    if stats["stalled"]:  # the few remaining changes stopped falling (adapt.cpp: 3 iterations)
        assert not stats["converged"], f"{what}stalled and converged"
        assert stats["iterations"] >= 4, f"{what}stalled after {stats['iterations']}"
        changes = sum(stats["history"][-1][:3])  # splits + collapses + swaps of the last one
        assert changes <= 0.01 * out.n_points, f"{what}stalled with {changes} changes"
    elif not stats["converged"] and not stats["capped"]:
        assert stats["iterations"] == opts.max_iterations, f"{what}stopped unconverged before max_iterations"
    if stats["capped"]:  # the vertex cap stopped a split: the loop may end early, never converged
        assert not stats["converged"], f"{what}capped and converged"
    assert out.n_points <= max(opts.max_vertices, n_in), (
        f"{what}{out.n_points} points > cap {opts.max_vertices}")
    assert not stats["interrupted"]
    history = np.array(stats["history"], dtype=np.int64).reshape(-1, 4)
    assert len(history) == stats["iterations"], f"{what}history has {len(history)} rows"
    for k, op in enumerate(("split", "collapse", "swap", "smooth")):
        count = stats[op + "s"]
        assert history[:, k].sum() == count, f"{what}history of {op}s does not add up to {count}"
        if not getattr(opts, f"should_{op}"):
            assert count == 0, f"{what}{op} disabled but counted {count}"
    assert sum(stats["length_histogram"]) == len(out.edges), f"{what}length histogram total"
    assert sum(stats["quality_histogram"]) == out.n_triangles, f"{what}quality histogram total"
    packed = out.point_data["metric"]
    assert packed.shape == (out.n_points, 3)
    validate_metric(packed, out.n_points)
    ab, ba = _edge_lengths(out, packed, opts.edge_length)
    lo, hi = np.minimum(ab, ba), np.maximum(ab, ba)  # each edge's reported length is one of them
    slack = 1e-9
    assert lo.min() * (1 - slack) <= stats["min_length"] <= hi.min() * (1 + slack), (
        f"{what}min_length {stats['min_length']!r} not in [{lo.min()!r}, {hi.min()!r}]")
    assert lo.max() * (1 - slack) <= stats["max_length"] <= hi.max() * (1 + slack), (
        f"{what}max_length {stats['max_length']!r} not in [{lo.max()!r}, {hi.max()!r}]")
    a, b = opts.min_length_desired, opts.max_length_desired
    both = np.mean((lo >= a) & (hi <= b))  # in range whichever way it is taken
    either = np.mean(((ab >= a) & (ab <= b)) | ((ba >= a) & (ba <= b)))
    fraction = stats["fraction_lengths_in_range"]
    one = 1.0 / len(ab)  # an edge at a threshold, rounded otherwise than in numpy
    assert both - one <= fraction <= either + one, f"{what}fraction in range {fraction} not in [{both}, {either}]"
    assert 0.0 <= stats["min_quality"] <= 1.0 + 1e-9


def remesh_options_of(p: dict) -> RemeshOptions:
    o = dict(p["options"])
    factor = o.pop("max_vertices_factor")
    return RemeshOptions(**o, max_vertices=int(min(40000, max(16, factor * p["elements"]))))


def run_remesh_case(p: dict) -> dict:
    """Build the case, remesh (p["passes"] times), check everything; returns a summary."""
    dom = build_domain(p)
    holes = 1 if p["shape"] == "hole" else 0
    opts = remesh_options_of(p)
    mesh = dom.mesh
    summary = {}
    for k in range(p["passes"]):
        metric = metric_field(mesh, dom, p)
        assert metric.shape == (mesh.n_points, 2, 2)
        assert np.isfinite(metric).all()
        what = f"pass {k}: "
        expected = predicted_triangles(mesh, metric)
        if expected > 4.0 * opts.max_vertices:  # refused, with the numbers
            with pytest.raises(ValueError, match="asks for about"):
                remesh(mesh, metric, opts)
            return dict(refused=True)
        out, stats = remesh(mesh, metric, opts)
        check_invariants(out, dom, holes, what)
        check_report(out, stats, opts, mesh.n_points, what)
        summary = dict(triangles_in=mesh.n_triangles, triangles=out.n_triangles,
                       iterations=stats["iterations"],
                       converged=stats["converged"], stalled=stats["stalled"],
                       in_range=stats["fraction_lengths_in_range"])
        mesh = out
    return summary


SETTINGS = dict(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


@pytest.mark.parametrize("kind", KINDS)
def test_remesh_keeps_invariants(kind):
    @settings(max_examples=max(3, EXAMPLES // len(KINDS)), **SETTINGS)
    @given(p=case_params(kinds=(kind,)))
    def run(p):
        run_remesh_case(p)

    run()


@pytest.mark.parametrize("seed", range(max(5, EXAMPLES // 5)))
def test_remesh_random_cases(seed):
    # hypothesis favours small examples; these are the soak's first cases, of every kind
    # in turn, at the soak's sizes
    run_remesh_case(random_case(seed, kinds=(KINDS[seed % len(KINDS)],)))


@settings(max_examples=max(5, EXAMPLES // 3), **SETTINGS)
@given(p=case_params(kinds=("discontinuous", "anisotropic")))
def test_remesh_survives_extreme_metrics(p):
    # the two kinds most likely to stall or invert, at their extremes
    p = {**p, "jump_exp": 8.0, "aspect_metric_exp": 6.0}
    run_remesh_case(p)


def test_generated_domains_cover_every_shape():
    # the generators themselves: each shape is a valid mesh of the expected topology
    for shape in SHAPES:
        p = dict(shape=shape, cells=6, aspect_exp=0.3, jitter=0.2, quarter=1, angle=None,
                 scale_exp=0.0, offset=[1.0, -2.0], seed=3)
        dom = build_domain(p)
        holes = 1 if shape == "hole" else 0
        check_invariants(dom.mesh, dom, holes)
        expected = {"rectangle": 4, "jittered": 4, "quad": 4, "lshape": 6, "hole": 8}[shape]
        assert sum(len(loop) for loop in dom.loops) == expected


def test_checks_reject_broken_meshes():
    # the checker itself can fail: each of these breaks exactly one invariant
    p = dict(shape="lshape", cells=4, aspect_exp=0.0, jitter=0.0, quarter=0, angle=None,
             scale_exp=0.0, offset=[0.0, 0.0], seed=1)
    dom = build_domain(p)
    mesh = dom.mesh
    kind = mesh.boundary_kind
    side = int(np.flatnonzero(kind == 1)[0])
    corner = int(np.flatnonzero(kind == 2)[0])
    inner = int(np.flatnonzero(kind == 0)[0])

    def moved(i, delta):
        pts = mesh.points.copy()
        pts[i] += delta
        return Mesh(pts, mesh.triangles)

    centre = mesh.points.mean(axis=0)
    inward = 1e-9 * (centre - mesh.points[side]) / np.linalg.norm(centre - mesh.points[side])
    broken = {
        "side point off the side": moved(side, inward),
        "corner moved": moved(corner, 1e-9 * (centre - mesh.points[corner])),
        "triangle dropped": Mesh(mesh.points[np.unique(mesh.triangles[1:])],
                                 np.searchsorted(np.unique(mesh.triangles[1:]), mesh.triangles[1:])),
        "triangle flipped": Mesh(mesh.points, np.vstack([mesh.triangles[:1, ::-1], mesh.triangles[1:]])),
        "interior point pushed out": moved(inner, [0.0, 10.0]),
    }
    for name, bad in broken.items():
        with pytest.raises((AssertionError, MeshTopologyError)):
            check_invariants(bad, dom, holes=0, what=name)
    check_invariants(mesh, dom, holes=0)


# ------------------------------------------------------------------ other operations
def run_split_case(p: dict) -> dict:
    """split_edges on a random subset of edges (with duplicates and reversed pairs)."""
    dom = build_domain(p)
    holes = 1 if p["shape"] == "hole" else 0
    mesh = dom.mesh
    rng = np.random.default_rng(p["metric_seed"])
    metric = pack(metric_field(mesh, dom, p))
    e = mesh.edges
    pick = e[rng.random(len(e)) < p["fraction"]]
    pick = np.concatenate([pick, pick[: len(pick) // 4, ::-1]])  # repeats, reversed
    pick = pick[rng.permutation(len(pick))]
    b_in = len(np.unique(mesh.boundary_edges))
    pts, tris, mt, count = _core.split_edges(mesh.points, mesh.triangles, metric, pick, p["min_angle"])
    out = Mesh(pts, tris, point_data={"metric": mt})
    check_invariants(out, dom, holes)
    unique = len(np.unique(np.sort(pick, axis=1), axis=0)) if len(pick) else 0
    assert 0 <= count <= unique
    assert out.n_points == mesh.n_points + count
    boundary_splits = len(np.unique(out.boundary_edges)) - b_in
    assert out.n_triangles == mesh.n_triangles + 2 * count - boundary_splits
    np.testing.assert_array_equal(out.points[: mesh.n_points], mesh.points)  # old points stay
    validate_metric(mt, out.n_points)
    if p["min_angle"] > 0:
        floor = min(p["min_angle"], mesh.min_angles.min())
        assert out.min_angles.min() >= floor - 1e-9
    return dict(splits=int(count))


@settings(max_examples=max(5, EXAMPLES // 2), **SETTINGS)
@given(p=case_params(op="split_edges"))
def test_split_edges_keeps_invariants(p):
    run_split_case(p)


def _relative_eigenvalues(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 2) eigenvalues of b relative to a (of a^-1/2 b a^-1/2): scale-free comparisons
    (pass differences as b, so that equal metrics give exactly 0 at any anisotropy)."""
    lam, vec = np.linalg.eigh(a)
    inv_half = np.einsum("nij,nj,nkj->nik", vec, lam**-0.5, vec)
    return np.linalg.eigvalsh(inv_half @ b @ inv_half)


def _growth(mesh: Mesh, g: np.ndarray, beta: float):
    """Per directed edge (a, b): how much of a's metric, grown by beta per unit length
    along the edge, b's metric contains (>= 1 when the gradation bound holds)."""
    e = mesh.edges
    ab = np.vstack([e, e[:, ::-1]])
    v = mesh.points[ab[:, 1]] - mesh.points[ab[:, 0]]
    la = np.sqrt(np.einsum("ei,eij,ej->e", v, g[ab[:, 0]], v))
    grown = (1.0 + la * np.log(beta))[:, None, None] ** -2 * g[ab[:, 0]]
    return ab, 1.0 + _relative_eigenvalues(grown, g[ab[:, 1]] - grown).min(axis=1)


def run_gradate_case(p: dict) -> dict:
    """Gradation only refines, and bounds the growth along every edge (beta per unit
    length, up to gradation.cpp's tolerance of 1e-3 per eigen-direction; tests/test_gradation.py
    checks it direction by direction)."""
    dom = build_domain(p)
    mesh = dom.mesh
    m = metric_field(mesh, dom, p)
    beta = p["beta"]
    g = gradate(mesh, m, beta)
    validate_metric(g, mesh.n_points)
    # g contains m: in m's own frame, no eigenvalue of g below 1, up to the round-off of
    # a matrix of condition number cond (m symmetrised as the core reads it)
    m = unpack(pack(m))
    refine = _relative_eigenvalues(m, g - m).min(axis=1)
    lam = np.linalg.eigvalsh(m)
    ok = refine >= -(1e-9 + 1e-14 * lam[:, 1] / lam[:, 0])
    assert ok.all(), (f"gradation coarsened the metric at point {np.flatnonzero(~ok)[0]}: "
                      f"{refine[~ok].min():.3g}")
    # sizes grow by at most beta per unit length, in every direction, for the metric and
    # for the same sizes made isotropic; the sweeps stop once no metric is refined by
    # more than 1e-3 in any direction (plus round-off)
    iso = np.sqrt(np.linalg.det(m))[:, None, None] * np.eye(2)
    for graded in (g, gradate(mesh, iso, beta)):
        ab, growth = _growth(mesh, graded, beta)
        ok = growth >= (1.0 - 1e-6) / (1.0 + 1e-3)
        assert ok.all(), f"growth along edge {ab[~ok][0].tolist()} exceeds beta = {beta}: {growth[~ok].min():.6g}"
    return {}


@settings(max_examples=max(5, EXAMPLES // 2), **SETTINGS)
@given(p=case_params(op="gradate"))
def test_gradate_refines_and_bounds_growth(p):
    run_gradate_case(p)


def test_gradation_bound_holds_for_anisotropic_metrics():
    # a asks for size 0.1 along x, b (a unit away along x) for 100: b must be refined to
    # about 0.1 (1 + 10 ln 2) along x, though its yy = 1e6 dwarfs the change of xx
    mesh = Mesh(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]]), np.array([[0, 1, 2]]))
    m = unpack(np.array([[100.0, 0.0, 1e6], [1e-4, 0.0, 1e6], [1e-4, 0.0, 1e6]]))
    _, growth = _growth(mesh, gradate(mesh, m, 2.0), 2.0)
    assert growth.min() >= 0.97


def run_polish_case(p: dict) -> dict:
    """polish keeps the triangles, the corners and the boundary; the maximum never rises."""
    dom = build_domain(p)
    holes = 1 if p["shape"] == "hole" else 0
    mesh = dom.mesh
    rng = np.random.default_rng(p["metric_seed"])
    k = rng.normal(0, 3, 2) / dom.diameter
    c = dom.center
    amp = rng.normal() / dom.diameter**2

    def f(x, y):
        u, v = x - c[0], y - c[1]
        return np.sin(k[0] * u + k[1] * v) + amp * (u**2 - u * v)

    opts = PolishOptions(**p["polish"])
    out, rep = polish(mesh, f, opts, seed=p["seed"] % 1000)
    check_invariants(out, dom, holes)
    np.testing.assert_array_equal(out.triangles, mesh.triangles)
    assert rep.error_after <= rep.error_before * (1 + 1e-12)
    floor = min(opts.min_angle, mesh.min_angles.min())
    assert out.min_angles.min() >= floor - 1e-9
    return dict(moves=rep.moves)


@settings(max_examples=max(4, EXAMPLES // 3), **SETTINGS)
@given(p=case_params(op="polish"))
def test_polish_keeps_invariants(p):
    run_polish_case(p)


def test_boundary_edges_are_the_half_edges_in_one_triangle_only():
    """Mesh.boundary_edges (sorted keys, lone ones looked up) against the definition, in
    half-edge order: a grid with holes punched in it, and triangles repeated or sharing
    an edge three times (not boundary)."""
    rng = np.random.default_rng(3)
    start = grid(0.0, 1.0, 0.0, 1.0, 40, 30)
    kept = start.triangles[rng.random(start.n_triangles) > 0.2]
    odd = np.vstack([kept, kept[:5], [[0, 1, start.n_points - 1]]])
    for tris in (start.triangles, kept, odd):
        mesh = Mesh(start.points, tris)
        half = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        key = np.minimum(half[:, 0], half[:, 1]) * mesh.n_points + np.maximum(half[:, 0], half[:, 1])
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        assert np.array_equal(mesh.boundary_edges, half[counts[inverse] == 1])
    assert Mesh(start.points, start.triangles[:0]).boundary_edges.shape == (0, 2)
