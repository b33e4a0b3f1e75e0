"""Sharp edges (issue 29): cases where bifurc used to return a wrong answer that looked right,
or could lose work, each with the behaviour that replaced it."""
import numpy as np
import pytest


def test_second_derivative_refuses_an_assembly_that_comes_back_real(coarse):
    """ChannelProblem.second_derivative is a complex step: a model assembly that returns a
    real matrix for a complex state has dropped the derivative.  It used to return zeros
    (a second derivative of 0 that looks like a linear problem); now it raises.  The real
    model keeps its exact derivative (tests/test_jacobians.py checks it by Taylor tests)."""
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    par = make_parameters(re=50.0, c_lambda=1600.0)
    pb = ChannelProblem(coarse, par)
    st = coarse.with_parameters(par).steady()
    du = np.random.default_rng(0).standard_normal(st.U.size)
    dJ, dRp = pb.second_derivative(st.U, 50.0, du, 1.0)
    assert abs(dJ).sum() > 0 and np.abs(dRp).sum() > 0

    class RealJacobian:
        def __init__(self, model):
            self.model = model

        def __getattr__(self, name):
            return getattr(self.model, name)

        def jacobian(self, U, Udot, par):
            return self.model.jacobian(U, Udot, par).real

    pb.model = RealJacobian(pb.model)
    with pytest.raises(TypeError, match="jacobian came back real"):
        pb.second_derivative(st.U, 50.0, du, 1.0)


TINY_SCENE = ('[scene]\nname = "tiny"\nresults = ["steady", "branch"]\n'
              '[steady]\nre = 195.0\n[branch]\nre_start = 195.0\nre_stop = 196.0\nds = 0.5\n')


def test_a_branch_stage_moves_an_unreadable_file_aside_and_keeps_a_readable_one(tmp_path, monkeypatch):
    """bifurc/stages.py (now bifurc/scenes/stages.py) used to delete the branch checkpoint on any ValueError of the resume.
    Now a file that cannot be read at all is moved aside (branch.npz.bad) and the branch
    traced again; a readable file whose resume fails stays where it is, and the error is the
    run's."""
    from bifurc.scenes import parse_scene, plan, run_scene, stages
    import tomllib
    scene = parse_scene(tomllib.loads(TINY_SCENE))
    store = tmp_path / "store"
    folder = [st for st in plan(scene, store) if st.name == "branch"][0].folder
    folder.mkdir(parents=True)
    (folder / "branch.npz").write_bytes(b"cut short by a kill")
    run = run_scene(scene, store, log=lambda _: None)
    assert run.results["branch"]["points"][-1]["re"] == 196.0
    assert (folder / "branch.npz.bad").read_bytes() == b"cut short by a kill"

    # a readable, unfinished branch file whose resume raises: kept, and the error raised
    import shutil
    for name in ("branch.npz", "branch.npz.states"):     # a branch file and its states
        shutil.copy(folder / name, tmp_path / name)
    shutil.rmtree(store)
    folder.mkdir(parents=True)
    for name in ("branch.npz", "branch.npz.states"):
        shutil.copy(tmp_path / name, folder / name)
    def failing(*args, **kw):          # the stage resumes through bifurc.resume
        raise ValueError("a resume that fails for another reason")
    monkeypatch.setattr(stages, "resume", failing)
    with pytest.raises(ValueError, match="another reason"):
        run_scene(scene, store, log=lambda _: None)
    assert (folder / "branch.npz").exists() and not (folder / "branch.npz.bad").exists()


@pytest.mark.parametrize("c_kappa", [None, 0.02])
def test_every_model_parameter_survives_a_branch_file(coarse, tmp_path, c_kappa):
    """A branch file's metadata rebuilds the same ModelParameters, an explicit bending
    stiffness c_kappa included (parameters_from_info used to drop it, so a resumed run with
    c_kappa = 0.02 continued with h^2/12 c_lambda = 0.0133 instead), and with c_kappa left to
    follow c_lambda it still follows it."""
    from bifurc.branches import problem_from_metadata, trace_branch
    from bifurc.params import make_parameters
    from continuation import Branch
    par = make_parameters(re=50.0, c_lambda=1600.0, p_e=1.9, T=0.1, h=0.01, c_kappa=c_kappa,
                          law="old", outlet="traction-free", wall_damping=0.3)
    path = tmp_path / "b.npz"
    trace_branch(coarse, par, 50.0, 51.0, ds=0.5, out=str(path))
    _, problem = problem_from_metadata(Branch.load(str(path)).settings["metadata"], channel=coarse)
    assert problem.base == par
    assert problem.base.dck_dclambda == (par.h ** 2 / 12 if c_kappa is None else 0.0)


def test_every_channel_option_survives_a_branch_file_and_a_result_json(tmp_path):
    """A branch file named only its mesh level, and a resume rebuilt Channel(level): a trace
    on Ld = 20 ("coarse(Ld=20)") could not be resumed at all, and one with a wall mass lost
    its wall-velocity unknowns.  Every file now stores the channel's spec (level, scale,
    counts, Ld, effects) and bifurc.channel.channel_of rebuilds the same channel from a
    branch file's metadata and from a result's mesh_info."""
    from bifurc.branches import problem_from_metadata, trace_branch
    from bifurc import Channel
    from bifurc.channel import channel_of
    from bifurc.params import make_parameters
    from continuation import Branch
    ch = Channel("coarse", Ld=20.0, wall_inertia=True)
    par = make_parameters(re=50.0, c_lambda=1600.0, c_kappa=0.02, wall_mass=0.5, wall_damping=0.3)
    path = tmp_path / "b.npz"
    trace_branch(ch, par, 50.0, 51.0, ds=0.5, out=str(path))
    meta = Branch.load(str(path)).settings["metadata"]
    again, problem = problem_from_metadata(meta)
    assert again.spec == ch.spec and again.level == "coarse(Ld=20)" == ch.level
    assert again.model.n == ch.model.n and again.geometry == ch.geometry
    assert problem.base == par
    resumed = trace_branch(None, None, None, None, resume=str(path))
    assert len(resumed) >= 2
    assert channel_of({"mesh": ch.mesh_info()}["mesh"]).spec == ch.spec
    assert channel_of({"mesh": "coarse"}, par).model.n == Channel("coarse", wall_inertia=True).model.n


def test_re_outside_the_steady_models_range_is_refused_at_once(tmp_path, monkeypatch, capsys):
    """`bifurc steady --re 1e7 --c-lambda 10` stepped for more than 15 minutes (natural
    continuation moves at most 50 in Re per step) and printed no sign of how far it had to
    go.  Now an Re beyond bifurc.params.RE_MAX is refused in one line naming the range, the
    reason and the override, before any mesh or state is built; the same for the Re bounds
    of branch and curve runs, which then write no file."""
    import time
    from bifurc.cli import main
    from bifurc.params import RE_MAX, ParameterError, make_parameters
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    assert main(["steady", "--re", "1e7", "--c-lambda", "10", "--mesh", "coarse"]) == 2
    assert time.perf_counter() - t0 < 60
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert f"re = 1e+07 lies outside the steady model's range 0 < Re <= {RE_MAX:g}" in err
    assert "--outside-range" in err and "laminar" in err
    for args, name in ((["branch", "--re-start", "190", "--re-stop", "2500"], "re stop"),
                       (["stability", "--re", "3000"], "re"),
                       (["neutral", "--c-lambda", "100", "--re-start", "420", "--re-stop", "440",
                         "--re-max", "3000"], "re_max")):
        assert main(args) == 2
        assert f"{name} = " in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="outside the steady model's range"):
        make_parameters(re=RE_MAX * 1.01)
    assert make_parameters(re=1e7, outside_range=True).re == 1e7


def test_a_path_to_a_steady_state_reports_its_progress(tmp_path, monkeypatch, capsys):
    """Every leg of the path from low Re says where it is against its target (first step,
    then every PROGRESS_SECONDS), so a long path shows how far it has to go; a path
    that settles that the state does not exist (the upper branch ends before Re 300 at
    c_lambda 100) says so and saves nothing."""
    from bifurc.cli import main
    monkeypatch.chdir(tmp_path)
    assert main(["steady", "--re", "300", "--c-lambda", "100", "--branch", "upper"]) == 2
    err = capsys.readouterr().err
    assert "natural continuation in Re: Re = 50 (target 300), 0 steps" not in err   # first step on
    assert "natural continuation in Re: Re = " in err and "(target 300), 1 steps" in err
    assert "arclength in Re: Re = " in err
    assert "the upper branch ends at the limit point Re = 208." in err
    assert list(tmp_path.iterdir()) == []


def test_a_path_that_gives_up_saves_its_last_state(coarse, tmp_path, monkeypatch):
    """A path that stops before its target (here the arclength leg through the limit points,
    allowed 3 steps) keeps the state it reached: the command saves it beside --json and the
    message names the file."""
    import bifurc.reach as reach
    from bifurc.cli import main
    import bifurc
    from bifurc.storage import read_npz
    monkeypatch.chdir(tmp_path)
    real = reach.ContinuationParameters

    def no_arclength(**kw):             # the arclength leg stops after 3 steps
        if kw.get("method", "arclength") != "natural":
            kw.update(max_steps=3)
        return real(**kw)
    monkeypatch.setattr(reach, "ContinuationParameters", no_arclength)
    out = tmp_path / "s.json"
    assert main(["steady", "--re", "300", "--c-lambda", "100", "--json", str(out)]) == 2
    saved = tmp_path / "s_last.npz"
    info, arrays = read_npz(saved)
    assert info["params"]["c_lambda"] == 100 and 208 < info["params"]["re"] < 300
    assert arrays["U"].size == coarse.model.n and info["mesh"]["level"] == "coarse"
    assert "max_steps = 3 reached" in info["error"]
    last = bifurc.load(saved)             # a state of the path, at its own parameters
    assert last.par.re == info["params"]["re"] and np.array_equal(last.U, arrays["U"])


# The two folds at c_lambda 3100 and 3200 (coarse) as the ends of the fold curves continued
# from c_lambda = 3000, where a trace sees them 1.4e-2 apart in Re: `bifurc foldcurve
# --c-lambda-start 3000 --c-lambda-stop 3100 (3200) --re-start 201 --re-stop 202.5`, the
# minimally augmented two-parameter system, independent of a trace at 3100 or 3200.
FOLDS_FROM_THE_FOLD_CURVE = {3100.0: (201.55529998254886, 201.5496642536937),
                             3200.0: (201.53058051165632, 201.5301476357756)}


@pytest.mark.parametrize("c_lambda", [3100.0, 3200.0])
def test_a_trace_with_its_default_step_finds_the_close_fold_pair_near_the_cusp(coarse, c_lambda):
    """Near the cusp (c_lambda 3222.57) the folds lie 5.6e-3 (3100) and 4.3e-4 (3200) apart in
    Re.  With its default ds the trace stepped over both, dp/ds > 0 at either end of the step,
    and reported neither folds nor a warning.  The step's Hermite profile of Re(s) turns
    twice there (continuation.events.hidden_fold_pair): the step is refined, and both folds
    are located by the minimally augmented system, to 2e-10 of the fold curve."""
    from bifurc.branches import trace_branch
    from bifurc.params import make_parameters
    b = trace_branch(coarse, make_parameters(re=201.3, c_lambda=c_lambda), 201.3, 201.8)
    assert b.statistics["fold_pair_refinements"] >= 1
    assert all(sp.data["converged"] for sp in b.folds)
    assert [sp.param for sp in b.folds] == pytest.approx(FOLDS_FROM_THE_FOLD_CURVE[c_lambda], abs=1e-9)


def test_orbit_steps_below_the_criticality_study_are_warned(capsys):
    """`orbit --steps N` accepted N = 10 in silence, while N = 20 already gives the wrong
    criticality sign (docs/results.md, "Criticality study").  Below 40 a warning line now
    says so (before any computation: the bad --mesh stops the run after it), and the JSON
    records the level (criticality.reliable_from_steps, checked on a real run in
    test_orbits_channel.py)."""
    from bifurc.cli import main
    from bifurc.orbit_start import CRITICALITY_STEPS, criticality_record
    assert main(["orbit", "--re", "430", "--c-lambda", "100", "--steps", "20", "--mesh", "huge"]) == 2
    err = capsys.readouterr().err
    assert "warning: --steps 20 is below 40" in err and "mesh must be one of" in err
    assert main(["orbit", "--re", "430", "--c-lambda", "100", "--steps", "40", "--mesh", "huge"]) == 2
    assert "warning" not in capsys.readouterr().err
    assert CRITICALITY_STEPS == 40
    assert criticality_record(20) == {"reliable_from_steps": 40, "reliable": False}
