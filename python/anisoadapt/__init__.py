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

The modules form layers without cycles (mesh -> generators -> metric -> remesh -> adapt
-> io / plot / cli, `tensor` at the bottom) and import each other at the top only
(``tests/test_layers.py``). The optional picture dependencies, pyvista and matplotlib,
are imported by the `plot` functions that need them, so ``import anisoadapt`` (which
imports the `plot` module) works without them.

The functions `adapt` and `remesh` share their names with the modules that define them;
``anisoadapt.adapt`` is the function (``from anisoadapt.adapt import ...`` still reaches
the module).
"""

from __future__ import annotations

from anisoadapt import options, plot
from anisoadapt._core import MeshTopologyError
from anisoadapt.adapt import AdaptResult, Iteration, adapt
from anisoadapt.error import interpolation_error
from anisoadapt.error_norms import error_norm
from anisoadapt.expression import Expression
from anisoadapt.io import read_mesh, read_metric, write_mesh, write_metric
from anisoadapt.generators import grid, rectangle
from anisoadapt.mesh import Mesh
from anisoadapt.metric import linf_metric
from anisoadapt.nodal import NodalFunction
from anisoadapt.options import MetricOptions, PolishOptions, RemeshOptions
from anisoadapt.remesh import Interrupted, remesh


__all__ = [
    "AdaptResult", "Expression", "Interrupted", "Iteration", "Mesh", "MeshTopologyError",
    "MetricOptions", "NodalFunction", "PolishOptions", "RemeshOptions", "adapt", "error_norm", "grid",
    "interpolation_error", "linf_metric", "options", "plot", "read_mesh", "read_metric",
    "rectangle", "remesh", "write_mesh", "write_metric",
]
