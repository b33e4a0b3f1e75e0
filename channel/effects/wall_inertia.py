"""Wall inertia m (beam mass per unit reference length, docs/MODEL.md "Optional wall effects"):
m M_b d^2q/dt^2 in the beam rows, M_b = int N^T N dl the consistent Hermite mass matrix.

A first-order form needs the wall velocities v (one per free beam dof) as unknowns, appended
at the END of U so every other slice keeps its place; their rows are v - dq/dt = 0 (J: +I on
v, B: -I on q) and the beam rows get + m M_b dv/dt (B: m M_b on the v columns).  A model
built with this effect (wall_inertia=True) accepts m >= 0; without it m must be 0."""
import numpy as np
import scipy.sparse as sp

from .. import beam as bm
from . import Effect, add


class WallInertia(Effect):
    name = "wall_inertia"
    parameters = ("wall_mass",)

    def __init__(self, layout):
        super().__init__()
        if layout.v_slice is None:
            raise ValueError("the wall_inertia effect needs a layout with wall_velocities=True")
        self.n_unknowns, self.v_slice = len(layout.beam_free), layout.v_slice
        self.M = bm.mass_matrix(layout.beam)                       # (ne, 8, 8)

    def add_blocks(self, layout):
        n, free = layout.n, layout.beam_free
        vred = -np.ones(layout.nb, int)
        vred[free] = self.v_slice.start + np.arange(self.n_unknowns)
        Pcol_v = sp.csr_matrix((np.ones(self.n_unknowns), (free, vred[free])), shape=(layout.nb, n))
        dofs = layout.beam.dofs
        sc, Id = layout.scatter, sp.identity(n, format="csr")
        sc.add_block("bv", dofs, dofs, layout.Prow_b, Pcol_v)
        vr, qr = vred[free][:, None], layout.bred[free][:, None]
        sc.add_block("vv", vr, vr, Id, Id)
        sc.add_block("vq", vr, qr, Id, Id)

    def velocity(self, model, U):
        """Full-length wall velocity v (nb) of a state."""
        v = np.zeros(model.nb, np.result_type(U, float))
        v[model.beam_free] = U[self.v_slice]
        return v

    def _Mvdot(self, ev):
        vdot = np.zeros(ev.model.nb, np.result_type(ev.qdot, float))
        if ev.Udot is not None:
            vdot[ev.model.beam_free] = ev.Udot[self.v_slice]
        return np.einsum("ekl,el->ek", self.M, vdot[ev.model.beam.dofs])

    def residual(self, ev):
        m = ev.model
        R = np.zeros(m.n, np.result_type(ev.U, ev.qdot, float))
        R[self.v_slice] = ev.U[self.v_slice] - ev.qdot[m.beam_free]
        if ev.par.wall_mass != 0 and ev.Udot is not None:
            R += m.Tb @ (ev.par.wall_mass * self._Mvdot(ev)).reshape(-1)
        return R

    def jacobian(self, ev, blocks):
        add(blocks, "vv", np.ones((self.n_unknowns, 1, 1)))

    def mass(self, ev, blocks):
        add(blocks, "vq", -np.ones((self.n_unknowns, 1, 1)))
        if ev.par is not None and ev.par.wall_mass != 0:
            add(blocks, "bv", ev.par.wall_mass * self.M)

    def dparam(self, ev, name):
        return ev.model.Tb @ self._Mvdot(ev).reshape(-1) if name == "wall_mass" else None

    def kinetic_energy(self, model, U, par):
        """int m/2 |x_b dot|^2 dl = m/2 v . M_b v."""
        vl = self.velocity(model, U)[model.beam.dofs]
        return 0.5 * par.wall_mass * float(np.einsum("ek,ekl,el->", vl, self.M, vl))

    def kinetic_rate(self, model, Udot, par, qdot):
        """The consistent discrete rate m qdot . M_b vdot (= d/dt int m/2 |x_b dot|^2 dl since
        the v rows make v = qdot)."""
        vdot = np.zeros(model.nb)
        vdot[model.beam_free] = Udot[self.v_slice]
        Mv = np.einsum("ekl,el->ek", self.M, vdot[model.beam.dofs])
        return par.wall_mass * float(np.sum(qdot[model.beam.dofs] * Mv))
