"""Cost of two-parameter curves (issue 10) per mesh level, as ratios to one real LU of the
channel Jacobian measured in the same run (solvers.linear.factorize, the fastest backend here).

  fold:    the fold curve from c_lambda = 300 (both one-parameter folds from a Re trace
           195 -> 215) through the cusp and back to 300; the cusp per level is the
           convergence figure.
  neutral: the lower-branch Hopf point near Re 430 at c_lambda = 100 (steady state by
           bifurc.reach.steady_at from low Re through the limit points; stability trace
           Re 420 -> 440), continued over c_lambda 30 - 300 while Re <= 1000.

Per accepted curve point: LU factorisations (counted at the curve problem's factorize) and
wall time / one LU; totals in LU equivalents. One JSON object per line (kind, level, ...),
also appended to benchmarks/curves_cost.jsonl.

    OMP_NUM_THREADS=1 python3 benchmarks/curves_cost.py fold:coarse fold:medium neutral:medium
"""
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))      # the repository, when not installed


def one_lu(channel, U, par):
    """(first, numeric) seconds of solvers.linear.factorize on the channel Jacobian at U:
    the first includes the symbolic analysis of the pattern, the second reuses it."""
    from solvers import linear
    J = channel.model.jacobian(U, par)
    t = time.perf_counter(); linear.factorize(J); first = time.perf_counter() - t
    t = time.perf_counter(); linear.factorize(J); numeric = time.perf_counter() - t
    return first, numeric


def counting(rows, stamp):
    """A curve-point callback recording per point LU count and wall time (stamp: dict with
    the running LU counter and the time of the previous point)."""
    def callback(branch):
        i = len(branch) - 1
        now = time.perf_counter()
        row = {"point": i, "c_lambda": branch.params[i], "re": branch.observables["p1"][i],
               "newton": branch.newton_iterations[i], "lu": stamp["lu"] - stamp["lu_at"],
               "seconds": now - stamp["t"]}
        if "omega" in branch.observables:
            row["omega"] = branch.observables["omega"][i]
        rows.append(row)
        stamp.update(t=now, lu_at=stamp["lu"])
        print(json.dumps({"progress": row}), file=sys.stderr, flush=True)
    return callback


def measure(kind, level):
    from bifurc import curves
    from bifurc.channel import Channel
    from bifurc.params import make_parameters
    ch = Channel(level)
    stamp = {"lu": 0, "lu_at": 0, "t": time.perf_counter()}
    factorize = curves.ChannelTwoParameters.factorize

    def counted(self, A):
        stamp["lu"] += 1
        return factorize(self, A)
    curves.ChannelTwoParameters.factorize = counted
    rows, log = [], (lambda m: print(m, file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    if kind == "fold":
        par = make_parameters(re=200.0, c_lambda=300.0)
        result = curves.fold_curve_of_channel(ch, par, 300.0, 4000.0, callback=counting(rows, stamp),
                                              log=log)
        state, state_par = result["trace"].folds[0].state, par.replace(re=result["folds"][0])
        extra = {"folds_at_300": result["folds"], "fold_check": result["fold_check"]}
    else:
        par = make_parameters(re=420.0, c_lambda=100.0)
        try:
            import slepc4py  # noqa: F401
            backend = "slepc"
        except ImportError:
            backend = "arpack"
        result = curves.neutral_curves(ch, par, 100.0, 420.0, 440.0, c_lambda_range=(30.0, 300.0),
                                       re_max=1000.0, callback=counting(rows, stamp), log=log,
                                       stability={"nev": 6, "band": (1.5, 3), "backend": backend})
        h = result["hopf"][0] if result["hopf"] else None
        hopf_states = [sp for sp in result["trace"].special_points if sp.kind == "hopf"]
        state = hopf_states[0].state if hopf_states else result["trace"].resume["u"][:ch.model.n]
        state_par = par.replace(re=h[0] if h else 420.0)
        extra = {"hopf_at_100": result["hopf"]}
    total = time.perf_counter() - t0
    lu_first, lu = one_lu(ch, state, state_par)
    for r in rows:
        r["seconds/lu"] = r["seconds"] / lu
    curve_seconds = sum(r["seconds"] for r in rows)
    out = {"kind": kind, "level": level, "dofs": int(ch.model.n), "lu_first_s": lu_first,
           "lu_s": lu, "points": len(rows), "lu_total": sum(r["lu"] for r in rows),
           "lu_per_point": sum(r["lu"] for r in rows) / max(len(rows), 1),
           "curve_seconds": curve_seconds, "curve_lu_equivalents": curve_seconds / lu,
           "lu_equivalents_per_point": curve_seconds / lu / max(len(rows), 1),
           "run_seconds": total, "run_lu_equivalents": total / lu,
           "special_points": result["special_points"],
           "curves": [{"stop_reason": b.stop_reason, "points": len(b)} for b in result["curves"]],
           "rows": rows, **extra}
    return out


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--one":
        kind, level = sys.argv[2].split(":")
        print(json.dumps(measure(kind, level), default=float))
    else:
        for job in sys.argv[1:] or ["fold:coarse", "fold:medium", "neutral:medium"]:
            out = subprocess.run([sys.executable, __file__, "--one", job], stdout=subprocess.PIPE,
                                 text=True, check=True).stdout.strip().splitlines()[-1]
            with open(os.path.join(HERE, "curves_cost.jsonl"), "a") as f:
                f.write(out + "\n")
            row = json.loads(out)
            print(json.dumps({k: v for k, v in row.items() if k != "rows"}), flush=True)
