"""Steady states: Newton on F(U; params) = 0 and a robust path to a first steady state.

A flat, tension-free beam is the worst possible Newton start (its only stiffness is
bending, so the first step is huge).  The robust path starts where Newton is easy, at low
Re (the wall is inflated and taut) from the rigid Poiseuille flow, then steps the
parameters towards the target along a straight path (Re linearly, c_lambda and other
stiffnesses geometrically) with a tangent predictor and step control: fast corrector ->
longer step, failed corrector -> half the step.
"""
from __future__ import annotations

import numpy as np

from solvers.linear import factorize
from solvers.newton import NewtonError, newton

START_RE = 50.0   # the beam is inflated and taut there at the reference stiffnesses
REFERENCE_START = {"c_lambda": 1600.0, "p_e": 1.95, "T": 0.0}   # Newton converges there at START_RE
FLAT_RE = 190.0   # the reference wall is nearly flat there (p_mid 2.12 against p_e 1.95), below
                  # its limit points (Re 201.85, 202.32): the second route of low_re_start


def solve_steady(model, par, U0, **kw):
    """Newton for F(U; par) = 0 from U0; returns a NewtonResult (raises NewtonError)."""
    kw.setdefault("blocks", model.row_blocks)
    kw.setdefault("row_scaled", True)
    return newton(lambda x: model.residual(x, None, par), lambda x: model.jacobian(x, None, par), U0, **kw)


def smallest_area_ratio(model, U):
    """min over the fluid triangles of deformed area / reference area under the spine map
    driven by the wall of U.  At <= 0 a triangle is inverted: the wall has moved further
    (a soft wall inflated past its beam ends, c_lambda = 10 at Re ~ 111, coarse) than the
    straight spines can follow, and U is no longer a valid discretisation of any flow, so
    traces (bifurc.reach) stop there.  1 for a rigid channel."""
    if model.S is None:
        return 1.0
    mesh = model.cmesh.mesh
    X = model.V.doflocs + (model.S @ model.split(U)[2]).reshape(2, model.nV)

    def areas(P):
        a, b, c = (P[:, mesh.t[k]] for k in range(3))
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    # the P2 dofs start with the mesh vertices (scikit-fem numbering)
    return float(np.min(areas(X[:, :mesh.p.shape[1]]) / areas(mesh.p)))


def _path(par0, par1):
    """par(t), t in [0, 1]: Re linear, positive stiffnesses geometric."""
    geometric = ("c_lambda",)

    def at(t):
        kw = {}
        for name in ("re", "c_lambda", "p_e", "T"):
            a, b = getattr(par0, name), getattr(par1, name)
            if a == b:
                continue
            kw[name] = a * (b / a) ** t if name in geometric and a > 0 and b > 0 else a + t * (b - a)
        return par0.replace(**kw) if kw else par0

    def dpar(t):
        """d par/dt as {name: derivative}."""
        out = {}
        for name in ("re", "c_lambda", "p_e", "T"):
            a, b = getattr(par0, name), getattr(par1, name)
            if a == b:
                continue
            if name in geometric and a > 0 and b > 0:
                out[name] = getattr(at(t), name) * np.log(b / a)
            else:
                out[name] = b - a
        return out

    return at, dpar


def step_parameters(model, U, par0, par1, dt=0.25, dt_min=1e-4, max_steps=200, log=None, **kw):
    """Follow the steady solution from (U, par0), a steady state, to par1.

    Natural continuation in the path parameter t with a tangent predictor; returns
    (U, NewtonResult of the last corrector, number of steps).  Raises NewtonError when the
    step falls below dt_min (a fold on the way, or no solution)."""
    at, dpar = _path(par0, par1)
    t, steps, last = 0.0, 0, None
    lu = factorize(model.jacobian(U, None, par0))
    while t < 1.0 - 1e-14:
        if steps >= max_steps:
            raise NewtonError(f"parameter stepping: {max_steps} steps without reaching the target", last)
        h = min(dt, 1.0 - t)
        # tangent: J dU/dt = -dR/dt at the current point
        dR = sum(d * model.dparam(U, None, at(t), name) for name, d in dpar(t).items())
        dU = -lu.solve(dR)
        try:
            res = solve_steady(model, at(t + h), U + h * dU, max_iterations=8, **kw)
        except NewtonError as err:
            last = err.result
            dt = h / 2
            if dt < dt_min:
                raise NewtonError(f"parameter stepping stalled at t = {t:.4g} "
                                  f"({at(t)}); step below {dt_min}", last) from None
            continue
        t, U, last, steps = t + h, res.x, res, steps + 1
        lu = res.factorization if res.factorization is not None else factorize(model.jacobian(U, None, at(t)))
        if log:
            # where the path is against its end: t of 1 and each parameter against its target
            log(f"  parameter path step {steps}: t = {t:.4f} of 1, "
                f"{', '.join(f'{k} = {getattr(at(t), k):.6g} (target {getattr(par1, k):g})' for k in dpar(t))}"
                f"  ({res.iterations} Newton iterations)")
        dt = min(2 * h, 0.5) if res.iterations <= 3 else (h if res.iterations <= 5 else h / 2)
    return U, last, steps


def low_re_start(model, par, log=None, **kw):
    """A first steady state with the stiffnesses and loads of `par`, at a low Re where the
    steady state is unique.  Returns (NewtonResult, parameter steps, Re of that state).

    First at Re = min(START_RE, par.re): Newton from the rigid Poiseuille flow; if that fails
    (a flat beam whose only stiffness is bending, e.g. c_lambda = 1e8, takes a first step far
    too large), from the reference stiffnesses (REFERENCE_START) along the geometric/linear
    parameter path to `par`.  A soft wall (c_lambda ~ 10) inflates at START_RE far beyond
    what a graph over the spines can follow (y_max 3.6 at c_lambda 15, coarse) and that path
    stalls; it is then taken at FLAT_RE instead, reached in Re at the reference stiffnesses,
    where the transmural pressure is small and the wall nearly flat (c_lambda 1600 -> 10 at
    Re 195: y_max 1.14 -> 1.84 in 3 Newton iterations per step, coarse)."""
    re0 = min(START_RE, par.re)
    start = par.replace(re=re0)
    try:
        return solve_steady(model, start, model.poiseuille_state(re0), max_iterations=40, **kw), 0, re0
    except NewtonError:
        reference = start.replace(**REFERENCE_START)
        if reference == start:
            raise
        if log:
            log(f"Newton at {start} failed from the rigid channel; stepping from {REFERENCE_START}")
    res = solve_steady(model, reference, model.poiseuille_state(re0), max_iterations=40, **kw)
    try:
        _, last, steps = step_parameters(model, res.x, reference, start, log=log, **kw)
        return last, steps, re0
    except NewtonError as stalled:
        if re0 >= FLAT_RE:
            raise
        if log:
            log(f"{str(stalled).splitlines()[0]}; taking the parameter path at Re = {FLAT_RE:g} instead")
    flat = reference.replace(re=FLAT_RE)
    _, res, steps = step_parameters(model, res.x, reference, flat, log=log, **kw)
    _, last, more = step_parameters(model, res.x, flat, par.replace(re=FLAT_RE), log=log, **kw)
    return last, steps + more, FLAT_RE


def first_steady_state(model, par, U0=None, log=None, **kw):
    """A steady state at `par`: Newton from U0 if given, else the low-Re start and natural
    stepping in Re (which stops at a fold: bifurc.reach passes folds by arclength).
    Returns (NewtonResult of the last corrector, number of parameter steps taken)."""
    if U0 is not None:
        try:
            return solve_steady(model, par, U0, **kw), 0
        except NewtonError:
            if log:
                log("Newton from the given guess failed; taking the path from low Re")
    res, steps0, re0 = low_re_start(model, par, log=log, **kw)
    start = par.replace(re=re0)
    if start == par:
        return res, steps0
    _, res, steps = step_parameters(model, res.x, start, par, log=log, **kw)
    return res, steps0 + steps
