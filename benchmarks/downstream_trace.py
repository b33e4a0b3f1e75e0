"""The lower branch of a long downstream section, point by point, to its first oscillatory
onsets (issue 24, item 2: Ld = 50).

benchmarks/downstream_length.py estimates each pair's onset from one scan and a fixed slope
d(Re mu)/dRe = 0.0017.  For Ld = 50 that failed: a pair at omega ~ 1.8 grows about ten
times faster than the family (Re mu -0.0131 at Re 643.6, about +0.13 near 650), so the
estimate overshot, and the steady Newton from a coarse state at 646 did not converge.  This
walks the branch instead: natural steps with a secant predictor from RE_START (the state
moved from the coarse lower branch there) to RE_STOP, the spectrum (block band solve,
omega 0 to OMEGA_MAX, strict strip |Re mu| <= 0.3, the real eigenvalue nearest 0 as well) at
every point from RE_SPECTRA on, and the Newton iterations of each step (a fold or steady
bifurcation would show as a real eigenvalue through 0 and slow Newton).  Each complex pair
whose real part changes sign between two points is relocated by Newton on the Hopf system
from the nearer point (bifurc.resolution.relocate_hopf).  Rows are written after every point.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/downstream_trace.py LD RE_START RE_SPECTRA RE_STOP STEP [OMEGA_MAX [LEVEL]]
Rows go to benchmarks/downstream_trace.json (a row of the same LD and spectra grid is replaced);
the states of the spectra points to out/downstream_trace/ (one .npy per Re), so that a
relocation can be redone without the walk (RELOCATE below).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/downstream_trace.py relocate LD RE OMEGA [RE OMEGA ...] [LEVEL]
relocates each Hopf point near (RE, OMEGA) from the stored state at the nearest stored Re and
writes it into the crossing of the row (same LD and level) whose estimate is nearest.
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

from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from bifurc.resolution import relocate_hopf  # noqa: E402
from channel.steady import solve_steady  # noqa: E402
from solvers.eigen_block import block_band  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
from downstream_length import C_LAMBDA, lower_state  # noqa: E402

OUT = os.path.join(ROOT, "benchmarks", "downstream_trace.json")
STATES = os.path.join(ROOT, "out", "downstream_trace")
STRIP, COARSE_STEP = 0.3, 10.0


def save(result):
    rows = json.load(open(OUT)) if os.path.exists(OUT) else []
    key = lambda r: (r["Ld"], r.get("grid"), r.get("level"))      # noqa: E731
    rows = [r for r in rows if key(r) != key(result)] + [result]
    with open(OUT, "w") as f:
        json.dump(rows, f, indent=1)


def spectrum_row(ch, par, U, omega_max):
    A, M = -ch.model.jacobian(U, None, par), ch.model.mass(U, par)
    r = block_band(A, M, omega_max, strip=STRIP, real_reach=1.0)
    mu = r.eigenvalues
    pairs = sorted([m for m in mu if m.imag > 1e-6], key=lambda z: -z.real)[:10]
    real = sorted([m.real for m in mu if abs(m.imag) <= 1e-6], key=abs)[:3]
    return [[float(m.real), float(m.imag)] for m in pairs], [float(x) for x in real]


def crossings(prev, row):
    """Pairs (matched by omega, nearest within 0.05) whose real part changes sign."""
    out = []
    for a in prev["pairs"]:
        b = min(row["pairs"], key=lambda m: abs(m[1] - a[1]), default=None)
        if b is not None and abs(b[1] - a[1]) < 0.05 and a[0] * b[0] < 0:
            s = a[0] / (a[0] - b[0])
            out.append({"re": prev["re"] + s * (row["re"] - prev["re"]), "omega": a[1] + s * (b[1] - a[1]),
                        "between": [prev["re"], row["re"]], "near": prev if s < 0.5 else row})
    return out


def state_path(level, Ld, re):
    return os.path.join(STATES, f"{level}_Ld{Ld:g}_re{re:.3f}.npy")


def relocate(Ld, re, omega, level="dynamic"):
    """The Hopf point near (re, omega) from the stored state nearest re; the result goes into
    the crossing of the JSON row (same Ld and level) whose estimate is nearest."""
    import glob
    ch = Channel(level, Ld=Ld)
    par = make_parameters(re=re, c_lambda=C_LAMBDA, outlet="parallel")
    stored = {float(f.rsplit("_re", 1)[1][:-4]): f for f in glob.glob(state_path(level, Ld, 0.0).replace("re0.000", "re*"))}
    near = min(stored, key=lambda r: abs(r - re))
    print(f"relocating near Re {re:g}, omega {omega:g} from the state at Re {near:g}", flush=True)
    t0 = time.perf_counter()
    h = relocate_hopf(ch, par.replace(re=near), np.load(stored[near]), re, omega, log=print)
    seconds = time.perf_counter() - t0
    if "lost" in h:
        print(f"lost: {h['lost']}", flush=True)
    else:
        print(f"Hopf Re {h['re']:.6f} omega {h['omega']:.7f} ({h['newton_iterations']} Newton, steps' noise "
              f"{h['newton_noise']:.1e}, {seconds:.0f} s)", flush=True)
    rows = json.load(open(OUT)) if os.path.exists(OUT) else []
    crossings = [(abs(c.get("estimate", [c["re"]])[0] - re) + abs(c.get("estimate", [0, c["omega"]])[1] - omega), c, r)
                 for r in rows if r["Ld"] == Ld and r.get("level") == ch.level for c in r["hopf"]]
    if crossings:
        _, c, row = min(crossings, key=lambda t: t[0])
        c.setdefault("estimate", [c["re"], c["omega"]])
        c.pop("lost", None)
        c.update(near=near, relocation_seconds=seconds)
        if "lost" in h:
            c["lost"] = h["lost"]
        else:
            c.update(re=float(h["re"]), omega=float(h["omega"]), newton_iterations=h["newton_iterations"],
                     newton_noise=float(h["newton_noise"]))
        save(row)
    return h


if __name__ == "__main__" and sys.argv[1] == "relocate":
    # relocate LD RE OMEGA [RE OMEGA ...] [LEVEL]
    args = sys.argv[2:]
    level = args.pop() if len(args) % 2 == 0 else "dynamic"
    for i in range(1, len(args), 2):
        relocate(float(args[0]), float(args[i]), float(args[i + 1]), level)
elif __name__ == "__main__":
    Ld, re0, re_spec, re1, step = (float(x) for x in sys.argv[1:6])
    omega_max = float(sys.argv[6]) if len(sys.argv) > 6 else 3.0
    level = sys.argv[7] if len(sys.argv) > 7 else "dynamic"          # coarse: a quick check of the script
    t0 = time.perf_counter()
    ch, par, U = lower_state(level, Ld, "parallel", re0)
    grid = list(np.arange(re0 + COARSE_STEP, re_spec, COARSE_STEP)) + list(np.arange(re_spec, re1 + 1e-9, step))
    result = {"Ld": Ld, "grid": [re_spec, re1, step], "level": ch.level, "dofs": int(ch.model.n), "counts": list(ch.cmesh.counts),
              "omega_max": omega_max, "strip": STRIP, "points": [], "hopf": []}
    states = {re0: U}
    prev_re, prev_U, re = re0, None, re0
    for target in grid:
        target = float(target)
        guess = U if prev_U is None else U + (U - prev_U) * (target - re) / (re - prev_re)
        sol = solve_steady(ch.model, par.replace(re=target), guess)
        prev_re, prev_U, re, U = re, U, target, sol.x
        row = {"re": re, "newton_iterations": sol.iterations,
               "newton_residuals": [h["residual"] for h in sol.history],
               "y_min": float(ch.observables(U)["y_min"]), "seconds": time.perf_counter() - t0}
        if re >= re_spec - 1e-9:
            states[re] = U
            os.makedirs(STATES, exist_ok=True)
            np.save(state_path(level, Ld, re), U)
            row["pairs"], row["real"] = spectrum_row(ch, par.replace(re=re), U, omega_max)
            lead = ", ".join(f"{m[0]:+.4f}{m[1]:+.4f}i" for m in row["pairs"][:4])
            print(f"Re {re:.3f}: {sol.iterations} Newton, y_min {row['y_min']:.5f}, real {row['real'][:2]}, "
                  f"pairs {lead} ({row['seconds']:.0f} s)", flush=True)
            done = [p for p in result["points"] if "pairs" in p]
            if done:
                result["hopf"] += [dict(c, near=c["near"]["re"]) for c in crossings(done[-1], row)]
        else:
            print(f"Re {re:.3f}: {sol.iterations} Newton, y_min {row['y_min']:.5f} ({row['seconds']:.0f} s)",
                  flush=True)
        result["points"].append(row)
        save(result)
    for c in result["hopf"]:            # relocate each crossing from the nearer point's state
        h = relocate_hopf(ch, par, states[c["near"]], c["re"], c["omega"], log=print)
        c["estimate"] = [c["re"], c["omega"]]
        if "lost" in h:
            c["lost"] = h["lost"]
        else:
            c.update(re=float(h["re"]), omega=float(h["omega"]), newton_iterations=h["newton_iterations"])
        print(f"Hopf between Re {c['between']}: {c.get('lost') or 'Re %.4f omega %.5f' % (c['re'], c['omega'])}",
              flush=True)
        result["seconds"] = time.perf_counter() - t0
        save(result)
