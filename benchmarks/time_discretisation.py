"""Time discretisation as a candidate for the missing Hopf point (issue 9, part 3).

The wall mode's growth rate measured by nonlinear time integration, against its eigenvalue mu
(the pencil (J, B) of the steady state) and against the scheme's own discrete rate.

Start: the steady state U_s plus a Re(v), v the wall mode's eigenvector scaled so that the
wall's vertical displacement at the beam node nearest the midpoint is real and positive in v,
a such that that perturbation is EPS (1e-4) times the largest steady wall displacement; the
start derivative a Re(mu v) (consistent to first order; only CN uses it).
Schemes (dt = 0.05 and 0.01, fixed steps, solvers/timestep.py):
  bdf1, bdf2    the integrator's BDF schemes (BDF2 starts with BDF1 substeps, module notes)
  cn            Crank-Nicolson in derivative form: Udot_{n+1} = 2 (U_{n+1} - U_n)/h - Udot_n
                and R(U_{n+1}, Udot_{n+1}) = 0 at every new time, so continuity and no-slip
                hold exactly at each t_n (theta = 1/2 on the differential part only)
  lagged bdf2   (also lagged bdf1, lagged cn on request) BDF2 with the fluid equations posed on the domain of the previous step: the
                spine map (mesh displacement D = S q_n) from the last accepted wall; the wall
                unknowns q_{n+1}, the mesh velocity w = S qdot_{n+1}, the no-slip rows u = C
                qdot_{n+1} and the beam equation stay implicit (LaggedGeometryDAE: the model's
                residual with geometry = U_n, its exact Jacobian without the mesh blocks)
Measurement: y(t) = the wall's vertical displacement at that node minus its steady value,
sampled every SAMPLE time units from T_SKIP to T_END; the matrix-pencil (Prony) fit of a sum
of damped exponentials gives the modes exp(sigma t) of the samples; the one with the largest
amplitude and 0.5 < omega < 2.5 is the measured wall mode.  Theory for the linear schemes:
the discrete rate log(z(mu dt))/dt with z the amplification factor (BDF2: principal root);
the lagged variant has none: the measurement is the result.

    python3 benchmarks/time_discretisation.py --level coarse --out benchmarks/time_discretisation.json
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from bifurc import Channel
from bifurc.cycles import ChannelDAE
from bifurc.params import make_parameters
from bifurc.problem import ChannelProblem
from bifurc.reach import steady_at
from bifurc.stability import spectrum
from solvers.timestep import integrate

CASES = [(1600.0, 199.0, "upper"), (1600.0, 216.0, "lower"), (500.0, 196.0, "upper")]
SCHEMES = ("lagged bdf2", "cn", "bdf1", "bdf2")       # the default run, in this order
EXTRA_SCHEMES = ("lagged bdf1", "lagged cn")           # on request (--schemes)
DTS = (0.05, 0.01)
EPS, T_END, T_SKIP, SAMPLE = 1e-4, 10.0, 1.0, 0.1


def discrete_rate(scheme, mu, h):
    """log(z)/h for the amplification factor z(mu h) of y' = mu y (BDF2: the principal root
    of (3/2 - mu h) z^2 - 2 z + 1/2 = 0)."""
    x = mu * h
    if scheme == "bdf1":
        z = 1 / (1 - x)
    elif scheme == "bdf2":
        z = (2 + np.sqrt(1 + 2 * x)) / (3 - 2 * x)
    elif scheme == "cn":
        z = (1 + x / 2) / (1 - x / 2)
    else:
        raise ValueError(f"no closed-form factor for scheme {scheme!r}")
    return complex(np.log(z) / h)


def matrix_pencil(y, dt, tol=1e-7, max_modes=10):
    """Modes of uniformly sampled y_k = sum_j c_j z_j^k: (rates log(z_j)/dt, amplitudes c_j),
    from the SVD-truncated Hankel matrix (modes with singular values above tol * largest)."""
    n = len(y)
    L = n // 3
    Y = np.array([y[i:i + L + 1] for i in range(n - L)])
    _, s, Vh = np.linalg.svd(Y, full_matrices=False)
    M = int(min(max_modes, np.sum(s > tol * s[0])))
    V = Vh[:M].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    Z = z[None, :] ** np.arange(n)[:, None]
    c = np.linalg.lstsq(Z, y.astype(complex), rcond=None)[0]
    return np.log(z.astype(complex)) / dt, c


def fit_damped_sinusoid(t, y, t_skip=T_SKIP, sample=None, band=(0.5, 2.5)):
    """Growth rate and frequency of the dominant damped oscillation of y(t) with band[0] <
    omega < band[1], from samples at the fixed-step grid points t >= t_skip (every `sample`
    time units; default every step).  Returns dict(growth, frequency, amplitude, modes)."""
    t, y = np.asarray(t), np.asarray(y)
    sel = t >= t_skip - 1e-12
    t, y = t[sel], y[sel]
    h = float(np.median(np.diff(t)))
    stride = 1 if sample is None else max(1, int(round(sample / h)))
    t, y = t[::stride], y[::stride]
    if np.max(np.abs(np.diff(t) - stride * h)) > 1e-6 * h:
        raise ValueError("the samples are not uniform (fixed steps needed)")
    rates, amps = matrix_pencil(y, stride * h)
    amps = amps * np.exp(rates * t[0])            # amplitudes at t = 0
    inband = [(abs(a), r) for r, a in zip(rates, amps) if band[0] < r.imag < band[1]]
    if not inband:
        raise ValueError(f"no mode with {band[0]} < omega < {band[1]} in the signal")
    a, r = max(inband)
    return {"growth": float(r.real), "frequency": float(r.imag), "amplitude": float(a),
            "modes": [[float(z.real), float(z.imag), float(abs(c))] for z, c in zip(rates, amps)]}


class LaggedGeometryDAE(ChannelDAE):
    """The channel DAE with the fluid on the previous step's domain (module notes)."""

    def __init__(self, channel, par, U0, observe_dof):
        super().__init__(channel, par)
        self.geometry, self.dof = U0.copy(), observe_dof

    def residual(self, U, Udot, p=None):
        return self.model.residual(U, Udot, self.par, geometry=self.geometry)

    def jacobian(self, U, Udot, p=None):
        return self.model.jacobian(U, Udot, self.par, geometry=self.geometry)

    def mass(self, U, p=None):
        return self.model.mass(U, self.par, geometry=self.geometry)

    def iteration_matrix(self, U, Udot, p, c):
        m, g = self.model, self.geometry
        return m.scatter.matrix(m.jacobian_data(U, Udot, self.par, g) + c * m.mass_data(U, self.par, g))

    def observe(self, t, U, Udot):
        # called by the integrator once per accepted step (and at t0): the next step's domain
        self.geometry = U.copy()
        return {"y": U[self.dof]}


class PlainDAE(ChannelDAE):
    def __init__(self, channel, par, observe_dof):
        super().__init__(channel, par)
        self.dof = observe_dof

    def observe(self, t, U, Udot):
        return {"y": U[self.dof]}


def midpoint_dof(model):
    """Index in U of the vertical displacement of the beam node nearest l = L/2."""
    k = int(np.argmin(np.abs(model.beam.nodes - model.cmesh.L / 2)))
    pos = np.flatnonzero(model.beam_free == 4 * k + 2)
    return model.b_slice.start + int(pos[0])


def wall_mode(channel, par, U):
    sp = spectrum(ChannelProblem(channel, par), U, par.re, nev=6, targets=(1.2j,), backend="arpack")
    cand = [k for k, z in enumerate(sp.eigenvalues) if 0.5 <= z.imag < 2.5]
    k = max(cand, key=lambda j: sp.eigenvalues[j].real)
    return complex(sp.eigenvalues[k]), sp.eigenvectors[:, k], sp


def run_case(level, c_lambda, re, branch, schemes, dts, log, save):
    ch = Channel(level)
    par = make_parameters(re=re, c_lambda=c_lambda)
    t = time.perf_counter()
    U_s, label, _ = steady_at(ch, par, branch)
    if label != branch:
        raise RuntimeError(f"reached the {label} branch, not {branch}")
    from channel.steady import solve_steady
    U_s = solve_steady(ch.model, par, U_s, tol=1e-12).x
    mu, v, _ = wall_mode(ch, par, U_s)
    dof = midpoint_dof(ch.model)
    v = v * np.conj(v[dof]) / abs(v[dof])             # real, positive at the observed dof
    qs = U_s[ch.model.b_slice]
    a = EPS * np.max(np.abs(qs)) / abs(v[dof])
    U0, Udot0 = U_s + a * v.real, a * (mu * v).real
    log(f"{level} {c_lambda:g}/{re:g}/{branch}: steady + eigen {time.perf_counter() - t:.0f} s, "
        f"wall mode {mu.real:+.5f} {mu.imag:+.5f}i, perturbation {a * abs(v[dof]):.2e}")
    rows = []
    for dt in dts:
        for scheme in schemes:
            t = time.perf_counter()
            if scheme.startswith("lagged"):
                dae, base = LaggedGeometryDAE(ch, par, U0, dof), scheme.split()[1]
            else:
                dae, base = PlainDAE(ch, par, dof), scheme
            r = integrate(dae, U0, 0.0, t_end=T_END, dt=dt, scheme=base, Udot0=Udot0,
                          newton_rtol=1e-12, newton_atol=1e-14, max_iterations=20)
            fit = fit_damped_sinusoid(r.series["t"], r.series["y"] - U_s[dof], T_SKIP, SAMPLE)
            theory = None if scheme.startswith("lagged") else discrete_rate(scheme, mu, dt)
            row = {"level": level, "c_lambda": c_lambda, "re": re, "branch": branch, "scheme": scheme,
                   "dt": dt, "eigenvalue": [mu.real, mu.imag], "measured": [fit["growth"], fit["frequency"]],
                   "theory": None if theory is None else [theory.real, theory.imag],
                   "modes": fit["modes"], "seconds": time.perf_counter() - t, "steps": r.stats.steps,
                   "newton_per_step": r.stats.newton_iterations / max(r.stats.steps, 1)}
            rows.append(row)
            th = "      (none)      " if theory is None else f"{theory.real:+.5f} {theory.imag:+.5f}i"
            log(f"  {scheme:12s} dt {dt:<5g} measured {fit['growth']:+.5f} {fit['frequency']:+.5f}i  "
                f"theory {th}  eigenvalue {mu.real:+.5f} {mu.imag:+.5f}i  ({row['seconds']:.0f} s)")
            save(rows)
    return rows


def markdown_table(rows):
    """The table of docs/results.md "Time discretisation": case x scheme x dt, measured vs the scheme's discrete rate and mu."""
    out = ["| case | scheme | dt | measured Re, Im | scheme's rate log(z)/dt | measured - rate | "
           "eigenvalue mu | measured - Re mu |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        m, e, th = r["measured"], r["eigenvalue"], r["theory"]
        case = f"{r['c_lambda']:g}/{r['re']:g}/{r['branch']}"
        ths = "(none)" if th is None else f"{th[0]:+.5f} {th[1]:+.5f}i"
        dth = "" if th is None else f"{m[0] - th[0]:+.1e}, {m[1] - th[1]:+.1e}"
        out.append(f"| {case} | {r['scheme']} | {r['dt']:g} | {m[0]:+.5f} {m[1]:+.5f}i | {ths} | {dth} | "
                   f"{e[0]:+.5f} {e[1]:+.5f}i | {m[0] - e[0]:+.5f} |")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", nargs="+", metavar="JSON", help="print the markdown table of these "
                    "result files and exit")
    ap.add_argument("--level", default="coarse")
    ap.add_argument("--cases", help="indices into CASES, e.g. 0,2 (default all)")
    ap.add_argument("--schemes", default=",".join(SCHEMES))
    ap.add_argument("--dts", default=",".join(map(str, DTS)))
    ap.add_argument("--out", default="time_discretisation.json")
    args = ap.parse_args()
    if args.table:
        rows = [r for path in args.table for r in json.load(open(path))["rows"]]
        rows.sort(key=lambda r: ([c[:2] for c in CASES].index((r["c_lambda"], r["re"])),
                                 -r["dt"], (SCHEMES + EXTRA_SCHEMES).index(r["scheme"])))
        print(markdown_table(rows))
        return
    cases = CASES if args.cases is None else [CASES[int(k)] for k in args.cases.split(",")]
    schemes = args.schemes.split(",")
    for s in schemes:
        if s not in SCHEMES + EXTRA_SCHEMES:
            raise SystemExit(f"--schemes: {s!r} is not one of {', '.join(SCHEMES + EXTRA_SCHEMES)}")
    dts = [float(x) for x in args.dts.split(",")]
    done = []

    def save(rows):
        with open(args.out, "w") as f:
            json.dump({"eps": EPS, "t_end": T_END, "t_skip": T_SKIP, "sample": SAMPLE,
                       "rows": done + rows}, f, indent=1)

    for c in cases:
        done += run_case(args.level, *c, schemes, dts, lambda s: print(s, flush=True), save)
    save([])


if __name__ == "__main__":
    main()
