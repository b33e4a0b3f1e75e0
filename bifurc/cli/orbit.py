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
(a continuation.Branch file, solvers.orbit_family.continue_orbits: the engine's state, the
special points found, and the command's record: the rows of F it covers, the last steady state); `--resume F` continues it with
the run's settings (an option given with it must agree with them, else exit 2 naming the
difference) and gives the uninterrupted run's family.  A kill loses at most the point in
progress.  Units: all dimensionless.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np

from ..orbit_start import (CRITICALITY_STEPS, MAX_MULTIPLIERS, base_hopf_point, hopf_start,
                           locate_map_hopf, normal_form, start_orbits)
from ..orbits import (ChannelOrbitProblem, channel_orbit, grow_from_hopf, hopf_point_from_spectrum,
                      orbit_cost)
from ..params import ParameterError
from .options import channel_from, model_args, parse_band, resolution_record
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


def _check_args(args):
    if args.re is None:
        raise ParameterError("orbit needs --re (or --resume FILE)")
    if args.steps < 10:
        raise ParameterError(f"steps must be >= 10 (got {args.steps})")
    if not args.amplitude > 0:
        raise ParameterError(f"amplitude must be > 0 (got {args.amplitude})")
    if args.continue_to is not None and not args.continue_to > 0:
        raise ParameterError(f"continue-to must be > 0 (got {args.continue_to})")
    multiplier_options(args)                 # checks --multipliers, --multiplier-radius, --method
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
    mopts = multiplier_options(args)
    if args.steps < CRITICALITY_STEPS:
        print(f"bifurc: warning: --steps {args.steps} is below {CRITICALITY_STEPS}, where the "
              f"criticality study finds the sign of a Hopf start's law (and radial multiplier) "
              f"reliable; at 20 steps it came out wrong", file=sys.stderr)
    ch = channel_from(args)
    par = ch.par
    band = parse_band(args.band)
    log = lambda m: print(m, file=sys.stderr, flush=True)
    st = ch.steady(branch=args.branch, log=log)
    U, label = st.U, st.branch
    meta, hopf, lam, sp = start_orbits(ch, par, U, label, args.steps, band, args.omega, say=print)
    run = OrbitRun(args, ch, ChannelOrbitProblem(ch, par), meta, U)
    run.out["resolution"] = resolution_record(ch, "orbits and their Hopf points")
    if getattr(args, "check_resolution", False) and args.from_hopf:
        run.out["resolution"]["check"] = st.check_hopf_start(lam.imag, log)
    run.out["multiplier_options"] = {"initial": args.multipliers, "radius": args.multiplier_radius or None,
                                     "max": MAX_MULTIPLIERS}
    start_re = par.re
    if args.from_hopf and not args.from_orbit:
        U, start_re, sp, lam = locate_map_hopf(run, U, sp, lam, band, say=print, log=log)
        hopf, lam = hopf_point_from_spectrum(U, start_re, sp, lam.imag)
    t0 = time.perf_counter()
    points, orbit = None, None
    if args.from_orbit and args.orbit_index is not None:
        orbit = _orbit_from_file(args, run.problem, _progress)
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
        hopf = base_hopf_point(run, U, hopf, meta.get("map_hopf"), band)
        run.out["hopf_start"] = {**hs, "file": args.from_orbit}
        points = list(zip(hs["amplitudes"][::-1], hs["re"][::-1]))
        orbit = SimpleNamespace(U0=U_file, T=T_file, p=hs["re"][0])
        print(f"  from {args.from_orbit}: Re = {orbit.p:.6f}, T = {T_file:.6f}, amplitude {points[-1][0]:g}; "
              f"Hopf start {hs['criticality']}, Re_0 = {hs['re_hopf_estimate']:.6g}")
    elif args.from_hopf:
        nf, amplitude = normal_form(run, U, start_re, lam.imag, getattr(args, "re_offset", None),
                                    say=print, log=log)
        args.amplitude = amplitude or args.amplitude
        start, _ = hopf_start(run, U, start_re, sp, lam.imag, args.amplitude, nf, tol=args.tol,
                              progress=_progress, say=print, saved_text=lambda: _saved_text(args, run),
                              **mopts)
        orbit = start.orbit
        points = list(zip(start.amplitudes[::-1], start.parameters[::-1]))
    else:
        orbit = channel_orbit(run.problem, U + args.amplitude * hopf.phi.real, 2 * np.pi / hopf.omega,
                              par.re, N=args.steps, tol=args.tol, callback=_progress, **mopts)
    if args.orbit_index is not None or not (args.from_orbit or args.from_hopf):
        run.record(orbit.trajectory, orbit.multipliers, "orbit", orbit_cost(orbit.stats, time.perf_counter() - t0))
    if args.grow_to is not None:
        if points is None:
            raise ParameterError("grow-to needs --from-hopf or --from-orbit")
        t1 = time.perf_counter()
        for A, orbit in grow_from_hopf(run.problem, hopf, orbit.U0, orbit.T, points, args.grow_to,
                                       args.steps, tol=args.tol, callback=_progress, **mopts):
            run.record(orbit.trajectory, orbit.multipliers, f"amplitude {A:g}",
                       orbit_cost(orbit.stats, time.perf_counter() - t1))
            t1 = time.perf_counter()
    if not hasattr(orbit, "trajectory"):
        raise ParameterError("from-orbit needs --grow-to (the file's orbit has no trajectory here)")
    if args.continue_to is not None:
        orbit_family(args, run, orbit.stats, orbit=orbit)
    return finish_run(run)


def _saved_text(args, run):
    n = len(run.rows)
    return (f"the {n} orbit{'s' * (n != 1)} converged so far {'are' if n != 1 else 'is'} saved in "
            f"{args.out} (start from it with --from-orbit {args.out} --orbit-index 0)"
            if args.out and n else "nothing was saved")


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


