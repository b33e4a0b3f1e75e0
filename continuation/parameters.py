"""Settings of a continuation run, validated on construction.

All quantities are dimensionless. Step sizes are measured in the weighted arclength norm
||(du, dp)||^2 = theta <du, du> + (1 - theta) dp^2 (see continuation.problem for <., .>),
or in units of the parameter for natural continuation.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

__all__ = ["ContinuationParameters"]

STATE_STORAGE = ("all", "special", "none")
CORRECTORS = ("auto", "chord", "newton")
STEP_CONTROLS = ("adaptive", "threshold")
NEWTON_BELOW = 16       # corrector="auto" uses "newton" for fewer unknowns than this


@dataclass
class ContinuationParameters:
    """Parameters of `continuation`; a bad value raises ValueError naming its allowed range.

    method: "arclength" (Keller pseudo-arclength, passes folds) or "natural" (steps in p;
        stops at a fold, where the Jacobian is singular).
    ds: initial step; ds_min, ds_max: the step stays in [ds_min, ds_max]. A failed step is
        halved and retried; the run stops when a step of ds_min fails.
    direction: +1 or -1, the initial sign of dp along the branch.
    p_min, p_max: the run stops where the branch leaves [p_min, p_max] (point located on
        the bound). observable_bounds: {name: (lo, hi)}, the same for observables.
    max_steps: number of accepted steps of the whole branch (a resumed run included).
    newton_tol: corrector convergence, max-norm of the residual R.
    max_newton_iterations: corrector iterations before the step counts as failed.
    optimal_newton_iterations: step adaptation aims at this many corrector iterations
        (grows the step when Newton is faster, shrinks it when slower, by at most 2x).
    corrector: "chord" (modified Newton factoring J alone, once per step at its predicted
        point; see continuation.corrector and continuation.bordering),
        "newton" (full Newton on the directly factorised bordered matrix) or "auto"
        (default): "newton" for n < 16 unknowns, where a factorisation costs no more than
        a residual and quadratic convergence saves residual evaluations, "chord" otherwise.
    max_chord_iterations: iterations of the chord corrector before the step counts as
        failed (each is one solve with a kept factorisation, much cheaper than a Newton
        iteration, and it contracts linearly, so more of them are allowed).
    chord_contraction: in (0, 0.5); the chord step control aims at this contraction rate
        |R_k+1| / |R_k| (it grows like the predictor error, ~ ds^2, since it measures how
        far the factorised J is from the current one); the step also aims at a turning
        angle of 0.6 max_tangent_angle. Rates above 0.5 call for a new factorisation.
    max_chord_refreshes: new factorisations allowed within one step's chord corrector
        (default 0: a step that contracts badly fails and is retried at half ds, with its
        factorisation at the new predicted point; measured cheaper than refreshing at the
        iterate on Bratu, the chain and the channel).
    step_control: "adaptive" (default): the chord corrector's contraction and turning-angle
        targets, or with "newton" the ratio optimal_newton_iterations / iterations (at most
        2x either way), and no growth right after a rejection; a failed step of ds_min ends
        the run. "threshold": the step grows by step_growth after a corrector of at most
        optimal_newton_iterations iterations (a rejection before it included) and stays as
        it is otherwise; a failed step is halved, and the run ends once the halved step would
        be below ds_min (ds_min itself is not tried). The periodic-orbit families
        (solvers.orbit_family) run on it: their correctors are whole shooting Newtons, whose
        iteration count says little more than easy or not.
    step_growth: the "threshold" control's growth factor, > 1.
    max_tangent_angle: radians in (0, pi]; a step whose tangent turns by more than this
        is rejected as a possible branch jump (pi disables the check).
    theta: weight of the state in the arclength norm, in (0, 1).
    predictor: "tangent" or "secant".
    detect_folds, refine_folds: locate folds (sign change of dp/ds) and refine them by
        Newton on the minimally augmented system (needs problem.second_derivative).
    fold_tolerance: Newton step (max-norm) at which fold refinement stops; also |dp/ds| at
        which a fold located by the tangent sign change is accepted.
    fold_max_iterations: Newton iterations of the fold refinement.
    event_tolerance: default |g| at which an event is located (events may set their own).
    save_path: the branch is written there after every accepted point (None: not saved).
    store_states: "all", "special" (special points only), "none", or k >= 1 (every k-th point).
    store_tangents: also keep the full tangent of every stored point.
    """

    method: str = "arclength"
    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.1
    direction: int = 1
    p_min: float = -math.inf
    p_max: float = math.inf
    max_steps: int = 100
    newton_tol: float = 1e-10
    max_newton_iterations: int = 8
    optimal_newton_iterations: int = 3
    corrector: str = "auto"
    max_chord_iterations: int = 16
    chord_contraction: float = 0.2
    max_chord_refreshes: int = 0
    step_control: str = "adaptive"
    step_growth: float = 1.5
    max_tangent_angle: float = math.pi / 6
    theta: float = 0.5
    predictor: str = "tangent"
    detect_folds: bool = True
    refine_folds: bool = True
    fold_tolerance: float = 1e-10
    fold_max_iterations: int = 10
    event_tolerance: float = 1e-10
    observable_bounds: dict = field(default_factory=dict)
    save_path: str | None = None
    store_states: str | int = "special"
    store_tangents: bool = False

    def __post_init__(self):
        self.validate()

    def validate(self):
        _choice("method", self.method, ("arclength", "natural"))
        _choice("predictor", self.predictor, ("tangent", "secant"))
        _choice("corrector", self.corrector, CORRECTORS)
        _choice("direction", self.direction, (1, -1))
        _choice("step_control", self.step_control, STEP_CONTROLS)
        if not (isinstance(self.step_growth, (int, float)) and math.isfinite(self.step_growth)
                and self.step_growth > 1):
            raise ValueError(f"step_growth = {self.step_growth!r} must be a finite number > 1")
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "fold_tolerance", "event_tolerance"):
            _positive(name, getattr(self, name))
        if self.ds_max < self.ds_min:
            raise ValueError(f"ds_max = {self.ds_max} must be >= ds_min = {self.ds_min}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ValueError(f"ds = {self.ds} must lie in [ds_min, ds_max] = "
                             f"[{self.ds_min}, {self.ds_max}]")
        for name in ("p_min", "p_max"):
            if not isinstance(getattr(self, name), (int, float)) or math.isnan(getattr(self, name)):
                raise ValueError(f"{name} must be a number (+-inf allowed), got {getattr(self, name)!r}")
        if not self.p_min < self.p_max:
            raise ValueError(f"p_min = {self.p_min} must be < p_max = {self.p_max}")
        for name in ("max_steps", "max_newton_iterations", "optimal_newton_iterations",
                     "fold_max_iterations"):
            _integer_at_least(name, getattr(self, name), 1)
        _integer_at_least("max_chord_iterations", self.max_chord_iterations, 1)
        _integer_at_least("max_chord_refreshes", self.max_chord_refreshes, 0)
        if not (isinstance(self.chord_contraction, (int, float)) and 0 < self.chord_contraction < 0.5):
            raise ValueError(f"chord_contraction = {self.chord_contraction!r} must be in (0, 0.5)")
        if self.optimal_newton_iterations > self.max_newton_iterations:
            raise ValueError(f"optimal_newton_iterations = {self.optimal_newton_iterations} must be "
                             f"in [1, max_newton_iterations = {self.max_newton_iterations}]")
        if not (isinstance(self.max_tangent_angle, (int, float))
                and 0 < self.max_tangent_angle <= math.pi):
            raise ValueError(f"max_tangent_angle = {self.max_tangent_angle!r} must be in (0, pi] "
                             "radians (pi disables the check)")
        if not (isinstance(self.theta, (int, float)) and 0 < self.theta < 1):
            raise ValueError(f"theta = {self.theta!r} must be in (0, 1)")
        if not isinstance(self.observable_bounds, dict):
            raise ValueError("observable_bounds must be a dict {name: (lo, hi)}")
        for name, bounds in self.observable_bounds.items():
            try:
                lo, hi = (float(b) for b in bounds)
            except (TypeError, ValueError):
                raise ValueError(f"observable_bounds[{name!r}] must be a pair (lo, hi), "
                                 f"got {bounds!r}") from None
            if not lo < hi:
                raise ValueError(f"observable_bounds[{name!r}] = ({lo}, {hi}) needs lo < hi")
        if not (self.store_states in STATE_STORAGE or
                (isinstance(self.store_states, int) and not isinstance(self.store_states, bool)
                 and self.store_states >= 1)):
            raise ValueError(f"store_states = {self.store_states!r} must be one of "
                             f"{STATE_STORAGE} or an integer k >= 1 (every k-th point)")
        for name in ("detect_folds", "refine_folds", "store_tangents"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.save_path is not None and not isinstance(self.save_path, str):
            self.save_path = str(self.save_path)

    def corrector_for(self, n: int) -> str:
        """The corrector used for a problem of n unknowns ("chord" or "newton")."""
        if self.corrector != "auto":
            return self.corrector
        return "newton" if n < NEWTON_BELOW else "chord"

    def replace(self, **changes) -> "ContinuationParameters":
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["observable_bounds"] = {k: [float(v[0]), float(v[1])]
                                  for k, v in self.observable_bounds.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ContinuationParameters":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown continuation parameters: {sorted(unknown)}")
        d = dict(d)
        d["observable_bounds"] = {k: tuple(v) for k, v in d.get("observable_bounds", {}).items()}
        return cls(**d)


def _choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} = {value!r} must be one of {allowed}")


def _positive(name, value):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r} must be a finite number > 0")


def _integer_at_least(name, value, lowest):
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= lowest):
        raise ValueError(f"{name} = {value!r} must be an integer >= {lowest}")
