"""Moving states between meshes (channel/transfer.py): exact for the finite element
functions it interpolates, and a start from which Newton finishes in a few iterations."""
import numpy as np
import pytest

from bifurc import Channel
from bifurc.params import make_parameters
from channel.steady import solve_steady
from channel.transfer import beam_evaluation, transfer_state


@pytest.fixture(scope="module")
def meshes():
    return Channel("coarse"), Channel("coarse", scale=1.5)


def test_transfer_to_the_same_mesh_is_the_identity(meshes):
    a, _ = meshes
    U = np.random.default_rng(1).standard_normal(a.model.n)
    assert np.max(np.abs(transfer_state(a.model, a.model, U) - U)) < 1e-10     # round-off of the probes


def test_fields_of_the_target_space_move_exactly(meshes):
    """Poiseuille velocity (quadratic) and its pressure (linear in x) lie in both meshes'
    spaces, so their transfer has no interpolation error; a smooth clamped wall shape moves
    with the Hermite interpolation error of the source mesh, O(h^4)."""
    a, b = meshes
    U = a.model.poiseuille_state(150.0)
    nodes = a.model.beam.nodes
    q = np.zeros(a.model.nb)
    f = lambda s: 1e-3 * s ** 2 * (5 - s) ** 2                    # clamped at both ends
    df = lambda s: 1e-3 * (2 * s * (5 - s) ** 2 - 2 * s ** 2 * (5 - s))
    q[0::4], q[1::4], q[2::4], q[3::4] = 0.5 * f(nodes), 0.5 * df(nodes), f(nodes), df(nodes)
    q[[0, 2, 3, -4, -2, -1]] = 0.0
    U[a.model.b_slice] = q[a.model.beam_free]
    V = transfer_state(a.model, b.model, U)
    expected = b.model.poiseuille_state(150.0)
    u, p, qb = b.model.split(V)
    ue, pe, _ = b.model.split(expected)
    assert np.max(np.abs(u - ue)) < 1e-12 and np.max(np.abs(p - pe)) < 1e-12
    nb = b.model.beam.nodes
    h, f4 = np.diff(nodes).max(), 24e-3        # the source's largest element; max |f''''|
    value_bound, slope_bound = f4 * h ** 4 / 384, f4 * h ** 3 / 24     # Hermite cubic error bounds
    assert np.max(np.abs(qb[2::4] - f(nb))) <= value_bound
    assert np.max(np.abs(qb[3::4] - df(nb))) <= slope_bound
    assert np.max(np.abs(qb[0::4] - 0.5 * f(nb))) <= value_bound
    assert abs(beam_evaluation(nodes, q, [2.5])[0, 2] - f(2.5)) <= value_bound


def test_a_perturbation_moves_without_the_inlet_profile(meshes):
    a, b = meshes
    U = np.zeros(a.model.n)
    V = transfer_state(a.model, b.model, U, linear=True)
    assert np.max(np.abs(V)) == 0.0
    assert np.max(np.abs(transfer_state(a.model, b.model, U))) > 0.1     # the inlet profile, seen by the first column


def test_newton_finishes_a_moved_steady_state(meshes):
    """The coarse state at Re 150 (c_lambda 1600), moved to coarse*1.5: Newton converges in a
    few iterations (a far start would need the path from low Re), to a state whose wall
    differs from the coarse one by the statics' discretisation error only."""
    a, b = meshes
    par = make_parameters(re=150.0, c_lambda=1600.0)
    Ua = a.with_parameters(par).steady().U
    res = solve_steady(b.model, par, transfer_state(a.model, b.model, Ua))
    assert res.iterations <= 4 and res.residual < 1e-9
    oa, ob = a.observables(Ua), b.observables(res.x)
    assert abs(oa["y_max"] - ob["y_max"]) < 1e-4 and abs(oa["p_mid"] - ob["p_mid"]) < 1e-3


def test_other_geometries_are_refused(meshes):
    a, _ = meshes
    longer = Channel("coarse", Ld=40.0)
    with pytest.raises(ValueError, match="same channel geometry"):
        transfer_state(a.model, longer.model, np.zeros(a.model.n))


def test_a_longer_downstream_section_keeps_the_column_density():
    ch = Channel("coarse", Ld=60.0)
    a, b, c, rows = ch.cmesh.counts
    assert (a, b, rows) == (8, 30, 16) and c == 108 and ch.level == "coarse(Ld=60)"
    assert ch.params_info(make_parameters(re=100.0))["Ld"] == 60.0
    with pytest.raises(ValueError, match="Ld must be in"):
        Channel("coarse", Ld=0.0)


def test_the_rigid_channel_pressure_drop_follows_ld():
    """Poiseuille flow with the parallel outlet is the discrete solution: P = 12 (Lu + L + Ld)/Re."""
    ch = Channel("coarse", beam="rigid", Ld=40.0)
    par = make_parameters(re=100.0)
    st = ch.with_parameters(par).steady()
    assert abs(st.observables["p_upstream"] - 12 * (5 + 5 + 40) / 100) < 1e-9


def test_large_meshes_take_the_path_on_coarse(monkeypatch, meshes):
    """bifurc.reach.steady_at on a mesh above COARSE_PATH_DOFS runs the path on coarse and
    moves the state: the same steady state as the path on the mesh itself (here coarse*1.5,
    with the threshold lowered for the test)."""
    import bifurc.reach as reach
    _, ch = meshes
    par = make_parameters(re=180.0, c_lambda=1600.0)
    direct, label, info = reach.steady_at(ch, par)
    monkeypatch.setattr(reach, "COARSE_PATH_DOFS", 20_000)
    moved, label2, info2 = reach.steady_at(ch, par)
    assert "path_mesh" not in info and info2["path_mesh"] == "coarse" and label2 == label == "upper"
    assert np.max(np.abs(moved - direct)) < 1e-7
    # no limit point on the path: the state at Re 180 is the only one on it, so the walls
    # need not agree to the statics' error (a finer mesh's may differ by more)
    monkeypatch.setattr(reach, "WALL_AGREEMENT", 1e-12)
    _, _, info3 = reach.steady_at(ch, par)
    assert info3["path_mesh"] == "coarse"


@pytest.mark.slow
def test_the_path_on_coarse_past_and_next_to_limit_points(monkeypatch):
    """The same past both limit points (c_lambda 1600, Re 205, lower branch), and, just past
    the lower limit point it passed (201.8533), the path taken on the mesh itself."""
    import bifurc.reach as reach
    ch = Channel("coarse", scale=1.5)
    par = make_parameters(re=205.0, c_lambda=1600.0)
    direct, label, info = reach.steady_at(ch, par, "lower")
    assert "path_mesh" not in info
    monkeypatch.setattr(reach, "COARSE_PATH_DOFS", 20_000)
    moved, label2, info2 = reach.steady_at(ch, par, "lower")
    assert info2["path_mesh"] == "coarse" and label2 == label == "lower"
    assert np.max(np.abs(moved - direct)) < 1e-7
    # just past a limit point it passed (the lower fold, 201.8533) the path is the mesh's own
    _, label3, info3 = reach.steady_at(ch, par.replace(re=201.9), "lower")
    assert label3 == "lower" and "path_mesh" not in info3
    # beyond both limit points the wall check does not apply (one state on the path there)
    monkeypatch.setattr(reach, "WALL_AGREEMENT", 1e-12)
    _, _, info4 = reach.steady_at(ch, par, "lower")
    assert info4["path_mesh"] == "coarse"
