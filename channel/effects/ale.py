"""The ALE mesh-velocity term: -int W (L w) . v dX, w = S dq/dt the velocity of the spine map.

It is what the time derivative at fixed reference point costs on a moving mesh: its B part
(d/dqdot, through w) couples the fluid rows to the wall velocity; its residual and Jacobian
parts exist only with Udot.  Only the moving elements have w."""
import numpy as np

from ..fluid import qsum
from . import FluidEffect, add
from .convection import advection, geometric


class MeshVelocity(FluidEffect):
    name = "ale"

    def momentum(self, ev, s):
        if ev.Udot is None or s.w is None:
            return None
        return -np.einsum("eqi,qa->eai", s.W[..., None] * np.einsum("eqij,eqj->eqi", s.L, s.w), s.phi)

    def jacobian(self, ev, blocks):
        if ev.Udot is None:
            return None
        s = ev.states["moving"]
        add(blocks, "uu/moving", advection(s, -s.w).reshape(-1, 12, 12))
        if ev.mesh_moves:
            add(blocks, "uD", geometric(s, -np.einsum("eqij,eqj->eqi", s.L, s.w), -s.w).reshape(-1, 12, 12))

    def mass(self, ev, blocks):
        s = ev.states["moving"]
        Muw = -qsum((s.W[..., None] * s.phi)[..., None, None] * s.L[:, :, None], s.phi_e).transpose(0, 1, 2, 4, 3)
        add(blocks, "uD", Muw.reshape(-1, 12, 12))
