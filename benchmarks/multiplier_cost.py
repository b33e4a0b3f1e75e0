"""What do the leading Floquet multipliers of a converged orbit cost? (issue 28, item 3)

The medium orbit's twelve multipliers (A = 0.4, Re 464.40: twelve in [0.938, 1.0001], more
just below) cost about 700-900 monodromy products by ARPACK with scipy's default Krylov
dimension ncv = 2k + 1, against about 80 for the orbit's Newton step.  This rebuilds the
period map at a stored orbit (an `bifurc orbit --out` file) and computes the leading K
multipliers by ARPACK (tol 1e-10, the orbit solver's) for each NCV, counting monodromy
products, and compares them with the first run's.  A measurement; nothing is tuned.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/multiplier_cost.py ORBIT.npz K NCV [NCV ...]
Rows go to benchmarks/multiplier_cost.json.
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
import scipy.sparse.linalg as spla  # noqa: E402

from bifurc import Channel  # noqa: E402
from bifurc.orbits import ChannelOrbitProblem, measure_lu  # noqa: E402
from bifurc.params import parameters_from_info  # noqa: E402
from solvers.orbits import Trajectory, arnoldi_start  # noqa: E402

OUT = os.path.join(ROOT, "benchmarks", "multiplier_cost.json")


def load(path):
    with np.load(path, allow_pickle=False) as f:
        meta = json.loads(str(f["meta"]))
        return meta, float(f["p"][0]), float(f["T"][0]), np.array(f["U0"][0])


if __name__ == "__main__":
    path, k, ncvs = sys.argv[1], int(sys.argv[2]), [int(x) for x in sys.argv[3:]]
    meta, p, T, U0 = load(path)
    ch = Channel(meta["mesh"]["level"])
    par = parameters_from_info(meta["params"])
    problem = ChannelOrbitProblem(ch, par, "re")
    N = int(meta["steps"])
    t0 = time.perf_counter()
    traj = Trajectory(problem, U0, T, p, N, factorize=problem.factorize)
    build = time.perf_counter() - t0
    lu = measure_lu(problem, U0, p, N / T)
    closure = float(np.max(np.abs(traj.U_end - U0)))
    print(f"{meta['mesh']['level']} ({U0.size} dofs), Re {p:.6f}, T {T:.7f}, N {N}: map closure {closure:.2e}, "
          f"built in {build:.0f} s; LU {lu['lu_seconds']:.2f} s, solve {lu['solve_seconds']:.3f} s", flush=True)
    ref = None
    rows = []
    for ncv in ncvs:
        count = [0]

        def product(v):
            count[0] += 1
            return traj.tangent(np.real(v))
        op = spla.LinearOperator((U0.size, U0.size), matvec=product, dtype=float)
        t1 = time.perf_counter()
        mu = spla.eigs(op, k=k, ncv=ncv, which="LM", return_eigenvectors=False, tol=1e-10,
                       v0=arnoldi_start(U0.size))
        seconds = time.perf_counter() - t1
        mu = mu[np.lexsort((mu.imag, -np.round(np.abs(mu), 10)))]
        ref = mu if ref is None else ref
        diff = float(np.max([np.min(np.abs(ref - m)) for m in mu]))
        row = {"orbit": os.path.basename(path), "level": meta["mesh"]["level"], "dofs": int(U0.size), "k": k,
               "ncv": ncv, "products": count[0], "seconds": seconds, "lu_seconds": lu["lu_seconds"],
               "solve_seconds": lu["solve_seconds"], "lu_equivalents": seconds / lu["lu_seconds"],
               "max_diff_to_first": diff, "smallest_abs": float(np.min(np.abs(mu))),
               "multipliers": [[float(m.real), float(m.imag)] for m in mu]}
        rows.append(row)
        print(f"  ncv {ncv}: {count[0]} products, {seconds:.0f} s ({row['lu_equivalents']:.0f} LU-eq), "
              f"|mu| {np.abs(mu).max():.6f} .. {np.abs(mu).min():.6f}, max diff to the first {diff:.1e}", flush=True)
        old = json.load(open(OUT)) if os.path.exists(OUT) else []
        old = [r for r in old if (r["orbit"], r["level"], r["k"], r["ncv"]) != (row["orbit"], row["level"], k, ncv)]
        json.dump(old + [row], open(OUT, "w"), indent=1)
