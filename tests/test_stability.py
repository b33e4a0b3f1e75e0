"""Stability along branches: eigenvalue crossings located by the continuation engine.

Known answers first: a Brusselator reaction-diffusion DAE (algebraic rows make B singular)
whose Hopf point is known exactly from its discrete Laplacian, and the Bratu fold, where a
real eigenvalue must cross zero exactly at the fold.  Then the channel on the coarse mesh.
"""
import numpy as np
import pytest
import scipy.sparse as sp

from bifurc.crossings import CrossingMonitor
from bifurc.stability import EigenSolve, finish_stability, spectrum, stability_events, SpectrumCache
from continuation import ContinuationParameters, continuation


class Brusselator:
    """x' = A - (b+1) x + x^2 y + d1 x'',  y' = b x - x^2 y + d2 y'',  0 = z - x - y, on (0, 1),
    Dirichlet ends at the homogeneous state (x, y) = (A, b/A); parameter b.  Written as
    R = B U' + F with F = -(right-hand side), B = diag(1, 1, 0)."""

    def __init__(self, N=60, A=1.0, d1=0.02, d2=0.05):
        self.N, self.A, self.d1, self.d2 = N, A, d1, d2
        h = 1.0 / (N + 1)
        # CSR, not DIA: the Jacobian must extend to complex states (complex-step second
        # derivatives of the Hopf system), and DIA + complex DIA fails in place
        self.lap = sp.diags([np.ones(N - 1), -2 * np.ones(N), np.ones(N - 1)], [-1, 0, 1]).tocsr() / h**2
        lam1 = 4 / h**2 * np.sin(np.pi * h / 2) ** 2         # smallest -Laplacian eigenvalue
        self.b_hopf = 1 + A**2 + (d1 + d2) * lam1
        det = (self.b_hopf - 1 - d1 * lam1) * (-A**2 - d2 * lam1) + A**2 * self.b_hopf
        self.omega_hopf = np.sqrt(det)
        self.h = h

    def split(self, u):
        N = self.N
        return u[:N], u[N:2 * N], u[2 * N:]

    def boundary(self, b):
        bx = np.zeros(self.N); bx[0] = bx[-1] = self.A / self.h**2
        by = np.zeros(self.N); by[0] = by[-1] = b / self.A / self.h**2
        return bx, by

    def residual(self, u, b):
        x, y, z = self.split(u)
        bx, by = self.boundary(b)
        fx = self.A - (b + 1) * x + x**2 * y + self.d1 * (self.lap @ x + bx)
        fy = b * x - x**2 * y + self.d2 * (self.lap @ y + by)
        return np.concatenate([-fx, -fy, z - x - y])

    def jacobian(self, u, b):
        x, y, _ = self.split(u)
        I = sp.identity(self.N)
        J = sp.bmat([[-(sp.diags(-(b + 1) + 2 * x * y) + self.d1 * self.lap), -sp.diags(x**2), None],
                     [-sp.diags(b - 2 * x * y), -(sp.diags(-x**2) + self.d2 * self.lap), None],
                     [-I, -I, I]])
        return J.tocsr()

    def dparam(self, u, b):
        x, _, _ = self.split(u)
        _, by = self.boundary(1.0)
        return np.concatenate([x, -(x + self.d2 * by), np.zeros(self.N)])

    def mass(self, u, b):
        N = self.N
        return sp.diags(np.concatenate([np.ones(2 * N), np.zeros(N)])).tocsr()

    def steady(self, b):
        N = self.N
        return np.concatenate([self.A * np.ones(N), b / self.A * np.ones(N), (self.A + b / self.A) * np.ones(N)])


@pytest.mark.parametrize("backend", ["slepc", "arpack"])
def test_hopf_of_the_brusselator_located(backend):
    pytest.importorskip("slepc4py") if backend == "slepc" else None
    pb = Brusselator()
    b0 = pb.b_hopf - 0.3
    cache = SpectrumCache(pb, nev=4, band=(1.0, 3), backend=backend)
    prm = ContinuationParameters(ds=0.1, ds_max=0.2, p_max=pb.b_hopf + 0.3, max_steps=50,
                                 detect_folds=False, event_tolerance=1e-9, store_states="special")
    monitor = CrossingMonitor(cache, (pb.steady(b0), b0), tol=1e-9)
    branch = continuation(pb, pb.steady(b0), b0, prm, events=stability_events(cache, 1e-9),
                          callback=monitor)
    finish_stability(cache, branch, ["steady"] * len(branch))
    hopf = [s for s in branch.special_points if s.kind == "hopf"]
    assert len(hopf) == 1
    h = hopf[0]
    assert h.data["stability"] == "lost"
    print("Hopf", h.param, pb.b_hopf, h.data["omega"], pb.omega_hopf)
    assert abs(h.data["mu_real"]) < 1e-6
    assert h.param == pytest.approx(pb.b_hopf, abs=1e-6)
    assert h.data["omega"] == pytest.approx(pb.omega_hopf, rel=1e-6)
    assert h.data["period"] == pytest.approx(2 * np.pi / pb.omega_hopf, rel=1e-6)
    # the critical eigenvector: J phi = i omega B phi
    phi = h.data["eigenvector_real"] + 1j * h.data["eigenvector_imag"]
    r = -pb.jacobian(h.state, h.param) @ phi - 1j * h.data["omega"] * (pb.mass(h.state, h.param) @ phi)
    assert np.linalg.norm(r) < 1e-6 * np.linalg.norm(phi)


def _one_step_across_the_hopf_point(monitor_class, tol):
    """(problem, monitor, branch): the Brusselator continued in b by one natural step of 0.5
    from 0.3 below its Hopf point, watched by a monitor of monitor_class."""
    pb = Brusselator()
    b0 = pb.b_hopf - 0.3
    cache = SpectrumCache(pb, nev=4, band=(1.0, 3), backend="arpack")
    monitor = monitor_class(cache, (pb.steady(b0), b0), tol=tol)
    prm = ContinuationParameters(method="natural", ds=0.5, ds_max=0.5, p_max=b0 + 0.5,
                                 max_steps=3, detect_folds=False)
    return pb, monitor, continuation(pb, pb.steady(b0), b0, prm, callback=monitor)


def test_a_crossing_that_regula_falsi_cannot_locate_is_found_by_the_hopf_system():
    """Every fixed-parameter Newton of the regula falsi fails (as a long step on the fine
    channel may make it): the crossing is then located by Newton on the Hopf system
    (u, b, omega) from the nearer end of the step, at the exact Hopf point of the discrete
    Brusselator, with its eigenvector."""
    from solvers.newton import NewtonError, NewtonResult

    class NewtonFails(CrossingMonitor):
        def _point(self, a, b, sigma, guess):
            raise NewtonError("made to fail", NewtonResult(x=guess, converged=False,
                                                           iterations=0, residual=np.inf))

    pb, monitor, branch = _one_step_across_the_hopf_point(NewtonFails, tol=1e-9)
    hopf = [s for s in branch.special_points if s.kind == "hopf"]
    assert len(branch) == 2 and len(hopf) == 1 and monitor.located == 1
    # the step also holds a real crossing (b = 2.6945, the first spatial mode): a branch
    # point has no such fallback and stays reported, with the reason
    missed = [s for s in branch.special_points if s.name == "crossing_not_located"]
    assert monitor.failed == 1 and len(missed) == 1
    assert missed[0].data["kind_expected"] == "branch_point"
    assert "fixed-parameter Newton failed" in missed[0].data["reason"]
    h = hopf[0]
    assert "Hopf system" in h.data["method"] and "fixed-parameter Newton failed" in h.data["method"]
    assert h.param == pytest.approx(pb.b_hopf, abs=1e-12)        # measured 2e-15
    assert h.data["omega"] == pytest.approx(pb.omega_hopf, rel=1e-10)  # 3.5e-12
    assert abs(h.data["mu_real"]) <= 1e-12 and h.data["stability"] == "lost"
    np.testing.assert_allclose(h.state, pb.steady(pb.b_hopf), atol=1e-10)
    phi = h.data["eigenvector_real"] + 1j * h.data["eigenvector_imag"]
    r = -pb.jacobian(h.state, h.param) @ phi - 1j * h.data["omega"] * (pb.mass(h.state, h.param) @ phi)
    assert np.linalg.norm(r) < 1e-8 * np.linalg.norm(phi)


def test_a_regula_falsi_stalled_by_noisy_states_hands_over_to_the_hopf_system():
    """Each fixed-parameter state carries an error of 1e-7 (as the fine channel's fixed-Re
    Newton leaves them): Re mu is then known to ~1e-7 only, regula falsi stalls above the
    tolerance 1e-10, and after STALL_EVALUATIONS evaluations without progress the Hopf
    system takes over and lands on the exact Hopf point."""
    from bifurc.crossings import STALL_EVALUATIONS

    class NoisyStates(CrossingMonitor):
        calls = 0

        def _point(self, a, b, sigma, guess):
            u, p = super()._point(a, b, sigma, guess)
            NoisyStates.calls += 1
            noise = np.random.default_rng(NoisyStates.calls).standard_normal(u.size)
            return u + 1e-7 * noise / np.max(np.abs(noise)), p

    pb, monitor, branch = _one_step_across_the_hopf_point(NoisyStates, tol=1e-10)
    h = [s for s in branch.special_points if s.kind == "hopf"]
    assert len(h) == 1
    h = h[0]
    assert "regula falsi stalled at |Re mu|" in h.data["method"]
    assert h.data["evaluations"] < 12 and h.data["evaluations"] > STALL_EVALUATIONS
    assert h.param == pytest.approx(pb.b_hopf, abs=1e-12)
    assert h.data["omega"] == pytest.approx(pb.omega_hopf, rel=1e-10)


def test_hopf_newton_from_a_distance_and_its_refusals():
    """hopf_newton from 0.3 away in b and 10 % off in omega converges to the exact Hopf
    point; the monitor's fallback refuses a result outside the step."""
    from bifurc.crossings import hopf_newton
    pb = Brusselator()
    b0 = pb.b_hopf + 0.3
    u, b, omega, phi, iterations, noise = hopf_newton(pb, pb.steady(b0), b0, 1.1 * pb.omega_hopf)
    assert noise == 0.0                  # converged on its step, not on a stall
    assert iterations <= 8
    assert b == pytest.approx(pb.b_hopf, abs=1e-10)
    assert omega == pytest.approx(pb.omega_hopf, rel=1e-10)
    r = -pb.jacobian(u, b) @ phi - 1j * omega * (pb.mass(u, b) @ phi)
    assert np.linalg.norm(r) < 1e-8 and abs(np.linalg.norm(phi) - 1) < 1e-12
    cache = SpectrumCache(pb, nev=4, band=(1.0, 3), backend="arpack")
    monitor = CrossingMonitor(cache, (pb.steady(b0), b0))
    mu = -0.1 + 1j * pb.omega_hopf
    a, c = (pb.steady(b0), b0, None), (pb.steady(b0 + 0.2), b0 + 0.2, None)   # a step past it
    found, why = monitor._hopf_system(a, c, mu, mu, (0.1, pb.steady(b0), b0, mu))
    assert found is None and "outside the step" in why


class CrossingPairs:
    """u' = A(p) u with A = blockdiag((p - p_k) I + omega_k [[0, 1], [-1, 0]]): the pair
    (p - p_k) +- i omega_k crosses the imaginary axis at p = p_k exactly, in either
    direction (sign s_k), and several crossings may fall into one continuation step."""

    def __init__(self, crossings, stable=20):
        self.crossings = crossings            # [(p_k, omega_k, s_k)]
        self.stable = -np.arange(1.0, stable + 1)     # spectators: real, stable, fixed
        self.N = 2 * len(crossings) + stable

    def _A(self, p):
        blocks = [s * (p - pk) * np.eye(2) + w * np.array([[0.0, 1.0], [-1.0, 0.0]])
                  for pk, w, s in self.crossings]
        return sp.block_diag(blocks + [np.diag(self.stable)], format="csr")

    def residual(self, u, p):
        return -(self._A(p) @ u)

    def jacobian(self, u, p):
        return -self._A(p)

    def dparam(self, u, p):
        return -(sp.block_diag([s * np.eye(2) for _, _, s in self.crossings]
                               + [np.zeros((len(self.stable),) * 2)]) @ u)

    def mass(self, u, p):
        return sp.identity(self.N, format="csr")


def test_every_crossing_in_one_step_is_located():
    """Two pairs gain and one pair loses stability within a single step: the unstable count
    changes by 2 (4 - 2), and every crossing is located at its exact parameter."""
    exact = [(1.00, 0.7, 1.0), (1.05, 1.3, 1.0), (1.12, 2.1, -1.0)]
    pb = CrossingPairs(exact)
    cache = SpectrumCache(pb, nev=4, band=(3.0, 4), backend="arpack")
    monitor = CrossingMonitor(cache, (np.zeros(pb.N), 0.8), tol=1e-10)
    prm = ContinuationParameters(method="natural", ds=0.5, ds_max=0.5, p_max=1.6, max_steps=10,
                                 detect_folds=False)
    branch = continuation(pb, np.zeros(pb.N), 0.8, prm, callback=monitor)
    hopf = sorted((s for s in branch.special_points if s.kind == "hopf"), key=lambda s: s.param)
    assert len(branch) == 3                      # 0.8 -> 1.3 -> 1.6: all three in the first step
    assert [h.index for h in hopf] == [0, 0, 0]
    for h, (pk, w, sgn) in zip(hopf, exact):
        assert h.param == pytest.approx(pk, abs=1e-9)
        assert h.data["omega"] == pytest.approx(w, rel=1e-9)
        assert h.data["stability"] == ("lost" if sgn > 0 else "gained")


class BratuWithMass:
    """u' = u'' + lam e^u (B = I): a real eigenvalue passes through zero at the fold."""

    def __init__(self, N=40):
        h = 1.0 / (N + 1)
        self.N, self.A = N, sp.diags([np.ones(N - 1), -2 * np.ones(N), np.ones(N - 1)], [-1, 0, 1]) / h**2

    def residual(self, u, lam):
        return -(self.A @ u + lam * np.exp(u))

    def jacobian(self, u, lam):
        return (-(self.A + sp.diags(lam * np.exp(u)))).tocsr()

    def dparam(self, u, lam):
        return -np.exp(u)

    def second_derivative(self, u, lam, du, dlam):
        return -sp.diags(lam * np.exp(u) * du + dlam * np.exp(u)).tocsr(), -np.exp(u) * du

    def mass(self, u, lam):
        return sp.identity(self.N, format="csr")


def test_real_eigenvalue_crosses_zero_at_the_fold():
    pb = BratuWithMass()
    cache = SpectrumCache(pb, nev=4, band=(0.5, 2), backend="arpack")
    prm = ContinuationParameters(ds=0.2, ds_max=0.5, p_min=0.5, max_steps=40, store_states="all",
                                 event_tolerance=1e-10)
    branch = continuation(pb, np.zeros(pb.N), 1.0, prm, events=stability_events(cache))
    finish_stability(cache, branch, ["x"] * len(branch))
    fold = branch.folds[0]
    eig = [s for s in branch.special_points if s.name == "eigen_fold"]
    assert len(eig) == 1
    assert abs(eig[0].param - fold.param) < 1e-8
    assert eig[0].data["fold_difference"] < 1e-8
    # stable before the fold (lower branch), one unstable eigenvalue after (upper branch)
    first = spectrum(pb, branch.states[0], branch.params[0], nev=3, band=(0.5, 2), backend="arpack")
    last = spectrum(pb, branch.states[len(branch) - 1], branch.params[-1], nev=3, band=(0.5, 2),
                    backend="arpack")
    assert first.unstable_count == 0 and last.unstable_count == 1


# ----------------------------------------------------------------------------- channel
@pytest.fixture(scope="module")
def coarse_stability_branch(coarse, tmp_path_factory):
    from bifurc.branches import trace_branch
    from bifurc.params import make_parameters
    path = tmp_path_factory.mktemp("stab") / "s.npz"
    # start on the upper branch below the tongue (201.85 - 202.32 on coarse), pass both folds; one real
    # target (0) suffices for the real eigenvalue that crosses there
    par = make_parameters(re=201.6, c_lambda=1600.0)
    branch = trace_branch(coarse, par, 201.6, 202.4, ds=0.5, out=str(path), store_states="all",
                          stability={"nev": 4, "band": (0.0, 1), "backend": "slepc"})
    return branch


def test_channel_stability_along_the_branch(coarse_stability_branch):
    """Coarse, c_lambda = 1600: the intermediate branch has exactly one unstable (real)
    eigenvalue, the upper and lower branches none near the tongue; the real eigenvalue
    crosses zero at each located fold (agreement 1e-3 in Re, the issue's bound; measured
    ~1e-9)."""
    from bifurc.branches import branch_labels
    b = coarse_stability_branch
    labels = branch_labels(b)
    from bifurc.branches import branch_summary
    points = branch_summary(b)["points"]
    assert all("unstable_count" in q and q["leading_eigenvalues"] for q in points)
    counts = b.observable("unstable_count")
    for lab, c in zip(labels, counts):
        assert c == (1 if lab == "intermediate" else 0), (lab, c)
    eig = [s for s in b.special_points if s.name == "eigen_fold"]
    assert len(eig) == 2 and len(b.folds) == 2
    for e in eig:
        print("eigenvalue crossing at Re", e.param, "fold at", e.data["fold_re"])
        assert e.data["fold_difference"] < 1e-3
    assert not [s for s in b.special_points if s.kind == "hopf"]


def test_channel_leading_eigenvalues_pinned(coarse, steady_state):
    """Regression: the two least stable pairs on the upper branch at Re = 195 (coarse),
    also checked against time integration in tests/test_cycle.py."""
    from bifurc.problem import ChannelProblem
    st = steady_state("coarse", 195.0, outlet="traction-free")   # the outlet of these pins
    pb = ChannelProblem(coarse, st.par)
    # the default (block) strategy converges the strip |Re mu| <= 0.05 to 1e-10 and the rest
    # to 1e-6 with the sign of Re mu certain; the strict strategy converges every eigenvalue
    for strategy in ("block_strip", "targets_wide"):
        s = spectrum(pb, st.U, 195.0, nev=6, band=(1.5, 3), strategy=strategy)
        order = np.argsort(-s.eigenvalues.real)
        mu, res = s.eigenvalues[order], s.residuals[order]
        upper = mu.imag > 0
        pairs, pair_res = mu[upper], res[upper]
        assert pairs[0] == pytest.approx(-0.050853 + 0.127826j, abs=2e-6)
        assert pairs[1] == pytest.approx(-0.097193 + 1.365145j, abs=2e-6)
        assert np.all(pair_res[:2] < 1e-8), strategy
        assert s.stable and np.all(s.residuals[s.strict()] < 1e-8), strategy
        if strategy == "targets_wide":
            assert np.all(s.strict()) and np.all(s.residuals < 1e-8)


def test_a_crossing_that_is_not_located_is_still_reported(tmp_path):
    """When the location fails (here no eigenvalue is found near the tracked one inside the step), the
    three crossings of one step are kept as crossing_not_located events with their brackets
    and eigenvalues, survive a save/load round trip and reach the branch summary: a change of
    the unstable count is never silent."""
    from bifurc.branches import branch_summary
    from continuation import Branch

    class LostEigenvalue(CrossingMonitor):
        def _eigenvalue_near(self, u, p, mu_guess):
            return None, None

    exact = [(1.00, 0.7, 1.0), (1.05, 1.3, 1.0), (1.12, 2.1, -1.0)]
    pb = CrossingPairs(exact)
    cache = SpectrumCache(pb, nev=4, band=(3.0, 4), backend="arpack")
    monitor = LostEigenvalue(cache, (np.zeros(pb.N), 0.8), tol=1e-10)
    prm = ContinuationParameters(method="natural", ds=0.5, ds_max=0.5, p_max=1.6, max_steps=10,
                                 detect_folds=False, save_path=str(tmp_path / "b.npz"))
    branch = continuation(pb, np.zeros(pb.N), 0.8, prm, callback=monitor)
    missed = [s for s in Branch.load(str(tmp_path / "b.npz")).special_points if s.name == "crossing_not_located"]
    assert monitor.located == 0 and monitor.failed == 3 and len(missed) == 3
    for s in missed:
        assert s.data["bracket"] == [0.8, 1.3] and s.data["kind_expected"] == "hopf"
    assert sorted(round(s.data["mu_b"][1], 6) for s in missed) == [0.7, 1.3, 2.1]
    assert sorted(s.data["stability"] for s in missed) == ["gained", "lost", "lost"]
    for s in missed:         # why: regula falsi lost the eigenvalue, and so did the Hopf system's check
        assert s.data["reason"].startswith("no eigenvalue found near the tracked one at ")
        assert "the Hopf system: at " in s.data["reason"]
    rows = [r for r in branch_summary(branch)["special_points"] if r["kind"] == "crossing_not_located"]
    assert len(rows) == 3
