"""Where is the c_lambda = 100 Hopf family for a longer downstream section? (issue 24, item 2)

benchmarks/downstream_length.py finds no pair within the strip |Re mu| <= 0.05 at Re 485 for
Ld = 40; this scans the lower branch upwards in Re (natural steps of 10) on the resolved
level with the downstream section Ld, and at each scan Re lists the least damped pairs with
omega in [1.5, 4.5] from a block band solve whose strict strip is widened to |Re mu| <= 0.3.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/downstream_scan.py LD RE [RE ...]
Rows go to benchmarks/downstream_scan.json.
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

from channel.steady import solve_steady  # noqa: E402
from solvers.eigen_block import block_band  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
from downstream_length import lower_state  # noqa: E402

OUT = os.path.join(ROOT, "benchmarks", "downstream_scan.json")

if __name__ == "__main__":
    Ld, res = float(sys.argv[1]), [float(x) for x in sys.argv[2:]]
    t0 = time.perf_counter()
    ch, par, U = lower_state("dynamic", Ld, "parallel", res[0])
    re = res[0]
    for target in res:
        for r in np.arange(re + 10.0, target + 1e-9, 10.0).tolist() + ([target] if target > re else []):
            U = solve_steady(ch.model, par.replace(re=float(r)), U).x
        re = target
        p = par.replace(re=re)
        A, M = -ch.model.jacobian(U, None, p), ch.model.mass(U, p)
        r = block_band(A, M, 4.5, strip=0.3)
        mu = r.eigenvalues
        pairs = sorted([m for m in mu if 1.5 <= m.imag <= 4.5], key=lambda z: -z.real)[:8]
        row = {"Ld": Ld, "re": re, "dofs": int(ch.model.n), "y_min": float(ch.observables(U)["y_min"]),
               "pairs": [[float(m.real), float(m.imag)] for m in pairs], "band": r.band,
               "seconds": time.perf_counter() - t0}
        rows = json.load(open(OUT)) if os.path.exists(OUT) else []
        rows = [x for x in rows if (x["Ld"], x["re"]) != (Ld, re)] + [row]
        with open(OUT, "w") as f:
            json.dump(rows, f, indent=1)
        print(f"Ld {Ld:g}, Re {re:g}: y_min {row['y_min']:.4f}; " +
              ", ".join(f"{a:+.4f}{b:+.3f}i" for a, b in row["pairs"]) + f"  ({row['seconds']:.0f} s)", flush=True)
