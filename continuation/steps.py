"""One accepted step as data, and the location of special points on it from its two ends.

A located point is corrected by the chord corrector with a factorisation the step already
holds (the one at its predicted end, or the previous step's near its start), so that
locating costs solves, not factorisations. First guesses come from the cubic Hermite
interpolant of the end points and tangents; events that may be evaluated at uncorrected
points (Event.interpolable: folds, the bound on p) get their zero from the interpolant, and
the bound on p is then one correction at p = bound; other events run regula falsi on
corrected points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .corrector import Constraint, correct_chord, natural_constraint, refined_tangent
from .events import BoundEvent, Event, locate_zero
from .problem import Tangent

__all__ = ["Point", "Step", "LazyTangent", "LocationFailed", "hermite", "corrected_at",
           "locate_on_step"]


@dataclass
class Point:
    u: np.ndarray
    p: float
    tangent: Tangent
    observables: dict = field(default_factory=dict)
    iterations: int = 0
    contraction: float = 0.0       # chord: largest contraction rate of its corrector
    solution: object = None        # a problem's own corrector: its object at the point


@dataclass
class Step:
    start: Point
    end: Point
    constraint: Constraint     # value = ds; .at(s) gives the point at arclength s on the step
    ds: float
    angle: float
    factorization: object = None   # chord: JacobianFactorization at end (its J and R_p)
    start_factorization: object = None   # chord: the one held at the start
    direction: Tangent = None      # the predictor's unit direction (the step predicts start + ds direction)

    def nearest_factorization(self, s):
        """The held factorisation closer to constraint coordinate s of the step."""
        if self.start_factorization is not None and s < 0.5 * self.ds:
            return self.start_factorization
        return self.factorization


class LazyTangent:
    """The tangent at a located point, computed only if an event reads it (it costs an
    assembly of J there and a few solves): acts as a Tangent (fields u, p)."""

    def __init__(self, compute):
        self._compute, self._value = compute, None

    def _get(self):
        if self._value is None:
            self._value = self._compute()
        return self._value

    u = property(lambda self: self._get().u)
    p = property(lambda self: self._get().p)

    def __iter__(self):
        return iter(self._get())


def hermite(step: Step, s):
    """(u, p, tangent) at constraint coordinate s of the step from the cubic Hermite
    interpolant of its end points and tangents (tangent interpolated linearly); the
    coordinate runs at rate row . t per unit arclength along the branch."""
    a, b, ds = step.start, step.end, step.ds
    row = step.constraint
    rates = [float(row.row_u @ t.u + row.row_p * t.p) for t in (a.tangent, b.tangent)]
    h = s / ds
    if min(rates) <= 0.1 * max(rates):       # the step turns too much for a cubic
        return (a.u + h * (b.u - a.u), a.p + h * (b.p - a.p),
                Tangent((1 - h) * a.tangent.u + h * b.tangent.u, (1 - h) * a.tangent.p + h * b.tangent.p))
    h00, h10, h01, h11 = 2 * h**3 - 3 * h**2 + 1, h**3 - 2 * h**2 + h, 3 * h**2 - 2 * h**3, h**3 - h**2
    ka, kb = h10 * ds / rates[0], h11 * ds / rates[1]
    u = h00 * a.u + h01 * b.u + ka * a.tangent.u + kb * b.tangent.u
    p = h00 * a.p + h01 * b.p + ka * a.tangent.p + kb * b.tangent.p
    t = Tangent((1 - h) * a.tangent.u + h * b.tangent.u, (1 - h) * a.tangent.p + h * b.tangent.p)
    return u, p, t


class LocationFailed(RuntimeError):
    pass


def corrected_at(problem, prm, stats, step: Step, s, need_tangent, constraint=None):
    """Chord correction of the Hermite point at s with the held factorisation nearer to s
    (solves only); constraint: another one than the step's at s. The tangent, if asked
    for, is computed when an event reads it."""
    guess_u, guess_p, _ = hermite(step, s)
    c = correct_chord(problem, guess_u, guess_p, constraint or step.constraint.at(s),
                      prm.newton_tol, prm.max_chord_iterations, step.nearest_factorization(s))
    stats["chord_refreshes"] += c.refreshes
    if not c.converged:
        raise LocationFailed(c.reason)
    tangent = LazyTangent(lambda: refined_tangent(problem, prm.theta, c.factorization,
                                                   step.constraint, c.u, c.p)) if need_tangent else None
    return Point(c.u, c.p, tangent, problem.observables(c.u, c.p), c.iterations)


def locate_on_step(problem, prm, stats, step: Step, event: Event, g_a, g_b, tolerance):
    """(s, g, point, evaluations, converged, method) of the event's zero on the step."""
    need_tangent = not isinstance(event, BoundEvent)

    def evaluate(s):
        point = corrected_at(problem, prm, stats, step, s, need_tangent)
        return event(point.u, point.p, point.tangent), point
    s_a, s_b, evaluations = 0.0, step.ds, 0
    if g_b == 0.0:
        return s_b, 0.0, None, 0, True, "zero at the step end"
    if event.interpolable:
        # first guess: the zero of g on the Hermite interpolant (no corrections)
        s0, _, _, _, _ = locate_zero(lambda s: (event(*hermite(step, s)), None),
                                     s_a, g_a, s_b, g_b, 1e-3 * tolerance)
        if getattr(event, "on_parameter", False):
            # the point at p = bound itself: one correction at fixed p
            a = step.start
            try:
                point = corrected_at(problem, prm, stats, step, s0, False,
                                     natural_constraint(a.u, a.p, 1.0, event.bound - a.p))
                g = event(point.u, point.p, None)
                if abs(g) <= tolerance:
                    s = step.constraint.at(0.0).residual(point.u, point.p)
                    return s, g, point, 1, True, "corrected at the bound from the Hermite guess"
            except LocationFailed:
                pass
        g0, point = evaluate(s0)
        evaluations += 1
        if abs(g0) <= tolerance:
            return s0, g0, point, 1, True, "zero of the Hermite interpolant, corrected"
        if math.copysign(1.0, g0) == math.copysign(1.0, g_b):
            s_b, g_b = s0, g0
        else:
            s_a, g_a = s0, g0
    s, g, point, more, converged = locate_zero(evaluate, s_a, g_a, s_b, g_b, tolerance)
    return (s, g, point, evaluations + more, converged,
            "regula falsi on arclength, trial points chord-corrected")
