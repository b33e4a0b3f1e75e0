"""Fold (limit point) refinement by Newton on the minimally augmented system.

Unknowns (u, p); equations R(u, p) = 0 and g(u, p) = 0, where g comes from the bordered
solve with b = R_p(u, p) and a fixed vector c (weighted approximate null vector):

    M = [[J, b], [c^T, 0]],   M [v; g] = [0; 1],   M^T [w; h] = [0; 1]   (h = g).

At a simple fold J has a one-dimensional kernel, b = R_p is not in range(J), so M is
nonsingular and g = 0, with v the null vector (c^T v = 1) and w the left null vector
(b^T w = 1). Differentiating M [v; g] = e along (du, dp), with dM = [[dJ, db], [0, 0]]:

    dg = -[w; h]^T [dJ v + g db; 0] = -w^T (dJ v) - g w^T db.

By the symmetry of second derivatives (J_u[du] v = J_u[v] du, J_p v = R_pu v),
second_derivative(u, p, v, 0) = (J_u[v], R_pu v) gives
    g_u = -J_u[v]^T w - g J_p^T w,      g_p = -w . (R_pu v) - g w . R_pp,
with (J_p, R_pp) = second_derivative(u, p, 0, 1). The Newton matrix
K = [[J, R_p], [g_u^T, g_p]] differs from M only in its last row, so each iteration needs
the one factorisation of M: K^{-1} y = M^{-1} y - [v; g] (d . M^{-1} y) / (1 + d . [v; g])
(Sherman-Morrison, d = [g_u - c; g_p]); M^{-1} e = [v; g] is already known.

M itself is never factorised: its solves are block eliminations with a factorisation of J
alone (continuation.bordering, mixed block elimination, stable as J becomes singular at the
fold). A factorisation of J at a nearby point (the one the engine holds at the end of the
step, or the previous iterate's) is reused as long as iterative refinement against the
current M converges to rounding level in a few solves; the linear systems are then solved
exactly and Newton stays quadratic, with fewer factorisations than iterations.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bordering import DirectBorderedSolver, JacobianFactorization, SingularJacobian
from .problem import EngineProblem

__all__ = ["FoldRefinement", "refine_fold"]

# Relative size of the last refinement update at which a bordered solve with a factorisation
# from another iterate counts as exact: the accuracy of a solve with a fresh one (PARDISO's
# solves stop at backward error 1e-10, SuperLU's are at rounding level).
REFINED = 1e-11


@dataclass
class FoldRefinement:
    u: np.ndarray
    p: float
    null_vector: np.ndarray       # v, unit 2-norm, J v ~ 0
    adjoint_vector: np.ndarray    # w, unit 2-norm, J^T w ~ 0
    converged: bool
    iterations: int
    factorizations: int
    step_norms: list = field(default_factory=list)   # max-norm of each Newton update
    residual_norm: float = np.inf
    test_function: float = np.inf                    # g at the last factorised iterate
    reason: str = ""


def refine_fold(problem: EngineProblem, u, p, c, tol=1e-10, residual_tol=1e-10,
                max_iterations=10, factorization: JacobianFactorization | None = None,
                direct=False) -> FoldRefinement:
    """Newton on (R, g) = 0 from (u, p); c ~ weighted null vector of J (e.g. W t_u at the
    bracketing points). Converged when the update is <= tol (max-norm) and |R| <= residual_tol.
    factorization: optional JacobianFactorization of J near (u, p) to start with.
    direct: factorise the bordered matrix M itself at every iterate instead (the engine's
    corrector="newton")."""
    if not problem.has_second_derivative:
        raise ValueError("fold refinement needs problem.second_derivative")
    u = np.array(u, dtype=float)
    p = float(p)
    c = np.asarray(c, dtype=float)
    n = problem.n
    start = problem.factorizations
    steps = []
    v = w = None
    g = np.inf
    r = problem.residual(u, p)
    for iteration in range(1, max_iterations + 1):
        J, Rp = problem.jacobian(u, p), problem.dparam(u, p)
        try:
            solves = None
            if direct:
                solves = _exact_solves(DirectBorderedSolver(problem, J, Rp, c, 0.0), True, J, Rp, c, r)
            elif factorization is not None and not factorization.singular:
                solves = _exact_solves(factorization.bordered(c, 0.0), factorization.at(u, p),
                                       J, Rp, c, r)
            if solves is None:
                factorization = JacobianFactorization(problem, u, p, J, Rp)
                solves = _exact_solves(factorization.bordered(c, 0.0), True, J, Rp, c, r)
            if solves is None:
                raise SingularJacobian("bordered solves with a fresh factorisation did not converge")
        except (SingularJacobian, np.linalg.LinAlgError) as exc:
            return _result(u, p, v, w, False, iteration, problem, start, steps, r, g,
                           f"linear solve failed: {exc}")
        vg, wh, y = solves
        v, g, w = vg[:-1], float(vg[-1]), wh[:-1]
        dJ_v, dRp_v = problem.second_derivative(u, p, v, 0.0)
        J_p, R_pp = problem.second_derivative(u, p, np.zeros(n), 1.0)
        g_u = -(dJ_v.T @ w) - g * (J_p.T @ w)
        g_p = -float(w @ dRp_v) - g * float(w @ R_pp)
        # Newton step for [[J, R_p], [g_u^T, g_p]] by Sherman-Morrison on the last row
        # (y = M^-1 [-r; -g]).
        d = np.append(g_u - c, g_p)
        denominator = 1.0 + float(d @ vg)
        if denominator == 0.0 or not np.isfinite(denominator):
            return _result(u, p, v, w, False, iteration, problem, start, steps, r, g,
                           "degenerate fold (quadratic coefficient w^T J_u[v] v = 0)")
        step = y - vg * (float(d @ y) / denominator)
        u = u + step[:-1]
        p = p + float(step[-1])
        steps.append(float(np.max(np.abs(step))))
        r = problem.residual(u, p)
        if not np.all(np.isfinite(r)):
            return _result(u, p, v, w, False, iteration, problem, start, steps, r, g,
                           "residual not finite")
        if steps[-1] <= tol and np.max(np.abs(r)) <= residual_tol:
            return _result(u, p, v, w, True, iteration, problem, start, steps, r, g, "")
    return _result(u, p, v, w, False, max_iterations, problem, start, steps, r, g,
                   f"no convergence in {max_iterations} iterations")


def _exact_solves(solver, here, J, Rp, c, r, max_sweeps=8):
    """Solves with M = [[J, Rp], [c^T, 0]] at the current iterate: [v; g] = M^-1 e,
    [w; h] = M^-T e and y = M^-1 [-r; -g]. solver: a bordered solver for M (here = True) or for the
    bordered matrix at another point: then each solve is iterated (refinement against M)
    to rounding level; None if that does not converge (the factorisation is too far)."""
    e = np.zeros(J.shape[0] + 1)
    e[-1] = 1.0

    def apply(z, transpose):
        if transpose:
            return np.append(J.T @ z[:-1] + c * z[-1], float(Rp @ z[:-1]))
        return np.append(J @ z[:-1] + Rp * z[-1], float(c @ z[:-1]))

    def solve(rhs, transpose=False):
        fn = solver.solve_transpose if transpose else solver.solve
        x = np.append(*fn(rhs[:-1], rhs[-1]))
        if here:
            return x
        previous = np.inf
        for sweep in range(max_sweeps):
            residual = rhs - apply(x, transpose)
            dx = np.append(*fn(residual[:-1], residual[-1]))
            x = x + dx
            size, scale = float(np.max(np.abs(dx))), float(np.max(np.abs(x)))
            if size <= REFINED * scale:
                return x
            rate = size / previous
            previous = size
            # stop as soon as the observed rate cannot reach rounding level in time
            if sweep >= 1 and (rate > 0.5 or rate ** (max_sweeps - sweep - 1) * size > REFINED * scale):
                return None
        return None

    vg = solve(e)
    if vg is None:
        return None
    wh = solve(e, transpose=True)
    if wh is None:
        return None
    y = solve(-np.append(r, vg[-1]))
    if y is None:
        return None
    return vg, wh, y

def _result(u, p, v, w, converged, iterations, problem, start, steps, r, g, reason):
    unit = (lambda x: None if x is None else x / np.linalg.norm(x))
    v, w = unit(v), unit(w)
    if v is not None and w is not None and float(w @ v) < 0:
        w = -w      # a reproducible sign: w . v > 0
    return FoldRefinement(u, p, v, w, converged, iterations,
                          problem.factorizations - start, steps,
                          float(np.max(np.abs(r))), g, reason)
