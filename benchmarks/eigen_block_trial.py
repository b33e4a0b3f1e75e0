"""The eigen-cost trial of issue 13: can one band solve cost <= 4 LU on fine?

Block shift-invert Arnoldi (block size 8, explicit block Hessenberg, two-pass classical
Gram-Schmidt) on T = (A - sigma B)^{-1} B, with the shifts splitting the axis segment
[0, 3] between them, each run until its trusted disc (the Ritz values converged in order
of |nu|, ||T x - nu x|| <= KTOL |nu|) covers its share of the strip |Re mu| <= 0.05,
against the default solve (bifurc.stability.spectrum: SLEPc Krylov-Schur, 4 targets + the
axis cover) of the same state, timed in the same process; LU = one real PARDISO
factorisation of J, "full" the first of its pattern.  A block applies (A - sigma B)^{-1} to
8 vectors in one PARDISO solve: measured 2.5-3.3 times the cost of one vector, not 8.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eigen_block_trial.py LEVEL [SHIFTS] [KTOL]
        (default SHIFTS 0.75j,2.25j, KTOL 1e-10; lower-branch state c_lambda 1600, Re 210)

Measured 2026-12-20 (load 1-2 on 2 cores; seconds, LU-eq = seconds / full real LU):

| level | method | seconds | LU-eq | vectors solved | found in |Im| <= 3, Re > -0.5 |
|---|---|---|---|---|---|
| medium | default (4 targets) | 45-47 | 26.5-28.8 | 402 | 9 |
| medium | block, one shift 1.5i | 29.1 | 17.7 | 367 (k = 296, 55 converged) | 8 |
| medium | block, 0.75i and 2.25i | 25.5 | 15.9 | 397 (k = 184 + 168) | 6-8 |
| medium | block, 0.5i, 1.5i, 2.5i | 35.2 | 20.6 | 553 | - |
| medium | block, 0.75i and 2.25i, KTOL 1e-6 | 19.2 | 11.3 | 309 | 10 |
| fine | default | 133.4 | 27.2 | 429 | 7 |
| fine | block, 0.75i and 2.25i | 73.0 | 14.9 | 393 (solves 33.8 s, Gram-Schmidt 27.1 s, LU 9.7 s) | 4 |

Both find the strip's pair -0.053344 +- 0.116876i (to 6e-13 on fine).  The block solve
halves the cost; it does not come near 4 LU, because every disc needs a Krylov space of
170-300 vectors before its Ritz values converge to 1e-10 in order of |nu| (the eigenvalues
near Re -0.45 are ill-conditioned: the two methods' copies differ by up to 1e-4 there), and
168 vectors at 0.087 s per vector in blocks (fine, complex) are already 3 full LUs of
solves alone.  Accepting Ritz pairs by the purified pencil residual instead (the pencil
residual scaled by ||A|| + |mu| ||M||, <= 1e-8) accepted wrong eigenvalues (-0.0685 +
0.0905i for -0.0533 + 0.1169i), so that test is not a way out.
"""
import os
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np                                          # noqa: E402

from solvers import linear                                  # noqa: E402
from solvers.eigen import one_norm, pencil_residuals             # noqa: E402


def block_disc(A, M, sigma, r_needed, b=8, max_dim=400, tol=1e-10, seed=0):
    """Eigenpairs of (A, M) nearest sigma until the trusted radius reaches r_needed."""
    t0 = time.perf_counter()
    n = A.shape[0]
    F = linear.factorize((A - sigma * M).tocsr())
    stats = dict(factor_s=time.perf_counter() - t0, solves=0, solve_s=0.0, orth_s=0.0)

    def T(X):
        t = time.perf_counter()
        Y = F._solve(np.asfortranarray(M @ X), False)
        stats["solves"] += X.shape[1]
        stats["solve_s"] += time.perf_counter() - t
        return Y
    rng = np.random.default_rng(seed)
    X = T(T(rng.standard_normal((n, b)) + 1j * rng.standard_normal((n, b))))   # no infinite part
    V = np.empty((n, max_dim + b), complex, order="F")
    V[:, :b], _ = np.linalg.qr(X)
    H = np.zeros((max_dim + b, max_dim), complex)
    k, conv, radius = 0, 0, 0.0
    while k + b <= max_dim and radius < r_needed:
        W = T(V[:, k:k + b])
        t = time.perf_counter()
        Vk = V[:, :k + b]
        C = Vk.conj().T @ W
        W = W - Vk @ C
        C2 = Vk.conj().T @ W
        W = W - Vk @ C2
        Q, R = np.linalg.qr(W)
        H[:k + b, k:k + b], H[k + b:k + 2 * b, k:k + b], V[:, k + b:k + 2 * b] = C + C2, R, Q
        stats["orth_s"] += time.perf_counter() - t
        k += b
        nu, Y = np.linalg.eig(H[:k, :k])
        order = np.argsort(-np.abs(nu))
        nu, Y = nu[order], Y[:, order]
        res = np.linalg.norm(R @ Y[k - b:k, :], axis=0) / np.abs(nu)     # ||T x - nu x|| / |nu|
        bad = np.nonzero(res > tol)[0]
        conv = bad[0] if len(bad) else len(nu)
        radius = 1 / abs(nu[conv - 1]) if conv else 0.0
    Phi = T(V[:, :k] @ Y[:, :conv]) / nu[:conv]                       # purified
    Phi = Phi / np.linalg.norm(Phi, axis=0)
    mu = sigma + 1 / nu[:conv]
    _, scaled = pencil_residuals(A, M, mu, Phi, one_norm(A), one_norm(M))
    stats.update(seconds=time.perf_counter() - t0, k=k, converged=int(conv), radius=radius,
                 max_scaled_residual=float(scaled.max(initial=0.0)))
    return mu, stats


def main():
    from bifurc import Channel
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    from bifurc.stability import AXIS_STRIP, spectrum
    level = sys.argv[1]
    shifts = [complex(s) for s in (sys.argv[2] if len(sys.argv) > 2 else "0.75j,2.25j").split(",")]
    tol = float(sys.argv[3]) if len(sys.argv) > 3 else 1e-10
    ch, par = Channel(level), make_parameters(re=210.0, c_lambda=1600.0)
    U = ch.with_parameters(par).steady(branch="lower").U
    A = (-ch.model.jacobian(U, None, par)).tocsr()
    M = ch.model.mass(U, par).tocsr()
    linear.forget_analyses()                            # "full": with its symbolic analysis
    t = time.perf_counter()
    linear.factorize(A)
    lu_full = time.perf_counter() - t
    for s in shifts:
        linear.factorize((A - s * M).tocsr())          # the complex analysis, as along a branch
    edges = np.linspace(0.0, 3.0, len(shifts) + 1)
    t = time.perf_counter()
    found = []
    for s, lo, hi in zip(shifts, edges[:-1], edges[1:]):
        r_needed = max(np.hypot(s.imag - lo, AXIS_STRIP), np.hypot(hi - s.imag, AXIS_STRIP))
        mu, st = block_disc(A, M, s, r_needed, tol=tol)
        print(f"shift {s}: {st}")
        found.append(mu)
    block_s = time.perf_counter() - t
    mu = np.concatenate(found)
    mu = np.concatenate([mu, mu[np.abs(mu.imag) > 1e-9].conj()])
    ref = spectrum(ChannelProblem(ch, par), U, 210.0)

    def region(z):
        return z[(z.real > -0.5) & (np.abs(z.imag) <= 3.0)]
    print(f"{level}: block {block_s:.1f} s = {block_s / lu_full:.1f} LU; default {ref.seconds:.1f} s = "
          f"{ref.seconds / lu_full:.1f} LU ({ref.stats['solves']} solves); full real LU {lu_full:.2f} s")
    print("strip, block:  ", np.round(np.sort_complex(mu[mu.real > -0.1]), 6))
    print("strip, default:", np.round(np.sort_complex(ref.eigenvalues[ref.eigenvalues.real > -0.1]), 6))
    print(f"in the region: block {len(region(mu))}, default {len(region(ref.eigenvalues))}")


if __name__ == "__main__":
    main()
