"""The command line, through a real subprocess."""

import subprocess
import sys

import meshio
import numpy as np


def run(*args):
    return subprocess.run([sys.executable, "-m", "anisoadapt.cli", *args], capture_output=True, text=True, timeout=300)


def test_adapt_writes_mesh_with_error(tmp_path):
    out = tmp_path / "m.vtu"
    p = run("adapt", "--function", "y*cos(x)+sin(y)+1", "--domain", "0", "6.5", "0", "2.5",
            "--elements", "400", "--iterations", "4", "--hessian", "exact", "--output", str(out))
    assert p.returncode == 0, p.stderr
    assert "triangles" in p.stdout and "L-inf error" in p.stdout
    m = meshio.read(out)
    tris = m.cells_dict["triangle"]
    assert abs(len(tris) / 400 - 1) <= 0.05
    err = np.asarray(m.cell_data["error"][0])
    assert err.shape == (len(tris),) and float(p.stdout.split("L-inf error ")[1].split(",")[0]) == float(f"{err.max():.4g}")


def test_bad_expression_is_one_line_error():
    p = run("adapt", "--function", "y*cos(x", "--domain", "0", "1", "0", "1")
    assert p.returncode != 0
    assert "cannot parse expression" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_unknown_name_and_bad_domain():
    p = run("adapt", "--function", "z*x", "--domain", "0", "1", "0", "1")
    assert p.returncode != 0 and "unknown names: z" in p.stderr
    p = run("adapt", "--function", "x*y", "--domain", "1", "0", "0", "1")
    assert p.returncode != 0 and "--domain" in p.stderr
    p = run("adapt", "--function", "x*y", "--domain", "0", "1", "0", "1", "--elements", "-5")
    assert p.returncode != 0 and "--elements" in p.stderr


def test_help():
    p = run("--help")
    assert p.returncode == 0 and "adapt" in p.stdout
    p = run("adapt", "--help")
    assert p.returncode == 0 and "--function" in p.stdout and "--hessian" in p.stdout
