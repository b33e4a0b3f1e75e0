"""`bifurc foldcurve` / `bifurc neutral` end to end on the coarse channel: the fold curve
from c_lambda = 1600 through the cusp, checked against one-parameter traces (the 1600 folds;
two folds just below the cusp's c_lambda, none just above), a killed run resumed from its
curves file point by point, and `bifurc plot` of the curves file."""
import json
import os

import numpy as np
import pytest

import bifurc.api
import bifurc.cli.curves as curve_commands
from bifurc.branches import continuation_parameters
from bifurc import Channel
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
    start = channel.with_parameters(par).steady()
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


def _killing(progress, after):
    """A curve_commands._progress that interrupts the run (as Ctrl-C) after `after` points."""
    def killing_progress(kind):
        shown, count = progress(kind), {"n": 0}

        def callback(branch):
            shown(branch)
            count["n"] += 1
            if count["n"] == after:
                raise KeyboardInterrupt
        return callback
    return killing_progress


def test_resume_with_a_new_budget_ends_or_extends_a_curve(reference_run, tmp_path, monkeypatch):
    """--max-steps on --resume is a budget: at or below an interrupted curve's points it ends
    the curve where it is (no step more); above a budget-stopped curve's points it extends
    it, point for point as the uninterrupted run."""
    _, reference = reference_run
    path = tmp_path / "budget.json"
    progress = curve_commands._progress
    monkeypatch.setattr(curve_commands, "_progress", _killing(progress, after=2))
    assert _foldcurve(path) == 130                       # killed after 2 points of curve 0
    monkeypatch.setattr(curve_commands, "_progress", progress)
    assert main(["foldcurve", "--resume", str(path), "--max-steps", "2"]) == 0
    with open(path) as f:
        ended = json.load(f)
    assert ended["finished"] and ended["arguments"]["max_steps"] == 2
    first = ended["curves"][0]
    assert len(first["points"]) == 3 and first["stop_reason"].startswith("max_steps = 2")
    assert len(ended["curves"]) == 2 and len(ended["curves"][1]["points"]) == 3
    assert main(["foldcurve", "--resume", str(path), "--max-steps", "5"]) == 0
    with open(path) as f:
        extended = json.load(f)
    ref_points = reference["curves"][0]["points"][:6]
    for k in range(2):
        assert len(extended["curves"][k]["points"]) == 6
        assert extended["curves"][k]["stop_reason"].startswith("max_steps = 5")
    for a, b in zip(ref_points, extended["curves"][0]["points"]):
        assert b["c_lambda"] == pytest.approx(a["c_lambda"], rel=1e-8, abs=1e-8)
        assert b["re"] == pytest.approx(a["re"], rel=1e-9)
    # a budget at the points a curve has changes nothing
    assert main(["foldcurve", "--resume", str(path), "--max-steps", "5"]) == 0


@pytest.mark.slow
def test_killed_fold_curve_resumes_without_losing_a_point(reference_run, tmp_path, monkeypatch):
    _, reference = reference_run
    path = tmp_path / "killed.json"
    progress = curve_commands._progress
    monkeypatch.setattr(curve_commands, "_progress", _killing(progress, after=4))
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
    """c_lambda = 100, lower branch: the Hopf point near Re 430 (omega about 0.9, docs/REFERENCE.md)
    continued over c_lambda 80 - 130; the same run killed after 3 curve points and resumed
    gives every curve point again."""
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
    # killed after 3 curve points and resumed: every point of every curve as in the run above
    killed = tmp_path / "killed.json"
    progress = curve_commands._progress
    curve_commands._progress = _killing(progress, after=3)
    try:
        assert main(["neutral", "--c-lambda", "100", "--re-start", "420", "--re-stop", "440",
                     "--c-lambda-range", "80,130", "--mesh", "coarse", "--backend", "arpack",
                     "--out", str(killed)]) == 130
    finally:
        curve_commands._progress = progress
    with open(killed) as f:
        assert not json.load(f)["finished"]
    # --curve 1 first (curve 0 left as saved, the run still unfinished), then the rest
    assert len(summary["curves"]) == 2
    assert main(["neutral", "--resume", str(killed), "--curve", "1"]) == 0
    with open(killed) as f:
        partial = json.load(f)
    assert not partial["finished"]
    assert len(partial["curves"][0]["points"]) < len(summary["curves"][0]["points"])
    assert [q["re"] for q in partial["curves"][1]["points"]] == pytest.approx(
        [q["re"] for q in summary["curves"][1]["points"]], rel=1e-9)
    assert main(["neutral", "--resume", str(killed), "--curve", "2"]) == 2
    assert main(["neutral", "--resume", str(killed)]) == 0
    with open(killed) as f:
        resumed = json.load(f)
    assert resumed["finished"] and resumed["hopf"] == summary["hopf"]
    assert len(resumed["curves"]) == len(summary["curves"])
    for ref, new in zip(summary["curves"], resumed["curves"]):
        assert len(new["points"]) == len(ref["points"])
        for a, b in zip(ref["points"], new["points"]):
            assert b["c_lambda"] == pytest.approx(a["c_lambda"], rel=1e-8, abs=1e-8)
            assert b["re"] == pytest.approx(a["re"], rel=1e-9)
            assert b["omega"] == pytest.approx(a["omega"], rel=1e-9)


def test_curve_commands_take_the_model_options(tmp_path, capsys):
    """The wall options of bifurc.cli.options.model_args reach the curve commands (validated like
    everywhere else); --c-lambda is the trace's for neutral and no option of foldcurve."""
    out = str(tmp_path / "w.json")
    assert main(["foldcurve", "--c-lambda-start", "1600", "--c-lambda-stop", "4000",
                 "--wall-damping", "-1", "--out", out]) == 2
    assert "wall_damping must be >= 0" in capsys.readouterr().err
    assert main(["neutral", "--c-lambda", "100", "--re-start", "400", "--re-stop", "500",
                 "--wall-mass", "-0.5", "--out", out]) == 2
    assert "wall_mass must be >= 0" in capsys.readouterr().err
    assert main(["foldcurve", "--c-lambda", "100", "--c-lambda-stop", "4000", "--out", out]) == 2
    assert "foldcurve has no --c-lambda" in capsys.readouterr().err
    assert main(["neutral", "--re-start", "400", "--re-stop", "500", "--out", out]) == 2
    assert "--c-lambda" in capsys.readouterr().err
    assert main(["neutral", "--c-lambda", "100", "--re-start", "400", "--re-stop", "500",
                 "--curve", "1", "--out", out]) == 2
    assert "--curve K continues one curve of a run: it needs --resume" in capsys.readouterr().err


def test_curve_mass_has_the_wall_terms(coarse):
    """ChannelTwoParameters.mass is the model's B with the parameters: wall damping adds
    c_d M_b in the beam rows (channel/effects/wall_damping.py, wall_inertia.py), as in bifurc.stability."""
    from bifurc.curves import ChannelTwoParameters
    par = make_parameters(re=200.0, c_lambda=1600.0, wall_damping=0.3)
    problem = ChannelTwoParameters(coarse, par)
    U = coarse.model.zero_state()
    p = np.array([200.0, 1600.0])
    B = problem.mass(U, p)
    assert abs(B - coarse.model.mass(U, par)).max() == 0.0
    undamped = ChannelTwoParameters(coarse, par.replace(wall_damping=0.0)).mass(U, p)
    difference = (B - undamped).tocoo()
    assert difference.nnz > 0
    beam_rows = set(range(coarse.model.n)[coarse.model.b_slice])
    assert set(difference.row[np.abs(difference.data) > 0]) <= beam_rows


def test_progress_is_one_flushed_line_per_point(capsys):
    """One line per accepted point with its LU count (from statistics["curve_lu"])."""
    class FakeBranch:
        params = [1600.0, 1650.0]
        observables = {"p1": [205.0, 204.9]}
        newton_iterations = [0, 3]
        statistics = {"curve_lu": 5}

        def __len__(self):
            return 2
    callback = curve_commands._progress("fold")
    callback(FakeBranch())
    FakeBranch.statistics = {"curve_lu": 6}
    callback(FakeBranch())
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    assert "c_lambda =  1650.000000" in lines[1] and "LU 5" in lines[0] and "LU 1" in lines[1]


def test_resume_refuses_contradicting_options(tmp_path, capsys):
    """--resume with an option that contradicts the curves file is refused, naming both
    (bifurc.cli.resume), before anything runs."""
    path = tmp_path / "n.json"
    path.write_text(json.dumps({"command": "neutral", "finished": False, "arguments": {
        "c_lambda": 100.0, "re_start": 400.0, "re_stop": 500.0, "branch": "lower",
        "c_lambda_range": "10,4000", "re_max": 1000.0, "ds": 5.0, "backend": "arpack",
        "band": "1.5,3", "nev": 6, "max_steps": 300, "p_e": 1.95, "law": "new",
        "outlet": "parallel", "wall_mass": 0.0, "wall_damping": 0.0, "mesh": "coarse"}}))
    assert main(["neutral", "--resume", str(path), "--mesh", "medium"]) == 2
    assert "--mesh medium contradicts the file's mesh = coarse" in capsys.readouterr().err
    assert main(["neutral", "--resume", str(path), "--c-lambda-range", "10,300"]) == 2
    assert "--c-lambda-range 10,300 contradicts" in capsys.readouterr().err


def test_neutral_zero_hopf_options(tmp_path, capsys):
    """--zero-hopf is recorded in the curves file; --zero-hopf-nev below 1 is refused before
    anything runs."""
    out = str(tmp_path / "z.json")
    assert main(["neutral", "--c-lambda", "100", "--re-start", "400", "--re-stop", "440",
                 "--zero-hopf", "--zero-hopf-nev", "0", "--out", out]) == 2
    assert "--zero-hopf-nev must be >= 1" in capsys.readouterr().err
    with open(out) as f:
        arguments = json.load(f)["arguments"]
    assert arguments["zero_hopf"] is True and arguments["zero_hopf_nev"] == 0


def test_a_new_budget_is_in_the_file_before_the_run(tmp_path, monkeypatch):
    """A run resumed with a new --max-steps that is killed before its end keeps the new budget
    in the curves file: the next resume must not go back to the old one (it would have
    extended a curve that the budget had ended)."""
    path = tmp_path / "f.json"
    path.write_text(json.dumps({"command": "foldcurve", "finished": False, "arguments": {
        "c_lambda_start": C_START, "c_lambda_stop": C_STOP, "re_start": 195.0, "re_stop": 215.0,
        "ds": 20.0, "stop_at_cusp": False, "max_steps": 400, "p_e": 1.95, "law": "new",
        "outlet": "parallel", "wall_mass": 0.0, "wall_damping": 0.0, "mesh": "coarse",
        "outside_range": False}}))

    def killed(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(bifurc.api, "fold_curve_of_channel", killed)   # Channel.fold_curves' worker
    assert main(["foldcurve", "--resume", str(path), "--max-steps", "7"]) == 130
    assert json.loads(path.read_text())["arguments"]["max_steps"] == 7
