"""`bifurc orbit --continue-to` and `--resume`: the cycle family in Re from the start's orbit,
checkpointed after every point, and its resume (bifurc/cli/orbit.py runs the start).

With --out F the family's continuation.Branch goes to family_checkpoint_path(F) after every point
(solvers.orbit_family.continue_orbits checkpoint=: the engine's state, the special points found,
and this command's record: its options and, as of the last point whose row was written, the
number of rows of F, the post-processing counts and the last steady state); `bifurc orbit
--resume F` continues it with the run's settings (RECORDED: an option given with it must agree,
else exit 2 naming the difference).  The checkpoint of a point is written before its row: a
resume computes the rows of the points the checkpoint holds beyond its record (at most one).
"""
from __future__ import annotations

import os
import time

import numpy as np

from solvers.orbit_branch import OldFamilyFormat, load_family
from solvers.orbit_events import crossing_value
from solvers.orbits import OrbitStats, Trajectory

from ..api import Channel
from ..orbits import (ChannelOrbitProblem, channel_family, family_checkpoint_path, load_orbit_file,
                      orbit_cost)
from ..params import ParameterError, check_level, parameters_from_info
from ..reporting import failure_names
from ..storage import json_ready
from .options import parse_band
from .orbit_run import OrbitRun, finish_run, multiplier_options
from .resume import model_record, refuse_contradictions


__all__ = ["RECORDED", "orbit_record", "orbit_family", "resume_orbit"]

def special_row(d):
    """JSON view of a special point of the family (solvers.orbit_family.continue_orbits): kind,
    Re, T, arclength, bracketing points, leading multipliers, refined (an orbit was converged
    there) and the test function |mu| - 1 of the crossing multiplier (None at a fold)."""
    mu = d.get("multipliers")
    row = {k: v for k, v in d.items() if k not in ("orbit", "multipliers")}
    row["multipliers"] = [[float(z.real), float(z.imag)] for z in (mu if mu is not None else [])]
    row["refined"] = d.get("orbit") is not None
    row["test_function"] = (crossing_value(np.asarray(mu), d["kind"])
                            if mu is not None and d["kind"] in ("period_doubling", "neimark_sacker") else None)
    return row


# the `orbit` options a family checkpoint records (with the model's); a resume takes them from it
RECORDED = ("branch", "from_hopf", "continue_to", "steps", "amplitude", "tol", "ds", "grow_to", "from_orbit",
            "orbit_index", "omega", "multipliers", "multiplier_radius", "band")


def orbit_record(args, params_info, mesh):
    """{dest: value} of the options a family checkpoint records: the model's (params_info of the
    start's steady state, mesh level) and RECORDED."""
    return {**model_record(params_info, mesh), **{k: getattr(args, k) for k in RECORDED}}


def orbit_family(args, run, stats, orbit=None, resume=None):
    """The family from `orbit` to --continue-to (or from the checkpoint resume: a
    solvers.orbit_branch.FamilyCheckpoint), a row per point; with --out checkpointed after
    every point in family_checkpoint_path(--out) (the solver's state, the rows so far, the last
    steady state)."""
    problem = run.problem
    saved = resume.extra if resume else None
    post = OrbitStats(**saved["post"]) if saved else OrbitStats()   # the maps recomputed for the rows
    found = [special_row(d) for d in resume.family.special] if resume else []
    rows_before = resume.metadata["rows_before"] if resume else len(run.rows)   # rows of the start
    mark = [vars(stats).copy(), time.perf_counter()]
    # what the checkpoint records of this command, as of the last row written (continue_orbits
    # saves a point before its row is computed)
    written = {"orbits": len(run.rows), "post": vars(post).copy(), "steady": run.steady[-1]}

    def point(q):
        cost = orbit_cost(stats, time.perf_counter() - mark[1], since=mark[0])
        traj = Trajectory(problem, q.U0, q.T, q.p, args.steps, factorize=problem.factorize,
                          dense_limit=0, stats=post)
        run.record(traj, q.multipliers, "family", cost)
        del traj
        mark[:] = [vars(stats).copy(), time.perf_counter()]
        written.update(orbits=len(run.rows), post=vars(post).copy(), steady=run.steady[-1])

    def special(d):
        # as found: a long family run that is stopped keeps its located points
        found.append(special_row(d))
        g = found[-1]["test_function"]
        how = ("interpolated (refinement failed)" if not found[-1]["refined"] else
               "refined" + (f", test function {g:+.1e}" if g is not None else ""))
        print(f"  {d['kind']} at Re {d['p']:.8f} (T {d['T']:.6f}), {how}", flush=True)
        run.out["family"] = {"stop_reason": None, "special": found}
        run.write()
    path = family_checkpoint_path(args.out) if args.out else None
    params = run.out["params"]
    meta = json_ready({"command": "orbit", "params": params, "record": orbit_record(args, params, run.ch.level),
                       "rows_before": rows_before})
    if path:
        print(f"  family checkpoint {path}, rewritten after every point (resume with bifurc orbit "
              f"--resume {args.out})", flush=True)
    if resume:      # the points the checkpoint holds beyond the rows written (at most the last one)
        for q in resume.family.points[1 + len(run.rows) - rows_before:]:
            point(q)

    def saved_text():
        where = f"the {len(run.rows)} orbits computed are saved in {args.out}" if args.out else "nothing was saved"
        return where + (f" (family checkpoint {path}: resume with --resume {args.out})" if path else "")
    with failure_names(lambda: f"orbit family after Re = {run.rows[-1]['p']:.6g} ({len(run.rows)} orbits)"
                       if run.rows else "orbit family", saved_text):
        family = channel_family(problem, orbit, args.continue_to, ds=args.ds, tol=args.tol, callback=point,
                                on_special=special, checkpoint=path, resume=path if resume else None,
                                metadata=None if resume else meta, checkpoint_extra=lambda: dict(written),
                                stats=stats, **multiplier_options(args))
    run.out["family"] = {"stop_reason": family.stop_reason, "stats": family.stats,
                         "postprocessing": orbit_cost(post), "special": found}
    print(f"  family: {len(family.points)} orbits, stop: {family.stop_reason}, special points: "
          + ("; ".join(f"{d['kind']} at Re {d['p']:.5f} (T {d['T']:.5f})" for d in found) or "none"))


def resume_orbit(args):
    """`bifurc orbit --resume F`: the family of the run whose --out was F, from its checkpoint
    (family_checkpoint_path(F)) with the run's settings; given options must agree with them."""
    path = args.resume
    ckpt = family_checkpoint_path(path)
    if not os.path.isfile(path):
        raise ParameterError(f"--resume: no such file {path}")
    if not os.path.isfile(ckpt):
        raise ParameterError(f"--resume: {path} has no family checkpoint ({ckpt} is missing; "
                             f"`bifurc orbit --continue-to RE2 --out {path}` writes it)")
    try:
        saved = load_family(ckpt)
        if saved.metadata.get("command") != "orbit":
            raise ValueError("another command's checkpoint")
        record, params = saved.metadata["record"], saved.metadata["params"]
        n_rows, U_steady = saved.extra["orbits"], saved.extra["steady"]
    except OldFamilyFormat as err:
        raise ParameterError(f"--resume: {err}; start it again with `bifurc orbit ... --continue-to RE2 "
                             f"--out {path}`") from None
    except Exception as err:            # any failure to read it: not a checkpoint of this command
        raise ParameterError(f"--resume: {ckpt} is not the family checkpoint of `bifurc orbit` "
                             f"({type(err).__name__})") from None
    refuse_contradictions(args, record, normalize={"band": parse_band})
    for k in RECORDED:
        setattr(args, k, record[k])
    args.out = path
    try:
        out, series, U0s, walls = load_orbit_file(path, n_rows)
    except Exception as err:
        raise ParameterError(f"--resume: {path} is not the orbit file of {ckpt} ({type(err).__name__}: "
                             f"{str(err).splitlines()[0] if str(err) else ''})") from None
    if saved.family.special:
        out["family"] = {"stop_reason": None, "special": [special_row(d) for d in saved.family.special]}
    else:
        out.pop("family", None)
    par = parameters_from_info(params)
    ch = Channel(check_level(record["mesh"]), wall_inertia=par.wall_mass > 0)
    if ch.model.n != saved.n:
        raise ParameterError(f"--resume: {ckpt} has {saved.n} unknowns, the mesh {ch.model.n}")
    run = OrbitRun(args, ch, ChannelOrbitProblem(ch, par), out, U_steady, series, U0s, walls)
    last = saved.family.points[-1]
    print(f"periodic orbit family, resuming {path} (checkpoint {ckpt}): {len(saved.family.points)} family "
          f"points, the last at Re = {last.p:.6f}, T = {last.T:.6f}; next step ds = {saved.next_ds:.4g} towards "
          f"Re = {args.continue_to:g}; mesh {ch.level}, {args.steps} BDF2 steps per period", flush=True)
    orbit_family(args, run, OrbitStats(**saved.stats), resume=saved)
    return finish_run(run)
