"""Order tables of the manufactured-solution study (channel/manufactured.py, docs/MODEL.md).

Channel Lu = L = Ld = 1, uniform refinements of the production mesh topology (spacing 1/n),
Re 20, c_lambda 20, c_kappa 0.2, T 0.5, p_e 1; the exact solution moves the wall vertically
(amplitude 0.1) and axially (0.03).

    python3 benchmarks/manufactured_orders.py                    # everything (~15-30 min)
    python3 benchmarks/manufactured_orders.py steady time        # some parts
    python3 benchmarks/manufactured_orders.py steady --n 4 8 16  # other meshes

Parts:
- steady: Udot = 0 solutions, errors per mesh for each law and outlet, observed orders;
  also the production-graded family (channel_mesh counts (2, 4, 4, 4) x scale) once;
- unsteady: the time-dependent solution at T = 0.5, the BDF2 time error removed by
  Richardson extrapolation of dt and dt/2 (4 U_{dt/2} - U_dt) / 3, spatial orders per law;
- time: fixed mesh (n = 8), dt halved from 0.05, errors at T = 0.5 against the exact
  solution, against a run at dt_min / 4, and between successive runs, with orders, per law;
- beam: the beam alone (channel/beam.py, the exact fluid traction as its load, no fluid
  discretisation): nodal value and slope errors per n, for c_kappa 0.02, 0.2, 2 and a
  tiny-amplitude (linear) case, to locate the beam's order.
"""
import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from channel import manufactured as mf                                       # noqa: E402
from channel.mesh import channel_mesh                           # noqa: E402
from channel.model import FluidBeamModel       # noqa: E402
from channel.parameters import ModelParameters                  # noqa: E402
from solvers.newton import newton                               # noqa: E402
from solvers.timestep import integrate                          # noqa: E402

PAR = dict(re=20.0, c_lambda=20.0, c_kappa=0.2, T=0.5, p_e=1.0)
FIELDS = ("u_L2", "u_H1", "p_L2", "beam", "beam_L2")
T_END = 0.5


def parameters(law, outlet):
    return ModelParameters(**PAR, law=law, outlet=outlet)


def steady_solution(model, par, sol, t=0.0):
    S = mf.Forcing(model, par, sol)(t)
    return newton(lambda x: model.residual(x, None, par) - S, lambda x: model.jacobian(x, None, par),
                  mf.exact_state(model, sol, t), tol=1e-11, blocks=model.row_blocks).x


def table(title, sizes, rows, size_name="n"):
    """Errors and orders (h = 1/n, or as given) per field."""
    print(f"\n{title}")
    print(f"{size_name:>8} {'dofs':>7} " + " ".join(f"{f:>10} {'ord':>5}" for f in FIELDS) + f" {'s':>6}")
    for k, (n, r) in enumerate(zip(sizes, rows)):
        cells = []
        for f in FIELDS:
            o = "" if k == 0 else f"{np.log(rows[k - 1][f] / r[f]) / np.log(r['h_prev'] / r['h']):5.2f}"
            cells.append(f"{r[f]:10.3e} {o:>5}")
        print(f"{n!s:>8} {r['dofs']:>7} " + " ".join(cells) + f" {r['seconds']:6.1f}", flush=True)


def steady_part(ns):
    sol = mf.ExactSolution(steady=True)
    for law in ("new", "old"):
        for outlet in ("parallel", "traction-free"):
            rows = []
            for n in ns:
                t = time.perf_counter()
                model = FluidBeamModel(mf.uniform_channel_mesh(n))
                e = mf.errors(model, sol, steady_solution(model, parameters(law, outlet), sol), 0.0)
                rows.append(dict(e, dofs=model.n, h=1 / n, h_prev=2 / n if not rows else rows[-1]["h"],
                                 seconds=time.perf_counter() - t))
            table(f"steady, law {law}, outlet {outlet} (uniform, h = 1/n)", ns, rows)
    # the production grading: not a geometrically similar family; h = largest element edge
    rows, labels = [], []
    for scale in (1, 2, 4, 8):
        t = time.perf_counter()
        cm = channel_mesh(counts=(2, 4, 4, 4), Lu=1.0, L=1.0, Ld=1.0, scale=scale)
        model = FluidBeamModel(cm)
        e = mf.errors(model, sol, steady_solution(model, parameters("new", "parallel"), sol), 0.0)
        h = float(max(np.diff(cm.xs).max(), np.diff(cm.ys).max()))
        rows.append(dict(e, dofs=model.n, h=h, h_prev=h if not rows else rows[-1]["h"],
                         seconds=time.perf_counter() - t))
        labels.append(f"x{scale}")
    table("steady, law new, outlet parallel, production grading channel_mesh((2,4,4,4) x scale); "
          "orders against the largest grid spacing", labels, rows, "scale")


def forced_runs(model, par, sol, dts, T=T_END):
    dae = mf.ForcedDAE(model, par, sol)
    U0 = steady_solution(model, par, sol, 0.0)
    out = {}
    for dt in dts:
        t = time.perf_counter()
        r = integrate(dae, U0, 0.0, t_end=T, dt=dt, newton_rtol=1e-11, newton_atol=1e-13)
        out[dt] = (r.U, time.perf_counter() - t, r.stats.steps)
    return out


def unsteady_part(ns, dt):
    sol = mf.ExactSolution()
    for law in ("new", "old"):
        rows = []
        for n in ns:
            t = time.perf_counter()
            model = FluidBeamModel(mf.uniform_channel_mesh(n))
            runs = forced_runs(model, parameters(law, "parallel"), sol, [dt, dt / 2])
            U1, U2 = runs[dt][0], runs[dt / 2][0]
            e = mf.errors(model, sol, (4 * U2 - U1) / 3, T_END)
            e2 = mf.errors(model, sol, U2, T_END)
            rows.append(dict(e, dofs=model.n, h=1 / n, h_prev=2 / n if not rows else rows[-1]["h"],
                             seconds=time.perf_counter() - t))
            print(f"   (n = {n}: without extrapolation, at dt/2: "
                  + ", ".join(f"{k} {v:.3e}" for k, v in e2.items()) + ")", flush=True)
        table(f"unsteady, t = {T_END}, law {law}, outlet parallel, BDF2 dt = {dt:g} and {dt / 2:g} "
              "Richardson-extrapolated in time", ns, rows)


def time_part(n, dts):
    sol = mf.ExactSolution()
    for law in ("new", "old"):
        model = FluidBeamModel(mf.uniform_channel_mesh(n))
        ref_dt = dts[-1] / 4
        runs = forced_runs(model, parameters(law, "parallel"), sol, list(dts) + [ref_dt])
        ref = runs[ref_dt][0]
        print(f"\ntime order, law {law}, outlet parallel, n = {n} ({model.n} dofs), T = {T_END}; "
              f"reference dt = {ref_dt:g}; max-norm differences of velocity, pressure, beam")
        e_ref = mf.errors(model, sol, ref, T_END)
        print("   spatial error of the reference run: " + ", ".join(f"{k} {v:.3e}" for k, v in e_ref.items()))
        head = (f"{'dt':>9} {'steps':>5} | {'u_L2 exact':>10} {'p_L2 exact':>10} {'beam exact':>10} | "
                f"{'u - ref':>9} {'ord':>5} {'p - ref':>9} {'ord':>5} {'q - ref':>9} {'ord':>5} | "
                f"{'u succ':>9} {'ord':>5} {'p succ':>9} {'ord':>5} {'q succ':>9} {'ord':>5} {'s':>6}")
        print(head)
        prev_ref = prev_succ = None
        for k, dt in enumerate(dts):
            U, secs, steps = runs[dt]
            e = mf.errors(model, sol, U, T_END)
            d_ref = field_differences(model, U, ref)
            d_succ = field_differences(model, U, runs[dts[k + 1]][0]) if k + 1 < len(dts) else None
            o_ref = np.log2(prev_ref / d_ref) if prev_ref is not None else [np.nan] * 3
            cells_ref = " ".join(f"{d:9.3e} {o:5.2f}" for d, o in zip(d_ref, o_ref))
            if d_succ is not None:
                o_s = np.log2(prev_succ / d_succ) if prev_succ is not None else [np.nan] * 3
                cells_s = " ".join(f"{d:9.3e} {o:5.2f}" for d, o in zip(d_succ, o_s))
            else:
                cells_s = " " * 47
            print(f"{dt:9.6f} {steps:5d} | {e['u_L2']:10.3e} {e['p_L2']:10.3e} {e['beam']:10.3e} | "
                  f"{cells_ref} | {cells_s} {secs:6.1f}", flush=True)
            prev_ref, prev_succ = d_ref, d_succ


def beam_part(ns):
    print("\nbeam alone (exact fluid traction as the load), steady solution, law new; max nodal errors")
    print(f"{'case':>24} {'n':>4} {'dx':>9} {'ord':>5} {'dx_l':>9} {'ord':>5} {'dy':>9} {'ord':>5} {'dy_l':>9} {'ord':>5}")
    cases = [(f"c_kappa {ck:g}", mf.ExactSolution(steady=True), ck) for ck in (0.02, 0.2, 2.0)]
    cases.append(("c_kappa 0.2, a 1e-6, b 0", mf.ExactSolution(steady=True, a=1e-6, b=0.0), 0.2))
    for name, sol, ck in cases:
        par = parameters("new", "parallel").replace(c_kappa=ck)
        prev = None
        for n in ns:
            q, e = mf.beam_alone(n, par, sol)
            d = np.array([np.abs(q - e)[k::4].max() for k in range(4)])
            o = np.log2(prev / d) if prev is not None else [np.nan] * 4
            print(f"{name:>24} {n:4d} " + " ".join(f"{v:9.2e} {w:5.2f}" for v, w in zip(d, o)), flush=True)
            prev = d


def field_differences(model, U, V):
    (u, p, q), (u2, p2, q2) = model.split(U), model.split(V)
    return np.array([np.abs(u - u2).max(), np.abs(p - p2).max(),
                     max(np.abs(q[0::4] - q2[0::4]).max(), np.abs(q[2::4] - q2[2::4]).max())])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", default=["steady", "unsteady", "time", "beam"],
                    choices=["steady", "unsteady", "time", "beam"])
    ap.add_argument("--n", type=int, nargs="+", default=[4, 8, 16, 32, 64], help="steady meshes (1/h)")
    ap.add_argument("--n-unsteady", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--dt-unsteady", type=float, default=0.005)
    ap.add_argument("--n-time", type=int, default=8)
    ap.add_argument("--dts", type=float, nargs="+", default=[0.05, 0.025, 0.0125, 0.00625, 0.003125])
    a = ap.parse_args()
    print("manufactured solutions: Lu = L = Ld = 1, " + ", ".join(f"{k} {v:g}" for k, v in PAR.items()))
    if "steady" in a.parts:
        steady_part(a.n)
    if "unsteady" in a.parts:
        unsteady_part(a.n_unsteady, a.dt_unsteady)
    if "time" in a.parts:
        time_part(a.n_time, a.dts)
    if "beam" in a.parts:
        beam_part([8, 16, 32, 64, 128])


if __name__ == "__main__":
    main()
