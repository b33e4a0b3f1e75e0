"""Fluid inertia: int W udot . v dX (udot at fixed reference point X, the ALE derivative).

Residual only with Udot; B gets the fluid mass W phi_a phi_b (constant on the fixed
elements); the Jacobian gets d W / dD (udot . v) on the moving elements."""
import numpy as np

from ..fluid import diag_components, qsum
from . import FluidEffect, add


class FluidInertia(FluidEffect):
    name = "inertia"

    def __init__(self):
        super().__init__()
        self._fixed_mass = None

    def momentum(self, ev, s):
        return None if ev.Udot is None else np.einsum("eqi,qa->eai", s.W[..., None] * s.udot, s.phi)

    def jacobian(self, ev, blocks):
        if ev.Udot is None or not ev.mesh_moves:
            return None
        s = ev.states["moving"]
        add(blocks, "uD", qsum((s.W[..., None] * s.phi)[..., None] * s.udot[:, :, None], s.g).reshape(-1, 12, 12))

    def mass(self, ev, blocks):
        if "moving" in ev.states:
            s = ev.states["moving"]
            add(blocks, "uu/moving", diag_components(qsum(s.W[..., None] * s.phi, s.phi_e)).reshape(-1, 12, 12))
        if self._fixed_mass is None:
            s = ev.model.constant_state("fixed")
            self._fixed_mass = ev.model.scatter.data(
                {"uu/fixed": diag_components(qsum(s.W[..., None] * s.phi, s.phi_e)).reshape(-1, 12, 12)})
        return self._fixed_mass
