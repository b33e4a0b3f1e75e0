"""Two-parameter curves of the channel in the (Re, c_lambda) plane: fold (limit-point)
curves and neutral (Hopf) curves, on the generic wrappers of continuation.codim2.

The curves' unknowns are (U, Re) (and omega for Hopf curves); c_lambda is the continuation
parameter. Second derivatives come by complex step (the model's assembly extends to complex
U and parameters, see bifurc.problem); the ALE mass B(U) enters the Hopf system through
mass_derivative = d/dU (B(U) v), the model's Jacobian with Udot = v minus the steady one.
"""
from __future__ import annotations

import os
import time

import numpy as np

from continuation import ContinuationParameters, continuation, double_hopf_points, fold_curve, hopf_curve
from continuation.codim2 import saved_curve

from solvers.eigen import eigs_near

from .curve_checkpoints import (checkpoint_paths, curve_seconds, failed_curve, finished_curve,
                                resume_point, saved_plan)

from .branches import continuation_parameters, steady_on_branch, trace_branch
from .crossings import CrossingMonitor
from .params import ParameterError, check_positive
from .problem import ChannelProblem
from .stability import SpectrumCache, finish_stability, stability_events


__all__ = ["ChannelTwoParameters", "fold_curve_of_channel", "neutral_curves", "curve_points",
           "checkpoint_paths", "NearAxisSpectrum", "double_hopf_rows"]


class NearAxisSpectrum:
    """Eigenvalues of (J, B) near 0 and near the Hopf pair, for the zero-Hopf test of Hopf
    curves (the near_axis protocol of continuation.codim2): shift-invert
    (solvers.eigen.eigs_near) at sigma_0 = -d and sigma_1 = -d + i omega, nev eigenvalues at
    each, conjugates added. d = offset max(1, omega) keeps both shifted matrices regular:
    J itself is singular at a zero-Hopf point, J - i omega B all along a Hopf curve.
    Cost: one real and one complex factorisation per call (through the curve's counted
    factorize); calls, factorizations, solves and seconds are kept. Each call starts its
    Krylov runs from the previous call's eigenvectors (eigs_near start=). The pencil is the
    curve problem's, J = dF/dU (ChannelTwoParameters): its eigenvalues are -mu of
    bifurc.stability (growth rates mu), so a real eigenvalue +0.03 here is a decaying mode."""

    near_axis = True

    def __init__(self, nev=4, backend="slepc", offset=1e-2, tol=1e-10):
        if not (isinstance(nev, int) and nev >= 1):
            raise ParameterError(f"nev must be an integer >= 1 (got {nev!r})")
        if not offset > 0:
            raise ParameterError(f"offset must be > 0 (got {offset!r})")
        self.nev, self.backend, self.offset, self.tol = nev, backend, float(offset), tol
        self.previous, self.calls, self.factorizations, self.solves = None, 0, 0, 0
        self.seconds = 0.0

    def targets(self, omega):
        d = self.offset * max(1.0, abs(omega))
        return [complex(-d)] + ([complex(-d, abs(omega))] if omega else [])

    def __call__(self, J, B, omega=0.0, factorize=None):
        result = eigs_near(J, B, self.targets(omega), nev=self.nev, backend=self.backend,
                           tol=self.tol, factorize=factorize, start=self.previous)
        self.previous = result
        self.calls += 1
        self.factorizations += result.factorizations
        self.solves += result.solves
        self.seconds += result.seconds
        return result.eigenvalues


def fold_curve_weights(problem, fold_a, fold_b, c_lambda):
    """(state_weight, re_weight) of a fold curve from the two folds of one Re trace.

    Near the cusp the curve turns in c_lambda within a state change of about
    X = |u_a - u_b|_W / 2 (W: the branch weights) while c_lambda has moved by about
    c_lambda itself from the trace: weighting the state by (c_lambda / X)^2 makes that turn
    about as wide as it is long, and Re by (c_lambda / (|Re_a - Re_b| / 2))^2 makes the Re
    gap between the folds count as much. Measured on coarse (c_lambda 1600 -> cusp): with
    the state unweighted and Re by 1e4 the steps collapsed to 1e-3 in c_lambda at the
    cusp (10 corrector failures, 82 points)."""
    w = problem.inner_weights()
    d = fold_a.state - fold_b.state
    x = 0.5 * float(np.sqrt(np.sum(w * d * d)))
    dre = 0.5 * abs(fold_a.param - fold_b.param)
    if not (x > 0 and dre > 0):
        raise ParameterError("the two folds coincide: no fold curve weights")
    return (c_lambda / x) ** 2, (c_lambda / dre) ** 2


class ChannelTwoParameters:
    """The channel with p = (Re, c_lambda) as a two-parameter problem (continuation.twoparam)."""

    names = ("re", "c_lambda")

    def __init__(self, channel, par, beam_weight=1e4):
        self.channel, self.model, self.base = channel, channel.model, par
        self.one = ChannelProblem(channel, par, energy=False, beam_weight=beam_weight)
        self.factorizations = 0         # every LU of the curves (real or complex)

    def par(self, p):
        return self.base.replace(re=p[0], c_lambda=p[1])

    def residual(self, u, p):
        return self.model.residual(u, None, self.par(p))

    def jacobian(self, u, p):
        return self.model.jacobian(u, None, self.par(p))

    def dparam(self, u, p, i):
        return self.model.dparam(u, None, self.par(p), self.names[i])

    def mass(self, u, p):
        # with the parameters: wall damping and wall mass enter B (channel/effects/wall_damping.py, wall_inertia.py)
        return self.model.mass(u, self.par(p))

    def mass_derivative(self, u, p, v):
        par = self.par(p)
        return self.model.jacobian(u, v, par) - self.model.jacobian(u, None, par)

    def factorize(self, A):
        self.factorizations += 1
        return self.one.factorize(A)

    def counting(self, callback):
        """callback(branch) with branch.statistics["curve_lu"] = LUs so far (progress)."""
        if callback is None:
            return None

        def with_count(branch):
            branch.statistics["curve_lu"] = self.factorizations
            callback(branch)
        return with_count

    def inner_weights(self):
        return self.one.inner_weights()

    def observables(self, u, p):
        return self.channel.observables(u)


def curve_parameters(c_lo, c_hi, direction, ds, max_steps, re_bounds, save_path=None,
                      store_states="special"):
    bounds = {"p1": re_bounds} if re_bounds is not None else {}
    return ContinuationParameters(ds=ds, ds_min=1e-4, ds_max=50 * ds, direction=direction,
                                  p_min=c_lo, p_max=c_hi, max_steps=max_steps, newton_tol=1e-9,
                                  max_newton_iterations=8, observable_bounds=bounds,
                                  save_path=save_path, store_states=store_states)


def curve_points(branch, kind):
    """JSON rows of a curve branch: re, c_lambda (and omega or the wall observables)."""
    rows = []
    for i, c in enumerate(branch.params):
        row = {"re": branch.observables["p1"][i], "c_lambda": c}
        for key in ("omega", "l1", "y_min", "p_mid"):
            if key in branch.observables:
                row[key] = branch.observables[key][i]
        rows.append(row)
    return {"kind": kind, "points": rows, "stop_reason": branch.stop_reason,
            "statistics": dict(branch.statistics)}


def _special_rows(branch, curve_index):
    rows = []
    for sp in branch.special_points:
        row = {"kind": sp.kind, "name": sp.name, "c_lambda": sp.param,
               "re": sp.observables.get("p1"), "curve": curve_index,
               "converged": bool(sp.data.get("converged", False))}
        if "omega" in sp.observables:
            row["omega"] = sp.observables["omega"]
        if "l1" in sp.observables:              # Hopf curves run with lyapunov=True
            row["l1"] = float(sp.observables["l1"])
        if "real_eigenvalue" in sp.data:        # zero-Hopf on a Hopf curve (continuation.codim2)
            row["real_eigenvalue"] = float(sp.data["real_eigenvalue"])
        if "eigenvalues_near_axis" in sp.data:
            row["eigenvalues_near_axis"] = [[float(z.real), float(z.imag)]
                                            for z in np.asarray(sp.data["eigenvalues_near_axis"])]
        rows.append(row)
    return rows


def fold_curve_of_channel(channel, par, c_lambda_start, c_lambda_stop, re_start=195.0,
                          re_stop=215.0, ds=20.0, max_steps=400, callback=None, log=None,
                          trace_ds=0.5, checkpoint=None, stop_at_cusp=False):
    """Fold curves from c_lambda_start towards c_lambda_stop.

    Traces the steady branch in Re (re_start -> re_stop, both folds inside) at c_lambda =
    c_lambda_start with bifurc.branches.trace_branch, then continues the first fold in (Re,
    c_lambda); a curve that passes the cusp comes back along the other fold and stops at
    c_lambda_start, otherwise the second fold is continued as well. ds: first arclength
    step (about c_lambda units). Returns a dict: folds (Re of the one-parameter folds),
    curves (Branch list), special_points, lu and timing per accepted point.
    checkpoint: a path stem; the trace and every curve are saved after each point to
    checkpoint_paths(stem), and files already there are continued (a killed run called
    again with the same arguments and stem loses nothing). stop_at_cusp: the first curve
    ends just past its cusp (continuation.codim2.StopPast) instead of coming back.
    """
    for name, value in (("c_lambda_start", c_lambda_start), ("c_lambda_stop", c_lambda_stop)):
        check_positive(name, value)
    if c_lambda_start == c_lambda_stop:
        raise ParameterError("c_lambda_stop must differ from c_lambda_start")
    t0 = time.perf_counter()
    trace_path, curve_path = checkpoint_paths(checkpoint) if checkpoint else (None, lambda i: None)
    if trace_path is not None and os.path.exists(trace_path):
        trace = trace_branch(channel, None, None, None, resume=trace_path, log=log)
    else:
        trace = trace_branch(channel, par.replace(c_lambda=float(c_lambda_start)), re_start,
                             re_stop, ds=trace_ds, log=log, out=trace_path)
    folds = [sp for sp in trace.folds if sp.state is not None and sp.data.get("converged")]
    if len(folds) < 2:
        raise ParameterError(f"the Re trace {re_start:g} -> {re_stop:g} at c_lambda = "
                             f"{c_lambda_start:g} found {len(folds)} refined folds, need 2")
    problem = ChannelTwoParameters(channel, par.replace(c_lambda=float(c_lambda_start)))
    lo, hi = sorted((float(c_lambda_start), float(c_lambda_stop)))
    direction = 1 if c_lambda_stop > c_lambda_start else -1
    # the far end of the curve must be able to stop on c_lambda_start: bound just outside it
    lo_bound, hi_bound = (lo - 1e-9, hi) if direction > 0 else (lo, hi + 1e-9)
    state_weight, re_weight = fold_curve_weights(problem, folds[0], folds[1], float(c_lambda_start))
    callback = problem.counting(callback)
    curves, remaining = [], list(folds)
    while remaining:
        fold = remaining.pop(0)
        path = curve_path(len(curves))
        done = finished_curve(path)
        common = dict(null_vector=fold.data.get("null_vector"),
                      adjoint_vector=fold.data.get("adjoint_vector"), p1_weight=re_weight,
                      state_weight=state_weight, spectrum=False, callback=callback,
                      stop_after=("cusp",) if stop_at_cusp else ())
        begun = done is not None
        if begun:
            done, budget = saved_plan(path, done, max_steps)
        if done:
            branch = done
        elif begun:                          # a saved curve goes on from its file,
            # with the borders saved beside it (continuation.codim2.borders_path)
            u, re, c, _ = resume_point(path, fold.state.size)
            branch, _ = fold_curve(problem, u, re, c, budget, resume=path, **common)
        else:
            prm = curve_parameters(lo_bound, hi_bound, direction, ds, max_steps, None, path)
            branch, _ = fold_curve(problem, fold.state, fold.param, float(c_lambda_start), prm,
                                   metadata=curve_metadata(problem, "fold"), **common)
        curves.append(branch)
        if stop_at_cusp:
            break
        end_re = branch.observables["p1"][-1]
        back = abs(branch.params[-1] - c_lambda_start) < 1e-6 and len(branch) > 2
        # the curve came back to c_lambda_start on another fold: that one is traced too
        remaining = [f for f in remaining if not (back and abs(f.param - end_re) < 1e-3)]
    points = sum(b.statistics["accepted_steps"] for b in curves)
    lus = sum(b.statistics["lu_factorizations"] for b in curves)
    specials = [row for i, b in enumerate(curves) for row in _special_rows(b, i)]
    # where the curves cross c_lambda_start: they must pass through the trace's folds
    crossings = [b.observables["p1"][i] for b in curves for i, c in enumerate(b.params)
                 if abs(c - c_lambda_start) <= 1e-6 * max(1.0, abs(c_lambda_start))]
    # (a curve stopped at the cusp crosses c_lambda_start at its first fold only)
    gap = abs(folds[0].param - folds[1].param)
    fold_check = [{"re": f.param, "curve_re": min(crossings, key=lambda r: abs(r - f.param)),
                   "difference": min(abs(r - f.param) for r in crossings)}
                  for f in folds] if crossings else []
    fold_check = [row for row in fold_check if row["difference"] < 0.5 * gap]
    return {"folds": [f.param for f in folds], "trace": trace, "curves": curves,
            "weights": {"state": state_weight, "re": re_weight}, "fold_check": fold_check,
            "special_points": specials, "accepted_points": points, "lu": lus,
            "lu_per_point": lus / max(points, 1), **curve_seconds(curves, points),
            "seconds": time.perf_counter() - t0}


def curve_metadata(problem, kind):
    """The problem record of a curve file (bifurc.results.Curve, bifurc.load)."""
    ch = problem.channel
    return {"result": "curve", "type": kind, "mesh": ch.level, "channel": ch.spec,
            "params": ch.params_info(problem.base), "parameter": "c_lambda"}


def neutral_curve_from(problem, u, re, c_lambda, omega, lo, hi, direction, re_max=1000.0, ds=5.0,
                       max_steps=300, zero_hopf=None, lyapunov=False, callback=None, log=None,
                       path=None, resume=None):
    """The neutral curve of `problem` (ChannelTwoParameters) through the Hopf point (u, re,
    omega) at c_lambda, one way (direction +1/-1) across [lo, hi] while Re <= re_max; saved
    after every point at `path` if given.  resume: the settings of a saved curve that goes on
    from `path` (None: the saved ones), with the point (u, re, c_lambda, omega) its last.
    zero_hopf: None, or NearAxisSpectrum options (the zero-Hopf event).  A numerical failure
    ends the curve where it is (failed_curve: its saved points are kept)."""
    spectrum = False if zero_hopf is None else NearAxisSpectrum(**zero_hopf)
    weights = dict(p1_weight=1.0, omega_weight=1e4, state_weight=1e4, spectrum=spectrum,
                   callback=callback, lyapunov=lyapunov)
    try:
        if path is not None and os.path.exists(path):
            branch, _ = hopf_curve(problem, u, re, c_lambda, float(np.ravel(omega)[0]), resume,
                                   resume=path, **weights)
        else:
            # every state kept (one state per point, small beside an LU): where two curves
            # cross, the double-Hopf Newton starts from interpolated ones
            prm = curve_parameters(lo, hi, direction, ds, max_steps, (1e-3, re_max), path,
                                   store_states="all")
            branch, _ = hopf_curve(problem, u, re, c_lambda, omega, prm,
                                   metadata=curve_metadata(problem, "hopf"), **weights)
    except Exception as exc:             # a numerical failure ends this curve only
        branch = failed_curve(path, exc, log)
    if spectrum:                             # the zero-Hopf test's share of the LUs
        branch.statistics.update(spectrum_calls=spectrum.calls,
                                 spectrum_factorizations=spectrum.factorizations,
                                 spectrum_solves=spectrum.solves, spectrum_seconds=spectrum.seconds)
    return branch


def double_hopf_rows(problem, curves, log=None):
    """Special-point rows of the double-Hopf points where two of the neutral curves cross
    (continuation.doublehopf: polyline crossings with distinct omegas, each refined by
    Newton on the double-Hopf system); a crossing whose Newton fails is reported with
    kind "double_hopf_failed" and its interpolated (Re, c_lambda), never as located."""
    t0, lu0 = time.perf_counter(), problem.factorizations
    rows = []
    for r in double_hopf_points(problem, curves):
        row = {"kind": r["kind"], "name": r["kind"], "c_lambda": r["p2"], "re": r["p1"],
               "curve": r["curves"][0], "curves": list(r["curves"]), "converged": r["converged"],
               "omega": abs(r["omega1"]), "omega2": abs(r["omega2"]),
               "newton_iterations": r["iterations"], "residual": r["residual_norm"],
               "crossing_estimate": {"re": r["crossing"]["p1"], "c_lambda": r["crossing"]["p2"]}}
        if not r["converged"]:
            row["reason"] = r["reason"]
        rows.append(row)
        if log:
            log(f"double-Hopf, curves {r['curves']}: Re {r['p1']:.6f}, c_lambda {r['p2']:.6f}, "
                f"omega {abs(r['omega1']):.6f} and {abs(r['omega2']):.6f} "
                f"({'located' if r['converged'] else 'NOT converged: ' + r['reason']})")
    if rows and log:
        log(f"double-Hopf location: {problem.factorizations - lu0} LU, "
            f"{time.perf_counter() - t0:.0f} s")
    return rows


def hopf_rows(result, c_lambda):
    """The JSON rows of a neutral_curves result's one-parameter Hopf points: Re, omega,
    c_lambda, whether the branch loses or gains stability there as Re grows, and the
    unstable count of the trace point before it (0 and "lost": the curve through it bounds
    the region where the branch is stable; bifurc.plotting.plot_curves shades the other side)."""
    trace = result["trace"]
    counts = trace.observables.get("unstable_count") if trace is not None else None
    rows = []
    for h in [sp for sp in trace.special_points if sp.kind == "hopf" and sp.state is not None]:
        before = None if counts is None else int(counts[min(max(h.index, 0), len(counts) - 1)])
        rows.append({"re": float(h.param), "omega": float(abs(h.data["omega"])), "c_lambda": float(c_lambda),
                     "stability": h.data.get("stability"), "unstable_before": before})
    return rows


def neutral_curves(channel, par, c_lambda, re_start, re_stop, label="lower",
                   c_lambda_range=(10.0, 4000.0), re_max=1000.0, ds=5.0, max_steps=300,
                   stability=None, callback=None, log=None, trace_ds=1.0, u0=None,
                   checkpoint=None, zero_hopf=None, only=None, lyapunov=False):
    """Hopf points on the `label` branch at c_lambda (a stability trace re_start -> re_stop
    from the steady state on that branch, bifurc.crossings), each continued in (Re,
    c_lambda) both ways across c_lambda_range while Re stays in (0, re_max]. Returns a dict:
    hopf (the one-parameter points), curves (Branch list), special_points, lu and timing
    per accepted point. u0: the steady state at (re_start, c_lambda) on that branch if known
    (else found by bifurc.branches.steady_on_branch). checkpoint: a path stem as for
    fold_curve_of_channel (a trace killed before its end is traced again; curves go on).
    zero_hopf: None (no zero-Hopf test: spectrum=False), or a dict of NearAxisSpectrum
    options (nev, backend, offset; {} for the defaults): each curve then gets the zero-Hopf
    event (a real eigenvalue through 0), at 1 real + 1 complex LU per test evaluation.
    Where two curves cross with different omegas, the double-Hopf point is located
    (double_hopf_rows) and added to special_points. only: with checkpoint, the index of the
    one curve to compute or continue; the others are returned as saved (those not begun,
    after it, are left out; one before it not begun is an error). lyapunov: l1 at every
    curve point (observable "l1", four LUs more a point) and the Bautin points."""
    lo, hi = (float(x) for x in c_lambda_range)
    if not lo <= c_lambda <= hi or not lo < hi:
        raise ParameterError(f"c_lambda_range must be LO < HI around c_lambda = {c_lambda:g}, "
                             f"got {c_lambda_range}")
    t0 = time.perf_counter()
    base = par.replace(c_lambda=float(c_lambda), re=float(re_start))
    trace_path, curve_path = checkpoint_paths(checkpoint) if checkpoint else (None, lambda i: None)
    trace = finished_curve(trace_path)
    if not trace:
        u0 = steady_on_branch(channel, base, label, log=log) if u0 is None else np.asarray(u0, float)
        one = ChannelProblem(channel, base, energy=False)
        one.spectrum = SpectrumCache(one, **(stability or {"nev": 6, "band": (1.5, 3), "backend": "slepc"}))
        monitor = CrossingMonitor(one.spectrum, (u0, float(re_start)))
        prm = continuation_parameters(re_start, re_stop, ds=trace_ds)
        trace = continuation(one, u0, float(re_start), prm, events=stability_events(one.spectrum),
                             callback=monitor)
        finish_stability(one.spectrum, trace, [label] * len(trace))
        if trace_path is not None:       # saved only when complete, with its Hopf points
            trace.save(trace_path)
    hopfs = [sp for sp in trace.special_points if sp.kind == "hopf" and sp.state is not None]
    problem = ChannelTwoParameters(channel, base)
    callback = problem.counting(callback)
    curves = []
    planned = [(h, direction) for h in hopfs for direction in (-1, 1)
               if not ((direction < 0 and c_lambda <= lo) or (direction > 0 and c_lambda >= hi))]
    if only is not None and not (checkpoint and 0 <= only < len(planned)):
        raise ParameterError(f"curve must be one of 0..{len(planned) - 1} of a checkpointed run "
                             f"(got {only!r})")
    for h, direction in planned:
        path = curve_path(len(curves))
        done = finished_curve(path)
        if only is not None and len(curves) != only:
            if done is None:
                if len(curves) < only:
                    raise ParameterError(f"curve {only}: curve {len(curves)} was not begun "
                                         "(run without --curve first)")
                continue
            curves.append(done or saved_curve(path))
            continue
        begun = done is not None
        if begun:
            done, budget = saved_plan(path, done, max_steps)
        if done:
            branch = done
        elif begun:                      # a saved curve goes on from its file
            branch = neutral_curve_from(problem, *resume_point(path, h.state.size), lo, hi, direction,
                                        zero_hopf=zero_hopf, lyapunov=lyapunov, callback=callback,
                                        log=log, path=path, resume=budget)
        else:
            branch = neutral_curve_from(problem, h.state, h.param, float(c_lambda), abs(h.data["omega"]),
                                        lo, hi, direction, re_max=re_max, ds=ds, max_steps=max_steps,
                                        zero_hopf=zero_hopf, lyapunov=lyapunov, callback=callback,
                                        log=log, path=path)
        curves.append(branch)
    points = sum(b.statistics["accepted_steps"] for b in curves)
    lus = sum(b.statistics["lu_factorizations"] for b in curves)
    specials = [row for i, b in enumerate(curves) for row in _special_rows(b, i)]
    specials += double_hopf_rows(problem, curves, log)
    return {"hopf": [(h.param, abs(h.data["omega"])) for h in hopfs], "trace": trace,
            "curves": curves, "special_points": specials,
            "accepted_points": points, "lu": lus, "lu_per_point": lus / max(points, 1),
            **curve_seconds(curves, points), "seconds": time.perf_counter() - t0}
