"""Fold curves (continuation.foldcurve): the cusp normal form's analytic fold curves and
cusp, Taylor tests of the fold test function's derivatives, the low-rank bordered solve."""
import os

import numpy as np
import pytest
import scipy.sparse as sp

from continuation import ContinuationParameters, FoldCurveProblem, fold_curve
from continuation.codim2 import borders_path
from continuation.twoparam import LowRankBorderedFactorization, TwoParameterProblem
from curve_problems import CuspNormalForm, StateDependentMass
from taylor import ratios, taylor_remainders


@pytest.mark.parametrize("corrector", ["newton", "chord"])
def test_cusp_normal_form_fold_curve_and_cusp(corrector):
    """x' = mu1 + mu2 x - x^3: folds on 27 mu1^2 = 4 mu2^3 (x = +-sqrt(mu2/3)), cusp at
    mu1 = mu2 = 0. From the upper fold at mu2 = 1 the curve runs through the cusp onto the
    lower fold and back to mu2 = 1. Both correctors: "newton" (a fresh LU of M at every
    iterate) and "chord" (test function by refinement with a kept LU)."""
    x0 = 1 / np.sqrt(3)
    params = ContinuationParameters(ds=0.05, ds_max=0.1, direction=-1, p_max=1.0, max_steps=200,
                                    corrector=corrector)
    branch, curve = fold_curve(CuspNormalForm(), [x0 + 0.01], -2 * x0 / 3 + 0.01, 1.0, params)
    assert branch.stop_reason.startswith("reached p_max")
    mu1, mu2 = branch.observable("p1"), branch.p
    assert np.max(np.abs(27 * mu1**2 - 4 * mu2**3)) < 1e-8
    # the first point is the corrected guess: the fold of the one-parameter problem at mu2 = 1
    assert abs(mu1[0] + 2 * x0 / 3) < 1e-10 and abs(mu1[-1] - 2 * x0 / 3) < 1e-8
    cusps = branch.special("cusp")
    assert len(cusps) == 1 and cusps[0].data["converged"]
    assert abs(cusps[0].param) < 1e-8 and abs(cusps[0].observables["p1"]) < 1e-8
    assert abs(cusps[0].state[0]) < 1e-8                   # x = 0 at the cusp
    turning = branch.special(name="turning_p2")            # mu2 = 3 x^2 turns at the cusp
    assert len(turning) == 1 and abs(turning[0].param) < 1e-8
    assert not branch.special("bt")                        # w^T B v = 1 on the whole curve
    if corrector == "chord":     # one LU per accepted point, test functions by refinement
        assert branch.statistics["lu_factorizations"] <= 1.2 * branch.statistics["accepted_steps"]
        assert curve.refined_points > 3 * branch.statistics["accepted_steps"]


def test_one_lu_of_the_bordered_fold_matrix_per_point():
    """Every LU of a fold-curve run is of the (n+1) bordered matrix M: the engine's (n+2)
    corrector matrices (full Newton) are solved by the low-rank update of M's LU."""
    pb = CuspNormalForm()
    sizes = []
    x0 = 1 / np.sqrt(3)
    params = ContinuationParameters(ds=0.05, ds_max=0.1, direction=-1, p_min=0.2, max_steps=50,
                                    corrector="newton")
    original = TwoParameterProblem.factorize

    def spy(self, A):
        sizes.append(A.shape[0])
        return original(self, A)
    TwoParameterProblem.factorize = spy
    try:
        branch, curve = fold_curve(pb, [x0], -2 * x0 / 3, 1.0, params)
    finally:
        TwoParameterProblem.factorize = original
    assert set(sizes) == {2}
    assert branch.statistics["lu_factorizations"] == len(sizes) - 2   # two at construction


def _taylor_rows(curve, x, p2, dx, dp2, rows):
    f = lambda z: curve.residual(z[:-1], z[-1])
    derivative = curve.jacobian(x, p2) @ dx + curve.dparam(x, p2) * dp2
    _, rem = taylor_remainders(f, np.append(x, p2), np.append(dx, dp2), derivative, eps0=1e-3,
                               rows=rows)
    return ratios(rem), rem


@pytest.mark.parametrize("direction", ["u", "p1", "p2", "all"])
def test_fold_test_function_derivatives_taylor(direction):
    """g_u, g_p1, g_p2 (complex-step second derivatives, fixed borders) against g itself:
    the first-order remainder falls by 4 per halving."""
    pb = StateDependentMass()
    u, p1, p2 = np.array([0.7, -0.4, 0.9]), 1.3, 0.6
    curve = FoldCurveProblem(pb, u, p1, p2)
    x = curve.x0(u, p1)
    rng = np.random.default_rng(1)
    dx, dp2 = rng.standard_normal(4), 0.0
    if direction == "u":
        dx[3] = 0.0
    elif direction == "p1":
        dx[:3] = 0.0
    elif direction == "p2":
        dx[:], dp2 = 0.0, 1.0
    else:
        dp2 = 0.7
    r, rem = _taylor_rows(curve, x, p2, dx, dp2, rows=[3])
    assert rem[0] > 1e-12                  # a genuinely nonlinear g
    assert all(3.8 < q < 4.2 for q in r), r
    r_all, _ = _taylor_rows(curve, x, p2, dx, dp2, rows=None)
    assert all(3.8 < q < 4.2 for q in r_all), r_all


def test_complex_step_second_derivative_taylor():
    """TwoParameterProblem.second_derivative (complex step) is the derivative of the
    Jacobian and of dR/dp_i along (du, dp)."""
    pb = TwoParameterProblem(StateDependentMass(), 3)
    u, p = np.array([0.7, -0.4, 0.9]), np.array([1.3, 0.6])
    rng = np.random.default_rng(2)
    du, dp = rng.standard_normal(3), rng.standard_normal(2)
    dJ, (dR1, dR2) = pb.second_derivative(u, p, du, dp)
    z = rng.standard_normal(3)
    for f, d in ((lambda e: pb.jacobian(u + e * du, p + e * dp) @ z, dJ @ z),
                 (lambda e: pb.dparam(u + e * du, p + e * dp, 0), dR1),
                 (lambda e: pb.dparam(u + e * du, p + e * dp, 1), dR2)):
        _, rem = taylor_remainders(lambda e: f(e[0]), np.zeros(1), np.ones(1), d)
        assert all(3.8 < q < 4.2 for q in ratios(rem))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_low_rank_bordered_solve_matches_direct(k):
    """Solves with A (leading block J, k extra rows/columns) from the factorisation of
    [[J, b], [c^T, 0]] agree with a direct solve, plain and transposed."""
    rng = np.random.default_rng(k)
    n = 30
    J = sp.random(n, n, density=0.2, random_state=k) + 3 * sp.identity(n)
    b, c = rng.standard_normal(n), rng.standard_normal(n)
    M = sp.bmat([[J, b.reshape(n, 1)], [c.reshape(1, n), None]], format="csc")
    factor = TwoParameterProblem(CuspNormalForm(), 1).factorize(M)
    A = sp.bmat([[J, rng.standard_normal((n, k))],
                 [rng.standard_normal((k, n)), rng.standard_normal((k, k))]], format="csr")
    assert LowRankBorderedFactorization.applies(A, sp.csr_matrix(J), n)
    lr = LowRankBorderedFactorization(A, factor, b, c)
    y = rng.standard_normal(n + k)
    Ad = A.toarray()
    assert np.allclose(lr.solve(y), np.linalg.solve(Ad, y), rtol=0, atol=1e-12 * np.linalg.cond(Ad))
    assert np.allclose(lr.solve(y, transpose=True), np.linalg.solve(Ad.T, y), rtol=0,
                       atol=1e-12 * np.linalg.cond(Ad))
    assert not LowRankBorderedFactorization.applies(A + sp.eye(n + k), sp.csr_matrix(J), n)


def test_bad_weight_rejected():
    with pytest.raises(ValueError, match="p1_weight"):
        FoldCurveProblem(CuspNormalForm(), [0.5], -0.1, 1.0, p1_weight=0.0)


class RotatedCusp:
    """The cusp normal form x' = mu1 + mu2 x - x^3 with four slaved variables y' = -y + a x^2,
    seen through a fixed random rotation u = Q (x, y): the same fold curves
    27 mu1^2 = 4 mu2^3, but null vectors Q (1, 2 a x) / ... that turn along the curve."""

    def __init__(self, m=4, seed=3):
        rng = np.random.default_rng(seed)
        self.Q, _ = np.linalg.qr(rng.standard_normal((m + 1, m + 1)))
        self.a = rng.standard_normal(m)

    def _z(self, u):
        return self.Q.T @ u

    def residual(self, u, p):
        z = self._z(u)
        x, y = z[0], z[1:]
        return -self.Q @ np.concatenate([[p[0] + p[1] * x - x**3], -y + self.a * x**2])

    def jacobian(self, u, p):
        x = self._z(u)[0]
        m = self.a.size
        D = np.zeros((m + 1, m + 1), dtype=np.result_type(u, p))
        D[0, 0] = p[1] - 3 * x**2
        D[1:, 0] = 2 * self.a * x
        D[1:, 1:] = -np.eye(m)
        return sp.csr_matrix(-self.Q @ D @ self.Q.T)

    def dparam(self, u, p, i):
        x = self._z(u)[0]
        e = np.zeros(self.a.size + 1, dtype=np.result_type(u, p))
        e[0] = 1.0 if i == 0 else x
        return -self.Q @ e


def _borders_recorder(path, borders, then=None):
    """A callback keeping the borders of every accepted point from the curve's side file."""
    def callback(branch):
        with np.load(borders_path(str(path))) as data:
            assert int(data["index"]) == len(branch) - 1
            borders[int(data["index"])] = np.concatenate([data["b"], data["c"]])
        if then is not None:
            then(branch)
    return callback


def _rotated_cusp_curve(tmp_path, name, callback=None, resume=None):
    pb = RotatedCusp()
    x0 = 1 / np.sqrt(3)
    z = np.concatenate([[x0 + 0.01], pb.a * (x0 + 0.01)**2])
    params = ContinuationParameters(ds=0.05, ds_max=0.1, direction=-1, p_max=1.0, max_steps=200,
                                    save_path=str(tmp_path / name))
    return fold_curve(pb, pb.Q @ z, -2 * x0 / 3 + 0.01, 1.0, None if resume else params,
                      callback=callback, resume=resume)


@pytest.mark.parametrize("kill_after", [3, 15])
def test_killed_fold_curve_resumes_point_by_point(tmp_path, kill_after):
    """A fold curve killed after `kill_after` points (before and after the cusp) and resumed
    from its file (borders from the side file, continuation.codim2.borders_path) gives the
    uninterrupted curve entry by entry, and the same cusp."""
    reference_borders, resumed_borders = {}, {}
    reference, _ = _rotated_cusp_curve(
        tmp_path, "reference.npz", callback=_borders_recorder(tmp_path / "reference.npz",
                                                              reference_borders))
    mu1, mu2 = reference.observable("p1"), reference.p
    assert np.max(np.abs(27 * mu1**2 - 4 * mu2**3)) < 1e-8
    cusp = reference.special("cusp")
    assert len(cusp) == 1 and abs(cusp[0].param) < 1e-8
    assert 3 < reference.special("cusp")[0].index < 15 < len(reference) - 1

    count = {"n": 0}

    def kill(branch):
        count["n"] += 1
        if count["n"] == kill_after:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        _rotated_cusp_curve(tmp_path, "killed.npz", callback=kill)
    assert os.path.exists(borders_path(str(tmp_path / "killed.npz")))
    resumed, _ = _rotated_cusp_curve(
        tmp_path, "killed.npz", resume=str(tmp_path / "killed.npz"),
        callback=_borders_recorder(tmp_path / "killed.npz", resumed_borders))
    assert resumed.statistics["resumed_borders"] == "borders of the last point restored"
    # the resumed run solves with the borders of the uninterrupted one at every point (a
    # restart from fresh borders gets them up to sign only, and its Newton iterates differ)
    assert sorted(resumed_borders) == list(range(kill_after + 1, len(reference)))
    for index, borders in resumed_borders.items():
        np.testing.assert_allclose(borders, reference_borders[index], rtol=0, atol=1e-10)
    assert list(resumed.newton_iterations) == list(reference.newton_iterations)
    # the LUs of both parts are counted (the killed part's from the side file); the resume
    # costs at most a few fresh ones where the uninterrupted run refined with a kept LU
    lu, lu_reference = (b.statistics["lu_factorizations"] for b in (resumed, reference))
    assert lu_reference <= lu <= lu_reference + 3, (lu, lu_reference)
    assert len(resumed) == len(reference)
    np.testing.assert_allclose(resumed.p, reference.p, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(resumed.observable("p1"), reference.observable("p1"), rtol=1e-12,
                               atol=1e-12)
    assert resumed.stop_reason == reference.stop_reason
    assert [(s.kind, s.index) for s in resumed.special_points] == \
        [(s.kind, s.index) for s in reference.special_points]
    assert resumed.special("cusp")[0].param == pytest.approx(cusp[0].param, abs=1e-12)


def test_refined_solve_stops_at_the_rounding_level():
    """Refinement with the LU of a nearby matrix: where eps cond(A) ~ 1e-12 the updates stall
    above tol = 1e-13 |x| (a fresh LU is no better), and the solution is accepted, accurate
    to eps cond; where they stall above rounding_floor (cond 1e8: at 7e-10 |x|) it is
    refused.  (cond 1e6 stalls at 0.8-1.4e-11 |x|, right at the floor 1e-11: refused with
    the numpy/scipy of 2026-12-15, accepted with numpy 2.4.6 / scipy 1.17.1, so it tests
    nothing but the rounding of one BLAS.)"""
    from continuation.twoparam import ComplexSuperLU, refined_solve
    rng = np.random.default_rng(0)
    n = 200
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    b = rng.standard_normal(n)
    for cond, accepted in ((1e4, True), (1e8, False)):
        A = (Q * np.logspace(0, -np.log10(cond), n)) @ Q.T
        nearby = A + 1e-5 / cond * rng.standard_normal((n, n)) / np.sqrt(n)
        factor = ComplexSuperLU(sp.csc_matrix(A))
        x = refined_solve(sp.csr_matrix(nearby), factor, b)
        assert (x is not None) == accepted
        if accepted:     # stalled above tol (the former criterion refused it), yet accurate
            assert refined_solve(sp.csr_matrix(nearby), factor, b, rounding_floor=0.0) is None
            exact = np.linalg.solve(nearby, b)
            assert np.max(np.abs(x - exact)) < 1e-11 * np.max(np.abs(exact))
