"""Limit cycles of the channel as objects: the channel DAE in the periodic-orbit interface of
solvers/orbits.py (R(u, udot, p) = B(u) udot + F(u, p), p = Re or c_lambda), a Hopf start from
the steady state's leading complex eigenpair, and a summary (period, p_mid amplitude,
multipliers, cost in LU equivalents).  All quantities are dimensionless (MODEL.md).
"""
from __future__ import annotations

import time

import numpy as np

from solvers import linear
from solvers.orbit_family import HopfPoint, continue_orbits, cycle_from_hopf
from solvers.orbits import solve_orbit

from .problem import PARAMETERS

__all__ = ["ChannelOrbitProblem", "hopf_point_from_spectrum", "orbit_summary", "save_orbit",
           "channel_cycle_from_hopf"]


class ChannelOrbitProblem:
    """The channel model at `par` with `name` (re or c_lambda) = p, as a periodic-orbit problem.
    B(u) does not depend on Re or c_lambda (model.mass(U) takes no parameters), so dR/dp is
    the parameter derivative of the residual at the given udot."""

    def __init__(self, channel, par, name="re"):
        if name not in PARAMETERS:
            raise ValueError(f"orbit parameter must be one of {PARAMETERS}, got {name!r}")
        self.channel, self.model, self.base, self.name = channel, channel.model, par, name

    def par(self, p):
        return self.base.replace(**{self.name: float(p)})

    def residual(self, u, udot, p):
        return self.model.residual(u, self.par(p), udot)

    def jacobian(self, u, udot, p):
        return self.model.jacobian(u, self.par(p), udot)

    def mass(self, u, p):
        return self.model.mass(u)

    def parameter_derivative(self, u, udot, p):
        return self.model.dparam(u, self.par(p), self.name, udot)

    def factorize(self, A):
        # SuperLU: a period map keeps N + 2 factorisations alive at once; PARDISO holds at most
        # 4 per pattern handle, so ~N/4 handles with their own analyses were created (measured:
        # 9.9 GB resident on coarse, N = 80, against 23 MB per SuperLU factor, 0.38 s vs 0.29 s)
        return linear.factorize(A, backend="superlu")


def hopf_point_from_spectrum(U, p, sp):
    """HopfPoint from a steady state near a Hopf point and its Spectrum (bifurc.stability):
    the complex eigenvalue with the largest real part (Im > 0) and its eigenvector.  The
    state need not be exactly at the Hopf point: cycle_from_hopf solves for p."""
    pairs = np.where(sp.eigenvalues.imag > 1e-8 * (1 + np.abs(sp.eigenvalues)))[0]
    if pairs.size == 0:
        raise ValueError("the spectrum has no complex eigenvalue: no Hopf point near this state")
    k = pairs[np.argmax(sp.eigenvalues[pairs].real)]
    lam = sp.eigenvalues[k]
    return HopfPoint(u=np.asarray(U, dtype=float), p=float(p), omega=float(lam.imag),
                     phi=np.asarray(sp.eigenvectors[:, k])), lam


def _p_mid(channel, states):
    return np.array([channel.observables(U)["p_mid"] for U in states])


def orbit_summary(channel, orbit, seconds=None, n_multipliers=6):
    """Period, p_mid range, leading multipliers, trivial-multiplier error, cost counts."""
    p_mid = _p_mid(channel, orbit.states[:-1])
    mu = orbit.multipliers if orbit.multipliers is not None else np.array([])
    s = orbit.stats
    return {"p": float(orbit.p), "T": float(orbit.T), "N": int(orbit.N),
            "p_mid_mean": float(np.mean(p_mid)), "p_mid_amplitude": float((p_mid.max() - p_mid.min()) / 2),
            "multipliers": [{"real": float(z.real), "imag": float(z.imag), "abs": float(abs(z))}
                            for z in mu[:n_multipliers]],
            "trivial_error": None if orbit.trivial_error is None else float(orbit.trivial_error),
            "stable": orbit.stable(), "residual": float(orbit.residual), "newton_iterations": orbit.iterations,
            "newton_history": [float(r) for r in orbit.history],
            "lu_equivalents": int(s.factorizations), "solves": int(s.solves),
            "gmres_iterations": int(s.gmres_iterations), "period_maps": int(s.period_maps),
            "jacobian_products": int(s.jacobian_products), "seconds": seconds}


def save_orbit(path, channel, orbit, extra=None):
    """npz: U0, T, p, N, the states and times over one period, p_mid(t), multipliers."""
    np.savez(path, U0=orbit.U0, T=orbit.T, p=orbit.p, N=orbit.N, states=orbit.states,
             times=orbit.times, p_mid=_p_mid(channel, orbit.states),
             multipliers=np.asarray(orbit.multipliers if orbit.multipliers is not None else []),
             **(extra or {}))


def channel_cycle_from_hopf(problem, U, p, sp, N=100, amplitude=1e-2, tol=1e-8, **options):
    """The cycle of amplitude `amplitude` (in the eigenvector's 2-norm-1 scale) from the Hopf
    point near (U, p), with p free; returns (HopfStart, eigenvalue, seconds)."""
    hopf, lam = hopf_point_from_spectrum(U, p, sp)
    t0 = time.perf_counter()
    start = cycle_from_hopf(problem, hopf, N=N, amplitude=amplitude, tol=tol,
                            factorize=problem.factorize, dense_limit=0, **options)
    return start, lam, time.perf_counter() - t0


def channel_orbit(problem, U0, T, p, N=100, tol=1e-8, **options):
    """A cycle at fixed p from the guess (U0, T)."""
    return solve_orbit(problem, U0, T, p, N, tol=tol, factorize=problem.factorize, dense_limit=0, **options)


def channel_family(problem, orbit, p_end, ds=0.5, **options):
    """The cycle family from `orbit` to p = p_end (pseudo-arclength, solvers/orbit_family)."""
    return continue_orbits(problem, orbit, p_end=p_end, ds=ds, ds_min=1e-3, ds_max=4 * ds,
                           factorize=problem.factorize, dense_limit=0, **options)
