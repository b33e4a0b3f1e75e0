"""Refusing a `--resume` whose command-line options contradict the file it continues.

A resumed run continues with the settings saved in its file.  An option typed on the
command line that says otherwise (another c_lambda, mesh, outlet, law, ...) used to be
ignored without a word; it is now refused with the difference named:

    bifurc: error: --resume b.npz: --c-lambda 500 contradicts the file's c_lambda = 1600

Only options given on the command line count, never argparse defaults:
explicit_options() parses the arguments a second time with every default suppressed, and
bifurc.cli.main stores the result in args.given_options.  A command then calls

    refuse_contradictions(args, recorded)

with `recorded` = {option dest: value saved in the file} (model_record() builds the model
part from a params_info dict and the mesh level).  A given option that the file does not
record cannot apply to the resumed run and is refused too, unless listed in `free`.
"""
from __future__ import annotations

import argparse
import math
import os

from continuation import Branch

from ..params import ParameterError

__all__ = ["explicit_options", "model_record", "refuse_contradictions", "load_branch_file",
           "branch_record", "cycle_record"]

# never compared: bookkeeping of the parser and of main()
_BOOKKEEPING = {"command", "run", "given_options", "resume"}


def _parsers(parser, seen=None):
    """The parser and all its subparsers (each once)."""
    seen = set() if seen is None else seen
    if id(parser) in seen:
        return
    seen.add(id(parser))
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub, seen)


def explicit_options(parser, argv):
    """Set of the dests of the options given in argv (a second parse with every default,
    set_defaults included, suppressed; argv must parse, i.e. call after parse_args)."""
    saved = []
    for p in _parsers(parser):
        saved.append((p, p._defaults))
        p._defaults = {}
        for action in p._actions:
            saved.append((action, action.default))
            action.default = argparse.SUPPRESS
    try:
        namespace = parser.parse_args(list(argv))
    finally:
        for obj, value in saved:
            if isinstance(obj, argparse.ArgumentParser):
                obj._defaults = value
            else:
                obj.default = value
    return set(vars(namespace)) - _BOOKKEEPING


def model_record(params_info, mesh):
    """{dest: value} of the model options as a file saved them: c_lambda, p_e, law, outlet,
    wall_mass, wall_damping, re, mesh.  Files from before the outlet and wall options
    existed: traction-free outlet, no wall mass or damping."""
    p = params_info
    return {"re": p["re"], "c_lambda": p["c_lambda"], "p_e": p["p_e"], "law": p["law"],
            "outlet": p.get("outlet", "traction-free"), "wall_mass": p.get("wall_mass", 0.0),
            "wall_damping": p.get("wall_damping", 0.0), "mesh": mesh}


def _same(a, b):
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        a, b = float(a), float(b)
        return a == b or (math.isfinite(a) and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _show(value):
    if value is None:
        return "none"
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, (list, tuple)):
        return ",".join(_show(v) for v in value)
    return str(value)


def refuse_contradictions(args, recorded, path=None, free=("json",), normalize=None):
    """Raise ParameterError naming the first option given on the command line
    (args.given_options; none if absent) that contradicts `recorded` ({dest: value saved in
    the file}) or that the file does not record (it cannot apply to a resumed run), except
    the options in `free` (default: --json).  normalize: {dest: function} applied to the
    given and the recorded value before the comparison (e.g. parsing "3,4" into (3.0, 4)).  path: the file
    named in the message (default args.resume)."""
    path = args.resume if path is None else path
    normalize = normalize or {}
    for dest in sorted(set(getattr(args, "given_options", ())) - set(free) - _BOOKKEEPING):
        flag = "--" + dest.replace("_", "-")
        given = getattr(args, dest, None)
        if dest not in recorded:
            raise ParameterError(f"--resume {path}: {flag} cannot be used with --resume (the run "
                                 f"continues with the settings saved in the file)")
        value, saved = given, recorded[dest]
        if dest in normalize:           # both sides: "10,4000" and "10.0,4000.0" are the same
            value = normalize[dest](given)
            saved = None if saved is None else normalize[dest](saved)
        if not _same(value, saved):
            raise ParameterError(f"--resume {path}: {flag} {_show(given)} contradicts the file's "
                                 f"{dest} = {_show(recorded[dest])}")


def load_branch_file(path, what="--resume"):
    """The continuation Branch of a `bifurc branch` file, or ParameterError saying why `path`
    is not one (missing, unreadable, another kind of file)."""
    if not os.path.isfile(path):
        raise ParameterError(f"{what}: no such file {path}")
    try:
        branch = Branch.load(path)
    except Exception as err:        # any failure to read it: not a branch file
        raise ParameterError(f"{what}: {path} is not a branch file of `bifurc branch` (it cannot "
                             f"be read as one: {type(err).__name__})") from None
    meta = branch.settings.get("metadata") or {}
    if not {"params", "mesh"} <= set(meta) or "parameters" not in branch.settings:
        raise ParameterError(f"{what}: {path} is not a branch file of `bifurc branch` (it has no "
                             f"channel settings)")
    return branch


def branch_record(branch):
    """{dest: value} of the `branch` options a branch file recorded (the trace parameter's
    own option and --re of a trace in Re are left out: they cannot be given)."""
    meta, prm = branch.settings["metadata"], branch.settings["parameters"]
    param = meta.get("parameter", "re")
    up = prm.get("direction", 1) > 0
    lo = prm["p_min"]
    stop = prm["p_max"] if up else lo + 1e-9 * max(1.0, abs(lo))   # continuation_parameters
    rec = model_record(meta["params"], meta["mesh"])
    rec.pop(param, None)
    rec.update(param=param, start=branch.params[0] if len(branch) else None, stop=stop,
               ds=prm.get("ds"), store=prm.get("store_states"),
               stability=meta.get("stability") is not None)
    if param == "re":
        rec.update(re_start=rec["start"], re_stop=stop)
    else:
        rec["branch"] = meta.get("start_branch")
    if meta.get("stability") is not None:
        st = meta["stability"]
        rec.update(nev=st["nev"], band=f"{st['band'][0]:.17g},{int(st['band'][1])}",
                   backend=st["backend"])
    return rec


def cycle_record(meta):
    """{dest: value} of the `cycle` options a checkpoint's meta.json recorded."""
    rec = model_record(meta["params"], meta["mesh"])
    rec.update({k: meta[k] for k in ("branch", "start", "dt", "periods", "t_end")})
    if meta.get("amplitude") is not None:
        rec["amplitude"] = meta["amplitude"]
    if meta.get("band") is not None:
        rec["band"], rec["omega"] = meta["band"], meta.get("omega")
    return rec
