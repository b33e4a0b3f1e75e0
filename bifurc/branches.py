"""Steady branches of the channel in Re: tracing through the limit points, naming the
three branches, and the JSON view of a branch file.

A trace starts on the steady solution reached from low Re (the upper, inflated branch)
and runs pseudo-arclength continuation towards re_stop: along the upper branch, round the
upper limit point, back along the intermediate branch, round the lower limit point and on
along the lower branch.  Every accepted point is saved to the branch file at once, so a
killed run resumes from it without losing a point.
"""
from __future__ import annotations

import numpy as np

from channel.steady import solve_steady
from continuation import Branch, ContinuationParameters, continuation

from .channel import channel_of, steady_state
from .crossings import CrossingMonitor
from .params import (BRANCH_NAMES, ParameterError, check_finite, check_positive, check_re,
                     parameters_from_info)
from .problem import ChannelProblem, PARAMETERS
from .reach import steady_at
from .stability import (AXIS_STRIP, SpectrumCache, finish_stability, leading_from_observables,
                        stability_events)


def channel_settings(channel, par, param="re"):
    """What is needed to rebuild the problem of a branch file."""
    return {"mesh": channel.level, "channel": channel.spec, "params": channel.params_info(par),
            "parameter": param, "dofs": int(channel.model.n)}


def branch_problem(channel, par, name="re"):
    """The continuation problem of a trace in `name`, rows scaled so that stiff beam rows
    (c_lambda >~ 1e5) can meet the absolute Newton tolerance (ChannelProblem.scale_rows).
    The scale is taken at the zero state, so a resumed trace gets the same one (bitwise
    resume); at the reference stiffness it is 1 (no scaling)."""
    problem = ChannelProblem(channel, par, name=name)
    return problem.scale_rows(np.zeros(channel.model.n), float(getattr(par, name)), 1e-9)


def problem_from_metadata(meta, channel=None):
    par = parameters_from_info(meta["params"])
    channel = channel or channel_of(meta, par)
    return channel, branch_problem(channel, par, meta.get("parameter", "re"))


def check_range(param, start, stop, outside_range=True):
    """start and stop of a trace in `param` (re: in the steady model's range, bifurc.params.RE_MAX,
    unless outside_range; c_lambda: > 0; p_e, T: finite)."""
    if param not in PARAMETERS:
        raise ParameterError(f"param must be one of {', '.join(PARAMETERS)} (got {param!r})")
    if param == "re":
        check_re("re start", start, outside_range)
        check_re("re stop", stop, outside_range)
    else:
        check = check_positive if param == "c_lambda" else check_finite
        check(f"{param} start", start)
        check(f"{param} stop", stop)
    if start == stop:
        raise ParameterError(f"the {param} stop must differ from its start (both {start})")


def continuation_parameters(re_start, re_stop, ds=0.5, save_path=None, store_states="special",
                            max_steps=1000, param="re"):
    """Settings of a trace in `param` (default Re) from re_start to re_stop: arclength steps
    of ds (in the channel's weighted norm), bounded by [min, max] of the two ends, direction
    towards re_stop."""
    check_range(param, re_start, re_stop)
    check_positive("ds", ds)
    lo, hi = min(re_start, re_stop), max(re_start, re_stop)
    return ContinuationParameters(
        ds=ds, ds_min=1e-5, ds_max=max(4 * ds, 2.0), direction=1 if re_stop > re_start else -1,
        p_min=lo - 1e-9 * max(1.0, abs(lo)), p_max=hi, max_steps=max_steps, newton_tol=1e-9,
        max_newton_iterations=8, save_path=save_path, store_states=store_states)


def trace_branch(channel, par, re_start, re_stop, ds=0.5, out=None, resume=None, callback=None,
                 store_states="special", log=None, stability=None, param="re", branch=None):
    """Trace the steady branch from re_start to re_stop (or resume the file `resume`); with
    param = c_lambda, p_e or T the trace runs in that parameter from re_start to re_stop at
    the Re (and other values) of `par`, starting on `branch` (bifurc.reach; None: the first
    branch met from low Re).
    stability: None, or a dict of spectrum options (nev, band, backend): then every point
    gets its leading eigenvalues and unstable count, and eigenvalue crossings of the
    imaginary axis are located (bifurc.stability).  Returns the continuation Branch (saved
    at `out` after every point)."""
    if resume is not None:
        branch = Branch.load(resume)
        meta = branch.settings.get("metadata", {})
        if not meta:
            raise ParameterError(f"resume: {resume} is not a bifurc branch file")
        same = channel is not None and (channel.spec == meta["channel"] if "channel" in meta
                                        else channel.level == meta["mesh"])
        channel, problem = problem_from_metadata(meta, channel if same else None)
        stability = meta.get("stability")
    else:
        check_range(param, re_start, re_stop)
        start = steady_state(channel, par.replace(**{param: float(re_start)}), log=log, branch=branch)
        problem = branch_problem(channel, start.par, param)
    events = ()
    save_path = resume if resume is not None else out
    if stability is not None:
        problem.spectrum = SpectrumCache(problem, **stability)
        events = stability_events(problem.spectrum)
        first = (branch.resume["u"], branch.resume["p"]) if resume is not None else (start.U, float(re_start))
        callback = CrossingMonitor(problem.spectrum, first, callback, save_path=save_path)
    if resume is not None:
        branch = continuation(problem, resume=resume, callback=callback, events=events)
    else:
        prm = continuation_parameters(re_start, re_stop, ds, out, store_states, param=param)
        meta = channel_settings(channel, start.par, param)
        meta["start_branch"] = start.branch if start.branch in BRANCH_NAMES else "upper"
        if stability is not None:
            meta["stability"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in stability.items()}
        branch = continuation(problem, start.U, float(re_start), prm, callback=callback,
                              metadata=meta, events=events)
    if stability is not None:
        finish_stability(problem.spectrum, branch, branch_labels(branch))
        if branch.settings["parameters"].get("save_path"):
            branch.save(branch.settings["parameters"]["save_path"])
    return branch


def branch_labels(branch: Branch, start_label=None):
    """Name of the steady branch of each point: the count of folds passed so far, starting
    from `start_label` (default: the branch the trace started on, recorded in its file;
    "upper" for files without it).  From the intermediate branch the next limit point is
    the upper one when the trace goes up in Re, the lower one when it goes down."""
    meta = branch.settings.get("metadata", {})
    start_label = start_label or meta.get("start_branch", "upper")
    if start_label == "upper":
        order = list(BRANCH_NAMES)
    elif start_label == "lower":
        order = list(BRANCH_NAMES[::-1])
    else:
        up = branch.settings.get("parameters", {}).get("direction", 1) > 0
        order = ["intermediate", "upper", "lower"] if up else ["intermediate", "lower", "upper"]
    labels, k = [], 0
    fold_at = sorted(sp.index for sp in branch.folds)
    for i in range(len(branch)):
        while k < len(fold_at) and fold_at[k] < i:
            k += 1
        labels.append(order[min(k, 2)])
    return labels


def branch_summary(branch: Branch):
    """The JSON view: points and special points (folds), with the run's provenance."""
    obs = branch.observables
    labels = branch_labels(branch)
    meta = branch.settings.get("metadata", {})
    param = meta.get("parameter", "re")
    fixed = {} if param == "re" or "params" not in meta else {"re": meta["params"]["re"]}
    points = []
    for i, re in enumerate(branch.params):
        points.append({param: re, **fixed, **{k: obs[k][i] for k in ("y_min", "y_max", "p_mid", "P", "D") if k in obs},
                       "ds": branch.step_sizes[i], "newton_iterations": branch.newton_iterations[i],
                       "branch": labels[i]})
        if "unstable_count" in obs:
            points[-1]["unstable_count"] = int(obs["unstable_count"][i])
            points[-1]["leading_eigenvalues"] = [list(z) for z in leading_from_observables(obs, i)]
    specials = []
    crossings = [sp for sp in branch.special_points if sp.name == "eigen_fold"]
    for sp in branch.special_points:
        if sp.name == "crossing_not_located":    # detected, its location failed: the bracket
            specials.append({"kind": "crossing_not_located", param: sp.param, **fixed, **sp.data})
            continue
        if sp.kind not in ("fold", "hopf"):
            continue
        entry = {"kind": sp.kind, param: sp.param, **fixed,
                 **{k: sp.observables.get(k) for k in ("y_min", "y_max", "p_mid", "P")}}
        for key in ("method", "converged", "iterations", "factorizations", "omega", "period", "branch",
                    "mu_real", "stability", "evaluations", "l1", "c1", "law", "criticality",
                    "lyapunov_error"):
            if key in sp.data:
                entry[key] = sp.data[key]
        if sp.kind == "fold":
            entry["branch"] = labels[min(max(sp.index, 0), len(labels) - 1)] + " end"
            if crossings:   # the real eigenvalue's zero, located independently
                near = min(crossings, key=lambda c: abs(c.param - sp.param))
                entry["eigenvalue_zero_re"] = near.param
        specials.append(entry)
    stats = dict(branch.statistics)
    steps = max(stats.get("accepted_steps", 0), 1)
    stats["factorizations_per_step"] = stats.get("factorizations_steps", 0) / steps
    stability = branch.settings.get("metadata", {}).get("stability")
    if stability is not None:
        w, n = stability["band"]
        stats["eigen_band"] = (f"targets i omega, omega = 0 ... {w:g} ({int(n)} targets, more added "
                               f"where the discs leave the strip |Re mu| <= {AXIS_STRIP:g} uncovered), "
                               f"{stability['nev']} eigenvalues each, backend {stability['backend']}")
    return {"metadata": branch.settings.get("metadata", {}), "points": points,
            "special_points": specials, "stop_reason": branch.stop_reason, "statistics": stats}


def labelled_states(branch: Branch):
    """(Re, state, label) along the branch with the fold points inserted (each fold ends
    one branch and starts the next); only points whose state is stored."""
    labels = branch_labels(branch)
    seq = [(float(i), branch.params[i], branch.states[i], labels[i])
           for i in range(len(branch)) if i in branch.states]
    for sp in branch.folds:
        if sp.state is not None:
            nxt = labels[min(sp.index + 1, len(labels) - 1)]
            seq += [(sp.index + 0.5, sp.param, sp.state, labels[sp.index]),
                    (sp.index + 0.5 + 1e-9, sp.param, sp.state, nxt)]
    return sorted(seq, key=lambda r: r[0])


def state_at(channel, branch: Branch, re, label, par):
    """Steady state on the named branch at Re: Newton at fixed Re from the linear
    interpolation between the two stored points of that branch that bracket Re."""
    if label not in BRANCH_NAMES:
        raise ParameterError(f"branch must be one of {', '.join(BRANCH_NAMES)} (got {label!r})")
    seq = [r for r in labelled_states(branch) if r[3] == label]
    for (_, r0, u0, _), (_, r1, u1, _) in zip(seq[:-1], seq[1:]):
        if min(r0, r1) <= re <= max(r0, r1):
            t = 0.0 if r1 == r0 else (re - r0) / (r1 - r0)
            guess = (1 - t) * u0 + t * u1
            return solve_steady(channel.model, par.replace(re=float(re)), guess).x
    if not seq:
        raise ParameterError(f"the {label} branch was not reached by this trace")
    span = (min(r[1] for r in seq), max(r[1] for r in seq))
    raise ParameterError(f"the {label} branch does not exist at Re = {re:g}: it spans "
                         f"Re in [{span[0]:.6g}, {span[1]:.6g}] here")


def steady_on_branch(channel, par, label, log=None):
    """The steady state at par.re on the named branch (bifurc.reach.steady_at: traced from
    low Re through the limit points, for any c_lambda and p_e)."""
    return steady_at(channel, par, label, log=log)[0]


BRANCH_HEADER = (f"{'Re':>11} {'y_min':>10} {'y_max':>10} {'p_mid':>10} {'P':>10} {'step':>6} "
                 f"{'ds':>9} {'Newton':>6}  branch")


def branch_row(branch, i, label):
    o = branch.observables
    row = (f"{branch.params[i]:11.5f} {o['y_min'][i]:10.6f} {o['y_max'][i]:10.6f} "
           f"{o['p_mid'][i]:10.6f} {o['P'][i]:10.6f} {i:6d} {branch.step_sizes[i]:9.3g} "
           f"{branch.newton_iterations[i]:6d}  {label:12s}")
    if "unstable_count" in o:
        row += (f" {int(o['unstable_count'][i]):3d} unstable, leading "
                f"{o['mu_real'][i]:+.5f} {o['mu_imag'][i]:+.5f}i")
    return row


class BranchRows:
    """Continuation callback: the table row of every new point, on stdout at once."""

    def __init__(self, param="re"):
        self.param, self.n, self.last = param, 0, None

    def __call__(self, branch):
        labels = branch_labels(branch)
        for i in range(self.n, len(branch)):
            print(branch_row(branch, i, labels[i]), flush=True)
        self.n = len(branch)
        if len(branch):
            self.last = (branch.params[-1], labels[-1])

    def where(self):
        if self.last is None:
            return "at its start point"
        return f"after {self.param} = {self.last[0]:.6g} ({self.last[1]} branch, point {self.n - 1})"

