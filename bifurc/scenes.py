"""Scenes: a TOML file naming parameters, mesh, model options and the results wanted.

    bifurc run SCENE.toml [--dry-run] [--store DIR] [--out DIR] [--mesh LEVEL] [--json FILE]

A scene (all quantities dimensionless, MODEL.md):

    [scene]
    name = "c1600"                 # default: the file's stem
    mesh = "coarse"                # coarse (default), medium, fine or dynamic; --mesh overrides it
    results = ["branch", "folds", "stability", "energy", "figures"]
    [parameters]                   # c_lambda (> 0; 1600), p_e (finite; 1.95), T (finite; 0)
    [model]                        # law, outlet, wall_mass, wall_damping, convection, beam
    [branch]                       # options of each result: see SCHEMA (key, kind, default)
    [neutral]                      # foldcurve, neutral, cycle and orbit may name a mesh of
    mesh = "dynamic"               # their own (default: [scene] mesh); --mesh overrides all

The results need stages (bifurc.stages): folds, stability, hopf and energy need the branch
(stability and hopf: with eigenvalues at every point), figures the stages they draw.  Each
stage's result is stored in STORE/<stage>-<key>/ (default store: .bifurc-store) under a key
= hash of its inputs, its upstream keys and the code version (a hash of the source files of
bifurc/, channel/, solvers/, continuation/); a stored stage is reused, never recomputed, and
a failed run keeps every stage completed before the failure.  Errors in a scene file are
one line naming the key and what is allowed (exit status 2).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from channel.mesh import LEVELS as MESH_LEVELS
from continuation.branch import SIDECAR

from .params import ParameterError, RunFailed, RunInterrupted

RESULTS = ("steady", "branch", "folds", "stability", "hopf", "foldcurve", "neutral", "cycle",
           "orbit", "energy", "figures")
LEVELS = tuple(MESH_LEVELS)
BRANCHES = ("upper", "intermediate", "lower")
FIGURES = ("diagram", "stability", "walls", "plane", "cycle", "orbit")
DEFAULT_STORE = ".bifurc-store"
CODE_PACKAGES = ("bifurc", "channel", "solvers", "continuation")


class SceneError(ParameterError):
    """A bad scene file: the message names the file, the key and what is allowed."""


@dataclass(frozen=True)
class Opt:
    """One scene key: kind (number, integer, string, bool, numbers, list), its default
    (None: required where it is used), what is allowed (text for the error) and a test."""
    kind: str
    default: object = None
    allowed: str = ""
    test: object = None
    choices: tuple = ()


def _num(allowed, test, default=None):
    return Opt("number", default, allowed, test)


POS = lambda v: v > 0              # noqa: E731
NONNEG = lambda v: v >= 0          # noqa: E731
ANY = lambda v: True               # noqa: E731


def _choice(choices, default):
    return Opt("string", default, "one of " + ", ".join(choices), None, tuple(choices))


def _pair(allowed, test, default):
    return Opt("numbers", default, allowed, test)


# the mesh of an independent stage: its own level where it needs another resolution than the
# scene's (converged fold curves on coarse, the resolved neutral curve on dynamic)
STAGE_MESH = Opt("string", "", "one of " + ", ".join(LEVELS) + " (default: [scene] mesh)", None, ("",) + LEVELS)
STAGE_MESH_TABLES = ("foldcurve", "neutral", "cycle", "orbit")


SCHEMA = {
    "scene": {"name": Opt("string", None, "a name"), "description": Opt("string", "", "text"),
              "mesh": _choice(LEVELS, "coarse"),
              "results": Opt("list", None, "a list of " + ", ".join(RESULTS), None, RESULTS)},
    "parameters": {"c_lambda": _num("> 0", POS, 1600.0), "p_e": _num("finite", ANY, 1.95),
                   "T": _num("finite", ANY, 0.0)},
    "model": {"law": _choice(("new", "old"), "new"),
              "outlet": _choice(("parallel", "traction-free"), "parallel"),
              "wall_mass": _num(">= 0", NONNEG, 0.0), "wall_damping": _num(">= 0", NONNEG, 0.0),
              "convection": Opt("bool", True, "true or false (false: Stokes flow)"),
              "beam": _choice(("elastic", "rigid"), "elastic")},
    "steady": {"re": Opt("numbers", None, "a number > 0 or a list of them", lambda v: len(v) >= 1 and all(x > 0 for x in v)),
               "branch": _choice(BRANCHES, "")},
    "branch": {"re_start": _num("> 0", POS), "re_stop": _num("> 0", POS),
               "ds": _num(">= 1e-05", lambda v: v >= 1e-5, 0.5)},
    "stability": {"nev": Opt("integer", 6, "in [1, 200]", lambda v: 1 <= v <= 200),
                  "band": _pair("[omega_max >= 0, targets in [1, 50]]",
                                lambda v: len(v) == 2 and v[0] >= 0 and v[1] == int(v[1]) and 1 <= v[1] <= 50, [3.0, 4]),
                  "backend": _choice(("slepc", "arpack"), "slepc")},
    "energy": {"points": Opt("list", None, "a list of [Re > 0, branch] pairs (branch: upper, "
                             "intermediate or lower)", lambda v: all(isinstance(p, list) and len(p) == 2
                             and isinstance(p[0], (int, float)) and p[0] > 0 and p[1] in BRANCHES for p in v))},
    "foldcurve": {"mesh": STAGE_MESH, "c_lambda_start": _num("> 0 (0: [parameters] c_lambda)", NONNEG, 0.0),
                  "c_lambda_stop": _num("> 0", POS), "re_start": _num("> 0", POS, 195.0),
                  "re_stop": _num("> 0", POS, 215.0), "ds": _num("> 0", POS, 20.0),
                  "max_steps": Opt("integer", 400, ">= 1", lambda v: v >= 1),
                  "stop_at_cusp": Opt("bool", False, "true or false")},
    "neutral": {"mesh": STAGE_MESH, "c_lambda": _num("> 0 (0: [parameters] c_lambda)", NONNEG, 0.0),
                "re_start": _num("> 0", POS), "re_stop": _num("> 0", POS),
                "branch": _choice(("lower", "upper"), "lower"),
                "c_lambda_range": _pair("[lo, hi] with 0 < lo < hi", lambda v: len(v) == 2 and 0 < v[0] < v[1], [10.0, 4000.0]),
                "re_max": _num("> 0", POS, 1000.0), "ds": _num("> 0", POS, 5.0),
                "max_steps": Opt("integer", 300, ">= 1", lambda v: v >= 1),
                "nev": Opt("integer", 6, "in [1, 200]", lambda v: 1 <= v <= 200),
                "band": _pair("[omega_max >= 0, targets in [1, 50]]",
                              lambda v: len(v) == 2 and v[0] >= 0 and v[1] == int(v[1]) and 1 <= v[1] <= 50, [1.5, 3]),
                "backend": _choice(("slepc", "arpack"), "arpack"),
                "zero_hopf": Opt("bool", False, "true or false (true: locate zero-Hopf points on the "
                                 "curves, 1 real + 1 complex LU more per point)")},
    "cycle": {"mesh": STAGE_MESH, "re": _num("> 0", POS), "branch": _choice(("upper", "lower"), "upper"),
              "start": _choice(("perturb", "hopf"), "perturb"), "dt": _num("> 0", POS, 0.01),
              "periods": Opt("integer", 0, ">= 1 (0: none; give periods or t_end)", lambda v: v >= 0),
              "t_end": _num("> 0 (0: none)", NONNEG, 0.0), "amplitude": _num("> 0", POS, 1e-4),
              "band": _pair("[omega_max >= 0, targets in [1, 50]]",
                            lambda v: len(v) == 2 and v[0] >= 0 and v[1] == int(v[1]) and 1 <= v[1] <= 50, [1.5, 3]),
              "omega": _num(">= 0 (0: the least stable pair of the band)", NONNEG, 0.0)},
    "orbit": {"mesh": STAGE_MESH, "re": _num("> 0", POS), "branch": _choice(BRANCHES, "lower"),
              "steps": Opt("integer", 100, ">= 10", lambda v: v >= 10),
              "amplitude": _num("> 0", POS, 0.05), "omega": _num("> 0 (0: the leading pair)", NONNEG, 0.0),
              "from_hopf": Opt("bool", False, "true or false"), "tol": _num("> 0", POS, 1e-8),
              "band": _pair("[omega_max >= 0, targets in [1, 50]]",
                            lambda v: len(v) == 2 and v[0] >= 0 and v[1] == int(v[1]) and 1 <= v[1] <= 50, [2.0, 5])},
    "figures": {"draw": Opt("list", [], "a list of " + ", ".join(FIGURES) + " (default: all that apply)",
                            None, FIGURES)},
    "resolution": {"check": Opt("bool", False, "true or false (true: the hopf, neutral and orbit "
                                "stages relocate their Hopf points on the next mesh rung)")},
}

_KIND_TEXT = {"number": "a number", "integer": "an integer", "string": "a string", "bool": "true or false",
              "numbers": "a number or a list of numbers", "list": "a list"}


def _check_value(where, opt: Opt, value):
    """The value converted to its kind, or SceneError naming `where` and what is allowed."""
    def bad(why=None):
        raise SceneError(f"{where}: {why or 'must be ' + (opt.allowed or _KIND_TEXT[opt.kind])} (got {value!r})")
    kind = opt.kind
    if kind == "bool":
        if not isinstance(value, bool):
            bad(f"must be true or false, not {type(value).__name__}")
        return value
    if kind in ("number", "integer"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            bad(f"must be {_KIND_TEXT[kind]} ({opt.allowed}), not {type(value).__name__}")
        if kind == "integer" and not isinstance(value, int):
            bad(f"must be an integer ({opt.allowed})")
        if not math.isfinite(value) or not opt.test(value):
            bad()
        return float(value) if kind == "number" else int(value)
    if kind == "string":
        if not isinstance(value, str):
            bad(f"must be a string ({opt.allowed}), not {type(value).__name__}")
        if opt.choices and value not in opt.choices:
            bad()
        return value
    if kind == "numbers":
        items = value if isinstance(value, list) else [value]
        if not items or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in items):
            bad(f"must be {opt.allowed}")
        items = [float(x) for x in items]
        if opt.test and not opt.test(items):
            bad()
        return items
    if not isinstance(value, list):                       # list
        bad(f"must be {opt.allowed}, not {type(value).__name__}")
    if opt.choices:
        for item in value:
            if item not in opt.choices:
                raise SceneError(f"{where}: unknown entry {item!r}; allowed: {', '.join(opt.choices)}")
    if opt.test and not opt.test(value):
        bad()
    return list(value)


@dataclass
class Scene:
    """A validated scene: every table with every key filled in (defaults where not given)."""
    name: str
    source: str
    results: list
    tables: dict                      # table -> {key: value}
    given: dict = field(default_factory=dict)    # table -> keys the file gave

    @property
    def mesh(self):
        return self.tables["scene"]["mesh"]

    def mesh_text(self):
        """The scene's mesh, and each wanted stage's own where it differs: "coarse (neutral: dynamic)"."""
        own = [f"{t}: {self.tables[t]['mesh']}" for t in STAGE_MESH_TABLES
               if t in self.results and self.tables[t]["mesh"] != self.mesh]
        return self.mesh + (f" ({', '.join(own)})" if own else "")


def parse_scene(data: dict, source="<scene>", mesh=None) -> Scene:
    """Validate a scene (the dict of a TOML file): unknown tables and keys, kinds, ranges,
    unknown results, and the keys each wanted result requires.  mesh overrides [scene] mesh."""
    prefix = f"{source}: "
    unknown = sorted(set(data) - set(SCHEMA))
    if unknown:
        raise SceneError(f"{prefix}unknown table or key {unknown[0]!r}; allowed tables: {', '.join(SCHEMA)}")
    tables, given = {}, {}
    for table, opts in SCHEMA.items():
        raw = data.get(table, {})
        if not isinstance(raw, dict):
            raise SceneError(f"{prefix}{table} must be a table [{table}] (got {raw!r})")
        bad = sorted(set(raw) - set(opts))
        if bad:
            raise SceneError(f"{prefix}unknown key {bad[0]!r} in [{table}]; allowed: {', '.join(opts)}")
        tables[table] = {k: (_check_value(f"{prefix}[{table}] {k}", o, raw[k]) if k in raw else o.default)
                         for k, o in opts.items()}
        given[table] = sorted(raw)
    if mesh is not None:
        tables["scene"]["mesh"] = _check_value(f"--mesh", SCHEMA["scene"]["mesh"], mesh)
    for table in STAGE_MESH_TABLES:       # "" (or --mesh): the scene's mesh
        if mesh is not None or not tables[table]["mesh"]:
            tables[table]["mesh"] = tables["scene"]["mesh"]
    results = tables["scene"]["results"]
    if not results:
        raise SceneError(f"{prefix}[scene] results is required: a list of {', '.join(RESULTS)}")
    name = tables["scene"]["name"] or Path(source).stem
    scene = Scene(name, source, list(dict.fromkeys(results)), tables, given)
    _check_required(scene, prefix)
    return scene


def _check_required(scene, prefix):
    from .stages import needed_tables
    for result, table in needed_tables(scene):
        for key, opt in SCHEMA[table].items():
            if opt.default is None and scene.tables[table][key] is None:
                raise SceneError(f"{prefix}[{table}] {key} is required by the result {result!r} "
                                 f"({opt.allowed or _KIND_TEXT[opt.kind]})")
    c = scene.tables["cycle"]
    if "cycle" in scene.results and not (c["periods"] or c["t_end"]):
        raise SceneError(f"{prefix}[cycle] needs periods (>= 1) or t_end (> 0)")
    n = scene.tables["neutral"]
    c_neutral = n["c_lambda"] or scene.tables["parameters"]["c_lambda"]
    if "neutral" in scene.results and not n["c_lambda_range"][0] <= c_neutral <= n["c_lambda_range"][1]:
        raise SceneError(f"{prefix}[neutral] c_lambda_range must contain the trace's c_lambda = "
                         f"{c_neutral:g} (got {n['c_lambda_range']})")
    f = scene.tables["foldcurve"]
    if "foldcurve" in scene.results and f["c_lambda_stop"] == (f["c_lambda_start"] or scene.tables["parameters"]["c_lambda"]):
        raise SceneError(f"{prefix}[foldcurve] c_lambda_stop must differ from its start ({f['c_lambda_stop']:g})")
    for table, a, b in (("branch", "re_start", "re_stop"), ("neutral", "re_start", "re_stop"),
                        ("foldcurve", "re_start", "re_stop")):
        t = scene.tables[table]
        if t[a] is not None and t[a] == t[b]:
            raise SceneError(f"{prefix}[{table}] {b} must differ from {a} (both {t[a]:g})")
    if "figures" in scene.results:
        from .stages import figure_inputs
        if not figure_inputs(scene):
            raise SceneError(f"{prefix}result 'figures' has nothing to draw: ask for one of steady, "
                             f"branch, stability, foldcurve, neutral, cycle, orbit too")


def load_scene(path, mesh=None) -> Scene:
    """Read and validate the scene file at `path` (SceneError on any problem)."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise SceneError(f"no such scene file {path}") from None
    except IsADirectoryError:
        raise SceneError(f"{path} is a directory, not a scene file") from None
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: not valid TOML: {err}") from None
    except UnicodeDecodeError:
        raise SceneError(f"{path}: not a text (TOML) file") from None
    return parse_scene(data, path, mesh)


# ---- keys, the store

_CODE_VERSION = {}


def code_version(root=None):
    """Hash of the .py files of the packages bifurc/, channel/, solvers/, continuation/ that
    exist beside this package (paths and contents; no git needed)."""
    root = Path(root or Path(__file__).resolve().parent.parent)
    if root not in _CODE_VERSION:
        h = hashlib.sha256()
        for pkg in CODE_PACKAGES:
            for path in sorted((root / pkg).rglob("*.py")) if (root / pkg).is_dir() else ():
                h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
        _CODE_VERSION[root] = h.hexdigest()[:16]
    return _CODE_VERSION[root]


# What besides the code and the inputs can change a stored result beyond rounding:
# - the LU backend (solvers.linear, BIFURC_LU): PARDISO perturbs tiny pivots where SuperLU
#   pivots by threshold, and runs out of memory later, so a near-singular step or a large
#   mesh can fail on one and pass on the other (where both pass, the coarse c_lambda 1600
#   trace's folds agree to 5e-14);
# - scikit-fem (the mesh's dof numbering and quadrature: the meaning of a stored state),
#   numpy and scipy (ARPACK, SuperLU, sparse orderings), pypardiso (the MKL it brings),
#   petsc4py and slepc4py (the eigen backend and its defaults): any version change.
# Not in the key: the thread count.  MKL's conditional numerical reproducibility makes a
# run bitwise repeatable for a given count (solvers.linear), not across counts: another
# count sums in another order.  Measured on that trace with 1 and 2 threads: the folds agree
# to 8e-14, the branch points lie up to 1.1e-5 apart in Re (the step control meets the
# rounding differences), each converged to 1e-9 on the same branch: the same result.
KEY_PACKAGES = ("numpy", "scipy", "scikit-fem", "pypardiso", "petsc4py", "slepc4py")


def environment():
    """The LU backend and the versions of KEY_PACKAGES (None where not installed)."""
    from importlib.metadata import PackageNotFoundError, version
    from solvers.linear import default_backend

    def installed(name):
        try:
            return version(name)
        except PackageNotFoundError:
            return None
    return {"lu": default_backend(), "versions": {name: installed(name) for name in KEY_PACKAGES}}


def stage_key(name, inputs, upstream_keys, version, env=None):
    text = json.dumps({"stage": name, "inputs": inputs, "upstream": upstream_keys, "code": version,
                       "environment": environment() if env is None else env}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass
class PlannedStage:
    name: str
    inputs: dict
    upstream: list
    key: str = ""
    folder: Path = None
    stored: bool = False


def plan(scene: Scene, store=DEFAULT_STORE, version=None):
    """The stages the scene's results need, in order, each with its key and whether the
    store holds it."""
    from .stages import stage_graph
    version = version or code_version()
    env = environment()
    stages = stage_graph(scene)
    keys = {}
    for st in stages:
        st.key = keys[st.name] = stage_key(st.name, st.inputs, {u: keys[u] for u in st.upstream},
                                           version, env)
        st.folder = Path(store) / f"{st.name}-{st.key}"
        st.stored = (st.folder / "stage.json").is_file()
    return stages


def _read_json(path):
    with open(path) as f:
        return json.load(f)


@dataclass
class SceneRun:
    scene: Scene
    stages: list
    results: dict                     # stage -> result (the stored JSON)
    records: list                     # {stage, action, key, seconds, folder}


def run_scene(scene: Scene, store=DEFAULT_STORE, log=print, note=None):
    """Run the stages of `scene` that the store does not hold (in graph order), reuse the
    others.  Each computed stage writes result.json and files in its folder, then stage.json
    (so a folder without it is an unfinished stage).  Returns a SceneRun."""
    from .commands import failure_names
    from .stages import StageContext, compute
    from .storage import write_json
    version = code_version()
    stages = plan(scene, store, version)
    ctx = StageContext(scene, note or log)
    results, records = {}, []
    for st in stages:
        t0 = time.perf_counter()
        if st.stored:
            results[st.name] = _read_json(st.folder / "result.json")
            action = "reused"
        else:
            log(f"stage {st.name}: running (key {st.key})")
            st.folder.mkdir(parents=True, exist_ok=True)
            done = [r["stage"] for r in records]
            kept = (f"the completed stages ({', '.join(done)}) are stored in {store}" if done
                    else "no stage was completed")
            with failure_names(f"scene {scene.name}: stage {st.name}", lambda: kept):
                result = compute(st.name, ctx, st, {u: (results[u], stages_by(stages, u).folder) for u in st.upstream})
            write_json(st.folder / "result.json", result)
            write_json(st.folder / "stage.json", {"stage": st.name, "key": st.key, "inputs": st.inputs,
                                                  "upstream": st.upstream, "code_version": version,
                                                  "scene": scene.source, "seconds": time.perf_counter() - t0})
            results[st.name] = _read_json(st.folder / "result.json")
            action = "ran"
        records.append({"stage": st.name, "action": action, "key": st.key,
                        "seconds": time.perf_counter() - t0, "folder": str(st.folder)})
        if action == "ran":
            log(f"stage {st.name}: done in {records[-1]['seconds']:.1f} s")
    return SceneRun(scene, stages, results, records)


def stages_by(stages, name):
    return next(s for s in stages if s.name == name)


def write_outputs(run: SceneRun, out):
    """Copy every stage's result (as <stage>.json) and figure into `out`, with tables.md."""
    from .paper import tables_text
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for st in run.stages:
        shutil.copyfile(st.folder / "result.json", out / f"{st.name}.json")
        written.append(out / f"{st.name}.json")
        result = run.results[st.name]
        for name in result.get("figures", []) + result.get("files", []):   # PNGs, npz files
            shutil.copyfile(st.folder / name, out / name)
            written.append(out / name)
            states = st.folder / (name + SIDECAR)     # a branch file's states (continuation.branch)
            if states.exists():
                shutil.copyfile(states, out / states.name)
                written.append(out / states.name)
    (out / "tables.md").write_text(tables_text(run))
    return written + [out / "tables.md"]


# ---- the commands (bifurc.paper: `bifurc run`, `bifurc paper` and the printed tables)

def add_scene_commands(sub):
    """Register `bifurc run` and `bifurc paper` on the subparsers of bifurc.cli."""
    from .paper import add_run_command, add_paper_command
    add_run_command(sub)
    add_paper_command(sub)


__all__ = ["Scene", "SceneError", "SceneRun", "load_scene", "parse_scene", "plan", "run_scene",
           "code_version", "add_scene_commands", "write_outputs", "RunFailed", "RunInterrupted"]
