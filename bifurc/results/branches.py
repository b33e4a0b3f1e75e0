"""Results along a continuation: a steady branch, a curve in (Re, c_lambda), a set of curves."""
from __future__ import annotations

import os

from continuation import Branch

from .. import flow, plotting
from ..branches import branch_labels, branch_summary, state_at
from ..curves import curve_points
from ..params import ParameterError
from ..resolution import check_curve_points
from ..storage import json_ready, write_npz
from .base import Result, figure_path
from .states import Point, state_of


class SteadyBranch(Result):
    """A steady branch traced in one parameter (`param`: re, c_lambda, p_e or T) through its
    limit points, with its special points; `data` is the continuation.Branch (its file is
    the run's checkpoint)."""

    kind = "branch"

    def __init__(self, channel, data: Branch, path=None):
        meta = data.settings.get("metadata", {})
        self.param = meta.get("parameter", "re")
        super().__init__(channel)
        self.data, self.path = data, None if path is None else os.fspath(path)

    @property
    def params(self):
        return self.data.p

    @property
    def labels(self):
        return branch_labels(self.data)

    @property
    def stop_reason(self):
        return self.data.stop_reason

    def observable(self, name):
        return self.data.observable(name)

    def _points(self, keep):
        labels = self.labels
        return [Point(self.channel, self.par, sp, self.param,
                      sp.data.get("branch") or labels[min(max(sp.index, 0), len(labels) - 1)])
                for sp in self.data.special_points if keep(sp) and sp.state is not None]

    @property
    def folds(self):
        """The limit points (folds), refined, as Points."""
        return self._points(lambda sp: sp.kind == "fold")

    @property
    def hopf(self):
        """The located Hopf points (on a trace with stability=True), as Points."""
        return self._points(lambda sp: sp.kind == "hopf")

    @property
    def special_points(self):
        return self._points(lambda sp: sp.kind in ("fold", "hopf") or sp.name == "branch_point")

    def describe(self):
        p = self.params
        text = f"{len(p)} points, {self.param} {p[0]:.6g} -> {p[-1]:.6g}" if len(p) else "no points"
        return (f"{text}, {len(self.data.folds)} folds, {len(self.data.special(kind='hopf'))} Hopf "
                f"points ({self.stop_reason}), " + super().describe())

    def to_json(self):
        return json_ready({**self.header(), **branch_summary(self.data)})

    def save(self, path):
        self.data.save(path)
        return os.fspath(path)

    def plot(self, path=None, title=None):
        """The bifurcation diagram (y_min, y_max, p_mid against the parameter)."""
        return plotting.plot_branch(self.data, figure_path(path), title=title)

    def state(self, index=None):
        """The SteadyState of stored point `index` (default: the last stored)."""
        stored = sorted(self.data.states)
        if not stored:
            store = self.data.settings.get("parameters", {}).get("store_states")
            raise ValueError(f"this branch keeps no point's state (traced with store={store!r}; store='all' "
                             f"keeps every point's, the special points' states are in .folds and .hopf)")
        k = stored[-1] if index is None else int(index)
        if k not in self.data.states:
            raise ValueError(f"point {index} has no stored state; points with states: "
                             f"{', '.join(map(str, stored[:20]))}{' ...' if len(stored) > 20 else ''}")
        return state_of(self.channel.with_parameters(self.par.replace(**{self.param: float(self.params[k])})),
                        self.data.states[k], self.labels[k])

    def steady(self, re, branch):
        """The SteadyState at Re = re on the named branch of this trace (upper, intermediate,
        lower): Newton at fixed Re from the stored states that bracket it (ParameterError
        where the branch does not reach re)."""
        if self.param != "re":
            raise ParameterError(f"steady(re, branch) needs a trace in Re (this one is in {self.param})")
        ch = self.channel.with_parameters(re=float(re))
        try:
            U = state_at(ch, self.data, float(re), branch, ch.par)
        except ParameterError as err:
            store = self.data.settings.get("parameters", {}).get("store_states")
            if store == "all":
                raise
            raise ParameterError(f"{err} (this trace kept the states of its special points only, "
                                 f"store={store!r}: trace with store='all' to take states from it)") from None
        return state_of(ch, U, branch)

    def plot_flow(self, path=None, index=None, x_range=flow.DEFAULT_X_RANGE):
        """The flow of stored point `index` (default: the last stored)."""
        return self.state(index).plot_flow(path, x_range=x_range)

    def to_vtk(self, path, index=None):
        return self.state(index).to_vtk(path)


class Curve(Result):
    """A curve of codimension-1 points in (Re, c_lambda): a neutral (Hopf) curve with omega
    (and l1 with lyapunov=True), or a fold curve; `data` is its continuation.Branch (c_lambda
    the continuation parameter, Re the observable "p1")."""

    kind = "curve"

    def __init__(self, channel, data: Branch, curve_type, path=None):
        super().__init__(channel)
        self.data, self.type, self.path = data, curve_type, None if path is None else os.fspath(path)

    @property
    def c_lambda(self):
        return self.data.p

    @property
    def re(self):
        return self.data.observable("p1")

    @property
    def omega(self):
        return self.data.observable("omega") if "omega" in self.data.observables else None

    @property
    def stop_reason(self):
        return self.data.stop_reason

    def describe(self):
        c, re = self.c_lambda, self.re
        if not len(c):
            return f"{self.type} curve, no points"
        return (f"{self.type} curve, {len(c)} points, c_lambda {c[0]:.6g} -> {c[-1]:.6g}, "
                f"Re {re[0]:.6f} -> {re[-1]:.6f} ({self.stop_reason}), mesh {self.channel.level}")

    def to_json(self):
        rows = curve_points(self.data, self.type)
        specials = [{"kind": sp.kind, "name": sp.name, "c_lambda": sp.param, "re": sp.observables.get("p1"),
                     "omega": sp.observables.get("omega"), "converged": bool(sp.data.get("converged", False))}
                    for sp in self.data.special_points]
        return json_ready({**self.header(), "type": self.type, **rows, "special_points": specials})

    def save(self, path):
        self.data.save(path)
        return os.fspath(path)

    def summary(self):
        """The curve as a curves-file summary (what plot_curves draws)."""
        return {"curves": [curve_points(self.data, self.type)], "special_points": [],
                "arguments": {"mesh": self.channel.level, "outlet": self.par.outlet, "p_e": self.par.p_e}}

    def plot(self, path=None):
        return plotting.plot_curves(self.summary(), figure_path(path))

    def plot_flow(self, path=None, index=None, x_range=flow.DEFAULT_X_RANGE):
        """The flow at curve point `index` (default: the last)."""
        return self.state(index).plot_flow(path, x_range=x_range)

    def to_vtk(self, path, index=None):
        return self.state(index).to_vtk(path)

    def state(self, index=None):
        """The SteadyState at curve point `index` (default: the last; all points' states are
        stored on neutral curves; fold curves store the special points' only)."""
        index = -1 if index is None else int(index)
        k = len(self.data) + index if index < 0 else index
        if k not in self.data.states:
            raise ValueError(f"curve point {index} has no stored state")
        x = self.data.states[k]
        n = self.channel.model.n
        par = self.par.replace(re=float(x[n]), c_lambda=float(self.data.params[k]))
        return state_of(self.channel.with_parameters(par), x[:n], "curve point")


class Curves(Result):
    """The curves of one run (bifurc.Channel.neutral_curves / fold_curves): the Re trace they
    start from, the curves, the one-parameter points and the codimension-2 points.
    `summary` is the run's JSON (the command line's curves file)."""

    kind = "curves"

    def __init__(self, channel, result, curve_type, summary):
        super().__init__(channel)
        self.result, self.type, self.summary = result, curve_type, summary
        self.curves = [Curve(channel, b, curve_type) for b in result["curves"]]
        self.trace = SteadyBranch(channel, result["trace"]) if result.get("trace") is not None else None

    @property
    def special_points(self):
        return self.summary.get("special_points", [])

    def describe(self):
        return f"{len(self.curves)} {self.type} curves, " + super().describe()

    def to_json(self):
        return json_ready({**self.header(), **self.summary})

    def save(self, path):
        """path (the index: the summary and the parts' names) and beside it path-stem_trace.npz
        and path-stem_K.npz, the Branch files of the trace and of curve K."""
        path = os.fspath(path)
        stem = path[:-4] if path.endswith(".npz") else path
        parts = []
        if self.trace is not None:
            parts.append(os.path.basename(self.trace.save(f"{stem}_trace.npz")))
        parts += [os.path.basename(c.save(f"{stem}_{k}.npz")) for k, c in enumerate(self.curves)]
        return write_npz(path, {**self.to_json(), "parts": parts})

    def check_resolution(self, per_curve=3, saved=(), on_row=None):
        """`per_curve` points of each curve relocated on the next mesh rung, with the
        differences in Re and omega (bifurc.resolution.check_curve_points; saved: rows of an
        earlier check, reused; on_row(rows) after each new one)."""
        return check_curve_points(self.channel, self.par, [c.data for c in self.curves], per_curve=per_curve,
                                  saved=saved, on_row=on_row)

    def plot(self, path=None, title=None):
        """The Re-c_lambda plane (bifurc.plotting.plot_curves)."""
        return plotting.plot_curves(self.to_json(), figure_path(path), title=title)
