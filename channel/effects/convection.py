"""Convection by the fluid velocity: int W (L u) . v dX, L the physical velocity gradient.

(The mesh-velocity part of the ALE convecting velocity u - w is the "ale" effect.)  Left
out (convection = False), the model is the Stokes (creeping-flow) limit."""
import numpy as np

from ..fluid import diag_components, qsum
from . import FluidEffect, add


def advection(s, c):
    """d/du of int W (L c) . v through L, for a convecting velocity c (ne, nq, 2)."""
    return diag_components(qsum(s.W[..., None] * s.phi, np.einsum("eqbi,eqi->eqb", s.g, c)))


def geometric(s, m, c):
    """d/dD of int W (L c) . v for a fixed c, with m = L c: dW (m . v) + W (dL c) . v,
    dL = -L e_beta (x) g_b."""
    Wphi = s.W[..., None] * s.phi
    K = qsum(Wphi[..., None] * m[:, :, None], s.g)
    K -= qsum(Wphi[..., None, None] * s.L[:, :, None], np.einsum("eqbi,eqi->eqb", s.g, c)).transpose(0, 1, 2, 4, 3)
    return K


class Convection(FluidEffect):
    name = "convection"

    def momentum(self, ev, s):
        return np.einsum("eqi,qa->eai", s.W[..., None] * np.einsum("eqij,eqj->eqi", s.L, s.u), s.phi)

    def jacobian(self, ev, blocks):
        for name, s in ev.states.items():
            Wphi = s.W[..., None] * s.phi
            K = advection(s, s.u) + qsum(Wphi[..., None, None] * s.L[:, :, None], s.phi_e).transpose(0, 1, 2, 4, 3)
            add(blocks, "uu/" + name, K.reshape(-1, 12, 12))
        if ev.mesh_moves:
            s = ev.states["moving"]
            add(blocks, "uD", geometric(s, np.einsum("eqij,eqj->eqi", s.L, s.u), s.u).reshape(-1, 12, 12))
