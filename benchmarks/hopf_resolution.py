"""Which part of the mesh sets the growth rates of the c_lambda = 100 lower-branch modes?

At Re = 500 (c_lambda 100, lower branch, y_min 0.373) medium and fine carry the same family
of modes, omega 2.4-3.7 spaced ~0.25, to ~0.5 % in frequency, but their growth rates differ
by 0.02-0.04 (benchmarks/hopf_convergence.py), so the Hopf points on this branch move by
tens in Re between the levels.  Here one mesh count at a time is raised from medium's
(columns in A, columns in B = beam elements, columns in C, rows) = (20, 80, 130, 28) to
fine's (40, 140, 204, 48) and the same band is searched: the count whose refinement moves
the growth rates most is the resolution these modes need.  A measurement; nothing tuned.

    .venv/bin/python benchmarks/hopf_resolution.py [NAME ...]     # names from VARIANTS
Writes benchmarks/hopf_resolution.json (rows of the variants run are replaced).
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from bifurc.problem import ChannelProblem  # noqa: E402
from bifurc.reach import steady_at  # noqa: E402
from bifurc.stability import spectrum  # noqa: E402

RE, C_LAMBDA, BAND = 500.0, 100.0, (4.0, 5)
VARIANTS = {
    "medium": (20, 80, 130, 28),
    "C as fine": (20, 80, 204, 28),
    "C 1.5 x fine": (20, 80, 306, 28),
    "C 2 x fine": (20, 80, 408, 28),
    "rows as fine": (20, 80, 130, 48),
    "beam as fine": (20, 140, 130, 28),
    "fine": (40, 140, 204, 48),
}
OUT = "benchmarks/hopf_resolution.json"


def family(counts):
    ch = Channel("medium", counts=counts)
    par = make_parameters(re=RE, c_lambda=C_LAMBDA)
    t = time.perf_counter()
    U, label, _ = steady_at(ch, par, "lower")
    sp = spectrum(ChannelProblem(ch, par), U, RE, nev=6, band=BAND)
    mu = [m for m in sp.eigenvalues if m.imag > 0.3 and m.real > -0.1]
    return {"counts": list(counts), "dofs": int(ch.model.n), "branch": label,
            "y_min": ch.observables(U)["y_min"], "unstable_count": sp.unstable_count,
            "modes": sorted([[float(m.imag), float(m.real)] for m in mu]),
            "band": sp.band, "seconds": time.perf_counter() - t}


if __name__ == "__main__":
    names = sys.argv[1:] or list(VARIANTS)
    for name in names:
        row = {"name": name, **family(VARIANTS[name])}
        rows = {r["name"]: r for r in json.load(open(OUT))} if os.path.exists(OUT) else {}
        rows[name] = row                     # re-read first: several runs may share OUT
        with open(OUT, "w") as f:
            json.dump(list(rows.values()), f, indent=1)
        r = rows[name]
        print(f"{name:>13} {r['dofs']:7d} dofs  unstable {r['unstable_count']:2d}  " +
              "  ".join(f"{w:.3f}:{g:+.4f}" for w, g in r["modes"]), flush=True)
