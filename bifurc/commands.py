"""What the `bifurc` subcommands do (argument parsing lives in cli.py)."""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager

import numpy as np

from .channel import Channel, channel_of
from .params import (ParameterError, RunFailed, RunInterrupted, check_level, check_positive,
                     make_parameters, parameters_from_info)
from .resolution import check_eigenvalues, check_hopf, format_hopf_check, resolution_note, validity
from .resume_check import model_record, refuse_contradictions
from .storage import save_state, write_json

# What the commands print (see cli.py): result tables on stdout, flushed row by row where a
# row is one computed point (branch, demo); all other progress lines (steady paths, eigen
# solves, periods of a time integration) one line each on stderr.  A numerical failure
# raises RunFailed with one line: what failed, where, and which file holds what was computed.
NUMERICAL_FAILURES = (RuntimeError, ArithmeticError, np.linalg.LinAlgError, MemoryError)


def first_line(err):
    text = str(err).strip()
    return text.splitlines()[0].strip() if text else type(err).__name__


def note(message):
    """A progress line on stderr, at once (also when stderr is a file or a pipe)."""
    print(message, file=sys.stderr, flush=True)


@contextmanager
def failure_names(what, saved=lambda: "nothing was saved"):
    """Numerical failures inside become RunFailed("{what}: {error}; {saved()}") and Ctrl-C
    RunInterrupted("{saved()}"); `what` and `saved` may be callables (asked at the failure:
    where the run got to, what the files hold by then)."""
    try:
        yield
    except (RunFailed, RunInterrupted):
        raise
    except KeyboardInterrupt:
        raise RunInterrupted(saved()) from None
    except NUMERICAL_FAILURES as err:
        where = what() if callable(what) else what
        raise RunFailed(f"{where}: {type(err).__name__}: {first_line(err)}; {saved()}") from err


@contextmanager
def keep_last_state(ch, args):
    """A path to a steady state that gave up (bifurc.reach: a ParameterError with .last_state)
    saves its last state, beside --json (FILE.last.npz) or as steady_last.npz, and says so."""
    try:
        yield
    except ParameterError as err:
        last = getattr(err, "last_state", None)
        if last is None:
            raise
        U, at = last
        path = (os.path.splitext(args.json)[0] if args.json else "steady") + "_last.npz"
        save_state(path, U, {"what": "last state of the path to a steady state", "error": str(err),
                             "params": ch.params_info(at), "mesh": ch.mesh_info()})
        raise ParameterError(f"{err}; the path's last state (Re = {at.re:.7g}, p_e = {at.p_e:g}) "
                             f"is saved in {path}") from None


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
                           wall_damping=getattr(args, "wall_damping", 0.0),
                           outside_range=getattr(args, "outside_range", False))


def run_mesh(args):
    ch = Channel(check_level(args.level))
    info = ch.mesh_info()
    _print_table(f"mesh level {args.level}", [
        ("triangles", info["triangles"]), ("nodes (vertices)", info["nodes"]),
        ("P2 velocity nodes", info["velocity_nodes"]), ("P1 pressure nodes", info["pressure_nodes"]),
        ("beam elements", info["beam_elements"]), ("dofs (unknowns)", info["dofs"]),
        ("smallest element size", info["smallest_element"])])
    if args.vtk:
        try:
            ch.cmesh.mesh.save(args.vtk)
        except Exception as err:    # meshio: unknown extension; OSError: the path
            raise ParameterError(f"--vtk {args.vtk}: cannot write the mesh there ({first_line(err)}; "
                                 f"use .vtu, .vtk or .xdmf)") from None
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
    with keep_last_state(ch, args), failure_names(
            f"steady state at Re = {par.re:g}, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, "
            f"mesh {level}" + (f", {args.branch} branch" if args.branch else "")):
        st = ch.steady(par, log=note, branch=args.branch)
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
    par0 = make_parameters(re=195.0, c_lambda=1600.0, outlet=args.outlet)
    os.makedirs(args.out, exist_ok=True)
    ch = Channel(level)
    t0 = time.perf_counter()
    states, U = [], None
    print(f"steady states, c_lambda = 1600, mesh {level} ({ch.model.n} dofs)")
    print(f"{'Re':>6} {'y_min':>10} {'y_max':>10} {'p_mid':>10} {'P':>10} {'D':>10} {'Newton':>6}", flush=True)
    for re in (150.0, 175.0, 190.0, 195.0, 200.0):
        with failure_names(f"demo: steady state at Re = {re:g}, c_lambda = 1600, mesh {level}",
                           lambda: "nothing was saved yet"):
            st = ch.steady(par0.replace(re=re), guess=U)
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
    rows = _BranchRows()
    with failure_names(lambda: f"demo: continuation in Re {rows.where()}",
                       lambda: _branch_saved(out, t0, resume_with="bifurc branch --resume")):
        branch = trace_branch(ch, par0, 195.0, 210.0, ds=0.5, out=out, callback=rows)
    rows(branch)
    _check_finished(branch, "re", 210.0, out)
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
    if not (0 <= w < 1e6 and 1 <= n <= 50) or (w > 0 and n < 2):
        raise ParameterError(f"band needs 0 <= omega_max < 1e6 and N_TARGETS in [1, 50] (>= 2 if "
                             f"omega_max > 0); got {text!r}")
    return (w, n)


def _check_eigen_args(args):
    if not 1 <= args.nev <= 200:
        raise ParameterError(f"nev must be in [1, 200] (got {args.nev})")
    if args.backend not in ("slepc", "arpack"):
        raise ParameterError(f"backend must be slepc or arpack (got {args.backend!r})")
    _band(args.band)


def run_stability(args):
    from .problem import ChannelProblem
    from .reach import steady_at
    from .stability import DEFAULT_STRATEGY, spectrum
    par = _params_from(args)
    _check_eigen_args(args)
    if args.branch not in (None, "upper", "intermediate", "lower"):
        raise ParameterError(f"branch must be one of upper, intermediate, lower (got {args.branch!r})")
    ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    where = f"Re = {par.re:g}, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, mesh {ch.level}"
    with keep_last_state(ch, args), failure_names(
            f"steady state at {where}" + (f", {args.branch} branch" if args.branch else "")):
        U, label, _ = steady_at(ch, par, args.branch, log=note)
    args.branch = label
    record = {"branch": label, "params": ch.params_info(par), "mesh": ch.mesh_info(),
              "observables": ch.observables(U)}
    w, n = _band(args.band)
    note(f"eigen solve: band 0 <= Im mu <= {w:g}, at least {args.nev} eigenvalues per shift "
         f"(strategy {DEFAULT_STRATEGY}), {ch.model.n} dofs ...")

    def saved():
        if not args.json:
            return "nothing was saved"
        write_json(args.json, {**record, "eigenvalues": None, "eigen_solve": "failed"})
        return f"the steady state is saved in {args.json}"
    with failure_names(f"eigen solve at {where}, {label} branch (band {args.band}, nev {args.nev}, "
                       f"backend {args.backend})", saved):
        sp = spectrum(ChannelProblem(ch, par), U, par.re, nev=args.nev, band=(w, n),
                      backend=args.backend)
    note(f"eigen solve done: {len(sp.eigenvalues)} eigenvalues in {sp.seconds:.1f} s")
    verdict = "stable" if sp.stable else f"unstable ({sp.unstable_count} eigenvalues with Re mu > 0)"
    print(f"linear stability, {args.branch} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, "
          f"mesh = {ch.level} ({ch.model.n} dofs), backend {sp.backend}")
    print(f"  band searched: {sp.band}")
    print(f"  {'Re mu':>12} {'Im mu':>12} {'residual':>10}  solved for")
    shown = sp.as_list(max(args.show, 0))
    for e in shown:
        print(f"  {e['real']:+12.6f} {e['imag']:+12.6f} {e['residual']:10.1e}  "
              f"{'1e-10 (in the strip)' if e['strict'] else 'the sign of Re mu (off the strip)'}")
    if len(sp.eigenvalues) > len(shown):
        print(f"  ... {len(sp.eigenvalues) - len(shown)} more (all of them in --json)")
    print(f"  verdict: {verdict}; eigen solve {sp.seconds:.1f} s")
    resolution = resolution_record(ch, "eigenvalues")
    if getattr(args, "check_resolution", False):
        with failure_names(f"--check-resolution of the eigenvalues at {where}", saved):
            check = check_eigenvalues(ch, par, U, sp.eigenvalues, log=note)
        resolution["check"] = check
        for row in check["eigenvalues"]:
            print(f"  resolution check on {check['rung']} ({check['dofs']} dofs): "
                  f"{row['mu'][0]:+.6f}{row['mu'][1]:+.6f}i -> {row['rung_mu'][0]:+.6f}"
                  f"{row['rung_mu'][1]:+.6f}i (d Re mu {row['d_real']:+.2e}, d Im mu {row['d_imag']:+.2e})")
    if getattr(args, "hopf", False):
        with failure_names(f"--hopf at {where}", saved):
            record["hopf"] = nearest_hopf(ch, par, U, sp.eigenvalues)
        _print_nearest_hopf(record["hopf"])
    if args.json:
        write_json(args.json, {"eigenvalues": sp.as_list(), "unstable_count": sp.unstable_count,
                               "stable": sp.stable, "band": sp.band, "backend": sp.backend,
                               "seconds": sp.seconds, **record, "resolution": resolution})
    return 0


def nearest_hopf(ch, par, U, eigenvalues):
    """The Hopf point of the complex pair nearest the axis, by Newton on the Hopf system in
    Re from U (bifurc.resolution.relocate_hopf), with its normal form (crossings.lyapunov_data):
    a JSON-ready dict, or {"lost": why}."""
    from .crossings import lyapunov_data
    from .problem import ChannelProblem
    from .resolution import relocate_hopf
    lam = np.asarray(eigenvalues, dtype=complex)
    pairs = lam[lam.imag > 1e-6]
    if pairs.size == 0:
        return {"lost": "no complex eigenvalue in the band searched"}
    mu = pairs[np.argmin(np.abs(pairs.real))]
    h = relocate_hopf(ch, par, U, par.re, float(mu.imag), log=note)
    if "lost" in h:
        return {"from_eigenvalue": [float(mu.real), float(mu.imag)], **h}
    at = par.replace(re=float(h["re"]))
    form = lyapunov_data(ChannelProblem(ch, at, energy=False), h["u"], float(h["re"]),
                         float(h["omega"]), h["phi"])
    return {"from_eigenvalue": [float(mu.real), float(mu.imag)], "re": float(h["re"]),
            "omega": float(h["omega"]), "newton_iterations": h["newton_iterations"], **form}


def _print_nearest_hopf(h):
    if "lost" in h:
        print(f"  nearest Hopf point: not located ({h['lost']})")
        return
    mu = h["from_eigenvalue"]
    text = (f"  nearest Hopf point (from {mu[0]:+.6f}{mu[1]:+.6f}i): Re = {h['re']:.6f}, "
            f"omega = {h['omega']:.6f}")
    if "l1" in h:
        text += (f"; l1 = {h['l1']:.6e} ({h['criticality']}), cycles Re - Re_0 = "
                 f"{h['law']:+.4g} A^2")
    else:
        text += f"; no normal form ({h.get('lyapunov_error')})"
    print(text)


def resolution_record(ch, what):
    """The level's validity entry for the JSON; its note, if any, printed once (stdout)."""
    text = resolution_note(ch.level, what)
    if text:
        print(text, flush=True)
    return {"level": ch.level, "validity": validity(ch.level), "note": text}


def check_branch_hopf_points(ch, par, branch, summary):
    """--check-resolution of a branch: every located Hopf point relocated on the next rung."""
    rows = []
    hopf = [sp for sp in branch.special_points if sp.kind == "hopf"]
    if any(sp.state is None for sp in hopf):
        note("--check-resolution: Hopf points without a stored state (--store none) are not checked")
    hopf = [sp for sp in hopf if sp.state is not None]
    for sp in hopf:
        row = check_hopf(ch, par, sp.state, sp.param, sp.data["omega"], log=note)
        print(format_hopf_check(row), flush=True)
        rows.append(row)
    summary.setdefault("resolution", {})["check"] = rows
    return rows


BRANCH_HEADER = (f"{'Re':>11} {'y_min':>10} {'y_max':>10} {'p_mid':>10} {'P':>10} {'step':>6} "
                 f"{'ds':>9} {'Newton':>6}  branch")


class _BranchRows:
    """Continuation callback: the table row of every new point, on stdout at once."""

    def __init__(self, param="re"):
        self.param, self.n, self.last = param, 0, None

    def __call__(self, branch):
        from .branches import branch_labels
        labels = branch_labels(branch)
        for i in range(self.n, len(branch)):
            print(_branch_row(branch, i, labels[i]), flush=True)
        self.n = len(branch)
        if len(branch):
            self.last = (branch.params[-1], labels[-1])

    def where(self):
        if self.last is None:
            return "at its start point"
        return f"after {self.param} = {self.last[0]:.6g} ({self.last[1]} branch, point {self.n - 1})"


def _branch_saved(path, since, resume_with="--resume"):
    """What the branch file at `path` holds, for a failure message (nothing if it was not
    written since the time.perf_counter() value `since`; None: it is a resumed file), and
    how to resume it when the engine can (an interrupted trace)."""
    from continuation import Branch
    try:
        started = time.time() - (time.perf_counter() - since) if since is not None else None
        if started is not None and os.path.getmtime(path) < started - 1.0:   # an older run's
            return "nothing was saved"
        b = Branch.load(path)
    except Exception:
        return "nothing was saved"
    hint = f" (resume with {resume_with} {path})" if b.stop_reason.startswith("interrupted") else ""
    return f"the {len(b)} points computed are saved in {path}{hint}"


def _check_finished(branch, param, stop, out):
    """A trace that ended before its stop value (steps failed down to ds_min, max_steps) is
    a continuation failure: RunFailed naming where and the file."""
    from .branches import branch_labels
    reason = branch.stop_reason
    if not (reason.startswith("step failed") or reason.startswith("max_steps")):
        return
    where = f"{param} = {branch.params[-1]:.6g} ({branch_labels(branch)[-1]} branch)"
    raise RunFailed(f"continuation in {param} stopped at {where} before {param} = {stop:g}: "
                    f"{first_line(reason)}; the {len(branch)} points computed are saved in {out} "
                    f"(a smaller --ds may pass)")


def _branch_setup(args):
    """(param, start, stop, par, channel, out) of a new or resumed trace, after every check."""
    from .branches import check_range
    from .resume_check import branch_record, load_branch_file
    _check_eigen_args(args)
    if args.store not in ("special", "all", "none"):
        raise ParameterError(f"store must be special, all or none (got {args.store!r})")
    if args.resume is not None:
        saved = load_branch_file(args.resume)
        refuse_contradictions(args, branch_record(saved), normalize={"band": _band})
        meta = saved.settings["metadata"]
        par = parameters_from_info(meta["params"])
        ch = channel_of(meta, par)
        rec = branch_record(saved)
        return meta.get("parameter", "re"), rec["start"], rec["stop"], par, ch, args.resume
    param = args.param
    start = args.start if args.start is not None else (args.re_start if param == "re" else None)
    stop = args.stop if args.stop is not None else (args.re_stop if param == "re" else None)
    if start is None or stop is None:
        raise ParameterError("branch needs --start and --stop (--re-start and --re-stop for Re), "
                             "or --resume FILE")
    if param != "re" and args.re is None:
        raise ParameterError(f"a trace in {param} needs --re (the Reynolds number, > 0)")
    check_range(param, start, stop, outside_range=args.outside_range)
    if not check_positive("ds", args.ds) >= 1e-5:
        raise ParameterError(f"ds must be >= 1e-05, the smallest step (got {args.ds!r})")
    par = _params_from(args, re=start if param == "re" else args.re)
    if param != "re":
        par = par.replace(**{param: float(start)})
    ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    return param, start, stop, par, ch, args.out or "branch.npz"


def run_branch(args):
    from .branches import branch_summary, trace_branch
    param, start, stop, par, ch, out = _branch_setup(args)
    t0 = time.perf_counter()
    print(f"steady branch, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, law = {par.law}, "
          f"outlet = {par.outlet}, mesh = {ch.level} ({ch.model.n} dofs); "
          + (f"resuming {args.resume}" if args.resume else f"{param} {start:g} -> {stop:g}")
          + f"; saved to {out} after every point", flush=True)
    print(BRANCH_HEADER.replace("         Re", f"{param:>11}"), flush=True)
    rows = _BranchRows(param)
    stability = None
    if args.stability:
        stability = {"nev": args.nev, "band": _band(args.band), "backend": args.backend}
    with failure_names(lambda: f"continuation in {param} {rows.where()}",
                       lambda: _branch_saved(out, None if args.resume else t0)):
        branch = trace_branch(ch, par, start, stop, ds=args.ds, out=out,
                              resume=args.resume, callback=rows, store_states=args.store,
                              log=note, stability=stability, param=param,
                              branch=args.branch if param != "re" else None)
    rows(branch)                      # a resumed finished branch: all of it
    summary = branch_summary(branch)
    print(f"stopped: {branch.stop_reason}")
    for sp in summary["special_points"]:
        extra = (f"  omega = {sp['omega']:.6f}  period = {sp['period']:.4f}  |Re mu| = "
                 f"{abs(sp['mu_real']):.1e}  stability {sp['stability']} ({sp['branch']} branch)"
                 + (f"  l1 = {sp['l1']:+.4g} ({sp['criticality']}; cycles Re - Re_H = "
                    f"{sp['law']:+.4g} A^2)" if "l1" in sp else "")
                 if sp["kind"] == "hopf" else "")
        print(f"  {sp['kind']:5s} {param} = {sp[param]:.6f}  y_min = {sp['y_min']:.6f}  "
              f"y_max = {sp['y_max']:.6f}  p_mid = {sp['p_mid']:.6f}{extra}")
    if stability is not None or "eigen_band" in summary["statistics"]:
        print(f"  eigenvalues searched: {summary['statistics'].get('eigen_band')}")
        summary["resolution"] = resolution_record(ch, "eigenvalues and Hopf points")
        if getattr(args, "check_resolution", False) and param != "re":
            note(f"--check-resolution: the Hopf points of a trace in {param} are not relocated "
                 "(the check solves the Hopf system in Re)")
        elif getattr(args, "check_resolution", False):
            with failure_names("--check-resolution of the Hopf points",
                               lambda: _branch_saved(out, None if args.resume else t0)):
                check_branch_hopf_points(ch, par, branch, summary)
    st = summary["statistics"]
    print(f"  {st.get('accepted_steps', 0)} steps, {st.get('newton_iterations', 0)} Newton iterations, "
          f"{st.get('factorizations', 0)} factorisations "
          f"({st['factorizations_per_step']:.2f} per step), {st.get('wall_time', 0):.1f} s")
    if args.json:
        write_json(args.json, summary)
    _check_finished(branch, param, stop, out)
    return 0


def run_plot(args):
    from .plotting import plot_file
    if not os.path.isfile(args.file):
        raise ParameterError(f"plot: no such file {args.file}")
    try:
        path = plot_file(args.file, args.out)
    except Exception as err:        # unreadable file, another kind of file, bad --out
        why = "not a numpy .npz file" if "pickled" in str(err) else first_line(err)[:160]
        raise ParameterError(f"plot: cannot plot {args.file} (a branch file, cycle checkpoint, "
                             f"orbit file or curves file is needed): {type(err).__name__}: {why}") from None
    print(f"wrote {path}")
    return 0
