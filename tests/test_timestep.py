"""Accuracy of solvers/timestep.py: observed orders on an ODE, index-1 and index-2 DAEs and a
DAE with a state-dependent mass matrix (manufactured solutions), frequency from zero
crossings, steady states, the local error constant, and a Taylor test of the iteration matrix.

Non-autonomous problems carry a clock unknown tau with tau' = 1 (the integrator only knows
R(U, Udot)); BDF integrates it exactly, so tau_n = t_n.
"""
import numpy as np
import pytest
import scipy.sparse as sp

from solvers.timestep import bdf_coefficients, error_factor, extrapolate, integrate, iteration_matrix
from taylor import ratios, taylor_remainders


def observed_orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])          # the step halves from one run to the next


class Oscillator:
    """y'' + 2 zeta w y' + w^2 y = 0 as U = (y, y'), B = I."""

    def __init__(self, w=2 * np.pi, zeta=0.05):
        self.w, self.zeta = w, zeta
        self.K = sp.csr_matrix(np.array([[0.0, -1.0], [w * w, 2 * zeta * w]]))
        self.wd = w * np.sqrt(1 - zeta ** 2)

    def residual(self, U, Udot, p=None):
        return Udot + self.K @ U

    def jacobian(self, U, Udot, p=None):
        return self.K

    def mass(self, U, p=None):
        return sp.identity(2, format="csr")

    def observe(self, t, U, Udot):
        return {"y": U[0]}

    def exact(self, t):                     # y(0) = 1, y'(0) = 0
        a, wd = self.zeta * self.w, self.wd
        return np.exp(-a * t) * np.array([np.cos(wd * t) + a / wd * np.sin(wd * t),
                                          -(self.w ** 2 / wd) * np.sin(wd * t)])


@pytest.mark.parametrize("scheme, t_end, steps, order", [("bdf2", 3.0, 100, 2), ("bdf1", 1.0, 800, 1)])
def test_oscillator_global_error_order(scheme, t_end, steps, order):
    osc = Oscillator()
    errors = []
    for k in range(4):
        r = integrate(osc, [1.0, 0.0], 0.0, t_end=t_end, dt=t_end / (steps * 2 ** k), scheme=scheme)
        assert r.stop_reason == "t_end" and r.t == t_end
        errors.append(np.max(np.abs(r.U - osc.exact(t_end))))
    p = observed_orders(errors)
    print(scheme, "errors", errors, "orders", p)
    assert order - 0.2 <= p[-1] <= order + 0.2 and np.all(p > order - 0.35)


def test_start_levels_cut_the_first_interval_error_and_keep_second_order():
    """The error after the first interval [0, dt]: one BDF1 step of dt (start_levels=0) makes
    dt^2/2 |y''|; BDF1 at dt/8 then BDF2 (the default) about 1/64 of it.  Both starts give a
    second-order global error."""
    osc = Oscillator(zeta=0.3)
    dt = 0.01
    first = {k: abs(integrate(osc, [1.0, 0.0], 0.0, n_steps=1, dt=dt, start_levels=k).U[0]
                    - osc.exact(dt)[0]) for k in (0, 3)}
    print("error of y after the first interval", first)
    assert first[0] == pytest.approx(dt ** 2 / 2 * osc.w ** 2, rel=0.2)
    assert first[3] < first[0] / 30
    for levels in (0, 3):
        e = [np.max(np.abs(integrate(osc, [1.0, 0.0], 0.0, t_end=0.5, dt=0.5 / n,
                                     start_levels=levels).U - osc.exact(0.5))) for n in (50, 100, 200)]
        assert 1.8 <= observed_orders(e)[-1] <= 2.2


def crossing_times(t, y):
    """Upward zero crossings, each from a cubic through the 4 samples around it (so that the
    interpolation error, O(dt^4), does not mask the scheme's phase error)."""
    out = []
    for i in np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]:
        if 1 <= i < len(t) - 2:
            c = np.polyfit(t[i - 1:i + 3] - t[i], y[i - 1:i + 3], 3)
            roots = [r.real for r in np.roots(c)
                     if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= t[i + 1] - t[i]]
            out.append(t[i] + roots[0])
    return np.array(out)


def test_oscillation_period_from_zero_crossings_converges_as_dt2():
    osc = Oscillator(zeta=0.02)
    period = 2 * np.pi / osc.wd
    errors = []
    for steps_per_period in (25, 50, 100, 200):
        r = integrate(osc, [1.0, 0.0], 0.0, t_end=8 * period, dt=period / steps_per_period)
        tc = crossing_times(r.times, r.series["y"])
        assert len(tc) == 8
        measured = np.polyfit(np.arange(len(tc)), tc, 1)[0]
        errors.append(abs(measured - period) / period)
    p = observed_orders(errors)
    print("relative period errors", errors, "orders", p)
    assert 1.8 <= p[-1] <= 2.2 and errors[-1] < 1e-3


class Index1:
    """x' = -x + z, 0 = z - x^2 - g(tau), 0 = u - x' (a row like the no-slip u - C qdot = 0,
    whose B part couples to another unknown's velocity), tau' = 1.  U = (x, z, u, tau)."""

    x = staticmethod(lambda t: np.cos(t) + 0.5 * np.sin(2 * t))
    dx = staticmethod(lambda t: -np.sin(t) + np.cos(2 * t))
    d2x = staticmethod(lambda t: -np.cos(t) - 2 * np.sin(2 * t))

    def g(self, t):
        return self.dx(t) + self.x(t) - self.x(t) ** 2

    def dg(self, t):
        return self.d2x(t) + self.dx(t) - 2 * self.x(t) * self.dx(t)

    def residual(self, U, Udot, p=None):
        x, z, u, tau = U
        return np.array([Udot[0] + x - z, z - x * x - self.g(tau), u - Udot[0], Udot[3] - 1.0])

    def jacobian(self, U, Udot, p=None):
        x, z, u, tau = U
        return sp.csr_matrix(np.array([[1.0, -1, 0, 0], [-2 * x, 1, 0, -self.dg(tau)],
                                       [0, 0, 1, 0], [0, 0, 0, 0]]))

    def mass(self, U, p=None):
        return sp.csr_matrix(np.array([[1.0, 0, 0, 0], [0, 0, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]))

    def observe(self, t, U, Udot):
        R = self.residual(U, Udot)
        err = np.abs(U - self.exact(t))
        return {"constraint": abs(R[1]), "noslip": abs(R[2]), "clock": err[3],
                "error_x": err[0], "error_z": err[1], "error_u": err[2]}

    def exact(self, t):
        return np.array([self.x(t), self.dx(t) + self.x(t), self.dx(t), t])


def test_index1_dae_second_order_and_constraints_hold_at_every_step():
    dae = Index1()
    errors = []
    for n in (40, 80, 160, 320):
        r = integrate(dae, dae.exact(0.0), 0.0, t_end=2.0, dt=2.0 / n, residual_tol=1e-11)
        errors.append([np.max(r.series["error_" + c]) for c in "xzu"])   # max over the run
        assert np.max(r.series["constraint"]) <= 1e-11
        assert np.max(r.series["noslip"][1:]) <= 1e-11        # [0]: observe at t0 has Udot = 0
        assert np.max(r.series["clock"]) < 1e-12
    for component, e in zip("xzu", np.array(errors).T):
        p = observed_orders(e)
        print(component, e, p)
        assert 1.8 <= p[-1] <= 2.2


class Stokes:
    """M u' + K u + G p = f(tau), G^T u = 0 (index 2), tau' = 1; manufactured u = N a(t) with
    G^T N = 0 and p(t) given."""

    def __init__(self, nu=8, npr=3, seed=3):
        rng = np.random.default_rng(seed)
        Q = np.linalg.qr(rng.standard_normal((nu, nu)))[0]
        self.M = np.diag(rng.uniform(1, 2, nu))
        self.K = Q @ np.diag(rng.uniform(1, 5, nu)) @ Q.T + 0.5 * (rng.standard_normal((nu, nu)))
        self.G = rng.standard_normal((nu, npr))
        self.N = np.linalg.svd(self.G.T)[2][npr:].T           # basis of ker G^T
        self.nu, self.np, self.k = nu, npr, np.arange(1, nu - npr + 1)
        n = nu + npr + 1
        self.B = np.zeros((n, n))
        self.B[:nu, :nu], self.B[-1, -1] = self.M, 1.0

    def u(self, t, d=0):                     # d-th derivative
        return self.N @ (self.k ** d * np.sin(self.k * t + np.pi * d / 2 + 0.3))

    def p(self, t, d=0):
        return np.cos(np.arange(1, self.np + 1) * t + np.pi * d / 2) * np.arange(1, self.np + 1) ** d

    def f(self, t, d=0):
        return self.M @ self.u(t, d + 1) + self.K @ self.u(t, d) + self.G @ self.p(t, d)

    def residual(self, U, Udot, p=None):
        u, p, tau = U[:self.nu], U[self.nu:-1], U[-1]
        return np.concatenate([self.M @ Udot[:self.nu] + self.K @ u + self.G @ p - self.f(tau),
                               self.G.T @ u, [Udot[-1] - 1]])

    def jacobian(self, U, Udot, p=None):
        n = len(U)
        J = np.zeros((n, n))
        J[:self.nu, :self.nu], J[:self.nu, self.nu:-1] = self.K, self.G
        J[self.nu:-1, :self.nu], J[:self.nu, -1] = self.G.T, -self.f(U[-1], 1)
        return sp.csr_matrix(J)

    def mass(self, U, p=None):
        return sp.csr_matrix(self.B)

    def observe(self, t, U, Udot):
        return {"divergence": np.max(np.abs(self.G.T @ U[:self.nu]))}

    def exact(self, t):
        return np.concatenate([self.u(t), self.p(t), [t]])


def test_stokes_like_index2_saddle_point_second_order_and_divergence_free():
    dae = Stokes()
    eu, ep = [], []
    for n in (40, 80, 160, 320):
        r = integrate(dae, dae.exact(0.0), 0.0, t_end=1.0, dt=1.0 / n, residual_tol=1e-11)
        err = np.abs(r.U - dae.exact(1.0))
        eu.append(np.max(err[:dae.nu]))
        ep.append(np.max(err[dae.nu:-1]))
        assert np.max(r.series["divergence"]) <= 1e-11
    pu, pp = observed_orders(eu), observed_orders(ep)
    print("velocity", eu, pu, "pressure", ep, pp)
    assert 1.8 <= pu[-1] <= 2.2 and 1.8 <= pp[-1] <= 2.2


class NonlinearMass:
    """B(U) = diag(1 + U^2) on three unknowns, F(U) = K U + U^3/3 - f(tau), tau' = 1; exact
    U = (sin t, cos 2t, exp(-t)).  `drop_dB` leaves d(B(U) Udot)/dU out of the Jacobian."""

    K = np.array([[2.0, -1, 0], [-1, 2, -1], [0.5, -1, 2]])

    def __init__(self, drop_dB=False):
        self.drop_dB = drop_dB

    @staticmethod
    def y(t, d=0):
        if d == 0:
            return np.array([np.sin(t), np.cos(2 * t), np.exp(-t)])
        return np.array([np.cos(t), -2 * np.sin(2 * t), -np.exp(-t)]) if d == 1 else \
            np.array([-np.sin(t), -4 * np.cos(2 * t), np.exp(-t)])

    def f(self, t):
        y, dy = self.y(t), self.y(t, 1)
        return (1 + y ** 2) * dy + self.K @ y + y ** 3 / 3

    def df(self, t):
        y, dy, d2y = self.y(t), self.y(t, 1), self.y(t, 2)
        return 2 * y * dy * dy + (1 + y ** 2) * d2y + self.K @ dy + y ** 2 * dy

    def residual(self, U, Udot, p=None):
        y, tau = U[:3], U[3]
        return np.append((1 + y ** 2) * Udot[:3] + self.K @ y + y ** 3 / 3 - self.f(tau), Udot[3] - 1)

    def jacobian(self, U, Udot, p=None):
        y = U[:3]
        J = np.zeros((4, 4))
        J[:3, :3] = self.K + np.diag(y ** 2 + (0 if self.drop_dB else 2 * y * Udot[:3]))
        J[:3, 3] = -self.df(U[3])
        return sp.csr_matrix(J)

    def mass(self, U, p=None):
        return sp.diags(np.append(1 + U[:3] ** 2, 1.0)).tocsr()

    def exact(self, t):
        return np.append(self.y(t), t)


def test_iteration_matrix_taylor_test_includes_dB_term():
    """A dU = d/deps R(U + eps dU, Udot + c eps dU): the remainder falls as eps^2 with the
    d(B(U) Udot)/dU term and only as eps without it (the test can fail)."""
    rng = np.random.default_rng(0)
    U, Udot, dU, c = rng.standard_normal(4), rng.standard_normal(4), rng.standard_normal(4), 37.0
    for drop, expected in ((False, 4.0), (True, 2.0)):
        dae = NonlinearMass(drop_dB=drop)
        A = iteration_matrix(dae, U, Udot, None, c)
        f = lambda x: dae.residual(x, Udot + c * (x - U))
        _, rem = taylor_remainders(f, U, dU, A @ dU, eps0=1e-2)
        print("drop_dB", drop, "remainder ratios", ratios(rem))
        assert abs(ratios(rem)[-1] - expected) < 0.3


def test_state_dependent_mass_second_order():
    dae = NonlinearMass()
    errors = []
    for n in (40, 80, 160, 320):
        r = integrate(dae, dae.exact(0.0), 0.0, t_end=1.5, dt=1.5 / n)
        errors.append(np.max(np.abs(r.U - dae.exact(1.5))))
    p = observed_orders(errors)
    print("errors", errors, "orders", p)
    assert 1.8 <= p[-1] <= 2.2


class SteadyDAE:
    """R = B(U) Udot + K (U - U0) + (U - U0)^3 with an algebraic row: R(U0, 0) = 0 exactly."""

    def __init__(self, n=6, seed=1):
        rng = np.random.default_rng(seed)
        self.U0 = rng.standard_normal(n)
        self.K = sp.csr_matrix(rng.standard_normal((n, n)) + 4 * np.eye(n))
        self.b = np.append(np.ones(n - 1), 0.0)                  # the last row is algebraic

    def residual(self, U, Udot, p=None):
        return self.b * (1 + U ** 2) * Udot + self.K @ (U - self.U0) + (U - self.U0) ** 3

    def jacobian(self, U, Udot, p=None):
        return (self.K + sp.diags(2 * self.b * U * Udot + 3 * (U - self.U0) ** 2)).tocsr()

    def mass(self, U, p=None):
        return sp.diags(self.b * (1 + U ** 2)).tocsr()


@pytest.mark.parametrize("adaptive", [False, True])
def test_steady_state_is_left_unchanged(adaptive):
    dae = SteadyDAE()
    r = integrate(dae, dae.U0, 0.0, t_end=2.0, dt=0.1, adaptive=adaptive)
    assert np.max(np.abs(r.U - dae.U0)) <= 1e-14 * np.max(np.abs(dae.U0))
    assert np.max(np.abs(r.Udot)) <= 1e-13
    assert r.stats.newton_iterations == r.stats.steps        # one (zero) update per step


@pytest.mark.parametrize("scheme, p", [("bdf2", 3), ("bdf1", 2)])
def test_local_error_estimate_is_exact_for_polynomials_of_degree_p(scheme, p):
    """y' = p t^(p-1), y = t^p on uneven times: the corrector of one step from exact history,
    minus the exact value, equals error_factor * (corrector - predictor) exactly."""
    ts = np.array([0.3, 0.55, 0.7, 0.95])[-(p + 1):]               # ... t_{n-1}, t_n, t_{n+1}
    y = lambda t: np.array([t ** p])
    h = ts[-1] - ts[-2]
    alpha, gamma = bdf_coefficients(h, None if scheme == "bdf1" else ts[-2] - ts[-3])
    hist = [y(t) for t in ts[:-1]]
    back = gamma * (hist[-1] - hist[-2]) if scheme == "bdf2" else 0.0
    # alpha (C - y_n) - back = h y'(t_{n+1})
    C = hist[-1] + (h * p * ts[-1] ** (p - 1) + back) / alpha
    P = extrapolate(list(ts[:-1]), hist, ts[-1])
    estimate = error_factor(alpha, h, ts[-1], ts[0]) * (C - P)
    assert np.allclose(estimate, C - y(ts[-1]), rtol=1e-10, atol=0)
    assert abs(estimate[0]) > 1e-4                                 # not a trivial zero
