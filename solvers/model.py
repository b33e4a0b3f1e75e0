"""The discrete fluid-beam system R(U, Udot; params) = B(U) Udot + F(U; params).

Unknowns U = (free fluid velocities, pressures, free beam dofs):
- Taylor-Hood P2/P1 fluid on the fixed reference mesh, ALE form through the spine map
  (solvers/fluid.py); Dirichlet velocities (inlet profile, rigid walls) are removed;
- cubic Hermite beam displacements (solvers/beam.py), clamped dofs removed;
- the fluid velocities on the beam stay unknowns: their rows are the no-slip conditions
  u - C dq/dt = 0 (C: beam dofs -> displacement at the fluid nodes of the beam), and their
  momentum rows, i.e. the fluid reaction, are added to the beam rows through C^T.  That is
  the consistent fluid load, and it carries the added mass into B.  load="pointwise" (a study
  variant) drops those momentum rows and loads the beam with the traction of the beam-side
  fluid elements at its Gauss points instead (solvers/wall.py, PointwiseTraction; no added
  mass term in B; the energy budget's consistent forms assume the reaction load).

The mesh displacement is D = S q (S: beam dofs -> every node of section B, eta times the
displacement of its spine's beam point), the mesh velocity w = S dq/dt.

Everything maps element arrays into one fixed sparse pattern (solvers/assembly.py), so
J = dR/dU, B = dR/dUdot and J + c B share it.  Arguments may be complex (complex-step
second derivatives, `second_derivative`).
"""
from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import BilinearForm, CellBasis, ElementTriP1, ElementTriP2, FacetBasis, asm

from . import beam as bm
from . import fluid as fl
from .assembly import Scatter
from .mesh import ChannelMesh
from .wall import PointwiseTraction, WallEffects

LAWS = ("new", "old")
LOADS = ("reaction", "pointwise")
OUTLETS = ("parallel", "traction-free")


@dataclass(frozen=True)
class ModelParameters:
    """Dimensionless parameters of MODEL.md (defaults of the reference results)."""
    re: float = 200.0          # Reynolds number
    c_lambda: float = 1600.0   # extensional stiffness
    p_e: float = 1.95          # external pressure
    T: float = 0.0             # axial pre-tension
    h: float = 0.01            # beam thickness (sets c_kappa = h^2/12 c_lambda)
    c_kappa: float | None = None   # bending stiffness; None: h^2/12 c_lambda
    law: str = "new"           # constitutive law, "new" or "old"
    outlet: str = "parallel"   # outlet condition, "parallel" or "traction-free" (MODEL.md)
    wall_mass: float = 0.0     # wall inertia m per unit reference length (rho D); > 0 needs
                               # a model built with wall_inertia=True (MODEL.md)
    wall_damping: float = 0.0  # external viscous wall damping c_d per unit reference length

    @property
    def ck(self):
        return self.h ** 2 / 12 * self.c_lambda if self.c_kappa is None else self.c_kappa

    @property
    def dck_dclambda(self):
        """d c_kappa / d c_lambda (c_kappa follows c_lambda unless given explicitly)."""
        return self.h ** 2 / 12 if self.c_kappa is None else 0.0

    def replace(self, **kw):
        return dataclasses.replace(self, **kw)

    def as_dict(self):
        d = dataclasses.asdict(self)
        d["c_kappa"] = self.ck
        return d


def _timed(method):
    """Accumulate the wall time of an assembly method in model.stats["assembly_seconds"]."""
    @functools.wraps(method)
    def wrapper(self, *args, **kw):
        t = time.perf_counter()
        try:
            return method(self, *args, **kw)
        finally:
            self.stats["assembly_seconds"] += time.perf_counter() - t
            self.stats["assemblies"] += 1
    return wrapper


def _parallel_outlet(par):
    if par.outlet not in OUTLETS:
        raise ValueError(f"outlet must be one of {', '.join(OUTLETS)} (got {par.outlet!r})")
    return par.outlet == "parallel"


def _sparse(rows, cols, vals, shape):
    return sp.csr_matrix((vals, (rows, cols)), shape=shape)


class FluidBeamModel:
    """Residual, Jacobians and mass matrix of the channel on a reference mesh."""

    def __init__(self, cmesh: ChannelMesh, intorder=5, wall_inertia=False, load="reaction"):
        """wall_inertia=True appends the beam-velocity unknowns v (one per free beam dof) at
        the end of U, with rows v - dq/dt = 0, so that a wall mass m > 0 can be used
        (MODEL.md, "Optional wall effects"); without it U, J and B are those of the massless
        wall.  Wall damping needs no extra unknowns.  load: the fluid load on the beam,
        "reaction" (default, consistent) or "pointwise" (module notes)."""
        if load not in LOADS:
            raise ValueError(f"load must be one of {', '.join(LOADS)} (got {load!r})")
        self.load = load
        self.cmesh = cmesh
        self.stats = {"assembly_seconds": 0.0, "assemblies": 0}
        self._state_cache = None
        m, L, Lu = cmesh.mesh, cmesh.L, cmesh.Lu
        V = CellBasis(m, ElementTriP2(), intorder=intorder)
        Q = CellBasis(m, ElementTriP1(), quadrature=V.quadrature)
        self.V, self.Q = V, Q
        self.nV, self.nP = V.N, Q.N
        self.phi = np.array([np.asarray(V.basis[a][0])[0] for a in range(6)]).T      # (nq, 6)
        self.psi = np.array([np.asarray(Q.basis[c][0])[0] for c in range(3)]).T      # (nq, 3)
        g0 = np.stack([V.basis[a][0].grad for a in range(6)], axis=0)          # (6, 2, ne, nq)
        g0 = g0.transpose(2, 3, 0, 1)                                          # (ne, nq, 6, 2)
        vdofs, pdofs = V.element_dofs.T, Q.element_dofs.T                      # (ne, 6), (ne, 3)

        # --- classification of the velocity nodes
        x, y = V.doflocs
        tol = 1e-9
        top = y > 1 - tol
        in_b = (x > tol) & (x < L - tol)
        self.interface_nodes = np.flatnonzero(top & in_b)
        self.inlet_nodes = np.flatnonzero(x < -Lu + tol)
        dirichlet = (x < -Lu + tol) | (y < tol) | (top & ~in_b)
        self.u_inlet = np.zeros((2, self.nV))
        self.u_inlet[0, self.inlet_nodes] = 6 * y[self.inlet_nodes] * (1 - y[self.inlet_nodes])

        # --- beam, spines, S and C
        self.beam = bm.BeamElements(cmesh.beam_nodes)
        nbe = self.beam.ne
        self.nb = 4 * (nbe + 1)
        clamped = np.array([0, 2, 3, 4 * nbe, 4 * nbe + 2, 4 * nbe + 3])
        beam_free = np.setdiff1d(np.arange(self.nb), clamped)
        mids = 0.5 * (self.beam.nodes[1:] + self.beam.nodes[:-1])
        bx = np.concatenate([self.beam.nodes, mids])                 # beam P2 points
        # C rows per beam P2 point: (point, beam dof, weight) for the x component
        crow, ccol, cval = [np.arange(nbe + 1)], [4 * np.arange(nbe + 1)], [np.ones(nbe + 1)]
        k = np.arange(nbe)
        for dof, wts in zip([4 * k, 4 * k + 1, 4 * k + 4, 4 * k + 5], bm.midpoint_weights(self.beam.h)):
            crow.append(nbe + 1 + k), ccol.append(dof), cval.append(wts * np.ones(nbe))
        crow, ccol, cval = map(np.concatenate, (crow, ccol, cval))
        order = np.argsort(bx)
        pos = np.searchsorted(bx[order], x[in_b])
        pos = np.clip(pos, 0, len(bx) - 1)
        spine_pt = order[pos]
        if np.max(np.abs(bx[spine_pt] - x[in_b])) > 1e-9:
            raise RuntimeError("mesh nodes of section B do not lie on beam spines")
        nodes_b = np.flatnonzero(in_b)
        eta = y[in_b]
        rows, cols, vals = [], [], []
        for comp in (0, 1):                                           # S: beam dofs -> mesh
            Cx = _sparse(crow, ccol + 2 * comp, cval, (len(bx), self.nb)).tocsr()
            Sc = (sp.diags(eta) @ Cx[spine_pt]).tocoo()
            rows.append(comp * self.nV + nodes_b[Sc.row]), cols.append(Sc.col), vals.append(Sc.data)
        self.S = _sparse(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                         (2 * self.nV, self.nb))

        # --- reduced unknowns: [free velocities (component-major), pressures, free beam]
        vfree = np.flatnonzero(~np.concatenate([dirichlet, dirichlet]))
        self.n_vel, self.n_beam = len(vfree), len(beam_free)
        n0 = self.n_vel + self.nP + self.n_beam
        self.wall = WallEffects(self.beam, beam_free, n0, wall_inertia)
        self.wall_inertia = self.wall.inertia
        n = self.n = self.wall.n
        self.vel_free, self.beam_free = vfree, beam_free
        red = -np.ones(2 * self.nV, int)
        red[vfree] = np.arange(self.n_vel)
        iface = np.concatenate([self.interface_nodes, self.nV + self.interface_nodes])
        self.iface_full, self.iface_red = iface, red[iface]
        self.p_slice = slice(self.n_vel, self.n_vel + self.nP)
        self.b_slice = slice(self.n_vel + self.nP, n0)
        self.v_slice = self.wall.v_slice            # wall velocities (wall_inertia only)
        bred = -np.ones(self.nb, int)
        bred[beam_free] = self.n_vel + self.nP + np.arange(self.n_beam)

        Pcol_b = _sparse(beam_free, bred[beam_free], np.ones(self.n_beam), (self.nb, n))
        self.Pcol_mesh = (self.S @ Pcol_b).tocsr()
        plain = np.setdiff1d(vfree, iface)
        Srow = self.S[iface].tocoo()                                  # = C on the beam nodes
        keep = bred[Srow.col] >= 0
        if load == "pointwise":                     # the wall nodes' momentum rows are dropped
            keep[:] = False
        Prow_v = _sparse(np.concatenate([red[plain], bred[Srow.col[keep]]]),
                         np.concatenate([plain, iface[Srow.row[keep]]]),
                         np.concatenate([np.ones(len(plain)), Srow.data[keep]]), (n, 2 * self.nV))
        Pcol_v = _sparse(vfree, red[vfree], np.ones(self.n_vel), (2 * self.nV, n))
        Pp_row = _sparse(self.n_vel + np.arange(self.nP), np.arange(self.nP), np.ones(self.nP), (n, self.nP))
        Prow_b = Pcol_b.T.tocsr()
        Id = sp.identity(n, format="csr")

        # --- element sets: the moving elements touch a spine, the fixed ones never move
        moving = np.any(in_b[vdofs], axis=1)
        self.sets = {}
        sc = Scatter(n)
        for name, sel in (("fixed", ~moving), ("moving", moving)):
            e = np.flatnonzero(sel)
            vrows = np.stack([vdofs[e], vdofs[e] + self.nV], axis=-1).reshape(-1, 12)  # 2a + i
            self.sets[name] = dict(vdofs=vdofs[e], pdofs=pdofs[e], vrows=vrows,
                                   g0=g0[e], dx=V.dx[e])
            sc.add_block("uu/" + name, vrows, vrows, Prow_v, Pcol_v)
            sc.add_block("up/" + name, vrows, pdofs[e], Prow_v, Pp_row.T)
            sc.add_block("pu/" + name, pdofs[e], vrows, Pp_row, Pcol_v)
            if name == "moving":
                sc.add_block("uD", vrows, vrows, Prow_v, self.Pcol_mesh)
                sc.add_block("pD", pdofs[e], vrows, Pp_row, self.Pcol_mesh)
            self.sets[name]["Eu"] = self._vector_map(sp.identity(2 * self.nV), vrows, 2 * self.nV)
            self.sets[name]["Tu"] = (Prow_v @ self.sets[name]["Eu"]).tocsr()
            self.sets[name]["Tp"] = self._vector_map(Pp_row, pdofs[e], self.nP)
        bdofs = self.beam.dofs
        sc.add_block("bb", bdofs, bdofs, Prow_b, Pcol_b)
        self.Tb = self._vector_map(Prow_b, bdofs, self.nb)
        ir = self.iface_red[:, None]
        sc.add_block("ns_u", ir, ir, Id, Id)
        sc.add_block("ns_b", ir, iface[:, None], Id, self.Pcol_mesh)
        self.wall.add_blocks(sc, bred, Prow_b)
        self.traction = None
        if load == "pointwise":
            self.traction = PointwiseTraction(m, self.beam, (0.0, L))
            self.traction.add_blocks(sc, self.nV, Prow_b, Pcol_v, Pp_row.T, self.Pcol_mesh)
        sc.finalize()
        self.scatter = sc
        self._constant_data = {}
        self.outlet_matrix = self._outlet_matrix(Prow_v)
        ko = (self.outlet_matrix @ Pcol_v).tocoo()
        self.outlet_data = np.zeros(sc.nnz)          # -K_out on the pattern (per unit 1/Re)
        np.add.at(self.outlet_data, sc.position(ko.row, ko.col), -ko.data)
        self.row_blocks = {"momentum": np.setdiff1d(red[plain], -1),
                           "no-slip": self.iface_red,
                           "continuity": np.arange(self.n_vel, self.n_vel + self.nP),
                           "beam": np.arange(self.n_vel + self.nP, n0)}
        if self.wall_inertia:
            self.row_blocks["wall velocity"] = np.arange(n0, n)

    def _outlet_matrix(self, Prow_v):
        """K_out (reduced rows x full velocity): int_outlet ((grad u)^T n) . v ds with n = e_x,
        i.e. rows v1 get du1/dx, rows v2 get du1/dy.  The "parallel" outlet adds -(1/Re) K_out u
        to the momentum rows (MODEL.md): the symmetric-stress form's natural condition
        sigma n = 0 becomes (-p I + (1/Re) grad u) n = 0, which every Poiseuille flow with zero
        outlet pressure satisfies.  Section C never moves, so K_out is constant."""
        m, x_out = self.cmesh.mesh, self.cmesh.L + self.cmesh.Ld
        facets = m.facets_satisfying(lambda x: np.abs(x[0] - x_out) < 1e-9)
        fb = FacetBasis(m, ElementTriP2(), facets=facets, intorder=4)
        dx_form = BilinearForm(lambda u, v, w: u.grad[0] * v)
        dy_form = BilinearForm(lambda u, v, w: u.grad[1] * v)
        Kx, Ky = asm(dx_form, fb), asm(dy_form, fb)
        Z = sp.csr_matrix((self.nV, self.nV))
        self.outlet_full = sp.bmat([[Kx, Z], [Ky, Z]], format="csr")   # rows (v1, v2), cols (u1, u2)
        return (Prow_v @ self.outlet_full).tocsr()

    def _outlet_term(self, u, par):
        """-K_out u (per unit 1/Re) for the parallel outlet, None for the traction-free one."""
        return -(self.outlet_matrix @ u.ravel()) if _parallel_outlet(par) else None

    @staticmethod
    def _vector_map(Prow, rows, n_full):
        """Sparse map from element-local residual entries (ne * nloc) to reduced rows."""
        E = _sparse(rows.ravel(), np.arange(rows.size), np.ones(rows.size), (n_full, rows.size))
        return (Prow @ E).tocsr()

    # ------------------------------------------------------------------ state handling
    def split(self, U, Udot=None):
        """Full-space fields from reduced vectors: velocity (2, nV), pressure (nP), beam
        dofs (nb); with Udot also their time derivatives."""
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

    def _fluid_states(self, U, Udot, geometry=None):
        """Fields at the quadrature points; the last evaluation is cached because Newton asks
        for the Jacobian at the point where the line search just evaluated the residual.
        geometry: a state whose beam dofs set the mesh displacement D = S q (None: U's own);
        the fluid equations are then posed on that frozen domain (the lagged-geometry time
        discretisation of benchmarks/time_discretisation.py)."""
        key = (U.dtype.str, hash(U.tobytes()), None if Udot is None else (Udot.dtype.str, hash(Udot.tobytes())),
               None if geometry is None else hash(np.asarray(geometry).tobytes()))
        if self._state_cache is not None and self._state_cache[0] == key:
            return self._state_cache[1]
        out = self._compute_fluid_states(U, Udot, geometry)
        self._state_cache = (key, out)
        return out

    def _compute_fluid_states(self, U, Udot, geometry=None):
        u, p, q, *rest = self.split(U, Udot)
        if Udot is None:
            udot, qdot = np.zeros_like(u), np.zeros_like(q)
        else:
            udot, qdot = rest
        D = (self.S @ (q if geometry is None else self.split(geometry)[2])).reshape(2, self.nV)
        w = (self.S @ qdot).reshape(2, self.nV)
        states = {}
        for name, st in self.sets.items():
            vd, g0 = st["vdofs"], st["g0"]
            u_q = np.stack([fl.interpolate(u[i], vd, self.phi) for i in (0, 1)], axis=-1)
            Gu = np.stack([np.einsum("ea,eqaj->eqj", u[i][vd], g0) for i in (0, 1)], axis=-2)
            ud_q = np.stack([fl.interpolate(udot[i], vd, self.phi) for i in (0, 1)], axis=-1)
            p_q = fl.interpolate(p, st["pdofs"], self.psi)
            if name == "moving":
                HD = np.stack([np.einsum("ea,eqaj->eqj", D[i][vd], g0) for i in (0, 1)], axis=-2)
                w_q = np.stack([fl.interpolate(w[i], vd, self.phi) for i in (0, 1)], axis=-1)
                states[name] = fl.FluidState(self.phi, self.psi, st["dx"], g0, u_q, Gu, p_q, ud_q, HD, w_q)
            else:
                states[name] = fl.FluidState(self.phi, self.psi, st["dx"], g0, u_q, Gu, p_q, ud_q)
        return states, u, q, qdot

    # ------------------------------------------------------------------ residual
    @_timed
    def residual(self, U, par: ModelParameters, Udot=None, parts=False, geometry=None):
        """R(U, Udot; par) (Udot = None means the steady residual F(U)).  With parts=True
        also returns the pieces needed by parameter derivatives and energy budgets.
        geometry: frozen mesh (see _fluid_states; None: the default, U's own)."""
        states, u, q, qdot = self._fluid_states(U, Udot, geometry)
        inv_re = 1.0 / par.re
        R = np.zeros(self.n, dtype=np.result_type(U, Udot if Udot is not None else 0.0, float))
        visc = np.zeros_like(R)
        for name, s in states.items():
            st = self.sets[name]
            r_tp, r_visc = fl.momentum_residual(s)
            R += st["Tu"] @ (r_tp + inv_re * r_visc).reshape(-1)
            visc += st["Tu"] @ r_visc.reshape(-1)
            R += st["Tp"] @ fl.continuity_residual(s).reshape(-1)
        outlet = self._outlet_term(u, par)
        if outlet is not None:
            R += inv_re * outlet
            visc += outlet
        if self.traction is not None:
            geo = q if geometry is None else self.split(geometry)[2]
            lp, lv = self.traction.loads(u, U[self.p_slice], (self.S @ geo).reshape(2, self.nV))
            R += self.Tb @ (lp + inv_re * lv).reshape(-1)
            visc += self.Tb @ lv.reshape(-1)
        fb = self._beam_forces(q, par, jacobian=False)
        R += self.Tb @ (par.T * fb["T"] + par.c_lambda * fb["lam"] + par.ck * fb["kap"]
                        + par.p_e * fb["pe"]).reshape(-1)
        # no-slip rows on the beam: u - C dq/dt
        R[self.iface_red] += u.ravel()[self.iface_full] - self.S[self.iface_full] @ qdot
        wall = self.wall.loads(U, Udot, par, qdot, self.Tb)
        if wall is not None:
            R += wall
        if parts:
            return R, dict(visc=visc, beam=fb)
        return R

    @_timed
    def full_momentum_residual(self, U, par: ModelParameters, Udot=None):
        """The momentum residual at every velocity node (2 nV), Dirichlet ones included:
        at the inlet it is the reaction, whose work on the inlet profile is the consistent
        driving power."""
        states, u, *_ = self._fluid_states(U, Udot)
        out = np.zeros(2 * self.nV)
        for name, s in states.items():
            r_tp, r_visc = fl.momentum_residual(s)
            out += self.sets[name]["Eu"] @ (r_tp + r_visc / par.re).reshape(-1)
        if _parallel_outlet(par):
            out -= (self.outlet_full @ u.ravel()) / par.re
        return out

    def outlet_work(self, U, par: ModelParameters):
        """Rate of work of the outlet traction on the flow, (1/Re) int ((grad u)^T n) . u ds
        for the parallel outlet (zero for parallel outflow), 0 for the traction-free one."""
        if not _parallel_outlet(par):
            return 0.0
        u = self.split(U)[0].ravel()
        return float(u @ (self.outlet_full @ u)) / par.re

    def _beam_forces(self, q, par, jacobian):
        ql = q[self.beam.dofs]
        out = bm.internal_forces(self.beam, ql, par.law, jacobian)
        pe = bm.pressure_load(self.beam, ql, jacobian)
        if jacobian:
            f, K = out
            f["pe"], K["pe"] = pe
            return f, K
        out["pe"] = pe
        return out

    def dparam(self, U, par: ModelParameters, name, Udot=None):
        """dR/d(name) for name in re, c_lambda, p_e, T, wall_mass, wall_damping."""
        if name in ("wall_mass", "wall_damping"):
            self.wall.check(par)
            qdot = self.split(U, np.zeros(self.n) if Udot is None else Udot)[4]
            return self.wall.dparam(name, Udot, qdot, self.Tb)
        R, parts = self.residual(U, par, Udot, parts=True)
        fb = parts["beam"]
        if name == "re":
            return -parts["visc"] / par.re ** 2
        if name == "c_lambda":
            return self.Tb @ (fb["lam"] + par.dck_dclambda * fb["kap"]).reshape(-1)
        if name == "p_e":
            return self.Tb @ fb["pe"].reshape(-1)
        if name == "T":
            return self.Tb @ fb["T"].reshape(-1)
        raise ValueError(f"unknown parameter {name!r}; choose re, c_lambda, p_e, T, wall_mass "
                         "or wall_damping")

    # ------------------------------------------------------------------ matrices
    def jacobian(self, U, par: ModelParameters, Udot=None, geometry=None):
        """dR/dU (steady part and, with Udot, the derivative of B(U) Udot); with a frozen
        geometry, without the mesh-displacement blocks (D does not depend on U then)."""
        return self.scatter.matrix(self.jacobian_data(U, par, Udot, geometry))

    @_timed
    def jacobian_data(self, U, par, Udot=None, geometry=None):
        """Data array of dR/dU on the shared pattern."""
        states, u, q, qdot = self._fluid_states(U, Udot, geometry)
        inv_re = 1.0 / par.re
        const = self._fixed_constants()
        blocks = {"uu/fixed": fl.convection_jacobian(states["fixed"]).reshape(-1, 12, 12)}
        s = states["moving"]
        blocks["uu/moving"] = (fl.convection_jacobian(s) + inv_re * fl.viscous_jacobian(s)).reshape(-1, 12, 12)
        Kup = fl.pressure_gradient_jacobian(s).reshape(-1, 12, 3)
        blocks["up/moving"], blocks["pu/moving"] = Kup, Kup.transpose(0, 2, 1)
        if geometry is None:
            Km, Kmv, Kp = fl.mesh_jacobians(s)
            blocks["uD"] = (Km + inv_re * Kmv).reshape(-1, 12, 12)
            blocks["pD"] = Kp.reshape(-1, 3, 12)
        _, Kb = self._beam_forces(q, par, jacobian=True)
        blocks["bb"] = par.T * Kb["T"] + par.c_lambda * Kb["lam"] + par.ck * Kb["kap"] + par.p_e * Kb["pe"]
        blocks["ns_u"] = np.ones((len(self.iface_red), 1, 1))
        blocks.update(self.wall.jacobian_blocks())
        if self.traction is not None:
            geo = q if geometry is None else self.split(geometry)[2]
            blocks.update(self.traction.jacobian_blocks(u, U[self.p_slice], (self.S @ geo).reshape(2, self.nV),
                                                        inv_re, frozen_geometry=geometry is not None))
        visc = const["visc"] + self.outlet_data if _parallel_outlet(par) else const["visc"]
        return self.scatter.data(blocks) + inv_re * visc + const["pressure"]

    def _fixed_constants(self):
        """Contributions of the fixed elements that no state changes (sections A and C do
        not move): viscous (per unit 1/Re), pressure-divergence and mass blocks."""
        if not self._constant_data:
            st = self.sets["fixed"]
            ne, nq = st["dx"].shape
            z2, z22, z = np.zeros((ne, nq, 2)), np.zeros((ne, nq, 2, 2)), np.zeros((ne, nq))
            s = fl.FluidState(self.phi, self.psi, st["dx"], st["g0"], z2, z22, z, z2)
            Kup = fl.pressure_gradient_jacobian(s).reshape(-1, 12, 3)
            self._constant_data = {
                "visc": self.scatter.data({"uu/fixed": fl.viscous_jacobian(s).reshape(-1, 12, 12)}),
                "pressure": self.scatter.data({"up/fixed": Kup, "pu/fixed": Kup.transpose(0, 2, 1)}),
                "mass": self.scatter.data({"uu/fixed": fl.mass_matrices(s)[0].reshape(-1, 12, 12)})}
        return self._constant_data

    def mass(self, U, par: ModelParameters = None, geometry=None):
        """B(U) = dR/dUdot: fluid mass, ALE mesh-velocity coupling, added mass in the beam
        rows, and -C in the no-slip rows; with par, also the wall terms c_d M_b (q columns)
        and m M_b (v columns) of the beam rows.  With wall_inertia, -I in the v rows."""
        return self.scatter.matrix(self.mass_data(U, par, geometry))

    @_timed
    def mass_data(self, U, par: ModelParameters = None, geometry=None):
        states, *_ = self._fluid_states(U, None, geometry)
        Muu, Muw = fl.mass_matrices(states["moving"])
        blocks = {"uu/moving": Muu.reshape(-1, 12, 12), "uD": Muw.reshape(-1, 12, 12),
                  "ns_b": -np.ones((len(self.iface_red), 1, 1))}
        blocks.update(self.wall.mass_blocks(par))
        return self.scatter.data(blocks) + self._fixed_constants()["mass"]
