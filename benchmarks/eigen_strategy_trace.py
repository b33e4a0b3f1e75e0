"""Does a cheaper band solve change any stability result along a branch? (issue 24, item 4)

Traces one branch with stability twice, once per eigen strategy (bifurc.stability.STRATEGIES),
and compares point by point: the unstable count at every point, and every located Hopf point
(Re and omega; acceptance: identical counts, Hopf points to 1e-8), with the wall time and the
factorisations of each trace.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eigen_strategy_trace.py LEVEL C_LAMBDA RE0 RE1 \
        [--band 4,5] [--ds 2.5] [--strategies targets_wide,block_strip] [--json out.json]
        [--against earlier.json]
"""
import argparse
import json
import os
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bifurc.branches import trace_branch  # noqa: E402
from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from solvers import linear  # noqa: E402


def trace(level, c_lambda, re0, re1, band, ds, strategy):
    ch = Channel(level)
    par = make_parameters(re=re0, c_lambda=c_lambda)
    f0, t0 = linear.FACTOR_STATS["factorizations"], time.perf_counter()
    b = trace_branch(ch, par, re0, re1, ds=ds, store_states="special",
                     stability={"nev": 6, "band": band, "backend": "slepc", "strategy": strategy})
    hopf = [{"re": sp.param, "omega": sp.data.get("omega")} for sp in b.special_points if sp.kind == "hopf"]
    return {"strategy": strategy, "level": level, "dofs": int(ch.model.n), "points": len(b),
            "re": [float(x) for x in b.params],
            "unstable": [int(x) for x in b.observables["unstable_count"]], "hopf": hopf,
            "not_located": sum(1 for sp in b.special_points if sp.name == "crossing_not_located"),
            "not_located_events": [{k: sp.data.get(k) for k in ("bracket", "mu_a", "mu_b", "reason")}
                                   for sp in b.special_points if sp.name == "crossing_not_located"],
            "seconds": time.perf_counter() - t0,
            "factorizations": linear.FACTOR_STATS["factorizations"] - f0}


def compare(a, b):
    same_points = len(a["re"]) == len(b["re"]) and max(
        (abs(x - y) for x, y in zip(a["re"], b["re"])), default=0.0) < 1e-8
    out = {"same_points": same_points, "same_counts": a["unstable"] == b["unstable"],
           "hopf_pairs": len(a["hopf"]) == len(b["hopf"])}
    if out["hopf_pairs"]:
        out["max_d_re"] = max((abs(x["re"] - y["re"]) for x, y in zip(a["hopf"], b["hopf"])), default=0.0)
        out["max_d_omega"] = max((abs(x["omega"] - y["omega"]) for x, y in zip(a["hopf"], b["hopf"])), default=0.0)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("level"), ap.add_argument("c_lambda", type=float)
    ap.add_argument("re0", type=float), ap.add_argument("re1", type=float)
    ap.add_argument("--band", default="3,4"), ap.add_argument("--ds", type=float, default=0.5)
    ap.add_argument("--strategies", default="targets_wide,block_strip")
    ap.add_argument("--json")
    ap.add_argument("--against", help="a JSON file of an earlier run of this script: its runs come "
                    "first in the comparison (so the two strategies of a long trace can run apart)")
    a = ap.parse_args()
    w, n = a.band.split(",")
    runs = [trace(a.level, a.c_lambda, a.re0, a.re1, (float(w), int(n)), a.ds, s)
            for s in a.strategies.split(",")]
    for r in runs:
        print(f"{r['strategy']}: {r['points']} points, {r['seconds']:.0f} s, {r['factorizations']} LU, "
              f"Hopf {[(round(h['re'], 8), round(h['omega'], 8)) for h in r['hopf']]}, "
              f"not located {r['not_located']}", flush=True)
    if a.against:
        with open(a.against) as f:
            runs = json.load(f)["runs"] + runs
    result = {"runs": runs}
    if len(runs) >= 2:
        # the newest run against the first run of another strategy (the reference)
        reference = next((r for r in runs if r["strategy"] != runs[-1]["strategy"]), runs[0])
        result["comparison"] = compare(reference, runs[-1])
        print(json.dumps(result["comparison"]))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)
