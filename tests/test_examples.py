"""The two examples, run as subprocesses with small sizes: exit code, table, output file."""

import os
import subprocess
import sys
from pathlib import Path

import meshio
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


@pytest.mark.parametrize("script", ["analytic.py", "boundary_layer.py"])
def test_example_help_and_bad_input(script):
    proc = run(script, "--help")
    assert proc.returncode == 0
    assert "usage:" in proc.stdout
    proc = run(script, "--elements", "-3")
    assert proc.returncode != 0
    assert "error" in proc.stderr
    assert "Traceback" not in proc.stderr
