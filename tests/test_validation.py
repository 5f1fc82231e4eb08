"""Bad input at the API boundary: each class gets a ValueError (or MeshTopologyError from
the checker) whose message names the problem and the offending index or value.

``BAD_INPUTS`` is the table of the closing note: one or more rows per bad-input class of
the robustness issue (wrong shapes or dtypes, NaN/inf coordinates or values, duplicate
vertices, out-of-range or repeated indices, clockwise or zero-area triangles, non-manifold
or non-conforming input, non-SPD metrics, element budgets < 2 or absurdly large), each
with the exception and the exact message it must raise. ``python tests/test_validation.py``
runs every row and prints the markdown table of what was actually raised.

The other tests go through each validator's cases in more detail (options, topology,
metrics).
"""

import re

import numpy as np
import pytest
from anisoadapt import MeshTopologyError, _core
from anisoadapt.adapt import MetricOptions, adapt
from anisoadapt.generators import grid, rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import gradate, linf_metric
from anisoadapt.nodal import NodalFunction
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
    # T-junction: vertex 4 hangs on the diagonal 0-2 of the square (0 and 2 both start two
    # boundary half-edges: the smallest is named)
    (np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]), np.array([[0, 1, 2], [0, 4, 3], [4, 2, 3]]),
     "point 0 is a non-manifold boundary vertex (two boundary fans meet)"),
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
        (dict(lp_directions=1), "lp_directions must be >= 2, got 1"),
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
        (dict(h_min=0.0), "h_min must be a finite number > 0, got 0.0"),
        (dict(h_max=-1.0), "h_max must be a finite number > 0, got -1.0"),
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
    with pytest.raises(ValueError, match=exact("h_min must be a finite number > 0, got 0.0")):
        linf_metric(mesh, h, elements=10, h_min=0.0)  # MetricOptions validates it
    message = "need 0 < h_min < h_max, got h_min=2.0, h_max=1.4142135623730951"
    with pytest.raises(ValueError, match=exact(message)):
        linf_metric(mesh, h, elements=10, h_min=2.0)  # h_max defaults to the diameter
    with pytest.raises(ValueError, match=exact("scale must be (9,) finite and positive")):
        linf_metric(mesh, h, elements=10, scale=-np.ones(9))
    with pytest.raises(ValueError, match=exact("gradation must be > 1")):
        gradate(mesh, iso(9), np.nan)
    with pytest.raises(ValueError, match=exact("metric is not symmetric positive definite")):
        gradate(mesh, -iso(9), 1.5)


# ------------------------------------------------------------------ the table
def _fan(k, step_deg, closed):
    """Vertex 0 at the origin and k ring points at angles 0, step, 2 step, ... (radii
    growing, so they are distinct); triangles (0, i, i+1), the ring closed or not."""
    th = np.radians(np.arange(k) * step_deg)
    r = 1.0 + 0.1 * np.arange(k)
    points = np.vstack([[0.0, 0.0], np.column_stack([r * np.cos(th), r * np.sin(th)])])
    tris = [[0, 1 + i, 1 + (i + 1) % k] for i in range(k if closed else k - 1)]
    return Mesh(points, np.array(tris))


def _stacked():
    """A 3 x 3 grid of the unit square and a 2 x 2 grid of [0.25, 0.75]^2 on top of it:
    each valid, counter-clockwise and manifold, but they overlap."""
    a, b = grid(0, 1, 0, 1, 3, 3), grid(0.25, 0.75, 0.25, 0.75, 2, 2)
    return Mesh(np.vstack([a.points, b.points]), np.vstack([a.triangles, b.triangles + a.n_points]))


def _remesh(points, triangles, metric=None):
    mesh = Mesh(np.asarray(points, dtype=float), np.asarray(triangles))
    return remesh(mesh, iso(mesh.n_points) if metric is None else metric)


def _core_remesh(points, triangles, metric=None):
    """The C++ entry point itself (no Python-side checks before it)."""
    metric = np.tile([1.0, 0.0, 1.0], (len(points), 1)) if metric is None else metric
    return _core.remesh(points, triangles, metric, RemeshOptions().to_core())


def _square_metric(row):
    m = np.tile([1.0, 0.0, 1.0], (4, 1))
    m[2] = row
    return m


FLAT = grid(0, 1, 0, 1, 4, 4)  # 25 points


def _nan_hessian(n, bad):
    h = np.zeros((n, 2, 2))
    h[bad, 1, 0] = np.nan
    return h


def _adapt(f, **kw):
    return adapt(f, **{"mesh": FLAT, "elements": 50, "iterations": 1, "polish_options": None, **kw})


# (class, input, call, exception, message: exact text, or a regex when it starts with ^)
BAD_INPUTS = [
    ("wrong shape", "points (4, 3)", lambda: Mesh(np.zeros((4, 3)), SQUARE_TRIS),
     ValueError, "points has shape (4, 3), expected (N, 2)"),
    ("wrong shape", "triangles (2, 2)", lambda: Mesh(SQUARE_POINTS, SQUARE_TRIS[:, :2]),
     ValueError, "triangles has shape (2, 2), expected (M, 3)"),
    ("wrong shape", "points (4, 1) straight into _core.remesh",
     lambda: _core_remesh(SQUARE_POINTS[:, :1], SQUARE_TRIS), ValueError, "points has shape (4, 1), expected (N, 2)"),
    ("wrong shape", "metric (5, 2, 2) for 4 points", lambda: remesh(Mesh(SQUARE_POINTS, SQUARE_TRIS), iso(5)),
     ValueError, "metric has shape (5, 2, 2), expected (4, 2, 2) or (4, 3)"),
    ("wrong shape", "f returns a scalar", lambda: _adapt(lambda x, y: 1.0),
     ValueError, ("f returned an array of shape () when evaluated at the mesh vertices of shape (41,); "
     "f(x, y) must return an array of the same shape as x")),
    ("wrong shape", "hessian(x, y) returns (25, 3)",
     lambda: _adapt(lambda x, y: x * y, hessian=lambda x, y: np.zeros((25, 3))),
     ValueError, "hessian(x, y) returned shape (25, 3), expected (25, 2, 2)"),
    ("wrong shape", "nodal values (3,) on 25 points", lambda: NodalFunction(FLAT, np.ones(3)),
     ValueError, "values has shape (3,), expected (25,): one per mesh point"),
    ("wrong dtype", "triangles 0.5 + integers", lambda: Mesh(SQUARE_POINTS, SQUARE_TRIS + 0.5),
     ValueError, "triangles must hold integer vertex indices"),
    ("wrong dtype", "points of strings", lambda: Mesh(np.array([["a", "b"]] * 4), SQUARE_TRIS),
     ValueError, "^could not convert string to float: .*'a'"),
    ("wrong dtype", "f returns strings", lambda: _adapt(lambda x, y: np.full(x.shape, "a")),
     ValueError, "^could not convert string to float: .*'a'"),
    ("wrong dtype", "f returns complex values", lambda: _adapt(lambda x, y: x + 1j * y),
     ValueError, "f returned complex values at the mesh points; real values are required"),
    ("wrong dtype", "elements='100'", lambda: _adapt(lambda x, y: x * y, elements="100"),
     ValueError, "elements must be an integer >= 2, got 100"),
    ("wrong dtype", "triangles of bools", lambda: Mesh(SQUARE_POINTS, SQUARE_TRIS.astype(bool)),
     ValueError, "triangles must hold integer vertex indices, got dtype bool"),
    ("wrong dtype", "complex points", lambda: Mesh(SQUARE_POINTS + 1j, SQUARE_TRIS),
     ValueError, "points must be real, got dtype complex128"),
    ("NaN/inf coordinates", "point 2 = (inf, 1)",
     lambda: Mesh(np.array([[0, 0], [1, 0], [np.inf, 1], [0, 1]]), SQUARE_TRIS),
     ValueError, "point 2 is not finite: [inf, 1.0]"),
    ("NaN/inf coordinates", "point 1 = (NaN, 0) straight into _core.remesh",
     lambda: _core_remesh(np.array([[0, 0], [np.nan, 0], [1, 1], [0, 1.0]]), SQUARE_TRIS),
     ValueError, "point 1 is not finite"),
    ("NaN/inf values", "metric NaN at point 2", lambda: remesh(SQUARE, _square_metric([np.nan, 0, 1])),
     ValueError, "metric at point 2 is not finite"),
    ("NaN/inf values", "Hessian NaN at point 4",
     lambda: linf_metric(grid(0, 1, 0, 1, 2, 2), _nan_hessian(9, 4), elements=100),
     ValueError, "hessian is not finite at point 4 (0.5, 0.5)"),
    ("NaN/inf values", "nodal value NaN at point 3",
     lambda: NodalFunction(FLAT, np.where(np.arange(25) == 3, np.nan, 1.0)),
     ValueError, "values[3] is not finite: nan"),
    ("NaN/inf values", "f is NaN for x > 0.5 (adapt)", lambda: _adapt(lambda x, y: np.where(x > 0.5, np.nan, x * y)),
     ValueError, "f is not finite at 10 of the 25 vertices, first at (0.75, 0): nan"),
    ("duplicate vertices", "points 1 and 4 equal (remesh)",
     lambda: _remesh([[0.0, 0], [1, 0], [0, 1], [1, 1], [1, 0]], [[0, 1, 2], [4, 3, 2]]),
     ValueError, "points 1 and 4 coincide"),
    ("duplicate vertices", "points 1 and 4 equal (Mesh.check)",
     lambda: Mesh(np.array([[0.0, 0], [1, 0], [0, 1], [1, 1], [1, 0]]), np.array([[0, 1, 2], [4, 3, 2]])).check(),
     MeshTopologyError, "points 1 and 4 coincide"),
    ("out-of-range indices", "triangles + 2 on 4 points", lambda: Mesh(SQUARE_POINTS, SQUARE_TRIS + 2),
     ValueError, "triangles index points in [2, 5], expected [0, 3]"),
    ("out-of-range indices", "index -1", lambda: Mesh(SQUARE_POINTS, SQUARE_TRIS - 1),
     ValueError, "triangles index points in [-1, 2], expected [0, 3]"),
    ("out-of-range indices", "index 7 straight into _core.remesh",
     lambda: _core_remesh(SQUARE_POINTS, np.array([[0, 1, 7], [0, 2, 3]])),
     ValueError, "triangle 0 has vertex index 7 out of range [0, 4)"),
    ("repeated indices", "triangle [0, 1, 1] (remesh)", lambda: _remesh(SQUARE_POINTS, [[0, 1, 1], [0, 2, 3]]),
     ValueError, "triangle 0 repeats a vertex"),
    ("repeated indices", "triangle [0, 1, 1] (Mesh.check)",
     lambda: Mesh(SQUARE_POINTS, np.array([[0, 1, 1], [0, 2, 3]])).check(),
     MeshTopologyError, "triangle 0 repeats a vertex"),
    ("clockwise triangle", "both triangles reversed (remesh)", lambda: _remesh(SQUARE_POINTS, SQUARE_TRIS[:, ::-1]),
     ValueError, "triangle 0 is clockwise or has zero area"),
    ("clockwise triangle", "both triangles reversed (Mesh.check)",
     lambda: Mesh(SQUARE_POINTS, SQUARE_TRIS[:, ::-1]).check(),
     MeshTopologyError, "triangle 0 is not counter-clockwise; triangle 1 is not counter-clockwise"),
    ("zero-area triangle", "three collinear points",
     lambda: _remesh([[0, 0], [1, 0], [2, 0], [0, 1.0]], [[0, 1, 2], [0, 1, 3]]),
     ValueError, "triangle 0 is clockwise or has zero area"),
    ("non-manifold", "three triangles on edge (0, 1)",
     lambda: _remesh([[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.5, 2]], [[0, 1, 2], [1, 0, 3], [0, 1, 4]]),
     ValueError, ("edge (0, 1) is used twice in the same direction: the mesh is non-manifold or not "
     "consistently oriented")),
    ("non-manifold", "bow tie: two triangles sharing only vertex 0",
     lambda: _remesh([[0.0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], [[0, 1, 2], [0, 3, 4]]),
     ValueError, "point 0 is a non-manifold boundary vertex (two boundary fans meet)"),
    ("non-manifold", "vertex 0 centre of two closed fans", lambda: _remesh(*_two_fans()),
     ValueError, "point 0 is a non-manifold vertex (its triangles form several fans)"),
    ("non-manifold", "a point in no triangle", lambda: _remesh(np.vstack([SQUARE_POINTS, [[5.0, 5.0]]]), SQUARE_TRIS),
     ValueError, "point 4 is in no triangle"),
    ("non-conforming", "T-junction: vertex 4 on the diagonal 0-2",
     lambda: _remesh([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], [[0, 1, 2], [0, 4, 3], [4, 2, 3]]),
     ValueError, "point 0 is a non-manifold boundary vertex (two boundary fans meet)"),
    ("non-conforming", "overlap: a closed fan winding twice around vertex 0",
     lambda: remesh(_fan(7, 720 / 7, True), iso(8)),
     ValueError, "point 0: its triangles wind 2 times around it: the mesh overlaps itself there"),
    ("non-conforming", "overlap: an open fan turning 500 degrees around boundary vertex 0",
     lambda: remesh(_fan(6, 100, False), iso(7)),
     ValueError, ("point 0 is a boundary vertex whose triangles turn around it by 360 degrees or more: "
     "the mesh overlaps itself there")),
    ("non-conforming", "overlap: two valid meshes on top of each other", lambda: remesh(_stacked(), iso(25)),
     ValueError, ("the boundary loop through point 16 lies inside another part of the mesh: the mesh "
     "overlaps itself")),
    ("non-conforming", "overlap: two triangles crossing, no shared vertex",
     lambda: _remesh([[0, 0], [2, 0], [1, 2], [0, 1], [2, 1], [1, -1.0]], [[0, 1, 2], [3, 5, 4]]),
     ValueError, "boundary edges (0, 1) and (3, 5) meet: the mesh overlaps itself"),
    ("non-conforming", "overlap, not detected by Mesh.check (exact, but local)", lambda: _stacked().check(),
     MeshTopologyError, "the boundary loop through point 16 lies inside another part of the mesh: "
     "the mesh overlaps itself"),
    ("non-SPD metric", "indefinite [[1, 2], [2, 1]] at point 1",
     lambda: remesh(SQUARE, np.array([[1, 0, 1], [1, 2, 1], [1, 0, 1], [1, 0, 1.0]])),
     ValueError, "metric at point 1 is not positive definite: [[1.0, 2.0], [2.0, 1.0]]"),
    ("non-SPD metric", "zero matrix at point 2", lambda: remesh(SQUARE, _square_metric([0, 0, 0])),
     ValueError, "metric at point 2 is not positive definite: [[0.0, 0.0], [0.0, 0.0]]"),
    ("non-SPD metric", "not symmetric at point 2",
     lambda: remesh(SQUARE, np.stack([np.eye(2), np.eye(2), [[1.0, 0.5], [0.0, 1.0]], np.eye(2)])),
     ValueError, "metric at point 2 is not symmetric: [[1.0, 0.5], [0.0, 1.0]]"),
    ("non-SPD metric", "1e-300 I (underflows in the determinant)",
     lambda: remesh(SQUARE, np.tile([1e-300, 0.0, 1e-300], (4, 1))),
     ValueError, "metric at point 0 is not positive definite: [[1e-300, 0.0], [0.0, 1e-300]]"),
    ("non-SPD metric", "1e300 I (edge lengths overflow)", lambda: remesh(SQUARE, np.tile([1e300, 0.0, 1e300], (4, 1))),
     ValueError, "metric at point 0 is too large: [[1e+300, 0.0], [0.0, 1e+300]]"),
    ("non-SPD metric", "indefinite, straight into _core.remesh",
     lambda: _core_remesh(SQUARE_POINTS, SQUARE_TRIS, _square_metric([1, 0, -1])),
     ValueError, "metric at point 2 is not symmetric positive definite: (xx, xy, yy) = (1, 0, -1)"),
    ("element budget < 2", "adapt(elements=1)", lambda: _adapt(lambda x, y: x * y, elements=1),
     ValueError, "elements must be an integer >= 2, got 1"),
    ("element budget < 2", "adapt(elements=-5)", lambda: _adapt(lambda x, y: x * y, elements=-5),
     ValueError, "elements must be an integer >= 2, got -5"),
    ("element budget < 2", "adapt(elements=nan)", lambda: _adapt(lambda x, y: x * y, elements=np.nan),
     ValueError, "elements must be an integer >= 2, got nan"),
    ("element budget < 2", "adapt(elements=1.5)", lambda: _adapt(lambda x, y: x * y, elements=1.5),
     ValueError, "elements must be an integer >= 2, got 1.5"),
    ("element budget < 2", "rectangle(elements=1)", lambda: rectangle(0, 1, 0, 1, elements=1),
     ValueError, "elements must be >= 2, got 1"),
    ("element budget < 2", "linf_metric(elements=nan)",
     lambda: linf_metric(FLAT, np.zeros((25, 2, 2)), elements=np.nan), ValueError, "elements must be >= 2, got nan"),
    ("element budget < 2", "RemeshOptions(max_vertices=2)", lambda: RemeshOptions(max_vertices=2),
     ValueError, "max_vertices must be >= 3, got 2"),
    # f = x^2 has a rank-one Hessian: the count predicted for it depends on the rounding
    # noise in the recovered zero eigenvalue (1.2e11 if exactly zero, 3.5e11 for 1e-15),
    # so only its order of magnitude is checked
    ("element budget absurdly large", "adapt(elements=10**12) on a mesh",
     lambda: _adapt(lambda x, y: x * x, elements=10**12),
     ValueError, ("^the metric asks for about [1-9]\\.\\d+e\\+11 triangles, more than the 50000000 vertices "
     "allowed \\(RemeshOptions\\.max_vertices\\)$")),
    ("element budget absurdly large", "remesh to a metric for 2e8 triangles, max_vertices=1000",
     lambda: remesh(FLAT, iso(25, 1e-4), RemeshOptions(max_vertices=1000)),
     ValueError, "^the metric asks for about 2\\.\\d+e\\+08 triangles, more than the 1000 vertices allowed"),
    ("element budget absurdly large", "rectangle(elements=10**12) (and adapt(domain=..., elements=10**12))",
     lambda: rectangle(0, 1, 0, 1, elements=10**12),
     ValueError, "elements must be <= 100000000 (memory), got 1000000000000"),
]


def _row_id(row):
    return f"{row[0]}: {row[1]}"


@pytest.mark.parametrize("row", BAD_INPUTS, ids=_row_id)
def test_bad_input_table(row):
    _, _, call, exc, message = row
    pattern = message if message.startswith("^") else "^" + exact(message) + "$"
    with pytest.raises(exc, match=pattern):
        call()


def table() -> str:
    """Markdown table of what each BAD_INPUTS row actually raises."""
    import warnings

    lines = ["| bad input class | input | exception | message |", "|---|---|---|---|"]
    for cls, what, call, _, message in BAD_INPUTS:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                call()
                got, text = "(none)", "accepted"
            except BaseException as e:
                got, text = type(e).__name__, str(e)
        lines.append(f"| {cls} | {what} | {got} | {text.replace('|', '/')} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table())


def test_rectangle_cells_are_named():
    with pytest.raises(ValueError, match="cells must be 'right' or 'equilateral'"):
        rectangle(0, 1, 0, 1, elements=100, cells="square")
    from anisoadapt.generators import rows

    with pytest.raises(ValueError, match="nx, ny >= 1"):
        rows(0, 1, 0, 1, 0, 3)


@pytest.mark.parametrize("name", ["restarts", "redistribute", "window"])
@pytest.mark.parametrize("bad", [-1, 1.5, True, "2"])
def test_polish_options_integer_fields_are_checked(name, bad):
    from anisoadapt.options import PolishOptions

    with pytest.raises(ValueError, match=f"{name} must be an integer >= 0"):
        PolishOptions(**{name: bad})
    assert getattr(PolishOptions(**{name: 0}), name) == 0


# ------------------------------------------------------------------ option field types
@pytest.mark.parametrize(
    ("kind", "kwargs", "message"),
    [
        (RemeshOptions, dict(max_iterations=2.5), "max_iterations must be an integer, got float 2.5"),
        (RemeshOptions, dict(max_iterations=True), "max_iterations must be an integer, got bool True"),
        (RemeshOptions, dict(max_vertices="1000"), "max_vertices must be an integer, got str '1000'"),
        (RemeshOptions, dict(should_split="no"), "should_split must be True or False, got str 'no'"),
        (RemeshOptions, dict(should_swap=1), "should_swap must be True or False, got int 1"),
        (RemeshOptions, dict(min_move="0.1"), "min_move must be a number, got str '0.1'"),
        (RemeshOptions, dict(max_size=None), "max_size must be a number, got NoneType None"),
        (RemeshOptions, dict(swap_criterion=3), "swap_criterion must be 'quality' or 'error', got int 3"),
        (PolishOptions, dict(directions=3.7), "directions must be an integer, got float 3.7"),
        (PolishOptions, dict(min_angle=False), "min_angle must be a number, got bool False"),
        (PolishOptions, dict(order=np.float64(12.0)), "order must be an integer, got float64 12.0"),
        (MetricOptions, dict(gradation="1.5"), "gradation must be a number or None, got str '1.5'"),
        (MetricOptions, dict(saddle_boost=np.int64(1)), "saddle_boost must be True or False, got int64 1"),
        (MetricOptions, dict(max_aspect=None), "max_aspect must be a number, got NoneType None"),
    ],
)
def test_option_field_types(kind, kwargs, message):
    with pytest.raises(TypeError, match=exact(message)):
        kind(**kwargs)
    with pytest.raises(ValueError, match=exact(message)):  # also bad input, like a range error
        kind(**kwargs)


@pytest.mark.parametrize(
    ("kind", "kwargs", "message"),
    [
        (RemeshOptions, dict(max_length_desired=np.inf), "max_length_desired must be finite, got inf"),
        (RemeshOptions, dict(max_size=np.inf), "max_size must be finite, got inf"),
        (RemeshOptions, dict(min_move=np.nan), "min_move must be >= 0, got nan"),
        (MetricOptions, dict(gradation=np.inf), "gradation must be finite, got inf"),
        (MetricOptions, dict(saddle_shape=np.nan), "saddle_shape must be a number in [0, 1], got nan"),
    ],
)
def test_option_fields_are_finite(kind, kwargs, message):
    with pytest.raises(ValueError, match=exact(message)):
        kind(**kwargs)


def test_option_fields_take_numpy_scalars_as_python_ones():
    o = RemeshOptions(max_iterations=np.int32(5), min_move=np.float32(0.25), should_swap=np.bool_(False))
    assert (o.max_iterations, o.min_move, o.should_swap) == (5, 0.25, False)
    assert type(o.max_iterations) is int and type(o.min_move) is float and type(o.should_swap) is bool
    assert o == RemeshOptions(max_iterations=5, min_move=0.25, should_swap=False)
    o.to_core()  # pybind11 takes them
    m = MetricOptions(h_max=2, max_aspect=np.inf)  # an int is a number; no aspect bound
    assert type(m.h_max) is float and m.max_aspect == np.inf


@pytest.mark.parametrize("kind", [RemeshOptions, PolishOptions, MetricOptions])
def test_every_option_field_is_typed_and_has_one_line_of_help(kind):
    import dataclasses

    from anisoadapt.options import field_specs

    specs = {s.name: s for s in field_specs(kind)}
    assert list(specs) == [f.name for f in dataclasses.fields(kind)]
    for spec in specs.values():
        assert spec.help and "\n" not in spec.help, spec.name
        assert spec.choices is None or spec.default in spec.choices
