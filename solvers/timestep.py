"""Implicit time integration of the DAE  R(U, Udot) = B(U) Udot + F(U) = 0  by BDF2 (or BDF1,
or Crank-Nicolson).

The integrator sees a duck-typed `dae` with the project's one signature (state, time
derivative, parameters; p is passed through unchanged, integrate(..., p=...)): residual(U, Udot,
p); jacobian(U, Udot, p) = dR/dU at fixed Udot, including d(B(U) Udot)/dU; mass(U, p) = B(U);
optionally iteration_matrix(U, Udot, p, c) = dR/dU + c B, observe(t, U, Udot) -> dict of
floats (recorded at every accepted step) and
at_time(t), called before each step attempt with its new time (a residual with explicit time
dependence, e.g. a forcing S(t); without it a clock unknown tau' = 1 does the same).

Scheme: variable-step BDF2, h = t_{n+1} - t_n, w = h / (t_n - t_{n-1}),
    Udot_{n+1} = [alpha (U_{n+1} - U_n) - gamma (U_n - U_{n-1})] / h,
    alpha = (1 + 2w) / (1 + w),  gamma = w^2 / (1 + w)        (BDF1: alpha = 1, gamma = 0),
written on differences so that a constant state gives Udot = 0 exactly.
Crank-Nicolson ("cn", fixed steps only): the trapezoidal rule U_{n+1} = U_n + h/2 (Udot_n +
Udot_{n+1}), i.e. Udot_{n+1} = [2 (U_{n+1} - U_n) - h Udot_n] / h, with R(U_{n+1}, Udot_{n+1})
= 0 imposed at the new time: every row, algebraic ones included (continuity, no-slip), holds
exactly at each t_n, and theta = 1/2 applies to the differential part only.  A one-step
method: it starts from Udot0 (zeros if None), which must be consistent (zero at a steady
state); an inconsistent Udot0 leaves a neutral (-1)^n oscillation in the algebraic unknowns.
Amplification factor for y' = mu y: z = (1 + mu h/2) / (1 - mu h/2).
Start: [t0, t0 + dt] is covered by BDF1 at dt/2^k (k = start_levels, default 3), then BDF2 at
dt/2^k, dt/2^(k-1), ..., dt/2.  Every state solves the discrete equations, so constraint rows
hold from the first step (a Richardson start would miss them by O(dt^3)); the BDF1 error,
O(dt^2 / 4^k), keeps the global error O(dt^2) (measured in tests/test_timestep.py).  Step
ratios stay <= 2 (variable BDF2 is zero-stable below 1 + sqrt 2).
Newton: modified, A = dR/dU + (alpha/h) B factorised at the predicted state and reused over
iterations and steps; refreshed when alpha/h moved by more than refresh_shift, an iteration
contracts worse than refresh_rate, or more than refresh_iterations are needed; a step that
fails with a fresh matrix is retried with h/2.
Adaptive: predictor = extrapolation of the last p + 1 states (p = order); local error of BDF_p
    e = (U - U_pred) / (1 + alpha (t_{n+1} - t_{n-p}) / h)     (2/11 (U - U_pred) at constant h),
max norm, weights atol + rtol |U|.  Accepted: h *= min(max_growth, max(0.2, safety
err^(-1/(p+1)))), growths below 1.2 skipped (not worth a factorisation); rejected: h /= 2.
The first two steps (no predictor of order p yet) are not tested: give a small first dt.
Checkpoints (npz, atomic) hold the last three states and times, the linearisation point of the
live matrix (a resumed run rebuilds the same matrix and continues bitwise identically), the
series and the statistics.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict

import numpy as np
import scipy.sparse as sp

from .linear import factorize as default_factorize
from .time_result import Series, Statistics, StepFailure, TimeResult

__all__ = ["integrate", "iteration_matrix", "bdf_coefficients", "extrapolate", "error_factor"]


class _NoConvergence(Exception):
    pass


def bdf_coefficients(h, h_prev=None):
    """(alpha, gamma) of Udot = [alpha (U - U_n) - gamma (U_n - U_{n-1})] / h; BDF1 if h_prev is None."""
    if h_prev is None:
        return 1.0, 0.0
    w = h / h_prev
    return (1 + 2 * w) / (1 + w), w * w / (1 + w)


def extrapolate(ts, Us, t):
    """Value at t of the polynomial through (ts[i], Us[i]), written as U_last + sum l_i (U_i -
    U_last) (the weights l_i sum to one), so that a constant history extrapolates exactly."""
    out = Us[-1].copy()
    for i in range(len(ts) - 1):
        l = np.prod([(t - ts[j]) / (ts[i] - ts[j]) for j in range(len(ts)) if j != i])
        out += l * (Us[i] - Us[-1])
    return out


def error_factor(alpha, h, t_new, t_oldest):
    """Local error of BDF_p = factor * (U - U_pred), the predictor through t_oldest = t_{n-p}..t_n."""
    return 1.0 / (1.0 + alpha * (t_new - t_oldest) / h)


def iteration_matrix(dae, U, Udot, p, c):
    """dR/dU + c dR/dUdot at (U, Udot), from dae.iteration_matrix when it exists."""
    if hasattr(dae, "iteration_matrix"):
        return sp.csr_matrix(dae.iteration_matrix(U, Udot, p, c))
    return sp.csr_matrix(dae.jacobian(U, Udot, p) + c * dae.mass(U, p))


class _Integrator:
    def __init__(self, dae, p, dt, options, factorize):
        self.dae, self.p, self.dt, self.o, self.factorize = dae, p, dt, options, factorize
        self.stats = Statistics()
        self.lu = None
        self.point = None                   # (U, Udot, c) of the live matrix
        self.accepted_point = None          # ... as it was at the last accepted step

    # --- counted and timed calls into the model and the linear algebra
    def residual(self, U, Udot):
        t = time.perf_counter()
        R = np.asarray(self.dae.residual(U, Udot, self.p), dtype=float)
        self.stats.assembly_seconds += time.perf_counter() - t
        self.stats.residual_evaluations += 1
        return R

    def refresh(self, U, Udot, c, reason):
        s, t = self.stats, time.perf_counter()
        self.lu = None                      # free the old factorisation first (memory)
        if hasattr(self.dae, "iteration_matrix"):
            s.iteration_matrix_assemblies += 1
        else:
            s.jacobian_assemblies += 1
            s.mass_assemblies += 1
        A = iteration_matrix(self.dae, U, Udot, self.p, c)
        t1 = time.perf_counter()
        s.assembly_seconds += t1 - t
        self.lu = self.factorize(A)
        s.factor_seconds += time.perf_counter() - t1
        s.factorizations += 1
        s.refreshes[reason] = s.refreshes.get(reason, 0) + 1
        self.point = (U.copy(), Udot.copy(), c)

    def solve(self, R):
        t = time.perf_counter()
        x = self.lu.solve(R)
        self.stats.solve_seconds += time.perf_counter() - t
        return x

    # --- one step attempt from the history (ts, Us) to t_new
    def attempt(self, t_new):
        o, ts, Us = self.o, self.ts, self.Us
        if hasattr(self.dae, "at_time"):          # explicit time dependence of R
            self.dae.at_time(t_new)
        h = t_new - ts[-1]
        order = 1 if (o["scheme"] == "bdf1" or len(Us) == 1) else 2
        if o["scheme"] == "cn":                   # Udot_{n+1} = [2 (U - U_n) - h Udot_n] / h
            alpha, back = 2.0, h * self.Udot
        else:
            alpha, gamma = bdf_coefficients(h, None if order == 1 else ts[-1] - ts[-2])
            back = gamma * (Us[-1] - Us[-2]) if order == 2 else 0.0
        c = alpha / h

        def udot(U):
            return (alpha * (U - Us[-1]) - back) / h

        U_pred = extrapolate(ts[-order - 1:], Us[-order - 1:], t_new)
        full = o["newton"] == "full"
        fresh = False
        if self.lu is None or full or abs(c - self.point[2]) > o["refresh_shift"] * self.point[2]:
            self.refresh(U_pred, udot(U_pred), c, "new" if self.lu is None else "newton" if full else "shift")
            fresh = True
        U = U_pred
        R = self.residual(U, udot(U))
        prev, it, it_matrix = None, 0, 0
        while True:
            if not np.all(np.isfinite(R)):
                raise _NoConvergence("residual is not finite")
            dU = -self.solve(R)
            U = U + dU
            it, it_matrix = it + 1, it_matrix + 1
            self.stats.newton_iterations += 1
            d = np.max(np.abs(dU) / (o["newton_atol"] + o["newton_rtol"] * np.abs(U)))
            rate = d / prev if prev else None
            R = self.residual(U, udot(U))
            # with contraction rate r the remaining error is about r/(1-r) |dU|
            err = d if rate is None else (rate / (1 - rate) * d if rate < 1 else np.inf)
            roundoff = np.max(np.abs(dU)) <= 1e-14 * (1 + np.max(np.abs(U)))
            res_ok = o["residual_tol"] is None or np.max(np.abs(R)) <= o["residual_tol"]
            if (err <= 1 and res_ok) or roundoff:
                return U, udot(U), order, alpha, U_pred, it
            slow = rate is not None and rate > o["refresh_rate"]
            if not fresh and (slow or it_matrix >= o["refresh_iterations"]):
                self.refresh(U, udot(U), c, "rate" if slow else "iterations")
                fresh, prev, it_matrix = True, None, 0      # the rate restarts with the new matrix
                continue
            if full:
                self.refresh(U, udot(U), c, "newton")
            if it_matrix >= o["max_iterations"] or (rate is not None and rate >= 0.9):
                raise _NoConvergence(f"{it} iterations, contraction rate {rate}, "
                                     f"max|R| {np.max(np.abs(R)):.2e}, scaled update {d:.2e}")
            prev = d

    # --- state that a checkpoint holds
    def snapshot(self):
        s = {"ts": np.array(self.ts), "Us": np.array(self.Us), "Udot": self.Udot, "h": self.accepted_h,
             "grid": self.grid, "t0": self.t0, "dt": self.dt, "scheme": self.o["scheme"],
             "stats": json.dumps(asdict(self.stats))}
        if self.accepted_point is not None:
            s["matrix_U"], s["matrix_Udot"], s["matrix_c"] = self.accepted_point
        for name in self.series.keys():
            s["series:" + name] = self.series[name].copy()
        return s

    def restore(self, s):
        self.ts, self.Us = [float(t) for t in s["ts"]], [np.array(U, dtype=float) for U in s["Us"]]
        self.Udot, self.grid = np.array(s["Udot"], dtype=float), int(s["grid"])
        self.h = self.accepted_h = float(s["h"])
        self.t0 = float(s["t0"])
        self.stats = Statistics(**json.loads(str(s["stats"])))
        self.series = Series({k[7:]: s[k] for k in s if k.startswith("series:")})
        if "matrix_U" in s and self.o["newton"] == "modified":   # the same matrix as before the stop
            self.refresh(np.array(s["matrix_U"]), np.array(s["matrix_Udot"]), float(s["matrix_c"]), "resume")
            self.accepted_point = self.point


def _save(path, snapshot):
    tmp = f"{path}.tmp"
    with open(tmp, "wb") as f:
        np.savez(f, **snapshot)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)                     # atomic: a reader sees the old or the new file


def _load(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def integrate(dae, U0, t0=0.0, t_end=None, n_steps=None, dt=None, *, scheme="bdf2", adaptive=False,
              rtol=1e-6, atol=1e-8, error_weights=None, dt_min=None, dt_max=None, safety=0.9,
              max_growth=2.0, start_levels=3, newton="modified", newton_rtol=1e-8, newton_atol=1e-10,
              residual_tol=None, max_iterations=10, refresh_rate=0.3, refresh_iterations=5,
              refresh_shift=0.2, Udot0=None, factorize=None, checkpoint=None, checkpoint_every=100,
              resume=None, stop=None, callback=None, p=None) -> TimeResult:
    """Integrate R(U, Udot; p) = 0 from (t0, U0) to t_end and/or for n_steps.

    p: the parameters, passed unchanged to the dae's residual, jacobian and mass.

    dt: the fixed step (adaptive=False), or the first step size in adaptive mode.
    n_steps: fixed mode: stop at t0 + n_steps dt; adaptive: stop after n_steps accepted steps
      (both counted from the original t0, so a resumed run ends where the uninterrupted one does).
    scheme: "bdf2", "bdf1" or "cn" (Crank-Nicolson, fixed steps; starts from Udot0).
      start_levels k: BDF2 starts with BDF1 at dt/2^k (module notes).
    rtol, atol, error_weights (per component, e.g. 0 for pressures, whose index-2 error estimate
      is not meaningful): local error test of the adaptive mode, max norm.
    dt_min (default dt 2^-20), dt_max (default inf): a Newton failure halves h down to dt_min,
      then StepFailure.  safety, max_growth: step controller.
    newton: "modified" (reuse the factorisation) or "full" (refresh at every iteration).
      Converged when the scaled update (max |dU| / (newton_atol + newton_rtol |U|), corrected by
      the contraction rate) is <= 1 and max|R| <= residual_tol.  residual_tol=None (default)
      tests the update only: rows of R carry the model's units and scale with alpha/h, so no
      absolute default fits every model.  Keep newton_rtol well below rtol in adaptive mode.
      max_iterations per fresh matrix; refresh_rate, refresh_iterations, refresh_shift: when
      the reused matrix is rebuilt (module notes).
    Udot0: Udot at t0 (zeros if None): for observe() at t0, and the starting derivative of cn.
    checkpoint, checkpoint_every: npz path written every k accepted steps, at the end, and for
      the last accepted step when an exception (also KeyboardInterrupt) stops the run.
    resume: a checkpoint path or a TimeResult.state; U0 (may be None) and t0 are then ignored.
    stop(t, U, series) -> str | None: a truthy return ends the run with that stop_reason.
    callback(info): progress after every accepted step; info has t, h, steps, iterations, stats.
    """
    if scheme not in ("bdf1", "bdf2", "cn") or newton not in ("modified", "full"):
        raise ValueError(f"scheme must be 'bdf1', 'bdf2' or 'cn' (got {scheme!r}), "
                         f"newton 'modified' or 'full' (got {newton!r})")
    if scheme == "cn" and adaptive:
        raise ValueError("scheme 'cn' has fixed steps only (adaptive must be False)")
    if dt is None or not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if t_end is None and n_steps is None:
        raise ValueError("give t_end or n_steps")
    o = dict(scheme=scheme, newton=newton, newton_rtol=newton_rtol, newton_atol=newton_atol,
             residual_tol=residual_tol, max_iterations=max_iterations, refresh_rate=refresh_rate,
             refresh_iterations=refresh_iterations, refresh_shift=refresh_shift)
    run = _Integrator(dae, p, dt, o, factorize or default_factorize)
    dt_min = dt * 2.0 ** -20 if dt_min is None else dt_min
    dt_max = np.inf if dt_max is None else dt_max
    observe = getattr(dae, "observe", None)
    if resume is not None:
        state = _load(resume) if isinstance(resume, (str, os.PathLike)) else resume
        U0 = state["Us"][-1] if U0 is None else np.asarray(U0, dtype=float)
        if state["Us"].shape[1:] != U0.shape or str(state["scheme"]) != scheme:
            raise ValueError(f"resume state ({state['Us'].shape[1]} unknowns, {state['scheme']}) does not "
                             f"match this run ({U0.size} unknowns, {scheme})")
        run.restore(state)
    else:
        U0 = np.asarray(U0, dtype=float)
        levels = start_levels if scheme == "bdf2" else 0
        run.ts, run.Us, run.t0, run.grid = [float(t0)], [U0.copy()], float(t0), 0
        run.h = run.accepted_h = dt / 2 ** levels
        run.Udot = np.zeros_like(U0) if Udot0 is None else np.asarray(Udot0, dtype=float)
        run.series = Series()
        run.series.append({"t": run.t0, **(observe(run.t0, U0, run.Udot) if observe else {})})
    t_end, end_reason = (np.inf, "n_steps") if t_end is None else (float(t_end), "t_end")
    if n_steps is not None and not adaptive and run.t0 + n_steps * dt <= t_end:
        t_end, end_reason = run.t0 + n_steps * dt, "n_steps"
    weights = 1.0 if error_weights is None else np.asarray(error_weights, dtype=float)

    def result(reason):
        st = run.snapshot()
        return TimeResult(times=run.series["t"].copy(), series=run.series.as_dict(), U=run.Us[-1].copy(),
                          Udot=run.Udot.copy(), t=run.ts[-1], stats=run.stats, stop_reason=reason, state=st)

    wall0, wall_before = time.perf_counter(), run.stats.wall_seconds
    reason = None
    try:
        while reason is None:
            t = run.ts[-1]
            if t >= t_end:                          # the last step lands on t_end exactly
                reason = end_reason
            elif adaptive and n_steps is not None and run.stats.steps >= n_steps:
                reason = "n_steps"
            if reason:
                break
            # next step: towards the next grid point (fixed) or as the controller says (adaptive)
            if adaptive:
                target = t_end
                h = min(run.h, dt_max, t_end - t)
                if t + 1.1 * h >= t_end:            # no sliver of a last step
                    h = t_end - t
            else:
                target = min(run.t0 + (run.grid + 1) * dt, t_end)
                if t_end - target <= 1e-9 * dt:     # t_end on the grid up to round-off: land
                    target = t_end                  # on it, leave no sliver of a step
                h = min(run.h, target - t)
            t_new = target if h >= (target - t) * (1 - 1e-9) else t + h
            try:
                U, Udot, order, alpha, U_pred, iters = run.attempt(t_new)
            except (_NoConvergence, np.linalg.LinAlgError) as exc:
                run.stats.newton_failures += 1
                if h / 2 < dt_min:
                    raise StepFailure(f"time step failed at t = {t:.10g} with h = {h:.3e} (below dt_min "
                                      f"= {dt_min:.3e} after halving): {exc}", result("failure")) from exc
                run.h = h / 2
                continue
            h = t_new - t
            if adaptive and len(run.Us) > order:  # a predictor of the scheme's order exists
                scale = atol + rtol * np.maximum(np.abs(U), np.abs(run.Us[-1]))
                e = error_factor(alpha, h, t_new, run.ts[-order - 1]) * (U - U_pred)
                err = np.max(np.abs(weights * e) / scale)
                if err > 1:
                    run.stats.rejected += 1
                    if h / 2 < dt_min:
                        raise StepFailure(f"local error test failed at t = {t:.10g} with h = {h:.3e} "
                                          f"< 2 dt_min", result("failure"))
                    run.h = h / 2
                    continue
                grow = min(max_growth, max(0.2, safety * err ** (-1 / (order + 1)))) if err else max_growth
                # a small increase is not worth a new factorisation (alpha/h would move)
                run.h = h * (1.0 if 1.0 <= grow < 1.2 else grow)
            elif len(run.Us) > 1 or scheme != "bdf2":    # back to dt after a halving or the start
                run.h = h * max_growth if adaptive else min(2 * h, dt)
            # (the BDF1 start step keeps its size: the next BDF2 step has ratio 1)
            row = {"t": t_new, **(observe(t_new, U, Udot) if observe else {})}
            # accept: from here to the checkpoint, nothing can fail half-way
            run.ts, run.Us, run.Udot = (run.ts + [t_new])[-3:], (run.Us + [U])[-3:], Udot
            run.accepted_point, run.accepted_h = run.point, run.h
            if not adaptive and t_new == target and target < t_end:
                run.grid += 1
            s = run.stats
            s.steps += 1
            run.series.append(row)
            s.wall_seconds = wall_before + time.perf_counter() - wall0
            if callback:
                callback({"t": t_new, "h": h, "steps": s.steps, "iterations": iters, "stats": s})
            if stop and (why := stop(t_new, U, run.series)):
                reason = str(why)
            last = t_new >= t_end or (adaptive and n_steps is not None and s.steps >= n_steps)
            if checkpoint and (reason or last or s.steps % checkpoint_every == 0):
                _save(checkpoint, run.snapshot())
    except BaseException:
        if checkpoint:                          # keep the last accepted step, then re-raise
            try:
                _save(checkpoint, run.snapshot())
            except Exception:
                pass                            # the previous checkpoint stays on disk
        raise
    finally:
        run.stats.wall_seconds = wall_before + time.perf_counter() - wall0
    return result(reason)
