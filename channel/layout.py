"""The discrete spaces of the channel and the maps between them, built once per mesh.

Unknowns U = (free fluid velocities, pressures, free beam dofs[, wall velocities]):
- Taylor-Hood P2/P1 fluid on the fixed reference mesh; Dirichlet velocities (inlet profile,
  rigid walls) are removed;
- an elastic wall (beam = "elastic"): cubic Hermite beam displacements (channel/beam.py),
  clamped dofs removed.  The fluid velocities on the beam stay unknowns: their rows are the
  no-slip conditions u - C dq/dt = 0 (C: beam dofs -> displacement at the fluid nodes of the
  beam), and their momentum rows, i.e. the fluid reaction, are added to the beam rows through
  C^T (load = "reaction": the consistent fluid load, which carries the added mass into B).
  load = "pointwise" drops those momentum rows (the beam is then loaded by the pointwise
  traction effect).  The mesh displacement is D = S q (S: beam dofs -> every node of section
  B, eta times the displacement of its spine's beam point, the spine map), the mesh velocity
  w = S dq/dt;
- a rigid wall (beam = "rigid"): the whole upper wall is a no-slip Dirichlet wall; there is
  no beam, no spine map and no moving element.

Every element array maps into one fixed sparse pattern (channel/assembly.py), so J = dR/dU,
B = dR/dUdot and J + c B share it.  This module builds the pattern's standard blocks; the
effects (channel/effects/) add their own before it is finalised.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from skfem import CellBasis, ElementTriP1, ElementTriP2

from . import beam as bm
from .assembly import Scatter
from .mesh import ChannelMesh

BEAMS = ("elastic", "rigid")
LOADS = ("reaction", "pointwise")


def sparse(rows, cols, vals, shape):
    return sp.csr_matrix((vals, (rows, cols)), shape=shape)


def vector_map(Prow, rows, n_full):
    """Sparse map from element-local residual entries (ne * nloc) to reduced rows."""
    E = sparse(rows.ravel(), np.arange(rows.size), np.ones(rows.size), (n_full, rows.size))
    return (Prow @ E).tocsr()


def _spine_map(beam, nV, x, y, in_b):
    """S: full beam dofs -> nodal mesh displacement (2 nV), and C's rows on the beam points."""
    nbe, nb = beam.ne, 4 * (beam.ne + 1)
    mids = 0.5 * (beam.nodes[1:] + beam.nodes[:-1])
    bx = np.concatenate([beam.nodes, mids])                      # beam P2 points
    # C rows per beam P2 point: (point, beam dof, weight) for the x component
    crow, ccol, cval = [np.arange(nbe + 1)], [4 * np.arange(nbe + 1)], [np.ones(nbe + 1)]
    k = np.arange(nbe)
    for dof, wts in zip([4 * k, 4 * k + 1, 4 * k + 4, 4 * k + 5], bm.midpoint_weights(beam.h)):
        crow.append(nbe + 1 + k), ccol.append(dof), cval.append(wts * np.ones(nbe))
    crow, ccol, cval = map(np.concatenate, (crow, ccol, cval))
    order = np.argsort(bx)
    pos = np.clip(np.searchsorted(bx[order], x[in_b]), 0, len(bx) - 1)
    spine_pt = order[pos]
    if np.max(np.abs(bx[spine_pt] - x[in_b])) > 1e-9:
        raise RuntimeError("mesh nodes of section B do not lie on beam spines")
    nodes_b, eta = np.flatnonzero(in_b), y[in_b]
    rows, cols, vals = [], [], []
    for comp in (0, 1):
        Cx = sparse(crow, ccol + 2 * comp, cval, (len(bx), nb)).tocsr()
        Sc = (sp.diags(eta) @ Cx[spine_pt]).tocoo()
        rows.append(comp * nV + nodes_b[Sc.row]), cols.append(Sc.col), vals.append(Sc.data)
    return sparse(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (2 * nV, nb))


class ChannelLayout:
    """Spaces, unknown numbering, element sets and the sparse pattern of one channel mesh."""

    def __init__(self, cmesh: ChannelMesh, intorder=5, beam="elastic", load="reaction",
                 wall_velocities=False):
        """beam: "elastic" or "rigid" (module notes); load: "reaction" or "pointwise";
        wall_velocities: append one wall-velocity unknown per free beam dof at the END of U
        (v_slice; the wall_inertia effect), so every other slice keeps its place."""
        if beam not in BEAMS:
            raise ValueError(f"beam must be one of {', '.join(BEAMS)} (got {beam!r})")
        if load not in LOADS:
            raise ValueError(f"load must be one of {', '.join(LOADS)} (got {load!r})")
        if wall_velocities and beam != "elastic":
            raise ValueError("wall velocities need beam = 'elastic' (a rigid wall does not move)")
        self.cmesh, self.elastic, self.load = cmesh, beam == "elastic", load
        m, L, Lu = cmesh.mesh, cmesh.L, cmesh.Lu
        V = CellBasis(m, ElementTriP2(), intorder=intorder)
        Q = CellBasis(m, ElementTriP1(), quadrature=V.quadrature)
        self.V, self.Q, self.nV, self.nP = V, Q, V.N, Q.N
        self.phi = np.array([np.asarray(V.basis[a][0])[0] for a in range(6)]).T      # (nq, 6)
        self.psi = np.array([np.asarray(Q.basis[c][0])[0] for c in range(3)]).T      # (nq, 3)
        g0 = np.stack([V.basis[a][0].grad for a in range(6)], axis=0).transpose(2, 3, 0, 1)  # (ne, nq, 6, 2)
        vdofs, pdofs = V.element_dofs.T, Q.element_dofs.T                      # (ne, 6), (ne, 3)

        # --- classification of the velocity nodes
        x, y = V.doflocs
        tol = 1e-9
        top = y > 1 - tol
        in_b = (x > tol) & (x < L - tol)
        self.inlet_nodes = np.flatnonzero(x < -Lu + tol)
        rigid_top = top if not self.elastic else top & ~in_b
        dirichlet = (x < -Lu + tol) | (y < tol) | rigid_top
        self.interface_nodes = np.flatnonzero(top & in_b) if self.elastic else np.array([], int)
        self.u_inlet = np.zeros((2, self.nV))
        self.u_inlet[0, self.inlet_nodes] = 6 * y[self.inlet_nodes] * (1 - y[self.inlet_nodes])

        # --- beam and spine map (elastic wall only)
        if self.elastic:
            self.beam = bm.BeamElements(cmesh.beam_nodes)
            nbe = self.beam.ne
            self.nb = 4 * (nbe + 1)
            clamped = np.array([0, 2, 3, 4 * nbe, 4 * nbe + 2, 4 * nbe + 3])
            beam_free = np.setdiff1d(np.arange(self.nb), clamped)
            self.S = _spine_map(self.beam, self.nV, x, y, in_b)
        else:
            self.beam, self.nb, beam_free, self.S = None, 0, np.array([], int), None

        # --- reduced unknowns: [free velocities (component-major), pressures, free beam, extra]
        vfree = np.flatnonzero(~np.concatenate([dirichlet, dirichlet]))
        self.n_vel, self.n_beam = len(vfree), len(beam_free)
        self.n0 = n0 = self.n_vel + self.nP + self.n_beam
        n = self.n = n0 + (self.n_beam if wall_velocities else 0)
        self.v_slice = slice(n0, n) if wall_velocities else None
        self.vel_free, self.beam_free = vfree, beam_free
        red = -np.ones(2 * self.nV, int)
        red[vfree] = np.arange(self.n_vel)
        iface = np.concatenate([self.interface_nodes, self.nV + self.interface_nodes])
        self.iface_full, self.iface_red = iface, red[iface]
        self.p_slice = slice(self.n_vel, self.n_vel + self.nP)
        self.b_slice = slice(self.n_vel + self.nP, n0)
        self.bred = -np.ones(self.nb, int)
        self.bred[beam_free] = self.n_vel + self.nP + np.arange(self.n_beam)

        self.Pcol_b = sparse(beam_free, self.bred[beam_free], np.ones(self.n_beam), (self.nb, n))
        self.Prow_b = self.Pcol_b.T.tocsr()
        self.Pcol_mesh = (self.S @ self.Pcol_b).tocsr() if self.elastic else None
        plain = np.setdiff1d(vfree, iface)
        rows_v, cols_v, vals_v = [red[plain]], [plain], [np.ones(len(plain))]
        if self.elastic and load == "reaction":     # the wall nodes' momentum rows -> beam rows
            Srow = self.S[iface].tocoo()                              # = C on the beam nodes
            keep = self.bred[Srow.col] >= 0
            rows_v.append(self.bred[Srow.col[keep]]), cols_v.append(iface[Srow.row[keep]])
            vals_v.append(Srow.data[keep])
        self.Prow_v = sparse(np.concatenate(rows_v), np.concatenate(cols_v), np.concatenate(vals_v),
                             (n, 2 * self.nV))
        self.Pcol_v = sparse(vfree, red[vfree], np.ones(self.n_vel), (2 * self.nV, n))
        self.Pp_row = sparse(self.n_vel + np.arange(self.nP), np.arange(self.nP), np.ones(self.nP), (n, self.nP))

        # --- element sets: the moving elements touch a spine, the fixed ones never move
        moving = np.any(in_b[vdofs], axis=1) if self.elastic else np.zeros(len(vdofs), bool)
        self.sets = {}
        sc = self.scatter = Scatter(n)
        for name, sel in (("fixed", ~moving), ("moving", moving)):
            e = np.flatnonzero(sel)
            if len(e) == 0:
                continue
            vrows = np.stack([vdofs[e], vdofs[e] + self.nV], axis=-1).reshape(-1, 12)  # 2a + i
            Eu = vector_map(sp.identity(2 * self.nV), vrows, 2 * self.nV)
            self.sets[name] = dict(vdofs=vdofs[e], pdofs=pdofs[e], vrows=vrows, g0=g0[e], dx=V.dx[e],
                                   Eu=Eu, Tu=(self.Prow_v @ Eu).tocsr(),
                                   Tp=vector_map(self.Pp_row, pdofs[e], self.nP))
            sc.add_block("uu/" + name, vrows, vrows, self.Prow_v, self.Pcol_v)
            sc.add_block("up/" + name, vrows, pdofs[e], self.Prow_v, self.Pp_row.T)
            sc.add_block("pu/" + name, pdofs[e], vrows, self.Pp_row, self.Pcol_v)
            if name == "moving":
                sc.add_block("uD", vrows, vrows, self.Prow_v, self.Pcol_mesh)
                sc.add_block("pD", pdofs[e], vrows, self.Pp_row, self.Pcol_mesh)
        if self.elastic:
            bdofs = self.beam.dofs
            sc.add_block("bb", bdofs, bdofs, self.Prow_b, self.Pcol_b)
            self.Tb = vector_map(self.Prow_b, bdofs, self.nb)
            Id = sp.identity(n, format="csr")
            ir = self.iface_red[:, None]
            sc.add_block("ns_u", ir, ir, Id, Id)
            sc.add_block("ns_b", ir, iface[:, None], Id, self.Pcol_mesh)
        self.row_blocks = {"momentum": np.setdiff1d(red[plain], -1), "no-slip": self.iface_red,
                           "continuity": np.arange(self.n_vel, self.n_vel + self.nP),
                           "beam": np.arange(self.n_vel + self.nP, n0)}
        if not self.elastic:
            del self.row_blocks["no-slip"], self.row_blocks["beam"]
        if wall_velocities:
            self.row_blocks["wall velocity"] = np.arange(n0, n)

    # ------------------------------------------------------------------ state handling
    def split(self, U, Udot=None):
        """Full-space fields from reduced vectors: velocity (2, nV), pressure (nP), beam
        dofs (nb; empty for a rigid wall); with Udot also their time derivatives."""
        dt = np.result_type(U, float)
        u = self.u_inlet.astype(dt).ravel()
        u[self.vel_free] = U[:self.n_vel]
        q = np.zeros(self.nb, dt)
        q[self.beam_free] = U[self.b_slice]
        out = [u.reshape(2, self.nV), U[self.p_slice], q]
        if Udot is not None:
            dtd = np.result_type(Udot, float)
            ud = np.zeros(2 * self.nV, dtd)
            ud[self.vel_free] = Udot[:self.n_vel]
            qd = np.zeros(self.nb, dtd)
            qd[self.beam_free] = Udot[self.b_slice]
            out += [ud.reshape(2, self.nV), qd]
        return out

    def zero_state(self):
        """Rigid channel with the Poiseuille flow of unit flux and zero pressure: a
        starting guess (not a solution: the pressure is left to Newton)."""
        U = np.zeros(self.n)
        x, y = self.V.doflocs
        u = np.zeros((2, self.nV))
        u[0] = np.where(y < 1 + 1e-12, 6 * y * (1 - y), 0.0)
        u[:, self.interface_nodes] = 0.0
        U[:self.n_vel] = u.ravel()[self.vel_free]
        return U

    def poiseuille_state(self, re):
        """Rigid channel, Poiseuille velocity, pressure 12 (L + Ld - x)/Re."""
        U = self.zero_state()
        xp = self.Q.doflocs[0]
        U[self.p_slice] = 12 * (self.cmesh.L + self.cmesh.Ld - xp) / re
        return U
