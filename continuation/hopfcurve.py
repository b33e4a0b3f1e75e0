"""Hopf (neutral) curves: the minimally augmented Hopf system in a second parameter.

Unknowns x = (u, p1, omega), continuation parameter p2; equations F(u, p1, p2) = 0 and the
two real equations Re g = Im g = 0, with g from one complex bordered solve

    M = [[J - i omega B, b], [c^H, 0]],   M [v; g] = [0; 1],   M^T [w; g] = [0; 1]

(plain transpose). At a Hopf point J - i omega B is singular with a one-dimensional kernel
(J v = i omega B v), g = 0, and b, c -- updated between points to the unit left and right
null vectors (b = conj(w)/|w|, c = v/|v|), fixed during a Newton solve -- keep M
nonsingular. With b, c fixed, dg = -w^T (dM v) for every unknown:

    g_u = -J_u[v]^T w + i omega (d/du (B v))^T w,   g_pk = -w . (R_{pk,u} v),
    g_omega = i w . (B v)

with J_u[v] = J_u[Re v] + i J_u[Im v] (two real directional second derivatives, by complex
step unless the problem has second_derivative) and d/du (B v) from problem.mass_derivative
(B is taken as constant without it). The Jacobian of (F, Re g, Im g) is exact.

Cost: v, w, g at a new point come by iterative refinement with the last complex LU while
that contracts well, else from a new complex LU of M; where M's solves fail (no backward
stable factorisation, as at 446 240 unknowns) the problem goes over to an LU of
J - i omega B with the border eliminated by blocks (BorderedByBlocks). M stays the default:
J - i omega B is singular on the curve (with its LU the dynamic neutral curve's steps
halved from point to point, at 314 659 unknowns; with M they double, as they did before); the engine's matrix of the augmented
system gets its own real LU (one per accepted point with the chord corrector, one per
iteration with full Newton).
"""
from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from .normalform import first_lyapunov
from .twoparam import BorderedCurveBorders, TwoParameterProblem, extended_weights, refined_solve

__all__ = ["HopfCurveProblem", "BorderedByBlocks"]


class _HopfPoint:
    def __init__(self, J, B, v, w, g):
        self.J, self.B, self.v, self.w, self.g = J, B, v, w, g
        self.derivatives = None      # (g_u, g_p1, g_p2, g_omega), complex


class BorderedByBlocks:
    """M = [[L, b], [r^T, 0]] and M^T solved with a factorisation of L alone, by the mixed
    block elimination of continuation.bordering (Govaerts and Pryce) in complex arithmetic.
    The sparse factorisation then has no dense row and column: the channel's bordered M at
    446 240 unknowns (Ld = 50) was factorised by PARDISO with backward errors of 3e-6 that
    no refinement removed, while L itself (the shift-invert matrix of the eigen solves) is
    factorised well.  BEM is backward stable however near singular L is (at the Hopf point
    it is singular), as long as the factorisation of L is.  Two solves with L once (w, v),
    then one per right-hand side; ArithmeticError when a Schur complement vanishes."""

    def __init__(self, factor, b, r):
        self.factor, self.b, self.r = factor, b, r
        self.w = factor.solve(b)                         # L w = b
        self.v = factor.solve(r, transpose=True)         # L^T v = r
        self.delta, self.delta_star = -complex(r @ self.w), -complex(b @ self.v)
        if not (np.all(np.isfinite(self.w)) and np.all(np.isfinite(self.v))
                and self.delta != 0 and self.delta_star != 0
                and np.isfinite(self.delta) and np.isfinite(self.delta_star)):
            raise ArithmeticError("bordered matrix: L cannot be eliminated (singular)")

    def solve(self, rhs, transpose=False):
        n = self.b.size
        f, g = rhs[:n], rhs[n]
        if transpose:      # M^T = [[L^T, r], [b^T, 0]]: the roles of b, r and of w, v exchanged
            b, r, v, w, ds, d = self.r, self.b, self.w, self.v, self.delta, self.delta_star
        else:
            b, r, v, w, ds, d = self.b, self.r, self.v, self.w, self.delta_star, self.delta
        y1 = (g - v @ f) / ds
        xi = self.factor.solve(f - b * y1, transpose=transpose)
        y2 = (g - r @ xi) / d
        return np.append(xi - w * y2, y1 + y2)


class HopfCurveProblem(BorderedCurveBorders):
    """The Hopf system as a one-parameter problem for continuation.continuation.

    problem: a two-parameter problem with mass(u, p) (continuation.twoparam); its factorize,
    if given, must accept complex matrices. u, p1, p2, omega: a point at or near a Hopf point
    in p1 at fixed p2, omega > 0 the angular frequency (eigenvalues +-i omega).
    eigenvector, adjoint_eigenvector: approximations of v ((J - i omega B) v = 0) and of y
    (y^H (J - i omega B) = 0); without them they come from random borders (two extra LUs).
    p1_weight, omega_weight: arclength weights of p1 and omega (p2 has weight 1);
    state_weight: factor on the problem's inner_weights (see FoldCurveProblem).
    lyapunov: the first Lyapunov coefficient at every point (observable "l1", from
    normal_form: four LUs more per point), for the generalised-Hopf (Bautin) event.
    """

    def __init__(self, problem, u, p1, p2, omega, eigenvector=None, adjoint_eigenvector=None,
                 p1_weight=1.0, omega_weight=1.0, state_weight=1.0, lyapunov=False):
        u = np.asarray(u, dtype=float).ravel()
        for name, value in (("p1_weight", p1_weight), ("omega_weight", omega_weight),
                            ("state_weight", state_weight)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.base = TwoParameterProblem(problem, u.size)
        if not self.base.has_mass:
            raise ValueError("Hopf curves need problem.mass(u, p); see continuation.twoparam")
        self.n = n = u.size
        self._weights = extended_weights(state_weight * self.base.weights(),
                                         [p1_weight, omega_weight])
        self._cache = {}
        self._reference = None          # the last complex LU of a bordered M
        self.refined_points = 0         # points evaluated without a new complex LU
        # why the border is eliminated by blocks (None: M is factorised, the default)
        self.by_blocks = None
        self.lyapunov = bool(lyapunov)
        self._normal_form = (None, None)  # (key, HopfNormalForm) of the last point asked
        if eigenvector is None or adjoint_eigenvector is None:
            rng = np.random.default_rng(12345)
            self.c = rng.standard_normal(n) + 1j * rng.standard_normal(n)
            self.b = rng.standard_normal(n) + 1j * rng.standard_normal(n)
            for _ in range(2):
                point = self._solve_bordered(u, np.array([p1, p2]), float(omega), fresh=True)
                self._set_borders(point.v, point.w)
        else:
            self.c = np.asarray(eigenvector, complex) / np.linalg.norm(eigenvector)
            self.b = np.asarray(adjoint_eigenvector, complex) / np.linalg.norm(adjoint_eigenvector)

    def split(self, x):
        """(u, p1, omega) from the augmented state x."""
        return x[:self.n], x[self.n], x[self.n + 1]

    def x0(self, u, p1, omega):
        return np.concatenate([np.asarray(u, dtype=float), [float(p1), float(omega)]])

    def _set_borders(self, v, w):
        self.c = v / np.linalg.norm(v)
        self.b = np.conj(w) / np.linalg.norm(w)
        self._cache.clear()

    def _solve_bordered(self, u, p, omega, fresh=False):
        """v, w, g: by refinement with the last complex LU while it contracts well, else
        from a new complex LU of M (which becomes the reference)."""
        J, B = self.base.jacobian(u, p), self.base.mass(u, p)
        n = self.n
        M = sp.bmat([[J - 1j * omega * B, sp.csc_matrix(self.b.reshape(n, 1))],
                     [sp.csr_matrix(np.conj(self.c).reshape(1, n)), None]], format="csr")
        e = np.zeros(n + 1, dtype=complex)
        e[-1] = 1.0
        if not fresh and self._reference is not None:
            vg = refined_solve(M, self._reference, e)
            w = None if vg is None else refined_solve(M, self._reference, e, transpose=True)
            if w is not None:
                self.refined_points += 1
                return _HopfPoint(J, B, vg[:-1], w[:-1], complex(vg[-1]))
        # the old reference goes first: two complex LUs of M at once were most of the 22.5 GB
        # that a Hopf Newton on 492 151 dofs reached before the kernel killed it
        self._reference = None
        if not self.by_blocks:
            try:
                factor = self._reference = self.base.factorize(M)
                vg = factor.solve(e)
                w = factor.solve(e, transpose=True)[:-1]
                return _HopfPoint(J, B, vg[:-1], w, complex(vg[-1]))
            except np.linalg.LinAlgError as err:
                # M's factorisation is not backward stable (446 240 unknowns, Ld = 50:
                # PARDISO kept 3e-6 that no refinement or GMRES removed): from here on the
                # border is eliminated by blocks with an LU of J - i omega B
                self._reference = factor = None
                self.by_blocks = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
                warnings.warn(f"Hopf system: the bordered matrix's solves failed ({self.by_blocks}); "
                              "J - i omega B is factorised instead and the border eliminated by "
                              "blocks", RuntimeWarning)
        try:
            lu = self.base.factorize(sp.csr_matrix(J - 1j * omega * B))
            factor = self._reference = BorderedByBlocks(lu, self.b, np.conj(self.c))
            vg = factor.solve(e)
            w = factor.solve(e, transpose=True)[:-1]
        except (ArithmeticError, RuntimeError, np.linalg.LinAlgError) as err:
            self._reference = None
            raise np.linalg.LinAlgError(f"Hopf system: {type(err).__name__}: {err} (with J - i omega B "
                                        f"eliminated by blocks, after the bordered matrix's solves "
                                        f"failed: {self.by_blocks})") from None
        return _HopfPoint(J, B, vg[:-1], w, complex(vg[-1]))

    def point(self, x, p2) -> _HopfPoint:
        key = (np.asarray(x, dtype=float).tobytes(), float(p2))
        point = self._cache.get(key)
        if point is None:
            u, p1, omega = self.split(x)
            point = self._solve_bordered(u, np.array([p1, p2]), omega)
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = point
        return point

    def derivatives(self, x, p2):
        """(g_u, g_p1, g_p2, g_omega) at (x, p2), complex."""
        point = self.point(x, p2)
        if point.derivatives is None:
            u, p1, omega = self.split(x)
            p = np.array([p1, p2])
            v, w = point.v, point.w
            Juv, (Rp1v, Rp2v) = self.base.second_derivative_complex(u, p, v)
            g_u = -(Juv.T @ w)
            K = self.base.mass_derivative(u, p, v)
            if K is not None:
                g_u = g_u + 1j * omega * (K.T @ w)
            point.derivatives = (g_u, -complex(w @ Rp1v), -complex(w @ Rp2v),
                                 1j * complex(w @ (point.B @ v)))
        return point.derivatives

    # ---------------------------------------------------------------- engine interface
    def residual(self, x, p2):
        u, p1, _ = self.split(x)
        g = self.point(x, p2).g
        return np.concatenate([self.base.residual(u, np.array([p1, p2])), [g.real, g.imag]])

    def jacobian(self, x, p2):
        u, p1, _ = self.split(x)
        point = self.point(x, p2)
        g_u, g_p1, _, g_omega = self.derivatives(x, p2)
        F_p1 = self.base.dparam(u, np.array([p1, p2]), 0)
        columns = sp.csc_matrix(np.column_stack([F_p1, np.zeros(self.n)]))
        rows = sp.csr_matrix(np.vstack([g_u.real, g_u.imag]))
        corner = sp.csr_matrix(np.array([[g_p1.real, g_omega.real], [g_p1.imag, g_omega.imag]]))
        return sp.bmat([[point.J, columns], [rows, corner]], format="csr")

    def dparam(self, x, p2):
        u, p1, _ = self.split(x)
        g_p2 = self.derivatives(x, p2)[2]
        return np.concatenate([self.base.dparam(u, np.array([p1, p2]), 1), [g_p2.real, g_p2.imag]])

    def factorize(self, A):
        return self.base.factorize(A)

    def inner_weights(self):
        return self._weights

    def observables(self, x, p2):
        u, p1, omega = self.split(x)
        obs = self.base.observables(u, np.array([p1, p2]))
        obs.update(p1=float(p1), omega=float(omega))
        if self.lyapunov:
            obs["l1"] = float(self.normal_form(x, p2).l1)
        return obs

    def normal_form(self, x, p2):
        """continuation.normalform.first_lyapunov at the curve point (x, p2), kept for the
        last point (the observable and the Bautin event ask for the same one)."""
        key = (np.asarray(x).tobytes(), float(p2))
        if self._normal_form[0] != key:
            n, omega = self.n, float(x[self.n + 1])
            v, _ = self.eigenvectors(x, p2)      # (J - i omega B) v = 0
            q = np.conj(v) if omega > 0 else v   # first_lyapunov's (J + i |omega| B) q = 0
            form = first_lyapunov(self.base.at_p2(p2), x[:n], float(x[n]), abs(omega), q=q)
            self._normal_form = (key, form)
        return self._normal_form[1]

    def eigenvectors(self, x, p2):
        """(v, y): unit right eigenvector and left eigenvector (y^H (J - i omega B) = 0)."""
        point = self.point(x, p2)
        return point.v / np.linalg.norm(point.v), np.conj(point.w) / np.linalg.norm(point.w)

    @property
    def lu_count(self):
        return self.base.lu_count

    def matrices(self, x, p2):
        point = self.point(x, p2)
        return point.J, point.B
