"""Unsteady runs: energy budget, agreement with the eigenvalues, steady states kept, and
the convergence of the period under time-step refinement (coarse mesh, new law).

The runs start from the steady state at Re = 195 (upper branch) plus a small multiple of
the real part of the eigenvector of its "wall mode" (mu = -0.0972 +- 1.3651 i on coarse,
period 4.60): in the linear regime the response is that mode alone, a damped cosine whose
zero crossings are spaced exactly pi / omega and whose amplitude decays as exp(Re mu t).
"""
import numpy as np
import pytest

from bifurc.cycles import ChannelDAE, oscillation, period_average, run_cycle
from bifurc.problem import ChannelProblem
from bifurc.stability import spectrum
from solvers.timestep import integrate

RE = 195.0
DTS = (0.04, 0.02, 0.01)
T_END = 10.0


@pytest.fixture(scope="module")
def wall_mode(coarse, steady_state):
    st = steady_state("coarse", RE)
    sp = spectrum(ChannelProblem(coarse, st.par), st.U, RE, nev=6, band=(1.5, 3))
    pairs = [k for k, z in enumerate(sp.eigenvalues) if 1.0 < z.imag < 2.0]
    k = max(pairs, key=lambda k: sp.eigenvalues[k].real)
    phi = sp.eigenvectors[:, k].real
    unit = phi / np.abs(phi[coarse.model.b_slice]).max()
    return st, sp.eigenvalues[k], st.U + 1e-4 * unit, st.U + 2e-3 * unit


def _runs(coarse, st, U0, t_end):
    return {dt: integrate(ChannelDAE(coarse, st.par), U0, 0.0, t_end=t_end, dt=dt, newton_rtol=1e-11)
            for dt in DTS}


@pytest.fixture(scope="module")
def runs(coarse, wall_mode):
    """Wall-mode amplitude 1e-4 (beam displacement): the linear regime, for frequency,
    decay and period."""
    st, mu, U0, _ = wall_mode
    return _runs(coarse, st, U0, T_END)


@pytest.fixture(scope="module")
def energy_runs(coarse, wall_mode):
    """Amplitude 2e-3 over one period: energy changes well above the solver tolerance, so
    the time-discretisation error of the budget can be seen."""
    st, mu, _, U0 = wall_mode
    return _runs(coarse, st, U0, 5.0)


def measured(result, ref):
    cyc = oscillation(result.series["t"], result.series["p_mid"], ref)
    t = np.asarray(result.series["t"])
    d = np.asarray(result.series["p_mid"]) - ref
    # zero crossings (both directions) for the period, lobe extrema for the decay
    zc = [t[k] - d[k] * (t[k + 1] - t[k]) / (d[k + 1] - d[k]) for k in range(len(d) - 1)
          if d[k] * d[k + 1] < 0 and t[k] > 1.0]
    period = 2 * np.mean(np.diff(zc))
    amps = [c["amplitude"] for c in cyc]
    growth = np.log(amps[-1] / amps[0]) / sum(c["period"] for c in cyc[1:])
    return period, growth


def test_frequency_and_decay_match_the_eigenvalue(runs, wall_mode):
    st, mu, _, _ = wall_mode
    period, growth = measured(runs[0.01], st.observables["p_mid"])
    omega = 2 * np.pi / period
    print(f"eigenvalue {mu:.6f}; time integration: omega {omega:.6f}, growth {growth:.6f}")
    assert omega == pytest.approx(mu.imag, rel=0.02)
    assert growth == pytest.approx(mu.real, rel=0.02)


def test_period_converges_as_dt_squared(runs, wall_mode):
    st, mu, _, _ = wall_mode
    periods = [measured(runs[dt], st.observables["p_mid"])[0] for dt in DTS]
    diffs = np.abs(np.diff(periods))
    order = np.log2(diffs[0] / diffs[1])
    print("periods", periods, "observed order", order)
    assert 1.6 < order < 2.4


def test_energy_budget(energy_runs, coarse, wall_mode):
    """Consistent forms, exact rates: closes to solver tolerance at every step.  Rates as
    BDF2 derivatives of the recorded stored energies: the imbalance is the time
    discretisation error, and its average over a period falls as dt^2."""
    averages = []
    for dt in DTS:
        s = energy_runs[dt].series
        t = np.asarray(s["t"])
        assert np.nanmax(np.abs(s["imbalance_consistent"][1:])) < 1e-8   # [0]: the start is not a DAE solution
        rate = {k: bdf2_derivative(t, np.asarray(s[k])) for k in ("E_K", "E_kappa", "E_lambda", "E_pe")}
        imb = (np.asarray(s["P_reaction"]) + np.asarray(s["F_volume"]) + np.asarray(s["W_outlet"]) + rate["E_pe"]
               - rate["E_K"] - np.asarray(s["D"]) - rate["E_kappa"] - rate["E_lambda"])
        # the published forms carry the spatial error of the boundary integrals as well
        pub = (np.asarray(s["P"]) + np.asarray(s["F"]) + rate["E_pe"] - rate["E_K"] - np.asarray(s["D"])
               - rate["E_kappa"] - rate["E_lambda"]) / np.asarray(s["D"])
        assert np.nanmax(np.abs(pub[3:])) < 5e-3
        averages.append(abs(period_average(t[3:], imb[3:] / np.asarray(s["D"])[3:], 0.3, 0.3 + 4.6)))
    order = np.log2(averages[0] / averages[1]), np.log2(averages[1] / averages[2])
    print("period-averaged imbalance", averages, "orders", order)
    assert all(1.6 < o < 2.4 for o in order)


def bdf2_derivative(t, y):
    """Variable-step BDF2 derivative of y at each recorded time (BDF1 at the second)."""
    d = np.full_like(y, np.nan)
    d[1] = (y[1] - y[0]) / (t[1] - t[0])
    for n in range(2, len(t)):
        h, hp = t[n] - t[n - 1], t[n - 1] - t[n - 2]
        w = h / hp
        d[n] = ((1 + 2 * w) / (1 + w) * (y[n] - y[n - 1]) - w**2 / (1 + w) * (y[n - 1] - y[n - 2])) / h
    return d


def test_steady_state_unchanged(coarse, steady_state):
    st = steady_state("coarse", 150.0)
    r = integrate(ChannelDAE(coarse, st.par), st.U, 0.0, n_steps=10, dt=0.05)
    assert np.max(np.abs(r.U - st.U)) < 1e-10 * np.max(np.abs(st.U))


def test_rigid_poiseuille_kept_exactly(coarse):
    """The rigid channel (fluid rows only) with the Poiseuille outlet traction supplied is
    exactly steady in Poiseuille flow, and stays so to round-off."""
    from bifurc.parallel_outflow import outlet_shear_load
    model = coarse.model
    from channel.parameters import ModelParameters
    par = ModelParameters(re=200.0, outlet="traction-free")
    cols = np.arange(model.n_vel + model.nP)
    load = outlet_shear_load(coarse, 200.0)[cols]

    def full(x):
        U = np.zeros(model.n)
        U[cols] = x
        return U

    class Rigid:
        def residual(self, x, xd, p=None):
            return model.residual(full(x), full(xd), par)[cols] - load

        def jacobian(self, x, xd, p=None):
            return model.jacobian(full(x), full(xd), par)[cols][:, cols]

        def mass(self, x, p=None):
            return model.mass(full(x))[cols][:, cols]

    U0 = model.poiseuille_state(200.0)[cols]
    r = integrate(Rigid(), U0, 0.0, n_steps=10, dt=0.05)
    assert np.max(np.abs(r.U - U0)) < 1e-12


def test_cycle_command_records_and_resumes(coarse, tmp_path):
    """A short perturbed run through run_cycle: the series, the JSON view, a resume."""
    from bifurc.params import make_parameters
    par = make_parameters(re=RE)
    out = tmp_path / "c.npz"
    s, r = run_cycle(coarse, par, "upper", "perturb", dt=0.05, t_end=2.0, out=str(out))
    for key in ("p_mid", "p_upstream", "p_beam_start", "p_beam_end", "y_min", "y_max",
                "P", "F", "D", "K", "U_kappa", "U_lambda", "P_e"):
        assert key in r.series
    assert s["state"] == "unsaturated" and s["steps"] >= 40      # 40 steps + the start ramp
    assert r.t == pytest.approx(2.0)
    assert {"steady"} <= set(s["energy"])
    s2, r2 = run_cycle(coarse, par, resume=str(out), t_end=None)
    assert r2.t == pytest.approx(2.0)


def test_cycles_are_counted_about_the_running_mean():
    """A cycle whose mean is shifted from the steady value by more than its amplitude (as
    near the c_lambda = 100 Hopf point: Re 434, amplitude 6.9e-4, mean 1.2e-3 below steady):
    crossings of the steady value stop once the amplitude has grown, crossings of the running
    mean do not.  Synthetic p_mid: steady + shift (A/A_s)^2 + A cos(w t) + 0.2 A^2/A_s cos(2 w t),
    A ramping smoothly from 0 to A_s over [0, 60] and constant after, so that the saturated
    signal is exactly T-periodic with a known amplitude and mean."""
    from bifurc.cycles import SaturationTest
    steady, A_s, shift, T = 2.1973, 6.9e-4, -1.23e-3, 6.885
    t = np.arange(0, 30 * T, T / 100)
    r = np.clip(t / 60.0, 0, 1)
    A = A_s * (0.05 + 0.95 * r * r * (3 - 2 * r))
    w = 2 * np.pi / T
    p_mid = steady + shift * (A / A_s) ** 2 + A * np.cos(w * t) + 0.2 * A ** 2 / A_s * np.cos(2 * w * t)
    one = np.linspace(0, T, 200001)                   # the saturated cycle, finely resolved
    exact = steady + shift + A_s * np.cos(w * one) + 0.2 * A_s * np.cos(2 * w * one)
    amplitude, mean = np.ptp(exact) / 2, steady + shift

    about_steady = oscillation(t, p_mid, steady)
    assert about_steady and max(c["end"] for c in about_steady) < 60.0   # none once saturated
    cyc = oscillation(t, p_mid)
    # the level is the previous cycle's mean, whose ends are crossings of earlier means:
    # it settles within a few cycles of saturation (the level error squares per cycle)
    late = [c for c in cyc if c["start"] > 60.0 + 5 * T]
    print(f"about steady: {len(about_steady)} cycles, last ends at t = {about_steady[-1]['end']:.2f}; "
          f"about the running mean: {len(cyc)} cycles, {len(late)} saturated, last {late[-1]}")
    assert len(late) >= 15
    for c in late:
        assert abs(c["period"] - T) < 1e-9 * T
        assert abs(c["amplitude"] - amplitude) < 1e-4 * amplitude
        assert abs(c["mean"] - mean) < 1e-9

    def monitor(stop):
        series = {"t": [], "p_mid": []}
        for k in range(len(t)):
            series["t"].append(t[k])
            series["p_mid"].append(p_mid[k])
            reason = stop(t[k], None, series)
            if reason:
                return reason, t[k]
        return None, t[-1]
    reason, t_stop = monitor(SaturationTest())
    assert reason == "limit_cycle" and 60.0 < t_stop < 60.0 + 6 * T
    assert monitor(SaturationTest(steady))[0] is None           # the old detection never saturates


def test_hopf_start_has_the_amplitude_asked_for(coarse):
    """start = hopf: the steady state plus the least stable complex eigenvector's real part,
    scaled so that max|dU| / max|U| is `amplitude` (bifurc cycle --amplitude), a measure that
    suits fluid modes as well as wall modes; the log gives the wall displacement it makes."""
    from bifurc.cycles import start_state
    from bifurc.params import make_parameters
    lines = []
    U, U0, lam = start_state(coarse, make_parameters(re=199.0), "upper", "hopf", 1e-4, log=lines.append)
    assert np.abs(U - U0).max() / np.abs(U0).max() == pytest.approx(1e-4, rel=1e-12)
    assert lam.imag > 0
    wall = np.abs((U - U0)[coarse.model.b_slice][::2]).max()
    assert lines[-1].endswith(f"max|dU| / max|U| = 1.00e-04, largest wall displacement {wall:.2e}")
    # a start above 1e-3 of the state is flagged as likely nonlinear
    start_state(coarse, make_parameters(re=199.0), "upper", "hopf", 2e-3, log=lines.append)
    assert "likely outside the linear range" in lines[-1]


def test_hopf_start_takes_the_pair_of_its_band_nearest_omega(monkeypatch):
    """The start's eigen solve searches the band asked for and perturbs along the pair nearest
    i omega (else the least stable one): with the old fixed band omega <= 1.5 the c_lambda = 100
    scene on the resolved level started along a slow mode instead of the omega 3.17
    Hopf mode.  A pair far from omega is refused, naming --band."""
    from types import SimpleNamespace
    from bifurc import cycles
    from bifurc.params import make_parameters
    n = 6
    model = SimpleNamespace(b_slice=slice(0, 4), n=n)
    channel = SimpleNamespace(model=model)
    mu = np.array([-0.3 + 0.5j, -0.3 - 0.5j, -0.001 + 3.17j, -0.001 - 3.17j, -0.01 + 0.9j, -0.01 - 0.9j])
    vecs = np.eye(n, dtype=complex) + 0.1
    asked = []

    def fake_spectrum(problem, u, re, band):
        asked.append(band)
        return SimpleNamespace(eigenvalues=mu, eigenvectors=vecs)
    monkeypatch.setattr(cycles, "steady_on_branch", lambda *a, **k: np.zeros(n))
    monkeypatch.setattr(cycles, "spectrum", fake_spectrum)
    par = make_parameters(re=485.0)
    _, _, lam = cycles.start_state(channel, par, "lower", "hopf", 1e-5, band=(4.0, 5), omega=3.174)
    assert lam == mu[2] and asked[-1] == (4.0, 5)
    _, _, lam = cycles.start_state(channel, par, "lower", "hopf", 1e-5)
    assert lam == mu[2] and asked[-1] == (1.5, 3)                      # the least stable pair
    with pytest.raises(cycles.ParameterError, match="widen --band"):
        cycles.start_state(channel, par, "lower", "hopf", 1e-5, omega=6.0)
