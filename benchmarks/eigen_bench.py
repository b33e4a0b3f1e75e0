"""Cost of one shift-invert eigen solve relative to one LU, on a ~100 000-unknown pencil.

The pencil is the MAC Oseen-beam model of tests/test_eigen_pencils.py (singular,
non-symmetric M with the ALE block) on 256 x 128 cells: 98 175 unknowns. Timed, with the
default factorisation backend of solvers.linear (PARDISO here):
- one real factorisation of A (the denominator docs/DESIGN.md asks for),
- one complex factorisation of A - sigma M,
- eigs_near(A, M, sigma, nev=6) with each backend (it includes its own factorisation).
A factorisation is timed cold (the first of its sparsity pattern) and warm (best of the
repeats): solvers.linear may reuse the symbolic analysis of a pattern it has seen, and
the eigen solves run after the factorisations, so theirs is warm, as along a branch.

Run: .venv/bin/python benchmarks/eigen_bench.py [--nx 256 --ny 128 --target 0.5j --ncv 30]
(The channel's per-level cost of a whole band, before and after: benchmarks/eigen_cost.py.)
"""
import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from solvers.eigen import eigs_near                     # noqa: E402
from solvers.linear import factorize                    # noqa: E402
from solvers.pencils import oseen_beam_pencil        # noqa: E402


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cold_and_warm(repeats, fn):
    """Time of the first call, and the smallest of `repeats` more (the machine is shared)."""
    cold, _ = timed(fn)
    return cold, min(timed(fn)[0] for _ in range(repeats))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=256)
    parser.add_argument("--ny", type=int, default=128)
    parser.add_argument("--target", type=complex, default=0.5j)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--backends", default="slepc,arpack")
    parser.add_argument("--ncv", type=int, default=None,
                        help="Krylov space size (default: eigs_near's, max(2 nev + 1, 20); "
                             "bifurc.stability's default strategy uses 30)")
    args = parser.parse_args()

    A, M = oseen_beam_pencil(args.nx, args.ny)
    sigma = args.target
    print(f"pencil: n = {A.shape[0]}, nnz(A) = {A.nnz}, nnz(M) = {M.nnz}, target {sigma}")

    real_cold, real_warm = cold_and_warm(args.repeats, lambda: factorize(A))
    shifted = (A - sigma * M).tocsr()
    cplx_cold, cplx_warm = cold_and_warm(args.repeats, lambda: factorize(shifted))
    print(f"real factorisation of A:              cold {real_cold:6.2f} s, warm {real_warm:6.2f} s")
    print(f"complex factorisation of A - sigma M: cold {cplx_cold:6.2f} s, warm {cplx_warm:6.2f} s")

    for backend in args.backends.split(","):
        runs = [timed(lambda: eigs_near(A, M, sigma, nev=6, backend=backend, ncv=args.ncv))
                for _ in range(args.repeats)]
        t_eig, result = min(runs, key=lambda run: run[0])
        print(f"{backend:>6}: eigen solve {t_eig:6.2f} s = {t_eig / real_cold:5.1f} x cold real LU"
              f" ({t_eig / real_warm:5.1f} x warm) = {t_eig / cplx_cold:5.1f} x cold complex LU"
              f" ({t_eig / cplx_warm:5.1f} x warm)")
        print(f"        factorisation {result.factor_seconds:.2f} s, {result.solves} solves "
              f"{result.solve_seconds:.2f} s ({result.solve_seconds / result.solves:.3f} s each), "
              f"rest {t_eig - result.factor_seconds - result.solve_seconds:.2f} s; "
              f"{len(result)} eigenvalues, max residual {result.residuals.max():.1e}")
        for mu in result.eigenvalues:
            print(f"        {mu.real:+.10f} {mu.imag:+.10f}i")


if __name__ == "__main__":
    main()
