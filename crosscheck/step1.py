"""Step 1 of the cross-check, pyoomph side: Navier-Stokes alone on a frozen shape.

    crosscheck/.venv/bin/python crosscheck/step1.py rigid  --level q1
    crosscheck/.venv/bin/python crosscheck/step1.py frozen --level q1 [--shape crosscheck/data/frozen_cl100_re490.npz]

rigid:  flat rigid channel, Re 100, parallel outlet: inlet pressure (Poiseuille: 4.8).
frozen: the exported c_lambda = 100 lower-branch wall at Re 490 as a rigid wall: steady
        p_mid, p_upstream and the eigenvalues near i omega, omega 2.4 - 3.7.
Results: crosscheck/results/step1_<case>_<level>.json
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from ccchannel import ChannelFlow, WallShape, eigs_near_targets, write_json  # noqa: E402

TARGETS = [2.4j, 2.8j, 3.2j, 3.6j, 4.0j]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("case", choices=["rigid", "frozen"])
    ap.add_argument("--level", default="q1")
    ap.add_argument("--reynolds", type=float, default=None, help="(not --re: pyoomph reads sys.argv and would take it for --recompile_on_continue)")
    ap.add_argument("--shape", default=os.path.join(HERE, "data", "frozen_cl100_re490.npz"))
    ap.add_argument("--nev", type=int, default=8)
    ap.add_argument("--no-eigen", action="store_true")
    ap.add_argument("--result", default=None, help="result file (not --out: pyoomph reads sys.argv and takes --out for its --outdir)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = {"case": a.case, "level": a.level, "code": "pyoomph"}
    outdir = os.path.join("/tmp", f"cc_step1_{a.case}_{a.level}_{os.getpid()}")
    if a.case == "rigid":
        re = a.reynolds or 100.0
        pb = ChannelFlow(a.level, re=re)
        pb.set_output_directory(outdir)
        with pb:
            pb.steady_at(re)
            obs = pb.observables()
            res.update(re=re, ndof=pb.n_dofs(), **obs, P_expected=12 * 40 / re)
    else:
        re = a.reynolds or 490.0
        shape = WallShape.from_npz(a.shape)
        d = np.load(a.shape)
        pb = ChannelFlow(a.level, re=1.0, shape=shape)
        pb.set_output_directory(outdir)
        with pb:
            steps = [1.0, 10.0, 30.0, 60.0] + list(np.arange(100.0, re, 50.0)) + [re]
            pb.steady_at(re, re_steps=steps)
            obs = pb.observables()
            t1 = time.perf_counter()
            res.update(re=re, ndof=pb.n_dofs(), shape_file=os.path.basename(a.shape),
                       shape_y_min=float(d["y_min"]), steady_s=t1 - t0, **obs)
            if not a.no_eigen:
                A, M = pb.pencil()
                ev = eigs_near_targets(A, M, TARGETS, nev=a.nev)
                ev = [e for e in ev if e[0].imag >= -1e-9]
                res["eigenvalues"] = [[e[0].real, e[0].imag, e[1]] for e in ev]
                res["eigen_s"] = time.perf_counter() - t1
    res["total_s"] = time.perf_counter() - t0
    out = a.result or os.path.join(HERE, "results", f"step1_{a.case}_{a.level}.json")
    write_json(out, res)
    print({k: v for k, v in res.items() if k != "eigenvalues"})
    for e in res.get("eigenvalues", []):
        print(f"  mu = {e[0]:+.5f} {e[1]:+.5f}i   res {e[2]:.1e}")


if __name__ == "__main__":
    main()
