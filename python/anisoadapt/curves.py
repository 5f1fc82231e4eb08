"""Parametric planar curves: the pieces of a Domain's boundary and interfaces.

Three kinds, with the maths the C++ core implements for the same ``(kind, data)`` encoding
(`Curve.core`):

* `Line` (kind 0): ``P(t) = a + t (b - a)``, t in [0, 1];
* `Arc` (kind 1): ``P(t) = c + r (cos t, sin t)``, t from ``start_angle`` to ``end_angle``
  (decreasing t: clockwise; ``|end - start| = 2 pi``: a full circle);
* `Spline` (kind 2): the C1 cubic Hermite interpolant of points ``P_i`` and derivatives
  ``D_i = dP/dt`` at increasing knots ``s_i``; `Spline.through` builds one through points.

Every method takes a scalar or an array of parameters (shape ``(n,)`` -> ``(n, 2)``);
`Curve.project` gives the global closest point (analytic for lines and arcs; sampling and
Newton for splines).
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi
#: Gauss-Legendre rule on [0, 1] with 4 points (exact for degree 7: a cubic's x y' terms).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W


def _point(p, name: str) -> np.ndarray:
    a = np.asarray(p, dtype=np.float64)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite point (x, y), got {p!r}")
    return a


def _rows(points, name: str = "points") -> np.ndarray:
    a = np.asarray(points, dtype=np.float64)
    if a.ndim == 1 and a.shape == (2,):
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} has shape {a.shape}, expected (n, 2)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points q (n, 2) to the segment ab (rows or one pair)."""
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=-1), np.finfo(float).tiny)
    s = np.clip(np.sum((q - a) * ab, axis=-1) / den, 0.0, 1.0)
    return np.linalg.norm(q - (a + s[..., None] * ab), axis=-1)


class Curve:
    """Base of the curve kinds: a map t -> P(t) from [t_start, t_end] (or its reverse for a
    clockwise Arc) to the plane. Subclasses define `evaluate`, `derivative`, `project`,
    `second_derivative`, `core`, `reversed`, `t_start`, `t_end`."""

    kind: int = -1

    # ---- shared behaviour
    @property
    def start(self) -> np.ndarray:
        """(2,) P(t_start)."""
        return self.evaluate(self.t_start)

    @property
    def end(self) -> np.ndarray:
        """(2,) P(t_end)."""
        return self.evaluate(self.t_end)

    @property
    def closed(self) -> bool:
        return bool(np.all(self.start == self.end))

    @property
    def periodic(self) -> bool:
        """Closed with a tangent that does not turn at the seam (within 1e-9 rad), as the
        core decides: its start is no corner, and vertices slide across it."""
        if not self.closed:
            return False
        a, b = self.derivative(self.t_start), self.derivative(self.t_end)
        na = float(np.linalg.norm(a) * np.linalg.norm(b))
        return na > 0 and float(a @ b) > 0 and abs(float(a[0] * b[1] - a[1] * b[0])) <= 1e-9 * na

    def parameters(self, n: int) -> np.ndarray:
        """(n + 1,) parameters splitting the curve into n pieces of equal parameter length."""
        return np.linspace(self.t_start, self.t_end, int(n) + 1)

    def sample(self, n: int) -> np.ndarray:
        """(n + 1, 2) points at `parameters(n)`."""
        return self.evaluate(self.parameters(n))

    def chord_deviation(self, t0, t1, samples: int = 16) -> np.ndarray:
        """Largest distance of the curve between parameters t0 and t1 (arrays) from the
        chord P(t0) P(t1), measured at `samples` interior points (exact for lines and arcs)."""
        t0, t1 = np.broadcast_arrays(np.asarray(t0, float), np.asarray(t1, float))
        a, b = self.evaluate(t0.ravel()), self.evaluate(t1.ravel())
        u = np.arange(1, samples) / samples
        t = t0.ravel()[:, None] + u[None, :] * (t1 - t0).ravel()[:, None]
        q = self.evaluate(t.ravel()).reshape(t.shape + (2,))
        d = _segment_distance(q, a[:, None, :], b[:, None, :])
        return d.max(axis=1).reshape(t0.shape)

    def green(self) -> float:
        """The curve's term of Green's formula for area: the integral of (x dy - y dx) / 2
        from t_start to t_end (Gauss-Legendre per spline piece, exact for all three kinds)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{v!r}' for v in self._repr_args())})"


class Line(Curve):
    """The segment from `a` to `b`: P(t) = a + t (b - a), t in [0, 1]."""

    kind = 0

    def __init__(self, a, b):
        self.a, self.b = _point(a, "a"), _point(b, "b")
        if np.all(self.a == self.b):
            raise ValueError(f"degenerate Line: both ends at {self.a.tolist()}")

    t_start, t_end = 0.0, 1.0

    def _repr_args(self):
        return self.a.tolist(), self.b.tolist()

    def evaluate(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return self.a + t[..., None] * (self.b - self.a)

    def derivative(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return np.broadcast_to(self.b - self.a, t.shape + (2,)).copy()

    def second_derivative(self, t) -> np.ndarray:
        return np.zeros(np.shape(t) + (2,))

    def project(self, points):
        """-> (projected (n, 2), t (n,), distance (n,)): the closest points of the segment."""
        q = _rows(points)
        d = self.b - self.a
        t = np.clip((q - self.a) @ d / (d @ d), 0.0, 1.0)
        p = self.evaluate(t)
        return p, t, np.linalg.norm(q - p, axis=1)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.b - self.a))

    def chord_deviation(self, t0, t1, samples: int = 16) -> np.ndarray:
        return np.zeros(np.broadcast(np.asarray(t0), np.asarray(t1)).shape)

    def reversed(self) -> Line:
        return Line(self.b, self.a)

    def core(self) -> tuple[int, np.ndarray]:
        return 0, np.concatenate([self.a, self.b])

    def green(self) -> float:
        return 0.5 * float(self.a[0] * self.b[1] - self.a[1] * self.b[0])


class Arc(Curve):
    """A circular arc: P(t) = center + radius (cos t, sin t), t from `start_angle` to
    `end_angle` (radians; end < start runs clockwise; |end - start| <= 2 pi, equal to 2 pi
    for a full circle)."""

    kind = 1

    def __init__(self, center, radius: float, start_angle: float, end_angle: float):
        self.center = _point(center, "center")
        self.radius = float(radius)
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"degenerate Arc: radius must be finite and > 0, got {radius!r}")
        self.t_start, self.t_end = float(start_angle), float(end_angle)
        sweep = self.t_end - self.t_start
        if not (np.isfinite(sweep) and 0 < abs(sweep) <= TWO_PI * (1 + 1e-12)):
            raise ValueError(f"degenerate Arc: the sweep end_angle - start_angle must be in "
                             f"(0, 2 pi] in absolute value, got {sweep!r}")

    @classmethod
    def circle(cls, center=(0.0, 0.0), radius: float = 1.0, start_angle: float = 0.0) -> Arc:
        """The full circle, counter-clockwise from `start_angle`."""
        return cls(center, radius, start_angle, start_angle + TWO_PI)

    def _repr_args(self):
        return self.center.tolist(), self.radius, self.t_start, self.t_end

    @property
    def sweep(self) -> float:
        """Signed angle swept, end_angle - start_angle."""
        return self.t_end - self.t_start

    @property
    def full(self) -> bool:
        return abs(self.sweep) >= TWO_PI * (1 - 1e-12)

    @property
    def closed(self) -> bool:
        return self.full

    def evaluate(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return self.center + self.radius * np.stack([np.cos(t), np.sin(t)], axis=-1)

    def derivative(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return self.radius * np.stack([-np.sin(t), np.cos(t)], axis=-1)

    def second_derivative(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return -self.radius * np.stack([np.cos(t), np.sin(t)], axis=-1)

    def project(self, points):
        """-> (projected (n, 2), t (n,), distance (n,)): the closest points of the arc (its
        nearer end where the point's angle falls outside the sweep; t_start at the centre)."""
        q = _rows(points)
        v = q - self.center
        theta = np.arctan2(v[:, 1], v[:, 0])
        direction = 1.0 if self.sweep > 0 else -1.0
        u = np.mod(direction * (theta - self.t_start), TWO_PI)  # angle travelled from the start
        span = abs(self.sweep)
        inside = u <= span
        d_start = np.linalg.norm(q - self.start, axis=1)
        d_end = np.linalg.norm(q - self.end, axis=1)
        u = np.where(inside, u, np.where(d_start <= d_end, 0.0, span))
        t = self.t_start + direction * u
        p = self.evaluate(t)
        return p, t, np.linalg.norm(q - p, axis=1)

    @property
    def length(self) -> float:
        return self.radius * abs(self.sweep)

    def chord_deviation(self, t0, t1, samples: int = 16) -> np.ndarray:
        """The sagitta r (1 - cos(dt / 2)): the arc's largest distance from its chord (the
        distance of the arc's midpoint, whose foot is the chord's midpoint, for any dt)."""
        dt = np.abs(np.asarray(t1, float) - np.asarray(t0, float))
        return self.radius * (1.0 - np.cos(np.minimum(dt, TWO_PI) / 2.0))

    def reversed(self) -> Arc:
        return Arc(self.center, self.radius, self.t_end, self.t_start)

    def core(self) -> tuple[int, np.ndarray]:
        return 1, np.array([self.center[0], self.center[1], self.radius, self.t_start, self.t_end])

    def green(self) -> float:
        (cx, cy), r, t0, t1 = self.center, self.radius, self.t_start, self.t_end
        return 0.5 * float(r * cx * (np.sin(t1) - np.sin(t0)) - r * cy * (np.cos(t1) - np.cos(t0))
                           + r * r * (t1 - t0))


def _hermite_basis(u: np.ndarray, order: int):
    """The cubic Hermite basis (h00, h10, h01, h11) at u in [0, 1], or its derivative of
    the given order in u."""
    if order == 0:
        return (2 * u - 3) * u * u + 1, ((u - 2) * u + 1) * u, (3 - 2 * u) * u * u, (u - 1) * u * u
    if order == 1:
        return 6 * u * (u - 1), (3 * u - 4) * u + 1, 6 * u * (1 - u), (3 * u - 2) * u
    return 12 * u - 6, 6 * u - 4, 6 - 12 * u, 6 * u - 2


class Spline(Curve):
    """The C1 cubic Hermite spline through `points` (K + 1, 2) with `derivatives` (K + 1, 2)
    = dP/dt at the strictly increasing `knots` (K + 1,); t in [knots[0], knots[-1]]."""

    kind = 2
    #: Samples per piece of the closest-point search before Newton's iterations.
    PROJECTION_SAMPLES = 8

    def __init__(self, points, derivatives, knots):
        p, d = _rows(points, "points"), _rows(derivatives, "derivatives")
        s = np.asarray(knots, dtype=np.float64)
        if len(p) < 2 or d.shape != p.shape or s.shape != (len(p),):
            raise ValueError(f"Spline needs points (K+1, 2), derivatives (K+1, 2) and knots (K+1,) "
                             f"with K >= 1, got shapes {p.shape}, {d.shape}, {s.shape}")
        if not (np.all(np.isfinite(s)) and np.all(np.diff(s) > 0)):
            raise ValueError("Spline knots must be finite and strictly increasing")
        same = np.flatnonzero(np.all(p[1:] == p[:-1], axis=1))
        if len(same):
            raise ValueError(f"degenerate Spline: repeated points {same[0]} and {same[0] + 1} at "
                             f"{p[same[0]].tolist()}")
        self.points, self.derivatives, self.knots = p, d, s
        self._search = None

    @property
    def n_pieces(self) -> int:
        return len(self.knots) - 1

    @property
    def t_start(self) -> float:
        return float(self.knots[0])

    @property
    def t_end(self) -> float:
        return float(self.knots[-1])

    def _repr_args(self):
        return (f"<{len(self.points)} points>",)

    @classmethod
    def through(cls, points, closed: bool = False) -> Spline:
        """The spline through `points` (n, 2), knots at the cumulative chord lengths, the
        derivative at each point the unit tangent of the circle through it and its two
        neighbours (at an open end: through it and the next two); a circle is reproduced
        to O(h^4) (a 64-gon of the unit circle: within 1e-6). `closed`: the spline returns
        to the first point (given once, or repeated at the end)."""
        p = _rows(points)
        if closed and len(p) > 1 and np.all(p[0] == p[-1]):
            p = p[:-1]
        if len(p) < (3 if closed else 2):
            raise ValueError(f"Spline.through needs at least {3 if closed else 2} points, got {len(p)}")
        ring = np.vstack([p, p[:1]]) if closed else p
        chord = np.linalg.norm(np.diff(ring, axis=0), axis=1)
        if np.any(chord == 0):
            i = int(np.flatnonzero(chord == 0)[0])
            raise ValueError(f"Spline.through: repeated points {i} and {(i + 1) % len(p)} at {p[i].tolist()}")
        knots = np.concatenate([[0.0], np.cumsum(chord)])
        if closed:
            a = p - np.roll(p, 1, axis=0)   # from the previous point
            b = np.roll(p, -1, axis=0) - p  # to the next
            t = _circle_tangent_middle(a, b)
            t = np.vstack([t, t[:1]])
        else:
            t = np.empty_like(p)
            if len(p) == 2:
                t[:] = (p[1] - p[0]) / chord[0]
            else:
                t[1:-1] = _circle_tangent_middle(p[1:-1] - p[:-2], p[2:] - p[1:-1])
                t[0] = _circle_tangent_end(p[1] - p[0], p[2] - p[0])
                t[-1] = -_circle_tangent_end(p[-2] - p[-1], p[-3] - p[-1])
        return cls(ring, t, knots)

    def _locate(self, t):
        t = np.asarray(t, dtype=np.float64)
        s = self.knots
        i = np.clip(np.searchsorted(s, t, side="right") - 1, 0, len(s) - 2)
        h = s[i + 1] - s[i]
        return i, (t - s[i]) / h, h

    def _combine(self, t, order: int) -> np.ndarray:
        i, u, h = self._locate(t)
        b00, b10, b01, b11 = _hermite_basis(u, order)
        p, d = self.points, self.derivatives
        hh = h[..., None]
        out = (b00[..., None] * p[i] + b10[..., None] * hh * d[i] + b01[..., None] * p[i + 1]
               + b11[..., None] * hh * d[i + 1])
        return out / hh ** order if order else out

    def evaluate(self, t) -> np.ndarray:
        return self._combine(t, 0)

    def derivative(self, t) -> np.ndarray:
        return self._combine(t, 1)

    def second_derivative(self, t) -> np.ndarray:
        return self._combine(t, 2)

    def _samples(self):
        if self._search is None:
            m = self.PROJECTION_SAMPLES
            u = np.arange(m) / m
            t = (self.knots[:-1, None] + u[None, :] * np.diff(self.knots)[:, None]).ravel()
            t = np.append(t, self.knots[-1])
            from scipy.spatial import cKDTree  # imported here: lines and arcs never need it

            self._search = (t, cKDTree(self.evaluate(t)))
        return self._search

    def project(self, points, iterations: int = 6):
        """-> (projected (n, 2), t (n,), distance (n,)): the nearest of 8 samples a piece,
        then Newton's iterations on (P(t) - q) . P'(t) = 0 kept within the neighbouring
        samples (the global closest point for a curve sampled finer than its features); on
        a closed spline both sides of the seam are tried."""
        q = _rows(points)
        ts, tree = self._samples()
        _, j = tree.query(q)
        p, t, dist = self._newton(q, j, iterations)
        if self.closed:
            last = len(ts) - 1
            other = np.flatnonzero((j == 0) | (j == last))
            if len(other):
                p2, t2, d2 = self._newton(q[other], last - j[other], iterations)
                better = d2 < dist[other]
                p[other[better]], t[other[better]], dist[other[better]] = p2[better], t2[better], d2[better]
        return p, t, dist

    def _newton(self, q, j, iterations):
        ts = self._samples()[0]
        lo, hi = ts[np.maximum(j - 1, 0)], ts[np.minimum(j + 1, len(ts) - 1)]
        t = ts[j]
        for _ in range(iterations):
            r = self.evaluate(t) - q
            d1, d2 = self.derivative(t), self.second_derivative(t)
            f = np.sum(r * d1, axis=1)
            df = np.sum(d1 * d1, axis=1) + np.sum(r * d2, axis=1)
            step = np.where(df > 0, f / np.where(df > 0, df, 1.0), 0.0)
            t = np.clip(t - step, lo, hi)
        p = self.evaluate(t)
        dist = np.linalg.norm(p - q, axis=1)
        sampled = np.linalg.norm(self.evaluate(ts[j]) - q, axis=1)
        worse = dist > sampled
        t = np.where(worse, ts[j], t)
        p[worse] = self.evaluate(t[worse])
        return p, t, np.minimum(dist, sampled)

    def _gauss(self, f) -> float:
        """Sum over the pieces of the 4-point Gauss-Legendre rule of f(t) dt."""
        s = self.knots
        h = np.diff(s)
        t = s[:-1, None] + _GL_X[None, :] * h[:, None]
        return float(np.sum(f(t.ravel()).reshape(t.shape) * _GL_W[None, :] * h[:, None]))

    @property
    def length(self) -> float:
        """Arc length (4-point Gauss-Legendre on each half piece)."""
        mids = 0.5 * (self.knots[:-1] + self.knots[1:])
        half_knots = np.sort(np.concatenate([self.knots, mids]))
        h = np.diff(half_knots)
        t = half_knots[:-1, None] + _GL_X[None, :] * h[:, None]
        speed = np.linalg.norm(self.derivative(t.ravel()), axis=1).reshape(t.shape)
        return float(np.sum(speed * _GL_W[None, :] * h[:, None]))

    def green(self) -> float:
        def integrand(t):
            p, d = self.evaluate(t), self.derivative(t)
            return 0.5 * (p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0])
        return self._gauss(integrand)

    def reversed(self) -> Spline:
        s = self.knots
        return Spline(self.points[::-1], -self.derivatives[::-1], s[0] + s[-1] - s[::-1])

    def core(self) -> tuple[int, np.ndarray]:
        k = self.n_pieces
        return 2, np.concatenate([[float(k)], self.knots, self.points.ravel(), self.derivatives.ravel()])


def _circle_tangent_middle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit tangent, at the middle point, of the circle through three points given by the
    chords a (from the previous point) and b (to the next), rows: |a|^2 b + |b|^2 a
    (a straight line where the points are collinear)."""
    aa, bb = np.sum(a * a, axis=-1), np.sum(b * b, axis=-1)
    t = aa[..., None] * b + bb[..., None] * a
    return t / np.linalg.norm(t, axis=-1, keepdims=True)


def _circle_tangent_end(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit tangent, at the first point, of the circle through it and the points at
    offsets a and b from it, pointing toward a: |a|^2 b - |b|^2 a up to sign."""
    t = np.dot(a, a) * b - np.dot(b, b) * a
    n = np.linalg.norm(t)
    if n == 0:  # a and b on a line through the point, equally far: the chord direction
        t, n = a, np.linalg.norm(a)
    t = t / n
    return t if np.dot(t, a) >= 0 else -t
