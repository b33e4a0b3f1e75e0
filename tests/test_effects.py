"""The effects of channel/effects/, one by one, and what a run leaves out.

- Taylor test of every effect's own Jacobian, at a moving wall state with a mesh velocity
  (every block of every effect is active there), remainder ratio ~4 per halving; its mass
  contribution is exactly dR/dUdot (R is linear in Udot); its parameter derivatives match
  a Taylor expansion in the parameter.
- A steady solve assembles no mass term and never evaluates the rate-only effects; a rigid
  run has no beam, no spine map, no moving element and no beam rows; convection = False is
  Stokes flow, R_Stokes = R - R_convection, and its rigid channel flow does not depend on Re.
"""
import numpy as np
import pytest

from bifurc import Channel
from bifurc.params import make_parameters
from channel.effects import Blocks
from channel.model import Evaluation, FluidBeamModel
from channel.steady import solve_steady
from conftest import smooth_beam_mode
from taylor import ratios, taylor_remainders

PAR = make_parameters(re=150.0, c_lambda=700.0, p_e=1.7, T=0.3, wall_mass=0.4, wall_damping=0.25)


@pytest.fixture(scope="module")
def models(coarse):
    return {"reaction": FluidBeamModel(coarse.cmesh, wall_inertia=True),
            "pointwise": FluidBeamModel(coarse.cmesh, load="pointwise")}


def _state(model, seed=0):
    rng = np.random.default_rng(seed)
    U = model.poiseuille_state(PAR.re) + smooth_beam_mode(model, 0.05)
    U[:model.n_vel] += 1e-2 * rng.standard_normal(model.n_vel)
    Udot = 0.1 * rng.standard_normal(model.n) + smooth_beam_mode(model, 0.3)
    return U, Udot


def _parts(model, name, U, Udot, par, kind):
    e = model.effects[name]
    ev = Evaluation(model, U, Udot, par)
    if kind == "residual":
        r = e.residual(ev)
        return np.zeros(model.n) if r is None else r
    blocks = Blocks()
    d = getattr(e, kind)(ev, blocks)
    data = (model.scatter.data(blocks) if blocks else 0.0) + (0.0 if d is None else d)
    return model.scatter.matrix(data + np.zeros(model.scatter.nnz))


CASES = [("reaction", n) for n in ("inertia", "convection", "ale", "pressure", "viscous", "outlet", "beam",
                                    "external_pressure", "no_slip", "wall_damping", "wall_inertia")] + \
        [("pointwise", "pointwise_load")]


@pytest.mark.parametrize("load,name", CASES)
def test_each_effect_jacobian_mass_and_parameter_derivatives(models, load, name):
    model = models[load]
    par = PAR if load == "reaction" else PAR.replace(wall_mass=0.0)
    U, Udot = _state(model)
    rng = np.random.default_rng(1)
    dU = rng.standard_normal(model.n) * 1e-2 + smooth_beam_mode(model, 0.02, k=2)
    R = lambda X: _parts(model, name, X, Udot, par, "residual")
    J = _parts(model, name, U, Udot, par, "jacobian")
    R0 = R(U)
    assert np.max(np.abs(R0)) > 0, f"{name} contributes nothing at this state"
    _, rem = taylor_remainders(R, U, dU, J @ dU, eps0=1e-2, halvings=3)
    if rem[0] > 1e-12 * np.max(np.abs(R0)):              # otherwise R is linear in U: exact
        assert min(ratios(rem)) > 3.5, (name, rem)
    # B = dR/dUdot exactly (R is linear in Udot)
    B = _parts(model, name, U, None, par, "mass")
    dUd = rng.standard_normal(model.n)
    diff = _parts(model, name, U, Udot + dUd, par, "residual") - R0
    assert np.max(np.abs(diff - B @ dUd)) < 1e-9 * max(1.0, np.max(np.abs(B @ dUd)))
    e = model.effects[name]
    for p in e.parameters:
        Rp = e.dparam(Evaluation(model, U, Udot, par), p)
        f = lambda t: _parts(model, name, U, Udot, par.replace(**{p: getattr(par, p) + t}), "residual")
        h = 1e-3 * max(1.0, abs(getattr(par, p)))
        _, rem = taylor_remainders(lambda t: f(t[0]), np.zeros(1), np.ones(1) * h, h * Rp, eps0=1.0, halvings=3)
        # linear in p: round-off only (a wrong R_p leaves eps h |error| > 1e-12 max|R|)
        assert max(rem) <= 1e-12 * np.max(np.abs(R0)) or min(ratios(rem)) > 3.5, (name, p, rem)


def test_the_effects_sum_to_the_model(models):
    model = models["reaction"]
    U, Udot = _state(model)
    total = sum(_parts(model, n, U, Udot, PAR, "residual") for n in model.effects)
    assert np.max(np.abs(total - model.residual(U, Udot, PAR))) < 1e-13 * np.max(np.abs(total))


def test_a_steady_solve_assembles_no_mass_term(coarse):
    model = FluidBeamModel(coarse.cmesh)
    par = make_parameters(re=100.0)
    solve_steady(model, par, coarse.with_parameters(par.replace(re=110.0)).steady().U)        # a few Newton steps
    assert model.stats["residual"] > 0 and model.stats["jacobian"] > 0
    assert model.stats["mass"] == 0
    assert all(e.counts["mass"] == 0 for e in model.effects.values())
    for name in ("inertia", "ale", "wall_damping"):          # they act through Udot only
        assert model.effects[name].counts["residual"] == 0
    assert model.effects["convection"].counts["jacobian"] > 0


def test_a_rigid_run_never_builds_the_beam():
    ch = Channel("coarse", beam="rigid")
    m = ch.model
    assert m.beam is None and m.S is None and m.n_beam == 0 and "moving" not in m.sets
    assert set(m.effects) == {"inertia", "convection", "pressure", "viscous", "outlet"}
    assert not {"bb", "uD", "pD", "ns_u", "ns_b"} & set(m.scatter.blocks)
    assert m.n == m.n_vel + m.nP
    st = ch.with_parameters(make_parameters(re=100.0)).steady()
    # Poiseuille flow solves the rigid channel exactly (parallel outlet): P = 12 (Lu + L + Ld)/Re
    assert st.branch == "rigid"
    assert abs(st.energy["P"] - 12 * 40.0 / 100.0) < 1e-10
    assert st.observables["y_min"] == 1.0 and abs(st.observables["p_upstream"] - 12 * 40.0 / 100.0) < 1e-9
    with pytest.raises(ValueError, match="beam must be one of elastic, rigid"):
        Channel("coarse", beam="soft")


def test_without_convection_it_is_stokes_flow(models, coarse):
    full = models["reaction"]
    stokes = FluidBeamModel(coarse.cmesh, wall_inertia=True, convection=False)
    assert "convection" not in stokes.effects
    U, Udot = _state(full)
    diff = full.residual(U, Udot, PAR) - stokes.residual(U, Udot, PAR)
    conv = _parts(full, "convection", U, Udot, PAR, "residual")
    assert np.max(np.abs(diff - conv)) < 1e-12 * np.max(np.abs(conv))
    # rigid Stokes flow: the velocity does not depend on Re, the pressure scales as 1/Re
    ch = Channel("coarse", beam="rigid", convection=False)
    par = make_parameters(re=1.0, outlet="traction-free")     # not Poiseuille at the outlet
    a = solve_steady(ch.model, par, ch.model.poiseuille_state(1.0)).x
    b = solve_steady(ch.model, par.replace(re=300.0), ch.model.poiseuille_state(300.0)).x
    v = slice(0, ch.model.n_vel)
    assert np.max(np.abs(a[v] - b[v])) < 1e-10
    assert np.max(np.abs(a[ch.model.p_slice] / 300.0 - b[ch.model.p_slice])) < 1e-10
