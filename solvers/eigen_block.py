"""Band solves by block shift-invert Arnoldi with a strip-aware acceptance test.

The stability question along a branch is the unstable count and the eigenvalues that can
cross the imaginary axis soon: those in the strip |Re mu| <= strip along the axis segment
0 <= Im mu <= omega_max.  They are converged to `tol` (1e-10, as in solvers.eigen).  Every
other eigenvalue inside a shift's disc is accepted at the looser `loose_tol` once its
error estimate is far below its distance from the axis, so the sign of its real part is
certain; that is where the cost of the strict solve went (benchmarks/eigen_block_trial.py:
the ill-conditioned eigenvalues near Re mu = -0.45 held every disc at 170-300 vectors).

For a shift sigma, T = (A - sigma M)^{-1} M and mu = sigma + 1/nu.  A block of `block`
vectors is expanded per step (one sparse solve with `block` right-hand sides through the
public Factorization.solve of solvers.linear, which takes an n x b array), orthogonalised by
classical Gram-Schmidt with a second pass where the first cancelled a column (the
Daniel-Gragg-Kaufman-Stewart test), and the new block by Cholesky QR twice.  The default is
block = 1, plain shift-invert Arnoldi: on fine (c_lambda 1600, Re 210, one run, CPU seconds
per CPU second of a real LU) block 1 cost 6.7 LU, block 2 8.6, and the earlier default 8
(with Householder QR and purification by a solve) 12.1.  Blocks need more vectors for the
same discs (75 solves at block 1, 112 at 2, 278 at 8), and a solve of 2 or 8 right-hand
sides costs more than the Krylov steps it saves.
The Ritz pairs (nu, y) of the block Hessenberg matrix H_k have the Arnoldi residual
||T x - nu x|| = ||R_k y_{last block}|| for x = V_k y.  In the order of decreasing |nu|
(nearest sigma first) each must pass its test; the trusted disc |mu - sigma| <= r ends
before the first that does not, and the shift is done when r covers its part of the strip.
The first-order error of mu is res / |nu|^2 (normal case); the loose test asks it to be
below `sign_margin` |Re mu|, and below loose_tol |mu - sigma|.
A Ritz value farther from sigma than the disc to be covered, by more than its error
estimate / sign_margin, also ends the walk: the disc is then trusted out to that distance
without converging the eigenvalue beyond it (before, the radius was that of the farthest
converged eigenvalue, so the first eigenvalue outside the disc had to converge too, and
near the channel's ill-conditioned cluster at Re mu -0.45 that held every disc at 150-300
vectors).
Accepted vectors are purified, phi = T x / nu, without a solve: the Arnoldi relation
T V_k = V_{k+b} H_{k+b,k} gives T x exactly; their pencil residuals are then checked, as in
solvers.eigen.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .eigen import (EigenResult, ShiftInvert, finish_pairs, format_complex, normalise_columns, one_norm,
                    pencil_residuals, strip_gaps)

__all__ = ["block_band", "block_disc", "band_shifts"]


def band_shifts(omega_max, n_shifts=None, offset=0.0):
    """Shifts offset + i w splitting [0, omega_max] into equal parts, one per 1.5 of omega by
    default, and the part (lo, hi) each covers."""
    n = n_shifts or max(1, int(round(omega_max / 1.5)))
    edges = np.linspace(0.0, omega_max, n + 1)
    return [(offset + 1j * 0.5 * (a + b), a, b) for a, b in zip(edges[:-1], edges[1:])]


def _orthonormal(W):
    """(Q, R) with W = Q R, Q orthonormal: Cholesky QR twice (two small Gram matrices and a
    b x b inverse, where Householder QR of the tall block cost 0.2 s per block on fine);
    Householder QR where the block is too near rank-deficient for Cholesky."""
    try:
        R1 = np.linalg.cholesky(W.conj().T @ W).conj().T
        Q = W @ np.linalg.inv(R1)
        R2 = np.linalg.cholesky(Q.conj().T @ Q).conj().T
        Q = Q @ np.linalg.inv(R2)
        if np.max(np.abs(Q.conj().T @ Q - np.eye(W.shape[1]))) <= 1e-12:
            return Q, R2 @ R1
    except np.linalg.LinAlgError:
        pass
    return np.linalg.qr(W)


def block_disc(op, r_needed, strip, tol=1e-10, loose_tol=1e-6, sign_margin=0.1, block=1,
               max_dim=480, seed=0, min_count=0, real_within=0.0):
    """(mu, Phi, strict, radius, stats): eigenpairs of the pencil behind `op` (a ShiftInvert)
    nearest op.sigma until the trusted radius reaches r_needed (or max_dim vectors);
    strict[j]: mu[j] lies in the strip and was converged to tol.
    The disc also holds at least the `min_count` eigenvalues nearest sigma (the contract "nev
    eigenvalues nearest each shift" of solvers.eigen), and, if there is one within
    `real_within` of sigma, a real one: then the real eigenvalue nearest 0 is in it when sigma
    lies on the imaginary axis (every real eigenvalue nearer 0 is nearer sigma, and the walk
    accepts in the order of distance), which the eigen_fold tracker of bifurc.stability needs
    even where that eigenvalue is off the strip."""
    sigma, n = op.sigma, op.n
    stats = {"orth_seconds": 0.0, "ritz_seconds": 0.0}
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, block))
    if op.dtype.kind == "c":
        X = X + 1j * rng.standard_normal((n, block))
    X = op.apply(op.apply(X.astype(op.dtype)))         # no component of the infinite eigenvalues
    # a real shift of a real pencil runs in real arithmetic (a real LU and real solves, about
    # a quarter of the complex cost); its Ritz values come in conjugate pairs
    V = np.empty((n, max_dim + block), op.dtype, order="F")
    V[:, :block], _ = _orthonormal(X)
    H = np.zeros((max_dim + block, max_dim), op.dtype)
    k, radius, nu, Y, accepted = 0, 0.0, np.zeros(0, complex), None, np.zeros(0, bool)
    while k + block <= max_dim:
        W = op.apply(V[:, k:k + block])
        t = time.perf_counter()
        Vk = V[:, :k + block]
        before = np.linalg.norm(W, axis=0)
        C = (W.conj().T @ Vk).conj().T                 # = Vk^H W without a conjugate copy of Vk
        W -= Vk @ C
        # a second pass where the first cancelled more than 1 - 1/sqrt(2) of a column (the
        # Daniel-Gragg-Kaufman-Stewart test): then W is orthogonal to round-off
        if np.any(np.linalg.norm(W, axis=0) < 0.7071 * before):
            C2 = (W.conj().T @ Vk).conj().T
            W -= Vk @ C2
            C += C2
        # an invariant subspace (a small pencil with fewer finite eigenvalues than asked
        # for): the Ritz values are exact and the walk cannot grow the disc any further
        exhausted = np.linalg.norm(W) <= 1e-12 * max(np.max(before), 1e-300)
        Q, R = _orthonormal(W)
        H[:k + block, k:k + block] = C
        H[k + block:k + 2 * block, k:k + block] = R
        V[:, k + block:k + 2 * block] = Q
        stats["orth_seconds"] += time.perf_counter() - t
        k += block
        t = time.perf_counter()
        nu, Y = np.linalg.eig(H[:k, :k])
        order = np.argsort(-np.abs(nu))
        nu, Y = nu[order], Y[:, order]
        res = np.linalg.norm(R @ Y[k - block:k, :], axis=0)         # ||T x - nu x||, |x| = 1
        mu = sigma + 1.0 / nu
        in_strip = np.abs(mu.real) <= strip
        err = res / np.abs(nu) ** 2                                   # first-order error of mu
        ok = np.where(in_strip, res <= tol * np.abs(nu),
                      (err <= sign_margin * np.abs(mu.real)) & (res <= loose_tol * np.abs(nu)))
        # a Ritz value whose error estimate keeps it outside the disc that must be covered
        # ends the walk: every eigenvalue nearer sigma is then accepted
        dist = 1.0 / np.abs(nu)
        index = np.arange(len(nu))
        real = np.abs(mu.imag) <= 1e-9 * (1.0 + np.abs(mu))
        first_real = int(np.flatnonzero(real)[0]) if real.any() else len(nu)
        # Ritz values that may not end the walk: the min_count nearest, and every one up to
        # the first real one while that search is still inside real_within
        held = (index < min_count) | ((index <= first_real) & (dist <= real_within))
        past = (dist - r_needed >= np.maximum(err / sign_margin, 0.0)) & ~held
        bad = np.flatnonzero(~(ok | past))
        conv = int(bad[0]) if len(bad) else len(nu)
        outside = np.flatnonzero(past[:conv])
        accepted = ok & (index < conv) & ~past
        if len(outside):
            k0 = int(outside[0])
            radius = float(dist[k0] - err[k0])
        else:
            radius = float(dist[conv - 1]) if conv else 0.0
        stats["ritz_seconds"] += time.perf_counter() - t
        count_ok = int(accepted.sum()) >= min_count
        real_ok = bool((accepted & real).any()) or radius >= real_within or \
            (len(outside) > 0 and dist[int(outside[0])] > real_within)
        if radius >= r_needed and count_ok and real_ok:
            break
        if exhausted:
            # every finite eigenvalue is a Ritz value now: the disc it had to cover is
            # provably covered when all of them passed
            radius = max(radius, r_needed) if conv == len(nu) else radius
            break
    keep = np.flatnonzero(accepted)
    conv = len(keep)
    # purified vectors T x / nu for the Ritz vectors x = V_k y, without a solve: the Arnoldi
    # relation T V_k = V_{k+b} H_{k+b,k} gives T x = V_{k+b} (H_{k+b,k} y)
    Phi = V[:, :k + block] @ (H[:k + block, :k] @ (Y[:, keep] / nu[keep]))
    mu = sigma + 1.0 / nu[keep]
    strict = np.abs(mu.real) <= strip
    stats.update(vectors=k, converged=conv, radius=radius)
    return mu, normalise_columns(Phi) if conv else Phi, strict, radius, stats


def block_band(A, M, omega_max, strip=0.05, n_shifts=None, tol=1e-10, loose_tol=1e-6,
               sign_margin=0.1, block=1, max_dim=480, factorize=None, conjugates=True,
               merge_rtol=1e-6, seed=0, offset=0.0, min_count=0, real_reach=0.0) -> EigenResult:
    """The eigenvalues of A phi = mu M phi in the discs of shifts i w along 0 <= Im mu <=
    omega_max (band_shifts), each disc grown until it covers its part of the strip |Re mu|
    <= strip and holds the min_count eigenvalues nearest its shift; the first shift's disc
    also holds the real eigenvalue nearest 0 if one lies within real_reach of 0 (block_disc).
    Up to three rounds of added shifts fill any part of the strip left uncovered.
    Same result type as solvers.eigen.eigs_near; `band` says what is covered and which
    eigenvalues were accepted at the loose tolerance."""
    t0 = time.perf_counter()
    A, M = sp.csr_matrix(A), sp.csr_matrix(M)
    real_pencil = not (np.iscomplexobj(A.data) or np.iscomplexobj(M.data))
    norm_A, norm_M = one_norm(A), one_norm(M)
    queue = [(s, max(np.hypot(s.imag - lo, abs(s.real) + strip), np.hypot(hi - s.imag, abs(s.real) + strip)))
             for s, lo, hi in band_shifts(omega_max, n_shifts, offset)]
    mus, vecs, stricts, done, radius, counts = [], [], [], [], [], []
    solves = calls = 0
    factor_s = solve_s = 0.0
    rounds = 0
    while queue:
        sigma, r_needed = queue.pop(0)
        op = ShiftInvert(A, M, sigma, factorize)
        real_within = np.hypot(abs(sigma), real_reach) if real_reach and not done else 0.0
        mu, Phi, strict, r, st = block_disc(op, r_needed, strip, tol, loose_tol, sign_margin,
                                            block, max_dim, seed, min_count, real_within)
        mus.append(mu), vecs.append(Phi), stricts.append(strict)
        done.append(sigma), radius.append(r), counts.append(st)
        solves, calls = solves + op.solves, calls + op.calls
        factor_s, solve_s = factor_s + op.factor_seconds, solve_s + op.solve_seconds
        del op
        if not queue and rounds < 3:
            rounds += 1
            gaps = strip_gaps(np.array(done), radius, omega_max, strip)
            queue = [(offset + 1j * 0.5 * (a + b), np.hypot(0.5 * (b - a), abs(offset) + strip))
                     for a, b in gaps]
    mu, Phi, strict = np.concatenate(mus), np.hstack(vecs), np.concatenate(stricts)
    plain, scaled = pencil_residuals(A, M, mu, Phi, norm_A, norm_M)
    good = scaled <= np.where(strict, 100 * tol, 100 * loose_tol)
    mu, Phi, res, scaled, order = finish_pairs(mu[good], Phi[:, good], plain[good], scaled[good],
                                               conjugates and real_pencil, merge_rtol)
    gaps = strip_gaps(np.array(done), radius, omega_max, strip)
    loose = int(np.sum(np.abs(mu.real) > strip))
    band = ("block shift-invert, shifts " + ", ".join(format_complex(s) for s in done) +
            "; trusted discs |mu - shift| <= " + ", ".join(f"{r:.3g}" for r in radius) +
            f"; eigenvalues with |Re mu| <= {strip:g} converged to {tol:g}, the {loose} others to "
            f"{loose_tol:g} with the sign of Re mu certain; " +
            (f"the strip |Re mu| <= {strip:g}, 0 <= Im mu <= {omega_max:g} is covered" if not gaps
             else "NOT covered: Im mu in " + ", ".join(f"({a:.3g}, {b:.3g})" for a, b in gaps)) +
            ("; conjugates of complex eigenvalues added" if conjugates and real_pencil else ""))
    return EigenResult(eigenvalues=mu[order], eigenvectors=Phi[:, order], residuals=res[order],
                       scaled_residuals=scaled[order], targets=np.array(done, complex),
                       trust_radius=np.array(radius), band=band, backend="block",
                       factorizations=len(done), solves=solves, solve_calls=calls,
                       seconds=time.perf_counter() - t0, factor_seconds=factor_s,
                       solve_seconds=solve_s, converged_per_target=[c["converged"] for c in counts])
