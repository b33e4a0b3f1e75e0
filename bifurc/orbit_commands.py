"""`bifurc orbit`: a limit cycle of the channel converged as a periodic orbit (solvers/orbits.py).

    bifurc orbit --re RE --c-lambda CL [--branch lower] [--from-hopf] [--continue-to RE2] [--ds DS]
                 [--grow-to A] [--from-orbit FILE [--orbit-index K]] [--steps N] [--amplitude A]
                 [--omega W] [--multipliers K] [--multiplier-radius R] [--mesh L] [--out F] [--json F]
    bifurc orbit --resume F [--json F2]

The steady state at RE on the branch and its leading complex eigenpair (ARPACK, band
--band; with --omega the pair nearest i W) give the start: with --from-hopf the cycle of amplitude A along the eigenvector is
solved with Re free (and again at A/2: the amplitude law Re - Re_0 = a A^2 and the radial
multiplier give the criticality); without it, the guess U + A Re(phi), T = 2 pi / omega is
solved at fixed RE.  --continue-to continues the cycle family in Re (first step --ds).  Every
converged orbit gets a row: Re, T, p_mid mean and amplitude, leading multipliers, and the
period averages of the energy rates with their excess over the steady state at the same Re
(bifurc.orbits.orbit_energy); --json and --out are rewritten after each orbit.  With
--continue-to and --out F the family is checkpointed after every point in F's stem + .family.npz
(solvers.orbit_events.save_family: the continuation's state, plus the number of rows of F it
covers, the special points found and the last steady state); `--resume F` continues it with
the run's settings (an option given with it must agree with them, else exit 2 naming the
difference) and gives the uninterrupted run's family.  A kill loses at most the point in
progress.  Units: all dimensionless.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from .params import ParameterError, check_level

__all__ = ["add_orbit_command", "run_orbit"]


def add_orbit_command(sub):
    from .cli import _model_args
    p = sub.add_parser("orbit", help="a limit cycle as a periodic orbit: Newton on the BDF2 period "
                       "map, Floquet multipliers, Hopf start, continuation in Re")
    p.add_argument("--branch", default="lower", help="steady branch: upper, intermediate or lower (default)")
    p.add_argument("--from-hopf", action="store_true", help="amplitude fixed, Re free (Hopf start)")
    p.add_argument("--continue-to", type=float, metavar="RE2", help="continue the family to Re = RE2")
    p.add_argument("--steps", type=int, default=100, help="BDF2 steps per period (>= 10; default 100)")
    p.add_argument("--amplitude", type=float, default=0.05, help="start amplitude along the unit "
                   "eigenvector (> 0; default 0.05)")
    p.add_argument("--tol", type=float, default=1e-8, help="tolerance on max|Phi(U0) - U0| (default 1e-8)")
    p.add_argument("--ds", type=float, default=1.0, help="first arclength step of the family (> 0; "
                   "about the first step in Re; up to 4 ds later; default 1)")
    p.add_argument("--grow-to", type=float, metavar="A_MAX", help="after the Hopf start, cycles at "
                   "amplitudes 2A, 4A, ... up to A_MAX (Re free) before the family in Re (> amplitude)")
    p.add_argument("--from-orbit", metavar="FILE", help="instead of the Hopf start, continue from the "
                   "first orbit of FILE (an --out file of a --from-hopf run at the same settings)")
    p.add_argument("--orbit-index", type=int, metavar="K", help="with --from-orbit: converge orbit K "
                   "of FILE (any orbit file at the same --steps) at its own Re and continue from it "
                   "(0-based; no Hopf start needed)")
    p.add_argument("--omega", type=float, help="start from the complex eigenvalue whose imaginary part "
                   "is nearest OMEGA (> 0; default: the one with the largest real part)")
    p.add_argument("--multipliers", type=int, default=12, metavar="K", help="Floquet multipliers "
                   "computed first (ARPACK, modulus descending; >= 2; default 12)")
    p.add_argument("--multiplier-radius", type=float, default=0.5, metavar="R", help="then double "
                   "their number (up to 48) until the smallest computed |mu| < R, so that every "
                   "multiplier outside radius R, the trivial one included, is known and no crossing "
                   "of the unit circle is hidden (0 < R < 1; 0: exactly K; default 0.5)")
    p.add_argument("--band", default="2,5", help="OMEGA_MAX,N eigenvalue targets (default 2,5)")
    p.add_argument("--out", metavar="FILE", help="orbit file (npz, kind orbit: per orbit the traces over "
                   "one period, wall samples, multipliers; `bifurc plot FILE`), rewritten after every orbit; "
                   "with --continue-to also the family checkpoint FILE-stem.family.npz")
    p.add_argument("--resume", metavar="FILE", help="continue the family of the run whose --out was FILE "
                   "(from its checkpoint, with that run's settings)")
    _model_args(p, re_required=False)
    p.add_argument("--re", type=float, help="Reynolds number of the steady state at the start (> 0)")
    p.set_defaults(run=run_orbit)
    return p


def _mu_text(row, k=4):
    return ", ".join(f"{m['real']:+.5f}{m['imag']:+.5f}i" for m in row["multipliers"][:k])


def _print_orbit(row):
    e = row["energy"]
    print(f"  {row['kind']}: Re = {row['p']:.6f}, T = {row['T']:.6f}, p_mid = {row['p_mid_mean']:.6f} "
          f"+- {row['p_mid_amplitude']:.4e} (steady {row['steady_p_mid']:.6f}), |mu_1 - 1| = "
          f"{row['trivial_error']:.1e}, {'stable' if row['stable'] else 'unstable'}", flush=True)
    print(f"    multipliers ({row['n_multipliers']} computed, smallest |mu| "
          f"{row['smallest_multiplier_abs']:.3f}): {_mu_text(row)}")
    print(f"    energy averages P {e['average']['P']:.6f} F {e['average']['F']:.6f} D {e['average']['D']:.6f}; "
          f"excess P {e['excess']['P']:+.4e} F {e['excess']['F']:+.4e} D {e['excess']['D']:+.4e}; "
          f"balance of averages {e['average_balance']:+.1e}")
    c = row["cost"]
    if c is not None:
        print(f"    cost: {c['lu_equivalents']} LU, {c['solves']} solves, {c['gmres_iterations']} GMRES "
              f"iterations, {c['period_maps']} period maps ({c['seconds']:.1f} s)", flush=True)


def _print_table(rows):
    print(f"{'Re':>11} {'T':>9} {'amp p_mid':>10} {'|mu2|':>8} {'mu2':>19} {'mu3':>19} {'stable':>6} "
          f"{'excess P':>11} {'excess F':>11} {'excess D':>11}")
    for r in rows:
        mu = [m for m in r["multipliers"] if abs(complex(m["real"], m["imag"]) - 1) > r["trivial_error"]]
        txt = [f"{m['real']:+.5f}{m['imag']:+.5f}i" for m in mu[:2]] + ["", ""]
        x = r["energy"]["excess"]
        print(f"{r['p']:11.5f} {r['T']:9.5f} {r['p_mid_amplitude']:10.4e} {mu[0]['abs'] if mu else float('nan'):8.5f} "
              f"{txt[0]:>19} {txt[1]:>19} {str(r['stable']):>6} {x['P']:+11.4e} {x['F']:+11.4e} {x['D']:+11.4e}")


def _special_row(d):
    """JSON view of a special point of the family (solvers.orbit_family.continue_orbits): kind,
    Re, T, arclength, bracketing points, leading multipliers, refined (an orbit was converged
    there) and the test function |mu| - 1 of the crossing multiplier (None at a fold)."""
    from solvers.orbit_events import crossing_value
    mu = d.get("multipliers")
    row = {k: v for k, v in d.items() if k not in ("orbit", "multipliers")}
    row["multipliers"] = [[float(z.real), float(z.imag)] for z in (mu if mu is not None else [])]
    row["refined"] = d.get("orbit") is not None
    row["test_function"] = (crossing_value(np.asarray(mu), d["kind"])
                            if mu is not None and d["kind"] in ("period_doubling", "neimark_sacker") else None)
    return row


def _multiplier_options(args):
    """solve_orbit's multiplier options from --multipliers and --multiplier-radius."""
    return dict(n_multipliers=args.multipliers, multiplier_radius=args.multiplier_radius or None)


def _orbit_from_file(args, problem, progress):
    """Orbit K of an --out file, converged again at its own Re (fixed) from its U0 and T."""
    from .orbits import channel_orbit
    with np.load(args.from_orbit, allow_pickle=False) as f:
        meta, U0s, Ts, ps = json.loads(str(f["meta"])), f["U0"], f["T"], f["p"]
    k = args.orbit_index
    if not 0 <= k < len(Ts):
        raise ParameterError(f"orbit-index must be in [0, {len(Ts) - 1}] for {args.from_orbit} (got {k})")
    if meta["steps"] != args.steps:
        raise ParameterError(f"from-orbit: {args.from_orbit} has --steps {meta['steps']}, not {args.steps}")
    if U0s.shape[1] != problem.model.n:
        raise ParameterError(f"from-orbit: {args.from_orbit} has {U0s.shape[1]} unknowns, the mesh "
                             f"{problem.model.n}: another --mesh")
    print(f"  from {args.from_orbit}, orbit {k}: Re = {ps[k]:.6f}, T = {Ts[k]:.6f}")
    return channel_orbit(problem, U0s[k], float(Ts[k]), float(ps[k]), N=args.steps, tol=args.tol,
                         callback=progress, **_multiplier_options(args))


# the `orbit` options a family checkpoint records (with the model's); a resume takes them from it
RECORDED = ("branch", "from_hopf", "continue_to", "steps", "amplitude", "tol", "ds", "grow_to", "from_orbit",
            "orbit_index", "omega", "multipliers", "multiplier_radius", "band")


def orbit_record(args, params_info, mesh):
    """{dest: value} of the options a family checkpoint records: the model's (params_info of the
    start's steady state, mesh level) and RECORDED."""
    from .resume_check import model_record
    return {**model_record(params_info, mesh), **{k: getattr(args, k) for k in RECORDED}}


def _check_args(args):
    if args.re is None:
        raise ParameterError("orbit needs --re (or --resume FILE)")
    if args.steps < 10:
        raise ParameterError(f"steps must be >= 10 (got {args.steps})")
    if not args.amplitude > 0:
        raise ParameterError(f"amplitude must be > 0 (got {args.amplitude})")
    if args.continue_to is not None and not args.continue_to > 0:
        raise ParameterError(f"continue-to must be > 0 (got {args.continue_to})")
    if args.multipliers < 2:
        raise ParameterError(f"multipliers must be >= 2 (got {args.multipliers})")
    if not 0 <= args.multiplier_radius < 1:
        raise ParameterError(f"multiplier-radius must be in [0, 1) (got {args.multiplier_radius})")
    if not args.ds > 0:
        raise ParameterError(f"ds must be > 0 (got {args.ds})")
    if args.grow_to is not None and not args.grow_to > args.amplitude:
        raise ParameterError(f"grow-to must be > amplitude = {args.amplitude} (got {args.grow_to})")
    if args.omega is not None and not args.omega > 0:
        raise ParameterError(f"omega must be > 0 (got {args.omega})")
    if args.orbit_index is not None and (not args.from_orbit or args.orbit_index < 0):
        raise ParameterError(f"orbit-index needs --from-orbit and must be >= 0 (got {args.orbit_index})")


class _OrbitRun:
    """The rows of a run and its files: the orbit file --out and --json, rewritten after every
    orbit (`out` is the JSON summary; its "orbits" list is the rows)."""

    def __init__(self, args, channel, problem, out, U_steady, series=(), U0s=(), walls=()):
        self.args, self.ch, self.problem, self.out = args, channel, problem, out
        self.rows, self.series, self.U0s, self.walls = out["orbits"], list(series), list(U0s), list(walls)
        self.steady = [U_steady]       # the steady state at the last orbit's p: the next Newton guess

    def record(self, traj, multipliers, kind, cost):
        from .cycles import ChannelDAE
        from .orbits import describe_orbit, steady_near
        parp = self.problem.par(traj.p)
        self.steady.append(steady_near(self.ch, parp, self.steady[-1]))
        row, s = describe_orbit(self.ch, parp, traj, multipliers, self.steady[-1])
        row.update(kind=kind, cost=cost)
        self.rows.append(row)
        self.series.append(s)
        self.U0s.append(traj.states[0])
        self.walls.append(ChannelDAE(self.ch, parp).wall(self.steady[-1]))
        _print_orbit(row)
        self.write()

    def write(self):
        from .orbits import save_orbits
        from .storage import write_json
        if self.args.out:
            save_orbits(self.args.out, self.ch, self.rows, self.series, self.U0s, self.walls, self.out)
        if self.args.json:
            write_json(self.args.json, self.out)


def run_orbit(args):
    if args.resume is not None:
        return _resume_orbit(args)
    from .channel import Channel
    from .commands import _band, _params_from
    from .orbits import (ChannelOrbitProblem, channel_cycle_from_hopf, channel_orbit, grow_from_hopf,
                         hopf_point_from_spectrum, measure_lu, orbit_cost)
    from .problem import ChannelProblem
    from .reach import steady_at
    from .stability import spectrum
    _check_args(args)
    par = _params_from(args)
    ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    log = lambda m: print(m, file=sys.stderr)
    U, label, _ = steady_at(ch, par, args.branch, log=log)
    sp = spectrum(ChannelProblem(ch, par), U, par.re, band=_band(args.band), backend="arpack")
    problem = ChannelOrbitProblem(ch, par)
    hopf, lam = hopf_point_from_spectrum(U, par.re, sp, args.omega)
    lu = measure_lu(problem, U, par.re, args.steps)
    print(f"periodic orbit, {label} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, mesh {ch.level} "
          f"({ch.model.n} dofs), {args.steps} BDF2 steps per period")
    print(f"  leading complex eigenvalue {lam.real:+.6f} {lam.imag:+.6f}i (T = 2 pi / omega = "
          f"{2 * np.pi / lam.imag:.5f}); one LU of the step matrix {lu['lu_seconds']:.2f} s, one solve "
          f"{lu['solve_seconds']:.3f} s")
    out = {"params": ch.params_info(par), "mesh": ch.mesh_info(), "branch": label,
           "eigenvalue": [float(lam.real), float(lam.imag)], "steps": args.steps, "lu": lu,
           "multiplier_options": {"initial": args.multipliers, "radius": args.multiplier_radius or None,
                                  "max": 48}, "orbits": []}
    run = _OrbitRun(args, ch, problem, out, U)
    mopts = _multiplier_options(args)
    t0 = time.perf_counter()
    points, orbit = None, None
    if args.from_orbit and args.orbit_index is not None:
        orbit = _orbit_from_file(args, problem, _progress)
    elif args.from_orbit:
        from types import SimpleNamespace
        with np.load(args.from_orbit, allow_pickle=False) as f:
            meta, U_file, T_file = json.loads(str(f["meta"])), f["U0"][0], float(f["T"][0])
        if "hopf_start" not in meta or meta["steps"] != args.steps:
            raise ParameterError(f"from-orbit: {args.from_orbit} is not a --from-hopf run with "
                                 f"--steps {args.steps}")
        hs = meta["hopf_start"]
        out["hopf_start"] = {**hs, "file": args.from_orbit}
        points = list(zip(hs["amplitudes"][::-1], hs["re"][::-1]))
        orbit = SimpleNamespace(U0=U_file, T=T_file, p=hs["re"][0])
        print(f"  from {args.from_orbit}: Re = {orbit.p:.6f}, T = {T_file:.6f}, amplitude {points[-1][0]:g}; "
              f"Hopf start {hs['criticality']}, Re_0 = {hs['re_hopf_estimate']:.6g}")
    elif args.from_hopf:
        start, _, seconds = channel_cycle_from_hopf(problem, U, par.re, sp, N=args.steps,
                                                    amplitude=args.amplitude, tol=args.tol, omega=args.omega,
                                                    callback=_progress, **mopts)
        orbit = start.orbit
        out["hopf_start"] = {"amplitudes": list(start.amplitudes), "re": list(start.parameters),
                             "law": start.law, "re_hopf_estimate": start.hopf_estimate,
                             "radial_multiplier": start.radial_multiplier, "criticality": start.criticality,
                             "seconds": seconds}
        print(f"  Hopf start: Re = {start.parameters[0]:.6g} at amplitude {start.amplitudes[0]:g}, "
              f"{start.parameters[1]:.6g} at {start.amplitudes[1]:g}: Re - Re_0 = {start.law:+.4g} A^2, "
              f"Re_0 = {start.hopf_estimate:.6g}; radial multiplier {start.radial_multiplier:.6f}: "
              f"{start.criticality}")
        points = list(zip(start.amplitudes[::-1], start.parameters[::-1]))
    else:
        orbit = channel_orbit(problem, U + args.amplitude * hopf.phi.real, 2 * np.pi / hopf.omega,
                              par.re, N=args.steps, tol=args.tol, callback=_progress, **mopts)
    if not args.from_orbit or args.orbit_index is not None:
        # the first orbit's own counts (the A/2 orbit of a Hopf start is not included)
        run.record(orbit.trajectory, orbit.multipliers, "hopf_start" if args.from_hopf and not args.from_orbit
                   else "orbit", orbit_cost(orbit.stats, time.perf_counter() - t0))
    if args.grow_to is not None:
        if points is None:
            raise ParameterError("grow-to needs --from-hopf or --from-orbit")
        t1 = time.perf_counter()
        for A, orbit in grow_from_hopf(problem, hopf, orbit.U0, orbit.T, points, args.grow_to,
                                       args.steps, tol=args.tol, callback=_progress, **mopts):
            run.record(orbit.trajectory, orbit.multipliers, f"amplitude {A:g}",
                       orbit_cost(orbit.stats, time.perf_counter() - t1))
            t1 = time.perf_counter()
    if not hasattr(orbit, "trajectory"):
        raise ParameterError("from-orbit needs --grow-to (the file's orbit has no trajectory here)")
    if args.continue_to is not None:
        _family(args, run, orbit.stats, orbit=orbit)
    return _finish(run)


def _progress(info):
    if "gmres_step" in info:
        print(f"    GMRES {info['gmres_step']}: relative residual {info['gmres_residual']:.2e} "
              f"(stops at {info['gmres_rtol']:.1e})", file=sys.stderr, flush=True)
        return
    print(f"  Newton {info['iteration']}: max|Phi - U0| = {info['residual']:.3e}, T = {info['T']:.6f}, "
          f"Re = {info['p']:.6g}, {info['gmres']} GMRES iterations so far", file=sys.stderr, flush=True)


def _finish(run):
    print("orbit table (excess = period average - steady value at the same Re):")
    _print_table(run.rows)
    run.write()
    return 0


def _family(args, run, stats, orbit=None, resume=None, saved=None):
    """The family from `orbit` to --continue-to (or from a checkpoint: resume = (state, family),
    saved = its CLI record), a row per point; with --out checkpointed after every point in
    family_checkpoint_path(--out) (the solver's state, the rows so far, the last steady state)."""
    from solvers.orbit_events import save_family
    from solvers.orbits import OrbitStats, Trajectory
    from .commands import failure_names
    from .orbits import channel_family, family_checkpoint_path, orbit_cost
    from .storage import _plain
    problem = run.problem
    post = OrbitStats(**saved["post"]) if saved else OrbitStats()   # the maps recomputed for the rows
    found = list(saved["found"]) if saved else []
    mark = [vars(stats).copy(), time.perf_counter()]

    def point(q):
        cost = orbit_cost(stats, time.perf_counter() - mark[1], since=mark[0])
        traj = Trajectory(problem, q.U0, q.T, q.p, args.steps, factorize=problem.factorize,
                          dense_limit=0, stats=post)
        run.record(traj, q.multipliers, "family", cost)
        del traj
        mark[:] = [vars(stats).copy(), time.perf_counter()]

    def special(d):
        # as found: a long family run that is stopped keeps its located points
        found.append(_special_row(d))
        g = found[-1]["test_function"]
        how = ("interpolated (refinement failed)" if not found[-1]["refined"] else
               "refined" + (f", test function {g:+.1e}" if g is not None else ""))
        print(f"  {d['kind']} at Re {d['p']:.8f} (T {d['T']:.6f}), {how}", flush=True)
        run.out["family"] = {"stop_reason": None, "special": found}
        run.write()
    path = family_checkpoint_path(args.out) if args.out else None
    params = run.out["params"]
    record = orbit_record(args, params, run.ch.level)

    def checkpoint(state, family):
        meta = {"command": "orbit", "params": params, "record": record, "orbits": len(run.rows),
                "found": found, "post": vars(post)}
        save_family(path, state, family, extra={"meta": json.dumps(_plain(meta)), "steady": run.steady[-1]})
    if path:
        print(f"  family checkpoint {path}, rewritten after every point (resume with bifurc orbit "
              f"--resume {args.out})", flush=True)

    def saved_text():
        where = f"the {len(run.rows)} orbits computed are saved in {args.out}" if args.out else "nothing was saved"
        return where + (f" (family checkpoint {path}: resume with --resume {args.out})" if path else "")
    with failure_names(lambda: f"orbit family after Re = {run.rows[-1]['p']:.6g} ({len(run.rows)} orbits)"
                       if run.rows else "orbit family", saved_text):
        family = channel_family(problem, orbit, args.continue_to, ds=args.ds, tol=args.tol, callback=point,
                                on_special=special, checkpoint=checkpoint if path else None, resume=resume,
                                stats=stats, **_multiplier_options(args))
    run.out["family"] = {"stop_reason": family.stop_reason, "stats": family.stats,
                         "postprocessing": orbit_cost(post), "special": found}
    print(f"  family: {len(family.points)} orbits, stop: {family.stop_reason}, special points: "
          + ("; ".join(f"{d['kind']} at Re {d['p']:.5f} (T {d['T']:.5f})" for d in found) or "none"))


def _resume_orbit(args):
    """`bifurc orbit --resume F`: the family of the run whose --out was F, from its checkpoint
    (family_checkpoint_path(F)) with the run's settings; given options must agree with them."""
    from solvers.orbit_events import load_family
    from solvers.orbits import OrbitStats
    from .channel import Channel
    from .commands import _band
    from .orbits import ChannelOrbitProblem, family_checkpoint_path, load_orbit_file
    from .params import parameters_from_info
    from .resume_check import refuse_contradictions
    path = args.resume
    ckpt = family_checkpoint_path(path)
    if not os.path.isfile(path):
        raise ParameterError(f"--resume: no such file {path}")
    if not os.path.isfile(ckpt):
        raise ParameterError(f"--resume: {path} has no family checkpoint ({ckpt} is missing; "
                             f"`bifurc orbit --continue-to RE2 --out {path}` writes it)")
    try:
        state, family, extra = load_family(ckpt)
        saved = json.loads(extra["meta"])
        if saved.get("command") != "orbit":
            raise ValueError("another command's checkpoint")
        record, params, n_rows, U_steady = saved["record"], saved["params"], saved["orbits"], extra["steady"]
    except Exception as err:            # any failure to read it: not a checkpoint of this command
        raise ParameterError(f"--resume: {ckpt} is not the family checkpoint of `bifurc orbit` "
                             f"({type(err).__name__})") from None
    refuse_contradictions(args, record, normalize={"band": _band})
    for k in RECORDED:
        setattr(args, k, record[k])
    args.out = path
    try:
        out, series, U0s, walls = load_orbit_file(path, n_rows)
    except Exception as err:
        raise ParameterError(f"--resume: {path} is not the orbit file of {ckpt} ({type(err).__name__}: "
                             f"{str(err).splitlines()[0] if str(err) else ''})") from None
    if saved["found"]:
        out["family"] = {"stop_reason": None, "special": saved["found"]}
    else:
        out.pop("family", None)
    par = parameters_from_info(params)
    ch = Channel(check_level(record["mesh"]), wall_inertia=par.wall_mass > 0)
    if ch.model.n != state.x.size - 2:
        raise ParameterError(f"--resume: {ckpt} has {state.x.size - 2} unknowns, the mesh {ch.model.n}")
    run = _OrbitRun(args, ch, ChannelOrbitProblem(ch, par), out, U_steady, series, U0s, walls)
    print(f"periodic orbit family, resuming {path} (checkpoint {ckpt}): {len(family.points)} family points, "
          f"the last at Re = {state.x[-1]:.6f}, T = {state.x[-2]:.6f}; next step ds = {state.ds:.4g} towards "
          f"Re = {args.continue_to:g}; mesh {ch.level}, {args.steps} BDF2 steps per period", flush=True)
    _family(args, run, OrbitStats(**state.stats), resume=(state, family), saved=saved)
    return _finish(run)
