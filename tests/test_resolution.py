"""What each mesh level resolves (bifurc.resolution.VALIDITY), the note on levels not validated
for dynamics, and --check-resolution (a Hopf point or eigenvalues relocated on the next rung).

The independent facts these are checked against: the coarse c_lambda = 100 Hopf points are
under-resolution modes that finer meshes do not have (docs/results.md: bifurc accuracy finds the mode
lost on coarse*1.5, and medium and fine have none near omega 0.91), and the c_lambda = 1600
wall mode agrees between coarse and fine to 1e-4 (benchmarks/dynamics_sensitivity_*.json:
fine -0.10254 + 1.16245i at Re 199, upper branch)."""
import json

import numpy as np

from bifurc import Channel
from bifurc.cli import main
from bifurc.crossings import hopf_newton
from bifurc.params import make_parameters
from bifurc.problem import ChannelProblem
from bifurc.resolution import VALIDITY, check_hopf, next_rung, resolution_note, validity
from channel.mesh import LEVELS


def test_every_level_has_a_validity_record():
    assert set(VALIDITY) == set(LEVELS)
    for level, entry in VALIDITY.items():
        assert entry["statics"]
        note = resolution_note(level)
        assert (note is None) == bool(entry["dynamics"])
        if note is not None:
            assert note.startswith("note: mesh " + level) and "\n" not in note
            assert "--check-resolution" in note and entry["why"] in note


def test_meshes_without_a_record_say_so():
    note = resolution_note("coarse*1.5")
    assert "not a named level" in note and validity("coarse*1.5") is None


def test_the_next_rung_scales_every_count():
    ch = Channel("coarse")
    rung = next_rung(ch)
    assert rung.cmesh.counts == (10, 38, 68, 20)            # (8, 30, 54, 16) x 1.25, even
    assert rung.cmesh.Ld == ch.cmesh.Ld and rung.options == ch.options


def test_a_coarse_hopf_point_is_lost_on_the_next_rung():
    """The first coarse c_lambda = 100 Hopf point (Re 429.832601, omega 0.914448: docs/results.md):
    on coarse*1.25 no eigenvalue is near 0.914i at that Re, so the check reports the mode
    lost, as the accuracy ladder found on coarse*1.5."""
    ch = Channel("coarse")
    par = make_parameters(re=429.832601, c_lambda=100.0)
    U = ch.with_parameters(par).steady(branch="lower").U
    h = hopf_newton(ChannelProblem(ch, par, energy=False), U, 429.832601, 0.914448)
    assert abs(h.p - 429.832601) < 1e-5 and abs(h.omega - 0.914448) < 1e-5
    row = check_hopf(ch, par, h.u, h.p, h.omega)
    assert "lost" in row and row["rung"] == "custom10x38x68x20", row


def test_a_failed_linear_solve_in_the_hopf_newton_loses_the_point_not_the_run(monkeypatch):
    """The Ld = 50 trace (446 240 unknowns) stopped with a LinAlgError from one bordered
    solve of the second crossing's Hopf Newton, after the first had been located: that is
    reported as lost, like a Newton failure."""
    import bifurc.resolution as resolution

    def failing(*args, **kwargs):
        raise np.linalg.LinAlgError("linear solve failed: backward error 4.4e-07 (PARDISO)")
    monkeypatch.setattr(resolution, "hopf_newton", failing)
    ch = Channel("coarse")
    par = make_parameters(re=429.832601, c_lambda=100.0)
    U = ch.with_parameters(par).steady(branch="lower").U
    out = resolution.relocate_hopf(ch, par, U, 429.832601, 0.914448)
    assert "backward error 4.4e-07" in out["lost"] and "start_eigenvalue" in out


def test_stability_checks_its_eigenvalues_on_the_next_rung(tmp_path, capsys):
    """bifurc stability --check-resolution on coarse, c_lambda 1600, Re 199, upper branch: the
    note line in the output and the JSON, and the wall mode on coarse*1.25 within 1e-3 of
    coarse (coarse and fine agree to 1e-4)."""
    out = tmp_path / "st.json"
    assert main(["stability", "--re", "199", "--c-lambda", "1600", "--branch", "upper",
                 "--check-resolution", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "note: mesh coarse is not validated for eigenvalues" in text
    assert "resolution check on custom10x38x68x20" in text
    data = json.loads(out.read_text())
    assert data["resolution"]["note"].startswith("note: mesh coarse")
    rows = data["resolution"]["check"]["eigenvalues"]
    wall = min(rows, key=lambda r: abs(complex(*r["mu"]) - (-0.10254 + 1.16245j)))
    assert abs(complex(*wall["mu"]) - (-0.10254 + 1.16245j)) < 1e-3
    assert abs(wall["d_real"]) < 1e-3 and abs(wall["d_imag"]) < 1e-3
    assert np.isfinite(data["resolution"]["check"]["seconds"])


def test_curve_checks_spread_over_log_c_and_relocate_a_shared_start_once(monkeypatch):
    """check_curve_points takes each curve's first and last point and the one nearest the
    middle of log c_lambda (not of the index: a crawling curve crowds its points), and
    relocates the start two curves share once."""
    import types
    import bifurc.resolution as resolution
    n = 3
    def curve(cs, res):
        states = {i: np.r_[np.zeros(n), re, 3.0] for i, re in enumerate(res)}
        return types.SimpleNamespace(params=np.asarray(cs), states=states)
    down = curve([100, 60, 33, 14, 13.6, 13.5, 13.45, 13.4], [484.2236995593426, 489, 507, 497, 497.3, 497.4, 497.5, 497.6])
    up = curve([100, 120, 180, 250, 330], [484.2236995595894, 490, 516, 546, 600])
    # (the dynamic curves' starts, 2.5e-10 apart: they straddle a 9-decimal rounding)
    calls = []
    def fake_check(ch, par, u, re, omega, log=None):
        calls.append((par.c_lambda, re))
        return {"re": re, "omega": omega, "rung": "r", "dofs": 1, "rung_re": re + 0.1,
                "rung_omega": omega, "d_re": 0.1, "d_omega": 0.0, "seconds": 0.0}
    monkeypatch.setattr(resolution, "check_hopf", fake_check)
    ch = types.SimpleNamespace(model=types.SimpleNamespace(n=n))
    rows = resolution.check_curve_points(ch, make_parameters(re=484.0, c_lambda=100.0), [down, up])
    # log-middle of 100 -> 13.4 is 36.6: the point at 33 (index 2), not index 4 (13.6)
    assert [(r["curve"], r["point"]) for r in rows] == [(0, 0), (0, 2), (0, 7), (1, 0), (1, 2), (1, 4)]
    assert len(calls) == 5 and rows[3]["same_as"] == [0, 0]
    assert rows[3]["rung_re"] == rows[0]["rung_re"]
    # an interrupted check goes on: the rows it kept are not relocated again
    calls.clear()
    written = []
    again = resolution.check_curve_points(ch, make_parameters(re=484.0, c_lambda=100.0), [down, up],
                                          saved=rows[:2], on_row=lambda r: written.append(len(r)))
    assert again == rows and len(calls) == 3 and written == [1, 2, 3, 4, 5, 6]
