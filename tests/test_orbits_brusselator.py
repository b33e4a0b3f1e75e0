"""The Brusselator cycle (a = 1, b = 3) against an independent reference: scipy's DOP853 at
rtol = atol = 1e-13 integrated for 300 time units onto the cycle, the period from successive
upward crossings of x = a, and the nontrivial Floquet multiplier from Liouville's formula
mu_2 = exp(int_0^T trace f'(u(t)) dt) (planar system, trivial multiplier 1).
The BDF2 period map's period at N = 200, 400, 800, 1600 has errors C2 h^2 + C3 h^3 + ...; two
Richardson levels (removing h^2, then h^3) reach the reference to better than 1e-6.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers.orbits import solve_orbit

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)

A, B = 1.0, 3.0


class Brusselator:
    def f(self, u, b):
        x, y = u
        return np.array([A - (b + 1) * x + x * x * y, b * x - x * x * y])

    def df(self, u, b):
        x, y = u
        return np.array([[-(b + 1) + 2 * x * y, x * x], [b - 2 * x * y, -x * x]])

    def residual(self, u, udot, b):
        return udot - self.f(u, b)

    def jacobian(self, u, udot, b):
        return -self.df(u, b)

    def mass(self, u, b):
        return np.eye(2)

    def parameter_derivative(self, u, udot, b):
        return np.array([u[0], -u[0]])


@pytest.fixture(scope="module")
def reference():
    model = Brusselator()

    def crossing(t, u):
        return u[0] - A
    crossing.direction = 1

    def rhs(t, z):                              # state and the integral of the trace
        return np.append(model.f(z[:2], B), np.trace(model.df(z[:2], B)))
    sol = solve_ivp(rhs, (0, 300), [1.0, 1.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13,
                    events=crossing, dense_output=True)
    te = sol.t_events[0]
    periods = np.diff(te)
    assert np.ptp(periods[-4:]) < 1e-10           # on the cycle
    mu2 = np.exp(sol.sol(te[-1])[2] - sol.sol(te[-2])[2])
    return periods[-1], sol.sol(te[-1])[:2], mu2


def test_brusselator_period_richardson_and_multipliers(reference):
    T_ref, u_ref, mu2_ref = reference
    model = Brusselator()
    Ns, Ts, mu2, trivial = (200, 400, 800, 1600), [], [], []
    for N in Ns:
        orbit = solve_orbit(model, u_ref + 0.02, 1.01 * T_ref, B, N, tol=1e-11)
        Ts.append(orbit.T)
        m = orbit.nontrivial_multipliers()
        mu2.append(m[0].real)
        trivial.append(orbit.trivial_error)
        print(f"N={N} T-T_ref={orbit.T - T_ref:.3e} mu2={m[0].real:.6e} (Liouville {mu2_ref:.6e}) "
              f"|mu1-1|={orbit.trivial_error:.2e} {orbit.iterations} Newton, "
              f"{orbit.stats.factorizations} LU, {orbit.stats.gmres_iterations} GMRES iterations")
    Ts = np.array(Ts)
    r1 = (4 * Ts[1:] - Ts[:-1]) / 3            # removes h^2
    r2 = (8 * r1[1:] - r1[:-1]) / 7            # removes h^3
    print("T ref", T_ref, "raw errors", Ts - T_ref, "Richardson 1", r1 - T_ref, "Richardson 2", r2 - T_ref)
    e = np.abs(Ts - T_ref)
    assert e[-1] < 1e-4 and 3.5 < e[-2] / e[-1] < 4.2          # order 2 in the raw period
    assert 7.0 < abs(r1[-2] - T_ref) / abs(r1[-1] - T_ref) < 9.0   # then order 3
    assert abs(r2[-1] - T_ref) < 1e-6
    em = np.abs(np.array(mu2) - mu2_ref)
    print("multiplier errors", em, "ratios", em[:-1] / em[1:])
    assert em[-1] / mu2_ref < 2e-3 and np.all((3.5 < em[:-1] / em[1:]) & (em[:-1] / em[1:] < 4.6))
    assert trivial[-1] < 1e-5 and trivial[-1] < trivial[0] / 100   # the trivial multiplier -> 1
