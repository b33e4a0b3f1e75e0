"""Does the band solve give the same eigenvalues from different start vectors? (docs/results.md,
"Ld = 50": at 446 239 dofs it did not.)

The block band solve (solvers.eigen_block.block_band, omega 0 to OMEGA_MAX, strict strip
|Re mu| <= 0.3, the real eigenvalue nearest 0) is run on one lower-branch state of
c_lambda = 100 with the random start vectors of SEEDS.  Every eigenvalue with Re mu > -0.1
that the runs do not all share (to 1e-6) is then looked for by SLEPc's Krylov-Schur and by
ARPACK, shifted at it (nev 6): a true eigenvalue is found again there, a Ritz value of the
pseudospectrum is not.  The state is the stored one of benchmarks/downstream_trace.py when
STATE is given, else the lower branch reached at RE (downstream_length.lower_state).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/band_seeds.py LD RE OMEGA_MAX [STATE.npy] [--seeds=0,1,2] [--level=dynamic]
Rows go to benchmarks/band_seeds.json.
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

from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from downstream_length import C_LAMBDA, lower_state  # noqa: E402
from solvers.eigen import eigs_near  # noqa: E402
from solvers.eigen_block import block_band  # noqa: E402

OUT = os.path.join(ROOT, "benchmarks", "band_seeds.json")
STRIP, SHOWN, SHARED = 0.3, -0.1, 1e-6


def pairs(r):
    """(mu, scaled residual) with Im mu > 0 and Re mu > SHOWN, by omega."""
    return sorted([(complex(m), float(s)) for m, s in zip(r.eigenvalues, r.scaled_residuals)
                   if m.imag > 1e-6 and m.real > SHOWN], key=lambda t: t[0].imag)


def fmt(mu, s=None):
    return f"{mu.real:+.5f}{mu.imag:+.5f}i" + ("" if s is None else f" ({s:.0e})")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    level = next((a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--level=")), "dynamic")
    seeds = [int(s) for a in sys.argv[1:] if a.startswith("--seeds") for s in a.split("=", 1)[1].split(",")] or [0, 1, 2]
    Ld, re, omega_max = float(args[0]), float(args[1]), float(args[2])
    t0 = time.perf_counter()
    if len(args) > 3:
        ch = Channel(level, Ld=Ld)
        par = make_parameters(re=re, c_lambda=C_LAMBDA, outlet="parallel")
        U = np.load(args[3])
    else:
        ch, par, U = lower_state(level, Ld, "parallel", re)
    A, M = -ch.model.jacobian(U, None, par), ch.model.mass(U, par)
    row = {"Ld": Ld, "re": re, "level": ch.level, "dofs": int(ch.model.n), "omega_max": omega_max,
           "state": os.path.basename(args[3]) if len(args) > 3 else "lower_state", "runs": []}
    found = []
    for seed in seeds:
        t = time.perf_counter()
        r = block_band(A, M, omega_max, strip=STRIP, real_reach=1.0, seed=seed)
        found.append(pairs(r))
        row["runs"].append({"seed": seed, "seconds": time.perf_counter() - t, "solves": int(r.solves),
                            "unstable": int(np.sum(r.eigenvalues.real > 0)),
                            "pairs": [[m.real, m.imag, s] for m, s in found[-1]]})
        print(f"seed {seed}: {row['runs'][-1]['unstable']} unstable, {r.solves} solves, "
              f"{row['runs'][-1]['seconds']:.0f} s: " + ", ".join(fmt(m, s) for m, s in found[-1]), flush=True)
    every = [np.array([m for m, _ in f]) for f in found]
    shared = lambda m: all(len(e) and np.min(np.abs(e - m)) <= SHARED * (1 + abs(m)) for e in every)  # noqa: E731
    odd = sorted({round(m.real, 6) + 1j * round(m.imag, 6) for f in found for m, _ in f if not shared(m)},
                 key=lambda z: z.imag)
    row["not_shared"] = [[m.real, m.imag] for m in odd]
    print("not shared by every seed: " + (", ".join(fmt(m) for m in odd) or "none"), flush=True)
    if odd:
        for backend in ("slepc", "arpack"):
            t = time.perf_counter()
            r = eigs_near(A, M, odd, nev=6, backend=backend)
            near = pairs(r)
            row[backend] = {"seconds": time.perf_counter() - t, "pairs": [[m.real, m.imag, s] for m, s in near]}
            print(f"{backend} shifted at them: " + ", ".join(fmt(m, s) for m, s in near), flush=True)
            row[backend]["found_again"] = [[m.real, m.imag] for m in odd
                                           if any(abs(m - x) <= 1e-4 for x, _ in near)]
        print("found again by both: " + (", ".join(fmt(complex(*m)) for m in row["slepc"]["found_again"]
                                              if m in row["arpack"]["found_again"]) or "none"), flush=True)
    row["seconds"] = time.perf_counter() - t0
    rows = json.load(open(OUT)) if os.path.exists(OUT) else []
    rows = [x for x in rows if (x["Ld"], x["re"], x["state"]) != (Ld, re, row["state"])] + [row]
    with open(OUT, "w") as f:
        json.dump(rows, f, indent=1)
