"""Are the isolated eigenvalues that appear in the Ld = 50 band solves modes of the model?
(issue 24, item 2)

benchmarks/downstream_trace.py on the Ld = 50 lower branch (dynamic counts, C columns 510)
finds a family of pairs (spacing ~0.145) moving smoothly with Re, and, at single Re values,
isolated eigenvalues off that family that do not continue to the neighbouring points
(-0.0036 at omega 1.93 at Re 644, gone at 646; +0.139 at 1.71 and +0.050 at 1.48 at Re 650,
where the scan of 2026-12-24 had +0.135 at 1.88 and +0.120 at 1.59 at the same Re).  This
reaches the state at RE the trace's way, repeats the block band solve with two start seeds,
and checks each eigenvalue with Re mu > -0.1 in 1 <= omega <= 2.1: its relative residual
|A phi - mu M phi| / (|A| + |mu| |M|) |phi| in the 1-norms' scale, how its eigenvector
divides among the unknowns (velocity, pressure, wall and mesh blocks by model slices where
known), and whether shift-invert Arnoldi (solvers.eigen.eigs_near) at mu itself finds it.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eigen_intruders.py LD RE
"""
import json
import os
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from channel.steady import solve_steady  # noqa: E402
from solvers.eigen import eigs_near  # noqa: E402
from solvers.eigen_block import block_band  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
from downstream_length import lower_state  # noqa: E402


def one_norm(X):
    return float(abs(X).sum(axis=0).max())


if __name__ == "__main__":
    Ld, re = float(sys.argv[1]), float(sys.argv[2])
    t0 = time.perf_counter()
    ch, par, U = lower_state("dynamic", Ld, "parallel", 570.0)
    for r in list(np.arange(580.0, 640.0 + 1e-9, 10.0)) + list(np.arange(642.0, re + 1e-9, 2.0)):
        U = solve_steady(ch.model, par.replace(re=float(r)), U).x
    p = par.replace(re=re)
    A, M = sp.csr_matrix(-ch.model.jacobian(U, None, p)), sp.csr_matrix(ch.model.mass(U, p))
    nA, nM = one_norm(A), one_norm(M)
    out = {"Ld": Ld, "re": re, "dofs": int(ch.model.n), "solves": []}
    for seed in (0, 1):
        r = block_band(A, M, 3.0, strip=0.3, real_reach=1.0, seed=seed)
        rows = []
        for k, mu in enumerate(r.eigenvalues):
            if not (mu.real > -0.1 and 1.0 <= mu.imag <= 2.1):
                continue
            phi = r.eigenvectors[:, k]
            res = np.linalg.norm(A @ phi - mu * (M @ phi), 1) / ((nA + abs(mu) * nM) * np.linalg.norm(phi, 1))
            b = np.abs(phi[ch.model.b_slice]) if hasattr(ch.model, "b_slice") else np.zeros(0)
            wall_share = float(np.sum(b ** 2) / np.sum(np.abs(phi) ** 2)) if b.size else None
            check = eigs_near(A, M, [complex(mu)], nev=3)
            near = check.eigenvalues[np.argmin(np.abs(check.eigenvalues - mu))]
            rows.append({"mu": [float(mu.real), float(mu.imag)], "residual": float(res), "wall_share": wall_share,
                         "shift_invert_at_mu": [float(near.real), float(near.imag)],
                         "found_again": bool(abs(near - mu) < 1e-6 * max(1.0, abs(mu)))})
            print(f"seed {seed}: mu {mu.real:+.5f}{mu.imag:+.5f}i  residual {res:.1e}  wall share "
                  f"{wall_share}  shift-invert at mu: {near.real:+.5f}{near.imag:+.5f}i", flush=True)
        out["solves"].append({"seed": seed, "eigenvalues": rows})
    out["seconds"] = time.perf_counter() - t0
    print(json.dumps(out))
    with open(os.path.join(ROOT, "benchmarks", f"eigen_intruders_{int(Ld)}_{re:g}.json"), "w") as f:
        json.dump(out, f, indent=1)
