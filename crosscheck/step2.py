"""Step 2 of the cross-check, pyoomph side: the full fluid-beam model (ccfsi.py).

    crosscheck/.venv/bin/python crosscheck/step2.py c1600 --level q1 [--law new|old] [--no-folds]
    crosscheck/.venv/bin/python crosscheck/step2.py c500  --level q1

c1600: upper branch from Re 190 (flat start): P0 and p_mid at 192.21, eigenvalues at 192.21
       and 199 (wall mode, slow mode); the upper limit point bracketed by following the
       branch in Re with step halving (edge_of_branch: a step is rejected when Newton fails
       or the wall jumps to another branch), pseudo-arclength onto the lower branch, the
       lower limit point bracketed the same way going down; then the lower branch: P0 and
       eigenvalues at 212.0, eigenvalues at 216.
c500:  upper branch, eigenvalues at Re 196.
Results (written as they come): crosscheck/results/step2_<case>_<level>[_<law>].json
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


def log(*a):
    print("[step2]", time.strftime("%H:%M:%S"), *a, flush=True)


def eig_record(pb, targets, nev=6, keep=4):
    t = time.perf_counter()
    ev = pb.eigenvalues(targets, nev=nev)
    ev = [e for e in ev if e[0].imag >= -1e-9][:keep + 4]
    out = [[e[0].real, e[0].imag, e[1]] for e in ev]
    log("eigenvalues:", ", ".join(f"{e[0]:+.5f}{e[1]:+.5f}i" for e in out), f"({time.perf_counter() - t:.0f} s)")
    return out


def _y_probe(pb):
    """Wall height at l = 0.75 L (where the wall collapses): tells the branches apart."""
    w = pb.wall()
    return float(np.interp(0.75 * 5.0, w[:, 0], w[:, 2]))


def _try(pb, re, its=12):
    """Newton at Re = re from the current state; True if it converged."""
    pb.Re.value = float(re)
    try:
        pb.solve(max_newton_iterations=its)
        return True
    except Exception:
        return False


def edge_of_branch(pb, direction, step=0.02, tol=1e-4, jump=0.03, max_change=1.0, log=log):
    """Follow the branch of the current steady state in Re (direction +1 or -1) with step
    halving, rejecting a step when Newton fails or the wall height at 0.75 L jumps by more
    than `jump` (Newton left the branch for another one). Returns the last Re with a solution
    on the branch, the first rejected Re and the accepted (Re, y) points (a limit point lies
    in the bracket)."""
    dofs = pb.get_current_dofs()[0].copy()
    re_ok, y_ok = float(pb.Re.value), _y_probe(pb)
    pts = [(re_ok, y_ok)]
    re_bad = None
    re_start = re_ok
    while step > tol:
        if abs(re_ok - re_start) > max_change:
            log(f"  no limit point within {max_change} of Re {re_start}")
            break
        re_try = re_ok + direction * step
        if re_bad is not None and direction * (re_try - re_bad) >= 0:
            step /= 2
            continue
        good = _try(pb, re_try)
        y = _y_probe(pb) if good else None
        if good and abs(y - y_ok) < jump:
            re_ok, y_ok = re_try, y
            dofs = pb.get_current_dofs()[0].copy()
            pts.append((re_ok, y_ok))
            log(f"  on branch at Re {re_ok:.5f}, y(0.75L) {y_ok:.5f}")
        else:
            re_bad = re_try
            log(f"  rejected Re {re_try:.5f} ({'Newton failed' if not good else f'jump to y {y:.4f}'})")
            pb.set_current_dofs(dofs)
            pb.Re.value = re_ok
            step /= 2
    pb.set_current_dofs(dofs)
    pb.Re.value = re_ok
    _try(pb, re_ok, its=30)
    return re_ok, re_bad, pts


def limit_points(pb, res, save, t0):
    """From the upper-branch state at Re 202.2: bracket the upper limit point; back at 202.2,
    pyoomph's pseudo-arclength steps (ds 0.02 - 0.08) in Re, which jump from near the upper
    limit point onto the lower branch (seen on q1; Newton from the limit-point state at
    Re 203 diverges, the Jacobian being singular there); then bracket the lower limit point
    going down the lower branch, and end there."""
    dofs202 = pb.get_current_dofs()[0].copy()
    ok, bad, pts = edge_of_branch(pb, +1)
    res["fold_upper_bracket"] = [ok, bad]
    res["fold_upper_points"] = pts
    log("upper limit point in", [ok, bad])
    res["timing_s"]["fold_upper"] = time.perf_counter() - t0
    save()
    pb.set_current_dofs(dofs202)
    pb.Re.value = 202.2
    pb.solve(max_newton_iterations=30)
    ds = 0.02
    for k in range(60):
        ds = pb.arclength_continuation("Re", ds, max_ds=0.08)
        y = _y_probe(pb)
        log(f"  arclength: Re {pb.Re.value:.5f}, y(0.75L) {y:.5f}")
        if y < 0.93:
            break
    else:
        raise RuntimeError("arclength did not reach the lower branch")
    re_low, dofs_low = float(pb.Re.value), pb.get_current_dofs()[0].copy()
    ok, bad, pts = edge_of_branch(pb, -1)
    res["fold_lower_bracket"] = [ok, bad]
    res["fold_lower_points"] = pts
    log("lower limit point in", [ok, bad])
    res["timing_s"]["fold_lower"] = time.perf_counter() - t0
    save()
    # leave at the lower-branch state where the arclength landed (the Jacobian is singular
    # at the limit point, and Newton from there to Re 203 diverges)
    pb.set_current_dofs(dofs_low)
    pb.Re.value = re_low
    pb.solve(max_newton_iterations=30)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("case", choices=["c1600", "c500"])
    ap.add_argument("--level", default="q1")
    ap.add_argument("--law", default="new", choices=["new", "old"])
    ap.add_argument("--no-folds", action="store_true", help="stop after Re 199 (no limit points, no lower branch)")
    ap.add_argument("--result", default=None, help="result file (default crosscheck/results/<tag>.json; not --out: pyoomph reads sys.argv and takes --out for its --outdir)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    tag = f"step2_{a.case}_{a.level}" + ("" if a.law == "new" else "_old")
    out = a.result or os.path.join(HERE, "results", tag + ".json")
    res = {"case": a.case, "level": a.level, "law": a.law, "code": "pyoomph (ccfsi)", "timing_s": {}}

    def save():
        res["timing_s"]["total"] = time.perf_counter() - t0
        write_json(out, res)

    cl = 1600.0 if a.case == "c1600" else 500.0
    pb = FSIChannel(a.level, re=190.0, c_lambda=cl, law=a.law)
    pb.set_output_directory(os.path.join("/tmp", f"cc_{tag}_{os.getpid()}"))
    with pb:
        pb.steady_from_flat(log=log)
        res["ndof"] = int(pb.ndof())
        if a.case == "c500":
            for r in (193.0, 196.0):
                pb.Re.value = r
                pb.solve(max_newton_iterations=30)
            res["upper_196"] = dict(pb.observables(), eigenvalues=eig_record(pb, [1.16j, 0.15j, 0.6j]))
            res["timing_s"]["to_196"] = time.perf_counter() - t0
            save()
            log("done", res["timing_s"])
            return
        pb.Re.value = 192.21
        pb.solve(max_newton_iterations=30)
        res["upper_192.21"] = dict(pb.observables(), eigenvalues=eig_record(pb, [1.5j, 0.14j]))
        res["timing_s"]["to_192.21"] = time.perf_counter() - t0
        save()
        for r in (195.0, 197.0, 199.0):
            pb.Re.value = r
            pb.solve(max_newton_iterations=30)
        res["upper_199"] = dict(pb.observables(), eigenvalues=eig_record(pb, [1.16j, 0.1j]))
        res["timing_s"]["to_199"] = time.perf_counter() - t0
        save()
        if a.no_folds:
            return
        for r in (200.5, 201.5, 202.0, 202.2):
            pb.Re.value = r
            pb.solve(max_newton_iterations=30)
            log(f"Re {r}: y(0.75L) {_y_probe(pb):.5f}", pb.observables())
        limit_points(pb, res, save, t0)
        for r in (203.0, 205.0, 207.0, 209.0, 211.0, 212.0):
            pb.Re.value = r
            pb.solve(max_newton_iterations=30)
        res["lower_212"] = dict(pb.observables(), eigenvalues=eig_record(pb, [1.6j, 0.1j]))
        for r in (214.0, 216.0):
            pb.Re.value = r
            pb.solve(max_newton_iterations=30)
        res["lower_216"] = dict(pb.observables(), eigenvalues=eig_record(pb, [1.68j, 0.1j]))
        res["timing_s"]["to_216"] = time.perf_counter() - t0
        save()
        log("done", res["timing_s"])


if __name__ == "__main__":
    main()
