"""The steady branch of c_lambda = 1600 through both limit points (coarse mesh), its
checkpoints, its JSON and its figure.

Regression values are this code's own coarse-mesh results (pinned to 1e-6 relative: they
move only if the discretisation changes).  Independent checks of the same folds: the
minimally augmented Newton point must be a turning point of the traced branch, J must be
singular there (null vector), and a second location by the sign change of the tangent
(secant on arclength, no second derivatives) must agree.
"""
import json

import numpy as np
import pytest

from bifurc.branches import branch_labels, branch_summary, trace_branch
from bifurc.params import make_parameters
from continuation import Branch

COARSE_FOLDS = [  # (Re, y_min) measured on coarse, new law, c_lambda = 1600, p_e = 1.95,
    (202.32320351411, 0.98024825769),   # parallel outlet (the default); with the traction-free
    (201.85334572876, 0.92220405854),   # one they were 202.14774168963 and 201.68155823632
]


@pytest.fixture(scope="module")
def coarse_branch(coarse, tmp_path_factory):
    path = tmp_path_factory.mktemp("branch") / "b.npz"
    par = make_parameters(re=190.0, c_lambda=1600.0)
    branch = trace_branch(coarse, par, 190.0, 215.0, ds=0.5, out=str(path), store_states="all")
    return branch, path


def test_two_folds_pinned(coarse_branch):
    branch, _ = coarse_branch
    folds = branch.folds
    assert len(folds) == 2
    for sp, (re, ymin) in zip(folds, COARSE_FOLDS):
        assert sp.data["converged"] and sp.data["method"] == "minimally augmented Newton"
        assert sp.param == pytest.approx(re, rel=1e-6)
        assert sp.observables["y_min"] == pytest.approx(ymin, rel=1e-6)
        assert sp.data["factorizations"] <= 8


def test_folds_are_turning_points_of_the_trace(coarse_branch):
    branch, _ = coarse_branch
    re = branch.p
    upper, lower = branch.folds
    # the traced points never pass the limit points, and the trace turns at each
    assert re.max() <= 215.0
    near_upper = re[max(upper.index - 2, 0):upper.index + 3]
    near_lower = re[max(lower.index - 2, 0):lower.index + 3]
    assert np.all(near_upper <= upper.param + 1e-9)
    assert np.all(near_lower >= lower.param - 1e-9)
    # tangent parameter component changes sign across each
    tp = np.asarray(branch.tangent_params)
    for sp in (upper, lower):
        assert tp[sp.index] * tp[sp.index + 1] < 0


def test_null_vector_at_the_fold(coarse, coarse_branch):
    branch, _ = coarse_branch
    par = make_parameters(re=202.0, c_lambda=1600.0)
    for sp in branch.folds:
        J = coarse.model.jacobian(sp.state, None, par.replace(re=sp.param))
        v = sp.data["null_vector"]
        assert np.linalg.norm(J @ v) < 1e-7 * abs(J).sum(axis=1).max() * np.linalg.norm(v)


def test_fold_by_tangent_sign_agrees(coarse, coarse_branch):
    """Locate the upper fold again without second derivatives: secant on the parameter
    component of the tangent (the engine's fallback method)."""
    from bifurc.problem import ChannelProblem
    from continuation import ContinuationParameters, continuation
    branch, _ = coarse_branch
    upper = branch.folds[0]
    i = upper.index
    par = make_parameters(re=branch.params[i], c_lambda=1600.0)

    class NoSecondDerivative(ChannelProblem):
        second_derivative = None

    problem = NoSecondDerivative(coarse, par)
    prm = ContinuationParameters(ds=0.3, ds_min=1e-5, ds_max=1.0, max_steps=3, newton_tol=1e-9,
                                 fold_tolerance=1e-11, event_tolerance=1e-11)
    b2 = continuation(problem, branch.states[i], branch.params[i], prm)
    assert b2.folds, "the fold was not found again"
    assert b2.folds[0].data["method"] != "minimally augmented Newton"
    assert b2.folds[0].param == pytest.approx(upper.param, abs=1e-6)


def test_labels_and_summary(coarse_branch):
    branch, _ = coarse_branch
    labels = branch_labels(branch)
    assert labels[0] == "upper" and labels[-1] == "lower" and "intermediate" in labels
    s = branch_summary(branch)
    assert {"re", "y_min", "y_max", "p_mid", "P", "D", "ds"} <= set(s["points"][0])
    kinds = [sp["kind"] for sp in s["special_points"]]
    assert kinds == ["fold", "fold"]
    assert {"re", "y_min", "y_max", "p_mid"} <= set(s["special_points"][0])
    # docs/REFERENCE.md: at fixed Re inside the tongue the driving work is lower > intermediate > upper
    P = {lab: np.interp(202.1, *zip(*sorted((p["re"], p["P"]) for p in s["points"] if p["branch"] == lab)))
         for lab in ("upper", "intermediate", "lower")}
    assert P["lower"] > P["intermediate"] > P["upper"]
    # cost: at most 3 factorisations per accepted step on average
    assert s["statistics"]["factorizations_per_step"] <= 3.0


def test_branch_file_round_trip(coarse_branch):
    branch, path = coarse_branch
    b = Branch.load(path)
    assert b.params == branch.params
    assert [sp.param for sp in b.folds] == [sp.param for sp in branch.folds]
    assert b.settings["metadata"]["mesh"] == "coarse"


def test_killed_run_resumes_without_losing_a_point(coarse, coarse_branch, tmp_path):
    branch, _ = coarse_branch
    path = tmp_path / "k.npz"
    par = make_parameters(re=190.0, c_lambda=1600.0)

    def kill_after(n):
        def cb(b):
            if len(b) == n:
                raise KeyboardInterrupt
        return cb

    with pytest.raises(KeyboardInterrupt):
        trace_branch(coarse, par, 190.0, 215.0, out=str(path), callback=kill_after(14))
    saved = Branch.load(path)
    assert len(saved) == 14 and saved.stop_reason.startswith("interrupted")
    resumed = trace_branch(coarse, None, None, None, resume=str(path))
    assert len(resumed) == len(branch)
    np.testing.assert_allclose(resumed.params, branch.params, rtol=1e-10)
    assert [sp.param for sp in resumed.folds] == pytest.approx([sp.param for sp in branch.folds], rel=1e-10)


def test_cli_branch_json_and_plot(coarse_branch, tmp_path):
    from bifurc.cli import main
    _, path = coarse_branch
    png = tmp_path / "b.png"
    assert main(["plot", str(path), "--out", str(png)]) == 0
    assert png.stat().st_size > 10000
    out = tmp_path / "b.json"
    # resuming a finished branch file reprints it and writes the JSON without recomputing
    assert main(["branch", "--re-start", "190", "--re-stop", "215", "--resume", str(path),
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert len(d["special_points"]) == 2 and d["special_points"][0]["kind"] == "fold"


@pytest.mark.slow
def test_fine_folds_and_the_reference():
    """docs/REFERENCE.md: upper limit point Re = 202.316, lower 201.834.

    With the default parallel outlet our fine folds lie within 0.02 of them (the convergence
    study, benchmarks/fold_convergence.py, coarse * 1 ... 4, puts the converged values within
    2e-5 of fine).  With the traction-free outlet they converge (order ~1.25) to 202.128 and
    201.663: 0.19 and 0.17 lower, because the singular outlet corners of that condition lower
    the pressure in the whole channel (rigid channel, Re = 200: p at the beam midpoint
    1.94813 instead of the Poiseuille 1.95; the folds move by dp / (dp_mid/dRe) ~ -0.0019 /
    -0.0098).  The experiment that found this (the Poiseuille shear traction supplied at the
    traction-free outlet, bifurc/parallel_outflow.py) gives the same folds as the parallel
    outlet: Poiseuille flow satisfies both outlet conditions."""
    from bifurc import Channel
    from bifurc.parallel_outflow import parallel_outflow_folds
    ch = Channel("fine")
    folds = {}
    for outlet in ("parallel", "traction-free"):
        b = trace_branch(ch, make_parameters(re=201.0, c_lambda=1600.0, outlet=outlet), 201.0, 202.8, ds=0.3)
        folds[outlet] = sorted(sp.param for sp in b.folds)
        print(f"fine, {outlet} outlet:", folds[outlet])
    assert folds["parallel"][0] == pytest.approx(201.834, abs=0.02)
    assert folds["parallel"][1] == pytest.approx(202.316, abs=0.02)
    assert folds["traction-free"][0] == pytest.approx(201.6626, abs=0.01)
    assert folds["traction-free"][1] == pytest.approx(202.1282, abs=0.01)
    experiment = parallel_outflow_folds(ch)
    print("fine, traction-free outlet + Poiseuille outlet traction:", experiment)
    assert experiment == pytest.approx(folds["parallel"], abs=1e-4)
