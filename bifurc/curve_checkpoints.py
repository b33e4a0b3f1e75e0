"""The files of a checkpointed curve run (bifurc.curves): the one-parameter trace and each curve
as continuation.Branch files, saved after every point, and how a run called again with the
same stem goes on from them (finished, interrupted, failed, or under a new step budget)."""
from __future__ import annotations

import os

import numpy as np

from continuation import Branch, ContinuationParameters
from continuation.branch import goes_on
from continuation.codim2 import saved_curve

__all__ = ["checkpoint_paths", "finished_curve", "curve_seconds", "saved_plan", "failed_curve",
           "resume_point"]


def checkpoint_paths(stem):
    """Files of a checkpointed curve run: the one-parameter trace and curve i (Branch npz)."""
    return f"{stem}_trace.npz", (lambda i: f"{stem}_{i}.npz")


def finished_curve(path):
    """The saved curve at path: None (no file), False (it goes on) or the finished Branch."""
    if path is None or not os.path.exists(path):
        return None
    branch = Branch.load(path)
    # "running": the process was killed between two points (SIGKILL, the machine gone), so
    # the curve goes on like an interrupted one; every other reason is a finished curve
    return False if goes_on(branch.stop_reason) else branch


def curve_seconds(curves, points):
    """The curves' wall time over every run that worked on them (the engine's wall_time
    statistics, carried across resumes), in all and per point; "seconds" is this run's."""
    total = float(sum(b.statistics.get("wall_time", 0.0) for b in curves))
    return {"curve_seconds": total, "seconds_per_point": total / max(points, 1)}


def saved_plan(path, done, max_steps):
    """How a saved curve (done: finished_curve(path), False or a Branch) goes on under the budget
    `max_steps`: (branch, params). branch is the curve as it stays, or None when it goes on,
    with params (None: its saved settings; else those with the new budget). A curve stopped by
    its old budget goes on when the new one is larger. A budget at or below an interrupted
    curve's points ends it where it is, without another step (a crawling curve, say)."""
    branch = done if done else saved_curve(path)     # with its LU count
    saved = ContinuationParameters.from_dict(branch.settings["parameters"])
    if max_steps is None or int(max_steps) == saved.max_steps:
        return (None if done is False else done), None
    more = saved.replace(max_steps=int(max_steps), save_path=os.fspath(path))
    points = branch.statistics["accepted_steps"]
    if int(max_steps) > points and (done is False or branch.stop_reason.startswith("max_steps")):
        return None, more
    if done is False:
        branch.stop_reason = f"max_steps = {int(max_steps)} reached (a budget set on resume)"
        branch.settings["parameters"] = more.to_dict()
        branch.save(path)
    return branch, None


def failed_curve(path, exc, log):
    """The saved part of a curve whose run raised `exc` (not an interrupt), marked failed so
    that a resumed run does not try it again; re-raises when nothing was saved."""
    if path is None or not os.path.exists(path):
        raise exc
    branch = saved_curve(path)         # with its LU count, which the summary adds up
    branch.stop_reason = f"failed: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    branch.save(path)
    if log:
        log(f"curve {path}: {branch.stop_reason}")
    return branch


def resume_point(path, n):
    """(u, p1, p2, extra) of the last accepted point of a saved curve of n-dof states."""
    b = Branch.load(path)
    x, p2 = np.asarray(b.resume["u"]), float(b.resume["p"])
    return x[:n], float(x[n]), p2, x[n + 1:]
