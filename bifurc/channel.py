"""The collapsible channel on one mesh: its model, observer and parameter record, and the
steady state at any parameters (bifurc.reach: through the limit points to a named branch).

    >>> ch = ChannelModel("coarse", c_lambda=1600)
    >>> st = steady_state(ch, ch.par.replace(re=200))
    >>> st.observables["y_min"], st.energy["P"]

The verbs users call (bifurc.Channel.steady, .branch, ...) are bifurc.api's; this is the
layer every analysis module shares.

All quantities are dimensionless (docs/MODEL.md): lengths on the channel width, pressures on
rho Q^2 / D^2, energy rates per unit depth.
"""
from __future__ import annotations

import copy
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

from .params import GEOMETRY, ParameterError, check_level, make_parameters, parameters_from_info
from .reach import steady_at


def channel_spec(meta):
    """The "channel" spec of a stored result's metadata (ChannelModel.spec), or, in files
    from before the spec, one built from its named level ("mesh")."""
    spec = meta.get("channel")
    if spec is None and isinstance(meta.get("mesh"), dict):
        spec = meta["mesh"].get("channel")         # mesh_info() records it too
    if spec is not None:
        return dict(spec)
    level = meta["mesh"]["level"] if isinstance(meta["mesh"], dict) else meta["mesh"]
    return {"level": check_level(level)}


def channel_of(meta, par=None, kind=None):
    """The channel of a stored result's metadata (kind: ChannelModel or a subclass, default
    ChannelModel), with `par` as its parameter record (default: the stored "params", if
    any).  Files from before the spec get the wall-velocity unknowns a wall mass needs."""
    kind = kind or ChannelModel
    if par is None and "params" in meta:
        par = parameters_from_info(meta["params"])
    spec = channel_spec(meta)
    level = spec.pop("level")
    if "wall_inertia" not in spec:
        spec["wall_inertia"] = par is not None and par.wall_mass > 0
    ch = kind(level, **spec)
    return ch if par is None else ch.with_parameters(par)


@dataclass
class SteadyPoint:
    """A converged steady state: the state U at parameters par, with what users ask of it
    (bifurc.results.SteadyState adds the channel, files and pictures)."""
    U: np.ndarray
    par: ModelParameters
    observables: dict
    energy: dict
    newton: dict
    timing: dict = field(default_factory=dict)
    branch: str = "upper"      # upper, intermediate or lower (bifurc.reach)


MODEL_PARAMETERS = ("re", "c_lambda", "p_e", "T", "h", "c_kappa", "law", "outlet", "wall_mass",
                    "wall_damping")


class ChannelModel:
    """The channel on one mesh level (coarse, medium, fine, dynamic) with a parameter record."""

    def __init__(self, mesh="coarse", *, scale=1.0, counts=None, wall_inertia=None, beam="elastic",
                 convection=True, Ld=None, re=200.0, c_lambda=1600.0, p_e=1.95, T=0.0, h=0.01,
                 c_kappa=None, law="new", outlet="parallel", wall_mass=0.0, wall_damping=0.0,
                 outside_range=False):
        """mesh: the level's name.  The effects of the model (channel/model.py): wall_inertia
        adds the wall-velocity unknowns a wall mass > 0 needs (default: when wall_mass > 0);
        beam="rigid" leaves out the beam, its spine map and every wall effect; convection=False
        gives Stokes flow.  counts = (columns in A, B, C, rows) builds a custom mesh instead of
        the level's.  Ld: length of the downstream section (default 30, docs/MODEL.md); another
        Ld scales the level's section-C columns with it, so the column density, and with it
        the resolution, stays the level's.  re ... wall_damping: the parameter record `par`
        (bifurc.params.make_parameters, validated there), the default of every verb."""
        level = mesh
        self.par = make_parameters(re=re, c_lambda=c_lambda, p_e=p_e, T=T, h=h, c_kappa=c_kappa,
                                   law=law, outlet=outlet, wall_mass=wall_mass,
                                   wall_damping=wall_damping, outside_range=outside_range)
        wall_inertia = self.par.wall_mass > 0 if wall_inertia is None else bool(wall_inertia)
        # what rebuilds this channel's mesh and model, stored in every result file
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

    def on_mesh(self, level="coarse", counts=None, scale=1.0):
        """The same channel (geometry, effects, parameters) on another mesh level, on the mesh
        of `counts` = (columns in A, B, C, rows), or with every count times `scale`."""
        ch = type(self)(level, counts=counts, scale=scale, Ld=self.cmesh.Ld, **self.options)
        return ch.with_parameters(self.par)

    def with_parameters(self, par=None, **changes):
        """This channel (the same mesh and model, shared) with the parameter record `par`
        (default: this one's) changed by `changes`, e.g. ch.with_parameters(c_lambda=100)."""
        par = self.par if par is None else par
        if changes:
            unknown = sorted(set(changes) - set(MODEL_PARAMETERS))
            if unknown:
                raise ParameterError(f"unknown parameter {unknown[0]!r}; the parameters are "
                                     f"{', '.join(MODEL_PARAMETERS)}")
            d = {**par.as_dict(), "c_kappa": par.c_kappa, **changes}
            par = make_parameters(**{k: d[k] for k in MODEL_PARAMETERS}, outside_range=True)
        if par.wall_mass > 0 and not self.options["wall_inertia"]:
            raise ParameterError(f"wall_mass = {par.wall_mass:g} > 0 needs the wall-velocity "
                                 f"unknowns: build the channel with wall_mass (or wall_inertia=True)")
        other = copy.copy(self)
        other.par = par
        return other

    def record(self):
        """What rebuilds this problem exactly (channel_of): the mesh and model spec and every
        parameter, c_kappa as given (None: it follows c_lambda)."""
        return {"channel": dict(self.spec), "params": self.params_info(self.par)}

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



def steady_state(ch, par=None, guess=None, log=None, tol=1e-9, branch=None) -> SteadyPoint:
    """Steady state of the channel `ch` at `par` (default ch.par): Newton from `guess` (its
    branch is then not known: labelled "given guess"), else the path from low Re through any
    limit points to `branch` (None: the first branch met, upper where it exists; see
    bifurc.reach)."""
    par = ch.par if par is None else par
    t0 = time.perf_counter()
    a0, f0 = ch.model.stats["assembly_seconds"], linear.FACTOR_STATS["factor_seconds"]
    label, info = "given guess", {"path_steps": 0}
    if guess is not None:
        try:
            U = solve_steady(ch.model, par, guess, tol=tol).x
        except NewtonError:
            if log:
                log("Newton from the given guess failed; taking the path from low Re")
            guess = None
    if guess is None and not ch.model.elastic:
        # a rigid channel has one steady state per Re, and Poiseuille flow is it (exactly so
        # with the parallel outlet): Newton from there, no path needed
        guess, label = ch.model.poiseuille_state(par.re), "rigid"
        U = solve_steady(ch.model, par, guess, tol=tol).x
    elif guess is None:
        U, label, info = steady_at(ch, par, branch, log=log)
    # polish to 1e-3 tol (row-scaled, so reachable for stiff rows): the legs before stop
    # at tol with chord iterations, and users compare states to round-off
    try:
        final = solve_steady(ch.model, par, U, tol=1e-3 * tol)
    except NewtonError:
        final = solve_steady(ch.model, par, U, tol=tol)
    t1 = time.perf_counter()
    timing = {"assembly_s": ch.model.stats["assembly_seconds"] - a0,
              "factor_s": linear.FACTOR_STATS["factor_seconds"] - f0, "total_s": t1 - t0}
    return SteadyPoint(final.x, par, ch.observables(final.x), ch.energy(final.x, par),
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
            "newton": {k: st.newton.get(k) for k in ("iterations", "residual", "path_steps",
                                                      "trace_steps", "folds_passed")},
            "timing": st.timing}

