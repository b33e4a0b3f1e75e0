"""Model pencils (A, M) with known structure, for the eigen solvers' tests and benchmarks.

`oseen_beam_pencil` is a small model of the linearised Navier-Stokes-beam DAE: a MAC
(staggered finite difference) Oseen problem in a box with a parabolic base flow, pressure
pinned in one cell, and a massless beam along the top wall. Its mass matrix M is singular
and not symmetric, like B in docs/MODEL.md:
- zero rows and columns for the pressures (incompressibility is algebraic),
- zero rows for the beam (massless: its equation is algebraic),
- nonzero beam columns in the fluid momentum rows (the ALE term -(d u0/dy) (y/H) dh/dt).

`with_oscillator` appends a 2x2 block with eigenvalues a +- i omega exactly, coupled one way
(block upper triangular), so the pencil keeps every old eigenvalue and gains that pair.

tests/test_eigen_pencils.py checks that they are what they claim; tests/test_eigen.py and
benchmarks/eigen_bench.py use them.
"""
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp


def _second_difference(n, h, ends="dirichlet"):
    """1-D second difference: nodes strictly inside a Dirichlet interval, or cell centres
    next to a no-slip wall (ghost value -u, hence -3 on the end diagonal)."""
    main = -2.0 * np.ones(n)
    if ends == "wall":
        main[0] = main[-1] = -3.0
    return sp.diags([np.ones(n - 1), main, np.ones(n - 1)], [-1, 0, 1]) / h**2


def _first_difference(n, h):
    """Central first difference (skew), zero outside."""
    return sp.diags([-np.ones(n - 1), np.ones(n - 1)], [-1, 1]) / (2 * h)


def oseen_beam_pencil(nx=24, ny=12, viscosity=0.05, speed=1.0, ale=0.3, stiffness=5.0):
    """Return (A, M) with A = -dF/dU, unknowns ordered (u, v, p, h).

    Box [0, nx/ny] x [0, 1], nx x ny cells of size 1/ny. u lives on vertical faces, v on
    horizontal faces, p at cell centres (the last cell's pressure is pinned, otherwise the
    constant pressure makes the pencil singular), h (beam displacement) at the top-wall
    cell centres, clamped at both ends.
    """
    h = 1.0 / ny
    ix, iy = sp.identity(nx), sp.identity(ny)
    ixm, iym = sp.identity(nx - 1), sp.identity(ny - 1)
    y_u = (np.arange(ny) + 0.5) * h                      # heights of the u rows
    y_v = (np.arange(1, ny)) * h                         # heights of the v rows
    base = lambda y: 4.0 * speed * y * (1.0 - y)         # parabolic base flow u0(y)

    # Momentum: viscosity * Laplacian - u0(y) d/dx (Oseen convection), x-index fastest.
    lap_u = sp.kron(iy, _second_difference(nx - 1, h)) + \
        sp.kron(_second_difference(ny, h, "wall"), ixm)
    lap_v = sp.kron(iym, _second_difference(nx, h, "wall")) + \
        sp.kron(_second_difference(ny - 1, h), ix)
    conv_u = sp.diags(np.repeat(base(y_u), nx - 1)) @ sp.kron(iy, _first_difference(nx - 1, h))
    conv_v = sp.diags(np.repeat(base(y_v), nx)) @ sp.kron(iym, _first_difference(nx, h))
    K = sp.block_diag([viscosity * lap_u - conv_u, viscosity * lap_v - conv_v])

    # Pressure gradient (faces from cell centres); divergence is -G^T.
    grad_1d = lambda n: sp.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n)) / h
    G = sp.vstack([sp.kron(iy, grad_1d(nx)), sp.kron(grad_1d(ny), ix)]).tocsc()[:, :-1]

    # Beam: tension * h'' - stiffness * h = top-cell pressure (massless, algebraic rows).
    n_b = nx
    top_cells = sp.csr_matrix((np.ones(nx), (np.arange(nx), (ny - 1) * nx + np.arange(nx))),
                              shape=(n_b, nx * ny)).tocsc()[:, :-1]
    beam = 0.01 * _second_difference(n_b, h) - stiffness * sp.identity(n_b)

    # ALE: u at (face i, height y) feels the mesh velocity y dh/dt (spine map, channel height
    # 1) through the base shear du0/dy, with dh/dt averaged from the beam cells on either
    # side of the face. (The sign is the one that keeps this toy pencil stable.)
    shear = 4.0 * speed * (1.0 - 2.0 * y_u)
    u_face = np.arange(nx - 1)
    rows = np.tile((np.arange(ny)[:, None] * (nx - 1) + u_face[None, :]).ravel(), 2)
    cols = np.concatenate([np.tile(u_face, ny), np.tile(u_face + 1, ny)])
    vals = np.tile(np.repeat(0.5 * ale * shear * y_u, nx - 1), 2)
    n_u, n_v, n_p = (nx - 1) * ny, nx * (ny - 1), nx * ny - 1
    E = sp.csr_matrix((vals, (rows, cols)), shape=(n_u + n_v, n_b))

    Z = lambda r, c: sp.csr_matrix((r, c))
    n_vel = n_u + n_v
    A = sp.bmat([[K, -G, Z(n_vel, n_b)],
                 [-G.T, Z(n_p, n_p), Z(n_p, n_b)],
                 [Z(n_b, n_vel), top_cells, beam]]).tocsr()
    M = sp.bmat([[sp.identity(n_vel), Z(n_vel, n_p), E],
                 [Z(n_p, n_vel), Z(n_p, n_p), Z(n_p, n_b)],
                 [Z(n_b, n_vel), Z(n_b, n_p), Z(n_b, n_b)]]).tocsr()
    return A, M


def with_oscillator(A, M, real_part, omega, coupling=0.5, seed=1):
    """Append the block [[a, w], [-w, a]] (eigenvalues a +- i w, M block = identity) with a
    one-way sparse random coupling into the old rows of A and M."""
    rng = np.random.default_rng(seed)
    n = A.shape[0]
    oscillator = sp.csr_matrix(np.array([[real_part, omega], [-omega, real_part]]))
    couple_A = sp.random(n, 2, density=0.05, random_state=rng) * coupling
    couple_M = sp.random(n, 2, density=0.05, random_state=rng) * coupling
    A2 = sp.bmat([[A, couple_A], [None, oscillator]]).tocsr()
    M2 = sp.bmat([[M, couple_M], [None, sp.identity(2)]]).tocsr()
    return A2, M2


def low_rank_mass_pencil(n=300, rank=4, seed=2):
    """A well-conditioned sparse A and an M of rank 4: exactly 4 finite eigenvalues, so a
    request for 6 can only be answered with 4 (the rest are infinite)."""
    rng = np.random.default_rng(seed)
    A = -3.0 * sp.identity(n) + sp.random(n, n, density=0.01, random_state=rng)
    U = sp.random(n, rank, density=0.3, random_state=rng)
    V = sp.random(n, rank, density=0.3, random_state=rng)
    return A.tocsr(), (U @ V.T).tocsr()


def finite_eigenvalues_qz(A, M, bound=1e6):
    """Finite eigenvalues of the pencil by dense QZ. Infinite ones have beta ~ 0; Jordan
    blocks at infinity (index 2, like Stokes) are perturbed to |mu| ~ 1/sqrt(eps), hence the
    bound."""
    alpha, beta = sla.eig(A.toarray(), M.toarray(), right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-12 * np.abs(alpha)
    mu = alpha[finite] / beta[finite]
    return mu[np.abs(mu) < bound]


@lru_cache(maxsize=None)
def pencil(name):
    """(A, M, finite QZ eigenvalues) for a named test case, computed once per session."""
    if name == "oseen_beam":          # 24 x 12 cells: 851 unknowns
        A, M = oseen_beam_pencil()
    elif name == "imaginary_pair":    # a pair at +-1i exactly, stable everything else
        A, M = with_oscillator(*oseen_beam_pencil(16, 8), real_part=0.0, omega=1.0)
    elif name == "far_unstable":      # stable cluster near 0, an unstable pair at 0.05 +- 2i
        A, M = with_oscillator(*oseen_beam_pencil(20, 10, viscosity=0.003, speed=0.3),
                               real_part=0.05, omega=2.0)
    elif name == "low_rank_mass":
        A, M = low_rank_mass_pencil()
    else:
        raise KeyError(name)
    return A, M, finite_eigenvalues_qz(A, M)


# The pencils must have the structure the eigen tests rely on.
