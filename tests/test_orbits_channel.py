"""Channel glue of the periodic-orbit solver: the `bifurc orbit` arguments, the orbit mass
with the wall terms, the table row (energy averages and excess), the eigenvalue choice, the
amplitude growth from a Hopf start (on the normal form), `bifurc plot` of an orbit file; and
(slow) a Taylor test of the channel's period map and the agreement of a channel orbit with a
saturated `bifurc cycle` run."""
import argparse
import time

import numpy as np
import pytest

from bifurc.cli import main
from bifurc.cli.orbit import add_commands as add_orbit_command, run_orbit
from bifurc.params import ParameterError
from taylor import ratios, taylor_remainders


def parser():
    p = argparse.ArgumentParser(prog="bifurc")
    add_orbit_command(p.add_subparsers(dest="command"))
    return p


def test_orbit_command_arguments_and_validation():
    args = parser().parse_args(["orbit", "--re", "430", "--c-lambda", "100", "--from-hopf",
                                "--continue-to", "450", "--steps", "80", "--out", "o.npz"])
    assert (args.re, args.c_lambda, args.branch, args.from_hopf, args.continue_to, args.steps,
            args.mesh, args.out) == (430.0, 100.0, "lower", True, 450.0, 80, "coarse", "o.npz")
    assert args.run is run_orbit
    assert (args.multipliers, args.multiplier_radius) == (12, 0.5)       # issue 11: 6 hid a crossing
    for bad in (["--steps", "5"], ["--amplitude", "0"], ["--continue-to", "-1"], ["--ds", "0"], ["--omega", "-2"],
                ["--orbit-index", "0"], ["--orbit-index", "-1", "--from-orbit", "o.npz"],
                ["--multipliers", "1"], ["--multiplier-radius", "1"], ["--multiplier-radius", "-0.5"],
                ["--re-offset", "0.5"], ["--re-offset", "0", "--from-hopf"]):
        a = parser().parse_args(["orbit", "--re", "430", "--c-lambda", "100", *bad])
        with pytest.raises(ParameterError, match=bad[0][2:]):
            run_orbit(a)


def test_amplitude_and_re_offset_exclude_each_other(capsys):
    assert main(["orbit", "--re", "430", "--c-lambda", "100", "--from-hopf", "--amplitude", "0.1",
                 "--re-offset", "0.5"]) == 2
    assert "give --amplitude or --re-offset, not both" in capsys.readouterr().err


@pytest.mark.slow
def test_channel_period_map_taylor():
    from bifurc import Channel
    from bifurc.orbits import ChannelOrbitProblem
    from bifurc.params import make_parameters
    from solvers.orbits import Trajectory
    ch = Channel("coarse")
    par = make_parameters(re=200, c_lambda=1600)
    U = ch.with_parameters(par).steady().U
    problem = ChannelOrbitProblem(ch, par)
    rng = np.random.default_rng(0)
    U0 = U + 1e-3 * rng.standard_normal(U.size)
    opts = dict(factorize=problem.factorize, dense_limit=0)
    base = Trajectory(problem, U0, 0.2, 200.0, 4, with_parameter=True, **opts)
    for dU, dT, dp in ((1e-2 * rng.standard_normal(U.size), 0.0, 0.0), (np.zeros(U.size), 1.0, 0.0),
                       (np.zeros(U.size), 0.0, 10.0)):
        f = lambda x: Trajectory(problem, U0 + x[0] * dU, 0.2 + x[0] * dT, 200.0 + x[0] * dp, 4, **opts).U_end
        _, rem = taylor_remainders(f, np.zeros(1), np.ones(1), base.tangent(dU, dT, dp), eps0=1e-2, halvings=3)
        assert all(3.5 < r < 4.5 for r in ratios(rem)), ratios(rem)


def test_orbit_mass_includes_wall_terms():
    """B = dR/dUdot of the orbit problem carries the wall inertia and damping of its parameters:
    R is affine in Udot, so R(u, Udot + v) - R(u, Udot) = B v to round-off, and it differs
    from the massless-wall B (model.mass(u) without parameters, the defect this guards)."""
    from bifurc import Channel
    from bifurc.orbits import ChannelOrbitProblem
    from bifurc.params import make_parameters
    from conftest import smooth_beam_mode
    ch = Channel("coarse", wall_inertia=True)
    m = ch.model
    par = make_parameters(re=100, c_lambda=100, wall_mass=0.7, wall_damping=0.3)
    problem = ChannelOrbitProblem(ch, par)
    rng = np.random.default_rng(3)
    nf = m.n_vel + m.nP
    u = smooth_beam_mode(m, 0.02, k=2)
    u[:nf] = 1e-2 * rng.standard_normal(nf)
    u[m.v_slice] = 0.1 * rng.standard_normal(m.n_beam)
    udot, v = rng.standard_normal(m.n), rng.standard_normal(m.n)
    dR = problem.residual(u, udot + v, 100.0) - problem.residual(u, udot, 100.0)
    Bv = problem.mass(u, 100.0) @ v
    scale = np.max(np.abs(dR))
    assert np.max(np.abs(Bv - dR)) <= 1e-11 * scale, np.max(np.abs(Bv - dR)) / scale
    assert np.max(np.abs(m.mass(u) @ v - dR)) > 1e-3 * scale       # the wall terms matter here


def small_orbit_file(path, n_orbits=3, m=21, k=5):
    """An orbit file of synthetic (analytic) traces in the layout of bifurc.orbits.save_orbits."""
    from types import SimpleNamespace
    from bifurc.cycles import WALL_SAMPLES
    from bifurc.orbits import TRACE_KEYS, save_orbits
    rows, series, U0s, walls = [], [], [], []
    L = 5.0
    l = np.linspace(0, L, WALL_SAMPLES)
    for i in range(n_orbits):
        T, a = 6.9 + 0.01 * i, 0.01 * (i + 1)
        t = np.linspace(0, T, m)
        ph = 2 * np.pi * t / T
        s = {"t": t, "p_mid": 1 + a * np.cos(ph), "p_beam_start": 2 + a * np.cos(ph),
             "p_beam_end": 0.5 + a * np.sin(ph), "p_upstream": 3 + 0 * t, "y_min": 0.8 + 0 * t,
             "y_max": 1.0 + 0 * t}
        s.update({f"wall_{j:03d}": 1 - 0.1 * np.sin(np.pi * l[j] / L) * (1 + a * np.cos(ph))
                  for j in range(WALL_SAMPLES)})
        assert set(TRACE_KEYS) <= set(s)
        mu = [1.0, 0.9 - 0.1 * i, 0.3 + 0.6j, 0.3 - 0.6j, -0.2][:k]
        rows.append({"p": 430.0 + i, "T": T, "steady_p_mid": 1.0,
                     "multipliers": [{"real": z.real, "imag": z.imag} for z in np.array(mu, complex)]})
        series.append(s)
        U0s.append(np.zeros(4))
        walls.append(1 - 0.1 * np.sin(np.pi * l / L))
    params = {"re": 430.0, "c_lambda": 100.0, "c_kappa": None, "c_kappa_given": None, "p_e": 1.95, "T": 0.0,
              "h": 0.01, "law": "new", "outlet": "parallel"}
    save_orbits(path, SimpleNamespace(cmesh=SimpleNamespace(L=L)), rows, series, U0s, walls,
                {"params": params, "branch": "lower", "mesh": {"level": "coarse"}, "steps": m - 1,
                 "orbits": rows})


def test_orbit_plot_panels(tmp_path):
    """`bifurc plot` on an orbit file: the file is recognised by kind, the figure has the
    p_mid traces (one line per orbit), the beam-end pressure traces, the phase portrait, eight
    wall snapshots, the multipliers with the unit circle, and the family panel."""
    import bifurc
    from bifurc.plotting import orbit_figure
    path = str(tmp_path / "o.npz")
    small_orbit_file(path)
    orbits = bifurc.load(path)
    assert isinstance(orbits, bifurc.Orbit) and orbits.re == 430.0 and orbits.floquet[0] == 1.0
    png = orbits.plot(str(tmp_path / "o.png"))
    assert png.endswith("o.png") and (tmp_path / "o.png").stat().st_size > 10_000
    from bifurc.cli import main
    assert main(["plot", path, "--out", str(tmp_path / "cli.png")]) == 0     # `bifurc plot FILE`
    assert (tmp_path / "cli.png").stat().st_size > 10_000
    with np.load(path) as f:
        fig = orbit_figure({k: f[k] for k in f.files})
    titles = [a.get_title() for a in fig.axes]
    for want in ("p_mid", "beam-end pressures", "phase portrait", "wall snapshots", "multipliers", "family"):
        assert any(tt.startswith(want) for tt in titles), (want, titles)
    ax = {a.get_title().split(",")[0]: a for a in fig.axes if a.get_title()}
    assert len(ax["p_mid"].lines) == 3 and len(ax["beam-end pressures"].lines) == 2
    assert len(ax["phase portrait"].lines) == 3 and len(ax["wall snapshots"].lines) == 8
    circle, *points = ax["multipliers"].lines
    assert np.allclose(np.hypot(*circle.get_data()), 1)
    assert len(points) == 3 and all(len(q.get_xdata()) == 5 for q in points)
    wall = ax["wall snapshots"].lines[0].get_ydata()     # y_b - y_b(steady) at t = 0
    assert np.allclose(wall, -0.1 * 0.03 * np.sin(np.pi * np.linspace(0, 5, wall.size) / 5))


@pytest.mark.slow
def test_channel_orbit_agrees_with_time_integration():
    """The cycle from the first coarse Hopf point (c_lambda = 100, lower branch; Hopf start at
    amplitude 0.05, N = 40 steps per period; measured Re 430.2922, T 6.919317) against `bifurc
    cycle`'s integrator (bifurc.cycles.ChannelDAE, solvers.timestep.integrate with run_cycle's
    Newton tolerance: modified Newton, PARDISO, its own BDF1/BDF2 start) from the orbit's
    state with dt = T/N over four periods: the period and p_mid amplitude of the last complete
    cycle (bifurc.cycles.oscillation, as `bifurc cycle` measures them) agree to 0.1 % and 1 %,
    and p_mid returns to its orbit value after four periods.  A run from `bifurc cycle`'s own
    start cannot reach this cycle in a test: its radial multiplier is 0.9993 (the amplitude
    error decays by 1/e in ~1400 periods)."""
    from bifurc import Channel
    from bifurc.cycles import ChannelDAE, oscillation
    from bifurc.orbits import ChannelOrbitProblem, channel_cycle_from_hopf, steady_near
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    from bifurc.reach import steady_at
    from bifurc.stability import spectrum
    from solvers.timestep import integrate
    N = 40
    ch = Channel("coarse")
    par = make_parameters(re=429.9, c_lambda=100)
    U, label, _ = steady_at(ch, par, "lower")
    sp = spectrum(ChannelProblem(ch, par), U, par.re, band=(2, 5), backend="arpack")
    problem = ChannelOrbitProblem(ch, par)
    start, lam, _ = channel_cycle_from_hopf(problem, U, par.re, sp, N=N, amplitude=0.05)
    orbit = start.orbit
    assert start.criticality == "supercritical" and orbit.stable()
    # the two-amplitude law's Re_0 is the 40-step map's Hopf point, which the eigenvalues at
    # 429.9 and 430.35 give independently (discrete_growth_rate = 0, linear in Re between):
    # measured 430.2720 against the law's 430.273, 0.44 past the equations' 429.8326
    from solvers.map_hopf import discrete_growth_rate
    par2 = make_parameters(re=430.35, c_lambda=100)
    U2 = steady_near(ch, par2, U)
    sp2 = spectrum(ChannelProblem(ch, par2), U2, par2.re, band=(2, 5), backend="arpack")
    lam2 = sp2.eigenvalues[np.argmin(np.abs(sp2.eigenvalues - lam))]
    s1, s2 = discrete_growth_rate(lam, N)[0], discrete_growth_rate(lam2, N)[0]
    re_map = 429.9 - s1 * (430.35 - 429.9) / (s2 - s1)
    print(f"\nmap Hopf point from eigenvalues {re_map:.5f}, from the cycles' law {start.hopf_estimate:.5f}")
    assert s1 < 0 < s2 and abs(re_map - start.hopf_estimate) < 0.01 and re_map - 429.8326 > 0.4
    p_orbit = np.array([ch.observables(V)["p_mid"] for V in orbit.states])
    T, amp = orbit.T, np.ptp(p_orbit) / 2
    par_p = problem.par(orbit.p)
    t0 = time.perf_counter()
    run = integrate(ChannelDAE(ch, par_p), orbit.U0, 0.0, t_end=4.01 * T, dt=T / N, newton_rtol=1e-10)
    seconds = time.perf_counter() - t0
    cyc = oscillation(run.series["t"], run.series["p_mid"], ch.observables(steady_near(ch, par_p, U))["p_mid"])
    print(f"\norbit Re {orbit.p:.6f} T {T:.6f} amplitude {amp:.6e}; integration {len(cyc)} cycles, periods "
          f"{[c['period'] for c in cyc]}, amplitudes {[c['amplitude'] for c in cyc]}; {run.stats.steps} steps, "
          f"{run.stats.factorizations} LU, {seconds:.1f} s")
    assert len(cyc) >= 3
    period, amplitude = cyc[-1]["period"], cyc[-1]["amplitude"]
    assert abs(period - T) <= 1e-3 * T, (period, T)
    assert abs(amplitude - amp) <= 1e-2 * amp, (amplitude, amp)
    k = int(np.argmin(np.abs(run.times - 4 * T)))
    assert abs(run.series["p_mid"][k] - p_orbit[0]) <= 1e-2 * amp


def test_hopf_eigenvalue_choice():
    """The start takes the complex eigenvalue with the largest real part, or with omega the
    one nearest i omega; real eigenvalues and the conjugates are never chosen."""
    from types import SimpleNamespace
    from bifurc.orbits import hopf_point_from_spectrum
    lam = np.array([0.3, 0.01 + 3.4j, 0.01 - 3.4j, -0.001 + 2.67j, -0.001 - 2.67j, -0.2 + 0.9j])
    sp = SimpleNamespace(eigenvalues=lam, eigenvectors=np.eye(6, dtype=complex))
    h, l = hopf_point_from_spectrum(np.zeros(6), 483.0, sp)
    assert l == lam[1] and h.omega == 3.4 and h.phi[1] == 1
    h, l = hopf_point_from_spectrum(np.zeros(6), 483.0, sp, omega=2.6)
    assert l == lam[3] and h.omega == 2.67 and h.phi[3] == 1 and h.p == 483.0
    with pytest.raises(ValueError, match="omega"):
        hopf_point_from_spectrum(np.zeros(6), 483.0, sp, omega=0)
    with pytest.raises(ValueError, match="band"):           # 2.67 is not "near" 2.0: another mode
        hopf_point_from_spectrum(np.zeros(6), 483.0, sp, omega=2.0)
    with pytest.raises(ValueError, match="no complex eigenvalue"):
        hopf_point_from_spectrum(np.zeros(6), 483.0, SimpleNamespace(eigenvalues=lam[:1].real,
                                                                    eigenvectors=np.eye(1)))


def test_orbit_row_of_a_steady_trajectory(steady_state):
    """The table row of a period map started at a steady state (states constant over the
    nonuniform start steps): closure, amplitude and energy excess are round-off, the period
    averages equal the steady rates, and the consistent balance of the averages closes as
    the steady budget does (docs/MODEL.md: P_r + F_vol + W_outlet = D to solver tolerance)."""
    from bifurc.orbits import ChannelOrbitProblem, describe_orbit
    from solvers.orbits import Trajectory
    st = steady_state("coarse", 100.0)          # cached: shared with tests/test_wall_effects.py
    from conftest import _channel
    ch = _channel("coarse")              # the channel of the cached steady states
    problem = ChannelOrbitProblem(ch, st.par)
    traj = Trajectory(problem, st.U, 0.4, 100.0, 4, factorize=problem.factorize, dense_limit=0)
    row, s = describe_orbit(ch, st.par, traj, np.array([1.0 + 1e-6, 0.5, -0.2]), st.U)
    assert len(s["t"]) == 4 + 2 + 1 and s["t"][-1] == 0.4 and "wall_040" in s
    assert row["closure"] < 1e-12 and row["p_mid_amplitude"] < 1e-12
    assert abs(row["p_mid_mean"] - st.observables["p_mid"]) < 1e-12
    e = row["energy"]
    for k in ("P", "F", "D"):
        assert abs(e["average"][k] - st.energy[k]) <= 1e-12 * abs(st.energy["D"])
        assert abs(e["excess"][k]) <= 1e-12 * abs(st.energy["D"])
    assert abs(e["average_balance"]) < 1e-8 and e["imbalance_consistent_max"] < 1e-8
    assert row["stable"] and abs(row["trivial_error"] - 1e-6) < 1e-12


def test_grow_from_hopf_on_the_normal_form():
    """bifurc.orbits.grow_from_hopf on Stuart-Landau (z' = (mu + i) z - (1 - 0.5 i)|z|^2 z,
    exact cycles r^2 = mu, T = 2 pi / (1 + 0.5 mu)): from the Hopf start at A = 0.05 the
    amplitudes 0.1 ... 0.8 with the eigenvector of the other sign (a new eigen solve): the
    amplitude is met exactly (x0 = A / sqrt 2, y0 = 0 for this eigenvector), mu = A^2 / 2 up
    to the discrete map's Hopf shift (O(h^2): 6e-4 at N = 50, 1e-4 at N = 100), and the
    period error is O(h^2) (ratio 4 from N = 50 to 100)."""
    from solvers.orbit_family import HopfPoint, cycle_from_hopf
    from bifurc.orbits import grow_from_hopf
    from test_orbits_hopf_normal_form import StuartLandau

    class Problem(StuartLandau):
        factorize = None             # grow_from_hopf passes problem.factorize: None = built in
    phi = np.array([1, -1j]) / np.sqrt(2)
    errors = {}
    for N in (50, 100):
        pr = Problem()
        start = cycle_from_hopf(pr, HopfPoint(np.zeros(2), 0.0, 1.0, phi), N=N, amplitude=0.05, tol=1e-12,
                                dense_limit=200)
        points = list(zip(start.amplitudes[::-1], start.parameters[::-1]))
        got = list(grow_from_hopf(pr, HopfPoint(np.zeros(2), 0.0, 1.0, -phi), start.orbit.U0, start.orbit.T,
                                  points, 0.8, N, tol=1e-12, dense_limit=200))
        assert [A for A, _ in got] == [0.1, 0.2, 0.4, 0.8]
        for A, o in got:
            assert np.allclose(o.U0, [A / np.sqrt(2), 0.0], atol=1e-12)
            assert abs(o.p - A ** 2 / 2) <= {50: 7e-4, 100: 1.5e-4}[N]
        errors[N] = np.array([o.T / pr.exact(o.p)[0][1] - 1 for _, o in got])
    assert np.all((3.5 < errors[50] / errors[100]) & (errors[50] / errors[100] < 4.5)), errors
    with pytest.raises(ValueError, match="amplitude"):
        next(grow_from_hopf(pr, HopfPoint(np.zeros(2), 0.0, 1.0, phi), 2 * start.orbit.U0, start.orbit.T,
                            points, 0.8, 100, dense_limit=200))


def test_special_point_rows():
    """The JSON row of a family's special point: multipliers as pairs, refined or not, and the
    test function of the crossing (|mu| - 1 of the real negative multiplier nearest -1 for a
    period doubling, of the complex one nearest the circle for Neimark-Sacker; none at a fold)."""
    from bifurc.cli.orbit_family import special_row
    mu = np.array([1.0, -1.0 + 3e-9, 0.5 + 0.5j, 0.5 - 0.5j, 0.2])
    pd = special_row({"kind": "period_doubling", "p": 434.8, "T": 6.88, "between": (0, 1),
                       "orbit": object(), "multipliers": mu})
    assert pd["refined"] and pd["multipliers"][1] == [-1.0 + 3e-9, 0.0] and "orbit" not in pd
    assert pd["test_function"] == pytest.approx(-3e-9, abs=1e-15)
    ns = special_row({"kind": "neimark_sacker", "p": 1.0, "T": 1.0, "orbit": None, "multipliers": mu})
    assert not ns["refined"] and ns["test_function"] == pytest.approx(np.sqrt(0.5) - 1)
    fold = special_row({"kind": "fold", "p": 1.0, "T": 1.0, "orbit": None})
    assert fold["test_function"] is None and fold["multipliers"] == []


@pytest.mark.slow
def test_hopf_start_keeps_its_first_orbit_when_the_second_fails(tmp_path, monkeypatch, capsys):
    """`bifurc orbit --from-hopf --out F`: the start is at the period map's Hopf point; the A
    orbit is in F (and --json) as soon as it has converged; a failure of the A/2 solve (forced here) ends the run with a message that says
    so, F holds that orbit alone (kind hopf_start, its Re and period), and --from-orbit F
    without --orbit-index refuses the unfinished start by name."""
    import json
    import solvers.orbit_family as family
    from bifurc.cli import main
    from solvers.orbits import OrbitError
    real, calls = family.solve_orbit, []

    def second_fails(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise OrbitError("forced failure of the A/2 orbit")
        return real(*a, **k)
    monkeypatch.setattr(family, "solve_orbit", second_fails)
    out, js = tmp_path / "o.npz", tmp_path / "o.json"
    code = main(["orbit", "--re", "429.9", "--c-lambda", "100", "--from-hopf", "--steps", "40",
                 "--amplitude", "0.05", "--multipliers", "4", "--out", str(out), "--json", str(js)])
    captured = capsys.readouterr()
    assert code == 1 and len(calls) == 2
    assert "BDF2 steps a period it grows at" in captured.out
    # the start is at the 40-step map's Hopf point, located from the eigenvalues by secant from
    # 429.9: the cycles' two-amplitude law puts it at 430.273 (docs/results.md, agreement test above)
    assert "the 40-step map's Hopf point: Re = 430.27" in captured.out
    assert "Hopf start (1 of 2 orbits converged)" in captured.err and "forced failure" in captured.err
    assert f"the 1 orbit converged so far is saved in {out}" in captured.err
    with np.load(out) as f:
        meta = json.loads(str(f["meta"]))
        p, T = float(f["p"][0]), float(f["T"][0])
        assert len(f["T"]) == 1 and f["U0"].shape[0] == 1
    row = meta["orbits"][0]
    assert row["kind"] == "hopf_start" and row["p"] == p and row["T"] == T and 429 < p < 432
    assert meta["hopf_start"] == {"amplitudes": [0.05], "re": [p]}
    assert abs(meta["map_hopf"]["re"] - 430.273) < 0.01 and meta["map_hopf"]["from_re"] == 429.9
    assert len(meta["map_hopf"]["evaluations"]) <= 4
    assert json.loads(js.read_text())["orbits"][0]["T"] == T
    assert meta["criticality"] == {"reliable_from_steps": 40, "reliable": True}
    assert "warning: --steps" not in captured.err
    code = main(["orbit", "--re", "429.9", "--c-lambda", "100", "--from-orbit", str(out), "--steps", "40",
                 "--grow-to", "0.1"])
    assert code == 2 and "Hopf start of" in capsys.readouterr().err


@pytest.mark.slow
def test_grow_from_an_orbit_file_keeps_the_starts_amplitude_scale(tmp_path):
    """`--from-orbit F --grow-to 0.1` continues the amplitudes of F's Hopf start, which were
    measured from the steady state and eigenvector at F's map_hopf Re (not at --re): the
    grown orbit has <U0 - u_H, e> = 0.1 exactly (e = Re phi / |Re phi|^2 of the normalised
    eigenvector there, the constraint of solvers.orbit_family.cycle_from_hopf)."""
    import json
    from bifurc import Channel
    from bifurc.cli import main
    from bifurc.orbits import hopf_point_from_spectrum, steady_near
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    from bifurc.stability import spectrum
    from solvers.orbit_family import normalised_eigenvector
    F, G = tmp_path / "f.npz", tmp_path / "g.npz"
    common = ["--re", "429.9", "--c-lambda", "100", "--steps", "40", "--multipliers", "4"]
    assert main(["orbit", *common, "--from-hopf", "--amplitude", "0.05", "--out", str(F)]) == 0
    assert main(["orbit", *common, "--from-orbit", str(F), "--grow-to", "0.1", "--out", str(G)]) == 0
    with np.load(F) as f:
        base = json.loads(str(f["meta"]))["map_hopf"]
    with np.load(G) as g:
        meta, U0 = json.loads(str(g["meta"])), g["U0"][-1]
    assert meta["orbits"][-1]["kind"] == "amplitude 0.1"
    ch = Channel("coarse")
    par = make_parameters(re=base["re"], c_lambda=100)
    from bifurc.reach import steady_at
    u = steady_near(ch, par, steady_at(ch, make_parameters(re=429.9, c_lambda=100), "lower")[0])
    sp = spectrum(ChannelProblem(ch, par), u, par.re, band=(2, 5), backend="arpack")
    phi = normalised_eigenvector(hopf_point_from_spectrum(u, par.re, sp, base["eigenvalue"][1])[0].phi)
    e = phi.real / (phi.real @ phi.real)
    print("\namplitude of the grown orbit from the start's base:", abs(e @ (U0 - u)))
    assert abs(abs(e @ (U0 - u)) - 0.1) < 1e-6
