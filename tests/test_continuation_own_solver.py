"""The engine with a problem's own corrector and tangent (continuation.problem), on the unit
circle u^2 + p^2 = 1: its fold at p = 1 (u = 0; detect_folds) located with the problem's corrector, a
ReachEvent ending the run past a level without moving the point onto it, and the "threshold"
step control (x step_growth after an easy corrector, halved on failure, stop below ds_min)."""
import math

import numpy as np
import pytest

from continuation import ContinuationParameters, continuation
from continuation.corrector import Correction
from continuation.events import ReachEvent
from continuation.problem import SolverFailure, Tangent

THETA = 0.5


class Circle:
    """R(u, p) = u^2 + p^2 - 1 with its own Newton on (R, constraint) and the exact tangent
    (-p, u); no residual, jacobian or dparam.  The corrector refuses a step longer than
    max_step (a model of a shooting Newton that fails from a far guess) and any point with
    p > p_fail."""

    def __init__(self, max_step=math.inf, p_fail=math.inf):
        self.max_step, self.p_fail, self.accepted_points = max_step, p_fail, []

    def correct(self, u, p, constraint, origin):
        if constraint.value > self.max_step:
            return Correction(u, p, False, 0, math.inf, "step too long for this corrector")
        x = np.array([float(u[0]), float(p)])
        for iteration in range(1, 30):
            r = np.array([x @ x - 1, constraint.residual(x[:1], x[1])])
            J = np.array([[2 * x[0], 2 * x[1]], [constraint.row_u[0], constraint.row_p]])
            x = x - np.linalg.solve(J, r)
            if abs(x @ x - 1) < 1e-14 and abs(constraint.residual(x[:1], x[1])) < 1e-14:
                break
        if x[1] > self.p_fail:
            raise SolverFailure(f"no point above p = {self.p_fail}")
        return Correction(x[:1], float(x[1]), True, iteration, abs(x @ x - 1), solution=("on the circle", *x),
                          observables={"angle": math.atan2(x[0], x[1])})

    def tangent(self, correction, orientation):
        t = np.array([-correction.p, correction.u[0]])     # R_u t_u + R_p t_p = 0
        t /= math.sqrt(THETA * t[0] ** 2 + (1 - THETA) * t[1] ** 2)   # unit in the engine's norm (W = 1)
        if orientation.row_u[0] * t[0] + orientation.row_p * t[1] < 0:
            t = -t
        return Tangent(t[:1], float(t[1]))

    def accepted(self, solution):
        self.accepted_points.append(solution)


def test_fold_and_reach_with_the_problems_own_corrector():
    circle = Circle()
    u0, p0 = -math.sqrt(0.75), -0.5
    params = ContinuationParameters(ds=0.1, ds_max=0.2, theta=THETA, max_steps=100, store_states="all")
    branch = continuation(circle, [u0], p0, params, events=[ReachEvent("u = 0.5", lambda u, p: u[0], 0.5)])
    (fold,) = branch.folds
    print(f"fold at p = {fold.param!r}, u = {fold.state}, {fold.data['method']}; stop: {branch.stop_reason}")
    assert abs(fold.param - 1) < 1e-12 and abs(fold.state[0]) < 1e-9        # the circle's fold: (0, 1)
    assert fold.data["converged"] and "regula falsi" in fold.data["method"]
    # the run ends at the first point with u >= 0.5, kept as corrected (on the circle, u > 0.5)
    u_last = branch.states[len(branch) - 1][0]
    assert branch.stop_reason == "reached u = 0.5" and 0.5 < u_last < branch.states[len(branch) - 2][0] + 0.2
    assert branch.states[len(branch) - 2][0] < 0.5 and abs(u_last ** 2 + branch.p[-1] ** 2 - 1) < 1e-13
    assert [sp.kind for sp in branch.special_points] == ["fold"]              # the reach makes none
    assert len(circle.accepted_points) == len(branch)                         # the start's first
    assert circle.accepted_points[-1][1:] == (u_last, branch.p[-1])
    assert branch.observable("angle")[0] == pytest.approx(math.atan2(u0, p0))


def test_threshold_step_control():
    circle = Circle(max_step=0.25, p_fail=0.8)
    params = ContinuationParameters(ds=0.1, ds_min=0.01, ds_max=0.4, theta=THETA, max_steps=50,
                                    step_control="threshold", step_growth=1.5, optimal_newton_iterations=3,
                                    store_states="all")
    branch = continuation(circle, [-1.0], 0.0, params)
    ds, its = branch.step_sizes, branch.newton_iterations
    print("steps", ds, "iterations", its, branch.stop_reason, branch.statistics["rejected_steps"])
    rejected = branch.statistics["rejected_steps"]
    for k in range(1, len(ds) - 1):        # x1.5 after <= 3 iterations, else the same; never above 0.25
        grown = ds[k] * (1.5 if its[k] <= 3 else 1.0)
        assert ds[k + 1] in (min(grown, 0.4), min(grown, 0.4) / 2, min(grown, 0.4) / 4)
    assert max(ds) <= 0.25 and rejected > 0 and 0.1 * 1.5 in ds
    # above p = 0.8 every step fails: halved until below ds_min, which is not tried
    assert branch.stop_reason.startswith("step failed at ds = ") and "halved below ds_min = 0.01" in branch.stop_reason
    assert branch.p[-1] <= 0.8
