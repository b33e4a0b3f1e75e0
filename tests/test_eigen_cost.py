"""The default eigen strategy of bifurc.stability against the original one.

DEFAULT_STRATEGY ("targets_wide": the same targets, nev, tolerance and residual test, a
wider Krylov space) must find every eigenvalue with Re mu > -0.5 and |Im mu| <= omega_max
that the original strategy ("targets") finds, to the same accuracy, with fewer
applications of (A - sigma B)^{-1} (benchmarks/eigen_cost.py measures the cost).

- tiny channel (363 unknowns, tests/test_pencil_qz.py's mesh) at two states: both
  strategies against dense QZ: nothing spurious, nothing missed inside the trusted discs;
- coarse channel (slow), lower branch at c_lambda = 1600, Re = 210 and c_lambda = 100,
  Re = 480: every eigenvalue of the region that the original strategy finds with two
  different random starts is found.  (Both strategies depend on the start in one place:
  the dense, ill-conditioned cluster near Re mu = -0.45 at 1600/210 on the rim of the disc
  of target 0, where the original one finds the pair -0.4607 +- 0.1784i with seed 0 and not
  with seeds 1 and 2: what only one start finds is not a property of the strategy.)
"""
import numpy as np
import pytest
import scipy.linalg as sla

from bifurc.stability import DEFAULT_BAND, DEFAULT_STRATEGY, STRATEGIES, spectrum

REGION_RE = -0.5
AGREE = 1e-8


class Pencil:
    """A problem with a fixed pencil: jacobian = -A (so J = A), mass = M."""

    def __init__(self, A, M):
        self.A, self.M = A, M

    def jacobian(self, u, p):
        return -self.A

    def mass(self, u, p):
        return self.M


def in_region(mu, omega_max=DEFAULT_BAND[0]):
    return mu[(mu.real > REGION_RE) & (np.abs(mu.imag) <= omega_max)]


def distance(mu, reference):
    """For each mu, the relative distance to the nearest reference eigenvalue."""
    return np.array([np.min(np.abs(reference - m)) / max(1.0, abs(m)) for m in mu]) \
        if len(reference) else np.full(len(mu), np.inf)


def test_default_is_the_wide_targets_strategy():
    assert DEFAULT_STRATEGY == "targets_wide" and not STRATEGIES[DEFAULT_STRATEGY]["reuse"]
    with pytest.raises(ValueError, match="strategy"):
        spectrum(Pencil(None, None), None, 0.0, strategy="cayley")


@pytest.fixture(scope="module", params=[(30.0, 1600.0, 1.95), (60.0, 100.0, 1.95)],
                ids=["re30-cl1600", "re60-cl100"])
def tiny_pencil(request):
    from channel.mesh import channel_mesh
    from channel.model import FluidBeamModel
    from channel.parameters import ModelParameters
    from channel.steady import first_steady_state
    re, cl, pe = request.param
    model = FluidBeamModel(channel_mesh(counts=(2, 4, 4, 4), Lu=5.0, L=5.0, Ld=30.0))
    par = ModelParameters(re=re, c_lambda=cl, p_e=pe)
    U = first_steady_state(model, par)[0].x
    A, M = -model.jacobian(U, None, par), model.mass(U)
    alpha, beta = sla.eig(A.toarray(), M.toarray(), homogeneous_eigvals=True)[0]
    finite = np.abs(beta) > 1e-8 * np.abs(alpha)
    return A, M, alpha[finite] / beta[finite]


@pytest.mark.parametrize("backend", ["arpack", "slepc"])
def test_tiny_channel_both_strategies_against_qz(tiny_pencil, backend):
    if backend == "slepc":
        pytest.importorskip("slepc4py")
    A, M, qz = tiny_pencil
    pb = Pencil(A, M)
    old = spectrum(pb, None, 0.0, nev=6, band=DEFAULT_BAND, backend=backend, strategy="targets")
    new = spectrum(pb, None, 0.0, nev=6, band=DEFAULT_BAND, backend=backend)
    assert new.stats["strategy"] == DEFAULT_STRATEGY and old.stats["ncv"] is None and new.stats["ncv"] == 30
    assert "strategy targets_wide" in new.band and "trusted discs" in new.band
    for s in (old, new):
        assert distance(s.eigenvalues, qz).max() <= AGREE            # nothing spurious
        assert np.all(s.residuals < 1e-8)
    # nothing the original finds in the region is missing, and the trusted discs hold
    # every QZ eigenvalue of the region
    assert distance(in_region(old.eigenvalues), new.eigenvalues).max(initial=0.0) <= AGREE
    discs = list(zip(new.targets, new.stats["trust_radius"]))
    inside = np.array([m for m in in_region(qz) if any(abs(m - t) < r * (1 - 1e-6) for t, r in discs)])
    assert len(inside) >= 2
    assert distance(inside, new.eigenvalues).max() <= AGREE
    print(backend, f"{len(in_region(qz))} QZ eigenvalues in the region, {len(inside)} in the discs; "
          f"solves old {old.stats['solves']}, new {new.stats['solves']}")


@pytest.mark.slow
@pytest.mark.parametrize("state", [(1600.0, 210.0, 4), (100.0, 480.0, 20)], ids=["cl1600-re210", "cl100-re480"])
def test_coarse_lower_branch_new_finds_what_the_original_finds(channel, state):
    """state: c_lambda, Re, and how many eigenvalues of the region the original finds with
    both starts at least (measured 4 and 26: at 1600/210 most of the region's eigenvalues
    are members of the start-dependent cluster, see the module notes)."""
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    cl, re, at_least = state
    ch = channel("coarse")
    st = ch.steady(make_parameters(re=re, c_lambda=cl), branch="lower")
    assert st.branch == "lower"
    pb = ChannelProblem(ch, st.par)
    A, M = -pb.jacobian(st.U, re), pb.mass(st.U, re)
    from solvers.eigen import eigs_near
    targets = [0.0, 1j, 2j, 3j]
    old = [eigs_near(A, M, targets, nev=6, ncv=20, seed=seed, backend="slepc") for seed in (0, 1)]
    new = spectrum(pb, st.U, re)                      # the default: band, strategy, nev 6
    robust = [m for m in in_region(old[0].eigenvalues)
              if distance([m], old[1].eigenvalues)[0] <= AGREE]
    missing = [m for m in robust if distance([m], new.eigenvalues)[0] > AGREE]
    print(f"{cl:g}/{re:g}: {len(robust)} eigenvalues of the region found by the original with both "
          f"starts, missing in the new: {missing}; solves {old[0].solves} -> {new.stats['solves']}")
    print("  found with both starts:", np.round(np.sort_complex(np.array(robust)), 5))
    print("  found with one start only:", np.round([m for m in in_region(old[0].eigenvalues) if m not in robust], 5))
    assert len(robust) >= at_least and not missing
    assert np.all(new.residuals < 1e-8)
    assert np.all(old[0].scaled_residuals < 1e-8) and new.stats["solves"] < old[0].solves


def _block_pencil():
    """A real pencil with known eigenvalues: a dense real cluster near 0, a dense cluster
    of pairs near 2.9i, the pair 0.01 +- 0.4i between them, and far stable ones."""
    blocks, known = [], []
    for k in range(1, 21):
        blocks.append(np.array([[-0.01 * k]]))
        known.append(-0.01 * k)
    for k in range(11):
        a, b = -0.05, 2.9 + 0.01 * k
        blocks.append(np.array([[a, b], [-b, a]]))
        known += [a + 1j * b, a - 1j * b]
    blocks.append(np.array([[0.01, 0.4], [-0.4, 0.01]]))
    known += [0.01 + 0.4j, 0.01 - 0.4j]
    for k in range(40):
        blocks.append(np.array([[-5.0 - k]]))
        known.append(-5.0 - k)
    import scipy.sparse as sp
    A = sp.block_diag(blocks, format="csr")
    return A, sp.identity(A.shape[0], format="csr"), np.array(known)


@pytest.mark.parametrize("backend", ["arpack", "slepc"])
def test_a_band_leaves_no_gap_along_the_axis(backend):
    """Targets 0 and 3i alone (nev 6) see only the two clusters: their trusted discs leave
    the axis from about 0.06 to 2.85 uncovered and the unstable pair 0.01 + 0.4i is missed.
    The band search adds targets in the gaps until the strip |Re mu| <= AXIS_STRIP is
    covered, and finds it."""
    if backend == "slepc":
        pytest.importorskip("slepc4py")
    from bifurc.stability import AXIS_STRIP
    A, M, known = _block_pencil()
    pb = Pencil(A, M)
    explicit = spectrum(pb, None, 0.0, nev=6, targets=[0.0, 3j], backend=backend)
    assert distance([0.01 + 0.4j], explicit.eigenvalues)[0] > 1e-3        # the gap
    band = spectrum(pb, None, 0.0, nev=6, band=(3.0, 2), backend=backend)
    assert distance([0.01 + 0.4j], band.eigenvalues)[0] <= AGREE and band.unstable_count == 2
    assert len(band.targets) > 2 and "added to cover the axis" in band.band
    assert f"|Re mu| <= {AXIS_STRIP:g}, 0 <= Im mu <= 3 is covered" in band.band
    assert distance(band.eigenvalues, known).max() <= AGREE              # nothing spurious
