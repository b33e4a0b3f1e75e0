"""Dynamics sensitivity study (issue 9, part 3): how the slow mode and the wall mode of the
steady states move with each modelling ingredient.  A measurement, nothing is tuned.

Cases (c_lambda, Re, branch): (1600, 199, upper), (1600, 216, lower), (500, 196, upper).
Variants:
  default          parallel outlet, new law, full B (docs/MODEL.md)
  traction-free    the traction-free outlet (its own steady state)
  old law          Cai & Luo's bending law (its own steady state)
  pointwise load   the beam load from the pointwise fluid stress at the beam's Gauss points
                   instead of the consistent reaction (FluidBeamModel(load="pointwise"); its
                   own steady state, Newton from the default one; no added mass in B)
  no ALE in B      B without the mesh-velocity block "uD" (which also removes the ALE part
                   of the added mass, since the beam rows hold the beam nodes' momentum rows)
  m = ...          wall mass (docs/MODEL.md "Optional wall effects"), default steady state
  c_d = ...        wall damping, default steady state
  tf, m = ...      wall mass with the traction-free outlet (case 1 only: the comparison with
                   docs/REFERENCE.md's quadratic-eigenproblem measurement)
Neither wall effect changes a steady state, so the m and c_d variants share the default one.
Eigenvalues: bifurc.stability.spectrum, nev 6, targets 0.1i and 1.2i by default (one near
each mode: the band (3.0, 4), targets 0, i, 2i, 3i, cost 160 s per solve on coarse on the
shared machine; --band selects it).
slow mode: the least damped eigenvalue with 0 <= Im mu < 0.5; wall mode: the least damped
pair with 0.5 <= Im mu < 2.5.  Sensitivity: d Re(mu) / d ingredient as the slope from the
default to the smallest value of m or c_d; for the switches, the change Delta Re(mu).

    python3 benchmarks/dynamics_sensitivity.py --levels coarse,medium --out dyn.json
    python3 benchmarks/dynamics_sensitivity.py --levels medium --variants "default,pointwise load"
"""
from __future__ import annotations

import argparse
import copy
import json
import time

import numpy as np

from bifurc import Channel
from bifurc.params import make_parameters
from bifurc.problem import ChannelProblem
from bifurc.reach import steady_at
from bifurc.stability import spectrum
from channel.effects import Blocks
from channel.model import Evaluation, FluidBeamModel
from channel.observables import Observer
from channel.steady import solve_steady

CASES = [(1600.0, 199.0, "upper"), (1600.0, 216.0, "lower"), (500.0, 196.0, "upper")]
MASSES = (0.01, 0.1, 1.0, 10.0)
DAMPINGS = (0.1, 1.0)
TARGETS = (0.1j, 1.2j)


class NoALEProblem(ChannelProblem):
    """The channel with the mesh-velocity (ALE) block left out of B (a study variant only)."""

    def mass(self, u, p):
        m, blocks = self.model, Blocks()
        m.effects["ale"].mass(Evaluation(m, u, None, self.par(p)), blocks)     # its B part alone
        return m.mass(u, self.par(p)) - m.scatter.matrix(m.scatter.data(blocks))


def extend(model, U):
    out = np.zeros(model.n)
    out[:len(U)] = U
    return out


def modes(sp):
    mu = sp.eigenvalues
    slow = [z for z in mu if 0 <= z.imag < 0.5]
    wall = [z for z in mu if 0.5 <= z.imag < 2.5]
    pick = lambda zs: complex(max(zs, key=lambda z: z.real)) if zs else None
    return pick(slow), pick(wall)


def measure(problem, U, par, backend, band):
    t = time.perf_counter()
    targets = None if band else TARGETS
    sp = spectrum(problem, U, par.re, nev=6, band=band or (3.0, 4), targets=targets, backend=backend)
    slow, wall = modes(sp)
    return {"slow": slow, "wall": wall, "seconds": time.perf_counter() - t,
            "eigenvalues": [complex(z) for z in sp.eigenvalues], "max_residual": float(np.max(sp.residuals))}


def pointwise_channel(ch):
    """The channel of `ch` with the pointwise-stress beam load (same mesh)."""
    pw = copy.copy(ch)
    pw.model = FluidBeamModel(ch.cmesh, load="pointwise")
    pw.observer = Observer(pw.model)
    return pw


def run_level(level, backend, log, band=None, cases=CASES, save=None, only=None):
    """only: the variant names to measure (None: all)."""
    ch, chm = Channel(level), Channel(level, wall_inertia=True)
    chp = pointwise_channel(ch) if only is None or "pointwise load" in only else None
    want = lambda name: only is None or name in only
    rows = []
    for c_lambda, re, branch in cases:
        base = make_parameters(re=re, c_lambda=c_lambda)
        steady = {}
        for key, par in (("default", base), ("traction-free", base.replace(outlet="traction-free")),
                         ("old law", base.replace(law="old"))):
            tf_mass = key == "traction-free" and any(want(f"tf, m = {m:g}") for m in MASSES)
            if not (want(key) or tf_mass):
                continue
            t = time.perf_counter()
            U, label, _ = steady_at(ch, par, branch)
            if label != branch:
                raise RuntimeError(f"{key}: reached the {label} branch, not {branch}")
            steady[key] = (U, par)
            log(f"{level} {c_lambda:g}/{re:g}/{branch} {key}: steady in {time.perf_counter() - t:.0f} s, "
                f"y_min {ch.observables(U)['y_min']:.4f}")
        variants = [(k, ChannelProblem(ch, par), U, par) for k, (U, par) in steady.items()]
        U0, _ = steady["default"]
        if chp is not None:
            t = time.perf_counter()
            Upw = solve_steady(chp.model, base, U0, tol=1e-9).x
            log(f"{level} {c_lambda:g}/{re:g}/{branch} pointwise load: steady in {time.perf_counter() - t:.0f} s, "
                f"y_min {chp.observables(Upw)['y_min']:.4f}, max |q - q_default| "
                f"{np.max(np.abs(Upw[ch.model.b_slice] - U0[ch.model.b_slice])):.2e}")
            variants.append(("pointwise load", ChannelProblem(chp, base), Upw, base))
        variants.append(("no ALE in B", NoALEProblem(ch, base), U0, base))
        for m in MASSES:
            par = base.replace(wall_mass=m)
            variants.append((f"m = {m:g}", ChannelProblem(chm, par), extend(chm.model, U0), par))
        for c in DAMPINGS:
            par = base.replace(wall_damping=c)
            variants.append((f"c_d = {c:g}", ChannelProblem(ch, par), U0, par))
        if (c_lambda, re) == (1600.0, 199.0) and "traction-free" in steady:
            Utf, ptf = steady["traction-free"]
            for m in MASSES:
                par = ptf.replace(wall_mass=m)
                variants.append((f"tf, m = {m:g}", ChannelProblem(chm, par), extend(chm.model, Utf), par))
        for name, problem, U, par in variants:
            if not want(name):
                continue
            r = measure(problem, U, par, backend, band)
            row = {"level": level, "c_lambda": c_lambda, "re": re, "branch": branch, "variant": name,
                   "dofs": int(problem.model.n), **r}
            rows.append(row)
            log(f"  {name:16s} slow {fmt(r['slow'])}  wall {fmt(r['wall'])}  ({r['seconds']:.1f} s)")
            if save:
                save(rows)
    return rows


def fmt(z):
    return "      none       " if z is None else f"{z.real:+.4f} {z.imag:+.4f}i"


def sensitivities(rows):
    """Per (level, case): Delta Re(mu_wall) of each switch, slope d Re(mu_wall)/dm and /dc_d."""
    out = []
    keyf = lambda r: (r["level"], r["c_lambda"], r["re"], r["branch"])
    for key in dict.fromkeys(keyf(r) for r in rows):
        by = {r["variant"]: r for r in rows if keyf(r) == key}
        w0 = by["default"]["wall"].real
        d = {"level": key[0], "c_lambda": key[1], "re": key[2], "branch": key[3], "wall_default": w0}
        for k in ("traction-free", "old law", "pointwise load", "no ALE in B"):
            if k in by:
                d[f"delta {k}"] = by[k]["wall"].real - w0
        if "m = 0.01" in by:
            d["dRe/dm (m 0->0.01)"] = (by["m = 0.01"]["wall"].real - w0) / 0.01
        if "c_d = 0.1" in by:
            d["dRe/dc_d (0->0.1)"] = (by["c_d = 0.1"]["wall"].real - w0) / 0.1
        out.append(d)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="coarse")
    ap.add_argument("--backend", default="arpack")
    ap.add_argument("--out", default="dynamics_sensitivity.json")
    ap.add_argument("--band", help="OMEGA_MAX,N: the stability band instead of the two targets")
    ap.add_argument("--cases", help="indices into CASES, e.g. 0,2 (default all)")
    ap.add_argument("--variants", help="comma-separated variant names to measure (default all; "
                    "the default is always computed: the others' reference)")
    args = ap.parse_args()
    only = None if args.variants is None else set(args.variants.split(",")) | {"default"}
    band = None if args.band is None else (float(args.band.split(",")[0]), int(args.band.split(",")[1]))
    cases = CASES if args.cases is None else [CASES[int(k)] for k in args.cases.split(",")]
    rows = []

    def save(new):
        done = rows + new
        try:
            sens = sensitivities(done)
        except KeyError:                      # a case not finished yet
            sens = None
        with open(args.out, "w") as f:
            json.dump({"rows": [{**r, **{k: None if r[k] is None else [r[k].real, r[k].imag]
                                         for k in ("slow", "wall")},
                                 "eigenvalues": [[z.real, z.imag] for z in r["eigenvalues"]]}
                                for r in done], "sensitivity": sens}, f, indent=1)
        return sens

    for level in args.levels.split(","):
        rows += run_level(level, args.backend, lambda s: print(s, flush=True), band, cases, save, only)
    sens = save([])
    print(f"\n{'level':7s} {'case':18s} {'variant':16s} {'slow mode':>20s} {'wall mode':>20s}")
    for r in rows:
        case = f"{r['c_lambda']:g}/{r['re']:g}/{r['branch']}"
        print(f"{r['level']:7s} {case:18s} {r['variant']:16s} {fmt(r['slow']):>20s} {fmt(r['wall']):>20s}")
    print("\nsensitivity of Re(mu_wall):")
    for d in sens:
        print("  " + ", ".join(f"{k} {v:+.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in d.items()))


if __name__ == "__main__":
    main()
