"""Taylor tests of every exact derivative of R(U, Udot; params) at a deformed, flowing,
non-steady state, for both constitutive laws.

The remainder |R(x + eps d) - R(x) - eps R'(x) d| must fall as eps^2 (ratio 4 per halving)
wherever R depends nonlinearly on x, block by block (momentum, continuity, beam rows).
R is exactly linear in Udot and in c_lambda (c_kappa = h^2/12 c_lambda) and p_e: there
the remainder must vanish to round-off instead.
"""
import numpy as np
import pytest

from conftest import smooth_beam_mode
from taylor import ratios, taylor_remainders

BLOCKS = ("momentum", "continuity", "beam")


@pytest.fixture(scope="module", params=[("new", "parallel"), ("old", "parallel"),
                                        ("new", "traction-free")], ids=lambda p: "-".join(p))
def state(request, coarse, steady_state):
    """A steady state at Re = 100 (inflated wall), perturbed so that it is not steady:
    random fluid fields, a smooth change of wall shape, nonzero time derivatives; both
    laws and both outlets."""
    law, outlet = request.param
    model = coarse.model
    base = steady_state("coarse", 100.0, law=law, outlet=outlet)
    par = base.par
    rng = np.random.default_rng(7)
    fluid = np.zeros(model.n)
    fluid[:model.n_vel + model.nP] = 1e-2 * rng.standard_normal(model.n_vel + model.nP)
    U = base.U + fluid + smooth_beam_mode(model, 0.03, k=2)
    Udot = np.zeros(model.n)
    Udot[:model.n_vel] = 0.1 * rng.standard_normal(model.n_vel)
    Udot += smooth_beam_mode(model, 0.05, k=1)
    dU = np.zeros(model.n)
    dU[:model.n_vel + model.nP] = rng.standard_normal(model.n_vel + model.nP)
    dU += smooth_beam_mode(model, 1.0, k=3)
    return model, par, U, Udot, dU


def test_dR_dU(state):
    model, par, U, Udot, dU = state
    J = model.jacobian(U, Udot, par)
    f = lambda x: model.residual(x, Udot, par)
    for name in BLOCKS:
        rows = model.row_blocks[name]
        _, rem = taylor_remainders(f, U, dU, J @ dU, eps0=1e-3, halvings=4, rows=rows)
        r = ratios(rem)
        print(par.law, par.outlet, name, ["%.3e" % v for v in rem], ["%.3f" % v for v in r])
        assert all(3.8 < v < 4.2 for v in r), (name, rem, r)


def test_dR_dUdot_is_exact(state):
    """R is linear in Udot: B(U) must reproduce its change to round-off."""
    model, par, U, Udot, dU = state
    B = model.mass(U)
    f = lambda x: model.residual(U, x, par)
    _, rem = taylor_remainders(f, Udot, dU, B @ dU, eps0=1e-1, halvings=3)
    change = np.linalg.norm(B @ dU) * 1e-1
    assert max(rem) < 1e-10 * change, rem


def test_mass_matrix_is_the_time_derivative_part(state):
    """R(U, Udot) - R(U, 0) = B(U) Udot (the DAE form R = B(U) Udot + F(U))."""
    model, par, U, Udot, _ = state
    lhs = model.residual(U, Udot, par) - model.residual(U, None, par)
    assert np.linalg.norm(lhs - model.mass(U) @ Udot) < 1e-12 * np.linalg.norm(lhs)


def test_dR_dRe(state):
    model, par, U, Udot, _ = state
    dR = model.dparam(U, Udot, par, "re")
    f = lambda re: model.residual(U, Udot, par.replace(re=float(re)))
    _, rem = taylor_remainders(f, par.re, 1.0, dR, eps0=10.0, halvings=4)
    r = ratios(rem)
    print("dR/dRe", rem, r)
    assert all(3.8 < v < 4.2 for v in r), (rem, r)


@pytest.mark.parametrize("name", ["c_lambda", "p_e"])
def test_dR_dparam_linear(state, name):
    """R is affine in c_lambda (with c_kappa following it) and in p_e."""
    model, par, U, Udot, _ = state
    dR = model.dparam(U, Udot, par, name)
    f = lambda v: model.residual(U, Udot, par.replace(**{name: float(v)}))
    x0 = getattr(par, name)
    _, rem = taylor_remainders(f, x0, 1.0, dR, eps0=0.1 * x0, halvings=3)
    assert np.linalg.norm(dR) > 0
    assert max(rem) < 1e-11 * np.linalg.norm(dR) * 0.1 * x0, rem


def test_c_kappa_follows_c_lambda(state):
    """dR/dc_lambda includes the bending stiffness c_kappa = h^2/12 c_lambda: compare with
    the derivative at fixed c_kappa, which must differ."""
    model, par, U, Udot, _ = state
    tied = model.dparam(U, Udot, par, "c_lambda")
    fixed = model.dparam(U, Udot, par.replace(c_kappa=par.ck), "c_lambda")
    assert np.linalg.norm(tied - fixed) > 1e-8 * np.linalg.norm(tied)


def test_mass_matrix_is_the_rate_of_kinetic_energy(state):
    """u . (B(U) Udot)_momentum = dK/dt, K = int J |u|^2/2 dX, when the beam nodes do not
    move fluid (u = 0 there): the ALE mesh-velocity term and the J-weighted mass are what
    make the discrete kinetic energy change at the rate the momentum equation says.  (A
    wrong sign or factor of the ALE term breaks this by O(1).)"""
    model, par, U, Udot, _ = state
    U = U.copy()
    U[model.iface_red] = 0.0

    def kinetic(V):
        states = model._compute_fluid_states(V, None)[0]
        return sum(np.sum(s.W * np.sum(s.u**2, axis=-1)) / 2 for s in states.values())

    u, _, _ = model.split(U)
    lhs = u.ravel() @ (model.full_momentum_residual(U, Udot, par) - model.full_momentum_residual(U, None, par))
    eps = 1e-6
    dK = (kinetic(U + eps * Udot) - kinetic(U - eps * Udot)) / (2 * eps)
    assert lhs == pytest.approx(dK, rel=1e-7)
