"""Manufactured solutions through the production code path (channel/manufactured.py): the
model's residual with spine map, ALE terms and reaction load, forced by S(t) computed from
docs/MODEL.md's equations, stepped by solvers/timestep.py (BDF2, with its at_time hook).

Channel Lu = L = Ld = 1 on uniform refinements of the production mesh topology (spacing
1/n); parameters Re 20, c_lambda 20, c_kappa 0.2, T 0.5, p_e 1 (moderate, so that every term
matters). Expected: Taylor-Hood velocity L2 order 3, H1 2, pressure L2 2; the Hermite beam's
nodal displacement 4 (measured ~3.8 from n = 16 on; its L2 displacement ~3, a property of
the beam discretisation: test_beam_alone_nodal_orders); BDF2 order 2.  The parallel
outlet's velocity L2 order downstream is ~2 (test_velocity_l2_order_downstream, xfail). The four-mesh studies,
both laws and both outlets are in benchmarks/manufactured_orders.py (and the slow tests).
"""
import numpy as np
import pytest

from channel import manufactured as mf
from channel.model import FluidBeamModel
from channel.parameters import ModelParameters
from solvers.newton import newton
from solvers.timestep import integrate

PAR = dict(re=20.0, c_lambda=20.0, c_kappa=0.2, T=0.5, p_e=1.0)
STEADY = mf.ExactSolution(steady=True)
UNSTEADY = mf.ExactSolution()


def parameters(law="new", outlet="parallel"):
    return ModelParameters(**PAR, law=law, outlet=outlet)


def solve_steady(model, par, sol, t=0.0):
    """Newton on R(U, 0) = S(t) from the sampled exact state."""
    S = mf.Forcing(model, par, sol)(t)
    res = newton(lambda x: model.residual(x, None, par) - S, lambda x: model.jacobian(x, None, par),
                 mf.exact_state(model, sol, t), tol=1e-11, blocks=model.row_blocks)
    return res.x


def steady_errors(n, law, outlet, x_range=None):
    model = FluidBeamModel(mf.uniform_channel_mesh(n))
    U = solve_steady(model, parameters(law, outlet), STEADY)
    return mf.errors(model, STEADY, U, 0.0, x_range)


# ------------------------------------------------------------------ the exact solution itself
def test_exact_solution_satisfies_the_boundary_conditions_and_continuity():
    t = 0.37
    l = np.linspace(0.0, 1.0, 21)
    u, _, _, _ = mf.fluid_fields(UNSTEADY, l, np.ones_like(l), t)
    V = mf.beam_displacement(UNSTEADY, l, t, 0, 1)
    assert np.abs(V).max() > 0.1 and np.abs(u - V).max() < 1e-13          # u = dx_b/dt on the beam
    xi = np.linspace(-1.0, 2.0, 31)
    assert np.abs(mf.fluid_fields(UNSTEADY, xi, 0 * xi, t)[0]).max() == 0   # lower wall
    rigid = np.array([-1.0, -0.3, 1.0, 1.4, 2.0])
    assert np.abs(mf.fluid_fields(UNSTEADY, rigid, np.ones(5), t)[0]).max() < 1e-14
    y = np.linspace(0.0, 1.0, 11)
    u_in = mf.fluid_fields(UNSTEADY, -np.ones(11), y, t)[0]
    assert np.abs(u_in[0] - 6 * y * (1 - y)).max() < 1e-14 and np.abs(u_in[1]).max() == 0
    rng = np.random.default_rng(1)
    xi, eta = rng.uniform(0.01, 0.99, 40), rng.uniform(0.0, 1.0, 40)
    _, G, _, _ = mf.fluid_fields(UNSTEADY, xi, eta, t)
    assert np.abs(G[0, 0] + G[1, 1]).max() < 1e-12 and np.abs(G).max() > 1


def test_exact_gradient_and_time_derivative_by_finite_differences():
    """The symbolic chain rule through the spine map, against central differences in
    physical coordinates (inverting the map numerically)."""
    sol, t, e = UNSTEADY, 0.37, 1e-5
    x, y = np.array([0.3, 0.55, 0.8, 1.5, 1.95]), np.array([0.2, 0.6, 0.95, 0.3, 0.7])

    def u_at(x, y, t):
        xi, eta = mf.spine_coordinates(sol, x, y, t, x)
        return mf.fluid_fields(sol, xi, eta, t)

    u, G, transport, _ = u_at(x, y, t)
    Gx = (u_at(x + e, y, t)[0] - u_at(x - e, y, t)[0]) / (2 * e)
    Gy = (u_at(x, y + e, t)[0] - u_at(x, y - e, t)[0]) / (2 * e)
    ut = (u_at(x, y, t + e)[0] - u_at(x, y, t - e)[0]) / (2 * e)
    assert np.abs(Gx - G[:, 0]).max() < 1e-7 and np.abs(Gy - G[:, 1]).max() < 1e-7
    convective = np.einsum("ijk,jk->ik", G, u)
    assert np.abs(transport - convective - ut).max() < 1e-7


def test_momentum_row_map_is_the_models():
    model = FluidBeamModel(mf.uniform_channel_mesh(4))
    P = mf.momentum_row_map(model)
    for st in model.sets.values():
        assert abs(P @ st["Eu"] - st["Tu"]).max() < 1e-14


# ------------------------------------------------------------------ hook of the integrator
def test_at_time_hook_is_called_with_each_step_time():
    """y' = cos t through a forcing set by at_time: BDF2 (order 2) and the hook's times."""
    class Forced:
        def __init__(self):
            self.times = []

        def at_time(self, t):
            self.times.append(t)
            self.f = np.cos(t)

        def residual(self, U, Udot, p=None):
            return Udot - self.f

        def jacobian(self, U, Udot, p=None):
            import scipy.sparse as sp
            return sp.csr_matrix((1, 1))

        def mass(self, U, p=None):
            import scipy.sparse as sp
            return sp.identity(1, format="csr")

    errors = []
    for n in (20, 40, 80):
        dae = Forced()
        r = integrate(dae, np.zeros(1), 0.0, t_end=1.0, dt=1.0 / n)
        errors.append(abs(r.U[0] - np.sin(1.0)))
        assert dae.times[-1] == 1.0 and np.all(np.diff(dae.times) > 0)
    p = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all((1.9 < p) & (p < 2.1)), p


# ------------------------------------------------------------------ spatial orders, steady
def test_steady_spatial_orders_default_variant():
    """Three meshes (n = 8, 16, 32), new law, traction-free outlet."""
    ns = (8, 16, 32)
    E = [steady_errors(n, "new", "traction-free") for n in ns]
    o = {k: mf.orders([e[k] for e in E], [1 / n for n in ns]) for k in E[0]}
    print({k: np.round(v, 2) for k, v in o.items()}, E[-1])
    assert o["u_L2"][-1] > 2.8 and o["u_H1"][-1] > 1.9 and o["p_L2"][-1] > 1.9
    assert o["beam"][-1] > 3.3 and o["beam_L2"][-1] > 2.8     # L2: see the beam-alone test


@pytest.mark.parametrize("outlet", [
    pytest.param("parallel", marks=pytest.mark.xfail(strict=True, reason=(
        "measured: with the parallel outlet the velocity L2 error in section C converges at "
        "order ~1.9 (5.7e-5, 1.6e-5, 4.2e-6 for n = 16, 32, 64), the traction-free one at 3.0 "
        "(3.0e-5, 3.7e-6, 4.6e-7); H1 and pressure are order 2 with both"))),
    "traction-free"])
def test_velocity_l2_order_downstream(outlet):
    """Section C (1 < x < 2), where the outflow is not parallel: Taylor-Hood's L2 order 3."""
    ns = (16, 32)
    E = [steady_errors(n, "new", outlet, x_range=(1.0, 2.0)) for n in ns]
    o = {k: mf.orders([e[k] for e in E], [1 / n for n in ns])[0] for k in ("u_L2", "u_H1", "p_L2")}
    print(outlet, o, [e["u_L2"] for e in E])
    assert o["u_H1"] > 1.9 and o["p_L2"] > 1.9
    assert o["u_L2"] > 2.8


@pytest.mark.slow
@pytest.mark.parametrize("outlet", ["parallel", "traction-free"])
@pytest.mark.parametrize("law", ["new", "old"])
def test_steady_spatial_orders_four_meshes(law, outlet):
    """n = 8, 16, 32, 64.  The whole-domain velocity L2 order with the parallel outlet falls
    to ~2.5 (section C, test_velocity_l2_order_downstream): only H1, pressure and beam are
    checked for it here."""
    ns = (8, 16, 32, 64)
    E = [steady_errors(n, law, outlet) for n in ns]
    o = {k: mf.orders([e[k] for e in E], [1 / n for n in ns]) for k in E[0]}
    print(law, outlet, {k: np.round(v, 2) for k, v in o.items()})
    if outlet == "traction-free":
        assert np.all(o["u_L2"][1:] > 2.8)
    assert np.all(o["u_H1"][1:] > 1.9) and np.all(o["p_L2"][1:] > 1.9)
    assert o["beam"][-1] > 3.3 and o["beam_L2"][-1] > 2.8


def test_beam_alone_nodal_orders():
    """channel/beam.py without the fluid discretisation (exact fluid traction as the load):
    nodal displacements converge at order ~4 at large amplitude, and in the linear regime
    (tiny amplitude) slopes too.  At large amplitude the axial slope dofs converge only at
    order ~2 (measured 4.1e-4 at n = 64, proportional to c_kappa and to the amplitude
    squared): the bending energy depends on the axial second derivative through theta'
    once the beam is inclined, so the coupled Galerkin error in the stretch is that of the
    curvature, O(h^2); hence the beam's L2 displacement order ~3 in the coupled study, which
    this test reproduces without any fluid (same numbers to 3 digits)."""
    par = parameters()
    ns = (16, 32, 64)
    for sol, slopes in ((mf.ExactSolution(steady=True, a=1e-6, b=0.0), True), (STEADY, False)):
        d = [np.abs(np.subtract(*mf.beam_alone(n, par, sol))) for n in ns]
        values = [max(e[0::4].max(), e[2::4].max()) for e in d]
        o = mf.orders(values, [1 / n for n in ns])
        print(sol.a, values, o, [max(e[1::4].max(), e[3::4].max()) for e in d])
        assert np.all(o > 3.6), o
        if slopes:
            o = mf.orders([max(e[1::4].max(), e[3::4].max()) for e in d], [1 / n for n in ns])
            assert np.all(o > 3.6), o


# ------------------------------------------------------------------ time order, unsteady
def bdf2_runs(n, law, outlet, T, dts, **kw):
    """BDF2 runs from the discrete steady state at t = 0 (g is flat there to third order, so
    it is a consistent start) to T; returns (model, {dt: final U})."""
    model = FluidBeamModel(mf.uniform_channel_mesh(n))
    par = parameters(law, outlet)
    dae = mf.ForcedDAE(model, par, UNSTEADY)
    U0 = solve_steady(model, par, UNSTEADY, 0.0)
    out = {dt: integrate(dae, U0, 0.0, t_end=T, dt=dt, newton_rtol=1e-11, newton_atol=1e-13, **kw).U
           for dt in dts}
    return model, out


def field_differences(model, U, V):
    """Max-norm differences of velocity, pressure and beam displacement."""
    (u, p, q), (u2, p2, q2) = model.split(U), model.split(V)
    return np.array([np.abs(u - u2).max(), np.abs(p - p2).max(),
                     max(np.abs(q[0::4] - q2[0::4]).max(), np.abs(q[2::4] - q2[2::4]).max())])


def successive_orders(model, runs):
    """Orders from differences of successive runs (dt halved each time): no reference bias."""
    dts = sorted(runs, reverse=True)
    d = np.array([field_differences(model, runs[a], runs[b]) for a, b in zip(dts[:-1], dts[1:])])
    return np.log2(d[:-1] / d[1:]), d


@pytest.mark.parametrize("law", ["new", pytest.param("old", marks=pytest.mark.slow)])
def test_bdf2_time_order_default_variant(law):
    """Coarse mesh (n = 4), T = 0.25, dt = 0.0125, 0.00625, 0.003125: the successive
    differences of velocity, pressure and beam fall by 4 per halving."""
    model, runs = bdf2_runs(4, law, "parallel", 0.25, [0.0125, 0.00625, 0.003125])
    p, d = successive_orders(model, runs)
    print(law, d, p)
    assert np.all((1.8 < p[-1]) & (p[-1] < 2.2)), p


@pytest.mark.slow
@pytest.mark.parametrize("law", ["new", "old"])
def test_bdf2_time_order_five_steps(law):
    """n = 8, T = 0.5, dt = 0.05 / 2^k, k = 0..4: successive differences of velocity,
    pressure and beam give orders rising to 2 (measured 1.92-2.06 at the last pair)."""
    model, runs = bdf2_runs(8, law, "parallel", 0.5, [0.05, 0.025, 0.0125, 0.00625, 0.003125])
    p, d = successive_orders(model, runs)
    print(law, d, p)
    assert np.all((1.85 < p[-1]) & (p[-1] < 2.15)), p
    assert np.all(np.diff(p, axis=0) > -0.05), p          # approaching 2 monotonically
