"""The command line, through real subprocesses (python -m anisoadapt ...)."""

import json
import os
import pty
import select
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import meshio
import numpy as np
import pytest
from anisoadapt import MeshTopologyError
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F1, Expression
from anisoadapt.generators import grid, rectangle
from anisoadapt.io import read_mesh, read_metric, read_sol, write_mesh, write_metric, write_sol
from conftest import sigint_default_in_child
from test_io import mmg2d  # pip-installs mmgpy if missing, else skips

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "OPENBLAS_NUM_THREADS": "1"}
CMD = [sys.executable, "-m", "anisoadapt"]
F1_ARGS = ["--function", F1, "--domain", "0", "6.5", "0", "2.5"]


def run(*args, cwd=None):
    return subprocess.run([*CMD, *map(str, args)], capture_output=True, text=True, timeout=300, env=ENV, cwd=cwd)


def run_all(*commands, cwd=None):
    """Run the commands side by side (most of their time is start-up); their results, in order."""
    procs = [subprocess.Popen([*CMD, *map(str, c)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=ENV, cwd=cwd) for c in commands]
    results = []
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        results.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
    return results


def assert_one_line_error(p, command, *needles):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith(f"anisoadapt {command}: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def graded_pair(folder: Path, name="start"):
    """A Medit .mesh + .sol pair: a 16 x 8 grid of [0, 2] x [0, 1], sizes graded in x."""
    mesh = grid(0, 2, 0, 1, 16, 8)
    h = 0.02 + 0.2 * np.abs(mesh.points[:, 0] - 1.0)
    metric = np.column_stack([1 / h**2, np.zeros_like(h), np.full_like(h, 1 / 0.1**2)])
    write_mesh(mesh, folder / f"{name}.mesh")
    write_metric(folder / f"{name}.sol", metric)
    return mesh, metric


def assert_real_picture(path):
    """A PNG of a real drawing: a few hundred pixels a side, many colours, no colour
    covering nearly all of it."""
    from PIL import Image

    assert path.stat().st_size > 10_000, path
    with Image.open(path) as im:
        assert im.format == "PNG" and min(im.size) >= 300, (path, im.size)
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 16, path
    assert max(c for c, _ in colours) < 0.97 * im.size[0] * im.size[1], path


# ------------------------------------------------------------------ adapt
def test_adapt_writes_mesh_metric_and_report(tmp_path):
    out, sol, report = tmp_path / "m.vtu", tmp_path / "m.sol", tmp_path / "r.json"
    pictures = tmp_path / "pictures"
    p = run("adapt", *F1_ARGS, "--elements", 400, "--iterations", 4, "--hessian", "exact",
            "--output", out, "--metric-out", sol, "--report", report, "--pictures", pictures)
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # no progress line when stderr is not a terminal
    assert "triangles" in p.stdout and "L-inf error" in p.stdout
    m = meshio.read(out)
    tris = m.cells_dict["triangle"]
    assert abs(len(tris) / 400 - 1) <= 0.05
    err = np.asarray(m.cell_data["error"][0])
    printed = float(p.stdout.split("L-inf error ")[1].split(",")[0])
    assert err.shape == (len(tris),) and printed == float(f"{err.max():.4g}")
    np.testing.assert_array_equal(read_sol(sol), m.point_data["metric"])  # same metric, both files
    r = json.loads(report.read_text())
    assert r["triangles"] == len(tris) and r["error"] == pytest.approx(err.max(), rel=1e-12)
    assert r["options"]["elements"] == 400 and r["options"]["hessian"] == "exact"
    assert len(r["history"]) >= 4 and not r["interrupted"]
    assert set(r["history"][0]["phases"]) == {"hessian", "metric", "remesh", "error", "transfer", "other"}
    assert r["phases"]["total"] <= r["timings"]["total"]
    assert r["remesh"]["fraction_lengths_in_range"] > 0.5
    names = ["mesh.png", "error.png", "metric.png", "history.png"]
    assert r["pictures"] == [str(pictures / n) for n in names]
    for name in names:
        assert_real_picture(pictures / name)


def test_adapt_medit_output_is_a_pair_mmg2d_reads(tmp_path):
    p = run("adapt", "--function", "tanh(8*(x - y))", "--domain", 0, 1, 0, 1, "--elements", 600, "--iterations", 3,
            "--no-polish", "-o", "a.mesh", "--report", "r.json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "a.mesh, a.sol" in p.stdout  # the metric beside the mesh, as mmg2d expects
    m = meshio.read(tmp_path / "a.mesh")
    r = json.loads((tmp_path / "r.json").read_text())
    assert len(m.points) == r["vertices"] and len(m.cells_dict["triangle"]) == r["triangles"]
    metric = read_metric(tmp_path / "a.sol", len(m.points))  # SPD, one per vertex
    # the metric is the adapted mesh's own: its edges are near unit length in it
    e = np.unique(np.sort(m.cells_dict["triangle"][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    d = m.points[e[:, 1], :2] - m.points[e[:, 0], :2]
    mid = 0.5 * (metric[e[:, 0]] + metric[e[:, 1]])
    lengths = np.sqrt(np.einsum("ei,eij,ej->e", d, mid, d))
    assert 0.8 < np.median(lengths) < 1.25 and np.percentile(lengths, 95) < 2
    q = subprocess.run([mmg2d(), "-v", "-1", "-in", "a.mesh", "-sol", "a.sol", "-out", "mmg.mesh"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert q.returncode == 0, q.stdout + q.stderr
    back = read_mesh(tmp_path / "mmg.mesh")
    back.check()
    assert abs(back.areas.sum() - 1) < 1e-9 and 0.5 < back.n_triangles / r["triangles"] < 2


def test_adapt_to_an_error_target_with_logging():
    p = run("adapt", "--expression", F1, "--domain", 0, 6.5, 0, 2.5, "--error", 0.02, "--iterations", 4,
            "--hessian", "exact", "--no-polish", "-vv")
    assert p.returncode == 0, p.stderr
    # -v logs each iteration, -vv also its phases (and no progress line)
    iterations = int(p.stdout.splitlines()[1].split(" iterations")[0])
    logged = [line for line in p.stderr.splitlines() if line.startswith("iteration ")]
    assert iterations >= 4 and len(logged) == 2 * iterations and "\r" not in p.stderr
    for k in range(iterations):
        assert logged[2 * k].startswith(f"iteration {k}: ") and " triangles (target " in logged[2 * k]
        assert logged[2 * k + 1].startswith(f"iteration {k} phases: hessian ")
    n = int(p.stdout.split(" triangles")[0])
    expected = 2 * 14.74 / (3 * np.sqrt(3) * 0.02)  # 284 triangles have gamma(N) = 0.02
    assert abs(n / expected - 1) < 0.05 and "target 0.02" in p.stdout
    err = float(p.stdout.split("L-inf error ")[1].split(",")[0])
    # unpolished, 280 triangles: above the continuous optimum, not far (test_adapt_api checks
    # the polished error lands within 1.4x of its target)
    assert 0.02 <= err <= 0.02 * 2


def test_adapt_from_a_mesh_file_and_to_a_field(tmp_path):
    fine = rectangle(0, 1, 0, 1, 16000)
    x, y = fine.points.T
    data = tmp_path / "data.vtu"
    write_mesh(fine.replace(point_data={"u": np.tanh(4 * (x + y - 1)), "w": np.c_[x, y]}), data)
    out = tmp_path / "out.msh"
    p, field, unknown, vector, no_mesh = run_all(
        # the default 15 iterations: from a start this fine, fewer can leave the count off target
        ["adapt", "--mesh-in", data, "--function", "tanh(4*(x + y - 1))", "--elements", 500, "--no-polish", "-o", out],
        ["adapt", "--mesh-in", data, "--field", "u", "--elements", 500, "--no-polish",
         "--report", tmp_path / "field.json"],
        ["adapt", "--mesh-in", data, "--field", "v", "--elements", 600],
        ["adapt", "--mesh-in", data, "--field", "w", "--elements", 600],
        ["adapt", "--domain", 0, 1, 0, 1, "--field", "u"],
    )
    assert p.returncode == 0, p.stderr
    m = read_mesh(out)
    m.check()
    assert abs(m.areas.sum() - 1) < 1e-12 and abs(m.n_triangles / 500 - 1) < 0.05
    assert_one_line_error(unknown, "adapt", "no point-data field 'v'", "(point data: u, w)")
    assert field.returncode == 0, field.stderr
    nodal = json.loads((tmp_path / "field.json").read_text())
    formula = float(p.stdout.split("L-inf error ")[1].split(",")[0])
    assert nodal["function"] == f"field u of {data}" and abs(nodal["triangles"] / 500 - 1) < 0.05
    # Given only the data, the error (against its P1 interpolant u_h) is the formula run's
    # plus at most about the data's own interpolation error (u_h has kinks at that level).
    floor, _ = interpolation_error(fine.points, fine.triangles, Expression("tanh(4*(x + y - 1))"))
    assert nodal["error"] < 1.5 * formula + floor
    assert_one_line_error(vector, "adapt", "field 'w' has shape (", "one value per vertex")
    assert_one_line_error(no_mesh, "adapt", "--field needs --mesh-in")


def test_adapt_bad_input_is_one_line_error(tmp_path):
    cases = [
        (["--function", "y*cos(x", "--domain", 0, 1, 0, 1], ["cannot parse expression"]),
        (["--function", "z*x", "--domain", 0, 1, 0, 1], ["unknown names: z"]),
        (["--function", "x*y", "--domain", 1, 0, 0, 1], ["--domain"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--elements", -5], ["--elements must be >= 2, got -5"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--error", 0], ["--error must be > 0"]),
        (["--function", "x*y", "--mesh-in", tmp_path / "missing.vtu"], ["missing.vtu: no such file"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--elements", 10, "--error", 0.1],
         ["not allowed with argument"]),  # argparse's errors are one line too
        (["--domain", 0, 1, 0, 1], ["one of the arguments --function/--expression --field is required"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--elements", 3.5], ["--elements: invalid int value: '3.5'"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--iterations", 0], ["--iterations must be >= 1, got 0"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--h-min", 0.5, "--h-max", 0.1],
         ["need h_min < h_max, got h_min=0.5, h_max=0.1"]),
        (["--function", "log(x)", "--domain", 0, 1, 0, 1, "--elements", 200],
         ["f is not finite at ", "vertices, first at (0, 0): -inf"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "-o", tmp_path / "no" / "m.vtu"], ["no folder", "no"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "-o", tmp_path / "m.xyz"], ["unknown mesh format '.xyz'"]),
        (["--function", "x*y", "--domain", 0, 1, 0, 1, "--metric-out", tmp_path / "m.mesh"],
         ["cannot write the metric to", "m.mesh"]),
    ]
    for p, (_, needles) in zip(run_all(*(["adapt", *args] for args, _ in cases)), cases):
        assert_one_line_error(p, "adapt", *needles)


def test_progress_line_on_a_terminal_and_quiet():
    args = [*CMD, "adapt", "--function", "x**2 + y**2", "--domain", "0", "1", "0", "1",
            "--elements", "200", "--iterations", "3", "--no-polish"]
    for extra, expect in (([], True), (["-q"], False)):
        leader, follower = pty.openpty()
        proc = subprocess.Popen([*args, *extra], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=follower, env=ENV)
        os.close(follower)
        seen = b""
        while True:
            ready, _, _ = select.select([leader], [], [], 60)
            if not ready:
                break
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        os.close(leader)
        stdout = proc.communicate(timeout=60)[0].decode()
        assert proc.returncode == 0
        if expect:
            assert b"\radapt: iteration 1/3, " in seen and b"iteration 3/3" in seen and b"L-inf" in seen
            assert "L-inf error" in stdout
        else:
            assert seen == b"" and stdout == ""


def test_ctrl_c_writes_what_it_has_and_exits_130(tmp_path):
    out = tmp_path / "partial.vtu"
    proc = subprocess.Popen([*CMD, "-v", "adapt", "--function", "sin(4*x)*cos(3*y)", "--domain", "0", "3", "0", "3",
                             "--elements", "20000", "--iterations", "30", "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            preexec_fn=sigint_default_in_child)
    log = []
    for line in proc.stderr:  # -v logs each iteration: interrupt once the first is done
        log.append(line)
        if line.startswith("iteration 0:"):
            proc.send_signal(signal.SIGINT)
            break
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, "".join(log) + stderr
    assert stdout.startswith("interrupted after ") and str(out) in stdout
    done = int(stdout.split("interrupted after ")[1].split()[0])
    assert 1 <= done < 30  # stopped early, after the iteration(s) finished before the signal
    m = read_mesh(out)
    m.check()
    assert abs(m.areas.sum() - 9) < 1e-9 and "error" in m.cell_data


# ------------------------------------------------------------------ remesh
def test_remesh_medit_pair_and_mmg_reads_it(tmp_path):
    mesh, metric = graded_pair(tmp_path)
    p = run("remesh", "--mesh-in", "start.mesh", "--metric-in", "start.sol", "--mesh-out", "out.mesh",
            "--report", "r.json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "->" in p.stdout and "iterations" in p.stdout and "% of edge lengths in" in p.stdout
    out = read_mesh(tmp_path / "out.mesh")
    out.check()
    assert out.n_triangles > 2 * mesh.n_triangles and abs(out.areas.sum() - 2) < 1e-12
    back = read_metric(tmp_path / "out.sol", out.n_points)  # the .sol beside it, as mmg2d writes
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["triangles"] == out.n_triangles and r["stats"]["fraction_lengths_in_range"] > 0.8
    assert f"{out.n_triangles} triangles" in p.stdout and back.shape == (out.n_points, 2, 2)
    # the metric defaults to the .sol of the same name, like mmg2d -in start.mesh
    p = run("remesh", "-v", "--mesh-in", "start.mesh", "--mesh-out", "again.vtu", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    sweeps = [line for line in p.stderr.splitlines() if line.startswith("sweep ")]  # -v: one line a sweep
    assert len(sweeps) == r["stats"]["iterations"] and sweeps[0].startswith("sweep 0: ")
    assert sum(int(line.split(": ")[1].split()[0]) for line in sweeps) == r["stats"]["splits"]
    again = meshio.read(tmp_path / "again.vtu")
    assert len(again.cells_dict["triangle"]) == out.n_triangles  # deterministic
    assert again.point_data["metric"].shape == (out.n_points, 3)
    binary = mmg2d()
    p = subprocess.run([binary, "-v", "-1", "-in", "out.mesh", "-sol", "out.sol", "-out", "mmg.mesh"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    read_mesh(tmp_path / "mmg.mesh").check()


def test_remesh_accepts_a_pair_written_by_mmg(tmp_path):
    binary = mmg2d()
    graded_pair(tmp_path)
    p = subprocess.run([binary, "-v", "-1", "-in", "start.mesh", "-sol", "start.sol", "-out", "mmg.mesh"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    p = run("remesh", "--mesh-in", "mmg.mesh", "--metric-in", "mmg.sol", "--mesh-out", "ours.vtu", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    ours = read_mesh(tmp_path / "ours.vtu")
    ours.check()
    assert abs(ours.areas.sum() - 2) < 1e-12


def test_remesh_bad_metric_files(tmp_path):
    mesh = grid(0, 1, 0, 1, 3, 2)  # 12 vertices
    write_mesh(mesh, tmp_path / "m.mesh")
    metric = np.tile([4.0, 0.0, 4.0], (12, 1))
    metric[5, 2] = -4.0  # a negative entry: not SPD
    write_sol(tmp_path / "neg.sol", metric)
    write_sol(tmp_path / "short.sol", metric[:9])
    packed = np.tile([4.0, 0.0, 4.0], (12, 1))
    packed[7] = [1.0, 3.0, 1.0]  # det < 0: indefinite
    write_mesh(mesh.replace(point_data={"metric": packed}), tmp_path / "carries.vtu")
    base = ["remesh", "--mesh-in", "m.mesh", "--mesh-out", "o.mesh"]
    cases = [
        (["--mesh-in", "carries.vtu"], ["carries.vtu: metric at point 7 is not positive definite"]),
        (["--metric-in", "nothere.sol"], ["nothere.sol: no such file"]),
        (["--metric-in", "short.sol", "--mesh-out", "o.abc"], ["cannot write o.abc: unknown mesh format '.abc'"]),
        (["--metric-in", "neg.sol"], ["neg.sol", "metric at point 5 is not positive definite"]),
        (["--metric-in", "short.sol"], ["short.sol has a metric for 9 vertices, the mesh has 12"]),
        ([], ["no metric: give --metric-in"]),
        (["--mesh-in", "nothere.mesh", "--metric-in", "short.sol"], ["nothere.mesh: no such file"]),
        (["--metric-in", "neg.sol", "--max-iterations", -1], ["max_iterations (-1)"]),
    ]
    for p, (_, needles) in zip(run_all(*([*base, *args] for args, _ in cases), cwd=tmp_path), cases):
        assert_one_line_error(p, "remesh", *needles)
    assert not (tmp_path / "o.mesh").exists()


def test_remesh_path_imports_no_pyvista(tmp_path):
    graded_pair(tmp_path)
    p = subprocess.run([*CMD[:1], "-X", "importtime", *CMD[1:], "remesh", "--mesh-in", "start.mesh",
                        "--mesh-out", "o.mesh"], capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=60)
    assert p.returncode == 0, p.stderr
    modules = {line.split("|")[-1].strip().split(".")[0] for line in p.stderr.splitlines() if "|" in line}
    assert {"numpy", "meshio", "anisoadapt"} <= modules
    assert not modules & {"pyvista", "matplotlib", "vtk"}  # optional, loaded only to draw


# ------------------------------------------------------------------ error, paper, help
def test_error_command(tmp_path):
    mesh = rectangle(0, 6.5, 0, 2.5, 300)
    write_mesh(mesh, tmp_path / "m.vtu")
    (tmp_path / "bad.vtu").write_text("<VTKFile>")
    p, malformed, missing, unreadable = run_all(
        ["error", "--mesh", tmp_path / "m.vtu", "--function", F1, "--order", 8, "-o", tmp_path / "e.msh"],
        ["error", "--mesh", tmp_path / "m.vtu", "--function", "x +* y"],
        ["error", "--mesh", tmp_path / "none.vtu", "--function", "x"],
        ["error", "--mesh", tmp_path / "bad.vtu", "--function", "x"],
    )
    assert p.returncode == 0, p.stderr
    expected, per_triangle = interpolation_error(mesh.points, mesh.triangles, Expression(F1), order=8)
    assert float(p.stdout.split("L-inf error ")[1].split()[0]) == float(f"{expected:.6g}")
    e = meshio.read(tmp_path / "e.msh")
    np.testing.assert_array_equal(e.cell_data_dict["error"]["triangle"], per_triangle)
    np.testing.assert_array_equal(e.points[:, :2], mesh.points)
    assert_one_line_error(malformed, "error", "cannot parse expression")
    assert_one_line_error(missing, "error", "none.vtu: no such file")
    assert_one_line_error(unreadable, "error", "cannot read")


def test_paper_runs_the_reproduction_script():
    p, bad = run_all(["paper", "--", "--help"], ["paper", "--", "--no-such-option"])
    assert p.returncode == 0, p.stderr
    assert "The paper's experiments, reproduced" in p.stdout and "--quick" in p.stdout
    assert bad.returncode == 2 and "unrecognized arguments: --no-such-option" in bad.stderr  # the script's status


def test_flag_defaults_are_the_library_defaults():
    import inspect

    from anisoadapt.adapt import DEFAULT_ELEMENTS, MetricOptions, adapt
    from anisoadapt.cli import _options_of, build_parser
    from anisoadapt.options import PolishOptions, RemeshOptions

    parser = build_parser()
    args = parser.parse_args(["remesh", "--mesh-in", "a.mesh", "--mesh-out", "b.mesh"])
    assert _options_of(args, RemeshOptions) == RemeshOptions()
    args = parser.parse_args(["adapt", "--function", "x", "--domain", "0", "1", "0", "1"])
    assert _options_of(args, MetricOptions) == MetricOptions()
    assert _options_of(args, PolishOptions, "polish_") == PolishOptions()
    defaults = {k: v.default for k, v in inspect.signature(adapt).parameters.items()}
    assert args.elements == DEFAULT_ELEMENTS and args.iterations == defaults["iterations"]
    assert (args.hessian, args.recovery, args.order) == (defaults["hessian"], defaults["recovery"], defaults["order"])


def test_option_flags_are_generated_from_the_fields():
    import dataclasses

    from anisoadapt.adapt import MetricOptions
    from anisoadapt.cli import _options_of, build_parser
    from anisoadapt.options import PolishOptions, RemeshOptions

    parser = build_parser()
    args = parser.parse_args(["remesh", "--mesh-in", "a.mesh", "--mesh-out", "b.mesh", "--max-iterations", "5",
                              "--min-length", "0.5", "--no-swap", "--convergence-fraction", "0.01",
                              "--edge-length", "geometric", "--min-quality-smoothing", "0.4"])
    assert _options_of(args, RemeshOptions) == RemeshOptions(
        max_iterations=5, min_length_desired=0.5, should_swap=False, convergence_fraction=0.01,
        edge_length="geometric", min_quality_smoothing=0.4)
    args = parser.parse_args(["adapt", "--function", "x", "--domain", "0", "1", "0", "1", "--gradation", "none",
                              "--h-max", "2", "--no-sign-aware", "--saddle-shape", "1", "--polish-window", "0",
                              "--polish-min-angle", "5"])
    assert _options_of(args, MetricOptions) == MetricOptions(gradation=None, h_max=2.0, sign_aware=False,
                                                             saddle_shape=1.0)
    assert _options_of(args, PolishOptions, "polish_") == PolishOptions(window=0, min_angle=5.0)
    # every field has its flag, with its help
    remesh_help = parser._subparsers._group_actions[0].choices["remesh"].format_help()
    adapt_help = parser._subparsers._group_actions[0].choices["adapt"].format_help()
    for kind, text, prefix in ((RemeshOptions, remesh_help, ""), (MetricOptions, adapt_help, ""),
                               (PolishOptions, adapt_help, "polish-")):
        for f in dataclasses.fields(kind):
            flag = f.metadata.get("flag") or "--" + prefix + f.name.replace("_", "-")
            assert flag in text, (kind.__name__, flag)
    h_help = " ".join(adapt_help.split("--h-min")[2].split("--max-aspect")[0].split())  # [1]: the usage line
    assert "1e-7 times the diagonal" in h_help and "no bound" not in h_help


def test_help():
    commands = {"adapt": ["--function", "--expression", "--field", "--mesh-in", "--domain", "--elements", "--error",
                          "--iterations", "--hessian", "--h-min", "--h-max", "--max-aspect", "--output",
                          "--metric-out", "--report", "--pictures", "--quiet", "--verbose"],
                "remesh": ["--mesh-in", "--metric-in", "--mesh-out", "--max-iterations"],
                "error": ["--mesh", "--function", "--order"],
                "paper": ["benchmarks/paper.py"]}
    top, *subs, none = run_all(["--help"], *([c, "--help"] for c in commands), [])
    assert top.returncode == 0
    assert all(c in top.stdout for c in commands)
    for p, (command, flags) in zip(subs, commands.items()):
        assert p.returncode == 0 and all(f in p.stdout for f in flags), (command, p.stdout)
    assert none.returncode == 2 and len(none.stderr.strip().splitlines()) == 1


def test_adapt_saddle_start_flag(tmp_path):
    # x^2 - y^2: the rows of optimal saddle triangles by default, the ordinary start with
    # --no-saddle-start (r = L-inf N / (2 I / (3 sqrt 3)), I = 8)
    common = ["adapt", "--function", "x**2 - y**2", "--domain", -1, 1, -1, 1, "--elements", 1000,
              "--hessian", "exact", "--no-polish"]
    on, off = run_all([*common, "--report", "on.json"], [*common, "--no-saddle-start", "--report", "off.json"],
                      cwd=tmp_path)
    assert on.returncode == 0 and off.returncode == 0, (on.stderr, off.stderr)
    r = {k: json.loads((tmp_path / f"{k}.json").read_text()) for k in ("on", "off")}
    merit = {k: v["error"] * v["triangles"] / (2 * 8.0 / (3 * np.sqrt(3))) for k, v in r.items()}
    assert merit["on"] <= 0.63 and merit["off"] > 0.72


# ------------------------------------------------------------------ errors, warnings
@pytest.fixture
def in_process():
    """Run `cli.main` in this process; the logger it configures is restored after."""
    import logging

    from anisoadapt import cli

    logger = logging.getLogger("anisoadapt")
    saved = (logger.handlers[:], logger.level, logger.propagate)
    yield cli
    logger.handlers[:], logger.propagate = saved[0], saved[2]
    logger.setLevel(saved[1])


def test_function_that_runs_python_is_refused_and_runs_nothing(tmp_path):
    evil = "__import__('os').system('touch pwned')"
    adapt_, error_ = run_all(["adapt", "--function", evil, "--domain", 0, 1, 0, 1, "--elements", 50],
                             ["error", "--mesh", "none.vtu", "--function", evil], cwd=tmp_path)
    assert_one_line_error(adapt_, "adapt", "only the named functions may be called")
    assert_one_line_error(error_, "error", "only the named functions may be called")
    assert not (tmp_path / "pwned").exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("verbose", [False, True])
@pytest.mark.parametrize("exc", [MeshTopologyError("triangle 3 is not counter-clockwise"),
                                 ZeroDivisionError("float division by zero")])
def test_internal_errors_exit_1_with_the_traceback(in_process, tmp_path, monkeypatch, capsys, exc, verbose):
    graded_pair(tmp_path)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)  # so that mkstemp reads TMPDIR again

    def broken(*args, **kwargs):
        raise exc

    monkeypatch.setattr(in_process, "remesh", broken)
    argv = ["remesh", "--mesh-in", str(tmp_path / "start.mesh"), "--mesh-out", str(tmp_path / "o.vtu")]
    assert in_process.main(["-v", *argv] if verbose else argv) == 1
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    name = type(exc).__name__
    assert lines[-1].startswith(f"anisoadapt remesh: internal error: {name}: {exc}"), err
    written = sorted(tmp_path.glob("anisoadapt-remesh-*.txt"))
    if verbose:  # the traceback on stderr, above the line
        assert lines[0] == "Traceback (most recent call last):" and lines[-1].endswith("(traceback above)")
        assert f"{name}: {exc}" in lines[-2] and written == []
    else:  # one line, naming the file that holds the traceback
        assert len(lines) == 1 and lines[0].endswith(f"(traceback in {written[0]})")
        text = written[0].read_text()
        assert text.startswith("Traceback (most recent call last):") and "in broken" in text
    assert not (tmp_path / "o.vtu").exists()


def test_bad_option_values_are_one_line_errors(tmp_path):
    graded_pair(tmp_path)
    base = ["remesh", "--mesh-in", "start.mesh", "--mesh-out", "o.mesh"]
    f = ["adapt", "--function", "x*y", "--domain", 0, 1, 0, 1]
    cases = [
        ([*base, "--max-iterations", "2.5"], "remesh", ["--max-iterations: invalid int value: '2.5'"]),
        ([*base, "--min-move", "nan"], "remesh", ["min_move must be >= 0, got nan"]),
        ([*base, "--max-size", "inf"], "remesh", ["max_size must be finite, got inf"]),
        ([*base, "--swap-criterion", "angle"], "remesh", ["invalid choice: 'angle'"]),
        ([*f, "--polish-directions", 1], "adapt", ["directions must be >= 2, got 1"]),
        ([*f, "--max-aspect", 0.5], "adapt", ["max_aspect must be >= 1, got 0.5"]),
        ([*f, "--gradation", "1"], "adapt", ["gradation must be > 1 or None, got 1.0"]),
        ([*f, "--h-min", "0"], "adapt", ["h_min must be a finite number > 0, got 0.0"]),
    ]
    for p, (_, command, needles) in zip(run_all(*(c for c, _, _ in cases), cwd=tmp_path), cases):
        assert_one_line_error(p, command, *needles)
    assert not (tmp_path / "o.mesh").exists()


def test_capped_remesh_warns_and_is_reported(in_process, tmp_path, monkeypatch, capsys):
    graded_pair(tmp_path)
    real = in_process.remesh

    def capped(mesh, metric, options, **kwargs):  # the stats of a core that stopped at its vertex cap
        out, stats = real(mesh, metric, options, **kwargs)
        return out, {**stats, "capped": True, "converged": False}

    monkeypatch.setattr(in_process, "remesh", capped)
    report = tmp_path / "r.json"
    argv = ["remesh", "--mesh-in", str(tmp_path / "start.mesh"), "--mesh-out", str(tmp_path / "o.vtu"),
            "--report", str(report)]
    assert in_process.main(argv) == 0
    out = capsys.readouterr()
    warning = out.err.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("anisoadapt remesh: warning: the remesher stopped "
                                                       "refining at its vertex cap"), out.err
    r = json.loads(report.read_text())
    assert r["capped"] is True and r["stats"]["capped"] is True and "not converged" in out.out
    monkeypatch.setattr(in_process, "remesh", real)  # an uncapped run: no warning
    assert in_process.main(argv) == 0
    assert capsys.readouterr().err == "" and json.loads(report.read_text())["capped"] is False


def test_capped_adapt_warns_and_is_reported(in_process, tmp_path, monkeypatch, capsys):
    import anisoadapt

    real = anisoadapt.adapt  # the CLI calls the package's (lazily loaded) adapt


    def capped(*args, **kwargs):
        res = real(*args, **kwargs)
        res.stats["capped"] = True
        return res

    monkeypatch.setattr(anisoadapt, "adapt", capped)
    report = tmp_path / "r.json"
    assert in_process.main(["adapt", "--function", "x**2 + y**2", "--domain", "0", "1", "0", "1", "--elements",
                            "100", "--iterations", "1", "--no-polish", "--report", str(report)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("anisoadapt adapt: warning: the remesher stopped refining")
    r = json.loads(report.read_text())
    assert r["capped"] is True and r["remesh"]["capped"] is True


def test_floating_point_warnings_are_not_hidden(tmp_path):
    # a RuntimeWarning raised by numpy inside a command reaches stderr (no global errstate)
    graded_pair(tmp_path)
    script = ("import sys, numpy as np; from anisoadapt import cli; real = cli.remesh\n"
              "def remesh(*a, **k):\n    np.log(np.zeros(1))\n    return real(*a, **k)\n"
              "cli.remesh = remesh; sys.exit(cli.main(sys.argv[1:]))")
    p = subprocess.run([sys.executable, "-c", script, "remesh", "--mesh-in", "start.mesh", "--mesh-out", "o.vtu"],
                       capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "RuntimeWarning: divide by zero encountered in log" in p.stderr
