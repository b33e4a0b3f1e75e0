"""Sparse direct factorisations behind one small interface.

`factorize(A)` returns an object with `solve(b, transpose=False)` (b: one right-hand side, or
an n x k block of them in one call); everything in bifurc
(Newton, continuation, shift-invert eigen solves, time stepping) goes through it, so the
fastest factorisation available here is used everywhere and benchmarks compare against it.

Backends
- "pardiso": Intel MKL PARDISO through ctypes (the `mkl` wheel that pypardiso depends on).
  Real and complex unsymmetric matrices and transposed solves.  Matrices with the same
  sparsity pattern (every Jacobian, mass matrix and shifted pencil of one model) share one
  symbolic analysis, so after the first one a factorisation is numerical only (measured
  on the medium channel Jacobian: 0.27 s instead of 1.0 s).
- "superlu": scipy's SuperLU with COLAMD. Complex matrices use diag_pivot_thresh=0.1,
  which docs/DESIGN.md measured to take the complex factorisation from 22x to 1.4x the real cost.

PARDISO pivots statically (perturbing tiny pivots to 1e-13 |A|) and recovers accuracy by
iterative refinement; `solve` checks the relative residual of every solve and falls back
to SuperLU if refinement did not reach `rtol`, so a bad pivot can never pass silently.
"""
from __future__ import annotations

import ctypes
import glob
import os
import sys
import time
import warnings
from ctypes.util import find_library

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["factorize", "Factorization", "available_backends", "FACTOR_STATS", "release_unused_analyses"]

# Counters read by benchmarks and by the continuation cost report.
FACTOR_STATS = {"factorizations": 0, "factor_seconds": 0.0, "solves": 0, "refinements": 0,
                "reanalyses": 0, "fallbacks": 0, "loose_solves": 0, "gmres_iterations": 0}


def _count_gmres(_):
    FACTOR_STATS["gmres_iterations"] += 1

# Above this many unknowns SuperLU is no fallback: its COLAMD fill does not fit (measured: a
# complex Hopf matrix of 480 000 unknowns grew past 13 GB and was still factorising).  There a
# PARDISO solve whose backward error stays above rtol after refinement is corrected by GMRES
# preconditioned with the factorisation (Factorization._gmres_refined), and accepted up to
# LOOSE_RTOL (counted in FACTOR_STATS["loose_solves"], warned once), else LinAlgError.
SUPERLU_MAX_N = 250_000
LOOSE_RTOL = 1e-8


def _load_mkl():
    path = os.environ.get("PYPARDISO_MKL_RT") or find_library("mkl_rt")
    candidates = [path] if path else []
    candidates += sorted(glob.glob(f"{sys.prefix}/lib/libmkl_rt.so*"), key=len)
    for c in candidates:
        try:
            return ctypes.CDLL(c)
        except OSError:
            continue
    return None


_MKL = _load_mkl()
if _MKL is not None:
    _pardiso = _MKL.pardiso
    _pardiso.restype = None
    _ip = ctypes.POINTER(ctypes.c_int32)
    _pardiso.argtypes = [ctypes.POINTER(ctypes.c_int64), _ip, _ip, _ip, _ip, _ip,
                         ctypes.c_void_p, _ip, _ip, _ip, _ip, _ip, _ip,
                         ctypes.c_void_p, ctypes.c_void_p, _ip]
    _pardisoinit = _MKL.pardisoinit
    _pardisoinit.restype = None
    _pardisoinit.argtypes = [ctypes.POINTER(ctypes.c_int64), _ip, _ip]
    try:
        _MKL_THREADS = max(1, int(_MKL.mkl_get_max_threads()))
    except AttributeError:
        _MKL_THREADS = 1


def available_backends():
    return (["pardiso"] if _MKL is not None else []) + ["superlu"]


def default_backend():
    """The LU backend factorize uses without one named: BIFURC_LU, else PARDISO where MKL loads."""
    return os.environ.get("BIFURC_LU", "pardiso" if _MKL is not None else "superlu")


class Factorization:
    """A factorised square sparse matrix A; `solve(b)` returns A^{-1} b (or A^{-T} b)."""

    backend = "?"

    def __init__(self, A, rtol=1e-10):
        self.shape = A.shape
        self.dtype = np.result_type(A.dtype, np.float64)
        self.rtol = rtol
        self._A = A.tocsr()
        t0 = time.perf_counter()
        self._factor(self._A)
        FACTOR_STATS["factorizations"] += 1
        FACTOR_STATS["factor_seconds"] += time.perf_counter() - t0

    def solve(self, b, transpose=False):
        b = np.asarray(b)
        if np.iscomplexobj(b) and self.dtype != np.complex128:
            # a real factorisation and a complex right-hand side: one solve, two columns
            two = np.stack([b.real, b.imag], axis=-1)
            x = self.solve(two.reshape(b.shape[0], -1), transpose).reshape(two.shape)
            return x[..., 0] + 1j * x[..., 1]
        FACTOR_STATS["solves"] += 1
        b = np.ascontiguousarray(b, dtype=self.dtype)
        x, eta = self._refined(b, transpose)      # static pivoting may need the refinement
        if not np.all(np.isfinite(x)) or np.any(eta > self.rtol):
            x = self._fallback(b, transpose, eta, x)
        return x

    def _refined(self, b, transpose, steps=3):
        """(x, eta): a solve with up to `steps` iterative refinements, stopping at rtol, and
        its backward error."""
        A = self._A.T if transpose else self._A
        x = self._solve(b, transpose)
        eta = self._backward_error(x, b, transpose)
        for _ in range(steps):
            if not np.all(np.isfinite(x)) or np.all(eta <= self.rtol):
                break
            x = x + self._solve(np.ascontiguousarray(b - A @ x), transpose)
            FACTOR_STATS["refinements"] += 1
            eta = self._backward_error(x, b, transpose)
        return x, eta

    def _gmres_refined(self, b, transpose, x, maxiter=60):
        """(x, eta): the correction of x by GMRES on A with this factorisation as right
        preconditioner, column by column, then its backward error. Where plain refinement
        stalls (static pivoting perturbed a few pivots: A P^-1 = I + a low-rank part of norm
        near or above 1, so x += P^-1 r no longer contracts) GMRES still converges in about
        as many iterations as there are perturbed pivots; the residual of A P^-1 y is the
        true residual of x = P^-1 y, so its test is exact."""
        A = self._A.T if transpose else self._A
        n = A.shape[0]
        op = spla.LinearOperator((n, n), matvec=lambda y: A @ self._solve(np.ascontiguousarray(y), transpose),
                                 dtype=self.dtype)
        x = np.array(x, dtype=self.dtype)
        cols = x.reshape(n, -1)
        bs = b.reshape(n, -1)
        for j in range(cols.shape[1]):
            r = bs[:, j] - A @ cols[:, j]
            # |r|_2 <= atol implies |r|_inf <= rtol (|A| |x| + |b|) in the max norm
            atol = 0.5 * self.rtol * (self._norm_inf(transpose) * np.max(np.abs(cols[:, j])) + np.max(np.abs(bs[:, j])))
            y, _ = spla.gmres(op, r, rtol=0.0, atol=atol, restart=maxiter, maxiter=1,
                              callback=_count_gmres, callback_type="pr_norm")
            cols[:, j] = cols[:, j] + self._solve(np.ascontiguousarray(y), transpose)
        x = cols.reshape(x.shape)
        return x, self._backward_error(x, b, transpose)

    def _backward_error(self, x, b, transpose):
        """Normwise backward error |Ax - b| / (|A| |x| + |b|) in the max norm: small for a
        stable solve even when A is nearly singular (close to a fold) and x is large."""
        A = self._A.T if transpose else self._A
        r = A @ x - b
        return np.max(np.abs(r), axis=0) / (
            self._norm_inf(transpose) * np.max(np.abs(x), axis=0) + np.max(np.abs(b), axis=0) + 1e-300)

    def _norm_inf(self, transpose):
        key = "_norm_T" if transpose else "_norm_N"
        if not hasattr(self, key):
            axis = 0 if transpose else 1
            setattr(self, key, float(abs(self._A).sum(axis=axis).max()))
        return getattr(self, key)

    def _fallback(self, b, transpose, eta, x=None):
        """A solve whose backward error exceeds rtol is redone with SuperLU (counted in
        FACTOR_STATS["fallbacks"], warned once); if that fails too, LinAlgError."""
        FACTOR_STATS["fallbacks"] += 1
        if not _WARNED:
            _WARNED.append(True)
            warnings.warn(f"{self.backend} solve had backward error {np.max(eta):.1e} > {self.rtol:.0e}; "
                          "redone with SuperLU (counted in FACTOR_STATS['fallbacks'])", RuntimeWarning)
        if not hasattr(self, "_lu_fallback"):
            self._lu_fallback = SuperLUFactorization(self._A, rtol=self.rtol)
        x = self._lu_fallback._solve(b, transpose)
        eta2 = self._backward_error(x, b, transpose)
        if not np.all(np.isfinite(x)) or np.any(eta2 > self.rtol):
            raise np.linalg.LinAlgError(f"linear solve failed: backward error {np.max(eta):.1e} "
                                        f"({self.backend}), {np.max(eta2):.1e} (SuperLU); the matrix "
                                        "is singular or too ill-conditioned")
        return x


_WARNED = []
_WARNED_LOOSE = []


class SuperLUFactorization(Factorization):
    backend = "superlu"

    def _factor(self, A):
        opts = dict(permc_spec="COLAMD")
        if np.iscomplexobj(A.data):
            opts["diag_pivot_thresh"] = 0.1
        self._lu = spla.splu(A.tocsc(), **opts)

    def _solve(self, b, transpose):
        return self._lu.solve(b, trans="T" if transpose else "N")

    def _fallback(self, b, transpose, eta, x=None):
        raise np.linalg.LinAlgError(f"SuperLU solve has backward error {np.max(eta):.1e} > "
                                    f"{self.rtol:.0e}: the matrix is singular or too ill-conditioned")


class _PardisoPattern:
    """One PARDISO handle for a fixed sparsity pattern: the symbolic analysis (ordering,
    matching, symbolic factorisation: about 70 % of a full factorisation here) is done once,
    and up to `slots` numerical factorisations of matrices with that pattern live in it at
    the same time (PARDISO's maxfct / mnum)."""

    def __init__(self, A, complex_, slots=4):
        self.n = A.shape[0]
        self.mtype = 13 if complex_ else 11           # unsymmetric complex / real
        self.dtype = np.complex128 if complex_ else np.float64
        self.slots = slots
        self.free = list(range(1, slots + 1))
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        _pardisoinit(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                     ctypes.byref(ctypes.c_int32(self.mtype)), self.iparm.ctypes.data_as(_ip))
        self.iparm[34] = 1                            # zero-based indices
        # conditional numerical reproducibility for this many threads: the threaded
        # factorisation gives the same bits on every run (without it two runs of the
        # coarse c_lambda = 1600 trace differed by 2e-9 from the fifth point on and by
        # 5e-5 in Re past the folds, so a resumed trace was not the uninterrupted one;
        # with it they are bitwise equal, measured no slower)
        self.iparm[33] = _MKL_THREADS
        # no automatic iterative refinement (pardisoinit asks for two steps, i.e. three
        # solves per call): Factorization.solve checks the backward error of every solve
        # and refines itself only when needed
        self.iparm[7] = 0
        self.complex_, self.nnz = complex_, A.nnz
        self.ia = np.ascontiguousarray(A.indptr, dtype=np.int32)
        self.ja = np.ascontiguousarray(A.indices, dtype=np.int32)
        self.data0 = np.ascontiguousarray(A.data, dtype=self.dtype)   # kept alive with the handle
        self.call(11, self.data0, mnum=1)

    def call(self, phase, data, mnum, b=None, x=None, nrhs=1, transpose=False):
        err = ctypes.c_int32(0)
        i32 = lambda v: ctypes.byref(ctypes.c_int32(v))
        perm = np.zeros(1, dtype=np.int32)
        # PARDISO works on CSR; iparm[11] = 2 solves with A^T (transpose, no conjugate).
        self.iparm[11] = 2 if transpose else 0
        _pardiso(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), i32(self.slots), i32(mnum),
                 i32(self.mtype), i32(phase), i32(self.n), data.ctypes.data,
                 self.ia.ctypes.data_as(_ip), self.ja.ctypes.data_as(_ip), perm.ctypes.data_as(_ip),
                 i32(nrhs), self.iparm.ctypes.data_as(_ip), i32(0),
                 None if b is None else b.ctypes.data, None if x is None else x.ctypes.data,
                 ctypes.byref(err))
        self.iparm[11] = 0
        if err.value != 0:
            raise np.linalg.LinAlgError(f"PARDISO phase {phase} failed with error {err.value}")

    def __del__(self):
        try:
            self.call(-1, np.zeros(1, self.dtype), mnum=1)
        except Exception:
            pass


_PATTERNS = {}     # (n, nnz, complex, hash of indptr and indices) -> _PardisoPattern
NEAR_PATTERN_RTOL = 0.01   # nnz within this fraction: the same matrix family (see _pattern_for)


def _key(A, complex_):
    return (A.shape[0], A.nnz, complex_, hash(A.indptr.tobytes()), hash(A.indices.tobytes()))


def _pattern_for(A, complex_):
    """The PARDISO handle for A's sparsity pattern: a known one, or a new one analysed from A.

    A matrix family whose pattern changes by a few entries (exact zeros that come and go:
    the Hopf curve's bordered M did at every point, nnz 435034, 435038, 435028, ... on
    coarse) gets a new handle per matrix. Handles of the same size and
    type with nnz within NEAR_PATTERN_RTOL and no live factorisation are dropped then (their
    symbolic analysis and memory freed at once): before, up to six such dead handles were
    kept, and memory grew from point to point. The handles are not shared across patterns:
    factorising A in another matrix's analysis (its matching and scaling come from that
    matrix's values) makes the result depend on what was factorised before, and a resumed
    curve then drifts from the uninterrupted one (measured: the coarse fold curve's c_lambda
    off by 1.3e-4 after the kill point)."""
    key = _key(A, complex_)
    pat = _PATTERNS.get(key)
    if pat is not None and pat.free:
        return pat
    if pat is None:
        dead = [k for k, p in _PATTERNS.items()
                if p.n == A.shape[0] and p.complex_ == complex_ and len(p.free) == p.slots
                and abs(p.nnz - A.nnz) <= NEAR_PATTERN_RTOL * A.nnz]
        for k in dead:
            _PATTERNS.pop(k)
    pat = _PardisoPattern(A, complex_)
    if key not in _PATTERNS or not _PATTERNS[key].free:
        _PATTERNS[key] = pat
        while len(_PATTERNS) > 6:                 # keep a few patterns only
            _PATTERNS.pop(next(iter(_PATTERNS)))
    return pat


def release_unused_analyses():
    """Drop every kept PARDISO analysis with no live factorisation; returns how many. Each
    holds its symbolic factorisation (most of a factorisation's memory), kept so that the
    next matrix of that pattern skips it. A computation that moves on to other matrices calls
    this: the Hopf relocation on the next rung of the resolved level (492 151 dofs) was killed
    at 22.5 GB with the analyses of its steady Jacobian and eigen shifts still kept."""
    dead = [k for k, p in _PATTERNS.items() if len(p.free) == p.slots]
    for k in dead:
        _PATTERNS.pop(k)
    return len(dead)


def forget_analyses():
    """Forget every kept PARDISO analysis (a live factorisation keeps its own); returns how
    many. Benchmarks call it so that the next factorisation pays the symbolic analysis, as a
    first one does."""
    n = len(_PATTERNS)
    _PATTERNS.clear()
    return n


def kept_analyses():
    """How many PARDISO analyses are kept for reuse."""
    return len(_PATTERNS)


class PardisoFactorization(Factorization):
    backend = "pardiso"

    def _factor(self, A):
        self._release()
        A.sort_indices()
        self._pattern = pat = _pattern_for(A, np.iscomplexobj(A.data))
        self._slot = pat.free.pop(0)
        self._data = np.ascontiguousarray(A.data, dtype=pat.dtype)
        pat.call(22, self._data, self._slot)
        self.perturbed_pivots = int(pat.iparm[13])    # static pivoting's count (iparm(14))

    def _fallback(self, b, transpose, eta, x=None):
        """The shared analysis (its matching and scaling come from the first matrix of the
        pattern) can pivot badly for a very different matrix, e.g. a far shift: first
        redo this one with an analysis of its own, then go to SuperLU, or, above
        SUPERLU_MAX_N, to GMRES and a factorisation of A^T (transposed solves). There the
        best solve of all attempts counts: GMRES from a plain solve once ended at 3.3e-8 where
        refinement had reached 1.6e-10 (the dynamic neutral curve, 314 659 unknowns), and the
        curve failed on a solve that was good enough."""
        best = (x, eta) if x is not None and np.all(np.isfinite(x)) else (None, np.inf)
        history = [f"refined {np.max(eta):.1e}"]

        def keep(x, eta):
            nonlocal best
            if np.all(np.isfinite(x)) and np.max(eta) < np.max(best[1]):
                best = (x, eta)
            return best[0] is not None and np.all(best[1] <= self.rtol)
        if not getattr(self, "_private", False):
            FACTOR_STATS["reanalyses"] += 1
            self._release()
            self._pattern = _PardisoPattern(self._A, np.iscomplexobj(self._data), slots=1)
            self._slot = self._pattern.free.pop(0)
            self._pattern.call(22, self._data, self._slot)
            self.perturbed_pivots = int(self._pattern.iparm[13])
            self._private = True
            x, eta = self._refined(b, transpose)
            history.append(f"reanalysed {np.max(eta):.1e}")
            if keep(x, eta):
                return best[0]
        if self.shape[0] <= SUPERLU_MAX_N:
            return super()._fallback(b, transpose, eta)
        start = best[0] if best[0] is not None else self._solve(b, transpose)
        x, eta = self._gmres_refined(b, transpose, start if np.all(np.isfinite(start)) else np.zeros_like(b))
        history.append(f"GMRES {np.max(eta):.1e}")
        if keep(x, eta):
            return best[0]
        if transpose:
            # PARDISO's transposed solve (iparm 12 = 2) of the Hopf system's J - i omega B at
            # 446 239 unknowns stalled at backward error 1e-7 with refinement and GMRES, where
            # the forward solve reached 1e-16: a factorisation of A^T of its own, once
            if not hasattr(self, "_transposed"):
                FACTOR_STATS["reanalyses"] += 1
                self._transposed = PardisoFactorization(self._A.T.tocsr(), rtol=self.rtol)
                self._transposed._private = True
            xt = self._transposed._solve(b, False)
            xt, eta_t = self._transposed._gmres_refined(b, False, xt if np.all(np.isfinite(xt)) else np.zeros_like(b))
            history.append(f"factorised A^T {np.max(eta_t):.1e} ({self._transposed.perturbed_pivots} perturbed pivots)")
            if keep(xt, eta_t):
                return best[0]
        x, eta = best
        if x is not None and np.all(eta <= LOOSE_RTOL):
            FACTOR_STATS["loose_solves"] += 1
            if not _WARNED_LOOSE:
                _WARNED_LOOSE.append(True)
                warnings.warn(f"pardiso solve kept backward error {np.max(eta):.1e} > {self.rtol:.0e} after GMRES "
                              f"refinement; accepted (<= {LOOSE_RTOL:.0e}): SuperLU cannot factorise "
                              f"{self.shape[0]} unknowns (counted in FACTOR_STATS['loose_solves'])",
                              RuntimeWarning)
            return x
        raise np.linalg.LinAlgError(f"linear solve failed: backward error {np.max(eta):.1e} (PARDISO, "
                                    f"{self.shape[0]} unknowns, too many for the SuperLU fallback; "
                                    f"{'transposed' if transpose else 'forward'} solve, "
                                    f"{self.perturbed_pivots} perturbed pivots, {', '.join(history)}); "
                                    "the matrix is singular or too ill-conditioned")

    def _solve(self, b, transpose):
        nrhs = 1 if b.ndim == 1 else b.shape[1]
        bf = np.asfortranarray(b)
        x = np.zeros_like(bf)
        self._pattern.call(33, self._data, self._slot, bf, x, nrhs, transpose)
        return np.ascontiguousarray(x)

    def _release(self):
        pat = getattr(self, "_pattern", None)
        if pat is not None:
            try:
                pat.call(0, self._data, self._slot)   # free this slot's L and U
            except Exception:
                pass
            pat.free.append(self._slot)
            self._pattern = None

    def __del__(self):
        self._release()


_BACKENDS = {"pardiso": PardisoFactorization, "superlu": SuperLUFactorization}


def factorize(A, backend=None, rtol=1e-10) -> Factorization:
    """Factorise the square sparse matrix A (real or complex).

    backend: "pardiso" (default when MKL is present), "superlu", or None for the default;
    the environment variable BIFURC_LU overrides the default.
    rtol: largest accepted backward error of a solve before the SuperLU fallback.
    """
    backend = backend or default_backend()
    if backend not in _BACKENDS:
        raise ValueError(f"backend must be one of {sorted(_BACKENDS)}, got {backend!r}")
    if backend == "pardiso" and _MKL is None:
        raise RuntimeError("backend 'pardiso' needs MKL (pip install pypardiso)")
    A = sp.csr_matrix(A)
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"matrix must be square, got shape {A.shape}")
    return _BACKENDS[backend](A, rtol=rtol)
