"""The continuation loop: predictor, corrector, step control, events, storage.

One accepted step: predict along the unit tangent (or secant) by ds, correct on the
bordered system (continuation.corrector), take the new tangent, and reject the step (halve
ds, retry) if the corrector failed or the tangent turned by more than max_tangent_angle (a
sign of a jump to another branch or across a sharp fold). Then test the events on the step,
locate their zeros, append the point, save, report.

With the chord corrector every step factorises J once, at its predicted point: that is
the chord matrix of the step (its distance to the corrected point is the predictor error,
O(ds^2), so the contraction is Newton-like), it gives the tangent at the new point by a few
refinement sweeps against J assembled there, and it serves, with the previous step's, the
events located on the step. No factorisation is carried from step to step, so a resumed
run repeats the uninterrupted one. Events are located on
the stored step: a first guess from the cubic Hermite interpolant of the two end points and
tangents (for the parameter bound and folds), or regula falsi on the end values, each trial
point corrected with the held factorisation (solves, no new factorisation).

A problem with its own corrector and tangent (continuation.problem; e.g. periodic orbits by
shooting) takes the same loop, its points from problem.correct and problem.tangent
(continuation.own_solver); events with their own location strategy (Event.locate) use it.
"""
from __future__ import annotations

import math
import os
import time
import numpy as np

from .branch import Branch, SpecialPoint, goes_on
from .bordering import JacobianFactorization
from .corrector import (arclength_constraint, arclength_inner, arclength_norm,
                        correct, correct_chord, natural_constraint, refined_tangent, tangent_from)
from .events import BoundEvent, Event, FoldEvent, hidden_fold_pair, locate_zero
from .fold import refine_fold
from .own_solver import last_observables, own_point, special_from_location
from .parameters import ContinuationParameters
from .problem import EngineProblem, Tangent
from .steps import LocationFailed as _LocationFailed
from .steps import Point as _Point
from .steps import Step as _Step
from .steps import locate_on_step

__all__ = ["continuation", "ContinuationError"]

STATISTICS = ("accepted_steps", "rejected_steps", "angle_rejections", "corrector_failures",
              "newton_iterations", "factorizations", "factorizations_steps",
              "factorizations_events", "factorizations_folds", "solves", "chord_refreshes",
              "wall_time")


CHORD_GROWTH = 2.0     # largest step growth factor of the chord step control


class ContinuationError(RuntimeError):
    """The run could not start (e.g. the initial point does not converge)."""


def continuation(problem, u0=None, p0=None, params: ContinuationParameters | None = None,
                 events=(), resume=None, callback=None, metadata=None) -> Branch:
    """Trace the branch of R(u, p) = 0 through (u0, p0), or resume a saved run.

    problem: see continuation.problem. u0 (1-D array), p0: a guess of a point on the branch,
        corrected at fixed p0 first. params: ContinuationParameters (defaults if None).
    events: user Event objects (folds and bounds are added from params).
    resume: path of a saved branch. An interrupted run (stop_reason "interrupted: ...", or
        still "running": the file of a hard-killed run) continues from its last point with
        its saved settings; with `params` given, any branch continues with those (e.g. more
        max_steps); a finished branch without new params is returned as it is. Pass the same
        events again; the run saves to the file it resumes (also when the saved settings
        name another: a copy resumed elsewhere leaves the original alone), unless the params
        given have a save_path of their own.
    callback(branch): called after every accepted point (progress rows, tqdm bars).
    metadata: a JSON-able dict stored in branch.settings["metadata"] (what the caller needs
        to rebuild the problem on resume, e.g. model parameters and mesh); kept on resume.
    Returns the Branch; on an exception (KeyboardInterrupt included) the branch computed so
    far is saved with stop_reason "interrupted: ..." and the exception propagates.
    """
    if resume is not None:
        branch = Branch.load(resume)
        if params is None:
            if not goes_on(branch.stop_reason):
                return branch     # it finished with these settings: nothing left to do
            # the saved settings hold the path the run was started with; the resumed run
            # writes to the file it resumes (a copy resumed elsewhere leaves the original alone)
            params = ContinuationParameters.from_dict(branch.settings["parameters"]).replace(
                save_path=os.fspath(resume))
        if params.save_path is None:
            params = params.replace(save_path=os.fspath(resume))
        run = _Run(EngineProblem(problem, branch.resume["u"].size), params, events, callback, branch)
        run.resume_from_branch()
    else:
        if u0 is None or p0 is None:
            raise ValueError("continuation needs u0 and p0 (or resume=path)")
        params = params or ContinuationParameters()
        params.validate()
        u0 = np.array(u0, dtype=float).ravel()
        run = _Run(EngineProblem(problem, u0.size), params, events, callback, Branch())
        run.start(u0, float(p0), metadata or {})
    return run.loop()


class _Run:
    def __init__(self, problem: EngineProblem, params, user_events, callback, branch):
        self.problem, self.params, self.callback, self.branch = problem, params, callback, branch
        for e in user_events:
            if not isinstance(e, Event):
                raise TypeError(f"events must be continuation.Event objects, got {e!r}")
        self.events = list(user_events)
        if params.detect_folds and params.method == "arclength":
            self.events.append(FoldEvent(params.fold_tolerance))
        obs = problem.observables
        if params.p_max < math.inf:
            self.events.append(BoundEvent("p_max", lambda u, p: p, params.p_max, True,
                                          on_parameter=True))
        if params.p_min > -math.inf:
            self.events.append(BoundEvent("p_min", lambda u, p: p, params.p_min, False,
                                          on_parameter=True))
        for name, (lo, hi) in params.observable_bounds.items():
            value = (lambda name: lambda u, p: obs(u, p)[name])(name)
            self.events.append(BoundEvent(f"observable_bounds[{name!r}] upper", value, hi, True))
            self.events.append(BoundEvent(f"observable_bounds[{name!r}] lower", value, lo, False))
        self.stats = {k: branch.statistics.get(k, 0) for k in STATISTICS}
        self.previous = None            # point before `current` (secant predictor)
        self.stopped = False
        self.own = problem.own_solver   # the problem's corrector and tangent, not the engine's
        self.chord = not self.own and params.corrector_for(problem.n) == "chord"
        self.factorization = None       # chord: JacobianFactorization near `current`
        self.last_rates = None          # chord: (contraction / ds^2, angle / ds) of the last step

    # ------------------------------------------------------------------ start
    def start(self, u0, p0, metadata):
        prm, problem = self.params, self.problem
        t0, f0, s0 = time.perf_counter(), problem.factorizations, problem.solves
        fixed_p = natural_constraint(u0, p0, 1.0, 0.0)
        if self.own:      # its tangent oriented by the direction of the first step
            self.current, why = own_point(problem, u0, p0, fixed_p, None,
                                          natural_constraint(u0, p0, prm.direction, 0.0))
            if self.current is None:
                raise ContinuationError(f"the initial point at p0 = {p0} did not converge: {why}")
        elif self.chord:    # full Newton (refresh_rate 0): one factorisation of J per iteration
            c = correct_chord(problem, u0, p0, fixed_p, prm.newton_tol,
                              prm.max_newton_iterations, None, refresh_rate=0.0)
        else:
            c = correct(problem, u0, p0, fixed_p, prm.newton_tol, prm.max_newton_iterations)
        if not self.own:
            if not c.converged:
                raise ContinuationError(f"the initial point at p0 = {p0} did not converge: {c.reason}")
            if self.chord:
                t = refined_tangent(problem, prm.theta, c.factorization, fixed_p, c.u, c.p)
                self.factorization = c.factorization
            else:
                t = tangent_from(problem, prm.theta, c.factorization)   # t.p > 0
            self.current = _Point(c.u, c.p, Tangent(prm.direction * t.u, prm.direction * t.p),
                                  problem.observables(c.u, c.p), c.iterations)
        missing = set(prm.observable_bounds) - set(self.current.observables)
        if missing:
            raise ValueError(f"observable_bounds name unknown observables {sorted(missing)}; "
                             f"the problem gives {sorted(self.current.observables)}")
        self.g_values = self._event_values(self.current)
        for e in self.events:
            if isinstance(e, BoundEvent) and self.g_values[id(e)] > 0:
                raise ValueError(f"the initial point violates the bound {e.name} = {e.bound}")
        self.branch.settings = dict(parameters=prm.to_dict(), n=problem.n,
                                    events=[e.name for e in self.events],
                                    problem=type(problem.problem).__name__, metadata=metadata)
        self.ds = prm.ds
        self.stats["newton_iterations"] += self.current.iterations
        self.stats["factorizations"] += problem.factorizations - f0
        self.stats["solves"] += problem.solves - s0
        self.stats["wall_time"] += time.perf_counter() - t0
        self._record(self.current, 0.0)
        self._accepted(self.current)
        self._save()

    def resume_from_branch(self):
        r, own = self.branch.resume, self.problem.problem
        if self.own:      # the point's observables came with its correction; its solution is saved
            solution = None
            if callable(getattr(own, "restore_solution", None)):
                record = {k[len("solution_"):]: v for k, v in r.items() if k.startswith("solution_")}
                solution = own.restore_solution(record, np.array(r["u"]), float(r["p"]))
            observables = last_observables(self.branch)
        else:
            solution, observables = None, self.problem.observables(r["u"], r["p"])
        self.current = _Point(np.array(r["u"]), float(r["p"]),
                              Tangent(np.array(r["tangent_u"]), float(r["tangent_p"])),
                              observables, solution=solution)
        if "previous_u" in r:
            self.previous = _Point(np.array(r["previous_u"]), float(r["previous_p"]), None)
        self.ds = float(r["next_ds"])
        if "last_contraction_rate" in r:
            self.last_rates = (float(r["last_contraction_rate"]), float(r["last_turning_rate"]))
        self.g_values = self._event_values(self.current)
        self.branch.settings["parameters"] = self.params.to_dict()   # a later resume uses these

    # ------------------------------------------------------------------ loop
    def loop(self) -> Branch:
        prm, problem = self.params, self.problem
        t_run, f_run, s_run = time.perf_counter(), problem.factorizations, problem.solves
        wall0, fact0 = self.stats["wall_time"], self.stats["factorizations"]
        solves0 = self.stats["solves"]

        def update_totals():
            self.stats["wall_time"] = wall0 + time.perf_counter() - t_run
            self.stats["factorizations"] = fact0 + problem.factorizations - f_run
            self.stats["solves"] = solves0 + problem.solves - s_run
        try:
            while not self.stopped:
                accepted = False
                if self.stats["accepted_steps"] >= prm.max_steps:
                    self._stop(f"max_steps = {prm.max_steps} reached")
                else:
                    accepted = self._step_with_retries()
                update_totals()
                self._save()
                if accepted and self.callback is not None:
                    self.callback(self.branch)
        except BaseException as exc:
            self._stop(f"interrupted: {type(exc).__name__}: {exc}")
            update_totals()
            self._save()
            raise
        return self.branch

    def _step_with_retries(self):
        """Halve the step until one is accepted; False if even ds_min fails.
        self.ds changes only on success, so an interrupted run resumes with the same step."""
        prm, problem = self.params, self.problem
        f0, ds, rejected = problem.factorizations, self.ds, False
        while True:
            step, why = self._try_step(ds)
            if step is not None:
                break
            rejected = True
            self.stats["rejected_steps"] += 1
            if prm.step_control == "threshold":    # halved, and never tried below ds_min
                ds = 0.5 * ds
                if ds < prm.ds_min:
                    self._stop(f"step failed at ds = {2 * ds:.3g}, halved below ds_min = {prm.ds_min}: {why}")
                    return False
                continue
            if ds <= prm.ds_min:
                self.stats["factorizations_steps"] += problem.factorizations - f0
                self._stop(f"step failed at ds_min = {prm.ds_min}: {why}")
                return False
            ds = max(0.5 * ds, prm.ds_min)
        self.stats["factorizations_steps"] += problem.factorizations - f0
        self._advance(step)
        self.ds = self._next_step_size(step, rejected)
        return True

    def _try_step(self, ds):
        """One predictor-corrector attempt; returns (_Step, "") or (None, why it failed)."""
        prm, problem, a = self.params, self.problem, self.current
        direction = self._predictor_direction()
        if prm.method == "natural":
            constraint = natural_constraint(a.u, a.p, prm.direction, ds)
        else:
            constraint = arclength_constraint(problem, prm.theta, a.u, a.p, direction, ds)
        guess_u, guess_p = a.u + ds * direction.u, a.p + ds * direction.p
        if self.own:
            return self._own_step(a, direction, constraint, guess_u, guess_p, ds)
        if self.chord:    # J factorised at the predicted point: the chord matrix of the step
            c = correct_chord(problem, guess_u, guess_p, constraint, prm.newton_tol,
                              prm.max_chord_iterations,
                              JacobianFactorization(problem, guess_u, guess_p),
                              max_refreshes=prm.max_chord_refreshes)
            self.stats["chord_refreshes"] += c.refreshes
        else:
            c = correct(problem, guess_u, guess_p, constraint, prm.newton_tol,
                        prm.max_newton_iterations)
        self.stats["newton_iterations"] += c.iterations
        if not c.converged:
            self.stats["corrector_failures"] += 1
            return None, f"corrector at ds = {ds:.3g}: {c.reason}"
        end_factorization = None
        if self.chord:     # the same factorisation, refined against J at the new point
            # (to 1e-6: the tangent predicts and tests the angle; the old engine's was off
            # by the last Newton update; located points refine to 1e-11)
            end_factorization = c.factorization
            tangent = refined_tangent(problem, prm.theta, end_factorization, constraint, c.u, c.p,
                                      rtol=1e-6)
        else:
            tangent = tangent_from(problem, prm.theta, c.factorization)
        angle = self._angle(a.tangent, tangent)
        if angle > prm.max_tangent_angle:
            self.stats["angle_rejections"] += 1
            return None, (f"tangent turned by {math.degrees(angle):.1f} deg > max_tangent_angle"
                          f" at ds = {ds:.3g} (possible branch jump)")
        if prm.detect_folds and prm.method == "arclength" and ds > prm.ds_min:
            # two folds close together (near a cusp) leave dp/ds with the same sign at both
            # ends, so the fold event cannot see them; the step's Hermite profile of p can
            h = arclength_norm(problem, prm.theta, c.u - a.u, c.p - a.p)
            if h > 0 and hidden_fold_pair(a.tangent.p, tangent.p, (c.p - a.p) / h) is not None:
                self.stats["fold_pair_refinements"] = self.stats.get("fold_pair_refinements", 0) + 1
                return None, (f"dp/ds turns twice inside the step at ds = {ds:.3g} (a fold pair "
                              f"stepped over): refined")
        end = _Point(c.u, c.p, tangent, problem.observables(c.u, c.p), c.iterations,
                     c.contraction)
        return _Step(a, end, constraint, ds, angle, end_factorization, self.factorization,
                     direction), ""

    def _own_step(self, a, direction, constraint, guess_u, guess_p, ds):
        """_try_step with the problem's own corrector and tangent."""
        end, why = own_point(self.problem, guess_u, guess_p, constraint, a, constraint)
        if end is None:
            self.stats["corrector_failures"] += 1
            return None, f"corrector at ds = {ds:.3g}: {why}"
        self.stats["newton_iterations"] += end.iterations
        angle = self._angle(a.tangent, end.tangent)
        if angle > self.params.max_tangent_angle:
            self.stats["angle_rejections"] += 1
            return None, (f"tangent turned by {math.degrees(angle):.1f} deg > max_tangent_angle"
                          f" at ds = {ds:.3g} (possible branch jump)")
        return _Step(a, end, constraint, ds, angle, direction=direction), ""

    def _predictor_direction(self) -> Tangent:
        """Unit tangent or secant; for natural continuation scaled to dp = direction."""
        prm, a = self.params, self.current
        if prm.predictor == "secant" and self.previous is not None:
            du, dp = a.u - self.previous.u, a.p - self.previous.p
        else:
            du, dp = a.tangent.u, a.tangent.p
        scale = abs(dp) if prm.method == "natural" else arclength_norm(self.problem, prm.theta, du, dp)
        return Tangent(du / scale, dp / scale)

    def _angle(self, t0, t1):
        cos = arclength_inner(self.problem, self.params.theta, t0, t1)
        return math.acos(min(1.0, max(-1.0, cos)))

    def _next_step_size(self, step, rejected):
        prm = self.params
        if prm.step_control == "threshold":
            easy = step.end.iterations <= prm.optimal_newton_iterations
            return min(prm.ds_max, max(prm.ds_min, step.ds * (prm.step_growth if easy else 1.0)))
        if self.chord:
            # The contraction rate grows like the predictor error, ~ kappa ds^2, and the
            # turning angle like ds; both coefficients grow fast towards a fold, so their
            # growth over the last step is extrapolated. Aim at chord_contraction and at
            # 0.6 max_tangent_angle: a rejected step costs a factorisation, and an accepted
            # one only one.
            kappa = max(step.end.contraction, 1e-6) / step.ds**2
            turning = max(step.angle, 1e-9) / step.ds
            grow_k = min(10.0, max(1.0, kappa / self.last_rates[0])) if self.last_rates else 1.0
            grow_t = min(10.0, max(1.0, turning / self.last_rates[1])) if self.last_rates else 1.0
            self.last_rates = (kappa, turning)
            ds_new = min(math.sqrt(prm.chord_contraction / (kappa * grow_k)),
                         0.6 * prm.max_tangent_angle / (turning * grow_t))
            factor = min(CHORD_GROWTH, max(0.5, ds_new / step.ds))
        else:
            factor = min(2.0, max(0.5, prm.optimal_newton_iterations / max(step.end.iterations, 1)))
        # No growth right after a rejection or when the tangent already turns by half the
        # allowed angle: the next step would likely be rejected and cost factorisations.
        if rejected or step.angle > 0.5 * prm.max_tangent_angle:
            factor = min(factor, 1.0)
        return min(prm.ds_max, max(prm.ds_min, step.ds * factor))

    # ------------------------------------------------------------------ events
    def _event_values(self, point):
        return {id(e): e.value(point) for e in self.events}

    def _advance(self, step: _Step):
        new_values = self._event_values(step.end)
        located, ending = [], None
        for e in self.events:
            g_a, g_b = self.g_values[id(e)], new_values[id(e)]
            tolerance = e.tolerance or self.params.event_tolerance
            if not e.crossed(g_a, g_b, tolerance) or (e.ends_run and ending is not None):
                continue
            if e.ends_run:          # the first one ends the run; later ones are not tested
                ending = e
            item = self._locate(step, e, g_a, g_b)
            if item is not None:
                located.append(item)
        located.sort(key=lambda item: item[0].s)
        bound = next((item for item in located if item[0].kind == "bound"), None)
        index = len(self.branch) - 1
        for special, _ in located:
            if special.kind != "bound" and (bound is None or special.s <= bound[0].s):
                special.index = index
                self.branch.special_points.append(special)
        self.previous, end, ds = step.start, step.end, step.ds
        self.factorization = step.factorization
        if ending is not None and bound is None:
            self._stop(f"reached {ending.name}")
        if bound is not None:
            self._stop(f"reached {bound[0].name} = {self._bound_value(bound[0].name)}")
            if bound[0].s <= 0:          # started on the bound, heading out: no new point
                return
            end, ds = bound[1], bound[0].s
        self.current = end
        self.g_values = new_values if bound is None else self._event_values(end)
        self.stats["accepted_steps"] += 1
        self._record(end, ds)
        self._accepted(end)

    def _bound_value(self, name):
        return next(e.bound for e in self.events if e.name == name)

    def _point_at(self, step: _Step, s):
        """The branch point at arclength s of the step (chord predictor, same constraint)."""
        prm, problem, a, b = self.params, self.problem, step.start, step.end
        sigma = s / step.ds
        if self.own:
            point, why = own_point(problem, a.u + sigma * (b.u - a.u), a.p + sigma * (b.p - a.p),
                                   step.constraint.at(s), a, step.constraint)
            if point is None:
                raise _LocationFailed(why)
            return point
        c = correct(problem, a.u + sigma * (b.u - a.u), a.p + sigma * (b.p - a.p),
                    step.constraint.at(s), prm.newton_tol, prm.max_newton_iterations)
        if not c.converged:
            raise _LocationFailed(c.reason)
        tangent = tangent_from(problem, prm.theta, c.factorization,
                               refine_at=(c.u, c.p, step.constraint))
        return _Point(c.u, c.p, tangent, problem.observables(c.u, c.p), c.iterations)

    def _point_along(self, step: _Step, s):
        """The branch point at arclength s of the step, predicted from its start along its
        direction (an event's own location strategy: Event.locate)."""
        a, d = step.start, step.direction
        if not self.own:
            raise TypeError("Event.locate needs a problem with its own corrector (continuation.problem)")
        point, why = own_point(self.problem, a.u + s * d.u, a.p + s * d.p, step.constraint.at(s), a,
                               step.constraint)
        if point is None:
            raise _LocationFailed(why)
        return point

    def _locate(self, step: _Step, event: Event, g_a, g_b):
        """(SpecialPoint, _Point) for the zero of the event on the step; None if the event's
        own strategy makes no special point."""
        if event.locate is not None:
            location = event.locate(step, lambda s: self._point_along(step, s), g_a, g_b)
            if location is None:
                return None
            return special_from_location(event, step, location, self._special_state), location.point
        if isinstance(event, FoldEvent) and self.params.refine_folds:
            if self.problem.has_second_derivative:
                special = self._refine_fold(step, g_a, g_b)
                if special.data.get("converged"):
                    return special, None
                note = f"minimally augmented Newton failed ({special.data['reason']}); "
            else:
                note = "problem has no second_derivative; "
        else:
            note = ""
        f0 = self.problem.factorizations
        tolerance = event.tolerance or self.params.event_tolerance

        def evaluate(s):
            point = self._point_at(step, s)
            return event(point.u, point.p, point.tangent), point
        try:
            if self.chord:
                s, g, point, evaluations, converged, how = locate_on_step(
                    self.problem, self.params, self.stats, step, event, g_a, g_b, tolerance)
                note += how
            else:
                s, g, point, evaluations, converged = locate_zero(evaluate, 0.0, g_a, step.ds,
                                                                  g_b, tolerance)
                note += "sign change located by Illinois regula falsi on arclength"
        except _LocationFailed as exc:
            s, g, point, evaluations, converged = step.ds, g_b, None, 0, False
            note += f"location failed ({exc}), special point at the step end; "
        point = point or step.end
        if point.tangent is None:      # a bound: the last point needs its tangent
            point.tangent = refined_tangent(self.problem, self.params.theta,
                                            step.nearest_factorization(s), step.constraint,
                                            point.u, point.p)
        spent = self.problem.factorizations - f0
        self.stats["factorizations_events" if event.kind != "fold" else "factorizations_folds"] += spent
        data = dict(method=note,
                    converged=bool(converged), evaluations=evaluations, factorizations=spent,
                    test_function=float(g))
        if event.kind == "fold":
            data["null_vector"] = point.tangent.u / np.linalg.norm(point.tangent.u)
        special = SpecialPoint(event.kind, event.name, point.p, -1, float(s), point.observables,
                               point.tangent.p, self._special_state(point.u), data)
        return special, point

    def _refine_fold(self, step: _Step, g_a, g_b):
        prm, problem, a, b = self.params, self.problem, step.start, step.end
        sigma = g_a / (g_a - g_b)    # t_p interpolated linearly to zero
        f0 = problem.factorizations
        c = problem.weighted((1 - sigma) * a.tangent.u + sigma * b.tangent.u)
        fold = refine_fold(problem, a.u + sigma * (b.u - a.u), a.p + sigma * (b.p - a.p), c,
                           tol=prm.fold_tolerance, residual_tol=prm.newton_tol,
                           max_iterations=prm.fold_max_iterations,
                           factorization=step.nearest_factorization(sigma * step.ds)
                           if self.chord else None, direct=not self.chord)
        self.stats["factorizations_folds"] += problem.factorizations - f0
        s = step.constraint.at(0.0).residual(fold.u, fold.p)
        converged = fold.converged
        reason = fold.reason
        if converged and not -0.5 * step.ds <= s <= 1.5 * step.ds:
            converged, reason = False, f"converged to a fold outside the step (s = {s:.3g})"
        data = dict(method="minimally augmented Newton", converged=converged, reason=reason,
                    iterations=fold.iterations, factorizations=fold.factorizations,
                    step_norms=fold.step_norms, residual_norm=fold.residual_norm,
                    test_function=fold.test_function)
        if fold.null_vector is not None:
            data.update(null_vector=fold.null_vector, adjoint_vector=fold.adjoint_vector)
        return SpecialPoint("fold", "fold", fold.p, -1, float(s), problem.observables(fold.u, fold.p),
                            0.0, self._special_state(fold.u), data)

    # ------------------------------------------------------------------ storage
    def _special_state(self, u):
        return None if self.params.store_states == "none" else np.array(u)

    def _record(self, point: _Point, ds):
        prm, index = self.params, len(self.branch)
        keep = prm.store_states == "all" or (isinstance(prm.store_states, int)
                                             and not isinstance(prm.store_states, bool)
                                             and index % prm.store_states == 0)
        self.branch.add_point(point.p, point.observables, ds, point.iterations, point.tangent.p,
                              state=point.u if keep else None,
                              tangent=np.append(point.tangent.u, point.tangent.p)
                              if keep and prm.store_tangents else None)

    def _accepted(self, point):
        accepted = getattr(self.problem.problem, "accepted", None)
        if self.own and callable(accepted):
            accepted(point.solution)

    def _stop(self, reason):
        self.stopped = True
        self.branch.stop_reason = reason

    def _save(self):
        cur = self.current
        self.branch.resume = dict(u=cur.u, p=cur.p, tangent_u=cur.tangent.u,
                                  tangent_p=cur.tangent.p, next_ds=self.ds)
        if self.previous is not None:
            self.branch.resume.update(previous_u=self.previous.u, previous_p=self.previous.p)
        if self.last_rates is not None:
            self.branch.resume.update(last_contraction_rate=self.last_rates[0],
                                      last_turning_rate=self.last_rates[1])
        record = getattr(self.problem.problem, "solution_record", None)
        if self.own and callable(record) and cur.solution is not None:
            self.branch.resume.update({f"solution_{k}": v for k, v in record(cur.solution).items()})
        self.branch.statistics = dict(self.stats)
        if self.params.save_path:
            self.branch.save(self.params.save_path)
