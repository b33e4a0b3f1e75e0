"""`bifurc orbit`: a limit cycle of the channel converged as a periodic orbit (solvers/orbits.py).

    bifurc orbit --re RE --c-lambda CL [--branch lower] [--from-hopf] [--continue-to RE2] [--ds DS]
                 [--grow-to A] [--from-orbit FILE [--orbit-index K]] [--steps N] [--amplitude A]
                 [--omega W] [--multipliers K] [--multiplier-radius R] [--method gmres|newton-picard]
                 [--mesh L] [--out F] [--json F]
    bifurc orbit --resume F [--json F2]

The steady state at RE on the branch and its leading complex eigenpair (ARPACK, band
--band; with --omega the pair nearest i W) give the start: with --from-hopf the N-step period
map's Hopf point is located first (secant in Re on the mode's growth rate under the map,
bifurc.orbits.map_hopf_state; BDF2 damping puts it past the equations' one), and there the
cycle of amplitude A along the eigenvector is solved with Re free (and again at A/2: the amplitude law Re - Re_0 = a A^2 and the radial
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
import sys
import time

import numpy as np

from solvers.map_hopf import discrete_growth_rate
from solvers.newton import NewtonError
from solvers.orbits import OrbitError

from ..channel import Channel
from ..orbits import (ChannelOrbitProblem, channel_cycle_from_hopf, channel_orbit, grow_from_hopf,
                      hopf_normal_form, hopf_point_from_spectrum, map_hopf_state, measure_lu,
                      orbit_cost, steady_near)
from ..params import ParameterError, check_level
from ..problem import ChannelProblem
from ..reach import steady_at
from ..reporting import failure_names
from ..resolution import check_leading_hopf
from ..stability import spectrum
from .options import model_args, params_from, parse_band, resolution_record
from .orbit_family import orbit_family, resume_orbit
from .orbit_run import OrbitRun, finish_run, multiplier_options


__all__ = ["add_commands", "run_orbit"]


def add_commands(sub):
    p = sub.add_parser("orbit", help="a limit cycle as a periodic orbit: Newton on the BDF2 period "
                       "map, Floquet multipliers, Hopf start, continuation in Re")
    p.add_argument("--branch", default="lower", help="steady branch: upper, intermediate or lower (default)")
    p.add_argument("--from-hopf", action="store_true", help="amplitude fixed, Re free (Hopf start), "
                   "from the period map's Hopf point (located first by secant in Re from RE)")
    p.add_argument("--continue-to", type=float, metavar="RE2", help="continue the family to Re = RE2")
    p.add_argument("--steps", type=int, default=100, help="BDF2 steps per period (>= 10; default 100)")
    p.add_argument("--amplitude", type=float, default=0.05, help="start amplitude along the unit "
                   "eigenvector (> 0; default 0.05)")
    p.add_argument("--re-offset", type=float, metavar="D", help="with --from-hopf: instead of "
                   "--amplitude, the amplitude whose cycle the normal form puts D in Re past the "
                   "period map's Hopf point (D has the sign of the law a: the side with cycles)")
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
    p.add_argument("--method", choices=("gmres", "newton-picard"), default="gmres",
                   help="shooting Newton: gmres (the bordered system by GMRES, multipliers by ARPACK; "
                   "default) or newton-picard (the monodromy's dominant subspace by subspace iteration, "
                   "the rest by Picard iteration, the multipliers from the same subspace)")
    p.add_argument("--band", default="2,5", help="OMEGA_MAX,N: the eigenvalue band 0 <= Im mu <= OMEGA_MAX (N: targets of the strict solve) (default 2,5)")
    p.add_argument("--check-resolution", action="store_true", help="with --from-hopf: locate the "
                   "equations' Hopf point on this mesh and on the next rung (every count x1.25) "
                   "and report the differences in Re and omega")
    p.add_argument("--out", metavar="FILE", help="orbit file (npz, kind orbit: per orbit the traces over "
                   "one period, wall samples, multipliers; `bifurc plot FILE`), rewritten after every orbit; "
                   "with --continue-to also the family checkpoint FILE-stem.family.npz")
    p.add_argument("--resume", metavar="FILE", help="continue the family of the run whose --out was FILE "
                   "(from its checkpoint, with that run's settings)")
    model_args(p, re_required=False)
    p.add_argument("--re", type=float, help="Reynolds number of the steady state at the start (> 0)")
    p.set_defaults(run=run_orbit)
    return p


def _orbit_from_file(args, problem, progress):
    """Orbit K of an --out file, converged again at its own Re (fixed) from its U0 and T."""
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
                         callback=progress, **multiplier_options(args))


# The criticality study (docs/results.md, "Criticality study") (coarse, c_lambda 100, the Hopf start at N = 20, 40, 80
# steps a period): the law Re - Re_0 = a A^2 has a = -0.44 at N = 20 (the wrong sign: the
# 20-step map's Lyapunov coefficient has an O(h^2) error larger than itself), +6.64 at 40 and
# +8.14 at 80 (Richardson: +8.6, supercritical).  Below this N the sign is not reliable.
CRITICALITY_STEPS = 40


def criticality_record(steps):
    """What the JSON says about the criticality of an orbit run at `steps` a period."""
    return {"reliable_from_steps": CRITICALITY_STEPS, "reliable": steps >= CRITICALITY_STEPS}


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
    if getattr(args, "re_offset", None) is not None:
        if not args.from_hopf or args.from_orbit:
            raise ParameterError("re-offset chooses the amplitude of a Hopf start: it needs "
                                 "--from-hopf (and no --from-orbit)")
        if "amplitude" in getattr(args, "given_options", ()):
            raise ParameterError("give --amplitude or --re-offset, not both")
        if not args.re_offset != 0 or not np.isfinite(args.re_offset):
            raise ParameterError(f"re-offset must be a non-zero number (got {args.re_offset})")
    if args.grow_to is not None and not args.grow_to > args.amplitude:
        raise ParameterError(f"grow-to must be > amplitude = {args.amplitude} (got {args.grow_to})")
    if args.omega is not None and not args.omega > 0:
        raise ParameterError(f"omega must be > 0 (got {args.omega})")
    if args.orbit_index is not None and (not args.from_orbit or args.orbit_index < 0):
        raise ParameterError(f"orbit-index needs --from-orbit and must be >= 0 (got {args.orbit_index})")


def run_orbit(args):
    if args.resume is not None:
        return resume_orbit(args)
    _check_args(args)
    if args.steps < CRITICALITY_STEPS:
        print(f"bifurc: warning: --steps {args.steps} is below {CRITICALITY_STEPS}, where the "
              f"criticality study finds the sign of a Hopf start's law (and radial multiplier) "
              f"reliable; at 20 steps it came out wrong", file=sys.stderr)
    par = params_from(args)
    ch = Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0)
    log = lambda m: print(m, file=sys.stderr)
    U, label, _ = steady_at(ch, par, args.branch, log=log)
    sp = spectrum(ChannelProblem(ch, par), U, par.re, band=parse_band(args.band), backend="arpack")
    problem = ChannelOrbitProblem(ch, par)
    hopf, lam = hopf_point_from_spectrum(U, par.re, sp, args.omega)
    lu = measure_lu(problem, U, par.re, args.steps)
    print(f"periodic orbit, {label} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, mesh {ch.level} "
          f"({ch.model.n} dofs), {args.steps} BDF2 steps per period")
    print(f"  leading complex eigenvalue {lam.real:+.6f} {lam.imag:+.6f}i (T = 2 pi / omega = "
          f"{2 * np.pi / lam.imag:.5f}); one LU of the step matrix {lu['lu_seconds']:.2f} s, one solve "
          f"{lu['solve_seconds']:.3f} s")
    resolution = resolution_record(ch, "orbits and their Hopf points")
    if getattr(args, "check_resolution", False) and args.from_hopf:
        resolution["check"] = check_leading_hopf(ch, par, U, lam.imag, log)
    sigma_h, T_h = _discrete_mode(lam, args.steps)
    eigenvalue = [float(lam.real), float(lam.imag)]           # at RE
    start_re, map_hopf = par.re, None
    if args.from_hopf and not args.from_orbit:
        U, start_re, sp, lam, map_hopf = _locate_map_hopf(ch, par, U, sp, lam, args)
        hopf, lam = hopf_point_from_spectrum(U, start_re, sp, lam.imag)
    out = {"params": ch.params_info(par), "mesh": ch.mesh_info(), "branch": label,
           "eigenvalue": eigenvalue, "steps": args.steps, "lu": lu,
           "discrete_mode": {"growth_rate": sigma_h, "period": T_h}, "map_hopf": map_hopf,
           "resolution": resolution, "criticality": criticality_record(args.steps),
           "multiplier_options": {"initial": args.multipliers, "radius": args.multiplier_radius or None,
                                  "max": 48}, "orbits": []}
    run = OrbitRun(args, ch, problem, out, U)
    mopts = multiplier_options(args)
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
        if "criticality" not in meta["hopf_start"]:
            raise ParameterError(f"from-orbit: the Hopf start of {args.from_orbit} did not finish (it holds "
                                 f"{len(meta['orbits'])} of its 2 orbits): start from one of them with "
                                 f"--orbit-index K")
        hs = meta["hopf_start"]
        hopf = _start_base(args, ch, par, U, hopf, meta.get("map_hopf"))
        out["hopf_start"] = {**hs, "file": args.from_orbit}
        points = list(zip(hs["amplitudes"][::-1], hs["re"][::-1]))
        orbit = SimpleNamespace(U0=U_file, T=T_file, p=hs["re"][0])
        print(f"  from {args.from_orbit}: Re = {orbit.p:.6f}, T = {T_file:.6f}, amplitude {points[-1][0]:g}; "
              f"Hopf start {hs['criticality']}, Re_0 = {hs['re_hopf_estimate']:.6g}")
    elif args.from_hopf:
        start, seconds = _hopf_start(args, run, U, start_re, sp, lam.imag, mopts)
        orbit = start.orbit
        out["hopf_start"] = {"amplitudes": list(start.amplitudes), "re": list(start.parameters),
                             "law": start.law, "re_hopf_estimate": start.hopf_estimate,
                             "radial_multiplier": start.radial_multiplier, "criticality": start.criticality,
                             "seconds": seconds, "predictions": start.predictions}
        print(f"  Hopf start: Re = {start.parameters[0]:.6g} at amplitude {start.amplitudes[0]:g}, "
              f"{start.parameters[1]:.6g} at {start.amplitudes[1]:g}: Re - Re_0 = {start.law:+.4g} A^2, "
              f"Re_0 = {start.hopf_estimate:.6g}; radial multiplier {start.radial_multiplier:.6f}: "
              f"{start.criticality}")
        points = list(zip(start.amplitudes[::-1], start.parameters[::-1]))
    else:
        orbit = channel_orbit(problem, U + args.amplitude * hopf.phi.real, 2 * np.pi / hopf.omega,
                              par.re, N=args.steps, tol=args.tol, callback=_progress, **mopts)
    if args.orbit_index is not None or not (args.from_orbit or args.from_hopf):
        run.record(orbit.trajectory, orbit.multipliers, "orbit", orbit_cost(orbit.stats, time.perf_counter() - t0))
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
        orbit_family(args, run, orbit.stats, orbit=orbit)
    return finish_run(run)


def _discrete_mode(lam, N):
    """The leading mode under the N-step period map (solvers.map_hopf.discrete_growth_rate),
    printed: BDF2 damps it, so the map's Hopf point lies past the equations'."""
    sigma_h, T_h = discrete_growth_rate(lam, N)
    print(f"  under {N} BDF2 steps a period it grows at {sigma_h:+.6f} (T = {T_h:.5f}): the period "
          f"map's Hopf point is where this is 0")
    return sigma_h, T_h


def _locate_map_hopf(ch, par, U, sp, lam, args):
    """A Hopf start begins at the period map's Hopf point (bifurc.orbits.map_hopf_state), where
    its small cycles are born: from the equations' Hopf point (2 in Re before it on the medium
    channel at N = 40) Newton wandered in Re.  If the secant fails, the start is at --re."""
    log = lambda m: print(m, file=sys.stderr, flush=True)
    try:
        V, p, sp_h, lam_h, history = map_hopf_state(ch, par, U, sp, lam, args.steps, parse_band(args.band), log)
    except (OrbitError, ValueError) as err:
        print(f"  warning: the period map's Hopf point was not found ({err}); the start is at "
              f"Re = {par.re:g}", file=sys.stderr)
        return U, par.re, sp, lam, None
    rates = ", ".join(f"{r:+.2e} at {q:.4f}" for q, _, r in history)
    print(f"  the {args.steps}-step map's Hopf point: Re = {p.re:.6f} (its growth rate {rates}); the start is there")
    return V, p.re, sp_h, lam_h, {"re": p.re, "eigenvalue": [lam_h.real, lam_h.imag], "from_re": par.re,
                                  "evaluations": [[q, l.real, l.imag, r] for q, l, r in history]}


def _start_base(args, ch, par, U, hopf, base):
    """The Hopf point a --from-orbit file's start measured its amplitudes from (base: its
    map_hopf record; the steady state and eigenvector there), so that --grow-to's 2A, 4A, ...
    continue that scale; `hopf` (at RE) for a file without one."""
    if not base:
        return hopf
    par_h = par.replace(re=float(base["re"]))
    V = steady_near(ch, par_h, U)
    sp = spectrum(ChannelProblem(ch, par_h), V, par_h.re, band=parse_band(args.band), backend="arpack")
    return hopf_point_from_spectrum(V, par_h.re, sp, base["eigenvalue"][1])[0]


def _hopf_start(args, run, U, re, sp, omega, mopts):
    """The two orbits (A, A/2) of a Hopf start, each recorded and written as it converges: a
    failure or a kill during the A/2 solve keeps the A orbit (an hour's work on medium)."""
    mark = [time.perf_counter()]

    def converged(A, orbit):
        hs = run.out.setdefault("hopf_start", {"amplitudes": [], "re": []})
        hs["amplitudes"].append(float(A))
        hs["re"].append(float(orbit.p))
        run.record(orbit.trajectory, orbit.multipliers, "hopf_start" if len(hs["re"]) == 1 else "hopf_start A/2",
                   orbit_cost(orbit.stats, time.perf_counter() - mark[0]))
        mark[0] = time.perf_counter()

    def saved_text():
        n = len(run.rows)
        return (f"the {n} orbit{'s' * (n != 1)} converged so far {'are' if n != 1 else 'is'} saved in "
                f"{args.out} (start from it with --from-orbit {args.out} --orbit-index 0)"
                if args.out and n else "nothing was saved")
    nf = _normal_form(args, run, U, re, omega)
    with failure_names(lambda: f"Hopf start ({len(run.rows)} of 2 orbits converged)", saved_text):
        start, _, seconds = channel_cycle_from_hopf(run.problem, U, re, sp, N=args.steps, amplitude=args.amplitude,
                                                    tol=args.tol, omega=omega, callback=_progress,
                                                    on_orbit=converged, normal_form=nf, **mopts)
    for row in start.predictions or ():
        print(f"  normal-form guess at A = {row['A']:g}: Re {row['p']:.6f} (converged "
              f"{row['p'] - row['p_error']:.6f}), T {row['T']:.6f} (converged {row['T'] - row['T_error']:.6f}), "
              f"state off by {row['u_error']:.2e} of the cycle's offset; {row['newton_iterations']} Newton iterations")
    return start, seconds


def _normal_form(args, run, U, re, omega):
    """The equations' Hopf point near the start's base and its normal form (l1, the law, the
    second-order cycle that starts each orbit), in the JSON's normal_form; with
    --re-offset it sets args.amplitude. None (the plain guess u_H + A Re phi) if it fails."""
    t0 = time.perf_counter()
    try:
        nf, h = hopf_normal_form(run.ch, run.problem.par(re), U, omega)
    except (NewtonError, ArithmeticError, RuntimeError, ValueError, np.linalg.LinAlgError) as err:
        if getattr(args, "re_offset", None) is not None:
            raise ParameterError(f"re-offset needs the normal form, which failed here ({err})") from None
        print(f"  warning: no normal form at this Hopf point ({str(err).splitlines()[0]}); the orbits "
              f"start from u_H + A Re(phi)", file=sys.stderr)
        return None
    record = {**nf.as_dict(), "re": h.p, "omega": h.omega, "seconds": time.perf_counter() - t0}
    print(f"  the equations' Hopf point: Re = {h.p:.6f}, omega = {h.omega:.6f}; l1 = {nf.l1:+.6e} "
          f"({nf.criticality}), law Re - Re_H = {nf.law:+.5g} A^2 ({record['seconds']:.1f} s)")
    if getattr(args, "re_offset", None) is not None:
        ratio = args.re_offset / nf.p2
        if not ratio > 0:
            raise ParameterError(f"re-offset {args.re_offset:g} is on the side without small cycles: "
                                 f"the law is Re - Re_H = {nf.law:+.5g} A^2, so re-offset must be "
                                 f"{'> 0' if nf.p2 > 0 else '< 0'}")
        args.amplitude = 2 * float(np.sqrt(ratio))     # eps^2 p2 = D, A = 2 eps (to leading order)
        record["amplitude_from_re_offset"] = {"re_offset": args.re_offset, "amplitude": args.amplitude}
        print(f"  amplitude {args.amplitude:.6g} for a cycle {args.re_offset:g} in Re past the map's Hopf point")
    run.out["normal_form"] = record
    return nf


def _progress(info):
    if "gmres_step" in info:
        print(f"    GMRES {info['gmres_step']}: relative residual {info['gmres_residual']:.2e} "
              f"(stops at {info['gmres_rtol']:.1e})", file=sys.stderr, flush=True)
        return
    if "picard" in info:
        lead = ", ".join(f"{abs(m):.4f}" for m in info["leading"])
        print(f"    Newton-Picard: subspace {info['subspace']} (leading |mu| {lead}), {info['picard']} "
              "iterations on the complement", file=sys.stderr, flush=True)
        return
    print(f"  Newton {info['iteration']}: max|Phi - U0| = {info['residual']:.3e}, T = {info['T']:.6f}, "
          f"Re = {info['p']:.6g}, {info['gmres']} GMRES iterations so far", file=sys.stderr, flush=True)


