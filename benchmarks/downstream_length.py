"""Is the c_lambda = 100 Hopf family a property of the channel or of its truncation? (issue 24, item 2)

The family's equal frequency spacing (about 0.25) is the signature of global modes of the
downstream section C.  For Ld = 30, 40, 50 with the parallel outlet and Ld = 30 with the
traction-free outlet, on the resolved level (section C columns scaled with Ld, so the column
density is the level's: bifurc.channel.Channel(Ld=...)), this finds the first two Hopf
points of the lower branch: the spectrum (block band solve, omega 0-4.5) at RE_SCAN, each
pair's onset estimated from its growth rate with the measured slope d(Re mu)/dRe = 0.0017,
the two lowest estimates relocated by Newton on the Hopf system from the steady state at
the estimate.  Every state starts from the coarse lower branch of the same geometry, moved
to the level (channel.transfer).  A measurement; nothing is tuned.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/downstream_length.py LEVEL CONFIG [CONFIG ...]
        CONFIG: 30, 40, 50 (parallel outlet) or 30tf (traction-free), optionally @RE: scan
        there instead of at RE_SCAN (40@600: where benchmarks/downstream_scan.py put the
        Ld = 40 pairs next to the axis)
Rows go to benchmarks/downstream_length.json (those of the configs run are replaced).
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
from bifurc.problem import ChannelProblem  # noqa: E402
from bifurc.resolution import relocate_hopf  # noqa: E402
from bifurc.stability import spectrum  # noqa: E402
from channel.steady import solve_steady  # noqa: E402
from channel.transfer import transfer_state  # noqa: E402

C_LAMBDA, RE_SCAN, SLOPE, BAND = 100.0, 485.0, 0.0017, (4.5, 4)
OUT = os.path.join(ROOT, "benchmarks", "downstream_length.json")


def config(name):
    """(Ld, outlet, scan Re) of a CONFIG."""
    name, _, at = name.partition("@")
    return (float(name.rstrip("tf")), "traction-free" if name.endswith("tf") else "parallel",
            float(at) if at else RE_SCAN)


def lower_state(level, Ld, outlet, re):
    coarse = Channel("coarse", Ld=Ld)
    ch = Channel(level, Ld=Ld)
    par = make_parameters(re=re, c_lambda=C_LAMBDA, outlet=outlet)
    U = coarse.with_parameters(par).steady(branch="lower").U
    return ch, par, solve_steady(ch.model, par, transfer_state(coarse.model, ch.model, U)).x


def save(row):
    rows = json.load(open(OUT)) if os.path.exists(OUT) else []
    rows = [r for r in rows if (r["config"], r["level"]) != (row["config"], row["level"])] + [row]
    with open(OUT, "w") as f:
        json.dump(rows, f, indent=1)


def run(level, name):
    Ld, outlet, re_scan = config(name)
    t0 = time.perf_counter()
    ch, par, U = lower_state(level, Ld, outlet, re_scan)
    scans = []
    for _ in range(3):              # rescan near the first onset when it lies far from the scan
        p = par.replace(re=re_scan)
        sp = spectrum(ChannelProblem(ch, p), U, re_scan, band=BAND, strategy="block_strip")
        pairs = [m for m in sp.complex_pairs() if m.imag > 1.5 and m.real > -0.15]
        estimates = sorted((re_scan - m.real / SLOPE, m) for m in pairs)
        scans.append({"re": re_scan, "pairs": [[float(m.real), float(m.imag)] for m in pairs]})
        if not estimates or abs(estimates[0][0] - re_scan) <= 15.0:
            break
        target = float(np.clip(estimates[0][0], re_scan - 150, re_scan + 150))
        for re in np.linspace(re_scan, target, int(abs(target - re_scan) // 10) + 2)[1:]:
            U = solve_steady(ch.model, par.replace(re=float(re)), U).x      # natural steps of <= 10
        re_scan = target
    par = par.replace(re=re_scan)
    found = []
    partial = {"config": name, "Ld": Ld, "outlet": outlet, "level": ch.level, "dofs": int(ch.model.n),
               "scans": scans, "partial": "the scans; the Hopf relocations had not finished"}
    save(partial)           # an hour of scanning survives a failed relocation
    for re_est, m in estimates:
        if len(found) == 2:
            break
        p = par.replace(re=float(re_est))
        V = solve_steady(ch.model, p, U).x
        h = relocate_hopf(ch, p, V, float(re_est), float(m.imag))
        if "lost" not in h and all(abs(h["omega"] - f["omega"]) > 1e-3 for f in found):
            found.append({"re": h["re"], "omega": h["omega"], "scan_eigenvalue": [m.real, m.imag]})
    found.sort(key=lambda f: f["re"])
    spacing = np.diff(sorted(m.imag for m in pairs)).tolist()
    return {"config": name, "Ld": Ld, "outlet": outlet, "level": ch.level, "dofs": int(ch.model.n),
            "counts": list(ch.cmesh.counts), "scan_re": re_scan, "scans": scans,
            "scan_pairs": [[float(m.real), float(m.imag)] for m in sorted(pairs, key=lambda z: z.imag)],
            "omega_spacing": spacing, "hopf": found, "seconds": time.perf_counter() - t0}


if __name__ == "__main__":
    level, names = sys.argv[1], sys.argv[2:]
    for name in names:
        row = run(level, name)
        save(row)
        print(f"{name}: {row['dofs']} dofs, Hopf " + ", ".join(f"Re {h['re']:.4f} omega {h['omega']:.5f}"
              for h in row["hopf"]) + f"; spacing {np.round(row['omega_spacing'], 3).tolist()}; "
              f"{row['seconds']:.0f} s", flush=True)
