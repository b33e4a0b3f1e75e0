"""Cost of two-parameter curves (issue 10) per mesh level, as ratios to one real LU of the
channel Jacobian measured in the same run (solvers.linear.factorize, the default backend).

  fold:LEVEL[:C0[:MAX]]     the fold curve from c_lambda = C0 (default 300; both
           one-parameter folds from a Re trace 195 -> 215) to just past the cusp
           (stop_at_cusp), at most MAX accepted points; the cusp per level is the
           convergence figure.
  neutral:LEVEL[:C:RE0:RE1[:LO:HI[:MAX]]]   Hopf points of the lower branch at c_lambda = C
           (default 100) from a stability trace RE0 -> RE1 (default 420 -> 440; steady state
           by bifurc.reach from low Re through the limit points), each continued over
           c_lambda LO - HI (default 30 - 300) while Re <= 1000, at most MAX points a curve.
           BAND=omega_max,n in the environment sets the eigen targets (default 1.5,3);
           ZERO_HOPF=nev switches the curves' zero-Hopf test on (bifurc.curves
           NearAxisSpectrum with nev eigenvalues per target; its LUs are in the counts).

Per accepted curve point: LU factorisations (counted at the curve problem's factorize; real
and complex separately) and wall time / one LU; totals in LU equivalents, the trace apart.
Checkpoints under $CURVES_COST_DIR (default /tmp/curves_cost): a killed job run again with
the same arguments continues its curves (its earlier rows are lost from the per-point
table). One JSON object per line, also appended to benchmarks/curves_cost.jsonl.

    OMP_NUM_THREADS=1 python3 benchmarks/curves_cost.py fold:coarse fold:medium neutral:medium
"""
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))      # the repository, when not installed


def one_lu(channel, U, par):
    """(first, numeric) seconds of solvers.linear.factorize on the channel Jacobian at U:
    the first includes the symbolic analysis of the pattern, the second reuses it (median
    of three)."""
    from solvers import linear
    J = channel.model.jacobian(U, None, par)
    t = time.perf_counter(); linear.factorize(J); first = time.perf_counter() - t
    times = []
    for _ in range(3):
        t = time.perf_counter(); linear.factorize(J); times.append(time.perf_counter() - t)
    return first, float(np.median(times))


def counting(rows, stamp):
    """A curve-point callback recording per point LU counts and wall time (stamp: the
    running LU counters and the time of the previous point)."""
    def callback(branch):
        i = len(branch) - 1
        now = time.perf_counter()
        row = {"point": i, "c_lambda": branch.params[i], "re": branch.observables["p1"][i],
               "newton": branch.newton_iterations[i], "lu": stamp["lu"] - stamp["lu_at"],
               "complex_lu": stamp["clu"] - stamp["clu_at"], "seconds": now - stamp["t"]}
        if "omega" in branch.observables:
            row["omega"] = branch.observables["omega"][i]
        rows.append(row)
        stamp.update(t=now, lu_at=stamp["lu"], clu_at=stamp["clu"])
        print(json.dumps({"progress": row}), file=sys.stderr, flush=True)
    return callback


def measure(job):
    from bifurc import curves
    from bifurc import Channel
    from bifurc.params import make_parameters
    kind, level, *rest = job.split(":")
    ch = Channel(level)
    stamp = {"lu": 0, "lu_at": 0, "clu": 0, "clu_at": 0, "t": time.perf_counter(), "trace": None}
    factorize, init = curves.ChannelTwoParameters.factorize, curves.ChannelTwoParameters.__init__

    def counted(self, A):
        stamp["clu" if np.iscomplexobj(A.data) else "lu"] += 1
        return factorize(self, A)

    def started(self, *a, **k):      # the curves' problem is built after the trace
        init(self, *a, **k)
        now = time.perf_counter()
        stamp["trace"] = stamp["trace"] or now - stamp["t0"]
        stamp.update(t=now, lu=0, lu_at=0, clu=0, clu_at=0)
    curves.ChannelTwoParameters.factorize = counted
    curves.ChannelTwoParameters.__init__ = started
    rows, log = [], (lambda m: print(m, file=sys.stderr, flush=True))
    folder = os.environ.get("CURVES_COST_DIR", "/tmp/curves_cost")
    os.makedirs(folder, exist_ok=True)
    stem = os.path.join(folder, job.replace(":", "_").replace(",", "_"))
    t0 = stamp["t0"] = time.perf_counter()
    if kind == "fold":
        c0 = float(rest[0]) if rest else 300.0
        max_steps = int(rest[1]) if len(rest) > 1 else 400
        par = make_parameters(re=200.0, c_lambda=c0)
        result = curves.fold_curve_of_channel(ch, par, c0, 4000.0, callback=counting(rows, stamp),
                                              log=log, checkpoint=stem, stop_at_cusp=True,
                                              max_steps=max_steps)
        state, state_par = result["trace"].folds[0].state, par.replace(re=result["folds"][0])
        extra = {"c_lambda_start": c0, "folds_at_start": result["folds"],
                 "fold_check": result["fold_check"]}
    else:
        c, re0, re1 = (float(x) for x in rest[:3]) if rest else (100.0, 420.0, 440.0)
        lo, hi = (float(x) for x in rest[3:5]) if len(rest) > 3 else (30.0, 300.0)
        max_steps = int(rest[5]) if len(rest) > 5 else 300
        band = tuple(float(x) for x in os.environ.get("BAND", "1.5,3").split(","))
        par = make_parameters(re=re0, c_lambda=c)
        try:
            import slepc4py  # noqa: F401
            backend = "slepc"
        except ImportError:
            backend = "arpack"
        result = curves.neutral_curves(ch, par, c, re0, re1, c_lambda_range=(lo, hi),
                                       re_max=1000.0, callback=counting(rows, stamp), log=log,
                                       stability={"nev": 6, "band": (band[0], int(band[1])),
                                                  "backend": backend},
                                       checkpoint=stem, max_steps=max_steps,
                                       zero_hopf=({"nev": int(os.environ["ZERO_HOPF"]),
                                                   "backend": backend}
                                                  if os.environ.get("ZERO_HOPF") else None))
        h = result["hopf"][0] if result["hopf"] else None
        hopf_states = [sp for sp in result["trace"].special_points if sp.kind == "hopf"]
        state = hopf_states[0].state if hopf_states else result["trace"].resume["u"][:ch.model.n]
        state_par = par.replace(re=h[0] if h else re0)
        extra = {"hopf_at_start": result["hopf"], "c_lambda_range": (lo, hi), "band": band,
                 "zero_hopf_nev": os.environ.get("ZERO_HOPF")}
    total = time.perf_counter() - t0
    lu_first, lu = one_lu(ch, state, state_par)
    for r in rows:
        r["seconds/lu"] = r["seconds"] / lu
    curve_seconds = sum(r["seconds"] for r in rows)
    n = max(len(rows), 1)
    out = {"kind": kind, "job": job, "level": level, "dofs": int(ch.model.n),
           "lu_first_s": lu_first, "lu_s": lu, "trace_seconds": stamp["trace"],
           "trace_lu_equivalents": (stamp["trace"] or 0.0) / lu, "points": len(rows),
           "lu_total": sum(r["lu"] for r in rows),
           "complex_lu_total": sum(r["complex_lu"] for r in rows),
           "lu_per_point": sum(r["lu"] for r in rows) / n,
           "complex_lu_per_point": sum(r["complex_lu"] for r in rows) / n,
           "curve_seconds": curve_seconds, "curve_lu_equivalents": curve_seconds / lu,
           "lu_equivalents_per_point": curve_seconds / lu / n,
           "run_seconds": total, "run_lu_equivalents": total / lu,
           "special_points": result["special_points"],
           "curves": [{"stop_reason": b.stop_reason, "points": len(b),
                       "statistics": {k: v for k, v in b.statistics.items()
                                      if isinstance(v, (int, float, str))}}
                      for b in result["curves"]],
           "rows": rows, **extra}
    return out


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--one":
        print(json.dumps(measure(sys.argv[2]), default=float))
    else:
        for job in sys.argv[1:] or ["fold:coarse", "fold:medium", "neutral:medium"]:
            out = subprocess.run([sys.executable, __file__, "--one", job], stdout=subprocess.PIPE,
                                 text=True, check=True).stdout.strip().splitlines()[-1]
            with open(os.path.join(HERE, "curves_cost.jsonl"), "a") as f:
                f.write(out + "\n")
            row = json.loads(out)
            print(json.dumps({k: v for k, v in row.items() if k != "rows"}), flush=True)
