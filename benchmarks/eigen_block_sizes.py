"""Block size, shift count and shift offset of the band solve (solvers.eigen_block.block_band)
on one stored state, in one process (issue 24, item 4).

For each configuration (JSON keyword arguments of block_band) the solve is timed in wall and
process CPU seconds, between two full real LU factorisations of J (the denominators, before
and after, so that a load change during the run shows), and the eigenvalues with Re mu > -0.5,
|Im mu| <= 3 are compared with the first configuration's.  CPU-time ratios are the steadier
ones on a loaded machine (everything is single-threaded).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eigen_block_sizes.py fine 1600/210 \
        '{"block": 1}' '{"block": 2}' '{"block": 2, "n_shifts": 1}' [--state-dir DIR]

Measured (fine, 1600/210, machine running 3-4 jobs; the first row is the block 8 version
before Hessenberg purification and Cholesky QR, run from its git version): CPU LU
equivalents block 8 (old) 12.1 (278 solves), block 2 8.6 (112), block 2 offset 0.25 8.7,
block 1 6.7 (75), block 2 with one shift 9.7; eigen_block_sizes.json.
"""
import json
import os
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import numpy as np  # noqa: E402

from eigen_cost import state  # noqa: E402


def full_lu(J):
    """(wall, CPU) seconds of a full real LU (symbolic analysis included)."""
    from solvers import linear
    linear.forget_analyses()
    t0, c0 = time.perf_counter(), time.process_time()
    F = linear.factorize(J)
    out = time.perf_counter() - t0, time.process_time() - c0
    del F
    return out


def main(argv):
    from bifurc import Channel
    from solvers import linear
    from solvers.eigen_block import block_band
    state_dir = None
    if "--state-dir" in argv:
        i = argv.index("--state-dir")
        state_dir = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    level, (cl, re) = argv[0], map(float, argv[1].split("/"))
    configs = [json.loads(c) for c in argv[2:]] or [{}]
    ch = Channel(level)
    U, par = state(ch, cl, re, state_dir)
    J = ch.model.jacobian(U, None, par).tocsr()
    B = ch.model.mass(U, par).tocsr()
    ref, rows = None, []
    for cfg in configs:
        lu0 = full_lu(J)
        linear.factorize((-J - 1j * B).tocsr())        # warm: the complex pattern analysed
        t0, c0 = time.perf_counter(), time.process_time()
        r = block_band(-J, B, 3.0, strip=0.05, **cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        lu1 = full_lu(J)
        mu = r.eigenvalues
        region = mu[(mu.real > -0.5) & (np.abs(mu.imag) <= 3.0)]
        ref = region if ref is None else ref
        row = {"level": level, "state": argv[1], "config": cfg, "wall_s": wall, "cpu_s": cpu,
               "lu_wall_s": [lu0[0], lu1[0]], "lu_cpu_s": [lu0[1], lu1[1]],
               "lu_eq_wall": 2 * wall / (lu0[0] + lu1[0]), "lu_eq_cpu": 2 * cpu / (lu0[1] + lu1[1]),
               "solves": r.solves, "solve_calls": r.solve_calls, "shifts": len(r.targets),
               "unstable": int(np.sum(mu.real > 0)),
               "strip": [[z.real, z.imag] for z in mu[np.abs(mu.real) <= 0.05]],
               "missing_vs_first": [str(np.round(z, 5)) for z in ref
                                    if np.min(np.abs(region - z), initial=np.inf) > 1e-6 * max(1, abs(z))],
               "band": r.band}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
