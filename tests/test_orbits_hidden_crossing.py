"""A Neimark-Sacker crossing hidden behind unstable multipliers (issue 11: the coarse channel
family missed one in Re 446-450 because only 6 multipliers were computed).

Model: the Stuart-Landau cycle x' = (1 - r^2) x - y, y' = x + (1 - r^2) y (r = 1, T = 2 pi) times
decoupled linear modes at zero: six unstable real ones z' = a_j z (multipliers 1.5 ... 2.0 per
period, independent of p), the complex pair w' = (p + i b) w and three stable ones.  The
flow's multipliers are exp(a T); the pair's modulus exp(2 pi p) crosses 1 at p = 0 and stays
below the masks' on the family's range p in [-0.1, 0.05] (steps of 0.05 to p_end = 0.03).  For the
BDF2 period map the multiplier of a linear mode lambda is the product of the step recursion
[(alpha + gamma) z_i - gamma z_{i-1}] / (alpha - h_i lambda) over the schedule (step_schedule):
the exact discrete answer, p*(N) = O(h^3), found here by brentq on that scalar recursion.
With 6 multipliers ARPACK returns the six unstable ones only (the trivial one is not among
them, as in the channel at Re 450): no event.  With multiplier_radius = 0.5 the count grows
until the smallest computed |mu| < 0.5, and the crossing is found at p*(N).
"""
import numpy as np
from scipy.optimize import brentq

from solvers.orbit_events import crossing_value
from solvers.orbit_family import continue_orbits
from solvers.orbits import solve_orbit, step_schedule
import pytest

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)

B_PAIR = 2.3
UNSTABLE = np.log([2.0, 1.9, 1.8, 1.7, 1.6, 1.5]) / (2 * np.pi)     # rates a_j of the masks
STABLE = np.log([0.3, 0.2, 0.1]) / (2 * np.pi)


class MaskedPair:
    n = 2 + UNSTABLE.size + 2 + STABLE.size

    def _linear(self, p):
        A = np.zeros((self.n - 2, self.n - 2))
        k = UNSTABLE.size
        A[:k, :k] = np.diag(UNSTABLE)
        A[k:k + 2, k:k + 2] = [[p, -B_PAIR], [B_PAIR, p]]
        A[k + 2:, k + 2:] = np.diag(STABLE)
        return A

    def f(self, u, p):
        x, y = u[:2]
        s = 1 - x * x - y * y
        return np.concatenate([[s * x - y, x + s * y], self._linear(p) @ u[2:]])

    def residual(self, u, udot, p):
        return udot - self.f(u, p)

    def jacobian(self, u, udot, p):
        x, y = u[:2]
        s = 1 - x * x - y * y
        J = np.zeros((self.n, self.n))
        J[:2, :2] = [[s - 2 * x * x, -1 - 2 * x * y], [1 - 2 * x * y, s - 2 * y * y]]
        J[2:, 2:] = self._linear(p)
        return -J

    def mass(self, u, p):
        return np.eye(self.n)

    def parameter_derivative(self, u, udot, p):
        d = np.zeros(self.n)
        k = 2 + UNSTABLE.size
        d[k:k + 2] = u[k:k + 2]
        return -d


def discrete_multiplier(lam, T, N):
    """The BDF2 period map's multiplier of z' = lam z (the schedule of solvers.orbits)."""
    s, orders, alpha, gamma = step_schedule(N)
    prev, cur = None, 1.0 + 0j
    for si, o, a, g in zip(s, orders, alpha, gamma):
        nxt = ((a + g) * cur - g * prev if o == 2 else a * cur) / (a - si * T * lam)
        prev, cur = cur, nxt
    return cur


def run_family(model, N, **multiplier_options):
    u0 = np.zeros(model.n)
    u0[0] = 1.02
    orbit = solve_orbit(model, u0, 6.2, -0.1, N, multiplier_dense_limit=0, **multiplier_options)
    family = continue_orbits(model, orbit, p_end=0.03, ds=0.05, ds_max=0.05, multiplier_dense_limit=0,
                             **multiplier_options)
    return orbit, family


def test_too_few_multipliers_hide_the_crossing_and_the_radius_finds_it():
    model = MaskedPair()
    N = 40
    orbit, family = run_family(model, N, n_multipliers=6)          # the old default
    print("6 multipliers at p = -0.1:", np.round(orbit.multipliers, 5), "events", family.special)
    assert np.min(np.abs(orbit.multipliers)) > 1.45                # only the six masks
    assert not orbit.multipliers_complete() and not any(q.complete for q in family.points)
    assert family.special == []                                    # the crossing is missed
    errors = []
    for N in (40, 80):
        orbit, family = run_family(model, N, n_multipliers=6, multiplier_radius=0.5)
        T = orbit.T
        p_exact = brentq(lambda p: abs(discrete_multiplier(p + 1j * B_PAIR, T, N)) - 1, -0.1, 0.1, xtol=1e-15)
        ns = [q for q in family.special if q["kind"] == "neimark_sacker"]
        print(f"N={N}: radius 0.5 -> {orbit.multipliers.size} multipliers, smallest "
              f"{np.min(np.abs(orbit.multipliers)):.3f}; events {[(q['kind'], q['p']) for q in family.special]}; "
              f"exact discrete crossing {p_exact:.10f}")
        assert orbit.multipliers_complete() and all(q.complete for q in family.points)
        assert [q["kind"] for q in family.special] == ["neimark_sacker"] and ns[0]["orbit"] is not None
        assert abs(ns[0]["p"] - p_exact) < 1e-8
        mu = ns[0]["multipliers"]
        assert abs(crossing_value(mu, "neimark_sacker")) < 1e-9
        # the computed multipliers are the discrete map's exact ones (masks, pair, trivial)
        exact = [discrete_multiplier(a, T, N) for a in UNSTABLE]
        assert np.allclose(np.sort(mu.real[:6])[::-1], np.real(exact), rtol=1e-9)
        pair = mu[np.abs(mu.imag) > 1e-6]
        assert np.allclose(np.sort(np.abs(pair.imag)), abs(discrete_multiplier(ns[0]["p"] + 1j * B_PAIR, T, N).imag),
                           rtol=1e-8)
        errors.append(abs(ns[0]["p"]))
    print("p*(N) - 0 (the flow's crossing):", errors, "ratio", errors[0] / errors[1])
    # -> 0 at order 3: BDF2's modulus defect at z = i b h is O((b h)^4) per step (its error
    # constant is real, so at O(z^3) only the phase is wrong), N steps: O(h^3) per period
    assert 6.0 < errors[0] / errors[1] < 8.5 and errors[1] < (2 * np.pi / 80) ** 2
