"""The partitioned remesh across MPI processes (issue 18): `anisoadapt.parallel.remesh` and
``mpirun -n N anisoadapt remesh``. Every mpirun case runs real processes (Open MPI, two
to three ranks on small meshes): the result must be a valid conforming mesh, the same bit
for bit as the threads' with the same number of parts, with curves and labels kept; bad
input must end every rank with the error, not hang. The objects that travel between
ranks (PartInput, PartResult) are checked again when they arrive."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from anisoadapt import _core, parallel
from anisoadapt.generators import grid
from anisoadapt.io import read_mesh, read_metric, write_mesh, write_metric
from anisoadapt.mesh import Mesh
from anisoadapt.metric import linf_metric
from anisoadapt.options import RemeshOptions
from anisoadapt.tensor import pack

HERE = Path(__file__).parent
# the children import anisoadapt from where this process does (the sources or the install)
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "OPENBLAS_NUM_THREADS": "1"}
REQUIRED = os.environ.get("ANISOADAPT_REQUIRE_MPI") == "1"  # make test: MPI must be there


def _mpi_available() -> bool:
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        return False
    return shutil.which("mpirun") is not None


needs_mpi = pytest.mark.skipif(not REQUIRED and not _mpi_available(),
                               reason="mpirun or mpi4py missing (make test installs them)")


def mpirun(n: int, *args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    env = {**ENV, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "OMPI_MCA_rmaps_base_oversubscribe": "1"}
    return subprocess.run(["mpirun", "-n", str(n), sys.executable, *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def run_case(tmp_path, name: str, ranks: int, parts: int = 0):
    out = tmp_path / f"{name}-{ranks}.npz"
    r = mpirun(ranks, str(HERE / "mpi_script.py"), name, str(parts), str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    return dict(np.load(out))


@needs_mpi
def test_two_ranks_give_the_threads_mesh(tmp_path):
    r = run_case(tmp_path, "f2", 2)
    assert int(r["ranks"]) == 2 and int(r["parts"]) == 2 and int(r["t_parts"]) == 2
    assert _core.check_mesh(r["points"], r["triangles"]) == []
    Mesh(r["points"], r["triangles"]).check()  # conforming: every inner edge shared by two triangles
    assert int(r["zone_triangles"]) > 0 and bool(r["converged"])
    assert 19000 < len(r["triangles"]) < 24000
    assert np.array_equal(r["points"], r["t_points"]) and np.array_equal(r["triangles"], r["t_triangles"])


@needs_mpi
def test_more_parts_than_ranks_on_a_curved_labelled_domain(tmp_path):
    """3 ranks, 4 parts, a plate with a circular hole: the threads' mesh again, the hole's
    vertices on the circle, labels on every triangle and boundary edge."""
    r = run_case(tmp_path, "plate", 3, parts=4)
    assert int(r["parts"]) == 4 and int(r["ranks"]) == 3
    assert np.array_equal(r["points"], r["t_points"]) and np.array_equal(r["triangles"], r["t_triangles"])
    assert np.array_equal(r["labels"], r["t_labels"]) and np.all(r["labels"] == 7)
    mesh = Mesh(r["points"], r["triangles"])
    mesh.check()
    e = mesh.boundary_edges
    mid = mesh.points[e].mean(axis=1)
    hole = np.unique(e[np.hypot(mid[:, 0], mid[:, 1]) < 0.6])
    assert len(hole) > 50
    assert np.abs(np.hypot(*mesh.points[hole].T) - 0.5).max() <= 1e-12 * 0.5
    assert set(np.unique(r["boundary_labels"])) == {1, 2, 3, 4, 5}


@needs_mpi
def test_bad_input_on_the_root_releases_every_rank(tmp_path):
    r = run_case(tmp_path, "bad", 2)
    assert "metric" in str(r["error"])


@pytest.fixture(scope="module")
def medit_input(tmp_path_factory):
    from anisoadapt.expression import Expression

    d = tmp_path_factory.mktemp("mpi_cli")
    f = Expression("tanh(10*(x - 0.4*y - 0.3)) + 0.5*x*y")
    start = grid(0.0, 1.0, 0.0, 1.0, 60, 60)
    m = linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 30000)
    write_mesh(start, d / "in.mesh")
    write_metric(d / "in.sol", pack(m), start)
    return d


@needs_mpi
def test_cli_under_mpirun(medit_input):
    d = medit_input
    r = mpirun(2, "-m", "anisoadapt", "remesh", "--mesh-in", str(d / "in.mesh"), "--mesh-out",
               str(d / "out2.mesh"), "--report", str(d / "out2.json"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("triangles") == 1  # one summary, from rank 0
    serial = subprocess.run([sys.executable, "-m", "anisoadapt", "remesh", "--mesh-in", str(d / "in.mesh"),
                             "--mesh-out", str(d / "out1.mesh"), "--parts", "2", "--threads", "2"],
                            capture_output=True, text=True, timeout=240, env=ENV)
    assert serial.returncode == 0, serial.stderr
    a, b = read_mesh(d / "out2.mesh"), read_mesh(d / "out1.mesh")
    a.check()
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)
    report = json.loads((d / "out2.json").read_text())
    assert report["stats"]["ranks"] == 2 and report["stats"]["parts"] == 2


@needs_mpi
def test_distributed_files_under_mpirun(medit_input, tmp_path):
    """Each rank reads its part and writes its part: the parts of the result join into the
    merged output, which is valid and conforming, and it does not depend on how the input
    was cut (2 or 3 part files, read by 2 ranks)."""
    start = read_mesh(medit_input / "in.mesh")
    metric = read_metric(medit_input / "in.sol", start.n_points)
    whole = start.replace(point_data={"metric": pack(metric)})
    outs = {}
    for files in (2, 3):
        for k, p in enumerate(parallel.split(whole, files)):
            parallel.write_part(p, tmp_path / f"in{files}.mesh", k, files, whole.n_points)
        out = tmp_path / f"out{files}.mesh"
        r = mpirun(2, "-m", "anisoadapt", "remesh", "--mesh-in", str(tmp_path / f"in{files}.mesh"),
                   "--distributed-in", "--mesh-out", str(out), "--distributed-out")
        assert r.returncode == 0, r.stdout + r.stderr
        assert "2 parts out" in r.stdout
        merged = read_mesh(out)
        merged.check()
        assert parallel.part_count(out) == (2, merged.n_points)
        pieces = [parallel.read_part(out, k) for k in range(2)]
        for p in pieces:
            assert np.all(p.areas > 0) and p.point_data["metric"].shape == (p.n_points, 2, 2)
            assert abs(p.n_triangles - merged.n_triangles / 2) <= 1
        joined, _ = parallel.without_metric(parallel.join(pieces))
        assert np.array_equal(joined.points, merged.points)
        assert np.array_equal(np.sort(np.sort(joined.triangles, axis=1), axis=0),
                              np.sort(np.sort(merged.triangles, axis=1), axis=0))
        outs[files] = merged
    assert np.array_equal(outs[2].points, outs[3].points) and np.array_equal(outs[2].triangles, outs[3].triangles)
    # against the whole file's run: the same method, a count within 1%
    direct = tmp_path / "direct.mesh"
    r = mpirun(2, "-m", "anisoadapt", "remesh", "--mesh-in", str(medit_input / "in.mesh"), "--mesh-out", str(direct),
               "-q")
    assert r.returncode == 0, r.stderr
    assert abs(outs[2].n_triangles / read_mesh(direct).n_triangles - 1) < 0.01
    # a lost part, a metric part that is not there, a cut into more parts than triangles:
    # every rank stops, rank 0 says why
    parallel.part_path(tmp_path / "in2.mesh", 1).with_suffix(".sol").unlink()
    parallel.part_path(tmp_path / "in3.mesh", 2).unlink()
    r = mpirun(2, "-m", "anisoadapt", "remesh", "--mesh-in", str(tmp_path / "in3.mesh"), "--distributed-in",
               "--mesh-out", str(tmp_path / "x.mesh"), timeout=120)
    assert r.returncode == 2 and "in3.2.mesh: no such file" in r.stderr
    tiny = tmp_path / "tiny.mesh"
    start_tiny = grid(0.0, 1.0, 0.0, 1.0, 1, 1)
    write_mesh(start_tiny, tiny)
    write_metric(tiny.with_suffix(".sol"), np.tile([1e-4, 0.0, 1e-4], (start_tiny.n_points, 1)), start_tiny)
    r = mpirun(3, "-m", "anisoadapt", "remesh", "--mesh-in", str(tiny), "--mesh-out", str(tmp_path / "t.mesh"),
               "--distributed-out", timeout=120)
    assert r.returncode == 2 and "parts must be an int" in r.stderr
    r = mpirun(3, "-m", "anisoadapt", "remesh", "--mesh-in", str(tmp_path / "in2.mesh"), "--distributed-in",
               "--mesh-out", str(tmp_path / "x.mesh"), timeout=120)
    assert not (tmp_path / "x.mesh").exists()
    assert r.returncode == 2 and "no metric" in r.stderr


@needs_mpi
def test_cli_under_mpirun_reports_a_missing_file():
    r = mpirun(2, "-m", "anisoadapt", "remesh", "--mesh-in", "/nonexistent.mesh", "--mesh-out", "/tmp/x.mesh",
               timeout=120)
    assert r.returncode == 2
    assert "anisoadapt remesh: error:" in r.stderr and "nonexistent" in r.stderr


def test_spread_is_balanced_and_deterministic():
    w = [5.0, 1.0, 4.0, 2.0, 3.0, 3.0]
    given = parallel.spread(w, 2)
    assert sorted(sum(given, [])) == list(range(6))
    loads = [sum(w[k] for k in g) for g in given]
    assert loads == [9.0, 9.0]
    assert parallel.spread(w, 2) == given
    assert parallel.spread([1.0], 3) == [[0], [], []]


def small_plan(parts: int = 2):
    from anisoadapt.expression import Expression

    f = Expression("x**2 + 10*y**2")
    start = grid(0.0, 1.0, 0.0, 1.0, 20, 20)
    m = pack(linf_metric(start, f.hessian(start.points[:, 0], start.points[:, 1]), 4000))
    core = RemeshOptions().to_core()
    plan = _core.Partition(start.points, start.triangles, m, core)
    assert plan.cut(parts) and plan.pending >= parts
    return plan, core, start, m


def test_parts_travel_pickled_and_are_checked_on_arrival():
    plan, core, start, m = small_plan()
    results = []
    for k in range(plan.pending):
        part = pickle.loads(pickle.dumps(plan.input(k)))
        assert part.n_triangles == plan.input(k).n_triangles
        results.append(pickle.loads(pickle.dumps(_core.remesh_part(part, core))))
    with pytest.raises(ValueError, match="no result"):
        plan.merge()
    # a result that does not fit its part is refused
    p, t, mm, labels, edges, index, stats = results[0].__getstate__()
    bad = _core.PartResult.__new__(_core.PartResult)
    bad.__setstate__((p, t, mm, labels, edges, index[:-1], stats))
    with pytest.raises(ValueError, match="index has"):
        plan.set_result(0, bad)
    wrong = index.copy()
    wrong[0] = len(p) + 5
    bad = _core.PartResult.__new__(_core.PartResult)
    bad.__setstate__((p, t, mm, labels, edges, wrong, stats))
    with pytest.raises(ValueError, match="out of range"):
        plan.set_result(0, bad)
    for k, r in enumerate(results):
        plan.set_result(k, r)
    plan.merge()
    if plan.cut_zone():
        for k in range(plan.pending):
            plan.set_result(k, _core.remesh_part(plan.input(k), core))
        plan.merge()
    pts, tris, _, stats = plan.finish()
    core.parts, core.threads = 2, 1
    ref = _core.remesh(start.points, start.triangles, m, core)
    assert np.array_equal(pts, ref[0]) and np.array_equal(tris, ref[1])
    assert stats["parts"] == 2


def test_a_forged_part_input_is_refused():
    plan, core, _, _ = small_plan()
    state = plan.input(0).__getstate__()
    p, t, mm, curves, edges, labels, cap = state
    forged = _core.PartInput.__new__(_core.PartInput)
    t2 = t.copy()
    t2[0, 0] = len(p) + 10
    forged.__setstate__((p, t2, mm, curves, edges, labels, cap))
    with pytest.raises(ValueError):
        _core.remesh_part(forged, core)
    forged = _core.PartInput.__new__(_core.PartInput)
    with pytest.raises(ValueError, match="curves"):
        forged.__setstate__((p, t, mm, None, None, labels, cap))
    with pytest.raises(ValueError, match="7 entries"):
        _core.PartInput.__new__(_core.PartInput).__setstate__((p, t))
