"""The Hopf points of the c_lambda = 100 lower branch on every mesh level, each level on its own.

Every level traces the lower branch over Re 400 -> 500 with stability (band omega <= 4,
five targets: the modes that cross there have omega 0.6-3.7) and locates every crossing of
the imaginary axis (bifurc.crossings).  Nothing is carried from one level to the next: the
coarse Hopf points are not used to look for the medium ones, so a crossing that exists on
one level only shows as such.  The table matches crossings of neighbouring levels by
(Re, omega) and prints the differences.  Writes benchmarks/hopf_convergence.json.

    .venv/bin/python benchmarks/hopf_convergence.py [coarse medium fine:455]

LEVEL:RE starts that level's trace at RE instead of 400 (the fine trace is long; its unstable
count at the start, recorded in every row, shows that no crossing lies below RE).  Rows of
levels not named are kept from the existing JSON, so levels can be run one at a time.

The same run from the command line, per level:
    bifurc branch --c-lambda 100 --re-start 400 --re-stop 500 --stability --band 4,5 \
                  --ds 2.5 --mesh LEVEL --json F
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bifurc.branches import branch_summary, trace_branch  # noqa: E402
from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402

STABILITY = {"nev": 6, "band": (4.0, 5), "backend": "slepc"}
C_LAMBDA, RE_START, RE_STOP, DS = 100.0, 400.0, 500.0, 2.5


def hopf_rows(branch, level, seconds, dofs):
    rows = []
    for sp in branch_summary(branch)["special_points"]:
        if sp["kind"] == "hopf":
            rows.append({"level": level, "dofs": dofs, "re": sp["re"], "omega": sp["omega"],
                         "period": sp["period"], "mu_real": sp["mu_real"],
                         "stability": sp["stability"], "branch": sp["branch"],
                         "y_min": sp["y_min"], "seconds": seconds})
    return rows


def level_hopf_points(level, re_start=RE_START):
    ch = Channel(level)
    t = time.perf_counter()
    par = make_parameters(re=re_start, c_lambda=C_LAMBDA)
    b = trace_branch(ch, par, re_start, RE_STOP, ds=DS, stability=STABILITY,
                     log=lambda m: print(m, file=sys.stderr, flush=True))
    sec = time.perf_counter() - t
    unstable = [p.get("unstable_count") for p in branch_summary(b)["points"]]
    print(f"{level} ({ch.model.n} dofs): {len(b)} points from Re {re_start:g}, {sec:.0f} s, "
          f"unstable counts {unstable}", flush=True)
    rows = hopf_rows(b, level, sec, int(ch.model.n))
    for r in rows:
        r["re_start"], r["unstable_at_start"] = re_start, unstable[0]
    return rows


def matched(rows, a, b, tol_re=5.0, tol_omega=0.3):
    """Pairs (row of level a, row of level b) nearest in (Re, omega), each used once."""
    ra = [r for r in rows if r["level"] == a]
    rb = [r for r in rows if r["level"] == b]
    cands = sorted((abs(x["re"] - y["re"]) / tol_re + abs(x["omega"] - y["omega"]) / tol_omega, i, j)
                   for i, x in enumerate(ra) for j, y in enumerate(rb))
    used_a, used_b, out = set(), set(), []
    for d, i, j in cands:
        if d <= 2.0 and i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((ra[i], rb[j]))
    return out


if __name__ == "__main__":
    runs = [(a.split(":")[0], float(a.split(":")[1]) if ":" in a else RE_START)
            for a in sys.argv[1:] or ["coarse", "medium", "fine"]]
    levels = [lv for lv, _ in runs]
    out = "benchmarks/hopf_convergence.json"
    # rows of the levels not rerun are kept, so levels can be run one at a time (fine is long)
    rows = [r for r in json.load(open(out)) if r["level"] not in levels] if os.path.exists(out) else []
    for level, re_start in runs:
        new = level_hopf_points(level, re_start)
        rows += new
        for r in new:
            print(json.dumps(r), flush=True)
        with open(out, "w") as f:
            json.dump(rows, f, indent=1)
    print(f"{'level':>7} {'Re':>12} {'omega':>10} {'period':>9} {'|Re mu|':>9}  stability")
    for r in sorted(rows, key=lambda r: (r["level"], r["re"])):
        print(f"{r['level']:>7} {r['re']:12.5f} {r['omega']:10.6f} {r['period']:9.4f} "
              f"{abs(r['mu_real']):9.1e}  {r['stability']}")
    present = [lv for lv in ("coarse", "medium", "fine") if any(r["level"] == lv for r in rows)]
    for a, b in zip(present, present[1:]):
        pairs = matched(rows, a, b)
        print(f"{a} -> {b}: {len(pairs)} crossings matched of {sum(r['level'] == a for r in rows)} "
              f"and {sum(r['level'] == b for r in rows)}")
        for x, y in pairs:
            print(f"  Re {x['re']:.5f} -> {y['re']:.5f} (diff {y['re'] - x['re']:+.2e}), "
                  f"omega {x['omega']:.6f} -> {y['omega']:.6f} (diff {y['omega'] - x['omega']:+.2e})")
