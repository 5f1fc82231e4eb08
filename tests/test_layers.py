"""The package's modules form layers: top-level imports only, and no import cycle.

Read from the source with `ast` (nothing is imported), over every module of
python/anisoadapt:

* no import inside a function, except of optional heavy dependencies that the rest of
  the package must work without (`OPTIONAL`); a dependency hidden in a function breaks
  at the first call instead of at import, and hides the layering;
* one exception, declared: the package's ``__init__`` exports its names lazily (PEP 562:
  its ``__getattr__`` imports the module of a name at the name's first use, so that
  ``import anisoadapt`` and a process that only remeshes do not pay for sympy and what
  only `adapt` needs). Its tables of names, ``_EXPORTS`` and ``_SUBMODULES``, are read
  here as the package's imports, so they take part in the cycle and layer checks like
  any other import (a module that used ``anisoadapt.adapt`` through the package depends
  on the adapt module); an ``import_module`` call with a computed name is refused
  anywhere else, and ``tests/test_imports.py`` checks that every exported name loads;
* the graph of the top-level imports between anisoadapt modules has no cycle;
* the named layers mesh -> generators -> metric -> remesh -> adapt -> io / plot / cli
  only import downwards.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "anisoadapt"
OPTIONAL = {"pyvista", "matplotlib", "gmsh", "shapely", "mpi4py", "mmgpy"}
#: Each layer may import the ones before it, never one after it.
LAYERS = [["tensor"], ["mesh"], ["generators"], ["metric"], ["remesh"], ["adapt"], ["io", "plot", "cli"]]


def _modules() -> dict[str, ast.Module]:
    out = {}
    for path in sorted(PACKAGE.glob("*.py")):
        name = "anisoadapt" if path.stem == "__init__" else f"anisoadapt.{path.stem}"
        out[name] = ast.parse(path.read_text(), filename=str(path))
    return out


MODULES = _modules()


def _function_imports(tree: ast.Module):
    """(line, imported module) of every import statement, and every importlib.import_module /
    __import__ call, inside a function body ("<computed>" for a name that is not a
    constant)."""
    found = []

    def visit(node, in_function: bool):
        if in_function and isinstance(node, ast.Import):
            found.extend((node.lineno, a.name) for a in node.names)
        elif in_function and isinstance(node, ast.ImportFrom):
            found.append((node.lineno, "." * node.level + (node.module or "")))
        elif in_function and isinstance(node, ast.Call) and node.args:
            func = node.func
            dynamic = (isinstance(func, ast.Attribute) and func.attr == "import_module") or (
                isinstance(func, ast.Name) and func.id in ("__import__", "import_module"))
            if dynamic:
                name = node.args[0]
                found.append((node.lineno, str(name.value) if isinstance(name, ast.Constant) else "<computed>"))
        inner = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, False)
    return found


def _lazy_exports(tree: ast.Module) -> set[str]:
    """The modules of the package's lazily exported names: the keys of its ``_EXPORTS``
    dict and the modules named by its ``_SUBMODULES`` tuple (module-level literals)."""
    tables = {}
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name) and t.id in ("_EXPORTS", "_SUBMODULES"):
                    tables[t.id] = ast.literal_eval(node.value)
    return set(tables.get("_EXPORTS", {})) | {f"anisoadapt.{m}" for m in tables.get("_SUBMODULES", ())}


def _top_level_imports(name: str, tree: ast.Module) -> set[str]:
    """anisoadapt modules imported outside functions (module level, in if/try blocks and
    class bodies too). ``from anisoadapt import x`` is an edge to the module x if there is
    one, else to the package itself. The package's lazy exports (`_lazy_exports`) are
    its imports."""
    package = name if name == "anisoadapt" else "anisoadapt"
    deps = _lazy_exports(tree) if name == "anisoadapt" else set()

    def visit(node):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            return
        if isinstance(node, ast.Import):
            deps.update(a.name for a in node.names if a.name.split(".")[0] == "anisoadapt")
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:  # relative: from the package
                module = package + ("." + module if module else "")
            if module == "anisoadapt":
                for a in node.names:
                    sub = f"anisoadapt.{a.name}"
                    deps.add(sub if sub in MODULES or a.name == "_core" else "anisoadapt")
            elif module.split(".")[0] == "anisoadapt":
                deps.add(module)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    deps.discard(name)
    return {d for d in deps if d in MODULES}  # _core is compiled: it imports nothing back


GRAPH = {name: _top_level_imports(name, tree) for name, tree in MODULES.items()}


#: Where an import inside a function is the design: the package's PEP 562 ``__getattr__``
#: (the names of `_lazy_exports`).
LAZY_LOADER = ("anisoadapt", "<computed>")
#: scipy where the remesh path (Domain.from_mesh of a labelled polygon) may get by without
#: it: imported by the functions that need it (tests/test_imports.py: a remesh of a
#: labelled rectangle imports no scipy, about 1 s and 40 MB of a fresh process).
DEFERRED = {("anisoadapt.domain", "scipy.spatial"), ("anisoadapt.curves", "scipy.spatial"),
            ("anisoadapt.domain_readers", "scipy.sparse"), ("anisoadapt.domain_readers", "scipy.sparse.csgraph"),
            ("anisoadapt.error", "threadpoolctl")}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_import_inside_a_function(name):
    bad = [(line, mod) for line, mod in _function_imports(MODULES[name])
           if mod.split(".")[0] not in OPTIONAL and (name, mod) != LAZY_LOADER and (name, mod) not in DEFERRED]
    assert not bad, f"{name} imports inside functions (line, module): {bad}"


def test_the_lazy_loader_is_the_package_getattr_and_its_tables_are_read():
    tree = MODULES["anisoadapt"]
    loaders = [f.name for f in tree.body if isinstance(f, ast.FunctionDef) and _function_imports(f)]
    assert loaders == ["__getattr__"]
    assert {"anisoadapt.adapt", "anisoadapt.expression", "anisoadapt.remesh", "anisoadapt.plot"} <= GRAPH["anisoadapt"]


def _cycle(graph: dict[str, set[str]]):
    """One cycle of the graph as a list of nodes, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                return stack[stack.index(dep):] + [dep]
            if dep not in state:
                found = visit(dep)
                if found:
                    return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_cycle_finder_finds_cycles():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_function_imports_are_found():
    tree = ast.parse("import os\ndef f():\n    import json\n    from anisoadapt import plot\n"
                     "    return importlib.import_module('anisoadapt.io')\n"
                     "def g():\n    import pyvista\n    return __import__(name)\n")
    assert [m for _, m in _function_imports(tree)] == ["json", "anisoadapt", "anisoadapt.io", "pyvista",
                                                       "<computed>"]


def test_import_graph_has_no_cycle():
    assert _cycle(GRAPH) is None, f"import cycle: {' -> '.join(_cycle(GRAPH))}"


def _reachable(start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for dep in GRAPH.get(todo.pop(), ()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return seen


@pytest.mark.parametrize("low", [m for layer in LAYERS for m in layer])
def test_layers_import_only_downwards(low):
    rank = {m: i for i, layer in enumerate(LAYERS) for m in layer}
    assert f"anisoadapt.{low}" in MODULES
    above = {f"anisoadapt.{m}" for m, r in rank.items() if r > rank[low]}
    up = sorted(_reachable(f"anisoadapt.{low}") & above)
    assert not up, f"anisoadapt.{low} imports (directly or not) the higher layers {up}"


def test_the_package_is_read_whole():
    assert {"anisoadapt", "anisoadapt.mesh", "anisoadapt.adapt", "anisoadapt.cli"} <= set(MODULES)
    assert len(MODULES) == len(list(PACKAGE.glob("*.py")))
