"""S-shaped branch u^3 - u - p = 0: folds at p = +-2/(3 sqrt 3), u = -+1/sqrt 3."""
import math

import numpy as np
import pytest
import scipy.sparse as sp

from continuation import ContinuationParameters, Event, FunctionProblem, continuation

P_FOLD = 2.0 / (3.0 * math.sqrt(3.0))
U_FOLD = 1.0 / math.sqrt(3.0)


def s_curve(with_second_derivative=True):
    second = (lambda u, p, du, dp: (6 * u * du, np.zeros(1))) if with_second_derivative else None
    return FunctionProblem(lambda u, p: u**3 - u - p, lambda u, p: 3 * u**2 - 1,
                           lambda u, p: -np.ones(1), second_derivative=second,
                           observables=lambda u, p: {"u": float(u[0])})


def s_curve_2d():
    """The S-curve in the first unknown, with a slaved second one (u2 = u1^2) and a
    non-default inner product, to exercise vector states and inner_weights."""
    def residual(u, p):
        return np.array([u[0]**3 - u[0] - p, u[1] - u[0]**2])

    def jacobian(u, p):
        return sp.csr_matrix([[3 * u[0]**2 - 1, 0.0], [-2 * u[0], 1.0]])

    def second(u, p, du, dp):
        return sp.csr_matrix([[6 * u[0] * du[0], 0.0], [-2 * du[0], 0.0]]), np.zeros(2)

    return FunctionProblem(residual, jacobian, lambda u, p: np.array([-1.0, 0.0]),
                           second_derivative=second, inner_weights=np.array([0.7, 0.1]))


def lower_start():
    u = -1.3247   # near the root of u^3 - u + 1 = 0 (p = -1); corrected at the start
    return np.array([u]), -1.0


PARAMS = ContinuationParameters(ds=0.05, ds_max=0.3, p_min=-2.0, p_max=1.0, max_steps=200,
                                newton_tol=1e-12)


@pytest.mark.parametrize("with_second_derivative", [True, False])
@pytest.mark.parametrize("predictor", ["tangent", "secant"])
def test_two_folds_located_in_order(with_second_derivative, predictor):
    u0, p0 = lower_start()
    branch = continuation(s_curve(with_second_derivative), u0, p0, PARAMS.replace(predictor=predictor))
    folds = branch.folds
    assert [f.param > 0 for f in folds] == [True, False]       # upper fold first
    assert abs(folds[0].param - P_FOLD) < 1e-10
    assert abs(folds[1].param + P_FOLD) < 1e-10
    assert folds[0].index < folds[1].index
    # u too: without second derivatives this needs the tangent at the located point to be
    # exact (not the one from the previous Newton iterate's factorisation).
    assert abs(folds[0].state[0] + U_FOLD) < 1e-10
    assert abs(folds[1].state[0] - U_FOLD) < 1e-10
    method = folds[0].data["method"]
    if with_second_derivative:
        assert method == "minimally augmented Newton" and folds[0].data["factorizations"] <= 8
    else:
        assert "no second_derivative" in method and abs(folds[0].tangent_param) < 1e-10
    # p_max ends the run on the bound, and the whole branch solves the equation.
    assert branch.stop_reason == "reached p_max = 1.0"
    assert abs(branch.p[-1] - 1.0) < 1e-10
    u = branch.observable("u")
    assert np.all(np.abs(u**3 - u - branch.p) < 1e-9)
    assert np.all(np.diff(u) > 0)       # traversed in one sense, never jumping back


def test_two_dimensional_version_and_inner_weights():
    u0 = np.array([-1.3247, 1.7548])
    branch = continuation(s_curve_2d(), u0, -1.0, PARAMS)
    assert [round(f.param, 12) for f in branch.folds] == [round(P_FOLD, 12), round(-P_FOLD, 12)]
    v = branch.folds[0].data["null_vector"]
    assert np.allclose(np.abs(v), np.array([1.0, 2 * U_FOLD]) / math.sqrt(1 + 4 * U_FOLD**2))


def test_user_event_located_on_every_crossing():
    u0, p0 = lower_start()
    event = Event("p=0.2", lambda u, p, t: p - 0.2, tolerance=1e-12)
    zero_u = Event("u=0", lambda u, p, t: u[0])
    branch = continuation(s_curve(), u0, p0, PARAMS, events=[event, zero_u])
    hits = branch.special(name="p=0.2")
    roots = np.sort(np.roots([1.0, 0.0, -1.0, -0.2]).real)   # traversed with u increasing
    assert len(hits) == 3
    for hit, root in zip(hits, roots):
        assert abs(hit.param - 0.2) < 1e-12
        assert abs(hit.state[0] - root) < 1e-11
        assert hit.data["converged"]
    (zero,) = branch.special(name="u=0")
    assert abs(zero.state[0]) < 1e-10 and abs(zero.param) < 1e-10
    # Special points are recorded in branch order.
    positions = [(sp.index, sp.s) for sp in branch.special_points]
    assert positions == sorted(positions)


def test_direction_and_lower_bound():
    u0, p0 = lower_start()
    branch = continuation(s_curve(), u0, p0, PARAMS.replace(direction=-1, p_min=-1.5))
    assert branch.stop_reason == "reached p_min = -1.5"
    assert np.all(np.diff(branch.p) < 0) and branch.folds == []
    assert abs(branch.p[-1] + 1.5) < 1e-10


def test_max_steps_stops_and_step_adapts():
    u0, p0 = lower_start()
    branch = continuation(s_curve(), u0, p0, PARAMS.replace(max_steps=5))
    assert len(branch) == 6 and branch.stop_reason == "max_steps = 5 reached"
    assert branch.step_sizes[0] == 0.0 and branch.step_sizes[1] == pytest.approx(0.05)
    # Newton converges in <= 3 iterations here, so the step never shrinks.
    assert np.all(np.diff(branch.step_sizes[1:]) >= 0) and branch.step_sizes[-1] > 0.05


@pytest.mark.parametrize("eps", [1e-2, 1e-3])
def test_a_fold_pair_inside_one_step_is_refined_and_located(eps):
    """u^3 - eps u - p = 0 folds at p = -+2 (eps/3)^(3/2), 2.2e-3 and 7.0e-5 apart for eps 1e-2,
    1e-3: a step of 0.3 crosses both, with dp/ds > 0 at its ends, so the sign-change event
    alone sees neither.  The step's Hermite profile of p(s) (events.hidden_fold_pair) turns
    twice: the step is refined and both folds are located to 1e-10."""
    pb = FunctionProblem(lambda u, p: u**3 - eps * u - p, lambda u, p: 3 * u**2 - eps,
                         lambda u, p: -np.ones(1), second_derivative=lambda u, p, du, dp: (6 * u * du, np.zeros(1)))
    branch = continuation(pb, np.array([-1.0]), -1.0 + eps, PARAMS.replace(ds=0.3, ds_max=0.3))
    p_fold = 2 * (eps / 3) ** 1.5
    assert [f.param for f in branch.folds] == pytest.approx([p_fold, -p_fold], abs=1e-10)
    assert all(f.data["converged"] for f in branch.folds)
    assert branch.statistics["fold_pair_refinements"] >= 1
    assert branch.p[-1] == pytest.approx(1.0)


def test_hidden_fold_pair_is_exact_for_a_cubic_profile():
    """p(s) = s^3 - a s on [s0, s0 + h]: the pair at s = +-sqrt(a/3) is seen exactly when it
    lies inside the step, never when the step's dp/ds changes sign (the event's case) or
    when p(s) is monotone on it."""
    from continuation.events import hidden_fold_pair

    def ask(a, s0, h):
        dp = lambda s: 3 * s**2 - a
        return hidden_fold_pair(dp(s0), dp(s0 + h), ((s0 + h)**3 - a * (s0 + h) - s0**3 + a * s0) / h)
    assert ask(0.03, -0.5, 1.0) == pytest.approx(0.5)        # extremum at s = 0
    assert ask(0.03, -0.2, 1.0) == pytest.approx(0.2)
    assert ask(-0.03, -0.5, 1.0) is None                     # monotone: no folds
    assert ask(0.03, 0.2, 1.0) is None                       # the pair lies before the step
    assert ask(0.03, -0.05, 1.0) is None                     # one fold inside: a sign change
