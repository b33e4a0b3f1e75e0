"""Viscous stress: (1/Re) int W (L + L^T) : grad_x v dX (the symmetric-stress form)."""
import numpy as np

from ..fluid import diag_components, qsum, swap_components
from . import FluidEffect, add


def viscous_rows(s):
    """int W (S g_a)_i per unit 1/Re, (ne, 6, 2): one batched product over (q, j)."""
    ne, nq = s.W.shape
    gt = s.g.transpose(0, 1, 3, 2).reshape(ne, nq * 2, 6)                         # (q j), a
    WS = (s.W[..., None, None] * s.S).transpose(0, 1, 3, 2).reshape(ne, nq * 2, 2)   # (q j), i
    return np.matmul(gt.transpose(0, 2, 1), WS)


def viscous_jacobian(s):
    """d/du per unit 1/Re, (ne, 12, 12): grad u and its transpose."""
    W, g = s.W, s.g
    ne, nq = W.shape
    Wg = W[..., None, None] * g
    gt = g.transpose(0, 1, 3, 2).reshape(ne, nq * 2, 6)
    gg = qsum(Wg.transpose(0, 1, 3, 2).reshape(ne, nq * 2, 6), gt)
    return (diag_components(gg) + swap_components(qsum(Wg, g))).reshape(-1, 12, 12)


def viscous_geometric(s):
    """d/dD per unit 1/Re: dW (S g_a) + dS g_a + S dg_a, (ne, 12, 12)."""
    W, g, L, S = s.W, s.g, s.L, s.S
    Wg = W[..., None, None] * g
    Sg = np.einsum("eqij,eqaj->eqai", S, g)
    LTg = np.einsum("eqji,eqaj->eqai", L, g)
    gg = np.einsum("eqai,eqbi->eqab", g, g)
    Kv = qsum(W[..., None, None] * Sg, g)
    Kv -= qsum(W[..., None, None] * L, gg).transpose(0, 3, 1, 4, 2)
    Kv -= swap_components(qsum(W[..., None, None] * LTg, g) + qsum(Wg, Sg))
    return Kv.reshape(-1, 12, 12)


class Viscous(FluidEffect):
    name = "viscous"
    parameters = ("re",)

    def __init__(self):
        super().__init__()
        self._fixed = None

    def momentum(self, ev, s):
        return viscous_rows(s) / ev.par.re

    def jacobian(self, ev, blocks):
        inv_re = 1.0 / ev.par.re
        if "moving" in ev.states:
            s = ev.states["moving"]
            add(blocks, "uu/moving", inv_re * viscous_jacobian(s))
            if ev.mesh_moves:
                add(blocks, "uD", inv_re * viscous_geometric(s))
        if self._fixed is None:
            self._fixed = ev.model.scatter.data({"uu/fixed": viscous_jacobian(ev.model.constant_state("fixed"))})
        return inv_re * self._fixed

    def dparam(self, ev, name):
        return -self.residual(ev) / ev.par.re if name == "re" else None     # R_visc ~ 1/Re
