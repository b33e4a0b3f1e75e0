"""Finite eigenvalues of the pencil (A, M) near given targets, by shift-invert.

The stability problem is A phi = mu M phi with A = J = -dF/dU and M = B, which is singular
(pressures, massless beam) and not symmetric (ALE coupling), see docs/MODEL.md. For a target
sigma the shift-invert operator

    T = (A - sigma M)^{-1} M,     T phi = nu phi,     mu = sigma + 1 / nu,

maps the finite eigenvalues nearest sigma to the largest |nu| and every infinite eigenvalue
to nu = 0. Vectors in the range of T have no component in the null space of M, so the start
vector is T applied twice to a random vector (twice because the infinite eigenvalues of a
Stokes-like, index-2 pencil form Jordan blocks of size 2) and every Ritz vector x is
replaced by T x / nu ("purification") before its residual is measured. Pairs with |nu| tiny
or a large residual are dropped, so an infinite eigenvalue is never reported.

Backends, same interface:
- "slepc": SLEPc Krylov-Schur on the generalized problem with the `sinvert` spectral
  transformation; the inner solve is our factorisation (solvers/slepc_backend.py).
- "arpack": scipy's ARPACK (`eigs`, which="LM") on the LinearOperator T. Doing shift-invert
  ourselves keeps it explicit: scipy's own `sigma=` mode for a real problem with a complex
  shift iterates with Re or Im of the complex inverse, not with T.

Every factorisation of A - sigma M goes through solvers.linear.factorize (or the callable
passed as `factorize`): real when sigma and the pencil are real, complex otherwise.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from solvers.linear import factorize as default_factorize

__all__ = ["EigenResult", "ShiftInvert", "eigs_near", "leading_eigenvalues"]


@dataclass
class EigenResult:
    """Finite eigenpairs of (A, M), sorted by real part descending (then Im descending).

    residuals: ||A phi - mu M phi|| / ||phi|| (2-norms); scaled_residuals divides that by
    ||A||_1 + |mu| ||M||_1. trust_radius[k]: distance from targets[k] to the farthest
    eigenvalue accepted there; the disc |mu - targets[k]| < trust_radius[k] holds no finite
    eigenvalue besides those reported (unless fewer than nev converged there; see `band`).
    """
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray            # columns, ||phi||_2 = 1, largest entry real > 0
    residuals: np.ndarray
    scaled_residuals: np.ndarray
    targets: np.ndarray
    trust_radius: np.ndarray
    band: str
    backend: str
    factorizations: int = 0
    solves: int = 0                     # applications of (A - sigma M)^{-1}
    solve_calls: int = 0                # sparse solves (a block of right-hand sides: one)
    seconds: float = 0.0                # all of it; of which:
    factor_seconds: float = 0.0
    solve_seconds: float = 0.0
    converged_per_target: list = field(default_factory=list)

    def __len__(self):
        return len(self.eigenvalues)


class ShiftInvert:
    """T x = (A - sigma M)^{-1} M x with one factorisation of A - sigma M.

    `solve` is the bare inverse (what SLEPc's spectral transformation asks of its PC);
    `apply` is T. Both count right-hand sides in `solves` and time in `solve_seconds`.
    """

    def __init__(self, A, M, sigma, factorize=None):
        self.A, self.M, self.sigma = A, M, complex(sigma)
        # M shares J's sparsity pattern (so that A - sigma M keeps one PARDISO analysis), but
        # most of those entries are zeros: on fine 5.3M stored, 2.2M nonzero, and the product
        # with the zeros dropped takes 0.023 s instead of 0.075 s for two complex columns
        self.M_product = sp.csr_matrix(M, copy=True)
        self.M_product.eliminate_zeros()
        self.n = A.shape[0]
        real = not (np.iscomplexobj(A.data) or np.iscomplexobj(M.data) or self.sigma.imag)
        self.dtype = np.dtype(np.float64 if real else np.complex128)
        shift = self.sigma.real if real else self.sigma
        t0 = time.perf_counter()
        self.factorization = (factorize or default_factorize)((A - shift * M).tocsr())
        self.factor_seconds = time.perf_counter() - t0
        self.solves, self.solve_seconds, self.calls = 0, 0.0, 0

    def solve(self, b):
        t0 = time.perf_counter()
        x = self.factorization.solve(b)
        self.solves += 1 if b.ndim == 1 else b.shape[1]
        self.calls += 1
        self.solve_seconds += time.perf_counter() - t0
        return x

    def apply(self, x):
        return self.solve(self.M_product @ x)

    def start_vector(self, seed=0, guess=None):
        """T^2 x for a random unit x (twice: see the module notes), plus, when `guess` holds
        approximate eigenvectors (columns, e.g. from the previous branch point), the sum
        of those columns, each of unit norm: the Krylov space then starts close to the
        wanted invariant subspace, while the random part keeps every other direction in
        it (an eigenvalue that moved into the disc is still found)."""
        x = np.random.default_rng(seed).standard_normal(self.n)
        x = x / np.linalg.norm(x)
        if guess is not None and np.shape(guess)[-1]:
            g = np.asarray(guess).reshape(self.n, -1)
            if self.dtype.kind == "f":      # a real operator: its real invariant subspace
                g = np.hstack([g.real, g.imag])
            norms = np.linalg.norm(g, axis=0)
            g = g[:, norms > 0] / norms[norms > 0]
            x = x + g.sum(axis=1)
        x = self.apply(self.apply(x.astype(self.dtype)))
        return x / np.linalg.norm(x)


def _arpack_ritz_pairs(op, nev, ncv, tol, maxiter, v0):
    """Ritz pairs (nu, X) of T, the nev of largest |nu| that converged."""
    T = spla.LinearOperator((op.n, op.n), matvec=op.apply, dtype=op.dtype)
    try:
        nu, X = spla.eigs(T, k=nev, which="LM", v0=v0, ncv=ncv, tol=tol, maxiter=maxiter)
    except spla.ArpackNoConvergence as err:
        # Typical when fewer than nev finite eigenvalues exist: the rest are nu = 0, which
        # never converge in a relative test. Keep what did converge.
        nu, X = err.eigenvalues, err.eigenvectors
    return np.asarray(nu, dtype=complex), np.asarray(X, dtype=complex).reshape(op.n, -1)


def _ritz_pairs(backend):
    if backend == "arpack":
        return _arpack_ritz_pairs
    if backend == "slepc":
        from solvers.slepc_backend import slepc_ritz_pairs
        return slepc_ritz_pairs
    raise ValueError(f"backend must be 'slepc' or 'arpack', got {backend!r}")


def one_norm(A):
    return float(abs(A).sum(axis=0).max()) if A.nnz else 0.0


def normalise_columns(X):
    """Unit 2-norm columns with their largest-modulus entry real positive (so the same
    eigenvector from two targets or backends compares equal, and conj() is its partner's)."""
    X = X / np.linalg.norm(X, axis=0)
    peak = X[np.argmax(np.abs(X), axis=0), np.arange(X.shape[1])]
    return X * (np.abs(peak) / peak)


def _purified_pairs(op, nu, X, nu_rtol):
    """mu = sigma + 1/nu and purified eigenvectors T x / nu; drops the nu ~ 0 ones."""
    keep = np.abs(nu) > nu_rtol * np.max(np.abs(nu), initial=0.0)
    nu, X = nu[keep], X[:, keep]
    if len(nu) == 0:
        return nu, X
    Phi = op.apply(X) / nu
    return op.sigma + 1.0 / nu, normalise_columns(Phi)


def pencil_residuals(A, M, mu, Phi, norm_A, norm_M):
    R = A @ Phi - (M @ Phi) * mu
    plain = np.linalg.norm(R, axis=0)          # the columns of Phi have unit norm
    return plain, plain / (norm_A + np.abs(mu) * norm_M + 1e-300)


# Copies of one eigenvalue found from two targets: the copy near the edge of its target's
# trusted disc converges last and least (fine channel, Re 500: 3.191444i from the target 3i
# and 3.191409i, 1.3e-5 away, from 4i, both within the residual test), so copies are told
# apart from distinct eigenvalues by their eigenvectors, not by the eigenvalue distance alone.
DUPLICATE_RTOL = 1e-3       # eigenvalues this close (relative) may be copies ...
DUPLICATE_SIN = 0.1         # ... and are, when the eigenvector is this close to their span


def merge_copies(mu, Phi, res, scaled, duplicate_rtol=DUPLICATE_RTOL):
    """Drop duplicates: an eigenvalue within duplicate_rtol (relative) of eigenvalues already
    kept whose eigenvector lies within DUPLICATE_SIN of the span of their eigenvectors (so a
    genuinely multiple eigenvalue keeps all its independent vectors). Smallest residual wins."""
    kept = []
    for i in np.argsort(scaled, kind="stable"):
        close = [k for k in kept if abs(mu[k] - mu[i]) <= duplicate_rtol * max(1.0, abs(mu[i]))]
        if close:
            Q, _ = np.linalg.qr(Phi[:, close])
            if np.linalg.norm(Phi[:, i] - Q @ (Q.conj().T @ Phi[:, i])) < DUPLICATE_SIN:
                continue
        kept.append(i)
    kept = np.array(kept, dtype=int)
    return mu[kept], Phi[:, kept], res[kept], scaled[kept]


def _guess(start, sigma, nev):
    """The eigenvectors of `start` (eigenvalues, eigenvectors) of the nev eigenvalues
    nearest sigma, or None."""
    if start is None:
        return None
    mu, Phi = (start.eigenvalues, start.eigenvectors) if hasattr(start, "eigenvectors") else start
    mu = np.asarray(mu)
    if not len(mu):
        return None
    near = np.argsort(np.abs(mu - sigma), kind="stable")[:nev]
    return np.asarray(Phi)[:, near]


def finish_pairs(mu, Phi, res, scaled, add_conjugates, merge_rtol):
    """(mu, Phi, residuals, scaled residuals, order) of the pairs found from all targets (res,
    scaled: their pencil residuals): the conjugates added (a real pencil: the conjugate pair
    has the conjugate residual vector, so the same norms), copies merged, the order by real
    part descending."""
    if add_conjugates:
        pair = np.abs(mu.imag) > merge_rtol * np.maximum(1.0, np.abs(mu))
        mu = np.concatenate([mu, mu[pair].conj()])
        Phi = np.hstack([Phi, Phi[:, pair].conj()])
        res, scaled = np.concatenate([res, res[pair]]), np.concatenate([scaled, scaled[pair]])
    mu, Phi, res, scaled = merge_copies(mu, Phi, res, scaled)
    return mu, Phi, res, scaled, np.lexsort((-mu.imag, -mu.real))


def format_complex(z):
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:g}"
    if z.real == 0:
        return f"{z.imag:g}i"
    return f"{z.real:g}{z.imag:+g}i"


def eigs_near(A, M, targets, nev=6, backend="slepc", tol=1e-10, factorize=None,
              ncv=None, maxiter=1000, conjugates=True, residual_tol=None, nu_rtol=1e-10,
              merge_rtol=1e-6, seed=0, start=None, cover=None) -> EigenResult:
    """The finite eigenvalues of A phi = mu M phi nearest each target (union over targets).

    targets: a number or a sequence (real or complex). For each target one factorisation of
    A - sigma M and one Krylov run for the nev eigenvalues of largest |nu|.
    backend: "slepc" (Krylov-Schur, sinvert) or "arpack" (scipy eigs on T).
    tol: relative convergence tolerance of the Krylov method on nu.
    factorize: callable(sparse matrix) -> object with .solve(b); default
        solvers.linear.factorize (PARDISO).
    conjugates: for a real pencil, also report conj(mu), conj(phi) of every non-real pair
        found (exact for a real pencil, no extra solve); then conjugate targets are redundant.
    residual_tol: largest accepted scaled residual, default 100 tol. (If ||T x - nu x|| <=
        tol |nu|, the purified phi = T x / nu has A phi - mu M phi = -M (T x - nu x) / nu^2,
        so its scaled residual is below about tol; infinite eigenvalues that slip through
        the nu test have scaled residuals around 1e-2 on the test pencils.)
    nu_rtol: pairs with |nu| below this times the largest |nu| of the run are taken as
        infinite and dropped.
    merge_rtol: relative size of Im mu under which an eigenvalue counts as real (it gets no
        added conjugate).  Copies of one eigenvalue from different targets are merged by
        merge_copies (eigenvalues within DUPLICATE_RTOL whose eigenvectors agree).
    cover: None, or (omega_max, half_width): after the targets, add targets i w in the
        middle of every part of the strip |Re mu| <= half_width, 0 <= Im mu <= omega_max
        that no trusted disc covers (up to FILL_ROUNDS rounds), so that no eigenvalue near
        the axis can fall between the discs of two targets; what stays uncovered is named
        in `band`.
    start: None, or (eigenvalues, eigenvectors) of a nearby pencil (the previous branch
        point; an EigenResult or Spectrum will do): each target's start vector then also
        contains the previous eigenvectors of the nev eigenvalues nearest it (see
        ShiftInvert.start_vector). Only the start changes: the operator, the tolerance and
        the residual test are the same, so the accuracy is too.
    """
    t0 = time.perf_counter()
    A, M = sp.csr_matrix(A), sp.csr_matrix(M)
    targets = np.atleast_1d(np.asarray(targets, dtype=complex))
    real_pencil = not (np.iscomplexobj(A.data) or np.iscomplexobj(M.data))
    ritz_pairs = _ritz_pairs(backend)
    ncv = min(A.shape[0] - 1, ncv or max(2 * nev + 1, 20))
    norm_A, norm_M = one_norm(A), one_norm(M)
    residual_tol = 100 * tol if residual_tol is None else residual_tol

    mus, vectors, residuals, radius, converged, ops = [], [], [], [], [], []
    queue, done, rounds = list(targets), [], 0
    while queue:
        sigma = queue.pop(0)
        done.append(sigma)
        op = ShiftInvert(A, M, sigma, factorize)
        nu, X = ritz_pairs(op, nev, ncv, tol, maxiter, op.start_vector(seed, _guess(start, sigma, nev)))
        mu, Phi = _purified_pairs(op, nu, X, nu_rtol)
        plain, scaled = pencil_residuals(A, M, mu, Phi, norm_A, norm_M)
        good = scaled <= residual_tol
        mus.append(mu[good])
        vectors.append(Phi[:, good])
        residuals.append((plain[good], scaled[good]))
        radius.append(float(np.max(np.abs(mu[good] - sigma), initial=0.0)))
        converged.append(int(good.sum()))
        ops.append((op.solves, op.factor_seconds, op.solve_seconds, op.calls))
        del op                                  # release the factorisation before the next
        if not queue and cover is not None and rounds < FILL_ROUNDS:
            rounds += 1
            queue = [w for w in (1j * 0.5 * (a + b) for a, b in strip_gaps(np.array(done), radius, *cover))
                     if min(abs(w - t) for t in done) > 1e-9 * max(1.0, abs(w))]
    added = np.array(done[len(targets):], dtype=complex)
    targets = np.array(done, dtype=complex)

    mu, Phi, res, scaled, order = finish_pairs(np.concatenate(mus), np.hstack(vectors),
                                               np.concatenate([r for r, _ in residuals]),
                                               np.concatenate([r for _, r in residuals]),
                                               conjugates and real_pencil, merge_rtol)

    band = "targets " + ", ".join(format_complex(s) for s in targets) + \
        "; trusted discs |mu - target| <= " + ", ".join(
            f"{r:.3g}" + ("" if c >= nev else f" (only {c} of {nev} converged)")
            for r, c in zip(radius, converged))
    if len(added):
        band += "; targets " + ", ".join(format_complex(s) for s in added) + " added to cover the axis"
    if cover is not None:
        gaps = strip_gaps(targets, radius, *cover)
        band += (f"; the strip |Re mu| <= {cover[1]:g}, 0 <= Im mu <= {cover[0]:g} is covered" if not gaps
                 else "; NOT covered: Im mu in " + ", ".join(f"({a:.3g}, {b:.3g})" for a, b in gaps))
    if conjugates and real_pencil:
        band += "; conjugates of complex eigenvalues added"
    return EigenResult(eigenvalues=mu[order], eigenvectors=Phi[:, order], residuals=res[order],
                       scaled_residuals=scaled[order], targets=targets,
                       trust_radius=np.array(radius), band=band, backend=backend,
                       factorizations=len(targets), solves=sum(o[0] for o in ops),
                       solve_calls=sum(o[3] for o in ops),
                       seconds=time.perf_counter() - t0, factor_seconds=sum(o[1] for o in ops),
                       solve_seconds=sum(o[2] for o in ops), converged_per_target=converged)


FILL_ROUNDS = 3      # rounds of targets added by eigs_near(cover=...)


def strip_gaps(targets, radius, omega_max, half_width):
    """Parts (a, b) of 0 <= w <= omega_max where the strip |Re mu| <= half_width at
    Im mu = w lies outside every trusted disc: a disc of radius r at the target t covers
    the strip for |w - Im t| < sqrt(r^2 - (|Re t| + h)^2), h = min(half_width, r / 2) (a
    disc held small by a dense cluster of eigenvalues near the axis covers the strip to
    half its radius: it has found that cluster, and a wider strip there would need ever
    more targets)."""
    spans = []
    for t, r in zip(np.atleast_1d(targets), radius):
        c2 = r * r - (abs(t.real) + min(half_width, 0.5 * r)) ** 2
        if c2 > 0:
            c = np.sqrt(c2)
            spans += [(t.imag - c, t.imag + c), (-t.imag - c, -t.imag + c)]   # and conjugate
    gaps, reach = [], 0.0
    for a, b in sorted(spans):
        if a > reach:
            gaps.append((reach, min(a, omega_max)))
        reach = max(reach, b)
        if reach >= omega_max:
            break
    if reach < omega_max:
        gaps.append((reach, omega_max))
    return [(a, b) for a, b in gaps if b > a]


def _axis_gaps(targets, radius, omega_max):
    """Parts of the segment 0 <= Im mu <= omega_max of the imaginary axis outside every
    trusted disc (a disc of radius r at i w covers Im in (w - r, w + r) on the axis)."""
    gaps, reach = [], 0.0
    for w, r in sorted(zip(targets.imag, radius)):
        if w - r > reach:
            gaps.append((reach, w - r))
        reach = max(reach, w + r)
    if reach < omega_max:
        gaps.append((reach, omega_max))
    return gaps


def leading_eigenvalues(A, M, n=6, band=(2.0, 5), nev=6, backend="slepc", **options):
    """The n eigenvalues with the largest real part found in a band along the imaginary axis.

    band = (omega_max, n_targets): targets i w for n_targets values of w evenly spaced in
    [0, omega_max]; each gets nev eigenvalues. For a real pencil the conjugates are added,
    so the band is effectively |Im mu| <= omega_max. A conjugate pair is not split, so up to
    n + 1 eigenvalues may be returned. The band description says which parts of the axis
    segment no trusted disc covers: an eigenvalue there, near the axis, could be missed.
    """
    omega_max, n_targets = band
    targets = 1j * np.linspace(0.0, omega_max, int(n_targets))
    result = eigs_near(A, M, targets, nev=nev, backend=backend, **options)
    count = min(n, len(result))
    mu = result.eigenvalues
    merge_rtol = options.get("merge_rtol", 1e-6)
    if 0 < count < len(mu) and mu[count - 1].imag != 0 and \
            abs(mu[count] - mu[count - 1].conj()) <= merge_rtol * max(1.0, abs(mu[count])):
        count += 1                              # keep both members of a conjugate pair
    gaps = _axis_gaps(targets, result.trust_radius, omega_max)
    result.band = (f"imaginary axis 0 <= Im mu <= {omega_max:g} with {len(targets)} targets; "
                   + result.band + "; axis " + ("fully covered" if not gaps else "gaps " +
                   ", ".join(f"({a:.3g}i, {b:.3g}i)" for a, b in gaps)))
    for name in ("eigenvalues", "residuals", "scaled_residuals"):
        setattr(result, name, getattr(result, name)[:count])
    result.eigenvectors = result.eigenvectors[:, :count]
    return result
