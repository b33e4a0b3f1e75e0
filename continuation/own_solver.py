"""Steps of a problem with its own corrector and tangent (continuation.problem): one corrected
point, and the special point an event's own location strategy found (continuation.events).

The engine's sparse machinery (bordered Newton, chord factorisations, Hermite guesses, fold
refinement) is never used for such a problem; its points are the problem's corrections and
its events locate with the problem's corrector (Event.locate, or the engine's regula falsi
on arclength with trial points corrected by the problem).
"""
from __future__ import annotations

import math

import numpy as np

from .branch import SpecialPoint
from .problem import EngineProblem, SolverFailure
from .steps import Point

__all__ = ["own_point", "special_from_location", "last_observables"]


def own_point(problem: EngineProblem, u, p, constraint, origin, orientation):
    """(Point, "") corrected by the problem from the guess (u, p) with the extra equation
    `constraint`, with its tangent oriented by `orientation`; (None, why) if it failed."""
    own = problem.problem
    try:
        c = own.correct(u, p, constraint, origin)
        if not c.converged:
            return None, c.reason or "the corrector did not converge"
        tangent = own.tangent(c, orientation)
    except SolverFailure as exc:
        return None, str(exc)
    observables = c.observables if c.observables is not None else problem.observables(c.u, c.p)
    return Point(np.asarray(c.u, dtype=float), float(c.p), tangent, observables, c.iterations,
                 solution=c.solution), ""


def special_from_location(event, step, location, state_of) -> SpecialPoint:
    """The SpecialPoint of an event's own Location on the step (index set by the engine);
    state_of(u): the state kept (None if the run keeps none)."""
    data = dict(method=location.method, converged=bool(location.converged),
                evaluations=int(location.evaluations), factorizations=0,
                test_function=float(location.test_function), **location.data)
    q = location.point
    if q is None:      # interpolated: parameter, observables and dp/ds linear between the ends
        a, b = step.start, step.end
        f = location.s / step.ds
        observables = {k: a.observables[k] + f * (b.observables[k] - a.observables[k])
                       for k in a.observables if k in b.observables}
        return SpecialPoint(event.kind, event.name, a.p + f * (b.p - a.p), -1, float(location.s),
                            observables, a.tangent.p + f * (b.tangent.p - a.tangent.p), None, data)
    special = SpecialPoint(event.kind, event.name, q.p, -1, float(location.s), q.observables,
                           q.tangent.p if q.tangent is not None else math.nan, state_of(q.u), data)
    special.solution = q.solution
    return special


def last_observables(branch):
    """The observables of the branch's last point (those it has: a NaN is a column the point
    lacks), for a resumed point of a problem whose observables come with its corrections."""
    out = {}
    for name, column in branch.observables.items():
        if column and not math.isnan(column[-1]):
            out[name] = column[-1]
    return out
