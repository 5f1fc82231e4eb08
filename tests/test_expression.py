import re
import warnings

import numpy as np
import pytest
import sympy
from anisoadapt.expression import F2, Expression, parse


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


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("__import__('os').system('touch pwned')", "only the named functions may be called"),
        ("__import__('os')", "the name __import__ is not allowed"),
        ("x.real", "attribute access (.real) is not allowed"),
        ("x.__class__", "attribute access (.__class__) is not allowed"),
        ("(x, y)[0]", "subscripts not allowed"),
        ("(lambda: x)()", "only the named functions may be called"),
        ("lambda: x", "lambdas not allowed"),
        ("'x'", "the literal 'x' is not allowed"),
        ("__builtins__", "the name __builtins__ is not allowed"),
        ("eval('1')", "unknown function eval"),
        ("getattr(x, 'real')", "unknown function getattr"),
        ("sin(x=1)", "keyword and * arguments are not allowed"),
        ("[x for x in y]", "ListComp not allowed"),
        ("x if y else 1", "if-else not allowed"),
        ("x < y", "comparisons not allowed"),
        ("True + x", "the literal True is not allowed"),
        ("2j * x", "the literal 2j is not allowed"),
        ("sin", "the function sin must be called"),
        ("sin(x, y)", "cannot parse expression 'sin(x, y)': sin takes exactly 1 argument"),
        ("sqrt(-1) * x", "is not a real scalar expression"),
        ("9**9**9**9", "the number 9**387420489 is out of floating-point range"),  # not 370M digits
        ("", "cannot parse"),
    ],
)
def test_refused_without_evaluating_python(text, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=re.escape(message)):
        Expression(text)
    assert list(tmp_path.iterdir()) == []  # nothing ran: no file "pwned"


@pytest.mark.parametrize(
    "text",
    ["y*cos(x) + sin(y) + 1", F2, "tanh(20*(y - 1.25 - 0.4*sin(1.5*x)))", "x**2 - y**2", "2^3*x + x^2^2",
     "-x^2 + 1e-3*y", "exp(-x/2) * ln(1 + y**2) + pi*E", "atan2(y, x + 3) + sqrt(abs(x) + 1)",
     "max(x, y) + Min(x, 0.5)", "1/3*x + 2**-1"],
)
def test_same_expression_as_sympify(text):
    x, y = sympy.symbols("x y", real=True)
    expected = sympy.sympify(text.replace("ln", "log").replace("abs", "Abs").replace("max", "Max"),
                             locals={"x": x, "y": y}, rational=False)  # trusted text, test only
    assert sympy.simplify(parse(text) - expected) == 0
    rng = np.random.default_rng(1)
    px, py = rng.uniform(0.1, 2, 7), rng.uniform(0.1, 2, 7)
    f = Expression(text)
    np.testing.assert_allclose(f(px, py), sympy.lambdify((x, y), expected)(px, py), rtol=1e-13)


def test_values_where_f_is_undefined_are_returned_without_warnings():
    f = Expression("log(x) + sqrt(y)")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = f(np.array([0.0, 1.0]), np.array([1.0, -1.0]))
        h = f.hessian(np.array([0.0]), np.array([1.0]))
    assert v[0] == -np.inf and np.isnan(v[1]) and h[0, 0, 0] == -np.inf
