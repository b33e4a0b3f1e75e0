"""Periodic orbits of the Hopf normal form (Stuart-Landau), where everything is exact:
    z' = (mu + i w) z + (l3 + i b3) |z|^2 z + l5 |z|^4 z,   z = x + i y.
A cycle has r^2 = q with mu + l3 q + l5 q^2 = 0, period 2 pi / (w + b3 q) and the radial
Floquet multiplier exp(T (mu + 3 l3 q + 5 l5 q^2)).  The BDF2 period map's fixed point is
O(h^2) off the exact cycle: the tests measure order 2 in N.  The same system written as a DAE
(|z|^2 an algebraic unknown, state-dependent singular mass) checks d(B(u) udot)/du and the
algebraic rows; the Taylor tests check the period map's Jacobian-vector product and its
d/dT and d/dp columns (remainder ratio 4 per halving).
"""
import numpy as np
import pytest

from solvers.orbits import Trajectory, solve_orbit
from solvers.map_hopf import discrete_growth_rate, discrete_multiplier, map_hopf_parameter
from solvers.orbit_family import HopfPoint, cycle_from_hopf
from solvers.timestep import integrate
from taylor import ratios, taylor_remainders

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)


class StuartLandau:
    """ODE form, u = (x, y), R = udot - f(u), p = mu."""

    def __init__(self, w=1.0, l3=-1.0, b3=0.5, l5=0.0):
        self.w, self.l3, self.b3, self.l5 = w, l3, b3, l5

    def f(self, u, mu):
        x, y = u
        s = x * x + y * y
        a, b = mu + self.l3 * s + self.l5 * s * s, self.w + self.b3 * s
        return np.array([a * x - b * y, b * x + a * y])

    def df(self, u, mu):
        x, y = u
        s = x * x + y * y
        a, b = mu + self.l3 * s + self.l5 * s * s, self.w + self.b3 * s
        da, db = self.l3 + 2 * self.l5 * s, self.b3            # d/ds; ds/dx = 2x, ds/dy = 2y
        return np.array([[a + x * da * 2 * x - y * db * 2 * x, -b + x * da * 2 * y - y * db * 2 * y],
                         [b + x * db * 2 * x + y * da * 2 * x, a + x * db * 2 * y + y * da * 2 * y]])

    def residual(self, u, udot, mu):
        return udot - self.f(u, mu)

    def jacobian(self, u, udot, mu):
        return -self.df(u, mu)

    def mass(self, u, mu):
        return np.eye(2)

    def parameter_derivative(self, u, udot, mu):
        return -np.asarray(u, dtype=float)

    def exact(self, mu):
        """(q = r^2, period, radial multiplier) of every cycle at mu."""
        out = []
        coeffs = [self.l5, self.l3, mu] if self.l5 else [self.l3, mu]
        for q in np.roots(coeffs):
            if abs(q.imag) < 1e-14 and q.real > 0:
                q = q.real
                T = 2 * np.pi / (self.w + self.b3 * q)
                out.append((q, T, np.exp(T * (mu + 3 * self.l3 * q + 5 * self.l5 * q * q))))
        return sorted(out)


class StuartLandauDAE(StuartLandau):
    """u = (x, y, s): (1 + s) (x' - f_x) = 0, (1 + s) (y' - f_y) = 0, s - x^2 - y^2 = 0;
    B(u) = diag(1 + s, 1 + s, 0) is state dependent and singular."""

    def g(self, u, mu):
        x, y, s = u
        a, b = mu + self.l3 * s + self.l5 * s * s, self.w + self.b3 * s
        return np.array([a * x - b * y, b * x + a * y])

    def residual(self, u, udot, mu):
        x, y, s = u
        return np.concatenate([(1 + s) * (udot[:2] - self.g(u, mu)), [s - x * x - y * y]])

    def jacobian(self, u, udot, mu):
        x, y, s = u
        a, b = mu + self.l3 * s + self.l5 * s * s, self.w + self.b3 * s
        da, db = self.l3 + 2 * self.l5 * s, self.b3
        dg = np.array([[a, -b, da * x - db * y], [b, a, db * x + da * y]])
        J = np.zeros((3, 3))
        J[:2] = -(1 + s) * dg
        J[:2, 2] += udot[:2] - self.g(u, mu)                 # d(B(u) udot)/ds and d(B f)/ds
        J[2] = [-2 * x, -2 * y, 1.0]
        return J

    def mass(self, u, mu):
        return np.diag([1 + u[2], 1 + u[2], 0.0])

    def parameter_derivative(self, u, udot, mu):
        return np.concatenate([-(1 + u[2]) * u[:2], [0.0]])


def guess(model, mu, q, T, dae=False):
    r = np.sqrt(q) * 1.1                          # 10 % off the exact radius, phase arbitrary
    u = np.array([r * np.cos(0.3), r * np.sin(0.3)])
    return (np.append(u, r * r) if dae else u), T * 1.05


def radius(orbit):
    return np.sqrt(orbit.states[:, 0] ** 2 + orbit.states[:, 1] ** 2)


@pytest.mark.parametrize("dae", [False, True])
def test_supercritical_cycle_radius_period_multiplier_order_two(dae):
    model = StuartLandauDAE() if dae else StuartLandau()
    mu = 0.25
    (q, T_exact, mu_radial), = model.exact(mu)
    errors = []
    for N in (80, 160, 320):
        orbit = solve_orbit(model, *guess(model, mu, q, T_exact, dae), mu, N, tol=1e-11)
        assert orbit.converged and orbit.residual <= 1e-11
        m = orbit.nontrivial_multipliers()
        radial = m[np.argmax(np.abs(m))]
        errors.append([np.max(np.abs(radius(orbit) - np.sqrt(q))), abs(orbit.T - T_exact),
                       abs(radial - mu_radial), orbit.trivial_error])
        print(f"dae={dae} N={N} |r-r*|={errors[-1][0]:.3e} |T-T*|={errors[-1][1]:.3e} "
              f"|mu_r-exact|={errors[-1][2]:.3e} |mu_1-1|={errors[-1][3]:.3e} iterations {orbit.iterations} "
              f"multipliers {orbit.multipliers}")
        if dae:          # the algebraic row holds on every state (steps polished to roundoff; U0 to tol)
            s = orbit.states
            assert np.max(np.abs(s[1:, 2] - s[1:, 0] ** 2 - s[1:, 1] ** 2)) < 1e-13
            assert abs(s[0, 2] - s[0, 0] ** 2 - s[0, 1] ** 2) < 3e-11
    e = np.array(errors)
    orders = np.log2(e[:-1] / e[1:])
    print("orders (radius, period, radial multiplier, trivial multiplier)", orders)
    h = T_exact / 320
    assert e[-1, 0] < 2 * h * h and e[-1, 1] < 10 * h * h
    # period and radial multiplier: order 2 at once; the radius (max over the states, largest in
    # the BDF1/BDF2 start steps) approaches order 2 from above (an h^3 term)
    assert np.all(np.abs(orders[:, 1:3] - 2) < 0.1)
    assert np.all((orders[:, 0] > 1.9) & (orders[:, 0] < 2.5)) and abs(orders[-1, 0] - 2) < 0.25
    # the discrete map commutes with rotations z -> e^{i a} z: the trivial multiplier is 1 exactly
    assert np.all(e[:, 3] < 1e-9)


def test_subcritical_unstable_cycle_found_by_newton_not_by_time_stepping():
    model = StuartLandau(l3=1.0, l5=-1.0, b3=0.5)
    mu = -0.1
    (q_small, T_small, mu_small), (q_big, T_big, mu_big) = model.exact(mu)
    orbits = {}
    for N in (80, 160):
        orbits[N] = solve_orbit(model, *guess(model, mu, q_small, T_small), mu, N, tol=1e-11)
    orbit = orbits[160]
    m = orbit.nontrivial_multipliers()
    print("unstable cycle: r", radius(orbit)[0], "exact", np.sqrt(q_small), "T", orbit.T, T_small,
          "multipliers", orbit.multipliers, "exact radial", mu_small)
    assert not orbit.stable() and abs(m[0] - mu_small) / mu_small < 1e-2
    h = T_small / 160
    assert abs(radius(orbit)[0] - np.sqrt(q_small)) < 2 * h * h and abs(orbit.T - T_small) < 10 * h * h
    e = [abs(orbits[N].T - T_small) for N in (80, 160)]
    assert abs(np.log2(e[0] / e[1]) - 2) < 0.15
    # time stepping from just outside the unstable cycle leaves it for the stable one
    class Clock:
        def residual(self, U, Udot, p=None): return model.residual(U, Udot, mu)
        def jacobian(self, U, Udot, p=None): return model.jacobian(U, Udot, mu)
        def mass(self, U, p=None): return model.mass(U, mu)
    run = integrate(Clock(), orbit.U0 * (1 + 1e-3), t_end=8 * T_small, dt=T_small / 160)
    r_end = np.hypot(*run.U)
    print("time stepping from 1.001 x the unstable cycle ends at r", r_end, "stable cycle r", np.sqrt(q_big))
    assert abs(r_end - np.sqrt(q_big)) < 1e-2


@pytest.mark.parametrize("l3, criticality", [(-1.0, "supercritical"), (1.0, "subcritical")])
def test_start_from_hopf_point_amplitude_law_and_criticality(l3, criticality):
    model = StuartLandau(l3=l3, l5=-1.0 if l3 > 0 else 0.0)
    hopf = HopfPoint(u=np.zeros(2), p=0.0, omega=model.w, phi=np.array([1.0, -1.0j]) / np.sqrt(2))
    start = cycle_from_hopf(model, hopf, N=100, amplitude=0.1)
    # exact: r^2 = q with mu = -l3 q - l5 q^2; the guess's amplitude 0.1 is r sqrt 2 here
    q = radius(start.orbit)[0] ** 2
    print(criticality, "p", start.orbit.p, "q", q, "law a", start.law, "radial", start.radial_multiplier)
    assert start.criticality == criticality
    h = 2 * np.pi / 100                       # the discrete map's Hopf value is O(h^2) off 0
    assert abs(start.orbit.p - (-l3 * q - model.l5 * q * q)) < 0.1 * h * h
    # two-amplitude law of mu = -l3 q - l5 q^2, q = r^2 = A^2 / 2 (exact for the ODE)
    A1, A2 = start.amplitudes
    law = -l3 / 2 - model.l5 * (A1 ** 2 + A2 ** 2) / 4
    assert abs(start.law - law) < 1e-3 * abs(law)
    # the law inverted: amplitude for a target mu, against the exact cycle (r sqrt 2) at the
    # same distance from the Hopf value (the discrete map's p_0 = O(h^2), fitted with the law)
    target = 0.5 * start.orbit.p
    q_exact = min(q for q, _, _ in model.exact(target - start.hopf_estimate))
    assert abs(start.amplitude_at(target) - np.sqrt(2 * q_exact)) < 0.02 * np.sqrt(2 * q_exact)
    with pytest.raises(ValueError, match="side"):
        start.amplitude_at(-target)


def test_hopf_start_hands_over_each_orbit_as_it_converges():
    """cycle_from_hopf(on_orbit=...) gets the A orbit before the A/2 solve begins, so a caller
    that writes it keeps it when the A/2 solve fails (here: the model breaks after the first)."""
    class Breaks(StuartLandau):
        broken = False

        def residual(self, u, udot, mu):
            if self.broken:
                raise FloatingPointError("the model broke during the A/2 orbit")
            return super().residual(u, udot, mu)
    model = Breaks()
    hopf = HopfPoint(u=np.zeros(2), p=0.0, omega=model.w, phi=np.array([1.0, -1.0j]) / np.sqrt(2))
    kept = []

    def on_orbit(A, orbit):                   # its trajectory still whole: the caller may describe it
        kept.append((A, orbit, getattr(orbit.trajectory, "released", False)))
        model.broken = True
    with pytest.raises(FloatingPointError, match="A/2"):
        cycle_from_hopf(model, hopf, N=100, amplitude=0.1, on_orbit=on_orbit)
    (A, orbit, released), = kept
    q = radius(orbit)[0] ** 2                   # r^2 = A^2 / 2 (the amplitude constraint), mu = q
    h = 2 * np.pi / 100
    assert A == 0.1 and abs(q - A * A / 2) < 1e-10 and abs(orbit.p - q) < 0.1 * h * h and not released
    # unbroken, both orbits are handed over, in the order A, A/2, and are the start's
    model.broken, kept[:] = False, []
    start = cycle_from_hopf(model, hopf, N=100, amplitude=0.1, on_orbit=lambda A, o: kept.append((A, o.p)))
    assert kept == list(zip(start.amplitudes, start.parameters))


class Linear:
    """u' = [[s, -w], [w, s]] u: the eigenvalues s +- i w."""

    def __init__(self, lam):
        self.A = np.array([[lam.real, -lam.imag], [lam.imag, lam.real]])

    def residual(self, u, udot, p):
        return udot - self.A @ u

    def jacobian(self, u, udot, p):
        return -self.A

    def mass(self, u, p):
        return np.eye(2)


def test_discrete_multiplier_is_the_period_maps_mode():
    """discrete_multiplier(lam, T, N) against the eigenvalues of the Trajectory's monodromy of a
    linear system (its graded BDF1/BDF2 start included); discrete_growth_rate's period turns the
    mode by exactly one cycle, and its rate tends to Re lam as N grows: O(h^3) from the BDF2
    steps (the ratio 6 and 5.6 per halving at N = 40, 80), O(h^2) from the start's BDF1 step
    (the ratio tends to 4 beyond N = 600)."""
    lam = 0.01 + 3.4j
    for N, T in ((40, 1.01 * 2 * np.pi / 3.4), (12, 2.0)):
        M = np.column_stack([Trajectory(Linear(lam), e, T, 0.0, N).U_end for e in np.eye(2)])
        m = discrete_multiplier(lam, T, N)
        assert np.min(np.abs(np.linalg.eigvals(M) - m)) < 1e-13 * abs(m), (np.linalg.eigvals(M), m)
    rate, T = discrete_growth_rate(lam, 40)
    m = discrete_multiplier(lam, T, 40)
    assert abs(m.imag) < 1e-13 and m.real > 0 and abs(np.log(m.real) / T - rate) < 1e-14
    gaps = [lam.real - discrete_growth_rate(lam, N)[0] for N in (40, 80, 160)]
    print("BDF2 damping of 0.01 + 3.4i, N = 40, 80, 160:", gaps)
    assert gaps[0] > 0 and 5.5 < gaps[0] / gaps[1] < 6.5 and 5 < gaps[1] / gaps[2] < 6
    with pytest.raises(ValueError, match="Im lam > 0"):
        discrete_growth_rate(0.1, 40)


def test_hopf_start_is_born_where_the_discrete_growth_rate_vanishes():
    """The two-amplitude law's p_0 (cycle_from_hopf, N = 20: a coarse map) is the mu where
    discrete_growth_rate(mu + i w, N) = 0, not the ODE's 0: the map's Hopf point, to O(A^4)."""
    from scipy.optimize import brentq
    model, N = StuartLandau(), 20
    hopf = HopfPoint(u=np.zeros(2), p=0.0, omega=model.w, phi=np.array([1.0, -1.0j]) / np.sqrt(2))
    start = cycle_from_hopf(model, hopf, N=N, amplitude=0.02, tol=1e-12)
    mu_h = brentq(lambda mu: discrete_growth_rate(mu + 1j * model.w, N)[0], -0.1, 0.1, xtol=1e-15)
    print("discrete Hopf point", mu_h, "the start's p_0", start.hopf_estimate)
    assert mu_h > 5e-3 and abs(start.hopf_estimate - mu_h) < 1e-9
    # map_hopf_parameter's secant from the equations' Hopf point finds it from the eigenvalues
    p_h, history = map_hopf_parameter(lambda mu: mu + 1j * model.w, 0.0, 1e-3, N, tol=1e-12)
    print("secant", [(q, r) for q, _, r in history])
    assert abs(p_h - mu_h) < 1e-13 and len(history) <= 6 and p_h == history[-1][0]
    with pytest.raises(ValueError, match="dp must be nonzero"):
        map_hopf_parameter(lambda mu: mu + 1j, 0.0, 0.0, N, tol=1e-12)


def test_period_map_taylor_ratios_state_period_parameter():
    model = StuartLandauDAE(l5=-0.3)
    mu, N = 0.2, 30
    rng = np.random.default_rng(1)
    U0 = np.array([0.4, 0.1, 0.0])
    U0[2] = U0[0] ** 2 + U0[1] ** 2 + 0.01                  # off the constraint: a general point
    T = 6.0
    base = Trajectory(model, U0, T, mu, N, with_parameter=True)
    for name, (dU, dT, dp) in {"U0": (rng.standard_normal(3), 0.0, 0.0), "T": (np.zeros(3), 1.0, 0.0),
                               "p": (np.zeros(3), 0.0, 1.0)}.items():
        def phi(x):
            return Trajectory(model, U0 + x[0] * dU, T + x[0] * dT, mu + x[0] * dp, N).U_end
        eps, rem = taylor_remainders(phi, np.zeros(1), np.ones(1), base.tangent(dU, dT, dp), eps0=1e-2)
        rr = ratios(rem)
        print(name, "remainders", rem, "ratios", rr)
        assert all(3.6 < q < 4.4 for q in rr), (name, rr)


class StuartLandauWithModes(StuartLandau):
    """The Stuart-Landau cycle times m decoupled linear modes v_k' = -k/2 v_k (sparse matrices):
    multipliers exactly 1, exp(-2 mu T) and exp(-k T / 2)."""

    def __init__(self, modes=10):
        super().__init__()
        self.rates = -0.5 * np.arange(1, modes + 1)

    def residual(self, u, udot, mu):
        return np.concatenate([super().residual(u[:2], udot[:2], mu), udot[2:] - self.rates * u[2:]])

    def jacobian(self, u, udot, mu):
        import scipy.sparse as sp
        return sp.block_diag([sp.csr_matrix(super().jacobian(u[:2], udot[:2], mu)),
                              sp.diags(-self.rates)], format="csr")

    def mass(self, u, mu):
        import scipy.sparse as sp
        return sp.identity(u.size, format="csr")


def test_arnoldi_multipliers_match_dense_and_exact():
    model = StuartLandauWithModes(modes=10)
    mu, N = 0.3, 200
    (q, T, radial), = model.exact(mu)
    U0 = np.concatenate([[np.sqrt(q) * 1.05, 0.0], 0.01 * np.ones(10)])
    dense = solve_orbit(model, U0, T, mu, N)          # monodromy built column by column
    arnoldi = solve_orbit(model, U0, T, mu, N, multiplier_dense_limit=8, n_multipliers=5)  # ARPACK on products
    mu_dense, mu_arnoldi = dense.multipliers[:5], arnoldi.multipliers
    print("Arnoldi", mu_arnoldi, "dense", mu_dense)
    assert np.allclose(np.sort(mu_arnoldi.real), np.sort(mu_dense.real), rtol=1e-8, atol=1e-12)
    assert np.all(np.abs(mu_arnoldi.imag) < 1e-12) and arnoldi.trivial_error < 1e-9
    # Floquet exponents log(mu) / T: the radial one (the cycle's own O(h^2) error, as in the test
    # above) and the linear modes, whose BDF2 principal root gives lambda + lambda^3 h^2 / 3 + ...
    got = np.log(np.sort(mu_arnoldi.real)[::-1]) / arnoldi.T
    h = arnoldi.T / N
    radial = got[np.argmin(np.abs(got + 2 * mu))]
    modes = np.sort(got[np.abs(got + 2 * mu) > 0.05])[::-1][1:]       # without the trivial 0
    exact = model.rates[:modes.size]
    print("radial exponent", radial, "exact", -2 * mu, "modes", modes, "errors", modes - exact,
          "lambda^3 h^2 / 3", exact ** 3 * h * h / 3)
    assert abs(radial + 2 * mu) < 2 * h * h
    assert modes.size == 3 and np.allclose(modes - exact, exact ** 3 * h * h / 3, rtol=0.1, atol=1e-9)
