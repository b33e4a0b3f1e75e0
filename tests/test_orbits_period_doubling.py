"""Period doubling of the Rossler cycle (a = b = 0.2, parameter c): the family continued from
c = 2.5 meets a multiplier -1 near c = 2.83.  Independent reference: a shooting method on
scipy's DOP853 (rtol 1e-12) with the variational equations (unknowns x0, z0, T on the section
y = 0), secant in c on mu + 1 = 0.  The BDF2 period map's crossing c*(N) converges to it at
order 2; one Richardson step (N = 150, 300) removes most of the gap.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers.orbit_family import continue_orbits, crossing_value
from solvers.orbits import solve_orbit

A = B = 0.2


class Rossler:
    def f(self, u, c):
        x, y, z = u
        return np.array([-y - z, x + A * y, B + z * (x - c)])

    def df(self, u, c):
        x, y, z = u
        return np.array([[0.0, -1.0, -1.0], [1.0, A, 0.0], [z, 0.0, x - c]])

    def residual(self, u, udot, c):
        return udot - self.f(u, c)

    def jacobian(self, u, udot, c):
        return -self.df(u, c)

    def mass(self, u, c):
        return np.eye(3)

    def parameter_derivative(self, u, udot, c):
        return np.array([0.0, 0.0, u[2]])


def flow(model, u0, T, c):
    """(u(T), monodromy) by DOP853 on the state and its variational equations."""
    def rhs(t, w):
        u, M = w[:3], w[3:].reshape(3, 3)
        return np.concatenate([model.f(u, c), (model.df(u, c) @ M).ravel()])
    s = solve_ivp(rhs, (0, T), np.concatenate([u0, np.eye(3).ravel()]), method="DOP853",
                  rtol=1e-12, atol=1e-13)
    return s.y[:3, -1], s.y[3:, -1].reshape(3, 3)


def shoot(model, u0, T, c):
    """Cycle through the section y = 0: Newton on (x0, z0, T); returns u0, T, multipliers."""
    u0 = np.array([u0[0], 0.0, u0[2]])
    for _ in range(20):
        uT, M = flow(model, u0, T, c)
        r = uT - u0
        if np.max(np.abs(r)) < 1e-11:
            return u0, T, np.linalg.eigvals(M)
        J = np.column_stack([M[:, 0] - [1, 0, 0], M[:, 2] - [0, 0, 1], model.f(uT, c)])
        d = np.linalg.solve(J, -r)
        u0, T = u0 + np.array([d[0], 0.0, d[1]]), T + d[2]
    raise RuntimeError("reference shooting did not converge")


def reference_period_doubling(model, u0, T, c_a, c_b):
    def g(c, u0, T):                            # mu + 1 for the multiplier nearest -1 (real)
        u0, T, mu = shoot(model, u0, T, c)
        return mu[np.argmin(np.abs(mu + 1))].real + 1, u0, T
    (ga, u0, T), (gb, _, _) = g(c_a, u0, T), g(c_b, u0, T)
    for _ in range(30):                         # secant on mu + 1 (real multiplier near -1)
        c = c_b - gb * (c_b - c_a) / (gb - ga)
        gc, u0, T = g(c, u0, T)
        if abs(gc) < 1e-12:
            return c
        c_a, ga, c_b, gb = c_b, gb, c, gc
    return c


def test_rossler_period_doubling_against_independent_shooting():
    model = Rossler()
    crossing = lambda t, u: u[1]
    crossing.direction = -1
    run = solve_ivp(lambda t, u: model.f(u, 2.5), (0, 300), [1.0, 1.0, 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, events=crossing)
    u_start, T_start = run.y_events[0][-1], np.diff(run.t_events[0])[-1]
    c_ref = reference_period_doubling(model, u_start, T_start, 2.8, 2.85)
    found = {}
    for N in (150, 300):
        orbit = solve_orbit(model, u_start, T_start, 2.5, N)
        family = continue_orbits(model, orbit, p_end=3.0, ds=0.1, ds_max=0.3)
        pd = [q for q in family.special if q["kind"] == "period_doubling"]
        assert len(pd) == 1 and pd[0]["orbit"] is not None, family.special
        mu = pd[0]["multipliers"]
        assert abs(crossing_value(mu, "period_doubling")) < 1e-9
        found[N] = pd[0]["p"]
        print(f"N={N}: period doubling at c = {found[N]:.8f} (reference {c_ref:.8f}), T = {pd[0]['T']:.6f}, "
              f"multipliers {mu}, {family.stats['factorizations']} LU")
        # other events: none on [2.5, 3]; the multipliers stay real
        assert [q["kind"] for q in family.special] == ["period_doubling"]
    e1, e2 = abs(found[150] - c_ref), abs(found[300] - c_ref)
    richardson = (4 * found[300] - found[150]) / 3
    print("errors", e1, e2, "ratio", e1 / e2, "Richardson error", richardson - c_ref)
    assert 3.3 < e1 / e2 < 4.7 and e2 < 0.01
    assert abs(richardson - c_ref) < 0.1 * e2
