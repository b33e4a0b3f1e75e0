"""The bifurc API: the channel as a bifurcation problem, its verbs, and the results' files.

    import bifurc
    ch = bifurc.Channel("coarse", c_lambda=100)          # mesh level, model options, parameters
    st = ch.steady(re=300, branch="lower")               # SteadyState
    sp = st.spectrum()                                   # Spectrum (or ch.spectrum(re=..., branch=...))
    br = ch.branch(re=(190, 215), stability=True)        # SteadyBranch through its limit points
    br.folds, br.hopf                                    # located special points (Point)
    nc = bifurc.neutral_curve(br.hopf[0], c_lambda=(10, 1000))     # Curve in (Re, c_lambda)
    orb = bifurc.orbit(br.hopf[0], amplitude=0.2)        # Orbit from a Hopf point
    orb.floquet, orb.plot(), orb.save("orbit.npz"), bifurc.load("orbit.npz")

In the spirit of BifurcationKit.jl: the problem object (Channel: the residual, Jacobians
and parameter derivatives of channel/model.py on one mesh, and a parameter record `par`),
the continuation settings as keyword arguments with the command line's defaults, and the
results as objects with their special points (bifurc.results).  Parameters are validated
where they enter (bifurc.params): a bad value raises ParameterError naming it and its range.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

from continuation.branch import joined

from .branches import trace_branch
from .channel import ChannelModel, channel_of, steady_state
from .curves import (ChannelTwoParameters, curve_points, fold_curve_of_channel, hopf_rows,
                     neutral_curve_from, neutral_curves)
from .cycles import START_AMPLITUDE, START_BAND, load_checkpoint_meta, run_cycle
from .orbit_start import (OrbitRecord, hopf_start, locate_map_hopf, multiplier_settings, normal_form,
                          start_orbits)
from .orbits import channel_orbit, orbit_cost
from .params import ParameterError, check_backend, check_band, check_nev, check_positive
from .results import Curve, Curves, Cycle, Orbit, Point, SteadyBranch, SteadyState, Spectrum
from .stability import DEFAULT_BAND

__all__ = ["Channel", "neutral_curve", "orbit", "resume", "curves_summary"]


class Channel(ChannelModel):
    """The channel as a bifurcation problem: one mesh level with its model options and a
    parameter record (see ChannelModel for the arguments), and the verbs that compute on it.
    Every verb takes the record's values unless told otherwise (re=..., c_lambda=..., ...)."""

    def _at(self, re, changes):
        if re is not None and not isinstance(re, (int, float, np.floating, np.integer)):
            raise TypeError(f"re must be a number (got {type(re).__name__}); a whole parameter set "
                            f"goes in with Channel.with_parameters(par)")
        return self.with_parameters(**({"re": float(re)} if re is not None else {}), **changes)

    def steady(self, re=None, branch=None, *, guess=None, tol=1e-9, log=None, **changes) -> SteadyState:
        """The steady state at Re = re (default: the record's) on `branch` (upper,
        intermediate, lower; None: the first met from low Re, upper where it exists), reached
        from low Re through the limit points on the way (bifurc.reach), or by Newton from
        `guess`.  changes: other parameters (c_lambda=..., p_e=...)."""
        ch = self._at(re, changes)
        return SteadyState(ch, steady_state(ch, ch.par, guess=guess, log=log, tol=tol, branch=branch))

    def spectrum(self, re=None, branch=None, *, nev=6, band=DEFAULT_BAND, backend="slepc", log=None,
                 **changes) -> Spectrum:
        """The leading eigenvalues of the steady state at re on `branch` (SteadyState.spectrum)."""
        return self.steady(re, branch, log=log, **changes).spectrum(nev=nev, band=band, backend=backend)

    def branch(self, re=None, *, c_lambda=None, p_e=None, T=None, branch=None, stability=False,
               nev=6, band=DEFAULT_BAND, backend="slepc", ds=0.5, store="special", out=None,
               log=None, callback=None) -> SteadyBranch:
        """The steady branch in the one parameter given as a (start, stop) pair, e.g.
        re=(190, 215) or c_lambda=(1600, 3000) with re=250; the others as numbers (default:
        the record's).  A trace in Re starts on the state reached from low Re; one in another
        parameter on `branch` (default: the first branch met).  stability: the eigenvalues at
        every point (nev, band, backend as for spectrum) and every crossing of the imaginary
        axis located (Hopf points with their normal form, branch points).  ds: first
        arclength step; store: the states kept (special, all, none); out: the branch file,
        saved after every point (a killed run resumes from it: bifurc.resume).
        callback(continuation.Branch) after every point."""
        given = {"re": re, "c_lambda": c_lambda, "p_e": p_e, "T": T}
        ranges = [k for k, v in given.items() if isinstance(v, (tuple, list))]
        if len(ranges) != 1:
            raise ParameterError("branch needs exactly one parameter given as (start, stop), e.g. "
                                 f"re=(190, 215); got {', '.join(ranges) or 'none'}")
        param = ranges[0]
        if len(given[param]) != 2:
            raise ParameterError(f"{param} must be (start, stop) (got {given[param]!r})")
        start, stop = (float(v) for v in given[param])
        fixed = {k: v for k, v in given.items() if k != param and v is not None}
        ch = self.with_parameters(**fixed, **{param: start})
        if store not in ("special", "all", "none"):
            raise ParameterError(f"store must be special, all or none (got {store!r})")
        if param == "re" and branch is not None:
            raise ParameterError("branch= names the start of a trace in another parameter; a trace in "
                                 "Re starts from low Re")
        options = None
        if stability:
            options = {"nev": check_nev(nev), "band": list(_band(band)), "backend": check_backend(backend)}
        data = trace_branch(ch, ch.par, start, stop, ds=ds, out=out, callback=callback, store_states=store,
                            log=log, stability=options, param=param, branch=branch)
        return SteadyBranch(ch, data, out)

    def fold_curves(self, c_lambda, re=(195.0, 215.0), *, ds=20.0, max_steps=400, stop_at_cusp=False,
                    checkpoint=None, log=None, callback=None) -> Curves:
        """The fold (limit-point) curves in (Re, c_lambda) from c_lambda[0] to c_lambda[1]: the
        Re trace re[0] -> re[1] (both folds inside) at c_lambda[0], then each fold continued
        (bifurc.curves.fold_curve_of_channel); a curve through the cusp comes back along the
        other fold.  checkpoint: a path stem (stem_trace.npz, stem_0.npz, ... after every point;
        a run called again with the same stem goes on from them)."""
        lo, hi = _pair("c_lambda", c_lambda)
        r0, r1 = _pair("re", re)
        ch = self.with_parameters(c_lambda=lo)
        result = fold_curve_of_channel(ch, ch.par, lo, hi, re_start=r0, re_stop=r1, ds=ds, max_steps=max_steps,
                                       callback=callback, log=log, checkpoint=checkpoint,
                                       stop_at_cusp=stop_at_cusp)
        summary = curves_summary(result, "fold")
        summary["folds"] = [{"re": r, "c_lambda": lo} for r in result["folds"]]
        summary["fold_check"] = result["fold_check"]
        return Curves(ch, result, "fold", summary)

    def neutral_curves(self, re, c_lambda=(10.0, 4000.0), *, branch="lower", re_max=1000.0, ds=5.0,
                       max_steps=300, nev=6, band=(1.5, 3), backend="slepc", zero_hopf=False,
                       zero_hopf_nev=4, lyapunov=False, checkpoint=None, only=None, log=None,
                       callback=None) -> Curves:
        """The neutral (Hopf) curves through the Hopf points of `branch` (lower or upper) between
        Re = re[0] and re[1] at the record's c_lambda, each continued both ways across the
        interval c_lambda while Re <= re_max (bifurc.curves.neutral_curves).  zero_hopf: locate
        zero-Hopf points (a real eigenvalue through 0; zero_hopf_nev per target); lyapunov: l1
        at every point and the Bautin points.  checkpoint, only: as fold_curves, and the one
        curve to go on with."""
        if branch not in ("lower", "upper"):
            raise ParameterError(f"branch must be lower or upper (got {branch!r})")
        r0, r1 = _pair("re", re)
        c = self.par.c_lambda
        ch = self.with_parameters(re=r0)
        zero = {"nev": check_nev(zero_hopf_nev), "backend": backend} if zero_hopf else None
        result = neutral_curves(ch, ch.par, c, r0, r1, label=branch, c_lambda_range=_pair("c_lambda", c_lambda),
                                re_max=check_positive("re_max", re_max), ds=ds, max_steps=max_steps,
                                stability={"nev": check_nev(nev), "band": _band(band),
                                           "backend": check_backend(backend)},
                                callback=callback, log=log, checkpoint=checkpoint, zero_hopf=zero,
                                only=only, lyapunov=bool(lyapunov))
        summary = curves_summary(result, "hopf")
        summary["hopf"] = hopf_rows(result, c)
        return Curves(ch, result, "hopf", summary)

    def cycle(self, re=None, branch="upper", *, start="perturb", dt=0.01, periods=None, t_end=None,
              out=None, amplitude=START_AMPLITUDE, band=START_BAND, omega=None, log=None,
              callback=None, on_period=None, **changes) -> Cycle:
        """Time integration from the steady state on `branch` (upper or lower), perturbed
        (start "perturb": the state at 1.01 c_lambda; "hopf": along the least stable pair of
        `band`, or the one nearest i omega, at max|dU| / max|U| = amplitude), for `periods`
        periods of p_mid or to t_end, or until it saturates or decays (bifurc.cycles).  out:
        the checkpoint (default cycle.npz), a killed run resumes from it."""
        if branch not in ("upper", "lower"):
            raise ParameterError(f"branch must be upper or lower (got {branch!r})")
        ch = self._at(re, changes)
        out = out or "cycle.npz"
        summary, result = run_cycle(ch, ch.par, branch=branch, start=start, dt=dt, periods=periods, t_end=t_end,
                                    out=out, callback=callback, log=log, on_period=on_period,
                                    amplitude=amplitude, band=_band(band), omega=omega)
        with open(f"{out}.meta.json") as f:
            meta = json.load(f)
        return Cycle(ch, meta, summary, result.series, result.U, out)


    def orbit(self, re=None, branch="lower", *, state=None, from_hopf=True, amplitude=0.05, omega=None,
              steps=100, method="gmres", multipliers=12, multiplier_radius=0.5, tol=1e-8, band=(2.0, 5),
              re_offset=None, say=None, log=None, progress=None, **changes) -> Orbit:
        """A periodic orbit near the steady state at re on `branch` (or `state`, a SteadyState),
        from its leading complex pair (or the one nearest i omega): from_hopf, the Hopf start
        there (bifurc.orbit); else the orbit at fixed Re from the guess U + amplitude Re(phi),
        T = 2 pi / omega."""
        st = state if state is not None else self.steady(re, branch, log=log, **changes)
        return _orbit_run(st.channel, st.U, st.branch, from_hopf, amplitude, omega, steps, method, multipliers,
                          multiplier_radius, tol, band, re_offset, say, log, progress)


def _orbit_run(ch, U, label, from_hopf, amplitude, omega, steps, method, multipliers, multiplier_radius,
               tol, band, re_offset, say, log, progress):
    mopts = multiplier_settings(multipliers, multiplier_radius, method)
    if not amplitude > 0:
        raise ParameterError(f"amplitude must be > 0 (got {amplitude!r})")
    meta, hopf, lam, sp = start_orbits(ch, ch.par, U, label, steps, _band(band), omega, say=say)
    record = OrbitRecord(ch, ch.par, meta, U)
    if not from_hopf:
        t0 = time.perf_counter()
        o = channel_orbit(record.problem, U + amplitude * hopf.phi.real, 2 * np.pi / hopf.omega, ch.par.re,
                          N=steps, tol=tol, callback=progress, **mopts)
        record.record(o.trajectory, o.multipliers, "orbit", orbit_cost(o.stats, time.perf_counter() - t0))
        return record.result()
    U, re, sp, lam = locate_map_hopf(record, U, sp, lam, _band(band), say=say, log=log)
    nf, from_offset = normal_form(record, U, re, lam.imag, re_offset, say=say, log=log)
    hopf_start(record, U, re, sp, lam.imag, from_offset or amplitude, nf, tol=tol, progress=progress,
               say=say, **mopts)
    return record.result()


def curves_summary(result, kind):
    """The JSON view of a curves run (its curves, special points and cost)."""
    return {"curves": [curve_points(b, kind) for b in result["curves"]],
            "special_points": result["special_points"],
            "cost": {k: result[k] for k in ("accepted_points", "lu", "lu_per_point", "seconds_per_point",
                                            "curve_seconds", "seconds")}}


def neutral_curve(point, c_lambda=(10.0, 4000.0), *, re_max=1000.0, ds=5.0, max_steps=300,
                  zero_hopf=False, lyapunov=False, log=None, callback=None) -> Curve:
    """The neutral curve through a Hopf point (a Point of a branch, type "hopf"), continued in
    (Re, c_lambda) both ways across the interval c_lambda while Re <= re_max, as one Curve from
    its lower to its upper c_lambda end (bifurc.curves.neutral_curve_from)."""
    if not isinstance(point, Point) or point.type != "hopf":
        raise ParameterError("neutral_curve needs a Hopf point (a Point of type 'hopf', e.g. "
                             "ch.branch(..., stability=True).hopf[0])")
    lo, hi = _pair("c_lambda", c_lambda)
    c = point.par.c_lambda
    if not lo <= c <= hi:
        raise ParameterError(f"c_lambda = ({lo:g}, {hi:g}) must hold the point's c_lambda = {c:g}")
    ch = point.channel.with_parameters(point.par)
    problem = ChannelTwoParameters(ch, ch.par)
    pieces = [neutral_curve_from(problem, point.U, point.re, c, point.omega, lo, hi, direction,
                                 re_max=check_positive("re_max", re_max), ds=ds, max_steps=max_steps,
                                 zero_hopf={} if zero_hopf else None, lyapunov=lyapunov,
                                 callback=callback, log=log)
              for direction in (-1, 1) if (c > lo if direction < 0 else c < hi)]
    data = joined(*pieces) if len(pieces) == 2 else pieces[0]
    return Curve(ch, data, "hopf")


def orbit(point, amplitude=0.05, *, steps=100, method="gmres", multipliers=12, multiplier_radius=0.5,
          tol=1e-8, band=(2.0, 5), re_offset=None, say=None, log=None, progress=None) -> Orbit:
    """The limit cycles born at a Hopf point (a Point of type "hopf"): at the N-step period
    map's own Hopf point (N = steps), the cycles of amplitude A = amplitude and A/2 with Re
    free, each started from the normal form's second-order cycle (bifurc.orbit_start); their
    law Re - Re_0 = a A^2 and radial multiplier give the criticality.  re_offset D instead of
    amplitude: the cycle D in Re past the map's Hopf point.  Multipliers: at least
    `multipliers`, doubled until the smallest |mu| < multiplier_radius; method gmres or
    newton-picard.  say/log/progress: text and progress callbacks (None: quiet)."""
    if not isinstance(point, Point) or point.type != "hopf":
        raise ParameterError("orbit needs a Hopf point (a Point of type 'hopf')")
    ch = point.channel.with_parameters(point.par)
    return _orbit_run(ch, point.U, point.branch or "given", True, amplitude, point.omega, steps, method,
                      multipliers, multiplier_radius, tol, band, re_offset, say, log, progress)


def resume(path, callback=None, log=None, on_period=None):
    """Continue the run checkpointed in `path` as the uninterrupted run would: a branch file
    (SteadyBranch; callback(continuation.Branch) after every point) or a cycle checkpoint
    (Cycle; callback(step info), on_period(k, cycle, t)).  A finished branch is returned as
    it is."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ParameterError(f"resume: no such file {path}")
    if os.path.exists(f"{path}.meta.json"):
        meta = load_checkpoint_meta(path)
        ch = channel_of(meta, kind=Channel)
        summary, result = run_cycle(ch, ch.par, resume=path, callback=callback, log=log, on_period=on_period)
        return Cycle(ch, meta, summary, result.series, result.U, path)
    data = trace_branch(None, None, None, None, resume=path, callback=callback, log=log)
    return SteadyBranch(channel_of(data.settings["metadata"], kind=Channel), data, path)


def _pair(name, value):
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a pair (lo, hi) of numbers (got {value!r})") from None
    if name == "c_lambda" and not 0 < a:
        raise ParameterError(f"{name} must be > 0 (got {value!r})")
    if not a != b:
        raise ParameterError(f"{name} = {value!r}: the two ends must differ")
    return a, b


def _band(band):
    return check_band(band)
