"""Scatter of element arrays into the reduced global system, precomputed once.

The discrete equations are written on "full" spaces (every velocity node, every pressure
node, every beam dof, and the nodal mesh displacement/velocity fields of the ALE map), but
solved on the reduced unknowns: Dirichlet dofs removed, the momentum rows of the beam's
fluid nodes moved into the beam rows (the fluid load as a reaction), and the mesh fields
expressed through the beam dofs by the spine map.  All of that is linear and fixed, so it
is a fixed linear map from element-local entries to the entries of one sparse pattern.

`Scatter` builds that map once per block (a sparse matrix T with T @ local.ravel() = the
block's contribution to the global data array) and then every assembly is a few sparse
matrix-vector products: no COO sorting, no sparse matrix products, no fancy indexing.
J, B and J + c B all share one pattern, so PARDISO's symbolic analysis is reused.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def _targets(P, idx, axis):
    """For each index in idx, its targets and weights in the sparse map P.

    axis=0: P maps full rows -> reduced rows, P has shape (n_red, n_full); targets of a full
    index are the nonzeros of its column.  axis=1: P has shape (n_full, n_red); targets are
    the nonzeros of its row.  Returns (owner position in idx, target, weight)."""
    P = P.tocsc() if axis == 0 else P.tocsr()
    start, stop = P.indptr[idx], P.indptr[idx + 1]
    counts = stop - start
    owner = np.repeat(np.arange(len(idx)), counts)
    offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    k = np.repeat(start, counts) + offs
    return owner, P.indices[k], P.data[k]


class Scatter:
    """One sparse pattern for the reduced matrices and the blocks that feed it.

    Call `add_block(name, rows, cols, row_map, col_map)` for every element block: rows
    (ne, nr) and cols (ne, nc) are full-space indices of the element's local rows and
    columns; row_map (n, n_full_rows) and col_map (n_full_cols, n) are the sparse maps from
    full space to reduced system.  Then `finalize()`, and `matrix({name: local, ...})`
    returns the CSR matrix sum_blocks T_block @ local_block.ravel().
    """

    def __init__(self, n):
        self.n = n
        self._pending = {}
        self.blocks = {}
        self._combined = {}

    def add_block(self, name, rows, cols, row_map, col_map):
        ne, nr = rows.shape
        nc = cols.shape[1]
        # local entry (e, i, j) has flat index (e * nr + i) * nc + j
        R = np.repeat(rows.ravel(), nc)
        C = np.broadcast_to(cols[:, None, :], (ne, nr, nc)).ravel()
        local = np.arange(R.size)
        o1, rt, rw = _targets(row_map, R, axis=0)
        local1, C1 = local[o1], C[o1]
        o2, ct, cw = _targets(col_map, C1, axis=1)
        self._pending[name] = (rt[o2], ct, rw[o2] * cw, local1[o2], ne * nr * nc, (ne, nr, nc))

    def finalize(self):
        rows = np.concatenate([p[0] for p in self._pending.values()])
        cols = np.concatenate([p[1] for p in self._pending.values()])
        key = rows.astype(np.int64) * self.n + cols
        uniq, pos = np.unique(key, return_inverse=True)
        self.rows, self.cols = (uniq // self.n).astype(np.int32), (uniq % self.n).astype(np.int32)
        self.nnz = len(uniq)
        # the pattern's CSR order equals the sorted key order
        self.indptr = np.searchsorted(self.rows, np.arange(self.n + 1)).astype(np.int32)
        start = 0
        for name, (rt, ct, w, loc, nloc, shape) in self._pending.items():
            k = len(rt)
            self.blocks[name] = (sp.csr_matrix((w, (pos[start:start + k], loc)),
                                               shape=(self.nnz, nloc)), shape)
            start += k
        self._pending = {}

    def data(self, locals_by_block):
        """Global data array of sum over blocks of their scattered local arrays: one sparse
        matrix-vector product with the blocks' maps side by side (built once per set of
        block names), which saves a full-length temporary and addition per block."""
        names = tuple(locals_by_block)
        if names not in self._combined:
            for name in names:
                if name not in self.blocks:
                    raise KeyError(f"unknown block {name!r}")
            self._combined[names] = sp.hstack([self.blocks[n][0] for n in names], format="csr")
        for name, local in locals_by_block.items():
            if local.shape != self.blocks[name][1]:
                raise ValueError(f"block {name}: local array has shape {local.shape}, "
                                 f"expected {self.blocks[name][1]}")
        flat = np.concatenate([np.ravel(locals_by_block[n]) for n in names])
        T = self._combined[names]
        if np.iscomplexobj(flat):
            return T @ flat.real + 1j * (T @ flat.imag)
        return T @ flat

    def matrix(self, data):
        """CSR matrix on the shared pattern with the given data array."""
        return sp.csr_matrix((data, self.cols, self.indptr), shape=(self.n, self.n))

    def position(self, rows, cols):
        """Positions in the data array of the given (row, col) entries (must be in the pattern)."""
        key = np.asarray(rows, np.int64) * self.n + np.asarray(cols)
        uniq = self.rows.astype(np.int64) * self.n + self.cols
        pos = np.searchsorted(uniq, key)
        if np.any(uniq[np.minimum(pos, len(uniq) - 1)] != key):
            raise KeyError("entry not in the sparse pattern")
        return pos
