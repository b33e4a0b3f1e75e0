"""The default eigen strategy of bifurc.stability against the original one.

DEFAULT_STRATEGY ("block_strip": shift-invert Arnoldi from one shift per 1.5 of omega,
solvers.eigen_block) converges to tol every eigenvalue in the strip |Re mu| <= AXIS_STRIP
along the band and accepts the others in its discs at a looser tolerance once the sign of
their real part is certain.  So it must find every eigenvalue of the strip that the
original strategy ("targets": one Krylov-Schur run per target) finds, to the same
accuracy, report nothing that is not an eigenvalue, and give the same unstable count
(benchmarks/eigen_cost.py measures the cost; benchmarks/eigen_strategy_trace.py compared
the two along the medium c_lambda = 100 and coarse c_lambda = 1600 traces: identical
counts and Hopf points).

- tiny channel (363 unknowns, tests/test_pencil_qz.py's mesh) at two states: both
  strategies against dense QZ;
- coarse channel (slow), lower branch at c_lambda = 1600, Re = 210 and c_lambda = 100,
  Re = 480: every eigenvalue of the strip that the original strategy finds with two
  different random starts is found, and the unstable counts agree.
"""
import numpy as np
import pytest
import scipy.linalg as sla

from bifurc.stability import AXIS_STRIP, DEFAULT_BAND, DEFAULT_STRATEGY, STRATEGIES, spectrum

AGREE = 1e-8
LOOSE = 1e-5            # eigenvalues off the strip: accepted at the loose tolerance 1e-6


class Pencil:
    """A problem with a fixed pencil: jacobian = -A (so J = A), mass = M."""

    def __init__(self, A, M):
        self.A, self.M = A, M

    def jacobian(self, u, p):
        return -self.A

    def mass(self, u, p):
        return self.M


def in_strip(mu, omega_max=DEFAULT_BAND[0], edge=1.0):
    """The eigenvalues of the strip |Re mu| <= edge * AXIS_STRIP, |Im mu| <= omega_max."""
    return mu[(np.abs(mu.real) <= edge * AXIS_STRIP) & (np.abs(mu.imag) <= omega_max)]


def distance(mu, reference):
    """For each mu, the relative distance to the nearest reference eigenvalue."""
    return np.array([np.min(np.abs(reference - m)) / max(1.0, abs(m)) for m in mu]) \
        if len(reference) else np.full(len(mu), np.inf)


def test_default_is_the_block_strip_strategy():
    assert DEFAULT_STRATEGY == "block_strip" and STRATEGIES[DEFAULT_STRATEGY].get("block")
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
    assert new.stats["strategy"] == DEFAULT_STRATEGY and "strategy block_strip" in new.band
    assert f"the strip |Re mu| <= {AXIS_STRIP:g}, 0 <= Im mu <= {DEFAULT_BAND[0]:g} is covered" in new.band
    assert distance(old.eigenvalues, qz).max() <= AGREE and np.all(old.residuals < 1e-8)
    assert distance(new.eigenvalues, qz).max() <= LOOSE                  # nothing spurious
    # every QZ eigenvalue of the strip is found to the strict tolerance (one on the strip's
    # edge may be classed either way, so the inner 80 % are held to it), and so is every
    # strip eigenvalue the original finds
    assert distance(in_strip(qz), new.eigenvalues).max(initial=0.0) <= LOOSE
    assert distance(in_strip(qz, edge=0.8), new.eigenvalues).max(initial=0.0) <= AGREE
    assert distance(in_strip(old.eigenvalues, edge=0.8), new.eigenvalues).max(initial=0.0) <= AGREE
    band_qz = qz[np.abs(qz.imag) <= DEFAULT_BAND[0]]
    assert new.unstable_count == old.unstable_count == int(np.sum(band_qz.real > 0))
    print(backend, f"{len(in_strip(qz))} QZ eigenvalues in the strip; solves old {old.stats['solves']}, "
          f"new {new.stats['solves']}")


@pytest.mark.parametrize("name, omega_max", [("imaginary_pair", 2.0), ("far_unstable", 3.0)])
def test_model_pencils_default_strip_against_qz_and_the_original(name, omega_max):
    """The tiny channel's strip is empty at those states; the model pencils of
    solvers.pencils have eigenvalues in it (the pair +-i on the axis; the unstable pair
    0.05 +- 2i on the strip's edge).
    Through spectrum() with the default strategy: QZ's strip found, the original strategy's
    strip eigenvalues found, the unstable count of the band QZ's."""
    from solvers.pencils import pencil
    A, M, qz = pencil(name)
    pb, band = Pencil(A, M), (omega_max, 4)
    new = spectrum(pb, None, 0.0, band=band)
    old = spectrum(pb, None, 0.0, nev=6, band=band, strategy="targets")
    strip = in_strip(qz, omega_max)
    assert len(strip) >= 2
    assert distance(new.eigenvalues, qz).max() <= LOOSE
    assert distance(strip, new.eigenvalues).max() <= LOOSE
    assert distance(in_strip(qz, omega_max, edge=0.8), new.eigenvalues).max(initial=0.0) <= AGREE
    assert distance(in_strip(old.eigenvalues, omega_max, edge=0.8), new.eigenvalues).max(initial=0.0) <= AGREE
    band_qz = qz[np.abs(qz.imag) <= omega_max]
    assert new.unstable_count == int(np.sum(band_qz.real > 0))


@pytest.mark.slow
@pytest.mark.parametrize("state", [(1600.0, 210.0, 0, 0), (100.0, 480.0, 6, 8)], ids=["cl1600-re210", "cl100-re480"])
def test_coarse_lower_branch_new_finds_what_the_original_finds(channel, state):
    """state: c_lambda, Re, how many eigenvalues of the strip the original finds with both
    starts at least (measured: none at 1600/210, where the least stable pair is -0.053 +-
    0.117i; 6 at 100/480), and the unstable count (coarse at 100/480: four pairs, the
    under-resolution modes of bifurc.resolution)."""
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    from solvers.eigen import eigs_near
    cl, re, at_least, unstable = state
    ch = channel("coarse")
    st = ch.with_parameters(make_parameters(re=re, c_lambda=cl)).steady(branch="lower")
    assert st.branch == "lower"
    pb = ChannelProblem(ch, st.par)
    A, M = -pb.jacobian(st.U, re), pb.mass(st.U, re)
    targets = [0.0, 1j, 2j, 3j]
    old = [eigs_near(A, M, targets, nev=6, ncv=20, seed=seed, backend="slepc") for seed in (0, 1)]
    new = spectrum(pb, st.U, re)                      # the default: band, strategy
    robust = [m for m in in_strip(old[0].eigenvalues, edge=0.8)
              if distance([m], old[1].eigenvalues)[0] <= AGREE]
    missing = [m for m in robust if distance([m], new.eigenvalues)[0] > AGREE]
    print(f"{cl:g}/{re:g}: {len(robust)} strip eigenvalues found by the original with both starts, "
          f"missing in the new: {missing}; solves {old[0].solves} -> {new.stats['solves']}")
    assert len(robust) >= at_least and not missing
    # the unstable count of the band solve with the axis cover (the raw four targets above
    # miss the pair near 0.4i between their discs at 100/480, tests/test_hopf_channel.py)
    assert new.unstable_count == spectrum(pb, st.U, re, strategy="targets_wide").unstable_count == unstable
    strict = in_strip(new.eigenvalues)
    assert np.all(new.residuals[np.isin(new.eigenvalues, strict)] < 1e-8)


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
    band = spectrum(pb, None, 0.0, nev=6, band=(3.0, 2), backend=backend, strategy="targets_wide")
    assert distance([0.01 + 0.4j], band.eigenvalues)[0] <= AGREE and band.unstable_count == 2
    assert len(band.targets) > 2 and "added to cover the axis" in band.band
    assert f"|Re mu| <= {AXIS_STRIP:g}, 0 <= Im mu <= 3 is covered" in band.band
    assert distance(band.eigenvalues, known).max() <= AGREE              # nothing spurious


def test_the_block_band_sees_the_pair_between_the_clusters():
    """The same pencil through the default (block) strategy: its shifts split the axis, so
    the pair 0.01 + 0.4i is in a disc and converged to the strict tolerance (in the strip)."""
    A, M, known = _block_pencil()
    band = spectrum(Pencil(A, M), None, 0.0, nev=6, band=(3.0, 2))
    assert band.stats["strategy"] == "block_strip"
    assert distance([0.01 + 0.4j], band.eigenvalues)[0] <= AGREE and band.unstable_count == 2
    assert f"the strip |Re mu| <= {AXIS_STRIP:g}, 0 <= Im mu <= 3 is covered" in band.band
    assert distance(band.eigenvalues, known).max() <= LOOSE               # nothing spurious


class MovingPair:
    """A pencil (B = I) whose pair a(p) +- 0.6i moves right at rate 0.1 per unit p, beside
    a fixed stable cluster; jacobian = -A(p)."""

    def __init__(self):
        import scipy.sparse as sp
        self.sp = sp
        self.fixed = [np.array([[-0.3 - 0.02 * k, 1.5 + 0.1 * k], [-1.5 - 0.1 * k, -0.3 - 0.02 * k]])
                      for k in range(6)] + [np.array([[-2.0 - k]]) for k in range(20)]

    def pair(self, p):
        return -0.4 + 0.1 * p

    def jacobian(self, u, p):
        a = self.pair(p)
        A = self.sp.block_diag([np.array([[a, 0.6], [-0.6, a]])] + self.fixed, format="csr")
        return -A

    def mass(self, u, p):
        return self.sp.identity(2 + 12 + 20, format="csr")


def test_the_strip_widens_with_the_motion_of_the_eigenvalues_along_a_branch():
    """SpectrumCache: the first two band solves use AXIS_STRIP; then the strip is twice the
    last step's motion of Re mu (0.1 per unit p; steps of 1.5 give 0.3), so the pair at
    Re -0.1, which crosses within the next step, is converged to the strict tolerance
    instead of the loose one; the widening stops at STRIP_MAX."""
    from bifurc.stability import STRIP_MAX, SpectrumCache
    pb = MovingPair()
    cache = SpectrumCache(pb, nev=4, band=(2.0, 2))
    u = np.zeros(34)
    first = cache(u, 0.0)
    assert first.stats["strip"] == AXIS_STRIP
    second = cache(u + 1, 1.5)                       # the cache keys on the state too
    assert second.stats["strip"] == AXIS_STRIP
    third = cache(u + 2, 3.0)                        # pair at -0.1
    assert third.stats["strip"] == pytest.approx(2 * 0.1 * 1.5, rel=1e-8)
    pair = third.eigenvalues[np.argmin(np.abs(third.eigenvalues - (-0.1 + 0.6j)))]
    assert abs(pair - (-0.1 + 0.6j)) < AGREE and third.strict()[np.argmin(np.abs(third.eigenvalues - pair))]
    assert second.strict()[np.argmin(np.abs(second.eigenvalues - (-0.25 + 0.6j)))] == False  # noqa: E712
    far = cache(u + 3, 6.0)                           # a long step (pair at +0.2): capped
    assert far.stats["strip"] == STRIP_MAX
    assert far.unstable_count == 2
