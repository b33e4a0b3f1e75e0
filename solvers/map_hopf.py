"""The Hopf point of the BDF2 period map (solvers/orbits.py) rather than of the equations.

The period map Phi (N + k steps of Trajectory's schedule) damps a mode e^{lam t} of the
linearisation: its multiplier m(lam, T, N) is exact for the equilibrium, and the map's Hopf
point -- where cycle_from_hopf's small cycles are born, and where its two-amplitude law puts
p_0 -- is where |m| = 1 at the period that turns the mode by one cycle.  BDF2 damps a mode of
frequency omega by about N (omega h)^4 / 4 a period, so that point lies O(h^2) past the
equations' Hopf point: 0.44 in Re on the coarse channel at N = 40, 2.9 at N = 20, 2.2 on the
medium one at N = 40.
"""
from __future__ import annotations

import numpy as np

from .orbits import OrbitError, step_schedule

__all__ = ["discrete_multiplier", "discrete_growth_rate", "map_hopf_parameter"]


def discrete_multiplier(lam, T, N, start_levels=2):
    """The period map's multiplier of a mode e^{lam t} of the linearisation: the N + k steps of
    Trajectory (step_schedule) on u' = lam u, from u_0 = 1 (complex lam).  Exact for the
    equilibrium of a linear(ised) system, so |m| = 1 is the discrete map's Hopf point: BDF2
    damps a mode of frequency omega by about N (omega h)^4 / 4 a period (h = T / N), and on
    the channel at N = 40 this moves the Hopf point of the map by about 2 in Re (medium) --
    a start on the wrong side of it asks Newton for a cycle the map does not have there."""
    s, orders, alpha, gamma = step_schedule(N, start_levels)
    u, prev = 1.0 + 0j, 1.0 + 0j
    for si, order, a, g in zip(s, orders, alpha, gamma):
        h = si * T
        back = g * (u - prev) if order == 2 else 0.0
        u, prev = (a * u + back) / (a - h * lam), u       # a (u' - u) - back = h lam u'
    return complex(u)


def discrete_growth_rate(lam, N, start_levels=2):
    """(sigma_h, T_h): the growth rate per unit time of the mode e^{lam t} under the N-step
    period map, ln|m| / T_h, at the period T_h where the map turns it by exactly one cycle (m
    real > 0: the small cycles' period at a Hopf point of the map).  sigma_h = 0 is the map's
    Hopf point (where cycle_from_hopf's cycles are born); sigma_h < Re lam is BDF2's damping."""
    lam = complex(lam)
    if not lam.imag > 0:
        raise ValueError(f"lam must have Im lam > 0, got {lam!r}")

    def turn(T):
        return np.angle(discrete_multiplier(lam, T, N, start_levels))
    T0 = 2 * np.pi / lam.imag
    T1 = T0 * (1 - turn(T0) / (2 * np.pi))               # the phase lag is small: one secant start
    for _ in range(30):
        f0, f1 = turn(T0), turn(T1)
        if f1 == 0 or abs(T1 - T0) <= 1e-15 * T1:
            break
        T0, T1 = T1, T1 - f1 * (T1 - T0) / (f1 - f0)
    return float(np.log(abs(discrete_multiplier(lam, T1, N, start_levels))) / T1), float(T1)


def map_hopf_parameter(eigenvalue_at, p, dp, N, tol, max_steps=6):
    """The parameter where the N-step map's growth rate of the critical mode vanishes (its Hopf
    point, where cycle_from_hopf's small cycles are born), by secant from p, p + dp on
    discrete_growth_rate(eigenvalue_at(q), N); eigenvalue_at(q): the critical eigenvalue at q
    (Im > 0).  Returns (p_h, [(q, eigenvalue, rate), ...] of every evaluation), p_h the last
    one evaluated, after a secant step <= tol (so it is off by about the next, superlinearly
    smaller step; tol must stay above the noise of the eigenvalues' real parts: on the coarse
    channel steps of 1e-5 in Re wandered).  Why: the map's Hopf point lies O(h^2) past the equations' one
    (2 in Re on the medium channel at N = 40); a start between the two asks Newton for a
    cycle the map does not have there, and it wandered in Re (coarse, N = 20: 6 iterations
    without converging from the equations' Hopf point, 4 from the map's)."""
    if not dp != 0:
        raise ValueError(f"dp must be nonzero, got {dp!r}")
    history = []

    def rate(q):
        lam = complex(eigenvalue_at(q))
        history.append((float(q), lam, discrete_growth_rate(lam, N)[0]))
        return history[-1][2]
    q0, q1 = float(p), float(p) + dp
    f0, f1 = rate(q0), rate(q1)
    for _ in range(max_steps):
        if f1 == f0:
            raise OrbitError(f"the map's growth rate does not change between {q0} and {q1}")
        step = -f1 * (q1 - q0) / (f1 - f0)
        q0, f0, q1 = q1, f1, q1 + step
        f1 = rate(q1)              # the returned point is always evaluated: its state is the start's
        if abs(step) <= tol:
            return q1, history
    raise OrbitError(f"the map's Hopf point not found in {max_steps} secant steps from {p} "
                     f"(last {q1}, rate {f1:+.3e})")
