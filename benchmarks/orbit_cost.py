"""Cost of a converged channel orbit (issue 11) against the time integration that reaches the
same cycle, in LU equivalents of the step matrix measured in the same run.

    OMP_NUM_THREADS=1 python benchmarks/orbit_cost.py ORBIT.npz [INDEX] [PERIODS]

ORBIT.npz: an orbit file of `bifurc orbit --out` (its JSON summary holds each orbit's counts:
factorisations = LU equivalents, solves, GMRES iterations, seconds).  For orbit INDEX
(default: the last stable one) this
 1. times one LU of the step matrix J + (3/2)(N/T) B at the steady state of that Re with
    SuperLU (the orbit solver's backend) and with the default backend (PARDISO: the time
    integrator's), and one solve with each;
 2. integrates `bifurc cycle`'s DAE (bifurc.cycles.ChannelDAE, solvers.timestep.integrate,
    run_cycle's Newton tolerance) from the orbit's U0 with dt = T/N for PERIODS periods
    (default 3): period and p_mid amplitude of the last complete cycle
    (bifurc.cycles.oscillation about the orbit's mean p_mid) against the orbit's, the same for the wall
    sample of largest amplitude (agreement_wall), and the integration's cost per period
    (steps, factorisations, solves, seconds);
 3. estimates the periods `bifurc cycle --start hopf` needs from its start (largest beam
    displacement 1e-3 along the eigenvector) to 1 % of this cycle's amplitude, with the
    Stuart-Landau law of the radial multiplier mu_r of the orbit: r^2 is logistic at rate
    2 sigma = -ln(mu_r) / T (R^2/r^2 - 1 = (R^2/r0^2 - 1) e^{-2 sigma t}), so
    k = ln(|R^2/r0^2 - 1| / (2 eps)) / |ln mu_r| periods, R the cycle's largest wall
    displacement from the steady wall, r0 = 1e-3, eps = 0.01 (an estimate: exact only near
    the Hopf point; from above when R < r0).
One JSON object on stdout, also appended to benchmarks/orbit_cost.jsonl.
"""
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))      # the repository, when not installed


def lu_times(problem, U, p, N, T):
    """Seconds of one LU (SuperLU and the default backend) and one solve of the step matrix."""
    from solvers import linear
    A = (problem.jacobian(U, np.zeros_like(U), p) + 1.5 * N / T * problem.mass(U, p)).tocsr()
    out = {}
    for name, backend in (("superlu", "superlu"), ("default", None)):
        t0 = time.perf_counter()
        lu = linear.factorize(A, backend=backend)
        t1 = time.perf_counter()
        lu.solve(np.ones(A.shape[0]))
        out[name] = {"lu_s": t1 - t0, "solve_s": time.perf_counter() - t1}
    out["default"]["backend"] = linear.default_backend()
    return out


def main(path, index=None, periods=3):
    from bifurc import Channel
    from bifurc.cycles import ChannelDAE, oscillation
    from bifurc.orbits import ChannelOrbitProblem, steady_near
    from bifurc.params import parameters_from_info
    from solvers.timestep import integrate
    with np.load(path, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    meta = json.loads(str(data["meta"]))
    rows = meta["orbits"]
    if index is None:
        index = max(i for i, r in enumerate(rows) if r["stable"])
    row = rows[index]
    par0 = parameters_from_info(meta["params"])
    ch = Channel(meta["mesh"]["level"], wall_inertia=par0.wall_mass > 0)
    problem = ChannelOrbitProblem(ch, par0)
    p, T, N = row["p"], row["T"], row["N"]
    par = problem.par(p)
    U0 = data["U0"][index]
    # the steady state at p: Newton from the orbit's state (within the cycle's amplitude of it)
    U_s = steady_near(ch, par, U0)
    lu = lu_times(problem, U_s, p, N, T)
    t0 = time.perf_counter()
    run = integrate(ChannelDAE(ch, par), U0, 0.0, t_end=(periods + 0.01) * T, dt=T / N, newton_rtol=1e-10)
    seconds = time.perf_counter() - t0
    # crossings of the orbit's mean p_mid, and (for the record) of the steady value, which
    # this cycle may never cross: its mean shift can exceed its amplitude (why `bifurc cycle`
    # now counts crossings of the running mean, bifurc.cycles.oscillation)
    p_s = ch.observables(U_s)["p_mid"]
    cyc = oscillation(run.series["t"], run.series["p_mid"], row["p_mid_mean"])
    cyc_steady_ref = oscillation(run.series["t"], run.series["p_mid"], p_s)
    st = run.stats
    # Stuart-Landau estimate of the periods from bifurc cycle's start to this cycle
    mu = np.array([m["real"] + 1j * m["imag"] for m in row["multipliers"]])
    mu = np.delete(mu, np.argmin(np.abs(mu - 1)))
    real = mu[(np.abs(mu.imag) < 1e-8) & (mu.real > 0)].real      # the radial one is positive
    mu_r = float(real[np.argmax(real)]) if real.size else None
    R = float(np.max(np.abs(data["wall"][index] - data["steady_wall"][index])))   # wall samples
    periods_needed = (np.log(abs(R ** 2 / 1e-3 ** 2 - 1) / (2 * 0.01)) / abs(np.log(mu_r))
                      if mu_r is not None and 0 < mu_r < 1 else None)
    per_period = {"steps": st.steps / periods, "factorizations": st.factorizations / periods,
                  "seconds": seconds / periods}
    lu_s = lu["superlu"]["lu_s"]
    out = {"file": path, "index": index, "mesh": ch.mesh_info(), "re": p, "T": T, "N": N,
           "lu": lu, "orbit": {"cost": row["cost"], "stable": row["stable"],
                               "p_mid_amplitude": row["p_mid_amplitude"], "radial_multiplier": mu_r,
                               "wall_seconds_in_lu": row["cost"]["seconds"] / lu_s},
           "integration": {"periods": periods, "steps": int(st.steps), "factorizations": int(st.factorizations),
                           "seconds": seconds, "per_period": per_period,
                           "cycles": [{k: c[k] for k in ("period", "amplitude", "mean")} for c in cyc],
                           "cycles_about_steady_p_mid": len(cyc_steady_ref), "steady_p_mid": p_s,
                           "orbit_p_mid_mean": row["p_mid_mean"]},
           "agreement": None, "to_reach_cycle": None,
           "basis": f"orbit: measured (its own counts in the orbit file); integration: measured over "
                    f"{periods} periods from the orbit's U0, cost to reach the cycle = that per-period "
                    f"cost x the Stuart-Landau estimate of the periods (not a saturation run)"}
    if cyc:
        last = cyc[-1]
        out["agreement"] = {"period": last["period"], "period_rel": last["period"] / T - 1,
                            "amplitude": last["amplitude"],
                            "amplitude_rel": last["amplitude"] / row["p_mid_amplitude"] - 1,
                            "state_return": float(np.max(np.abs(run.U - U0)))}
    # the same for the wall sample with the largest orbit amplitude: on medium the critical
    # mode is a wall mode whose p_mid signal is small (1.7e-6 at Re 464.4), and transients of
    # the weakly damped modes (12 multipliers above 0.93) move p_mid's crossings by ~1 %
    wall = data["wall"][index]                                   # (N + k + 1, WALL_SAMPLES)
    j = int(np.argmax(np.ptp(wall, axis=0)))
    t_orbit = data["t"][index]
    from bifurc.cycles import period_average
    mean_j = period_average(t_orbit, wall[:, j], 0.0, T)
    cyc_w = oscillation(run.series["t"], run.series[f"wall_{j:03d}"], mean_j)
    if cyc_w:
        amp_j = float(np.ptp(wall[:, j]) / 2)
        out["agreement_wall"] = {"sample": j, "l": float(data["l"][j]), "orbit_amplitude": amp_j,
                                 "cycles": [{k: c[k] for k in ("period", "amplitude")} for c in cyc_w],
                                 "period_rel": cyc_w[-1]["period"] / T - 1,
                                 "amplitude_rel": cyc_w[-1]["amplitude"] / amp_j - 1}
    if periods_needed is not None:
        out["to_reach_cycle"] = {
            "estimate": "Stuart-Landau from mu_r", "beam_amplitude": R, "start_amplitude": 1e-3,
            "periods": float(periods_needed), "steps": float(periods_needed * N),
            "factorizations": float(periods_needed * per_period["factorizations"]),
            "seconds": float(periods_needed * per_period["seconds"]),
            "wall_seconds_in_lu": float(periods_needed * per_period["seconds"] / lu_s)}
    print(json.dumps(out, indent=1))
    with open(os.path.join(HERE, "orbit_cost.jsonl"), "a") as f:
        f.write(json.dumps(out) + "\n")
    return out


if __name__ == "__main__":
    a = sys.argv[1:]
    main(a[0], int(a[1]) if len(a) > 1 and a[1] != "-" else None, int(a[2]) if len(a) > 2 else 3)
