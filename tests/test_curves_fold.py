"""Fold curves (continuation.foldcurve): the cusp normal form's analytic fold curves and
cusp, Taylor tests of the fold test function's derivatives, the low-rank bordered solve."""
import numpy as np
import pytest
import scipy.sparse as sp

from continuation import ContinuationParameters, FoldCurveProblem, fold_curve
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
