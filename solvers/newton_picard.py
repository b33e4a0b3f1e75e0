"""Newton-Picard for the shooting system of solvers.orbits (after Lust, Roose, Spence and
Champneys, SIAM J. Sci. Comput. 19, 1998, and PDECONT).

The monodromy M = dPhi/dU0 of a dissipative system has a few multipliers near or outside the
unit circle and a strongly contracting rest (the channel: about ten above 0.5 on coarse,
twelve above 0.938 on medium, the others far inside).  With V (n x p) an orthonormal basis of
the dominant invariant subspace (the multipliers with |mu| >= rho, plus `guard` more) the
Newton correction of

    [M - I   Phi_T  Phi_p] [dU]     [U_end - U0]
    [v^T     0      0    ] [dT] = - [phase     ]
    [c_U^T   c_T    c_p  ] [dp]     [constraint]   (the last row and column when p is free)

splits into the part on span V, a dense system of p + 1 (+ 1) unknowns with S = V^T M V, and
the part on the complement, where M contracts at the rate |mu_{p+1}| < rho.  The splitting
is the matrix P: J with M replaced by M V V^T (exact on span V, zero on the complement);
P^{-1} costs no solve.  The complement is iterated on: each iteration is one monodromy
product, a Picard sweep of the complement.  The sweeps are accelerated by GMRES (right
preconditioned by P): this needs the same one product per iteration, converges at least at
Picard's rate rho, and also through the coupling of the phase and constraint rows with the
complement, which plain Picard sweeps can amplify (they did on the channel: rates above 1).
So a Newton step costs one block product (M V, Phi_T, Phi_p: p + 2 columns in one sweep of
block solves) and about log(forcing) / log(rho) single products, against GMRES's iterations
on the unsplit system, which slow down with every multiplier near the unit circle.

V is refined by one step of subspace iteration per Newton iteration (the next basis is
W = M V, computed for S anyway, after a Schur-Rayleigh-Ritz rotation that orders it by
|mu| and cuts it to the kept count) and recycled across Newton iterations and, through
Orbit.subspace, along a family.  The Floquet multipliers come from the same basis: a block
Arnoldi started from it at the converged orbit, whose first block is the Rayleigh-Ritz step
on V itself, deepened only until the wanted ones have converged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

__all__ = ["NewtonPicard", "DominantSubspace", "newton_picard_step", "block_arnoldi",
           "spectral_subspace", "subspace_multipliers"]


@dataclass
class NewtonPicard:
    """Options of the Newton-Picard solve (solve_orbit(method="newton-picard")).
    rho: Picard takes the multipliers with |mu| < rho; guard: basis vectors kept beyond those
    with |mu| >= rho (the subspace iteration converges at |mu_{p+1} / mu_p|); start_dim: the
    first basis (block Arnoldi from a fixed random block); max_dim: the largest basis;
    max_inner: iterations on the complement per Newton step (GMRES restart length; up to 4
    restarts); arnoldi_depth: blocks of the Arnoldi runs (start and multipliers);
    multiplier_tol: accepted relative Ritz residual of a multiplier; multiplier_restarts: thick
    restarts of that Arnoldi before the multipliers are left to ARPACK (solvers.orbits)."""
    rho: float = 0.5
    guard: int = 2
    start_dim: int = 6
    max_dim: int = 60
    max_inner: int = 200
    arnoldi_depth: int = 6
    multiplier_tol: float = 1e-8
    multiplier_restarts: int = 2

    def __post_init__(self):
        if not 0 < self.rho < 1:
            raise ValueError(f"rho (Picard rate) must be in (0, 1), got {self.rho!r}")
        for name in ("guard", "start_dim", "max_dim", "max_inner", "arnoldi_depth", "multiplier_restarts"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < (
                    0 if name in ("guard", "multiplier_restarts") else 1):
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")


class DominantSubspace:
    """An orthonormal basis V (n x p) of (an approximation of) the dominant invariant subspace
    of a monodromy, passed from Newton iteration to Newton iteration and from orbit to orbit."""

    def __init__(self, V, orthonormal=False):
        """orthonormal=True: V is kept as given (a saved basis: a resumed run repeats bitwise)."""
        self.V = np.asarray(V, dtype=float) if orthonormal else _orthonormal(np.asarray(V, dtype=float))

    @property
    def dim(self):
        return self.V.shape[1]


def _orthonormal(X, against=None):
    """Orthonormal basis of the span of X's columns (orthogonal to `against`), dependent
    directions dropped: column-pivoted QR, whose |R_jj| decrease, so the leading columns
    span X to the cut (without pivoting a dropped column can carry later columns' parts)."""
    for _ in range(2):                                     # twice is enough (Kahan)
        if against is not None and against.shape[1]:
            X = X - against @ (against.T @ X)
        if X.shape[1] == 0:
            return X
        Qm, R, _ = sla.qr(X, mode="economic", pivoting=True)
        d = np.abs(np.diag(R))
        X = Qm[:, :int(np.sum(d > 1e-10 * max(1.0, d[0])))]
    return X


def _fixed_block(n, k):
    return np.random.default_rng(20261224).standard_normal((n, k))


def block_arnoldi(traj, V0, depth, converged=None):
    """Ritz pairs of M from the block Krylov space span{V0, M V0, ..., M^(d-1) V0}, d <= depth:
    (mu, Y, residual): multipliers by modulus descending, their Ritz vectors (n x m) and
    relative residuals |M y - mu y| / |mu|.  Stops after the block at which converged(mu,
    residual) holds.  A block that has become dependent on the basis is dropped (the space
    is then invariant: residual 0)."""
    Qs = [_orthonormal(V0)]
    H = np.zeros((0, 0))
    for j in range(depth):
        b = Qs[-1].shape[1]
        Z = traj.tangent(Qs[-1])
        basis = np.column_stack(Qs)
        m = basis.shape[1]
        h = basis.T @ Z
        Z = Z - basis @ h
        h2 = basis.T @ Z                                     # re-orthogonalise (CGS2)
        Z, h = Z - basis @ h2, h + h2
        Qn = _orthonormal(Z, basis) if m < Z.shape[0] else Z[:, :0]
        Hn = np.zeros((m + Qn.shape[1], m))
        Hn[:H.shape[0], :H.shape[1]] = H
        Hn[:m, m - b:] = h
        Hn[m:, m - b:] = Qn.T @ Z
        H = Hn
        mu, Yh = np.linalg.eig(H[:m, :m])
        res = np.linalg.norm(H[m:, m - b:] @ Yh[m - b:], axis=0)
        order = np.argsort(-np.abs(mu))
        mu, Yh, res = mu[order], Yh[:, order], res[order] / np.maximum(np.abs(mu[order]), 1e-300)
        Qs.append(Qn)
        if Qn.shape[1] == 0 or (converged is not None and converged(mu, res)):
            break
    return mu, basis @ Yh, res


def _real_basis(Y, mu):
    """A real orthonormal basis of the span of the Ritz vectors Y (complex pairs as Re, Im)."""
    cols = []
    for y, z in zip(Y.T, mu):
        cols.append(np.real(y))
        if abs(z.imag) > 1e-12 * max(1.0, abs(z)):
            cols.append(np.imag(y))
    return _orthonormal(np.column_stack(cols))


def _keep_count(mu, rho, guard, max_dim):
    """How many leading multipliers (modulus descending) to keep: those >= rho, plus guard,
    never splitting a complex pair."""
    k = min(len(mu), max(1, int(np.sum(np.abs(mu) >= rho)) + guard), max_dim)
    if k < len(mu) and abs(mu[k - 1].imag) > 0 and np.isclose(mu[k], np.conj(mu[k - 1])):
        k += 1
    return k


def start_subspace(traj, options: NewtonPicard):
    """The first basis: block Arnoldi from a fixed random block, its leading Ritz vectors."""
    n = traj.states.shape[1]
    mu, Y, _ = block_arnoldi(traj, _fixed_block(n, options.start_dim), options.arnoldi_depth)
    k = _keep_count(mu, options.rho, options.guard, options.max_dim)
    return DominantSubspace(_real_basis(Y[:, :k], mu[:k]))


def spectral_subspace(eigenvalues, eigenvectors, T, rho, max_dim=60):
    """A first basis from a steady state's eigenpairs (lambda, v), for a cycle born at a Hopf
    point of that state: the monodromy of a small cycle is exp(T J) up to O(amplitude), so
    its dominant subspace is near the span of the eigenvectors with |exp(lambda T)| >= rho
    (Re and Im of each complex one; the leading max_dim by |exp(lambda T)|).  This is
    PDECONT's start at a Hopf point; from a random block the subspace iteration needs many
    products where the multipliers cluster (medium, c_lambda = 100: twelve above 0.938).
    None when no eigenpair qualifies."""
    lam = np.asarray(eigenvalues)
    mu = np.exp(lam * T)
    keep = np.flatnonzero((np.abs(mu) >= rho) & (lam.imag >= 0))        # one of each pair
    if not keep.size:
        return None
    keep = keep[np.argsort(-np.abs(mu[keep]))]
    cols, size = [], 0
    for j in keep:
        v = np.asarray(eigenvectors[:, j])
        pair = abs(lam[j].imag) > 1e-12 * max(1.0, abs(lam[j]))
        if size + 1 + pair > max_dim:
            break
        cols += [np.real(v), np.imag(v)] if pair else [np.real(v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])))]
        size += 1 + pair
    return DominantSubspace(np.column_stack(cols))


def _schur_rotate(V, W, rho, guard, max_dim):
    """Schur-Rayleigh-Ritz step: S = V^T W (W = M V) in real Schur form with the multipliers
    |mu| >= cut first; returns (V Z, W Z, T, mu) cut to the kept count."""
    S = V.T @ W
    mu = np.linalg.eigvals(S)
    mu = mu[np.argsort(-np.abs(mu))]
    k = _keep_count(mu, rho, guard, max_dim)
    cut = np.abs(mu[k - 1]) * (1 - 1e-12) if k < len(mu) else -1.0
    T, Z, sdim = sla.schur(S, output="real", sort=lambda x, y: np.hypot(x, y) >= cut)
    k = sdim if cut >= 0 else S.shape[0]
    return V @ Z[:, :k], W @ Z[:, :k], T[:k, :k], mu[:k]


class _SplitPreconditioner:
    """P^{-1} for the bordered shooting matrix J = [[M - I, Phi], [v^T, 0], [c_U^T, c_Tp]]:
    P is J with M replaced by its action on the subspace, M V V^T = W V^T (exact on span V,
    zero on its complement).  With dU = V xi + q (q orthogonal to V) the V part, the phase
    and the constraint are a dense system in (xi, dT, dp), and q follows from the Q part."""

    def __init__(self, V, W, S, phi, v, constraint):
        self.V, self.W, self.phi, self.v = V, W, phi, v
        p, k = V.shape[1], phi.shape[1]
        self.QW, self.Qphi = W - V @ (V.T @ W), phi - V @ (V.T @ phi)
        rows = [v] + ([constraint[0]] if constraint is not None else [])
        self.rows = np.array(rows)                                   # (k, n)
        A = np.zeros((p + k, p + k))
        A[:p, :p], A[:p, p:] = S - np.eye(p), V.T @ phi
        A[p:, :p] = self.rows @ V + self.rows @ self.QW
        A[p:, p:] = self.rows @ self.Qphi
        if constraint is not None:
            A[p + 1, p:] += [constraint[1], constraint[2]]
        self.lu = sla.lu_factor(A)
        self.p, self.k = p, k

    def solve(self, b):
        n, p = self.V.shape[0], self.p
        bU = b[:n]
        Qb = bU - self.V @ (self.V.T @ bU)
        z = sla.lu_solve(self.lu, np.r_[self.V.T @ bU, b[n:] + self.rows @ Qb])
        xi, zt = z[:p], z[p:]
        q = self.QW @ xi + self.Qphi @ zt - Qb
        return np.r_[self.V @ xi + q, zt]


def newton_picard_step(traj, F, v, subspace, options, forcing, constraint=None, callback=None):
    """The Newton correction x = (dU, dT[, dp]) of the bordered shooting system J x = -F at
    `traj` (F = (U_end - U0, phase[, constraint]) residuals, v the phase direction), the
    subspace for the next iteration and an info dict.  forcing: relative residual of the
    linear solve (the inexact-Newton forcing term).

    One block product gives M V, Phi_T (and Phi_p); then GMRES right-preconditioned by the
    splitting (_SplitPreconditioner), one product per iteration (the module's docstring)."""
    n = traj.states.shape[1]
    free_p = int(constraint is not None)
    V = subspace.V
    p = V.shape[1]
    out = traj.tangent(np.column_stack([V, np.zeros((n, 1 + free_p))]),
                       np.r_[np.zeros(p), 1.0, np.zeros(free_p)],
                       np.r_[np.zeros(p + 1), np.ones(free_p)] if free_p else 0.0)
    V, W, S, mu = _schur_rotate(V, out[:, :p], options.rho, options.guard, options.max_dim)
    phi = out[:, p:]                                                   # Phi_T (, Phi_p)
    P = _SplitPreconditioner(V, W, S, phi, v, constraint)
    m = n + 1 + free_p

    def matvec(y):                                       # J P^{-1} y
        return traj.bordered_product(P.solve(y), v, constraint)
    count = [0]

    def progress(relres):
        count[0] += 1
    op = spla.LinearOperator((m, m), matvec=matvec, dtype=float)
    y, _ = spla.gmres(op, -F, rtol=forcing, atol=0.0, restart=options.max_inner, maxiter=4,
                      callback=progress, callback_type="pr_norm")
    x = P.solve(y)
    info = {"dim": V.shape[1], "inner": count[0], "leading": mu}
    # the next basis: one power step of the subspace iteration (W = M V, already computed)
    return x, DominantSubspace(W), info


def subspace_multipliers(traj, subspace, options, k=6, radius=None, k_max=48):
    """Floquet multipliers from the recycled basis: block Arnoldi started from it (its first
    block is the Rayleigh-Ritz step on the basis itself: nearly free when the basis is the
    converged Newton iteration's), deepened until the leading k (with radius: every one down
    to below radius, up to k_max) have relative Ritz residual <= options.multiplier_tol, with
    thick restarts from the leading Ritz vectors.  Returns (mu, residuals, subspace, converged):
    when not converged the caller must not use mu (solve_orbit then goes to ARPACK).""" 
    n = traj.states.shape[1]

    def wanted(mu):
        want = int(k)
        if radius is not None:
            below = np.nonzero(np.abs(mu) < radius)[0]
            want = min(k_max, max(want, (below[0] + 1) if below.size else len(mu) + 1))
        return min(want, n)

    def converged(mu, res):
        want = wanted(mu)
        return len(mu) >= want and np.all(res[:want] <= options.multiplier_tol)
    V = subspace.V
    ok = False
    if V.shape[1] < min(n, int(k) + options.guard):          # too few directions for k multipliers
        extra = _orthonormal(_fixed_block(n, min(n, int(k) + options.guard) - V.shape[1]), V)
        V = np.column_stack([V, extra])
    for restart in range(options.multiplier_restarts + 1):
        mu, Y, res = block_arnoldi(traj, V, options.arnoldi_depth, converged)
        want = wanted(mu)
        if converged(mu, res):
            ok = True
            break
        # thick restart from the leading Ritz vectors (a few more than wanted)
        j = min(len(mu), want + options.guard + 2)
        V = _real_basis(Y[:, :j], mu[:j])
    want = min(want, len(mu))
    keep = _keep_count(mu, options.rho, options.guard, options.max_dim)
    return mu[:want], res[:want], DominantSubspace(_real_basis(Y[:, :keep], mu[:keep])), ok
