"""Gradation (cpp/src/gradation.cpp) on random anisotropic metrics, checked direction by direction.

The bound gradation.cpp documents (Alauzet 2010, metric-space gradation): along every
edge p -> q, in every direction u,

    sqrt(u^T M_q u) >= sqrt(u^T M_p u) / (1 + l_pq ln beta) / sqrt(1 + 1e-3),

with l_pq = sqrt(e^T M_p e) the edge's length in p's graded metric: sizes grow by at most
a factor beta per unit of metric length, up to the core's stopping tolerance (a metric is
left alone when the spread one is finer by at most 1e-3 in every direction).
"""

from __future__ import annotations

import numpy as np
from anisoadapt.generators import rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import gradate
from hypothesis import given, settings
from hypothesis import strategies as st

TOLERANCE = 1e-3  # gradation.cpp kTolerance
DIRECTIONS = 64


def random_metric(rng: np.random.Generator, points: np.ndarray, aspect: float, rotation: str) -> np.ndarray:
    """(n, 2, 2) SPD metrics with sizes over two decades and up to `aspect` between the axes."""
    n = len(points)
    size = 10.0 ** rng.uniform(-2, 0, n)
    ratio = aspect ** rng.uniform(0, 1, n)
    theta = np.full(n, rng.uniform(0, np.pi)) + (rng.uniform(0, np.pi, n) if rotation == "random" else 0.0)
    c, s = np.cos(theta), np.sin(theta)
    r = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -1)  # columns: eigenvectors
    lam = np.stack([size**-2, (size * ratio) ** -2], -1)
    return np.einsum("nij,nj,nkj->nik", r, lam, r)


def bound_violation(mesh, g: np.ndarray, beta: float) -> float:
    """Largest relative shortfall of sqrt(u^T M_q u) against the bound over all directed
    edges p -> q and DIRECTIONS unit directions u (<= 0 when the bound holds)."""
    e = mesh.edges
    p, q = np.vstack([e, e[:, ::-1]]).T
    v = mesh.points[q] - mesh.points[p]
    l_pq = np.sqrt(np.einsum("ei,eij,ej->e", v, g[p], v))
    t = np.linspace(0, np.pi, DIRECTIONS, endpoint=False)
    u = np.stack([np.cos(t), np.sin(t)], -1)
    size_q = np.sqrt(np.einsum("di,eij,dj->ed", u, g[q], u))
    allowed = np.sqrt(np.einsum("di,eij,dj->ed", u, g[p], u)) / (1.0 + l_pq * np.log(beta))[:, None]
    return float((1.0 - size_q / (allowed / np.sqrt(1.0 + TOLERANCE))).max())


@settings(max_examples=60, derandomize=True, deadline=None, database=None)
@given(seed=st.integers(0, 2**32 - 1), elements=st.integers(8, 400), beta=st.floats(1.05, 3.0),
       aspect_exp=st.floats(0, 4), rotation=st.sampled_from(["fixed", "random"]))
def test_graded_metric_satisfies_the_bound_in_every_direction(seed, elements, beta, aspect_exp, rotation):
    rng = np.random.default_rng(seed)
    mesh = rectangle(0.0, 1.0 + rng.uniform(0, 2), 0.0, 1.0, elements=elements)
    m = random_metric(rng, mesh.points, 10.0**aspect_exp, rotation)
    g = gradate(mesh, m, beta)
    # round-off of the simultaneous reduction grows with the anisotropy (1e4: metric
    # eigenvalues 1e8 apart)
    assert bound_violation(mesh, g, beta) <= 1e-9 * 10.0 ** (2 * aspect_exp)
    # gradation only refines: g contains m in every direction
    t = np.linspace(0, np.pi, DIRECTIONS, endpoint=False)
    u = np.stack([np.cos(t), np.sin(t)], -1)
    ratio = np.einsum("di,nij,dj->nd", u, g, u) / np.einsum("di,nij,dj->nd", u, m, u)
    assert ratio.min() >= 1.0 - 1e-9 * 10.0 ** (2 * aspect_exp)


def test_fine_direction_of_an_anisotropic_metric_is_graded():
    # The case: b, a unit from a along x, asks for size 100 along x beside a's 0.1;
    # its yy = 1e6 used to hide the change from the stop test.
    mesh = Mesh(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]]), np.array([[0, 1, 2]]))
    m = np.zeros((3, 2, 2))
    m[:, 1, 1] = 1e6
    m[:, 0, 0] = [100.0, 1e-4, 1e-4]
    g = gradate(mesh, m, 2.0)
    # b's size along x: at most 0.1 (1 + 10 ln 2), up to the tolerance
    assert g[1, 0, 0] ** -0.5 <= 0.1 * (1 + 10 * np.log(2.0)) * np.sqrt(1 + TOLERANCE)
    assert bound_violation(mesh, g, 2.0) <= 1e-12
