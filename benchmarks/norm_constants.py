"""The unit-triangle constants of docs/norms.md ("The metric for each norm"), measured.

For q = 1/2 x^T H x and triangles that are unit (equilateral, unit sides) in a metric M at
a rotation theta inside it, prints (at equal count, det M fixed):

1. Lp (p = 1, 2, 3, inf): (mean |q - Pi q|^p)^(1/p) of the unit triangle of |H|, definite
   and saddle (mean, min and max over theta), and of the L-infinity optimal saddle shape
   (`anisoadapt.saddle`: |H|'s eigenvalues times 3/4 and 9/20); and, definite, of a
   triangle stretched away from |H| (M = |H|^(1/2) diag(t, 1/t) |H|^(1/2)).
2. H1: mean |grad(q - Pi q)|^2 of the unit triangles of the |H| shape, of the H^2 shape
   and of the best shape for the mean over theta, for H = diag(a, 1), with the formula
   tr(H M^-1 H) / 24 + |mean gradient error|^2; and in saddles.

Quadrature: centroids of 120^2 equal sub-triangles (the error is a quadratic; its
square and its gradient's square are polynomials: the rule is accurate to about 1e-5).

    PYTHONPATH=python python3 benchmarks/norm_constants.py
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

ROTATIONS = np.linspace(0.0, 2.0 * np.pi / 3.0, 48, endpoint=False)


def _bary(n: int = 120) -> np.ndarray:
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up, down = i + j < n, i + j < n - 1
    b = np.concatenate([np.stack([i[up] + 1 / 3, j[up] + 1 / 3], 1),
                        np.stack([i[down] + 2 / 3, j[down] + 2 / 3], 1)]) / n
    return np.column_stack([b, 1.0 - b.sum(1)])


BARY = _bary()


def unit_triangle(m: np.ndarray, theta: float) -> np.ndarray:
    """Vertices (3, 2) of the triangle equilateral with unit sides in m, rotated by theta in it."""
    w, v = np.linalg.eigh(m)
    ang = theta + np.array([0.0, 2.0, 4.0]) * np.pi / 3.0
    y = np.stack([np.cos(ang), np.sin(ang)], 1) / np.sqrt(3.0)
    return y @ (v @ np.diag(w**-0.5) @ v.T).T


def errors(x: np.ndarray, h: np.ndarray, p: float) -> tuple[float, float]:
    """(mean |q - Pi q|^p (max for inf), mean |grad(q - Pi q)|^2) over the triangle x (3, 2)."""
    pts = BARY @ x
    q = lambda z: 0.5 * np.einsum("ni,ij,nj->n", z, h, z)  # noqa: E731
    e = np.abs(q(pts) - BARY @ q(x))
    g = np.linalg.solve(np.array([x[1] - x[0], x[2] - x[0]]), q(x[1:]) - q(x[:1]))
    grad = pts @ h - g
    return (e.max() if np.isinf(p) else np.mean(e**p)), np.mean((grad**2).sum(1))


def over_rotations(m, h, p):
    v = np.array([errors(unit_triangle(m, t), h, p) for t in ROTATIONS])
    return v


def lp_table() -> None:
    print("1. Lp: (mean |e|^p)^(1/p) of unit triangles, det M = det|H| = 1 (mean / min / max over rotations)")
    shapes = {"definite, |H|": (np.eye(2), np.eye(2)),
              "saddle, |H|": (np.diag([1.0, -1.0]), np.eye(2)),
              "saddle, Linf optimal shape": (np.diag([1.0, -1.0]), np.diag([0.75, 0.45]) / np.sqrt(0.75 * 0.45)),
              "definite, stretched t=1.5": (np.eye(2), np.diag([1.5, 1 / 1.5]))}
    for p in (1.0, 2.0, 3.0, np.inf):
        for name, (h, m) in shapes.items():
            v = over_rotations(m, h, p)[:, 0]
            r = v if np.isinf(p) else v ** (1.0 / p)
            mean = v.mean() if np.isinf(p) else v.mean() ** (1.0 / p)
            print(f"   p={p:<4g} {name:<28s} {mean:.5f} / {r.min():.5f} / {r.max():.5f}")
    print(f"   exact: p=1 definite 1/8 = {1 / 8:.5f}; p=2 definite 1/sqrt(60) = {60**-0.5:.5f}, "
          f"saddle 1/sqrt(480) = {480**-0.5:.5f}; inf definite 1/6")


def _h1_mean(a: float, t: float) -> tuple[float, float, float]:
    """H = diag(a, 1), M = diag(t, 1/t): (min, mean, max) over rotations of the H1 error per
    area, by the formula tr(H M^-1 H)/24 + g^2 u^T M u / 12 (g: half the spread of the
    eigenvalues of M^-1/2 H M^-1/2, u a unit vector turning with 3 theta)."""
    first = (a * a / t + t) / 24.0
    g2 = ((a / t - t) / 2.0) ** 2
    return first + g2 * min(t, 1 / t) / 12, first + g2 * (t + 1 / t) / 24, first + g2 * max(t, 1 / t) / 12


def h1_table() -> None:
    print("2. H1: mean |grad e|^2 of unit triangles, H = diag(a, 1), det M = 1 (min / mean / max over rotations)")
    for a in (1.0, 2.0, 4.0, 10.0, 100.0):
        h = np.diag([a, 1.0])
        abs_h = _h1_mean(a, np.sqrt(a))
        sq = _h1_mean(a, a)
        best = minimize_scalar(lambda lt: _h1_mean(a, np.exp(lt))[1], bounds=(-1, np.log(a) + 2),  # noqa: B023
                               method="bounded")
        v = over_rotations(np.diag([a, 1.0 / a]), h, 2.0)[:, 1]  # the H^2 shape, by quadrature
        print(f"   a={a:<5g} |H|: {abs_h[1]:.4g} (any rotation; formula sqrt(a)(a+1)/24 = "
              f"{np.sqrt(a) * (a + 1) / 24:.4g})  H^2: {sq[0]:.4g} / {sq[1]:.4g} / {sq[2]:.4g} (quadrature {v.min():.4g} / {v.mean():.4g} / {v.max():.4g})"
              f"  best mean: t = a^{best.x / np.log(a) if a > 1 else 0.5:.3f}, {best.fun:.4g}")
    for name, h in (("1:-1", np.diag([1.0, -1.0])), ("4:-1", np.diag([4.0, -1.0]))):
        m = np.abs(h) / np.sqrt(abs(np.linalg.det(h)))
        v = over_rotations(m, h, 2.0)[:, 1]
        first = np.trace(np.abs(h)) / 24.0 * np.sqrt(abs(np.linalg.det(h)))
        print(f"   saddle {name} |H| shape: {v.min():.4g} / {v.mean():.4g} / {v.max():.4g}; "
              f"definite tr|H|/(24k) = {first:.4g}, mean ratio {v.mean() / first:.4f}")


if __name__ == "__main__":
    lp_table()
    h1_table()
