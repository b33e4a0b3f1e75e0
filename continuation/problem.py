"""The problem interface of the continuation engine, and the defaults behind it.

A problem is any object with a state u (1-D float array of length n) and one scalar
parameter p that provides

    residual(u, p)  -> ndarray (n,)             R(u, p)
    jacobian(u, p)  -> scipy.sparse (n, n)      dR/du, exact
    dparam(u, p)    -> ndarray (n,)             dR/dp, exact

and optionally

    second_derivative(u, p, du, dp) -> (dJ, dRp)
        the exact directional derivatives dJ = d/de J(u + e du, p + e dp) (sparse n x n)
        and dRp = d/de R_p(u + e du, p + e dp) (n,) at e = 0. Only fold refinement
        (Newton on the minimally augmented system) needs it; without it folds are located
        by the sign change of the tangent instead.
    factorize(A) -> object with .solve(b, transpose=False)
        a sparse direct factorisation of a square matrix; default SuperLU with COLAMD.
        `solvers.linear.factorize` has this signature.
    inner_weights() -> float, (n,) array or (n, n) sparse symmetric positive matrix W
        the state inner product <a, b> = a^T W b used in the arclength norm; default
        W = I / n, an RMS weighting, so that a state of 200 000 entries and the single
        parameter weigh alike in ||(du, dp)||^2 = theta <du, du> + (1 - theta) dp^2.
        (Weights rather than a callable inner(a, b): the bordered matrix needs the row
        vector W t of the functional du -> <t, du>, which a black-box inner product cannot
        give without n evaluations.)
    observables(u, p) -> dict[str, float]
        a few scalars stored at every branch point (e.g. y_min, y_max).

The engine never uses finite differences: everything it differentiates comes from
jacobian, dparam and second_derivative.

A problem may instead bring its own corrector and tangent (a matrix-free problem such as a
periodic orbit by shooting, as BifurcationKit's periodic-orbit problems bring their own
linear solvers): with both of

    correct(u, p, constraint, origin) -> continuation.corrector.Correction
        the point of the branch from the guess (u, p) that satisfies the extra equation
        `constraint` (continuation.corrector.Constraint: the step's arclength condition, or
        p fixed at the start); origin: the accepted continuation.steps.Point the step starts
        from (None at the run's start). Correction.converged, .iterations (the step control
        counts them), .reason; .solution: the problem's own object at the point (e.g. the
        orbit and its multipliers; events read it, Event.value), .observables.
    tangent(correction, orientation) -> Tangent
        the unit tangent at a corrected point in the arclength norm below, oriented so that
        orientation.row_u . t.u + orientation.row_p t.p > 0.
    Either may raise SolverFailure: no point there (the step is shortened).

the engine uses them in place of its sparse bordered Newton (residual, jacobian and dparam
are then not needed); inner_weights still defines the arclength norm. Optional with them:

    solution_record(solution) -> dict of arrays and plain values
    restore_solution(record, u, p) -> solution
        what a resumed run needs of the solution at the last point (saved in Branch.resume
        at every save); without them a resumed point has solution None.
    accepted(solution)
        called with the solution of every accepted point (the start's first), in order.
"""
from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["ContinuationProblem", "FunctionProblem", "SuperLUFactorization", "Tangent",
           "EngineProblem", "SolverFailure"]


class SolverFailure(RuntimeError):
    """Raised by a problem's own corrector or tangent: no branch point there."""


@runtime_checkable
class ContinuationProblem(Protocol):
    """The three required methods; see the module docstring for the optional ones."""

    def residual(self, u: np.ndarray, p: float) -> np.ndarray: ...

    def jacobian(self, u: np.ndarray, p: float) -> sp.spmatrix: ...

    def dparam(self, u: np.ndarray, p: float) -> np.ndarray: ...


class Tangent(NamedTuple):
    """Unit tangent (in the weighted arclength norm) of the branch: state and parameter parts."""
    u: np.ndarray
    p: float


class SuperLUFactorization:
    """Default factorisation: scipy's SuperLU with the COLAMD column ordering."""

    def __init__(self, A):
        self._lu = spla.splu(sp.csc_matrix(A), permc_spec="COLAMD")

    def solve(self, b, transpose=False):
        return self._lu.solve(np.asarray(b, dtype=float), trans="T" if transpose else "N")


class FunctionProblem:
    """A problem made of plain callables, for tests and small models.

    The Jacobians may be returned dense (or as a float for a scalar problem); they are
    converted to sparse matrices. Optional callables left as None are simply absent, so the
    engine sees exactly the interface that was given.
    """

    def __init__(self, residual, jacobian, dparam, second_derivative=None,
                 observables=None, inner_weights=None, factorize=None):
        for name, fn in (("residual", residual), ("jacobian", jacobian), ("dparam", dparam)):
            if not callable(fn):
                raise TypeError(f"FunctionProblem needs a callable {name}(u, p), got {fn!r}")
        self._residual, self._jacobian, self._dparam = residual, jacobian, dparam
        if second_derivative is not None:
            self.second_derivative = lambda u, p, du, dp: _sparse_pair(
                second_derivative(u, p, du, dp))
        if observables is not None:
            self.observables = observables
        if inner_weights is not None:
            self.inner_weights = lambda: inner_weights
        if factorize is not None:
            self.factorize = factorize

    def residual(self, u, p):
        return np.atleast_1d(np.asarray(self._residual(u, p), dtype=float))

    def jacobian(self, u, p):
        return _as_sparse(self._jacobian(u, p))

    def dparam(self, u, p):
        return np.atleast_1d(np.asarray(self._dparam(u, p), dtype=float))


class _CountedSolves:
    """A factorisation whose solves are counted in the engine problem."""

    def __init__(self, factorization, counter):
        self._factorization, self._counter = factorization, counter

    def solve(self, b, transpose=False):
        self._counter.solves += 1
        return self._factorization.solve(b, transpose=transpose)


def _as_sparse(A):
    return sp.csr_matrix(A) if sp.issparse(A) else sp.csr_matrix(np.atleast_2d(np.asarray(A, float)))


def _sparse_pair(pair):
    dJ, dRp = pair
    return _as_sparse(dJ), np.atleast_1d(np.asarray(dRp, dtype=float))


class EngineProblem:
    """The user's problem seen by the engine: defaults filled in, factorisations counted.

    Every factorisation the engine performs goes through `factorize`, so `factorizations`
    is the cost measure reported in the branch statistics; `solves` counts the solves
    with those factorisations (a transposed solve included).
    """

    def __init__(self, problem, n: int):
        # the problem's own corrector and tangent replace the sparse bordered Newton
        self.own_solver = all(callable(getattr(problem, name, None)) for name in ("correct", "tangent"))
        for name in () if self.own_solver else ("residual", "jacobian", "dparam"):
            if not callable(getattr(problem, name, None)):
                raise TypeError(f"the problem has no method {name}(u, p); see continuation.problem")
        self.problem = problem
        self.n = int(n)
        self.factorizations = 0
        self.solves = 0
        self.has_second_derivative = callable(getattr(problem, "second_derivative", None))
        self._factorize = getattr(problem, "factorize", None) or SuperLUFactorization
        weights = problem.inner_weights() if callable(getattr(problem, "inner_weights", None)) \
            else 1.0 / self.n
        if sp.issparse(weights):
            if weights.shape != (self.n, self.n):
                raise ValueError(f"inner_weights matrix must be {self.n} x {self.n}, got {weights.shape}")
            self._weight_matrix = sp.csr_matrix(weights)
        else:
            weights = np.asarray(weights, dtype=float)
            if weights.ndim not in (0, 1) or (weights.ndim == 1 and weights.shape != (self.n,)):
                raise ValueError(f"inner_weights must be a float or a ({self.n},) array")
            if np.any(weights <= 0):
                raise ValueError("inner_weights must be > 0")
            self._weight_matrix = None
            self._weights = weights

    def residual(self, u, p):
        r = np.asarray(self.problem.residual(u, p), dtype=float).ravel()
        if r.shape != (self.n,):
            raise ValueError(f"residual has shape {r.shape}, expected ({self.n},)")
        return r

    def jacobian(self, u, p):
        return _as_sparse(self.problem.jacobian(u, p))

    def dparam(self, u, p):
        return np.asarray(self.problem.dparam(u, p), dtype=float).ravel()

    def second_derivative(self, u, p, du, dp):
        return _sparse_pair(self.problem.second_derivative(u, p, du, float(dp)))

    def factorize(self, A):
        self.factorizations += 1
        return _CountedSolves(self._factorize(A), self)

    def weighted(self, a):
        """W a: the row vector of the functional b -> <a, b>."""
        if self._weight_matrix is not None:
            return self._weight_matrix @ a
        return self._weights * a

    def inner(self, a, b):
        return float(np.dot(self.weighted(a), b))

    def observables(self, u, p):
        fn = getattr(self.problem, "observables", None)
        return {} if fn is None else {str(k): float(v) for k, v in fn(u, p).items()}
