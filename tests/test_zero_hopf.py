"""Zero-Hopf (fold-Hopf) points on Hopf curves located with a partial, sparse spectrum
(bifurc.curves.NearAxisSpectrum: shift-invert near 0 and i omega), as the channel's
`bifurc neutral --zero-hopf` does, on a problem with an exact answer."""
import numpy as np
import pytest
import scipy.sparse as sp

from bifurc.curves import NearAxisSpectrum
from continuation import ContinuationParameters, hopf_curve
from continuation.codim2 import dense_spectrum, hopf_zero_hopf_test
from taylor import ratios, taylor_remainders

P1, P2, W = 0.3, 0.2, 1.3       # the zero-Hopf point (p1, p2) and its frequency


class FoldHopfWithDiffusion:
    """p = (p1, p2), a = p1 - P1, b = p2 - P2; unknowns (x, y, z, q, w_1..w_m):

        x' = b - a - x^2
        y' = (a + x) y - W z - (y^2 + z^2) y,   z' = W y + (a + x) z - (y^2 + z^2) z
        0  = q - x - y^2                         (algebraic: B singular)
        w' = L w + x w + q^2 e_1                 (L = D Laplacian_h (Dirichlet) - I)

    Equilibria y = z = 0, x^2 = b - a, q = x, w = -(L + x)^{-1} e_1 x^2. J is block
    triangular: eigenvalues -2x, (a + x) +- i W, eig(L) + x (in [-1.3, -0.7] near the point,
    a cluster of real eigenvalues next to the axis), one infinite. Fold curve b = a (x = 0);
    Hopf curve a + x = 0: x = -a, b = a + a^2, omega = W, real eigenvalue 2a. They meet at
    the zero-Hopf point a = b = 0, i.e. (p1, p2) = (P1, P2), omega = W: on the Hopf curve
    continued in p2 the real eigenvalue 2a = 2 (p1 - P1) crosses 0 there (dp2/da = 1 there:
    no turning point at the same place)."""

    def __init__(self, m=60, D=0.01):
        h = 1.0 / (m + 1)
        self.m, self.n = m, m + 4
        self.L = (D / h**2 * sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(m, m))
                  - sp.identity(m)).tocsr()

    def residual(self, u, p):
        x, y, z, q, w = u[0], u[1], u[2], u[3], u[4:]
        a, b = p[0] - P1, p[1] - P2
        r2 = y * y + z * z
        head = [b - a - x * x, (a + x) * y - W * z - r2 * y, W * y + (a + x) * z - r2 * z,
                q - x - y * y]
        tail = self.L @ w + x * w
        tail = tail + q * q * np.eye(1, self.m, 0).ravel()
        return np.concatenate([np.array(head), tail])

    def jacobian(self, u, p):
        x, y, z, q, w = u[0], u[1], u[2], u[3], u[4:]
        a = p[0] - P1
        m, zero = self.m, 0 * x
        head = np.array([[-2 * x, zero, zero, zero],
                         [y, a + x - 3 * y * y - z * z, -W - 2 * y * z, zero],
                         [z, W - 2 * y * z, a + x - y * y - 3 * z * z, zero],
                         [-1 + zero, -2 * y, zero, 1 + zero]])
        coupling = np.zeros((m, 4), dtype=np.result_type(x, float))
        coupling[:, 0] = w
        coupling[0, 3] = 2 * q
        return sp.bmat([[sp.csr_matrix(head), None],
                        [sp.csr_matrix(coupling), self.L + x * sp.identity(m)]]).tocsr()

    def dparam(self, u, p, i):
        x, y, z = u[0], u[1], u[2]
        d = np.zeros(self.n, dtype=np.result_type(x, float))
        if i == 0:
            d[:3] = [-1.0, y, z]
        else:
            d[0] = 1.0
        return d

    def mass(self, u, p):
        return sp.diags(np.r_[1.0, 1.0, 1.0, 0.0, np.ones(self.m)]).tocsr()

    def steady(self, a):
        """The equilibrium on the Hopf curve at a (x = -a)."""
        x = -a
        w = -np.linalg.solve((self.L + x * sp.identity(self.m)).toarray(),
                             np.eye(1, self.m, 0).ravel() * x * x)
        return np.r_[x, 0.0, 0.0, x, w]


def _hopf_curve(pb, spectrum, a0=-0.3, a1=0.3):
    """The Hopf curve from a = a0 (p2 = P2 + a0 + a0^2) to p2 = P2 + a1 + a1^2, started
    from a perturbed point."""
    params = ContinuationParameters(ds=0.05, ds_max=0.1, p_max=P2 + a1 + a1**2, max_steps=100)
    u0 = pb.steady(a0) + 1e-3
    return hopf_curve(pb, u0, P1 + a0 + 2e-3, P2 + a0 + a0**2, W * 0.99, params,
                      spectrum=spectrum)


def test_jacobian_taylor():
    pb = FoldHopfWithDiffusion(m=8)
    rng = np.random.default_rng(0)
    u, p = rng.standard_normal(pb.n), np.array([0.4, 0.1])
    du, dp = rng.standard_normal(pb.n), rng.standard_normal(2)
    f = lambda v: pb.residual(v[:-2], v[-2:])
    derivative = pb.jacobian(u, p) @ du + sum(pb.dparam(u, p, i) * dp[i] for i in range(2))
    _, rem = taylor_remainders(f, np.r_[u, p], np.r_[du, dp], derivative)
    assert rem[0] > 1e-10 and all(3.8 < q < 4.2 for q in ratios(rem)), ratios(rem)


def test_sparse_spectrum_has_the_pair_and_the_real_eigenvalue():
    """At a = -0.2 on the curve: the eigenvalues found near -d and -d + i W include +-i W and
    the real 2a = -0.4 (exact), and the test returns -0.4 (the cluster near -1 ignored)."""
    pb = FoldHopfWithDiffusion()
    a = -0.2
    u, p = pb.steady(a), np.array([P1 + a, P2 + a + a * a])
    spectrum = NearAxisSpectrum(nev=4)
    lam = spectrum(pb.jacobian(u, p), pb.mass(u, p), W)
    assert np.min(np.abs(lam - 1j * W)) < 1e-9 and np.min(np.abs(lam + 1j * W)) < 1e-9
    assert np.min(np.abs(lam - 2 * a)) < 1e-9
    assert spectrum.factorizations == 2
    assert hopf_zero_hopf_test(lam, W, complete=False) == pytest.approx(2 * a, abs=1e-9)
    # without the pair in the set nothing else is removed (the old logic removed the two
    # eigenvalues nearest +-i W, whatever they were)
    without_pair = lam[np.abs(np.abs(lam.imag) - W) > 1e-3]
    assert hopf_zero_hopf_test(without_pair, W, complete=False) == pytest.approx(2 * a, abs=1e-9)


def test_partial_product_sign_is_not_used():
    """A subset's product sign flips when a stable real eigenvalue leaves it; the partial
    test does not: -0.4 near the axis with or without the far -1.0."""
    near = np.array([1.3j, -1.3j, -0.4, -1.0])
    assert hopf_zero_hopf_test(near, 1.3, complete=False) == pytest.approx(-0.4)
    assert hopf_zero_hopf_test(near[:3], 1.3, complete=False) == pytest.approx(-0.4)
    assert hopf_zero_hopf_test(near, 1.3) == pytest.approx(0.4)       # the complete form


def test_zero_hopf_located_with_the_sparse_spectrum():
    """The sparse spectrum (2 factorisations per test) locates the zero-Hopf point at
    (P1, P2) = (0.3, 0.2), omega = W, to 1e-8; the curve is b = a + a^2 with omega = W; the
    dense spectrum locates the same point (to 1e-10)."""
    pb = FoldHopfWithDiffusion()
    spectrum = NearAxisSpectrum(nev=4)
    branch, curve = _hopf_curve(pb, spectrum)
    p1, p2, omega = branch.observable("p1"), branch.p, branch.observable("omega")
    assert branch.stop_reason.startswith("reached p_max")
    assert np.max(np.abs(p2 - P2 - (p1 - P1) - (p1 - P1) ** 2)) < 1e-8
    assert np.max(np.abs(omega - W)) < 1e-8
    zh = branch.special("zero_hopf")
    assert len(zh) == 1 and zh[0].data["converged"]
    assert abs(zh[0].param - P2) < 1e-8 and abs(zh[0].observables["p1"] - P1) < 1e-8
    assert abs(zh[0].observables["omega"] - W) < 1e-8
    assert abs(zh[0].data["real_eigenvalue"]) < 1e-9
    assert not branch.special("zero_hopf_jump")
    assert spectrum.factorizations == 2 * spectrum.calls and spectrum.calls > len(branch)

    dense, _ = _hopf_curve(pb, None)                        # n = 64: the dense default
    zd = dense.special("zero_hopf")
    assert len(zd) == 1
    assert abs(zd[0].param - zh[0].param) < 1e-10
    assert abs(zd[0].observables["p1"] - zh[0].observables["p1"]) < 1e-10


def test_a_jump_of_the_partial_test_is_not_a_zero_hopf_point():
    """A partial spectrum whose nearest real eigenvalue changes from -0.5 to +0.5 (another
    eigenvalue; here made up from -2x = 2a: -0.5 while 2a < -0.2) changes the test's sign
    without a zero: the located point is renamed zero_hopf_jump, not reported as zero_hopf."""
    pb = FoldHopfWithDiffusion(m=8)

    class Jumping:
        near_axis = True

        def __call__(self, J, B, omega, factorize):
            shown = -0.5 if J[0, 0].real < -0.2 else 0.5
            return np.array([1j * omega, -1j * omega, shown])
    branch, _ = _hopf_curve(pb, Jumping())
    assert not branch.special("zero_hopf")
    jump = branch.special("zero_hopf_jump")
    assert len(jump) == 1 and abs(jump[0].data["real_eigenvalue"]) == pytest.approx(0.5)
    assert abs(jump[0].observables["p1"] - (P1 - 0.1)) < 1e-6
