"""The `bifurc foldcurve` and `bifurc neutral` subcommands (curves in the Re-c_lambda plane).

    bifurc foldcurve --c-lambda-start A --c-lambda-stop B [--re-start R0 --re-stop R1]
                     [--stop-at-cusp] [MODEL OPTIONS] [--out F.json] [--json F]
    bifurc neutral --c-lambda C --re-start A --re-stop B [--branch lower|upper]
                   [--c-lambda-range LO,HI] [--re-max R] [--band W,N] [--nev K]
                   [--zero-hopf [--zero-hopf-nev K]] [MODEL OPTIONS] [--out F.json] [--json F]
    bifurc foldcurve --resume F.json      (or bifurc neutral --resume F.json)

MODEL OPTIONS are those of every command (bifurc.cli.options.model_args): --p-e, --law, --outlet,
--wall-mass, --wall-damping, --mesh.

The curves file F.json (default foldcurve.json / neutral.json) records the command's
arguments (parameters, mesh, outlet) from the start and the results at the end; the trace
and each curve are checkpointed after every point in F_trace.npz, F_0.npz, F_1.npz, ...
(with the borders of the bordered matrices beside them, F_0.borders.npz, ...). A killed
run continues with --resume F.json. One progress line per curve point on stdout (point,
Newton iterations, LUs, seconds), flushed also when stdout is a file or a pipe.

add_commands(sub) registers both on the subparsers object of bifurc.cli.
JSON: {"curves": [{kind, points: [{re, c_lambda, ...}], stop_reason, statistics}],
"special_points": [{kind, name, c_lambda, re, curve, converged}], "folds"/"hopf", "cost"};
neutral's double-Hopf points (kind "double_hopf") also carry curves [i, j], omega, omega2,
newton_iterations, residual and crossing_estimate (bifurc.curves.double_hopf_rows).
"""
from __future__ import annotations

import json
import sys

import argparse

from continuation.branch import goes_on

from ..curve_checkpoints import checkpoint_paths
from ..params import ParameterError, check_re
from ..storage import write_json
from .options import channel_from, model_args, parse_band, resolution_record
from .resume import refuse_contradictions

__all__ = ["add_commands", "run_foldcurve", "run_neutral"]


def _model_options(p, trace_c_lambda):
    """The model options every command takes (bifurc.cli.options.model_args: p_e, law, outlet, wall
    mass and damping, mesh, json), then the curves file options. trace_c_lambda: --c-lambda
    is the c_lambda of the Re trace (neutral; required, so no default) or not an option of
    the command (foldcurve, which has --c-lambda-start/--c-lambda-stop)."""
    model_args(p, re_required=False)
    p.set_defaults(c_lambda=None)
    for action in p._actions:
        if action.dest == "c_lambda":
            action.help = "c_lambda of the Re trace (> 0)" if trace_c_lambda else argparse.SUPPRESS
    p.add_argument("--out", metavar="FILE", help="curves file (JSON; checkpoints FILE-stem_trace.npz, "
                   "_0.npz, ...; default foldcurve.json or neutral.json)")
    p.add_argument("--resume", metavar="FILE", help="continue the run of the curves file FILE")


def add_commands(sub):
    """Register foldcurve and neutral on argparse subparsers (bifurc.cli build_parser)."""
    p = sub.add_parser("foldcurve", help="limit-point curves in (Re, c_lambda) and their cusp")
    p.add_argument("--c-lambda-start", type=float, help="c_lambda of the Re trace (> 0)")
    p.add_argument("--stop-at-cusp", action="store_true", help="end the first curve just past "
                   "its cusp instead of following it back to --c-lambda-start")
    p.add_argument("--c-lambda-stop", type=float, help="c_lambda where the curves end (> 0)")
    p.add_argument("--re-start", type=float, default=195.0, help="Re trace start (default 195)")
    p.add_argument("--re-stop", type=float, default=215.0, help="Re trace end, past both folds (default 215)")
    p.add_argument("--ds", type=float, default=20.0, help="first curve step, about c_lambda units (default 20)")
    p.add_argument("--max-steps", type=int, default=400, help="accepted points per curve at most (default 400; with --resume a new "
                   "budget: ends a crawling curve where it is, or extends one stopped by it)")
    _model_options(p, trace_c_lambda=False)
    p.set_defaults(run=run_foldcurve)

    p = sub.add_parser("neutral", help="neutral (Hopf) curves in (Re, c_lambda) from Hopf points on a branch")
    p.add_argument("--re-start", type=float, help="Re trace start (> 0)")
    p.add_argument("--re-stop", type=float, help="Re trace end (> 0)")
    p.add_argument("--branch", default="lower", help="lower (default) or upper")
    p.add_argument("--c-lambda-range", default="10,4000", help="LO,HI: c_lambda interval of the curves (default 10,4000)")
    p.add_argument("--re-max", type=float, default=1000.0, help="curves stop above this Re (default 1000)")
    p.add_argument("--ds", type=float, default=5.0, help="first curve step (default 5)")
    p.add_argument("--max-steps", type=int, default=300, help="accepted points per curve at most (default 300; with --resume a new "
                   "budget: ends a crawling curve where it is, or extends one stopped by it)")
    p.add_argument("--backend", default=None, help="eigen solver of the trace: slepc or arpack "
                   "(default slepc if installed, else arpack)")
    p.add_argument("--band", default="1.5,3", help="OMEGA_MAX,N: the band 0 <= Im mu <= "
                   "OMEGA_MAX of the trace's stability, one shift per 1.5 of it (N: targets of "
                   "the strict solve) (default 1.5,3)")
    p.add_argument("--nev", type=int, default=6, help="eigenvalues per shift at least (default 6)")
    p.add_argument("--zero-hopf", action="store_true", help="locate zero-Hopf (fold-Hopf) "
                   "points on the curves: a real eigenvalue through 0, from shift-invert at "
                   "0 and i omega at every test (1 real + 1 complex LU more per point)")
    p.add_argument("--zero-hopf-nev", type=int, default=4, help="eigenvalues per target of "
                   "the zero-Hopf test (default 4)")
    p.add_argument("--check-resolution", action="store_true", help="relocate the first, middle "
                   "and last point of every curve on the next mesh rung (every count x1.25) and "
                   "report the differences in Re and omega")
    p.add_argument("--lyapunov", action="store_true", help="the first Lyapunov coefficient l1 "
                   "at every curve point (four LUs more per point) and the generalised-Hopf "
                   "(Bautin) points where it changes sign")
    p.add_argument("--curve", type=int, default=None, help="with --resume: go on with curve K "
                   "only (0, 1, ...; the others are reported as saved), e.g. to take the other "
                   "direction first while one curve crawls")
    _model_options(p, trace_c_lambda=True)
    p.set_defaults(run=run_neutral)




def _max_steps(args):
    if args.max_steps is None or args.max_steps < 1:
        raise ParameterError(f"--max-steps must be >= 1 (got {args.max_steps!r})")
    return int(args.max_steps)


def _channel(args, c_lambda, re=200.0):
    """The problem of a curves run: the model options, c_lambda of the trace, Re."""
    return channel_from(args, re=re, c_lambda=float(c_lambda))


_RUN_KEYS = {"foldcurve": ("c_lambda_start", "c_lambda_stop", "re_start", "re_stop", "ds",
                           "stop_at_cusp", "max_steps"),
             "neutral": ("c_lambda", "re_start", "re_stop", "branch", "c_lambda_range", "re_max",
                         "ds", "backend", "band", "nev", "max_steps", "zero_hopf",
                         "zero_hopf_nev", "lyapunov")}
_MODEL_KEYS = ("p_e", "law", "outlet", "wall_mass", "wall_damping", "mesh", "outside_range")


def _start_run(args, command, required):
    """The curves file and checkpoint stem of this run: a new file recording the arguments,
    or (--resume) the arguments read back from the file."""
    if command == "foldcurve" and getattr(args, "c_lambda", None) is not None:
        raise ParameterError("foldcurve has no --c-lambda: the curves run from --c-lambda-start "
                             "to --c-lambda-stop")
    if args.resume is not None:
        try:
            with open(args.resume) as f:
                record = json.load(f)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--resume: cannot read the curves file {args.resume}: {exc}") from None
        if record.get("command") != command:
            raise ParameterError(f"--resume: {args.resume} is not a `{command}` curves file")
        # an option typed with --resume must agree with the file (bifurc.cli.resume)
        # --check-resolution adds a report and changes no curve: it may be asked for on a
        # resumed (or finished) run, e.g. after the curves are done
        # --max-steps is a budget, not a property of the curves: a resumed run may end a
        # crawling curve where it is (a budget at or below its points) or extend a finished one
        refuse_contradictions(args, record["arguments"],
                              free=("json", "check_resolution", "curve", "max_steps"),
                              normalize={"c_lambda_range": _range, "band": parse_band})
        budget = args.max_steps if "max_steps" in getattr(args, "given_options", ()) else None
        for key, value in record["arguments"].items():
            setattr(args, key, value)
        if budget is not None and budget != record["arguments"].get("max_steps"):
            # written at once: a run killed before its end must not go back to the old budget
            args.max_steps = record["arguments"]["max_steps"] = budget
            write_json(args.resume, record)
        args.out = args.resume
    else:
        if getattr(args, "curve", None) is not None:
            raise ParameterError("--curve K continues one curve of a run: it needs --resume FILE")
        missing = [k for k in required if getattr(args, k) is None]
        if missing:
            raise ParameterError(f"{command} needs " + ", ".join("--" + k.replace("_", "-") for k in missing)
                                 + " (or --resume FILE)")
        # the Re bounds in the steady model's range (bifurc.params.RE_MAX) unless --outside-range
        for name in ("re_start", "re_stop", "re_max"):
            if getattr(args, name, None) is not None:
                check_re(name, getattr(args, name), args.outside_range)
        args.out = args.out or f"{command}.json"
        arguments = {k: getattr(args, k) for k in _RUN_KEYS[command] + _MODEL_KEYS}
        write_json(args.out, {"command": command, "arguments": arguments, "finished": False})
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    print(("resuming " if args.resume else "") + f"curves file {args.out} (checkpoints {stem}_*.npz)",
          flush=True)
    return stem


def _progress(kind):
    """One line per accepted curve point on stdout, flushed (so also into a file or a pipe):
    the point, its Newton iterations, its LU factorisations (bifurc.curves keeps the running
    count in the branch's statistics["curve_lu"]) and its wall time (the first point's
    includes the trace)."""
    import time
    state = {"lu": 0, "t": time.perf_counter()}

    def callback(branch):
        i = len(branch) - 1
        now = time.perf_counter()
        lu = branch.statistics.get("curve_lu", state["lu"])
        extra = f"  omega = {branch.observables['omega'][i]:.6f}" if "omega" in branch.observables else ""
        print(f"  {kind} point {i:4d}: c_lambda = {branch.params[i]:12.6f}  Re = "
              f"{branch.observables['p1'][i]:12.6f}{extra}  newton {branch.newton_iterations[i]}"
              f"  LU {lu - state['lu']}  {now - state['t']:.1f} s", flush=True)
        state.update(lu=lu, t=now)
    return callback


def _report(summary):
    """Print the curves, special points and cost of a curves run's summary (Curves.summary)."""
    curves = summary["curves"]
    for i, c in enumerate(curves):
        pts = c["points"]
        print(f"curve {i}: {len(pts)} points, c_lambda {pts[0]['c_lambda']:.6g} -> "
              f"{pts[-1]['c_lambda']:.6g}, Re {pts[0]['re']:.6f} -> {pts[-1]['re']:.6f}; "
              f"{c['stop_reason']}")
        if pts and "omega" in pts[0]:
            omegas = [q["omega"] for q in pts]
            lowest = min(pts, key=lambda q: q["re"])
            print(f"  omega {min(omegas):.6f} - {max(omegas):.6f}; lowest Re {lowest['re']:.6f} "
                  f"at c_lambda {lowest['c_lambda']:.6g}")
        if pts and "l1" in pts[0]:
            l1 = [q["l1"] for q in pts]
            print(f"  l1 {min(l1):.4e} - {max(l1):.4e} (first point {l1[0]:.6e}; "
                  f"{'supercritical' if max(l1) < 0 else 'subcritical' if min(l1) > 0 else 'both'})")
    for sp in summary["special_points"]:
        extra = f"  omega = {sp['omega']:.6f}" if "omega" in sp else ""
        if "omega2" in sp:
            extra += f" and {sp['omega2']:.6f} (curves {sp['curves'][0]}, {sp['curves'][1]})"
        if "real_eigenvalue" in sp:
            extra += f"  real eigenvalue {sp['real_eigenvalue']:.3e}"
        if "l1" in sp:
            extra += f"  l1 {sp['l1']:.3e}"
        print(f"  {sp['name']:12s} curve {sp['curve']}: c_lambda = {sp['c_lambda']:.6f}  "
              f"Re = {sp['re']:.6f}{extra}  {'located' if sp['converged'] else 'NOT converged'}")
    cost = summary["cost"]
    print(f"  {cost['accepted_points']} accepted curve points, {cost['lu']} LU "
          f"({cost['lu_per_point']:.2f} per point), {cost['seconds_per_point']:.1f} s per point "
          f"({cost['curve_seconds']:.0f} s of curves over all runs; this run {cost['seconds']:.1f} s)")


def _finish(args, command, summary):
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    _, curve_path = checkpoint_paths(stem)
    # a run that went on with one curve (--curve) is finished only when every curve is
    unfinished = [i for i, c in enumerate(summary["curves"]) if goes_on(c["stop_reason"])]
    summary = dict(command=command, finished=not unfinished,
                   arguments={k: getattr(args, k) for k in _RUN_KEYS[command] + _MODEL_KEYS},
                   files=[curve_path(i) for i in range(len(summary["curves"]))], **summary)
    write_json(args.out, summary)
    if args.json:
        write_json(args.json, summary)
    print(f"curves file: {args.out}")
    return 0


def run_foldcurve(args):
    stem = _start_run(args, "foldcurve", ("c_lambda_start", "c_lambda_stop"))
    ch = _channel(args, args.c_lambda_start)
    par = ch.par
    print(f"fold curves, c_lambda {args.c_lambda_start:g} -> {args.c_lambda_stop:g}, p_e = {par.p_e:g}, "
          f"outlet = {par.outlet}, mesh = {ch.level} ({ch.model.n} dofs)")
    curves = ch.fold_curves((args.c_lambda_start, args.c_lambda_stop), re=(args.re_start, args.re_stop),
                            ds=args.ds, max_steps=_max_steps(args), stop_at_cusp=bool(args.stop_at_cusp),
                            checkpoint=stem, callback=_progress("fold"),
                            log=lambda m: print(m, file=sys.stderr))
    summary = curves.summary
    print("one-parameter folds at c_lambda = %g: %s" % (args.c_lambda_start,
                                                         ", ".join(f"Re = {f['re']:.6f}" for f in summary["folds"])))
    for check in summary["fold_check"]:
        print(f"  fold Re = {check['re']:.8f}: curve at c_lambda = {args.c_lambda_start:g} gives "
              f"Re = {check['curve_re']:.8f} (difference {check['difference']:.2e})")
    _report(summary)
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
    band = parse_band(args.band)
    if getattr(args, "zero_hopf", False) and not (isinstance(args.zero_hopf_nev, int) and args.zero_hopf_nev >= 1):
        raise ParameterError(f"--zero-hopf-nev must be >= 1 (got {args.zero_hopf_nev!r})")
    ch = _channel(args, args.c_lambda, re=args.re_start)
    print(f"neutral curves from the {args.branch} branch at c_lambda = {args.c_lambda:g}, "
          f"Re {args.re_start:g} -> {args.re_stop:g}, mesh = {ch.level} ({ch.model.n} dofs)")
    curves = ch.neutral_curves((args.re_start, args.re_stop), _range(args.c_lambda_range), branch=args.branch,
                               re_max=args.re_max, ds=args.ds, max_steps=_max_steps(args), nev=args.nev,
                               band=band, backend=backend, zero_hopf=bool(getattr(args, "zero_hopf", False)),
                               zero_hopf_nev=args.zero_hopf_nev, lyapunov=bool(getattr(args, "lyapunov", False)),
                               checkpoint=stem, only=args.curve, callback=_progress("hopf"),
                               log=lambda m: print(m, file=sys.stderr))
    summary = curves.summary
    print("Hopf points at c_lambda = %g: %s" % (args.c_lambda, ", ".join(
        f"Re = {h['re']:.6f} (omega {h['omega']:.6f})" for h in summary["hopf"]) or "none"))
    _report(summary)
    summary["resolution"] = resolution_record(ch, "neutral curves")
    if getattr(args, "check_resolution", False):
        summary["resolution"]["check"] = curves.check_resolution(
            saved=_saved_check(args.out), on_row=lambda rows: _save_check(args.out, rows))
    return _finish(args, "neutral", summary)


def _saved_check(path):
    """The rows of an earlier --check-resolution of this curves file (finished or not)."""
    try:
        with open(path) as f:
            return json.load(f).get("resolution", {}).get("check") or []
    except (OSError, ValueError):
        return []


def _save_check(path, rows):
    """The check's rows so far, in the curves file (an interrupted check keeps them)."""
    with open(path) as f:
        record = json.load(f)
    record.setdefault("resolution", {})["check"] = rows
    write_json(path, record)
