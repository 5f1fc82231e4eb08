"""The figures README.md publishes, by key, each read from the README's text by a regex.

One parser for the tests (tests/test_published.py) and the benchmarks' checks
(benchmarks/checks.py): a figure refreshed in the README moves its bar with it, and a
sentence or table row that no longer states a figure raises `MissingFigure` naming its key.

Keys: the fixed ones of `PROSE` and `TABLE_CELLS`, plus the table families
``exact r {f} {N}`` / ``exact |H| r {f} {N}`` (the exact-Hessian table),
``fig1 {column} {N}`` (Figure 1's table), ``peers {row} {column} {f} {N}`` and
``scale {f} {N} {tool} {column}`` (N as the tables write it: 1M, 4M).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
NUM = r"([\d.]+(?:e-?\d+)?)"


class MissingFigure(LookupError):
    """The README no longer states the figure of a key (or states it in another form)."""


# Sentences: a space in a pattern matches any run of white space (the README wraps its
# lines anywhere). Each value is (pattern, group).
PROSE = {
    "I f1": (r"I = ([\d.]+) for f1", 1),
    "I f2": (r"I = [\d.]+ for f1 and ([\d.]+) for f2", 1),
    "count tolerance %": (r"the count is within ([\d.]+)% of the target", 1),
    "count tolerance |H| %": (r"the count is within [\d.]+% of the target \(([\d.]+)% with the \|H\| metric\)", 1),
    "edges in range %": (r"at least ([\d.]+)% of edges have metric length", 1),
    "boundary/interior exact": (r"the worst boundary triangle's error is at most ([\d.]+)× the worst interior one's", 1),
    "boundary/interior recovered": (r"one's \(recovered Hessian: ([\d.]+)×\)", 1),
    "r* f1": (r"r\* = ([\d.]+) \(f1\)", 1),
    "r* f2": (r"r\* = [\d.]+ \(f1\) and ([\d.]+) \(f2\)", 1),
    "saddle share low %": (r"([\d.]+)–[\d.]+% of I lies where det H < 0", 1),
    "saddle share high %": (r"[\d.]+–([\d.]+)% of I lies where det H < 0", 1),
    "recovered r f2 1000": (r"Recovered Hessian, 15 iterations: r = ([\d.]+) and", 1),
    "recovered r f2 4000": (r"Recovered Hessian, 15 iterations: r = [\d.]+ and ([\d.]+) for f2", 1),
    "recovered |H| r f2 1000": (r"for f2 at 1000 and 4000 triangles \(\|H\|: ([\d.]+),", 1),
    "recovered |H| r f2 4000": (r"for f2 at 1000 and 4000 triangles \(\|H\|: [\d.]+, ([\d.]+)\)", 1),
    "recovered r f1 1000": (r"\), and ([\d.]+) and [\d.]+ for f1 \(", 1),
    "recovered r f1 4000": (r"\), and [\d.]+ and ([\d.]+) for f1 \(", 1),
    "recovered |H| r f1 1000": (r" for f1 \(([\d.]+), [\d.]+\)\.", 1),
    "recovered |H| r f1 4000": (r" for f1 \([\d.]+, ([\d.]+)\)\.", 1),
    "last-5 variation %": (r"the error varies by at most ([\d.]+)% over the last 5 iterations", 1),
    # benchmarks/saddle.py
    "saddle r": (r"x² − y² on \[−1, 1\]² reaches r ([\d.]+)", 1),
    "saddle |H| r": (r"reaches r [\d.]+ \(optimum [\d.]+; \|H\| metric ([\d.]+)\)", 1),
    "bowl r": (r"the bowl x² \+ y² ([\d.]+) \(optimum 1\)", 1),
    "quartic r 2000": (r"\(x² \+ y²\)² \+ x ([\d.]+) at 2000", 1),
    "quartic r 8000": (r"\(x² \+ y²\)² \+ x [\d.]+ at 2000 and ([\d.]+) at 8000", 1),
    "saddle rows r": (r"r ([\d.]+) at 2000 triangles, the same with a recovered Hessian", 1),
    "paper functions r high": (r"r is [\d.]+–([\d.]+) against [\d.]+–[\d.]+ with \|H\|", 1),
    "paper functions |H| r high": (r"r is [\d.]+–[\d.]+ against [\d.]+–([\d.]+) with \|H\|", 1),
    # benchmarks/nodal.py
    "nodal data triangles": (r"on a 1000 × 385 grid \(([\d,]+) triangles", 1),
    "nodal data error": (r"max \|u − u_h\| = " + NUM + r"\)", 1),
    "nodal ratio": (r"reaches ([\d.]+) times the error of the same run given f2 itself", 1),
    "nodal acceptance": (r"\(acceptance bar: ([\d.]+)\)", 1),
    # benchmarks/peers.py
    "peers mmg count %": (r"k is rescaled until its count is within ([\d.]+)%", 1),
    "peers error share high %": (r"we get [\d.]+–([\d.]+)% of MMG's error", 1),
    # benchmarks/scale.py
    "scale speedup CLI low": (r"[Oo]ne remesh is ([\d.]+)–[\d.]+ times faster than MMG2D as whole processes", 1),
    "scale speedup call low": (r"as whole processes and ([\d.]+)–[\d.]+ times for the call alone", 1),
    "scale memory high": (r"at [\d.]+–([\d.]+) times its memory", 1),
    "scale r gain low": (r"with r ([\d.]+)–[\d.]+ times lower", 1),
    "scale small speedup CLI low": (r"the process is ([\d.]+)–[\d.]+ times (?:faster|as fast) \(the call", 1),
    "scale small speedup call low": (r"times (?:faster|as fast) \(the call ([\d.]+)–[\d.]+\)", 1),
    "scale eval seconds high": (r"1M-triangle mesh \(order 16\) (?:takes|took) [\d.]+–([\d.]+) s", 1),
    "scale call r bound": (r"The one-call r is below ([\d.]+) at every size from 100k on", 1),
    "scale adapt count %": (r"adapt's counts are within ([\d.]+)% of the target", 1),
    "scale remesh count %": (r"one remesh call's at most ([\d.]+)% above it", 1),
    "scale adapt cost f2 1M": (r"\(([\d.]+) and [\d.]+ of that at 100k at 1M and 4M for f2", 1),
    "scale adapt cost f2 4M": (r"\([\d.]+ and ([\d.]+) of that at 100k at 1M and 4M for f2", 1),
    "scale adapt cost front 1M": (r"at 1M and 4M for f2, ([\d.]+) and [\d.]+ for the front\)", 1),
    "scale adapt cost front 4M": (r"at 1M and 4M for f2, [\d.]+ and ([\d.]+) for the front\)", 1),
    # benchmarks/parallel.py (MPI)
    "mpi speedup f2": (r"for `-n 1` on f2 \(([\d.]+)×\)", 1),
    "mpi speedup front": (r"for `-n 1` on f2 \([\d.]+×\) and [\d.]+ s against [\d.]+ s on the front \(([\d.]+)×", 1),
    "mpi4 count f2": (r"`-n 4`, oversubscribed, gave ([\d,]+) and", 1),
    "mpi4 count front": (r"`-n 4`, oversubscribed, gave [\d,]+ and ([\d,]+) triangles", 1),
    "mpi4 r f2": (r"%\) at r ([\d.]+) and [\d.]+ \(serial", 1),
    "memory TDS 1M MB": (r"CGAL's TDS ([\d.]+) MB \(", 1),
    "memory 10M triangles": (r"from the same 82k start, ([\d,]+) triangles in", 1),
    "memory 10M peak GB": (r"triangles in [\d.]+ s with a ([\d.]+) GB peak on one thread", 1),
    "mpi4 r front": (r"%\) at r [\d.]+ and ([\d.]+) \(serial", 1),
    # benchmarks/adapt_threads.py
    "adapt threads speedup 4M": (r"`adapt` to 4M took [\d.]+ s on one thread and [\d.]+ s on two: ([\d.]+)×", 1),
}

# Single table cells: (row pattern, column index after the row's label cell).
TABLE_CELLS = {
    "f2 uniform": (r"^\| ours \|", 0),
    "f2 recovered error": (r"^\| ours \|", 1),
    "f2 uniform triangles": (r"^\| \| uniform, ", -1),
}

SCALE_TOOLS = {"CLI": r"anisoadapt remesh \(CLI\)", "call": r"anisoadapt remesh \(call\)",
               "mmg2d": r"mmg2d [\d.]+", "adapt": r"anisoadapt \**adapt\**[^|\n]*"}
SCALE_COLUMNS = ("triangles", "seconds", "peak RSS", "r")
FIG1_COLUMNS = ("uniform", "uniform (paper)", "adapted", "triangles", "r", "optimal (paper)")
PEERS_ROWS = {"adapt": r"anisoadapt `adapt`", "mmg2d one call": r"mmg2d [\d.]+, one call",
              "mmg2d iterated": r"mmg2d [\d.]+, iterated"}
SIZE = {"k": 1_000, "M": 1_000_000}


@lru_cache(maxsize=None)
def readme_text(path: Path = README) -> str:
    return Path(path).read_text()


def number(cell: str) -> float:
    """A table cell or match as a number: bold marks and thousands commas dropped, "(r)"
    parts ignored; "2.1 GB" and "212 MB" in MB."""
    text = cell.replace("*", "").replace(",", "").strip()
    unit = re.search(r"\s*([MG])B$", text)
    if unit:
        return float(text[: unit.start()]) * (1024 if unit.group(1) == "G" else 1)
    return float(text.split()[0])


def target(label: str) -> int:
    """'1M' -> 1000000, '10k' -> 10000, '1000' -> 1000."""
    return int(float(label[:-1]) * SIZE[label[-1]]) if label[-1] in SIZE else int(label)


def _row_cells(row_pattern: str, text: str) -> list[str] | None:
    found = re.search(row_pattern + r"(.*)\|$", text, re.MULTILINE)
    return None if found is None else found.group(found.lastindex).split("|")


def _header_column(header_pattern: str, label: str, text: str) -> int | None:
    cells = _row_cells(header_pattern, text)
    labels = [c.strip() for c in cells] if cells else []
    return labels.index(label) if label in labels else None


def _cell(key: str, row_pattern: str, column: int | None, text: str) -> str:
    cells = _row_cells(row_pattern, text)
    if cells is None or column is None or column >= len(cells):
        raise MissingFigure(f"README.md no longer states {key!r} (table row {row_pattern!r}, column "
                            f"{column}): update the README and the check that reads it together")
    return cells[column]


def _scale_cell(key: str, name: str, size: str, tool: str, column: str, text: str) -> str:
    # The block of one function and target: its first row names them, the next ones start "| |".
    block = re.search(rf"^\| {re.escape(name)}, {size} \|.*\n(?:\| \|.*\n?)*", text, re.MULTILINE)
    row = block and re.search(rf"^\|(?: {re.escape(name)}, {size})? \| {SCALE_TOOLS[tool]} \|(.*)\|$",
                              block.group(0), re.MULTILINE)
    cell = row and row.group(1).split("|")[SCALE_COLUMNS.index(column)]
    if not cell or not cell.strip(" *"):
        raise MissingFigure(f"README.md no longer states {key!r} (scale table, {name}, {size}, {tool})")
    return cell


def figure(key: str, text: str | None = None) -> float:
    """The figure the README publishes under `key` (see the module docstring)."""
    text = readme_text() if text is None else text
    words = key.split()
    if key in PROSE:
        pattern, group = PROSE[key]
        found = re.search(pattern.replace(" ", r"\s+"), text)
        if not found:
            raise MissingFigure(f"README.md no longer states {key!r} (pattern {pattern!r}): "
                                "update the README and the check that reads it together")
        return number(found.group(group))
    if key in TABLE_CELLS:
        row, column = TABLE_CELLS[key]
        if column < 0:  # a header cell: "uniform, 1008 triangles"
            return number(_cell(key, row, 0, text).split("uniform,")[-1])
        return number(_cell(key, row, column, text))
    if words[0] == "exact" and len(words) in (4, 5):  # exact r f1 500, exact |H| r f1 500
        absh = words[1] == "|H|"
        name, n = words[-2], words[-1]
        column = _header_column(r"^\| N \|", n, text)
        cell = _cell(key, rf"^\| {name} \|", column, text)
        found = re.match(r"\s*([\d.]+) \(([\d.]+)\)", cell)
        if not found:
            raise MissingFigure(f"README.md's exact-Hessian cell for {key!r} is not 'r (r |H|)': {cell!r}")
        return float(found.group(2 if absh else 1))
    if words[0] == "fig1":  # fig1 adapted 500
        column = " ".join(words[1:-1])
        return number(_cell(key, rf"^\| {words[-1]} \|", FIG1_COLUMNS.index(column), text))
    if words[0] == "peers":  # peers adapt r f1 1000, peers mmg2d one call error f2 4000
        name, n, column = words[-2], words[-1], words[-3]
        row = PEERS_ROWS[" ".join(words[1:-3])]
        cell = _cell(key, rf"^\| {row} \|", _header_column(r"^\| \|(?= f1, )", f"{name}, {n}", text), text)
        found = re.match(r"\s*" + NUM + r" \(([\d.]+)\)", cell)
        if not found:
            raise MissingFigure(f"README.md's peers cell for {key!r} is not 'error (r)': {cell!r}")
        return float(found.group(2 if column == "r" else 1))
    if words[0] == "scale":  # scale f2 1M adapt r
        return number(_scale_cell(key, words[1], words[2], words[3], " ".join(words[4:]), text))
    raise KeyError(f"no such published figure: {key!r}")


def scale_rows(text: str | None = None) -> list[tuple[str, str, str]]:
    """(function, target label, tool) of every row of the scale table."""
    text = readme_text() if text is None else text
    out, block = [], None
    for line in text.splitlines():
        head = re.match(r"^\| (\w+), (\d+[kM]) \| (.*?) \|", line)
        cont = re.match(r"^\| \| (.*?) \|", line)
        if head:
            block = head.group(1), head.group(2)
        elif not cont:
            block = None
        cell = head.group(3) if head else cont.group(1) if cont and block else None
        if cell is not None and block:
            tool = next((t for t, p in SCALE_TOOLS.items() if re.fullmatch(p, cell)), None)
            if tool:
                out.append((*block, tool))
    if not out:
        raise MissingFigure("README.md has no scale table (rows '| f2, 1M | anisoadapt remesh (CLI) | ...')")
    return out
