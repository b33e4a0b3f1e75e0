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


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_patterns_differing_by_a_few_entries_share_one_analysis(monkeypatch):
    """A bordered matrix whose dense border gains or loses exact zeros (the Hopf curve's M
    did, one new symbolic analysis and handle per curve point): each is factorised in a
    known pattern holding it, or in the union of the two, and every solve is exact."""
    created = []
    init = linear._PardisoPattern.__init__
    monkeypatch.setattr(linear._PardisoPattern, "__init__",
                        lambda self, A, c, slots=4: (created.append(A.nnz), init(self, A, c, slots))[1])
    monkeypatch.setattr(linear, "_PATTERNS", {})
    rng = np.random.default_rng(3)
    A = saddle()
    n = A.shape[0]

    def bordered(zeros, shift):
        border = 1.0 + rng.random(n)
        border[zeros] = 0.0                                    # exact zeros: dropped entries
        column = sp.csc_matrix(border.reshape(n, 1))
        row = sp.csr_matrix(border.reshape(1, n))
        return sp.bmat([[A + shift * sp.eye(n), column], [row, None]], format="csr")

    family = [bordered([], 0.05), bordered([5, 17], 0.1), bordered([17], 0.2),
              bordered([3], 0.3), bordered([], 0.4 + 0.2j), bordered([5, 17, 3], 0.5 + 0.1j)]
    patterns = {(M.nnz, M.indptr.tobytes(), M.indices.tobytes()) for M in family[:4]}
    assert len(patterns) == 4                                  # four different real patterns
    b = rng.standard_normal(n + 1)
    for M in family:
        lu = linear.factorize(M)
        for transpose, MM in ((False, M), (True, M.T)):
            x = lu.solve(b, transpose)
            assert np.linalg.norm(MM @ x - b) <= 1e-10 * np.linalg.norm(b) * max(1.0, np.linalg.norm(x))
    # real: the full pattern, then three subsets of it; complex: the full one, then a subset
    assert created == [family[0].nnz, family[4].nnz]


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="no MKL")
def test_a_pattern_with_new_entries_gets_the_union(monkeypatch):
    """A near pattern that is not a subset: one new analysis of the union of the two, in
    which both and their subsets then factorise."""
    created = []
    init = linear._PardisoPattern.__init__
    monkeypatch.setattr(linear._PardisoPattern, "__init__",
                        lambda self, A, c, slots=4: (created.append(A.nnz), init(self, A, c, slots))[1])
    monkeypatch.setattr(linear, "_PATTERNS", {})
    A = saddle()
    n = A.shape[0]
    rows, cols = A.nonzero()
    off = np.flatnonzero(rows != cols)[:2]                     # two stored off-diagonal entries

    def without(k):
        M = A.tolil()
        M[rows[k], cols[k]] = 0.0
        M = sp.csr_matrix(M)
        M.eliminate_zeros()                                     # not stored
        assert M.nnz == A.nnz - 1
        return M
    first, second = without(off[0]), without(off[1])
    third = sp.csr_matrix(A)
    b = np.arange(1.0, n + 1)
    for M in (first, second, third, first, second):
        x = linear.factorize(M).solve(b)
        assert np.linalg.norm(M @ x - b) <= 1e-10 * np.linalg.norm(b) * max(1.0, np.linalg.norm(x))
    union_nnz = len(set(zip(*first.nonzero())) | set(zip(*second.nonzero())))
    assert created == [first.nnz, union_nnz]
