"""Property-based fuzz of the command line (hypothesis): argument lists built from the real
commands and option names, numbers (nan, inf, negative, huge, tiny), choice words, garbage
strings and files of the wrong kind.  Whatever comes in, bifurc.cli.main must end with
status 0, 1 or 2 (argparse's SystemExit 2 included), never let an exception escape, and a
non-zero status must come with exactly one error line on stderr that is not an "internal
error" (an exception the CLI did not expect: a bug found by the fuzz).

No real computation starts: the channel is replaced by a stub that raises at construction,
so every argument list that passes the checks ends at "bifurc: failed: ... NoComputation"
(status 1).  That also checks that input is validated before any mesh is built."""
import argparse
import json
import os
import sys

import numpy as np
import pytest

pytest.importorskip("hypothesis")   # a test dependency (pyproject [test]); skipped without it
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from bifurc.cli import build_parser, main


class NoComputation(RuntimeError):
    pass


class StubChannel:
    def __init__(self, *args, **kwargs):
        raise NoComputation("the fuzz builds no channel")


def _actions():
    """{command: {option string: argparse action}} of the real parser."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: {o: a for a in p._actions for o in a.option_strings if o not in ("-h", "--help")}
            for name, p in sub.choices.items()}


ACTIONS = _actions()
# the options a run of each command needs (then more are added, or these are dropped)
NEEDS = {"steady": ["--re"], "stability": ["--re"], "orbit": ["--re"], "mesh": [], "demo": [],
         "branch": ["--re-start", "--re-stop"], "cycle": ["--re", "--t-end"], "plot": [],
         "foldcurve": ["--c-lambda-start", "--c-lambda-stop"],
         "neutral": ["--c-lambda", "--re-start", "--re-stop"]}
RESUMABLE = {"branch": "fake_branch.npz", "cycle": "fake_cycle.npz", "foldcurve": "curves.json",
             "neutral": "curves.json"}
WORDS = ["upper", "intermediate", "lower", "coarse", "medium", "fine", "huge", "new", "old",
         "parallel", "traction-free", "slepc", "arpack", "re", "c_lambda", "p_e", "T", "perturb",
         "hopf", "special", "all", "none", "3,4", "0,1", "1.5,3", "inf,3", "nan,2", "2,0", "10,4000",
         "4000,10", "-1,5", ",", ""]
NUMBERS = ["nan", "-nan", "inf", "-inf", "1e308", "1e309", "-1e308", "1e-320", "0", "-0", "-1",
           "1", "2", "3", "10", "30", "150", "195", "1600", "1e10", "-5.5", "1e400", "9" * 40,
           "0x10", "1_000", " 5", "5 ", "1e-7", "1e6"]
FILES = ["garbage.npz", "curves.json", "fake_branch.npz", "fake_cycle.npz", "missing.npz",
         "dir", "empty.json"]
SAFE = st.text(alphabet="abcxyz019._-,+ e", max_size=12)
ANY = st.one_of(st.sampled_from(NUMBERS), st.sampled_from(WORDS), st.sampled_from(FILES),
                st.floats(allow_nan=True, allow_infinity=True).map(repr),
                st.integers(-10**30, 10**30).map(str), SAFE)
NUMBER = st.one_of(st.sampled_from(NUMBERS), st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.integers(-10**6, 10**6).map(str))


def _value(draw, action):
    """Mostly a value of the option's type (so that the run gets past argparse), else anything."""
    if draw(st.integers(0, 9)) == 0:
        return draw(ANY)
    if action.type in (int, float):
        return draw(NUMBER)
    if action.choices:
        return draw(st.sampled_from(sorted(action.choices) + WORDS[:3]))
    return draw(st.one_of(st.sampled_from(WORDS), st.sampled_from(FILES), SAFE))


def _option(draw, actions, name):
    action = actions[name]
    return [name] if action.nargs == 0 else [name, _value(draw, action)]


@st.composite
def argv(draw):
    command = draw(st.sampled_from(sorted(ACTIONS) + ["bogus"]))
    actions = ACTIONS.get(command, {})
    out = [command]
    if command == "plot":
        out.append(draw(st.one_of(st.sampled_from(FILES), SAFE)))
    if command in RESUMABLE and draw(st.booleans()):
        out += ["--resume", draw(st.sampled_from([RESUMABLE[command]] + FILES))]
    else:
        for name in NEEDS.get(command, []):
            if draw(st.integers(0, 9)):
                out += _option(draw, actions, name)
    names = sorted(actions) + ["--bogus"]
    for _ in range(draw(st.integers(0, 4))):
        name = draw(st.sampled_from(names))
        if name == "--bogus" or draw(st.integers(0, 19)) == 0:
            out += [name, draw(ANY)][: draw(st.integers(1, 2))]     # a stray or valueless token
        else:
            out += _option(draw, actions, name)
    return out


def _fixture_files(folder):
    """Files of the wrong kind (or of the right kind with fake contents) to plot and resume."""
    from continuation import Branch
    (folder / "garbage.npz").write_text("not a numpy file")
    (folder / "curves.json").write_text(json.dumps({"curves": [], "command": "foldcurve",
                                                    "arguments": {"c_lambda_start": 1600}}))
    (folder / "empty.json").write_text("")
    (folder / "dir").mkdir()
    params = {"re": 40.0, "c_lambda": 1600.0, "c_kappa": 0.0133, "p_e": 1.95, "T": 0.0, "h": 0.01,
              "law": "new", "outlet": "parallel"}
    b = Branch(params=[40.0, 41.0], step_sizes=[0.0, 1.0], newton_iterations=[2, 2],
               tangent_params=[1.0, 1.0], stop_reason="reached p_max = 44.0",
               observables={k: [0.9, 0.91] for k in ("y_min", "y_max", "p_mid", "P", "D")},
               settings={"metadata": {"mesh": "coarse", "params": params, "parameter": "re"},
                         "parameters": {"direction": 1, "p_min": 40.0, "p_max": 44.0, "ds": 1.0,
                                        "store_states": "special"}},
               resume={"u": np.zeros(3), "p": 41.0})
    b.save(folder / "fake_branch.npz")
    np.savez(folder / "fake_cycle.npz", ts=np.array([0.0, 0.1]))
    (folder / "fake_cycle.npz.meta.json").write_text(json.dumps(
        {"mesh": "coarse", "params": params, "branch": "upper", "start": "perturb", "dt": 0.05,
         "periods": None, "t_end": 1.0, "steady": {"observables": {"p_mid": 1.9}}}))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    _fixture_files(folder)
    return folder


def stub_every_channel(monkeypatch):
    """StubChannel wherever a module of bifurc has bound the name Channel (bifurc.Channel, the
    problem of the API) or ChannelModel (the analysis layer's, which channel_of builds)."""
    import bifurc.cli  # noqa: F401  (every command module)
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] == "bifurc":
            for attr in ("Channel", "ChannelModel"):
                if hasattr(module, attr):
                    monkeypatch.setattr(module, attr, StubChannel)


@settings(deadline=None, max_examples=int(os.environ.get("BIFURC_FUZZ_EXAMPLES", 60)), database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(args=argv())
def test_no_traceback_whatever_the_arguments(args, fuzz_dir, monkeypatch, capsys):
    stub_every_channel(monkeypatch)
    monkeypatch.delenv("BIFURC_DEBUG", raising=False)
    cwd = os.getcwd()
    os.chdir(fuzz_dir)
    try:
        try:
            status = main(args)
        except SystemExit as stop:                      # argparse: usage errors, --help
            status = stop.code
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert status in (0, 1, 2), (args, status, err)
    assert "Traceback" not in err and "internal error" not in err, (args, err)
    if status:
        errors = [l for l in err.splitlines() if l.startswith("bifurc:")
                  and not l.startswith("bifurc: warning:")]
        assert len(errors) == 1 or (status == 2 and err.startswith("usage:")), (args, err)


def test_the_stub_is_reached_by_a_valid_run(fuzz_dir, monkeypatch, capsys):
    """The fuzz's valid runs end at the stub, not at some other error (the stub works)."""
    stub_every_channel(monkeypatch)
    assert main(["steady", "--re", "150"]) == 1
    assert "NoComputation: the fuzz builds no channel" in capsys.readouterr().err
