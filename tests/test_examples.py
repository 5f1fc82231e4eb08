"""The examples, run as subprocesses with small sizes: exit code, table, output file."""

import os
import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    # the package the tests import (the installed one, or python/ with PYTHONPATH=python)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], check=False, capture_output=True, text=True, env=env, timeout=120
    )


def table_rows(stdout: str) -> list:
    """Rows of the printed table: N | uniform tris | uniform L-inf | adapted tris | adapted L-inf | ..."""
    rows = []
    for line in stdout.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) >= 5 and cells[0].isdigit():
            rows.append({"n": int(cells[0]), "uniform_tris": int(cells[1]), "uniform": float(cells[2]),
                         "adapted_tris": int(cells[3]), "adapted": float(cells[4])})
    return rows


@pytest.mark.parametrize(
    ("script", "args", "field"),
    [
        ("analytic.py", ["--elements", "300", "--iterations", "4"], "error"),
        ("boundary_layer.py", ["--elements", "400", "--cycles", "2", "--iterations", "2"], "u"),
    ],
)
def test_example_runs_and_adapted_beats_uniform(tmp_path, script, args, field):
    out = tmp_path / "mesh.vtu"
    proc = run(script, *args, "--output", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = table_rows(proc.stdout)
    assert [r["n"] for r in rows] == [int(args[1])], proc.stdout
    (row,) = rows
    # Same budget (within 5%), and the adapted error well below the uniform one
    # (measured: 0.14x for analytic.py, 0.15x for boundary_layer.py at these sizes).
    assert abs(row["adapted_tris"] / row["uniform_tris"] - 1) < 0.05
    assert row["adapted"] < 0.4 * row["uniform"], proc.stdout
    m = meshio.read(out)
    assert len(m.cells_dict["triangle"]) == row["adapted_tris"]
    data = m.cell_data if field == "error" else m.point_data
    assert field in data


def test_plate_hole_adapts_on_the_curved_domain_with_its_labels(tmp_path):
    """plate_hole.py: the adapted error well below the uniform one at the same N, and the
    written mesh on the domain: boundary vertices on the circle, each boundary edge
    labelled with the curve it lies on (bottom 1, right 2, top 3, left 4, hole 5)."""
    n, out = 800, tmp_path / "plate.vtu"
    proc = run("plate_hole.py", "--elements", str(n), "--cycles", "3", "--iterations", "2", "--output", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = table_rows(proc.stdout)
    assert [r["n"] for r in rows] == [n], proc.stdout
    (row,) = rows
    assert abs(row["uniform_tris"] / n - 1) < 0.05, proc.stdout
    assert abs(row["adapted_tris"] / n - 1) < 0.05, proc.stdout
    # measured: 0.15x in L-inf, 0.1x in L2 (the start mesh kept through the cycles: 1x)
    assert row["adapted"] < 0.3 * row["uniform"], proc.stdout
    line = next(s for s in proc.stdout.splitlines() if s.split("|")[0].strip() == str(n))
    l2_uniform, l2_adapted = (float(c) for c in line.split("|")[6:8])
    assert l2_adapted < 0.3 * l2_uniform, proc.stdout

    m = meshio.read(out)
    p, tri = m.points[:, :2], m.cells_dict["triangle"]
    assert len(tri) == row["adapted_tris"]
    assert "u" in m.point_data
    # boundary edges: the half-edges of the triangles whose reverse is not one
    half = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    half_set = set(map(tuple, half.tolist()))
    boundary = np.array([e for e in half.tolist() if (e[1], e[0]) not in half_set])
    lines = m.cells_dict["line"]
    labels = next(v for c, v in zip(m.cells, m.cell_data["label"], strict=True) if c.type == "line")
    label_of = {tuple(sorted(e)): int(lab) for e, lab in zip(lines.tolist(), labels, strict=True)}
    assert set(label_of) == {tuple(sorted(e)) for e in boundary.tolist()}  # every boundary edge labelled, only those
    x, y = p[:, 0], p[:, 1]
    r = np.hypot(x, y)
    on = {1: np.abs(y + 1) < 1e-12, 2: np.abs(x - 2) < 1e-12, 3: np.abs(y - 1) < 1e-12, 4: np.abs(x + 2) < 1e-12,
          5: np.abs(r - 0.5) < 1e-12}
    for a, b in boundary.tolist():
        lab = label_of[tuple(sorted((a, b)))]
        assert on[lab][a], (a, b, lab, p[a], p[b])
        assert on[lab][b], (a, b, lab, p[a], p[b])
    hole = np.unique(boundary[np.array([label_of[tuple(sorted(e))] == 5 for e in boundary.tolist()])])
    assert len(hole) >= 8
    assert np.abs(r[hole] - 0.5).max() < 1e-12


@pytest.mark.parametrize("script", ["analytic.py", "boundary_layer.py", "plate_hole.py"])
def test_example_help_and_bad_input(script):
    proc = run(script, "--help")
    assert proc.returncode == 0
    assert "usage:" in proc.stdout
    proc = run(script, "--elements", "-3")
    assert proc.returncode != 0
    assert "error" in proc.stderr
    assert "Traceback" not in proc.stderr
