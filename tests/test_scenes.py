"""Scenes (bifurc.scenes: schema, graph, stages, run): parsing and its errors, the plan, the store (a
second run reuses every stage with identical results, a changed parameter reruns only what
depends on it, a failed run keeps its completed stages), and the shipped scenes."""
import json
import shutil
import tomllib
from pathlib import Path

import pytest

from bifurc.scenes import stages
from bifurc.cli import main
from bifurc.params import RunFailed, RunInterrupted
from bifurc.scenes import SceneError, code_version, load_scene, parse_scene, plan, run_scene

SCENES = Path(__file__).parent.parent / "scenes"
SHIPPED = sorted(SCENES.glob("*.toml"))

# a tiny coarse scene: a steady state and a short branch (c_lambda 1600, Re 195 -> 200,
# upper branch, no limit point inside), its folds table and figures
TINY = {"scene": {"name": "tiny", "mesh": "coarse", "results": ["steady", "branch", "folds", "figures"]},
        "parameters": {"c_lambda": 1600.0},
        "steady": {"re": [195.0]},
        "branch": {"re_start": 195.0, "re_stop": 200.0, "ds": 0.5}}


def _scene(**changes):
    data = json.loads(json.dumps(TINY))
    for table, values in changes.items():
        data.setdefault(table, {}).update(values)
    return parse_scene(data, "tiny.toml")


def _quiet(_):
    pass


# ---- parsing


def test_defaults_are_filled_in():
    s = _scene()
    assert s.name == "tiny" and s.mesh == "coarse"
    assert s.tables["parameters"] == {"c_lambda": 1600.0, "p_e": 1.95, "T": 0.0}
    assert s.tables["model"] == {"law": "new", "outlet": "parallel", "wall_mass": 0.0,
                                 "wall_damping": 0.0, "convection": True, "beam": "elastic"}
    assert s.tables["branch"] == {"re_start": 195.0, "re_stop": 200.0, "ds": 0.5}
    assert s.tables["steady"]["re"] == [195.0] and s.tables["stability"]["band"] == [3.0, 4]
    assert parse_scene({**TINY, "steady": {"re": 190}}, "x.toml").tables["steady"]["re"] == [190.0]


@pytest.mark.parametrize("change, expected", [
    ({"bogus": {}}, "unknown table or key 'bogus'; allowed tables: scene, parameters"),
    ({"branch": {"re_strat": 1.0}}, "unknown key 're_strat' in [branch]; allowed: re_start, re_stop, ds"),
    ({"parameters": {"c_lambda": "big"}}, "[parameters] c_lambda: must be a number (> 0), not str"),
    ({"foldcurve": {"max_steps": 2.5}}, "[foldcurve] max_steps: must be an integer (>= 1)"),
    ({"model": {"convection": 1}}, "[model] convection: must be true or false, not int"),
    ({"parameters": {"c_lambda": -3.0}}, "[parameters] c_lambda: must be > 0 (got -3.0)"),
    ({"stability": {"band": [3.0, 0]}}, "[stability] band: must be [omega_max >= 0, targets in [1, 50]]"),
    ({"model": {"law": "newer"}}, "[model] law: must be one of new, old (got 'newer')"),
    ({"model": {"beam": "stiff"}}, "[model] beam: must be one of elastic, rigid (got 'stiff')"),
    ({"scene": {"mesh": "huge"}}, "[scene] mesh: must be one of coarse, medium, fine, dynamic (got 'huge')"),
    ({"scene": {"results": ["branch", "bifurcations"]}},
     "[scene] results: unknown entry 'bifurcations'; allowed: steady, branch, folds, stability, hopf"),
    ({"scene": {"results": ["energy"]}}, "[energy] points is required by the result 'energy'"),
    ({"branch": {"re_stop": 195.0}}, "[branch] re_stop must differ from re_start (both 195)"),
    ({"scene": {"results": ["cycle"]}, "cycle": {"re": 199.0}}, "[cycle] needs periods (>= 1) or t_end (> 0)"),
    ({"energy": {"points": [[200.0, "middle"]]}, "scene": {"results": ["energy"]}},
     "[energy] points: must be a list of [Re > 0, branch] pairs"),
    ({"steady": {"re": [195.0, -1.0]}}, "[steady] re: must be a number > 0 or a list of them"),
])
def test_bad_scenes_get_one_line_naming_the_key(change, expected):
    with pytest.raises(SceneError) as err:
        _scene(**change)
    text = str(err.value)
    assert text.startswith("tiny.toml: ") and expected in text and "\n" not in text


def test_bad_files_on_the_command_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scene]\nresults = ["branch"]\n[branch]\nre_start = 195\nre_stop = "far"\n')
    assert main(["run", str(bad), "--dry-run", "--store", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"bifurc: error: {bad}: [branch] re_stop: must be a number (> 0), not str (got 'far')"
    broken = tmp_path / "broken.toml"
    broken.write_text("[scene\n")
    assert main(["run", str(broken)]) == 2
    assert capsys.readouterr().err.startswith(f"bifurc: error: {broken}: not valid TOML")
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "no such scene file" in capsys.readouterr().err
    good = tmp_path / "good.toml"
    good.write_text('[scene]\nresults = ["steady"]\n[steady]\nre = 190\n')
    assert main(["run", str(good), "--dry-run", "--mesh", "tiny"]) == 2
    assert "--mesh: must be one of coarse, medium, fine, dynamic (got 'tiny')" in capsys.readouterr().err


# ---- the plan


def test_the_plan_follows_the_results(tmp_path):
    s = _scene(scene={"results": ["hopf", "figures"]})
    names = {st.name: st for st in plan(s, tmp_path)}
    assert list(names) == ["branch", "hopf", "figures"]         # hopf needs the branch ...
    assert names["branch"].inputs["stability"]["band"] == [3.0, 4]    # ... with eigenvalues
    assert names["figures"].upstream == ["branch"] and names["figures"].inputs["draw"] == ["diagram"]
    full = {st.name: st for st in plan(_scene(scene={"results": ["steady", "stability", "figures"]}), tmp_path)}
    assert full["figures"].upstream == ["steady", "branch", "stability"]
    assert full["figures"].inputs["draw"] == ["walls", "diagram", "stability"]
    energy = {st.name: st for st in plan(_scene(scene={"results": ["stability", "energy"]},
                                                energy={"points": [[196.0, "upper"]]}), tmp_path)}
    assert list(energy) == ["branch", "stability", "energy"]
    assert energy["energy"].inputs["stability"] == energy["branch"].inputs["stability"] is not None
    folds_only = {st.name: st for st in plan(_scene(scene={"results": ["folds"]}), tmp_path)}
    assert list(folds_only) == ["branch", "folds"] and folds_only["branch"].inputs["stability"] is None
    assert folds_only["branch"].key != names["branch"].key
    again = {st.name: st.key for st in plan(_scene(scene={"results": ["folds"]}), tmp_path)}
    assert again == {k: v.key for k, v in folds_only.items()}
    # one parameter changes the key of every stage it reaches, and only those
    a = {st.name: st.key for st in plan(_scene(), tmp_path)}
    b = {st.name: st.key for st in plan(_scene(steady={"re": [196.0]}), tmp_path)}
    assert [k for k in a if a[k] != b[k]] == ["steady", "figures"]
    c = {st.name: st.key for st in plan(_scene(parameters={"p_e": 2.0}), tmp_path)}
    assert all(a[k] != c[k] for k in a)


def test_the_key_holds_the_lu_backend_and_the_package_versions_not_the_threads(tmp_path, monkeypatch):
    """The store key used to ignore BIFURC_LU and every package version: a result from
    SuperLU or another scikit-fem (another dof numbering of the stored states) was taken
    for the current one.  Both are in the key now; the thread count is not (a run is
    bitwise repeatable per count, and counts agree to the tolerances, bifurc.scenes)."""
    import bifurc.scenes.graph as scenes
    from importlib.metadata import version
    env = scenes.environment()
    assert env["versions"]["scikit-fem"] == version("scikit-fem") and env["lu"] in ("pardiso", "superlu")
    assert set(env["versions"]) == set(scenes.KEY_PACKAGES)
    base = {st.name: st.key for st in plan(_scene(), tmp_path)}
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.setenv("MKL_NUM_THREADS", "7")
    assert {st.name: st.key for st in plan(_scene(), tmp_path)} == base
    other = "superlu" if env["lu"] == "pardiso" else "pardiso"
    monkeypatch.setenv("BIFURC_LU", other)
    lu = {st.name: st.key for st in plan(_scene(), tmp_path)}
    assert all(lu[k] != base[k] for k in base)
    monkeypatch.delenv("BIFURC_LU")
    newer = {**env, "versions": {**env["versions"], "scikit-fem": "99.0"}}
    monkeypatch.setattr(scenes, "environment", lambda: newer)
    assert all(v != base[k] for k, v in {st.name: st.key for st in plan(_scene(), tmp_path)}.items())


def test_dry_run_prints_the_plan_and_computes_nothing(tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text('[scene]\nname = "tiny"\nresults = ["steady", "branch", "folds", "figures"]\n'
                    '[steady]\nre = 195.0\n[branch]\nre_start = 195.0\nre_stop = 200.0\n')
    store = tmp_path / "store"
    assert main(["run", str(path), "--dry-run", "--store", str(store)]) == 0
    out = capsys.readouterr().out.splitlines()
    keys = {st.name: st.key for st in plan(load_scene(path), store)}
    rows = [line.split() for line in out[2:]]
    assert [r[:3] for r in rows] == [[n, "run", k] for n, k in keys.items()]
    assert rows[2][3:] == ["branch"] and rows[3][3:] == ["steady,", "branch"]
    assert not store.exists()


def test_code_version_hashes_the_sources(tmp_path):
    for pkg in ("bifurc", "continuation"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "a.py").write_text("x = 1\n")
    v1 = code_version(tmp_path)
    (tmp_path / "continuation" / "a.py").write_text("x = 2\n")
    from bifurc.scenes import graph
    graph._CODE_VERSION.clear()
    assert code_version(tmp_path) != v1
    assert len(code_version()) == 16


# ---- running: the store


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    return store, run_scene(_scene(), store, log=_quiet)


def test_a_second_run_reuses_every_stage(first_run):
    store, run1 = first_run
    assert [r["action"] for r in run1.records] == ["ran"] * 4
    assert [r["stage"] for r in run1.records] == ["steady", "branch", "folds", "figures"]
    b = run1.results["branch"]
    assert b["stop_reason"] == "reached p_max = 200.0" and run1.results["folds"]["count"] == 0
    assert all(q["branch"] == "upper" for q in b["points"])
    assert run1.results["figures"]["figures"] == ["walls.png", "diagram.png"]
    run2 = run_scene(_scene(), store, log=_quiet)
    assert [r["action"] for r in run2.records] == ["reused"] * 4
    assert run2.results == run1.results
    assert sum(r["seconds"] for r in run2.records) < 1.0


def test_a_changed_parameter_reruns_only_its_stages(first_run, tmp_path):
    store, run1 = first_run
    mine = tmp_path / "store"
    shutil.copytree(store, mine)
    run = run_scene(_scene(steady={"re": [196.0]}), mine, log=_quiet)
    assert {r["stage"]: r["action"] for r in run.records} == {
        "steady": "ran", "branch": "reused", "folds": "reused", "figures": "ran"}
    assert run.results["branch"] == run1.results["branch"]
    # Re 196 lies on the stored branch: the steady stage agrees with the branch's point
    st = run.results["steady"]["states"][0]
    assert st["re"] == 196.0 and st["branch"] == "upper"


@pytest.mark.parametrize("failure, raised", [(RuntimeError("solver broke"), RunFailed),
                                             (KeyboardInterrupt(), RunInterrupted)])
def test_a_failed_run_keeps_its_completed_stages(first_run, tmp_path, monkeypatch, failure, raised):
    """A numerical failure (or Ctrl-C) in a late stage: the stages completed before it, the
    newly computed steady state among them, are stored and reused by the next run."""
    store, run1 = first_run
    mine = tmp_path / "store"
    shutil.copytree(store, mine)
    scene = _scene(steady={"re": [197.0]})                # a new steady stage, the branch reused

    def broken(ctx, st, up):
        raise failure
    monkeypatch.setitem(stages.COMPUTE, "figures", broken)
    with pytest.raises(raised) as err:
        run_scene(scene, mine, log=_quiet)
    assert "the completed stages (steady, branch, folds) are stored in" in str(err.value)
    if raised is RunFailed:
        assert str(err.value).startswith("scene tiny: stage figures: RuntimeError: solver broke; ")
    done = {st.name: st.stored for st in plan(scene, mine)}
    assert done == {"steady": True, "branch": True, "folds": True, "figures": False}
    monkeypatch.undo()
    run = run_scene(scene, mine, log=_quiet)
    assert {r["stage"]: r["action"] for r in run.records} == {
        "steady": "reused", "branch": "reused", "folds": "reused", "figures": "ran"}
    assert run.results["steady"]["states"][0]["re"] == 197.0


def test_run_command_writes_the_outputs(first_run, tmp_path, capsys):
    store, run1 = first_run
    path = tmp_path / "tiny.toml"
    path.write_text('[scene]\nname = "tiny"\nresults = ["steady", "branch", "folds", "figures"]\n'
                    '[steady]\nre = 195.0\n[branch]\nre_start = 195.0\nre_stop = 200.0\nds = 0.5\n')
    out = tmp_path / "out"
    assert main(["run", str(path), "--store", str(store), "--out", str(out),
                 "--json", str(tmp_path / "r.json")]) == 0
    text = capsys.readouterr().out
    assert "ran: none; skipped (stored): steady, branch, folds, figures" in text
    assert {p.name for p in out.iterdir()} == {"steady.json", "branch.json", "folds.json",
                                               "figures.json", "walls.png", "diagram.png", "tables.md",
                                               "states.npz", "branch.npz", "branch.npz.states"}
    assert main(["plot", str(out / "branch.npz"), "--out", str(tmp_path / "b.png")]) == 0
    record = json.loads((tmp_path / "r.json").read_text())
    assert [s["action"] for s in record["stages"]] == ["reused"] * 4


def test_effect_switches_reach_the_channel(tmp_path):
    """convection = false (Stokes flow) and beam = "rigid" are passed to Channel only when they
    differ from the defaults.  Rigid Stokes channel, Poiseuille at unit flux: pressure
    gradient -12/Re, so P = D = 480/Re and p_mid = 12 (Ld + L/2)/Re = 1.95 at Re = 200
    (docs/REFERENCE.md, sanity checks)."""
    rigid = _scene(scene={"results": ["steady"]}, steady={"re": [200.0]},
                   model={"convection": False, "beam": "rigid"})
    try:
        run = run_scene(rigid, tmp_path, log=_quiet)
    except TypeError as err:
        if "convection" not in str(err) and "beam" not in str(err):
            raise
        pytest.skip("Channel does not take convection= / beam= yet (issue 12 parts 1-2); remove at the merge")
    st = run.results["steady"]["states"][0]
    assert st["energy"]["P"] == pytest.approx(480 / 200, rel=1e-9)
    assert st["energy"]["D"] == pytest.approx(480 / 200, rel=1e-9)
    assert st["observables"]["p_mid"] == pytest.approx(12 * 32.5 / 200, rel=1e-9)
    assert st["observables"]["y_min"] == st["observables"]["y_max"] == 1.0
    # the elastic wall: the Stokes state is another state than the Navier-Stokes one
    stokes = run_scene(_scene(scene={"results": ["steady"]}, model={"convection": False}), tmp_path,
                       log=_quiet).results["steady"]["states"][0]
    navier = run_scene(_scene(scene={"results": ["steady"]}), tmp_path, log=_quiet).results["steady"]["states"][0]
    assert stokes["newton"]["residual"] < 1e-9 and navier["newton"]["residual"] < 1e-9
    assert abs(stokes["observables"]["y_max"] - navier["observables"]["y_max"]) > 1e-2


# ---- the shipped scenes


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenes_parse_and_plan(path, tmp_path):
    with open(path, "rb") as f:
        tomllib.load(f)
    scene = load_scene(path, mesh="coarse")
    names = [st.name for st in plan(scene, tmp_path)]
    assert names and names[-1] == "figures"


# The coarse machinery tests of the scenes whose dynamics stand on the resolved level: the
# same stages on coarse, in the window of the coarse Hopf mode (Re 429.83, omega 0.914: an
# under-resolution mode, a COARSE-MESH PROPERTY, bifurc.resolution).
COARSE_WINDOWS = {
    "c100_hopf_cycle": {"branch": {"re_start": 420.0, "re_stop": 440.0, "ds": 1.0},
                        "stability": {"band": [1.5, 3]},
                        # the start along the coarse mode (the shipped omega 3.174 is the resolved one)
                        "cycle": {"re": 432.0, "dt": 0.05, "t_end": 35.0, "omega": 0.914, "band": [1.5, 3]}},
    "overview": {"neutral": {"re_start": 420.0, "re_stop": 440.0, "c_lambda_range": [80.0, 130.0],
                             "re_max": 1000.0, "band": [1.5, 3], "backend": "arpack", "zero_hopf": False}},
}


def shipped_on_coarse(path):
    """The shipped scene on coarse, in its coarse machinery window where it has one."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    for table, keys in COARSE_WINDOWS.get(path.stem, {}).items():
        data.setdefault(table, {}).update(keys)
    return parse_scene(data, str(path), mesh="coarse")


def test_the_shipped_dynamics_stand_on_the_resolved_level():
    """c100 and the overview's neutral curve run on `dynamic` (issue 24); --mesh coarse moves
    every stage, stage meshes included."""
    from bifurc.resolution import RESOLVED_LEVELS
    c100 = load_scene(SCENES / "c100_hopf_cycle.toml")
    assert c100.mesh in RESOLVED_LEVELS and c100.tables["cycle"]["mesh"] == c100.mesh
    overview = load_scene(SCENES / "overview.toml")
    assert overview.tables["neutral"]["mesh"] in RESOLVED_LEVELS and overview.tables["foldcurve"]["mesh"] == "coarse"
    assert overview.mesh_text() == "coarse (neutral: dynamic)"
    assert load_scene(SCENES / "overview.toml", mesh="coarse").tables["neutral"]["mesh"] == "coarse"


def test_a_stage_mesh_changes_only_that_stages_key(tmp_path):
    data = {"scene": {"name": "two", "mesh": "coarse", "results": ["foldcurve", "neutral", "figures"]},
            "parameters": {"c_lambda": 100.0}, "foldcurve": {"c_lambda_stop": 200.0},
            "neutral": {"re_start": 420.0, "re_stop": 440.0}}
    a = {st.name: st for st in plan(parse_scene(data, "two.toml"), tmp_path)}
    data["neutral"]["mesh"] = "dynamic"
    b = {st.name: st for st in plan(parse_scene(data, "two.toml"), tmp_path)}
    assert a["neutral"].inputs["mesh"] == "coarse" and b["neutral"].inputs["mesh"] == "dynamic"
    assert a["foldcurve"].key == b["foldcurve"].key and a["neutral"].key != b["neutral"].key
    with pytest.raises(SceneError, match=r"\[neutral\] mesh: must be one of coarse, medium, fine, dynamic"):
        parse_scene({**data, "neutral": {**data["neutral"], "mesh": "huge"}}, "two.toml")


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scene_runs_on_coarse_and_then_reuses(path, tmp_path):
    scene = shipped_on_coarse(path)
    run1 = run_scene(scene, tmp_path, log=_quiet)
    assert all(r["action"] == "ran" for r in run1.records)
    run2 = run_scene(scene, tmp_path, log=_quiet)
    assert all(r["action"] == "reused" for r in run2.records) and run2.results == run1.results
    if scene.name == "c1600_diagram":            # docs/REFERENCE.md: our converged folds 202.323 / 201.854
        folds = sorted(f["re"] for f in run1.results["folds"]["folds"])
        assert folds == [pytest.approx(201.854, abs=0.01), pytest.approx(202.323, abs=0.01)]
    if scene.name == "c100_hopf_cycle":          # the coarse Hopf point (a coarse-mesh property)
        h = run1.results["hopf"]["hopf"][0]
        assert h["re"] == pytest.approx(429.832601, abs=1e-3) and h["omega"] == pytest.approx(0.914448, abs=1e-4)
        # the time integration from the eigenvector grows at the Hopf period 2 pi / omega
        assert run1.results["cycle"]["period"] == pytest.approx(2 * 3.141592653589793 / h["omega"], rel=0.02)
    if scene.name == "overview":                 # the curves pass through the one-parameter points
        fold = run1.results["foldcurve"]
        assert len(fold["fold_check"]) == 2 and all(c["difference"] < 1e-5 for c in fold["fold_check"])
        assert [sp["name"] for sp in fold["special_points"]].count("cusp") == 1
        neutral = run1.results["neutral"]
        assert all(c["points"][0]["re"] == pytest.approx(neutral["hopf"][0]["re"], abs=1e-4)
                   for c in neutral["curves"])


TINY_TOML = ('[scene]\nname = "tiny"\nresults = ["steady", "branch", "folds", "figures"]\n'
             '[steady]\nre = 195.0\n[branch]\nre_start = 195.0\nre_stop = 200.0\nds = 0.5\n')


@pytest.mark.slow
def test_a_killed_process_keeps_its_stages_and_resumes_the_branch(first_run, tmp_path):
    """SIGKILL of `bifurc run` while the branch is traced: the steady stage is stored, the
    branch stage is not; the next run reuses the one and resumes the other from its file,
    to the same end point as the uninterrupted run."""
    import os
    import subprocess
    import sys
    import time
    path, store = tmp_path / "tiny.toml", tmp_path / "store"
    path.write_text(TINY_TOML)
    proc = subprocess.Popen([sys.executable, "-m", "bifurc", "run", str(path), "--store", str(store),
                             "--out", str(tmp_path / "out")], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, cwd=Path(__file__).parent.parent,
                            env={**os.environ, "PYTHONPATH": str(Path(__file__).parent.parent)})
    t0 = time.time()
    while not list(store.glob("branch-*/branch.npz")) and time.time() - t0 < 600 and proc.poll() is None:
        time.sleep(0.2)
    proc.kill()
    proc.wait()
    stored = {st.name: st.stored for st in plan(load_scene(path), store)}
    assert stored == {"steady": True, "branch": False, "folds": False, "figures": False}
    run = run_scene(load_scene(path), store, log=_quiet)
    assert [r["action"] for r in run.records] == ["reused", "ran", "ran", "ran"]
    ours, theirs = run.results["branch"]["points"][-1], first_run[1].results["branch"]["points"][-1]
    assert ours["re"] == theirs["re"] == 200.0
    assert ours["y_max"] == pytest.approx(theirs["y_max"], abs=1e-9)


@pytest.mark.slow
def test_paper_writes_figures_tables_and_report(tmp_path, capsys):
    """`bifurc paper` on coarse: both diagrams, their tables and the report with the folds
    beside the published and our converged values (docs/REFERENCE.md: 202.323 / 201.854)."""
    out = tmp_path / "paper"
    assert main(["paper", "--mesh", "coarse", "--plane", "--store", str(tmp_path / "store"), "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "## The Re - c_lambda plane" in report and (out / "overview" / "plane.png").exists()
    assert "| upper limit point Re | 202.32" in report and "| lower limit point Re | 201.85" in report
    for name in ("c1600_diagram", "c500_diagram"):
        assert {"diagram.png", "stability.png", "tables.md", "energy.json"} <= {p.name for p in (out / name).iterdir()}


def test_the_reports_plane_section_names_meshes_cusp_curves_and_codim2_points():
    from types import SimpleNamespace
    from bifurc.scenes.paper import plane_lines
    scene = load_scene(SCENES / "overview.toml")
    results = {"foldcurve": {"special_points": [{"kind": "cusp", "re": 201.5255, "c_lambda": 3222.57}]},
               "neutral": {"hopf": [{"re": 484.2237, "omega": 3.1738, "c_lambda": 100.0}],
                           "curves": [{"points": [{"re": 484.2, "c_lambda": 100.0}, {"re": 483.0, "c_lambda": 120.0},
                                                  {"re": 490.0, "c_lambda": 300.0}], "stop_reason": "p_max"}],
                           "special_points": [{"kind": "double_hopf", "re": 486.1, "c_lambda": 150.0},
                                              {"kind": "fold", "re": 1.0, "c_lambda": 1.0}],
                           "resolution": {"note": None}}}
    text = "\n".join(plane_lines(SimpleNamespace(scene=scene, results=results)))
    assert "Fold curves on coarse, neutral curves on dynamic." in text
    assert "Cusp (ours): c_lambda 3222.57, Re 201.5255; converged (docs/REFERENCE.md): c_lambda 3221.97" in text
    assert "c_lambda 100, Re 484.2237 (omega 3.1738)" in text
    assert "| 0 | 3 | 100 - 300 | 483.0000 - 490.0000 | 483.0000 (120) | p_max |" in text
    assert "double_hopf (Re 486.1000, c_lambda 150.0000)" in text and "fold (" not in text
