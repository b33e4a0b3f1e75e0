"""`bifurc branch`: the steady branch in Re (or another parameter) through its limit points."""
from __future__ import annotations

import os
import time

from continuation import Branch

from ..api import Channel, resume
from ..branches import BRANCH_HEADER, BranchRows, branch_labels, check_range
from ..channel import channel_of
from ..params import ParameterError, RunFailed, check_positive
from ..reporting import failure_names, first_line, note
from ..resolution import format_hopf_check
from ..storage import write_json
from .options import (channel_from, check_eigen_args, eigen_args, model_args, parse_band,
                      resolution_record)
from .resume import branch_record, load_branch_file, refuse_contradictions


def add_commands(sub):
    p = sub.add_parser("branch", help="trace the steady branch in Re (or another parameter) "
                       "through the limit points")
    p.add_argument("--param", default="re", help="continuation parameter: re (default), c_lambda, "
                   "p_e or T")
    p.add_argument("--re-start", type=float, help="Re of the first point (> 0; not with --resume)")
    p.add_argument("--re-stop", type=float, help="Re where the trace ends (> 0; not with --resume)")
    p.add_argument("--start", type=float, help="first value of --param (the same as --re-start "
                   "for re)")
    p.add_argument("--stop", type=float, help="last value of --param")
    p.add_argument("--re", type=float, help="Reynolds number of a trace in another parameter (> 0)")
    p.add_argument("--branch", help="with --param other than re: start on this branch (upper, "
                   "intermediate, lower; default the first met from low Re)")
    p.add_argument("--ds", type=float, default=0.5, help="first arclength step (> 0; default 0.5)")
    p.add_argument("--out", metavar="FILE", help="branch file, saved after every point (default branch.npz)")
    p.add_argument("--resume", metavar="FILE", help="continue the run saved in FILE")
    p.add_argument("--store", default="special", help="states kept in the file: special (default), all, none")
    p.add_argument("--stability", action="store_true", help="eigenvalues at every point; locate "
                   "eigenvalue crossings (folds, Hopf points)")
    eigen_args(p)
    model_args(p, re_required=False)
    p.set_defaults(run=run_branch)


def check_branch_hopf_points(result, summary):
    """--check-resolution of a branch: every located Hopf point relocated on the next rung."""
    rows = []
    if any(sp.state is None for sp in result.data.special(kind="hopf")):
        note("--check-resolution: Hopf points without a stored state (--store none) are not checked")
    for h in result.hopf:
        row = h.check_resolution(log=note)
        print(format_hopf_check(row), flush=True)
        rows.append(row)
    summary.setdefault("resolution", {})["check"] = rows
    return rows


def branch_saved(path, since, resume_with="--resume"):
    """What the branch file at `path` holds, for a failure message (nothing if it was not
    written since the time.perf_counter() value `since`; None: it is a resumed file), and
    how to resume it when the engine can (an interrupted trace)."""
    try:
        started = time.time() - (time.perf_counter() - since) if since is not None else None
        if started is not None and os.path.getmtime(path) < started - 1.0:   # an older run's
            return "nothing was saved"
        b = Branch.load(path)
    except Exception:
        return "nothing was saved"
    hint = f" (resume with {resume_with} {path})" if b.stop_reason.startswith("interrupted") else ""
    return f"the {len(b)} points computed are saved in {path}{hint}"


def check_finished(branch, param, stop, out):
    """A trace that ended before its stop value (steps failed down to ds_min, max_steps) is
    a continuation failure: RunFailed naming where and the file."""
    reason = branch.stop_reason
    if not (reason.startswith("step failed") or reason.startswith("max_steps")):
        return
    where = f"{param} = {branch.params[-1]:.6g} ({branch_labels(branch)[-1]} branch)"
    raise RunFailed(f"continuation in {param} stopped at {where} before {param} = {stop:g}: "
                    f"{first_line(reason)}; the {len(branch)} points computed are saved in {out} "
                    f"(a smaller --ds may pass)")


def _branch_setup(args):
    """(param, start, stop, par, channel, out) of a new or resumed trace, after every check."""
    check_eigen_args(args)
    if args.store not in ("special", "all", "none"):
        raise ParameterError(f"store must be special, all or none (got {args.store!r})")
    if args.resume is not None:
        saved = load_branch_file(args.resume)
        refuse_contradictions(args, branch_record(saved), normalize={"band": parse_band})
        meta = saved.settings["metadata"]
        ch = channel_of(meta, kind=Channel)
        rec = branch_record(saved)
        return meta.get("parameter", "re"), rec["start"], rec["stop"], ch.par, ch, args.resume
    param = args.param
    start = args.start if args.start is not None else (args.re_start if param == "re" else None)
    stop = args.stop if args.stop is not None else (args.re_stop if param == "re" else None)
    if start is None or stop is None:
        raise ParameterError("branch needs --start and --stop (--re-start and --re-stop for Re), "
                             "or --resume FILE")
    if param != "re" and args.re is None:
        raise ParameterError(f"a trace in {param} needs --re (the Reynolds number, > 0)")
    check_range(param, start, stop, outside_range=args.outside_range)
    if not check_positive("ds", args.ds) >= 1e-5:
        raise ParameterError(f"ds must be >= 1e-05, the smallest step (got {args.ds!r})")
    ch = channel_from(args, re=start if param == "re" else args.re)
    if param != "re":
        ch = ch.with_parameters(**{param: float(start)})
    return param, start, stop, ch.par, ch, args.out or "branch.npz"


def run_branch(args):
    param, start, stop, par, ch, out = _branch_setup(args)
    t0 = time.perf_counter()
    print(f"steady branch, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, law = {par.law}, "
          f"outlet = {par.outlet}, mesh = {ch.level} ({ch.model.n} dofs); "
          + (f"resuming {args.resume}" if args.resume else f"{param} {start:g} -> {stop:g}")
          + f"; saved to {out} after every point", flush=True)
    print(BRANCH_HEADER.replace("         Re", f"{param:>11}"), flush=True)
    rows = BranchRows(param)
    with failure_names(lambda: f"continuation in {param} {rows.where()}",
                       lambda: branch_saved(out, None if args.resume else t0)):
        if args.resume:
            result = resume(args.resume, callback=rows, log=note)
        else:
            result = ch.branch(**{param: (start, stop)}, stability=args.stability, nev=args.nev,
                               band=parse_band(args.band), backend=args.backend, ds=args.ds,
                               store=args.store, out=out, log=note, callback=rows,
                               branch=args.branch if param != "re" else None)
    branch = result.data
    rows(branch)                      # a resumed finished branch: all of it
    summary = result.to_json()
    stability = branch.settings.get("metadata", {}).get("stability")
    print(f"stopped: {branch.stop_reason}")
    for sp in summary["special_points"]:
        extra = (f"  omega = {sp['omega']:.6f}  period = {sp['period']:.4f}  |Re mu| = "
                 f"{abs(sp['mu_real']):.1e}  stability {sp['stability']} ({sp['branch']} branch)"
                 + (f"  l1 = {sp['l1']:+.4g} ({sp['criticality']}; cycles Re - Re_H = "
                    f"{sp['law']:+.4g} A^2)" if "l1" in sp else "")
                 if sp["kind"] == "hopf" else "")
        print(f"  {sp['kind']:5s} {param} = {sp[param]:.6f}  y_min = {sp['y_min']:.6f}  "
              f"y_max = {sp['y_max']:.6f}  p_mid = {sp['p_mid']:.6f}{extra}")
    if stability is not None or "eigen_band" in summary["statistics"]:
        print(f"  eigenvalues searched: {summary['statistics'].get('eigen_band')}")
        summary["resolution"] = resolution_record(ch, "eigenvalues and Hopf points")
        if getattr(args, "check_resolution", False) and param != "re":
            note(f"--check-resolution: the Hopf points of a trace in {param} are not relocated "
                 "(the check solves the Hopf system in Re)")
        elif getattr(args, "check_resolution", False):
            with failure_names("--check-resolution of the Hopf points",
                               lambda: branch_saved(out, None if args.resume else t0)):
                check_branch_hopf_points(result, summary)
    st = summary["statistics"]
    print(f"  {st.get('accepted_steps', 0)} steps, {st.get('newton_iterations', 0)} Newton iterations, "
          f"{st.get('factorizations', 0)} factorisations "
          f"({st['factorizations_per_step']:.2f} per step), {st.get('wall_time', 0):.1f} s")
    if args.json:
        write_json(args.json, summary)
    check_finished(branch, param, stop, out)
    return 0

