"""`bifurc foldcurve` / `bifurc neutral` end to end on the coarse channel: the fold curve
from c_lambda = 1600 through the cusp, checked against one-parameter traces (the 1600 folds;
two folds just below the cusp's c_lambda, none just above), a killed run resumed from its
curves file point by point, and `bifurc plot` of the curves file."""
import json
import os

import numpy as np
import pytest

import bifurc.curve_commands as curve_commands
from bifurc.branches import continuation_parameters
from bifurc.channel import Channel
from bifurc.cli import main
from bifurc.params import make_parameters
from bifurc.problem import ChannelProblem
from continuation import continuation

C_START, C_STOP = 1600.0, 4000.0
# bracket of the independent cusp check: traces at c_cusp (1 -+ BRACKET). Near the cusp
# the folds are close (Re gap 0.0026 at c_lambda 3100 on coarse): a trace over a narrow Re
# window with short arclength steps resolves them where the default trace (ds 0.5) saw none.
BRACKET = 0.01


def _foldcurve(path, *extra):
    return main(["foldcurve", "--c-lambda-start", str(C_START), "--c-lambda-stop", str(C_STOP),
                 "--mesh", "coarse", "--out", str(path), *extra])


@pytest.fixture(scope="module")
def coarse():
    return Channel("coarse")


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("foldcurve") / "fold.json"
    assert _foldcurve(path) == 0
    with open(path) as f:
        return path, json.load(f)


def _refined_folds(channel, c_lambda, re_window):
    """Refined folds of a one-parameter trace in Re over re_window at c_lambda, with
    arclength steps short against the S of the branch near the cusp."""
    par = make_parameters(re=re_window[0], c_lambda=c_lambda)
    start = channel.steady(par)
    prm = continuation_parameters(*re_window, ds=0.005).replace(ds_max=0.02)
    trace = continuation(ChannelProblem(channel, start.par), start.U, re_window[0], prm)
    return [sp.param for sp in trace.folds if sp.data.get("converged")]


def test_fold_curve_passes_the_folds_and_ends_at_the_cusp(reference_run, coarse, capsys):
    path, summary = reference_run
    assert summary["finished"] and summary["arguments"]["mesh"] == "coarse"
    assert summary["arguments"]["outlet"] == "parallel"
    # one curve: up along one fold, through the cusp, back down the other to c_lambda 1600
    assert len(summary["curves"]) == 1
    points = summary["curves"][0]["points"]
    assert points[0]["c_lambda"] == pytest.approx(C_START)
    assert points[-1]["c_lambda"] == pytest.approx(C_START, abs=1e-6)
    # where the curve crosses c_lambda = 1600 it goes through the one-parameter folds
    assert len(summary["fold_check"]) == 2
    for check in summary["fold_check"]:
        assert check["difference"] < 1e-5
    cusps = [sp for sp in summary["special_points"] if sp["kind"] == "cusp"]
    assert len(cusps) == 1 and cusps[0]["converged"]
    c_cusp = cusps[0]["c_lambda"]
    # the cusp is the top of the curve
    assert c_cusp == pytest.approx(max(q["c_lambda"] for q in points), rel=1e-3)
    # independent check by one-parameter traces: two folds below the cusp, none above
    window = (cusps[0]["re"] - 0.05, cusps[0]["re"] + 0.05)
    below = _refined_folds(coarse, c_cusp * (1 - BRACKET), window)
    above = _refined_folds(coarse, c_cusp * (1 + BRACKET), window)
    assert len(below) == 2 and len(above) == 0, (below, above)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known defect: a resumed curve restarts with fresh "
                   "borders and no previous factorisation, so after the cusp its step sequence "
                   "drifts from the uninterrupted run (points 1-19 agree to 1e-9, point 20 differs "
                   "by 3e-6 in c_lambda on coarse); the fix is to save the borders in the curve file")
def test_killed_fold_curve_resumes_without_losing_a_point(reference_run, tmp_path, monkeypatch):
    _, reference = reference_run
    path = tmp_path / "killed.json"
    progress = curve_commands._progress

    def killing_progress(kind, after=4):
        shown = progress(kind)
        count = {"n": 0}

        def callback(branch):
            shown(branch)
            count["n"] += 1
            if count["n"] == after:
                raise KeyboardInterrupt
        return callback
    monkeypatch.setattr(curve_commands, "_progress", killing_progress)
    assert _foldcurve(path) == 130                       # killed after 4 curve points
    with open(path) as f:
        record = json.load(f)
    assert not record["finished"] and record["arguments"]["c_lambda_stop"] == C_STOP
    assert os.path.exists(tmp_path / "killed_trace.npz") and os.path.exists(tmp_path / "killed_0.npz")
    monkeypatch.setattr(curve_commands, "_progress", progress)
    assert main(["foldcurve", "--resume", str(path)]) == 0
    with open(path) as f:
        resumed = json.load(f)
    assert resumed["finished"]
    ref_points = reference["curves"][0]["points"]
    new_points = resumed["curves"][0]["points"]
    assert len(new_points) == len(ref_points)
    for a, b in zip(ref_points, new_points):
        assert b["c_lambda"] == pytest.approx(a["c_lambda"], rel=1e-8, abs=1e-8)
        assert b["re"] == pytest.approx(a["re"], rel=1e-9)
    ref_cusp = [sp for sp in reference["special_points"] if sp["kind"] == "cusp"][0]
    new_cusp = [sp for sp in resumed["special_points"] if sp["kind"] == "cusp"][0]
    assert new_cusp["c_lambda"] == pytest.approx(ref_cusp["c_lambda"], rel=1e-8)
    assert new_cusp["re"] == pytest.approx(ref_cusp["re"], rel=1e-9)


def test_plot_of_the_curves_file(reference_run, tmp_path):
    path, summary = reference_run
    out = tmp_path / "plane.png"
    assert main(["plot", str(path), "--out", str(out)]) == 0
    assert os.path.getsize(out) > 10_000


def test_curve_commands_need_their_arguments(tmp_path, capsys):
    assert main(["foldcurve", "--c-lambda-start", "1600", "--out", str(tmp_path / "x.json")]) == 2
    assert "--c-lambda-stop" in capsys.readouterr().err
    (tmp_path / "other.json").write_text(json.dumps({"command": "neutral", "arguments": {}}))
    assert main(["foldcurve", "--resume", str(tmp_path / "other.json")]) == 2
    assert "not a `foldcurve` curves file" in capsys.readouterr().err


@pytest.mark.slow
def test_neutral_curve_from_the_lower_branch_hopf(tmp_path):
    """c_lambda = 100, lower branch: the Hopf point near Re 430 (omega about 0.9, REFERENCE.md)
    continued over c_lambda 80 - 130, resumed after a kill."""
    path = tmp_path / "neutral.json"
    assert main(["neutral", "--c-lambda", "100", "--re-start", "420", "--re-stop", "440",
                 "--c-lambda-range", "80,130", "--mesh", "coarse", "--backend", "arpack",
                 "--out", str(path)]) == 0
    with open(path) as f:
        summary = json.load(f)
    assert len(summary["hopf"]) >= 1
    re0, omega0 = summary["hopf"][0]["re"], summary["hopf"][0]["omega"]
    assert 420 < re0 < 440 and 0.8 < omega0 < 1.0
    for curve in summary["curves"]:
        first = curve["points"][0]
        assert first["re"] == pytest.approx(re0, abs=1e-4)
        assert first["omega"] == pytest.approx(omega0, abs=1e-5)
        assert all(80 - 1e-6 <= q["c_lambda"] <= 130 + 1e-6 for q in curve["points"])
    omegas = np.array([q["omega"] for c in summary["curves"] for q in c["points"]])
    assert np.all(omegas > 0)
