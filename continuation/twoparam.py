"""Two-parameter problems, and what the fold and Hopf curve wrappers share.

A two-parameter problem has a state u (1-D array of length n) and parameters p = (p1, p2)
(a length-2 array) and provides

    residual(u, p)  -> ndarray (n,)            R(u, p)
    jacobian(u, p)  -> scipy.sparse (n, n)     dR/du, exact
    dparam(u, p, i) -> ndarray (n,)            dR/dp_i, exact, i = 0 (p1) or 1 (p2)

and optionally

    second_derivative(u, p, du, dp) -> (dJ, (dR_p1, dR_p2))
        directional derivatives d/de of J and of the two R_p along (u + e du, p + e dp),
        dp a length-2 array. Without it they come by complex step (see below).
    mass(u, p) -> sparse (n, n)
        B in the dynamics B u_t + R(u, p) = 0 (or B u_t = R: the curves only use the pencil
        J - lambda B, whose critical sets are symmetric in lambda -> -lambda). May be singular
        (a DAE with algebraic rows). Needed by Hopf curves and the Bogdanov-Takens test;
        assumed independent of p.
    mass_derivative(u, p, v) -> sparse (n, n)
        d/du (B(u) v) for a real vector v; without it B is taken as independent of u.
    third_derivative(u, p, x, y), mass_second_derivative(u, p, v, c) -> sparse (n, n)
        J_uu[x, y] and d/du (d/du (B(u) v))[c] for the Hopf normal form (Bautin points);
        without them by complex steps (continuation.complexstep).
    factorize(A) -> object with .solve(b, transpose=False)
        sparse direct factorisation; "transpose" solves with A^T (not A^H). Hopf curves
        factorise complex matrices: a factorize given here must accept them
        (solvers.linear.factorize does). Default: SuperLU.
    inner_weights(), observables(u, p): as for one-parameter problems (continuation.problem).

Complex step: without second_derivative, d/de J(u + e du, p + e dp) = Im J(u + i h du,
p + i h dp) / h with h = 1e-30, exact to rounding (no subtraction). jacobian and dparam are
then CALLED WITH COMPLEX u AND p and must return their analytic extension (complex arrays or
sparse matrices): write them with +, -, *, /, powers and analytic functions, without abs,
max, comparisons on the state or casts to float.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .complexstep import complex_step, symmetric_second

__all__ = ["TwoParameterProblem", "ComplexSuperLU", "LowRankBorderedFactorization",
           "COMPLEX_STEP", "BorderedCurveBorders", "SliceAtP2"]

COMPLEX_STEP = 1e-30


class ComplexSuperLU:
    """SuperLU (COLAMD) for real or complex matrices; a real factor solves complex right-hand
    sides by parts."""

    def __init__(self, A):
        A = sp.csc_matrix(A)
        self._complex = np.iscomplexobj(A.data)
        self._lu = spla.splu(A, permc_spec="COLAMD")

    def solve(self, b, transpose=False):
        b = np.asarray(b)
        trans = "T" if transpose else "N"
        if np.iscomplexobj(b) and not self._complex:
            return self._lu.solve(np.ascontiguousarray(b.real), trans=trans) + \
                1j * self._lu.solve(np.ascontiguousarray(b.imag), trans=trans)
        return self._lu.solve(np.ascontiguousarray(b, dtype=complex if self._complex else float),
                              trans=trans)


def _sparse(A):
    return sp.csr_matrix(A) if sp.issparse(A) else sp.csr_matrix(np.atleast_2d(np.asarray(A)))


class TwoParameterProblem:
    """The user's two-parameter problem with the defaults filled in and LUs counted.

    lu_count counts every factorisation done through `factorize` (the real cost of a curve).
    """

    def __init__(self, problem, n):
        for name in ("residual", "jacobian", "dparam"):
            if not callable(getattr(problem, name, None)):
                raise TypeError(f"the problem has no method {name}; see continuation.twoparam")
        self.problem, self.n = problem, int(n)
        self.lu_count = 0
        self._factorize = getattr(problem, "factorize", None) or ComplexSuperLU
        self.has_mass = callable(getattr(problem, "mass", None))

    def residual(self, u, p):
        r = np.asarray(self.problem.residual(u, np.asarray(p)), dtype=float).ravel()
        if r.shape != (self.n,):
            raise ValueError(f"residual has shape {r.shape}, expected ({self.n},)")
        return r

    def jacobian(self, u, p):
        return _sparse(self.problem.jacobian(u, np.asarray(p))).astype(float)

    def dparam(self, u, p, i):
        return np.asarray(self.problem.dparam(u, np.asarray(p), i), dtype=float).ravel()

    def mass(self, u, p):
        if not self.has_mass:
            raise ValueError("this test needs problem.mass(u, p); see continuation.twoparam")
        return _sparse(self.problem.mass(u, np.asarray(p))).astype(float)

    def mass_derivative(self, u, p, v):
        """d/du (B(u) v) for real or complex v (by linearity), or None if B is constant."""
        fn = getattr(self.problem, "mass_derivative", None)
        if fn is None:
            return None
        if np.iscomplexobj(v):
            return _sparse(fn(u, p, v.real)) + 1j * _sparse(fn(u, p, v.imag))
        return _sparse(fn(u, p, v))

    def second_derivative(self, u, p, du, dp=(0.0, 0.0)):
        """(J_u[du] + J_p[dp], (R_p1 derivative, R_p2 derivative)) along a real (du, dp)."""
        fn = getattr(self.problem, "second_derivative", None)
        if fn is not None:
            dJ, dRp = fn(u, np.asarray(p, dtype=float), np.asarray(du, dtype=float),
                         np.asarray(dp, dtype=float))
            return _sparse(dJ).astype(float), tuple(np.asarray(r, dtype=float).ravel() for r in dRp)
        h = COMPLEX_STEP
        uc = np.asarray(u, dtype=float) + 1j * h * np.asarray(du, dtype=float)
        pc = np.asarray(p, dtype=float) + 1j * h * np.asarray(dp, dtype=float)
        dJ = _sparse(self.problem.jacobian(uc, pc))
        dJ = (dJ.imag / h) if np.iscomplexobj(dJ.data) else dJ * 0.0
        dRp = []
        for i in range(2):
            r = np.asarray(self.problem.dparam(uc, pc, i)).ravel()
            dRp.append(r.imag / h if np.iscomplexobj(r) else np.zeros(self.n))
        return dJ.tocsr(), tuple(dRp)

    def third_derivative(self, u, p, x, y):
        """J_uu[x, y] for real x, y: the problem's third_derivative, else a second-order
        complex step of its jacobian (continuation.complexstep; the analytic extension the
        complex-step second derivative needs)."""
        p = np.asarray(p, dtype=float)
        fn = getattr(self.problem, "third_derivative", None)
        if fn is not None:
            return _sparse(fn(u, p, x, y)).astype(float)
        return _sparse(symmetric_second(lambda uc: _sparse(self.problem.jacobian(uc, p)), u, x, y))

    def mass_second_derivative(self, u, p, v, c):
        """d/du (d/du (B(u) v))[c] for real v, c: the problem's, else a complex step of its
        mass_derivative (zero without one: B constant)."""
        p = np.asarray(p, dtype=float)
        fn = getattr(self.problem, "mass_second_derivative", None)
        if fn is not None:
            return _sparse(fn(u, p, v, c)).astype(float)
        md = getattr(self.problem, "mass_derivative", None)
        if md is None:
            return sp.csr_matrix((self.n, self.n))
        return _sparse(complex_step(lambda uc: _sparse(md(uc, p, v)), u, c))

    def second_derivative_complex(self, u, p, v):
        """The same along a complex state direction v, by linearity (two real directions)."""
        dJr, dRr = self.second_derivative(u, p, v.real)
        dJi, dRi = self.second_derivative(u, p, v.imag)
        return dJr + 1j * dJi, tuple(a + 1j * b for a, b in zip(dRr, dRi))

    def factorize(self, A):
        self.lu_count += 1
        return self._factorize(A)

    def at_p2(self, p2):
        """The problem at fixed p2 as a one-parameter problem in p1 (SliceAtP2)."""
        return SliceAtP2(self, p2)

    def weights(self):
        fn = getattr(self.problem, "inner_weights", None)
        w = fn() if callable(fn) else 1.0 / self.n
        if sp.issparse(w):
            return sp.csr_matrix(w)
        w = np.asarray(w, dtype=float)
        return np.full(self.n, float(w)) if w.ndim == 0 else w

    def observables(self, u, p):
        fn = getattr(self.problem, "observables", None)
        return {} if fn is None else {str(k): float(v) for k, v in fn(u, np.asarray(p)).items()}


def extended_weights(base, extra):
    """Arclength weights of (u, extra unknowns): the state's, then one weight per extra."""
    extra = np.asarray(extra, dtype=float)
    if sp.issparse(base):
        return sp.block_diag([base, sp.diags(extra)], format="csr")
    return np.concatenate([base, extra])


class LowRankBorderedFactorization:
    """Solves with A (m x m, m = n + k) from a factorisation of M = [[J, b], [c^T, 0]].

    A's leading n x n block must be J (checked): then A differs from M' = diag(M, I_{k-1})
    only in its last k rows and columns, A = M' + U V^T with U, V of 2k columns, and
    Sherman-Morrison-Woodbury gives A^{-1} y = x0 - Z C^{-1} V^T x0 with x0 = M'^{-1} y,
    Z = M'^{-1} U, C = I + V^T Z. Both A and M are nonsingular along a curve of simple
    folds, so C is too; one step of iterative refinement against A removes the rounding
    the update may amplify. Cost: 2k solves with M once, then 2 solves per solve.
    """

    def __init__(self, A, M_factor, b, c):
        A = sp.csr_matrix(A)
        m = A.shape[0]
        n = b.size
        k = m - n
        self.A, self.M_factor, self.n, self.k = A, M_factor, n, k
        Mp_cols = np.zeros((m, k))              # the last k columns of M'
        Mp_cols[:n, 0] = b
        for j in range(1, k):
            Mp_cols[n + j, j] = 1.0
        D_cols = A[:, n:].toarray() - Mp_cols
        D_rows = A[n:, :n].toarray()             # (k, n): rows of A minus those of M'
        D_rows[0] -= c
        E = np.zeros((m, k))
        E[n:, :] = np.eye(k)
        V_rows = np.zeros((m, k))
        V_rows[:n, :] = D_rows.T
        self.U = np.hstack([D_cols, E])
        self.V = np.hstack([E, V_rows])
        self._forward = None
        self._adjoint = None

    def _Mp_solve(self, y, transpose):
        n = self.n
        x = np.array(y, dtype=float)
        x[:n + 1] = self.M_factor.solve(np.ascontiguousarray(x[:n + 1]), transpose=transpose)
        return x

    def _woodbury(self, transpose):
        U, V = (self.V, self.U) if transpose else (self.U, self.V)
        Z = self._Mp_solve(U, transpose)
        C = np.eye(U.shape[1]) + V.T @ Z
        return Z, np.linalg.inv(C), V

    def _solve_once(self, y, transpose):
        if transpose:
            self._adjoint = self._adjoint or self._woodbury(True)
            Z, Cinv, V = self._adjoint
        else:
            self._forward = self._forward or self._woodbury(False)
            Z, Cinv, V = self._forward
        x0 = self._Mp_solve(y, transpose)
        return x0 - Z @ (Cinv @ (V.T @ x0))

    def solve(self, y, transpose=False):
        y = np.asarray(y, dtype=float)
        A = self.A.T if transpose else self.A
        x = self._solve_once(y, transpose)
        return x + self._solve_once(y - A @ x, transpose)

    @staticmethod
    def applies(A, J, n):
        """True if A is square, larger than J, and its leading n x n block equals J."""
        if A.shape[0] != A.shape[1] or A.shape[0] <= n:
            return False
        difference = sp.csr_matrix(A)[:n, :n] - J
        return difference.nnz == 0 or float(np.max(np.abs(difference.data))) == 0.0


def refined_solve(M, factor, rhs, transpose=False, tol=1e-13, max_iterations=12, max_rate=0.5,
                  rounding_floor=1e-11):
    """x with M x = rhs (M^T x = rhs if transpose) from the factorisation of a NEARBY matrix,
    by iterative refinement x += F^-1 (rhs - M x), or None. Converged: |update| <= tol |x|
    (max-norms), or the updates stopped contracting by max_rate while already below
    rounding_floor |x|: refinement has then reached the rounding level of the matrix
    (about eps cond), which a fresh factorisation does not beat (measured on the medium
    channel's bordered fold matrix, 57 936 unknowns: updates stall at 1e-13 - 3e-13 |x|,
    and a fresh LU's own first correction is 7e-13 |x|). None when the updates do not
    contract above that floor, or in max_iterations. The curves use it to evaluate their
    test functions at new points without a new LU while the matrix has moved little."""
    A = M.T if transpose else M
    x = factor.solve(rhs, transpose=transpose)
    previous = np.max(np.abs(x))
    for _ in range(max_iterations):
        dx = factor.solve(rhs - A @ x, transpose=transpose)
        x = x + dx
        size, scale = np.max(np.abs(dx)), np.max(np.abs(x))
        if not np.isfinite(size):
            return None
        if size <= tol * scale:
            return x
        if size > max_rate * previous:          # stalled: at rounding level, or diverging
            return x if size <= rounding_floor * scale else None
        previous = size
    return x if size <= rounding_floor * scale else None


class BorderedCurveBorders:
    """What a minimally augmented curve system (FoldCurveProblem, HopfCurveProblem) does
    between accepted points: its borders b, c updated, restored from a saved curve, and the
    state prepared for a resumed run.  The system provides point(x, p2) (its bordered
    solve, cached in _cache), _set_borders(v, w) and _reference (the LU refined from)."""

    def restore_borders(self, b, c):
        """Set the borders b, c as they are (e.g. read back from a saved curve's record)."""
        self.b, self.c = np.array(b), np.array(c)
        self._cache.clear()

    def update_borders(self, x, p2):
        """b, c <- the unit adjoint and null vectors at (x, p2); called after each point.
        The next step's first bordered solve then gets a fresh LU (at its predicted point;
        the chord corrector factorises M there anyway): the step starts from the same
        factorisation whether the run went on or was resumed from its file with its
        borders (prepare_resume). Refining from an older LU instead makes a resumed run
        differ by rounding, which the step control (contraction estimates, iteration
        counts) turns into different steps (measured on the coarse channel's fold curve:
        c_lambda off by 2.4e-3 at point 20 of 24)."""
        point = self.point(x, p2)
        self._set_borders(point.v, point.w)
        self._reference = None

    def prepare_resume(self, x, p2):
        """Before a resumed run goes on from the accepted point (x, p2), borders restored:
        the point's bordered solve (which the engine evaluates there first) is done now,
        and no LU is kept as reference, as in the uninterrupted run after update_borders."""
        self._reference = None
        self._cache.clear()
        self.point(x, p2)
        self._reference = None



class SliceAtP2:
    """A TwoParameterProblem at fixed p2, as a one-parameter problem in p = p1: residual,
    jacobian, mass, dparam, mass_derivative (zero for a constant B), second_derivative(u, p,
    du, dp) -> (d/de J, d/de R_p1) and factorize (counted in the two-parameter problem's
    lu_count). What continuation.normalform.first_lyapunov needs at a point of a Hopf curve."""

    def __init__(self, base: TwoParameterProblem, p2):
        self.base, self.p2 = base, float(p2)

    def _p(self, p):
        return np.array([float(p), self.p2])

    def residual(self, u, p):
        return self.base.residual(u, self._p(p))

    def jacobian(self, u, p):
        return self.base.jacobian(u, self._p(p))

    def mass(self, u, p):
        return self.base.mass(u, self._p(p))

    def dparam(self, u, p):
        return self.base.dparam(u, self._p(p), 0)

    def mass_derivative(self, u, p, v):
        K = self.base.mass_derivative(u, self._p(p), v)
        return sp.csr_matrix((self.base.n, self.base.n)) if K is None else K

    def second_derivative(self, u, p, du, dp):
        dJ, dRp = self.base.second_derivative(u, self._p(p), du, (float(dp), 0.0))
        return dJ, dRp[0]

    def third_derivative(self, u, p, x, y):
        return self.base.third_derivative(u, self._p(p), x, y)

    def mass_second_derivative(self, u, p, v, c):
        return self.base.mass_second_derivative(u, self._p(p), v, c)

    def factorize(self, A):
        return self.base.factorize(A)
