"""Steady states at any Re: from the low-Re start along the branch in Re by pseudo-arclength
continuation, through any limit points on the way, to the requested branch at the target.

At low Re the steady state is unique (the wall is inflated and taut), so a trace in Re from
there meets the branches in a fixed order: upper, then (after a limit point) intermediate,
then (after a second one) lower.  (A soft wall starts at channel.steady.FLAT_RE instead,
still below the limit points; a target below that is reached downwards in Re, by natural
continuation and, where that meets a limit point, pseudo-arclength on through the limit
points, the branches named the same way.)  Every crossing of Re = target on the trace is located and
named by the number of limit points passed before it.  With branch=None the first crossing
is taken (the upper branch where it exists, else the branch that exists there); with a named
branch the trace goes on until that branch crosses the target, or stops with a message
saying why it cannot (the upper branch ends below the target, the lower one starts above
it, no limit point exists up to the search bound).

When no start with the stiffnesses and loads of the target exists at low Re (a soft wall
under a large external pressure, c_lambda = 10 and p_e = 4: the parameter path at FLAT_RE
meets limit points in p_e), the state is found at the reference p_e (REFERENCE_START) at
the target Re first, then traced in p_e by pseudo-arclength through its limit points to
the target p_e, each limit point in p_e moving the name on by one branch as in Re.

The arclength legs below the start and in p_e stop where the wall has moved further than
the spine mesh can follow (an inverted element, channel.steady.smallest_area_ratio <= 0,
located as an event): the states beyond are no discretisation of a flow.
"""
from __future__ import annotations

import time

from continuation import ContinuationParameters, Event, continuation
from channel.steady import REFERENCE_START, START_RE, low_re_start, smallest_area_ratio, solve_steady
from channel.transfer import transfer_state
from solvers.newton import NewtonError

from .params import BRANCH_NAMES, ParameterError
from .problem import ChannelProblem


PROGRESS_SECONDS = 10.0   # a leg of the path reports where it is at most this often


class _Progress:
    """Callback of one leg of the path: logs "<leg>: <name> = p (target t), n steps" at its
    first step and then every PROGRESS_SECONDS, so a long path shows how far it has to go;
    keeps the leg's last point (u, p) for the message and the state of a path that gives up."""

    def __init__(self, log, leg, name, target, then=None):
        self.log, self.leg, self.name, self.target, self.then = log, leg, name, target, then
        self.shown, self.last = None, None

    def __call__(self, b):
        self.last = (b.resume["u"], float(b.resume["p"]))
        now = time.perf_counter()
        if self.log and (self.shown is None or now - self.shown >= PROGRESS_SECONDS):
            self.shown = now
            self.log(f"  {self.leg}: {self.name} = {self.last[1]:.7g} (target {self.target:g}), "
                     f"{len(b) - 1} steps")
        if self.then is not None:
            self.then(b)


def search_bound(re):
    """Largest Re the trace visits when looking for a named branch at `re`."""
    return max(1.25 * re, re + 25.0)


class _Reached(Exception):
    def __init__(self, special, label, folds=()):
        super().__init__(label)
        self.special, self.label, self.folds = special, label, list(folds)


class _Absent(Exception):
    """The wanted state is not on the trace; `found`: what the trace met (limit points, where
    and why it stopped), for the ParameterError raised to the user."""

    def __init__(self, message, found=None, answer=False):
        super().__init__(message)
        # answer: the trace settled that the state does not exist (a branch that ends at a
        # limit point before the target) rather than giving up on the way
        self.found, self.answer = found or {}, answer


def _not_found(message, why, par, name="re"):
    """ParameterError(message) carrying the trace's findings as .found (tests pin them) and
    its last point as .last_state = (U, parameters there), which the commands save so a path
    that gave up keeps what it reached (None where it made no step or settled that the state
    does not exist)."""
    err = ParameterError(message)
    err.found = why.found
    last = None if why.answer else getattr(why, "last", None)
    err.last_state = None if last is None else (last[0], par.replace(**{name: last[1]}))
    return err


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
    b = continuation(problem, U, re0, prm,
                     callback=_Progress(log, "natural continuation in Re", "Re", target))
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
            raise _Absent(f"the {branch} branch ends at the limit point Re = {folds[passed - 1]:.6g}",
                          answer=True)
        if len(folds) >= 2 and b.params[-1] > target:
            raise _Absent(f"the lower branch starts at the limit point Re = {folds[1]:.6g} > {target:g}",
                          answer=True)
        if len(folds) == 2 and b.params[-1] < target and b.tangent_params[-1] > 0:
            raise _PastTheFolds(b.resume["u"], float(b.resume["p"]))

    # a trace that starts at the target (the natural leg reached it on the upper branch)
    # does not count that start as a crossing: g = 0 there and the engine needs a sign change
    event = Event("re_target", lambda u, p, t: p - target, 1e-10)
    progress = _Progress(log, "arclength in Re", "Re", target, then=check)
    try:
        trace = continuation(problem, U, re, prm, events=[event], callback=progress)
    except _Absent as why:
        why.last = progress.last
        raise
    what = "any steady state" if branch is None else f"the {branch} branch"
    err = _Absent(f"could not reach {what} along the branch from Re = {re:g} (limit points passed: "
                  f"{', '.join(f'{r:.6g}' for r in folds) or 'none'}; trace stopped: {trace.stop_reason})")
    err.last = (trace.resume["u"], float(trace.resume["p"]))
    raise err


class _Stopped(Exception):
    """The trace of _trace_to_target met an inverted mesh element (its special point)."""

    def __init__(self, special):
        super().__init__(special.param)
        self.special = special


def _trace_to_target(problem, U, p0, target, direction, bounds, start_label, branch, ds, log):
    """Pseudo-arclength in problem.name from (U, p0), first towards `direction`, through any
    limit points, until it crosses p = target on `branch` (None: the first crossing).  The
    branch name moves on by one for every limit point passed, from `start_label`.
    Returns (state at the crossing, its label, limit points passed); raises
    _Absent saying what the trace found when it leaves `bounds`, fails, or meets an inverted
    mesh element (the wall beyond what the spines can follow)."""
    name = problem.name
    shown = "Re" if name == "re" else name
    prm = ContinuationParameters(ds=ds, ds_min=1e-5, ds_max=max(4 * ds, 2.0), direction=direction,
                                 p_min=bounds[0], p_max=bounds[1], max_steps=1000, newton_tol=1e-9,
                                 max_newton_iterations=8, store_states="special")
    first = BRANCH_NAMES.index(start_label)
    seen = {}

    def check(b):
        folds, logged = [], seen.get("logged", 0)
        seen["branch"] = b
        for k, sp in enumerate(b.special_points):
            if sp.kind == "fold":
                folds.append(sp.param)
            elif sp.name == "target":
                label = BRANCH_NAMES[min(first + len(folds), 2)]
                if log and k >= logged:
                    log(f"  {shown} = {target:g} crossed on the {label} branch")
                seen["logged"] = k + 1
                if branch in (None, label):
                    raise _Reached(sp, label, folds)
            elif sp.name == "mesh_inverts":
                raise _Stopped(sp)

    events = [Event("target", lambda u, p, t: p - target, 1e-10),
              # the min over triangles of an area ratio (order 0.1 near it), to round-off
              Event("mesh_inverts", lambda u, p, t: smallest_area_ratio(problem.model, u), 1e-12)]
    progress = _Progress(log, f"arclength in {shown}", shown, target, then=check)
    try:
        trace = continuation(problem, U, p0, prm, events=events, callback=progress)
        stop = f"the trace stopped at {shown} = {trace.params[-1]:.7g} ({trace.stop_reason})"
        found = {"stopped_at": trace.params[-1], "stop": trace.stop_reason}
    except _Reached as hit:
        return hit.special.state, hit.label, hit.folds
    except _Stopped as inverted:
        sp = inverted.special
        stop = (f"the mesh inverts at {shown} = {sp.param:.7g} (y_max {sp.observables['y_max']:.4g}: "
                f"the wall moves further than the spines can follow)")
        found = {"stopped_at": sp.param, "stop": "mesh inverts", "y_max": sp.observables["y_max"]}
        progress.last = (sp.state, sp.param)   # the last point with no inverted element
    folds = seen["branch"].folds if "branch" in seen else []
    passed = ", ".join(f"{sp.param:.7g}" for sp in folds) or "none"
    found["folds"] = [sp.param for sp in folds]
    err = _Absent(f"limit points passed at {shown} = {passed}; {stop}", found)
    err.last = progress.last
    raise err


COARSE_PATH_DOFS = 100_000   # above this many unknowns the path runs on coarse (below)
FOLD_MARGIN = 0.5            # ... unless the target lies this close (in Re) to a limit point
WALL_AGREEMENT = 2e-3        # largest |y_min|, |y_max| difference of the moved state to coarse's
                             # (checked where the target lies among the path's limit points)


def _from_coarse(channel, par, branch, log, ds):
    """(U, label, info) by the path on the coarse mesh of the same geometry and effects, the
    state moved to `channel` (channel.transfer) and finished by Newton at the target, or
    None when that is not safe or fails (then the caller takes the path on its own mesh).
    The coarse statics are converged to 2e-4 in Re (bifurc.resolution), so away from the
    limit points the coarse branch and this mesh's are the same branch: on fine or dynamic
    the path's tens of Newton solves cost coarse's instead of theirs."""
    coarse = channel.on_mesh("coarse")
    try:
        U, label, info = steady_at(coarse, par, branch, log=log, ds=ds)
    except (ParameterError, NewtonError):
        return None                  # decided on this mesh's own path (limit points move)
    near = [f for f in info["folds"] if abs(f - par.re) < FOLD_MARGIN]
    if near:
        if log:
            log(f"  Re = {par.re:g} lies within {FOLD_MARGIN:g} of the coarse limit point Re = "
                f"{near[0]:.6g}: the path is taken on {channel.level} itself")
        return None
    try:
        x = solve_steady(channel.model, par, transfer_state(coarse.model, channel.model, U)).x
    except NewtonError:
        if log:
            log(f"  Newton on {channel.level} from the coarse {label} state failed; the path is "
                f"taken on {channel.level} itself")
        return None
    # the same branch: its wall agrees with coarse's to the statics' discretisation error
    # (Newton from a state next to a limit point could land on the neighbouring branch).
    # Outside the range of the path's limit points the path meets the target Re once, so
    # there is no neighbouring branch on it, and a finer mesh's wall may differ from coarse's
    # by more than the statics' error (dynamic, c_lambda 100, Re 484: 0.0035 in y_min, where
    # this check sent the path to dynamic itself: 52 Newton continuation steps, about an hour)
    folds = info["folds"]
    among_folds = bool(folds) and min(folds) - FOLD_MARGIN < par.re < max(folds) + FOLD_MARGIN
    a, b = coarse.observables(U), channel.observables(x)
    if among_folds and max(abs(a[k] - b[k]) for k in ("y_min", "y_max")) > WALL_AGREEMENT:
        if log:
            log(f"  the moved state's wall differs from coarse's by more than {WALL_AGREEMENT:g}: "
                f"the path is taken on {channel.level} itself")
        return None
    if log:
        log(f"  {label} branch at Re = {par.re:g} reached on coarse and moved to {channel.level}")
    return x, label, {**info, "path_mesh": "coarse"}


def steady_at(channel, par, branch=None, log=None, ds=0.5):
    """(U, label, info): the steady state at par.re on `branch` (None: the first one the trace
    from low Re meets, see the module notes) and the name of the branch it lies on.
    The trace from low Re is natural continuation in Re while it can (cheap, long steps, no
    limit point passed), pseudo-arclength from where it stops through the limit points,
    and natural continuation again once both are passed below the target.  On meshes of more
    than COARSE_PATH_DOFS unknowns the path runs on coarse and the state is moved (_from_coarse).
    info: the parameter-path and trace steps and the limit points passed.  Raises
    ParameterError when the named branch does not exist at par.re (the message says what
    the trace found), NewtonError when even the low-Re start fails (at the target p_e and
    at the reference one)."""
    if branch is not None and branch not in BRANCH_NAMES:
        raise ParameterError(f"branch must be one of {', '.join(BRANCH_NAMES)} (got {branch!r})")
    model = channel.model
    if model.n > COARSE_PATH_DOFS and model.elastic and model.v_slice is None:
        moved = _from_coarse(channel, par, branch, log, ds)
        if moved is not None:
            return moved
    try:
        start, path_steps, re0 = low_re_start(model, par, log=log)
    except NewtonError as stalled:
        if par.p_e == REFERENCE_START["p_e"]:
            raise
        if log:
            log(f"{str(stalled).splitlines()[0]}; reaching p_e = {par.p_e:g} at Re = {par.re:g} "
                f"from p_e = {REFERENCE_START['p_e']:g} instead")
        return _by_external_pressure(channel, par, branch, log, ds)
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
        # below the soft-wall start (channel.steady.FLAT_RE) the wall inflates as Re falls,
        # and natural continuation stopped at a limit point: on by arclength through it
        try:
            U, label, folds = _trace_to_target(problem, U, re, target, -1,
                                               (0.5 * target, search_bound(re0)), "upper", branch, ds, log)
        except _Absent as why:
            raise _not_found(f"no {branch or 'steady'} state at Re = {target:g} (c_lambda = "
                             f"{par.c_lambda:g}, p_e = {par.p_e:g}): the trace down in Re from the "
                             f"start at Re = {re0:g} (natural continuation to {re:.7g}, then "
                             f"arclength): {why}", why, par) from None
        info["folds"] = folds
        return solve_steady(model, par, U).x, label, info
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
            raise _not_found(f"no {branch or 'steady'} branch at Re = {target:g}: {why}", why, par) from None
        except _PastTheFolds as past:
            U, re, steps = _natural_leg(problem, past.u, past.p, target, log)
            info["natural_steps"] += steps


def _by_external_pressure(channel, par, branch, log, ds):
    """steady_at for a p_e without a low-Re start: the state at the reference p_e and the
    target Re (steady_at), then pseudo-arclength in p_e at that Re through any limit points
    in p_e to par.p_e, searching p_e within half the distance beyond either end."""
    p_ref = REFERENCE_START["p_e"]
    U, label, info = steady_at(channel, par.replace(p_e=p_ref), log=log, ds=ds)
    if log:
        log(f"  at p_e = {p_ref:g}: the {label} branch; tracing in p_e to {par.p_e:g}")
    problem = ChannelProblem(channel, par.replace(p_e=p_ref), name="p_e", energy=False)
    problem.scale_rows(U, p_ref, 1e-9)
    margin = 0.5 * abs(par.p_e - p_ref)
    bounds = (min(p_ref, par.p_e) - margin, max(p_ref, par.p_e) + margin)
    try:
        U, label, folds = _trace_to_target(problem, U, p_ref, par.p_e, 1 if par.p_e > p_ref else -1,
                                           bounds, label, branch, ds, log)
    except _Absent as why:
        raise _not_found(f"no {branch or 'steady'} state at p_e = {par.p_e:g} (Re = {par.re:g}, "
                         f"c_lambda = {par.c_lambda:g}): the trace in p_e from the {label} state at "
                         f"p_e = {p_ref:g}, searching p_e in [{bounds[0]:g}, {bounds[1]:g}]: {why}",
                         why, par, "p_e") from None
    info["p_e_folds"] = folds
    return solve_steady(channel.model, par, U).x, label, info
