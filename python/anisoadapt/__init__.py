"""anisoadapt: anisotropic metric-based mesh adaptation for L-infinity optimal P1 interpolation.

The main API, importable from here::

    from anisoadapt import adapt, Expression
    res = adapt(Expression("y*cos(x) + sin(y) + 1"), domain=(0, 6.5, 0, 2.5), elements=1000)

- `adapt`, `AdaptResult`, `Iteration`, `MetricOptions` (anisoadapt.adapt)
- `Mesh`, `rectangle`, `grid` (anisoadapt.mesh)
- `remesh`, `Interrupted` (anisoadapt.remesh); `RemeshOptions`, `PolishOptions`
  (anisoadapt.options, also reachable as the module `options`)
- `linf_metric` (anisoadapt.metric), `interpolation_error` (anisoadapt.error)
- `Expression` (anisoadapt.expression), `NodalFunction` (anisoadapt.nodal)
- `read_mesh`, `write_mesh`, `read_metric`, `write_metric` (anisoadapt.io)
- `MeshTopologyError` (the C++ core's invariant error)

``import anisoadapt`` loads numpy, sympy (for `Expression`) and the C++ core: scipy
(Hessian recovery, polishing), meshio (files) and pyvista/matplotlib (`plot`) are
imported when first used; the `plot` module loads on first access.

The functions `adapt` and `remesh` share their names with the modules that define them;
``anisoadapt.adapt`` is the function (``from anisoadapt.adapt import ...`` still reaches
the module).
"""

from __future__ import annotations

import importlib

from anisoadapt import options
from anisoadapt._core import MeshTopologyError
from anisoadapt.adapt import AdaptResult, Iteration, adapt
from anisoadapt.error import interpolation_error
from anisoadapt.expression import Expression
from anisoadapt.io import read_mesh, read_metric, write_mesh, write_metric
from anisoadapt.mesh import Mesh, grid, rectangle
from anisoadapt.metric import linf_metric
from anisoadapt.nodal import NodalFunction
from anisoadapt.options import MetricOptions, PolishOptions, RemeshOptions
from anisoadapt.remesh import Interrupted, remesh


__all__ = [
    "AdaptResult", "Expression", "Interrupted", "Iteration", "Mesh", "MeshTopologyError",
    "MetricOptions", "NodalFunction", "PolishOptions", "RemeshOptions", "adapt", "grid",
    "interpolation_error", "linf_metric", "options", "plot", "read_mesh", "read_metric",
    "rectangle", "remesh", "write_mesh", "write_metric",
]


def __getattr__(name: str):
    if name == "plot":  # pyvista and matplotlib are imported by its functions, not by it
        return importlib.import_module("anisoadapt.plot")
    raise AttributeError(f"module 'anisoadapt' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
