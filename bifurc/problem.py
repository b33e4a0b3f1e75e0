"""The channel as a continuation problem in one parameter (Re, c_lambda, p_e or T).

It adapts the model's R(U; params) to the engine's R(u, p) and adds what the engine asks:
exact second derivatives for fold refinement, the PARDISO factorisation, observables and
the arclength weights.

Second derivatives by complex step: the whole assembly is written with +, *, / and
powers only, so R, J and R_p extend analytically to complex arguments and
    d/de J(u + e du, p + e dp) = Im J(u + i h du, p + i h dp) / h + O(h^2)
with no subtraction: at h = 1e-30 the O(h^2) term is far below round-off, so this is the
exact derivative to machine precision (forward-mode differentiation), not a difference
quotient.  tests/test_problem.py checks it against a Taylor expansion.  The third
derivative J_uu[x, y] (the Hopf normal form's) and the second derivative of the mass
action come the same way (continuation.complexstep).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from continuation.complexstep import complex_step, symmetric_second
from solvers.linear import factorize
from solvers.newton import ROW_FLOOR

from .stability import stability_observables

COMPLEX_STEP = 1e-30
PARAMETERS = ("re", "c_lambda", "p_e", "T")


class ChannelProblem:
    """R(u, p) = F(u; par with `name` = p) for the continuation engine."""

    def __init__(self, channel, par, name="re", energy=True, beam_weight=1e4, spectrum=None):
        if name not in PARAMETERS:
            raise ValueError(f"continuation parameter must be one of {PARAMETERS}, got {name!r}")
        self.channel, self.model, self.base, self.name = channel, channel.model, par, name
        self.with_energy = energy
        self.beam_weight = beam_weight
        self.spectrum = spectrum        # a stability.SpectrumCache: eigenvalues per point

    row_scale = None    # optional fixed row scaling s: the problem is then D^-1 R, D = diag(s)

    def par(self, p):
        return self.base.replace(**{self.name: p})

    def scale_rows(self, u, p, tol):
        """Divide every row by max(1, ROW_FLOOR / tol sum_j |J_ij|) at (u, p), fixed from now
        on: the same zero set, but a max-norm tolerance tol becomes reachable for rows with
        huge coefficients (the beam rows at c_lambda = 1e12; solvers.newton.ROW_FLOOR)."""
        J = self.model.jacobian(u, None, self.par(p))
        s = np.maximum(1.0, ROW_FLOOR / tol * np.asarray(abs(J).sum(axis=1)).ravel())
        self.row_scale = None if np.all(s == 1.0) else s
        return self

    def _scaled(self, x):
        if self.row_scale is None:
            return x
        if sp.issparse(x):
            return (sp.diags(1.0 / self.row_scale) @ x).tocsr()
        return x / self.row_scale

    def residual(self, u, p):
        return self._scaled(self.model.residual(u, None, self.par(p)))

    def jacobian(self, u, p):
        return self._scaled(self.model.jacobian(u, None, self.par(p)))

    def dparam(self, u, p):
        return self._scaled(self.model.dparam(u, None, self.par(p), self.name))

    def second_derivative(self, u, p, du, dp):
        """(d/de J, d/de R_p) along (du, dp), exact by complex step."""
        h = COMPLEX_STEP
        uc = u + 1j * h * np.asarray(du, dtype=float)
        pc = p + 1j * h * float(dp)
        par = self.par(pc)
        dJ = self.model.jacobian(uc, None, par)
        dRp = self.model.dparam(uc, None, par, self.name)
        # the model assembles in the dtype of its state (channel.model), so a real result
        # for a complex state means an assembly dropped the imaginary part somewhere: zeros
        # would be a wrong derivative that looks right
        for what, value in (("jacobian", dJ), (f"dparam({self.name!r})", dRp)):
            if not np.iscomplexobj(value.data if sp.issparse(value) else value):
                raise TypeError(f"second_derivative: the model's {what} came back real for a complex "
                                f"state, so its complex-step derivative is lost (an assembly that drops "
                                f"the imaginary part)")
        return self._scaled((dJ.imag / h).tocsr()), self._scaled(dRp.imag / h)

    def third_derivative(self, u, p, x, y):
        """J_uu[x, y] for real x, y: a second-order complex step of the Jacobian
        (continuation.complexstep: no subtraction, about 1e-12 relative)."""
        par = self.par(p)
        return self._scaled(symmetric_second(lambda uc: self.model.jacobian(uc, None, par), u, x, y).tocsr())

    def mass_second_derivative(self, u, p, v, c):
        """d/du (d/du (B(u) v))[c] for real v, c: a complex step of mass_derivative (exact)."""
        par = self.par(p)
        return self._scaled(complex_step(lambda uc: self.model.jacobian(uc, v, par) - self.model.jacobian(uc, None, par),
                                         u, c).tocsr())

    def inner_weights(self):
        """Arclength weights: RMS over the fluid unknowns plus BEAM_WEIGHT times the RMS over
        the beam dofs.  The wall shape is what changes across the folds (the flow changes
        little), so without the extra weight the branch, seen in (state, Re), turns almost
        at a corner there and the steps collapse.  Measured on the coarse c_lambda = 1600
        trace 190 -> 215: beam weight 1e2: 62 steps, 7 rejected; 1e3: 44 steps, 3 rejected;
        1e4: 29 steps, none rejected (the default)."""
        m = self.model
        w = np.full(m.n, 1.0 / (m.n_vel + m.nP))
        w[m.b_slice] = self.beam_weight / m.n_beam
        return w

    def factorize(self, A):
        return factorize(A)

    def mass(self, u, p):
        """B = dR/dUdot at the state u (for stability), row-scaled like J, so that the
        pencil (J, B) keeps its eigenvalues when row_scale is set."""
        return self._scaled(self.model.mass(u, self.par(p)))

    def mass_derivative(self, u, p, v):
        """d/du (B(u) v) for a real v, row-scaled like B: the model's Jacobian with Udot = v
        less the steady one (the mass terms are linear in Udot; the mesh moves B with u)."""
        par = self.par(p)
        return self._scaled(self.model.jacobian(u, v, par) - self.model.jacobian(u, None, par))

    def observables(self, u, p):
        obs = self.channel.observables(u)
        if self.with_energy:
            e = self.channel.energy(u, self.par(p))
            obs.update(P=e["P"], D=e["D"], F=e["F"], P_reaction=e["P_reaction"])
        if self.spectrum is not None:
            obs.update(stability_observables(self.spectrum(u, p)))
        return obs
