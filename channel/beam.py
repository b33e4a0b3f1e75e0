"""The massless, geometrically nonlinear beam by virtual work, cubic Hermite elements.

Unknowns: the displacement (dx, dy) of the material point l from its reference position
(l, 1), cubic Hermite in l: four dofs per node (dx, dx', dy, dy'), ' = d/dl.  With
a = x_b' = (1 + dx', dy'), c = x_b'' = (dx'', dy''):

    stretch lambda = |a|,   dtheta/dl = theta' = (a1 c2 - a2 c1) / lambda^2.

Internal virtual work (both laws; docs/MODEL.md): int [ F1 dlambda + M dtheta' ] dl with
F1 = T + c_lambda (lambda - 1) and M = c_kappa theta' ("new": the variation of the energy
U = int c_kappa/2 theta'^2 + T (lambda - 1) + c_lambda/2 (lambda - 1)^2, so the discrete
energy budget closes exactly) or M = c_kappa theta'/lambda = c_kappa kappa ("old", Cai & Luo).
External pressure: the load -p_e e2 per deformed length does virtual work
-p_e int (lambda e2) . dx dl with lambda e2 = (-a2, a1).

Beam residual = internal forces + p_e int (lambda e2) . dx dl + (fluid reaction, added by
the model).  Everything is element-batched and complex-step safe (no abs, no arctan).
Local dof order per element: (dx0, dx0', dy0, dy0', dx1, dx1', dy1, dy1').
"""
from __future__ import annotations

import numpy as np

X_DOFS = [0, 1, 4, 5]
Y_DOFS = [2, 3, 6, 7]
GAUSS = np.polynomial.legendre.leggauss(5)


def hermite(s, h):
    """Values, first and second l-derivatives of the four Hermite functions at local
    coordinates s (nq,) on elements of lengths h (ne,): arrays (ne, nq, 4)."""
    s = s[None, :]
    h = h[:, None]
    one = np.ones_like(s * h)
    N = np.stack([(1 - 3 * s**2 + 2 * s**3) * one, h * (s - 2 * s**2 + s**3),
                  (3 * s**2 - 2 * s**3) * one, h * (-s**2 + s**3)], axis=-1)
    N1 = np.stack([(-6 * s + 6 * s**2) / h, (1 - 4 * s + 3 * s**2) * one,
                   (6 * s - 6 * s**2) / h, (-2 * s + 3 * s**2) * one], axis=-1)
    N2 = np.stack([(-6 + 12 * s) / h**2, (-4 + 6 * s) / h,
                   (6 - 12 * s) / h**2, (-2 + 6 * s) / h], axis=-1)
    return N, N1, N2


class BeamElements:
    """Quadrature data of the beam elements with end abscissae `nodes`."""

    def __init__(self, nodes):
        self.nodes = np.asarray(nodes, float)
        self.h = np.diff(self.nodes)
        self.ne = len(self.h)
        s, w = GAUSS
        self.s = (s + 1) / 2
        self.w = self.h[:, None] * w[None, :] / 2          # (ne, nq) weights in l
        self.N, self.N1, self.N2 = hermite(self.s, self.h)
        k = np.arange(self.ne)
        self.dofs = np.concatenate([4 * k[:, None] + np.arange(4), 4 * (k[:, None] + 1) + np.arange(4)], axis=1)
        # dz/dq: z = (a1, a2, c1, c2) from the 8 local dofs, (ne, nq, 4, 8)
        Z = np.zeros(self.N.shape[:2] + (4, 8))
        Z[..., 0, X_DOFS], Z[..., 1, Y_DOFS] = self.N1, self.N1
        Z[..., 2, X_DOFS], Z[..., 3, Y_DOFS] = self.N2, self.N2
        self.Z = Z

    def strains(self, q_local):
        """a, c at the quadrature points from local dofs q_local (ne, 8)."""
        qx, qy = q_local[:, X_DOFS], q_local[:, Y_DOFS]
        a1 = 1 + np.einsum("eqk,ek->eq", self.N1, qx)
        a2 = np.einsum("eqk,ek->eq", self.N1, qy)
        c1 = np.einsum("eqk,ek->eq", self.N2, qx)
        c2 = np.einsum("eqk,ek->eq", self.N2, qy)
        return a1, a2, c1, c2


def _kinematics(a1, a2, c1, c2):
    """lambda, theta' and their first and second derivatives with respect to z."""
    lam2 = a1 * a1 + a2 * a2
    lam = lam2 ** 0.5
    n = a1 * c2 - a2 * c1
    tp = n / lam2
    zero = 0 * a1
    lam_z = np.stack([a1 / lam, a2 / lam, zero, zero], axis=-1)
    n_z = np.stack([c2, -c1, -a2, a1], axis=-1)
    lam_zz = np.zeros(a1.shape + (4, 4), dtype=lam.dtype)
    lam_zz[..., 0, 0] = a2 * a2 / lam**3
    lam_zz[..., 1, 1] = a1 * a1 / lam**3
    lam_zz[..., 0, 1] = lam_zz[..., 1, 0] = -a1 * a2 / lam**3
    n_zz = np.zeros((4, 4))
    n_zz[0, 3] = n_zz[3, 0] = 1.0
    n_zz[1, 2] = n_zz[2, 1] = -1.0
    tp_z = n_z / lam2[..., None] - 2 * n[..., None] * lam_z / lam[..., None] ** 3
    outer = lambda x, y: x[..., :, None] * y[..., None, :]
    tp_zz = (n_zz / lam2[..., None, None]
             - 2 * (outer(n_z, lam_z) + outer(lam_z, n_z)) / lam[..., None, None] ** 3
             + 6 * n[..., None, None] * outer(lam_z, lam_z) / lam2[..., None, None] ** 2
             - 2 * n[..., None, None] * lam_zz / lam[..., None, None] ** 3)
    return lam, tp, lam_z, tp_z, lam_zz, tp_zz


def internal_forces(el: BeamElements, q_local, law, jacobian=True):
    """Internal virtual work per unit coefficient: the parts proportional to T, c_lambda
    and c_kappa of the residual (ne, 8) and, with jacobian=True, of the stiffness
    (ne, 8, 8).  The beam residual is T f_T + c_lambda f_lam + c_kappa f_kap."""
    lam, tp, lam_z, tp_z, lam_zz, tp_zz = _kinematics(*el.strains(q_local))
    if law == "new":
        m, m_z = tp, tp_z                                  # M / c_kappa
    elif law == "old":
        m = tp / lam
        m_z = tp_z / lam[..., None] - (tp / lam**2)[..., None] * lam_z
    else:
        raise ValueError(f"law must be 'new' or 'old', got {law!r}")
    w, Z = el.w, el.Z
    gz = {"T": lam_z, "lam": (lam - 1)[..., None] * lam_z, "kap": m[..., None] * tp_z}
    f = {k: np.einsum("eqz,eqzk->ek", w[..., None] * v, Z) for k, v in gz.items()}
    if not jacobian:
        return f
    outer = lambda x, y: x[..., :, None] * y[..., None, :]
    kzz = {"T": lam_zz,
           "lam": outer(lam_z, lam_z) + (lam - 1)[..., None, None] * lam_zz,
           "kap": outer(tp_z, m_z) + m[..., None, None] * tp_zz}
    ZT = np.swapaxes(Z, -1, -2) * w[..., None, None]
    K = {k: (ZT @ v @ Z).sum(axis=1) for k, v in kzz.items()}     # sum_q w Z^T k_zz Z
    return f, K


def pressure_load(el: BeamElements, q_local, jacobian=True):
    """Per unit p_e: int (lambda e2) . dx dl = int (-a2 dx + a1 dy) dl, (ne, 8) and its
    derivative (ne, 8, 8)."""
    a1, a2, _, _ = el.strains(q_local)
    f = np.zeros(q_local.shape, dtype=np.result_type(q_local, float))
    f[:, X_DOFS] = -np.einsum("eq,eq,eqk->ek", el.w, a2, el.N)
    f[:, Y_DOFS] = np.einsum("eq,eq,eqk->ek", el.w, a1, el.N)
    if not jacobian:
        return f
    NN1 = np.einsum("eq,eqk,eql->ekl", el.w, el.N, el.N1)
    K = np.zeros(q_local.shape + (8,))
    xd, yd = np.array(X_DOFS), np.array(Y_DOFS)
    K[:, xd[:, None], yd[None, :]] = -NN1
    K[:, yd[:, None], xd[None, :]] = NN1
    return f, K


def midpoint_weights(h):
    """Hermite interpolation at s = 1/2 of an element of length h: weights of
    (d0, d0', d1, d1')."""
    h = np.asarray(h, float)
    return [0.5 + 0 * h, h / 8, 0.5 + 0 * h, -h / 8]


def stored_energies(el: BeamElements, q_local, T, c_lambda, c_kappa, p_e):
    """Energies of the beam state: bending int c_kappa/2 theta'^2 dl (the "new" law's
    energy), stretching int T (lambda - 1) + c_lambda/2 (lambda - 1)^2 dl, and the potential
    of the external pressure -p_e int x_b' y_b dl (its time derivative is the work rate P_e
    of docs/MODEL.md)."""
    a1, a2, c1, c2 = el.strains(q_local)
    lam = (a1 * a1 + a2 * a2) ** 0.5
    tp = (a1 * c2 - a2 * c1) / lam**2
    y = 1 + np.einsum("eqk,ek->eq", el.N, q_local[:, Y_DOFS])
    return {"E_kappa": float(np.sum(el.w * c_kappa / 2 * tp**2)),
            "E_lambda": float(np.sum(el.w * (T * (lam - 1) + c_lambda / 2 * (lam - 1) ** 2))),
            "E_pe": float(-p_e * np.sum(el.w * a1 * y))}


def mass_matrix(el: BeamElements):
    """Consistent Hermite mass matrix per unit mass, int N^T N dl over the reference length,
    the same for both displacement components: (ne, 8, 8) in the local dof order.  The wall
    inertia m (docs/MODEL.md, "Optional wall effects") adds m M_b d^2q/dt^2 to the beam rows and
    the wall damping c_d adds c_d M_b dq/dt."""
    NN = np.einsum("eq,eqk,eql->ekl", el.w, el.N, el.N)
    M = np.zeros((el.ne, 8, 8))
    xd, yd = np.array(X_DOFS), np.array(Y_DOFS)
    M[:, xd[:, None], xd[None, :]] = NN
    M[:, yd[:, None], yd[None, :]] = NN
    return M
