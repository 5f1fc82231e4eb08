"""The "checks" table that ends each benchmark: its README figures against what it measured.

Each check compares a measured value with a bar taken from the README (`published.figure`,
times a factor) or a fixed bar. A check whose input this run did not produce (``--quick``,
a target not run, MMG2D not installed) is "not run", not a failure; a figure the README no
longer states fails, with `MissingFigure`'s message. `Checks.report()` prints the table and
returns the exit status: 1 when any check failed, else 0.
"""

from __future__ import annotations

import math

from published import MissingFigure, figure

MARGIN = 1.05  # a quality figure may be missed by at most 5%
# Timings on a shared 2-core machine vary by 20% from run to run: a speed figure may be
# missed by that much before it fails.
SPEED_MARGIN = 0.8


def _fmt(v: float) -> str:
    if float(v).is_integer() and abs(v) < 1e12:
        return str(int(v))
    return f"{v:.4g}"


class Checks:
    def __init__(self) -> None:
        self.rows: list[tuple[str, str, str, str]] = []

    def _bar(self, key: str | None, factor: float, offset: float, bar: float | None) -> tuple[float, str]:
        if key is None:
            return bar, _fmt(bar)
        published = figure(key)
        value = factor * published + offset
        if factor != 1:
            return value, f"{_fmt(value)} ({factor:.3g} x {_fmt(published)})"
        return value, _fmt(value) if offset == 0 else f"{_fmt(value)} ({_fmt(published)} {offset:+g})"

    def _check(self, name, measured, key, factor, bar, op, test, offset=0.0) -> None:
        try:
            value, text = self._bar(key, factor, offset, bar)
        except MissingFigure as e:
            self.fail(name, str(e))
            return
        if measured is None or (isinstance(measured, float) and math.isnan(measured)):
            self.rows.append((name, "", f"{op} {text}", "not run"))
            return
        self.rows.append((name, _fmt(measured), f"{op} {text}", "pass" if test(measured, value) else "FAIL"))

    def at_most(self, name: str, measured, key: str | None = None, factor: float = 1.0,
                bar: float | None = None, offset: float = 0.0) -> None:
        """measured <= factor * figure(key) + offset (or <= bar without a key)."""
        self._check(name, measured, key, factor, bar, "<=", lambda m, b: m <= b, offset)

    def at_least(self, name: str, measured, key: str | None = None, factor: float = 1.0,
                 bar: float | None = None, offset: float = 0.0) -> None:
        self._check(name, measured, key, factor, bar, ">=", lambda m, b: m >= b, offset)

    def within(self, name: str, measured, key: str | None = None, rel: float = 0.0,
               bar: float | None = None) -> None:
        """|measured / figure - 1| <= rel (deterministic figures, rel = their rounding)."""
        self._check(name, measured, key, 1.0, bar, f"within {rel:.1%} of",
                    lambda m, b: abs(m / b - 1.0) <= rel)

    def not_run(self, name: str, why: str) -> None:
        self.rows.append((name, "", "", f"not run ({why})"))

    def fail(self, name: str, why: str) -> None:
        self.rows.append((name, "", "", f"FAIL: {why}"))

    @property
    def failed(self) -> list[str]:
        return [r[0] for r in self.rows if r[3].startswith("FAIL")]

    def report(self) -> int:
        """Prints the table; 1 if a check failed, else 0."""
        print("\n== checks (README figures against this run)")
        head = ("check", "measured", "bar", "result")
        widths = [max(len(head[i]), *(len(r[i]) for r in self.rows)) if self.rows else len(head[i])
                  for i in range(3)]
        print("  ".join(h.ljust(w) for h, w in zip(head, widths)) + "  " + head[3])
        for r in self.rows:
            print("  ".join(c.ljust(w) for c, w in zip(r, widths)) + "  " + r[3])
        ran = [r for r in self.rows if not r[3].startswith("not run")]
        print(f"{len(ran) - len(self.failed)} of {len(ran)} checks pass"
              + (f", {len(self.rows) - len(ran)} not run" if len(ran) < len(self.rows) else "")
              + (f"; FAILED: {', '.join(self.failed)}" if self.failed else ""))
        return 1 if self.failed else 0
