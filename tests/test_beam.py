"""The beam alone (no fluid) under a uniform external pressure p_e.

Small load: the linear clamped-clamped Euler-Bernoulli deflection
    y_b - 1 = -p_e l^2 (L - l)^2 / (24 c_kappa),
which cubic Hermite elements reproduce exactly at the nodes.  Large load: the nonlinear
response converges under refinement.  The two constitutive laws agree to leading order at
small deflection and differ at large.
"""
import numpy as np
import pytest
import scipy.sparse as sp

from channel import beam as bm
from solvers.newton import newton

L, C_LAMBDA, H = 5.0, 1600.0, 0.01
C_KAPPA = H**2 / 12 * C_LAMBDA


class BeamAlone:
    """Residual and Jacobian of the clamped beam under p_e, on n uniform elements."""

    def __init__(self, n, law="new", p_e=1.0):
        self.el = bm.BeamElements(np.linspace(0.0, L, n + 1))
        self.nb = 4 * (n + 1)
        self.free = np.setdiff1d(np.arange(self.nb), [0, 2, 3, 4 * n, 4 * n + 2, 4 * n + 3])
        self.law, self.p_e = law, p_e

    def full(self, x):
        q = np.zeros(self.nb)
        q[self.free] = x
        return q

    def _local(self, x):
        ql = self.full(x)[self.el.dofs]
        f, K = bm.internal_forces(self.el, ql, self.law)
        fp, Kp = bm.pressure_load(self.el, ql)
        return (C_LAMBDA * f["lam"] + C_KAPPA * f["kap"] + self.p_e * fp,
                C_LAMBDA * K["lam"] + C_KAPPA * K["kap"] + self.p_e * Kp)

    def residual(self, x):
        f, _ = self._local(x)
        r = np.zeros(self.nb)
        np.add.at(r, self.el.dofs, f)
        return r[self.free]

    def jacobian(self, x):
        _, K = self._local(x)
        red = -np.ones(self.nb, int)
        red[self.free] = np.arange(len(self.free))
        d = red[self.el.dofs]
        rows, cols = np.repeat(d, 8, axis=1).ravel(), np.tile(d, (1, 8)).ravel()
        keep = (rows >= 0) & (cols >= 0)
        n = len(self.free)
        return sp.csr_matrix((K.ravel()[keep], (rows[keep], cols[keep])), shape=(n, n))

    def solve(self, steps=1, tol=1e-12):
        """Newton with load stepping in p_e (the flat beam has no membrane stiffness)."""
        x = np.zeros(len(self.free))
        target = self.p_e
        for k in range(1, steps + 1):
            self.p_e = target * k / steps
            x = newton(self.residual, self.jacobian, x, tol=tol, max_iterations=60).x
        return self.full(x)


def test_small_load_matches_linear_clamped_beam():
    # deflection ~1e-7 L: the membrane (nonlinear) correction, of relative size
    # (deflection / thickness)^2, is below 1e-9
    p_e = 1e-9
    beam = BeamAlone(16, p_e=p_e)
    q = beam.solve(tol=1e-22)
    l = beam.el.nodes
    exact = -p_e * l**2 * (L - l) ** 2 / (24 * C_KAPPA)
    slope = -p_e * (2 * l * (L - l) ** 2 - 2 * l**2 * (L - l)) / (24 * C_KAPPA)
    wmax = np.abs(exact).max()
    assert np.max(np.abs(q[2::4] - exact)) < 1e-8 * wmax
    assert np.max(np.abs(q[3::4] - slope)) < 1e-8 * np.abs(slope).max()


def test_taylor_beam_alone():
    from taylor import ratios, taylor_remainders
    for law in ("new", "old"):
        beam = BeamAlone(8, law=law, p_e=2.0)
        rng = np.random.default_rng(1)
        x = 0.05 * rng.standard_normal(len(beam.free))
        d = rng.standard_normal(len(beam.free))
        _, rem = taylor_remainders(beam.residual, x, d, beam.jacobian(x) @ d, eps0=1e-3)
        assert all(3.8 < r < 4.2 for r in ratios(rem)), (law, rem)


def test_large_load_converges_under_refinement():
    """Midpoint deflection at p_e = 2 (a strongly nonlinear membrane regime: the deflection
    is about 33 beam thicknesses) for n = 32 ... 512 uniform elements.  The bending
    boundary layers at the clamped ends have width sqrt(c_kappa / tension) ~ 0.026 here, so
    the fourth order of cubic Hermite elements shows once h is below it (n >= 128)."""
    mids = []
    ns = [32, 64, 128, 256, 512]
    for n in ns:
        q = BeamAlone(n, p_e=2.0).solve(steps=8)
        mids.append(q[4 * (n // 2) + 2])
    diffs = np.abs(np.diff(mids))
    orders = np.log2(diffs[:-1] / diffs[1:])
    print("midpoint deflections", mids, "observed orders", orders)
    assert -0.6 < mids[-1] < -0.3                     # a large deflection, inward
    assert np.all(diffs[1:] < diffs[:-1])             # monotone convergence
    assert orders[-1] > 3.5                           # cubic Hermite: fourth order


def test_laws_agree_at_small_deflection_and_differ_at_large():
    """The laws differ in the bending moment by the factor 1/lambda, so their difference is
    of second order in the deflection: relative difference ~1e-9 at a deflection of 1e-4
    (0.01 thickness), ~1e-4 at deflections of 30 thicknesses."""
    rel = {}
    for p_e, steps in ((1e-8, 1), (1e-6, 1), (2.0, 8)):
        q_new = BeamAlone(32, "new", p_e).solve(steps=steps)
        q_old = BeamAlone(32, "old", p_e).solve(steps=steps)
        defl = np.abs(q_new[2::4]).max()
        rel[p_e] = np.abs(q_new[2::4] - q_old[2::4]).max() / defl
    print("relative law differences", rel)
    assert rel[1e-6] < 1e-8
    assert 0.5e4 < rel[1e-6] / rel[1e-8] < 2e4          # quadratic in the deflection
    assert rel[2.0] > 1e-5
