"""The factorisation interface: real and complex, transposed solves, shared analyses."""
import numpy as np
import pytest
import scipy.sparse as sp

from solvers import linear


def saddle(n=600, m=150, seed=1):
    K = sp.random(n, n, 0.01, random_state=seed) + 5 * sp.eye(n)
    B = sp.random(m, n, 0.02, random_state=seed + 1)
    return sp.bmat([[K, B.T], [B, None]]).tocsr()


@pytest.mark.parametrize("backend", linear.available_backends())
@pytest.mark.parametrize("shift", [0.0, 0.4j])
def test_solves(backend, shift):
    A = saddle()
    A = (A + shift * sp.eye(A.shape[0])).tocsr()
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    lu = linear.factorize(A, backend)
    for transpose, M in ((False, A), (True, A.T)):
        x = lu.solve(b, transpose)
        assert np.linalg.norm(M @ x - b) < 1e-10 * np.linalg.norm(b)
    X = lu.solve(np.c_[b, 2 * b])
    assert np.linalg.norm(A @ X - np.c_[b, 2 * b]) < 1e-10 * np.linalg.norm(b)


def test_real_factorisation_complex_right_hand_side():
    A = saddle()
    b = np.random.default_rng(1).standard_normal(A.shape[0]) * (1 + 2j)
    x = linear.factorize(A).solve(b)
    assert np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b)


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_many_factorisations_of_one_pattern_stay_independent():
    """More live factorisations than the shared analysis has slots, all correct."""
    A = saddle()
    b = np.ones(A.shape[0])
    lus = []
    for k in range(7):
        Ak = A.copy()
        Ak.data = A.data * (1 + 0.3 * k)
        lus.append((linear.factorize(Ak), Ak))
    for lu, Ak in lus:
        assert np.linalg.norm(Ak @ lu.solve(b) - b) < 1e-10 * np.linalg.norm(b)


def test_singular_matrix_raises():
    A = sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises((np.linalg.LinAlgError, RuntimeError)):
        lu = linear.factorize(A, "superlu")
        lu.solve(np.array([1.0, 0.0]))


def test_bad_backend_name():
    with pytest.raises(ValueError, match="backend must be one of"):
        linear.factorize(sp.eye(3), "mumps")


def _bordered_family(A, rng):
    """Bordered matrices [[A + shift I, b], [b^T, 0]] whose dense border b loses a few entries
    to exact zeros (dropped from the pattern), as the Hopf curve's M did from point to point."""
    n = A.shape[0]

    def bordered(zeros, shift):
        border = 1.0 + rng.random(n)
        border[zeros] = 0.0
        return sp.bmat([[A + shift * sp.eye(n), sp.csc_matrix(border.reshape(n, 1))],
                        [sp.csr_matrix(border.reshape(1, n)), None]], format="csr")
    return [bordered([], 0.05), bordered([5, 17], 0.1), bordered([17], 0.2), bordered([3], 0.3)]


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_a_family_of_near_patterns_keeps_no_dead_handles(monkeypatch):
    """Each new pattern gets its own analysis, and the handles of its family that hold no
    live factorisation are dropped then: one handle while one factorisation lives (six dead
    ones were kept before, each with its symbolic analysis: 0.37 GB on fine)."""
    monkeypatch.setattr(linear, "_PATTERNS", {})
    rng = np.random.default_rng(3)
    family = _bordered_family(saddle(), rng)
    assert len({(M.nnz, M.indices.tobytes()) for M in family}) == 4     # four patterns
    b = rng.standard_normal(family[0].shape[0])
    live = None
    for M in family:
        live = linear.factorize(M)                 # the previous one is released
        for transpose, MM in ((False, M), (True, M.T)):
            x = live.solve(b, transpose)
            assert np.linalg.norm(MM @ x - b) <= 1e-10 * np.linalg.norm(b) * max(1.0, np.linalg.norm(x))
        assert len(linear._PATTERNS) <= 2         # the live one's and the new one's
    kept = linear.factorize(family[0])             # two live factorisations: both handles kept
    linear.factorize(family[1])
    assert kept.solve(b).shape == b.shape and len(linear._PATTERNS) >= 2


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_a_factorisation_does_not_depend_on_what_came_before(monkeypatch):
    """The same matrix after two different histories gives the same bits: its analysis is its
    own. (Factorising it in the analysis of an earlier matrix of a containing pattern made a
    resumed fold curve drift from the uninterrupted one by 1.3e-4 in c_lambda.)"""
    rng = np.random.default_rng(4)
    family = _bordered_family(saddle(), rng)
    b = rng.standard_normal(family[0].shape[0])
    monkeypatch.setattr(linear, "_PATTERNS", {})
    first = linear.factorize(family[0])
    after_history = linear.factorize(family[1]).solve(b)
    del first
    monkeypatch.setattr(linear, "_PATTERNS", {})
    alone = linear.factorize(family[1]).solve(b)
    assert np.array_equal(after_history, alone)


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_release_unused_analyses_keeps_only_the_live_ones(monkeypatch):
    """Analyses of other sizes and types stay kept after their factorisations die (so that the
    next matrix of that pattern skips the symbolic step) until release_unused_analyses drops
    them; a live factorisation keeps its own and still solves."""
    monkeypatch.setattr(linear, "_PATTERNS", {})
    A = saddle()
    b = np.random.default_rng(4).standard_normal(A.shape[0])
    linear.factorize(A).solve(b)                                   # real, dead at once
    linear.factorize((A + 0.3j * sp.eye(A.shape[0])).tocsr()).solve(b)   # complex, dead
    live = linear.factorize(sp.csr_matrix(A + 0.1 * sp.eye(A.shape[0])))
    assert len(linear._PATTERNS) >= 2
    assert linear.release_unused_analyses() >= 1
    assert len(linear._PATTERNS) == 1
    x = live.solve(b)
    assert np.linalg.norm((A + 0.1 * sp.eye(A.shape[0])) @ x - b) <= 1e-10 * np.linalg.norm(b) * max(1.0, np.linalg.norm(x))


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_above_the_superlu_limit_a_loose_solve_is_accepted_not_sent_to_superlu(monkeypatch):
    """A PARDISO solve that cannot reach rtol: below SUPERLU_MAX_N it goes to SuperLU (which
    at 480 000 unknowns exhausted the memory); above it, after refinement, it is accepted up
    to LOOSE_RTOL and counted, and SuperLU is never called."""
    A = saddle()
    b = np.random.default_rng(2).standard_normal(A.shape[0])
    calls = []
    real_superlu = linear.SuperLUFactorization

    class Spy(real_superlu):
        def _factor(self, M):
            calls.append(M.shape[0])
            super()._factor(M)
    monkeypatch.setattr(linear, "SuperLUFactorization", Spy)
    monkeypatch.setattr(linear, "_WARNED", [True])
    # rtol below roundoff: no solve can meet it, every solve takes the fallback path
    lu = linear.factorize(A, "pardiso", rtol=1e-30)
    with pytest.raises(np.linalg.LinAlgError):          # SuperLU cannot meet 1e-30 either
        lu.solve(b)
    assert calls == [A.shape[0]]
    calls.clear()
    monkeypatch.setattr(linear, "SUPERLU_MAX_N", A.shape[0] - 1)
    monkeypatch.setattr(linear, "_WARNED_LOOSE", [True])
    before = linear.FACTOR_STATS["loose_solves"]
    lu = linear.factorize(A, "pardiso", rtol=1e-30)
    x = lu.solve(b)
    assert calls == []
    assert linear.FACTOR_STATS["loose_solves"] == before + 1
    assert np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b)
    monkeypatch.setattr(linear, "LOOSE_RTOL", 1e-30)     # nothing acceptable: an error, not SuperLU
    lu = linear.factorize(A, "pardiso", rtol=1e-30)
    with pytest.raises(np.linalg.LinAlgError, match="too many for the SuperLU fallback"):
        lu.solve(b)
    assert calls == []


@pytest.mark.parametrize("shift", [0.0, 0.4j])
def test_gmres_refinement_corrects_a_factorisation_that_plain_refinement_cannot(shift):
    """A factorisation of A + E (E of rank 4, as a few perturbed static pivots would make it)
    used on A: plain iterative refinement diverges (|E P^-1| > 1), GMRES with the same
    factorisation as right preconditioner meets rtol in about rank(E) iterations, for A and
    A^T, real and complex (the bordered Hopf solve at 446 240 unknowns, issue 24)."""
    A = (saddle() + shift * sp.eye(saddle().shape[0])).tocsr()
    n = A.shape[0]
    rng = np.random.default_rng(7)
    E = sp.csr_matrix((50.0 * rng.standard_normal(4), (rng.choice(n, 4, replace=False),) * 2), shape=(n, n))

    class Perturbed(linear.SuperLUFactorization):
        def _factor(self, M):
            super()._factor((M + E).tocsr())
    lu = Perturbed(A, rtol=1e-12)
    b = rng.standard_normal(n)
    for transpose in (False, True):
        x0, eta0 = lu._refined(b.astype(lu.dtype), transpose, steps=10)
        assert not np.max(eta0) <= 1e-12                 # the case plain refinement cannot do
        before = linear.FACTOR_STATS["gmres_iterations"]
        x, eta = lu._gmres_refined(b.astype(lu.dtype), transpose, np.zeros(n, lu.dtype))
        assert np.max(eta) <= 1e-12
        assert linear.FACTOR_STATS["gmres_iterations"] - before <= 12
        M = A.T if transpose else A
        assert np.linalg.norm(M @ x - b) <= 1e-9 * np.linalg.norm(b) * max(1.0, np.linalg.norm(x))
        B = np.column_stack([b, 2 * b + 1])              # columns one by one
        X, eta = lu._gmres_refined(B.astype(lu.dtype), transpose, np.zeros((n, 2), lu.dtype))
        assert np.max(eta) <= 1e-12 and np.allclose(X[:, 1], 2 * x + lu._gmres_refined(
            np.ones(n, lu.dtype), transpose, np.zeros(n, lu.dtype))[0], atol=1e-8 * np.abs(X).max())


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_above_the_superlu_limit_a_failing_transposed_solve_uses_a_factorisation_of_the_transpose(monkeypatch):
    """A transposed PARDISO solve that neither refinement nor GMRES can fix (simulated: every
    transposed solve with the factorisation of A has a random relative error of 0.5, which no
    Krylov method can correct) is redone with a factorisation of A^T, made once and kept."""
    A = (saddle() + 0.4j * sp.eye(saddle().shape[0])).tocsr()
    b = np.random.default_rng(3).standard_normal(A.shape[0]) + 0j
    monkeypatch.setattr(linear, "SUPERLU_MAX_N", A.shape[0] - 1)
    real_solve = linear.PardisoFactorization._solve
    noise = np.random.default_rng(4)

    def bad_transpose(self, rhs, transpose):
        x = real_solve(self, rhs, transpose)
        if transpose:
            x = x * (1 + 0.5 * noise.standard_normal(x.shape))
        return x
    monkeypatch.setattr(linear.PardisoFactorization, "_solve", bad_transpose)
    lu = linear.factorize(A, "pardiso")
    before = dict(linear.FACTOR_STATS)
    x = lu.solve(b, transpose=True)
    assert np.linalg.norm(A.T @ x - b) <= 1e-9 * np.linalg.norm(b)
    assert linear.FACTOR_STATS["factorizations"] == before["factorizations"] + 1     # A^T's
    assert linear.FACTOR_STATS["reanalyses"] == before["reanalyses"] + 2             # A's private one, A^T's
    x2 = lu.solve(2 * b, transpose=True)
    assert linear.FACTOR_STATS["factorizations"] == before["factorizations"] + 1     # kept
    assert np.linalg.norm(A.T @ x2 - 2 * b) <= 2e-9 * np.linalg.norm(b)


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_above_the_superlu_limit_the_best_attempt_counts_when_gmres_ends_worse(monkeypatch):
    """The dynamic neutral curve (314 659 unknowns) failed on a solve refined to 1.6e-10
    (rtol 1e-10) because GMRES, started afresh, ended at 3.3e-8 > LOOSE_RTOL. Simulated: GMRES
    returns a solution with a relative error of 0.5 and rtol lies below round-off, so the
    refined solve (~1e-16) is the best attempt and is accepted as loose, not an error."""
    A = saddle()
    b = np.random.default_rng(5).standard_normal(A.shape[0])
    monkeypatch.setattr(linear, "SUPERLU_MAX_N", A.shape[0] - 1)
    monkeypatch.setattr(linear, "_WARNED_LOOSE", [True])
    noise = np.random.default_rng(6)

    def worse(self, rhs, transpose, x, maxiter=60):
        x = x * (1 + 0.5 * noise.standard_normal(x.shape))
        return x, self._backward_error(x, rhs, transpose)
    monkeypatch.setattr(linear.Factorization, "_gmres_refined", worse)
    lu = linear.factorize(A, "pardiso", rtol=1e-30)
    before = linear.FACTOR_STATS["loose_solves"]
    x = lu.solve(b)
    assert linear.FACTOR_STATS["loose_solves"] == before + 1
    assert np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b)
