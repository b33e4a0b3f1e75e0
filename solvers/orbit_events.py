"""Events and records of a cycle family (generic; solvers/orbit_family.py continues the family).

Between two accepted orbits of a family the multiplier counts (multiplier_counts: real ones
below -1, complex ones outside the unit circle) tell a period doubling or a Neimark-Sacker
crossing; crossing_value is the test function |mu| - 1 of the multiplier that crosses, and
locate_crossing refines it by regula falsi on fixed-p orbits.  fit_log_period fits the
period law of a family approaching a homoclinic orbit.  SavedOrbit is what the events need of
a converged orbit without its period map (U0, T, p, N, multipliers, the BDF2 Udot at T): the
last orbit of a checkpointed family, restored from its file, brackets a crossing as well as a
live Orbit does.

Records: FamilyPoint and OrbitFamily (the family so far), FamilyState (where the
continuation stands after an accepted point: everything its next step needs), and their file:
save_family / load_family, one npz of plain arrays and JSON text (no pickles, no
factorisations; floats in JSON round-trip exactly), written atomically (a reader, or a run
killed while writing, sees the previous file or the new one, never half of one).
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so

from .newton_picard import DominantSubspace
from .orbits import OrbitError, solve_orbit

__all__ = ["SavedOrbit", "saved_orbit", "FamilyPoint", "OrbitFamily", "FamilyState", "save_family",
           "load_family", "multiplier_counts", "crossing_value", "locate_crossing", "fit_log_period"]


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


def saved_orbit(orbit):
    """SavedOrbit of an Orbit (or the SavedOrbit itself)."""
    if isinstance(orbit, SavedOrbit):
        return orbit
    return SavedOrbit(orbit.U0, orbit.T, orbit.p, orbit.N, orbit.multipliers, orbit.trajectory.udot_end,
                      getattr(orbit, "subspace", None))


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


@dataclass
class FamilyState:
    """Where continue_orbits stands after an accepted point: its next step from here is the
    uninterrupted run's (continue_orbits(..., resume=(state, family)))."""
    x: np.ndarray                  # (U0, T, p) of the last accepted orbit
    t: np.ndarray                  # its tangent (unit in the weighted norm, along the family)
    v: np.ndarray                  # the next corrector's phase vector (unit Udot at T)
    tangent_p: float               # t's p component at the last point (the fold test)
    counts: tuple                  # multiplier_counts there (the PD and NS tests)
    ds: float                      # the next step's arclength
    s: float                       # arclength of the last point
    n_multipliers: int             # the next orbit's starting multiplier count
    orbit: SavedOrbit              # the last orbit (a bracket for locate_crossing)
    udot_max: float                # max |Udot| over its period (the collapse test)
    stats: dict                    # OrbitStats counts so far
    settings: dict                 # the options that shape the family; a resume must repeat them


def _ragged(arrays):
    """Arrays of different lengths (or None) as one flat complex array, their sizes (-1: None)
    and which were complex."""
    sizes = [-1 if a is None else np.size(a) for a in arrays]
    flat = [np.asarray(a, dtype=complex).ravel() for a in arrays if a is not None]
    return (np.concatenate(flat) if flat else np.zeros(0, complex), np.array(sizes, dtype=int),
            np.array([a is not None and np.iscomplexobj(a) for a in arrays], dtype=bool))


def _unragged(flat, sizes, is_complex):
    out, start = [], 0
    for size, cplx in zip(sizes, is_complex):
        if size < 0:
            out.append(None)
            continue
        a = flat[start:start + size]
        out.append(a.copy() if cplx else a.real.copy())
        start += size
    return out


def save_family(path, state, family, extra=None):
    """Write `state` and `family` (and `extra`: {name: array or str}) to the npz `path`, atomically.
    Orbit objects of the family (keep_orbits) and of its special points are saved as SavedOrbit."""
    pts, special = family.points, family.special
    orbits = [saved_orbit(d["orbit"]) if d.get("orbit") is not None else None for d in special]
    n = state.x.size - 2
    mu = _ragged([q.multipliers for q in pts] + [d.get("multipliers") for d in special]
                 + [o.multipliers if o else None for o in orbits] + [state.orbit.multipliers])
    meta = {"state": {k: getattr(state, k) for k in ("tangent_p", "counts", "ds", "s", "n_multipliers",
                                                     "udot_max", "stats", "settings")},
            "last_orbit": {"T": state.orbit.T, "p": state.orbit.p, "N": state.orbit.N},
            "points": [{k: getattr(q, k) for k in ("p", "T", "amplitude", "stable", "s", "complete")} for q in pts],
            "special": [{**{k: v for k, v in d.items() if k not in ("orbit", "multipliers")}, "has_orbit": "orbit" in d,
                         "orbit_T": o and o.T, "orbit_p": o and o.p, "orbit_N": o and o.N}
                        for d, o in zip(special, orbits)],
            "stop_reason": family.stop_reason, "family_stats": family.stats}
    arrays = dict(kind="orbit_family", meta=json.dumps(meta, default=_plain), x=state.x, t=state.t, v=state.v,
                  last_U0=state.orbit.U0, last_udot_end=state.orbit.udot_end,
                  **({"last_subspace": state.orbit.subspace.V} if getattr(state.orbit, "subspace", None) else {}),
                  U0=np.array([q.U0 for q in pts]).reshape(len(pts), n),
                  special_U0=np.array([o.U0 if o else np.full(n, np.nan) for o in orbits]).reshape(len(orbits), n),
                  special_udot_end=np.array([o.udot_end if o else np.full(n, np.nan) for o in orbits]).reshape(-1, n),
                  mu=mu[0], mu_sizes=mu[1], mu_complex=mu[2],
                  **{f"extra_{k}": v for k, v in (extra or {}).items()})
    write_npz_atomic(path, **arrays)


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


def _plain(value):
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not saved in a family checkpoint")


def load_family(path):
    """(FamilyState, OrbitFamily, extra) from a save_family file (ValueError if it is not one).
    Saved orbits come back as SavedOrbit; family.orbits is all None (no factorisations kept)."""
    with np.load(path, allow_pickle=False) as f:
        if "kind" not in f or str(f["kind"]) != "orbit_family":
            raise ValueError(f"{path} is not a family checkpoint (solvers.orbit_events.save_family)")
        z = {k: f[k] for k in f.files}
    meta = json.loads(str(z["meta"]))
    st, pts, special = meta["state"], meta["points"], meta["special"]
    mu = _unragged(z["mu"], z["mu_sizes"], z["mu_complex"])
    k, m = len(pts), len(special)
    points = [FamilyPoint(U0=z["U0"][i], multipliers=mu[i], **q) for i, q in enumerate(pts)]
    family = OrbitFamily(points, [], [None] * k, meta["stop_reason"], meta["family_stats"])
    for j, d in enumerate(special):
        d = dict(d)
        has_orbit, T, p, N = d.pop("has_orbit"), d.pop("orbit_T"), d.pop("orbit_p"), d.pop("orbit_N")
        d["between"] = tuple(d["between"])
        if has_orbit:
            d["orbit"] = None if N is None else SavedOrbit(z["special_U0"][j], T, p, N, mu[k + m + j],
                                                           z["special_udot_end"][j])
        if mu[k + j] is not None:
            d["multipliers"] = mu[k + j]
        family.special.append(d)
    last = SavedOrbit(z["last_U0"], meta["last_orbit"]["T"], meta["last_orbit"]["p"], meta["last_orbit"]["N"],
                      mu[-1], z["last_udot_end"],
                      DominantSubspace(z["last_subspace"], orthonormal=True) if "last_subspace" in z else None)
    state = FamilyState(z["x"], z["t"], z["v"], st["tangent_p"], tuple(st["counts"]), st["ds"], st["s"],
                        st["n_multipliers"], last, st["udot_max"], st["stats"], st["settings"])
    extra = {name[6:]: (str(a) if a.dtype.kind == "U" else a) for name, a in z.items() if name.startswith("extra_")}
    return state, family, extra


def _udot_end(orbit):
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
        o = solve_orbit(problem, U0, T, p, a.N, phase=(ref.U0, _udot_end(ref)), **options)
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
