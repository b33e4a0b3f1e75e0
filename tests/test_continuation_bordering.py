"""Bordered solves with a factorisation of J alone (mixed block elimination), the chord
corrector that uses them, and what they cost: the engine with corrector="chord" against
dense solves, against full Newton on the bordered matrix (corrector="newton") and against
independently known points."""
import math

import numpy as np
import pytest
import scipy.sparse as sp

from continuation import ContinuationParameters, Event, SuperLUFactorization, continuation
from continuation.bordering import BorderedSolver, JacobianFactorization
from continuation.corrector import arclength_constraint, correct_chord
from continuation.problem import EngineProblem, Tangent
from test_continuation_bratu import Bratu
from test_continuation_scurve import P_FOLD, U_FOLD, lower_start, s_curve
from test_continuation_sharp_turn import f1, hairpin_problem


class Matrices:
    """A problem whose 'Jacobian' is a given matrix (bordered solver tests)."""

    def __init__(self, J):
        self.J = sp.csr_matrix(J)

    def residual(self, u, p):
        return self.J @ u

    def jacobian(self, u, p):
        return self.J

    def dparam(self, u, p):
        return np.ones(self.J.shape[0])


def dense_bordered(J, b, c, d, f, g):
    M = np.block([[J.toarray(), b[:, None]], [c[None, :], np.array([[d]])]])
    z = np.linalg.solve(M, np.append(f, g))
    return z[:-1], z[-1], np.linalg.cond(M)


def test_exactly_singular_J_at_a_fold_falls_back_to_the_bordered_matrix():
    """Neumann Laplacian: integer entries, null vector (1, ..., 1), the last LU pivot is an
    exact 0. M = [[J, b], [c^T, 0]] is nonsingular (1.b != 0, c.1 != 0): the bordered
    solve must still be exact, through one factorisation of M."""
    n = 40
    J = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tolil()
    J[0, 0] = J[n - 1, n - 1] = 1.0
    J = J.tocsr()
    assert np.abs(J @ np.ones(n)).max() == 0.0
    rng = np.random.default_rng(3)
    b, c = rng.random(n) + 0.5, rng.random(n) + 0.5
    f, g = rng.standard_normal(n), 0.7
    problem = EngineProblem(Matrices(J), n)
    jf = JacobianFactorization(problem, np.zeros(n), 0.0, J, b)
    assert jf.singular                          # SuperLU refused the exactly singular J
    x, y = jf.bordered(c, 0.0).solve(f, g)
    x_ref, y_ref, cond = dense_bordered(J, b, c, 0.0, f, g)
    assert np.abs(x - x_ref).max() <= 1e-12 * np.abs(x_ref).max() and abs(y - y_ref) <= 1e-12 * abs(y_ref) + 1e-14
    assert problem.factorizations == 2          # J (failed) and the bordered fallback


def test_mixed_block_elimination_is_stable_where_plain_elimination_is_not():
    """J = Dirichlet Laplacian minus its smallest eigenvalue: singular to working precision
    (the LU succeeds with a pivot at rounding level). BEM with that LU matches the dense
    solve of the well-conditioned M to ~ cond(M) eps; plain block elimination with the
    same LU loses cond(J) eps."""
    n = 60
    h = 1.0 / (n + 1)
    lam1 = (2 - 2 * math.cos(math.pi * h)) / h**2
    T = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]) / h**2
    J = (T - lam1 * sp.identity(n)).tocsr()
    phi = np.sin(math.pi * h * np.arange(1, n + 1))
    assert np.linalg.norm(J @ phi) / np.linalg.norm(phi) < 1e-9 * abs(J).max()
    rng = np.random.default_rng(4)
    b, c, f = rng.random(n), rng.random(n), rng.standard_normal(n)
    d, g = 0.0, 0.3
    problem = EngineProblem(Matrices(J), n)
    jf = JacobianFactorization(problem, np.zeros(n), 0.0, J, b)
    assert not jf.singular
    solver = jf.bordered(c, d)
    assert isinstance(solver, BorderedSolver)
    x, y = solver.solve(f, g)
    x_ref, y_ref, cond = dense_bordered(J, b, c, d, f, g)
    bem_error = max(np.abs(x - x_ref).max() / np.abs(x_ref).max(), abs(y - y_ref) / abs(y_ref))
    assert cond < 1e7 and bem_error < 1e-9
    # transposed solve through the same pieces
    xt, yt = solver.solve_transpose(f, g)
    Mt = np.block([[J.toarray().T, c[:, None]], [b[None, :], np.array([[d]])]])
    zt = np.linalg.solve(Mt, np.append(f, g))
    assert np.abs(np.append(xt, yt) - zt).max() < 1e-9 * np.abs(zt).max()
    # plain block elimination with the same factorisation, for contrast
    lu = jf.lu
    x1, x2 = lu.solve(f), lu.solve(b)
    y_be = (g - c @ x1) / (d - c @ x2)
    x_be = x1 - y_be * x2
    be_error = max(np.abs(x_be - x_ref).max() / np.abs(x_ref).max(), abs(y_be - y_ref) / abs(y_ref))
    assert be_error > 1e3 * bem_error, (be_error, bem_error)


def bratu_engine_problem(N=60):
    return EngineProblem(Bratu(N), N)


def test_chord_keeps_a_close_factorisation_and_refreshes_a_far_one():
    N = 60
    problem = bratu_engine_problem(N)
    start = continuation(Bratu(N), np.zeros(N), 1.0, ContinuationParameters(max_steps=1, newton_tol=1e-10,
                                                                          store_states="all"))
    u0, lam0 = start.states[0], 1.0
    tangent = Tangent(np.zeros(N), 1.0)          # natural-like border: lam fixed
    constraint = arclength_constraint(problem, 0.5, u0, lam0, tangent, 0.5 * 0.05)  # lam = 1.05
    near = JacobianFactorization(problem, u0, lam0)
    f0 = problem.factorizations
    c = correct_chord(problem, u0, lam0 + 0.05, constraint, 1e-10, 16, near)
    assert c.converged and c.refreshes == 0 and problem.factorizations == f0
    assert 2 <= c.iterations <= 8 and c.contraction < 0.1      # linear, fast contraction
    # a factorisation at a far point of the branch (lam = 3.4, near the fold) contracts
    # badly and must be replaced on the way
    far_branch = continuation(Bratu(N), np.zeros(N), 3.4, ContinuationParameters(max_steps=1, newton_tol=1e-10,
                                                                               store_states="all"))
    far = JacobianFactorization(problem, far_branch.states[0], 3.4)
    f0 = problem.factorizations
    c = correct_chord(problem, u0, lam0 + 0.05, constraint, 1e-10, 16, far)
    assert c.converged and c.refreshes >= 1 and problem.factorizations - f0 == c.refreshes
    # refresh_rate = 0: a new factorisation at every iterate is Newton, quadratic
    c = correct_chord(problem, u0 + 0.3 * np.sin(np.linspace(0, math.pi, N)), lam0 + 0.05, constraint,
                      1e-10, 16, None, refresh_rate=0.0)
    assert c.converged and c.refreshes == c.iterations and c.iterations <= 5


def run_bratu(N, corrector, **changes):
    calls = []

    def counting_factorize(A):
        calls.append(A.shape)
        return SuperLUFactorization(A)
    problem = Bratu(N)
    problem.factorize = counting_factorize
    params = ContinuationParameters(ds=0.1, ds_max=1.0, newton_tol=1e-10, corrector=corrector,
                                    observable_bounds={"u_max": (-1.0, 3.0)}, max_steps=200)
    return continuation(problem, np.zeros(N), 0.1, params.replace(**changes),
                        events=[Event("lam=2", lambda u, p, t: p - 2.0, tolerance=1e-12)]), calls


def test_chord_engine_costs_and_agrees_with_full_newton():
    N = 200
    chord, calls = run_bratu(N, "chord")
    newton, _ = run_bratu(N, "newton")
    s = chord.statistics
    assert all(shape == (N, N) for shape in calls)        # only J is ever factorised
    assert s["factorizations"] == len(calls) and s["solves"] > 0
    # one factorisation per step attempt (at its predicted point), none carried or hidden
    assert s["factorizations_steps"] == s["accepted_steps"] + s["rejected_steps"]
    assert s["factorizations"] <= 0.3 * newton.statistics["factorizations"]
    assert s["factorizations_events"] == 0                 # ends and events: solves only
    (fold,) = chord.folds
    assert fold.data["converged"] and fold.data["factorizations"] <= 3
    assert fold.param == pytest.approx(newton.folds[0].param, abs=1e-12)
    steps = fold.data["step_norms"]                        # still quadratic
    for previous, current in zip(steps[:-1], steps[1:]):
        if previous < 1e-2:
            assert current <= 100 * previous**2, steps
    # the end of the range and the user event: the same points as full corrections
    assert chord.stop_reason.startswith("reached observable_bounds['u_max'] upper")
    assert chord.observable("u_max")[-1] == pytest.approx(3.0, abs=1e-10)
    assert chord.p[-1] == pytest.approx(newton.p[-1], abs=1e-9)
    hits, reference = chord.special(name="lam=2"), newton.special(name="lam=2")
    assert len(hits) == len(reference) == 2
    for a, b in zip(hits, reference):
        assert abs(a.param - 2.0) < 1e-12
        assert np.abs(a.state - b.state).max() < 1e-9


def test_parameter_bound_is_one_correction_at_the_bound():
    N = 100
    branch, _ = run_bratu(N, "chord", p_max=2.5, observable_bounds={})
    assert branch.stop_reason == "reached p_max = 2.5" and branch.p[-1] == pytest.approx(2.5, abs=1e-13)
    (end,) = [sp_ for sp_ in branch.special_points if sp_.kind == "bound"] or [None]
    assert branch.statistics["factorizations_events"] == 0
    # independent: Newton at lam = 2.5 from zero lands on the same (lower) solution
    problem = Bratu(N)
    u = np.zeros(N)
    for _ in range(20):
        u -= sp.linalg.spsolve(problem.jacobian(u, 2.5).tocsc(), problem.residual(u, 2.5))
    assert branch.observable("u_max")[-1] == pytest.approx(u.max(), abs=1e-10)


def test_chord_on_the_s_curve_with_exactly_singular_folds():
    """n = 1: J = 3u^2 - 1 is exactly 0 at a converged fold; the engine falls back to the
    bordered matrix there and still locates both folds."""
    u0, p0 = lower_start()
    params = ContinuationParameters(ds=0.05, ds_max=0.3, p_min=-2.0, p_max=1.0, max_steps=200,
                                    newton_tol=1e-12, corrector="chord")
    for second in (True, False):
        branch = continuation(s_curve(second), u0, p0, params)
        folds = branch.folds
        assert [round(f.param, 10) for f in folds] == [round(P_FOLD, 10), round(-P_FOLD, 10)]
        assert abs(folds[0].state[0] + U_FOLD) < 1e-10 and abs(folds[1].state[0] - U_FOLD) < 1e-10
        assert branch.stop_reason == "reached p_max = 1.0" and abs(branch.p[-1] - 1.0) < 1e-12
        u = branch.observable("u")
        assert np.all(np.diff(u) > 0)


def test_chord_keeps_the_angle_guard():
    params = ContinuationParameters(ds=0.25, ds_min=1e-5, ds_max=0.25, p_min=0.0, max_steps=60,
                                    store_states="all", corrector="chord")
    branch = continuation(hairpin_problem(), np.array([-0.5005]), 0.0, params)
    u = np.array([branch.states[i][0] for i in range(len(branch))])
    assert branch.statistics["angle_rejections"] > 0
    assert np.max(np.abs(f1(u, branch.p))) < 1e-8
    (fold,) = branch.folds
    assert abs(fold.param - 1.0) < 1e-10 and np.all(np.diff(u) > 0)
    assert branch.stop_reason == "reached p_min = 0.0"


def test_auto_corrector_and_validation():
    assert ContinuationParameters().corrector_for(1) == "newton"
    assert ContinuationParameters().corrector_for(1000) == "chord"
    assert ContinuationParameters(corrector="newton").corrector_for(1000) == "newton"
    with pytest.raises(ValueError, match="corrector = 'lu' must be one of"):
        ContinuationParameters(corrector="lu")
    with pytest.raises(ValueError, match=r"chord_contraction = 0.7 must be in \(0, 0.5\)"):
        ContinuationParameters(chord_contraction=0.7)
