"""A cycle family that ends on a homoclinic orbit: x' = y, y' = mu y + x - x^2 + x y.
The equilibrium (1, 0) has a Hopf point at mu = -1 (omega = 1); its cycles grow until they
touch the saddle (0, 0) at mu_c.  Independent reference: mu_c from scipy's DOP853 (rtol 1e-13)
shooting the saddle's unstable manifold and bisecting the sign of its return (about -0.86455);
near mu_c the period obeys T = -(1/lambda_u) log|mu - mu_c| + b with lambda_u the saddle's
unstable eigenvalue at mu_c.  With N fixed, h = T/N grows along the family, so the raw BDF2
family drifts by O(h^2) exactly where |mu - mu_c| is small: the test continues the family at
N = 100 (the engine, up to the period bound), re-solves six of its orbits at fixed T with mu
free at N = 200 and 400, removes h^2 and h^3 by Richardson, and fits the log law to that.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from solvers.orbit_events import fit_log_period
from solvers.orbit_family import HopfPoint, continue_orbits, cycle_from_hopf
from solvers.orbits import solve_orbit

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)


class Homoclinic:
    def f(self, u, mu):
        x, y = u
        return np.array([y, mu * y + x - x * x + x * y])

    def residual(self, u, udot, mu):
        return udot - self.f(u, mu)

    def jacobian(self, u, udot, mu):
        x, y = u
        return -np.array([[0.0, 1.0], [1 - 2 * x + y, mu + x]])

    def mass(self, u, mu):
        return np.eye(2)

    def parameter_derivative(self, u, udot, mu):
        return np.array([0.0, -u[1]])


def unstable_eigenvalue(mu):
    return (mu + np.sqrt(mu * mu + 4)) / 2


def homoclinic_reference():
    """mu where the saddle's unstable manifold (x > 0 branch) returns to the saddle."""
    model = Homoclinic()

    def split(mu, d=1e-6):
        lu = unstable_eigenvalue(mu)
        u0 = d * np.array([1.0, lu]) / np.hypot(1.0, lu)
        past_saddle = lambda t, u: u[0]                 # overshoot: crosses x = 0 (y < 0)
        past_saddle.terminal, past_saddle.direction = True, -1
        turned = lambda t, u: u[1]                      # undershoot: y back through 0 (x > 0)
        turned.terminal, turned.direction = True, 1
        s = solve_ivp(lambda t, u: model.f(u, mu), (0, 400), u0, method="DOP853", rtol=1e-13,
                      atol=1e-16, events=[past_saddle, turned])
        return s.y_events[0][0][1] if len(s.t_events[0]) else s.y_events[1][0][0]
    return brentq(split, -0.9, -0.8, xtol=1e-13)


def test_period_grows_like_log_distance_to_homoclinic():
    mu_c = homoclinic_reference()
    a_exact = 1 / unstable_eigenvalue(mu_c)
    model = Homoclinic()
    hopf = HopfPoint(u=np.array([1.0, 0.0]), p=-1.0, omega=1.0, phi=np.array([1.0, 1.0j]) / np.sqrt(2))
    start = cycle_from_hopf(model, hopf, N=100, amplitude=0.1)
    # cycles on the side mu > -1 where (1, 0) is unstable (trace mu + 1), attracting: supercritical
    assert start.law > 0 and start.radial_multiplier < 1 and start.criticality == "supercritical"
    family = continue_orbits(model, start.orbit, p_end=0.0, ds=0.2, ds_max=0.6, T_max=13.5, tol=1e-10,
                             keep_orbits=True)
    assert family.stop_reason == "T_max" and family.special[-1]["kind"] == "period_growth"
    p, T = family.array("p"), family.array("T")
    assert np.all(np.diff(T) > 0) and np.all(p < mu_c + 0.01)
    rows = []
    for target in (8.5, 9.5, 10.5, 11.5, 12.5, 13.5):
        orbit = family.orbits[int(np.argmin(np.abs(T - target)))]
        period, ps = orbit.T, [orbit.p]
        for N in (200, 400):                         # same period, mu free
            orbit = solve_orbit(model, orbit.U0, period, orbit.p, N, phase=(orbit.U0, orbit.trajectory.udot_end),
                                constraint=(np.zeros(2), 1.0, 0.0, period), tol=1e-10, multipliers=False)
            ps.append(orbit.p)
        ps = np.array(ps)
        r1 = (4 * ps[1:] - ps[:-1]) / 3
        rows.append((period, (8 * r1[1] - r1[0]) / 7))
        print(f"T={period:.4f} mu - mu_c: N=100,200,400 {ps - mu_c}, Richardson {rows[-1][1] - mu_c:.3e}")
    rows = np.array(rows)
    fit = fit_log_period(rows[:, 1], rows[:, 0])
    print("reference mu_c", mu_c, "1/lambda_u", a_exact, "fit", fit)
    assert abs(fit["p_c"] - mu_c) < 1e-4
    assert abs(fit["a"] - a_exact) < 0.03 * a_exact
