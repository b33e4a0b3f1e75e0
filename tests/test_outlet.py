"""The outlet option (docs/MODEL.md): "parallel" (default, (-p I + (1/Re) grad u) n = 0) and
"traction-free" (sigma n = 0).

Exact facts checked here:
- Poiseuille flow with zero outlet pressure satisfies the parallel outlet, so in the rigid
  channel it is the discrete solution: every fluid row vanishes to round-off, and
  P = D = 12 (Lu + L + Ld)/Re; with the traction-free outlet the outlet rows do not vanish.
- Rigid limit at Re = 100: the beam still bends under the transmural load of Poiseuille flow
  (c_kappa = h^2/12 c_lambda, deflection ~ 1/c_lambda), so P - 4.8 falls like 1/c_lambda
  with the parallel outlet and its extrapolated limit is 4.8 = 12 (Lu + L + Ld)/Re; with the
  traction-free outlet the singular outlet corners keep P about 9e-4 below 4.8 instead.
- The consistent energy budget P_r + F_vol + W_outlet = D closes to solver tolerance with
  both outlets.
"""
import numpy as np
import pytest

from bifurc.params import ParameterError, make_parameters

RIGID_P = 12 * (5 + 5 + 30) / 100.0          # 4.8


def test_poiseuille_solves_the_parallel_outlet_exactly(coarse):
    m = coarse.model
    U = m.poiseuille_state(100.0)
    for outlet, expect_zero in (("parallel", True), ("traction-free", False)):
        R = m.residual(U, None, make_parameters(re=100.0, c_lambda=1e10, outlet=outlet))
        fluid = np.concatenate([m.row_blocks[k] for k in ("momentum", "no-slip", "continuity")])
        worst = float(np.max(np.abs(R[fluid])))
        if expect_zero:
            assert worst < 1e-13, worst
        else:
            assert worst > 1e-3, worst          # the Poiseuille shear stress at the outlet
    e = coarse.energy(U, make_parameters(re=100.0, outlet="parallel"))
    assert e["P"] == pytest.approx(RIGID_P, abs=1e-13)
    assert e["P_reaction"] == pytest.approx(RIGID_P, abs=1e-12)
    assert abs(e["W_outlet"]) < 1e-14


def test_rigid_limit(coarse):
    dev = {}
    for outlet in ("parallel", "traction-free"):
        for c in (1e8, 1e9, 1e10, 1e12):
            st = coarse.with_parameters(make_parameters(re=100.0, c_lambda=c, outlet=outlet)).steady()
            dev[outlet, c] = st.energy["P"] - RIGID_P
            assert abs(st.energy["imbalance_consistent"]) < 1e-9
    scaled = [c * dev["parallel", c] for c in (1e8, 1e9, 1e10, 1e12)]
    print("c_lambda (P - 4.8), parallel outlet:", scaled)
    assert max(scaled) / min(scaled) < 1.2          # same sign, within 20 %
    c1, c2 = 1e10, 1e12
    limit = (c2 * dev["parallel", c2] - c1 * dev["parallel", c1]) / (c2 - c1) + RIGID_P
    print("extrapolated P:", limit, "traction-free deviations:",
          [dev["traction-free", c] for c in (1e10, 1e12)])
    assert limit == pytest.approx(RIGID_P, abs=1e-9)
    for c in (1e10, 1e12):
        assert -1.0e-3 < dev["traction-free", c] < -8.0e-4


@pytest.mark.parametrize("outlet", ["parallel", "traction-free"])
def test_consistent_budget_closes_with_the_outlet_work(steady_state, outlet):
    st = steady_state("coarse", 200.0, outlet=outlet)
    e = st.energy
    assert abs(e["imbalance_consistent"]) < 1e-9
    if outlet == "parallel":
        # nearly parallel outflow: the outlet traction does almost no work, but some
        assert 0 < abs(e["W_outlet"]) < 1e-4 * e["D"]
    else:
        assert e["W_outlet"] == 0.0


def test_bad_outlet_is_named():
    with pytest.raises(ParameterError, match="outlet must be one of parallel, traction-free"):
        make_parameters(outlet="open")
