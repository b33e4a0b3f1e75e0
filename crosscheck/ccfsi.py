"""Step 2 of the cross-check: the full fluid-beam model of MODEL.md in pyoomph.

Run ONLY with crosscheck/.venv/bin/python (GPL-3 pyoomph; nothing from bifurc imported).

Formulation (deliberately different from bifurc's, which has a cubic Hermite beam, the
consistent reaction load through the no-slip rows and a spine map for the mesh):
- fluid: Q2/Q1 quads (ccchannel.ChannelGrid), ALE Navier-Stokes, parallel outlet as in
  ccchannel; mesh motion: pyoomph's PseudoElasticMesh (a linear-elastic pseudo-solid for the
  node positions), pinned on inlet, outlet, lower wall and the rigid parts of the upper wall;
- beam: a MIXED form on the interface mesh "beam" (quadratic C0 fields in the material
  coordinate l = lagrangian x):
      b = (bx, by)  displacement, x_b = (l, 1) + b,  a = x_b' = (1 + bx', by'), lambda = |a|
      th            tangent angle (its own field, clamped th = 0 at both ends)
      N             multiplier of the constraint e2(th) . a = 0 (a is along e1(th)); N = F2
  The "new" law is the stationarity of
      int [ c_kappa/2 th'^2 + T (lambda - 1) + c_lambda/2 (lambda - 1)^2 + N e2(th) . a ] dl
      - (load work),
  i.e. (virtual work, lagrangian measure dl, load on the deformed measure ds)
      int (F1 a/lambda + N e2) . db' dl - int (t - p_e n) . db ds = 0,   F1 = T + c_lambda (lambda - 1)
      int M dth' dl - int N (e1 . a) dth dl = 0,                          M = c_kappa th'   ("new")
      int (e2 . a) dN dl = 0                                               M = c_kappa th'/lambda ("old")
  (strong form: M' + lambda N = 0, the moment balance of MODEL.md with N = F2).
- coupling by Lagrange multipliers on the beam: t (traction on the beam) enforces no-slip
  u = d x_b / dt (fluid momentum gets + int t . v ds, so t = -sigma n: the consistent load),
  lm enforces mesh position = x_b (the pseudo-solid feels lm as a boundary force).
Eigen convention: as ccchannel (lambda M v = -J v; Re > 0 growth, like bifurc's mu).
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from pyoomph import *  # noqa: F401,F403
from pyoomph.expressions import *  # noqa: F401,F403
from pyoomph.equations.navier_stokes import NavierStokesEquations, NoSlipBC
from pyoomph.equations.ALE import PseudoElasticMesh, PinMeshCoordinates

from ccchannel import ChannelGrid, GEOM, eigs_near_targets, steady_pencil  # noqa: E402


def d_dl(f):
    """Derivative along the beam's material coordinate (the interface lies on y = 1 in the
    lagrangian configuration, so the lagrangian surface gradient is (d/dl, 0))."""
    return grad(f, lagrangian=True)[0]


class BeamEquations(InterfaceEquations):
    required_parent_type = NavierStokesEquations

    def __init__(self, problem, law="new"):
        super().__init__()
        self.pb, self.law = problem, law

    def define_fields(self):
        for f in ("bx", "by", "th", "N", "lmx", "lmy", "tx", "ty"):
            self.define_scalar_field(f, "C2")

    def define_residuals(self):
        pb = self.pb
        bx, dbx = var_and_test("bx")
        by, dby = var_and_test("by")
        th, dth = var_and_test("th")
        N, dN = var_and_test("N")
        lmx, dlmx = var_and_test("lmx")
        lmy, dlmy = var_and_test("lmy")
        tx, dtx = var_and_test("tx")
        ty, dty = var_and_test("ty")
        X, Xtest = var_and_test("mesh")
        u, v = var_and_test("velocity")
        n = var("normal")
        Xl = var("lagrangian")
        a1, a2 = 1 + d_dl(bx), d_dl(by)
        lam = square_root(a1 * a1 + a2 * a2)
        c, s = cos(th), sin(th)
        F1 = pb.T + pb.c_lambda * (lam - 1)
        thp = d_dl(th)
        M = pb.c_kappa * thp if self.law == "new" else pb.c_kappa * thp / lam
        # beam: virtual work (lagrangian measure) and the load (deformed measure)
        self.add_residual(weak(F1 * a1 / lam - N * s, d_dl(dbx), lagrangian=True)
                          + weak(F1 * a2 / lam + N * c, d_dl(dby), lagrangian=True))
        self.add_residual(-weak(tx - pb.p_e * n[0], dbx) - weak(ty - pb.p_e * n[1], dby))
        self.add_residual(weak(M, d_dl(dth), lagrangian=True) - weak(N * (c * a1 + s * a2), dth, lagrangian=True))
        self.add_residual(weak(-s * a1 + c * a2, dN, lagrangian=True))
        # mesh position = beam position (multiplier lm acts on the pseudo-solid)
        self.add_residual(weak(X[0] - Xl[0] - bx, dlmx, lagrangian=True) + weak(X[1] - Xl[1] - by, dlmy, lagrangian=True))
        self.add_residual(weak(lmx, Xtest[0], lagrangian=True) + weak(lmy, Xtest[1], lagrangian=True))
        # no-slip on the moving beam (multiplier t = traction on the beam)
        self.add_residual(weak(u[0] - partial_t(bx, ALE=False), dtx) + weak(u[1] - partial_t(by, ALE=False), dty))
        self.add_residual(weak(tx, v[0]) + weak(ty, v[1]))


class FSIChannel(Problem):
    """The full fluid-beam model on the grid `level` (ccchannel.LEVELS)."""

    def __init__(self, level="q1", re=190.0, c_lambda=1600.0, p_e=1.95, T=0.0, h=0.01,
                 law="new", outlet="parallel", c_kappa=None):
        super().__init__()
        self.level, self.law, self.outlet = level, law, outlet
        self.Re, self.c_lambda, self.p_e, self.T = self.define_global_parameter(
            Re=float(re), c_lambda=float(c_lambda), p_e=float(p_e), T=float(T))
        self.h = h
        self.ck_fixed = c_kappa
        self.c_kappa = (h * h / 12.0) * self.c_lambda if c_kappa is None else c_kappa

    def define_problem(self):
        self += ChannelGrid(self.level)
        Re, L, Ld = self.Re, GEOM["L"], GEOM["Ld"]
        eqs = NavierStokesEquations(mass_density=1, dynamic_viscosity=1 / Re)
        eqs += PseudoElasticMesh()
        x, y = var("coordinate_x"), var("coordinate_y")
        eqs += InitialCondition(velocity_x=6 * y * (1 - y), pressure=12 * (L + Ld - x) / Re)
        for b in ("inlet", "outlet", "bottom", "top_rigid"):
            eqs += PinMeshCoordinates() @ b
        eqs += DirichletBC(velocity_x=6 * y * (1 - y), velocity_y=0) @ "inlet"
        eqs += NoSlipBC() @ "bottom"
        eqs += NoSlipBC() @ "top_rigid"
        if self.outlet == "parallel":
            u = var("velocity", domain="..")
            v = testfunction("velocity", domain="..")
            eqs += WeakContribution(-1 / Re * matproduct(transpose(grad(u)), var("normal")), v) @ "outlet"
        for b in ("inlet", "outlet"):                 # published driving power, MODEL.md
            eqs += IntegralObservables(Pw=var("pressure") * var("velocity")[0]) @ b
        beam = BeamEquations(self, self.law)
        beam += DirichletBC(bx=0, by=0, th=0, lmx=0, lmy=0, tx=0, ty=0) @ "top_rigid"
        eqs += beam @ "beam"
        self += eqs @ "fluid"

    # ------------------------------------------------------------------ observables
    def wall(self):
        """Beam nodes: lagrangian l, x_b, y_b, sorted by l."""
        m = self.get_mesh("fluid/beam")
        idx = m.get_nodal_field_indices()
        rows = []
        for nd in m.nodes():
            bx, by = nd.value(idx["bx"]), nd.value(idx["by"])
            rows.append((nd.x(0) - bx, nd.x(0), nd.x(1)))
        rows = np.array(sorted(set(rows)))
        return rows

    def observables(self):
        L, Lu = GEOM["L"], GEOM["Lu"]
        w = self.wall()
        k = int(np.argmin(np.abs(w[:, 0] - L / 2)))
        if abs(w[k, 0] - L / 2) > 1e-8:
            raise RuntimeError("no beam node at l = L/2")
        xm, ym = w[k, 1], w[k, 2]
        m = self.get_mesh("fluid")
        ip = m.get_nodal_field_indices()["pressure"]

        def p_at(x, y):
            best, val = 1e9, None
            for nd in m.nodes():
                d = np.hypot(nd.x(0) - x, nd.x(1) - y)
                if d < best:
                    best, val = d, nd.value(ip)
            return val
        P = float(self.get_mesh("fluid/inlet").evaluate_observable("Pw")
                  - self.get_mesh("fluid/outlet").evaluate_observable("Pw"))
        return {"P": P, "Re": float(self.Re.value), "p_mid": p_at(xm, ym), "p_upstream": p_at(-Lu, 1.0), "y_min": float(w[:, 2].min()),
                "y_max": float(w[:, 2].max()), "x_mid": xm, "y_mid": ym}

    def pencil(self):
        return steady_pencil(self)

    def eigenvalues(self, targets, nev=6):
        A, M = self.pencil()
        return eigs_near_targets(A, M, targets, nev=nev)

    def steady_from_flat(self, log=print, T0=20.0):
        """First steady state at the current Re: with pre-tension T0 (a taut flat beam is a
        good Newton start), then T stepped to the target T."""
        target = self.T.value
        for Tk in [T0, T0 / 4, T0 / 16, T0 / 64, 0.0]:
            self.T.value = max(Tk, target) if Tk > 0 else target
            self.solve(max_newton_iterations=30)
            if log:
                log(f"  T = {self.T.value:g}: y_min {self.observables()['y_min']:.5f}")
