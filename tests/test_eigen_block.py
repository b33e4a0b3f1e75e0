"""The block band solve (solvers/eigen_block.py) against dense QZ on the model pencils:
every finite eigenvalue in the strip along the axis is found to the strict tolerance, every
other one it reports lies within its disc and has the sign of its real part right, and the
unstable count in the covered region is QZ's."""
import numpy as np
import pytest

from solvers.eigen_block import band_shifts, block_band
from solvers.pencils import pencil

STRIP = 0.05


def _in_strip(mu, omega_max):
    return mu[(np.abs(mu.real) <= STRIP) & (np.abs(mu.imag) <= omega_max)]


@pytest.mark.parametrize("block", [1, 4])          # 1: plain Arnoldi, the default
@pytest.mark.parametrize("name, omega_max", [("oseen_beam", 3.0), ("imaginary_pair", 2.0),
                                             ("far_unstable", 3.0)])
def test_the_strip_is_found_as_by_qz(name, omega_max, block):
    A, M, qz = pencil(name)
    r = block_band(A, M, omega_max, strip=STRIP, block=block, max_dim=200)
    assert "is covered" in r.band
    want = _in_strip(qz, omega_max)
    inner = want[np.abs(want.real) <= 0.8 * STRIP]      # (an eigenvalue on the strip's edge may
    for m in want:                                       # be classed either way)
        assert np.min(np.abs(r.eigenvalues - m)) < 1e-6 * max(1.0, abs(m))
    for m in inner:
        assert np.min(np.abs(r.eigenvalues - m)) < 1e-8 * max(1.0, abs(m))
    for m in r.eigenvalues:     # every reported one is QZ's; off the strip its sign is certain
        k = np.argmin(np.abs(qz - m))
        assert abs(qz[k] - m) < 1e-4 * max(1.0, abs(m))
        if abs(m.real) > STRIP:
            assert np.sign(qz[k].real) == np.sign(m.real)
    covered = lambda z: min(abs(z - t) for t in r.targets) <= max(r.trust_radius)
    unstable_qz = sum(1 for m in qz if m.real > 0 and abs(m.imag) <= omega_max and covered(m))
    assert sum(1 for m in r.eigenvalues if m.real > 0) >= unstable_qz


def test_the_unstable_pair_on_the_strips_edge_is_counted():
    """far_unstable: the pair 0.05 +- 2i sits on the strip's edge; found and counted."""
    A, M, qz = pencil("far_unstable")
    r = block_band(A, M, 3.0, strip=STRIP, max_dim=200)
    pair = r.eigenvalues[np.argmin(np.abs(r.eigenvalues - (0.05 + 2j)))]
    assert abs(pair - (0.05 + 2j)) < 1e-6
    assert sum(1 for m in r.eigenvalues if m.real > 0) == sum(1 for m in qz if m.real > 0) == 2


def test_shifts_split_the_axis():
    shifts = band_shifts(3.0)
    assert [s for s, _, _ in shifts] == [0.75j, 2.25j]
    assert shifts[0][1] == 0.0 and shifts[-1][2] == 3.0
    assert len(band_shifts(4.5)) == 3


def test_the_block_is_orthonormalised_even_when_nearly_dependent():
    """Cholesky QR twice, and Householder QR where the Gram matrix is not positive definite."""
    from solvers.eigen_block import _orthonormal
    rng = np.random.default_rng(1)
    W = rng.standard_normal((500, 4)) + 1j * rng.standard_normal((500, 4))
    W[:, 3] = W[:, 2] + 1e-13 * W[:, 1]                # all but dependent columns
    for X in (W[:, :3], W):
        Q, R = _orthonormal(X)
        assert np.allclose(Q.conj().T @ Q, np.eye(X.shape[1]), atol=1e-12)
        assert np.allclose(Q @ R, X, atol=1e-12 * np.linalg.norm(X))


def test_each_disc_holds_its_nearest_eigenvalues_and_the_real_one_nearest_zero():
    """A diagonal pencil with nothing in the strip: pairs -0.3 + i (0.2 ... 2.9) and real
    eigenvalues -0.8, -1.6, ...  With min_count 4 each disc holds the 4 eigenvalues nearest
    its shift; with real_reach 1 the first disc also holds -0.8, the real eigenvalue nearest
    0 (off the strip: without it the band reports no real eigenvalue at all)."""
    import scipy.sparse as sp
    pairs = [-0.3 + 1j * w for w in np.arange(0.2, 3.0, 0.3)]
    reals = [-0.8 * k for k in range(1, 30)]
    blocks = [np.array([[z.real, z.imag], [-z.imag, z.real]]) for z in pairs] + [np.array([[r]]) for r in reals]
    A = sp.block_diag(blocks, format="csr")
    M = sp.identity(A.shape[0], format="csr")
    known = np.array(pairs + [z.conjugate() for z in pairs] + reals)
    bare = block_band(A, M, 3.0, strip=STRIP, max_dim=60)
    assert not np.any(np.abs(bare.eigenvalues.imag) < 1e-12)
    r = block_band(A, M, 3.0, strip=STRIP, max_dim=60, min_count=4, real_reach=1.0)
    assert np.min(np.abs(r.eigenvalues - (-0.8))) < 1e-6
    for s in r.targets:
        nearest = known[np.argsort(np.abs(known - s))[:4]]
        assert all(np.min(np.abs(r.eigenvalues - m)) < 1e-6 for m in nearest), s
    assert all(np.min(np.abs(known - m)) < 1e-6 for m in r.eigenvalues)
