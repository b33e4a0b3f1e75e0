"""A cycle family interrupted and resumed is the uninterrupted family, entry by entry (issue 13:
"a killed run resumed (branch, cycle, orbit, curve) compared entry by entry with an
uninterrupted one"; a failed run keeps everything it computed).

continue_orbits(..., checkpoint=PATH) saves the family's continuation.Branch to PATH after every
accepted point (the engine's checkpoint: the last orbit's U0, T, p and tangent, its multipliers
and phase reference as the solution record), solvers.orbit_branch.load_family reads it back, and
continue_orbits(..., resume=PATH) continues.  The model problems have
dense monodromies (n <= 60) and dense LU, so everything is reproducible and the resumed family
must be bitwise the uninterrupted one: points (p, T, U0, multipliers, amplitude, stability,
arclength), special points (kind, p, T, arclength, brackets, multipliers, the refined orbit)
and the cost counts.  The interruptions: an exception at the first Jacobian of the step after k
points (every k, so one resume lands right before each special point: the fold of the subcritical
Stuart-Landau cycles at mu = -1/4 and the Neimark-Sacker crossing of the two oscillators at
nu = 0, located from a bracket restored from the file), two interruptions in one run, and a
SIGKILL of a subprocess mid-run (at most the point in progress is lost).
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from solvers.orbit_branch import load_family, read_family_branch
from solvers.orbit_events import saved_orbit
from solvers.orbit_family import continue_orbits
from solvers.orbits import solve_orbit
from test_orbits_family_events import TwoOscillators
from test_orbits_hopf_normal_form import StuartLandau

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)

HERE = os.path.dirname(os.path.abspath(__file__))


class Stop(Exception):
    pass


def fold_case():
    """The subcritical Stuart-Landau family through its fold of cycles (tests/test_orbits_family_events)."""
    model = StuartLandau(l3=1.0, l5=-1.0, b3=0.5)
    (q, T, _), _ = model.exact(-0.1)
    start = lambda: solve_orbit(model, np.array([np.sqrt(q), 0.0]), T, -0.1, 50)
    return model, start, dict(p_end=0.0, ds=0.05, ds_max=0.2, direction=-1, max_steps=8)


def ns_case():
    """The product of two oscillators through the Neimark-Sacker crossing at nu = 0."""
    model = TwoOscillators()
    start = lambda: solve_orbit(model, np.array([1.05, 0.0, 0.0, 0.0]), 6.0, -0.3, 60)
    return model, start, dict(p_end=0.3, ds=0.1, ds_max=0.2)


CASES = {"fold": fold_case, "neimark_sacker": ns_case}


class Interrupting:
    """The model, raising Stop at its first Jacobian once `armed()`: the first call of a step
    (solve_orbit starts with a Jacobian), so no work of that step is done and the counts of
    the resumed run add up to the uninterrupted run's."""

    def __init__(self, model, armed):
        self.model, self.armed = model, armed

    def __getattr__(self, name):
        return getattr(self.model, name)

    def jacobian(self, u, udot, p):
        if self.armed():
            raise Stop
        return self.model.jacobian(u, udot, p)


def interrupted(model, start, options, path, after):
    """Run (start: a callable giving the start orbit, or None: resume `path`) with the checkpoint
    `path` until `after` points (the start not counted) are saved, then stop in the next step;
    returns the points of the checkpoint."""
    seen = []
    armed = lambda: os.path.exists(path) and len(seen) >= after
    with pytest.raises(Stop):
        continue_orbits(Interrupting(model, armed), start() if start else None, checkpoint=path,
                        resume=None if start else path, callback=seen.append, **options)
    assert read_family_branch(path).stop_reason.startswith("interrupted: Stop")
    return len(load_family(path).family.points)


def assert_same_family(resumed, reference):
    assert resumed.stop_reason == reference.stop_reason
    assert len(resumed.points) == len(reference.points)
    for a, b in zip(resumed.points, reference.points):
        for name in ("p", "T", "amplitude", "stable", "s", "complete"):
            assert getattr(a, name) == getattr(b, name), name
        assert np.array_equal(a.U0, b.U0) and np.array_equal(a.multipliers, b.multipliers)
    assert len(resumed.special) == len(reference.special)
    for a, b in zip(resumed.special, reference.special):
        assert {k: v for k, v in a.items() if k not in ("orbit", "multipliers")} == \
               {k: v for k, v in b.items() if k not in ("orbit", "multipliers")}
        assert np.array_equal(a.get("multipliers"), b.get("multipliers"))
        assert (a.get("orbit") is None) == (b.get("orbit") is None)
        if a.get("orbit") is not None:
            oa, ob = saved_orbit(a["orbit"]), saved_orbit(b["orbit"])
            assert np.array_equal(oa.U0, ob.U0) and (oa.T, oa.p) == (ob.T, ob.p)
            assert np.array_equal(oa.udot_end, ob.udot_end)
    assert resumed.stats == reference.stats          # no work repeated, none lost


@pytest.mark.parametrize("case", sorted(CASES))
def test_resume_after_every_point_is_the_uninterrupted_family(case, tmp_path):
    model, start, options = CASES[case]()
    reference = continue_orbits(model, start(), **options)
    kinds = [d["kind"] for d in reference.special]
    assert kinds == [case] and reference.special[0]["orbit"] is not None      # a located point
    before = reference.special[0]["between"][0]
    print(f"{case}: {len(reference.points)} points, {kinds[0]} at p = {reference.special[0]['p']:.10f} "
          f"between points {reference.special[0]['between']}")
    sizes = []
    for k in range(len(reference.points) - 1):
        path = tmp_path / f"{case}_{k}.npz"
        assert interrupted(model, start, options, path, k) == k + 1
        saved = load_family(path)
        sizes.append(os.path.getsize(path) + os.path.getsize(f"{path}.states"))
        assert len(saved.family.points) == k + 1 and saved.extra == {} and saved.metadata == {}
        assert len(saved.family.special) == (1 if k > before else 0)
        if k == before:                    # the crossing lies in the next step: bracket from the file
            last = read_family_branch(path).resume
            assert np.array_equal(last["u"][:-1], reference.points[k].U0)
            assert np.array_equal(last["solution_multipliers"], reference.points[k].multipliers)
        resumed = continue_orbits(model, None, resume=path, **options)
        assert_same_family(resumed, reference)
    print(f"checkpoint sizes {min(sizes)} ... {max(sizes)} bytes")


def test_resume_with_arpack_and_a_growing_multiplier_count(tmp_path):
    """The masked Neimark-Sacker pair (tests/test_orbits_hidden_crossing): multipliers by ARPACK
    and a radius, so the count each point starts from is part of the state.  ARPACK's start
    vector is random (its seed goes on from call to call in a process), so the multipliers of
    two uninterrupted runs agree to its tolerance only, and a conjugate pair may come in the
    other order: they are compared as sets, to 1e-12; the continuation itself (p, T, U0, the
    counts, the cost) does not depend on them and is compared bitwise."""
    from test_orbits_hidden_crossing import MaskedPair
    model, N = MaskedPair(), 40
    u0 = np.zeros(model.n)
    u0[0] = 1.02
    mopts = dict(multiplier_dense_limit=0, n_multipliers=6, multiplier_radius=0.5)
    start = lambda: solve_orbit(model, u0, 6.2, -0.1, N, **mopts)
    options = dict(p_end=0.03, ds=0.05, ds_max=0.05, **mopts)
    reference = continue_orbits(model, start(), **options)
    assert [d["kind"] for d in reference.special] == ["neimark_sacker"]
    assert len({q.multipliers.size for q in reference.points}) > 1 or reference.points[0].multipliers.size > 6
    key = lambda mu: np.sort_complex(np.round(mu, 10))          # the order of equal moduli aside
    for k in range(len(reference.points) - 1):
        path = tmp_path / f"m{k}.npz"
        interrupted(model, start, options, path, k)
        # the restored last orbit carries the count the next one starts from: max(6, its + 1)
        assert read_family_branch(path).resume["solution_multipliers"].size == reference.points[k].multipliers.size
        resumed = continue_orbits(model, None, resume=path, **options)
        assert len(resumed.points) == len(reference.points) and resumed.stats == reference.stats
        for a, b in zip(resumed.points, reference.points):
            assert (a.p, a.T, a.s, a.complete) == (b.p, b.T, b.s, b.complete) and np.array_equal(a.U0, b.U0)
            assert a.multipliers.size == b.multipliers.size
            assert np.max(np.abs(key(a.multipliers) - key(b.multipliers))) < 1e-12
        (a,), (b,) = resumed.special, reference.special
        assert a["between"] == b["between"] and abs(a["p"] - b["p"]) < 1e-12 and abs(a["T"] - b["T"]) < 1e-12


def test_two_interruptions_and_a_finished_checkpoint(tmp_path):
    model, start, options = fold_case()
    reference = continue_orbits(model, start(), **options)
    path = tmp_path / "f.npz"
    assert interrupted(model, start, options, path, 2) == 3
    assert interrupted(model, None, options, path, 3) == 6
    running = []                 # the checkpoint's stop reason as each point is reported
    resumed = continue_orbits(model, None, resume=path,
                              callback=lambda q: running.append(load_family(path).family.stop_reason), **options)
    assert_same_family(resumed, reference)
    assert len(running) == 3 and set(running) == {""}    # max_steps: the stop comes after the last point
    # the last checkpoint of a finished run: resuming it returns the family without a step
    saved = load_family(path)
    assert saved.family.stop_reason == reference.stop_reason != "" and saved.family.stats == reference.stats
    again = continue_orbits(model, None, resume=path, **options)
    assert_same_family(again, reference)


def test_resume_refuses_other_settings(tmp_path):
    model, start, options = fold_case()
    path = tmp_path / "f.npz"
    interrupted(model, start, options, path, 1)
    with pytest.raises(ValueError, match=r"^resume: p_end = 0.1 differs from the run's 0.0$"):
        continue_orbits(model, None, resume=path, **{**options, "p_end": 0.1})
    with pytest.raises(ValueError, match=r"^resume: tol = 1e-08 differs from the run's 1e-09$"):
        continue_orbits(model, None, resume=path, tol=1e-8, **options)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="is not a family checkpoint"):
        load_family(tmp_path / "other.npz")
    # a checkpoint of the format before the Branch file is refused, naming it and what to do
    np.savez(tmp_path / "old.npz", kind="orbit_family", meta="{}", x=np.zeros(3))
    with pytest.raises(ValueError, match=r"old.npz is a family checkpoint of the old format .* cannot resume: "
                                         r"continue the family again from its start orbit$"):
        continue_orbits(model, None, resume=tmp_path / "old.npz", **options)


SCRIPT = """
import sys, time
import numpy as np
sys.path.insert(0, {here!r})
from test_orbits_resume import CASES
from solvers.orbit_family import continue_orbits
from solvers.orbits import solve_orbit
solve_orbit.__kwdefaults__["method"] = {method!r}      # the parent test's shooting Newton
model, start, options = CASES["neimark_sacker"]()
# slow enough to be killed in the middle of the run
continue_orbits(model, start(), checkpoint={path!r}, callback=lambda q: time.sleep(0.3), **options)
"""


def test_a_killed_run_resumes_to_the_uninterrupted_family(tmp_path, orbit_method):
    """SIGKILL while the family runs (the checkpoint file holds >= 3 points): the file is whole,
    and the resumed family is the uninterrupted one."""
    model, start, options = ns_case()
    reference = continue_orbits(model, start(), **options)
    path = tmp_path / "killed.npz"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(HERE), HERE])}
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT.format(here=HERE, path=str(path), method=orbit_method)], env=env,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if path.exists() and len(load_family(path).family.points) >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    k = len(load_family(path).family.points)
    assert 3 <= k < len(reference.points)
    resumed = continue_orbits(model, None, resume=path, **options)
    assert_same_family(resumed, reference)
    print(f"killed after {k} of {len(reference.points)} points; resumed bitwise")


# --- `bifurc orbit --resume F`: what the command checks before any channel is built

def orbit_run_files(tmp_path, steps=40):
    """An orbit file F and its family checkpoint (bifurc.orbits.family_checkpoint_path) as a
    `bifurc orbit --from-hopf --continue-to 430.6 --out F` run writes them, with a model
    problem's family state (2 unknowns) in place of the channel's."""
    from types import SimpleNamespace
    from bifurc.cli import build_parser
    from bifurc.cycles import WALL_SAMPLES
    from bifurc.cli.orbit_family import orbit_record
    from bifurc.orbits import TRACE_KEYS, family_checkpoint_path, save_orbits
    args = build_parser().parse_args(["orbit", "--re", "429.9", "--c-lambda", "100", "--from-hopf",
                                      "--steps", str(steps), "--continue-to", "430.6", "--ds", "0.2"])
    params = {"re": 429.9, "c_lambda": 100.0, "c_kappa": 0.0133, "p_e": 1.95, "T": 0.0, "h": 0.01,
              "law": "new", "outlet": "parallel", "wall_mass": 0.0, "wall_damping": 0.0}
    m, rows, series = steps + 3, [], []
    for i in range(3):
        t = np.linspace(0, 6.9, m)
        series.append({**{k: np.cos(t + i) + j for j, k in enumerate(TRACE_KEYS)},
                       **{f"wall_{j:03d}": 1 - 0.01 * j * np.cos(t) for j in range(WALL_SAMPLES)}})
        rows.append({"p": 430.0 + 0.1 * i, "T": 6.9, "steady_p_mid": 1.0, "kind": "family",
                     "multipliers": [{"real": 1.0, "imag": 0.0, "abs": 1.0}, {"real": 0.5, "imag": 0.1 * i,
                                                                             "abs": 0.5}]})
    out = {"params": params, "steps": steps, "orbits": rows}
    path = str(tmp_path / "o.npz")
    save_orbits(path, SimpleNamespace(cmesh=SimpleNamespace(L=5.0)), rows, series, [np.arange(4.0) + i for i in range(3)],
                [np.linspace(1, 0.9, WALL_SAMPLES)] * 3, out)
    model, start, options = fold_case()
    meta = {"command": "orbit", "params": params, "record": orbit_record(args, params, "coarse"), "rows_before": 2}
    continue_orbits(model, start(), checkpoint=family_checkpoint_path(path), metadata=meta,
                    checkpoint_extra=lambda: {"orbits": 2, "post": {}, "steady": np.zeros(2)},
                    **{**options, "max_steps": 1})
    return path, series


def test_orbit_file_round_trip_for_a_resume(tmp_path):
    """load_orbit_file gives back what save_orbits takes, so a resumed run rewrites the rows
    before its checkpoint unchanged (here the first 2 of 3: a row written after the last checkpoint
    is dropped and computed again)."""
    from types import SimpleNamespace
    from bifurc.orbits import load_orbit_file, save_orbits
    path, _ = orbit_run_files(tmp_path)
    meta, series, U0s, walls = load_orbit_file(path, 2)
    assert len(meta["orbits"]) == len(series) == len(U0s) == len(walls) == 2
    again = str(tmp_path / "again.npz")
    save_orbits(again, SimpleNamespace(cmesh=SimpleNamespace(L=5.0)), meta["orbits"], series, U0s, walls, meta)
    with np.load(path) as a, np.load(again) as b:
        for k in set(a.files) - {"meta", "kind", "l"}:          # per orbit: the first 2
            assert np.array_equal(a[k][:2], b[k]), k
        assert np.array_equal(a["l"], b["l"]) and str(b["kind"]) == "orbit"
    with pytest.raises(ValueError, match="holds 3 orbits, its family checkpoint 4"):
        load_orbit_file(path, 4)


def test_orbit_resume_refuses_contradictions(tmp_path, capsys):
    from bifurc.cli import main
    from test_cli_errors import one_line
    path, _ = orbit_run_files(tmp_path)
    for option, value, message in [
            ("--c-lambda", "500", "--c-lambda 500 contradicts the file's c_lambda = 100"),
            ("--re", "430", "--re 430 contradicts the file's re = 429.9"),
            ("--mesh", "medium", "--mesh medium contradicts the file's mesh = coarse"),
            ("--steps", "20", "--steps 20 contradicts the file's steps = 40"),
            ("--continue-to", "450", "--continue-to 450 contradicts the file's continue_to = 430.6"),
            ("--ds", "1", "--ds 1 contradicts the file's ds = 0.2"),
            ("--band", "3,4", "--band 3,4 contradicts the file's band = 2,5"),
            ("--multiplier-radius", "0", "--multiplier-radius 0 contradicts the file's multiplier_radius = 0.5"),
            ("--branch", "upper", "--branch upper contradicts the file's branch = lower"),
            ("--out", "other.npz", "--out cannot be used with --resume (the run continues with the "
                                   "settings saved in the file)")]:
        assert main(["orbit", "--resume", path, option, value]) == 2
        line = one_line(capsys.readouterr().err)
        assert line == f"bifurc: error: --resume {path}: {message}", line
    assert main(["orbit", "--resume", path, "--omega", "0.9"]) == 2
    assert "--omega 0.9 contradicts the file's omega = none" in one_line(capsys.readouterr().err)
    assert main(["orbit", "--resume", path, "--grow-to", "0.4"]) == 2
    assert "--grow-to 0.4 contradicts the file's grow_to = none" in one_line(capsys.readouterr().err)
    # the file's own values typed out pass the check; the checkpoint's 2 unknowns are not the mesh's
    assert main(["orbit", "--resume", path, "--c-lambda", "100", "--steps", "40", "--band", "2.0,5",
                 "--from-hopf", "--json", str(tmp_path / "o.json")]) == 2
    assert "has 2 unknowns, the mesh 13225" in one_line(capsys.readouterr().err)


def test_orbit_resume_input_errors(tmp_path, capsys):
    from bifurc.cli import main
    from bifurc.orbits import family_checkpoint_path
    from test_cli_errors import one_line
    path, _ = orbit_run_files(tmp_path)
    bare = tmp_path / "bare.npz"
    bare.write_bytes(open(path, "rb").read())           # an orbit file without a checkpoint
    garbage = tmp_path / "g.npz"
    garbage.write_text("not a numpy file")
    open(family_checkpoint_path(garbage), "w").write("not a numpy file")
    for argv, word in [(["orbit", "--c-lambda", "100"], "orbit needs --re (or --resume FILE)"),
                       (["orbit", "--resume", str(tmp_path / "missing.npz")], "--resume: no such file"),
                       (["orbit", "--resume", str(bare)], f"has no family checkpoint ({tmp_path / 'bare.family.npz'} is missing"),
                       (["orbit", "--resume", str(garbage)], "is not the family checkpoint of `bifurc orbit`")]:
        assert main(argv) == 2
        assert word in one_line(capsys.readouterr().err)


def test_arnoldi_multipliers_repeat_bitwise():
    """floquet_multipliers by ARPACK from its fixed start vector: the same monodromy gives
    the same bits on every call (a resumed family repeats its multipliers), and they are
    the leading eigenvalues of the matrix."""
    from types import SimpleNamespace
    from solvers.orbits import floquet_multipliers
    rng = np.random.default_rng(1)
    M = rng.standard_normal((200, 200)) / np.sqrt(200)
    traj = SimpleNamespace(states=np.zeros((2, 200)), tangent=lambda v: M @ v)
    first = floquet_multipliers(traj, k=6, dense_limit=10)
    assert np.array_equal(first, floquet_multipliers(traj, k=6, dense_limit=10))
    exact = np.linalg.eigvals(M)
    exact = exact[np.argsort(-np.abs(exact))][:first.size]
    assert np.allclose(np.sort(np.abs(first)), np.sort(np.abs(exact)), rtol=1e-9)
