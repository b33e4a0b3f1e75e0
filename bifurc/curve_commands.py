"""The `bifurc foldcurve` and `bifurc neutral` subcommands (curves in the Re-c_lambda plane).

    bifurc foldcurve --c-lambda-start A --c-lambda-stop B [--re-start R0 --re-stop R1]
                     [--mesh L] [--outlet O] [--out F.json] [--json F]
    bifurc neutral --c-lambda C --re-start A --re-stop B [--branch lower|upper]
                   [--c-lambda-range LO,HI] [--re-max R] [--mesh L] [--out F.json] [--json F]
    bifurc foldcurve --resume F.json      (or bifurc neutral --resume F.json)

The curves file F.json (default foldcurve.json / neutral.json) records the command's
arguments (parameters, mesh, outlet) from the start and the results at the end; the trace
and each curve are checkpointed after every point in F_trace.npz, F_0.npz, F_1.npz, ...
A killed run continues with --resume F.json. One progress line per curve point on stdout.

add_curve_commands(sub) registers both on the subparsers object of bifurc.cli.
JSON: {"curves": [{kind, points: [{re, c_lambda, ...}], stop_reason, statistics}],
"special_points": [{kind, name, c_lambda, re, curve, converged}], "folds"/"hopf", "cost"}.
"""
from __future__ import annotations

import json
import os
import sys

from .params import ParameterError, check_level, make_parameters
from .storage import write_json

__all__ = ["add_curve_commands", "run_foldcurve", "run_neutral"]


def _model_options(p):
    p.add_argument("--p-e", type=float, default=1.95, help="external pressure (finite; default 1.95)")
    p.add_argument("--law", default="new", help="constitutive law: new (default) or old")
    p.add_argument("--outlet", default="parallel", help="outlet condition: parallel (default) or traction-free")
    p.add_argument("--mesh", default="coarse", help="mesh level: coarse (default), medium or fine")
    p.add_argument("--out", metavar="FILE", help="curves file (JSON; checkpoints FILE-stem_trace.npz, "
                   "_0.npz, ...; default foldcurve.json or neutral.json)")
    p.add_argument("--resume", metavar="FILE", help="continue the run of the curves file FILE")
    p.add_argument("--json", metavar="FILE", help="also write the results to FILE as JSON")


def add_curve_commands(sub):
    """Register foldcurve and neutral on argparse subparsers (bifurc.cli build_parser)."""
    p = sub.add_parser("foldcurve", help="limit-point curves in (Re, c_lambda) and their cusp")
    p.add_argument("--c-lambda-start", type=float, help="c_lambda of the Re trace (> 0)")
    p.add_argument("--c-lambda-stop", type=float, help="c_lambda where the curves end (> 0)")
    p.add_argument("--re-start", type=float, default=195.0, help="Re trace start (default 195)")
    p.add_argument("--re-stop", type=float, default=215.0, help="Re trace end, past both folds (default 215)")
    p.add_argument("--ds", type=float, default=20.0, help="first curve step, about c_lambda units (default 20)")
    _model_options(p)
    p.set_defaults(run=run_foldcurve)

    p = sub.add_parser("neutral", help="neutral (Hopf) curves in (Re, c_lambda) from Hopf points on a branch")
    p.add_argument("--c-lambda", type=float, help="c_lambda of the Re trace (> 0)")
    p.add_argument("--re-start", type=float, help="Re trace start (> 0)")
    p.add_argument("--re-stop", type=float, help="Re trace end (> 0)")
    p.add_argument("--branch", default="lower", help="lower (default) or upper")
    p.add_argument("--c-lambda-range", default="10,4000", help="LO,HI: c_lambda interval of the curves (default 10,4000)")
    p.add_argument("--re-max", type=float, default=1000.0, help="curves stop above this Re (default 1000)")
    p.add_argument("--ds", type=float, default=5.0, help="first curve step (default 5)")
    p.add_argument("--backend", default=None, help="eigen solver of the trace: slepc or arpack "
                   "(default slepc if installed, else arpack)")
    _model_options(p)
    p.set_defaults(run=run_neutral)


def _params(args, c_lambda, re=200.0):
    return make_parameters(re=re, c_lambda=c_lambda, p_e=args.p_e, law=args.law, outlet=args.outlet)


_RUN_KEYS = {"foldcurve": ("c_lambda_start", "c_lambda_stop", "re_start", "re_stop", "ds"),
             "neutral": ("c_lambda", "re_start", "re_stop", "branch", "c_lambda_range", "re_max",
                         "ds", "backend")}
_MODEL_KEYS = ("p_e", "law", "outlet", "mesh")


def _start_run(args, command, required):
    """The curves file and checkpoint stem of this run: a new file recording the arguments,
    or (--resume) the arguments read back from the file."""
    if args.resume is not None:
        try:
            with open(args.resume) as f:
                record = json.load(f)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--resume: cannot read the curves file {args.resume}: {exc}") from None
        if record.get("command") != command:
            raise ParameterError(f"--resume: {args.resume} is not a `{command}` curves file")
        for key, value in record["arguments"].items():
            setattr(args, key, value)
        args.out = args.resume
    else:
        missing = [k for k in required if getattr(args, k) is None]
        if missing:
            raise ParameterError(f"{command} needs " + ", ".join("--" + k.replace("_", "-") for k in missing)
                                 + " (or --resume FILE)")
        args.out = args.out or f"{command}.json"
        arguments = {k: getattr(args, k) for k in _RUN_KEYS[command] + _MODEL_KEYS}
        write_json(args.out, {"command": command, "arguments": arguments, "finished": False})
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    print(("resuming " if args.resume else "") + f"curves file {args.out} (checkpoints {stem}_*.npz)",
          flush=True)
    return stem


def _progress(kind):
    state = {"n": 0}

    def callback(branch):
        i = len(branch) - 1
        state["n"] += 1
        extra = f"  omega = {branch.observables['omega'][i]:.6f}" if "omega" in branch.observables else ""
        print(f"  {kind} point {i:4d}: c_lambda = {branch.params[i]:12.6f}  Re = "
              f"{branch.observables['p1'][i]:12.6f}{extra}  newton {branch.newton_iterations[i]}",
              flush=True)
    return callback


def _report(result, kind, args):
    from .curves import curve_points
    curves = [curve_points(b, kind) for b in result["curves"]]
    for i, c in enumerate(curves):
        pts = c["points"]
        print(f"curve {i}: {len(pts)} points, c_lambda {pts[0]['c_lambda']:.6g} -> "
              f"{pts[-1]['c_lambda']:.6g}, Re {pts[0]['re']:.6f} -> {pts[-1]['re']:.6f}; "
              f"{c['stop_reason']}")
    for sp in result["special_points"]:
        extra = f"  omega = {sp['omega']:.6f}" if "omega" in sp else ""
        print(f"  {sp['name']:12s} curve {sp['curve']}: c_lambda = {sp['c_lambda']:.6f}  "
              f"Re = {sp['re']:.6f}{extra}  {'located' if sp['converged'] else 'NOT converged'}")
    cost = {"accepted_points": result["accepted_points"], "lu": result["lu"],
            "lu_per_point": result["lu_per_point"], "seconds_per_point": result["seconds_per_point"],
            "seconds": result["seconds"]}
    print(f"  {cost['accepted_points']} accepted curve points, {cost['lu']} LU "
          f"({cost['lu_per_point']:.2f} per point), {cost['seconds_per_point']:.2f} s per point, "
          f"{cost['seconds']:.1f} s in all")
    summary = {"curves": curves, "special_points": result["special_points"], "cost": cost}
    return summary


def _finish(args, command, summary):
    from .curves import checkpoint_paths
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    _, curve_path = checkpoint_paths(stem)
    summary = dict(command=command, finished=True,
                   arguments={k: getattr(args, k) for k in _RUN_KEYS[command] + _MODEL_KEYS},
                   files=[curve_path(i) for i in range(len(summary["curves"]))], **summary)
    write_json(args.out, summary)
    if args.json:
        write_json(args.json, summary)
    print(f"curves file: {args.out}")
    return 0


def run_foldcurve(args):
    from .channel import Channel
    from .curves import fold_curve_of_channel
    stem = _start_run(args, "foldcurve", ("c_lambda_start", "c_lambda_stop"))
    par = _params(args, args.c_lambda_start)
    ch = Channel(check_level(args.mesh))
    print(f"fold curves, c_lambda {args.c_lambda_start:g} -> {args.c_lambda_stop:g}, p_e = {par.p_e:g}, "
          f"outlet = {par.outlet}, mesh = {ch.level} ({ch.model.n} dofs)")
    result = fold_curve_of_channel(ch, par, args.c_lambda_start, args.c_lambda_stop,
                                   re_start=args.re_start, re_stop=args.re_stop, ds=args.ds,
                                   callback=_progress("fold"), checkpoint=stem,
                                   log=lambda m: print(m, file=sys.stderr))
    print("one-parameter folds at c_lambda = %g: %s" % (args.c_lambda_start,
                                                         ", ".join(f"Re = {r:.6f}" for r in result["folds"])))
    for check in result["fold_check"]:
        print(f"  fold Re = {check['re']:.8f}: curve at c_lambda = {args.c_lambda_start:g} gives "
              f"Re = {check['curve_re']:.8f} (difference {check['difference']:.2e})")
    summary = _report(result, "fold", args)
    summary["folds"] = [{"re": r, "c_lambda": args.c_lambda_start} for r in result["folds"]]
    summary["fold_check"] = result["fold_check"]
    return _finish(args, "foldcurve", summary)


def _range(text):
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise ParameterError(f"--c-lambda-range must be LO,HI (got {text!r})") from None
    if not 0 < lo < hi:
        raise ParameterError(f"--c-lambda-range needs 0 < LO < HI (got {text!r})")
    return lo, hi


def run_neutral(args):
    from .channel import Channel
    from .curves import neutral_curves
    stem = _start_run(args, "neutral", ("c_lambda", "re_start", "re_stop"))
    if args.branch not in ("lower", "upper"):
        raise ParameterError(f"--branch must be lower or upper (got {args.branch!r})")
    backend = args.backend
    if backend is None:
        try:
            import slepc4py  # noqa: F401
            backend = "slepc"
        except ImportError:
            backend = "arpack"
    par = _params(args, args.c_lambda, re=args.re_start)
    ch = Channel(check_level(args.mesh))
    print(f"neutral curves from the {args.branch} branch at c_lambda = {args.c_lambda:g}, "
          f"Re {args.re_start:g} -> {args.re_stop:g}, mesh = {ch.level} ({ch.model.n} dofs)")
    result = neutral_curves(ch, par, args.c_lambda, args.re_start, args.re_stop, label=args.branch,
                            c_lambda_range=_range(args.c_lambda_range), re_max=args.re_max,
                            ds=args.ds, stability={"nev": 6, "band": (1.5, 3), "backend": backend},
                            callback=_progress("hopf"), log=lambda m: print(m, file=sys.stderr),
                            checkpoint=stem)
    print("Hopf points at c_lambda = %g: %s" % (args.c_lambda, ", ".join(
        f"Re = {r:.6f} (omega {w:.6f})" for r, w in result["hopf"]) or "none"))
    summary = _report(result, "hopf", args)
    summary["hopf"] = [{"re": r, "omega": w, "c_lambda": args.c_lambda} for r, w in result["hopf"]]
    return _finish(args, "neutral", summary)

