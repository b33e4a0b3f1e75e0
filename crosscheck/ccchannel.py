"""Second, independent implementation of the collapsible channel (MODEL.md) in pyoomph.

Run ONLY with crosscheck/.venv/bin/python (pyoomph is GPL-3 and lives in its own
environment, crosscheck/setup.sh). Nothing here imports bifurc, channel, solvers or
continuation; the only link to bifurc is a plain exported file (crosscheck/data/*.npz).

Discretisation (deliberately different from bifurc):
- Q2/Q1 Taylor-Hood quadrilaterals (bifurc: P2/P1 triangles) on a structured graded grid
  of the reference rectangle [-Lu, L + Ld] x [0, 1]: sine clustering at the beam ends, at
  both walls and at both ends of section C, geometric growth in section A;
- a frozen wall (step 1b) is applied by moving every node after the grid is built:
  reference (X, Y) with 0 <= X <= L goes to (x_b(X), Y y_b(X)) (vertical columns under the
  material point l = X; bifurc's spine map tilts its columns), so the wall nodes, midside
  nodes included, lie exactly on the exported wall curve (quadratic isoparametric wall);
- pressures on the wall are read at mesh vertices (Q1 pressure is vertex-based).

Conventions: residual R = M dU/dt + F(U); pyoomph's eigen pencil is (-dF/dU, M), i.e.
lambda M v = -J v, so Re lambda > 0 is growth, the same sign as bifurc's mu.
Outlet "parallel": the weak form keeps the symmetric stress and adds
-(1/Re) int ((grad u)^T n) . v ds on the outlet, so its natural condition is
-p n + (1/Re) (grad u) n = 0 (every Poiseuille flow with p = 0 at the outlet satisfies it).
"""
from __future__ import annotations

import json
import os
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from pyoomph import *  # noqa: F401,F403  (Problem, MeshTemplate, WeakContribution, DirichletBC)
from pyoomph.equations.navier_stokes import NoSlipBC
from pyoomph.equations.navier_stokes import NavierStokesEquations
from pyoomph.expressions import var, testfunction, grad, transpose, matproduct, dot, vector

GEOM = {"Lu": 5.0, "L": 5.0, "Ld": 30.0}

# level -> (cells in A, cells in B (even), cells in C, rows (even))
LEVELS = {
    "q1": (12, 40, 90, 20),
    "q2": (18, 60, 140, 30),
    "q3": (27, 90, 210, 44),
}


def _sine_cluster(n, r):
    """n intervals on [0, 1] clustered at both ends: x = s - r sin(2 pi s)/(2 pi);
    end/middle size ratio (1 - r)/(1 + r)."""
    s = np.linspace(0.0, 1.0, n + 1)
    return s - r * np.sin(2 * np.pi * s) / (2 * np.pi)


def _geometric_towards_end(n, growth=1.12):
    """n intervals on [0, 1], the smallest at 1, growing by `growth` towards 0."""
    sizes = growth ** np.arange(n)[::-1]
    x = np.concatenate([[0.0], np.cumsum(sizes)])
    return x / x[-1]


def grid_lines(level, Lu=GEOM["Lu"], L=GEOM["L"], Ld=GEOM["Ld"]):
    na, nb, nc, ny = LEVELS[level]
    xa = -Lu + Lu * _geometric_towards_end(na)
    xb = L * _sine_cluster(nb, 0.6)
    # section C: fine at the beam end (vorticity waves) and at the outlet, two sine halves
    xc = L + Ld * _sine_cluster(nc, 0.85)
    xs = np.concatenate([xa, xb[1:], xc[1:]])
    ys = _sine_cluster(ny, 0.7)
    return xs, ys


class ChannelGrid(MeshTemplate):
    """Structured quadrilateral grid of the reference rectangle with named boundaries:
    inlet, outlet, bottom, top_rigid (sections A and C of the upper wall), beam."""

    def __init__(self, level):
        super().__init__()
        self.level = level

    def define_geometry(self):
        xs, ys = grid_lines(self.level)
        L = GEOM["L"]
        dom = self.new_domain("fluid")
        nx, ny = len(xs) - 1, len(ys) - 1
        for ix in range(nx):
            for iy in range(ny):
                n00 = self.add_node_unique(xs[ix], ys[iy])
                n10 = self.add_node_unique(xs[ix + 1], ys[iy])
                n01 = self.add_node_unique(xs[ix], ys[iy + 1])
                n11 = self.add_node_unique(xs[ix + 1], ys[iy + 1])
                dom.add_quad_2d_C1(n00, n10, n01, n11)
                if ix == 0:
                    self.add_facet_to_boundary("inlet", [n00, n01])
                if ix == nx - 1:
                    self.add_facet_to_boundary("outlet", [n10, n11])
                if iy == 0:
                    self.add_facet_to_boundary("bottom", [n00, n10])
                if iy == ny - 1:
                    xc = 0.5 * (xs[ix] + xs[ix + 1])
                    self.add_facet_to_boundary("beam" if 0.0 < xc < L else "top_rigid", [n01, n11])


class WallShape:
    """The exported wall x_b(l), y_b(l) as a cubic Hermite interpolant of the exported nodal
    values and l-derivatives (exactly the wall bifurc had)."""

    def __init__(self, l, xb, yb, dxb, dyb):
        from scipy.interpolate import CubicHermiteSpline
        self.l = np.asarray(l)
        self.fx = CubicHermiteSpline(l, xb, dxb)
        self.fy = CubicHermiteSpline(l, yb, dyb)

    @classmethod
    def from_npz(cls, path):
        d = np.load(path)
        return cls(d["l_nodes"], d["xb_nodes"], d["yb_nodes"], d["dxb_nodes"], d["dyb_nodes"])

    def __call__(self, l):
        return self.fx(l), self.fy(l)


class ChannelFlow(Problem):
    """Navier-Stokes in the channel; the upper wall in 0 < x < L is rigid, either flat
    (shape None) or frozen at an exported shape (moved nodes)."""

    def __init__(self, level="q1", re=100.0, shape: WallShape | None = None, outlet="parallel"):
        super().__init__()
        self.level, self.shape, self.outlet = level, shape, outlet
        self.Re = self.define_global_parameter(Re=float(re))
        self._moved = False

    def define_problem(self):
        self += ChannelGrid(self.level)
        Re = self.Re
        eqs = NavierStokesEquations(mass_density=1, dynamic_viscosity=1 / Re)
        y = var("coordinate_y")
        eqs += DirichletBC(velocity_x=6 * y * (1 - y), velocity_y=0) @ "inlet"
        eqs += NoSlipBC() @ "bottom"
        eqs += NoSlipBC() @ "top_rigid"
        eqs += NoSlipBC() @ "beam"
        if self.outlet == "parallel":
            u = var("velocity", domain="..")
            v = testfunction("velocity", domain="..")
            n = var("normal")
            eqs += WeakContribution(-1 / Re * matproduct(transpose(grad(u)), n), v) @ "outlet"
        elif self.outlet != "traction-free":
            raise ValueError(self.outlet)
        self += eqs @ "fluid"

    # ------------------------------------------------------------------ geometry
    def move_to_shape(self):
        """Map every node of section B: (X, Y) -> (x_b(X), Y y_b(X))."""
        if self._moved or self.shape is None:
            return
        L = GEOM["L"]
        m = self.get_mesh("fluid")
        for nd in m.nodes():
            X, Y = nd.x(0), nd.x(1)
            if -1e-12 < X < L + 1e-12:
                xb, yb = self.shape(np.array([X]))
                nd.set_x(0, float(xb[0]))
                nd.set_x(1, float(Y * yb[0]))
        self._moved = True
        self.reapply_boundary_conditions()

    # ------------------------------------------------------------------ observables
    def _node_at(self, x, y, field="pressure"):
        m = self.get_mesh("fluid")
        idx = m.get_nodal_field_indices()[field]
        best, val = 1e9, None
        for nd in m.nodes():
            d = np.hypot(nd.x(0) - x, nd.x(1) - y)
            if d < best:
                best, val = d, nd.value(idx)
        if best > 1e-8:
            raise RuntimeError(f"no node at ({x}, {y}) (nearest {best})")
        return val

    def observables(self):
        L, Lu = GEOM["L"], GEOM["Lu"]
        if self.shape is None:
            xm, ym = L / 2, 1.0
        else:
            xm, ym = (float(v[0]) for v in self.shape(np.array([L / 2])))
        return {"p_mid": self._node_at(xm, ym), "p_upstream": self._node_at(-Lu, 1.0),
                "p_beam_start": self._node_at(0.0, 1.0), "p_beam_end": self._node_at(L, 1.0),
                "x_mid": xm, "y_mid": ym}

    def n_dofs(self):
        return int(self.ndof())

    # ------------------------------------------------------------------ steady states
    def steady_at(self, re, re_steps=None, log=print):
        """Steady state at Re = re by Newton, stepping Re from the current value."""
        self.move_to_shape()
        steps = re_steps if re_steps is not None else [re]
        for r in steps:
            self.Re.value = float(r)
            self.solve(max_newton_iterations=30)
            if log:
                log(f"  steady Re = {r:g} done")

    # ------------------------------------------------------------------ eigenvalues
    def pencil(self):
        """(A, M) with A = -dF/dU, so lambda M v = A v, Re lambda > 0 unstable."""
        return steady_pencil(self)


def steady_pencil(problem):
    """(A, M) of the eigenproblem lambda M v = A v, A = -dF/dU, at the current state.
    The time steppers are made steady first (as pyoomph's own solve_eigenproblem does):
    otherwise the assembled Jacobian contains the BDF weight times M and every eigenvalue
    comes out shifted (by -1 at the default dt = 1; checked on dy/dt = -2y + z)."""
    nts = problem.ntime_stepper()
    was = []
    for i in range(nts):
        ts = problem.time_stepper_pt(i)
        was.append(ts.is_steady())
        ts.make_steady()
    try:
        problem.setup_forced_zero_dof_list_for_eigenproblems()
        A, M, n, _ = problem.get_eigen_solver().get_J_M_n_and_type()
    finally:
        for i in range(nts):
            if not was[i]:
                problem.time_stepper_pt(i).undo_make_steady()
    return sp.csr_matrix(A), sp.csr_matrix(M)


def eigs_near_targets(A, M, targets, nev=8, tol=1e-10, vectors=False):
    """Own shift-invert Arnoldi: T = (A - s M)^-1 M (complex LU), mu = s + 1/nu. Returns
    a sorted, de-duplicated array of eigenvalues with their relative residuals."""
    A, M = sp.csc_matrix(A, dtype=complex), sp.csc_matrix(M, dtype=complex)
    n = A.shape[0]
    out = []
    nA = spla.norm(A, 1)
    nM = spla.norm(M, 1)
    for s in np.atleast_1d(targets):
        lu = spla.splu((A - s * M).tocsc(), permc_spec="COLAMD")
        T = spla.LinearOperator((n, n), matvec=lambda x: lu.solve(M @ x), dtype=complex)
        rng = np.random.default_rng(0)
        v0 = T.matvec(T.matvec(rng.standard_normal(n) + 0j))
        nu, X = spla.eigs(T, k=nev, which="LM", v0=v0, tol=tol, ncv=max(2 * nev + 1, 24), maxiter=2000)
        for k in range(len(nu)):
            if abs(nu[k]) < 1e-10 * np.max(np.abs(nu)):
                continue
            phi = T.matvec(X[:, k]) / nu[k]
            mu = s + 1 / nu[k]
            r = np.linalg.norm(A @ phi - mu * (M @ phi)) / ((nA + abs(mu) * nM) * np.linalg.norm(phi))
            if r < 1e-6:
                out.append((mu, r, phi) if vectors else (mu, r))
    out.sort(key=lambda t: (-t[0].real))
    uniq = []
    for e in out:
        if all(abs(e[0] - u[0]) > 1e-7 * max(1, abs(e[0])) for u in uniq):
            uniq.append(e)
    return uniq


def write_json(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)

    def conv(o):
        if isinstance(o, complex):
            return [o.real, o.imag]
        if isinstance(o, np.generic):
            return o.item()
        raise TypeError(type(o))
    with open(path, "w") as f:
        json.dump(data, f, indent=1, default=conv)
