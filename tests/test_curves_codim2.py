"""Codimension-2 points located on fold and Hopf curves (continuation.codim2), against
their exact positions: Bogdanov-Takens, zero-Hopf, neutral saddle, turning points."""
import numpy as np
import pytest

from continuation import ContinuationParameters, fold_curve, hopf_curve
from continuation.codim2 import fold_zero_hopf_test, hopf_zero_hopf_test
from curve_problems import BogdanovTakensNormalForm, ZeroHopfExample


def test_bt_located_on_the_fold_curve_of_the_bt_normal_form():
    """Fold curve b1 = b2^2/4 (x = -b2/2) traced from b2 = 1 to -1: w^T B v vanishes at
    the BT point b1 = b2 = 0 (to 1e-6), where b1 also turns."""
    params = ContinuationParameters(ds=0.05, ds_max=0.1, direction=-1, p_min=-1.0, max_steps=200)
    branch, _ = fold_curve(BogdanovTakensNormalForm(), [-0.5, 0.0], 0.25, 1.0, params)
    b2, b1 = branch.p, branch.observable("p1")
    assert branch.stop_reason.startswith("reached p_min")
    assert np.max(np.abs(b1 - b2**2 / 4)) < 1e-10
    bt = branch.special("bt")
    assert len(bt) == 1 and bt[0].data["converged"]
    assert abs(bt[0].param) < 1e-6 and abs(bt[0].observables["p1"]) < 1e-6
    turning = branch.special(name="turning_p1")
    assert len(turning) == 1 and abs(turning[0].param) < 1e-6
    assert not branch.special("cusp")          # w^T J_u[v] v = -2 w_2 != 0 along the curve


def test_zero_hopf_on_fold_and_hopf_curves():
    """x' = p1 + x^2 with a rotation of rate p2 - x: the fold curve p1 = 0 meets a pair
    p2 +- i on the axis at p2 = 0 (omega = 1); on the Hopf curve p1 = -p2^2 (omega = 1) the
    real eigenvalue 2 p2 crosses 0 there, and p1 turns."""
    pb = ZeroHopfExample()
    params = ContinuationParameters(ds=0.05, ds_max=0.1, p_max=0.5, max_steps=200)
    fold, _ = fold_curve(pb, [0.02, 0.0, 0.0], 0.01, -0.5, params)
    assert np.max(np.abs(fold.observable("p1"))) < 1e-10
    zh = fold.special("zero_hopf")
    assert len(zh) == 1 and zh[0].data["converged"]
    assert abs(zh[0].param) < 1e-8 and abs(zh[0].data["omega"] - 1.0) < 1e-8
    hopf, _ = hopf_curve(pb, [-0.5, 0.0, 0.0], -0.25, -0.5, 1.0, params)
    assert np.max(np.abs(hopf.observable("p1") + hopf.p**2)) < 1e-8
    assert np.max(np.abs(hopf.observable("omega") - 1.0)) < 1e-8
    zh = hopf.special("zero_hopf")
    assert len(zh) == 1 and abs(zh[0].param) < 1e-8 and abs(zh[0].observables["p1"]) < 1e-8
    turning = hopf.special(name="turning_p1")
    assert len(turning) == 1 and abs(turning[0].param) < 1e-6


class NeutralSaddleExample(ZeroHopfExample):
    """The same fold curve p1 = 0 with real eigenvalues p2 - x +- 1: a neutral saddle
    (eigenvalues +-1) at p2 = 0, not a zero-Hopf point."""

    def residual(self, u, p):
        x, y, z = u
        return -np.array([p[0] + x**2, (p[1] - x) * y + z, y + (p[1] - x) * z])

    def jacobian(self, u, p):
        J = super().jacobian(u, p).toarray()
        J[1, 2] = -1.0 + 0 * J[1, 2]
        return type(super().jacobian(u, p))(J)


def test_neutral_saddle_is_not_reported_as_zero_hopf():
    params = ContinuationParameters(ds=0.05, ds_max=0.1, p_max=0.5, max_steps=200)
    fold, _ = fold_curve(NeutralSaddleExample(), [0.0, 0.0, 0.0], 0.0, -0.5, params)
    assert not fold.special("zero_hopf")
    saddle = fold.special("neutral_saddle")
    assert len(saddle) == 1 and abs(saddle[0].param) < 1e-8


@pytest.mark.parametrize("eigenvalues,expected", [
    ([0.0, -0.1 + 1j, -0.1 - 1j], -0.2), ([1e-9, 0.3 + 2j, 0.3 - 2j, -5.0], 0.6),
    ([0.0, 2.0, -3.0], -1.0)])
def test_fold_zero_hopf_test_function(eigenvalues, expected):
    assert fold_zero_hopf_test(np.array(eigenvalues, dtype=complex)) == pytest.approx(expected)


def test_hopf_zero_hopf_test_function():
    lam = np.array([1j, -1j, -0.2, 3.0])
    assert hopf_zero_hopf_test(lam, 1.0) == pytest.approx(-0.2)
    assert hopf_zero_hopf_test(np.array([1j, -1j, 0.2, 3.0]), 1.0) == pytest.approx(0.2)
