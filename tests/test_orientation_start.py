"""benchmarks/orientation.py's jittered Delaunay start (issue 15): a valid mesh of the box,
about N triangles, boundary points on their sides, the same mesh for the same seed."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from anisoadapt.expression import PAPER_DOMAIN
from anisoadapt.generators import rectangle

from helpers import assert_valid_rectangle

_BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(_BENCHMARKS))  # orientation.py imports checks.py and saddle.py beside it
_spec = importlib.util.spec_from_file_location("orientation_benchmark", _BENCHMARKS / "orientation.py")
orientation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(orientation)


@pytest.mark.parametrize("box", [PAPER_DOMAIN, (-1.0, 1.0, -1.0, 1.0)])
@pytest.mark.parametrize("n", [1000, 2000, 16000])
def test_jittered_start_is_a_valid_mesh_of_about_n_triangles(box, n):
    mesh, grid = orientation.jittered(*box, n), rectangle(*box, elements=n)
    assert_valid_rectangle(mesh, *box)
    assert abs(mesh.n_triangles / n - 1) <= 0.05
    # the grid's points and triangle count (none dropped), moved off its lines
    assert (mesh.n_points, mesh.n_triangles) == (grid.n_points, grid.n_triangles)
    assert len(np.unique(mesh.points[:, 0])) > 2 * len(np.unique(grid.points[:, 0]))
    assert np.array_equal(mesh.triangles, orientation.jittered(*box, n).triangles)  # fixed seed
