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
    st = coarse.steady(par)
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
    """bifurc/stages.py used to delete the branch checkpoint on any ValueError of the resume.
    Now a file that cannot be read at all is moved aside (branch.npz.bad) and the branch
    traced again; a readable file whose resume fails stays where it is, and the error is the
    run's."""
    from bifurc import branches
    from bifurc.scenes import parse_scene, plan, run_scene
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
    shutil.copy(folder / "branch.npz", tmp_path / "done.npz")
    shutil.rmtree(store)
    folder.mkdir(parents=True)
    shutil.copy(tmp_path / "done.npz", folder / "branch.npz")
    real_trace = branches.trace_branch

    def failing(*args, resume=None, **kw):
        if resume is not None:
            raise ValueError("a resume that fails for another reason")
        return real_trace(*args, **kw)
    monkeypatch.setattr(branches, "trace_branch", failing)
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
