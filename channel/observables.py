"""Observables and the energy budget of a state (docs/MODEL.md, "Observables" and "Energy budget").

Observables: y_min, y_max (exact extremes of the cubic Hermite wall), p_mid (fluid
pressure at the beam's material midpoint: a mesh vertex that moves with it), the pressure
at (-Lu, 1), and at the two ends of the beam.

Energy rates, all per unit depth:
  P   published form  -[int p u1 dy]_inlet^outlet
  P_r consistent form  the inlet reaction: the discrete momentum residual at the inlet dofs
      times the prescribed velocity (the rate of work of the inlet traction on the discrete
      solution); with the volume form of F it closes the steady budget to solver tolerance:
      P_r + F_vol = D exactly for a discrete steady state.
  F   boundary form  -[int |u|^2/2 u1 dy],   F_vol  volume form  -int (u . grad u) . u dA
  D   (1/Re) int (grad u + grad u^T) : grad u dA
  W_outlet  work rate of the outlet traction: (1/Re) int ((grad u)^T e_x) . u dy with the
      parallel outlet (zero for parallel outflow), 0 with the traction-free one; the
      consistent steady budget is P_r + F_vol + W_outlet = D.
"""
from __future__ import annotations

import numpy as np
from skfem import FacetBasis, ElementTriP1, ElementTriP2

from .beam import hermite, internal_forces, pressure_load, stored_energies


class Observer:
    """Precomputed evaluation points and boundary quadratures for one model."""

    def __init__(self, model):
        self.model = model
        cm = model.cmesh
        xp, yp = model.Q.doflocs

        def vertex(x, y):
            d = np.hypot(xp - x, yp - y)
            k = int(np.argmin(d))
            if d[k] > 1e-9:
                raise RuntimeError(f"no pressure node at ({x}, {y})")
            return k

        self.p_nodes = {"p_mid": vertex(cm.L / 2, 1.0), "p_upstream": vertex(-cm.Lu, 1.0),
                        "p_beam_start": vertex(0.0, 1.0), "p_beam_end": vertex(cm.L, 1.0)}
        m = cm.mesh
        x_out = cm.L + cm.Ld
        self.sections = {}
        for name, xval, sign in (("inlet", -cm.Lu, 1.0), ("outlet", x_out, -1.0)):
            facets = m.facets_satisfying(lambda x, xv=xval: np.abs(x[0] - xv) < 1e-9)
            fbV = FacetBasis(m, ElementTriP2(), facets=facets, intorder=6)
            fbQ = FacetBasis(m, ElementTriP1(), facets=facets, quadrature=fbV.quadrature)
            self.sections[name] = (fbV, fbQ, sign)

    def observables(self, U):
        """y_min, y_max, p_mid, p_upstream, p_beam_start, p_beam_end (floats)."""
        model = self.model
        _, p, q = model.split(U)
        out = dict(zip(("y_min", "y_max"), wall_extremes(model.beam, q) if model.elastic else (1.0, 1.0)))
        out.update({k: float(p[i]) for k, i in self.p_nodes.items()})
        return out

    def _section_integrals(self, u, p):
        """int p u1 dy and int |u|^2/2 u1 dy on inlet and outlet (fixed sections)."""
        res = {}
        for name, (fbV, fbQ, _) in self.sections.items():
            u1 = np.asarray(fbV.interpolate(u[0]))
            u2 = np.asarray(fbV.interpolate(u[1]))
            pq = np.asarray(fbQ.interpolate(p))
            dy = fbV.dx
            res[name] = (float(np.sum(pq * u1 * dy)), float(np.sum(0.5 * (u1**2 + u2**2) * u1 * dy)))
        return res

    def energies(self, U, par):
        """Stored energies of a state: kinetic E_K = int |u|^2/2 dA over the deformed domain,
        bending E_kappa, stretching E_lambda, external-pressure potential E_pe, and with a
        wall mass E_wall = int m/2 |x_b dot|^2 dl."""
        model = self.model
        _, _, q = model.split(U)
        states, *_ = model._fluid_states(U, None)
        E_K = sum(float(np.sum(s.W * np.einsum("eqi,eqi->eq", s.u, s.u))) / 2 for s in states.values())
        out = {"E_K": E_K}
        if par.wall_mass:
            out["E_wall"] = model.effects["wall_inertia"].kinetic_energy(model, U, par)
        if model.elastic:
            out.update(stored_energies(model.beam, q[model.beam.dofs], par.T, par.c_lambda, par.ck, par.p_e))
        return out

    def energy(self, U, par, Udot=None):
        """Energy rates of a state (see the module docstring).  Always: P, F, D, P_reaction,
        F_volume, W_outlet and the imbalances (P + F - D)/D, (P_r + F_vol + W_outlet - D)/D.  With Udot (a
        moving state) also the exact rates of the stored energies, K (kinetic), U_kappa,
        U_lambda, P_e, and the consistent imbalance (P_r + F_vol + W_outlet + P_e - K - D -
        U_kappa - U_lambda - K_wall - D_wall)/D (wall terms: docs/MODEL.md, "Optional wall
        effects"; 0 by default), which vanishes to solver tolerance for a solution of the DAE; here
        F_vol = -int J [(L (u - w)) . u - div_x(w) |u|^2/2] dX is the ALE volume form."""
        model = self.model
        u, p, q = model.split(U)
        sec = self._section_integrals(u, p)
        P = sec["inlet"][0] - sec["outlet"][0]
        F = sec["inlet"][1] - sec["outlet"][1]
        states, *_ = model._fluid_states(U, Udot)
        D = F_vol = K = 0.0
        w_nodes = None if Udot is None or not model.elastic else (model.S @ model.split(U, Udot)[4]).reshape(2, model.nV)
        for name, s in states.items():
            D += np.sum(s.W * np.einsum("eqij,eqij->eq", s.S, s.L)) / par.re
            adv = np.einsum("eqij,eqj->eqi", s.L, s.u if s.w is None else s.u - s.w)
            uu = np.einsum("eqi,eqi->eq", s.u, s.u)
            F_vol -= np.sum(s.W * np.einsum("eqi,eqi->eq", adv, s.u))
            if Udot is not None:
                K += np.sum(s.W * np.einsum("eqi,eqi->eq", s.udot, s.u))
                if name == "moving":                      # div_x w |u|^2 / 2 (J dJ/dt part)
                    vd = model.sets[name]["vdofs"]
                    div_w = sum(np.einsum("ea,eqa->eq", w_nodes[i][vd], s.g[..., i]) for i in (0, 1))
                    F_vol += np.sum(s.W * div_w * uu) / 2
                    K += np.sum(s.W * div_w * uu) / 2
        r_full = model.full_momentum_residual(U, Udot, par)
        inlet = np.concatenate([model.inlet_nodes, model.nV + model.inlet_nodes])
        P_r = float(r_full[inlet] @ model.u_inlet.ravel()[inlet])
        W_out = model.outlet_work(U, par)
        D, F_vol = float(D), float(F_vol)
        out = {"P": P, "F": F, "D": D, "P_reaction": P_r, "F_volume": F_vol, "W_outlet": W_out,
               "imbalance": (P + F - D) / D,
               "imbalance_consistent": (P_r + F_vol + W_out - D) / D}
        if Udot is not None:
            Uk = Ul = Pe = K_w = D_w = 0.0
            if model.elastic:
                *_, qdot = model.split(U, Udot)
                ql = q[model.beam.dofs]
                f = internal_forces(model.beam, ql, par.law, jacobian=False)
                rate = lambda v: float(np.sum(v * qdot[model.beam.dofs]))
                Uk = par.ck * rate(f["kap"])
                Ul = par.T * rate(f["T"]) + par.c_lambda * rate(f["lam"])
                Pe = -par.p_e * rate(pressure_load(model.beam, ql, jacobian=False))
                if par.wall_mass:
                    K_w = model.effects["wall_inertia"].kinetic_rate(model, Udot, par, qdot)
                if par.wall_damping:
                    D_w = model.effects["wall_damping"].dissipation(model, par, qdot)
            out.update(K=float(K), U_kappa=Uk, U_lambda=Ul, P_e=Pe, K_wall=K_w, D_wall=D_w,
                       imbalance_consistent=(P_r + F_vol + W_out + Pe - K - D - Uk - Ul
                                             - K_w - D_w) / D)
        return out


def wall_extremes(beam, q):
    """Exact min and max of the wall height y_b(l) = 1 + dy(l) (cubic on each element)."""
    ql = q[beam.dofs][:, [2, 3, 6, 7]]                      # (ne, 4): dy0, dy0', dy1, dy1'
    h = beam.h
    # dy(s) = c0 + c1 s + c2 s^2 + c3 s^3 from the Hermite form
    y0, t0, y1, t1 = ql[:, 0], ql[:, 1] * h, ql[:, 2], ql[:, 3] * h
    c1, c2, c3 = t0, -3 * y0 - 2 * t0 + 3 * y1 - t1, 2 * y0 + t0 - 2 * y1 + t1
    cand = [np.zeros_like(h), np.ones_like(h)]
    disc = c2**2 - 3 * c3 * c1                               # roots of c1 + 2 c2 s + 3 c3 s^2
    sq = np.sqrt(np.maximum(disc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        for sgn in (1, -1):
            s = np.where(np.abs(c3) > 1e-300, (-c2 + sgn * sq) / (3 * c3),
                         np.where(np.abs(c2) > 1e-300, -c1 / (2 * c2), 0.0))
            ok = (disc >= 0) & (s > 0) & (s < 1)
            cand.append(np.where(ok, s, 0.0))
    S = np.stack(cand, axis=1)
    vals = y0[:, None] + c1[:, None] * S + c2[:, None] * S**2 + c3[:, None] * S**3
    return 1 + float(vals.min()), 1 + float(vals.max())


def wall_shape(beam, q, per_element=8):
    """Sampled deformed wall: material coordinate l and position (x_b, y_b)."""
    s = np.linspace(0, 1, per_element + 1)[:-1]
    N, _, _ = hermite(s, beam.h)                                 # (ne, ns, 4)
    ql = q[beam.dofs]
    dx = np.einsum("esk,ek->es", N, ql[:, [0, 1, 4, 5]]).ravel()
    dy = np.einsum("esk,ek->es", N, ql[:, [2, 3, 6, 7]]).ravel()
    l = (beam.nodes[:-1, None] + s[None, :] * beam.h[:, None]).ravel()
    l = np.append(l, beam.nodes[-1])
    dx, dy = np.append(dx, q[-4]), np.append(dy, q[-2])
    return l, l + dx, 1 + dy
