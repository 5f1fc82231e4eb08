"""RemeshStats "capped": the vertex cap (RemeshOptions.max_vertices) stopped refinement, and
then the run is never reported converged (issue 14, acceptance item 2)."""

import numpy as np
from anisoadapt.generators import rectangle
from anisoadapt.metric import predicted_triangles
from anisoadapt.options import RemeshOptions
from anisoadapt.remesh import remesh
from helpers import assert_valid_rectangle

MESH = rectangle(0.0, 1.0, 0.0, 1.0, elements=200)
# isotropic size 0.045: about 1140 triangles predicted, 1600 made (841 vertices)
METRIC = np.tile(np.eye(2) / 0.045**2, (MESH.n_points, 1, 1))


def test_capped_run_is_not_converged():
    assert predicted_triangles(MESH, METRIC) > 1000
    out, st = remesh(MESH, METRIC, RemeshOptions(max_vertices=300))
    assert_valid_rectangle(out, 0, 1, 0, 1)
    assert st["capped"] is True and st["converged"] is False
    assert out.n_points == 300  # refinement stopped at the cap
    assert st["fraction_lengths_in_range"] < 0.9


def test_uncapped_run_converges_and_is_not_capped():
    out, st = remesh(MESH, METRIC, RemeshOptions(max_vertices=100_000))
    assert st["capped"] is False and st["converged"] is True
    assert out.n_points < 100_000 and st["fraction_lengths_in_range"] > 0.99


def test_cap_above_what_the_metric_needs_is_not_capped():
    _, free = remesh(MESH, METRIC)
    out, st = remesh(MESH, METRIC, RemeshOptions(max_vertices=2000))
    assert st["capped"] is False and st["converged"] is True
    assert st["splits"] == free["splits"]  # the same run as without a cap
