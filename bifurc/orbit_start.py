"""How an orbit run of the channel starts and what it records (bifurc.orbit, `bifurc orbit`).

The steady state at Re on a branch and its leading complex eigenpair (ARPACK over a band)
give the start.  From a Hopf point the N-step period map's own Hopf point is located first
(secant in Re on the mode's growth rate under the map, bifurc.orbits.map_hopf_state; BDF2
damping puts it past the equations' one), the equations' Hopf point and its normal form
give l1 and the second-order cycle that starts each orbit, and the cycles at amplitudes A
and A/2 are solved with Re free: the law Re - Re_0 = a A^2 and the radial multiplier give
the criticality.  Every converged orbit becomes a row of an OrbitRecord (bifurc.orbits.
describe_orbit: Re, T, p_mid mean and amplitude, multipliers, energy averages).

`say` receives the lines a user reads (the command line prints them on stdout), `log` the
progress and warnings (stderr); both may be None.
"""
from __future__ import annotations

import time

import numpy as np

from solvers.map_hopf import discrete_growth_rate
from solvers.newton import NewtonError
from solvers.orbits import OrbitError

from .cycles import ChannelDAE
from .orbits import (ChannelOrbitProblem, channel_cycle_from_hopf, describe_orbit, hopf_normal_form,
                     hopf_point_from_spectrum, map_hopf_state, measure_lu, orbit_cost, steady_near)
from .params import ParameterError
from .problem import ChannelProblem
from .reporting import failure_names
from .results import Orbit
from .stability import spectrum

# The criticality study (docs/results.md, "Criticality study") (coarse, c_lambda 100, the Hopf
# start at N = 20, 40, 80 steps a period): the law Re - Re_0 = a A^2 has a = -0.44 at N = 20 (the
# wrong sign: the 20-step map's Lyapunov coefficient has an O(h^2) error larger than itself),
# +6.64 at 40 and +8.14 at 80 (Richardson: +8.6, supercritical).  Below this N the sign is not
# reliable.
CRITICALITY_STEPS = 40
MAX_MULTIPLIERS = 48


def _quiet(*_):
    pass


def criticality_record(steps):
    """What the JSON says about the criticality of an orbit run at `steps` a period."""
    return {"reliable_from_steps": CRITICALITY_STEPS, "reliable": steps >= CRITICALITY_STEPS}


def multiplier_settings(multipliers=12, multiplier_radius=0.5, method="gmres"):
    """solve_orbit's method and multiplier options, checked: at least `multipliers` Floquet
    multipliers (>= 2), doubled until the smallest computed |mu| < multiplier_radius (0: exactly
    `multipliers`); method gmres or newton-picard."""
    if not (isinstance(multipliers, (int, np.integer)) and multipliers >= 2):
        raise ParameterError(f"multipliers must be an integer >= 2 (got {multipliers!r})")
    if not 0 <= multiplier_radius < 1:
        raise ParameterError(f"multiplier-radius must be in [0, 1) (got {multiplier_radius})")
    if method not in ("gmres", "newton-picard"):
        raise ParameterError(f"method must be gmres or newton-picard (got {method!r})")
    return dict(n_multipliers=int(multipliers), multiplier_radius=multiplier_radius or None, method=method)


class OrbitRecord:
    """The orbits of one run as they converge: rows, series over one period, initial states and
    steady walls, in the run's record `meta` (its "orbits" list is the rows).  on_record(self)
    after every orbit (the command line rewrites its files there)."""

    def __init__(self, channel, par, meta, U_steady, series=(), U0s=(), walls=(), on_record=None):
        self.ch, self.par, self.out = channel, par, meta
        self.problem = ChannelOrbitProblem(channel, par)
        self.rows, self.series, self.U0s, self.walls = meta["orbits"], list(series), list(U0s), list(walls)
        self.steady = [U_steady]       # the steady state at the last orbit's p: the next Newton guess
        self.on_record = on_record

    def record(self, traj, multipliers, kind, cost):
        parp = self.problem.par(traj.p)
        self.steady.append(steady_near(self.ch, parp, self.steady[-1]))
        row, s = describe_orbit(self.ch, parp, traj, multipliers, self.steady[-1])
        row.update(kind=kind, cost=cost)
        self.rows.append(row)
        self.series.append(s)
        self.U0s.append(traj.states[0])
        self.walls.append(ChannelDAE(self.ch, parp).wall(self.steady[-1]))
        if self.on_record is not None:
            self.on_record(self)
        return row

    def result(self):
        """The run as an Orbit result (bifurc.results)."""
        return Orbit(self.ch.with_parameters(self.par), self.out, self.series, self.U0s, self.walls)


def start_orbits(channel, par, U, label, steps=100, band=(2.0, 5), omega=None, say=None):
    """(meta, HopfPoint, eigenvalue, spectrum) of a run from the steady state U at par on branch
    `label`: the leading complex pair (or the one nearest i omega) and the cost unit (one LU
    of the step matrix), in the run's record `meta` (an OrbitRecord's)."""
    say = say or _quiet
    if not (isinstance(steps, (int, np.integer)) and steps >= 10):
        raise ParameterError(f"steps must be an integer >= 10 (got {steps!r})")
    sp = spectrum(ChannelProblem(channel, par), U, par.re, band=band, backend="arpack")
    problem = ChannelOrbitProblem(channel, par)
    hopf, lam = hopf_point_from_spectrum(U, par.re, sp, omega)
    lu = measure_lu(problem, U, par.re, steps)
    say(f"periodic orbit, {label} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, mesh {channel.level} "
        f"({channel.model.n} dofs), {steps} BDF2 steps per period")
    say(f"  leading complex eigenvalue {lam.real:+.6f} {lam.imag:+.6f}i (T = 2 pi / omega = "
        f"{2 * np.pi / lam.imag:.5f}); one LU of the step matrix {lu['lu_seconds']:.2f} s, one solve "
        f"{lu['solve_seconds']:.3f} s")
    sigma_h, T_h = discrete_growth_rate(lam, steps)
    say(f"  under {steps} BDF2 steps a period it grows at {sigma_h:+.6f} (T = {T_h:.5f}): the period "
        f"map's Hopf point is where this is 0")
    meta = {"params": channel.params_info(par), "mesh": channel.mesh_info(), "branch": label,
            "eigenvalue": [float(lam.real), float(lam.imag)], "steps": int(steps), "lu": lu,
            "discrete_mode": {"growth_rate": sigma_h, "period": T_h}, "map_hopf": None,
            "criticality": criticality_record(steps), "orbits": []}
    return meta, hopf, lam, sp


def locate_map_hopf(record, U, sp, lam, band, say=None, log=None):
    """(U, Re, spectrum, eigenvalue) at the period map's Hopf point (bifurc.orbits.
    map_hopf_state), where a Hopf start's small cycles are born (from the equations' Hopf
    point, 2 in Re before it on the medium channel at N = 40, Newton wandered in Re); the
    record's meta["map_hopf"] says how it was found.  If the secant fails, the start is at the
    record's Re (a warning on log)."""
    say, log = say or _quiet, log or _quiet
    par, steps = record.par, record.out["steps"]
    try:
        V, p, sp_h, lam_h, history = map_hopf_state(record.ch, par, U, sp, lam, steps, band, log)
    except (OrbitError, ValueError) as err:
        log(f"  warning: the period map's Hopf point was not found ({err}); the start is at Re = {par.re:g}")
        return U, par.re, sp, lam
    rates = ", ".join(f"{r:+.2e} at {q:.4f}" for q, _, r in history)
    say(f"  the {steps}-step map's Hopf point: Re = {p.re:.6f} (its growth rate {rates}); the start is there")
    record.out["map_hopf"] = {"re": p.re, "eigenvalue": [lam_h.real, lam_h.imag], "from_re": par.re,
                              "evaluations": [[q, l.real, l.imag, r] for q, l, r in history]}
    return V, p.re, sp_h, lam_h


def normal_form(record, U, re, omega, re_offset=None, say=None, log=None):
    """(HopfNormalForm or None, amplitude or None): the equations' Hopf point near the start's
    base and its normal form (l1, the law, the second-order cycle that starts each orbit), in
    the record's meta["normal_form"]; with re_offset D, the amplitude whose cycle the normal
    form puts D in Re past the base (D must have the law's sign).  None (the plain guess
    u_H + A Re phi) if it fails, with a warning."""
    say, log = say or _quiet, log or _quiet
    t0 = time.perf_counter()
    try:
        nf, h = hopf_normal_form(record.ch, record.problem.par(re), U, omega)
    except (NewtonError, ArithmeticError, RuntimeError, ValueError, np.linalg.LinAlgError) as err:
        if re_offset is not None:
            raise ParameterError(f"re-offset needs the normal form, which failed here ({err})") from None
        log(f"  warning: no normal form at this Hopf point ({str(err).splitlines()[0]}); the orbits "
            f"start from u_H + A Re(phi)")
        return None, None
    meta = {**nf.as_dict(), "re": h.p, "omega": h.omega, "seconds": time.perf_counter() - t0}
    say(f"  the equations' Hopf point: Re = {h.p:.6f}, omega = {h.omega:.6f}; l1 = {nf.l1:+.6e} "
        f"({nf.criticality}), law Re - Re_H = {nf.law:+.5g} A^2 ({meta['seconds']:.1f} s)")
    amplitude = None
    if re_offset is not None:
        ratio = re_offset / nf.p2
        if not ratio > 0:
            raise ParameterError(f"re-offset {re_offset:g} is on the side without small cycles: "
                                 f"the law is Re - Re_H = {nf.law:+.5g} A^2, so re-offset must be "
                                 f"{'> 0' if nf.p2 > 0 else '< 0'}")
        amplitude = 2 * float(np.sqrt(ratio))     # eps^2 p2 = D, A = 2 eps (to leading order)
        meta["amplitude_from_re_offset"] = {"re_offset": re_offset, "amplitude": amplitude}
        say(f"  amplitude {amplitude:.6g} for a cycle {re_offset:g} in Re past the map's Hopf point")
    record.out["normal_form"] = meta
    return nf, amplitude


def hopf_start(record, U, re, sp, omega, amplitude, nf=None, tol=1e-8, progress=None, say=None,
               saved_text=None, **multiplier_options):
    """(HopfStart, seconds): the two orbits (A, A/2) of a Hopf start from the base (U, re), each
    recorded as it converges (a failure or a kill during the A/2 solve keeps the A orbit, an
    hour's work on medium); meta["hopf_start"] holds the amplitudes, the Re, the law and the
    criticality.  saved_text(): what the failure message says is saved."""
    say = say or _quiet
    if not amplitude > 0:
        raise ParameterError(f"amplitude must be > 0 (got {amplitude})")
    mark = [time.perf_counter()]

    def converged(A, orbit):
        hs = record.out.setdefault("hopf_start", {"amplitudes": [], "re": []})
        hs["amplitudes"].append(float(A))
        hs["re"].append(float(orbit.p))
        record.record(orbit.trajectory, orbit.multipliers, "hopf_start" if len(hs["re"]) == 1 else "hopf_start A/2",
                      orbit_cost(orbit.stats, time.perf_counter() - mark[0]))
        mark[0] = time.perf_counter()
    with failure_names(lambda: f"Hopf start ({len(record.rows)} of 2 orbits converged)",
                       saved_text or (lambda: "nothing was saved")):
        start, _, seconds = channel_cycle_from_hopf(record.problem, U, re, sp, N=record.out["steps"],
                                                    amplitude=amplitude, tol=tol, omega=omega, callback=progress,
                                                    on_orbit=converged, normal_form=nf, **multiplier_options)
    for row in start.predictions or ():
        say(f"  normal-form guess at A = {row['A']:g}: Re {row['p']:.6f} (converged "
            f"{row['p'] - row['p_error']:.6f}), T {row['T']:.6f} (converged {row['T'] - row['T_error']:.6f}), "
            f"state off by {row['u_error']:.2e} of the cycle's offset; {row['newton_iterations']} Newton iterations")
    record.out["hopf_start"] = {"amplitudes": list(start.amplitudes), "re": list(start.parameters),
                                "law": start.law, "re_hopf_estimate": start.hopf_estimate,
                                "radial_multiplier": start.radial_multiplier, "criticality": start.criticality,
                                "seconds": seconds, "predictions": start.predictions}
    say(f"  Hopf start: Re = {start.parameters[0]:.6g} at amplitude {start.amplitudes[0]:g}, "
        f"{start.parameters[1]:.6g} at {start.amplitudes[1]:g}: Re - Re_0 = {start.law:+.4g} A^2, "
        f"Re_0 = {start.hopf_estimate:.6g}; radial multiplier {start.radial_multiplier:.6f}: "
        f"{start.criticality}")
    return start, seconds


def base_hopf_point(record, U, hopf, base, band):
    """The Hopf point a --from-orbit file's start measured its amplitudes from (base: its
    map_hopf record; the steady state and eigenvector there), so that growing continues that
    scale; `hopf` for a file without one."""
    if not base:
        return hopf
    par_h = record.par.replace(re=float(base["re"]))
    V = steady_near(record.ch, par_h, U)
    sp = spectrum(ChannelProblem(record.ch, par_h), V, par_h.re, band=band, backend="arpack")
    return hopf_point_from_spectrum(V, par_h.re, sp, base["eigenvalue"][1])[0]
