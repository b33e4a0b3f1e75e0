"""SLEPc backend of solvers.eigen: Krylov-Schur on (A, M) with spectral transformation
`sinvert`, whose inner solve is our factorisation of A - sigma M.

PETSc's own LU does not pivot and refuses saddle-point matrices (docs/DESIGN.md), so the KSP is
`preonly` with a PC of type `python` that calls `ShiftInvert.solve`. The ST matrix mode is
`shell`: SLEPc then never assembles A - sigma M itself (we already factorised it).
Complex targets need PETSc built with complex scalars; we require that build always, so
one code path serves real and complex targets.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

try:
    from petsc4py import PETSc
    from slepc4py import SLEPc
except ImportError as err:                     # raised again, with advice, when used
    PETSc = SLEPc = None
    _IMPORT_ERROR = err


def _require_complex_petsc():
    if PETSc is None:
        raise ImportError(f"the 'slepc' backend needs petsc4py and slepc4py ({_IMPORT_ERROR}); "
                          "see scripts/setup.sh, or use backend='arpack'")
    if np.dtype(PETSc.ScalarType).kind != "c":
        raise RuntimeError(
            f"PETSc was built with real scalars ({np.dtype(PETSc.ScalarType)}); the 'slepc' "
            "backend needs --with-scalar-type=complex (a cached real wheel may have been "
            "reinstalled: rebuild with pip --no-cache-dir, see docs/DESIGN.md)")


def petsc_matrix(A):
    """A sequential PETSc AIJ matrix (complex scalars) with the entries of sparse A."""
    A = sp.csr_matrix(A, dtype=PETSc.ScalarType)
    A.sort_indices()
    csr = (A.indptr.astype(PETSc.IntType), A.indices.astype(PETSc.IntType), A.data)
    return PETSc.Mat().createAIJ(size=A.shape, csr=csr, comm=PETSc.COMM_SELF)


class _FactorisationPC:
    """PC `apply` for the python PC: y = (A - sigma M)^{-1} x with our factorisation."""

    def __init__(self, shift_invert):
        self.shift_invert = shift_invert
        self.error = None

    def apply(self, pc, x, y):
        # SLEPc has x locked (read-only) during the solve: read it with readonly=True.
        try:
            y.setArray(self.shift_invert.solve(x.getArray(readonly=True)))
        except Exception as err:       # kept: PETSc turns it into a SystemError
            self.error = err
            raise


def slepc_ritz_pairs(op, nev, ncv, tol, maxiter, v0):
    """Ritz pairs (nu, X) of T = (A - sigma M)^{-1} M for the nev eigenvalues nearest
    op.sigma, with nu = 1 / (mu - sigma); same contract as the ARPACK backend."""
    _require_complex_petsc()
    A, M = petsc_matrix(op.A), petsc_matrix(op.M_product)   # M without its stored zeros
    eps = SLEPc.EPS().create(comm=PETSc.COMM_SELF)
    eps.setOperators(A, M)
    eps.setProblemType(SLEPc.EPS.ProblemType.GNHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    eps.setDimensions(nev=nev, ncv=ncv)
    eps.setTolerances(tol=tol, max_it=maxiter)
    eps.setTarget(op.sigma)
    eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
    eps.setPurify(False)                       # solvers.eigen purifies, for both backends
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    st.setShift(op.sigma)
    st.setMatMode(SLEPc.ST.MatMode.SHELL)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.PYTHON)
    context = _FactorisationPC(op)
    pc.setPythonContext(context)
    start = A.createVecRight()
    start.setArray(v0)
    eps.setInitialSpace([start])
    try:
        eps.solve()
    except Exception:
        # a failed solve of ours (e.g. LinAlgError) reaches the caller as itself, not as
        # "SystemError: EPS.solve returned a result with an exception set"
        if context.error is not None:
            raise context.error from None
        raise

    count = min(eps.getConverged(), nev)
    mu = np.empty(count, dtype=complex)
    X = np.empty((op.n, count), dtype=complex)
    x = A.createVecRight()
    for i in range(count):
        mu[i] = eps.getEigenpair(i, x)
        X[:, i] = x.getArray(readonly=True)
    for obj in (x, start, eps, A, M):
        obj.destroy()
    return 1.0 / (mu - op.sigma), X
