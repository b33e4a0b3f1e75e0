"""The pointwise fluid load on the beam (load = "pointwise", a study alternative to the
default consistent reaction load of channel/layout.py): the traction of the beam-side fluid
elements at the beam's Gauss points (class notes).  The layout then drops the wall nodes'
momentum rows, so there is no added-mass term in B, and the energy budget's consistent forms
(which assume the reaction load) do not close."""
import numpy as np

from .. import beam as bm
from . import Effect, add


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


class PointwiseLoad(Effect):
    name = "pointwise_load"
    parameters = ("re",)

    def __init__(self, layout):
        super().__init__()
        self.traction = PointwiseTraction(layout.cmesh.mesh, layout.beam, (0.0, layout.cmesh.L))

    def add_blocks(self, layout):
        self.traction.add_blocks(layout.scatter, layout.nV, layout.Prow_b, layout.Pcol_v, layout.Pp_row.T,
                                 layout.Pcol_mesh)

    def loads(self, ev):
        return self.traction.loads(ev.u, ev.U[ev.model.p_slice], ev.D)

    def residual(self, ev):
        lp, lv = self.loads(ev)
        return ev.model.Tb @ (lp + lv / ev.par.re).reshape(-1)

    def jacobian(self, ev, blocks):
        for name, local in self.traction.jacobian_blocks(ev.u, ev.U[ev.model.p_slice], ev.D, 1.0 / ev.par.re,
                                                         frozen_geometry=not ev.mesh_moves).items():
            add(blocks, name, local)

    def dparam(self, ev, name):
        return -ev.model.Tb @ self.loads(ev)[1].reshape(-1) / ev.par.re ** 2 if name == "re" else None
