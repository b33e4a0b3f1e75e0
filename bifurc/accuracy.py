"""Accuracy ladders: how each reported number changes with the mesh and the time step, what
it costs, and its Richardson-extrapolated limit (issue 13).

Spatial rungs are the systematic refinement family coarse*r (every mesh count of the coarse
level times r, the same grading: channel/mesh.py), h = mesh_h(r) (1/r up to the rounding of
the counts to even numbers); temporal rungs are N BDF2 steps
per period on the first rung's mesh, h = 1/N.  The quantities (new law, parallel outlet,
p_e = 1.95; all dimensionless, docs/MODEL.md):

- fold_upper, fold_lower: the two limit points in Re of c_lambda = 1600 (a trace Re 201 ->
  202.8, ds 0.3, through both: benchmarks/fold_convergence.py);
- p0: p_upstream, the pressure at the inlet's upper corner vertex (x = -Lu, y = 1;
  channel/observables.py) of the steady state at c_lambda = 1600, Re = 100 (one branch there);
- hopf_re, hopf_omega: the first c_lambda = 100 lower-branch Hopf point of the model (the
  omega 3.17 mode; docs/results.md, "Resolution study") on the dynamic family (its own
  rungs, --hopf-rungs): fine's counts with section C's columns and the rows times r, the
  counts that set this mode (A and B stay fine's; r = 1 is fine, r = 1.5 is `dynamic`),
  h = 1/r.  It starts from fine's trace-located point (HOPF_FINE) and is followed up the
  ladder: on each rung the steady state at the previous rung's Re_H, the eigenpair nearest
  i omega_prev (one shift-invert target), then Newton on the minimally augmented Hopf
  system (continuation.hopfcurve) at fixed c_lambda; a Newton failure or a jump
  (|d omega| > 0.25 omega or |d Re| > 25) ends the ladder with "mode lost" instead of a value;
- period: the period T of the cycle with amplitude A (default 0.05) along the Hopf point's
  eigenvector, Re free (the constraint of solvers.orbit_family.cycle_from_hopf), for each N;
  the cycle of one N starts the next.  A COARSE-MESH PROPERTY and a test of the time
  discretisation's order: it runs on coarse*r of the first --rungs entry from the coarse
  Hopf point near Re 429.83 (omega 0.914), an under-resolution mode that finer meshes do
  not have (bifurc.resolution), because an orbit of the resolved mode (T 1.98 on 314 659
  dofs) is N times that state.

Cost of a rung: wall seconds, factorisations and solves (solvers.linear.FACTOR_STATS), and
lu_equivalents = seconds / lu_seconds, lu_seconds one numeric factorisation of that rung's
Jacobian (pattern analysed; measured in the same run, outside the rung's count): the
cost in LUs of its own mesh.  Seconds compare rungs (the cost-error plot).

Richardson (`extrapolate`): the observed order p from each three consecutive rungs (v_i -
v_{i+1}) / (v_{i+1} - v_{i+2}) = (h_i^p - h_{i+1}^p) / (h_{i+1}^p - h_{i+2}^p), the limit
from the last three.  Differences of the last three that change sign, or p outside
ORDER_RANGE, mean "not in the asymptotic range": no limit and no errors are reported then
(a sign change among coarser rungs is named in the status).
"""
from __future__ import annotations

import time

import numpy as np

from channel.mesh import LEVELS, channel_mesh, scaled_count
from solvers import linear
from solvers.orbit_family import normalised_eigenvector
from solvers.orbits import solve_orbit

from .branches import trace_branch
from .channel import ChannelModel, steady_state
from .orbits import ChannelOrbitProblem
from .params import make_parameters
from .resolution import relocate_hopf


QUANTITIES = ("folds", "p0", "hopf", "period")
LADDERS = {"folds": ("fold_upper", "fold_lower"), "p0": ("p0",), "hopf": ("hopf_re", "hopf_omega"),
           "period": ("period",)}
ORDER_RANGE = (0.5, 8.0)        # observed orders outside: not in the asymptotic range
FOLD_C_LAMBDA, FOLD_TRACE = 1600.0, (201.0, 202.8, 0.3)        # Re start, stop, ds
P0_RE, P0_C_LAMBDA = 100.0, 1600.0
HOPF_C_LAMBDA = 100.0
HOPF_FINE = (484.752930, 3.173373)     # `bifurc branch --mesh fine --c-lambda 100 --stability --band 4,5`
HOPF_COARSE = (429.832601, 0.914448)   # `bifurc branch --c-lambda 100 --re-start 400 --re-stop 500 --stability`
                                       # (the period ladder's start: a coarse-mesh property)
HOPF_RUNGS = (1.0, 1.25, 1.5)          # dynamic-family rungs: fine, x1.25, dynamic
PERIOD_AMPLITUDE = 0.05

__all__ = ["richardson", "extrapolate", "mesh_h", "dynamic_counts", "pareto_front", "Meter", "fold_rung",
           "p0_rung", "hopf_rung",
           "period_ladder", "plot_accuracy", "QUANTITIES", "LADDERS"]


def richardson(h, v):
    """(order p, limit) from three (h, v) pairs, h decreasing, any ratios h_i / h_{i+1}:
    v_h = v_0 + C h^p fitted exactly; (nan, nan) when no p in [0.1, 10] fits (the
    differences change sign or shrink too slowly or too fast)."""
    from scipy.optimize import brentq
    h, v = [float(x) for x in h], [float(x) for x in v]
    d1, d2 = v[0] - v[1], v[1] - v[2]
    if d2 == 0 or d1 == 0:
        return float("nan"), float("nan")
    ratio = d1 / d2
    f = lambda p: (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - ratio
    try:
        p = brentq(f, 0.1, 10.0, xtol=1e-14)
    except ValueError:
        return float("nan"), float("nan")
    return p, v[2] - d2 / ((h[1] / h[2]) ** p - 1)


def extrapolate(h, v, order_range=ORDER_RANGE):
    """Observed orders (one per three consecutive rungs), the Richardson limit of the last
    three, each rung's error v_i - limit, and a status ("asymptotic", or why not)."""
    h, v = np.asarray(h, dtype=float), np.asarray(v, dtype=float)
    out = {"orders": [], "order": None, "limit": None, "errors": None}
    if len(v) < 3:
        out["status"] = f"needs three rungs for an order (has {len(v)})"
        return out
    out["orders"] = [richardson(h[i:i + 3], v[i:i + 3])[0] for i in range(len(v) - 2)]
    d = np.diff(v)
    if d[-2] * d[-1] <= 0:
        out["status"] = "not in the asymptotic range: the differences of the last three rungs change sign"
        return out
    p, limit = richardson(h[-3:], v[-3:])
    lo, hi = order_range
    if not lo <= p <= hi:
        out["status"] = (f"not in the asymptotic range: observed order {p:.3g} of the last three rungs "
                         f"outside [{lo:g}, {hi:g}]")
        return out
    out.update(order=p, limit=limit, errors=[float(x - limit) for x in v], status="asymptotic")
    turns = [i + 1 for i in range(len(d) - 1) if d[i] * d[i + 1] <= 0]
    if turns:      # the limit stands on the last three; say which coarser rungs are outside
        out["status"] = (f"asymptotic over the last three rungs only: the differences change sign "
                         f"at rung {turns[-1] + 1} of {len(v)} (1 = coarsest)")
    return out


def pareto_front(cost, error):
    """Indices of the rungs no other rung beats in both cost and |error| (ascending cost)."""
    order = np.argsort(cost, kind="stable")
    front, best = [], np.inf
    for i in order:
        if abs(error[i]) < best:
            front.append(int(i))
            best = abs(error[i])
    return front


class Meter:
    """Wall seconds, factorisations and solves (solvers.linear.FACTOR_STATS) of a block."""

    def __enter__(self):
        self._stats, self._t0 = dict(linear.FACTOR_STATS), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self._t0
        self.factorizations = linear.FACTOR_STATS["factorizations"] - self._stats["factorizations"]
        self.solves = linear.FACTOR_STATS["solves"] - self._stats["solves"]
        return False

    def row(self, lu_seconds):
        return {"seconds": self.seconds, "factorizations": int(self.factorizations),
                "solves": int(self.solves), "lu_seconds": lu_seconds,
                "lu_equivalents": self.seconds / lu_seconds}


def lu_seconds(channel, U, par):
    """One numeric factorisation of the Jacobian at (U, par), its pattern analysed before."""
    J = channel.model.jacobian(U, None, par)
    linear.factorize(J)
    t0 = time.perf_counter()
    linear.factorize(J)
    return time.perf_counter() - t0


def mesh_h(scale):
    """h of coarse*scale relative to coarse: sqrt(triangles of coarse / triangles), = 1/scale
    when every count scales exactly (integer scales; 1.5 rounds 45 -> 44 and 81 -> 80 columns)."""
    return float(np.sqrt(channel_mesh("coarse").n_triangles / channel_mesh("coarse", scale=scale).n_triangles))


def dynamic_counts(scale):
    """Mesh counts of the dynamic family's rung r: fine's columns in A and B, section C's
    columns and the rows times r (rounded to even numbers as channel.mesh does); r = 1.5 is
    the `dynamic` level."""
    a, b, c, rows = LEVELS["fine"]
    return (a, b, scaled_count(c, scale), scaled_count(rows, scale))


def _rung_row(channel, scale, meter, lu, h=None):
    h = mesh_h(scale) if h is None else h
    return {"rung": float(scale), "h": h, "mesh": channel.level, "dofs": int(channel.model.n),
            "triangles": int(channel.cmesh.n_triangles), **meter.row(lu)}


def fold_rung(scale):
    """(row, (upper, lower)): the two limit points of c_lambda = 1600 on coarse*scale."""
    ch = ChannelModel("coarse", scale=scale)
    start, stop, ds = FOLD_TRACE
    par = make_parameters(re=start, c_lambda=FOLD_C_LAMBDA)
    with Meter() as m:
        b = trace_branch(ch, par, start, stop, ds=ds)
    folds = sorted(((sp.param, sp) for sp in b.folds), key=lambda t: -t[0])
    if len(folds) != 2:
        raise RuntimeError(f"the trace Re {start:g} -> {stop:g} on {ch.level} found {len(folds)} "
                           "limit points, not 2")
    lu = lu_seconds(ch, folds[0][1].state, par.replace(re=folds[0][0]))
    return _rung_row(ch, scale, m, lu), (folds[0][0], folds[1][0])


def p0_rung(scale):
    """(row, p_upstream) of the steady state at c_lambda = 1600, Re = 100 on coarse*scale."""
    ch = ChannelModel("coarse", scale=scale)
    par = make_parameters(re=P0_RE, c_lambda=P0_C_LAMBDA)
    with Meter() as m:
        st = steady_state(ch, par)
    return _rung_row(ch, scale, m, lu_seconds(ch, st.U, par)), float(st.observables["p_upstream"])


def hopf_rung(scale, re_guess, omega_guess, family="dynamic"):
    """(row, hopf) on rung `scale` of `family` ("dynamic": dynamic_counts(scale), h = 1/scale;
    "coarse": coarse*scale) from the mode nearest i omega_guess at Re = re_guess (lower
    branch, c_lambda = 100): hopf = dict(re, omega, start_eigenvalue, u, phi (-J phi = i omega
    B phi)), or dict(lost=reason) when the mode is not there (bifurc.resolution.relocate_hopf:
    no eigenvalue near i omega_guess, a Newton failure or a jump)."""
    if family not in ("dynamic", "coarse"):
        raise ValueError(f"family must be dynamic or coarse (got {family!r})")
    ch = ChannelModel(counts=dynamic_counts(scale)) if family == "dynamic" else ChannelModel("coarse", scale=scale)
    par = make_parameters(re=re_guess, c_lambda=HOPF_C_LAMBDA)
    with Meter() as m:
        U = steady_state(ch, par, branch="lower").U
        hopf = relocate_hopf(ch, par, U, re_guess, omega_guess)
    h = 1.0 / scale if family == "dynamic" else None
    return _rung_row(ch, scale, m, lu_seconds(ch, U, par), h), hopf


def period_ladder(scale, hopf, steps, amplitude=PERIOD_AMPLITUDE, tol=1e-8, log=None):
    """Yields (row, (T, Re)) for each N in steps: the cycle of amplitude `amplitude` along the
    Hopf eigenvector (Re free) on coarse*scale, each one started from the previous; log(line)
    after every residual evaluation of the orbit Newton."""
    ch = ChannelModel("coarse", scale=scale)
    par = make_parameters(re=hopf["re"], c_lambda=HOPF_C_LAMBDA)
    problem = ChannelOrbitProblem(ch, par)
    u, phi = np.asarray(hopf["u"], float), normalised_eigenvector(hopf["phi"])
    e = phi.real / (phi.real @ phi.real)
    U0, T, re = u + amplitude * phi.real, 2 * np.pi / hopf["omega"], hopf["re"]
    for N in steps:
        with Meter() as m:
            o = solve_orbit(problem, U0, T, re, int(N), phase=(u, -phi.imag),
                            constraint=(e, 0.0, 0.0, amplitude + e @ u), tol=tol,
                            factorize=problem.factorize, dense_limit=0, multipliers=False,
                            callback=log and (lambda i: "gmres_step" in i or log(
                                f"accuracy: period N = {N}: Newton {i['iteration']}, max|Phi - U0| = "
                                f"{i['residual']:.2e}, T = {i['T']:.7f}, Re = {i['p']:.6f}")))
        U0, T, re = o.U0, float(o.T), float(o.p)
        J = problem.jacobian(u, np.zeros_like(u), hopf["re"]) + 1.5 * N / T * problem.mass(u, hopf["re"])
        problem.factorize(J)
        t0 = time.perf_counter()
        problem.factorize(J)
        row = {"rung": int(N), "h": 1.0 / N, "mesh": ch.level, "dofs": int(ch.model.n),
               "newton_iterations": int(o.iterations), **m.row(time.perf_counter() - t0)}
        yield row, (T, re)


def plot_accuracy(result, path):
    """Cost-error figure: |error vs the Richardson limit| against wall seconds, log-log, one
    line per ladder in the asymptotic range, its Pareto front ringed.  matplotlib's object
    interface (no backend chosen here)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    skipped = []
    for name, lad in result["ladders"].items():
        a = lad.get("analysis", {})
        if not a.get("errors"):
            skipped.append(name)
            continue
        cost = np.array([r["seconds"] for r in lad["rungs"]])
        err = np.abs(np.array(a["errors"]))
        keep = err > 0
        line, = ax.loglog(cost[keep], err[keep], "o-", label=f"{name} (order {a['order']:.2f})")
        front = [i for i in pareto_front(cost, err) if keep[i]]
        ax.loglog(cost[front], err[front], "s", ms=11, mfc="none", color=line.get_color())
        for c, e_, r in zip(cost[keep], err[keep], np.array(lad["rungs"])[keep]):
            ax.annotate(f"{r['rung']:g}", (c, e_), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("wall time of the rung [s]")
    ax.set_ylabel("|value - Richardson limit|")
    title = "cost and error per rung (squares: Pareto front)"
    if skipped:
        title += "\nno Richardson limit (see the table): " + ", ".join(skipped)
    ax.set_title(title, fontsize=9)
    if ax.lines:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


# --- the `bifurc accuracy` command ------------------------------------------------------------


