"""`bifurc accuracy`: the accuracy ladders (bifurc.accuracy) from the command line."""
from __future__ import annotations

import time

from ..accuracy import (FOLD_C_LAMBDA, HOPF_COARSE, HOPF_FINE, HOPF_C_LAMBDA, HOPF_RUNGS, LADDERS,
                        P0_C_LAMBDA, P0_RE, PERIOD_AMPLITUDE, QUANTITIES, dynamic_counts, extrapolate,
                        fold_rung, hopf_rung, p0_rung, period_ladder, plot_accuracy)
from ..params import ParameterError, RunFailed
from ..reporting import failure_names, note
from ..storage import write_json


def add_commands(sub):
    p = sub.add_parser("accuracy", help="accuracy ladders: folds, p0, a Hopf point and a cycle period "
                       "on refined meshes and time steps; orders, Richardson limits, cost")
    p.add_argument("--quantity", default="folds,p0,hopf", help="folds, p0, hopf, period or all, or a "
                   "comma list (default folds,p0,hopf; the hopf ladder on the dynamic family took 826 s "
                   "on an idle 2-core machine; the period ladder's cost about doubles with each doubling "
                   "of N)")
    p.add_argument("--rungs", default="1,1.5,2", help="mesh scales r of coarse*r for folds, p0 and "
                   "period, increasing, in [0.5, 4] (default 1,1.5,2; medium is about coarse*2)")
    p.add_argument("--hopf-rungs", default=",".join(f"{r:g}" for r in HOPF_RUNGS), help="scales r of "
                   "the Hopf ladder's dynamic family (fine's counts, section C columns and rows x r; "
                   "r = 1.5 is the dynamic level), increasing, in [0.5, 2.5] (default 1,1.25,1.5)")
    p.add_argument("--steps", default="20,40,80", help="BDF2 steps per period of the period ladder, "
                   "increasing integers >= 10 (default 20,40,80), on the first rung's mesh")
    p.add_argument("--amplitude", type=float, default=PERIOD_AMPLITUDE, help="amplitude of the "
                   f"cycle of the period ladder along the Hopf eigenvector (> 0; default {PERIOD_AMPLITUDE})")
    p.add_argument("--json", metavar="FILE", help="results, rewritten after every rung")
    p.add_argument("--plot", metavar="FILE", help="cost-error figure (.png, .pdf or .svg)")
    p.set_defaults(run=run_accuracy)
    return p


def _number_list(name, text, kind, lo, hi, unit):
    try:
        values = [kind(x) for x in str(text).split(",")]
    except ValueError:
        values = None
    if (not values or len(values) > 6 or any(not lo <= x <= hi for x in values)
            or any(b <= a for a, b in zip(values, values[1:]))):
        raise ParameterError(f"{name} must be 1 to 6 increasing {unit} in [{lo:g}, {hi:g}] separated "
                               f"by commas (got {text!r})")
    return values


def check_arguments(args):
    """(quantities, rungs, steps) from the command's arguments; ParameterError otherwise."""
    names = [q.strip() for q in str(args.quantity).split(",")]
    if any(q not in QUANTITIES + ("all",) for q in names):
        raise ParameterError(f"quantity must be folds, p0, hopf, period or all, or a comma list of "
                               f"them (got {args.quantity!r})")
    quantities = list(QUANTITIES) if "all" in names else [q for q in QUANTITIES if q in names]
    rungs = _number_list("rungs", args.rungs, float, 0.5, 4.0, "mesh scales r (coarse*r)")
    hopf_rungs = _number_list("hopf_rungs", args.hopf_rungs, float, 0.5, 2.5,
                              "scales r of the dynamic family (section C columns and rows x r)")
    steps = _number_list("steps", args.steps, int, 10, 2000, "integers (BDF2 steps per period)")
    if not args.amplitude > 0:
        raise ParameterError(f"amplitude must be > 0 (got {args.amplitude})")
    if args.plot and not str(args.plot).lower().endswith((".png", ".pdf", ".svg")):
        raise ParameterError(f"plot must be a .png, .pdf or .svg file (got {args.plot!r})")
    return quantities, rungs, hopf_rungs, steps


def _print_ladder(name, lad):
    a = lad["analysis"]
    print(f"{name} ({lad['variable']}):")
    print(f"  {'rung':>6} {'dofs':>7} {'value':>16} {'seconds':>8} {'LUs':>5} {'LU-eq':>7} {'error':>10}")
    for i, r in enumerate(lad["rungs"]):
        err = f"{a['errors'][i]:+10.2e}" if a.get("errors") else f"{'-':>10}"
        print(f"  {r['rung']:>6g} {r['dofs']:>7d} {r['value']:16.9f} {r['seconds']:8.1f} "
              f"{r['factorizations']:>5d} {r['lu_equivalents']:7.0f} {err}")
    orders = ", ".join(f"{p:.3f}" for p in a["orders"]) or "-"
    limit = f"{a['limit']:.9f}" if a.get("limit") is not None else "-"
    print(f"  observed orders {orders}; limit {limit}; {a['status']}")
    if lad.get("lost"):
        print(f"  mode lost on rung {lad['lost']['rung']:g}: {lad['lost']['reason']}")


def _lost(result, quantity, rung, hopf, row, note, where):
    note(f"accuracy: Hopf mode lost on the {where}: {hopf['lost']}")
    for name in LADDERS[quantity]:
        result["ladders"].setdefault(name, {"variable": "mesh", "rungs": [],
                                            "analysis": extrapolate([], [])})["lost"] = \
            {"rung": rung, "reason": hopf["lost"], "start_eigenvalue": hopf.get("start_eigenvalue"),
             "seconds": row["seconds"]}


def run_accuracy(args):
    quantities, rungs, hopf_rungs, steps = check_arguments(args)
    result = {"quantities": quantities, "rungs": rungs, "hopf_rungs": hopf_rungs, "steps": steps,
              "amplitude": args.amplitude,
              "settings": {"law": "new", "outlet": "parallel", "p_e": 1.95, "fold_c_lambda": FOLD_C_LAMBDA,
                           "p0": {"re": P0_RE, "c_lambda": P0_C_LAMBDA, "observable": "p_upstream"},
                           "hopf": {"c_lambda": HOPF_C_LAMBDA, "fine_start": HOPF_FINE,
                                    "family": "fine's counts, section C columns and rows x r (r = 1.5: dynamic)"},
                           "period": {"coarse_start": HOPF_COARSE,
                                      "note": "a coarse-mesh property: the coarse Hopf point is an "
                                              "under-resolution mode (bifurc.resolution)"}},
              "ladders": {}}
    saved = lambda: f"the rungs done are in {args.json}" if args.json else "rungs done: see the progress lines"
    t_start = time.perf_counter()

    def add(name, variable, row, value):
        lad = result["ladders"].setdefault(name, {"variable": variable, "rungs": []})
        lad["rungs"].append({**row, "value": float(value)})
        lad["analysis"] = extrapolate([r["h"] for r in lad["rungs"]], [r["value"] for r in lad["rungs"]])
        note(f"accuracy: {name} on {row['mesh']}" + (f", N = {row['rung']}" if variable == "steps" else "")
             + f" ({row['dofs']} dofs): {value:.10g}, {row['seconds']:.1f} s, {row['factorizations']} LUs, "
             f"{row['lu_equivalents']:.0f} LU-eq")
        if args.json:
            write_json(args.json, result)

    for r in rungs if "folds" in quantities else []:
        with failure_names(f"accuracy: folds on coarse*{r:g}", saved):
            row, (up, low) = fold_rung(r)
        add("fold_upper", "mesh", row, up)
        add("fold_lower", "mesh", row, low)
    for r in rungs if "p0" in quantities else []:
        with failure_names(f"accuracy: p0 on coarse*{r:g}", saved):
            row, value = p0_rung(r)
        add("p0", "mesh", row, value)
    re, omega = HOPF_FINE
    for r in hopf_rungs if "hopf" in quantities else []:
        where = f"dynamic family r = {r:g} ({'x'.join(map(str, dynamic_counts(r)))})"
        with failure_names(f"accuracy: Hopf point on the {where} from Re {re:.6g}, omega {omega:.6g}", saved):
            row, hopf = hopf_rung(r, re, omega)
        if "lost" in hopf:
            _lost(result, "hopf", r, hopf, row, note, where)
            if args.json:
                write_json(args.json, result)
            break
        row.update(start_eigenvalue=hopf["start_eigenvalue"], newton_iterations=hopf["newton_iterations"])
        add("hopf_re", "mesh", row, hopf["re"])
        add("hopf_omega", "mesh", row, hopf["omega"])
        re, omega = hopf["re"], hopf["omega"]
    if "period" in quantities:
        r = rungs[0]
        note(f"accuracy: period: a COARSE-MESH PROPERTY (a test of the time discretisation): the cycle "
             f"of the coarse*{r:g} Hopf point near Re {HOPF_COARSE[0]:g}, an under-resolution mode")
        with failure_names(f"accuracy: the period ladder's Hopf point on coarse*{r:g}", saved):
            _, first = hopf_rung(r, *HOPF_COARSE, family="coarse")
        if "lost" in first:
            raise RunFailed(f"accuracy: period: no Hopf point on coarse*{r:g} to start the cycles from "
                            f"({first['lost']}); {saved()}")
        ladder = period_ladder(r, first, steps, args.amplitude, log=note)
        for N in steps:
            with failure_names(f"accuracy: period with N = {N} on coarse*{r:g}", saved):
                row, (T, re_cycle) = next(ladder)
            row["re"] = re_cycle
            add("period", "steps", row, T)
    result["seconds"] = time.perf_counter() - t_start
    for name, lad in result["ladders"].items():
        _print_ladder(name, lad)
    print(f"total {result['seconds']:.0f} s")
    if args.json:
        write_json(args.json, result)
    if args.plot:
        plot_accuracy(result, args.plot)
        print(f"wrote {args.plot}")
    return 0

