"""A cycle family as a problem of the continuation engine (continuation.continuation), and its events.

The engine's state is u = (U0, T), its parameter p; a point is a converged periodic orbit of the
BDF2 period map (solvers/orbits.py).  OrbitFamilyProblem brings its own corrector and tangent
(continuation.problem): the corrector is a free-p solve_orbit (GMRES or Newton-Picard) whose
extra row is the engine's arclength condition and whose phase condition is taken at the step's
start orbit, the tangent one GMRES on the bordered Jacobian of the period map at the new orbit.

Arclength: the family's norm is ||(dU, dT, dp)||^2 = w_U |dU|^2 + dT^2 + dp^2.  The engine's is
theta <du, du>_W + (1 - theta) dp^2; with theta = 1/2 and weights W = (w_U, ..., w_U, 1) it is
the family's over sqrt 2, so family arclength = ARCLENGTH_SCALE x engine arclength, and the
engine's constraint row and value times ARCLENGTH_SCALE are the family's W t and sigma (what
solve_orbit's convergence test compares with tol, in the family's units).

Events (continuation.events.Event, each with its location strategy): OrbitFoldEvent (the
tangent's p component changes sign: secant on it in arclength from the step's start, to
|t_p| <= fold_tol), MultiplierEvent (period doubling: the count of real multipliers below -1
changes; Neimark-Sacker: the count of complex ones outside the unit circle; located by
orbit_events.locate_crossing on fixed-p orbits) and PeriodGrowthEvent (T above T_max: ends the
run).  A failed location is interpolated between the step's ends and says so.

A point's observables: T, amplitude, stable, complete, n_multipliers and the multipliers
(multiplier_K_real, multiplier_K_imag); its Branch state is (U0, T); a located special point
keeps (U0, T) as its state and its multipliers and udot_end as data.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse.linalg as spla

from continuation.corrector import Correction
from continuation.events import Event, Location
from continuation.problem import SolverFailure, Tangent
from continuation.steps import LocationFailed, Point

from .newton_picard import DominantSubspace
from .orbit_events import SavedOrbit, crossing_value, locate_crossing, multiplier_counts, udot_end
from .orbits import OrbitError, Trajectory, solve_orbit

__all__ = ["ARCLENGTH_SCALE", "THETA", "OrbitFamilyProblem", "OrbitFoldEvent", "MultiplierEvent",
           "PeriodGrowthEvent", "family_tangent", "orbit_observables", "point_multipliers", "udot_scale"]

THETA = 0.5
ARCLENGTH_SCALE = math.sqrt(2.0)     # family arclength / engine arclength (module notes)
TRAJECTORY_OPTIONS = ("start_levels", "step_tol", "dense_limit", "factorize", "repeats")


def udot_scale(orbit):
    """max |Udot| over the orbit's period (the collapse test's scale)."""
    if isinstance(orbit, SavedOrbit):
        return orbit.udot_max
    return float(np.max(np.abs(orbit.trajectory.udots)))


def family_tangent(traj: Trajectory, v, row, wU, gmres_rtol):
    """t with J t = 0 (J the (n+1) x (n+2) Jacobian of map and phase rows), <row, t> = 1, unit
    in the family's norm (w_U |t_U|^2 + t_T^2 + t_p^2 = 1)."""
    n = traj.states.shape[1]
    m = n + 2

    def matvec(x):
        dU, dT, dp = x[:n], x[n], x[n + 1]
        return np.concatenate([traj.tangent(dU, dT, dp) - dU, [v @ dU], [row @ x]])
    rhs = np.zeros(m)
    rhs[-1] = 1.0
    op = spla.LinearOperator((m, m), matvec=matvec, dtype=float)
    t, info = spla.gmres(op, rhs, rtol=gmres_rtol, atol=0.0, restart=min(m, 200), maxiter=20)
    residual = np.linalg.norm(op.matvec(t) - rhs)
    if info != 0 and residual > 1e-6:        # the tangent only predicts: 1e-6 is plenty
        raise OrbitError(f"tangent GMRES did not converge (info {info}, residual {residual:.1e})")
    return t / np.sqrt(wU * t[:n] @ t[:n] + t[n] ** 2 + t[n + 1] ** 2)


def orbit_observables(orbit):
    """The observables of a family point (module notes); stable and complete as 1, 0 or NaN."""
    mu = np.asarray(orbit.multipliers)
    flag = lambda b: math.nan if b is None else float(b)
    out = {"T": float(orbit.T), "amplitude": float(np.max(np.ptp(orbit.states, axis=0))),
           "stable": flag(orbit.stable()), "complete": flag(orbit.multipliers_complete()),
           "n_multipliers": float(mu.size)}
    for k, z in enumerate(mu):
        out[f"multiplier_{k}_real"], out[f"multiplier_{k}_imag"] = float(z.real), float(z.imag)
    return out


def point_multipliers(observables):
    """The multipliers of a point from its observables (a dict of floats)."""
    k = int(observables["n_multipliers"])
    return np.array([complex(observables[f"multiplier_{j}_real"], observables[f"multiplier_{j}_imag"])
                     for j in range(k)])


class OrbitFamilyProblem:
    """The engine's view of the family of `problem`'s cycles through `start` (continuation.problem:
    correct, tangent, solution_record, restore_solution, accepted).

    options: solve_orbit's (tol, gmres_rtol, method, multiplier options, ..., stats: the OrbitStats
    every solve counts in); n_multipliers: the count a solve starts from (with a
    multiplier_radius, one more than the step's start orbit needed, up to max_multipliers).
    keep_orbits: keep the accepted orbits with their factorisations (kept); otherwise every
    orbit's are released once its tangent is known.  extra(): the caller's data saved with
    every checkpoint (in the solution record, keys extra_NAME)."""

    def __init__(self, problem, start, N, n, weight_U, gmres_rtol, n_multipliers, options,
                 keep_orbits=False, extra=None):
        self.problem, self.start, self.N, self.n = problem, start, N, n
        self.weight_U, self.gmres_rtol, self.n_multipliers = weight_U, gmres_rtol, n_multipliers
        self.options, self.keep_orbits, self.extra = options, keep_orbits, extra
        self.stats = options["stats"]
        self.kept = []

    def inner_weights(self):
        return np.concatenate([np.full(self.n, self.weight_U), [1.0]])

    def solve_options(self, origin):
        """solve_orbit's options for an orbit next to `origin` (an Orbit or SavedOrbit; None:
        the start)."""
        opts = dict(self.options, n_multipliers=self.n_multipliers)
        if origin is not None and opts.get("multiplier_radius"):   # ARPACK restarts cost
            opts["n_multipliers"] = max(self.n_multipliers, min(origin.multipliers.size + 1,
                                                                opts.get("max_multipliers", 48)))
        return opts

    def _correction(self, orbit):
        return Correction(np.concatenate([orbit.U0, [orbit.T]]), float(orbit.p), True, orbit.iterations,
                          orbit.residual, solution=orbit, observables=orbit_observables(orbit))

    def correct(self, u, p, constraint, origin):
        if origin is None:     # the run's start: the given orbit, solved (at fixed p) only without multipliers
            s = self.start
            return self._correction(s if s.multipliers is not None else
                                    solve_orbit(self.problem, s.U0, s.T, s.p, self.N, **self.solve_options(None)))
        n, start = self.n, origin.solution
        row = ARCLENGTH_SCALE * np.append(constraint.row_u, constraint.row_p)
        value = float(row @ np.append(constraint.base_u, constraint.base_p)) + ARCLENGTH_SCALE * constraint.value
        v = udot_end(start)
        try:
            o = solve_orbit(self.problem, u[:n], u[n], p, self.N, phase=(origin.u[:n], v / np.linalg.norm(v)),
                            constraint=(row[:n], row[n], row[n + 1], value),
                            subspace=getattr(start, "subspace", None), **self.solve_options(start))
            if np.max(np.abs(o.trajectory.udots)) < 1e-6 * udot_scale(start):
                raise OrbitError("collapsed onto an equilibrium (any T is a period there)")
        except (OrbitError, np.linalg.LinAlgError) as exc:
            raise SolverFailure(f"{type(exc).__name__}: {exc}") from None
        return self._correction(o)

    def tangent(self, correction, orientation):
        o, n = correction.solution, self.n
        if o.trajectory.dRdp:
            traj = o.trajectory
        else:      # the start solved at fixed p: its map again, with dR/dp (its factors released first)
            if not self.keep_orbits:
                o.trajectory.release()
            traj = Trajectory(self.problem, o.U0, o.T, o.p, self.N, with_parameter=True, stats=self.stats,
                              **{k: v for k, v in self.options.items() if k in TRAJECTORY_OPTIONS})
        row = ARCLENGTH_SCALE * np.append(orientation.row_u, orientation.row_p)
        try:
            t = family_tangent(traj, traj.udot_end / np.linalg.norm(traj.udot_end), row, self.weight_U,
                               self.gmres_rtol)
        except OrbitError as exc:
            raise SolverFailure(f"OrbitError: {exc}") from None
        finally:
            if not self.keep_orbits:     # nothing later needs the factorisations: ~1 GB each on the channel
                traj.release()
        t = ARCLENGTH_SCALE * t          # unit in the family's norm -> unit in the engine's
        return Tangent(t[:n + 1], float(t[n + 1]))

    def solution_record(self, orbit):
        record = dict(N=int(self.N), multipliers=np.asarray(orbit.multipliers), udot_end=udot_end(orbit),
                      udot_max=udot_scale(orbit), stats=vars(self.stats).copy())
        if getattr(orbit, "subspace", None) is not None:
            record["subspace"] = orbit.subspace.V
        for k, v in (self.extra() if self.extra else {}).items():
            record[f"extra_{k}"] = v
        return record

    def restore_solution(self, record, u, p):
        subspace = record.get("subspace")
        return SavedOrbit(u[:self.n].copy(), float(u[self.n]), float(p), int(record["N"]), record["multipliers"],
                          record["udot_end"], None if subspace is None else DominantSubspace(subspace, orthonormal=True),
                          float(record["udot_max"]))

    def accepted(self, orbit):
        if self.keep_orbits:
            self.kept.append(orbit)


def _orbit_point(orbit):
    return Point(np.concatenate([orbit.U0, [orbit.T]]), float(orbit.p), None, orbit_observables(orbit),
                 orbit.iterations, solution=orbit)


def _orbit_data(orbit):
    return dict(multipliers=np.asarray(orbit.multipliers), udot_end=udot_end(orbit))


class OrbitFoldEvent(Event):
    """Fold of cycles: the tangent's p component (in the family's norm) changes sign.  Located
    by a secant on it over the arclength from the step's start, each trial an orbit predicted
    along the step's direction and corrected (12 trials at most; the last is taken), until
    |t_p| <= fold_tol; if a trial fails, interpolated linearly in t_p."""

    kind = "fold"

    def __init__(self, fold_tol):
        super().__init__("fold", None, fold_tol)

    def value(self, point):
        return point.tangent.p / ARCLENGTH_SCALE

    def crossed(self, g_a, g_b, tolerance):
        return np.sign(g_a) != np.sign(g_b)

    def locate(self, step, point_at, g_a, g_b):
        sa, sb, ga, gb = 0.0, step.ds, g_a, g_b
        try:
            for evaluation in range(1, 13):
                sigma = sb - gb * (sb - sa) / (gb - ga)
                q = point_at(sigma)
                g = self.value(q)
                if abs(g) <= self.tolerance:
                    break
                sa, ga, sb, gb = sb, gb, sigma, g
        except LocationFailed as exc:
            f = g_a / (g_a - g_b)
            return Location(f * step.ds, None, False, evaluation,
                            f"interpolated linearly in t_p: the secant's orbit failed ({exc})")
        return Location(sigma, q, abs(g) <= self.tolerance, evaluation,
                        "secant on t_p over the arclength, trial orbits corrected", g, _orbit_data(q.solution))


class MultiplierEvent(Event):
    """Period doubling (kind "period_doubling": the number of real multipliers below -1) or
    Neimark-Sacker ("neimark_sacker": complex ones outside the unit circle), the trivial one
    left out: the count changes over the step.  Located by orbit_events.locate_crossing between
    the step's end orbits (regula falsi on fixed-p orbits, test function |mu| - 1); if that
    fails, interpolated linearly in |mu| - 1 of the ends (or halfway)."""

    COUNTS = {"period_doubling": 0, "neimark_sacker": 1}

    def __init__(self, kind, family: OrbitFamilyProblem):
        super().__init__(kind, None)
        self.kind, self.family = kind, family

    def value(self, point):
        mu = point.solution.multipliers
        return multiplier_counts(mu, int(np.argmin(np.abs(mu - 1))))[self.COUNTS[self.kind]]

    def crossed(self, g_a, g_b, tolerance):
        return g_a != g_b

    def locate(self, step, point_at, g_a, g_b):
        a, b = step.start.solution, step.end.solution
        try:
            p, o = locate_crossing(self.family.problem, a, b, self.kind, **self.family.solve_options(a))
        except (OrbitError, ValueError, np.linalg.LinAlgError) as exc:
            ga, gb = crossing_value(a.multipliers, self.kind), crossing_value(b.multipliers, self.kind)
            f = ga / (ga - gb) if ga is not None and gb is not None and ga != gb else 0.5
            return Location(f * step.ds, None, False, 0, f"interpolated linearly in |mu| - 1: "
                            f"locate_crossing failed ({type(exc).__name__}: {exc})")
        q = _orbit_point(o)
        q.p = float(p)
        s = step.constraint.at(0.0).residual(q.u, q.p)      # its arclength coordinate on the step
        return Location(s, q, True, 0, "locate_crossing: regula falsi on fixed-p orbits",
                        crossing_value(o.multipliers, self.kind), _orbit_data(o))


class PeriodGrowthEvent(Event):
    """The period exceeds T_max (e.g. the approach to a homoclinic orbit): the run ends at the
    first orbit past it, which is the special point."""

    kind = "period_growth"
    ends_run = True

    def __init__(self, T_max):
        super().__init__("T_max", lambda u, p, t: u[-1] - T_max)
        self.T_max = float(T_max)

    def crossed(self, g_a, g_b, tolerance):
        return g_b > 0

    def locate(self, step, point_at, g_a, g_b):
        return Location(step.ds, step.end, True, 0, f"the first orbit with T > T_max = {self.T_max}",
                        g_b)
