"""Correctors on the bordered system, and the tangent from the same factorisation.

Two correctors (ContinuationParameters.corrector):
- "chord" (correct_chord): modified Newton that factors only J (continuation.bordering,
  Govaerts' mixed block elimination for the border) and keeps one factorisation while it
  contracts well; the engine factors J once per step, at the predicted point, and takes
  the tangent at the corrected point from the same factorisation (refined_tangent).
- "newton" (correct, below): full Newton on the bordered matrix factorised directly.

Every corrector solves R(u, p) = 0 together with one linear constraint

    a_u . (u - u0) + a_p (p - p0) = s

by Newton on the bordered matrix [[J, R_p], [a_u^T, a_p]], assembled as ONE sparse
(n+1) x (n+1) matrix and factorised directly. For pseudo-arclength a = (theta W t_u,
(1 - theta) t_p) with t the unit tangent (or secant) at (u0, p0): the bordered matrix stays
nonsingular at a simple fold although J does not. Natural continuation is the same
corrector with a = (0, +-1), i.e. p fixed to p0 +- s.

The tangent at the converged point solves the same bordered matrix with right-hand side
[0, ..., 0, 1]: J z_u + R_p z_p = 0 and a . z = 1 > 0, so z is oriented along the previous
direction by construction. It reuses the factorisation of the last Newton iteration (taken
one iterate before convergence, an O(|last update|) difference) instead of a new one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bordering import JacobianFactorization, SingularJacobian, bordered_matrix
from .problem import EngineProblem, Tangent

__all__ = ["Constraint", "Correction", "bordered_matrix", "correct", "tangent_from",
           "correct_chord", "refined_tangent", "arclength_norm", "arclength_inner",
           "arclength_constraint", "natural_constraint"]


@dataclass
class Constraint:
    """The extra equation a_u . (u - base_u) + a_p (p - base_p) = value."""
    row_u: np.ndarray
    row_p: float
    base_u: np.ndarray
    base_p: float
    value: float

    def residual(self, u, p):
        return float(self.row_u @ (u - self.base_u) + self.row_p * (p - self.base_p) - self.value)

    def at(self, value):
        return Constraint(self.row_u, self.row_p, self.base_u, self.base_p, value)


def arclength_constraint(problem: EngineProblem, theta, base_u, base_p, direction: Tangent, s):
    return Constraint(theta * problem.weighted(direction.u), (1.0 - theta) * direction.p,
                      base_u, base_p, s)


def natural_constraint(base_u, base_p, sign, s):
    return Constraint(np.zeros_like(base_u), float(sign), base_u, base_p, s)


def arclength_inner(problem: EngineProblem, theta, a: Tangent, b: Tangent):
    return theta * problem.inner(a.u, b.u) + (1.0 - theta) * a.p * b.p


def arclength_norm(problem: EngineProblem, theta, du, dp):
    return float(np.sqrt(arclength_inner(problem, theta, Tangent(du, dp), Tangent(du, dp))))


@dataclass
class Correction:
    u: np.ndarray
    p: float
    converged: bool
    iterations: int          # Newton iterations = factorisations of this corrector
    residual_norm: float
    reason: str = ""
    factorization: object = None   # "newton": of the bordered matrix at the last iterate;
                                   # "chord": the JacobianFactorization used last
    refreshes: int = 0             # "chord": factorisations of J during the correction
    contraction: float = 0.0       # "chord": largest |R_k+1| / |R_k| of its iterations
    solution: object = None        # a problem's own corrector: its object at the point (e.g. an orbit)
    observables: dict | None = None   # ... and the point's observables (None: problem.observables)


def correct(problem: EngineProblem, u, p, constraint: Constraint, tol, max_iterations):
    """Newton from (u, p) on R = 0 and the constraint; at least one iteration is done so
    that a factorisation is always available for the tangent."""
    u = np.array(u, dtype=float)
    p = float(p)
    r = problem.residual(u, p)
    norm = float(np.max(np.abs(r)))
    factorization = None
    for iteration in range(1, max_iterations + 1):
        M = bordered_matrix(problem.jacobian(u, p), problem.dparam(u, p),
                            constraint.row_u, constraint.row_p)
        try:
            factorization = problem.factorize(M)
            delta = factorization.solve(-np.append(r, constraint.residual(u, p)))
        except (RuntimeError, np.linalg.LinAlgError) as exc:   # singular bordered matrix
            return Correction(u, p, False, iteration, norm, _failed_solve(exc))
        u = u + delta[:-1]
        p = p + float(delta[-1])
        r = problem.residual(u, p)
        new_norm = float(np.max(np.abs(r)))
        if not np.isfinite(new_norm):
            return Correction(u, p, False, iteration, new_norm, "residual not finite")
        if new_norm <= tol:
            return Correction(u, p, True, iteration, new_norm, "", factorization)
        # After the first update Newton should contract; growth means we are outside its
        # basin, and a smaller step is cheaper than more iterations.
        if iteration >= 2 and new_norm > norm:
            return Correction(u, p, False, iteration, new_norm,
                              f"Newton diverging (|R| {norm:.3g} -> {new_norm:.3g})")
        norm = new_norm
    return Correction(u, p, False, max_iterations, norm,
                      f"no convergence in {max_iterations} Newton iterations (|R| = {norm:.3g})")


def tangent_from(problem: EngineProblem, theta, factorization, refine_at=None) -> Tangent:
    """Unit tangent from a factorised bordered matrix, oriented so that a . t > 0.

    The factorisation belongs to the last-but-one Newton iterate, so the tangent is off by
    O(last update) ~ sqrt(newton_tol): enough to predict and to test the angle. Where the
    tangent itself is the quantity of interest (locating events), refine_at=(u, p,
    constraint) removes that error by two steps of iterative refinement against the
    bordered matrix assembled at (u, p): one assembly, no new factorisation.
    """
    e = np.zeros(problem.n + 1)
    e[-1] = 1.0
    z = factorization.solve(e)
    if refine_at is not None:
        u, p, constraint = refine_at
        M = bordered_matrix(problem.jacobian(u, p), problem.dparam(u, p),
                            constraint.row_u, constraint.row_p)
        for _ in range(2):
            z = z + factorization.solve(e - M @ z)
    norm = arclength_norm(problem, theta, z[:-1], z[-1])
    return Tangent(z[:-1] / norm, float(z[-1]) / norm)


def _failed_solve(exc):
    text = str(exc)
    return text if text.startswith("linear solve failed") else f"linear solve failed: {text}"


def correct_chord(problem: EngineProblem, u, p, constraint: Constraint, tol, max_iterations,
                  factorization: JacobianFactorization | None = None, refresh_rate=0.5,
                  max_refreshes=None):
    """Chord (modified Newton) iteration from (u, p) on R = 0 and the constraint.

    The Newton matrix [[J, R_p], [a_u^T, a_p]] is replaced by the one of `factorization`
    (J and R_p at some nearby point; a new one at (u, p) if None), solved by block
    elimination: one solve with J per iteration. The contraction rate
    rho = |R_k+1| / |R_k| (max-norm) decides when to refresh the factorisation at the
    current iterate: when rho > refresh_rate, or when rho^m would not reach tol within the
    iterations left. Growth after an iteration that was already a Newton step (factorised
    at its own iterate) means we are outside Newton's basin: the step fails, as in
    `correct`. max_refreshes: fail instead of refreshing more often than this (a step
    whose predicted point is so far off is better halved). Returns a Correction;
    .factorization is the JacobianFactorization used last, .refreshes the number of new
    ones.
    """
    u = np.array(u, dtype=float)
    p = float(p)
    r = problem.residual(u, p)
    norm = float(np.max(np.abs(r)))
    refreshes = 0
    # a LinAlgError (a solve whose backward error stays large, e.g. a non-finite residual at
    # a trial point) fails the step like a singular J: the engine then shortens it
    try:
        if factorization is None:
            factorization = JacobianFactorization(problem, u, p)
            refreshes += 1
        solver = factorization.bordered(constraint.row_u, constraint.row_p)
    except (SingularJacobian, np.linalg.LinAlgError) as exc:
        return Correction(u, p, False, 0, norm, _failed_solve(exc), refreshes=refreshes)
    newton_step = factorization.at(u, p)
    contraction = 0.0
    for iteration in range(1, max_iterations + 1):
        try:
            du, dp = solver.solve(-r, -constraint.residual(u, p))
        except (SingularJacobian, np.linalg.LinAlgError) as exc:
            return Correction(u, p, False, iteration, norm, _failed_solve(exc),
                              factorization, refreshes)
        u = u + du
        p = p + float(dp)
        r = problem.residual(u, p)
        new_norm = float(np.max(np.abs(r)))
        if not np.isfinite(new_norm):
            return Correction(u, p, False, iteration, new_norm, "residual not finite",
                              factorization, refreshes)
        rate = new_norm / norm if norm > 0 else np.inf
        if new_norm <= tol:
            # the last rate is measured against the tolerance, near rounding: it counts
            # only if it is the only one
            # (and not even then when the start was already within 1e3 tol: the rate of
            # two rounding-level residuals says nothing of the predictor error)
            if iteration == 1 and norm > 1e3 * tol:
                contraction = min(rate, 1.0)
            return Correction(u, p, True, iteration, new_norm, "", factorization, refreshes,
                              contraction)
        contraction = max(contraction, min(rate, 1.0))
        if newton_step and iteration >= 2 and rate > 1.0:
            return Correction(u, p, False, iteration, new_norm,
                              f"Newton diverging (|R| {norm:.3g} -> {new_norm:.3g})",
                              factorization, refreshes)
        left = max_iterations - iteration
        needed = np.log(tol / new_norm) / np.log(rate) if rate < 1.0 else np.inf
        if left > 0 and (rate > refresh_rate or needed > left):
            if max_refreshes is not None and refreshes >= max_refreshes:
                return Correction(u, p, False, iteration, new_norm,
                                  f"chord contraction {rate:.2g} too slow", factorization,
                                  refreshes, max(contraction, rate))
            try:
                factorization = JacobianFactorization(problem, u, p)
                refreshes += 1
                solver = factorization.bordered(constraint.row_u, constraint.row_p)
            except (SingularJacobian, np.linalg.LinAlgError) as exc:
                return Correction(u, p, False, iteration, new_norm, _failed_solve(exc),
                                  factorization, refreshes)
            newton_step = True
        else:
            newton_step = False
        norm = new_norm
    return Correction(u, p, False, max_iterations, norm,
                      f"no convergence in {max_iterations} chord iterations (|R| = {norm:.3g})",
                      factorization, refreshes)


def refined_tangent(problem: EngineProblem, theta, factorization: JacobianFactorization,
                    orientation: Constraint, u, p, max_iterations=16, rtol=1e-11) -> Tangent:
    """Unit tangent at (u, p), oriented so that orientation-row . t > 0.

    If `factorization` is at (u, p) this is one elimination without solves. Otherwise the
    bordered system [[J(u, p), R_p(u, p)], [a^T]] z = e_{n+1} is solved by iterative
    refinement, the factorisation nearby serving as the approximate inverse (one solve
    with J per sweep, one assembly of J at (u, p)); if that does not contract, J is
    factorised at (u, p). rtol: relative size of the last refinement update at which the
    tangent counts as converged (the engine takes 1e-6 at step ends, where the tangent
    predicts and tests the angle, and the default 1e-11 at located points)."""
    c, d = orientation.row_u, orientation.row_p
    if factorization.at(u, p):
        zu, zp = factorization.tangent_direction(c, d)
    else:
        J, b = problem.jacobian(u, p), problem.dparam(u, p)
        zu, zp = _refine(problem, factorization, J, b, c, d, max_iterations, rtol)
        if zu is None:
            zu, zp = JacobianFactorization(problem, u, p, J, b).tangent_direction(c, d)
    norm = arclength_norm(problem, theta, zu, zp)
    return Tangent(zu / norm, float(zp) / norm)


def _refine(problem, factorization, J, b, c, d, max_iterations, rtol):
    """z with [[J, b], [c^T, d]] z = e_{n+1}, by refinement with the bordered solver of a
    nearby factorisation; (None, None) if it does not converge to rounding level."""
    try:
        solver = factorization.bordered(c, d)
        zu, zp = solver.solve(np.zeros(b.size), 1.0)
        previous = np.inf
        for sweep in range(max_iterations):
            fu = -(J @ zu + b * zp)
            fp = 1.0 - float(np.dot(c, zu) + d * zp)
            du, dp = solver.solve(fu, fp)
            zu, zp = zu + du, zp + dp
            size = max(float(np.max(np.abs(du))), abs(dp))
            scale = max(float(np.max(np.abs(zu))), abs(zp))
            if size <= rtol * scale:
                return zu, zp
            rate, previous = size / previous, size
            # give up as soon as the observed rate cannot reach rounding level in time:
            # the factorisation is too far from (u, p)
            if sweep >= 1 and (rate > 0.5 or rate ** (max_iterations - sweep - 1) * size > rtol * scale):
                return None, None
    except SingularJacobian:
        pass
    return None, None
