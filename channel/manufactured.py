"""Manufactured solutions of the time-dependent fluid-beam system, for verification.

The exact solution (docs/MODEL.md's equations, not the code's weak form):
- beam: material point l at x_b(l, t) = (l + dx, 1 + dy) with
      dy = a sin^4(pi l / L) g(t),   dx = b sin^4(pi l / L) cos(pi l / L) g(t),
  clamped ends hold (dx = dy = dy' = 0 at l = 0, L); the fourth power makes the exact fields
  C^3 across the rigid/elastic junctions x = 0, L, so the stress has no jump there (a jump
  would be a line source that an element-wise forcing misses);
- fluid: a stream function written in spine coordinates (xi, eta) of the exact beam,
  x = xi + eta dx(xi), y = eta (1 + dy(xi)) (identity in the rigid sections):
      Psi = P(xi, t) h1(eta) + s(xi, t) h2(eta),  h1 = 3 eta^2 - 2 eta^3,  h2 = eta^3 - eta^2,
  u = (dpsi/dy, -dpsi/dx): divergence free; u = 0 at y = 0 (Psi = Psi_eta = 0); on the beam
  Psi = P with dP/dl = V1 y_b' - V2 x_b' and Psi_eta = s = (x_b,eta, y_b,eta) . (-V2, V1), i.e.
  u = V = dx_b/dt at every material point; P = 1 upstream (the inlet profile 6 y (1 - y) at
  all times) and P = 1 - dA/dt(L) downstream (A: area swept by the wall); rigid walls u = 0;
  downstream also + B(x, t) h3(eta), h3 = eta^2 (1 - eta)^2, B ~ (x - L)^4: no flux, no slip,
  and a non-parallel outflow (du1/dx, u2 != 0 at the outlet, so both outlet conditions are
  tested in full);
- pressure: a smooth explicit p(x, y, t).
g(t) = 1 (steady) or ((1 - cos w t) / 2)^2, flat to third order at t = 0, so that the
discrete steady state at t = 0 is a consistent initial state of the DAE.

Forcing (added to the model's rows by subtracting a vector S(t), `ForcedDAE`):
- momentum rows: int_{Omega_h} f . v dx with f = du/dt + (u.grad)u - div sigma, on the
  model's quadrature and spine-mapped geometry (mesh displacement S q_I of the exact beam's
  Hermite interpolant q_I), plus the outlet load int (sigma n - [parallel] (1/Re)(grad u)^T n)
  . v ds of the exact solution; the rows of the beam's fluid nodes go to the beam rows
  through C^T, as in the model;
- beam rows: -int (dF/dl + lambda q) . N_k dl, the residual of docs/MODEL.md's strong beam
  equations (per law) with the exact fluid traction -sigma e2 and p_e, against the Hermite
  test functions N_k (it is the beam's virtual-work residual, derived independently of
  channel/beam.py);
- continuity and no-slip rows: none (div u = 0, u = dx_b/dt hold exactly).

The exact solution itself (sympy, cached) is in channel/manufactured_exact.py; its names are
re-exported here.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from skfem import ElementTriP2, FacetBasis, MeshTri

from channel.manufactured_exact import (ExactSolution, beam_terms, beam_alone, beam_displacement,  # noqa: F401
                                beam_source, fluid_fields, jets, pressure, spine_coordinates,
                                stress_traction)
from channel import fluid as fl
from channel.mesh import ChannelMesh, channel_mesh


def beam_dofs(sol: ExactSolution, model, t, derivative=0):
    """Full Hermite dof vector (nb) of the exact beam (its interpolant) or of its time
    derivative (derivative="t")."""
    l = model.beam.nodes
    q = np.zeros(model.nb)
    dt = 1 if derivative == "t" else 0
    v, v1 = beam_displacement(sol, l, t, 0, dt), beam_displacement(sol, l, t, 1, dt)
    q[0::4], q[1::4], q[2::4], q[3::4] = v[0], v1[0], v[1], v1[1]
    return q


# ------------------------------------------------------------------ the model's geometry
class Quadrature:
    """Quadrature points of every element of the model's fluid mesh, mapped by the spine
    map of beam dofs q: physical points, weights W = J dX, physical P2 gradients."""

    def __init__(self, model, q):
        V = model.V
        self.vdofs = V.element_dofs.T                                     # (ne, 6)
        self.pdofs = model.Q.element_dofs.T
        g0 = np.stack([V.basis[a][0].grad for a in range(6)], axis=0).transpose(2, 3, 0, 1)
        D = (model.S @ q).reshape(2, model.nV)
        HD = np.stack([np.einsum("ea,eqaj->eqj", D[i][self.vdofs], g0) for i in (0, 1)], axis=-2)
        J, self.A, self.g = fl.geometry(HD, g0)
        self.W = V.dx * J
        Xq = V.mapping.F(V.X)                                              # (2, ne, nq)
        self.X = Xq
        self.x = Xq + np.array([D[i][self.vdofs] @ model.phi.T for i in (0, 1)])
        self.phi, self.psi = model.phi, model.psi


def momentum_row_map(model):
    """The model's map from full momentum rows (2 nV) to reduced rows: free rows stay, the
    rows of the beam's fluid nodes go to the beam rows through C^T (rebuilt here from the
    model's public attributes; tests check it against the model's own element maps)."""
    red = -np.ones(2 * model.nV, int)
    red[model.vel_free] = np.arange(model.n_vel)
    bred = -np.ones(model.nb, int)
    bred[model.beam_free] = model.n_vel + model.nP + np.arange(model.n_beam)
    iface = model.iface_full
    plain = np.setdiff1d(model.vel_free, iface)
    C = model.S[iface].tocoo()
    keep = bred[C.col] >= 0
    rows = np.concatenate([red[plain], bred[C.col[keep]]])
    cols = np.concatenate([plain, iface[C.row[keep]]])
    vals = np.concatenate([np.ones(len(plain)), C.data[keep]])
    return sp.csr_matrix((vals, (rows, cols)), shape=(model.n, 2 * model.nV))


def _outlet_kind(par):
    return getattr(par, "outlet", "traction-free")


class Forcing:
    """S(t) on the reduced rows of `model` for the exact solution `sol` at parameters par."""

    def __init__(self, model, par, sol: ExactSolution):
        self.model, self.par, self.sol = model, par, sol
        self.rows = momentum_row_map(model)
        m = model.cmesh.mesh
        facets = m.facets_satisfying(lambda x: np.abs(x[0] - sol.x_out) < 1e-9)
        self.outlet = FacetBasis(m, ElementTriP2(), facets=facets, intorder=6)
        if abs(model.cmesh.L + model.cmesh.Ld - sol.x_out) > 1e-12 or model.cmesh.Lu != sol.Lu:
            raise ValueError("the exact solution's geometry (Lu, L, Ld) differs from the mesh's")

    def __call__(self, t):
        model, sol, par = self.model, self.sol, self.par
        full = np.zeros(2 * model.nV)
        # volume source on the spine-mapped mesh of the exact beam's interpolant
        quad = Quadrature(model, beam_dofs(sol, model, t))
        xi, eta = spine_coordinates(sol, quad.x[0], quad.x[1], t, quad.X[0])
        _, _, transport, viscous = fluid_fields(sol, xi, eta, t)
        _, gp = pressure(sol, quad.x[0], quad.x[1], t)
        f = transport - viscous / par.re + gp                               # (2, ne, nq)
        for i in (0, 1):
            local = np.einsum("eq,qa->ea", quad.W * f[i], quad.phi)
            np.add.at(full, i * model.nV + quad.vdofs, local)
        full += self.outlet_load(t)
        S = self.rows @ full
        S[model.b_slice] += self.beam_source(t)[model.beam_free]
        return S

    def traction(self, xi, eta, x, y, t, normal):
        return stress_traction(self.sol, self.par, xi, eta, x, y, t, normal)

    def outlet_load(self, t):
        fb = self.outlet
        x, y = np.asarray(fb.global_coordinates())
        tr, G, _ = self.traction(x, y, x, y, t, (1.0, 0.0))
        kind = _outlet_kind(self.par)
        if kind == "parallel":
            tr = tr - np.array([G[0, 0], G[0, 1]]) / self.par.re             # (grad u)^T e_x
        elif kind != "traction-free":
            raise ValueError(f"unknown outlet {kind!r}")
        out = np.zeros(2 * self.model.nV)
        dofs = fb.element_dofs.T                                            # (nf, 6)
        for i in (0, 1):
            local = np.stack([np.sum(tr[i] * np.asarray(fb.basis[a][0]) * fb.dx, axis=1)
                              for a in range(6)], axis=1)
            np.add.at(out, i * self.model.nV + dofs, local)
        return out

    def beam_source(self, t):
        """-int (dF/dl + lambda q) . N_k dl (full beam dofs), docs/MODEL.md's strong equations."""
        return beam_source(self.model.beam, self.par, self.sol, t)


class ForcedDAE:
    """residual(U, Udot) = model.residual(U, Udot, par) - S(t), for solvers.timestep.integrate
    (its at_time hook sets t before each step)."""

    def __init__(self, model, par, sol: ExactSolution):
        self.model, self.par = model, par
        self.forcing = Forcing(model, par, sol)
        self.at_time(0.0)

    def at_time(self, t):
        self.t, self.S = t, self.forcing(t)

    def residual(self, U, Udot, p=None):
        return self.model.residual(U, Udot, self.par) - self.S

    def jacobian(self, U, Udot, p=None):
        return self.model.jacobian(U, Udot, self.par)

    def mass(self, U, p=None):
        return self.model.mass(U)

    def iteration_matrix(self, U, Udot, p, c):
        m = self.model
        return m.scatter.matrix(m.jacobian_data(U, Udot, self.par) + c * m.mass_data(U))


# ------------------------------------------------------------------ exact vectors and errors
def exact_state(model, sol: ExactSolution, t):
    """The exact solution sampled in the reduced unknowns: velocities at the nodes of the
    mesh mapped by the exact beam's interpolant, the beam-node velocities C dq/dt, pressures
    at the P1 nodes, the beam's Hermite dofs."""
    q = beam_dofs(sol, model, t)
    D = (model.S @ q).reshape(2, model.nV)
    X = model.V.doflocs
    x = X + D
    xi, eta = spine_coordinates(sol, x[0], x[1], t, X[0])
    u, _, _, _ = fluid_fields(sol, xi, eta, t)
    u = u.ravel()
    u[model.iface_full] = model.S[model.iface_full] @ beam_dofs(sol, model, t, "t")
    U = np.zeros(model.n)
    U[:model.n_vel] = u[model.vel_free]
    xp = model.Q.doflocs + D[:, :model.nP]          # P1 nodes are the first P2 nodes (vertices)
    U[model.p_slice] = pressure(sol, xp[0], xp[1], t)[0]
    U[model.b_slice] = q[model.beam_free]
    return U


def errors(model, sol: ExactSolution, U, t, x_range=None):
    """Errors of the discrete state U against the exact solution at time t, on the discrete
    geometry: velocity L2 and H1 (seminorm), pressure L2 (quadrature of the model), the
    beam displacement at the beam nodes (max over nodes and components, "beam") and in L2
    over the beam's Gauss points ("beam_L2").  x_range = (x0, x1): fluid errors only over
    the elements whose reference centroid lies in x0 < x < x1."""
    u, p, q = model.split(U)
    quad = Quadrature(model, q)
    xi, eta = spine_coordinates(sol, quad.x[0], quad.x[1], t, quad.X[0])
    ue, Ge, _, _ = fluid_fields(sol, xi, eta, t)
    pe, _ = pressure(sol, quad.x[0], quad.x[1], t)
    uh = np.array([u[i][quad.vdofs] @ quad.phi.T for i in (0, 1)])
    Gh = np.array([[np.einsum("ea,eqa->eq", u[i][quad.vdofs], quad.g[..., j]) for j in (0, 1)] for i in (0, 1)])
    ph = p[quad.pdofs] @ quad.psi.T
    W = quad.W
    if x_range is not None:
        xc = quad.X[0].mean(axis=1)
        W = W * ((xc > x_range[0]) & (xc < x_range[1]))[:, None]
    l2 = lambda e: float(np.sqrt(np.sum(W * e)))
    qe = beam_dofs(sol, model, t)
    el = model.beam
    l = el.nodes[:-1, None] + el.s[None, :] * el.h[:, None]
    ql = q[el.dofs]
    dh = np.array([np.einsum("eqk,ek->eq", el.N, ql[:, cols]) for cols in ([0, 1, 4, 5], [2, 3, 6, 7])])
    return {"u_L2": l2(((uh - ue) ** 2).sum(axis=0)),
            "u_H1": l2(((Gh - Ge) ** 2).sum(axis=(0, 1))),
            "p_L2": l2((ph - pe) ** 2),
            "beam": float(max(np.max(np.abs(q[0::4] - qe[0::4])), np.max(np.abs(q[2::4] - qe[2::4])))),
            "beam_L2": float(np.sqrt(np.sum(el.w * ((dh - beam_displacement(sol, l, t)) ** 2).sum(axis=0))))}


def orders(values, sizes):
    """Observed orders log(e_k / e_k+1) / log(h_k / h_k+1)."""
    v, h = np.asarray(values, float), np.asarray(sizes, float)
    return np.log(v[:-1] / v[1:]) / np.log(h[:-1] / h[1:])


def uniform_channel_mesh(n, Lu=1.0, L=1.0, Ld=1.0):
    """The production channel mesh topology (channel.mesh.channel_mesh with counts
    n (Lu, L, Ld, 1)) with uniformly spaced grid lines, spacing 1/n: a geometrically
    similar refinement family (the production grading changes its growth with the counts)."""
    counts = tuple(int(round(n * c)) for c in (Lu, L, Ld, 1.0))
    cm = channel_mesh(counts=counts, Lu=Lu, L=L, Ld=Ld)
    xs = np.concatenate([np.linspace(-Lu, 0, counts[0] + 1), np.linspace(0, L, counts[1] + 1)[1:],
                         np.linspace(L, L + Ld, counts[2] + 1)[1:]])
    ys = np.linspace(0.0, 1.0, counts[3] + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    mesh = MeshTri(np.vstack([X.ravel(), Y.ravel()]), cm.mesh.t)
    return ChannelMesh(f"uniform{n}", mesh, xs, ys, Lu, L, Ld)
