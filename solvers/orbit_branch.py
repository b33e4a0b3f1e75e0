"""A cycle family's continuation.Branch read as an OrbitFamily, and the family's checkpoint file.

continue_orbits (solvers/orbit_family.py) runs the family on continuation.continuation; its
Branch holds every orbit's (U0, T) as the state, p, the observables of
solvers.orbit_continuation (T, amplitude, stability, the multipliers) and the special points
(state (U0, T) of a located orbit, its multipliers and udot_end as data).  FamilyRecord turns
it into the OrbitFamily the callers know (points, special-point dicts, orbits), point by point
as the run goes.  The Branch file is the family's one checkpoint: load_family reads it back.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from continuation.branch import Branch, goes_on

from .orbit_continuation import ARCLENGTH_SCALE, point_multipliers
from .orbit_events import FamilyPoint, OrbitFamily, SavedOrbit

__all__ = ["FamilyRecord", "FamilyCheckpoint", "OldFamilyFormat", "load_family", "read_family_branch",
           "family_stop_reason", "SPECIAL_ORDER"]

# the order of the special points found on one step (that of the tests after each step)
SPECIAL_ORDER = ("fold", "period_doubling", "neimark_sacker", "period_growth")


def family_stop_reason(reason):
    """The family's stop reason ("p_end", "T_max", "max_steps", "ds_min"; "" while it runs) from
    the engine's."""
    if goes_on(reason):
        return ""
    for prefix, short in (("reached p_end", "p_end"), ("reached T_max", "T_max"), ("max_steps", "max_steps"),
                          ("step failed", "ds_min")):
        if reason.startswith(prefix):
            return short
    return reason


def _flag(x):
    return None if math.isnan(x) else bool(x)


class FamilyRecord:
    """The OrbitFamily of a family's Branch, grown by update(branch) as points are added.

    n: unknowns of U0; N: steps per period; kept: the accepted orbits with their trajectories
    (keep_orbits), from branch point `first_kept` on (the points before it come from a file)."""

    def __init__(self, n, N, kept=None, first_kept=0):
        self.n, self.N, self.kept, self.first_kept = n, N, kept, first_kept
        self.family = OrbitFamily()
        self.specials_read = 0

    def update(self, branch):
        """Append the points and special points added to `branch` since the last update; returns
        [(index, FamilyPoint, [special dicts of the step that reached it])] of the new points."""
        new = []
        while len(self.family.points) < len(branch):
            i = len(self.family.points)
            self.family.points.append(self._point(branch, i))
            kept = self.kept is not None and i >= self.first_kept
            self.family.orbits.append(self.kept[i - self.first_kept] if kept else None)
            step = [sp for sp in branch.special_points[self.specials_read:] if sp.index == i - 1]
            self.specials_read += len(step)
            dicts = [self._special(sp) for sp in sorted(step, key=lambda sp: SPECIAL_ORDER.index(sp.kind))]
            self.family.special.extend(dicts)
            new.append((i, self.family.points[-1], dicts))
        return new

    def _point(self, branch, i):
        u = branch.states[i]
        obs = {name: column[i] for name, column in branch.observables.items()}
        s = 0.0 if i == 0 else self.family.points[-1].s + ARCLENGTH_SCALE * branch.step_sizes[i]
        return FamilyPoint(branch.params[i], float(u[self.n]), u[:self.n].copy(), point_multipliers(obs),
                           obs["amplitude"], _flag(obs["stable"]), s, _flag(obs["complete"]))

    def _special(self, sp):
        """The special point as continue_orbits has always given it (keys and their order)."""
        i, n = sp.index, self.n
        a = self.family.points[i]
        refined = sp.state is not None
        T = float(sp.state[n]) if refined else sp.observables["T"]
        orbit = sp.solution if sp.solution is not None else (
            SavedOrbit(sp.state[:n], T, sp.param, self.N, sp.data["multipliers"], sp.data["udot_end"])
            if refined else None)
        if sp.kind == "period_growth":
            b = self.family.points[i + 1]
            return dict(kind=sp.kind, p=sp.param, T=T, s=b.s, between=(i + 1, i + 1))
        if sp.kind == "fold":
            d = dict(kind=sp.kind, p=sp.param, T=T, s=a.s + ARCLENGTH_SCALE * sp.s, between=(i, i + 1), orbit=orbit)
        else:
            d = dict(kind=sp.kind, between=(i, i + 1), orbit=orbit, p=sp.param, T=T)
        if refined:
            d["multipliers"] = sp.data["multipliers"]
        return d


class OldFamilyFormat(ValueError):
    """A family checkpoint of the format before the Branch file (orbit_events.save_family)."""


OLD_FORMAT = ("{path} is a family checkpoint of the old format (orbit_events.save_family, before the families "
              "ran on continuation.continuation), which this version cannot resume: continue the family "
              "again from its start orbit")


def read_family_branch(path):
    """The Branch of a family checkpoint (ValueError, one line, if `path` is not one)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            old = "kind" in f.files and str(f["kind"]) == "orbit_family"
    except (OSError, ValueError) as err:
        raise ValueError(f"{path} is not a family checkpoint ({type(err).__name__})") from None
    if old:
        raise OldFamilyFormat(OLD_FORMAT.format(path=path))
    try:
        branch = Branch.load(path)
    except (KeyError, ValueError) as err:
        raise ValueError(f"{path} is not a family checkpoint (the Branch file of "
                         f"solvers.orbit_family.continue_orbits; {type(err).__name__})") from None
    if "orbit_family" not in (branch.settings.get("metadata") or {}):
        raise ValueError(f"{path} is not a family checkpoint (a Branch file of another run)")
    return branch


@dataclass
class FamilyCheckpoint:
    family: OrbitFamily     # the family so far (located orbits as SavedOrbit, family.orbits all None)
    metadata: dict          # the caller's (continue_orbits metadata=)
    extra: dict             # the caller's data of the last save (continue_orbits checkpoint_extra=)
    stats: dict             # the solver's counts (OrbitStats) at the last save
    next_ds: float          # the next step's arclength (the family's norm)
    n: int                  # unknowns of U0
    settings: dict          # the family's settings (a resume must repeat them)


def load_family(path) -> FamilyCheckpoint:
    """The checkpoint `path` of a family (continue_orbits(..., checkpoint=path)) as its
    FamilyCheckpoint; resume it with continue_orbits(problem, None, resume=path, ...)."""
    branch = read_family_branch(path)
    r = branch.resume
    n = r["u"].size - 1
    record = FamilyRecord(n, int(r["solution_N"]))
    record.update(branch)
    family = record.family
    family.stop_reason = family_stop_reason(branch.stop_reason)
    stats = dict(r["solution_stats"])
    family.stats = {} if family.stop_reason == "" else dict(stats)
    meta = branch.settings["metadata"]
    extra = {k[len("solution_extra_"):]: v for k, v in r.items() if k.startswith("solution_extra_")}
    return FamilyCheckpoint(family, meta.get("caller") or {}, extra, stats,
                            ARCLENGTH_SCALE * float(r["next_ds"]), n, meta["orbit_family"])
