"""Fold curves: the minimally augmented fold system continued in a second parameter.

Unknowns x = (u, p1), continuation parameter p2; equations F(u, p1, p2) = 0 and g = 0, with
g from one bordered solve of J = F_u:

    M = [[J, b], [c^T, 0]],   M [v; g] = [0; 1],   M^T [w; g] = [0; 1].

At a simple fold J has a one-dimensional kernel, M is nonsingular when b has a component
along the left null vector and c along the right one, and g = 0 with J v = 0 (c^T v = 1),
w^T J = 0 (b^T w = 1). The zeros of g do not depend on b and c, which are therefore updated
between curve points to the unit null vectors (c = v/|v|, b = w/|w|) and held fixed during a
Newton solve. With b, c fixed, differentiating M [v; g] = e gives the standard formula
g_x = -w^T (J_x v) for every unknown x, i.e.

    g_u = -J_u[v]^T w,   g_p1 = -w . (R_{p1,u} v),   g_p2 = -w . (R_{p2,u} v)

(J_u[du] v = J_u[v] du and J_p v = R_{p,u} v by the symmetry of second derivatives), so one
directional second derivative along v -- by complex step, see continuation.twoparam --
gives all of them. The Jacobian [[J, F_p1], [g_u^T, g_p1]] is exact.

Cost: v, w, g at a new point come by iterative refinement with the last LU of M (a few
solves) while that contracts well, else from a new LU of M. The engine's matrices (J of the
fold system, or it bordered) are solved by a low-rank update of an LU of M at the same
point (LowRankBorderedFactorization): with the chord corrector that is about one LU per
accepted curve point; with full Newton one per iteration.
"""
from __future__ import annotations

import numpy as np

from .corrector import bordered_matrix
from .twoparam import (BorderedCurveBorders, LowRankBorderedFactorization, TwoParameterProblem,
                       extended_weights, refined_solve)

__all__ = ["FoldCurveProblem"]


class _FoldPoint:
    """Bordered solve at one point: J, M, v, w, g; `factor` is a factorisation of M itself
    (fresh) or None when v, w, g came by refinement from a nearby point's factorisation."""

    def __init__(self, J, M, factor, v, w, g):
        self.J, self.M, self.factor, self.v, self.w, self.g = J, M, factor, v, w, g
        self.derivatives = None      # (J_u[v], g_u, g_p1, g_p2), computed on demand


class FoldCurveProblem(BorderedCurveBorders):
    """The fold system as a one-parameter problem for continuation.continuation.

    problem: a two-parameter problem (continuation.twoparam). u, p1, p2: a point at or near a
    fold in p1 at fixed p2 (e.g. a refined fold of a one-parameter branch). null_vector,
    adjoint_vector: approximations of v and w (e.g. FoldRefinement.null_vector and
    .adjoint_vector); without them they are found from random borders (two extra LUs).
    p1_weight: arclength weight of p1 (an entry of the augmented state's weights; p2 has
    weight 1); state_weight: factor on the problem's inner_weights. Choose them so that the
    curve is not much sharper than its step in the weighted norm: near a cusp the fold curve
    turns in p2 within a state change of about |u_fold1 - u_fold2| / 2, so a state that
    moves little while p2 moves a lot needs a large state_weight.
    """

    def __init__(self, problem, u, p1, p2, null_vector=None, adjoint_vector=None,
                 p1_weight=1.0, state_weight=1.0):
        u = np.asarray(u, dtype=float).ravel()
        for name, value in (("p1_weight", p1_weight), ("state_weight", state_weight)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.base = TwoParameterProblem(problem, u.size)
        self.n = n = u.size
        self._weights = extended_weights(state_weight * self.base.weights(), [p1_weight])
        self._cache = {}
        self._reference = None          # the last LU of a bordered M
        self.refined_points = 0         # points evaluated without a new LU
        p = np.array([p1, p2], dtype=float)
        if null_vector is None or adjoint_vector is None:
            rng = np.random.default_rng(12345)
            self.b, self.c = rng.standard_normal(n), rng.standard_normal(n)
            for _ in range(2):
                point = self._solve_bordered(u, p, fresh=True)
                self._set_borders(point.v, point.w)
        else:
            self._set_borders(np.asarray(null_vector, float), np.asarray(adjoint_vector, float))

    # ---------------------------------------------------------------- pieces
    def split(self, x):
        """(u, p) with p = (p1, p2) from the augmented state x = (u, p1) and p2."""
        return x[:self.n], x[self.n]

    def x0(self, u, p1):
        return np.append(np.asarray(u, dtype=float), float(p1))

    def _set_borders(self, v, w):
        self.c = v / np.linalg.norm(v)
        self.b = w / np.linalg.norm(w)
        self._cache.clear()

    def _solve_bordered(self, u, p, fresh=False):
        """v, w, g at (u, p): by refinement with the last LU of M while that contracts well
        (no new factorisation), else from a new LU of M (which becomes the reference)."""
        J = self.base.jacobian(u, p)
        M = bordered_matrix(J, self.b, self.c, 0.0)
        e = np.zeros(self.n + 1)
        e[-1] = 1.0
        if not fresh and self._reference is not None:
            vg = refined_solve(M, self._reference, e)
            w = None if vg is None else refined_solve(M, self._reference, e, transpose=True)
            if w is not None:
                self.refined_points += 1
                return _FoldPoint(J, M, None, vg[:-1], w[:-1], float(vg[-1]))
        factor = self.base.factorize(M)
        self._reference = factor
        vg = factor.solve(e)
        w = factor.solve(e, transpose=True)[:-1]
        return _FoldPoint(J, M, factor, vg[:-1], w, float(vg[-1]))

    def point(self, x, p2) -> _FoldPoint:
        """The bordered solve at (x, p2), cached for the last few points."""
        key = (np.asarray(x, dtype=float).tobytes(), float(p2))
        point = self._cache.get(key)
        if point is None:
            u, p1 = self.split(x)
            point = self._solve_bordered(u, np.array([p1, p2]))
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = point
        return point

    def derivatives(self, x, p2):
        """(J_u[v], g_u, g_p1, g_p2) at (x, p2): one directional second derivative along v."""
        point = self.point(x, p2)
        if point.derivatives is None:
            u, p1 = self.split(x)
            Juv, (Rp1v, Rp2v) = self.base.second_derivative(u, np.array([p1, p2]), point.v)
            w = point.w
            point.derivatives = (Juv, -(Juv.T @ w), -float(w @ Rp1v), -float(w @ Rp2v))
        return point.derivatives

    # ---------------------------------------------------------------- engine interface
    def residual(self, x, p2):
        u, p1 = self.split(x)
        return np.append(self.base.residual(u, np.array([p1, p2])), self.point(x, p2).g)

    def jacobian(self, x, p2):
        u, p1 = self.split(x)
        point = self.point(x, p2)
        _, g_u, g_p1, _ = self.derivatives(x, p2)
        F_p1 = self.base.dparam(u, np.array([p1, p2]), 0)
        return bordered_matrix(point.J, F_p1, g_u, g_p1)

    def dparam(self, x, p2):
        u, p1 = self.split(x)
        return np.append(self.base.dparam(u, np.array([p1, p2]), 1), self.derivatives(x, p2)[3])

    def factorize(self, A):
        """The engine's matrix (J of the fold system, or it bordered) by a low-rank update of
        an LU of M at the same point: the point's own, or a new one if its v, w came by
        refinement. Any other matrix is factorised directly."""
        for point in reversed(list(self._cache.values())):
            if LowRankBorderedFactorization.applies(A, point.J, self.n):
                if point.factor is None:
                    point.factor = self._reference = self.base.factorize(point.M)
                return LowRankBorderedFactorization(A, point.factor, self.b, self.c)
        return self.base.factorize(A)

    def inner_weights(self):
        return self._weights

    def observables(self, x, p2):
        u, p1 = self.split(x)
        obs = self.base.observables(u, np.array([p1, p2]))
        obs.update(p1=float(p1), g=self.point(x, p2).g)
        return obs

    def null_vectors(self, x, p2):
        """(v, w): unit right and left null vectors at (x, p2), oriented along c and b."""
        point = self.point(x, p2)
        return point.v / np.linalg.norm(point.v), point.w / np.linalg.norm(point.w)

    def quadratic_coefficient(self, x, p2):
        """a = w^T J_u[v] v / 2 with unit v, w: the fold's normal-form coefficient; it
        vanishes at a cusp."""
        point = self.point(x, p2)
        Juv = self.derivatives(x, p2)[0]
        scale = np.linalg.norm(point.v) ** 2 * np.linalg.norm(point.w)
        return 0.5 * float(point.w @ (Juv @ point.v)) / scale

    def jordan_coefficient(self, x, p2):
        """w^T B v with unit v, w: vanishes where the zero eigenvalue becomes double
        (Bogdanov-Takens). Needs problem.mass."""
        u, p1 = self.split(x)
        v, w = self.null_vectors(x, p2)
        return float(w @ (self.base.mass(u, np.array([p1, p2])) @ v))

    @property
    def lu_count(self):
        return self.base.lu_count

    def matrices(self, x, p2):
        """(J, B or None) at (x, p2), for spectral tests."""
        u, p1 = self.split(x)
        p = np.array([p1, p2])
        return self.point(x, p2).J, (self.base.mass(u, p) if self.base.has_mass else None)
