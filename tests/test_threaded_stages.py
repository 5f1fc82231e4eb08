"""adapt's serial stages on threads (issue 18): the polisher's passes
(`_core.Polisher(threads=)`, `PolishOptions.threads`), f evaluated in slices
(`anisoadapt.sampling.SplitCalls`) and the eigen-decompositions of large stacks
(`anisoadapt.tensor.eigen_threads`) give the bits of the serial run."""

import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from anisoadapt import _core
from anisoadapt.adapt import adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import F2, PAPER_DOMAIN, Expression
from anisoadapt.options import PolishOptions
from anisoadapt.polish import _step_shape, error_estimator, polish
from anisoadapt.sampling import SplitCalls
from anisoadapt.tensor import THREADED_EIGH_MIN, eigen_threads, sym_eigen

F = Expression(F2)


@pytest.fixture(scope="module")
def f2_mesh():
    """A 12000-triangle adapted mesh of f2, unpolished: passes of a few thousand vertices
    and tens of thousands of candidates, enough for the polisher to use its threads."""
    return adapt(F, domain=PAPER_DOMAIN, elements=12000, iterations=6, polish_options=None).mesh


def test_polisher_threads_give_the_serial_result(f2_mesh):
    opts = PolishOptions(iterations=40, restarts=0)
    runs = [polish(f2_mesh, F, dataclasses.replace(opts, threads=t)) for t in (1, 2, 3)]
    (serial, report), *others = runs
    assert report.moves > 1000  # the passes were large enough to be split
    assert report.error_after < 0.9 * report.error_before
    for mesh, rep in others:
        assert np.array_equal(mesh.points, serial.points)
        assert (rep.moves, rep.iterations, rep.error_after) == (report.moves, report.iterations, report.error_after)


def test_polisher_proposals_do_not_depend_on_threads(f2_mesh):
    """The queries of a pass and its accepted moves, pass by pass, for 1 and 4 threads."""
    mesh = f2_mesh
    fv = F(mesh.points[:, 0], mesh.points[:, 1])
    nodes, fit = error_estimator(12, 4)
    err = interpolation_error(mesh.points, mesh.triangles, F, order=12, vertex_values=fv)[1]
    shape = _step_shape(mesh)
    polishers = [_core.Polisher(mesh.points, mesh.triangles, fv, err, shape, nodes, fit, None, iterations=5,
                                fraction=1.0, tail=0.0, threads=t) for t in (1, 4)]
    for _ in range(5):
        (x1, y1), (x4, y4) = (p.propose(0.25) for p in polishers)
        assert x1.size > 20000 and np.array_equal(x1, x4) and np.array_equal(y1, y4)
        values = F(x1, y1)
        assert polishers[0].accept(values) == polishers[1].accept(values)
        assert np.array_equal(polishers[0].errors, polishers[1].errors)


def test_polisher_rejects_a_bad_thread_count(f2_mesh):
    mesh = f2_mesh
    with pytest.raises(ValueError, match="threads must be >= 1, got 0"):
        _core.Polisher(mesh.points, mesh.triangles, np.zeros(mesh.n_points), np.zeros(mesh.n_triangles),
                       np.zeros((mesh.n_points, 2, 2)), np.full((1, 3), 1 / 3), threads=0)
    with pytest.raises(ValueError, match="threads"):
        PolishOptions(threads=-1)


def test_split_calls_give_one_calls_values():
    rng = np.random.default_rng(1)
    x, y = rng.random(200_000) * 6.5, rng.random(200_000) * 2.5
    calls = []

    def constant(x, y):  # a constant, as a user's f may return one: redone as one call
        calls.append(len(x))
        return 3.0

    with ThreadPoolExecutor(3) as pool:
        split = SplitCalls(F, pool, 3)
        assert np.array_equal(split(x, y), F(x, y))
        grid = (x[:150_000].reshape(1500, 100), y[:150_000].reshape(1500, 100))  # sliced along the first axis
        assert np.array_equal(split(*grid), F(*grid))
        assert split.thread_safe is True and callable(split.hessian)  # f's attributes
        assert SplitCalls(constant, pool, 3)(x, y) == 3.0
        assert sorted(calls) == [66_666, 66_667, 66_667, 200_000]
        calls.clear()
        SplitCalls(constant, pool, 3)(x[:1000], y[:1000])  # small: one call
        assert calls == [1000]
        calls.clear()
        other = SplitCalls(constant, pool, 3)
        with ThreadPoolExecutor(1) as elsewhere:  # from a thread that did not make it: one call
            elsewhere.submit(other, x, y).result()
        assert calls == [200_000]


def test_threaded_eigen_decomposition_is_bitwise_the_serial_one():
    rng = np.random.default_rng(2)
    m = rng.normal(size=(THREADED_EIGH_MIN + 1001, 2, 2))
    lam, vec = sym_eigen(m)
    with eigen_threads(3):
        lam3, vec3 = sym_eigen(m)
    assert np.array_equal(lam, lam3) and np.array_equal(vec, vec3)
    assert np.allclose(np.einsum("nij,nj,nkj->nik", vec, lam, vec), 0.5 * (m + m.transpose(0, 2, 1)))
