"""Cost of the steady model on each mesh level, measured in one run (ratios, not seconds,
are what carries across machines).

For each level, at the Re = 200, c_lambda = 1600 steady state: dofs and nonzeros,
Jacobian assembly, residual assembly, one LU factorisation of the Jacobian (PARDISO, the
fastest factorisation here: "full" = first matrix of its sparsity pattern, with the
symbolic analysis; "numeric" = a later matrix of the same pattern, the case inside Newton),
one solve, one full Newton iteration (Jacobian + factorisation + solve + residual), and
the peak memory of the process.  Ratios: (Newton iteration)/(LU) and (assembly)/(LU).
Targets on fine: Newton iteration <= 2 LU, assembly <= 1 LU.

    .venv/bin/python benchmarks/model_bench.py [coarse medium fine]
"""
import json
import resource
import subprocess
import sys
import time

import numpy as np


def best_of(fn, n=3):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def measure(level):
    from bifurc import Channel
    from bifurc.params import make_parameters
    from solvers import linear
    ch = Channel(level)
    model = ch.model
    par = make_parameters(re=200.0, c_lambda=1600.0)
    U = ch.with_parameters(par).steady().U
    U = U + 1e-6 * np.random.default_rng(0).standard_normal(U.size)   # not exactly converged
    linear.forget_analyses()
    J = model.jacobian(U, None, par)
    t = time.perf_counter()
    lu = linear.factorize(J)
    t_lu_full = time.perf_counter() - t
    t_lu, lu = best_of(lambda: linear.factorize(J))
    R = model.residual(U, None, par)
    t_solve, _ = best_of(lambda: lu.solve(R))

    def assemble_jacobian():
        model._state_cache = None                     # a new state: nothing cached
        return model.jacobian(U, None, par)

    def assemble_residual():
        model._state_cache = None
        return model.residual(U, None, par)

    t_jac, _ = best_of(assemble_jacobian)
    t_res, _ = best_of(assemble_residual)

    def newton_iteration():
        model._state_cache = None
        R = model.residual(U, None, par)
        dx = linear.factorize(model.jacobian(U, None, par)).solve(R)
        return model.residual(U - dx, None, par)             # the line search's first trial

    t_newton, _ = best_of(newton_iteration)
    return {"level": level, "dofs": int(model.n), "nnz": int(J.nnz), "triangles": int(ch.cmesh.n_triangles),
            "jacobian_s": t_jac, "residual_s": t_res, "lu_full_s": t_lu_full, "lu_numeric_s": t_lu,
            "solve_s": t_solve, "newton_iteration_s": t_newton,
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "newton/lu_numeric": t_newton / t_lu, "assembly/lu_numeric": t_jac / t_lu,
            "newton/lu_full": t_newton / t_lu_full, "assembly/lu_full": t_jac / t_lu_full}


def main(levels):
    rows = []
    for level in levels:          # one process per level: a clean peak-memory reading
        out = subprocess.run([sys.executable, __file__, "--one", level], capture_output=True,
                             text=True, check=True).stdout
        rows.append(json.loads(out.strip().splitlines()[-1]))
    cols = ["level", "dofs", "nnz", "jacobian_s", "residual_s", "lu_full_s", "lu_numeric_s", "solve_s",
            "newton_iteration_s", "peak_rss_MB", "newton/lu_numeric", "assembly/lu_numeric",
            "newton/lu_full", "assembly/lu_full"]
    print(" | ".join(cols))
    for r in rows:
        print(" | ".join(f"{r[c]:.3g}" if isinstance(r[c], float) else str(r[c]) for c in cols))


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--one":
        print(json.dumps(measure(sys.argv[2])))
    else:
        main(sys.argv[1:] or ["coarse", "medium", "fine"])
