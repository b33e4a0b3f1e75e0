"""External viscous wall damping c_d (docs/MODEL.md "Optional wall effects"): the load
-c_d dx_b/dt, i.e. + c_d M_b dq/dt in the beam rows (B: c_d M_b on the q columns).
Nothing is assembled at c_d = 0 (the default)."""
import numpy as np

from .. import beam as bm
from . import Effect, add


class WallDamping(Effect):
    name = "wall_damping"
    parameters = ("wall_damping",)

    def __init__(self, layout):
        super().__init__()
        self.M = bm.mass_matrix(layout.beam)

    def _Mqdot(self, ev):
        return np.einsum("ekl,el->ek", self.M, ev.qdot[ev.model.beam.dofs])

    def residual(self, ev):
        if ev.par.wall_damping == 0 or ev.Udot is None:
            return None
        return ev.model.Tb @ (ev.par.wall_damping * self._Mqdot(ev)).reshape(-1)

    def mass(self, ev, blocks):
        if ev.par is not None and ev.par.wall_damping != 0:
            add(blocks, "bb", ev.par.wall_damping * self.M)

    def dparam(self, ev, name):
        return ev.model.Tb @ self._Mqdot(ev).reshape(-1) if name == "wall_damping" else None

    def dissipation(self, model, par, qdot):
        """c_d qdot . M_b qdot."""
        qd = qdot[model.beam.dofs]
        return par.wall_damping * float(np.einsum("ek,ekl,el->", qd, self.M, qd))
