"""Events and records of a cycle family (generic; solvers/orbit_family.py continues the family).

Between two accepted orbits of a family the multiplier counts (multiplier_counts: real ones
below -1, complex ones outside the unit circle) tell a period doubling or a Neimark-Sacker
crossing; crossing_value is the test function |mu| - 1 of the multiplier that crosses, and
locate_crossing refines it by regula falsi on fixed-p orbits.  fit_log_period fits the
period law of a family approaching a homoclinic orbit.  SavedOrbit is what the events need of
a converged orbit without its period map (U0, T, p, N, multipliers, the BDF2 Udot at T): the
last orbit of a checkpointed family, restored from its file, brackets a crossing as well as a
live Orbit does.

Records: FamilyPoint and OrbitFamily (the family so far).  The family's checkpoint is its
continuation.Branch file (solvers.orbit_family.continue_orbits, checkpoint=PATH);
write_npz_atomic writes an npz atomically (a reader, or a run killed while writing, sees the
previous file or the new one, never half of one).
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so

from .orbits import OrbitError, solve_orbit

__all__ = ["SavedOrbit", "saved_orbit", "udot_end", "FamilyPoint", "OrbitFamily", "write_npz_atomic",
           "multiplier_counts", "crossing_value", "locate_crossing", "fit_log_period"]


@dataclass
class SavedOrbit:
    """A converged orbit without its trajectory: enough for locate_crossing (a bracket) and
    for cycle_from_period_doubling (which recomputes one period map)."""
    U0: np.ndarray
    T: float
    p: float
    N: int
    multipliers: np.ndarray
    udot_end: np.ndarray           # BDF2 Udot at t = T (the phase reference of a corrector)
    subspace: object = None        # Newton-Picard's DominantSubspace (the next orbit starts from it)
    udot_max: float = None         # max |Udot| over the period (a family's collapse test)


def saved_orbit(orbit):
    """SavedOrbit of an Orbit (or the SavedOrbit itself)."""
    if isinstance(orbit, SavedOrbit):
        return orbit
    return SavedOrbit(orbit.U0, orbit.T, orbit.p, orbit.N, orbit.multipliers, orbit.trajectory.udot_end,
                      getattr(orbit, "subspace", None), float(np.max(np.abs(orbit.trajectory.udots))))


@dataclass
class FamilyPoint:
    p: float
    T: float
    U0: np.ndarray
    multipliers: np.ndarray
    amplitude: float               # max over components of (max - min) over the orbit
    stable: bool
    s: float                       # arclength
    complete: bool = None          # all multipliers outside the asked radius known (Orbit.multipliers_complete)


@dataclass
class OrbitFamily:
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)    # dicts: kind, p, T, s, between (i, i+1)
    orbits: list = field(default_factory=list)     # the converged Orbit objects (keep_orbits)
    stop_reason: str = ""
    stats: dict = field(default_factory=dict)

    def array(self, name):
        return np.array([getattr(q, name) for q in self.points])


def write_npz_atomic(path, **arrays):
    """np.savez to a temporary file beside `path`, then os.replace: a reader (or a resume
    after a kill) never sees a half-written file.  The file gets the usual mode."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)      # mkstemp's is 0600
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def udot_end(orbit):
    """The BDF2 Udot at t = T of an Orbit or SavedOrbit (the phase reference of a corrector)."""
    return orbit.udot_end if isinstance(orbit, SavedOrbit) else orbit.trajectory.udot_end


def multiplier_counts(mu, trivial_index):
    """(real multipliers below -1, complex ones outside the unit circle), the trivial one left out."""
    mu = np.delete(mu, trivial_index)
    real = np.abs(mu.imag) <= 1e-7 * np.maximum(1, np.abs(mu))
    return int(np.sum(real & (mu.real < -1))), int(np.sum(~real & (np.abs(mu) > 1)))


def crossing_value(mu, kind):
    """|mu| - 1 of the multiplier that matters for `kind` ('period_doubling': the real negative
    one nearest -1; 'neimark_sacker': the complex one nearest the unit circle); None if absent."""
    real = np.abs(mu.imag) <= 1e-7 * np.maximum(1, np.abs(mu))
    pick = (real & (mu.real < 0)) if kind == "period_doubling" else (~real)
    if not np.any(pick):
        return None
    d = np.abs(mu[pick]) - 1
    return float(d[np.argmin(np.abs(d))])


def locate_crossing(problem, orbit_a, orbit_b, kind, crossing_tol=1e-10, max_iterations=30,
                    **options):
    """Parameter where `kind`'s multiplier crosses the unit circle (crossing_value = 0), by
    Illinois regula falsi between two fixed-p orbits (Orbit or SavedOrbit) that bracket it, to
    |crossing_value| <= crossing_tol; options go to solve_orbit (with a multiplier_radius, the
    count starts at the brackets').  Returns (p, orbit)."""
    if kind not in ("period_doubling", "neimark_sacker"):
        raise ValueError(f"kind must be 'period_doubling' or 'neimark_sacker', got {kind!r}")
    ga, gb = crossing_value(orbit_a.multipliers, kind), crossing_value(orbit_b.multipliers, kind)
    if ga is None or gb is None or ga * gb > 0:
        raise ValueError(f"the two orbits do not bracket a {kind} crossing ({ga}, {gb})")
    a, b, side = orbit_a, orbit_b, 0
    if options.get("multiplier_radius"):   # the brackets' count (+1: a dropped unpaired one) to start with
        k = max(orbit_a.multipliers.size, orbit_b.multipliers.size) + 1
        options = {**options, "n_multipliers": max(options.get("n_multipliers", 6), k)}
    for _ in range(max_iterations):
        f = ga / (ga - gb)
        p = a.p + f * (b.p - a.p)
        U0, T = a.U0 + f * (b.U0 - a.U0), a.T + f * (b.T - a.T)
        ref = a if f < 0.5 else b
        o = solve_orbit(problem, U0, T, p, a.N, phase=(ref.U0, udot_end(ref)), **options)
        o.trajectory.release()        # only U0, T, p, multipliers and udot_end are used (memory)
        g = crossing_value(o.multipliers, kind)
        if abs(g) <= crossing_tol or abs(b.p - a.p) <= 1e-14 * (1 + abs(p)):
            return p, o
        if g * ga > 0:
            a, ga = o, g
            gb, side = (gb / 2, 1) if side == 1 else (gb, 1)
        else:
            b, gb = o, g
            ga, side = (ga / 2, -1) if side == -1 else (ga, -1)
    raise OrbitError(f"{kind} crossing not located in {max_iterations} iterations")


def fit_log_period(p, T, side=None):
    """Fit T = -a log|p - p_c| + b to a family approaching a homoclinic orbit.
    side: +1 if p_c lies above the data (p increasing towards it), -1 below; default from the
    data (the end with the larger period).  Returns dict a, b, p_c, rms."""
    p, T = np.asarray(p, float), np.asarray(T, float)
    if p.size < 4:
        raise ValueError(f"need at least 4 points to fit, got {p.size}")
    side = side or (1 if p[np.argmax(T)] >= p[np.argmin(T)] else -1)
    edge, span = (p.max() if side > 0 else p.min()), np.ptp(p)

    def fit(pc):
        X = np.column_stack([-np.log(np.abs(p - pc)), np.ones_like(p)])
        coef, *_ = np.linalg.lstsq(X, T, rcond=None)
        return coef, float(np.sqrt(np.mean((X @ coef - T) ** 2)))
    lo, hi = sorted([edge + side * 1e-12 * max(span, 1), edge + side * span])
    best = so.minimize_scalar(lambda pc: fit(pc)[1], bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-14})
    (a, b), rms = fit(best.x)
    return {"a": float(a), "b": float(b), "p_c": float(best.x), "rms": rms}
