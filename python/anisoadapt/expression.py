"""Functions given as expression strings in x and y, with their exact Hessian (sympy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Expression:
    """f(x, y) parsed from text, callable on numpy arrays, with `hessian(x, y)` (n, 2, 2).

    Example: ``Expression("y*cos(x) + sin(y) + 1")``.
    """

    text: str

    def __post_init__(self):
        import sympy

        x, y = sympy.symbols("x y", real=True)
        try:
            expr = sympy.sympify(self.text, locals={"x": x, "y": y}, rational=False)
        except (sympy.SympifyError, SyntaxError, TypeError, ValueError) as exc:
            detail = " ".join(str(exc).split())
            raise ValueError(f"cannot parse expression {self.text!r}: {detail}") from None
        if not isinstance(expr, sympy.Expr):
            raise ValueError(f"expression {self.text!r} is not a scalar expression")
        extra = expr.free_symbols - {x, y}
        if extra:
            names = ", ".join(sorted(str(s) for s in extra))
            raise ValueError(f"expression {self.text!r} uses unknown names: {names} (only x, y)")
        hxx, hxy, hyy = (sympy.diff(expr, *v) for v in ((x, x), (x, y), (y, y)))
        mods = ["numpy"]
        object.__setattr__(self, "_f", sympy.lambdify((x, y), expr, mods))
        object.__setattr__(self, "_h", [sympy.lambdify((x, y), e, mods) for e in (hxx, hxy, hyy)])

    def __call__(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        out = np.asarray(self._f(x, y), dtype=np.float64)
        shape = np.broadcast(x, y).shape
        return out if out.shape == shape else np.broadcast_to(out, shape).copy()

    def hessian(self, x, y) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64).ravel()
        y = np.asarray(y, dtype=np.float64).ravel()
        out = np.empty((len(x), 2, 2))
        hxx, hxy, hyy = (np.broadcast_to(np.asarray(h(x, y), dtype=np.float64), x.shape) for h in self._h)
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = hxx, hxy, hxy, hyy
        return out


# The paper's two test functions on [0, 6.5] x [0, 2.5].
PAPER_DOMAIN = (0.0, 6.5, 0.0, 2.5)
F1 = "y*cos(x) + sin(y) + 1"
F2 = "((x - 3.25)**2 + 100*(y - 1.25)**2) * exp(-5*((x - 3.25)**2 + (y - 1.25)**2))"
