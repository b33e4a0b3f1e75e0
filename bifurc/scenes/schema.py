"""Scenes: a TOML file naming parameters, mesh, model options and the results wanted.

    bifurc run SCENE.toml [--dry-run] [--store DIR] [--out DIR] [--mesh LEVEL] [--json FILE]

A scene (all quantities dimensionless, docs/MODEL.md):

    [scene]
    name = "c1600"                 # default: the file's stem
    mesh = "coarse"                # coarse (default), medium, fine or dynamic; --mesh overrides it
    results = ["branch", "folds", "stability", "energy", "figures"]
    [parameters]                   # c_lambda (> 0; 1600), p_e (finite; 1.95), T (finite; 0)
    [model]                        # law, outlet, wall_mass, wall_damping, convection, beam
    [branch]                       # options of each result: see SCHEMA (key, kind, default)
    [neutral]                      # foldcurve, neutral, cycle and orbit may name a mesh of
    mesh = "dynamic"               # their own (default: [scene] mesh); --mesh overrides all

The results need stages (bifurc.scenes.stages): folds, stability, hopf and energy need the branch
(stability and hopf: with eigenvalues at every point), figures the stages they draw.  Each
stage's result is stored in STORE/<stage>-<key>/ (default store: .bifurc-store) under a key
= hash of its inputs, its upstream keys and the code version (a hash of the source files of
bifurc/, channel/, solvers/, continuation/); a stored stage is reused, never recomputed, and
a failed run keeps every stage completed before the failure.  Errors in a scene file are
one line naming the key and what is allowed (exit status 2).
"""
from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from channel.mesh import LEVELS as MESH_LEVELS

from ..params import BRANCH_NAMES, ParameterError
from .graph import figure_inputs, needed_tables

RESULTS = ("steady", "branch", "folds", "stability", "hopf", "foldcurve", "neutral", "cycle",
           "orbit", "energy", "figures")


LEVELS = tuple(MESH_LEVELS)


BRANCHES = BRANCH_NAMES


FIGURES = ("diagram", "stability", "walls", "plane", "cycle", "orbit")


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

