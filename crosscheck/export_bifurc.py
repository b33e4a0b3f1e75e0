"""bifurc side of the cross-check (runs in bifurc's own environment, /work/main/.venv).

    .venv/bin/python crosscheck/export_bifurc.py shape  --level coarse   # writes crosscheck/data/frozen_cl100_re490[_<level>].npz
    .venv/bin/python crosscheck/export_bifurc.py frozen --level coarse [--shape FILE]
    .venv/bin/python crosscheck/export_bifurc.py rigid  --level coarse
    .venv/bin/python crosscheck/export_bifurc.py p0     --level coarse

shape:  the c_lambda = 100 lower-branch steady state at Re 490 (full model), its wall as
        Hermite nodal data (l, x_b, y_b, dx_b/dl, dy_b/dl) plus a dense sample, and the
        full model's observables.  This file is the ONLY thing the pyoomph side reads.
frozen: that wall frozen as a rigid wall on bifurc's mesh `level` (channel/frozen.py):
        steady p_mid, p_upstream and the eigenvalues near i omega, omega 2.4 - 4.0.
rigid:  the rigid channel at Re 100 (Poiseuille, inlet pressure 4.8) and the same through
        the frozen-wall path with a flat wall.
p0:     step-2 statics: P0 and p_mid at (1600, 192.21, upper) and (1600, 212.0, lower).
Results: crosscheck/results/step1_<case>_bifurc_<level>.json (p0: step2_p0_bifurc_<level>.json)
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from channel.frozen import FrozenWall, beam_dofs_from_shape, shape_of  # noqa: E402
from channel.observables import wall_shape  # noqa: E402

DEFAULT_SHAPE = os.path.join(HERE, "data", "frozen_cl100_re490.npz")
TARGETS = [2.4j, 2.8j, 3.2j, 3.6j, 4.0j]


def _json(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(data, f, indent=1, default=lambda o: o.item() if isinstance(o, np.generic) else str(o))


def export_shape(level, re=490.0, c_lambda=100.0, branch="lower", out=None, log=print):
    t0 = time.perf_counter()
    ch = Channel(level)
    par = make_parameters(re=re, c_lambda=c_lambda)
    st = ch.with_parameters(par).steady(branch=branch, log=log)
    sh = shape_of(ch.model, st.U)
    l, xb, yb = wall_shape(ch.model.beam, sh["q"], per_element=16)
    obs = st.observables
    data = {k: sh[k] for k in ("l_nodes", "xb_nodes", "yb_nodes", "dxb_nodes", "dyb_nodes")}
    data.update(l=l, x_b=xb, y_b=yb, re=re, c_lambda=c_lambda, level=level, branch=st.branch,
                y_min=obs["y_min"], y_max=obs["y_max"], p_mid=obs["p_mid"], p_upstream=obs["p_upstream"],
                P=st.energy["P"], seconds=time.perf_counter() - t0)
    out = out or DEFAULT_SHAPE
    os.makedirs(os.path.dirname(out), exist_ok=True)
    np.savez(out, **data)
    log(f"wrote {out}: branch {st.branch}, y_min {obs['y_min']:.6f}, p_mid {obs['p_mid']:.6f}, "
        f"{time.perf_counter() - t0:.0f} s")
    return out


def load_shape(path):
    d = np.load(path)
    return {k: d[k] for k in d.files}


def frozen(level, shape_path, re=None, nev=8, backend="slepc", log=print):
    t0 = time.perf_counter()
    sh = load_shape(shape_path)
    re = float(sh["re"]) if re is None else re
    ch = Channel(level)
    q0 = beam_dofs_from_shape(ch.model, sh)
    fw = FrozenWall(ch.model, q0)
    par = make_parameters(re=re, c_lambda=float(sh["c_lambda"]))
    Uf, newton = fw.steady(par, log=log)
    U = fw.full(Uf)
    obs = ch.observables(U)
    t1 = time.perf_counter()
    try:
        r = fw.eigenvalues(Uf, par, TARGETS, nev=nev, backend=backend)
    except ImportError:
        backend = "arpack"
        r = fw.eigenvalues(Uf, par, TARGETS, nev=nev, backend=backend)
    ev = [[float(m.real), float(m.imag), float(s)] for m, s in zip(r.eigenvalues, r.scaled_residuals) if m.imag >= -1e-9]
    res = {"case": "frozen", "code": "bifurc", "level": level, "re": re, "shape_file": os.path.basename(shape_path),
           "shape_level": str(sh["level"]), "shape_y_min": float(sh["y_min"]), "ndof": int(fw.nf),
           "p_mid": obs["p_mid"], "p_upstream": obs["p_upstream"], "p_beam_start": obs["p_beam_start"],
           "p_beam_end": obs["p_beam_end"], "y_min": obs["y_min"], "newton_residual": newton.residual,
           "eigenvalues": ev, "backend": backend, "steady_s": t1 - t0, "eigen_s": time.perf_counter() - t1}
    res["total_s"] = time.perf_counter() - t0
    return res


def rigid(level, re=100.0):
    t0 = time.perf_counter()
    ch = Channel(level, beam="rigid")
    st = ch.with_parameters(make_parameters(re=re)).steady()
    res = {"case": "rigid", "code": "bifurc", "level": level, "re": re, "p_upstream": st.observables["p_upstream"],
           "p_mid": st.observables["p_mid"], "P_expected": 12 * 40 / re}
    che = Channel(level)
    fw = FrozenWall(che.model, np.zeros(che.model.nb))
    Uf, _ = fw.steady(make_parameters(re=re), re_steps=[re])
    res["frozen_flat_p_upstream"] = che.observables(fw.full(Uf))["p_upstream"]
    res["total_s"] = time.perf_counter() - t0
    return res


def p0(level):
    """Steady driving power P0 (published boundary form) and p_mid, c_lambda 1600: upper
    branch at Re 192.21, lower branch at Re 212.0 (the step-2 comparison)."""
    t0 = time.perf_counter()
    ch = Channel(level)
    res = {"case": "p0", "code": "bifurc", "level": level}
    for key, re, branch in (("upper_192.21", 192.21, "upper"), ("lower_212", 212.0, "lower")):
        st = ch.with_parameters(make_parameters(re=re, c_lambda=1600.0)).steady(branch=branch)
        res[key] = {"P": st.energy["P"], "P_reaction": st.energy["P_reaction"], "p_mid": st.observables["p_mid"],
                    "p_upstream": st.observables["p_upstream"], "y_min": st.observables["y_min"],
                    "y_max": st.observables["y_max"], "branch": st.branch}
    res["total_s"] = time.perf_counter() - t0
    return res


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("case", choices=["shape", "frozen", "rigid", "p0"])
    ap.add_argument("--level", default="coarse")
    ap.add_argument("--shape", default=DEFAULT_SHAPE)
    ap.add_argument("--out", default=None)
    ap.add_argument("--backend", default="slepc")
    a = ap.parse_args(argv)
    if a.case == "shape":
        export_shape(a.level, out=a.out or a.shape)
        return
    res = (frozen(a.level, a.shape, backend=a.backend) if a.case == "frozen"
           else rigid(a.level) if a.case == "rigid" else p0(a.level))
    step = "step2" if a.case == "p0" else "step1"
    out = a.out or os.path.join(HERE, "results", f"{step}_{a.case}_bifurc_{a.level}.json")
    _json(out, res)
    print({k: v for k, v in res.items() if k != "eigenvalues"})
    for e in res.get("eigenvalues", []):
        print(f"  mu = {e[0]:+.5f} {e[1]:+.5f}i   res {e[2]:.1e}")


if __name__ == "__main__":
    main()
