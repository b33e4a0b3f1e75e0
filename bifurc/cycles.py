"""Unsteady runs of the channel: from a perturbed steady state to a limit cycle (or decay).

The DAE R(U, Udot) = B(U) Udot + F(U) of the model is integrated by BDF2 (solvers/timestep.py)
with the Jacobian factorisation reused over steps.  Every step records the observables
(p_mid, p_upstream, p_beam_start, p_beam_end, y_min, y_max), the wall height at WALL_SAMPLES
points, and every term of the energy budget (docs/MODEL.md): instantaneous rates P, F, D (published
forms), P_reaction and F_volume (consistent forms), and the exact rates K, U_kappa, U_lambda,
P_e together with the stored energies whose time derivatives they are.

Start (docs/MODEL.md): "perturb" takes the steady state of the same branch at c_lambda increased
by 1 % (the original recipe), "hopf" the steady state plus a small multiple of the real part
of the least stable complex eigenvector.  The run stops when the oscillation of p_mid has
saturated (relative change of its amplitude per period below sat_tol; cycles counted
about the running mean of p_mid, see oscillation), decayed (amplitude
below decay_ratio times its first value), or at the requested number of periods / t_end.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

from channel.observables import wall_shape
from channel.steady import solve_steady
from solvers.timestep import integrate

from .branches import steady_on_branch
from .params import ParameterError, check_positive
from .problem import ChannelProblem
from .stability import spectrum


WALL_SAMPLES = 41


class ChannelDAE:
    """The model at parameters `par` (those passed by the integrator when it passes any),
    as the integrator's `dae`, with the observables recorded along a run."""

    def __init__(self, channel, par, l_samples=None):
        self.channel, self.model, self.par = channel, channel.model, par
        L = channel.cmesh.L
        self.l_samples = np.linspace(0, L, WALL_SAMPLES) if l_samples is None else l_samples

    def residual(self, U, Udot, p=None):
        return self.model.residual(U, Udot, p or self.par)

    def jacobian(self, U, Udot, p=None):
        return self.model.jacobian(U, Udot, p or self.par)

    def mass(self, U, p=None):
        return self.model.mass(U, p or self.par)

    def iteration_matrix(self, U, Udot, p, c):
        m, p = self.model, p or self.par    # J and B share one pattern: J + c B without a sparse sum
        return m.scatter.matrix(m.jacobian_data(U, Udot, p) + c * m.mass_data(U, p))

    def wall(self, U):
        _, _, q = self.model.split(U)
        l, _, y = wall_shape(self.model.beam, q, per_element=8)
        return np.interp(self.l_samples, l, y)

    def observe(self, t, U, Udot):
        ch, par = self.channel, self.par
        row = dict(ch.observables(U))
        e = ch.observer.energy(U, par, Udot)
        row.update({k: e[k] for k in ("P", "F", "D", "P_reaction", "F_volume", "W_outlet", "K",
                                      "U_kappa", "U_lambda", "P_e", "K_wall", "D_wall",
                                      "imbalance_consistent") if k in e})
        row.update(ch.observer.energies(U, par))
        row.update({f"wall_{i:03d}": v for i, v in enumerate(self.wall(U))})
        return row


def oscillation(t, x, ref=None):
    """Cycles of x(t): upward crossings of a level, the period between them, and the
    amplitude (max - min)/2 and time average of each completed cycle.

    ref None (default): the level is the running mean of x, its time average over the last
    completed cycle (before the first cycle completes, over [t[0], t]: for an oscillation of
    frequency w that is within amplitude / (w t) of its mean, so it is crossed).  This is
    what saturation needs: a cycle's mean is shifted from the steady value, near a Hopf point
    by O(amplitude^2), which can still exceed the amplitude (c_lambda = 100, Re 434: shift
    1.2e-3, amplitude 6.9e-4), and then the steady value is never crossed.  ref a number: the
    fixed level ref (e.g. the steady value, for a decaying linear mode about it).
    A crossing counts only after x has gone below the level by a tenth of the swing seen
    since the previous crossing (hysteresis against the ripple of faster, decaying modes;
    relative, so decaying and growing cycles are both seen)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if len(t) < 2:
        return []
    area = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t))])
    ups, armed, swing, level = [], False, 0.0, ref
    for k in range(1, len(x)):
        if ref is None and len(ups) < 2:
            level = area[k] / (t[k] - t[0]) if t[k] > t[0] else x[0]
        d_prev, d = x[k - 1] - level, x[k] - level
        swing = max(swing, abs(d))
        if d < -0.1 * swing:
            armed = True
        if armed and d_prev < 0 <= d:
            ups.append(t[k - 1] + (t[k] - t[k - 1]) * (-d_prev) / (d - d_prev))
            armed, swing = False, 0.0
            if ref is None and len(ups) >= 2:      # the next cycle is measured about this one's mean
                level = period_average(t, x, ups[-2], ups[-1])
    cycles = []
    for a, b in zip(ups[:-1], ups[1:]):
        sel = (t >= a) & (t <= b)
        cycles.append({"start": a, "end": b, "period": b - a,
                       "amplitude": 0.5 * float(np.ptp(x[sel])),
                       "mean": period_average(t, x, a, b)})
    return cycles


def period_average(t, y, a, b):
    """Time average of y over [a, b] (trapezoid on the recorded steps, ends interpolated)."""
    t, y = np.asarray(t), np.asarray(y)
    sel = (t > a) & (t < b)
    tt = np.concatenate([[a], t[sel], [b]])
    yy = np.concatenate([[np.interp(a, t, y)], y[sel], [np.interp(b, t, y)]])
    return float(np.trapezoid(yy, tt) / (b - a))


class SaturationTest:
    """stop(t, U, series) for the integrator: limit cycle, decay, or the period limit."""

    def __init__(self, ref=None, sat_tol=1e-3, decay_ratio=1e-3, periods=None, min_cycles=3,
                 on_period=None):
        """Cycles of p_mid are counted by oscillation(t, p_mid, ref): about its running mean
        (ref None, the default; `bifurc cycle`) or a fixed level ref.  on_period(k,
        cycle, t): called once for each completed cycle k = 1, 2, ... (the oscillation()
        entry), seen at time t (progress lines of the CLI)."""
        self.ref, self.sat_tol, self.decay_ratio = ref, sat_tol, decay_ratio
        self.periods, self.min_cycles, self._checked = periods, min_cycles, 0
        self.on_period, self._reported = on_period, 0

    def __call__(self, t, U, series):
        n = len(series["t"])
        # look at every 20th recorded step: counted on the series, not from this object's
        # first call, so a resumed run (a new SaturationTest) looks at the same steps
        if n % 20 or n == self._checked:
            return None
        self._checked = n
        cyc = oscillation(series["t"], series["p_mid"], self.ref)
        if self.on_period is not None:
            for k in range(self._reported, len(cyc)):
                self.on_period(k + 1, cyc[k], t)
            self._reported = len(cyc)
        if self.periods is not None and len(cyc) >= self.periods:
            return "periods"
        if len(cyc) >= self.min_cycles:
            a = [c["amplitude"] for c in cyc]
            if a[-1] < self.decay_ratio * a[0]:
                return "decayed"
            if abs(a[-1] - a[-2]) < self.sat_tol * a[-1] and abs(a[-2] - a[-3]) < self.sat_tol * a[-2]:
                return "limit_cycle"
        return None


START_AMPLITUDE = 1e-4      # the `hopf` start's perturbation, max|dU| / max|U|
START_LINEAR = 1e-3         # a start perturbation larger than this fraction of max|U| is flagged
START_BAND = (1.5, 3)       # the `hopf` start's eigen solve: 0 <= omega <= 1.5, 3 targets


def start_state(channel, par, branch, start, amplitude=START_AMPLITUDE, band=START_BAND, omega=None, log=None):
    """(U_start, U_steady, mu): the steady state on the branch, the perturbed start and, for
    start = hopf, the eigenvalue whose eigenvector perturbs it: the pair nearest i omega, or
    without omega the least stable pair of the band 0 <= Im mu <= band[0] (band[1] targets).
    The band must hold the mode: the default 1.5 misses the resolved c_lambda = 100 Hopf
    mode (omega 3.17), and the start then excited a slow mode (period about 12) instead."""
    if start not in ("hopf", "perturb"):
        raise ParameterError(f"start must be hopf or perturb (got {start!r})")
    U0 = steady_on_branch(channel, par, branch, log=log)
    if start == "perturb":
        return solve_steady(channel.model, par.replace(c_lambda=1.01 * par.c_lambda), U0).x, U0, None
    sp = spectrum(ChannelProblem(channel, par), U0, par.re, band=band)
    pairs = np.flatnonzero(sp.eigenvalues.imag > 1e-9)
    if not len(pairs):
        raise ParameterError(f"start = hopf: no complex eigenvalue found in the band 0 <= omega <= {band[0]:g}")
    mu = sp.eigenvalues[pairs]
    k = pairs[np.argmin(np.abs(mu.imag - omega))] if omega else pairs[np.argmax(mu.real)]
    lam = complex(sp.eigenvalues[k])
    if omega and abs(lam.imag - omega) > 0.05 * omega:
        raise ParameterError(f"start = hopf: no pair near omega = {omega:g} in the band 0 <= omega <= "
                             f"{band[0]:g} (nearest {lam.real:+.5f} {lam.imag:+.5f}i): widen --band")
    if log:
        log(f"  start: the eigenvector of mu = {lam.real:+.6f} {lam.imag:+.6f}i (period {2 * np.pi / lam.imag:.5f}), "
            f"{'nearest omega = %g' % omega if omega else 'the least stable pair'} of the band 0 <= omega <= {band[0]:g}")
    phi = sp.eigenvectors[:, k].real
    # the size is relative to the state (max|dU| / max|U| = amplitude), not a wall displacement:
    # the resolved c_lambda = 100 family is a mode of the downstream channel with little wall
    # motion (max|phi| / max|wall| ~ 5e4), and a wall-scaled start of 1e-5 was a perturbation
    # of max-norm 0.55 against the state's 3.2, far outside the linear range
    dU = amplitude * np.abs(U0).max() / max(np.abs(phi).max(), 1e-300) * phi
    wall = float(np.abs(dU[channel.model.b_slice][::2]).max())     # displacement dofs
    if log:
        log(f"  start: max|dU| / max|U| = {amplitude:.2e}, largest wall displacement {wall:.2e}"
            + (f" -- above {START_LINEAR:g}, likely outside the linear range" if amplitude > START_LINEAR else ""))
    return U0 + dU, U0, lam


def load_checkpoint_meta(path):
    """The settings of the cycle checkpoint `path` (its path.meta.json), or ParameterError
    saying why the file is not one."""
    if not os.path.exists(path):
        raise ParameterError(f"--resume: no such file {path}")
    try:
        with open(f"{path}.meta.json") as f:
            meta = json.load(f)
        for key in ("mesh", "params", "branch", "start", "dt", "periods", "t_end", "steady"):
            meta[key]
    except FileNotFoundError:
        raise ParameterError(f"--resume: {path} is not a cycle checkpoint of `bifurc cycle` "
                             f"({path}.meta.json is missing)") from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ParameterError(f"--resume: {path}.meta.json is not the settings file of a cycle "
                             f"checkpoint ({type(err).__name__}: {err})") from None
    return meta


def run_cycle(channel, par, branch="upper", start="perturb", dt=0.01, periods=None, t_end=None,
              out=None, resume=None, callback=None, sat_tol=1e-3, checkpoint_every=50, log=None,
              on_period=None, amplitude=START_AMPLITUDE, band=START_BAND, omega=None):
    """Integrate from the perturbed steady state; returns a summary dict (see cycle_summary)
    and the TimeResult.  The run is checkpointed in `out` (npz) with its settings in
    `out`.meta.json, and resumes from them with resume=out.  on_period: see SaturationTest."""
    if resume is not None:
        meta = load_checkpoint_meta(resume)
        out = resume
    else:
        check_positive("dt", dt)
        if periods is None and t_end is None:
            raise ParameterError("give periods (> 0) or t_end (> 0)")
        if periods is not None and int(periods) < 1:
            raise ParameterError(f"periods must be >= 1 (got {periods})")
        if t_end is not None:
            check_positive("t_end", t_end)
        out = out or "cycle.npz"
        check_positive("amplitude", amplitude)
        U_start, U0, lam = start_state(channel, par, branch, start, amplitude, band=band, omega=omega, log=log)
        steady = channel.energy(U0, par)
        meta = {"mesh": channel.level, "channel": channel.spec, "params": channel.params_info(par),
                "branch": branch,
                "start": start, "dt": dt, "periods": periods, "t_end": t_end,
                "amplitude": amplitude if start == "hopf" else None,
                "band": list(band) if start == "hopf" else None, "omega": omega if start == "hopf" else None,
                "start_eigenvalue": None if lam is None else [lam.real, lam.imag],
                "steady": {"observables": channel.observables(U0),
                           "wall": ChannelDAE(channel, par).wall(U0).tolist(),
                           "energy": {k: steady[k] for k in ("P", "F", "D", "P_reaction", "F_volume")}}}
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(f"{out}.meta.json", "w") as f:
            json.dump(meta, f, indent=2)
    dae = ChannelDAE(channel, par)
    # cycles about the running mean of p_mid, not its steady value: the cycle's mean is
    # shifted from it (by more than the amplitude close to the Hopf point at c_lambda = 100)
    stop = SaturationTest(None, sat_tol, periods=meta["periods"], on_period=on_period)
    horizon = meta["t_end"] if meta["t_end"] is not None else 1e9
    t0 = time.perf_counter()
    kwargs = dict(t_end=horizon, dt=meta["dt"], checkpoint=out, checkpoint_every=checkpoint_every,
                  stop=stop, callback=callback, newton_rtol=1e-10)
    if resume is not None:
        result = integrate(dae, None, resume=resume, **kwargs)
    else:
        result = integrate(dae, U_start, 0.0, **kwargs)
    return cycle_summary(meta, result.series, result.stats, result.stop_reason,
                         time.perf_counter() - t0, channel), result


def cycle_summary(meta, series, stats, stop_reason, seconds, channel=None):
    """The JSON view of a run: state, period, amplitude and mean of p_mid, energy averages
    over the last full period and their excess over the steady values."""
    t = np.asarray(series["t"])
    ref = meta["steady"]["observables"]["p_mid"]
    cyc = oscillation(t, series["p_mid"])
    state = {"limit_cycle": "limit_cycle", "decayed": "decayed"}.get(stop_reason, "unsaturated")
    out = {"state": state, "stop_reason": stop_reason, "cycles": len(cyc),
           "period": None, "amplitude_p_mid": None, "mean_p_mid": None, "steady_p_mid": ref,
           "energy": {"steady": {k: meta["steady"]["energy"][k] for k in ("P", "F", "D")}},
           "steps": int(stats.steps), "dt": meta["dt"], "params": meta["params"],
           "mesh": channel.mesh_info() if channel is not None else {"level": meta["mesh"]},
           "branch": meta["branch"], "start": meta["start"],
           "timing": {"total_s": seconds, "per_step_s": stats.wall_seconds / max(stats.steps, 1),
                      "assembly_s": stats.assembly_seconds, "factor_s": stats.factor_seconds,
                      "solve_s": stats.solve_seconds, "factorizations": stats.factorizations}}
    if cyc:
        last = cyc[-1]
        out.update(period=last["period"], amplitude_p_mid=last["amplitude"], mean_p_mid=last["mean"],
                   amplitudes=[c["amplitude"] for c in cyc], periods=[c["period"] for c in cyc])
        avg = {k: period_average(t, series[k], last["start"], last["end"]) for k in ("P", "F", "D")}
        out["energy"]["average"] = avg
        out["energy"]["excess"] = {k: avg[k] - out["energy"]["steady"][k] for k in avg}
        out["imbalance_consistent_max"] = float(np.nanmax(np.abs(series["imbalance_consistent"])))
    return out
