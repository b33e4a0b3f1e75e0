"""Branch files: saved after every point, loaded back identically, resumed after a crash."""
import numpy as np
import pytest
import scipy.sparse as sp

from continuation import Branch, ContinuationParameters, Event, FunctionProblem, continuation


class Chain:
    """R_i = u_i^3 - u_i - s_i p + 0.1 (u_{i-1} - 2 u_i + u_{i+1}) (u_0 = u_{n+1} = 0), n = 20:
    weakly coupled bistable cells; the branch snakes, a cell switching at each pair of folds.
    The weights s_i = 1 + 0.1 i / n break the mirror symmetry, which would otherwise make
    the two end cells switch together (a double fold)."""

    def __init__(self, n=20):
        self.n = n
        self.D = 0.1 * sp.diags([np.ones(n - 1), -2 * np.ones(n), np.ones(n - 1)], [-1, 0, 1],
                                format="csr")
        self.s = 1 + 0.1 * np.arange(1, n + 1) / n
        self.fail_after_arming = None      # exception to raise on the next residual call

    def residual(self, u, p):
        if self.fail_after_arming is not None:
            raise self.fail_after_arming
        return u**3 - u - self.s * p + self.D @ u

    def jacobian(self, u, p):
        return (sp.diags(3 * u**2 - 1) + self.D).tocsr()

    def dparam(self, u, p):
        return -self.s

    def second_derivative(self, u, p, du, dp):
        return sp.diags(6 * u * du).tocsr(), np.zeros(self.n)

    def observables(self, u, p):
        return {"u_min": float(u.min()), "u_max": float(u.max())}


def chain_start(problem):
    return np.full(problem.n, -1.3), -1.0


def params(path=None, **changes):
    p = ContinuationParameters(ds=0.05, ds_max=0.25, p_max=1.0, max_steps=45,
                               save_path=None if path is None else str(path),
                               store_states=3, store_tangents=True)
    return p.replace(**changes)


def mid_event():
    return Event("p=0", lambda u, p, t: p)


def assert_same_branch(a: Branch, b: Branch, exact_statistics=True):
    np.testing.assert_allclose(a.p, b.p, rtol=0, atol=1e-13)
    assert a.step_sizes == pytest.approx(b.step_sizes, abs=1e-13)
    assert a.newton_iterations == b.newton_iterations
    assert a.tangent_params == pytest.approx(b.tangent_params, abs=1e-12)
    assert sorted(a.observables) == sorted(b.observables)
    for name in a.observables:
        np.testing.assert_allclose(a.observable(name), b.observable(name), atol=1e-12)
    assert sorted(a.states) == sorted(b.states) and sorted(a.tangents) == sorted(b.tangents)
    for i in a.states:
        np.testing.assert_allclose(a.states[i], b.states[i], atol=1e-12)
        np.testing.assert_allclose(a.tangents[i], b.tangents[i], atol=1e-12)
    assert len(a.special_points) == len(b.special_points)
    for x, y in zip(a.special_points, b.special_points):
        assert (x.kind, x.name, x.index) == (y.kind, y.name, y.index)
        assert x.param == pytest.approx(y.param, abs=1e-13) and x.s == pytest.approx(y.s, abs=1e-12)
        np.testing.assert_allclose(x.state, y.state, atol=1e-12)
    assert a.stop_reason == b.stop_reason
    if exact_statistics:
        assert a.statistics == b.statistics


def test_save_load_round_trip_and_saved_after_every_point(tmp_path):
    path = tmp_path / "branch.npz"
    on_disk = []

    def check_file(branch):
        on_disk.append(len(Branch.load(path)) == len(branch))
    problem = Chain()
    u0, p0 = chain_start(problem)
    branch = continuation(problem, u0, p0, params(path), events=[mid_event()], callback=check_file)
    assert all(on_disk) and len(on_disk) == len(branch) - 1
    loaded = Branch.load(path)
    assert_same_branch(branch, loaded)
    assert loaded.settings == branch.settings
    assert ContinuationParameters.from_dict(loaded.settings["parameters"]) == params(path)
    # both folds and every crossing of p = 0 within the 45 steps (how far 45 steps reach
    # depends on the corrector's step control: 2 crossings with full Newton, 3 with chord)
    crossings = branch.special(name="p=0")
    assert len(branch.folds) == 2 and len(crossings) >= 2
    assert all(abs(sp.param) < 1e-8 for sp in crossings)
    for fold in branch.folds:       # array data of special points survive the round trip
        x = [sp for sp in loaded.folds if sp.index == fold.index][0]
        np.testing.assert_array_equal(x.data["null_vector"], fold.data["null_vector"])
        assert x.data["method"] == fold.data["method"]
    assert sorted(branch.states) == list(range(0, len(branch), 3))
    assert not list(tmp_path.glob("*.tmp*"))          # temporary files were moved into place


@pytest.mark.parametrize("predictor", ["tangent", "secant"])
@pytest.mark.parametrize("exception", [RuntimeError("solver crashed"), KeyboardInterrupt()])
def test_resume_after_interruption_gives_the_uninterrupted_branch(tmp_path, predictor, exception):
    problem = Chain()
    u0, p0 = chain_start(problem)
    reference = continuation(problem, u0, p0, params(predictor=predictor), events=[mid_event()])
    assert reference.stop_reason == "max_steps = 45 reached" and len(reference.folds) == 2

    path = tmp_path / "run.npz"
    k = 17          # interrupt inside the problem after k accepted steps (past the first fold)

    def arm(branch):
        if len(branch) == k + 1:
            problem.fail_after_arming = exception
    with pytest.raises(type(exception)):
        continuation(problem, u0, p0, params(path, predictor=predictor), events=[mid_event()],
                     callback=arm)
    partial = Branch.load(path)
    assert len(partial) == k + 1
    assert partial.stop_reason.startswith(f"interrupted: {type(exception).__name__}")
    np.testing.assert_allclose(partial.p, reference.p[: k + 1], atol=1e-13)

    problem.fail_after_arming = None
    resumed = continuation(problem, resume=path, events=[mid_event()])
    assert_same_branch(reference, resumed, exact_statistics=False)
    assert resumed.statistics["accepted_steps"] == reference.statistics["accepted_steps"]
    assert_same_branch(resumed, Branch.load(path))


def test_a_copy_resumed_elsewhere_leaves_the_original_alone(tmp_path):
    """The saved settings name the path the run started with; resuming a copy writes the
    copy (the original's bytes unchanged), and the copy ends as the uninterrupted branch."""
    import shutil
    problem = Chain()
    u0, p0 = chain_start(problem)
    reference = continuation(problem, u0, p0, params(), events=[mid_event()])
    original = tmp_path / "run.npz"

    def arm(branch):
        if len(branch) == 11:
            problem.fail_after_arming = RuntimeError("solver crashed")
    with pytest.raises(RuntimeError):
        continuation(problem, u0, p0, params(original), events=[mid_event()], callback=arm)
    problem.fail_after_arming = None
    copy = tmp_path / "elsewhere" / "copy.npz"
    copy.parent.mkdir()
    shutil.copy(original, copy)
    states = tmp_path / "run.npz.states"
    if states.exists():                      # a branch file and its states go together
        shutil.copy(states, str(copy) + ".states")
    before = original.read_bytes(), states.read_bytes() if states.exists() else None
    resumed = continuation(problem, resume=copy, events=[mid_event()])
    assert (original.read_bytes(), states.read_bytes() if states.exists() else None) == before
    assert_same_branch(reference, resumed, exact_statistics=False)
    assert_same_branch(resumed, Branch.load(copy))


def test_resume_after_a_hard_kill_gives_the_uninterrupted_branch(tmp_path):
    """A killed process leaves its last checkpoint with stop_reason "running": resuming it
    continues (it used to return the partial branch as finished)."""
    import shutil
    problem = Chain()
    u0, p0 = chain_start(problem)
    reference = continuation(problem, u0, p0, params(), events=[mid_event()])
    path, killed = tmp_path / "run.npz", tmp_path / "killed.npz"

    def snapshot(branch):               # the files as a SIGKILL after 18 points leaves them
        if len(branch) == 18:
            shutil.copy(path, killed)
            shutil.copy(f"{path}.states", f"{killed}.states")
    continuation(problem, u0, p0, params(path), events=[mid_event()], callback=snapshot)
    partial = Branch.load(killed)
    assert partial.stop_reason == "running" and 0 < len(partial) <= 18
    resumed = continuation(problem, resume=killed, events=[mid_event()])
    assert_same_branch(reference, resumed, exact_statistics=False)


def test_resume_of_a_finished_branch(tmp_path):
    path = tmp_path / "short.npz"
    problem = Chain()
    u0, p0 = chain_start(problem)
    short = continuation(problem, u0, p0, params(path, max_steps=10))
    assert short.stop_reason == "max_steps = 10 reached" and len(short) == 11
    # Same settings: nothing to do, the branch comes back unchanged.
    assert_same_branch(short, continuation(problem, resume=path))
    # New settings extend it, exactly as a run with those settings from the start.
    full = continuation(problem, u0, p0, params())
    longer = continuation(problem, resume=path, params=params(path))
    assert_same_branch(full, longer, exact_statistics=False)


def test_snaking_branch_folds_alternate():
    """A long run on the snake: folds alternate between the two fold lines, every point
    solves the equations, and all folds are refined."""
    problem = Chain()
    u0, p0 = chain_start(problem)
    branch = continuation(problem, u0, p0, params(max_steps=300, store_states="all"))
    folds = np.array([f.param for f in branch.folds])
    assert len(folds) >= 10
    assert np.all((folds[:-1] > 0) != (folds[1:] > 0))
    assert all(f.data["method"] == "minimally augmented Newton" for f in branch.folds)
    for i, u in branch.states.items():
        assert np.abs(problem.residual(u, branch.params[i])).max() < 1e-9


def test_interrupted_start_and_missing_methods():
    with pytest.raises(TypeError, match="jacobian"):
        FunctionProblem(lambda u, p: u, None, None)

    class NoJacobian:
        def residual(self, u, p):
            return u
    with pytest.raises(TypeError, match="jacobian"):
        continuation(NoJacobian(), np.zeros(1), 0.0)
    bad_start = FunctionProblem(lambda u, p: u**2 + 1.0, lambda u, p: 2 * u, lambda u, p: np.zeros(1))
    from continuation import ContinuationError
    with pytest.raises(ContinuationError, match="did not converge"):
        continuation(bad_start, np.array([0.3]), 0.0)


def _grow(path, n_points, size, rng):
    """A branch of n_points, each with a state and tangent of `size`, saved after every point
    as the engine does; returns (npz bytes, states-file bytes) after each save."""
    b, sizes = Branch(), []
    for i in range(n_points):
        b.add_point(0.1 * i, {"x": float(i)}, 0.1, 2, 1.0, state=rng.standard_normal(size),
                    tangent=rng.standard_normal(size))
        b.resume = {"u": b.states[i], "p": 0.1 * i}
        b.save(path)
        sizes.append((path.stat().st_size, path.with_name(path.name + ".states").stat().st_size))
    return b, sizes


def test_a_branch_that_stores_every_state_writes_each_state_once(tmp_path):
    """A branch storing every state used to rewrite all of them after each point: O(N^2) I/O
    (a 200-point medium Hopf curve, 174k unknowns a point, would write 28 GB in all).  The
    states now go to the append-only PATH.states: each save appends exactly the new point's
    state and tangent, and the .npz grows by a few bytes a point (the columns, the states'
    offsets)."""
    path, size, n = tmp_path / "b.npz", 5000, 200
    b, sizes = _grow(path, n, size, np.random.default_rng(1))
    grow_npz = np.diff([s[0] for s in sizes])
    grow_states = np.diff([s[1] for s in sizes])
    assert np.all(grow_states == 2 * size * 8)                 # one state and one tangent
    assert grow_npz.max() < 200                                 # bytes a point, not a state
    assert sizes[-1][0] < 0.01 * sizes[-1][1]
    loaded = Branch.load(path)
    assert sorted(loaded.states) == list(range(n)) and sorted(loaded.tangents) == list(range(n))
    for i in (0, 99, 199):
        np.testing.assert_array_equal(loaded.states[i], b.states[i])
        np.testing.assert_array_equal(loaded.tangents[i], b.tangents[i])


def test_an_append_cut_short_is_ignored_and_a_missing_states_file_named(tmp_path):
    """A kill during the append leaves bytes past the length the .npz records: the branch
    loads as saved, and the next save cuts them off and appends after the valid ones.  A
    .npz without its states file says so by name."""
    path = tmp_path / "b.npz"
    rng = np.random.default_rng(2)
    b, _ = _grow(path, 5, 100, rng)
    states = tmp_path / "b.npz.states"
    valid = states.stat().st_size
    with open(states, "ab") as f:
        f.write(b"half a state")
    loaded = Branch.load(path)
    assert sorted(loaded.states) == list(range(5))
    loaded.add_point(0.5, {"x": 5.0}, 0.1, 2, 1.0, state=np.full(100, 7.0), tangent=np.zeros(100))
    loaded.save(path)
    assert states.stat().st_size == valid + 2 * 100 * 8
    again = Branch.load(path)
    np.testing.assert_array_equal(again.states[5], np.full(100, 7.0))
    np.testing.assert_array_equal(again.states[3], b.states[3])
    states.unlink()
    with pytest.raises(ValueError, match="states file .*b.npz.states is missing"):
        Branch.load(path)


def test_a_format_1_branch_file_is_still_read(tmp_path):
    """Files written before PATH.states (format 1: the states inside the .npz) load as they were."""
    import json
    path = tmp_path / "old.npz"
    meta = dict(format_version=1, observable_names=["x"], settings={}, stop_reason="done",
                statistics={}, special_points=[], resume={"p": 0.1}, resume_arrays=[])
    np.savez(path, params=np.array([0.0, 0.1]), step_sizes=np.array([0.0, 0.1]),
             newton_iterations=np.array([0, 2]), tangent_params=np.array([1.0, 1.0]),
             observable_0=np.array([0.0, 1.0]), states_index=np.array([1]), states=np.ones((1, 3)),
             tangents_index=np.array([], dtype=np.int64), meta=np.array(json.dumps(meta)))
    b = Branch.load(path)
    assert b.params == [0.0, 0.1] and list(b.states) == [1] and b.tangents == {}
    np.testing.assert_array_equal(b.states[1], np.ones(3))
