"""Bordered systems solved with a factorisation of J alone (Govaerts' mixed block elimination).

The pseudo-arclength corrector, the tangent and fold refinement all solve

    M [x; y] = [f; g],    M = [[J, b], [c^T, d]]    (J n x n sparse, b, c n-vectors, d scalar)

where J may be nearly singular (at a fold) while M is well conditioned. Factoring M itself
costs more than J (the dense border row and column add fill, and a new pattern for each
border), so we factor J once and eliminate the border. Plain block elimination
(x1 = J^-1 f, x2 = J^-1 b, y = (g - c.x1) / (d - c.x2), x = x1 - y x2) loses
cond(J) * eps near a fold: x1 and x2 both grow like 1 / sigma_min(J) along the null vector
and x cancels them. The mixed scheme BEM of Govaerts & Pryce (Numer. Math. 58, 1990; W.
Govaerts, "Numerical methods for bifurcations of dynamical equilibria", SIAM 2000, sec. 3.3)
is backward stable when the factorisation of J is, however close J is to singular:

    Doolittle stage:  J^T v = c,  delta* = d - b.v,  y1 = (g - v.f) / delta*
    Crout stage:      J w = b,    delta  = d - c.w,  J xi = f - b y1,
                      y2 = (g - d y1 - c.xi) / delta,  x = xi - w y2,  y = y1 + y2.

v and w depend only on the border, so each further right-hand side costs ONE solve with J;
w = J^-1 R_p is also what the tangent needs. When J is exactly singular in floating point
(its factorisation raises, or a solve is not finite) the border cannot be eliminated and
the bordered matrix itself is factorised (DirectBorderedSolver), as the engine did before.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["JacobianFactorization", "BorderedSolver", "DirectBorderedSolver", "bordered_matrix",
           "SingularJacobian"]


class SingularJacobian(RuntimeError):
    """J could not be factorised or solved with (exactly singular in floating point)."""


def bordered_matrix(J, column, row_u, row_p):
    """[[J, column], [row_u^T, row_p]] as one sparse CSC matrix."""
    n = J.shape[0]
    col = sp.csc_matrix(np.asarray(column, dtype=float).reshape(n, 1))
    row = sp.csr_matrix(np.asarray(row_u, dtype=float).reshape(1, n))
    return sp.bmat([[J, col], [row, sp.csr_matrix([[float(row_p)]])]], format="csc")


def _finite(x, what):
    if not np.all(np.isfinite(x)):
        raise SingularJacobian(f"{what} is not finite")
    return x


class JacobianFactorization:
    """J = dR/du and b = R_p at (u, p), J factorised through problem.factorize.

    `bordered(c, d)` gives a solver for [[J, b], [c^T, d]] with any border row; `w` =
    J^-1 b is computed once. If J is singular to working precision, `lu` is None and every
    bordered solver factorises its bordered matrix directly (one counted factorisation each).
    """

    def __init__(self, problem, u, p, J=None, b=None):
        self.problem = problem
        self.u, self.p = np.array(u, dtype=float), float(p)
        self.J = problem.jacobian(u, p) if J is None else J
        self.b = problem.dparam(u, p) if b is None else b
        self.lu = self.w = None
        try:
            self.lu = problem.factorize(self.J)
            self.w = _finite(self.lu.solve(self.b), "J^-1 R_p")
        except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            self.lu = self.w = None

    @property
    def singular(self):
        return self.lu is None

    def at(self, u, p):
        """True if this is the factorisation of J at exactly (u, p)."""
        return p == self.p and np.array_equal(u, self.u)

    def bordered(self, c, d):
        if self.lu is not None:
            try:
                return BorderedSolver(self.problem, self.lu, self.b, c, d, self.w)
            except SingularJacobian:
                pass
        return DirectBorderedSolver(self.problem, self.J, self.b, c, d)

    def tangent_direction(self, c, d):
        """z with J z_u + b z_p = 0 and c.z_u + d z_p = 1 (oriented along the border).

        Plain elimination z = (-w, 1) / (d - c.w) needs no further solve; it is accurate
        near a fold too, because only the direction of w matters there (its error along
        the null vector changes its length, by a relative cond(J) * eps, and that only
        rescales z before normalisation, so z_p keeps an absolute error of order eps)."""
        if self.lu is not None:
            delta = float(d - np.dot(c, self.w))
            if delta != 0.0 and np.isfinite(delta):
                return -self.w / delta, 1.0 / delta
        return DirectBorderedSolver(self.problem, self.J, self.b, c, d).solve(
            np.zeros(self.b.size), 1.0)


class BorderedSolver:
    """[[J, b], [c^T, d]]^-1 by BEM with a given factorisation `lu` of J (see module doc)."""

    def __init__(self, problem, lu, b, c, d, w=None):
        self.problem, self.lu = problem, lu
        self.b, self.c, self.d = b, np.asarray(c, dtype=float), float(d)
        self.w = _finite(lu.solve(b), "J^-1 b") if w is None else w
        # natural continuation has c = 0: then v = 0 and no transposed solve is needed
        self.v = (_finite(lu.solve(self.c, transpose=True), "J^-T c") if np.any(self.c)
                  else np.zeros_like(self.c))
        self.delta_star = self.d - float(np.dot(self.b, self.v))
        self.delta = self.d - float(np.dot(self.c, self.w))
        if not (self.delta_star != 0 and self.delta != 0 and np.isfinite(self.delta_star)
                and np.isfinite(self.delta)):
            raise SingularJacobian("bordered matrix singular (Schur complement 0)")

    def solve(self, f, g):
        y1 = (g - float(np.dot(self.v, f))) / self.delta_star
        xi = _finite(self.lu.solve(f - self.b * y1), "J^-1 (f - b y1)")
        y2 = (g - self.d * y1 - float(np.dot(self.c, xi))) / self.delta
        return xi - self.w * y2, y1 + y2

    def solve_transpose(self, f, g):
        """[[J^T, c], [b^T, d]] [x; y] = [f; g], the same BEM with the roles of b, c and
        of v, w exchanged (the Doolittle vector of M^T is w, its Crout vector v)."""
        y1 = (g - float(np.dot(self.w, f))) / self.delta
        xi = _finite(self.lu.solve(f - self.c * y1, transpose=True), "J^-T (f - c y1)")
        y2 = (g - self.d * y1 - float(np.dot(self.b, xi))) / self.delta_star
        return xi - self.v * y2, y1 + y2


class DirectBorderedSolver:
    """The fallback: the (n+1) bordered matrix factorised as one sparse matrix."""

    def __init__(self, problem, J, b, c, d):
        try:
            self.lu = problem.factorize(bordered_matrix(J, b, c, d))
        except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise SingularJacobian(f"bordered matrix not factorisable: {exc}") from exc

    def solve(self, f, g):
        z = _finite(self.lu.solve(np.append(f, g)), "bordered solve")
        return z[:-1], float(z[-1])

    def solve_transpose(self, f, g):
        z = _finite(self.lu.solve(np.append(f, g), transpose=True), "bordered solve")
        return z[:-1], float(z[-1])
