"""`bifurc orbit`: a limit cycle of the channel converged as a periodic orbit (solvers/orbits.py).

    bifurc orbit --re RE --c-lambda CL [--branch lower] [--from-hopf] [--continue-to RE2]
                 [--steps N] [--amplitude A] [--mesh L] [--out F] [--json F]

The steady state at RE on the branch and its leading complex eigenpair (ARPACK, band
--band) give the start: with --from-hopf the cycle of amplitude A along the eigenvector is
solved with Re free (and again at A/2: the amplitude law Re - Re_0 = a A^2 and the radial
multiplier give the criticality); without it, the guess U + A Re(phi), T = 2 pi / omega is
solved at fixed RE.  --continue-to continues the cycle family in Re.  Units: all dimensionless.
"""
from __future__ import annotations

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
    p.add_argument("--band", default="2,5", help="OMEGA_MAX,N eigenvalue targets (default 2,5)")
    p.add_argument("--out", metavar="FILE", help="orbit file (npz: states, times, p_mid, multipliers)")
    _model_args(p)
    p.set_defaults(run=run_orbit)
    return p


def _print_orbit(label, s):
    mu = ", ".join(f"{m['real']:+.5f}{m['imag']:+.5f}i" for m in s["multipliers"][:4])
    print(f"  {label}: Re = {s['p']:.6g}, T = {s['T']:.6f}, p_mid = {s['p_mid_mean']:.6f} "
          f"+- {s['p_mid_amplitude']:.3e}, |mu_1 - 1| = {s['trivial_error']:.1e}, "
          f"{'stable' if s['stable'] else 'unstable'}")
    print(f"    multipliers: {mu}")
    print(f"    cost: {s['lu_equivalents']} LU, {s['solves']} solves, {s['gmres_iterations']} GMRES "
          f"iterations, {s['newton_iterations']} Newton ({s['seconds']:.1f} s)")


def run_orbit(args):
    from .channel import Channel
    from .commands import _band, _params_from, write_json
    from .orbits import (ChannelOrbitProblem, channel_cycle_from_hopf, channel_family, channel_orbit,
                         hopf_point_from_spectrum, orbit_summary, save_orbit)
    from .problem import ChannelProblem
    from .reach import steady_at
    from .stability import spectrum
    if args.steps < 10:
        raise ParameterError(f"steps must be >= 10 (got {args.steps})")
    if not args.amplitude > 0:
        raise ParameterError(f"amplitude must be > 0 (got {args.amplitude})")
    if args.continue_to is not None and not args.continue_to > 0:
        raise ParameterError(f"continue-to must be > 0 (got {args.continue_to})")
    par = _params_from(args)
    ch = Channel(check_level(args.mesh))
    log = lambda m: print(m, file=sys.stderr)
    U, label, _ = steady_at(ch, par, args.branch, log=log)
    sp = spectrum(ChannelProblem(ch, par), U, par.re, band=_band(args.band), backend="arpack")
    problem = ChannelOrbitProblem(ch, par)
    hopf, lam = hopf_point_from_spectrum(U, par.re, sp)
    print(f"periodic orbit, {label} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, mesh {ch.level} "
          f"({ch.model.n} dofs), {args.steps} BDF2 steps per period")
    print(f"  leading complex eigenvalue {lam.real:+.6f} {lam.imag:+.6f}i (T = 2 pi / omega = "
          f"{2 * np.pi / lam.imag:.5f})")
    out = {"params": ch.params_info(par), "mesh": ch.mesh_info(), "branch": label,
           "eigenvalue": [float(lam.real), float(lam.imag)], "steps": args.steps}
    t0 = time.perf_counter()

    def progress(info):
        print(f"  Newton {info['iteration']}: max|Phi - U0| = {info['residual']:.3e}, T = {info['T']:.6f}, "
              f"Re = {info['p']:.6g}, {info['gmres']} GMRES iterations so far", file=sys.stderr, flush=True)
    if args.from_hopf:
        start, _, seconds = channel_cycle_from_hopf(problem, U, par.re, sp, N=args.steps,
                                                    amplitude=args.amplitude, tol=args.tol, callback=progress)
        orbit = start.orbit
        out["hopf_start"] = {"amplitudes": list(start.amplitudes), "re": list(start.parameters),
                             "law": start.law, "re_hopf_estimate": start.hopf_estimate,
                             "radial_multiplier": start.radial_multiplier, "criticality": start.criticality}
        print(f"  Hopf start: Re = {start.parameters[0]:.6g} at amplitude {start.amplitudes[0]:g}, "
              f"{start.parameters[1]:.6g} at {start.amplitudes[1]:g}: Re - Re_0 = {start.law:+.4g} A^2, "
              f"Re_0 = {start.hopf_estimate:.6g}; radial multiplier {start.radial_multiplier:.6f}: "
              f"{start.criticality}")
    else:
        orbit = channel_orbit(problem, U + args.amplitude * hopf.phi.real, 2 * np.pi / hopf.omega,
                              par.re, N=args.steps, tol=args.tol, callback=progress)
    s = orbit_summary(ch, orbit, time.perf_counter() - t0)
    out["orbit"] = s
    _print_orbit("orbit", s)
    if args.out:
        save_orbit(args.out, ch, orbit)
    if args.continue_to is not None:
        rows = []
        family = channel_family(problem, orbit, args.continue_to, tol=args.tol,
                                callback=lambda q: rows.append(q) or print(
                                    f"  Re {q.p:10.5f}  T {q.T:9.5f}  amplitude {q.amplitude:.3e}  "
                                    f"|mu|max {np.max(np.abs(q.multipliers[1:])):.5f}", flush=True))
        out["family"] = {"re": family.array("p").tolist(), "T": family.array("T").tolist(),
                         "stop_reason": family.stop_reason,
                         "special": [{k: v for k, v in d.items() if k not in ("orbit", "multipliers")}
                                     for d in family.special], "stats": family.stats}
        print(f"  family: {len(family.points)} orbits, stop: {family.stop_reason}, "
              f"special points {out['family']['special']}")
    if args.json:
        write_json(args.json, out)
    return 0
