"""Double-Hopf points (continuation.doublehopf) on two mixed Brusselator cells whose Hopf
curves p1 = 1 + p2^2 (omega1 = p2) and p1 + p2 = 5 (omega2 = 2) cross at the exact point
p2 = (sqrt(17) - 1)/2, p1 = 5 - p2."""
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import brentq

from continuation import (ContinuationParameters, DoubleHopfSystem, curve_crossings,
                          double_hopf_point, double_hopf_points, hopf_curve)
from continuation.codim2 import dense_spectrum
from continuation.doublehopf import DoubleHopfNotConverged
from taylor import ratios, taylor_remainders

P2_EXACT = (np.sqrt(17.0) - 1.0) / 2.0
P1_EXACT = 5.0 - P2_EXACT


class MixedBrusselators:
    """z = (x1, y1, x2, y2, w_1..w_m), dynamics z' = f(z, p):

        x_k' = a_k - (b_k + 1) x_k + x_k^2 y_k,   y_k' = b_k x_k - x_k^2 y_k
        w'   = A w + x1 y2 e_1 + x2^2 e_m        (A stable tridiagonal: eigenvalues < -1)

    cell 1 (a, b) = (p2, p1), cell 2 (a, b) = (2, p1 + p2). Steady state x_k = a_k,
    y_k = b_k / a_k, w = -A^{-1}(...); the cells' pairs cross the axis on b_k = 1 + a_k^2 with
    omega_k = a_k, w only adds real eigenvalues of A (Jacobian block triangular in z).
    Unknowns u = Q z (Q a fixed random orthogonal matrix: every row couples every unknown)
    and mass B = S SPD (not diagonal): B u' + R = 0 with R = -S Q f(Q^T u) has the same
    eigenvalues as z' = f."""

    def __init__(self, m=6, seed=7):
        rng = np.random.default_rng(seed)
        self.m, self.n = m, m + 4
        self.A = (sp.diags([0.3, -2.0, 0.4], [-1, 0, 1], shape=(m, m))).toarray()
        self.Q = np.linalg.qr(rng.standard_normal((self.n, self.n)))[0]
        G = rng.standard_normal((self.n, self.n))
        self.S = np.eye(self.n) + 0.2 * (G @ G.T) / self.n

    def _cells(self, p):
        return (p[1], p[0]), (2.0 + 0 * p[0], p[0] + p[1])

    def f(self, z, p):
        out = []
        for k, (a, b) in enumerate(self._cells(p)):
            x, y = z[2 * k], z[2 * k + 1]
            out += [a - (b + 1) * x + x * x * y, b * x - x * x * y]
        return np.concatenate([np.array(out), self.A @ z[4:] + self._forcing(z)])

    def _forcing(self, z):
        e_1, e_m = np.eye(1, self.m, 0).ravel(), np.eye(1, self.m, self.m - 1).ravel()
        return e_1 * z[0] * z[3] + e_m * z[2] ** 2

    def f_z(self, z, p):
        D = np.zeros((self.n, self.n), dtype=np.result_type(z, p, float))
        for k, (a, b) in enumerate(self._cells(p)):
            x, y = z[2 * k], z[2 * k + 1]
            i = 2 * k
            D[i, i], D[i, i + 1] = -(b + 1) + 2 * x * y, x * x
            D[i + 1, i], D[i + 1, i + 1] = b - 2 * x * y, -x * x
        D[4:, 4:] = self.A
        D[4, 0], D[4, 3] = z[3], z[0]
        D[-1, 2] = 2 * z[2]
        return D

    def f_p(self, z, p, i):
        d = np.zeros(self.n, dtype=np.result_type(z, p, float))
        x1, x2 = z[0], z[2]
        if i == 0:              # b1 = p1, b2 = p1 + p2
            d[:4] = [-x1, x1, -x2, x2]
        else:                   # a1 = p2, b2 = p1 + p2
            d[:4] = [1 + 0 * x1, 0 * x1, -x2, x2]
        return d

    # the two-parameter problem (continuation.twoparam), B u' + R(u, p) = 0
    def residual(self, u, p):
        return -self.S @ (self.Q @ self.f(self.Q.T @ u, p))

    def jacobian(self, u, p):
        return sp.csr_matrix(-self.S @ self.Q @ self.f_z(self.Q.T @ u, p) @ self.Q.T)

    def dparam(self, u, p, i):
        return -self.S @ (self.Q @ self.f_p(self.Q.T @ u, p, i))

    def mass(self, u, p):
        return sp.csr_matrix(self.S)

    def steady(self, p1, p2):
        p = np.array([p1, p2])
        (a1, b1), (a2, b2) = self._cells(p)
        head = np.array([a1, b1 / a1, a2, b2 / a2])
        return self.Q @ np.concatenate([head, -np.linalg.solve(self.A, self._forcing(head))])


def _eigenvalues(pb, p1, p2):
    """Eigenvalues of the dynamics at the steady state: those of -(J, B)."""
    u, p = pb.steady(p1, p2), np.array([p1, p2])
    return -dense_spectrum(pb.jacobian(u, p), pb.mass(u, p))


def hopf_points(pb, p2, p1_grid):
    """(p1, omega) where a complex pair crosses the axis at fixed p2: brackets from the
    number of unstable eigenvalues on the grid, then brentq on the real part of the complex
    eigenvalue nearest the axis (no use of the analytic curves)."""
    def unstable(p1):
        return int(np.sum(_eigenvalues(pb, p1, p2).real > 0))

    def nearest_pair(p1):
        lam = _eigenvalues(pb, p1, p2)
        lam = lam[lam.imag > 1e-8]
        return lam[np.argmin(np.abs(lam.real))]
    points = []
    counts = [unstable(q) for q in p1_grid]
    for lo, hi, c0, c1 in zip(p1_grid[:-1], p1_grid[1:], counts[:-1], counts[1:]):
        if c0 != c1:
            p1 = brentq(lambda q: nearest_pair(q).real, lo, hi, xtol=1e-14, rtol=1e-15)
            points.append((p1, float(nearest_pair(p1).imag)))
    return points


def _curve(pb, p1, p2, omega, p_min=0.8, p_max=2.2, direction=1, ds=0.05, store="all"):
    params = ContinuationParameters(ds=ds, ds_max=0.1, p_min=p_min, p_max=p_max,
                                    direction=direction, max_steps=200, store_states=store)
    return hopf_curve(pb, pb.steady(p1, p2), p1, p2, omega, params)[0]


@pytest.fixture(scope="module")
def problem():
    return MixedBrusselators()


@pytest.fixture(scope="module")
def two_curves(problem):
    """The cell-1 and cell-2 Hopf curves from their Hopf points at p2 = 1.2, to p2 = 2.2."""
    hopfs = hopf_points(problem, 1.2, np.linspace(1.5, 4.5, 31))
    assert len(hopfs) == 2
    return [_curve(problem, p1, 1.2, omega) for p1, omega in hopfs], hopfs


def test_hopf_points_of_the_scan_are_exact(two_curves):
    _, hopfs = two_curves
    (p1a, wa), (p1b, wb) = hopfs
    assert abs(p1a - (1 + 1.2**2)) < 1e-12 and abs(wa - 1.2) < 1e-12
    assert abs(p1b - (5 - 1.2)) < 1e-12 and abs(wb - 2.0) < 1e-12


def test_double_hopf_point_located_exactly(problem, two_curves):
    """The crossing of the two traced curves, refined by Newton: p1, p2, omega1, omega2
    to 1e-12 of the exact point, one row."""
    curves, _ = two_curves
    rows = double_hopf_points(problem, curves)
    assert len(rows) == 1, rows
    row = rows[0]
    assert row["kind"] == "double_hopf" and row["converged"] and row["curves"] == (0, 1)
    assert abs(row["p2"] - P2_EXACT) < 1e-12 and abs(row["p1"] - P1_EXACT) < 1e-12
    assert abs(row["omega1"] - P2_EXACT) < 1e-12 and abs(row["omega2"] - 2.0) < 1e-12
    assert row["iterations"] <= 5
    # the polyline estimate is second-order close, not exact
    assert 1e-8 < abs(row["crossing"]["p2"] - P2_EXACT) < 1e-2
    # the located point has the two pairs on the axis (independent dense eigensolve)
    lam = _eigenvalues(problem, row["p1"], row["p2"])
    for omega in (P2_EXACT, 2.0):
        assert np.min(np.abs(lam - 1j * omega)) < 1e-10


def test_crossing_with_states_only_at_special_points(problem, two_curves):
    """store_states="special": no state at the crossing; the nearest one (here the curve's
    last point) after a steady Newton at the crossing's p still converges to the point."""
    _, hopfs = two_curves
    curves = [_curve(problem, p1, 1.2, omega, p_max=1.7, store="special") for p1, omega in hopfs]
    crossing, = curve_crossings(*curves)
    assert crossing.state_offsets[0] > 0 and crossing.state_offsets[1] > 0
    row, = double_hopf_points(problem, curves)
    assert row["converged"] and abs(row["p2"] - P2_EXACT) < 1e-12


@pytest.mark.parametrize("part", ["u", "p1", "p2", "omega1", "omega2", "all"])
def test_double_hopf_jacobian_taylor(problem, part):
    """The exact Jacobian of (F, Re g1, Im g1, Re g2, Im g2) near (not at) the point, all
    rows: remainder ratios ~4."""
    p1, p2 = P1_EXACT + 0.05, P2_EXACT - 0.03
    system = DoubleHopfSystem(problem, problem.steady(p1, p2), p1, p2, 1.5, 2.1)
    n = system.n
    X = system.x0(problem.steady(p1, p2) + 0.01, p1, p2, 1.5, 2.1)
    dX = np.random.default_rng(5).standard_normal(n + 4)
    keep = {"u": range(n), "p1": [n], "p2": [n + 1], "omega1": [n + 2], "omega2": [n + 3],
            "all": range(n + 4)}[part]
    dX[[i for i in range(n + 4) if i not in keep]] = 0.0
    _, rem = taylor_remainders(system.residual, X, dX, system.jacobian(X) @ dX, eps0=1e-3)
    assert rem[0] > 1e-12
    assert all(3.8 < q < 4.2 for q in ratios(rem)), ratios(rem)


def test_curves_that_do_not_cross_give_no_point(problem, two_curves):
    _, hopfs = two_curves
    short = [_curve(problem, p1, 1.2, omega, p_max=1.5) for p1, omega in hopfs]
    assert curve_crossings(*short) == [] and double_hopf_points(problem, short) == []


def test_one_curve_both_ways_and_traced_twice_give_no_point(problem):
    """Both directions from one Hopf point meet at their start (same omega); the same curve
    traced with another step has chords crossing the first's at nearly the same omega: the
    omega rule removes both (with omega_rtol = 0 the chord crossings would show)."""
    (p1, omega), _ = hopf_points(problem, 1.5, np.linspace(2.5, 4.0, 16))
    both = [_curve(problem, p1, 1.5, omega, direction=d) for d in (-1, 1)]
    other_step = _curve(problem, p1, 1.5, omega, ds=0.037)
    curves = both + [other_step]
    assert double_hopf_points(problem, curves) == []
    assert len(curve_crossings(both[1], other_step, omega_rtol=0.0)) > 0


def test_a_point_found_on_two_curve_pairs_is_reported_once(problem, two_curves):
    """Cell 1's curve traced a second time (from its Hopf point at p2 = 1.5, another step)
    crosses cell 2's curve at the same point: one row, also found on the pair (1, 2)."""
    curves, _ = two_curves
    (p1, omega), _ = hopf_points(problem, 1.5, np.linspace(2.5, 4.0, 16))
    again = _curve(problem, p1, 1.5, omega, ds=0.037)
    rows = double_hopf_points(problem, curves + [again])
    assert len(rows) == 1 and rows[0]["curves"] == (0, 1), rows
    assert rows[0]["also_found_on"] == [(1, 2)]
    assert abs(rows[0]["p2"] - P2_EXACT) < 1e-12


def test_states_from_state_at(problem, two_curves):
    """store_states="none" (only the last point's state): state_at gives the start instead."""
    _, hopfs = two_curves
    curves = [_curve(problem, p1, 1.2, omega, store="none") for p1, omega in hopfs]
    row, = double_hopf_points(problem, curves, state_at=problem.steady)
    assert row["converged"] and abs(row["p1"] - P1_EXACT) < 1e-12


def test_newton_from_too_far_reports_no_point(problem):
    """A start far from the point ends without a located point (diverging here), and so
    does a start at the point with both frequencies near one pair (both g's go to cell 1's
    pair and wander along its curve); raise_on_failure raises instead."""
    p1, p2 = 0.5, 4.0
    result = double_hopf_point(problem, problem.steady(p1, p2), p1, p2, 0.2, 6.0)
    assert not result.converged and "diverging" in result.reason
    assert result.eigenvectors is None
    u = problem.steady(P1_EXACT, P2_EXACT)
    one_pair = double_hopf_point(problem, u, P1_EXACT + 0.01, P2_EXACT, 1.56, 1.57)
    assert not one_pair.converged and one_pair.reason
    with pytest.raises(DoubleHopfNotConverged, match="did not converge"):
        double_hopf_point(problem, problem.steady(p1, p2), p1, p2, 0.2, 6.0,
                          raise_on_failure=True)


def _polyline_branch(p1, p2, omega):
    from continuation import Branch
    branch = Branch()
    for a, b, w in zip(p1, p2, omega):
        branch.add_point(b, {"p1": a, "omega": w}, 0.1, 1, 1.0)
    return branch


def test_polyline_crossings_geometry():
    """Synthetic polylines: a crossing through a shared vertex is reported once, with the
    exact position and interpolated omegas; a loop crossing itself at another frequency is
    found (and at the same frequency is not); parallel overlapping segments are no crossing."""
    a = _polyline_branch([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], [1.0, 2.0, 3.0])
    b = _polyline_branch([0.0, 1.0, 2.0], [2.0, 1.0, 0.0], [5.0, 6.0, 7.0])   # vertex (1, 1)
    crossing, = curve_crossings(a, b)
    assert (crossing.p1, crossing.p2) == (1.0, 1.0) and crossing.omegas == (2.0, 6.0)
    assert crossing.states == (None, None) and crossing.start_state() is None
    c = _polyline_branch([0.0, 0.25, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0, -1.0], [1, 1, 2, 3, 4])
    loop, = curve_crossings(c, c)           # segments 1 -> 2 and 3 -> 4 at (0.5, 0)
    assert abs(loop.p1 - 0.5) < 1e-15 and abs(loop.p2) < 1e-15 and loop.segments == (1, 3)
    assert abs(loop.omegas[0] - 4 / 3) < 1e-15 and abs(loop.omegas[1] - 3.5) < 1e-15
    flat = _polyline_branch([0.0, 0.25, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0, -1.0], [1.0] * 5)
    assert curve_crossings(flat, flat) == []
    d = _polyline_branch([0.5, 1.5], [0.5, 1.5], [9.0, 9.0])                  # on a's line
    assert curve_crossings(a, d) == []


@pytest.mark.slow
def test_channel_double_hopf_system_taylor():
    """The system on the coarse channel (bifurc.curves.ChannelTwoParameters, p = (Re,
    c_lambda)): Taylor ratios ~4 in every unknown, and its bordered Jacobian (4 dense rows)
    solves with the channel's factorisation (about 35 s)."""
    from bifurc import Channel
    from bifurc.curves import ChannelTwoParameters
    from bifurc.params import make_parameters
    channel = Channel("coarse")
    steady = channel.with_parameters(make_parameters(re=200.0, c_lambda=1600.0)).steady()
    system = DoubleHopfSystem(ChannelTwoParameters(channel, steady.par), steady.U, 200.0,
                              1600.0, 1.0, 2.5)
    n = system.n
    X = system.x0(steady.U, 200.0, 1600.0, 1.0, 2.5)
    A = system.jacobian(X)
    rng = np.random.default_rng(0)
    for part, size in (("u", 1e-2), ("re", 1.0), ("c_lambda", 100.0), ("omega1", 1.0),
                       ("omega2", 1.0)):
        dX = np.zeros(n + 4)
        if part == "u":
            dX[:n] = size * rng.standard_normal(n)
        else:
            dX[n + ["re", "c_lambda", "omega1", "omega2"].index(part)] = size
        _, rem = taylor_remainders(system.residual, X, dX, A @ dX,
                                   eps0=2e-3 if part == "u" else 1e-2)
        assert rem[0] > 1e-13
        assert all(3.6 < q < 4.4 for q in ratios(rem)), (part, ratios(rem))
    rhs = system.residual(X)
    dX = system.factorize(A).solve(rhs)
    # normwise backward error: far from any Hopf point the update is large (|dX| ~ 1e5)
    scale = np.linalg.norm(A.data) * np.linalg.norm(dX) + np.linalg.norm(rhs)
    assert np.linalg.norm(A @ dX - rhs) <= 1e-12 * scale


def test_neutral_command_rows_of_the_double_hopf_point(problem, two_curves):
    """bifurc.curves.double_hopf_rows (what `bifurc neutral` adds to special_points): the
    located point as Re = p1, c_lambda = p2 with both frequencies and its LU count logged."""
    from bifurc.curves import double_hopf_rows
    curves, _ = two_curves
    problem.factorizations = 0                  # the channel problem's LU counter
    messages = []
    rows = double_hopf_rows(problem, curves, messages.append)
    assert len(rows) == 1 and rows[0]["kind"] == "double_hopf" and rows[0]["converged"]
    assert abs(rows[0]["re"] - P1_EXACT) < 1e-12 and abs(rows[0]["c_lambda"] - P2_EXACT) < 1e-12
    assert abs(rows[0]["omega"] - P2_EXACT) < 1e-12 and abs(rows[0]["omega2"] - 2.0) < 1e-12
    assert rows[0]["curves"] == [0, 1] and "located" in messages[0]
