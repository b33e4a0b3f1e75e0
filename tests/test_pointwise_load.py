"""The beam load from the pointwise fluid stress (FluidBeamModel(..., load="pointwise"),
channel/effects/pointwise_load.py), a study variant of benchmarks/dynamics_sensitivity.py.

Taylor tests of its Jacobian (the load alone: the pointwise model's beam rows minus the
reaction model's, whose Jacobian tests/test_jacobians.py guards; fluid, wall and frozen-
geometry directions), of dR/dRe, no Udot in its beam rows (no added mass), the default model
untouched, and (slow) the two loads' steady states converging to each other under refinement.
"""
import numpy as np
import pytest

from bifurc import Channel
from conftest import smooth_beam_mode
from channel.model import FluidBeamModel
from channel.steady import solve_steady
from taylor import ratios, taylor_remainders


@pytest.fixture(scope="module")
def pointwise(coarse):
    return FluidBeamModel(coarse.cmesh, load="pointwise")


@pytest.fixture(scope="module")
def state(coarse, steady_state):
    """Re = 100 steady state, perturbed in the fluid and the wall (not steady), with a Udot."""
    model = coarse.model
    base = steady_state("coarse", 100.0)
    rng = np.random.default_rng(7)
    nf = model.n_vel + model.nP
    U = base.U + smooth_beam_mode(model, 0.03, k=2)
    U[:nf] += 1e-2 * rng.standard_normal(nf)
    Udot = np.zeros(model.n)
    Udot[:model.n_vel] = 0.1 * rng.standard_normal(model.n_vel)
    Udot += smooth_beam_mode(model, 0.05, k=1)
    fluid = np.zeros(model.n)
    fluid[:nf] = rng.standard_normal(nf)
    wall = smooth_beam_mode(model, 1.0, k=3)
    return base.par, U, Udot, fluid, wall


def load_difference(pointwise, reaction, par, Udot=None, geometry=None):
    b = pointwise.b_slice
    f = lambda X: (pointwise.residual(X, Udot, par, geometry=geometry)[b]
                   - reaction.residual(X, Udot, par, geometry=geometry)[b])
    J = lambda X: (pointwise.jacobian(X, Udot, par, geometry=geometry)[b]
                   - reaction.jacobian(X, Udot, par, geometry=geometry)[b])
    return f, J


@pytest.mark.parametrize("direction", ["fluid", "wall", "both"])
def test_pointwise_load_jacobian_taylor(pointwise, coarse, state, direction):
    par, U, Udot, fluid, wall = state
    dU = {"fluid": fluid, "wall": wall, "both": fluid + wall}[direction]
    f, J = load_difference(pointwise, coarse.model, par, Udot)
    eps, rem = taylor_remainders(f, U, dU, J(U) @ dU, eps0=1e-2)
    r = ratios(rem)
    print(direction, rem, r)
    assert min(r[-2:]) > 3.5 and max(r[-2:]) < 4.5
    # the test can fail: the load's own first-order change is far above the remainders
    assert np.linalg.norm(f(U + 1e-2 * dU) - f(U)) > 30 * rem[0]


def test_pointwise_load_jacobian_taylor_with_frozen_geometry(pointwise, coarse, state):
    par, U, Udot, fluid, wall = state
    G = U + smooth_beam_mode(coarse.model, 0.02, k=1)
    f, J = load_difference(pointwise, coarse.model, par, Udot, geometry=G)
    dU = fluid + wall
    eps, rem = taylor_remainders(f, U, dU, J(U) @ dU, eps0=1e-2)
    print(rem, ratios(rem))
    assert min(ratios(rem)[-2:]) > 3.5


def test_pointwise_dparam_re_taylor(pointwise, state):
    par, U, *_ = state
    R = lambda re: pointwise.residual(U, None, par.replace(re=re))
    dR = pointwise.dparam(U, None, par, "re")
    rem = [np.linalg.norm(R(par.re + e) - R(par.re) - e * dR) for e in (1.0, 0.5, 0.25)]
    print(rem, ratios(rem))
    assert min(ratios(rem)) > 3.5


def test_pointwise_load_has_no_added_mass(pointwise, coarse, state):
    """B's beam rows: the reaction model carries the fluid acceleration at the wall nodes
    (added mass), the pointwise one nothing (massless beam, no wall effects)."""
    par, U, *_ = state
    b = pointwise.b_slice
    Bp, Br = pointwise.mass(U, par)[b], coarse.model.mass(U, par)[b]
    print("max |B| beam rows: pointwise", abs(Bp).max(), "reaction", abs(Br).max())
    assert abs(Bp).max() == 0.0 and abs(Br).max() > 1e-3
    with pytest.raises(ValueError, match="load"):
        FluidBeamModel(coarse.cmesh, load="stress")


def test_pointwise_load_is_close_to_the_reaction_at_a_steady_state(pointwise, steady_state):
    """At the reaction model's steady state the pointwise beam rows are small compared with
    the load itself (discretisation difference), the fluid rows unchanged."""
    base = steady_state("coarse", 100.0)
    R = pointwise.residual(base.U, None, base.par)
    b = pointwise.b_slice
    lp, lv = pointwise.effects["pointwise_load"].traction.loads(*pointwise.split(base.U)[:2],
                                                                (pointwise.S @ pointwise.split(base.U)[2]).reshape(2, -1))
    load = np.max(np.abs(pointwise.Tb @ (lp + lv / base.par.re).reshape(-1)))
    print("max beam row", np.max(np.abs(R[b])), "max load", load)
    assert np.max(np.abs(R[:b.start])) < 1e-12
    assert np.max(np.abs(R[b])) < 1e-2 * load


@pytest.mark.slow
def test_pointwise_and_reaction_steady_states_converge_to_each_other(steady_state):
    """Re = 100, c_lambda = 1600: max |q_pointwise - q_reaction| over the beam dofs on coarse
    and coarse*1.5 (measured 1.00e-5 and 2.96e-6); it must fall with the mesh."""
    diffs = []
    for scale in (1.0, 1.5):
        ch = Channel("coarse", scale=scale)
        st = steady_state("coarse", 100.0) if scale == 1.0 else ch.with_parameters(steady_state("coarse", 100.0).par).steady()
        pm = FluidBeamModel(ch.cmesh, load="pointwise")
        x = solve_steady(pm, st.par, st.U, tol=1e-10).x
        diffs.append(float(np.max(np.abs(x[pm.b_slice] - st.U[pm.b_slice]))))
    print("max |dq|", diffs, "ratio", diffs[0] / diffs[1])
    assert diffs[1] < 0.8 * diffs[0]
