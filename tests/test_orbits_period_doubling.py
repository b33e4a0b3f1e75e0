"""Period doubling of the Rossler cycle (a = b = 0.2, parameter c): the family continued from
c = 2.5 meets a multiplier -1 near c = 2.83.  Independent reference: a shooting method on
scipy's DOP853 (rtol 1e-12) with the variational equations (unknowns x0, z0, T on the section
y = 0), secant in c on mu + 1 = 0.  The BDF2 period map's crossing c*(N) converges to it at
order 2; one Richardson step (N = 150, 300) removes most of the gap.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers.orbit_events import crossing_value, locate_crossing
from solvers.orbit_family import continue_orbits, cycle_from_period_doubling
from solvers.orbits import Trajectory, solve_orbit

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)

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


def test_branch_switching_at_the_period_doubling():
    """The period-2 branch from the located PD orbit along its Floquet vector w (M w = -w):
    cycle_from_period_doubling solves the doubled map Phi o Phi (repeats = 2) with the
    amplitude <U0' - U_PD, w> = A fixed.  The PD orbit is an exact fixed point of Phi o Phi, so
    the pitchfork is perfect and the law p - p_0 = a A^2 from A, A/2 puts p_0 at the located
    crossing up to O(A^3) (the base orbit moves with p, so the amplitude along w has an A^2
    part; 8 times smaller at half A) -- a broken pitchfork would leave an O(1) gap in A.  Independent answer: the period-2
    cycle at c = 2.9 by DOP853 shooting (period about 2 x 5.77, stable: the nontrivial
    multipliers inside the unit circle, unlike the period-1 cycle traversed twice, whose
    mu^2 > 1); the BDF2 period-2 cycle's period converges to it at order 2."""
    model = Rossler()
    ua, Ta, _ = shoot(model, np.array([-4.0, 0.0, 0.03]), 5.8, 2.8)
    ub, Tb, _ = shoot(model, ua, Ta, 2.87)
    errors, ref = [], None
    for N in (80, 160):
        a, b = solve_orbit(model, ua, Ta, 2.8, N), solve_orbit(model, ub, Tb, 2.87, N)
        p_pd, pd = locate_crossing(model, a, b, "period_doubling")
        start = cycle_from_period_doubling(model, pd, 0.1)
        o = start.orbit
        assert abs(start.multiplier + 1) < 1e-9 and o.trajectory.repeats == 2
        w = start.floquet_vector                                   # M w = -w for the N-step map
        assert np.max(np.abs(Trajectory(model, pd.U0, pd.T, pd.p, N).tangent(w) + w)) < 1e-8
        assert start.law > 0 and o.p > p_pd and abs(o.T - 2 * pd.T) < 0.01 * pd.T   # supercritical
        shift = np.max(np.abs(o.states[:N + 2] - o.states[N + 2:2 * N + 4]))   # U(t + T_PD) - U(t)
        assert shift > 0.1                                                      # period 2, not 1
        if N == 80:
            half = cycle_from_period_doubling(model, pd, 0.05)
            e1, e2 = abs(start.pd_estimate - p_pd), abs(half.pd_estimate - p_pd)
            print(f"p_0 - p_PD: {e1:.3e} (A = 0.1), {e2:.3e} (A = 0.05), ratio {e1 / e2:.2f}")
            assert e1 < 1e-3 and 5 < e1 / e2 < 17       # O(A^3) to O(A^4): the quadratic law is exact
        # the period-2 cycle at c = 2.9, from the start scaled to the law's amplitude there
        A = np.sqrt((2.9 - start.pd_estimate) / start.law)
        q = solve_orbit(model, pd.U0 + (A / 0.1) * (o.U0 - pd.U0), o.T, 2.9, N, repeats=2)
        if ref is None:
            U = q.states
            i = next(j for j in range(len(U) - 1) if U[j, 1] > 0 >= U[j + 1, 1])
            ref = shoot(model, U[i], q.T, 2.9)
            assert np.max(np.abs(np.sort(np.abs(ref[2]))[:2])) < 0.9          # stable period 2
            assert np.max(np.abs(flow(model, ref[0], ref[1] / 2, 2.9)[0] - ref[0])) > 0.1   # not period 1
        mu = np.sort(np.abs(q.multipliers))
        errors.append(abs(q.T - ref[1]))
        print(f"N={N}: PD at c = {p_pd:.8f}, start at c = {o.p:.6f} (A = 0.1), law a = {start.law:.4f}, "
              f"T-shift {shift:.3f}; at c = 2.9 T = {q.T:.8f} (reference {ref[1]:.8f}), |mu| {mu} "
              f"(reference {np.sort(np.abs(ref[2]))})")
        assert q.converged and abs(mu[-2] - np.sort(np.abs(ref[2]))[1]) < 0.1
    print("period errors", errors, "ratio", errors[0] / errors[1])
    assert 3.5 < errors[0] / errors[1] < 4.6 and errors[1] < 0.01
