"""Convergence study of the two limit points of c_lambda = 1600 (new law, p_e = 1.95):
a systematic refinement family (every mesh count of the coarse level times r, same
grading), the folds located on each, and Richardson extrapolation from the last three.

    .venv/bin/python benchmarks/fold_convergence.py 1 2 3 4      # values of r
"""
import json
import sys
import time

import numpy as np

from bifurc.accuracy import richardson
from bifurc.branches import trace_branch
from bifurc import Channel
from bifurc.params import make_parameters


def folds_on(level, scale, re_start=201.0, re_stop=202.8, re_guess=200.0):
    ch = Channel(level, scale=scale)
    par = make_parameters(re=re_start, c_lambda=1600.0)
    t = time.perf_counter()
    b = trace_branch(ch, par, re_start, re_stop, ds=0.3)
    folds = sorted((sp.param for sp in b.folds), reverse=True)
    return {"level": ch.level, "triangles": ch.cmesh.n_triangles, "beam_elements": ch.cmesh.n_beam_elements,
            "dofs": int(ch.model.n), "folds": folds, "seconds": time.perf_counter() - t,
            "y_min": [sp.observables["y_min"] for sp in sorted(b.folds, key=lambda s: -s.param)]}


if __name__ == "__main__":
    scales = [float(s) for s in sys.argv[1:]] or [1.0, 2.0, 3.0]
    rows = []
    for s in scales:
        row = folds_on("coarse", s)
        rows.append(row)
        print(json.dumps(row), flush=True)
    h = np.array([1.0 / s for s in scales])
    for k, name in enumerate(("upper fold", "lower fold")):
        v = [r["folds"][k] for r in rows]
        if len(v) >= 3:
            p, lim = richardson(h[-3:], v[-3:])
            print(f"{name}: {v}  observed order {p:.2f}  extrapolated {lim:.4f}")
