"""How much memory does one period map of the orbit solver hold on a mesh level? (issue 28, item 4)

The shooting Newton keeps the N + 2 BDF2 step factorisations of one period map alive (their
solves are the monodromy products; bifurc.orbits.ChannelProblem.factorize: SuperLU, since
PARDISO's handles multiply).  This factors the step matrix J + (3/2)(N/T) B once at the
lower-branch steady state of c_lambda = 100 at RE on each LEVEL and reports the factor's
size (nnz of L and U: 8-byte values and 4-byte indices), its time, and the N + 2 factors'
total against this machine's memory.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orbit_memory.py RE T N LEVEL [LEVEL ...]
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
from bifurc.params import make_parameters  # noqa: E402


def factor_size(level, re, T, N):
    ch = Channel(level)
    par = make_parameters(re=re, c_lambda=100.0)
    U = ch.with_parameters(par).steady(branch="lower").U
    J, B = ch.model.jacobian(U, np.zeros_like(U), par), ch.model.mass(U, par)
    A = (J + 1.5 * (N / T) * B).tocsc()
    t0 = time.perf_counter()
    lu = spla.splu(A)                 # the orbit backend's factorisation (solvers.linear "superlu")
    seconds = time.perf_counter() - t0
    nnz = int(lu.L.nnz + lu.U.nnz)
    gb = nnz * 12 / 1e9
    return {"level": level, "dofs": int(A.shape[0]), "re": re, "N": N, "factor_nnz": nnz,
            "factor_gb": gb, "period_map_gb": gb * (N + 2), "lu_seconds": seconds}


if __name__ == "__main__":
    re, T, N = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    for level in sys.argv[4:]:
        row = factor_size(level, re, T, N)
        row["machine_gb"] = total
        print(json.dumps(row), flush=True)
