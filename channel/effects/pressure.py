"""Pressure and incompressibility: -int W p div_x v dX in the momentum rows and
-int W q tr L dX (the continuity rows).  Their u-p blocks are each other's transpose and
constant on the fixed elements."""
import numpy as np

from ..fluid import qsum, swap_components
from . import FluidEffect, add


def pressure_gradient(s):
    """d r_u / d p: (ne, 12, 3); its transpose is d r_p / d u."""
    return -qsum(s.W[..., None, None] * s.g, s.psi_e).reshape(-1, 12, 3)


class Pressure(FluidEffect):
    name = "pressure"

    def __init__(self):
        super().__init__()
        self._fixed = None

    def momentum(self, ev, s):
        return -np.einsum("eq,eqai->eai", s.W * s.p, s.g)

    def continuity(self, ev, s):
        return -np.einsum("eq,qc->ec", s.W * s.trL, s.psi)

    def jacobian(self, ev, blocks):
        if "moving" in ev.states:
            s = ev.states["moving"]
            Kup = pressure_gradient(s)
            add(blocks, "up/moving", Kup)
            add(blocks, "pu/moving", Kup.transpose(0, 2, 1))
            if ev.mesh_moves:
                # momentum: -p (dW g_a + W dg_a), dg_a = -(g_a . e_beta) g_b;
                # continuity: -q (dW tr L + W d tr L), d tr L = -(L^T g_b) . e_beta
                P = qsum(s.p[..., None, None] * s.W[..., None, None] * s.g, s.g)
                add(blocks, "uD", (swap_components(P) - P).reshape(-1, 12, 12))
                LTg = np.einsum("eqji,eqaj->eqai", s.L, s.g)
                Kp = qsum(s.W[..., None] * s.psi_e, LTg - s.trL[..., None, None] * s.g)
                add(blocks, "pD", Kp.reshape(-1, 3, 12))
        if self._fixed is None:
            Kup = pressure_gradient(ev.model.constant_state("fixed"))
            self._fixed = ev.model.scatter.data({"up/fixed": Kup, "pu/fixed": Kup.transpose(0, 2, 1)})
        return self._fixed
