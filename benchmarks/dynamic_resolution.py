"""Which mesh resolves the c_lambda = 100 lower-branch Hopf points? (issue 24, item 1)

The family of Hopf points of the c_lambda = 100 lower branch (omega 2.4-3.7, spaced ~0.25)
is carried by the downstream section C; fine (40, 140, 204, 48) puts its first two at Re
484.752930 (omega 3.173373) and 488.307893 (3.425722).  Here each Hopf point is relocated
directly by Newton on the minimally augmented Hopf system (bifurc.crossings.hopf_newton) on
mesh variants that refine one count at a time (columns in A, B = beam elements, C, rows),
and then on a ladder of the chosen level's family (every count times r): each variant
starts from its parent's Hopf point (state moved by channel.transfer, Newton at the
parent's Re, then the Hopf system from the parent's omega).  No branch is traced, so a
variant costs one steady Newton and one Hopf Newton.  A measurement; nothing is tuned.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/dynamic_resolution.py NAME [NAME ...] [--mode=M] [--lyapunov]

--lyapunov also takes the normal form at each located point (bifurc.crossings.lyapunov_data:
l1, the cycles' law; four LUs more), so that the criticality has a ladder of its own.

Names are keys of VARIANTS; results go to benchmarks/dynamic_resolution.json (rows of the
names run are replaced), Hopf states to out/resolution/<name>-<mode>.npz (not committed:
the parents of later variants).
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

from bifurc.accuracy import Meter, lu_seconds  # noqa: E402
from bifurc import Channel  # noqa: E402
from bifurc.crossings import hopf_newton, lyapunov_data  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from bifurc.problem import ChannelProblem  # noqa: E402
from channel.steady import solve_steady  # noqa: E402
from channel.transfer import transfer_state  # noqa: E402

C_LAMBDA = 100.0
# mode name -> fine's Hopf point (bifurc branch --c-lambda 100 --stability, docs/results.md "Per mesh level")
FINE_HOPF = {"3.17": (484.752930, 3.173373), "3.43": (488.307893, 3.425722)}
# name -> (counts (A, B, C, rows), parent)
VARIANTS = {
    "fine": ((40, 140, 204, 48), "coarse"),
    "A x1.5": ((60, 140, 204, 48), "fine"),
    "B x1.5": ((40, 210, 204, 48), "fine"),
    "C x1.5": ((40, 140, 306, 48), "fine"),
    "rows x1.5": ((40, 140, 204, 72), "fine"),
    "C x2": ((40, 140, 408, 48), "C x1.5"),
    # the ladder of the counts that matter (C columns and rows; A and B stay fine's)
    "CR x1.25": ((40, 140, 256, 60), "fine"),
    "CR x1.5": ((40, 140, 306, 72), "fine"),
    "CR x2": ((40, 140, 408, 96), "fine"),
}
OUT = os.path.join(ROOT, "benchmarks", "dynamic_resolution.json")
CACHE = os.path.join(ROOT, "out", "resolution")


def _cache(name, mode):
    return os.path.join(CACHE, f"{name.replace(' ', '_')}-{mode}.npz")


def parent_state(parent, mode, channel):
    """(U on `channel`, Re, omega): the parent's Hopf point moved to this mesh; for the
    parent "coarse", the coarse lower-branch steady state at fine's Hopf Re."""
    if parent == "coarse":
        re, omega = FINE_HOPF[mode]
        coarse = Channel("coarse")
        U = coarse.with_parameters(make_parameters(re=re, c_lambda=C_LAMBDA)).steady(branch="lower").U
        return transfer_state(coarse.model, channel.model, U), re, omega
    data = np.load(_cache(parent, mode))
    src = Channel("fine", counts=tuple(int(c) for c in data["counts"]))
    return transfer_state(src.model, channel.model, data["u"]), float(data["re"]), float(data["omega"])


def run(name, mode, lyapunov=False):
    counts, parent = VARIANTS[name]
    t0 = time.perf_counter()
    ch = Channel("fine", counts=counts)
    U, re0, omega0 = parent_state(parent, mode, ch)
    setup = time.perf_counter() - t0
    par = make_parameters(re=re0, c_lambda=C_LAMBDA)
    with Meter() as m:
        U = solve_steady(ch.model, par, U).x
        problem = ChannelProblem(ch, par, energy=False)
        h = hopf_newton(problem, U, re0, omega0)
        form = lyapunov_data(problem, h.u, h.p, h.omega, h.phi) if lyapunov else {}
    lu = lu_seconds(ch, h.u, par.replace(re=h.p))
    os.makedirs(CACHE, exist_ok=True)
    np.savez(_cache(name, mode), u=h.u, re=h.p, omega=h.omega, counts=np.array(counts))
    return {"name": name, "mode": mode, "counts": list(counts), "parent": parent,
            "dofs": int(ch.model.n), "triangles": int(ch.cmesh.n_triangles),
            "re": h.p, "omega": h.omega, "start": [re0, omega0], "newton_iterations": h.iterations,
            "y_min": float(ch.observables(h.u)["y_min"]), "setup_seconds": setup, **form, **m.row(lu)}


if __name__ == "__main__":
    names = [a for a in sys.argv[1:] if not a.startswith("--")]
    modes = [a.split("=")[1] for a in sys.argv[1:] if a.startswith("--mode=")] or list(FINE_HOPF)
    for name in names:
        for mode in modes:
            row = run(name, mode, lyapunov="--lyapunov" in sys.argv)
            rows = json.load(open(OUT)) if os.path.exists(OUT) else []
            rows = [r for r in rows if (r["name"], r["mode"]) != (name, mode)] + [row]
            with open(OUT, "w") as f:
                json.dump(rows, f, indent=1)
            print(f"{name:>10} {mode}: {row['dofs']:7d} dofs  Re {row['re']:.6f}  omega {row['omega']:.6f}  "
                  f"Newton {row['newton_iterations']}  " + (f"l1 {row['l1']:+.6e} ({row['criticality']})  " if "l1" in row else "")
                  + f"{row['seconds']:.0f} s  {row['lu_equivalents']:.1f} LU-eq "
                  f"(LU {row['lu_seconds']:.2f} s)", flush=True)
