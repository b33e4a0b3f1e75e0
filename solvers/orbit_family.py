"""Cycles from a Hopf point and families of cycles in a parameter (generic; see solvers/orbits.py).

Start at a Hopf point (u_H, p_H, omega, phi: B phi i omega = -J phi, the linearisation's
solution u_H + A Re(phi e^{i omega t})): guess U0 = u_H + A Re(phi), T = 2 pi / omega, and solve
the periodic problem with p free and the amplitude fixed, <U0 - u_H, e> = A (e = Re phi / |Re phi|^2),
phase <U0 - u_H, Im phi> = 0.  The cycle then tells its own side: two amplitudes give the law
p - p_0 = a A^2 (p_0 = the discrete map's Hopf value, p_H + O(h^2)); the radial multiplier
(the nontrivial real one nearest 1) inside the unit circle means the cycle attracts within the
centre manifold: supercritical; outside: subcritical.  (A ~ sqrt(|p - p_H| / |a|) then gives
the amplitude for a target p.)

Family: pseudo-arclength on x = (U0, T, p), inner product <a, b> = w_U a_U.b_U + a_T b_T + a_p b_p
(w_U = 1/n by default), run by the continuation engine (continuation.continuation) on
solvers.orbit_continuation.OrbitFamilyProblem: each corrector a free-p solve_orbit whose extra
row is the arclength condition, the tangent from one GMRES on the bordered Jacobian.  Events
between accepted points (solvers.orbit_continuation, continuation.Event objects): fold of
cycles (the tangent's p component changes sign), period doubling (the number of real
multipliers below -1 changes), Neimark-Sacker (the number of complex multipliers outside the
unit circle changes), period growth (T above T_max, e.g. approach to a homoclinic orbit;
orbit_events.fit_log_period fits T = -a log|p - p_c| + b).  orbit_events.locate_crossing
refines a multiplier crossing by regula falsi on fixed-p orbits.  Branch switching at a period
doubling: cycle_from_period_doubling (the period-2 branch of Phi o Phi along the Floquet vector
of -1).  Checkpoint: the family's continuation.Branch file, saved after every point
(checkpoint=PATH); resume=PATH continues from it as the uninterrupted run would
(solvers.orbit_branch.load_family reads it).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from continuation import ContinuationParameters, continuation
from continuation.events import ReachEvent

from .orbit_branch import FamilyRecord, family_stop_reason, read_family_branch
from .orbit_continuation import (ARCLENGTH_SCALE, THETA, MultiplierEvent, OrbitFamilyProblem, OrbitFoldEvent,
                                 PeriodGrowthEvent)
from .orbit_events import FamilyPoint, OrbitFamily
from .orbits import Orbit, OrbitError, OrbitStats, Trajectory, floquet_vector, solve_orbit

__all__ = ["HopfPoint", "HopfStart", "cycle_from_hopf", "FamilyPoint", "OrbitFamily", "continue_orbits",
           "normalised_eigenvector", "DoublingStart", "cycle_from_period_doubling"]


@dataclass
class HopfPoint:
    u: np.ndarray          # equilibrium at the Hopf point
    p: float               # parameter value
    omega: float           # imaginary part of the critical eigenvalue (> 0)
    phi: np.ndarray        # complex eigenvector: -J phi = i omega B phi


def normalised_eigenvector(phi):
    """phi e^{i theta} with Re phi orthogonal to Im phi and |Re phi| >= |Im phi|, |phi| = 1."""
    phi = np.asarray(phi, dtype=complex)
    a, b, c = phi.real @ phi.real, phi.imag @ phi.imag, phi.real @ phi.imag
    phi = phi * np.exp(0.5j * np.arctan2(-2 * c, a - b))
    return phi / np.linalg.norm(phi)


@dataclass
class HopfStart:
    orbit: Orbit                   # the cycle at amplitude A
    amplitudes: tuple              # (A, A/2)
    parameters: tuple              # p at those amplitudes
    law: float                     # a in p - p_0 = a A^2
    hopf_estimate: float           # p_0 (discrete map's Hopf value)
    radial_multiplier: float
    criticality: str               # "supercritical" | "subcritical"
    predictions: list = None       # with predict: per amplitude {A, p, T, p_error, T_error, u_error}

    def amplitude_at(self, p):
        """A = sqrt((p - p_0) / a): the start amplitude for a cycle at p (on the cycles' side)."""
        ratio = (p - self.hopf_estimate) / self.law
        if not ratio > 0:
            raise ValueError(f"p = {p} is on the side of the Hopf point without small cycles "
                             f"(p_0 = {self.hopf_estimate}, law a = {self.law})")
        return float(np.sqrt(ratio))


def cycle_from_hopf(problem, hopf: HopfPoint, N, amplitude, on_orbit=None, predict=None,
                    **options) -> HopfStart:
    """Cycles at amplitudes A and A/2 from a Hopf point; options go to solve_orbit.
    amplitude A: of the guess u_H + A Re(phi) (phi normalised to |phi| = 1, Re phi _|_ Im phi).
    predict(A, phi) -> (U0, T, p): a better guess of the cycle at amplitude A (the normal
    form's, continuation.normalform.HopfNormalForm.cycle); each orbit then starts from it
    and HopfStart.predictions says how far it was from the converged cycle.
    on_orbit(A, orbit): called as each of the two orbits converges, before the next is solved
    (its trajectory still held), so that a caller can write it at once: on a large mesh one
    orbit is an hour's work, and a failure of the A/2 solve must not lose the A orbit.
    The A orbit's factorisations are released (Trajectory.release) before the A/2 orbit is
    solved (memory: one period map's N + k factors at a time; continue_orbits recomputes them)."""
    if not amplitude > 0:
        raise ValueError(f"amplitude must be > 0, got {amplitude!r}")
    if not hopf.omega > 0:
        raise ValueError(f"hopf.omega must be > 0, got {hopf.omega!r}")
    phi = normalised_eigenvector(hopf.phi)
    u = np.asarray(hopf.u, dtype=float)
    e = phi.real / (phi.real @ phi.real)
    orbits, predictions = [], []
    first_subspace = options.pop("subspace", None)       # Newton-Picard's first basis (then recycled)
    for A in (amplitude, amplitude / 2):
        guess = orbits[-1] if orbits else None
        if predict is not None:
            U0, T, p = predict(A, phi)
        else:
            U0 = u + A * phi.real if guess is None else u + (guess.U0 - u) / 2
            T = 2 * np.pi / hopf.omega if guess is None else guess.T
            p = hopf.p if guess is None else guess.p
        if orbits:                 # only its U0, T, p are used from here: one map's factors at a time
            orbits[0].trajectory.release()
        orbits.append(solve_orbit(problem, U0, T, p, N, phase=(u, -phi.imag),
                                  constraint=(e, 0.0, 0.0, A + e @ u),
                                  subspace=orbits[-1].subspace if orbits else first_subspace, **options))
        if predict is not None:
            o = orbits[-1]
            predictions.append({"A": float(A), "p": float(p), "T": float(T),
                                "p_error": float(p - o.p), "T_error": float(T - o.T),
                                "u_error": float(np.linalg.norm(U0 - o.U0) / np.linalg.norm(o.U0 - u)),
                                "newton_iterations": int(o.stats.newton_iterations)})
        if on_orbit is not None:
            on_orbit(A, orbits[-1])
    (o1, o2), A = orbits, amplitude
    law = (o1.p - o2.p) / (A ** 2 - (A / 2) ** 2)
    m = o2.nontrivial_multipliers()
    real = m[np.abs(m.imag) <= 1e-8 * np.maximum(1, np.abs(m))].real
    if real.size == 0:
        raise OrbitError("no real nontrivial multiplier near 1 (is this a Hopf point?)")
    radial = float(real[np.argmin(np.abs(real - 1))])
    return HopfStart(o1, (A, A / 2), (o1.p, o2.p), law, o1.p - law * A ** 2, radial,
                     "supercritical" if radial < 1 else "subcritical", predictions or None)


@dataclass
class DoublingStart:
    orbit: Orbit                   # the period-2 cycle at amplitude A (repeats = 2, T ~ 2 T_PD)
    amplitudes: tuple              # (A, A/2) along the Floquet vector
    parameters: tuple              # p at those amplitudes
    law: float                     # a in p - p_0 = a A^2
    pd_estimate: float             # p_0: the doubled map's branch point
    multiplier: float              # the PD orbit's multiplier nearest -1
    floquet_vector: np.ndarray     # w (|w| = 1), M w = mu w


def cycle_from_period_doubling(problem, orbit: Orbit, amplitude, **options) -> DoublingStart:
    """Branch switching at a period doubling: the period-2 cycles of amplitudes A and A/2.
    orbit: a cycle at (or near) the crossing (p a float; e.g. family.special[i]["orbit"]; its
    factorisations may be released: one period map is recomputed).  w: the Floquet vector of
    the multiplier nearest -1.  The doubled map Phi o Phi (repeats = 2: the same N-step map
    twice, so the PD orbit is an exact fixed point and the pitchfork is not broken by the
    start steps; continue the branch with repeats=2) is solved from U0 + A w, 2T with p free,
    amplitude <U0' - U0, w> = A and phase <U0' - U0, Udot(0)> = 0 (the PD branch is a pitchfork of the doubled map, tangent w, so fixing the
    amplitude and freeing p is the well-posed start, as at a Hopf point); A/2 gives the law
    p - p_0 = a A^2 (a > 0: the doubled cycles lie on the side p > p_0).  options: solve_orbit."""
    if not amplitude > 0:
        raise ValueError(f"amplitude must be > 0, got {amplitude!r}")
    keys = ("start_levels", "step_tol", "dense_limit", "factorize")
    traj = Trajectory(problem, orbit.U0, orbit.T, orbit.p, orbit.N,
                      **{k: v for k, v in options.items() if k in keys})
    options = {**options, "repeats": 2}
    mu, w = floquet_vector(traj, -1.0, k=options.get("n_multipliers", 6),
                           dense_limit=options.get("multiplier_dense_limit", 60))
    if not isinstance(mu, float) or mu > 0:
        raise OrbitError(f"the multiplier nearest -1 is {mu}: not a period doubling")
    u, v = np.asarray(orbit.U0, dtype=float), traj.udot_end.copy()
    del traj
    orbits = []
    for A in (amplitude, amplitude / 2):
        guess = orbits[-1] if orbits else None
        if guess is not None:
            guess.trajectory.release()
        U0 = u + A * w if guess is None else u + (guess.U0 - u) / 2
        orbits.append(solve_orbit(problem, U0, 2 * orbit.T if guess is None else guess.T,
                                  orbit.p if guess is None else guess.p, orbit.N, phase=(u, v),
                                  constraint=(w, 0.0, 0.0, A + w @ u), **options))
    (o1, o2), A = orbits, amplitude
    law = (o1.p - o2.p) / (A ** 2 - (A / 2) ** 2)
    return DoublingStart(o1, (A, A / 2), (o1.p, o2.p), law, o1.p - law * A ** 2, mu, w)


def continue_orbits(problem, orbit: Orbit, *, p_end, ds=0.05, ds_min=1e-5, ds_max=0.5, max_steps=200,
                    direction=1, T_max=None, weight_U=None, tol=1e-9, gmres_rtol=1e-10, n_multipliers=6,
                    keep_orbits=False, fold_tol=1e-8, callback=None, on_special=None, checkpoint=None,
                    resume=None, metadata=None, checkpoint_extra=None, **options) -> OrbitFamily:
    """Pseudo-arclength continuation of a cycle family from `orbit` (p a float) until a step
    reaches or crosses p = p_end (possibly after folds), or another stop (T_max, max_steps, ds_min).

    ds, ds_min, ds_max: arclength step (weighted norm, module notes); halved on failure (the run
      stops once it would fall below ds_min), x1.5 after a corrector of at most 3 Newton
      iterations.  direction: +1/-1, the sign of dp of the first step.
    T_max: stop when the period exceeds it (period growth).  max_steps: accepted points.
    weight_U: w_U (default 1/n).  tol, gmres_rtol and options (N is orbit.N): as solve_orbit.
    n_multipliers, and multiplier_radius r in options: every point's count grows until the
    smallest computed |mu| < r (FamilyPoint.complete: all multipliers outside r, the trivial
    one included, are known, so no crossing hides behind the computed ones); the next point
    starts from the count the last one needed.  Without r exactly n_multipliers.
    keep_orbits: keep each converged Orbit (family.orbits) with its factorisations; otherwise
    the factorisations of every orbit (the start's included) are released once its tangent is
    known (Trajectory.release: states and derivatives stay).
    Special points (family.special, dicts with kind, p, T, orbit): folds refined by a secant on
    the tangent's p component (to |t_p| <= fold_tol), period doubling and Neimark-Sacker by
    locate_crossing; if a refinement fails the point is interpolated and orbit is None.
    callback(FamilyPoint) after each accepted point; on_special(dict) for each special point
    as soon as it is found (before that point's callback; the period growth that ends the run
    after it).
    checkpoint: a path; the family's continuation.Branch is saved there after every point
    (the start's included) and at the stop, atomically (solvers.orbit_branch.load_family reads
    it).  metadata: a JSON-able dict saved with it (kept on resume); checkpoint_extra(): a dict
    of arrays and plain values saved with every checkpoint (the caller's state as of that
    point, e.g. the rows written so far; FamilyCheckpoint.extra).
    resume: the path of such a checkpoint: continue from it instead of `orbit` (pass None), as
    the uninterrupted run would (the same points, bitwise, where the factorisations and eigen
    solves are reproducible), saving to `checkpoint` (default: the file resumed); the other
    options must be the run's (ValueError naming the first that differs; ds and direction are
    the checkpoint's); a family that had stopped is returned as it is.  Its points before the
    resume come from the file, its located orbits as orbit_events.SavedOrbit, family.orbits
    None there; stats continue from the checkpoint's counts (a new OrbitStats unless options
    has one).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    if not 0 < ds_min <= ds <= ds_max:
        raise ValueError(f"need 0 < ds_min <= ds <= ds_max, got {ds_min}, {ds}, {ds_max}")
    settings = dict(p_end=p_end, ds_min=ds_min, ds_max=ds_max, max_steps=max_steps, T_max=T_max,
                    weight_U=weight_U, tol=tol, gmres_rtol=gmres_rtol, n_multipliers=n_multipliers,
                    fold_tol=fold_tol, **options)
    settings = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in settings.items()
                if v is None or isinstance(v, (bool, int, float, str, np.generic))}
    opts = dict(tol=tol, gmres_rtol=gmres_rtol, **options)
    if resume is not None:
        saved = read_family_branch(resume)
        recorded = saved.settings["metadata"]["orbit_family"]
        differ = sorted(k for k in set(settings) | set(recorded) if settings.get(k) != recorded.get(k))
        if differ:
            k = differ[0]
            raise ValueError(f"resume: {k} = {settings.get(k)!r} differs from the run's {recorded.get(k)!r}")
        r = saved.resume
        n, N, start, first = r["u"].size - 1, int(r["solution_N"]), None, len(saved)
        opts.setdefault("stats", OrbitStats(**r["solution_stats"]))
    else:
        n, N, start, first = orbit.U0.size, orbit.N, orbit, 0
        opts.setdefault("stats", orbit.stats)
    wU = 1.0 / n if weight_U is None else float(weight_U)
    family_problem = OrbitFamilyProblem(problem, start, N, n, wU, gmres_rtol, n_multipliers, opts,
                                        keep_orbits, checkpoint_extra)
    record = FamilyRecord(n, N, family_problem.kept if keep_orbits else None, first)
    if resume is not None:
        record.update(saved)                        # the points so far: reported in the run that found them
        if family_stop_reason(saved.stop_reason) != "":
            record.family.stop_reason = family_stop_reason(saved.stop_reason)
            record.family.stats = dict(r["solution_stats"])
            return record.family
    events = [OrbitFoldEvent(fold_tol), MultiplierEvent("period_doubling", family_problem),
              MultiplierEvent("neimark_sacker", family_problem), ReachEvent("p_end", lambda u, p: p, p_end)]
    if T_max is not None:
        events.append(PeriodGrowthEvent(T_max))

    def report(branch):
        for i, point, specials in record.update(branch):
            if i == 0:          # the start is not reported
                continue
            ending = [d for d in specials if d["kind"] == "period_growth"]     # reported after its point
            for d in specials if on_special else ():
                if d["kind"] != "period_growth":
                    on_special(d)
            if callback:
                callback(point)
            for d in ending if on_special else ():
                on_special(d)
    if resume is None:
        # the family's arclength is ARCLENGTH_SCALE times the engine's (solvers.orbit_continuation)
        params = ContinuationParameters(
            method="arclength", ds=ds / ARCLENGTH_SCALE, ds_min=ds_min / ARCLENGTH_SCALE,
            ds_max=ds_max / ARCLENGTH_SCALE, direction=direction, max_steps=max_steps, theta=THETA,
            step_control="threshold", step_growth=1.5, optimal_newton_iterations=3,
            max_tangent_angle=math.pi, detect_folds=False, store_states="all",
            save_path=None if checkpoint is None else os.fspath(checkpoint))
        branch = continuation(family_problem, np.concatenate([orbit.U0, [orbit.T]]), float(orbit.p), params,
                              events, callback=report, metadata={"orbit_family": settings, "caller": metadata})
    else:
        params = ContinuationParameters.from_dict(saved.settings["parameters"]).replace(
            save_path=os.fspath(checkpoint if checkpoint is not None else resume))
        branch = continuation(family_problem, params=params, events=events, resume=resume, callback=report)
    record.update(branch)
    record.family.stop_reason = family_stop_reason(branch.stop_reason)
    record.family.stats = vars(opts["stats"]).copy()
    return record.family
