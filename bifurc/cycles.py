"""Unsteady runs of the channel: from a perturbed steady state to a limit cycle (or decay).

The DAE R(U, Udot) = B(U) Udot + F(U) of the model is integrated by BDF2 (solvers/timestep.py)
with the Jacobian factorisation reused over steps.  Every step records the observables
(p_mid, p_upstream, p_beam_start, p_beam_end, y_min, y_max), the wall height at WALL_SAMPLES
points, and every term of the energy budget (MODEL.md): instantaneous rates P, F, D (published
forms), P_reaction and F_volume (consistent forms), and the exact rates K, U_kappa, U_lambda,
P_e together with the stored energies whose time derivatives they are.

Start (MODEL.md): "perturb" takes the steady state of the same branch at c_lambda increased
by 1 % (the original recipe), "hopf" the steady state plus a small multiple of the real part
of the least stable complex eigenvector.  The run stops when the oscillation of p_mid has
saturated (relative change of its amplitude per period below sat_tol), decayed (amplitude
below decay_ratio times its first value), or at the requested number of periods / t_end.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

from solvers.observables import wall_shape
from solvers.timestep import integrate

from .params import ParameterError, check_positive

WALL_SAMPLES = 41


class ChannelDAE:
    """The model at fixed parameters, as the integrator's `dae`."""

    def __init__(self, channel, par, l_samples=None):
        self.channel, self.model, self.par = channel, channel.model, par
        L = channel.cmesh.L
        self.l_samples = np.linspace(0, L, WALL_SAMPLES) if l_samples is None else l_samples

    def residual(self, U, Udot):
        return self.model.residual(U, self.par, Udot)

    def jacobian(self, U, Udot):
        return self.model.jacobian(U, self.par, Udot)

    def mass(self, U):
        return self.model.mass(U, self.par)

    def iteration_matrix(self, U, Udot, c):
        m = self.model        # J and B share one pattern: J + c B without a sparse sum
        return m.scatter.matrix(m.jacobian_data(U, self.par, Udot) + c * m.mass_data(U, self.par))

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


def oscillation(t, x, ref):
    """Cycles of x(t) about ref: upward crossings, the period between them, and the amplitude
    (max - min)/2 of each completed cycle.  A crossing counts only after x has gone below ref
    by a tenth of the swing seen since the previous crossing (hysteresis against the ripple
    of faster, decaying modes; relative, so decaying and growing cycles are both seen)."""
    d = np.asarray(x) - ref
    t = np.asarray(t)
    ups, armed, swing = [], False, 0.0
    for k in range(1, len(d)):
        swing = max(swing, abs(d[k]))
        if d[k] < -0.1 * swing:
            armed = True
        if armed and d[k - 1] < 0 <= d[k]:
            ups.append(t[k - 1] + (t[k] - t[k - 1]) * (-d[k - 1]) / (d[k] - d[k - 1]))
            armed, swing = False, 0.0
    cycles = []
    for a, b in zip(ups[:-1], ups[1:]):
        sel = (t >= a) & (t <= b)
        cycles.append({"start": a, "end": b, "period": b - a,
                       "amplitude": 0.5 * float(np.ptp(np.asarray(x)[sel])),
                       "mean": float(np.mean(np.asarray(x)[sel]))})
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

    def __init__(self, ref, sat_tol=1e-3, decay_ratio=1e-3, periods=None, min_cycles=3):
        self.ref, self.sat_tol, self.decay_ratio = ref, sat_tol, decay_ratio
        self.periods, self.min_cycles, self._checked = periods, min_cycles, 0

    def __call__(self, t, U, series):
        n = len(series["t"])
        if n - self._checked < 20:                   # look every 20 steps
            return None
        self._checked = n
        cyc = oscillation(series["t"], series["p_mid"], self.ref)
        if self.periods is not None and len(cyc) >= self.periods:
            return "periods"
        if len(cyc) >= self.min_cycles:
            a = [c["amplitude"] for c in cyc]
            if a[-1] < self.decay_ratio * a[0]:
                return "decayed"
            if abs(a[-1] - a[-2]) < self.sat_tol * a[-1] and abs(a[-2] - a[-3]) < self.sat_tol * a[-2]:
                return "limit_cycle"
        return None


def start_state(channel, par, branch, start, amplitude=1e-3, band=(1.5, 3), log=None):
    """(U_start, U_steady): the steady state on the branch and the perturbed start."""
    from solvers.steady import solve_steady
    from .branches import steady_on_branch
    if start not in ("hopf", "perturb"):
        raise ParameterError(f"start must be hopf or perturb (got {start!r})")
    U0 = steady_on_branch(channel, par, branch, log=log)
    if start == "perturb":
        return solve_steady(channel.model, par.replace(c_lambda=1.01 * par.c_lambda), U0).x, U0
    from .problem import ChannelProblem
    from .stability import spectrum
    sp = spectrum(ChannelProblem(channel, par), U0, par.re, band=band)
    pairs = np.flatnonzero(sp.eigenvalues.imag > 1e-9)
    if not len(pairs):
        raise ParameterError("start = hopf: no complex eigenvalue found in the band searched")
    k = pairs[np.argmax(sp.eigenvalues.real[pairs])]
    phi = sp.eigenvectors[:, k].real
    beam = np.abs(phi[channel.model.b_slice][::2]).max()     # displacement dofs
    return U0 + amplitude / max(beam, 1e-300) * phi, U0


def run_cycle(channel, par, branch="upper", start="perturb", dt=0.01, periods=None, t_end=None,
              out=None, resume=None, callback=None, sat_tol=1e-3, checkpoint_every=50, log=None):
    """Integrate from the perturbed steady state; returns a summary dict (see cycle_summary)
    and the TimeResult.  The run is checkpointed in `out` (npz) with its settings in
    `out`.meta.json, and resumes from them with resume=out."""
    if resume is not None:
        meta = json.loads(open(f"{resume}.meta.json").read())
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
        U_start, U0 = start_state(channel, par, branch, start, log=log)
        steady = channel.energy(U0, par)
        meta = {"mesh": channel.level, "params": channel.params_info(par), "branch": branch,
                "start": start, "dt": dt, "periods": periods, "t_end": t_end,
                "steady": {"observables": channel.observables(U0),
                           "wall": ChannelDAE(channel, par).wall(U0).tolist(),
                           "energy": {k: steady[k] for k in ("P", "F", "D", "P_reaction", "F_volume")}}}
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(f"{out}.meta.json", "w") as f:
            json.dump(meta, f, indent=2)
    dae = ChannelDAE(channel, par)
    stop = SaturationTest(meta["steady"]["observables"]["p_mid"], sat_tol, periods=meta["periods"])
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
    cyc = oscillation(t, series["p_mid"], ref)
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
