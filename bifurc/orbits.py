"""Limit cycles of the channel as objects: the channel DAE in the periodic-orbit interface of
solvers/orbits.py (R(u, udot, p) = B(u) udot + F(u, p), p = Re or c_lambda), a Hopf start from
the steady state's leading complex eigenpair, and a summary (period, p_mid amplitude,
multipliers, cost in LU equivalents).  All quantities are dimensionless (docs/MODEL.md).
"""
from __future__ import annotations

import time

import numpy as np

from channel.steady import solve_steady
from continuation.normalform import first_lyapunov
from solvers import linear
from solvers.map_hopf import discrete_growth_rate, map_hopf_parameter
from solvers.newton_picard import NewtonPicard, spectral_subspace
from solvers.orbit_events import write_npz_atomic
from solvers.orbit_family import HopfPoint, continue_orbits, cycle_from_hopf, normalised_eigenvector
from solvers.orbits import solve_orbit

from .crossings import hopf_newton
from .cycles import ChannelDAE, WALL_SAMPLES, period_average
from .problem import ChannelProblem, PARAMETERS
from .stability import spectrum
from .storage import json_ready


__all__ = ["ChannelOrbitProblem", "hopf_point_from_spectrum", "orbit_cost", "channel_cycle_from_hopf",
           "channel_orbit", "channel_family", "orbit_series", "orbit_energy", "describe_orbit",
           "steady_near", "map_hopf_state", "measure_lu", "save_orbits", "grow_from_hopf", "family_checkpoint_path",
           "load_orbit_file"]


class ChannelOrbitProblem:
    """The channel model at `par` with `name` (re or c_lambda) = p, as a periodic-orbit problem.
    B(u) = model.mass(u, par) includes the wall terms c_d M_b and m M_b of par (wall_damping,
    wall_mass; docs/MODEL.md "Optional wall effects"); it does not depend on the orbit parameter
    (re, c_lambda, p_e or T), so dR/dp is the parameter derivative of R at the given udot."""

    def __init__(self, channel, par, name="re"):
        if name not in PARAMETERS:
            raise ValueError(f"orbit parameter must be one of {PARAMETERS}, got {name!r}")
        self.channel, self.model, self.base, self.name = channel, channel.model, par, name

    def par(self, p):
        return self.base.replace(**{self.name: float(p)})

    def residual(self, u, udot, p):
        return self.model.residual(u, udot, self.par(p))

    def jacobian(self, u, udot, p):
        return self.model.jacobian(u, udot, self.par(p))

    def mass(self, u, p):
        return self.model.mass(u, self.par(p))

    def parameter_derivative(self, u, udot, p):
        return self.model.dparam(u, udot, self.par(p), self.name)

    def factorize(self, A):
        # SuperLU: a period map keeps N + 2 factorisations alive at once; PARDISO holds at most
        # 4 per pattern handle, so ~N/4 handles with their own analyses were created (measured:
        # 9.9 GB resident on coarse, N = 80, against 23 MB per SuperLU factor, 0.38 s vs 0.29 s)
        return linear.factorize(A, backend="superlu")


def hopf_point_from_spectrum(U, p, sp, omega=None):
    """HopfPoint from a steady state near a Hopf point and its EigenSolve (bifurc.stability):
    the complex eigenvalue (Im > 0) with the largest real part, or with omega (> 0) the one
    whose imaginary part is nearest omega (within 10 %, else ValueError), and its eigenvector.
    The state need not be exactly at the Hopf point: cycle_from_hopf solves for p."""
    pairs = np.where(sp.eigenvalues.imag > 1e-8 * (1 + np.abs(sp.eigenvalues)))[0]
    if pairs.size == 0:
        raise ValueError("the spectrum has no complex eigenvalue: no Hopf point near this state")
    if omega is not None and not omega > 0:
        raise ValueError(f"omega must be > 0 (got {omega!r})")
    lam = sp.eigenvalues[pairs]
    k = pairs[np.argmax(lam.real) if omega is None else np.argmin(np.abs(lam.imag - omega))]
    lam = sp.eigenvalues[k]
    if omega is not None and abs(lam.imag - omega) > 0.1 * omega:
        # e.g. --omega 3.4 on medium with the default band (targets up to 2): the nearest
        # computed pair was 2.399i, a different mode, and the start went on silently
        raise ValueError(f"no computed eigenvalue near i omega = {omega}i (nearest {lam:.4f}): "
                         f"widen the band (--band) to reach it")
    return HopfPoint(u=np.asarray(U, dtype=float), p=float(p), omega=float(lam.imag),
                     phi=np.asarray(sp.eigenvectors[:, k])), lam


def map_hopf_state(channel, par, U, sp, lam, N, band, log=None):
    """(U_h, par_h, sp_h, lam_h, history): the steady state, parameters, spectrum and critical
    eigenvalue at the N-step period map's Hopf point in Re (solvers.map_hopf.map_hopf_parameter,
    secant from par.re, first step 1e-3 Re, stopped after a step <= 1e-6 Re), from the steady
    state U at par.re, its spectrum sp and the mode lam in it; at each Re the steady state by Newton from the last
    one and the spectrum (ARPACK, band) with the eigenvalue nearest the last one's frequency.
    The returned state is the last evaluated, the start's base (the cycles' amplitudes are
    measured from it);
    history: (Re, eigenvalue, map growth rate) of every evaluation."""
    at = {float(par.re): (U, par, sp, complex(lam))}
    last = [U, complex(lam)]

    def eigenvalue_at(re):
        if re not in at:
            p = par.replace(re=float(re))
            V = steady_near(channel, p, last[0])
            sp = spectrum(ChannelProblem(channel, p), V, p.re, band=band, backend="arpack")
            _, l = hopf_point_from_spectrum(V, p.re, sp, last[1].imag)
            at[re] = (V, p, sp, complex(l))
            last[:] = [V, complex(l)]
            if log:
                log(f"  Re = {re:.6f}: eigenvalue {l.real:+.6f} {l.imag:+.6f}i")
        return at[re][3]
    re_h, history = map_hopf_parameter(eigenvalue_at, par.re, 1e-3 * par.re, N, tol=1e-6 * abs(par.re))
    V, p, sp, l = at[re_h]
    return V, p, sp, l, history


def orbit_cost(stats, seconds=None, since=None):
    """Cost counts of solvers.orbits.OrbitStats (minus the snapshot `since`, a dict of the
    same): factorisations (LU equivalents), solves (calls; block_columns: their right-hand
    sides), GMRES and Picard iterations, period maps, products."""
    d = vars(stats)
    since = since or {}
    out = {k: int(d.get(k, 0) - since.get(k, 0)) for k in (
        "factorizations", "solves", "block_columns", "gmres_iterations", "picard_iterations",
        "period_maps", "jacobian_products", "newton_iterations", "multiplier_fallbacks")}
    out["lu_equivalents"] = out.pop("factorizations")
    out["seconds"] = seconds
    return out


def channel_cycle_from_hopf(problem, U, p, sp, N=100, amplitude=1e-2, tol=1e-8, omega=None,
                            normal_form=None, **options):
    """The cycle of amplitude `amplitude` (in the eigenvector's 2-norm-1 scale) from the Hopf
    point near (U, p) (its eigenvalue: hopf_point_from_spectrum with omega), with p free;
    returns (HopfStart, eigenvalue, seconds). normal_form: the equations' HopfNormalForm
    (hopf_normal_form), whose second-order cycle, moved to this base, starts each orbit."""
    hopf, lam = hopf_point_from_spectrum(U, p, sp, omega)
    t0 = time.perf_counter()
    predict = None if normal_form is None else normal_form_guess(normal_form, hopf, lam, N)
    if options.get("method") == "newton-picard" and options.get("subspace") is None:
        # the first basis from the steady eigenvectors (the cycle is small): multipliers and
        # splitting start near the dominant subspace instead of from a random block
        opts = options.get("newton_picard") or NewtonPicard()
        options["subspace"] = spectral_subspace(sp.eigenvalues, sp.eigenvectors, 2 * np.pi / lam.imag,
                                                opts.rho, opts.max_dim)
    start = cycle_from_hopf(problem, hopf, N=N, amplitude=amplitude, tol=tol, predict=predict,
                            factorize=problem.factorize, dense_limit=0, **options)
    return start, lam, time.perf_counter() - t0


def hopf_normal_form(channel, par, U, omega):
    """(HopfNormalForm, HopfNewton) of the equations' Hopf point nearest the steady state U at
    par (Newton on the Hopf system in Re from the pair near i omega, then
    continuation.normalform.first_lyapunov: about ten LUs in all)."""
    problem = ChannelProblem(channel, par, energy=False)
    h = hopf_newton(problem, U, par.re, omega)
    return first_lyapunov(problem, h.u, h.p, h.omega, q=h.phi), h


def normal_form_guess(nf, hopf, lam, N):
    """predict(A, phi) -> (U0, T, p) for cycle_from_hopf: the normal form's cycle (offsets in
    state, Re and frequency from the equations' Hopf point) added to the start's base `hopf`
    (the period map's Hopf point: its state, Re, and the N-step map's period of the mode lam
    there, solvers.map_hopf), so the base's O(h^2) shift is kept and only the cycle's growth
    comes from the normal form."""
    _, T_base = discrete_growth_rate(lam, N)
    u = np.asarray(hopf.u, dtype=float)

    def predict(A, phi):
        c = nf.cycle(A, phi)
        return u + c["u_offset"], 2 * np.pi / (2 * np.pi / T_base + c["omega"] - nf.omega), hopf.p + c["p_offset"]
    return predict


def channel_orbit(problem, U0, T, p, N=100, tol=1e-8, **options):
    """A cycle at fixed p from the guess (U0, T)."""
    return solve_orbit(problem, U0, T, p, N, tol=tol, factorize=problem.factorize, dense_limit=0, **options)


def grow_from_hopf(problem, hopf, U0, T, points, target, N, tol=1e-8, dense_limit=0, **options):
    """Cycles at amplitudes 2A, 4A, ... (the last one `target`) along the branch from a Hopf
    point, with the start's constraints (solvers.orbit_family.cycle_from_hopf: <U0 - u_H, e> =
    A, phase <U0 - u_H, Im phi> = 0, p free).  Near the Hopf point the family is a parabola
    p - p_0 = a A^2, along which steps in p predict badly (the tangent is almost all
    amplitude); so each guess is the previous cycle (U0, T) scaled about u_H, with p from the
    quadratic law through the last two (A, p) in `points` (the Hopf start's two).  Yields
    (A, Orbit); dense_limit and options go to solve_orbit (0: sparse LU, the channel's)."""
    phi, u = normalised_eigenvector(hopf.phi), np.asarray(hopf.u, dtype=float)
    e = phi.real / (phi.real @ phi.real)
    points = list(points)
    A_prev = points[-1][0]
    A_now = float(e @ (np.asarray(U0) - u))
    if A_now < 0:                  # an eigenvector of the other sign (a new eigen solve)
        phi, e, A_now = -phi, -e, -A_now
    if abs(A_now - A_prev) > 1e-6 * A_prev:
        raise ValueError(f"the start cycle has amplitude {A_now:.6g} along this eigenvector, not "
                         f"{A_prev:.6g}: another Hopf point or eigenvector")
    while A_prev < target:
        A = min(2 * A_prev, target)
        (a1, p1), (a2, p2) = points[-2:]
        p = p2 + (p2 - p1) * (A ** 2 - a2 ** 2) / (a2 ** 2 - a1 ** 2)
        o = solve_orbit(problem, u + (A / A_prev) * (np.asarray(U0) - u), T, p, N, phase=(u, -phi.imag),
                        constraint=(e, 0.0, 0.0, A + e @ u), tol=tol, factorize=problem.factorize,
                        dense_limit=dense_limit, **options)
        yield A, o
        points.append((A, float(o.p)))
        A_prev, U0, T = A, o.U0, o.T


def channel_family(problem, orbit, p_end, ds=0.5, **options):
    """The cycle family from `orbit` to p = p_end (pseudo-arclength, solvers/orbit_family)."""
    return continue_orbits(problem, orbit, p_end=p_end, ds=ds, ds_min=1e-3, ds_max=4 * ds,
                           factorize=problem.factorize, dense_limit=0, **options)


# --- what a converged orbit tells: the cycle table's rows over one period, energy averages --

ENERGY_AVERAGES = ("P", "F", "D", "P_reaction", "F_volume", "W_outlet")


def orbit_series(channel, par, trajectory):
    """The rows `bifurc cycle` records (bifurc.cycles.ChannelDAE.observe: observables, energy
    rates, stored energies, wall samples) at the N + k + 1 states of one period of a
    trajectory, as arrays, with "t".  Udot at t = 0 is the BDF2 derivative at t = T (the same
    state on a converged orbit)."""
    dae = ChannelDAE(channel, par)
    udots = [trajectory.udot_end] + list(trajectory.udots)
    rows = [{"t": t, **dae.observe(t, U, Ud)} for t, U, Ud in
            zip(trajectory.times, trajectory.states, udots)]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def steady_near(channel, par, guess, tol=1e-9):
    """The steady state at par by Newton from `guess` (a steady state of the same branch)."""
    return solve_steady(channel.model, par, guess, tol=tol).x


def orbit_energy(channel, par, series, T, U_steady):
    """Period averages over [0, T] of the energy rates (bifurc.cycles.period_average, the
    trapezoid `bifurc cycle` uses), the steady values at the same parameters and the excess
    average - steady (docs/MODEL.md "Energy budget"); plus the consistent balance of the averages
    (P_r + F_vol + W_outlet - D) / D, which vanishes up to the O(h^2) time error because the
    stored energies are periodic, the same in the published forms (P + F - D) / D and for the
    excess (P_x + F_x - D_x) / P_x (docs/MODEL.md: a few % in the published forms), and
    max |imbalance_consistent| over the period."""
    e = channel.energy(U_steady, par)
    steady = {k: float(e[k]) for k in ENERGY_AVERAGES}
    avg = {k: period_average(series["t"], series[k], 0.0, T) for k in ENERGY_AVERAGES}
    x = {k: avg[k] - steady[k] for k in avg}
    return {"steady": steady, "average": avg, "excess": x,
            "average_balance": (avg["P_reaction"] + avg["F_volume"] + avg["W_outlet"] - avg["D"]) / avg["D"],
            "average_balance_published": (avg["P"] + avg["F"] - avg["D"]) / avg["D"],
            "excess_balance_published": (x["P"] + x["F"] - x["D"]) / x["P"] if x["P"] else None,
            "imbalance_consistent_max": float(np.max(np.abs(series["imbalance_consistent"])))}


def describe_orbit(channel, par, trajectory, multipliers, U_steady, n_multipliers=None):
    """One row of the orbit table: Re (or the orbit parameter), T, p_mid mean and amplitude
    ((max - min)/2 over the states, as `bifurc cycle`), leading multipliers (modulus
    descending; the first n_multipliers, default all computed), their number and smallest
    modulus (all with a larger modulus are known), trivial-multiplier error, stability,
    energy (orbit_energy); and the series."""
    s = orbit_series(channel, par, trajectory)
    mu = np.asarray(multipliers if multipliers is not None else [])
    i1 = int(np.argmin(np.abs(mu - 1))) if mu.size else None
    rest = np.delete(mu, i1) if mu.size else mu
    row = {"p": float(trajectory.p), "T": float(trajectory.T), "N": int(trajectory.N),
           "closure": float(np.max(np.abs(trajectory.U_end - trajectory.states[0]))),
           "p_mid_mean": period_average(s["t"], s["p_mid"], 0.0, trajectory.T),
           "p_mid_amplitude": float(np.ptp(s["p_mid"]) / 2),
           "steady_p_mid": float(channel.observables(U_steady)["p_mid"]),
           "multipliers": [{"real": float(z.real), "imag": float(z.imag), "abs": float(abs(z))}
                           for z in mu[:n_multipliers]],
           "n_multipliers": int(mu.size), "smallest_multiplier_abs": float(np.min(np.abs(mu))) if mu.size else None,
           "trivial_error": None if i1 is None else float(abs(mu[i1] - 1)),
           "stable": None if i1 is None else bool(np.all(np.abs(rest) < 1)),
           "energy": orbit_energy(channel, par, s, trajectory.T, U_steady)}
    return row, s


def measure_lu(problem, U, p, N, repeats=1):
    """Wall time of one factorisation of the step matrix J + (alpha/h) B at (U, p) (h = T/N,
    T from the eigenvalue; BDF2 alpha = 3/2) and of one solve with it: the unit of the cost
    in LU equivalents, measured in the same run."""
    J, B = problem.jacobian(U, np.zeros_like(U), p), problem.mass(U, p)
    A = (J + 1.5 * N * B).tocsr()
    t0 = time.perf_counter()
    for _ in range(repeats):
        lu = problem.factorize(A)
    t1 = time.perf_counter()
    lu.solve(np.ones(A.shape[0]))
    t2 = time.perf_counter()
    return {"lu_seconds": (t1 - t0) / repeats, "solve_seconds": t2 - t1, "n": int(A.shape[0]),
            "backend": "superlu"}


TRACE_KEYS = ("t", "p_mid", "p_beam_start", "p_beam_end", "p_upstream", "y_min", "y_max")


def save_orbits(path, channel, rows, series, U0s, steady_walls, meta):
    """npz of an orbit run (kind "orbit"): per orbit i the table columns (p, T, multipliers),
    the traces over one period (TRACE_KEYS, (n_orbits, N + k + 1)), the wall y_b at
    WALL_SAMPLES material points (n_orbits, N + k + 1, WALL_SAMPLES), the steady wall at the
    same p, the state U0; meta: the JSON summary as text.  Written atomically (a run killed
    while writing leaves the previous file); path gets .npz appended if it has no such ending."""
    import json
    import os
    k = max(len(r["multipliers"]) for r in rows)
    mu = np.full((len(rows), k), np.nan + 0j)
    for i, r in enumerate(rows):
        mu[i, :len(r["multipliers"])] = [m["real"] + 1j * m["imag"] for m in r["multipliers"]]
    walls = np.array([[s[f"wall_{j:03d}"] for j in range(WALL_SAMPLES)] for s in series]).transpose(0, 2, 1)
    path = os.fspath(path)
    path = path if path.endswith(".npz") else path + ".npz"
    write_npz_atomic(path, kind="orbit", p=[r["p"] for r in rows], T=[r["T"] for r in rows],
                     multipliers=mu, wall=walls, steady_wall=np.array(steady_walls),
                     l=np.linspace(0, channel.cmesh.L, WALL_SAMPLES), U0=np.array(U0s),
                     steady_p_mid=[r["steady_p_mid"] for r in rows], meta=json.dumps(json_ready(meta)),
                     **{k: np.array([s[k] for s in series]) for k in TRACE_KEYS})
    return path


def family_checkpoint_path(out):
    """The family checkpoint beside the orbit file `out`: o.npz -> o.family.npz."""
    out = str(out)
    return (out[:-4] if out.endswith(".npz") else out) + ".family.npz"


def load_orbit_file(path, n_orbits):
    """(meta, series, U0s, steady walls) of the first n_orbits orbits of a save_orbits file, as
    save_orbits takes them back (series: the TRACE_KEYS and wall samples it writes); ValueError
    if the file has fewer."""
    import json
    with np.load(path, allow_pickle=False) as f:
        meta = json.loads(str(f["meta"]))
        if str(f["kind"]) != "orbit" or len(f["p"]) < n_orbits or len(meta["orbits"]) < n_orbits:
            raise ValueError(f"{path} holds {len(f['p'])} orbits, its family checkpoint {n_orbits}")
        series = [{**{k: f[k][i] for k in TRACE_KEYS},
                   **{f"wall_{j:03d}": f["wall"][i, :, j] for j in range(WALL_SAMPLES)}} for i in range(n_orbits)]
        U0s, walls = list(f["U0"][:n_orbits]), list(f["steady_wall"][:n_orbits])
    meta["orbits"] = meta["orbits"][:n_orbits]
    return meta, series, U0s, walls
