"""`bifurc cycle`: time integration from a perturbed steady state to a limit cycle."""
from __future__ import annotations

import json
import os
import time

import numpy as np

from ..api import Channel, resume
from ..channel import channel_of
from ..cycles import START_AMPLITUDE, START_BAND, load_checkpoint_meta
from ..params import ParameterError, check_positive
from ..reporting import failure_names, note
from ..storage import write_json
from .options import channel_from, model_args, parse_band, print_table
from .resume import cycle_record, refuse_contradictions


def add_commands(sub):
    p = sub.add_parser("cycle", help="time integration from a perturbed steady state to a limit cycle")
    p.add_argument("--branch", default="upper", help="upper (default) or lower")
    p.add_argument("--start", default="perturb", help="perturb (c_lambda + 1 %%, default) or hopf")
    p.add_argument("--dt", type=float, default=0.01, help="time step (> 0; default 0.01)")
    p.add_argument("--amplitude", type=float, help="with --start hopf: the size of the eigenvector "
                   f"perturbation relative to the state, max|dU| / max|U| (> 0; default {START_AMPLITUDE:g}); "
                   "start near the cycle's own size to reach it quickly")
    p.add_argument("--band", help="with --start hopf: OMEGA_MAX,N: the eigenvalues searched, 0 <= Im mu "
                   f"<= OMEGA_MAX (N targets; default {START_BAND[0]:g},{START_BAND[1]}); the start's pair must be in it (the "
                   "resolved c_lambda = 100 Hopf mode has omega 3.17: 4,5)")
    p.add_argument("--omega", type=float, help="with --start hopf: the pair nearest i OMEGA (> 0; "
                   "default: the least stable pair of the band)")
    until = p.add_mutually_exclusive_group()
    until.add_argument("--periods", type=int, help="stop after N periods of p_mid (not with --t-end)")
    until.add_argument("--t-end", type=float, help="stop at time T (not with --periods)")
    p.add_argument("--out", metavar="FILE", help="checkpoint file (default cycle.npz), with FILE.meta.json")
    p.add_argument("--resume", metavar="FILE", help="continue the run checkpointed in FILE")
    model_args(p, re_required=False)
    p.add_argument("--re", type=float, help="Reynolds number (> 0)")
    p.set_defaults(run=cycle_command)


def _cycle_saved(path, started):
    """What the cycle checkpoint at `path` holds, for a failure message."""
    try:
        if not started or not os.path.isfile(path):
            return "nothing was saved"
        with np.load(path, allow_pickle=False) as z:
            t, steps = float(z["ts"][-1]), json.loads(str(z["stats"]))["steps"]
    except Exception:
        return "nothing was saved"
    return (f"the {steps} steps computed (t = 0 ... {t:.6g}) are saved in {path} "
            f"(resume with --resume {path})")


def cycle_command(args):
    """`bifurc cycle` (arguments: add_commands above): checks, --resume refusals, one progress line per
    period on stderr, a failure message naming the checkpoint."""
    if args.resume is not None:
        meta = load_checkpoint_meta(args.resume)
        refuse_contradictions(args, cycle_record(meta), normalize={
            "band": lambda b: parse_band(b) if isinstance(b, str) else (float(b[0]), int(b[1]))})
        ch = channel_of(meta, kind=Channel)
        par = ch.par
        branch, out = meta["branch"], args.resume
    else:
        if args.re is None:
            raise ParameterError("cycle needs --re (or --resume FILE)")
        ch = channel_from(args)
        par = ch.par
        if args.branch not in ("upper", "lower"):
            raise ParameterError(f"branch must be upper or lower (got {args.branch!r})")
        if args.start not in ("perturb", "hopf"):
            raise ParameterError(f"start must be perturb or hopf (got {args.start!r})")
        check_positive("dt", args.dt)
        if args.amplitude is not None:
            if args.start != "hopf":
                raise ParameterError("--amplitude applies to --start hopf only")
            check_positive("amplitude", args.amplitude)
        if (args.band is not None or args.omega is not None) and args.start != "hopf":
            raise ParameterError("--band and --omega apply to --start hopf only")
        if args.omega is not None:
            check_positive("omega", args.omega)
        if args.periods is None and args.t_end is None:
            raise ParameterError("cycle needs --periods N (>= 1) or --t-end T (> 0)")
        if args.periods is not None and args.periods < 1:
            raise ParameterError(f"periods must be >= 1 (got {args.periods})")
        if args.t_end is not None:
            check_positive("t_end", args.t_end)
        branch, out = args.branch, args.out or "cycle.npz"
    state = {"t": 0.0, "steps": 0, "line": time.perf_counter(), "started": args.resume is not None}

    def step(info):
        if "stepping" not in state:                     # the clock starts at the first step
            state.update(stepping=True, line=time.perf_counter())
        state.update(t=info["t"], steps=info["steps"], started=True)
        if time.perf_counter() - state["line"] > 30:    # no period for 30 s: say where it is
            state["line"] = time.perf_counter()
            note(f"  t = {info['t']:.4f}, {info['steps']} steps, no new period yet")

    def period(k, cycle, t):
        state["line"] = time.perf_counter()
        note(f"  period {k}: T = {cycle['period']:.5f}, amplitude of p_mid {cycle['amplitude']:.4e}, "
             f"mean {cycle['mean']:.6f} (t = {t:.4f}, {state['steps']} steps)")

    where = f"Re = {par.re:g}, c_lambda = {par.c_lambda:g}, {branch} branch, mesh {ch.level}"
    with failure_names(lambda: (f"time integration at t = {state['t']:.6g} ({where})" if state["started"]
                                else f"start state of the cycle ({where})"),
                       lambda: _cycle_saved(out, state["started"])):
        if args.resume is not None:
            result = resume(args.resume, callback=step, log=note, on_period=period)
        else:
            result = ch.cycle(branch=args.branch, start=args.start, dt=args.dt, periods=args.periods,
                              t_end=args.t_end, out=out, callback=step, log=note, on_period=period,
                              amplitude=args.amplitude or START_AMPLITUDE,
                              band=parse_band(args.band) if args.band else START_BAND, omega=args.omega)
    s = result.summary
    rows = [("state", s["state"]), ("stop reason", s["stop_reason"]), ("cycles", s["cycles"]),
            ("period", s["period"]), ("amplitude of p_mid", s["amplitude_p_mid"]),
            ("mean p_mid", s["mean_p_mid"]),
            ("steady p_mid", s["steady_p_mid"]), ("final p_mid", ch.observables(result.U)["p_mid"]),
            ("steps", s["steps"]), ("dt", s["dt"])]
    for kind in ("steady", "average", "excess"):
        for k, v in s["energy"].get(kind, {}).items():
            rows.append((f"{k} ({kind})", v))
    rows += [("time per step s", s["timing"]["per_step_s"]), ("total s", s["timing"]["total_s"]),
             ("checkpoint", out)]
    print_table(f"unsteady run, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, {s['branch']} branch, "
                 f"start {s['start']}, mesh {ch.level}", [r for r in rows if r[1] is not None])
    if args.json:
        write_json(args.json, s)
    return 0

