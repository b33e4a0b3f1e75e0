"""The "inflated" state of step 2 (crosscheck/README.md, "Noticed on the way"): is it a
steady state of the model, or an artefact of the pyoomph run that found it?

    crosscheck/.venv/bin/python crosscheck/inflated.py [--level q1] [--with-eigen]

Follows step 2's path on the upper branch at c_lambda 1600 (flat start at Re 190, then
Re 192.21, 195, 197, 199, 200.5, 201.5, 202, 202.2 by Newton, or --path R1,R2,...), with or without the eigen
solves that step 2 makes at 192.21 and 199, and records y(0.75 L) and the observables after
each solve.  At the end, at Re 202.2, it re-solves with the time steppers made steady
explicitly (pyoomph's make_steady, as the eigen pencil does) and reports how far Newton
moves the state: a steady state of the model does not move.
Results: crosscheck/results/inflated_<level>[_eigen][_jump<path>].json (or --result FILE)
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from ccfsi import FSIChannel  # noqa: E402
from ccchannel import write_json  # noqa: E402
from step2 import _y_probe, eig_record, log  # noqa: E402


PATH = [192.21, 195.0, 197.0, 199.0, 200.5, 201.5, 202.0, 202.2]


def steady_steppers(pb):
    """Make every time stepper steady; returns the list of those changed (to undo)."""
    changed = []
    for i in range(pb.ntime_stepper()):
        ts = pb.time_stepper_pt(i)
        if not ts.is_steady():
            ts.make_steady()
            changed.append(ts)
    return changed


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--level", default="q1")
    ap.add_argument("--with-eigen", action="store_true")
    ap.add_argument("--result", default=None, help="result file (default crosscheck/results/<tag>.json)")
    ap.add_argument("--path", default=",".join(map(str, PATH)), help="Re values after the start at 190")
    a = ap.parse_args(argv)
    path = [float(r) for r in a.path.split(",")]
    tag = f"inflated_{a.level}" + ("_eigen" if a.with_eigen else "") + ("" if path == PATH else "_jump" + "_".join(f"{r:g}" for r in path))
    out = a.result or os.path.join(HERE, "results", tag + ".json")
    res = {"level": a.level, "with_eigen": a.with_eigen, "path": []}
    t0 = time.perf_counter()
    pb = FSIChannel(a.level, re=190.0, c_lambda=1600.0)
    pb.set_output_directory(os.path.join("/tmp", f"cc_{tag}_{os.getpid()}"))
    with pb:
        pb.steady_from_flat(log=log)
        steppers = [pb.time_stepper_pt(i).is_steady() for i in range(pb.ntime_stepper())]
        res["steppers_steady_after_start"] = steppers
        for r in path:
            pb.Re.value = r
            pb.solve(max_newton_iterations=30)
            row = dict(pb.observables(), y_075=_y_probe(pb))
            if a.with_eigen and r in (192.21, 199.0):
                row["eigenvalues"] = eig_record(pb, [1.5j if r < 195 else 1.16j, 0.1j])
            res["path"].append(row)
            log(f"Re {r}: y(0.75L) {row['y_075']:.5f} y_max {row['y_max']:.5f}")
            write_json(out, res)
        before = pb.get_current_dofs()[0].copy()
        changed = steady_steppers(pb)
        res["steppers_made_steady_at_end"] = len(changed)
        pb.solve(max_newton_iterations=30)
        after = pb.get_current_dofs()[0].copy()
        res["steady_resolve"] = dict(pb.observables(), y_075=_y_probe(pb),
                                     max_change=float(np.max(np.abs(after - before))))
        log("re-solved with steady time steppers:", res["steady_resolve"])
        for ts in changed:
            ts.undo_make_steady()
        res["seconds"] = time.perf_counter() - t0
        write_json(out, res)


if __name__ == "__main__":
    main()
