"""The frozen-wall problem: Navier-Stokes alone in the channel whose beam is held at a given
shape q0 (issue 25, step 1: the cross-check against an independent code on the same shape).

Of the full system U = (free fluid velocities, pressures, free beam dofs) only the fluid rows
and columns are kept, with the beam dofs fixed at q0 (channel/layout.py):
- the no-slip rows on the beam, u - C dq/dt = 0, then give u = 0 there (a rigid wall);
- the beam rows, which carry the fluid reaction, are dropped;
- the columns of the beam dofs (mesh displacement and mesh velocity, ALE) are dropped, so
  the domain is the fixed deformed one given by q0 through the spine map.
Steady: Newton on the fluid unknowns.  Stability: the pencil (-J_ff, B_ff), Re mu > 0 growth.

Shapes move between mesh levels (and codes) as plain arrays of the wall's cubic Hermite
nodal data: material coordinate l_k, x_b, y_b and their l-derivatives (shape_of /
beam_dofs_from_shape).  Nothing of the model itself changes.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from solvers.eigen import eigs_near
from solvers.newton import newton


def shape_of(model, U):
    """The wall of state U as Hermite nodal data: dict l_nodes, xb_nodes, yb_nodes,
    dxb_nodes, dyb_nodes (d/dl), and beam dofs q (full, nb)."""
    q = model.split(U)[2]
    l = np.asarray(model.beam.nodes, float)
    Q = q.reshape(-1, 4)                             # per node (dx, dx', dy, dy')
    return {"l_nodes": l, "xb_nodes": l + Q[:, 0], "dxb_nodes": 1 + Q[:, 1],
            "yb_nodes": 1 + Q[:, 2], "dyb_nodes": Q[:, 3], "q": q}


def beam_dofs_from_shape(model, shape):
    """Full beam dofs (nb) of `model`'s beam for a wall given as Hermite nodal data on any
    beam grid: the source's cubic Hermite interpolant, evaluated (value and derivative)
    at this beam's nodes (exact when the grids coincide, O(h^4) otherwise)."""
    l0 = np.asarray(shape["l_nodes"], float)
    fx = CubicHermiteSpline(l0, shape["xb_nodes"], shape["dxb_nodes"])
    fy = CubicHermiteSpline(l0, shape["yb_nodes"], shape["dyb_nodes"])
    l = np.asarray(model.beam.nodes, float)
    Q = np.stack([fx(l) - l, fx.derivative()(l) - 1, fy(l) - 1, fy.derivative()(l)], axis=1)
    q = Q.ravel()
    clamped = np.setdiff1d(np.arange(model.nb), model.beam_free)
    q[clamped] = 0.0                                 # clamped ends: exactly zero
    return q


class FrozenWall:
    """The fluid-only problem of an elastic-wall FluidBeamModel with the beam held at q0
    (full beam dofs, length model.nb)."""

    def __init__(self, model, q0):
        if not model.elastic:
            raise ValueError("FrozenWall needs a model with beam = 'elastic' (its wall shape is frozen)")
        if model.v_slice is not None:
            raise ValueError("FrozenWall: build the model without wall_inertia")
        self.model = model
        self.q0 = np.asarray(q0, float).copy()
        self.nf = model.n_vel + model.nP
        self.row_blocks = {k: v for k, v in model.row_blocks.items() if k in ("momentum", "no-slip", "continuity")}

    # ------------------------------------------------------------------ maps
    def full(self, Uf):
        U = np.zeros(self.model.n, dtype=np.result_type(Uf, float))
        U[:self.nf] = Uf
        U[self.model.b_slice] = self.q0[self.model.beam_free]
        return U

    def fluid(self, U):
        return np.array(U[:self.nf], copy=True)

    def guess(self, re):
        """Poiseuille velocity and pressure of the rigid channel, with u = 0 on the wall."""
        return self.fluid(self.model.poiseuille_state(re))

    # ------------------------------------------------------------------ F, J, B
    def residual(self, Uf, par):
        return self.model.residual(self.full(Uf), None, par)[:self.nf]

    def jacobian(self, Uf, par):
        return self.model.jacobian(self.full(Uf), None, par)[:self.nf, :self.nf].tocsr()

    def mass(self, Uf, par):
        return self.model.mass(self.full(Uf), par)[:self.nf, :self.nf].tocsr()

    # ------------------------------------------------------------------ solves
    def steady(self, par, guess=None, tol=1e-10, re_steps=None, log=None):
        """Steady flow at par by Newton from `guess` (fluid unknowns); without a guess, from
        Poiseuille flow, stepping Re through re_steps (default 100, 150, ..., par.re)."""
        if guess is None:
            steps = list(np.arange(100.0, par.re, 50.0)) + [par.re] if re_steps is None else list(re_steps)
            Uf = self.guess(steps[0])
        else:
            steps, Uf = [par.re], np.asarray(guess, float)
        res = None
        for r in steps:
            p = par.replace(re=float(r))
            res = newton(lambda x: self.residual(x, p), lambda x: self.jacobian(x, p), Uf, tol=tol,
                         blocks=self.row_blocks, row_scaled=True, max_iterations=30)
            Uf = res.x
            if log:
                log(f"frozen wall: Re {r:g} in {res.iterations} Newton iterations, |R| {res.residual:.2e}")
        return Uf, res

    def eigenvalues(self, Uf, par, targets, nev=8, backend="slepc", tol=1e-10):
        """Finite eigenvalues of (-J_ff, B_ff) near targets (solvers.eigen.eigs_near)."""
        A = -self.jacobian(Uf, par)
        M = self.mass(Uf, par)
        return eigs_near(A, M, targets, nev=nev, backend=backend, tol=tol)
