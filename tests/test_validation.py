"""Bad input at the API boundary: each class gets a ValueError (or MeshTopologyError from
the checker) whose message names the problem and the offending index or value.

Classes already covered elsewhere are not repeated here: clockwise / repeated / out-of-range
triangles through remesh, a NaN point, coinciding points and a bow tie through remesh,
absurd metrics (test_operations.py); validate_metric's four errors and linf_metric's
argument errors (test_metric.py); adapt's argument errors (test_adapt.py).
"""

import re

import numpy as np
import pytest
from anisoadapt import MeshTopologyError
from anisoadapt.adapt import MetricOptions, adapt
from anisoadapt.mesh import Mesh, grid, rectangle
from anisoadapt.metric import gradate, linf_metric
from anisoadapt.options import PolishOptions, RemeshOptions
from anisoadapt.remesh import remesh

SQUARE_POINTS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
SQUARE_TRIS = np.array([[0, 1, 2], [0, 2, 3]])


def iso(n, h=1.0):
    return np.tile(np.eye(2) / h**2, (n, 1, 1))


def exact(text):
    """A `match` pattern for this literal text."""
    return re.escape(text)


# ------------------------------------------------------------------ the Mesh object
@pytest.mark.parametrize(
    ("points", "triangles", "message"),
    [
        (np.zeros((4, 3)), SQUARE_TRIS, "points has shape (4, 3), expected (N, 2)"),
        (np.zeros(8), SQUARE_TRIS, "points has shape (8,), expected (N, 2)"),
        (SQUARE_POINTS, SQUARE_TRIS[:, :2], "triangles has shape (2, 2), expected (M, 3)"),
        (SQUARE_POINTS, SQUARE_TRIS[:, :, None], "triangles has shape (2, 3, 1), expected (M, 3)"),
        (SQUARE_POINTS, SQUARE_TRIS + 0.5, "triangles must hold integer vertex indices"),
        (SQUARE_POINTS, np.array([[0, 1, np.nan], [0, 2, 3]]), "triangles must hold integer vertex indices"),
        (SQUARE_POINTS, SQUARE_TRIS - 1, "triangles index points in [-1, 2], expected [0, 3]"),
        (SQUARE_POINTS, SQUARE_TRIS + 2, "triangles index points in [2, 5], expected [0, 3]"),
        (np.array([[0, 0], [1, 0], [np.inf, 1], [0, 1]]), SQUARE_TRIS, "point 2 is not finite: [inf, 1.0]"),
        (np.array([[0, 0], [1, 0], [1, 1], [0, -np.inf]]), SQUARE_TRIS, "point 3 is not finite: [0.0, -inf]"),
    ],
)
def test_mesh_rejects_bad_arrays(points, triangles, message):
    with pytest.raises(ValueError, match=exact(message)):
        Mesh(points, triangles)


def test_mesh_rejects_non_numeric_points():
    with pytest.raises(ValueError, match="could not convert string to float"):
        Mesh(np.array([["a", "b"]] * 4), SQUARE_TRIS)


def test_checker_names_duplicates_and_orientation():
    dup = Mesh(np.array([[0.0, 0], [1, 0], [0, 1], [1, 1], [1, 0]]), np.array([[0, 1, 2], [4, 3, 2]]))
    with pytest.raises(MeshTopologyError, match=exact("points 1 and 4 coincide")):
        dup.check()
    with pytest.raises(MeshTopologyError, match=exact("triangle 0 is not counter-clockwise")):
        Mesh(SQUARE_POINTS, SQUARE_TRIS[:, ::-1]).check()
    with pytest.raises(MeshTopologyError, match=exact("half-edge (0, 1) is used twice")):
        Mesh(np.array([[0.0, 0], [1, 0], [0, 1], [1, 1]]), np.array([[0, 1, 2], [0, 1, 3]])).check()
    with pytest.raises(MeshTopologyError, match=exact("point 4 is in no triangle")):
        Mesh(np.vstack([SQUARE_POINTS, [[5.0, 5.0]]]), SQUARE_TRIS).check()


# ------------------------------------------------------------------ topology, through remesh
def _two_fans():
    """Vertex 0 is the centre of two separate closed fans (a double cover)."""
    th = np.arange(6) * np.pi / 3
    ring_a = np.column_stack([np.cos(th), np.sin(th)])
    ring_b = 2.0 * np.column_stack([np.cos(th + 0.3), np.sin(th + 0.3)])
    tris = [[0, 1 + i, 1 + (i + 1) % 6] for i in range(6)] + [[0, 7 + i, 7 + (i + 1) % 6] for i in range(6)]
    return np.vstack([[0.0, 0.0], ring_a, ring_b]), np.array(tris)


TOPOLOGY = [
    # zero area: three collinear points
    (np.array([[0, 0], [1, 0], [2, 0], [0, 1.0]]), np.array([[0, 1, 2], [0, 1, 3]]),
     "triangle 0 is clockwise or has zero area"),
    (np.vstack([SQUARE_POINTS, [[5.0, 5.0]]]), SQUARE_TRIS, "point 4 is in no triangle"),
    # two triangles sharing an edge in the same direction (overlapping, one is "flipped over")
    (np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), np.array([[0, 1, 2], [0, 1, 3]]),
     ("edge (0, 1) is used twice in the same direction: "
      "the mesh is non-manifold or not consistently oriented")),
    # three triangles on one edge
    (np.array([[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.5, 2]]), np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]),
     "edge (0, 1) is used twice in the same direction"),
    # the same triangle twice
    (SQUARE_POINTS, np.array([[0, 1, 2], [0, 1, 2], [0, 2, 3]]),
     "edge (1, 2) is used twice in the same direction"),
    # T-junction: vertex 4 hangs on the diagonal 0-2 of the square
    (np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]), np.array([[0, 1, 2], [0, 4, 3], [4, 2, 3]]),
     "point 2 is a non-manifold boundary vertex (two boundary fans meet)"),
    (*_two_fans(), "point 0 is a non-manifold vertex (its triangles form several fans)"),
]


@pytest.mark.parametrize(("points", "triangles", "message"), TOPOLOGY)
def test_remesh_rejects_bad_topology(points, triangles, message):
    mesh = Mesh(points, triangles)
    with pytest.raises(ValueError, match=exact(message)):
        remesh(mesh, iso(mesh.n_points))


def test_remesh_rejects_empty_meshes():
    with pytest.raises(ValueError, match=exact("mesh has 0 points, needs at least 3")):
        remesh(Mesh(np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match=exact("mesh has no triangles")):
        remesh(Mesh(SQUARE_POINTS[:3], np.zeros((0, 3), dtype=np.int64)), iso(3))


# ------------------------------------------------------------------ metrics, through remesh
SQUARE = Mesh(SQUARE_POINTS, SQUARE_TRIS)


@pytest.mark.parametrize(
    ("metric", "message"),
    [
        (np.array([[1, 0, 1], [1, 0, 1], [np.nan, 0, 1], [1, 0, 1.0]]), "metric at point 2 is not finite"),
        (np.array([[1, 0, 1], [1, 0, 1], [1, 0, 1], [1, np.inf, 1.0]]), "metric at point 3 is not finite"),
        (np.array([[1, 0, 1], [1, 2, 1], [1, 0, 1], [1, 0, 1.0]]),
         "metric at point 1 is not positive definite: [[1.0, 2.0], [2.0, 1.0]]"),
        (np.array([[1, 0, 1], [1, 0, 1], [0, 0, 0], [1, 0, 1.0]]),
         "metric at point 2 is not positive definite: [[0.0, 0.0], [0.0, 0.0]]"),
        (np.array([[1, 0, 1], [1, 0, 1], [1, 0, 1], [-1, 0, -1.0]]),
         "metric at point 3 is not positive definite: [[-1.0, 0.0], [0.0, -1.0]]"),
        (np.stack([np.eye(2), np.eye(2), np.array([[1.0, 0.5], [0.0, 1.0]]), np.eye(2)]),
         "metric at point 2 is not symmetric: [[1.0, 0.5], [0.0, 1.0]]"),
        (iso(5), "metric has shape (5, 2, 2), expected (4, 2, 2) or (4, 3)"),
        (np.ones((4, 4)), "metric has shape (4, 4), expected (4, 2, 2) or (4, 3)"),
        (None, "metric has shape (), expected (4, 2, 2) or (4, 3)"),
    ],
)
def test_remesh_rejects_bad_metrics(metric, message):
    with pytest.raises(ValueError, match=exact(message)):
        remesh(SQUARE, metric)


def test_hessian_not_finite_names_the_point():
    mesh = grid(0, 1, 0, 1, 2, 2)
    h = np.zeros((9, 2, 2))
    h[4, 1, 0] = np.nan
    with pytest.raises(ValueError, match=exact("hessian is not finite at point 4 (0.5, 0.5)")):
        linf_metric(mesh, h, elements=100)
    h[4, 1, 0] = np.inf
    with pytest.raises(ValueError, match=exact("hessian is not finite at point 4 (0.5, 0.5)")):
        adapt(lambda x, y: x * y, mesh=mesh, elements=100, hessian=lambda x, y: h, polish_options=None)


# ------------------------------------------------------------------ element budgets
def test_element_budgets():
    mesh = grid(0, 1, 0, 1, 2, 2)
    with pytest.raises(ValueError, match=exact("elements must be >= 2, got 1")):
        rectangle(0, 1, 0, 1, elements=1)
    with pytest.raises(ValueError, match=exact("elements must be >= 2, got nan")):
        linf_metric(mesh, np.zeros((9, 2, 2)), elements=np.nan)
    with pytest.raises(ValueError, match=exact("elements must be an integer >= 2, got 1.5")):
        adapt(lambda x, y: x, mesh=mesh, elements=1.5)
    # far more than memory allows: refused before any remeshing
    with pytest.raises(ValueError, match=r"the metric asks for about 2\.\d+e\+11 triangles, more than the "
                       r"50000000 vertices allowed \(RemeshOptions\.max_vertices\)"):
        adapt(lambda x, y: x * x, mesh=mesh, elements=10**12, iterations=1, polish_options=None)
    with pytest.raises(ValueError, match=exact("max_vertices must be >= 3, got 2")):
        RemeshOptions(max_vertices=2)


# ------------------------------------------------------------------ options
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(min_length_desired=1.5),
         "need 0 < min_length_desired < max_length_desired, got 1.5 and 1.4142135623730951"),
        (dict(min_length_desired=0.0), "need 0 < min_length_desired < max_length_desired, got 0.0 and"),
        (dict(max_length_desired=np.nan),
         "need 0 < min_length_desired < max_length_desired, got 0.7071067811865475 and nan"),
        (dict(min_quality_allowed=1.0), "min_quality_allowed must be in [0, 1), got 1.0"),
        (dict(min_quality_allowed=-0.1), "min_quality_allowed must be in [0, 1), got -0.1"),
        (dict(min_quality_smoothing=np.nan), "min_quality_smoothing must be in [0, 1), got nan"),
        (dict(max_iterations=-1), "max_iterations (-1) and smoothing_steps (2) must be >= 0"),
        (dict(smoothing_steps=-3), "max_iterations (30) and smoothing_steps (-3) must be >= 0"),
        (dict(convergence_fraction=1.0), "convergence_fraction must be in [0, 1), got 1.0"),
        (dict(convergence_fraction=np.nan), "convergence_fraction must be in [0, 1), got nan"),
        (dict(swap_criterion="delaunay"), "swap_criterion must be 'quality' or 'error', got 'delaunay'"),
    ],
)
def test_remesh_options(kwargs, message):
    with pytest.raises(ValueError, match=exact(message)):
        RemeshOptions(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(iterations=-1), "iterations must be >= 0, got -1"),
        (dict(min_angle=60.0), "min_angle must be in [0, 60) degrees, got 60.0"),
        (dict(min_angle=-1.0), "min_angle must be in [0, 60) degrees, got -1.0"),
        (dict(fit_order=13), "fit_order must be in [0, order], got 13"),
        (dict(order=1, fit_order=0), "order must be >= 2, got 1"),
        (dict(tail=1.0), "tail must be in [0, 1), got 1.0"),
        (dict(fraction=0.0), "fraction must be in (0, 1], got 0.0"),
        (dict(spike_rounds=-1), "spike_rounds must be >= 0, got -1"),
        (dict(patience=0), "patience must be >= 1, got 0"),
        (dict(directions=1), "directions must be >= 2, got 1"),
    ],
)
def test_polish_options(kwargs, message):
    with pytest.raises(ValueError, match=exact(message)):
        PolishOptions(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(max_aspect=0.5), "max_aspect must be >= 1, got 0.5"),
        (dict(max_aspect=np.nan), "max_aspect must be >= 1, got nan"),
        (dict(h_min=0.0), "h_min must be > 0, got 0.0"),
        (dict(h_max=-1.0), "h_max must be > 0, got -1.0"),
    ],
)
def test_metric_options(kwargs, message):
    with pytest.raises(ValueError, match=exact(message)):
        MetricOptions(**kwargs)


def test_linf_metric_and_gradation_arguments():
    mesh = grid(0, 1, 0, 1, 2, 2)
    h = np.zeros((9, 2, 2))
    with pytest.raises(ValueError, match=exact("max_aspect must be >= 1, got 0.5")):
        linf_metric(mesh, h, elements=10, max_aspect=0.5)
    message = "need 0 < h_min < h_max, got h_min=0.0, h_max=1.4142135623730951"
    with pytest.raises(ValueError, match=exact(message)):
        linf_metric(mesh, h, elements=10, h_min=0.0)
    with pytest.raises(ValueError, match=exact("scale must be (9,) finite and positive")):
        linf_metric(mesh, h, elements=10, scale=-np.ones(9))
    with pytest.raises(ValueError, match=exact("gradation must be > 1")):
        gradate(mesh, iso(9), np.nan)
    with pytest.raises(ValueError, match=exact("metric is not symmetric positive definite")):
        gradate(mesh, -iso(9), 1.5)
