"""Events along a branch: test functions whose sign changes mark special points.

An event is an object with a test function g(u, p, tangent) -> float. After every accepted
step the engine compares the sign of g at the two ends of the step; on a change it locates
the zero by the Illinois variant of regula falsi on the step's arclength s, each trial point
being corrected back onto the branch (see `locate_zero`). Folds are the event
g = dp/ds (parameter part of the unit tangent); bounds on p and on observables are events
that end the run.

An event may bring its own location strategy (`Event.locate`, returning a `Location`), e.g.
on a periodic-orbit family, where a multiplier crossing is located on fixed-p orbits rather
than on the branch; it may test its own crossing rule (`Event.crossed`: a change of a count),
read the problem's own solution object at a point (`Event.value`), and end the run
(`Event.ends_run`; `ReachEvent`: the first point on or past a level).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["Event", "FoldEvent", "BoundEvent", "ReachEvent", "Location", "locate_zero"]


class Event:
    """A user test function g(u, p, tangent) -> float; special points are its zeros.

    name: label of the special points it produces; tolerance: |g| at which a zero counts as
    located (None: ContinuationParameters.event_tolerance). The tangent is a
    continuation.Tangent (fields u, p), unit in the arclength norm.
    """

    kind = "event"
    # True if g may be evaluated at interpolated (not corrected) points: cheap, no state.
    # The engine then takes its first guess of the zero from the step's Hermite interpolant.
    interpolable = False
    # True: the run ends after the first step on which the event is crossed, at the step's
    # end point as corrected (of several such events crossed on one step, the first in the
    # list of events ends it and the others are not tested)
    ends_run = False
    # The event's own location strategy, or None (the engine's regula falsi on arclength):
    # a method locate(step, point_at, g_a, g_b) -> Location or None (no special point), with
    # step a continuation.steps.Step (its start and end Points: u, p, tangent, observables,
    # solution) and point_at(s) the corrected Point at arclength s of the step, predicted
    # from its start along step.direction (raises continuation.steps.LocationFailed).
    locate = None

    def __init__(self, name: str, g, tolerance: float | None = None):
        if not callable(g) and type(self).value is Event.value:
            raise TypeError("Event needs a callable g(u, p, tangent)")
        if tolerance is not None and not tolerance > 0:
            raise ValueError(f"tolerance = {tolerance!r} of event {name!r} must be > 0")
        self.name, self.g, self.tolerance = str(name), g, tolerance

    def __call__(self, u, p, tangent) -> float:
        return float(self.g(u, p, tangent))

    def value(self, point) -> float:
        """g at an engine point (fields u, p, tangent, solution); events on a problem's own
        solution objects (e.g. the multipliers of an orbit) read point.solution here."""
        return self(point.u, point.p, point.tangent)

    def crossed(self, g_a, g_b, tolerance) -> bool:
        """Is there a special point on the step whose ends have the values g_a, g_b? A sign
        change, unless both values are zero to tolerance: a sign flip between two values
        already zero to tolerance is rounding noise (e.g. dp/ds along a branch at constant
        p), not a special point."""
        return (g_a * g_b < 0 or (g_b == 0 and g_a != 0)) and max(abs(g_a), abs(g_b)) > tolerance

    def __repr__(self):
        return f"{type(self).__name__}({self.name!r})"


class FoldEvent(Event):
    """Limit point: the parameter component of the tangent changes sign."""

    kind = "fold"
    interpolable = True

    def __init__(self, tolerance: float | None = None):
        super().__init__("fold", lambda u, p, tangent: tangent.p, tolerance)


def hidden_fold_pair(dp0, dp1, mean_slope):
    """Does dp/ds change sign twice inside a step whose ends have the same sign?

    dp0, dp1: the parameter components of the unit tangents at the step's ends, mean_slope:
    (p1 - p0) / h over its chord length h.  These fix the cubic Hermite interpolant of p(s)
    on the step, exact where p(s) is a cubic, as it is next to a cusp (two folds close
    together); its derivative q(sigma), sigma = s / h in [0, 1], is the quadratic
        q = dp0 + (6 m - 4 dp0 - 2 dp1) sigma + (3 dp0 + 3 dp1 - 6 m) sigma^2.
    Returns sigma of its extremum when that lies inside the step with the other sign (a fold
    pair the step may have stepped over: refine it), else None."""
    if dp0 * dp1 <= 0:
        return None                           # a sign change: the fold event sees it
    b = 6 * mean_slope - 4 * dp0 - 2 * dp1
    c = 3 * dp0 + 3 * dp1 - 6 * mean_slope
    if c == 0 or not 0 < -b / (2 * c) < 1:
        return None
    sigma = -b / (2 * c)
    q = dp0 + b * sigma + c * sigma**2
    return sigma if q * dp0 < 0 else None


class BoundEvent(Event):
    """Leaving an interval: g = value - hi (or lo - value) turns positive; ends the run."""

    kind = "bound"

    def __init__(self, name: str, value_of, bound: float, upper: bool, tolerance=None,
                 on_parameter=False):
        sign = 1.0 if upper else -1.0
        super().__init__(name, lambda u, p, t: sign * (value_of(u, p) - bound), tolerance)
        self.bound, self.upper = float(bound), upper
        # a bound on p itself: its point is the corrected point at p = bound
        self.on_parameter = self.interpolable = bool(on_parameter)

    def crossed(self, g_a, g_b, tolerance) -> bool:
        return g_b > 0


class ReachEvent(Event):
    """The run ends at the first point on or past value_of(u, p) = level, from either side
    (after folds too): g = value - level is zero or changes sign on the step. Unlike a
    BoundEvent the point is kept as corrected, not moved onto the level, and no special
    point is made (e.g. the p_end of a periodic-orbit family)."""

    kind = "reach"
    ends_run = True

    def __init__(self, name: str, value_of, level: float):
        super().__init__(name, lambda u, p, t: value_of(u, p) - level)
        self.level = float(level)

    def crossed(self, g_a, g_b, tolerance) -> bool:
        return g_a * g_b <= 0

    def locate(self, step, point_at, g_a, g_b):
        return None


@dataclass
class Location:
    """Where an event's own strategy (Event.locate) put its special point on a step.

    s: arclength offset from the step's start (the step constraint's coordinate); point: the
    corrected continuation.steps.Point there, or None: the location failed and the special
    point is interpolated linearly between the step's ends at fraction s / ds (parameter and
    observables; no state), which `method` says. data: more results for SpecialPoint.data.
    """
    s: float
    point: object
    converged: bool
    evaluations: int
    method: str
    test_function: float = math.nan
    data: dict = field(default_factory=dict)


NOISE_FACTOR = 100.0    # |g| within this many tolerances: as near zero as a noisy g gets
NOISE_RTOL = 1e-6       # ... which locates the zero once the bracket is this small (against
                        # the first), the zero's place known to that fraction of the step
BRACKET_RTOL = 1e-10    # a bracket this small against the first one: stop in any case


def locate_zero(evaluate, s_a, g_a, s_b, g_b, tolerance, max_iterations=40):
    """Zero of g(s) bracketed by [s_a, s_b] (g_a, g_b of opposite signs, or g_b == 0).

    evaluate(s) -> (g, payload) corrects the point at arclength s onto the branch.
    Illinois regula falsi: superlinear like the secant method but keeps the bracket, halving
    the weight of an end point that is kept twice. Stops at |g| <= tolerance or when the
    bracket has shrunk to rounding level.  A test function whose noise (from the corrector's
    tolerance) exceeds `tolerance` never meets it: on dynamic the turning-point test function
    of a Hopf curve (values 1e-2 at the step's ends) kept |g| at 1e-10 - 6e-9 across a
    bracket of 6e-11 in s, and 40 evaluations would have cost two hours.  So the zero is
    also located when |g| is within NOISE_FACTOR tolerances and the bracket within
    NOISE_RTOL of the first; and the search stops at BRACKET_RTOL of the first bracket,
    not converged unless |g| is that small (otherwise a jump: the sign changes without a
    zero, e.g. two eigenvalues swap places).
    Returns (s, g, payload, evaluations, converged); payload None means the zero is an end
    point of the bracket.
    """
    if g_b == 0.0:
        return s_b, 0.0, None, 0, True
    last_replaced = None
    s, g, payload = s_b, g_b, None
    first_width = abs(s_b - s_a)
    for evaluation in range(1, max_iterations + 1):
        s = (s_a * g_b - s_b * g_a) / (g_b - g_a)
        g, payload = evaluate(s)
        width = abs(s_b - s_a)
        if abs(g) <= tolerance or width <= 4e-16 * max(abs(s_a), abs(s_b)):
            return s, g, payload, evaluation, True
        near_zero = abs(g) <= NOISE_FACTOR * tolerance
        if (near_zero and width <= NOISE_RTOL * first_width) or width <= BRACKET_RTOL * first_width:
            return s, g, payload, evaluation, near_zero
        if math.copysign(1.0, g) == math.copysign(1.0, g_b):
            s_b, g_b = s, g
            if last_replaced == "b":      # a kept twice: halve its weight
                g_a *= 0.5
            last_replaced = "b"
        else:
            s_a, g_a = s, g
            if last_replaced == "a":
                g_b *= 0.5
            last_replaced = "a"
    return s, g, payload, max_iterations, False
