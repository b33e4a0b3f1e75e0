"""Reference mesh of the collapsible channel: a graded tensor-product triangulation.

The fluid lives on the fixed reference rectangle [-Lu, L + Ld] x [0, 1].  Its columns in
section B (0 <= x <= L) are the spines of the ALE map: the node at height fraction eta on
the column through abscissa xi sits at (xi + eta dx_b(xi), eta (1 + dy_b(xi))) when the beam
is displaced by (dx_b, dy_b).  Every P2 node of the mesh lies on a vertical grid line or
halfway between two, so every node of section B rides on the spine through a P2 node of
the beam (an element end or midpoint).

Grading: columns cluster towards both beam ends (x = 0 and x = L), rows towards both walls.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skfem import MeshTri

# name -> (columns in A, columns in B = beam elements, columns in C, rows)
LEVELS = {
    "coarse": (8, 30, 54, 16),      # 2 944 triangles
    "medium": (20, 80, 130, 28),    # 12 880 triangles
    "fine": (40, 140, 204, 48),     # 36 864 triangles, 140 beam elements
    # fine with section C's columns and the rows x1.5: the counts the c_lambda = 100 Hopf
    # family needs (benchmarks/dynamic_resolution.py: A and B changed it by 0 and 0.03 in Re
    # at x1.5, C and the rows by 0.44 and 0.49)
    "dynamic": (40, 140, 306, 72),  # 69 984 triangles, 314 659 dofs
}


def scaled_count(count, scale):
    """A mesh count times scale, rounded to an even number (at least 2), as every refinement
    family here rounds it."""
    return max(2, 2 * int(round(count * scale / 2)))


def check_level(level):
    if level not in LEVELS:
        raise ValueError(f"mesh level must be one of {', '.join(LEVELS)}; got {level!r}")
    return level


def _geometric(n, length, h_fine, growth=1.15):
    """n intervals on [0, length] starting with size h_fine at 0, growing by `growth` per
    interval up to a cap chosen so that they fill the length (a faster growth if even
    uncapped growth falls short)."""
    k = np.arange(n)
    if n * h_fine >= length:
        return np.linspace(0.0, length, n + 1)
    total = lambda q, cap: np.minimum(h_fine * q ** k, cap).sum()
    if total(growth, np.inf) < length:                   # grow faster, no cap
        lo, hi = growth, 2.0 * growth
        while total(hi, np.inf) < length:
            hi *= 2
        for _ in range(200):
            q = 0.5 * (lo + hi)
            lo, hi = (q, hi) if total(q, np.inf) < length else (lo, q)
        sizes = h_fine * q ** k
    else:
        lo, hi = h_fine, length
        for _ in range(200):                            # bisection for the cap
            cap = 0.5 * (lo + hi)
            lo, hi = (cap, hi) if total(growth, cap) < length else (lo, cap)
        sizes = np.minimum(h_fine * growth ** k, cap)
    return np.concatenate([[0.0], np.cumsum(sizes)]) * length / sizes.sum()


def _two_sided(n, length, ratio):
    """n intervals (n even) on [0, length], mirror symmetric, the end sizes `ratio` times
    smaller than the middle ones (sizes follow a cosine profile)."""
    # size(s) proportional to 1 + a (1 - cos(2 pi s)) ... written as a smooth map of [0, 1]
    a = (ratio - 1) / 2
    s = np.linspace(0.0, 1.0, n + 1)
    x = s * (1 + a) - a * np.sin(2 * np.pi * s) / (2 * np.pi)
    return length * x / x[-1]


def graded_lines(n_a, n_b, n_c, n_y, Lu, L, Ld, ratio_b=3.0, ratio_y=9.0, outlet_refinement=32.0):
    """Grid lines (xs, ys) of the reference mesh: the beam columns are `ratio_b` times finer
    at the beam ends than in the middle; section A grows geometrically away from the beam,
    starting from the beam's end size; section C does so from both of its ends, because the
    outlet corners (traction-free outlet meeting no-slip walls) are singular and their
    error shifts the pressure level of the whole channel: with C coarse at the outlet the
    pressure at the beam (and the limit points, which move by ~0.1 in Re per 1e-3 in
    pressure) did not even converge monotonically.  The last column is `outlet_refinement`
    times finer than the beam's end columns and the rows are `ratio_y` times finer at the
    walls than in the middle: measured in the rigid channel at Re = 200 (coarse * 1, 2, 3),
    the pressure at the beam then converges at order ~1.3 instead of ~0.7 (the corner
    singularity), with an error of ~5e-5 left at coarse * 3."""
    if n_b % 2 or n_y % 2:
        raise ValueError("beam columns and rows must be even (the beam midpoint is a node)")
    xb = _two_sided(n_b, L, ratio_b)
    h_end = xb[1] - xb[0]
    xa = -_geometric(n_a, Lu, h_end)[::-1]
    half = n_c // 2
    to_mid = _geometric(n_c - half, Ld / 2, h_end)                 # from the beam end
    from_mid = Ld - _geometric(half, Ld / 2, h_end / outlet_refinement)[::-1]   # to the outlet
    xc = L + np.concatenate([to_mid, from_mid[1:]])
    xs = np.concatenate([xa, xb[1:], xc[1:]])
    ys = _two_sided(n_y, 1.0, ratio_y)
    return xs, ys


@dataclass
class ChannelMesh:
    """The fixed reference mesh, its sections and its spines."""
    level: str
    mesh: MeshTri
    xs: np.ndarray          # vertical grid lines
    ys: np.ndarray          # horizontal grid lines
    Lu: float
    L: float
    Ld: float
    counts: tuple = ()      # (columns in A, B, C, rows) it was built from

    @property
    def beam_nodes(self):
        """Abscissae of the beam element ends (the grid lines of section B)."""
        return self.xs[(self.xs >= -1e-12) & (self.xs <= self.L + 1e-12)]

    @property
    def n_beam_elements(self):
        return len(self.beam_nodes) - 1

    @property
    def n_triangles(self):
        return self.mesh.t.shape[1]

    def smallest_element_size(self):
        """Shortest edge of the reference mesh."""
        p, e = self.mesh.p, self.mesh.facets
        return float(np.min(np.linalg.norm(p[:, e[0]] - p[:, e[1]], axis=0)))


def channel_mesh(level="coarse", Lu=5.0, L=5.0, Ld=30.0, scale=1.0, counts=None) -> ChannelMesh:
    """Build the reference mesh of a named level (see LEVELS).  scale != 1 multiplies every
    count of the level (rounded to even numbers) with the same grading: a systematic
    refinement family for convergence studies, named e.g. "coarse*2".  counts = (columns in
    A, B, C, rows) overrides the level's counts (for studies of one direction)."""
    if counts is not None:
        # counts that are a named level's on its geometry are that level (the dynamic
        # family's x1.5 rung is `dynamic`, and gets its validity record)
        named = [k for k, v in LEVELS.items() if v == tuple(counts)] if (Lu, L, Ld) == (5.0, 5.0, 30.0) else []
        level = named[0] if named else "custom" + "x".join(map(str, counts))
    counts = counts or LEVELS[check_level(level)]
    if scale != 1.0:
        counts = tuple(scaled_count(c, scale) for c in counts)
        level = f"{level}*{scale:g}"
    n_a, n_b, n_c, n_y = counts
    xs, ys = graded_lines(n_a, n_b, n_c, n_y, Lu, L, Ld)
    X, Y = np.meshgrid(xs, ys, indexing="ij")            # vertex (i, j) -> i * ny1 + j
    ny1 = len(ys)
    p = np.vstack([X.ravel(), Y.ravel()])
    i, j = np.meshgrid(np.arange(len(xs) - 1), np.arange(ny1 - 1), indexing="ij")
    v00 = (i * ny1 + j).ravel()
    v10, v01, v11 = v00 + ny1, v00 + 1, v00 + ny1 + 1
    # every quad split along the same diagonal: its midpoint lies halfway between spines
    t = np.hstack([np.vstack([v00, v10, v11]), np.vstack([v00, v11, v01])])
    return ChannelMesh(level, MeshTri(p, t), xs, ys, Lu, L, Ld, tuple(int(c) for c in counts))
