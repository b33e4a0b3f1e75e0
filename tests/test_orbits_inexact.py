"""Inexact Newton in solve_orbit: GMRES stops at forcing_term(|F|, tol, gmres_rtol), so the
linear error adds at most 0.1 tol to the next residual.  The orbit must be the one that
GMRES to gmres_rtol gives (to far below tol), in the same number of Newton iterations, for
fewer GMRES iterations.  Model: the Brusselator cycle (a = 1, b = 3) driving 2m weakly
damped linear modes (rates -0.02 j, frequencies 0.7 j): their multipliers lie near the unit
circle all round it, as the channel's wall and fluid modes do, so GMRES on M - I needs many
iterations to reach 1e-10.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers import orbits
from solvers.orbits import FORCING_MAX, forcing_term, solve_orbit

A, B, M_MODES, COUPLING = 1.0, 3.0, 12, 0.3


class DrivenModes:
    def __init__(self):
        j = np.arange(1, M_MODES + 1)
        L = np.zeros((2 * M_MODES, 2 * M_MODES))
        for k, (d, w) in enumerate(zip(0.02 * j, 0.7 * j)):
            L[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[-d, -w], [w, -d]]
        self.L = L
        self.drive = np.tile([1.0, 0.0], M_MODES)

    def f(self, u, b):
        x, y, z = u[0], u[1], u[2:]
        return np.concatenate([[A - (b + 1) * x + x * x * y, b * x - x * x * y],
                               self.L @ z + COUPLING * (x - A) * self.drive])

    def df(self, u, b):
        x, y = u[0], u[1]
        D = np.zeros((u.size, u.size))
        D[:2, :2] = [[-(b + 1) + 2 * x * y, x * x], [b - 2 * x * y, -x * x]]
        D[2:, 0] = COUPLING * self.drive
        D[2:, 2:] = self.L
        return D

    def residual(self, u, udot, b):
        return udot - self.f(u, b)

    def jacobian(self, u, udot, b):
        return -self.df(u, b)

    def mass(self, u, b):
        return np.eye(u.size)


def test_forcing_term_bounds():
    tol, floor = 1e-8, 1e-10
    assert forcing_term(1.0, tol, floor) == pytest.approx(1e-9)       # 0.1 tol / |F|
    assert forcing_term(1e3, tol, floor) == floor                      # never tighter than the floor
    assert forcing_term(1e-7, tol, floor) == FORCING_MAX               # never looser than the cap
    assert forcing_term(1e-12, tol, floor) == FORCING_MAX              # below tol: the cap


def test_inexact_newton_gives_the_same_orbit_for_fewer_gmres_iterations(monkeypatch):
    model = DrivenModes()
    # a point near the cycle and its period from an integration onto it (a start, not the answer)
    def crossing(t, u):
        return u[0] - A
    crossing.direction = 1
    sol = solve_ivp(lambda t, u: model.f(u, B), (0, 200), np.concatenate([[1.0, 1.0], np.zeros(2 * M_MODES)]),
                    rtol=1e-8, atol=1e-8, events=crossing, dense_output=True)
    te = sol.t_events[0]
    u0, T0 = sol.sol(te[-1]) + 0.01, 1.01 * (te[-1] - te[-2])
    runs = {}
    for name in ("exact", "inexact"):
        with monkeypatch.context() as m:
            if name == "exact":
                m.setattr(orbits, "forcing_term", lambda norm_F, tol, gmres_rtol: gmres_rtol)
            runs[name] = solve_orbit(model, u0, T0, B, 200, tol=1e-9, multipliers=False)
    exact, inexact = runs["exact"], runs["inexact"]
    print({k: (o.iterations, o.stats.gmres_iterations, o.T, o.residual) for k, o in runs.items()})
    assert exact.converged and inexact.converged
    assert inexact.iterations == exact.iterations
    assert inexact.stats.gmres_iterations < exact.stats.gmres_iterations
    assert abs(inexact.T - exact.T) < 1e-9 and abs(exact.T - T0 / 1.01) < 1e-2   # the cycle, not a multiple
    assert np.max(np.abs(inexact.U0 - exact.U0)) < 1e-8
