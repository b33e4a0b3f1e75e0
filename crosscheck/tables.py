"""Print the README tables from crosscheck/results/*.json (plain Python, no dependencies).

    python3 crosscheck/tables.py
"""
from __future__ import annotations

import glob
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
R = os.path.join(HERE, "results")


def load(name):
    p = os.path.join(R, name)
    return json.load(open(p)) if os.path.exists(p) else None


def f(x, n=5):
    return "—" if x is None else f"{x:.{n}f}"


def mu(e):
    return "—" if e is None else f"{e[0]:+.5f} {e[1]:+.5f}i"


def near(evs, lo, hi):
    """Least damped eigenvalue with lo < omega < hi."""
    c = [e for e in (evs or []) if lo < e[1] < hi]
    return max(c, key=lambda e: e[0]) if c else None


def step1():
    out = ["### Step 1a: rigid channel, Re 100, parallel outlet (exact: P = 4.8, p_mid = 3.9)", "",
           "| code | mesh | dofs | p(-Lu, 1) | p_mid | run time |", "|---|---|---|---|---|---|"]
    for code, lv, name in (("pyoomph", "q1", "step1_rigid_q1.json"), ("pyoomph", "q2", "step1_rigid_q2.json"),
                           ("bifurc", "coarse", "step1_rigid_bifurc_coarse.json"),
                           ("bifurc", "medium", "step1_rigid_bifurc_medium.json")):
        r = load(name)
        if r:
            out.append(f"| {code} | {lv} | {r.get('ndof', '—')} | {r['p_upstream']:.10f} | {r['p_mid']:.10f} | {r['total_s']:.1f} s |")
    out += ["", "### Step 1b: frozen wall (c_lambda 100, lower branch, Re 490; shape exported from bifurc coarse)", "",
            "| code | mesh | dofs | p_mid | p(-Lu, 1) | least-damped eigenvalues, 1.5 < omega < 4 | run time |",
            "|---|---|---|---|---|---|---|"]
    for code, lv, name in (("bifurc", "coarse", "step1_frozen_bifurc_coarse.json"),
                           ("bifurc", "medium", "step1_frozen_bifurc_medium.json"),
                           ("bifurc", "fine", "step1_frozen_bifurc_fine.json"),
                           ("bifurc", "coarse (SLEPc)", "step1_frozen_bifurc_coarse_slepc.json"),
                           ("pyoomph", "q1", "step1_frozen_q1.json"), ("pyoomph", "q2", "step1_frozen_q2.json"),
                           ("pyoomph", "q3", "step1_frozen_q3.json")):
        r = load(name)
        if not r:
            continue
        evs = sorted([e for e in r.get("eigenvalues", []) if 1.5 < e[1] < 4.0], key=lambda e: -e[0])[:4]
        out.append(f"| {code} | {lv} | {r['ndof']} | {r['p_mid']:.5f} | {r['p_upstream']:.5f} | "
                   + ", ".join(mu(e) for e in evs) + f" | {r['total_s']:.0f} s |")
    return out


def step2():
    out = ["### Step 2: full model, c_lambda 1600 (new law), parallel outlet", "",
           "| quantity | bifurc (fine unless noted) | pyoomph q1 | pyoomph q2 |", "|---|---|---|---|"]
    r1, r2 = load("step2_c1600_q1.json"), load("step2_c1600_q2.json")
    f1, f2 = r1, r2
    b1, b2 = load("step2_p0_bifurc_coarse.json"), load("step2_p0_bifurc_medium.json")

    def g(r, k, q):
        return None if not r or k not in r else r[k].get(q)

    def fold(r, k):
        if not r or k not in r:
            return "—"
        if r[k][1] is None:
            return f"{r[k][0]:.5f}"
        lo, hi = sorted(r[k])
        return f"[{lo:.5f}, {hi:.5f}]"
    out.append(f"| upper limit point Re (bracket) | 202.3232 | {fold(f1, 'fold_upper_bracket')} | {fold(f2, 'fold_upper_bracket')} |")
    out.append(f"| lower limit point Re (bracket) | 201.8535 | {fold(f1, 'fold_lower_bracket')} | {fold(f2, 'fold_lower_bracket')} |")
    for key, lab in (("upper_192.21", "upper, Re 192.21"), ("lower_212", "lower, Re 212.0")):
        for q in ("P", "p_mid", "y_min", "y_max"):
            out.append(f"| {q}, {lab} | coarse {f(g(b1, key, q))}, medium {f(g(b2, key, q))} | {f(g(r1, key, q))} | {f(g(r2, key, q))} |")
    for key, lab, ref, lo, hi in (("upper_192.21", "wall mode, upper, Re 192.21", "-0.095 +1.50i (Re 192)", 1.3, 1.7),
                                  ("upper_192.21", "slow mode, upper, Re 192.21", "-0.051 +0.14i (Re 192)", 0.05, 0.3),
                                  ("upper_199", "wall mode, upper, Re 199", "-0.10254 +1.16245i", 1.0, 1.3),
                                  ("lower_212", "wall mode, lower, Re 212", "-0.16 +1.6i", 1.4, 1.8),
                                  ("lower_216", "wall mode, lower, Re 216", "-0.15969 +1.68150i", 1.5, 1.8)):
        out.append(f"| {lab} | {ref} | {mu(near(g(r1, key, 'eigenvalues'), lo, hi))} | {mu(near(g(r2, key, 'eigenvalues'), lo, hi))} |")
    c1, c2 = load("step2_c500_q1.json"), load("step2_c500_q2.json")
    out.append(f"| c_lambda 500, wall mode, upper, Re 196 | -0.08470 +1.16364i | {mu(near(g(c1, 'upper_196', 'eigenvalues'), 1.0, 1.3))} | {mu(near(g(c2, 'upper_196', 'eigenvalues'), 1.0, 1.3))} |")
    out += ["", "| run | dofs | run time |", "|---|---|---|"]
    for name in ("step2_c1600_q1.json", "step2_c1600_q2.json", "step2_c500_q1.json", "step2_c500_q2.json",
                 "step2_c1600_q1_old.json"):
        r = load(name)
        if r:
            out.append(f"| {name[:-5]} | {r.get('ndof', '—')} | {r['timing_s'].get('total', 0):.0f} s |")
    return out


def step3(name="step3_q1_t60.json"):
    """The time-stepping run against the same code's eigenvalues (step 2, q1, upper branch)."""
    r, e = load(name.replace(".json", "_fit.json")), load("step2_c1600_q1.json")
    out = ["### Step 3: time stepping at (1600, 199, upper), pyoomph q1, BDF2, dt 0.01", "",
           "| fit window | wall periods | signal | wall mode (fit) | slow mode (fit) | omega ~ 3.1 mode (fit) | fit rms / signal std |",
           "|---|---|---|---|---|---|---|"]
    if not r:
        return out + ["| not run | | | | | | |"]
    for key in sorted((k for k in r if k.startswith("fit_from_")), key=lambda k: float(k[9:])):
        row = r[key]
        for sig in ("p_mid", "y_mid"):
            m = row[sig]["modes"]
            out.append(f"| t in ({key[9:]}, {row['fit_to']:g}] | {row['wall_periods']:.1f} | {sig} | {mu(m[0])} | "
                       f"{mu(m[1])} | {mu(m[2])} | {row[sig]['rms'] / row[sig]['std']:.1e} |")
    evs = (e or {}).get("upper_199", {}).get("eigenvalues")
    out += ["", f"Eigenvalues of the same code and mesh (step 2, q1): wall mode {mu(near(evs, 1.0, 1.4))}, "
            f"slow mode {mu(near(evs, 0.05, 0.2))}."]
    return out


if __name__ == "__main__":
    print("\n".join(step1() + [""] + step2() + [""] + step3()))
