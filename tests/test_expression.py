import numpy as np
import pytest
from anisoadapt.expression import F2, Expression


def test_hessian_matches_finite_differences():
    f = Expression(F2)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(2.5, 4.0, 20), rng.uniform(0.7, 1.8, 20)
    h = f.hessian(x, y)
    e = 1e-4
    fxx = (f(x + e, y) - 2 * f(x, y) + f(x - e, y)) / e**2
    fyy = (f(x, y + e) - 2 * f(x, y) + f(x, y - e)) / e**2
    fxy = (f(x + e, y + e) - f(x + e, y - e) - f(x - e, y + e) + f(x - e, y - e)) / (4 * e**2)
    np.testing.assert_allclose(h[:, 0, 0], fxx, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(h[:, 1, 1], fyy, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(h[:, 0, 1], fxy, rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(h[:, 0, 1], h[:, 1, 0])


def test_constant_and_shapes():
    f = Expression("2")
    assert f(np.zeros((3, 4)), np.zeros((3, 4))).shape == (3, 4)
    assert np.all(f.hessian(np.zeros(5), np.zeros(5)) == 0)
    g = Expression("x**2 + 3*x*y")
    assert g.hessian(np.array([1.0]), np.array([2.0]))[0].tolist() == [[2.0, 3.0], [3.0, 0.0]]


@pytest.mark.parametrize(("text", "message"), [("x +* y", "cannot parse"), ("a*x", "unknown names: a")])
def test_bad_expressions(text, message):
    with pytest.raises(ValueError, match=message):
        Expression(text)
