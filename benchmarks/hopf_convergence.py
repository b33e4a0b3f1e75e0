"""The Hopf points of the c_lambda = 100 lower branch on every mesh level.

Coarse: the whole branch Re 150 -> 500 with stability (every crossing of the imaginary axis
located).  Medium and fine: a short lower-branch trace with stability around each coarse
Hopf point (Re_H - 6 ... Re_H + 6), which locates the same crossings there.  Prints one
table row per Hopf point and level (Re, omega, period, |Re mu|, which way stability
changes) and writes benchmarks/hopf_convergence.json.

    .venv/bin/python benchmarks/hopf_convergence.py [coarse medium fine]
"""
import json
import sys
import time

from bifurc.branches import branch_summary, trace_branch
from bifurc.channel import Channel
from bifurc.params import make_parameters

STABILITY = {"nev": 6, "band": (3.0, 4), "backend": "slepc"}
C_LAMBDA = 100.0


def hopf_rows(branch, level, seconds):
    rows = []
    for sp in branch_summary(branch)["special_points"]:
        if sp["kind"] == "hopf":
            rows.append({"level": level, "re": sp["re"], "omega": sp["omega"], "period": sp["period"],
                         "mu_real": sp["mu_real"], "stability": sp["stability"],
                         "branch": sp["branch"], "y_min": sp["y_min"], "seconds": seconds})
    return rows


def trace(level, re_start, re_stop, ds=0.5):
    ch = Channel(level)
    t = time.perf_counter()
    par = make_parameters(re=re_start, c_lambda=C_LAMBDA)
    b = trace_branch(ch, par, re_start, re_stop, ds=ds, stability=STABILITY,
                     log=lambda m: print(m, file=sys.stderr, flush=True))
    return b, time.perf_counter() - t, ch


if __name__ == "__main__":
    levels = sys.argv[1:] or ["coarse", "medium", "fine"]
    b, sec, ch = trace("coarse", 150.0, 500.0)
    rows = hopf_rows(b, "coarse", sec)
    print(f"coarse ({ch.model.n} dofs): {len(b)} points, {sec:.0f} s", flush=True)
    for r in rows:
        print(json.dumps(r), flush=True)
    coarse_hopf = [r["re"] for r in rows if r["branch"] == "lower"]
    for level in levels:
        if level == "coarse":
            continue
        for re_h in coarse_hopf:
            b, sec, ch = trace(level, re_h - 6.0, re_h + 6.0, ds=1.0)
            new = [r for r in hopf_rows(b, level, sec) if abs(r["re"] - re_h) < 6.0]
            rows += new
            print(f"{level} ({ch.model.n} dofs) near {re_h:.3f}: {sec:.0f} s", flush=True)
            for r in new:
                print(json.dumps(r), flush=True)
    with open("benchmarks/hopf_convergence.json", "w") as f:
        json.dump(rows, f, indent=1)
    print(f"{'level':>7} {'Re':>12} {'omega':>10} {'period':>9} {'|Re mu|':>9}  stability")
    for r in sorted(rows, key=lambda r: (round(r["re"] / 10), r["level"])):
        print(f"{r['level']:>7} {r['re']:12.5f} {r['omega']:10.6f} {r['period']:9.4f} "
              f"{abs(r['mu_real']):9.1e}  {r['stability']}")
