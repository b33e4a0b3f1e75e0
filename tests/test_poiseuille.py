"""Rigid limit with the traction-free outlet: the beam held flat.  (The default parallel
outlet is checked in tests/test_outlet.py: Poiseuille flow solves it exactly.)

Exact Poiseuille flow u = (6y(1-y), 0), p = 12 (L + Ld - x)/Re lies in the Taylor-Hood
space, so the discrete equations must hold for it to round-off.  One caveat, from the
"traction-free" outlet condition of docs/MODEL.md: the symmetric-stress natural condition asks
for zero shear stress, and Poiseuille flow has shear stress 6 (1 - 2y)/Re there.  So the
exact statement is: the discrete residual at the Poiseuille state vanishes to round-off in
every row except the outlet rows, where it equals (exactly) the discrete Poiseuille shear
traction.  With the traction-free outlet the solution departs from Poiseuille only in an
outlet layer that shrinks under refinement; upstream of it the flow is Poiseuille to
round-off.
"""
import numpy as np
import pytest

from channel.parameters import ModelParameters
from solvers.newton import newton
from bifurc.parallel_outflow import outlet_shear_load

RE = 200.0


def fluid_rows(model):
    return np.concatenate([model.row_blocks[k] for k in ("momentum", "no-slip", "continuity")])


def test_poiseuille_satisfies_the_discrete_equations(coarse):
    model = coarse.model
    par = ModelParameters(re=RE, outlet="traction-free")
    U = model.poiseuille_state(RE)
    R = model.residual(U, None, par)
    rows = fluid_rows(model)
    load = outlet_shear_load(coarse, RE)
    assert np.max(np.abs(load)) > 1e-4                    # the outlet shear is not small
    assert np.max(np.abs(R - load)[rows]) < 1e-13


def test_poiseuille_energy_budget(coarse):
    """P = D = 12 (Lu + L + Ld)/Re and F = 0 at the exact Poiseuille state, to round-off,
    in both the published and the consistent forms."""
    par = ModelParameters(re=RE, outlet="traction-free")
    e = coarse.energy(coarse.model.poiseuille_state(RE), par)
    exact = 12 * (5 + 5 + 30) / RE
    for key in ("P", "D", "P_reaction"):
        assert abs(e[key] - exact) < 1e-12, (key, e[key])
    assert abs(e["F"]) < 1e-13 and abs(e["F_volume"]) < 1e-13


def rigid_solution(ch, re):
    """Steady flow with the beam held flat: the fluid rows with beam dofs fixed at zero."""
    model = ch.model
    par = ModelParameters(re=re, outlet="traction-free")
    cols = np.arange(model.n_vel + model.nP)

    def full(x):
        U = np.zeros(model.n)
        U[cols] = x
        return U

    res = newton(lambda x: model.residual(full(x), None, par)[cols],
                 lambda x: model.jacobian(full(x), None, par)[cols][:, cols],
                 model.poiseuille_state(re)[cols], tol=1e-12)
    return full(res.x), par


@pytest.mark.parametrize("level", ["coarse", "medium"])
def test_rigid_channel_is_poiseuille_upstream_of_the_outlet_layer(channel, level):
    ch = channel(level)
    model = ch.model
    U, par = rigid_solution(ch, RE)
    u, p, _ = model.split(U)
    x, y = model.V.doflocs
    dev = np.abs(u[0] - 6 * y * (1 - y) * (y < 1 - 1e-12))
    dev[model.interface_nodes] = 0.0
    upstream = x < 10.0
    print(level, "max |u - u_P| for x < 10:", dev[upstream].max(), "overall:", dev.max())
    assert dev[upstream].max() < {"coarse": 1e-7, "medium": 1e-12}[level]
    assert np.abs(u[1][upstream]).max() < {"coarse": 1e-7, "medium": 1e-12}[level]
    # the consistent energy budget closes to solver tolerance, the published one nearly
    e = ch.energy(U, par)
    assert abs(e["imbalance_consistent"]) < 1e-10
    assert abs(e["P"] - 480 / RE) < 5e-3


def test_outlet_layer_shrinks_under_refinement(channel):
    devs = []
    for level in ("coarse", "medium"):
        ch = channel(level)
        U, _ = rigid_solution(ch, RE)
        u, _, _ = ch.model.split(U)
        x, y = ch.model.V.doflocs
        sel = (x > 15) & (x < 25)
        devs.append(np.abs(u[0] - 6 * y * (1 - y))[sel].max())
    assert devs[1] < 0.1 * devs[0], devs
