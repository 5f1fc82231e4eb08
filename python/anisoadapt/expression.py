"""Functions given as expression strings in x and y, with their exact gradient and Hessian (sympy).

The text is parsed by Python's own parser (``ast.parse`` in "eval" mode) and the tree is
turned into a sympy expression node by node; nothing in it is ever evaluated as Python
(``sympy.sympify`` would ``eval`` it). Allowed are: the symbols x and y, the constants
pi and E, real numeric literals, ``+ - * / **`` (``^`` is a power too, as in sympify),
unary ``+``/``-``, and calls of the functions of `FUNCTIONS`. Anything else (other
names, attribute access, subscripts, strings, lambdas, keyword arguments, ...) is
refused with a ValueError before sympy sees the expression.
"""

from __future__ import annotations

from typing import ClassVar

import ast
import operator
from dataclasses import dataclass

import numpy as np
import sympy

X, Y = sympy.symbols("x y", real=True)

# The functions an expression may call, by name. All of them lambdify to numpy; the exact
# Hessian of Abs, sign, Min and Max holds DiracDelta terms numpy cannot evaluate (use the
# recovered Hessian for them).
FUNCTIONS = {
    **{name: getattr(sympy, name) for name in (
        "sin", "cos", "tan", "cot", "sec", "csc", "asin", "acos", "atan", "atan2", "acot",
        "sinh", "cosh", "tanh", "coth", "asinh", "acosh", "atanh",
        "exp", "log", "sqrt", "cbrt", "root", "Abs", "sign", "Min", "Max")},
    "ln": sympy.log, "abs": sympy.Abs, "min": sympy.Min, "max": sympy.Max,
}
NAMES = {"x": X, "y": Y, "pi": sympy.pi, "E": sympy.E}

# a power of two rationals is exact while the result has at most this many bits, else it
# is taken in floating point (an exact 9**9**9**9 would take all memory)
_EXACT_BITS = 4096


class _Refused(ValueError):
    """A construct the expression language does not allow."""


def _power(base, exponent):
    if not (isinstance(base, sympy.Number) and isinstance(exponent, sympy.Number)):
        return base ** exponent
    if isinstance(base, sympy.Rational) and isinstance(exponent, sympy.Integer):
        bits = max(abs(base.p).bit_length(), base.q.bit_length()) * abs(int(exponent))
        if bits <= _EXACT_BITS:
            return base ** exponent
    try:
        value = float(base) ** float(exponent)
    except ZeroDivisionError:
        return base ** exponent  # 0 ** -1: zoo, cheaply
    except OverflowError:
        raise _Refused(f"the number {base}**{exponent} is out of floating-point range") from None
    if isinstance(value, complex):  # a negative base, a fractional exponent: refused as not real
        return sympy.Float(value.real) + sympy.I * sympy.Float(value.imag)
    return sympy.Float(value)


_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: _power}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}


def _build(node: ast.AST, unknown: set):
    """The sympy expression of an `ast` node; names not allowed are collected in `unknown`."""
    if isinstance(node, ast.Expression):
        return _build(node.body, unknown)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _Refused(f"the literal {node.value!r} is not allowed (only real numbers)")
        return sympy.Integer(node.value) if isinstance(node.value, int) else sympy.Float(node.value)
    if isinstance(node, ast.Name):
        if node.id.startswith("_"):
            raise _Refused(f"the name {node.id} is not allowed")
        if node.id in FUNCTIONS:
            raise _Refused(f"the function {node.id} must be called: {node.id}(...)")
        if node.id not in NAMES:
            unknown.add(node.id)
            return sympy.Symbol(node.id)  # reported once the whole text is read
        return NAMES[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_build(node.left, unknown), _build(node.right, unknown))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_build(node.operand, unknown))
    if isinstance(node, ast.Call):
        return _call(node, unknown)
    if isinstance(node, ast.Attribute):
        raise _Refused(f"attribute access (.{node.attr}) is not allowed")
    what = {ast.Subscript: "subscripts", ast.Lambda: "lambdas", ast.Compare: "comparisons",
            ast.BoolOp: "and/or", ast.IfExp: "if-else"}.get(type(node), type(node).__name__)
    raise _Refused(f"{what} not allowed (only numbers, x, y, pi, E, + - * / ** ^ and function calls)")


def _call(node: ast.Call, unknown: set):
    func = node.func
    if not isinstance(func, ast.Name):
        raise _Refused("only the named functions may be called (sin(x), exp(x), ...)")
    if func.id not in FUNCTIONS:
        if func.id.startswith("_"):
            raise _Refused(f"the name {func.id} is not allowed")
        raise _Refused(f"unknown function {func.id} (allowed: {', '.join(sorted(FUNCTIONS))})")
    if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
        raise _Refused(f"{func.id}: keyword and * arguments are not allowed")
    return FUNCTIONS[func.id](*(_build(a, unknown) for a in node.args))


def parse(text: str) -> sympy.Expr:
    """The sympy expression of `text` in x and y (real symbols `X`, `Y`), built from its
    syntax tree without evaluating Python; ValueError for anything not allowed."""
    if not isinstance(text, str):
        raise ValueError(f"an expression must be a string, got {type(text).__name__}")
    try:
        # ^ is a power, with the precedence of ** (as sympify's convert_xor; a ^ inside a
        # string literal changes nothing: strings are refused anyway)
        tree = ast.parse(text.strip().replace("^", "**"), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        detail = " ".join(str(getattr(exc, "msg", exc)).split()) or type(exc).__name__
        raise ValueError(f"cannot parse expression {text!r}: {detail}") from None
    unknown: set = set()
    try:
        expr = _build(tree, unknown)
    except _Refused as exc:
        raise ValueError(f"expression {text!r}: {exc}") from None
    except (TypeError, ValueError, ArithmeticError, RecursionError) as exc:  # e.g. sin(x, y)
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise ValueError(f"cannot parse expression {text!r}: {detail}") from None
    if unknown:
        raise ValueError(f"expression {text!r} uses unknown names: {', '.join(sorted(unknown))} (only x, y)")
    if not isinstance(expr, sympy.Expr) or expr.has(sympy.I) or expr.is_extended_real is False:
        raise ValueError(f"expression {text!r} is not a real scalar expression")
    return expr


@dataclass(frozen=True)
class Expression:
    """f(x, y) parsed from text (see the module docstring for what it may contain),
    callable on numpy arrays, with `gradient(x, y)` (n, 2) and `hessian(x, y)` (n, 2, 2).

    Example: ``Expression("y*cos(x) + sin(y) + 1")``.

    Values are computed with numpy's floating-point warnings off: where f is not defined
    (log(0), sqrt(-1)) the result holds inf or NaN, which the callers report with the
    point (`adapt`: "f is not finite at ... vertices, first at (x, y)").
    An Expression is pure numpy: it may be called from several threads at once
    (`thread_safe`: `interpolation_error(..., threads=N)` evaluates its chunks on N threads).
    """

    text: str
    thread_safe: ClassVar[bool] = True

    def __post_init__(self):
        expr = parse(self.text)
        hxx, hxy, hyy = (sympy.diff(expr, *v) for v in ((X, X), (X, Y), (Y, Y)))
        mods = ["numpy"]
        object.__setattr__(self, "_f", sympy.lambdify((X, Y), expr, mods))
        object.__setattr__(self, "_g", [sympy.lambdify((X, Y), sympy.diff(expr, v), mods) for v in (X, Y)])
        object.__setattr__(self, "_h", [sympy.lambdify((X, Y), e, mods) for e in (hxx, hxy, hyy)])

    def __call__(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        with np.errstate(all="ignore"):
            out = np.asarray(self._f(x, y), dtype=np.float64)
        shape = np.broadcast(x, y).shape
        return out if out.shape == shape else np.broadcast_to(out, shape).copy()

    def gradient(self, x, y) -> np.ndarray:
        """Exact (df/dx, df/dy), shape (n, 2), at the n points of x and y (raveled)."""
        x = np.asarray(x, dtype=np.float64).ravel()
        y = np.asarray(y, dtype=np.float64).ravel()
        with np.errstate(all="ignore"):
            gx, gy = (np.broadcast_to(np.asarray(g(x, y), dtype=np.float64), x.shape) for g in self._g)
        return np.column_stack([gx, gy])

    def hessian(self, x, y) -> np.ndarray:
        """Exact Hessian, shape (n, 2, 2), at the n points of x and y (raveled)."""
        x = np.asarray(x, dtype=np.float64).ravel()
        y = np.asarray(y, dtype=np.float64).ravel()
        out = np.empty((len(x), 2, 2))
        with np.errstate(all="ignore"):
            hxx, hxy, hyy = (np.broadcast_to(np.asarray(h(x, y), dtype=np.float64), x.shape) for h in self._h)
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = hxx, hxy, hxy, hyy
        return out


# The paper's two test functions on [0, 6.5] x [0, 2.5].
PAPER_DOMAIN = (0.0, 6.5, 0.0, 2.5)
F1 = "y*cos(x) + sin(y) + 1"
F2 = "((x - 3.25)**2 + 100*(y - 1.25)**2) * exp(-5*((x - 3.25)**2 + (y - 1.25)**2))"
