"""solvers.newton's stall_tol: a Newton iteration whose solves carry noise (as the Hopf system
at 446 240 unknowns does: steps stall at 1e-8 with the residual at 1e-13) stops once its steps
no longer contract and the residual is at or below stall_tol, and says how large the noise
was; without stall_tol, or with a residual above it, it does not converge."""
import numpy as np
import pytest
import scipy.sparse as sp

from solvers.newton import NewtonError, newton


class NoisySolve:
    """An exact LU whose solutions carry a relative error of 1e-9 (like refinement stopped at
    a backward error that high), from a fixed generator."""

    def __init__(self, A, rng):
        self.A, self.rng = A.toarray(), rng

    def solve(self, b):
        x = np.linalg.solve(self.A, b)
        return x + 1e-9 * np.linalg.norm(x) * self.rng.standard_normal(x.size) + 1e-8 * self.rng.standard_normal(x.size)


def problem(offset=0.0):
    target = np.array([1.0, -2.0, 0.5])

    def residual(x):
        return (x - target) + 0.1 * (x - target) ** 2 + offset

    def jacobian(x):
        return sp.csr_matrix(np.eye(3) + np.diag(0.2 * (x - target)))
    return residual, jacobian, target


def test_newton_stops_on_stalled_steps_and_reports_the_noise():
    residual, jacobian, target = problem()
    rng = np.random.default_rng(1)
    factorize = lambda A: NoisySolve(A, rng)                  # noqa: E731
    with pytest.raises(NewtonError, match="no convergence"):
        newton(residual, jacobian, np.zeros(3), tol=1e-15, max_iterations=12, factorize=factorize,
               line_search=False)
    rng = np.random.default_rng(1)
    res = newton(residual, jacobian, np.zeros(3), tol=1e-15, max_iterations=12, factorize=factorize,
                 line_search=False, stall_tol=1e-6)
    assert res.converged and res.iterations <= 8
    assert 1e-10 < res.noise < 1e-6 and np.max(np.abs(res.x - target)) < 1e-6


def test_a_residual_above_stall_tol_is_not_taken_for_noise():
    """A residual that cannot be evaluated below 1e-7 (noise in the equations themselves):
    the steps stall at that level too, but the residual stays above stall_tol = 1e-9."""
    residual, jacobian, _ = problem()
    rng = np.random.default_rng(2)
    noisy = lambda x: residual(x) + 1e-7 * rng.standard_normal(3)     # noqa: E731
    with pytest.raises(NewtonError, match="no convergence"):
        newton(noisy, jacobian, np.zeros(3), tol=1e-15, max_iterations=12,
               factorize=lambda A: NoisySolve(A, rng), line_search=False, stall_tol=1e-9)
