"""The model pencils of solvers/pencils.py are what they claim."""
import numpy as np

from solvers.pencils import finite_eigenvalues_qz, low_rank_mass_pencil, oseen_beam_pencil, pencil, with_oscillator  # noqa: F401


def test_mass_matrix_is_singular_and_not_symmetric():
    A, M = oseen_beam_pencil()
    rows_zero = np.flatnonzero(abs(M).sum(axis=1).A1 == 0)
    cols_zero = np.flatnonzero(abs(M).sum(axis=0).A1 == 0)
    n_vel, n_p, n_b = 23 * 12 + 24 * 11, 24 * 12 - 1, 24
    assert len(rows_zero) == n_p + n_b                       # pressure and beam rows
    assert len(cols_zero) == n_p                             # beam columns carry the ALE block
    assert abs(M[:n_vel, n_vel + n_p:]).max() > 0.01
    assert abs(M - M.T).max() > 0.1


def test_qz_finds_the_pencil_regular_with_finite_stable_spectrum():
    A, M, mu = pencil("oseen_beam")
    # Velocities minus pressure constraints (exactly that without the ALE block), plus the
    # rank of the ALE block (23: each face averages two of the 24 beam cells), which makes
    # the wall motion, hence through the algebraic beam the top pressures, differential.
    assert len(mu) == (23 * 12 + 24 * 11) - (24 * 12 - 1) + 23
    assert mu.real.max() < 0
    assert np.abs(mu.imag).max() > 0.1                       # convection makes it complex


def test_oscillator_adds_exactly_its_pair():
    _, _, mu = pencil("imaginary_pair")
    assert np.min(np.abs(mu - 1j)) < 1e-12 and np.min(np.abs(mu + 1j)) < 1e-12
    _, _, mu = pencil("far_unstable")
    rightmost = mu[np.argmax(mu.real)]
    assert abs(rightmost.real - 0.05) < 1e-12 and abs(abs(rightmost.imag) - 2.0) < 1e-12
    # Many stable eigenvalues are nearer to 0 than the unstable pair.
    assert np.sum(np.abs(mu) < 1.9) >= 12


def test_low_rank_mass_has_four_finite_eigenvalues():
    _, _, mu = pencil("low_rank_mass")
    assert len(mu) == 4
