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


class PointwiseTraction:
    """The beam load from the pointwise fluid stress (a study alternative to the default
    consistent reaction load; FluidBeamModel(..., load="pointwise")).

    At the beam's own Gauss points (5 per element) the Cauchy stress sigma = -p I + (1/Re)
    (L + L^T) of the beam-side fluid element (P2 velocity gradient, P1 pressure, on the
    deformed domain of the spine map) gives the traction on the deformed wall; per unit
    reference length, with Nanson's formula n ds = J A^T e_y dl on the reference wall y = 1,
        t = sigma n_J,   n_J = J A^T e_y = (-F_21, F_11)   (F = I + grad_X D),
    and the beam rows get int t . dx_b dl with the Hermite virtual displacement dx_b (the
    same sign as the reaction it replaces: the reaction at a wall node is int sigma n . v ds).
    The load has no Udot dependence: no added-mass term in B (the reaction's momentum rows
    carry the fluid acceleration at the wall nodes into the beam rows; this load does not).
    Jacobian blocks (hand-derived, exact; dA = -A dF A, dn_J = g0_b,x R e_k with R the
    rotation by +90 degrees): "pw_u", "pw_p", "pw_D" (beam rows; velocity, pressure, mesh
    columns)."""

    def __init__(self, mesh, beam, x_range):
        from skfem import ElementTriP1, ElementTriP2, FacetBasis
        lo, hi = x_range
        f = mesh.facets_satisfying(lambda x: (np.abs(x[1] - 1) < 1e-9) & (x[0] > lo) & (x[0] < hi))
        s, w = bm.GAUSS
        quad = (((s + 1) / 2)[None, :], w / 2)
        V = FacetBasis(mesh, ElementTriP2(), facets=f, quadrature=quad)
        Q = FacetBasis(mesh, ElementTriP1(), facets=f, quadrature=quad)
        x = np.asarray(V.global_coordinates())[0]                         # (nf, nq)
        k = np.searchsorted(beam.nodes, x.mean(axis=1)) - 1         # beam element of each facet
        order = np.argsort(k)
        if not np.array_equal(k[order], np.arange(beam.ne)):
            raise RuntimeError("the top facets of section B do not match the beam elements")
        qo = np.argsort(x[order], axis=1)                            # ascending l per facet
        take = lambda a: np.take_along_axis(a[order], qo, axis=1)
        sl = (take(x) - beam.nodes[:-1, None]) / beam.h[:, None]
        if np.max(np.abs(sl - beam.s[None, :])) > 1e-10:
            raise RuntimeError("facet quadrature points are not the beam's Gauss points")
        self.vdofs = V.element_dofs[:, order].T                      # (ne, 6)
        self.pdofs = Q.element_dofs[:, order].T                      # (ne, 3)
        self.phi = np.stack([take(np.asarray(V.basis[a][0])) for a in range(6)], axis=-1)      # (ne, nq, 6)
        self.g0 = np.stack([np.stack([take(V.basis[a][0].grad[j]) for j in (0, 1)], axis=-1)
                            for a in range(6)], axis=-2)                                 # (ne, nq, 6, 2)
        self.psi = np.stack([take(np.asarray(Q.basis[c][0])) for c in range(3)], axis=-1)      # (ne, nq, 3)
        Nb = np.zeros(beam.N.shape[:2] + (8, 2))
        Nb[..., bm.X_DOFS, 0], Nb[..., bm.Y_DOFS, 1] = beam.N, beam.N
        self.wN = beam.w[..., None, None] * Nb                       # (ne, nq, 8, 2)
        self.beam = beam

    def add_blocks(self, scatter, nV, Prow_b, Pcol_v, Pcol_p, Pcol_mesh):
        vrows = np.stack([self.vdofs, self.vdofs + nV], axis=-1).reshape(-1, 12)   # 2 a + i
        scatter.add_block("pw_u", self.beam.dofs, vrows, Prow_b, Pcol_v)
        scatter.add_block("pw_p", self.beam.dofs, self.pdofs, Prow_b, Pcol_p)
        scatter.add_block("pw_D", self.beam.dofs, vrows, Prow_b, Pcol_mesh)

    def _fields(self, u, p, D):
        vd = self.vdofs
        Gu = np.einsum("iea,eqaj->eqij", u[:, vd], self.g0)
        HD = np.einsum("iea,eqaj->eqij", D[:, vd], self.g0)
        pq = np.einsum("ec,eqc->eq", p[self.pdofs], self.psi)
        F00, F01, F10, F11 = 1 + HD[..., 0, 0], HD[..., 0, 1], HD[..., 1, 0], 1 + HD[..., 1, 1]
        J = F00 * F11 - F01 * F10
        A = np.empty(HD.shape, dtype=HD.dtype)
        A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1] = F11 / J, -F01 / J, -F10 / J, F00 / J
        nJ = np.stack([-F10, F00], axis=-1)
        L = np.einsum("eqik,eqkj->eqij", Gu, A)
        S = L + np.swapaxes(L, -1, -2)
        return pq, A, nJ, L, S

    def loads(self, u, p, D):
        """(pressure part, viscous part per unit 1/Re) of the beam-row load, (ne, 8) each;
        u, D: full nodal fields (2, nV), p: full pressure (nP)."""
        pq, A, nJ, L, S = self._fields(u, p, D)
        tp = -pq[..., None] * nJ
        tv = np.einsum("eqij,eqj->eqi", S, nJ)
        return (np.einsum("eqmi,eqi->em", self.wN, tp), np.einsum("eqmi,eqi->em", self.wN, tv))

    def jacobian_blocks(self, u, p, D, inv_re, frozen_geometry=False):
        pq, A, nJ, L, S = self._fields(u, p, D)
        g = np.einsum("eqmj,eqam->eqaj", A, self.g0)                 # A^T g0_a: (ne, nq, 6, 2)
        gn = np.einsum("eqaj,eqj->eqa", g, nJ)
        E2 = np.eye(2)
        # dt_i / du_{a,k} = (1/Re) (delta_ik g_a . n_J + g_a,i n_J,k)
        du = inv_re * (E2[None, None, :, None, :] * gn[:, :, None, :, None]
                       + g.transpose(0, 1, 3, 2)[..., None] * nJ[:, :, None, None, :])   # (e,q,i,a,k)
        blocks = {"pw_u": np.einsum("eqmi,eqiB->emB", self.wN, du.reshape(du.shape[:3] + (12,))),
                  "pw_p": -np.einsum("eqmi,eqi,eqc->emc", self.wN, nJ, self.psi)}
        if not frozen_geometry:
            R = np.array([[0.0, -1.0], [1.0, 0.0]])
            SR = np.einsum("eqij,jk->eqik", S, R)
            LTn = np.einsum("eqji,eqj->eqi", L, nJ)
            g0x = self.g0[..., 0]                                              # (ne, nq, 6)
            dD = (g0x[:, :, None, :, None] * (-pq[..., None, None] * R + inv_re * SR)[:, :, :, None, :]
                  - inv_re * (L[:, :, :, None, :] * gn[:, :, None, :, None]
                              + g.transpose(0, 1, 3, 2)[..., None] * LTn[:, :, None, None, :]))
            blocks["pw_D"] = np.einsum("eqmi,eqiB->emB", self.wN, dD.reshape(dD.shape[:3] + (12,)))
        return blocks
