"""Shift-invert eigen solves (solvers.eigen) against dense QZ, for both backends.

Every test runs with backend "arpack" and "slepc"; the slepc runs are skipped only when
slepc4py cannot be imported. The pencils (tests/test_eigen_pencils.py) all have a
singular, non-symmetric M.
"""
import numpy as np
import scipy.sparse as sp
import pytest

from solvers.eigen import eigs_near, leading_eigenvalues
from solvers.linear import factorize
from solvers.pencils import pencil

AGREE = 1e-8          # |mu - mu_QZ| <= AGREE * max(1, |mu|) for every reported eigenvalue


@pytest.fixture(params=["arpack", "slepc"])
def backend(request):
    if request.param == "slepc":
        pytest.importorskip("slepc4py")
    return request.param


def distance_to_qz(mu, qz):
    """For each computed eigenvalue, the relative distance to the nearest QZ one."""
    return np.array([np.min(np.abs(qz - m)) / max(1.0, abs(m)) for m in mu])


def assert_finite_and_accurate(result, qz):
    assert len(result) > 0
    assert np.all(np.abs(result.eigenvalues) < 1e4)          # nothing from infinity
    assert np.all(result.scaled_residuals < 1e-9)
    assert np.all(result.residuals < 1e-7)
    assert distance_to_qz(result.eigenvalues, qz).max() <= AGREE


def assert_nearest_all_found(result, qz):
    """Every QZ eigenvalue strictly inside a target's trusted disc was reported."""
    for sigma, radius in zip(result.targets, result.trust_radius):
        inside = qz[np.abs(qz - sigma) < radius * (1 - 1e-6)]
        assert len(inside) >= 1
        assert distance_to_qz(inside, result.eigenvalues).max() <= AGREE


@pytest.mark.parametrize("name", ["oseen_beam", "far_unstable"])
@pytest.mark.parametrize("targets", [0.0, 0.7j, [0.3, 0.05 + 1.2j]])
def test_agrees_with_dense_qz(backend, name, targets):
    A, M, qz = pencil(name)
    result = eigs_near(A, M, targets, nev=6, backend=backend)
    assert_finite_and_accurate(result, qz)
    assert_nearest_all_found(result, qz)
    assert all(c == 6 for c in result.converged_per_target)


def test_purely_imaginary_pair_is_found_on_the_axis(backend):
    A, M, qz = pencil("imaginary_pair")
    result = eigs_near(A, M, 0.9j, nev=4, backend=backend)
    assert_finite_and_accurate(result, qz)
    for omega in (1.0, -1.0):
        k = np.argmin(np.abs(result.eigenvalues - 1j * omega))
        assert abs(result.eigenvalues[k].real) < 1e-10
        assert abs(result.eigenvalues[k].imag - omega) < 1e-10
    # The conjugate partner is reported with the conjugate eigenvector.
    plus = result.eigenvectors[:, np.argmin(np.abs(result.eigenvalues - 1j))]
    minus = result.eigenvectors[:, np.argmin(np.abs(result.eigenvalues + 1j))]
    assert np.allclose(minus, plus.conj(), atol=1e-8)


def test_band_search_finds_the_rightmost_pair_that_target_zero_misses(backend):
    A, M, qz = pencil("far_unstable")
    rightmost = qz[np.argmax(qz.real)]                        # 0.05 +- 2i
    near_zero = eigs_near(A, M, 0.0, nev=6, backend=backend)
    assert near_zero.eigenvalues.real.max() < 0               # a naive solve calls it stable

    result = leading_eigenvalues(A, M, n=2, band=(2.5, 6), nev=6, backend=backend)
    assert_finite_and_accurate(result, qz)
    assert len(result) == 2
    assert np.allclose(result.eigenvalues, [rightmost.real + 2j, rightmost.real - 2j],
                       atol=1e-9)
    assert "imaginary axis 0 <= Im mu <= 2.5 with 6 targets" in result.band
    assert "fully covered" in result.band


def test_band_reports_gaps_it_did_not_cover(backend):
    A, M, qz = pencil("far_unstable")
    result = leading_eigenvalues(A, M, n=3, band=(20.0, 2), nev=4, backend=backend)
    assert "gaps" in result.band                              # discs of radius ~1 at 0, 20i
    assert len(result) in (3, 4)                              # a pair is not split


def test_no_infinite_eigenvalue_when_fewer_finite_than_requested(backend):
    A, M, qz = pencil("low_rank_mass")                        # 4 finite eigenvalues only
    for target in (0.0, 0.5j):
        result = eigs_near(A, M, target, nev=6, backend=backend)
        assert_finite_and_accurate(result, qz)
        assert len(result) == 4
        assert "only 4 of 6 converged" in result.band


def test_targets_merge_duplicates_and_keep_conjugate_pairs(backend):
    A, M, qz = pencil("oseen_beam")
    result = eigs_near(A, M, [0.5j, 0.5j + 1e-3, -0.5j], nev=6, backend=backend)
    assert_finite_and_accurate(result, qz)
    mu = result.eigenvalues
    gaps = np.abs(mu[:, None] - mu[None, :]) + np.eye(len(mu))
    assert gaps.min() > 1e-6                                  # no eigenvalue twice
    for m in mu[np.abs(mu.imag) > 1e-8]:
        assert np.min(np.abs(mu - m.conj())) < 1e-10           # pairs complete
    assert np.all(np.diff(mu.real) <= 1e-12)                   # real part descending
    assert result.factorizations == 3 and result.solves > 3 * 6 and result.seconds > 0


def test_loosely_converged_copies_from_two_targets_are_merged(backend):
    # An eigenvalue found from two targets converges less well from the farther one; at a
    # loose Krylov tolerance the copies differ by ~1e-3 (relative), far more than rounding.
    # Each eigenvalue must still be reported once (an unstable pair counted twice would
    # make a spurious crossing), and the better copy kept.
    A, M, qz = pencil("oseen_beam")
    for targets in ([0.5j, 1.5j], [0.0, 1j, 2j]):
        result = eigs_near(A, M, targets, nev=8, tol=1e-5, residual_tol=1e-3, backend=backend)
        mu = result.eigenvalues
        gaps = np.abs(mu[:, None] - mu[None, :]) + np.eye(len(mu))
        true_gap = np.abs(qz[:, None] - qz[None, :])[~np.eye(len(qz), dtype=bool)].min()
        assert gaps.min() > 0.5 * true_gap                     # no eigenvalue twice
        assert distance_to_qz(mu, qz).max() < 1e-4


def test_close_distinct_eigenvalues_are_both_kept(backend):
    # Eigenvalues 3e-4 apart with orthogonal eigenvectors are two eigenvalues, not copies.
    n = 40
    d = np.concatenate([[1j, 1j + 3e-4, -1j, -1j - 3e-4], -1.0 - np.arange(n - 4)])
    A, M = sp.diags(d).tocsr(), sp.identity(n, format="csr")
    result = eigs_near(A, M, [0.9j, 1.1j], nev=4, backend=backend, conjugates=False)
    mu = result.eigenvalues
    assert np.min(np.abs(mu - 1j)) < 1e-10 and np.min(np.abs(mu - (1j + 3e-4))) < 1e-10


def test_eigenvectors_satisfy_the_pencil(backend):
    A, M, _ = pencil("oseen_beam")
    result = eigs_near(A, M, 1j, nev=6, backend=backend)
    Phi, mu = result.eigenvectors, result.eigenvalues
    assert np.allclose(np.linalg.norm(Phi, axis=0), 1.0)
    plain = np.linalg.norm(A @ Phi - (M @ Phi) * mu, axis=0)
    assert np.allclose(plain, result.residuals, rtol=1e-6, atol=1e-14)
    # Purified: M phi is not small (an infinite eigenvector would have M phi = 0).
    assert np.all(np.linalg.norm(M @ Phi, axis=0) > 1e-2)


def test_complex_pencil_gets_no_added_conjugates(backend):
    # (A + c M, M) has the eigenvalues of (A, M) shifted by c exactly.
    A, M, qz = pencil("oseen_beam")
    shift = 0.3j
    result = eigs_near(A + shift * M, M, 0.0, nev=6, backend=backend)
    assert_finite_and_accurate(result, qz + shift)
    assert len(result) == 6
    assert "conjugates" not in result.band


def test_superlu_factorisation_can_be_passed_in(backend):
    A, M, qz = pencil("oseen_beam")
    result = eigs_near(A, M, 0.4 + 0.4j, nev=6, backend=backend,
                       factorize=lambda matrix: factorize(matrix, backend="superlu"))
    assert_finite_and_accurate(result, qz)


def test_backends_agree_with_each_other():
    pytest.importorskip("slepc4py")
    A, M, _ = pencil("far_unstable")
    slepc = eigs_near(A, M, [0.0, 1.5j], nev=6, backend="slepc")
    arpack = eigs_near(A, M, [0.0, 1.5j], nev=6, backend="arpack")
    common = min(len(slepc), len(arpack))
    assert common >= 12
    assert distance_to_qz(slepc.eigenvalues, arpack.eigenvalues).max() <= AGREE


def test_unknown_backend_is_refused():
    A, M, _ = pencil("low_rank_mass")
    with pytest.raises(ValueError, match="backend"):
        eigs_near(A, M, 0.0, backend="lapack")


def test_slepc_backend_refuses_real_petsc(monkeypatch):
    pytest.importorskip("slepc4py")
    from solvers import slepc_backend

    class RealPETSc:
        ScalarType = np.float64

    monkeypatch.setattr(slepc_backend, "PETSc", RealPETSc)
    A, M, _ = pencil("low_rank_mass")
    with pytest.raises(RuntimeError, match="complex"):
        eigs_near(A, M, 0.0, backend="slepc")


def test_a_failed_solve_inside_slepc_reaches_the_caller_as_itself():
    """Our factorisation runs inside SLEPc's Krylov-Schur (a python PC); a solve that fails
    there must come out as its own LinAlgError, not as PETSc's "SystemError: EPS.solve returned
    a result with an exception set" (which ended the dynamic neutral curve of 2026-12-25)."""
    pytest.importorskip("slepc4py")
    import scipy.sparse as sp
    from solvers.eigen import eigs_near
    from solvers.linear import factorize

    n = 200
    A = sp.diags([np.arange(1.0, n + 1), -0.3 * np.ones(n - 1)], [0, 1], format="csr")
    M = sp.identity(n, format="csr")

    class FailsOnTheFifthSolve:
        def __init__(self, K):
            self.lu, self.count = factorize(K, backend="superlu"), 0

        def solve(self, b, transpose=False):
            self.count += 1
            if self.count == 5:
                raise np.linalg.LinAlgError("linear solve failed: backward error 5e-06 (test)")
            return self.lu.solve(b, transpose)
    with pytest.raises(np.linalg.LinAlgError, match="backward error 5e-06"):
        eigs_near(A, M, 0.5, nev=4, backend="slepc", factorize=FailsOnTheFifthSolve)
    ok = eigs_near(A, M, 0.5, nev=4, backend="slepc", factorize=lambda K: factorize(K, backend="superlu"))
    np.testing.assert_allclose(np.sort(ok.eigenvalues.real)[:4], [1.0, 2.0, 3.0, 4.0], rtol=0, atol=1e-8)
