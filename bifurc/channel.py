"""The collapsible channel as users meet it: a mesh level, its model, steady states.

    >>> ch = Channel("coarse")
    >>> st = ch.steady(make_parameters(re=200, c_lambda=1600))
    >>> st.observables["y_min"], st.energy["P"]

All quantities are dimensionless (docs/MODEL.md): lengths on the channel width, pressures on
rho Q^2 / D^2, energy rates per unit depth.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from solvers import linear
from channel.mesh import LEVELS, channel_mesh, scaled_count
from channel.model import FluidBeamModel
from channel.parameters import ModelParameters
from channel.observables import Observer
from solvers.newton import NewtonError
from channel.steady import solve_steady

from .params import GEOMETRY, check_level
from .reach import steady_at


def channel_of(meta, par=None):
    """The Channel of a stored result's metadata: its "channel" spec (Channel.spec), or, in
    files from before the spec, its named level ("mesh") with the wall-velocity unknowns a
    wall mass needs."""
    spec = meta.get("channel")
    if spec is None and isinstance(meta.get("mesh"), dict):
        spec = meta["mesh"].get("channel")         # mesh_info() records it too
    if spec is not None:
        return Channel(**spec)
    level = meta["mesh"]["level"] if isinstance(meta["mesh"], dict) else meta["mesh"]
    return Channel(check_level(level), wall_inertia=par is not None and par.wall_mass > 0)


@dataclass
class SteadyState:
    """A converged steady state with what users ask of it."""
    U: np.ndarray
    par: ModelParameters
    observables: dict
    energy: dict
    newton: dict
    timing: dict = field(default_factory=dict)
    branch: str = "upper"      # upper, intermediate or lower (bifurc.reach)


class Channel:
    """The channel on one named mesh level (coarse, medium, fine)."""

    def __init__(self, level="coarse", scale=1.0, counts=None, wall_inertia=False, beam="elastic",
                 convection=True, Ld=None):
        """The effects of the model (channel/model.py): wall_inertia=True adds the wall-velocity
        unknowns for a wall mass > 0; beam="rigid" leaves out the beam, its spine map and every
        wall effect; convection=False gives Stokes flow.  counts = (columns in A, B, C, rows)
        builds a custom mesh instead of the level's.  Ld: length of the downstream section
        (default 30, docs/MODEL.md); another Ld scales the level's section-C columns with it, so
        the column density, and with it the resolution, stays the level's."""
        # what rebuilds this channel (Channel(**spec)), stored in every result file
        self.spec = {"level": level, "scale": float(scale),
                     "counts": None if counts is None else [int(k) for k in counts],
                     "Ld": None if Ld is None else float(Ld), "wall_inertia": bool(wall_inertia),
                     "beam": beam, "convection": bool(convection)}
        geometry = dict(GEOMETRY)
        if Ld is not None:
            if not 1.0 <= float(Ld) <= 200.0:
                raise ValueError(f"Ld must be in [1, 200] (got {Ld!r})")
            geometry["Ld"] = float(Ld)
        name = None
        if counts is None and geometry["Ld"] != GEOMETRY["Ld"]:
            a, b, c, rows = LEVELS[check_level(level)]
            counts = (a, b, scaled_count(c, geometry["Ld"] / GEOMETRY["Ld"]), rows)
            name = f"{level}(Ld={geometry['Ld']:g})"
        if counts is None:
            check_level(level)
        self.cmesh = channel_mesh(level, **geometry, scale=scale, counts=counts)
        if name is not None:
            self.cmesh.level = name + (f"*{scale:g}" if scale != 1.0 else "")
        self.level = self.cmesh.level
        self.geometry = geometry
        self.options = {"wall_inertia": wall_inertia, "beam": beam, "convection": convection}
        self.model = FluidBeamModel(self.cmesh, wall_inertia=wall_inertia, beam=beam, convection=convection)
        self.observer = Observer(self.model)

    def on_mesh(self, level="coarse", counts=None):
        """The same channel (geometry and effects) on another mesh level, or on the mesh of
        `counts` = (columns in A, B, C, rows)."""
        return Channel(level, counts=counts, Ld=self.cmesh.Ld, **self.options)

    def mesh_info(self):
        cm = self.cmesh
        return {"level": self.level, "channel": self.spec, "triangles": cm.n_triangles,
                "nodes": int(cm.mesh.p.shape[1]), "beam_elements": cm.n_beam_elements if self.model.elastic else 0,
                "effects": list(self.model.effects),
                "dofs": int(self.model.n), "velocity_nodes": int(self.model.nV),
                "pressure_nodes": int(self.model.nP),
                "smallest_element": cm.smallest_element_size()}

    def params_info(self, par: ModelParameters):
        d = par.as_dict()
        # c_kappa: the value in force; c_kappa_given: par.c_kappa (None: it follows c_lambda
        # as h^2/12 c_lambda, which a continuation in c_lambda must know)
        return {"re": d["re"], "c_lambda": d["c_lambda"], "c_kappa": d["c_kappa"],
                "c_kappa_given": par.c_kappa, "p_e": d["p_e"],
                "T": d["T"], "h": d["h"], **self.geometry, "law": d["law"], "outlet": d["outlet"],
                "wall_mass": d["wall_mass"], "wall_damping": d["wall_damping"]}

    def observables(self, U):
        return self.observer.observables(U)

    def energy(self, U, par, Udot=None):
        return self.observer.energy(U, par, Udot)

    def steady(self, par: ModelParameters, guess=None, log=None, tol=1e-9, branch=None) -> SteadyState:
        """Steady state at `par`: Newton from `guess` (its branch is then not known: labelled
        "given guess"), else the path from low Re through any limit points to `branch`
        (None: the first branch met, upper where it exists; see bifurc.reach)."""
        t0 = time.perf_counter()
        a0, f0 = self.model.stats["assembly_seconds"], linear.FACTOR_STATS["factor_seconds"]
        label, info = "given guess", {"path_steps": 0}
        if guess is not None:
            try:
                U = solve_steady(self.model, par, guess, tol=tol).x
            except NewtonError:
                if log:
                    log("Newton from the given guess failed; taking the path from low Re")
                guess = None
        if guess is None and not self.model.elastic:
            # a rigid channel has one steady state per Re, and Poiseuille flow is it (exactly so
            # with the parallel outlet): Newton from there, no path needed
            guess, label = self.model.poiseuille_state(par.re), "rigid"
            U = solve_steady(self.model, par, guess, tol=tol).x
        elif guess is None:
            U, label, info = steady_at(self, par, branch, log=log)
        # polish to 1e-3 tol (row-scaled, so reachable for stiff rows): the legs before stop
        # at tol with chord iterations, and users compare states to round-off
        try:
            final = solve_steady(self.model, par, U, tol=1e-3 * tol)
        except NewtonError:
            final = solve_steady(self.model, par, U, tol=tol)
        t1 = time.perf_counter()
        timing = {"assembly_s": self.model.stats["assembly_seconds"] - a0,
                  "factor_s": linear.FACTOR_STATS["factor_seconds"] - f0, "total_s": t1 - t0}
        return SteadyState(final.x, par, self.observables(final.x), self.energy(final.x, par),
                           {"iterations": final.iterations, "residual": final.residual,
                            "path_steps": info.get("path_steps", 0),
                            "trace_steps": info.get("trace_steps", 0),
                            "folds_passed": info.get("folds", []), "history": final.history,
                            "start_re": info.get("start_re")},
                           timing, label)


def steady_summary(ch, st):
    return {"params": ch.params_info(st.par), "mesh": ch.mesh_info(),
            "observables": st.observables,
            "energy": {"P": st.energy["P"], "F": st.energy["F"], "D": st.energy["D"],
                       "imbalance": st.energy["imbalance"],
                       "consistent": {"P": st.energy["P_reaction"], "F": st.energy["F_volume"],
                                      "D": st.energy["D"], "W_outlet": st.energy["W_outlet"],
                                      "imbalance": st.energy["imbalance_consistent"]}},
            "branch": st.branch,
            "newton": {k: st.newton[k] for k in ("iterations", "residual", "path_steps",
                                                  "trace_steps", "folds_passed")},
            "timing": st.timing}

