"""The exact solution of the manufactured-solution study (channel/manufactured.py has the
forcing assembly on the model, the errors and the DAE wrapper; its docstring describes the
solution).  Symbolic work with sympy, cached per solution; fields evaluated from "jets"
(values of dx, dy, P, s, B and their derivatives in xi and t at the points), so that the
symbolic expressions stay small and each section gets its own functions.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import sympy as sy

from channel import beam as bm

_xi, _eta, _t, _l = sy.symbols("xi eta t l", real=True)
_FUNCS = ("dx", "dy", "P", "s")


@dataclass(frozen=True)
class ExactSolution:
    """Parameters of the manufactured solution (lengths as the channel: Lu, L, Ld)."""
    Lu: float = 1.0
    L: float = 1.0
    Ld: float = 1.0
    a: float = 0.1              # vertical wall amplitude
    b: float = 0.03             # axial wall amplitude
    omega: float = 2 * np.pi    # g(t) = ((1 - cos w t)/2)^2 unless steady
    steady: bool = False
    p_slope: float = 0.5        # p = p_slope (L + Ld - x) + p_wave sin(pi x / 2) cos(pi y) (1 + g)
    p_wave: float = 0.2
    beta: float = 1.0           # non-parallel outflow: Psi += B h3, B = beta ((x - L)/Ld)^4 (1 + g)/2 in C

    @property
    def x_out(self):
        return self.L + self.Ld


# ------------------------------------------------------------------ symbolic part
@functools.lru_cache(maxsize=None)
def _explicit(sol: ExactSolution):
    """Explicit sympy expressions in (xi, t): dx, dy, P, s of the exact beam (section B), B
    (section C); p in (x, y, t)."""
    L = sy.Float(sol.L)
    g = sy.Integer(1) if sol.steady else ((1 - sy.cos(sol.omega * _t)) / 2) ** 2
    S4 = sy.sin(sy.pi * _xi / L) ** 4
    dx = sol.b * S4 * sy.cos(sy.pi * _xi / L) * g
    dy = sol.a * S4 * g
    # area between y = 1 and the wall from material point 0 to xi
    integrand = (dy * (1 + sy.diff(dx, _xi))).subs(_xi, _l)
    A = sy.integrate(sy.expand(sy.expand_trig(integrand)), (_l, 0, _xi))
    P = 1 - sy.diff(A, _t) + dy * sy.diff(dx, _t)
    s = -dx * sy.diff(dy, _t) + (1 + dy) * sy.diff(dx, _t)
    x, y = sy.symbols("x y", real=True)
    p = sol.p_slope * (sol.L + sol.Ld - x) + sol.p_wave * sy.sin(sy.pi * x / 2) * sy.cos(sy.pi * y) * (1 + g)
    B = sol.beta * ((_xi - sol.L) / sol.Ld) ** 4 * (1 + g) / 2
    return {"dx": dx, "dy": dy, "P": P, "s": s, "B": B, "p": p, "xy": (x, y)}


@functools.lru_cache(maxsize=None)
def _generic():
    """Velocity, its gradient and the momentum terms as functions of eta and the jets of the
    undefined functions dx, dy, P, s of (xi, t).  Returns (jet keys, lambdified function)."""
    DX, DY, P, S = [sy.Function(n)(_xi, _t) for n in _FUNCS]
    h1, h2 = 3 * _eta**2 - 2 * _eta**3, _eta**3 - _eta**2
    Psi = P * h1 + S * h2
    X, Y = _xi + _eta * DX, _eta * (1 + DY)
    F00, F01, F10, F11 = X.diff(_xi), X.diff(_eta), Y.diff(_xi), Y.diff(_eta)
    det = F00 * F11 - F01 * F10
    ddx = lambda f: (F11 * f.diff(_xi) - F10 * f.diff(_eta)) / det      # grad_x = F^-T grad_X
    ddy = lambda f: (-F01 * f.diff(_xi) + F00 * f.diff(_eta)) / det
    Xt, Yt = X.diff(_t), Y.diff(_t)
    ddt = lambda f: f.diff(_t) - Xt * ddx(f) - Yt * ddy(f)              # d/dt at fixed x
    u = [ddy(Psi), -ddx(Psi)]
    G = [[ddx(u[0]), ddy(u[0])], [ddx(u[1]), ddy(u[1])]]                 # G_ij = du_i/dx_j
    D = [[G[i][j] + G[j][i] for j in range(2)] for i in range(2)]
    transport = [ddt(u[i]) + u[0] * G[i][0] + u[1] * G[i][1] for i in range(2)]
    viscous = [ddx(D[i][0]) + ddy(D[i][1]) for i in range(2)]           # div (G + G^T)
    exprs = u + [G[0][0], G[0][1], G[1][0], G[1][1]] + transport + viscous
    derivs = set()
    for e in exprs:
        derivs |= e.atoms(sy.Derivative)
    funcs = (DX, DY, P, S)
    keys, subs = [], {}
    for d in sorted(derivs, key=lambda d: (str(d.expr.func), str(d.variable_count))):
        name = d.expr.func.__name__
        orders = dict(d.variable_count)
        key = (name, int(orders.get(_xi, 0)), int(orders.get(_t, 0)))
        keys.append(key)
        subs[d] = sy.Symbol("%s_%d_%d" % key)
    for f in funcs:
        keys.append((f.func.__name__, 0, 0))
    subs.update({f: sy.Symbol("%s_0_0" % f.func.__name__) for f in funcs})
    exprs = [e.xreplace(subs) for e in exprs]         # derivatives are replaced whole, first
    args = [_eta] + [sy.Symbol("%s_%d_%d" % k) for k in keys]
    return keys, sy.lambdify(args, exprs, modules="numpy", cse=True)


@functools.lru_cache(maxsize=None)
def _jet_functions(sol: ExactSolution):
    """Numerical jets in section B: (xi, t) -> list over the keys of _generic() of
    d^i/dxi^i d^j/dt^j of the explicit dx, dy, P, s (common subexpressions shared)."""
    ex = _explicit(sol)
    keys, _ = _generic()
    exprs = [sy.diff(ex[name], _xi, i, _t, j) if (i or j) else ex[name] for name, i, j in keys]
    return sy.lambdify((_xi, _t), exprs, modules="numpy", cse=True)


def _flow_terms(psi, x, y, t):
    """u, grad u, transport and viscous terms of a stream function in Cartesian (x, y)."""
    u = [sy.diff(psi, y), -sy.diff(psi, x)]
    G = [[sy.diff(u[i], x), sy.diff(u[i], y)] for i in range(2)]
    D = [[G[i][j] + G[j][i] for j in range(2)] for i in range(2)]
    transport = [sy.diff(u[i], t) + u[0] * G[i][0] + u[1] * G[i][1] for i in range(2)]
    viscous = [sy.diff(D[i][0], x) + sy.diff(D[i][1], y) for i in range(2)]
    return u + [G[0][0], G[0][1], G[1][0], G[1][1]] + transport + viscous


@functools.lru_cache(maxsize=None)
def _downstream(sol: ExactSolution):
    """Section C (no displacement, x = xi, y = eta): psi = P(L, t) h1(y) + B(x, t) h3(y),
    the same list as _generic's function, explicit in (x, y, t)."""
    ex = _explicit(sol)
    x, y = ex["xy"]
    psi = ex["P"].subs(_xi, sol.L) * (3 * y**2 - 2 * y**3) + ex["B"].subs(_xi, x) * y**2 * (1 - y) ** 2
    return sy.lambdify((x, y, _t), _flow_terms(psi, x, y, _t), modules="numpy", cse=True)


@functools.lru_cache(maxsize=None)
def _pressure(sol: ExactSolution):
    ex = _explicit(sol)
    x, y = ex["xy"]
    p = ex["p"]
    return sy.lambdify((x, y, _t), [p, sy.diff(p, x), sy.diff(p, y)], modules="numpy")


@functools.lru_cache(maxsize=None)
def beam_terms(sol: ExactSolution, law):
    """The strong beam equations of docs/MODEL.md without the fluid stress:
    returns f(l, t, c_kappa, c_lambda, T, p_e) -> (E1', E2', lambda, e1x, e1y), with
    E1 = E1' + lambda sigma1 and E2 = E2' + lambda sigma2."""
    ex = _explicit(sol)
    ck, cl, T, pe = sy.symbols("c_kappa c_lambda T p_e", real=True)
    a1, a2 = 1 + sy.diff(ex["dx"], _xi), sy.diff(ex["dy"], _xi)
    c1, c2 = sy.diff(a1, _xi), sy.diff(a2, _xi)
    lam = sy.sqrt(a1**2 + a2**2)
    tp = (a1 * c2 - a2 * c1) / lam**2            # d theta / dl = lambda kappa
    kap = tp / lam
    if law == "new":
        E1 = ck * kap * sy.diff(tp, _xi) + cl * sy.diff(lam, _xi)
        E2 = -ck * sy.diff(sy.diff(tp, _xi) / lam, _xi)
    elif law == "old":
        E1 = ck * kap * sy.diff(kap, _xi) + cl * sy.diff(lam, _xi)
        E2 = -ck * sy.diff(sy.diff(kap, _xi) / lam, _xi)
    else:
        raise ValueError(f"law must be 'new' or 'old', got {law!r}")
    E2 = E2 + cl * lam * kap * (lam - 1) + T * lam * kap - lam * pe
    return sy.lambdify((_xi, _t, ck, cl, T, pe), [E1, E2, lam, a1 / lam, a2 / lam],
                       modules="numpy", cse=True)


# ------------------------------------------------------------------ numerical evaluation
def jets(sol: ExactSolution, xi, t):
    """The jet values at spine abscissae xi (any shape) and time t: those of section B inside
    0 < xi < L, zero displacement and P = 1 outside (the values of section C are not used:
    fluid_fields evaluates it explicitly)."""
    xi = np.asarray(xi, float)
    inside = (xi > 0) & (xi < sol.L)
    keys, _ = _generic()
    out = []
    for key, val in zip(keys, _jet_functions(sol)(xi[inside], t)):
        v = np.zeros_like(xi)
        v[inside] = val
        if key == ("P", 0, 0):
            v[~inside] = 1.0
        out.append(v)
    return out


def fluid_fields(sol: ExactSolution, xi, eta, t):
    """Exact velocity (2, ...), gradient (2, 2, ...), transport and viscous parts of the
    momentum equation (2, ...) each, at spine coordinates (xi, eta)."""
    xi, eta = np.broadcast_arrays(np.asarray(xi, float), np.asarray(eta, float))
    _, fn = _generic()
    down = xi >= sol.L
    vals = [np.array(np.broadcast_to(v, xi.shape), dtype=float) for v in fn(eta, *jets(sol, xi, t))]
    if np.any(down):
        for v, w in zip(vals, _downstream(sol)(xi[down], eta[down], t)):
            v[down] = w
    u = np.array(vals[0:2])
    G = np.array(vals[2:6]).reshape((2, 2) + xi.shape)
    return u, G, np.array(vals[6:8]), np.array(vals[8:10])


def pressure(sol: ExactSolution, x, y, t):
    """p and grad p at physical points."""
    p, px, py = _pressure(sol)(np.asarray(x, float), np.asarray(y, float), t)
    shape = np.shape(x)
    return np.broadcast_to(p, shape), np.array([np.broadcast_to(px, shape), np.broadcast_to(py, shape)])


@functools.lru_cache(maxsize=None)
def _beam_functions(sol: ExactSolution):
    """Lambdified dx, dy of (l, t) and their derivatives: key (l-order, t-order)."""
    ex = _explicit(sol)
    out = {}
    for i, j in ((0, 0), (1, 0), (0, 1), (1, 1)):
        out[i, j] = [sy.lambdify((_xi, _t), sy.diff(ex[n], _xi, i, _t, j) if (i or j) else ex[n], "numpy")
                     for n in ("dx", "dy")]
    return out


def beam_displacement(sol: ExactSolution, l, t, dl=0, dt=0):
    """(dx, dy) of the exact beam at material points l, or its derivative d^dl/dl d^dt/dt
    (dl, dt in {0, 1})."""
    l = np.asarray(l, float)
    return np.array([np.broadcast_to(f(l, t), l.shape) for f in _beam_functions(sol)[dl, dt]], dtype=float)


def spine_coordinates(sol: ExactSolution, x, y, t, xi0, iterations=30):
    """(xi, eta) with x = xi + eta dx(xi), y = eta (1 + dy(xi)) (the exact spine map), by
    Newton from xi0; identity outside section B."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    xi = np.array(xi0, float, copy=True)
    inside = (xi0 > 0) & (xi0 < sol.L)
    xs, ys = x[inside], y[inside]
    z = xi[inside]
    for _ in range(iterations):
        (dx, dy), (dx1, dy1) = beam_displacement(sol, z, t), beam_displacement(sol, z, t, 1)
        g = z + ys * dx / (1 + dy) - xs
        dg = 1 + ys * (dx1 * (1 + dy) - dx * dy1) / (1 + dy) ** 2
        step = g / dg
        z = z - step
        if np.max(np.abs(step), initial=0.0) < 1e-14:
            break
    xi[inside] = z
    dy = np.zeros_like(xi)
    dy[inside] = beam_displacement(sol, z, t)[1]
    return xi, y / (1 + dy)



def stress_traction(sol, par, xi, eta, x, y, t, normal):
    """sigma n of the exact solution at spine coordinates (xi, eta) = physical (x, y);
    returns (sigma n (2, ...), grad u, p)."""
    _, G, _, _ = fluid_fields(sol, xi, eta, t)
    p, _ = pressure(sol, x, y, t)
    n = normal
    sig_n = [-p * n[i] + sum((G[i, j] + G[j, i]) * n[j] for j in (0, 1)) / par.re for i in (0, 1)]
    return np.array(sig_n), G, p


def beam_source(el, par, sol: ExactSolution, t, split=False):
    """Beam-row forcing on the Hermite elements el (full dofs 4 (ne + 1)):
    -int (dF/dl + lambda q) . N_k dl, q = -sigma e2 - p_e e2, with docs/MODEL.md's strong equations
    for par.law.  split=True returns (the whole source, the part int (sigma e2) . N_k ds of
    the exact fluid traction alone)."""
    l = el.nodes[:-1, None] + el.s[None, :] * el.h[:, None]                # (ne, nq)
    E1, E2, lam, e1x, e1y = [np.broadcast_to(v, l.shape) for v in
                             beam_terms(sol, par.law)(l, t, par.ck, par.c_lambda, par.T, par.p_e)]
    e1 = np.array([e1x, e1y])
    e2 = np.array([-e1y, e1x])
    d = beam_displacement(sol, l, t)
    # sigma e2 on the fluid side at the beam's material points (xi = l, eta = 1)
    tr, _, _ = stress_traction(sol, par, l, np.ones_like(l), l + d[0], 1 + d[1], t, e2)
    sigma1 = -(tr * e1).sum(axis=0)
    sigma2 = -(tr * e2).sum(axis=0)
    E = (E1 + lam * sigma1) * e1 + (E2 + lam * sigma2) * e2                # (2, ne, nq)
    out, fluid = np.zeros(4 * (el.ne + 1)), np.zeros(4 * (el.ne + 1))
    for comp, cols in ((0, [0, 1, 4, 5]), (1, [2, 3, 6, 7])):
        np.add.at(out, el.dofs[:, cols], -np.einsum("eq,eqk->ek", el.w * E[comp], el.N))
        np.add.at(fluid, el.dofs[:, cols], np.einsum("eq,eqk->ek", el.w * lam * tr[comp], el.N))
    return (out, fluid) if split else out


def beam_alone(n, par, sol: ExactSolution, t=0.0, tol=1e-14):
    """The beam without the fluid discretisation: channel/beam.py's virtual work on n
    uniform Hermite elements, loaded by the exact fluid traction (moved to the right-hand
    side), Newton on dense matrices.  Returns (discrete, exact) full Hermite dof vectors."""
    el = bm.BeamElements(np.linspace(0.0, sol.L, n + 1))
    nb = 4 * (n + 1)
    source, fluid = beam_source(el, par, sol, t, split=True)
    rhs = source - fluid
    free = np.setdiff1d(np.arange(nb), [0, 2, 3, 4 * n, 4 * n + 2, 4 * n + 3])
    l = el.nodes
    v, v1 = beam_displacement(sol, l, t), beam_displacement(sol, l, t, 1)
    exact = np.zeros(nb)
    exact[0::4], exact[1::4], exact[2::4], exact[3::4] = v[0], v1[0], v[1], v1[1]
    q = exact.copy()
    for _ in range(30):
        f, K = bm.internal_forces(el, q[el.dofs], par.law, True)
        fpe, Kpe = bm.pressure_load(el, q[el.dofs], True)
        r = par.T * f["T"] + par.c_lambda * f["lam"] + par.ck * f["kap"] + par.p_e * fpe
        k = par.T * K["T"] + par.c_lambda * K["lam"] + par.ck * K["kap"] + par.p_e * Kpe
        R = -rhs.copy()
        np.add.at(R, el.dofs, r)
        A = np.zeros((nb, nb))
        np.add.at(A, (el.dofs[:, :, None], el.dofs[:, None, :]), k)
        dq = np.linalg.solve(A[np.ix_(free, free)], -R[free])
        q[free] += dq
        if np.max(np.abs(dq)) < tol:
            break
    return q, exact
