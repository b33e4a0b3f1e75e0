"""Step 3 of the cross-check, pyoomph side: the published procedure (MODEL.md, "Stability and
oscillations"): the steady state of the upper branch at Re 199 with c_lambda raised by 1 %,
then BDF2 time stepping (pyoomph's default scheme) at dt = 0.01 with the nominal c_lambda.

    crosscheck/.venv/bin/python crosscheck/step3.py --level q1 --t-end 60

Records t, p_mid and y_b(L/2) every step (crosscheck/results/step3_<level>_t<t_end>.npz) and fits
p_mid(t) and y_mid(t) = c + sum_k exp(g_k t) (a_k cos w_k t + b_k sin w_k t) for t > FIT_FROM
with three modes started at the wall mode and the slow mode of step 2 and at -0.1 + 3.1i (a
damped omega ~ 3.1 mode that the first fits of the record showed; the wall mode's fitted rate
moves by 0.03 without it), reporting the fitted growth rates.  A record that is still being
written (or was cut short) is fitted by

    crosscheck/.venv/bin/python crosscheck/step3.py --level q1 --t-end 60 --fit-only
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
from ccchannel import write_json, GEOM  # noqa: E402


def log(*a):
    print("[step3]", time.strftime("%H:%M:%S"), *a, flush=True)


def fit_modes(t, p, guesses):
    """Least-squares fit of a constant plus damped oscillations (guesses: list of g + i w)."""
    from scipy.optimize import least_squares
    k = len(guesses)

    def model(x):
        out = np.full_like(t, x[0])
        for j in range(k):
            g, w, a, b = x[1 + 4 * j:5 + 4 * j]
            out += np.exp(g * t) * (a * np.cos(w * t) + b * np.sin(w * t))
        return out
    x0 = [p[-1]]
    amp = np.std(p)
    for mu in guesses:
        x0 += [mu.real, mu.imag, amp, amp]
    r = least_squares(lambda x: model(x) - p, x0)
    modes = [complex(r.x[1 + 4 * j], r.x[2 + 4 * j]) for j in range(k)]
    return modes, float(np.sqrt(np.mean(r.fun ** 2))), r.x


FIT_FROM = (5.0, 10.0)         # fit windows t > FIT_FROM: the start-up transient (modes with
                               # Re mu < -0.4) left out; the second window shows how much the
                               # fitted rates depend on where the fit starts
GUESSES = [complex(-0.1, 1.16), complex(-0.05, 0.1), complex(-0.1, 3.1)]


def fit_record(T, P, Y):
    """Fitted modes of p_mid and y_mid over t > each FIT_FROM, with the wall-mode periods covered."""
    out = {}
    for t0 in FIT_FROM:
        skip = T > t0
        row = {"fit_to": float(T[-1]), "wall_periods": float((T[-1] - t0) * GUESSES[0].imag / (2 * np.pi))}
        for name, x in (("p_mid", P), ("y_mid", Y)):
            modes, rms, _ = fit_modes(T[skip], x[skip], GUESSES)
            row[name] = {"modes": [[m_.real, m_.imag] for m_ in modes], "rms": rms,
                         "std": float(np.std(x[skip]))}
        out[f"fit_from_{t0:g}"] = row
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--level", default="q1")
    ap.add_argument("--reynolds", type=float, default=199.0, help="(not --re: see step1.py)")
    ap.add_argument("--c-lambda", type=float, default=1600.0)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--fit-only", action="store_true", help="fit the record written so far, no run")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    tag = f"step3_{a.level}_t{a.t_end:g}"
    if a.fit_only:
        d = np.load(os.path.join(HERE, "results", tag + ".npz"))
        res = {"level": a.level, "re": a.reynolds, "c_lambda": a.c_lambda, "dt": a.dt,
               "steps": int(len(d["t"])), **fit_record(d["t"], d["p_mid"], d["y_mid"])}
        write_json(os.path.join(HERE, "results", tag + "_fit.json"), res)
        log("fit", res)
        return
    pb = FSIChannel(a.level, re=190.0, c_lambda=1.01 * a.c_lambda)
    pb.set_output_directory(os.path.join("/tmp", f"cc_{tag}_{os.getpid()}"))
    rec = {"t": [], "p_mid": [], "y_mid": []}
    out = os.path.join(HERE, "results", tag)
    with pb:
        pb.steady_from_flat(log=log)
        for r in (192.21, 195.0, 197.0, a.reynolds):
            pb.Re.value = r
            pb.solve(max_newton_iterations=30)
        o0 = pb.observables()
        log("perturbed steady state (c_lambda +1 %):", o0)
        # the beam midpoint is a node of the grid: find it once (it is also a pressure vertex)
        m = pb.get_mesh("fluid")
        ip = m.get_nodal_field_indices()["pressure"]
        node = min(m.nodes(), key=lambda nd: np.hypot(nd.x(0) - o0["x_mid"], nd.x(1) - o0["y_mid"]))
        pb.c_lambda.value = a.c_lambda
        nsteps = int(round(a.t_end / a.dt))
        t = 0.0
        ts = time.perf_counter()
        for k in range(nsteps):
            t = (k + 1) * a.dt
            pb.run(t, timestep=a.dt, outstep=False, do_not_set_IC=True)
            rec["t"].append(t)
            rec["p_mid"].append(node.value(ip))
            rec["y_mid"].append(node.x(1))
            if k % 100 == 99:
                log(f"t = {t:.2f}: p_mid {rec['p_mid'][-1]:.6f} y_mid {rec['y_mid'][-1]:.6f} "
                    f"({(time.perf_counter() - ts) / (k + 1):.2f} s/step)")
                np.savez(out + ".npz", **{k_: np.array(v) for k_, v in rec.items()})
    T, P = np.array(rec["t"]), np.array(rec["p_mid"])
    np.savez(out + ".npz", **{k_: np.array(v) for k_, v in rec.items()})
    res = {"level": a.level, "re": a.reynolds, "c_lambda": a.c_lambda, "dt": a.dt, "t_end": float(T[-1]),
           "steps": len(T), "seconds": time.perf_counter() - t0, "perturbed_state": o0}
    try:
        res.update(fit_record(T, P, np.array(rec["y_mid"])))
    except Exception as exc:                # a fit failure must not lose the record
        res["fit_error"] = str(exc)
    write_json(out + ".json", res)
    log("done", res)


if __name__ == "__main__":
    main()
