"""Optional wall effects (docs/MODEL.md): wall inertia m and wall damping c_d.

Taylor tests of the new terms (dR/dU, dR/dUdot, dR/dm, dR/dc_d) on a model with the
wall-velocity unknowns, the energy budget with m > 0 and c_d > 0 over a short BDF2 run, and
the default (m = c_d = 0) leaving the massless model untouched.
"""
import numpy as np
import pytest

from bifurc import Channel
from bifurc.cycles import ChannelDAE
from bifurc.params import ParameterError, make_parameters
from conftest import smooth_beam_mode
from channel.beam import BeamElements, mass_matrix
from solvers.timestep import integrate
from taylor import ratios, taylor_remainders

M_WALL, C_WALL = 0.7, 0.3


@pytest.fixture(scope="module")
def inertial():
    return Channel("coarse", wall_inertia=True)


def extend(model, U_plain):
    """A state of the massless model as a state of the model with wall velocities (v = 0)."""
    U = np.zeros(model.n)
    U[:len(U_plain)] = U_plain
    return U


@pytest.fixture(scope="module")
def state(inertial, steady_state):
    """Re = 100 steady state, perturbed (fluid, wall shape, wall velocity) so that it is not
    steady, with nonzero Udot everywhere including dv/dt."""
    model = inertial.model
    base = steady_state("coarse", 100.0)
    par = base.par.replace(wall_mass=M_WALL, wall_damping=C_WALL)
    rng = np.random.default_rng(11)
    nf = model.n_vel + model.nP
    U = extend(model, base.U) + smooth_beam_mode(model, 0.03, k=2)
    U[:nf] += 1e-2 * rng.standard_normal(nf)
    U[model.v_slice] = 0.05 * smooth_beam_mode(model, 1.0, k=1)[model.b_slice]
    Udot = np.zeros(model.n)
    Udot[:model.n_vel] = 0.1 * rng.standard_normal(model.n_vel)
    Udot += smooth_beam_mode(model, 0.05, k=1)
    Udot[model.v_slice] = smooth_beam_mode(model, 0.2, k=3)[model.b_slice]
    dU = np.zeros(model.n)
    dU[:nf] = rng.standard_normal(nf)
    dU += smooth_beam_mode(model, 1.0, k=3)
    dU[model.v_slice] = smooth_beam_mode(model, 1.0, k=2)[model.b_slice]
    return model, par, U, Udot, dU


def test_hermite_mass_matrix_integrates_exactly():
    """1^T-type checks: sum of the x-block entries against the x-displacement dofs of a rigid
    translation (1, 0, 1, 0) gives int 1 dl = length, and of a linear field l gives int l^2."""
    el = BeamElements(np.array([0.0, 0.4, 1.0, 2.5]))
    M = mass_matrix(el)
    one = np.zeros((el.ne, 8)); one[:, [0, 4]] = 1.0
    lin = np.zeros((el.ne, 8)); lin[:, 0], lin[:, 1], lin[:, 4], lin[:, 5] = el.nodes[:-1], 1, el.nodes[1:], 1
    assert np.einsum("ek,ekl,el->", one, M, one) == pytest.approx(2.5, rel=1e-13)
    assert np.einsum("ek,ekl,el->", lin, M, lin) == pytest.approx(2.5 ** 3 / 3, rel=1e-13)
    ylin = np.roll(lin, 2, axis=1)        # the same field in the y dofs
    assert np.einsum("ek,ekl,el->", ylin, M, ylin) == pytest.approx(2.5 ** 3 / 3, rel=1e-13)
    assert np.einsum("ek,ekl,el->", lin, M, ylin) == 0.0


def test_dR_dU(state):
    model, par, U, Udot, dU = state
    J = model.jacobian(U, Udot, par)
    f = lambda x: model.residual(x, Udot, par)
    for name in ("momentum", "continuity", "beam"):
        _, rem = taylor_remainders(f, U, dU, J @ dU, eps0=1e-3, halvings=4, rows=model.row_blocks[name])
        r = ratios(rem)
        print(name, ["%.3e" % v for v in rem], ["%.3f" % v for v in r])
        assert all(3.8 < v < 4.2 for v in r), (name, rem, r)
    # the v rows v - dq/dt are linear in U: remainder at round-off
    _, rem = taylor_remainders(f, U, dU, J @ dU, eps0=1e-1, halvings=2, rows=model.row_blocks["wall velocity"])
    print("wall velocity", rem)
    assert max(rem) < 1e-13 * np.linalg.norm(dU)


def test_dR_dUdot_is_exact(state):
    model, par, U, Udot, dU = state
    B = model.mass(U, par)
    f = lambda x: model.residual(U, x, par)
    _, rem = taylor_remainders(f, Udot, dU, B @ dU, eps0=1e-1, halvings=3)
    change = np.linalg.norm(B @ dU) * 1e-1
    print("dR/dUdot", rem, change)
    assert max(rem) < 1e-10 * change, rem
    # the wall terms are really in B: without par it misses m M_b and c_d M_b
    assert np.linalg.norm((B - model.mass(U)) @ dU) > 1e-3 * np.linalg.norm(B @ dU)


@pytest.mark.parametrize("name", ["wall_mass", "wall_damping"])
def test_dR_dwall_parameter(state, name):
    """R is linear in m and c_d: R(p + e) - R(p) - e dR/dp vanishes to round-off, and the
    derivative is not trivially zero."""
    model, par, U, Udot, dU = state
    d = model.dparam(U, Udot, par, name)
    R0 = model.residual(U, Udot, par)
    e = 0.25
    R1 = model.residual(U, Udot, par.replace(**{name: getattr(par, name) + e}))
    print(name, np.linalg.norm(R1 - R0 - e * d), np.linalg.norm(e * d))
    assert np.linalg.norm(e * d) > 1e-3
    assert np.linalg.norm(R1 - R0 - e * d) < 1e-12 * np.linalg.norm(e * d)


def test_damping_alone_needs_no_new_unknowns(coarse, steady_state):
    """c_d > 0 on the massless model: same unknowns; B gains exactly c_d M_b in the beam
    rows, q columns; J is unchanged."""
    model = coarse.model
    st = steady_state("coarse", 100.0)
    par = st.par.replace(wall_damping=C_WALL)
    U = st.U + smooth_beam_mode(model, 0.02, k=2)
    Udot = smooth_beam_mode(model, 0.1, k=1)
    dB = (model.mass(U, par) - model.mass(U, st.par)).tocsr()
    rows, cols = dB.nonzero()
    b = model.b_slice
    assert rows.min() >= b.start and cols.min() >= b.start
    qdot = np.zeros(model.nb); qdot[model.beam_free] = Udot[b]
    expected = model.Tb @ np.einsum("ekl,el->ek", C_WALL * model.effects["wall_damping"].M, qdot[model.beam.dofs]).ravel()
    assert np.allclose(dB @ Udot, expected, rtol=1e-13, atol=1e-15)
    assert np.array_equal(model.jacobian(U, Udot, par).data, model.jacobian(U, Udot, st.par).data)


def test_defaults_leave_the_model_untouched(coarse, inertial, steady_state):
    """m = c_d = 0 (defaults): the massless model gives the same R, J, B with and without
    par, and the model with wall velocities reproduces them bitwise in its leading block
    (the v unknowns decouple: v = dq/dt)."""
    plain, big = coarse.model, inertial.model
    st = steady_state("coarse", 100.0)
    par = st.par
    assert par.wall_mass == 0 and par.wall_damping == 0
    rng = np.random.default_rng(3)
    U = st.U + smooth_beam_mode(plain, 0.02, k=2)
    Udot = 1e-2 * rng.standard_normal(plain.n)
    n0 = plain.n
    R, J, B = plain.residual(U, Udot, par), plain.jacobian(U, Udot, par), plain.mass(U, par)
    assert np.array_equal(B.toarray(), plain.mass(U).toarray())
    Ub, Udb = extend(big, U), extend(big, Udot)
    assert np.array_equal(big.residual(Ub, Udb, par)[:n0], R)
    assert np.array_equal(big.jacobian(Ub, Udb, par)[:n0, :n0].toarray(), J.toarray())
    assert np.array_equal(big.mass(Ub, par)[:n0, :n0].toarray(), B.toarray())
    assert big.jacobian(Ub, Udb, par)[:n0, n0:].count_nonzero() == 0 and big.mass(Ub, par)[:n0, n0:].count_nonzero() == 0


def test_parameters_are_validated(coarse):
    with pytest.raises(ParameterError, match="wall_mass must be >= 0"):
        make_parameters(wall_mass=-1.0)
    with pytest.raises(ParameterError, match="wall_damping must be >= 0"):
        make_parameters(wall_damping=-0.1)
    with pytest.raises(ParameterError, match="wall_damping must be a finite number"):
        make_parameters(wall_damping=float("nan"))
    U = coarse.model.zero_state()
    with pytest.raises(ValueError, match="wall_inertia=True"):
        coarse.model.residual(U, None, make_parameters(wall_mass=0.1))


class WallDAE(ChannelDAE):
    """ChannelDAE that also records the wall terms of the budget."""

    def observe(self, t, U, Udot):
        row = super().observe(t, U, Udot)
        e = self.channel.observer.energy(U, self.par, Udot)
        row.update(K_wall=e["K_wall"], D_wall=e["D_wall"])
        return row


def test_energy_budget_closes_with_wall_mass_and_damping(inertial, steady_state):
    """BDF2 from a perturbed wall (Re = 100, m = 0.7, c_d = 0.3): the consistent budget,
    with the wall kinetic-energy rate and the damping dissipation on the loss side, closes to
    solver tolerance at every step; without the wall terms it would not."""
    model = inertial.model
    st = steady_state("coarse", 100.0)
    par = st.par.replace(wall_mass=M_WALL, wall_damping=C_WALL)
    U0 = extend(model, st.U) + smooth_beam_mode(model, 5e-3, k=2)
    res = integrate(WallDAE(inertial, par), U0, 0.0, n_steps=15, dt=0.02, newton_rtol=1e-11)
    s = {k: np.asarray(v)[1:] for k, v in res.series.items()}     # [0]: not a DAE solution
    imb = np.abs(s["imbalance_consistent"])
    wall = np.abs(s["K_wall"] + s["D_wall"]) / s["D"]
    dissip = s["D_wall"] / s["D"]
    print("max |imbalance|", imb.max(), "wall share", wall.max(), "damping share", dissip.max())
    assert imb.max() < 1e-8
    assert wall.max() > 1e-4 and dissip.min() > 0


def test_cli_options_reach_the_parameters():
    from bifurc.cli import build_parser
    from bifurc.cli.options import params_from
    args = build_parser().parse_args(["stability", "--re", "199", "--wall-mass", "0.1",
                                      "--wall-damping", "0.5"])
    par = params_from(args)
    assert (par.wall_mass, par.wall_damping) == (0.1, 0.5)
    assert params_from(build_parser().parse_args(["steady", "--re", "199"])).wall_mass == 0.0
    with pytest.raises(ParameterError, match="wall_mass must be >= 0"):
        params_from(build_parser().parse_args(["steady", "--re", "199", "--wall-mass", "-1"]))


@pytest.mark.slow
def test_wall_mass_moves_the_wall_mode_as_the_quadratic_eigenproblem(inertial):
    """Independent answer (docs/REFERENCE.md, "Wall inertia is not the missing ingredient"): the
    quadratic eigenproblem with a Hermite wall-mass matrix, coarse, c_lambda 1600, Re 199,
    upper branch, traction-free outlet: m = 1: -0.072 +- 0.968i, m = 10: +0.0005 +- 0.846i.
    Here the first-order form (wall velocities) through the production B."""
    from bifurc.problem import ChannelProblem
    from bifurc.reach import steady_at
    from bifurc.stability import spectrum
    par = make_parameters(re=199.0, c_lambda=1600.0, outlet="traction-free")
    U, label, _ = steady_at(inertial, par, "upper")
    assert label == "upper"
    for m, ref in ((1.0, -0.072 + 0.968j), (10.0, 0.0005 + 0.846j)):
        p = par.replace(wall_mass=m)
        sp = spectrum(ChannelProblem(inertial, p), U, 199.0, nev=6, targets=[ref], backend="arpack")
        mu = sp.eigenvalues[np.argmin(np.abs(sp.eigenvalues - ref))]
        print(m, mu)
        assert abs(mu.real - ref.real) < 1e-3 and abs(mu.imag - ref.imag) < 1e-3
