"""Errors and progress of the command line (issue 13, part 3): every failure ends with one
line on stderr naming what failed, where, and the file holding what was computed; --resume
refuses options that contradict its file; --periods and --t-end are exclusive; progress
lines appear when the output is not a terminal (pytest's capture is not one).

Failures are provoked in the real code paths: the model residual of the continuation
problem raises beyond some Re (a singular solve, or an exception the engine does not
catch), the time-step residual turns NaN; the runs are short traces at Re ~ 40 on the
coarse mesh, where the steady state is the cheap low-Re start."""
import contextlib
import io
import json
import os
import re

import numpy as np
import pytest

from bifurc.cli import main
from continuation import Branch

TRACE = ["branch", "--re-start", "40", "--re-stop", "44", "--ds", "1"]


def one_line(text):
    """The one error line of a run's stderr (progress and warning lines aside)."""
    lines = [l for l in text.strip().splitlines() if l.startswith("bifurc:")
             and not l.startswith("bifurc: warning:")]
    assert len(lines) == 1, text
    return lines[0]


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    """An uninterrupted trace Re 40 -> 42 (the reference of the resumed ones) and its stdout."""
    path = tmp_path_factory.mktemp("trace") / "b.npz"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main([*TRACE, "--out", str(path)]) == 0
    return path, out.getvalue()


@pytest.fixture
def trace(traced):
    return traced[0]


def fail_beyond(monkeypatch, re, exc=None):
    """The channel's continuation residual raises `exc` for Re > re (NaN if exc is None)."""
    from bifurc.problem import ChannelProblem
    original = ChannelProblem.residual

    def residual(self, u, p):
        if self.name == "re" and p > re:
            if exc is None:
                return original(self, u, p) * np.nan
            raise exc
        return original(self, u, p)
    monkeypatch.setattr(ChannelProblem, "residual", residual)


def test_periods_and_t_end_are_exclusive(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["cycle", "--re", "199", "--periods", "3", "--t-end", "40"])
    assert exit_.value.code == 2
    line = one_line(capsys.readouterr().err)
    assert "--t-end" in line and "--periods" in line and "not allowed" in line


def test_branch_rows_are_the_progress_and_resume_refuses_contradictions(traced, tmp_path, capsys):
    trace, out = traced
    saved = Branch.load(trace)
    assert len(saved) >= 3
    # one row per point, flushed as computed (stdout is not a terminal here)
    rows = [l for l in out.splitlines() if re.match(r" +4[0-4]\.\d{5} ", l)]
    assert len(rows) == len(saved)
    for option, value, message in [
            ("--c-lambda", "500", "--c-lambda 500 contradicts the file's c_lambda = 1600"),
            ("--mesh", "medium", "--mesh medium contradicts the file's mesh = coarse"),
            ("--outlet", "traction-free", "--outlet traction-free contradicts the file's outlet = parallel"),
            ("--law", "old", "--law old contradicts the file's law = new"),
            ("--p-e", "2", "--p-e 2 contradicts the file's p_e = 1.95"),
            ("--param", "c_lambda", "--param c_lambda contradicts the file's param = re"),
            ("--wall-mass", "0.1", "--wall-mass 0.1 contradicts the file's wall_mass = 0"),
            ("--wall-damping", "1", "--wall-damping 1 contradicts the file's wall_damping = 0"),
            ("--ds", "0.25", "--ds 0.25 contradicts the file's ds = 1"),
            ("--re-stop", "300", "--re-stop 300 contradicts the file's re_stop = 44"),
            ("--out", "other.npz", "--out cannot be used with --resume"),
            ("--nev", "4", "--nev cannot be used with --resume")]:
        assert main(["branch", "--resume", str(trace), option, value]) == 2
        line = one_line(capsys.readouterr().err)
        assert line == f"bifurc: error: --resume {trace}: {message}" or message in line, line
    # the same values as the file (defaults typed out, the original range): accepted
    assert main(["branch", "--resume", str(trace), "--c-lambda", "1600", "--mesh", "coarse",
                 "--re-start", "40", "--re-stop", "44", "--ds", "1"]) == 0
    assert capsys.readouterr().err.strip() == ""
    assert len(Branch.load(trace)) == len(saved)        # nothing recomputed, nothing lost


def test_continuation_failure_saves_and_resumes_to_the_uninterrupted_trace(trace, tmp_path,
                                                                        monkeypatch, capsys):
    """An error the engine cannot handle (here: the residual assembly raises past Re 42):
    the engine saves the points and stops; exit 1, one line naming the last point and the
    file; --resume then finishes the trace, which agrees entry by entry with the
    uninterrupted one (rtol 1e-10: the factorisations are reproducible, solvers/linear.py)."""
    path = tmp_path / "b.npz"
    with monkeypatch.context() as m:
        fail_beyond(m, 42.0, RuntimeError("assembly failed"))
        assert main([*TRACE, "--out", str(path)]) == 1
    line = one_line(capsys.readouterr().err)
    saved = Branch.load(path)
    n = len(saved)
    assert saved.stop_reason.startswith("interrupted: RuntimeError") and 1 <= n < len(Branch.load(trace))
    assert saved.params[-1] <= 42
    assert line.startswith(f"bifurc: failed: continuation in re after re = {saved.params[-1]:.6g} "
                           f"(upper branch, point {n - 1}): RuntimeError: assembly failed")
    assert line.endswith(f"the {n} points computed are saved in {path} (resume with --resume {path})")
    assert main(["branch", "--resume", str(path)]) == 0
    resumed, reference = Branch.load(path), Branch.load(trace)
    assert len(resumed) == len(reference)
    np.testing.assert_allclose(resumed.params, reference.params, rtol=1e-10)
    np.testing.assert_allclose(resumed.observables["y_min"], reference.observables["y_min"], rtol=1e-10)


def test_a_residual_that_is_not_finite_shortens_the_step(tmp_path, monkeypatch, capsys):
    """NaN residuals past Re 42: each trial step there fails its linear solve, which the
    chord corrector treats as a failed step (shortened, like a singular J), so the trace
    creeps up to Re 42 and ends at ds_min: exit 1, one line naming where it stopped and
    the file, every point before kept."""
    path = tmp_path / "b.npz"
    with monkeypatch.context() as m:
        fail_beyond(m, 42.0)
        assert main([*TRACE, "--out", str(path)]) == 1
    line = one_line(capsys.readouterr().err)
    saved = Branch.load(path)
    assert saved.stop_reason.startswith("step failed at ds_min")
    assert 41.9 < saved.params[-1] <= 42
    assert line.startswith(f"bifurc: failed: continuation in re stopped at re = {saved.params[-1]:.6g}")
    assert f"saved in {path}" in line


def test_a_trace_that_stops_short_is_a_failure():
    """Steps that fail down to ds_min end the trace before its stop value: RunFailed (exit 1)
    naming the last point, the stop value and the file (no resume hint: the same settings
    would fail at the same place)."""
    from bifurc.cli.branch import check_finished
    from bifurc.params import RunFailed
    b = Branch(params=[40.0, 41.25], step_sizes=[0.0, 1.0], newton_iterations=[3, 2],
               tangent_params=[1.0, 1.0], settings={"metadata": {"start_branch": "upper"},
                                                    "parameters": {"direction": 1}},
               stop_reason="step failed at ds_min = 1e-05: corrector at ds = 1e-05: Newton diverging")
    with pytest.raises(RunFailed) as failure:
        check_finished(b, "re", 44.0, "b.npz")
    assert str(failure.value) == (
        "continuation in re stopped at re = 41.25 (upper branch) before re = 44: step failed at "
        "ds_min = 1e-05: corrector at ds = 1e-05: Newton diverging; the 2 points computed are "
        "saved in b.npz (a smaller --ds may pass)")
    b.stop_reason = "reached p_max = 44.0"
    check_finished(b, "re", 44.0, "b.npz")               # a finished trace passes


def test_ctrl_c_names_the_file(tmp_path, monkeypatch, capsys):
    path = tmp_path / "b.npz"
    fail_beyond(monkeypatch, 42.0, KeyboardInterrupt())
    assert main([*TRACE, "--out", str(path)]) == 130
    line = one_line(capsys.readouterr().err)
    n = len(Branch.load(path))
    assert line == (f"bifurc: interrupted: the {n} points computed are saved in {path} "
                    f"(resume with --resume {path})")


def test_start_failure_says_nothing_was_saved(tmp_path, monkeypatch, capsys):
    """Newton failing on the way to the steady state: one line, nothing saved (a stale file of
    an earlier run at the same path is not reported as this run's)."""
    from solvers.newton import NewtonError
    import bifurc.reach

    class History:
        def table(self):
            return "it  residual ..."

    def fails(*args, **kwargs):
        raise NewtonError("Newton failed: no convergence in 8 iterations (injected)", History())
    monkeypatch.setattr(bifurc.reach, "low_re_start", fails)
    assert main(["steady", "--re", "150", "--c-lambda", "100"]) == 1
    assert one_line(capsys.readouterr().err) == (
        "bifurc: failed: steady state at Re = 150, c_lambda = 100, p_e = 1.95, mesh coarse: "
        "NewtonError: Newton failed: no convergence in 8 iterations (injected); nothing was saved")
    stale = tmp_path / "b.npz"
    stale.write_bytes(b"old")
    os.utime(stale, (0, 0))
    assert main([*TRACE, "--out", str(stale)]) == 1
    line = one_line(capsys.readouterr().err)
    assert line.startswith("bifurc: failed: continuation in re at its start point: NewtonError")
    assert line.endswith("; nothing was saved")


def test_eigen_failure_keeps_the_steady_state(tmp_path, monkeypatch, capsys):
    import bifurc.results.states

    def fails(*args, **kwargs):
        raise RuntimeError("EPS did not converge: 2 of 6 eigenpairs (injected)")
    monkeypatch.setattr(bifurc.results.states, "spectrum", fails)   # the eigen solve of SteadyState.spectrum
    out = tmp_path / "s.json"
    assert main(["stability", "--re", "30", "--json", str(out)]) == 1
    err = capsys.readouterr().err
    assert "eigen solve: band 0 <= Im mu <= 3, at least 6 eigenvalues per shift (strategy block_strip)" in err
    assert one_line(err) == (
        "bifurc: failed: eigen solve at Re = 30, c_lambda = 1600, p_e = 1.95, mesh coarse, upper "
        "branch (band 3,4, nev 6, backend slepc): RuntimeError: EPS did not converge: 2 of 6 "
        f"eigenpairs (injected); the steady state is saved in {out}")
    d = json.loads(out.read_text())
    assert d["branch"] == "upper" and d["params"]["re"] == 30 and d["observables"]["y_min"] > 0


def test_time_step_failure_and_cycle_resume_checks(tmp_path, monkeypatch, capsys):
    """The step residual turns NaN after the start: halving down to dt_min fails, exit 1, the
    line names t, the step count and the checkpoint; a resume with another dt, c_lambda or
    mesh is refused; a plain resume finishes the run."""
    from bifurc.cycles import ChannelDAE
    original, calls = ChannelDAE.residual, {"n": 0}

    def residual(self, U, Udot, p=None):
        calls["n"] += 1
        R = original(self, U, Udot)
        return R * np.nan if calls["n"] > 12 else R
    path = tmp_path / "c.npz"
    run = ["cycle", "--re", "30", "--dt", "0.05", "--t-end", "0.5", "--out", str(path)]
    with monkeypatch.context() as m:
        m.setattr(ChannelDAE, "residual", residual)
        assert main(run) == 1
    line = one_line(capsys.readouterr().err)
    with np.load(path) as z:
        t, steps = float(z["ts"][-1]), json.loads(str(z["stats"]))["steps"]
    assert 0 < t < 0.5 and steps >= 1
    assert line.startswith(f"bifurc: failed: time integration at t = ")
    assert "(Re = 30, c_lambda = 1600, upper branch, mesh coarse): StepFailure: time step failed" in line
    assert line.endswith(f"the {steps} steps computed (t = 0 ... {t:.6g}) are saved in {path} "
                         f"(resume with --resume {path})")
    for option, value, message in [("--dt", "0.02", "--dt 0.02 contradicts the file's dt = 0.05"),
                                   ("--c-lambda", "500", "--c-lambda 500 contradicts the file's c_lambda = 1600"),
                                   ("--mesh", "medium", "--mesh medium contradicts the file's mesh = coarse"),
                                   ("--periods", "3", "--periods 3 contradicts the file's periods = none"),
                                   ("--t-end", "9", "--t-end 9 contradicts the file's t_end = 0.5")]:
        assert main(["cycle", "--resume", str(path), option, value]) == 2
        assert message in one_line(capsys.readouterr().err)
    assert main(["cycle", "--resume", str(path), "--re", "30", "--t-end", "0.5"]) == 0
    assert re.search(r"stop reason +t_end", capsys.readouterr().out)


def test_period_lines():
    """SaturationTest reports each completed cycle once (the CLI's per-period lines)."""
    from bifurc.cycles import SaturationTest
    seen = []
    stop = SaturationTest(0.0, on_period=lambda k, c, t: seen.append((k, round(c["period"], 6))))
    t = np.linspace(0, 10.5, 2101)
    series = {"t": [], "p_mid": []}
    for tk in t:
        series["t"].append(tk)
        series["p_mid"].append(np.sin(2 * np.pi * tk / 2.0) * np.exp(-0.01 * tk))
        stop(tk, None, series)
    assert [k for k, _ in seen] == [1, 2, 3, 4]           # upward crossings at 0?, 2, 4, ..., 10
    assert all(abs(p - 2.0) < 1e-4 for _, p in seen)


@pytest.mark.parametrize("argv, word", [
    (["plot", "missing.npz"], "plot: no such file missing.npz"),
    (["plot", "{garbage}"], "plot: cannot read"),
    (["branch", "--resume", "{garbage}"], "is not a branch file of `bifurc branch`"),
    (["branch", "--resume", "{json}"], "is not a branch file of `bifurc branch`"),
    (["cycle", "--resume", "{garbage}"], "is not a cycle checkpoint of `bifurc cycle`"),
    (["cycle", "--resume", "missing.npz"], "--resume: no such file missing.npz"),
    (["mesh", "--vtk", "{dir}/m.xyz"], "cannot write the mesh there"),
    (["branch", "--re-start", "40", "--re-stop", "40"], "stop must differ from its start"),
    (["branch", "--re-start", "40", "--re-stop", "42", "--ds", "nan"], "ds must be a finite number"),
    (["branch", "--re-start", "40", "--re-stop", "42", "--store", "most"], "store must be special"),
    (["stability", "--re", "30", "--band", "inf,3"], "band needs"),
    (["stability", "--re", "30", "--nev", "100000"], "nev must be in [1, 200]"),
    (["cycle", "--re", "30"], "cycle needs --periods N"),
    (["cycle", "--re", "30", "--t-end", "-1"], "t_end must be > 0"),
    (["cycle", "--re", "30", "--periods", "0"], "periods must be >= 1"),
    (["cycle", "--re", "30", "--periods", "2", "--start", "kick"], "start must be perturb or hopf"),
    (["cycle", "--re", "30", "--periods", "2", "--amplitude", "1e-5"], "--amplitude applies to --start hopf only"),
    (["cycle", "--re", "30", "--periods", "2", "--start", "hopf", "--amplitude", "0"], "amplitude must be > 0"),
])
def test_input_errors_are_one_line_with_status_2(argv, word, tmp_path, capsys):
    garbage = tmp_path / "g.npz"
    garbage.write_text("not a numpy file")
    other = tmp_path / "s.json"
    other.write_text('{"params": {}}')
    argv = [a.format(garbage=garbage, json=other, dir=tmp_path) for a in argv]
    assert main(argv) == 2
    assert word in one_line(capsys.readouterr().err)


def test_explicit_options_counts_only_what_was_typed():
    from argparse import Namespace
    from bifurc.cli import build_parser
    from bifurc.params import ParameterError
    from bifurc.cli.resume import explicit_options, refuse_contradictions
    parser = build_parser()
    assert explicit_options(parser, ["branch", "--resume", "b.npz", "--c-lambda", "1600"]) == {"c_lambda"}
    assert explicit_options(parser, ["steady", "--re", "1", "--c-lam", "5"]) == {"re", "c_lambda"}
    assert explicit_options(parser, ["branch", "--stability"]) == {"stability"}
    args = parser.parse_args(["steady", "--re", "1"])           # the defaults are back
    assert args.c_lambda == 1600 and args.mesh == "coarse" and args.run is not None
    band = lambda text: tuple(float(x) for x in text.split(","))
    args = Namespace(resume="f.npz", band="3.0,4", nev=6, json="x.json",
                     given_options={"band", "nev", "json"})
    refuse_contradictions(args, {"band": "3,4", "nev": 6}, normalize={"band": band})
    args.nev = 8
    with pytest.raises(ParameterError, match=r"^--resume f.npz: --nev 8 contradicts the file's nev = 6$"):
        refuse_contradictions(args, {"band": "3,4", "nev": 6}, normalize={"band": band})
    args.given_options = {"json"}                               # --json applies to a resumed run
    refuse_contradictions(args, {})
