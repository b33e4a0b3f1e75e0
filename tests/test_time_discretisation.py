"""Crank-Nicolson in solvers/timestep.py (scheme="cn") and the lagged-geometry residual of the
model (geometry=...), both used by benchmarks/time_discretisation.py (issue 9, part 3).

CN: the amplification factor z = (1 + mu h/2)/(1 - mu h/2) reproduced to round-off on a
damped oscillator with one algebraic row, order 2 on the index-1 and index-2 (Stokes-like)
manufactured DAEs of tests/test_timestep.py with every constraint holding at each step, and
the discrete growth rates log|z|/h of BDF1, BDF2 and CN measured by the benchmark's own
damped-sinusoid fit.  Lagged geometry: Taylor test of its Jacobian on the coarse channel.
"""
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from solvers.timestep import integrate
from taylor import ratios, taylor_remainders
from test_timestep import Index1, Stokes, observed_orders

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


class ConstrainedOscillator:
    """x' = y, y' = -k x - c y + p, 0 = p - a x  (U = (x, y, p), a row without Udot, like
    the continuity rows): a damped oscillator with stiffness k - a."""

    def __init__(self, k=5.0, c=0.3, a=1.0):
        self.k, self.c, self.a = k, c, a
        self.B = sp.csr_matrix(np.diag([1.0, 1.0, 0.0]))
        self.J = sp.csr_matrix(np.array([[0.0, -1, 0], [k, c, -1], [-a, 0, 1]]))
        kk = k - a
        self.mu = -c / 2 + 1j * np.sqrt(kk - c * c / 4)      # eigenvalue of the pencil
        self.v = np.array([1.0, self.mu, a])                  # its eigenvector

    def residual(self, U, Udot, p=None):
        return self.B @ Udot + self.J @ U

    def jacobian(self, U, Udot, p=None):
        return self.J

    def mass(self, U, p=None):
        return self.B

    def observe(self, t, U, Udot):
        return {"x": U[0], "constraint": abs(U[2] - self.a * U[0])}


def test_cn_reproduces_its_amplification_factor_exactly_with_the_constraint_held():
    dae = ConstrainedOscillator()
    h, n = 0.1, 60
    U0, Udot0 = dae.v.real.copy(), (dae.mu * dae.v).real
    r = integrate(dae, U0, 0.0, n_steps=n, dt=h, scheme="cn", Udot0=Udot0, newton="full",
                  residual_tol=1e-13)
    z = (1 + dae.mu * h / 2) / (1 - dae.mu * h / 2)
    k = np.arange(n + 1)
    expected = (z ** k * dae.v[0]).real
    err = np.max(np.abs(r.series["x"] - expected))
    print("max |x_n - Re(z^n v)|", err, "|z|", abs(z), "|exp(mu h)|", abs(np.exp(dae.mu * h)))
    assert err < 1e-12
    assert np.max(r.series["constraint"]) < 1e-13
    # and it is not the exact flow: the factor differs from exp(mu h) at this h
    assert np.max(np.abs(r.series["x"] - (np.exp(dae.mu * h * k) * dae.v[0]).real)) > 1e-4


@pytest.mark.parametrize("cls", [Index1, Stokes])
def test_cn_second_order_on_index1_and_index2_daes(cls):
    dae = cls()
    errors = []
    t_end = 2.0 if cls is Index1 else 1.0
    for n in (40, 80, 160, 320):
        U0 = dae.exact(0.0)
        e = 1e-7
        Udot0 = (dae.exact(e) - dae.exact(-e)) / (2 * e)          # consistent start (test only)
        r = integrate(dae, U0, 0.0, t_end=t_end, dt=t_end / n, scheme="cn", Udot0=Udot0,
                      residual_tol=1e-11)
        errors.append(np.max(np.abs(r.U - dae.exact(t_end))))
        if cls is Index1:
            assert np.max(r.series["constraint"]) <= 1e-11 and np.max(r.series["noslip"][1:]) <= 1e-11
        else:
            assert np.max(r.series["divergence"]) <= 1e-11
    p = observed_orders(errors)
    print(cls.__name__, errors, p)
    assert 1.8 <= p[-1] <= 2.2


def test_cn_rejects_adaptive_steps():
    with pytest.raises(ValueError, match="cn"):
        integrate(ConstrainedOscillator(), np.zeros(3), n_steps=2, dt=0.1, scheme="cn", adaptive=True)


@pytest.mark.parametrize("scheme", ["bdf1", "bdf2", "cn"])
def test_measured_growth_rate_matches_the_scheme_factor(scheme):
    """The benchmark's measurement (fit of a damped sinusoid to x(t)) against log|z(mu h)|/h
    and arg z/h: the check that the measurement itself is right."""
    from time_discretisation import discrete_rate, fit_damped_sinusoid
    dae = ConstrainedOscillator(k=2.3, c=0.2)
    h = 0.05
    U0 = dae.v.real.copy()
    Udot0 = (dae.mu * dae.v).real
    r = integrate(dae, U0, 0.0, t_end=30.0, dt=h, scheme=scheme, Udot0=Udot0, residual_tol=1e-13)
    fit = fit_damped_sinusoid(r.series["t"], r.series["x"], t_skip=3.0)
    theory = discrete_rate(scheme, dae.mu, h)
    print(scheme, fit, "theory", theory, "eigenvalue", dae.mu)
    assert abs(fit["growth"] - theory.real) < 1e-9       # measured: ~1e-14
    assert abs(fit["frequency"] - theory.imag) < 1e-9
    if scheme == "bdf1":       # the schemes differ by more than the measurement error here
        assert abs(fit["growth"] - dae.mu.real) > 5e-3


def test_lagged_geometry_jacobian_taylor(coarse, steady_state):
    """R(U, Udot; geometry) with the mesh frozen at the geometry state: its Jacobian (the
    model's without the mesh-displacement blocks) passes a Taylor test in U."""
    from conftest import smooth_beam_mode
    model = coarse.model
    base = steady_state("coarse", 100.0)
    rng = np.random.default_rng(5)
    nf = model.n_vel + model.nP
    U = base.U + smooth_beam_mode(model, 0.02, k=2)
    G = base.U + smooth_beam_mode(model, 0.03, k=1)          # the frozen geometry
    Udot = np.zeros(model.n)
    Udot[:model.n_vel] = 0.1 * rng.standard_normal(model.n_vel)
    Udot += smooth_beam_mode(model, 0.05, k=1)
    dU = np.zeros(model.n)
    dU[:nf] = rng.standard_normal(nf)
    dU += smooth_beam_mode(model, 1.0, k=3)
    par = base.par
    J = model.jacobian(U, Udot, par, geometry=G)
    f = lambda X: model.residual(X, Udot, par, geometry=G)
    eps, rem = taylor_remainders(f, U, dU, J @ dU, eps0=1e-2)
    print("lagged Taylor remainders", rem, ratios(rem))
    assert min(ratios(rem)[-2:]) > 3.5
    # the frozen geometry really is used: R differs from the unfrozen one, and with
    # geometry = U it is the model's residual to round-off
    R0 = model.residual(U, Udot, par)
    assert np.max(np.abs(f(U) - R0)) > 1e-3
    assert np.max(np.abs(model.residual(U, Udot, par, geometry=U) - R0)) < 1e-12 * np.max(np.abs(R0))
    B = model.mass(U, par, geometry=G)
    Bd = lambda X: model.residual(U, X, par, geometry=G)
    eps, rem = taylor_remainders(Bd, Udot, dU, B @ dU, eps0=1e-2)
    assert max(rem) < 1e-10 * np.linalg.norm(B @ dU)          # R is affine in Udot
