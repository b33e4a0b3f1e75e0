"""Hard cases that must stay numerically stable (issue 13, part 2), the fast ones; the long
ones are in tests/test_hard_cases_slow.py.  Each asserts convergence and a physical or
independent check.  Coarse mesh, new law, parallel outlet unless said otherwise.

What the other files already cover is not repeated here: the rigid limit P -> 480/Re for
c_lambda 1e8 ... 1e12 (test_outlet.py), c_lambda = 10 at Re 300 past six limit points
(test_steady.py, slow), the killed branch trace (test_branch.py) and the killed fold curve
(test_curves_fold.py, test_curve_commands.py).

- near the cusp: the two folds 1e-3 apart in Re, found as two by trace_branch;
- a step sequence that would jump branches: ds = ds_max = 10 across the fold pair of
  c_lambda = 1600 (the corrector fails, the step is halved, the trace turns at both folds);
- external pressure 0 ... 4 (c_lambda = 5000, Re = 200, above the cusp: no fold in p_e) and a
  stiff wall c_lambda = 1e10 at p_e 0, 2, 4 (linear response, zero at the Poiseuille pressure);
- a killed `bifurc cycle` run resumed and compared entry by entry with an uninterrupted one.
"""
import numpy as np
import pytest

from bifurc.branches import branch_labels, continuation_parameters, trace_branch
from bifurc.cycles import ChannelDAE, SaturationTest, run_cycle
from bifurc.params import make_parameters
from bifurc.problem import ChannelProblem
from continuation import continuation
from test_branch import COARSE_FOLDS

# ---- near the cusp

CUSP = (3222.574045, 201.525507)     # (c_lambda, Re) of the coarse cusp (bifurc foldcurve)
C_NEAR_CUSP = 3183.0                 # 1.2 % below the cusp: fold separation ~1e-3 (measured)
# the two folds at C_NEAR_CUSP as the ends of the fold curves continued from the folds of
# c_lambda = 3100 up to 3183 (bifurc.curves.fold_curve_of_channel: the minimally augmented
# two-parameter system, independent of a trace at 3183; recomputed and compared with the
# trace in test_hard_cases_slow.py::test_cusp_folds_against_the_fold_curve_and_the_normal_form)
FOLDS_NEAR_CUSP = [201.53354935022944, 201.53455895560887]


def test_folds_1e3_apart_near_the_cusp_are_found_as_two(coarse):
    """trace_branch at c_lambda = 3183 over Re 201.3 -> 201.8 with ds = 0.05.  (With its
    default ds = 0.5 the trace steps over the whole S-bend in one step and reports no fold,
    measured at c_lambda 3100 and 3160 where the folds are 5.6e-3 and 2.0e-3 apart: a step
    that passes both folds sees the same sign of the tangent's Re component at both ends.)"""
    b = trace_branch(coarse, make_parameters(re=201.3, c_lambda=C_NEAR_CUSP), 201.3, 201.8, ds=0.05)
    folds = sorted(sp.param for sp in b.folds)
    print("folds near the cusp:", [repr(f) for f in folds], "separation", np.diff(folds))
    assert len(folds) == 2 and all(sp.data["converged"] for sp in b.folds)
    assert 0.5e-3 < folds[1] - folds[0] < 1.5e-3
    tp = np.asarray(b.tangent_params)
    assert int(np.sum(np.diff(np.sign(tp)) != 0)) == 2
    # the located folds are the ends of the fold curves at this c_lambda
    assert folds == pytest.approx(FOLDS_NEAR_CUSP, abs=1e-6)
    # and J is singular there (null vector)
    for sp in b.folds:
        J = coarse.model.jacobian(sp.state, None, make_parameters(re=sp.param, c_lambda=C_NEAR_CUSP))
        v = sp.data["null_vector"]
        assert np.linalg.norm(J @ v) < 1e-7 * abs(J).sum(axis=1).max() * np.linalg.norm(v)


# ---- steps across the fold pair of c_lambda = 1600

@pytest.fixture(scope="module")
def start_201_7(coarse):
    return coarse.with_parameters(make_parameters(re=201.7, c_lambda=1600.0)).steady()


def test_long_steps_across_the_fold_pair_keep_to_the_branch(coarse, start_201_7):
    """ds = ds_max = 10 (in the arclength norm; the whole S from 201.7 to 202.5 is about 5
    long): the path must still go round both limit points (the parameter component of the
    tangent changes sign twice), visit the intermediate branch between them, and locate the
    pinned folds of test_branch.py."""
    st = start_201_7
    prm = continuation_parameters(201.7, 202.5, ds=10.0).replace(ds_max=10.0)
    b = continuation(ChannelProblem(coarse, st.par), st.U, 201.7, prm)
    tp = np.asarray(b.tangent_params)
    changes = np.flatnonzero(np.diff(np.sign(tp)) != 0)
    print("points", len(b), "steps", np.round(b.step_sizes, 3), "statistics", dict(b.statistics))
    assert len(changes) == 2 and b.stop_reason.startswith("reached p_max")
    labels = branch_labels(b)
    inter = [i for i, lab in enumerate(labels) if lab == "intermediate"]
    assert inter, "the trace never visited the intermediate branch"
    ymin = np.asarray(b.observables["y_min"])
    lo, hi = COARSE_FOLDS[1][0], COARSE_FOLDS[0][0]
    for i in inter:     # between the folds in Re and in wall collapse
        assert lo < b.params[i] < hi
        assert COARSE_FOLDS[1][1] < ymin[i] < COARSE_FOLDS[0][1]
    for sp, (re, ymin_fold) in zip(b.folds, COARSE_FOLDS):
        assert sp.param == pytest.approx(re, rel=1e-6)
        assert sp.observables["y_min"] == pytest.approx(ymin_fold, rel=1e-6)


# ---- external pressure and very stiff walls

def test_external_pressure_0_to_4_above_the_cusp(coarse):
    """c_lambda = 5000 (above the cusp: one steady state for every Re at p_e = 1.95), Re = 200,
    traced in p_e from 0 to 4: no fold, the wall inflated at p_e = 0 (y_min = 1, y_max > 1),
    collapsed at p_e = 4 (y_max = 1, y_min < 0.8), y_min and y_max non-increasing in p_e and
    the driving work P increasing (a narrower channel costs more), the end states converged
    with the consistent energy budget closing."""
    b = trace_branch(coarse, make_parameters(re=200.0, c_lambda=5000.0, p_e=0.0), 0.0, 4.0, ds=0.5,
                     param="p_e", store_states="all")
    tp = np.asarray(b.tangent_params)
    o = {k: np.asarray(b.observables[k]) for k in ("y_min", "y_max", "P")}
    print("p_e", np.round(b.params, 4), "\ny_min", o["y_min"], "\ny_max", o["y_max"], "\nP", o["P"])
    assert b.stop_reason.startswith("reached p_max") and b.params[-1] == pytest.approx(4.0)
    assert not b.folds and np.all(tp[1:] > 0)
    assert np.all(np.diff(b.params) > 0)
    assert np.all(np.diff(o["y_min"]) <= 1e-12) and np.all(np.diff(o["y_max"]) <= 1e-12)
    assert np.all(np.diff(o["P"]) > 0)
    assert o["y_min"][0] == 1.0 and o["y_max"][0] > 1.2
    assert o["y_max"][-1] == 1.0 and o["y_min"][-1] < 0.8
    for i in (0, len(b) - 1):
        st = coarse.with_parameters(make_parameters(re=200.0, c_lambda=5000.0, p_e=b.params[i])).steady(guess=b.states[i])
        print(f"p_e = {b.params[i]:g}: residual {st.newton['residual']:.2e}, consistent imbalance "
              f"{st.energy['imbalance_consistent']:.2e}, published {st.energy['imbalance']:.2e}")
        assert st.newton["residual"] < 1e-9
        assert abs(st.energy["imbalance_consistent"]) < 1e-9
        assert abs(st.energy["imbalance"]) < 1e-3


def _mean_deflection(channel, st):
    """Mean of y_b - 1 over the beam (41 samples, trapezoid), lengths on D."""
    y = ChannelDAE(channel, st.par).wall(st.U)
    return float(np.trapezoid(y - 1.0, dx=1.0 / (len(y) - 1)))


def _scaled_residual(channel, st, tol=1e-9):
    """max |R_i| / max(1, ROW_FLOOR / tol sum_j |J_ij|): the residual the row-scaled Newton
    tests (solvers/newton.py), since the beam rows at c_lambda = 1e10 cannot be evaluated
    below about 1e-6 absolute."""
    pb = ChannelProblem(channel, st.par, name="p_e").scale_rows(st.U, st.par.p_e, tol)
    return float(np.max(np.abs(pb.residual(st.U, st.par.p_e))))


def test_stiff_wall_responds_linearly_to_the_external_pressure(coarse):
    """c_lambda = 1e10, Re = 100, p_e = 0, 2, 4.  The wall barely moves (deflection
    ~ 1/c_lambda), so its response is linear in p_e, and its mean deflection vanishes where
    p_e equals the mean Poiseuille pressure on the beam, 12 (Ld + L/2) / Re = 3.9 (the
    pressure falls linearly along the beam, the clamped beam's mean deflection weighs it
    symmetrically about the midpoint); P stays at the rigid 12 (Lu + L + Ld) / Re = 4.8."""
    d, P = {}, {}
    for pe in (0.0, 2.0, 4.0):
        st = coarse.with_parameters(make_parameters(re=100.0, c_lambda=1e10, p_e=pe)).steady()
        d[pe], P[pe] = _mean_deflection(coarse, st), st.energy["P"]
        res = _scaled_residual(coarse, st)
        print(f"p_e = {pe}: mean deflection {d[pe]:.6e}, P {P[pe]:.9f}, row-scaled residual {res:.2e}, "
              f"consistent imbalance {st.energy['imbalance_consistent']:.2e}")
        assert res < 1e-9 and abs(st.energy["imbalance_consistent"]) < 1e-9
        assert P[pe] == pytest.approx(4.8, abs=1e-4)
    assert d[0.0] > 0 > d[4.0]           # inflated without external pressure, pushed in at 4
    slope = (d[4.0] - d[0.0]) / 4.0
    curvature = d[4.0] - 2 * d[2.0] + d[0.0]
    zero = -d[0.0] / slope
    print(f"second difference / first difference {curvature / (d[4.0] - d[0.0]):.2e}, "
          f"zero of the mean deflection at p_e = {zero:.6f}")
    assert abs(curvature) < 1e-3 * abs(d[4.0] - d[0.0])
    assert zero == pytest.approx(3.9, abs=2e-3)


def test_stiff_wall_traced_in_external_pressure(coarse):
    """At c_lambda = 1e10 the beam rows cannot be evaluated below ~1e-6 absolute: the trace
    row-scales its problem (bifurc.branches.branch_problem), or its first Newton reports
    'Newton diverging (|R| 1.31e-06 -> 2.2e-06)' at a start point that is converged."""
    b = trace_branch(coarse, make_parameters(re=100.0, c_lambda=1e10, p_e=0.0), 0.0, 4.0, ds=0.5,
                     param="p_e")
    assert b.stop_reason.startswith("reached p_max") and not b.folds
    # nearly rigid: the upstream pressure is the rigid 12 (Lu + L + Ld) / Re = 4.8 all along
    assert np.allclose(b.observables["P"], 4.8, atol=1e-4)


# ---- a killed cycle run

CYCLE = dict(branch="upper", start="perturb", dt=0.05, t_end=2.0, checkpoint_every=10)


def test_killed_cycle_run_resumes_entry_by_entry(coarse, tmp_path):
    """run_cycle (the `bifurc cycle` path) at Re = 195, killed by Ctrl-C after 25 steps
    (the checkpoint holds the last accepted step), resumed from its file, against the same run
    uninterrupted: the same steps, times and every recorded series entry (observables, energy
    terms, wall samples), the same final state, all bitwise (measured)."""
    par = make_parameters(re=195.0)
    s_whole, whole = run_cycle(coarse, par, out=str(tmp_path / "whole.npz"), **CYCLE)
    killed = str(tmp_path / "killed.npz")

    def kill(info):
        if info["steps"] == 25:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_cycle(coarse, par, out=killed, callback=kill, **CYCLE)
    with np.load(killed) as z:
        assert len(z["ts"]) >= 1 and float(z["ts"][-1]) == pytest.approx(whole.times[25])
    s_res, resumed = run_cycle(coarse, par, resume=killed)
    assert s_res["steps"] == s_whole["steps"] and s_res["stop_reason"] == s_whole["stop_reason"]
    assert set(resumed.series) == set(whole.series)
    np.testing.assert_array_equal(resumed.times, whole.times)
    # bitwise, as the integrator's own resume (tests/test_timestep_control.py)
    for k, v in whole.series.items():
        np.testing.assert_array_equal(resumed.series[k], v, err_msg=k)
    np.testing.assert_array_equal(resumed.U, whole.U)


def test_saturation_stop_step_survives_a_resume():
    """The stop rule alone on a synthetic p_mid = sin(t) series as the integrator feeds it
    (series grows by one row per step): the uninterrupted run against one resumed after 37
    steps with a fresh SaturationTest (as run_cycle builds on resume)."""
    dt, periods = 0.05, 2

    def stop_step(resume_at=None):
        rule = SaturationTest(0.0, periods=periods)
        series = {"t": [], "p_mid": []}
        for n in range(4000):
            series["t"].append(n * dt)
            series["p_mid"].append(np.sin(n * dt))
            if resume_at is not None and n == resume_at:
                rule = SaturationTest(0.0, periods=periods)
            if n and rule(n * dt, None, series):
                return n
    whole, resumed = stop_step(), stop_step(resume_at=37)
    print("stop step uninterrupted", whole, "resumed", resumed)
    assert whole == resumed

