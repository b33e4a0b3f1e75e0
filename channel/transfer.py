"""Moving a state (or an eigenvector) from one channel mesh to another of the same geometry.

Both meshes discretise the same reference rectangle [-Lu, L + Ld] x [0, 1] (the ALE form
lives on it, so fields are compared there, not on the deformed domain):
- the P2 velocity and the P1 pressure are evaluated at the other mesh's nodes (exact for
  the finite element functions: interpolation, no projection);
- the cubic Hermite beam displacement is evaluated, with its l-derivative, at the other
  mesh's beam nodes.
A transferred state is a starting guess, not a solution: Newton on the new mesh finishes
it (a few iterations from a converged neighbouring level), which is how a Hopf point is
relocated on the next rung of a mesh ladder (bifurc.resolution).

`linear=True` transfers a perturbation (an eigenvector, a tangent): its Dirichlet values
are zero, so the inlet profile is not added.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import beam as bm

__all__ = ["transfer_state", "beam_evaluation"]


def _same_geometry(a, b):
    ga, gb = (a.cmesh.Lu, a.cmesh.L, a.cmesh.Ld), (b.cmesh.Lu, b.cmesh.L, b.cmesh.Ld)
    if not np.allclose(ga, gb, rtol=0, atol=1e-12):
        raise ValueError(f"transfer needs the same channel geometry (Lu, L, Ld): {ga} vs {gb}")
    if a.elastic != b.elastic:
        raise ValueError("transfer needs both models elastic or both rigid")


def beam_evaluation(nodes, q, at):
    """(dx, dx', dy, dy') at abscissae `at` of the Hermite displacement with full dofs q on
    the beam with element ends `nodes`: shape (len(at), 4), the dof layout of channel/beam.py."""
    nodes, at = np.asarray(nodes, float), np.asarray(at, float)
    e = np.clip(np.searchsorted(nodes, at, side="right") - 1, 0, len(nodes) - 2)
    h = np.diff(nodes)[e]
    s = (at - nodes[e]) / h
    out = np.empty((len(at), 4), dtype=np.result_type(q, float))
    for k in range(len(at)):
        N, N1, _ = bm.hermite(np.array([s[k]]), np.array([h[k]]))
        local = q[4 * e[k] + np.arange(8)]
        for comp, dofs in ((0, bm.X_DOFS), (2, bm.Y_DOFS)):
            out[k, comp] = N[0, 0] @ local[dofs]
            out[k, comp + 1] = N1[0, 0] @ local[dofs]
    return out


def _cells(cmesh, x):
    """The triangle of the tensor mesh (channel/mesh.py) holding each point of x (2, n):
    its column and row by bisection on the grid lines, then the half of the quad split
    along the diagonal v00-v11 (first all lower-right halves, then all upper-left ones, as
    channel_mesh builds them).  scikit-fem's general finder searches every element for a
    point it misses by round-off, which needs n x (elements) memory on fine meshes."""
    xs, ys = cmesh.xs, cmesh.ys
    i = np.clip(np.searchsorted(xs, x[0], side="right") - 1, 0, len(xs) - 2)
    j = np.clip(np.searchsorted(ys, x[1], side="right") - 1, 0, len(ys) - 2)
    ny = len(ys) - 1
    s = (x[0] - xs[i]) / (xs[i + 1] - xs[i])
    t = (x[1] - ys[j]) / (ys[j + 1] - ys[j])
    quad = i * ny + j
    return np.where(t <= s, quad, (len(xs) - 1) * ny + quad)


def _probes(basis, cmesh, x):
    """Sparse matrix of the values of `basis` functions at the points x (2, n)."""
    p = cmesh.mesh.p
    x = np.clip(x, p.min(axis=1, keepdims=True), p.max(axis=1, keepdims=True))
    cells = _cells(cmesh, x)
    ref = basis.mapping.invF(x[:, :, None], tind=cells)[:, :, 0]
    if np.any(ref < -1e-9) or np.any(ref.sum(axis=0) > 1 + 1e-9):
        raise RuntimeError("transfer: a point was located in the wrong triangle (mesh layout changed?)")
    phis = np.array([basis.elem.gbasis(basis.mapping, ref[:, :, None], k, tind=cells)[0]
                     for k in range(basis.Nbfun)])[..., 0]                  # (Nbfun, n)
    rows = np.tile(np.arange(x.shape[1]), basis.Nbfun)
    cols = basis.element_dofs[:, cells].ravel()
    return sp.csr_matrix((phis.ravel(), (rows, cols)), shape=(x.shape[1], basis.N))


def transfer_state(src, dst, U, linear=False):
    """U (reduced vector of the model `src`) as a reduced vector of the model `dst`.

    src, dst: channel.model.FluidBeamModel (or anything with the ChannelLayout attributes)
    on meshes of the same geometry.  Wall-velocity unknowns (wall inertia) are not moved."""
    _same_geometry(src, dst)
    if src.v_slice is not None or dst.v_slice is not None:
        raise ValueError("transfer of wall-velocity unknowns is not implemented")
    U = np.asarray(U)
    dtype = np.result_type(U, float)
    u, p, q = src.split(U)
    if linear:                      # a perturbation: no inlet profile
        u = u.astype(dtype).copy()
        u.ravel()[np.setdiff1d(np.arange(2 * src.nV), src.vel_free)] = 0.0
    Pv = _probes(src.V, src.cmesh, dst.V.doflocs)            # (dst nV, src nV)
    Pp = _probes(src.Q, src.cmesh, dst.Q.doflocs)
    u_dst = np.vstack([Pv @ u[0], Pv @ u[1]])
    out = np.zeros(dst.n, dtype)
    out[:dst.n_vel] = u_dst.ravel()[dst.vel_free]
    out[dst.p_slice] = Pp @ p
    if dst.elastic:
        vals = beam_evaluation(src.beam.nodes, q, dst.beam.nodes)
        q_dst = vals.ravel()
        out[dst.b_slice] = q_dst[dst.beam_free]
    return out
