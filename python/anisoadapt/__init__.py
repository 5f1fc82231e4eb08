"""anisoadapt: anisotropic metric-based mesh adaptation for L-infinity optimal P1 interpolation.

The main API, importable from here::

    from anisoadapt import adapt, Expression
    res = adapt(Expression("y*cos(x) + sin(y) + 1"), domain=(0, 6.5, 0, 2.5), elements=1000)

- `adapt`, `AdaptResult`, `Iteration`, `MetricOptions` (anisoadapt.adapt)
- `Mesh` (anisoadapt.mesh), `rectangle`, `grid` (anisoadapt.generators)
- `remesh`, `Interrupted` (anisoadapt.remesh); `RemeshOptions`, `PolishOptions`
  (anisoadapt.options, also reachable as the module `options`)
- `linf_metric` (anisoadapt.metric), `interpolation_error` (anisoadapt.error: the error in the
  L-infinity, Lp or H1 norm, ``norm=``), `error_norm` (anisoadapt.error_norms)
- `Expression` (anisoadapt.expression), `NodalFunction` (anisoadapt.nodal)
- `read_mesh`, `write_mesh`, `read_metric`, `write_metric` (anisoadapt.io)
- `MeshTopologyError` (the C++ core's invariant error)
- the modules `options`, `parallel` (remesh on the ranks of an MPI communicator) and `plot`

These names are loaded lazily (PEP 562, the SPEC-1 pattern of numpy and scipy): ``import
anisoadapt`` imports no submodule, and the first use of a name (``anisoadapt.adapt``, ``from
anisoadapt import remesh``) imports the module that defines it (`_EXPORTS`), with that
module's own dependencies. So a process pays only for what it uses: one that remeshes
(`remesh`, `read_mesh`, `Mesh`, ``anisoadapt remesh``) never imports sympy, which only
`Expression` needs, nor what only `adapt` needs. `__all__` and ``dir(anisoadapt)`` list
every name.

The modules form layers without cycles (mesh -> generators -> metric -> remesh -> adapt
-> io / plot / cli, `tensor` at the bottom) and import each other at the top only
(``tests/test_layers.py``, which counts `_EXPORTS` as imports of this package). The
optional picture dependencies, pyvista and matplotlib, are imported by the `plot` functions
that need them, so the `plot` module imports without them.

The functions `adapt` and `remesh` share their names with the modules that define them;
``anisoadapt.adapt`` is the function, whatever was imported first (``from anisoadapt.adapt
import ...`` and ``importlib.import_module("anisoadapt.adapt")`` still reach the module).
"""

from __future__ import annotations

import importlib
import sys
import types

#: The exported names, by the module that defines them.
_EXPORTS = {
    "anisoadapt._core": ("MeshTopologyError",),
    "anisoadapt.adapt": ("AdaptResult", "Iteration", "adapt"),
    "anisoadapt.error": ("interpolation_error",),
    "anisoadapt.error_norms": ("error_norm",),
    "anisoadapt.expression": ("Expression",),
    "anisoadapt.generators": ("grid", "rectangle"),
    "anisoadapt.io": ("read_mesh", "read_metric", "write_mesh", "write_metric"),
    "anisoadapt.mesh": ("Mesh",),
    "anisoadapt.metric": ("linf_metric",),
    "anisoadapt.nodal": ("NodalFunction",),
    "anisoadapt.options": ("MetricOptions", "PolishOptions", "RemeshOptions"),
    "anisoadapt.remesh": ("Interrupted", "remesh"),
}
#: The exported modules.
_SUBMODULES = ("options", "parallel", "plot")
#: Functions named as the module that defines them (see the module's doc).
_SHADOWING = ("adapt", "remesh")
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [
    "AdaptResult", "Expression", "Interrupted", "Iteration", "Mesh", "MeshTopologyError",
    "MetricOptions", "NodalFunction", "PolishOptions", "RemeshOptions", "adapt", "error_norm", "grid",
    "interpolation_error", "linf_metric", "options", "parallel", "plot", "read_mesh", "read_metric",
    "rectangle", "remesh", "write_mesh", "write_metric",
]


def __getattr__(name: str):
    """An exported name, imported at its first use (PEP 562; later uses find it bound)."""
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")  # binds it as the package's attribute
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """The package's module type. Importing a submodule binds it as an attribute of the
    package (the import system's ``setattr(package, "adapt", module)``, after the module
    ran): for `_SHADOWING`, the function of that name is bound instead."""

    def __setattr__(self, name, value):
        if name in _SHADOWING and isinstance(value, types.ModuleType) and value.__name__ == f"{__name__}.{name}":
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
