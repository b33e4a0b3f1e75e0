"""Which mode does a `bifurc cycle --start hopf` run show?  (issue 24, item 6)

Fits x(t) = c + a exp(s t) cos(w t + phase) by least squares to observables of a cycle
file over t >= T_SKIP, and compares (s, w) with the start eigenvalue mu (the file's meta)
as the BDF2 map of step dt sees it: z the principal root of (3/2 - mu dt) z^2 - 2 z + 1/2
= 0, mu_h = log(z) / dt.  The rms misfit (relative to the fitted amplitude) says whether
the signal is the one mode or noise.

    .venv/bin/python benchmarks/cycle_mode_fit.py CYCLE.npz [SIGNAL ...]
        default signals: p_mid, p_upstream, W_outlet, y_min and the wall sample of largest range
"""
import json
import sys

import numpy as np
from scipy.optimize import least_squares

T_SKIP = 0.5


def bdf2_eigenvalue(mu, dt):
    z = np.roots([1.5 - mu * dt, -2.0, 0.5])
    return complex(np.log(z[np.argmax(np.abs(z))]) / dt)


def fit(t, x, omega):
    """(growth, omega, rms misfit / amplitude) of the damped cosine nearest omega."""
    m = t >= T_SKIP
    t, x = t[m], x[m]
    scale = max(np.ptp(x), 1e-300)

    def model(q):
        c, a, s, w, ph = q
        return c + a * np.exp(s * t) * np.cos(w * t + ph)
    best = min((least_squares(lambda q: (model(q) - x) / scale, [x.mean(), scale / 2, 0.0, omega, ph])
                for ph in np.linspace(0, 2 * np.pi, 8, endpoint=False)), key=lambda r: r.cost)
    c, a, s, w, ph = best.x
    return float(s), float(w), float(np.sqrt(np.mean((model(best.x) - x) ** 2)) / max(abs(a), 1e-300))


if __name__ == "__main__":
    path = sys.argv[1]
    data = np.load(path, allow_pickle=True)
    meta = json.load(open(f"{path}.meta.json"))
    mu = complex(*meta["start_eigenvalue"])
    dt = float(meta["dt"])
    mu_h = bdf2_eigenvalue(mu, dt)
    t = data["series:t"]
    walls = [k[7:] for k in data.files if k.startswith("series:wall_")]
    names = sys.argv[2:] or ["p_mid", "p_upstream", "W_outlet", "y_min",
                             max(walls, key=lambda n: np.ptp(data["series:" + n][t >= T_SKIP]))]
    print(f"start eigenvalue {mu.real:+.6f} {mu.imag:+.6f}i; BDF2 at dt = {dt:g}: "
          f"{mu_h.real:+.6f} {mu_h.imag:+.6f}i (period {2 * np.pi / mu_h.imag:.5f})")
    rows = []
    for n in names:
        x = data["series:" + n]
        s, w, misfit = fit(t, x, mu.imag)
        rows.append({"signal": n, "range": float(np.ptp(x[t >= T_SKIP])), "growth": s, "omega": w,
                     "misfit": misfit})
        print(f"  {n:10s} range {rows[-1]['range']:.3e}  growth {s:+.5f}  omega {w:.5f}  "
              f"rms misfit {misfit:.1e} of the amplitude")
    print(json.dumps({"start_eigenvalue": [mu.real, mu.imag], "bdf2": [mu_h.real, mu_h.imag], "dt": dt,
                      "fits": rows}))
