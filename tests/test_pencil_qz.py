"""The channel's stability pencil (J, B) on a tiny mesh against dense QZ.

A very coarse channel (production geometry Lu = 5, L = 5, Ld = 30; channel_mesh counts
(2, 4, 4, 4): 363 unknowns) at a steady state with a deformed wall (Re = 30, c_lambda = 1600,
p_e = 1.95). Dense QZ (scipy.linalg.eig on the dense pencil) gives every finite eigenvalue;
solvers.eigen.eigs_near, from a fixed set of shift-invert targets covering the upper half of
the disc |mu| < 5 (conjugates are added for the real pencil), must find every one of them
in the disc to 1e-8 (relative to max(1, |mu|)) and report nothing that QZ does not have.
The default suite checks the disc |mu| < 2 (3 targets); the full disc |mu| < 5 (12 targets,
~15-30 s of ARPACK on the shared machine) is marked slow.
"""
import numpy as np
import pytest
import scipy.linalg as sla

from solvers.eigen import eigs_near
from channel.mesh import channel_mesh
from channel.model import FluidBeamModel
from channel.parameters import ModelParameters
from channel.steady import first_steady_state

AGREE = 1e-8
# targets in the upper left part of the disc (conjugates are added; QZ has nothing right of
# Re mu = -0.19 here, and the trusted discs of the right-most targets reach past the axis)
DISCS = {2.0: [-1.0, -1.0 + 1.5j, 0.0 + 1.5j],
         5.0: [complex(x, y) for x in (-4.0, -2.5, -1.0) for y in (0.0, 1.5, 3.0, 4.5)]}


@pytest.fixture(scope="module")
def pencil():
    cm = channel_mesh(counts=(2, 4, 4, 4), Lu=5.0, L=5.0, Ld=30.0)
    model = FluidBeamModel(cm)
    par = ModelParameters(re=30.0, c_lambda=1600.0)
    U = first_steady_state(model, par)[0].x
    q = model.split(U)[2]
    A, M = -model.jacobian(U, None, par), model.mass(U)
    alpha, beta = sla.eig(A.toarray(), M.toarray(), homogeneous_eigvals=True)[0]
    # finite: |beta| / |alpha| is 0 to round-off (~1e-17) for the infinite ones, > 1e-5 otherwise
    finite = np.abs(beta) > 1e-8 * np.abs(alpha)
    qz = alpha[finite] / beta[finite]
    return A, M, qz, float(np.max(q[2::4]))


def relative_distance(mu, reference):
    return np.array([np.min(np.abs(reference - m)) / max(1.0, abs(m)) for m in mu])


@pytest.mark.parametrize("radius", [2.0, pytest.param(5.0, marks=pytest.mark.slow)])
@pytest.mark.parametrize("backend", ["arpack", "slepc"])
def test_every_finite_eigenvalue_in_the_disc_agrees_with_qz(pencil, backend, radius):
    if backend == "slepc":
        pytest.importorskip("slepc4py")
    A, M, qz, wall = pencil
    assert A.shape[0] < 500 and wall > 0.05          # tiny, and the wall is deformed
    inside = qz[np.abs(qz) < radius]
    assert len(inside) > {2.0: 8, 5.0: 30}[radius]     # the disc holds many eigenvalues
    r = eigs_near(A, M, DISCS[radius], nev=12, backend=backend)
    found = r.eigenvalues
    to_qz = relative_distance(found, qz)               # nothing spurious (anywhere)
    from_qz = relative_distance(inside, found)         # nothing missed in the disc
    print(f"{backend}: {len(inside)} QZ eigenvalues in |mu| < {radius}, {len(found)} found; "
          f"max distance found -> QZ {to_qz.max():.2e}, QZ (disc) -> found {from_qz.max():.2e}; "
          f"rightmost {qz[np.argmax(qz.real)]:.6f}")
    assert to_qz.max() <= AGREE
    assert from_qz.max() <= AGREE, inside[from_qz > AGREE]
    assert np.all(r.scaled_residuals < 1e-9)
