"""What the `bifurc` subcommands do (argument parsing lives in cli.py)."""
from __future__ import annotations

import json
import os
import sys
import time

from .channel import Channel
from .params import ParameterError, check_level, make_parameters, parameters_from_info
from .storage import write_json


def _print_table(title, rows):
    print(title)
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        if isinstance(v, float):
            v = f"{v:.10g}"
        print(f"  {k:<{width}}  {v}")


def _params_from(args, re=None):
    return make_parameters(re=args.re if re is None else re, c_lambda=args.c_lambda,
                           p_e=args.p_e, law=args.law, outlet=args.outlet,
                           wall_mass=getattr(args, "wall_mass", 0.0),
                           wall_damping=getattr(args, "wall_damping", 0.0))


def run_mesh(args):
    ch = Channel(check_level(args.level))
    info = ch.mesh_info()
    _print_table(f"mesh level {args.level}", [
        ("triangles", info["triangles"]), ("nodes (vertices)", info["nodes"]),
        ("P2 velocity nodes", info["velocity_nodes"]), ("P1 pressure nodes", info["pressure_nodes"]),
        ("beam elements", info["beam_elements"]), ("dofs (unknowns)", info["dofs"]),
        ("smallest element size", info["smallest_element"])])
    if args.vtk:
        ch.cmesh.mesh.save(args.vtk)
        print(f"wrote {args.vtk}")


def steady_summary(ch, st):
    return {"params": ch.params_info(st.par), "mesh": ch.mesh_info(),
            "observables": st.observables,
            "energy": {"P": st.energy["P"], "F": st.energy["F"], "D": st.energy["D"],
                       "imbalance": st.energy["imbalance"],
                       "consistent": {"P": st.energy["P_reaction"], "F": st.energy["F_volume"],
                                      "D": st.energy["D"], "W_outlet": st.energy["W_outlet"],
                                      "imbalance": st.energy["imbalance_consistent"]}},
            "branch": st.branch,
            "newton": {k: st.newton[k] for k in ("iterations", "residual", "path_steps",
                                                  "trace_steps", "folds_passed")},
            "timing": st.timing}


def run_steady(args):
    par = _params_from(args)
    level = check_level(args.mesh)
    ch = Channel(level, wall_inertia=par.wall_mass > 0)
    st = ch.steady(par, log=lambda m: print(m, file=sys.stderr), branch=args.branch)
    s = steady_summary(ch, st)
    folds = ", ".join(f"{r:.6g}" for r in st.newton["folds_passed"]) or "none"
    _print_table(f"steady state, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, "
                 f"law = {par.law}, outlet = {par.outlet}, mesh = {level} ({s['mesh']['dofs']} dofs)",
                 [("branch", st.branch), ("limit points passed at Re", folds),
                  *s["observables"].items(),
                  ("P (published form)", s["energy"]["P"]), ("F (boundary form)", s["energy"]["F"]),
                  ("D", s["energy"]["D"]), ("(P + F - D)/D", s["energy"]["imbalance"]),
                  ("P (inlet reaction)", s["energy"]["consistent"]["P"]),
                  ("F (volume form)", s["energy"]["consistent"]["F"]),
                  ("W_outlet (outlet work)", s["energy"]["consistent"]["W_outlet"]),
                  ("(P_r + F_vol + W_out - D)/D", s["energy"]["consistent"]["imbalance"]),
                  ("Newton iterations", s["newton"]["iterations"]),
                  ("Newton residual", s["newton"]["residual"]),
                  ("parameter steps", s["newton"]["path_steps"]),
                  ("assembly s", s["timing"]["assembly_s"]), ("factor s", s["timing"]["factor_s"]),
                  ("total s", s["timing"]["total_s"])])
    if args.json:
        write_json(args.json, s)
    return 0


def run_demo(args):
    """The built-in default job on the given mesh (coarse): steady states at c_lambda = 1600
    for Re = 150 ... 200, then the steady branch from Re = 195 to 210 through both limit
    points; tables, two figures and a JSON summary in --out."""
    from .branches import branch_summary, trace_branch
    from .plotting import plot_branch, plot_steady_states
    level = check_level(args.mesh)
    os.makedirs(args.out, exist_ok=True)
    ch = Channel(level)
    t0 = time.perf_counter()
    states, U = [], None
    print(f"steady states, c_lambda = 1600, mesh {level} ({ch.model.n} dofs)")
    print(f"{'Re':>6} {'y_min':>10} {'y_max':>10} {'p_mid':>10} {'P':>10} {'D':>10} {'Newton':>6}")
    for re in (150.0, 175.0, 190.0, 195.0, 200.0):
        st = ch.steady(make_parameters(re=re, c_lambda=1600.0, outlet=args.outlet), guess=U)
        U = st.U
        states.append(st)
        o, e = st.observables, st.energy
        print(f"{re:6.1f} {o['y_min']:10.6f} {o['y_max']:10.6f} {o['p_mid']:10.6f} "
              f"{e['P']:10.6f} {e['D']:10.6f} {st.newton['iterations']:6d}")
    fig1 = os.path.join(args.out, "demo_steady.png")
    plot_steady_states(ch, states, fig1)
    print("steady branch through the limit points, Re 195 -> 210")
    branch = trace_branch(ch, make_parameters(re=195.0, outlet=args.outlet), 195.0, 210.0, ds=0.5,
                          out=os.path.join(args.out, "demo_branch.npz"))
    bs = branch_summary(branch)
    for sp in bs["special_points"]:
        print(f"  {sp['kind']} at Re = {sp['re']:.6f} (y_min = {sp['y_min']:.6f})")
    fig2 = plot_branch(branch, os.path.join(args.out, "demo_branch.png"))
    summary = {"mesh": ch.mesh_info(), "states": [steady_summary(ch, s) for s in states],
               "branch": bs, "figures": [fig1, fig2], "total_s": time.perf_counter() - t0}
    path = os.path.join(args.out, "demo.json")
    write_json(path, summary)
    print(f"wrote {fig1}, {fig2} and {path} ({summary['total_s']:.0f} s)")
    return 0


def _branch_row(branch, i, label):
    o = branch.observables
    row = (f"{branch.params[i]:11.5f} {o['y_min'][i]:10.6f} {o['y_max'][i]:10.6f} "
           f"{o['p_mid'][i]:10.6f} {o['P'][i]:10.6f} {i:6d} {branch.step_sizes[i]:9.3g} "
           f"{branch.newton_iterations[i]:6d}  {label:12s}")
    if "unstable_count" in o:
        row += (f" {int(o['unstable_count'][i]):3d} unstable, leading "
                f"{o['mu_real'][i]:+.5f} {o['mu_imag'][i]:+.5f}i")
    return row


def _band(text):
    """'OMEGA_MAX,N' -> (omega_max, n) with validation."""
    try:
        w, n = text.split(",")
        w, n = float(w), int(n)
    except ValueError:
        raise ParameterError(f"band must be OMEGA_MAX,N_TARGETS, e.g. 1.5,3 (got {text!r})") from None
    if not (w >= 0 and n >= 1) or (w > 0 and n < 2):
        raise ParameterError(f"band needs omega_max >= 0 and N_TARGETS >= 1 (>= 2 if omega_max > 0); got {text!r}")
    return (w, n)


def _check_eigen_args(args):
    if args.nev < 1:
        raise ParameterError(f"nev must be >= 1 (got {args.nev})")
    if args.backend not in ("slepc", "arpack"):
        raise ParameterError(f"backend must be slepc or arpack (got {args.backend!r})")
    _band(args.band)


def run_stability(args):
    from .problem import ChannelProblem
    from .stability import spectrum
    par = _params_from(args)
    _check_eigen_args(args)
    if args.branch not in (None, "upper", "intermediate", "lower"):
        raise ParameterError(f"branch must be one of upper, intermediate, lower (got {args.branch!r})")
    ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    from .reach import steady_at
    U, label, _ = steady_at(ch, par, args.branch, log=lambda m: print(m, file=sys.stderr))
    args.branch = label
    sp = spectrum(ChannelProblem(ch, par), U, par.re, nev=args.nev, band=_band(args.band),
                  backend=args.backend)
    verdict = "stable" if sp.stable else f"unstable ({sp.unstable_count} eigenvalues with Re mu > 0)"
    print(f"linear stability, {args.branch} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, "
          f"mesh = {ch.level} ({ch.model.n} dofs), backend {sp.backend}")
    print(f"  band searched: {sp.band}")
    print(f"  {'Re mu':>12} {'Im mu':>12} {'residual':>10}")
    shown = sp.as_list(args.show)
    for e in shown:
        print(f"  {e['real']:+12.6f} {e['imag']:+12.6f} {e['residual']:10.1e}")
    if len(sp.eigenvalues) > len(shown):
        print(f"  ... {len(sp.eigenvalues) - len(shown)} more (all of them in --json)")
    print(f"  verdict: {verdict}; eigen solve {sp.seconds:.1f} s")
    if args.json:
        write_json(args.json, {"eigenvalues": sp.as_list(), "unstable_count": sp.unstable_count,
                               "stable": sp.stable, "branch": args.branch, "band": sp.band,
                               "backend": sp.backend, "params": ch.params_info(par),
                               "mesh": ch.mesh_info(), "observables": ch.observables(U),
                               "seconds": sp.seconds})
    return 0


BRANCH_HEADER = (f"{'Re':>11} {'y_min':>10} {'y_max':>10} {'p_mid':>10} {'P':>10} {'step':>6} "
                 f"{'ds':>9} {'Newton':>6}  branch")


def branch_parameter(args):
    """--param of `branch`, or the one a resumed file was traced in."""
    if args.resume is not None:
        from continuation import Branch
        return Branch.load(args.resume).settings.get("metadata", {}).get("parameter", "re")
    return args.param


def run_branch(args):
    from tqdm import tqdm
    from .branches import branch_labels, branch_summary, trace_branch
    param = branch_parameter(args)
    start = args.start if args.start is not None else (args.re_start if param == "re" else None)
    stop = args.stop if args.stop is not None else (args.re_stop if param == "re" else None)
    if args.resume is None and (start is None or stop is None):
        raise ParameterError("branch needs --start and --stop (--re-start and --re-stop for Re), "
                             "or --resume FILE")
    if param != "re" and args.resume is None and args.re is None:
        raise ParameterError(f"a trace in {param} needs --re (the Reynolds number, > 0)")
    par = _params_from(args, re=(start or 1.0) if param == "re" else args.re)
    ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    out = args.out or args.resume or "branch.npz"
    print(f"steady branch, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, law = {par.law}, "
          f"outlet = {par.outlet}, mesh = {ch.level} ({ch.model.n} dofs); "
          + (f"resuming {args.resume}" if args.resume else f"{param} {start:g} -> {stop:g}")
          + f"; saved to {out} after every point", flush=True)
    print(BRANCH_HEADER.replace("         Re", f"{param:>11}"), flush=True)
    bar = tqdm(desc="continuation", unit="pt", file=sys.stderr, leave=False,
               disable=not sys.stderr.isatty())
    seen = {"n": 0}

    def progress(branch):
        labels = branch_labels(branch)
        for i in range(seen["n"], len(branch)):
            tqdm.write(_branch_row(branch, i, labels[i]))
        seen["n"] = len(branch)
        bar.update(1)
        bar.set_postfix(re=f"{branch.params[-1]:.4f}", folds=len(branch.folds))

    stability = None
    _check_eigen_args(args)
    if args.stability:
        stability = {"nev": args.nev, "band": _band(args.band), "backend": args.backend}
    branch = trace_branch(ch, par, start, stop, ds=args.ds, out=out,
                          resume=args.resume, callback=progress, store_states=args.store,
                          log=lambda m: print(m, file=sys.stderr), stability=stability,
                          param=param, branch=args.branch if param != "re" else None)
    bar.close()
    if seen["n"] == 0:                      # resumed a finished branch: show it all
        progress(branch)
    summary = branch_summary(branch)
    print(f"stopped: {branch.stop_reason}")
    for sp in summary["special_points"]:
        extra = (f"  omega = {sp['omega']:.6f}  period = {sp['period']:.4f}  |Re mu| = "
                 f"{abs(sp['mu_real']):.1e}  stability {sp['stability']} ({sp['branch']} branch)"
                 if sp["kind"] == "hopf" else "")
        print(f"  {sp['kind']:5s} {param} = {sp[param]:.6f}  y_min = {sp['y_min']:.6f}  "
              f"y_max = {sp['y_max']:.6f}  p_mid = {sp['p_mid']:.6f}{extra}")
    if stability is not None or "eigen_band" in summary["statistics"]:
        print(f"  eigenvalues searched: {summary['statistics'].get('eigen_band')}")
    st = summary["statistics"]
    print(f"  {st.get('accepted_steps', 0)} steps, {st.get('newton_iterations', 0)} Newton iterations, "
          f"{st.get('factorizations', 0)} factorisations "
          f"({st['factorizations_per_step']:.2f} per step), {st.get('wall_time', 0):.1f} s")
    if args.json:
        write_json(args.json, summary)
    return 0


def run_plot(args):
    from .plotting import plot_file
    path = plot_file(args.file, args.out)
    print(f"wrote {path}")
    return 0


def run_cycle(args):
    from tqdm import tqdm
    from .cycles import run_cycle as integrate_cycle
    if args.resume is None and args.re is None:
        raise ParameterError("cycle needs --re (or --resume FILE)")
    if args.resume is not None:
        meta = json.loads(open(f"{args.resume}.meta.json").read())
        p = meta["params"]
        par = parameters_from_info(p)
        ch = Channel(check_level(meta["mesh"]))
    else:
        par = _params_from(args)
        if args.branch not in ("upper", "lower"):
            raise ParameterError(f"branch must be upper or lower (got {args.branch!r})")
        ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    bar = tqdm(desc="time steps", unit="step", file=sys.stderr, disable=not sys.stderr.isatty())

    def progress(info):
        bar.update(1)
        bar.set_postfix(t=f"{info['t']:.3f}")

    summary, result = integrate_cycle(ch, par, branch=args.branch, start=args.start, dt=args.dt,
                                      periods=args.periods, t_end=args.t_end, out=args.out,
                                      resume=args.resume, callback=progress,
                                      log=lambda m: print(m, file=sys.stderr))
    bar.close()
    s = summary
    rows = [("state", s["state"]), ("stop reason", s["stop_reason"]), ("cycles", s["cycles"]),
            ("period", s["period"]), ("amplitude of p_mid", s["amplitude_p_mid"]),
            ("mean p_mid", s["mean_p_mid"]),
            ("steady p_mid", s["steady_p_mid"]), ("final p_mid", ch.observables(result.U)["p_mid"]),
            ("steps", s["steps"]), ("dt", s["dt"])]
    for kind in ("steady", "average", "excess"):
        for k, v in s["energy"].get(kind, {}).items():
            rows.append((f"{k} ({kind})", v))
    rows += [("time per step s", s["timing"]["per_step_s"]), ("total s", s["timing"]["total_s"])]
    _print_table(f"unsteady run, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, {s['branch']} branch, "
                 f"start {s['start']}, mesh {ch.level}", [r for r in rows if r[1] is not None])
    if args.json:
        write_json(args.json, s)
    return 0
