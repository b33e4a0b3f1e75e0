"""Quadrature-point fields of the ALE Navier-Stokes equations on the reference mesh.

Weak form on the reference domain (X), with the mesh displacement D(X) of the spine map,
deformation gradient F = I + grad_X D, A = F^{-1}, J = det F, physical basis gradients
g_a = A^T grad_X phi_a, velocity gradient L = grad_X u A, mesh velocity w = dD/dt, and
weight W = J dX:

  momentum   r_u(v) = int W [ (udot + L (u - w)) . v + (1/Re) (L + L^T) : grad_x v - p div_x v ]
  continuity r_p(q) = int W [ -q tr L ]

udot is the time derivative at fixed reference point X (the ALE derivative), which is what
makes the mesh-velocity term appear.  Each term is an effect of its own (channel/effects/:
inertia, convection, ale, pressure, viscous); their exact linearisations use two identities
of the map: dJ[H] = J tr(A H) and d(g_a)[H] = -(g_a . e_beta) g_b for the trial
displacement H = e_beta grad_X phi_b.

Local arrays: a velocity block has index order (P2 node, component) -> 2 a + alpha;
pressure blocks use the three P1 nodes.  All arrays are element-batched: e element,
q quadrature point, a/b P2 node, c P1 node, i/j/k components.  Everything is written with
+, *, / only, so complex arguments (complex-step second derivatives) go straight through.
"""
from __future__ import annotations

import numpy as np

E2 = np.eye(2)


def interpolate(values, dofs, phi, grad=None):
    """Field at quadrature points: values[dofs] (nodal) -> (ne, nq) and, with reference
    gradients grad (ne, nq, nloc, 2), its gradient (ne, nq, 2)."""
    local = values[dofs]                              # (ne, nloc)
    val = local @ phi.T                               # (ne, nq)
    if grad is None:
        return val
    return val, np.einsum("ea,eqai->eqi", local, grad)


def geometry(HD, g0):
    """Map quantities from the displacement gradient HD (ne, nq, 2, 2): J, A and the
    physical gradients g (ne, nq, nloc, 2) of basis functions with reference gradients g0."""
    F11, F12 = 1 + HD[..., 0, 0], HD[..., 0, 1]
    F21, F22 = HD[..., 1, 0], 1 + HD[..., 1, 1]
    J = F11 * F22 - F12 * F21
    A = np.empty(HD.shape, dtype=HD.dtype)
    A[..., 0, 0], A[..., 0, 1] = F22 / J, -F12 / J
    A[..., 1, 0], A[..., 1, 1] = -F21 / J, F11 / J
    g = g0[..., 0, None] * A[..., None, 0, :] + g0[..., 1, None] * A[..., None, 1, :]  # A^T g0_a
    return J, A, g


class FluidState:
    """Fields at the quadrature points of a set of elements."""

    def __init__(self, phi, psi, dx, g0, u, Gu, p, udot, HD=None, w=None):
        self.phi, self.psi = phi, psi                 # (nq, 6), (nq, 3)
        ne = dx.shape[0]
        self.phi_e = np.broadcast_to(phi, (ne,) + phi.shape)    # per element, for qsum
        self.psi_e = np.broadcast_to(psi, (ne,) + psi.shape)
        if HD is None:                                # fixed part of the mesh: X = x
            self.J, self.g = np.ones_like(dx), g0
            self.L = Gu
        else:
            self.J, A, self.g = geometry(HD, g0)
            self.L = Gu[..., :, 0, None] * A[..., None, 0, :] + Gu[..., :, 1, None] * A[..., None, 1, :]
        self.W = dx * self.J
        self.u, self.p, self.udot = u, p, udot
        self.w = w                                    # mesh velocity (None: fixed elements)
        self.trL = self.L[..., 0, 0] + self.L[..., 1, 1]
        self.S = self.L + np.swapaxes(self.L, -1, -2)


def qsum(X, Y):
    """sum over quadrature points of X[e, q, ...] Y[e, q, ...] -> (e, X..., Y...), as one
    batched matrix product (BLAS)."""
    ne, nq = X.shape[:2]
    sx, sy = X.shape[2:], Y.shape[2:]
    out = np.matmul(X.reshape(ne, nq, -1).transpose(0, 2, 1), Y.reshape(ne, nq, -1))
    return out.reshape((ne,) + sx + sy)


def swap_components(K):
    """(e, a, j, b, i) -> (e, a, i, b, j)."""
    return K.transpose(0, 1, 4, 3, 2)


def diag_components(K_ab):
    """delta_ij K[e, a, b] as (e, a, i, b, j)."""
    out = np.zeros(K_ab.shape[:2] + (2,) + K_ab.shape[2:] + (2,), dtype=K_ab.dtype)
    out[:, :, 0, :, 0] = K_ab
    out[:, :, 1, :, 1] = K_ab
    return out
