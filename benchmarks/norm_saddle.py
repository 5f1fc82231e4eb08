"""Does the sign-aware Lp saddle factor (`anisoadapt.norms.saddle_weight`, 1/2 for L2) help?

Two functions with definite and saddle regions (x^3 + y^2 on [-1, 1]^2, f1 = y cos x + sin y + 1
on [0, 6.5] x [0, 2.5]), exact Hessian: from a 4000-triangle start, six rounds of
`linf_metric(norm=2)` and `remesh`, with sign_aware off and on; prints the measured L2 error
(6-point degree-4 Gauss rule per triangle) of the last three rounds, the count and the
continuous model's prediction (`predicted_error`) for that count. Compare error x N (the L2
error falls as 1/N). Quoted in docs/norms.md.

    PYTHONPATH=python python3 benchmarks/norm_saddle.py [N]
"""

from __future__ import annotations

import sys

import numpy as np

from anisoadapt.generators import rectangle
from anisoadapt.metric import linf_metric, predicted_error
from anisoadapt.options import MetricOptions
from anisoadapt.remesh import remesh

# The 6-point degree-4 Gauss rule on a triangle (barycentric points, weights summing to 1).
A, B = 0.445948490915965, 0.091576213509771
WA, WB = 0.223381589678011, 0.109951743655322
G = np.array([[A, A, 1-2*A], [A, 1-2*A, A], [1-2*A, A, A], [B, B, 1-2*B], [B, 1-2*B, B], [1-2*B, B, B]])
W = np.array([WA] * 3 + [WB] * 3)


def _hessian(hxx, hxy, hyy):
    return np.stack([np.stack([hxx, hxy], -1), np.stack([hxy, hyy], -1)], -2)


cases = {
    "x3+y2": (lambda x, y: x**3 + y**2, lambda x, y: _hessian(6 * x, 0 * x, 2 + 0 * x), (-1, 1, -1, 1)),
    "f1": (lambda x, y: y * np.cos(x) + np.sin(y) + 1,
           lambda x, y: _hessian(-y * np.cos(x), -np.sin(x), -np.sin(y)), (0, 6.5, 0, 2.5)),
}


def l2(mesh, f):
    p, t = mesh.points, mesh.triangles
    X = np.einsum("qk,mkd->mqd", G, p[t])
    fe = f(X[..., 0], X[..., 1]) - np.einsum("qk,mk->mq", G, f(p[t][..., 0], p[t][..., 1]))
    return np.sqrt(np.sum(np.abs(mesh.areas)[:, None] * W * fe**2))


N = int(sys.argv[1]) if len(sys.argv) > 1 else 4000

for name, (f, hf, dom) in cases.items():
    for p in (2.0,):
        for aware in (False, True):
            opts = MetricOptions(norm=p, sign_aware=aware, saddle_start=False)
            mesh = rectangle(*dom, elements=N)
            errs = []
            for it in range(6):
                h = hf(mesh.points[:, 0], mesh.points[:, 1])
                m = linf_metric(mesh, h, N, opts)
                mesh, st = remesh(mesh, m)
                errs.append(l2(mesh, f))
            h = hf(mesh.points[:, 0], mesh.points[:, 1])
            pred = predicted_error(mesh, h, mesh.n_triangles, p, opts)
            print(name, "p", p, "sign_aware", aware, "N", mesh.n_triangles,
                  "L2 last3 %.4e %.4e %.4e" % tuple(errs[-3:]), "pred %.4e" % pred,
                  "L2*N %.3f" % (errs[-1] * mesh.n_triangles), flush=True)
