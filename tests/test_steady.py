"""Steady states of the coupled problem at c_lambda = 1600: convergence on every level,
convergence of the observables under refinement, the energy budget, and the two laws."""
import numpy as np
import pytest

from bifurc.params import make_parameters

RES = (50.0, 150.0, 200.0)


@pytest.mark.parametrize("re", RES)
def test_steady_converges_on_coarse(steady_state, re):
    st = steady_state("coarse", re)
    assert st.newton["residual"] < 1e-9
    # the consistent budget closes to solver tolerance, the published one approximately
    assert abs(st.energy["imbalance_consistent"]) < 1e-9
    assert abs(st.energy["imbalance"]) < 1e-2
    # inflated wall (the transmural pressure is positive below Re ~ 200)
    assert st.observables["y_max"] > 1.0
    assert abs(st.observables["y_min"] - 1.0) < 1e-12


def test_wall_inflation_decreases_with_re(steady_state):
    ymax = [steady_state("coarse", re).observables["y_max"] for re in RES]
    assert ymax[0] > ymax[1] > ymax[2]


def test_published_energy_imbalance_shrinks_under_refinement(steady_state):
    """The published (boundary) forms carry the discretisation error of the pressure near the
    singular outlet corners, so they converge slowly (measured at Re = 150: coarse 5.6e-4,
    medium 4.9e-4; the slow test adds fine), unlike the consistent forms (round-off)."""
    imb = [abs(steady_state(level, 150.0).energy["imbalance"]) for level in ("coarse", "medium")]
    print("published-form imbalance (P + F - D)/D at Re = 150:", imb)
    assert imb[1] < imb[0]


def test_laws_nearly_agree_at_small_deflection_and_differ_more_at_large(steady_state):
    """The laws differ only in the bending moment (by the factor 1/lambda).  Small
    deflection: Re = 200 with a stiff wall (c_lambda = 1e6, y_max - 1 ~ 0.002); large:
    Re = 50, c_lambda = 1600 (y_max - 1 ~ 0.48).  Measured on coarse: relative y_max
    differences 1.1e-6 and 2.6e-5, p_mid differences 1.7e-9 and 1.7e-5."""
    diff = {}
    for case, (re, c) in {"small": (200.0, 1e6), "large": (50.0, 1600.0)}.items():
        new = steady_state("coarse", re, c_lambda=c, law="new").observables
        old = steady_state("coarse", re, c_lambda=c, law="old").observables
        diff[case] = (abs(new["y_max"] - old["y_max"]) / (new["y_max"] - 1), abs(new["p_mid"] - old["p_mid"]))
    print("relative y_max and absolute p_mid differences between the laws:", diff)
    assert diff["small"][0] < 3e-6 and diff["small"][1] < 1e-8
    assert diff["large"][0] > 5 * diff["small"][0]
    assert diff["large"][1] > 1e3 * diff["small"][1]


@pytest.mark.slow
def test_observables_converge_on_all_levels(steady_state):
    """y_min, y_max and p_mid at Re in {50, 150, 200} on coarse, medium and fine: the
    differences between successive levels must shrink (reported with the observed order,
    computed with the beam element size h = L / n_beam as the mesh size)."""
    from channel.mesh import LEVELS
    levels = ("coarse", "medium", "fine")
    hs = np.array([5.0 / LEVELS[lv][1] for lv in levels])
    imb = [abs(steady_state(lv, 150.0).energy["imbalance"]) for lv in levels]
    print("published-form imbalance at Re = 150:", imb)
    assert imb[2] < imb[1] < imb[0]
    for re in RES:
        vals = {k: [steady_state(lv, re).observables[k] for lv in levels] for k in ("y_max", "p_mid")}
        for k, v in vals.items():
            d1, d2 = abs(v[1] - v[0]), abs(v[2] - v[1])
            order = observed_order(hs, v)
            print(f"Re = {re:5.0f} {k}: {v}  differences {d1:.2e} {d2:.2e}  order {order:.2f}")
            assert d2 < d1


def observed_order(h, v):
    """Order p with v_i = v* + C h_i^p through three values at non-uniform ratios."""
    from scipy.optimize import brentq
    r = (v[0] - v[1]) / (v[1] - v[2])
    f = lambda p: (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - r
    try:
        return brentq(f, 0.05, 12.0)
    except ValueError:
        return float("nan")


def test_newton_failure_reports_history(coarse):
    from solvers.newton import NewtonError
    from channel.steady import solve_steady
    model = coarse.model
    par = make_parameters(re=200.0)
    with pytest.raises(NewtonError) as err:
        solve_steady(model, par, model.zero_state(), max_iterations=2)
    text = str(err.value)
    for block in ("momentum", "no-slip", "continuity", "beam"):
        assert block in text
    assert len(err.value.result.history) == 3


def test_newton_reaches_the_upper_state_near_the_fold_from_far_below(coarse):
    """Newton from the upper state at Re 192.21 straight to Re 202.2, 0.12 below
    the upper fold: converged on the upper branch, as the continuation path finds it. The
    pyoomph cross-check (crosscheck/inflated.py) does this jump; bifurc's old line search
    (a decrease of the unscaled |R|_2) refused the full step and failed in 25 iterations."""
    from channel.steady import solve_steady
    par = make_parameters(re=202.2, c_lambda=1600.0)
    reference = coarse.with_parameters(par).steady(branch="upper").U              # by the path from low Re
    guess = coarse.with_parameters(par.replace(re=192.21)).steady(branch="upper").U
    result = solve_steady(coarse.model, par, guess)
    assert result.converged and result.iterations <= 12
    assert np.max(np.abs(result.x - reference)) < 1e-7
    assert coarse.observables(result.x)["y_max"] == pytest.approx(
        coarse.observables(reference)["y_max"], abs=1e-9)


@pytest.mark.slow
def test_soft_wall_reached_past_its_limit_points(coarse):
    """c_lambda = 10 (issue: steady states for c_lambda in [10, 1e12]).  At the usual start,
    Re = 50, the soft wall inflates (y_max 3.6 at c_lambda 15) until the parameter path
    stalls near c_lambda 14.9; the second route takes the path at channel.steady.FLAT_RE,
    where the wall is nearly flat, and the trace in Re from there passes every limit point
    (six on coarse, measured: 210.748, 204.244, 207.078, 207.033, 207.657, 207.384) to
    Re = 300.  Checks: converged, a collapsed but open wall (0 < y_min < 0.6) and the
    consistent energy budget closing."""
    from channel.steady import FLAT_RE
    st = coarse.with_parameters(make_parameters(re=300.0, c_lambda=10.0)).steady()
    assert st.newton["start_re"] == FLAT_RE and st.newton["residual"] < 1e-11
    assert len(st.newton["folds_passed"]) >= 2 and len(st.newton["folds_passed"]) % 2 == 0
    assert st.branch == "lower" and 0.0 < st.observables["y_min"] < 0.6
    assert abs(st.energy["imbalance_consistent"]) < 1e-9
