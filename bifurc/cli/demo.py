"""`bifurc demo`: the built-in default job."""
from __future__ import annotations

import os
import time

from ..api import Channel
from ..branches import BRANCH_HEADER, BranchRows
from ..params import check_level
from ..reporting import failure_names
from ..storage import write_json
from .branch import branch_saved, check_finished


def add_commands(sub):
    p = sub.add_parser("demo", help="the built-in default job: steady states on the coarse mesh "
                       "at c_lambda = 1600, a figure and a JSON summary")
    p.add_argument("--out", default="out", help="output folder (default out/)")
    p.add_argument("--mesh", default="coarse", help="mesh level (default coarse)")
    p.add_argument("--outlet", default="parallel", help="outlet condition: parallel (default) or traction-free")
    p.set_defaults(run=run_demo)


def run_demo(args):
    """The built-in default job on the given mesh (coarse): steady states at c_lambda = 1600
    for Re = 150 ... 200, then the steady branch from Re = 195 to 210 through both limit
    points; tables, two figures and a JSON summary in --out."""
    from ..plotting import plot_steady_states
    level = check_level(args.mesh)
    ch = Channel(level, re=195.0, c_lambda=1600.0, outlet=args.outlet)
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    states, U = [], None
    print(f"steady states, c_lambda = 1600, mesh {level} ({ch.model.n} dofs)")
    print(f"{'Re':>6} {'y_min':>10} {'y_max':>10} {'p_mid':>10} {'P':>10} {'D':>10} {'Newton':>6}", flush=True)
    for re in (150.0, 175.0, 190.0, 195.0, 200.0):
        with failure_names(f"demo: steady state at Re = {re:g}, c_lambda = 1600, mesh {level}",
                           lambda: "nothing was saved yet"):
            st = ch.steady(re, guess=U)
        U = st.U
        states.append(st)
        o, e = st.observables, st.energy
        print(f"{re:6.1f} {o['y_min']:10.6f} {o['y_max']:10.6f} {o['p_mid']:10.6f} "
              f"{e['P']:10.6f} {e['D']:10.6f} {st.newton['iterations']:6d}", flush=True)
    fig1 = os.path.join(args.out, "demo_steady.png")
    plot_steady_states(ch, states, fig1)
    print("steady branch through the limit points, Re 195 -> 210")
    print(BRANCH_HEADER, flush=True)
    out = os.path.join(args.out, "demo_branch.npz")
    rows = BranchRows()
    with failure_names(lambda: f"demo: continuation in Re {rows.where()}",
                       lambda: branch_saved(out, t0, resume_with="bifurc branch --resume")):
        result = ch.branch(re=(195.0, 210.0), ds=0.5, out=out, callback=rows)
    rows(result.data)
    check_finished(result.data, "re", 210.0, out)
    bs = result.to_json()
    for sp in bs["special_points"]:
        print(f"  {sp['kind']} at Re = {sp['re']:.6f} (y_min = {sp['y_min']:.6f})")
    fig2 = result.plot(os.path.join(args.out, "demo_branch.png"))
    summary = {"mesh": ch.mesh_info(), "states": [s.to_json() for s in states],
               "branch": bs, "figures": [fig1, fig2], "total_s": time.perf_counter() - t0}
    path = os.path.join(args.out, "demo.json")
    write_json(path, summary)
    print(f"wrote {fig1}, {fig2} and {path} ({summary['total_s']:.0f} s)")
    return 0

