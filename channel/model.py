"""The discrete fluid-beam system R(U, Udot; par) = B(U) Udot + F(U; par), a sum of effects.

The layout (channel/layout.py) fixes the unknowns, the spine map and one sparse pattern; the
effects (channel/effects/) are the terms of docs/MODEL.md, each adding its residual, Jacobian,
mass and parameter-derivative contributions.  The list is chosen once, by what a run asks:

    elastic wall (default): inertia, convection, ale, pressure, viscous, outlet, beam,
                            external_pressure, no_slip, wall_damping[, wall_inertia]
                            [, pointwise_load]
    beam = "rigid":         inertia, convection, pressure, viscous, outlet
    convection = False:     the same without convection (Stokes flow)

One signature everywhere (state, its time derivative, parameters), as the time integrator
and the periodic-orbit solver expect it: residual(U, Udot, par), jacobian(U, Udot, par),
mass(U, par), dparam(U, Udot, par, name); Udot = None is the steady problem F(U; par).
Arguments may be complex (complex-step second derivatives).  geometry: a state whose beam
dofs set the mesh displacement instead of U's own (the lagged-geometry time discretisation
of benchmarks/time_discretisation.py): the fluid equations are posed on that frozen domain
and the Jacobian has no mesh-displacement blocks.
"""
from __future__ import annotations

import functools
import time

import numpy as np

from . import fluid as fl
from .effects import Blocks
from .effects.ale import MeshVelocity
from .effects.beam_law import BeamLaw
from .effects.convection import Convection
from .effects.external_pressure import ExternalPressure
from .effects.inertia import FluidInertia
from .effects.no_slip import NoSlip
from .effects.outlet import Outlet
from .effects.pointwise_load import PointwiseLoad
from .effects.pressure import Pressure
from .effects.viscous import Viscous
from .effects.wall_damping import WallDamping
from .effects.wall_inertia import WallInertia
from .layout import ChannelLayout
from .mesh import ChannelMesh
from .parameters import ModelParameters

PARAMETERS = ("re", "c_lambda", "p_e", "T", "wall_mass", "wall_damping")


def _timed(kind):
    """Accumulate the wall time of an assembly in model.stats["assembly_seconds"] and count
    it per kind (residual, jacobian, mass)."""
    def decorate(method):
        @functools.wraps(method)
        def wrapper(self, *args, **kw):
            t = time.perf_counter()
            try:
                return method(self, *args, **kw)
            finally:
                self.stats["assembly_seconds"] += time.perf_counter() - t
                self.stats["assemblies"] += 1
                self.stats[kind] += 1
        return wrapper
    return decorate


class Evaluation:
    """Everything the effects read at one (U, Udot, par): the full fields and the fluid
    states at the quadrature points of each element set."""

    def __init__(self, model, U, Udot, par, geometry=None):
        self.model, self.U, self.Udot, self.par = model, U, Udot, par
        self.states, self.u, self.q, self.qdot, self.D = model._fluid_states(U, Udot, geometry)
        self.mesh_moves = geometry is None and "moving" in model.sets


class FluidBeamModel(ChannelLayout):
    """Residual, Jacobians and mass matrix of the channel on a reference mesh."""

    def __init__(self, cmesh: ChannelMesh, intorder=5, wall_inertia=False, load="reaction",
                 beam="elastic", convection=True):
        """wall_inertia=True: the wall-velocity unknowns for a wall mass m > 0 (effect
        wall_inertia); load: "reaction" (default, consistent) or "pointwise" (effect
        pointwise_load); beam: "elastic" or "rigid"; convection=False: Stokes flow."""
        if beam == "rigid" and (wall_inertia or load != "reaction"):
            raise ValueError("beam = 'rigid' has no wall: wall_inertia must be False and load 'reaction'")
        super().__init__(cmesh, intorder=intorder, beam=beam, load=load, wall_velocities=wall_inertia)
        self.stats = {"assembly_seconds": 0.0, "assemblies": 0, "residual": 0, "jacobian": 0, "mass": 0}
        self._state_cache = None
        self._constant_states = {}
        effects = [FluidInertia()] + ([Convection()] if convection else [])
        if self.elastic:
            effects.append(MeshVelocity())
        effects += [Pressure(), Viscous(), Outlet()]
        if self.elastic:
            effects += [BeamLaw(), ExternalPressure(), NoSlip(), WallDamping(self)]
            if wall_inertia:
                effects.append(WallInertia(self))
            if load == "pointwise":
                effects.append(PointwiseLoad(self))
        self.effects = {e.name: e for e in effects}
        for e in effects:
            e.add_blocks(self)
        self.scatter.finalize()
        self.wall_inertia = "wall_inertia" in self.effects

    def check(self, par: ModelParameters):
        if not (par.wall_mass >= 0 and par.wall_damping >= 0):
            raise ValueError(f"wall_mass and wall_damping must be >= 0 (got {par.wall_mass!r}, "
                             f"{par.wall_damping!r})")
        if par.wall_mass != 0 and not self.wall_inertia:
            raise ValueError("wall_mass > 0 needs a model built with wall_inertia=True "
                             "(Channel(..., wall_inertia=True))")
        if not self.elastic and par.wall_damping != 0:
            raise ValueError("wall_damping must be 0 for a rigid wall (beam = 'rigid')")

    # ------------------------------------------------------------------ fields
    def constant_state(self, name):
        """The fields of an element set that never moves, at zero state (for the
        state-independent blocks of the fixed elements)."""
        if name not in self._constant_states:
            st = self.sets[name]
            ne, nq = st["dx"].shape
            z2, z22, z = np.zeros((ne, nq, 2)), np.zeros((ne, nq, 2, 2)), np.zeros((ne, nq))
            self._constant_states[name] = fl.FluidState(self.phi, self.psi, st["dx"], st["g0"], z2, z22, z, z2)
        return self._constant_states[name]

    def _fluid_states(self, U, Udot, geometry=None):
        """Fields at the quadrature points; the last evaluation is cached because Newton asks
        for the Jacobian at the point where the line search just evaluated the residual."""
        key = (U.dtype.str, hash(U.tobytes()), None if Udot is None else (Udot.dtype.str, hash(Udot.tobytes())),
               None if geometry is None else hash(np.asarray(geometry).tobytes()))
        if self._state_cache is not None and self._state_cache[0] == key:
            return self._state_cache[1]
        out = self._compute_fluid_states(U, Udot, geometry)
        self._state_cache = (key, out)
        return out

    def _compute_fluid_states(self, U, Udot, geometry=None):
        u, p, q, *rest = self.split(U, Udot)
        udot, qdot = (np.zeros_like(u), np.zeros_like(q)) if Udot is None else rest
        D = w = None
        if self.elastic:
            D = (self.S @ (q if geometry is None else self.split(geometry)[2])).reshape(2, self.nV)
            w = (self.S @ qdot).reshape(2, self.nV)
        states = {}
        for name, st in self.sets.items():
            vd, g0 = st["vdofs"], st["g0"]
            u_q = np.stack([fl.interpolate(u[i], vd, self.phi) for i in (0, 1)], axis=-1)
            Gu = np.stack([np.einsum("ea,eqaj->eqj", u[i][vd], g0) for i in (0, 1)], axis=-2)
            ud_q = np.stack([fl.interpolate(udot[i], vd, self.phi) for i in (0, 1)], axis=-1)
            p_q = fl.interpolate(p, st["pdofs"], self.psi)
            if name == "moving":
                HD = np.stack([np.einsum("ea,eqaj->eqj", D[i][vd], g0) for i in (0, 1)], axis=-2)
                w_q = np.stack([fl.interpolate(w[i], vd, self.phi) for i in (0, 1)], axis=-1)
                states[name] = fl.FluidState(self.phi, self.psi, st["dx"], g0, u_q, Gu, p_q, ud_q, HD, w_q)
            else:
                states[name] = fl.FluidState(self.phi, self.psi, st["dx"], g0, u_q, Gu, p_q, ud_q)
        return states, u, q, qdot, D

    # ------------------------------------------------------------------ R, J, B, R_p
    @_timed("residual")
    def residual(self, U, Udot, par: ModelParameters, geometry=None):
        """R(U, Udot; par); Udot = None: the steady residual F(U; par)."""
        self.check(par)
        ev = Evaluation(self, U, Udot, par, geometry)
        R = np.zeros(self.n, dtype=np.result_type(U, Udot if Udot is not None else 0.0, float))
        for e in self.effects.values():
            r = e.residual(ev)
            if r is not None:
                e.counts["residual"] += 1
                R += r
        return R

    def jacobian(self, U, Udot, par: ModelParameters, geometry=None):
        """dR/dU at fixed Udot (with Udot, including d(B(U) Udot)/dU)."""
        return self.scatter.matrix(self.jacobian_data(U, Udot, par, geometry))

    @_timed("jacobian")
    def jacobian_data(self, U, Udot, par, geometry=None):
        """Data array of dR/dU on the shared pattern."""
        self.check(par)
        return self._assemble("jacobian", Evaluation(self, U, Udot, par, geometry))

    def mass(self, U, par: ModelParameters = None, geometry=None):
        """B(U) = dR/dUdot: fluid mass, ALE mesh-velocity coupling, added mass in the beam
        rows, -C in the no-slip rows; with par, also the wall terms c_d M_b and m M_b."""
        return self.scatter.matrix(self.mass_data(U, par, geometry))

    @_timed("mass")
    def mass_data(self, U, par: ModelParameters = None, geometry=None):
        if par is not None:
            self.check(par)
        return self._assemble("mass", Evaluation(self, U, None, par, geometry))

    def _assemble(self, kind, ev):
        blocks, data = Blocks(), 0.0
        for e in self.effects.values():
            before = blocks.additions
            d = getattr(e, kind)(ev, blocks)
            if d is not None or blocks.additions > before:
                e.counts[kind] += 1
            if d is not None:
                data = data + d
        out = self.scatter.data(blocks) if blocks else np.zeros(self.scatter.nnz)
        return out + data

    def dparam(self, U, Udot, par: ModelParameters, name):
        """dR/d(name) for name in PARAMETERS."""
        if name not in PARAMETERS:
            raise ValueError(f"unknown parameter {name!r}; choose {', '.join(PARAMETERS)}")
        self.check(par)
        ev = Evaluation(self, U, Udot, par)
        out = np.zeros(self.n, dtype=np.result_type(U, Udot if Udot is not None else 0.0, float))
        for e in self.effects.values():
            if name in e.parameters:
                r = e.dparam(ev, name)
                if r is not None:
                    out += r
        return out

    # ------------------------------------------------------------------ budget pieces
    def full_momentum_residual(self, U, Udot, par: ModelParameters):
        """The momentum residual at every velocity node (2 nV), Dirichlet ones included: at
        the inlet it is the reaction, whose work on the inlet profile is the consistent
        driving power."""
        ev = Evaluation(self, U, Udot, par)
        out = np.zeros(2 * self.nV)
        for e in self.effects.values():
            if hasattr(e, "full_momentum"):
                out = out + e.full_momentum(ev)
        return out

    def outlet_work(self, U, par: ModelParameters):
        """Rate of work of the outlet traction on the flow (0 for parallel outflow and for
        the traction-free outlet)."""
        return self.effects["outlet"].work(self.split(U)[0], par)

