"""Steady states at any Re: from the low-Re start along the branch in Re by pseudo-arclength
continuation, through any limit points on the way, to the requested branch at the target.

At low Re the steady state is unique (the wall is inflated and taut), so a trace in Re from
there meets the branches in a fixed order: upper, then (after a limit point) intermediate,
then (after a second one) lower.  (A soft wall starts at channel.steady.FLAT_RE instead,
still below the limit points; a target below that is reached downwards in Re.)  Every crossing of Re = target on the trace is located and
named by the number of limit points passed before it.  With branch=None the first crossing
is taken (the upper branch where it exists, else the branch that exists there); with a named
branch the trace goes on until that branch crosses the target, or stops with a message
saying why it cannot (the upper branch ends below the target, the lower one starts above
it, no limit point exists up to the search bound).
"""
from __future__ import annotations

from continuation import ContinuationParameters, Event, continuation
from channel.steady import START_RE, low_re_start, solve_steady

from .branches import BRANCH_NAMES
from .params import ParameterError
from .problem import ChannelProblem


def search_bound(re):
    """Largest Re the trace visits when looking for a named branch at `re`."""
    return max(1.25 * re, re + 25.0)


class _Reached(Exception):
    def __init__(self, special, label):
        super().__init__(label)
        self.special, self.label = special, label


class _Absent(Exception):
    pass


class _PastTheFolds(Exception):
    """Both limit points passed below the target: the rest is natural continuation again."""

    def __init__(self, u, p):
        super().__init__(p)
        self.u, self.p = u, p


def _labelled_crossings(branch, folds_before=0):
    """(special point, branch name) of each located crossing of the target, in trace order."""
    out, folds = [], folds_before
    for sp in branch.special_points:
        if sp.kind == "fold":
            folds += 1
        elif sp.name == "re_target":
            out.append((sp, BRANCH_NAMES[min(folds, 2)]))
    return out


def _natural_leg(problem, U, re0, target, log):
    """Natural continuation in Re from re0 towards target (steps in Re, growing while Newton
    is fast; the engine's tangent-angle guard rejects a step that lands on another branch).
    It ends at the target, or where its steps fail: a limit point before the target.
    Returns (U, Re, steps) of its last point."""
    prm = ContinuationParameters(method="natural", ds=5.0, ds_min=0.05, ds_max=50.0,
                                 direction=1 if target > re0 else -1, p_max=max(target, re0),
                                 p_min=min(target, re0), max_steps=500, newton_tol=1e-9,
                                 max_newton_iterations=8, store_states="none")
    b = continuation(problem, U, re0, prm)
    if log:
        log(f"  natural continuation in Re: {len(b) - 1} steps to Re = {b.resume['p']:.6g} "
            f"({b.stop_reason})")
    return b.resume["u"], float(b.resume["p"]), len(b) - 1


def _arclength_leg(problem, U, re, target, branch, folds, ds, log):
    """Pseudo-arclength from (U, re), upwards in Re, locating every crossing of the target and
    every limit point (appended to `folds`).  Raises _Reached (the wanted crossing), _Absent
    (the wanted branch cannot cross the target) or _PastTheFolds (two limit points passed,
    below the target, and the lower branch or any branch is wanted)."""
    prm = ContinuationParameters(ds=ds, ds_min=1e-5, ds_max=max(4 * ds, 2.0), direction=1,
                                 p_min=0.5 * min(re, START_RE), p_max=search_bound(target),
                                 max_steps=2000, newton_tol=1e-9, max_newton_iterations=8,
                                 store_states="special")
    before, seen = len(folds), {"n": 0}

    def check(b):
        crossings = _labelled_crossings(b, before)
        for sp, label in crossings[seen["n"]:]:
            if log:
                log(f"  Re = {target:g} crossed on the {label} branch")
            if branch is None or label == branch:
                raise _Reached(sp, label)
        seen["n"] = len(crossings)
        folds[before:] = [sp.param for sp in b.folds]
        passed = {"upper": 1, "intermediate": 2}.get(branch)
        if passed is not None and len(folds) >= passed:
            raise _Absent(f"the {branch} branch ends at the limit point Re = {folds[passed - 1]:.6g}")
        if len(folds) >= 2 and b.params[-1] > target:
            raise _Absent(f"the lower branch starts at the limit point Re = {folds[1]:.6g} > {target:g}")
        if len(folds) == 2 and b.params[-1] < target and b.tangent_params[-1] > 0:
            raise _PastTheFolds(b.resume["u"], float(b.resume["p"]))

    # a trace that starts at the target (the natural leg reached it on the upper branch)
    # does not count that start as a crossing: g = 0 there and the engine needs a sign change
    event = Event("re_target", lambda u, p, t: p - target, 1e-10)
    trace = continuation(problem, U, re, prm, events=[event], callback=check)
    what = "any steady state" if branch is None else f"the {branch} branch"
    raise _Absent(f"could not reach {what} along the branch from Re = {re:g} (limit points passed: "
                  f"{', '.join(f'{r:.6g}' for r in folds) or 'none'}; trace stopped: {trace.stop_reason})")


def steady_at(channel, par, branch=None, log=None, ds=0.5):
    """(U, label, info): the steady state at par.re on `branch` (None: the first one the trace
    from low Re meets, see the module notes) and the name of the branch it lies on.
    The trace from low Re is natural continuation in Re while it can (cheap, long steps, no
    limit point passed), pseudo-arclength from where it stops through the limit points,
    and natural continuation again once both are passed below the target.
    info: the parameter-path and trace steps and the limit points passed.  Raises
    ParameterError when the named branch does not exist at par.re (the message says what
    the trace found), NewtonError when even the low-Re start fails."""
    if branch is not None and branch not in BRANCH_NAMES:
        raise ParameterError(f"branch must be one of {', '.join(BRANCH_NAMES)} (got {branch!r})")
    model = channel.model
    start, path_steps, re0 = low_re_start(model, par, log=log)
    info = {"path_steps": path_steps, "natural_steps": 0, "folds": [], "start_re": re0}
    if re0 == par.re:
        if branch not in (None, "upper"):
            raise ParameterError(f"Re = {par.re:g} is at or below the start of the trace from low "
                                 f"Re ({re0:g}), where only the upper (inflated) branch is "
                                 f"reached; no {branch} branch there")
        return start.x, "upper", info
    target = float(par.re)
    problem = ChannelProblem(channel, par.replace(re=re0), energy=False).scale_rows(start.x, re0, 1e-9)
    U, re, steps = _natural_leg(problem, start.x, re0, target, log)
    info["natural_steps"] += steps
    if target < re0 and abs(re - target) > 1e-8 * target:
        # the soft-wall start (channel.steady.FLAT_RE): below it the wall inflates as Re falls
        raise ParameterError(f"no steady state reached at Re = {target:g}: the trace down in Re "
                             f"from the start at Re = {re0:g} stopped at Re = {re:.6g} (the wall "
                             f"inflates as Re falls; c_lambda = {par.c_lambda:g})")
    folds = info["folds"]
    while True:
        label = BRANCH_NAMES[min(len(folds), 2)]
        if abs(re - target) <= 1e-8 * target and branch in (None, label):
            return solve_steady(model, par, U).x, label, info
        try:
            _arclength_leg(problem, U, re, target, branch, folds, ds, log)
        except _Reached as hit:
            return solve_steady(model, par, hit.special.state).x, hit.label, info
        except _Absent as why:
            raise ParameterError(f"no {branch or 'steady'} branch at Re = {target:g}: {why}") from None
        except _PastTheFolds as past:
            U, re, steps = _natural_leg(problem, past.u, past.p, target, log)
            info["natural_steps"] += steps
