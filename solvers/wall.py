"""Optional wall effects (MODEL.md, "Optional wall effects"; both off by default):

- wall inertia m (beam mass per unit reference length): m d^2 x_b/dt^2 = dF/dl + lambda q,
  i.e. + m M_b d^2q/dt^2 in the beam rows, with M_b = int N^T N dl the consistent Hermite
  mass matrix (solvers/beam.py) for both displacement components;
- wall damping c_d: the load -c_d d x_b/dt, i.e. + c_d M_b dq/dt in the beam rows.

Damping only adds c_d M_b to B (beam rows, q columns).  Inertia needs a first-order form: a
model built with wall_inertia=True appends beam-velocity unknowns v (one per free beam dof) at
the END of U, so every other slice keeps its position; their rows are v - dq/dt = 0 (J: +I on
v, B: -I on q) and the beam rows get + m M_b dv/dt (B: m M_b on the v columns).  All blocks
enter the model's one sparse pattern at construction.  m = c_d = 0 adds nothing at all.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import beam as bm


class WallEffects:
    """Wall-mass and wall-damping terms of one model (see the module notes)."""

    def __init__(self, beam, beam_free, n0, inertia):
        self.beam, self.beam_free, self.inertia = beam, beam_free, bool(inertia)
        self.nb, self.n_beam = 4 * (beam.ne + 1), len(beam_free)
        self.n = n0 + (self.n_beam if self.inertia else 0)
        self.v_slice = slice(n0, self.n) if self.inertia else None
        self.M = bm.mass_matrix(beam)                       # M_b per element (ne, 8, 8)

    def add_blocks(self, scatter, bred, Prow_b):
        """Pattern blocks (only with inertia): "bv" m M_b (beam rows, v columns), "vv" +I
        (J) and "vq" -I (B) of the v rows.  Damping uses the beam block "bb"."""
        if not self.inertia:
            return
        n, free = self.n, self.beam_free
        vred = -np.ones(self.nb, int)
        vred[free] = self.v_slice.start + np.arange(self.n_beam)
        Pcol_v = sp.csr_matrix((np.ones(self.n_beam), (free, vred[free])), shape=(self.nb, n))
        dofs = self.beam.dofs
        scatter.add_block("bv", dofs, dofs, Prow_b, Pcol_v)
        Id = sp.identity(n, format="csr")
        vr, qr = vred[free][:, None], bred[free][:, None]
        scatter.add_block("vv", vr, vr, Id, Id)
        scatter.add_block("vq", vr, qr, Id, Id)

    def check(self, par):
        if not (par.wall_mass >= 0 and par.wall_damping >= 0):
            raise ValueError(f"wall_mass and wall_damping must be >= 0 (got {par.wall_mass!r}, "
                             f"{par.wall_damping!r})")
        if par.wall_mass != 0 and not self.inertia:
            raise ValueError("wall_mass > 0 needs a model built with wall_inertia=True "
                             "(Channel(..., wall_inertia=True))")

    def rates(self, Udot, qdot):
        """Per element M_b dq/dt and (with inertia, else None) M_b dv/dt, (ne, 8) each;
        qdot: full beam dofs (nb)."""
        dofs = self.beam.dofs
        Mq = np.einsum("ekl,el->ek", self.M, qdot[dofs])
        if not self.inertia:
            return Mq, None
        vdot = np.zeros(self.nb, np.result_type(qdot, Udot if Udot is not None else 0.0, float))
        if Udot is not None:
            vdot[self.beam_free] = Udot[self.v_slice]
        return Mq, np.einsum("ekl,el->ek", self.M, vdot[dofs])

    def loads(self, U, Udot, par, qdot, Tb):
        """m M_b dv/dt + c_d M_b dq/dt in the beam rows (Tb: element beam rows -> reduced) and
        v - dq/dt in the v rows, or None when nothing is added."""
        self.check(par)
        if not self.inertia and par.wall_damping == 0:
            return None
        Mq, Mv = self.rates(Udot, qdot)
        out = np.zeros(self.n, np.result_type(U, qdot, float))
        if par.wall_damping != 0:
            out += Tb @ (par.wall_damping * Mq).reshape(-1)
        if self.inertia:
            if par.wall_mass != 0:
                out += Tb @ (par.wall_mass * Mv).reshape(-1)
            out[self.v_slice] += U[self.v_slice] - qdot[self.beam_free]
        return out

    def dparam(self, name, Udot, qdot, Tb):
        """dR/dm ("wall_mass") or dR/dc_d ("wall_damping"): R is linear in both."""
        Mq, Mv = self.rates(Udot, qdot)
        if name == "wall_mass":
            return np.zeros(self.n) if Mv is None else Tb @ Mv.reshape(-1)
        return Tb @ Mq.reshape(-1)

    def jacobian_blocks(self):
        return {"vv": np.ones((self.n_beam, 1, 1))} if self.inertia else {}

    def mass_blocks(self, par):
        blocks = {}
        if par is not None:
            self.check(par)
            if par.wall_damping != 0:
                blocks["bb"] = par.wall_damping * self.M
            if par.wall_mass != 0:
                blocks["bv"] = par.wall_mass * self.M
        if self.inertia:
            blocks["vq"] = -np.ones((self.n_beam, 1, 1))
        return blocks

    def kinetic_energy(self, U, par):
        """int m/2 |x_b dot|^2 dl = m/2 v . M_b v (0 without wall mass)."""
        if not self.inertia or par.wall_mass == 0:
            return 0.0
        v = np.zeros(self.nb)
        v[self.beam_free] = U[self.v_slice]
        vl = v[self.beam.dofs]
        return 0.5 * par.wall_mass * float(np.einsum("ek,ekl,el->", vl, self.M, vl))

    def budget_terms(self, Udot, par, qdot):
        """(K_wall, D_wall): the wall kinetic-energy rate in the consistent discrete form
        m qdot . M_b vdot (= d/dt int m/2 |x_b dot|^2 dl since the v rows make v = qdot) and
        the damping dissipation c_d qdot . M_b qdot; (0, 0) for the default wall."""
        if par.wall_mass == 0 and par.wall_damping == 0:
            return 0.0, 0.0
        Mq, Mv = self.rates(Udot, qdot)
        qd = qdot[self.beam.dofs]
        K = par.wall_mass * float(np.sum(qd * Mv)) if par.wall_mass else 0.0
        return K, par.wall_damping * float(np.sum(qd * Mq))
