"""Hopf curves (continuation.hopfcurve): the Brusselator's Hopf curve b = 1 + a^2 with
omega = a, the Bogdanov-Takens normal form's Hopf curve, and Taylor tests of the Hopf
test functions Re g, Im g (state-dependent mass included)."""
import numpy as np
import pytest
import scipy.sparse as sp

from continuation import ContinuationParameters, HopfCurveProblem, hopf_curve
from continuation.codim2 import borders_path
from curve_problems import (BautinNormalForm, BogdanovTakensNormalForm, BrusselatorDAE,
                            StateDependentMass)
from taylor import ratios, taylor_remainders


@pytest.mark.parametrize("corrector", ["newton", "chord"])
def test_brusselator_dae_hopf_curve_is_b_equal_1_plus_a_squared(corrector):
    """DAE Brusselator (singular B = diag(1, 1, 0)): the curve traced in a from 1 to 2 from a
    perturbed guess lies on b = 1 + a^2 with omega = a to 1e-8 at every point."""
    pb = BrusselatorDAE()
    params = ContinuationParameters(ds=0.05, ds_max=0.2, p_max=2.0, max_steps=100,
                                    corrector=corrector)
    branch, _ = hopf_curve(pb, pb.steady(1.0, 2.0) + 0.01, 2.02, 1.0, 0.97, params)
    assert branch.stop_reason.startswith("reached p_max")
    a, b, omega = branch.p, branch.observable("p1"), branch.observable("omega")
    assert a[0] == 1.0 and abs(a[-1] - 2.0) < 1e-12 and len(branch) > 5
    assert np.max(np.abs(b - 1 - a**2)) < 1e-8
    assert np.max(np.abs(omega - a)) < 1e-8
    assert not branch.special_points          # no codimension-2 point on this curve


@pytest.mark.parametrize("corrector", ["newton", "chord"])
def test_bt_normal_form_hopf_curve_ends_at_bt(corrector):
    """x' = y, y' = b1 + b2 x + x^2 - x y: Hopf curve b1 = 0, omega^2 = -b2; omega -> 0 at the
    BT point b1 = b2 = 0, located to 1e-6 (the curve passes on to the mirror omega < 0)."""
    params = ContinuationParameters(ds=0.05, ds_max=0.1, p_min=-1.0, p_max=0.5, max_steps=200,
                                    corrector=corrector)
    branch, _ = hopf_curve(BogdanovTakensNormalForm(), [0.0, 0.0], 0.0, -1.0, 1.0, params)
    b2, b1, omega = branch.p, branch.observable("p1"), branch.observable("omega")
    assert np.max(np.abs(b1)) < 1e-8 and np.max(np.abs(omega**2 + b2)) < 1e-8
    bt = branch.special("bt")
    assert len(bt) == 1 and bt[0].data["converged"]
    assert abs(bt[0].param) < 1e-6 and abs(bt[0].observables["p1"]) < 1e-6
    assert abs(bt[0].state[-1]) < 1e-6


@pytest.mark.parametrize("corrector", ["newton", "chord"])
def test_bautin_point_of_the_generalised_hopf_normal_form(corrector):
    """z' = (b1 + i) z + b2 z|z|^2 - z|z|^4: along the Hopf curve b1 = 0 (omega 1) traced in
    b2 from -1 to 1 with lyapunov=True, l1 = 2 b2 at every point (continuation.normalform
    through SliceAtP2; |q| = 1 in R^2 doubles the coefficient of the complex
    form, as for Stuart-Landau in test_hopf_lyapunov), and the Bautin point b2 = 0 is
    located to 1e-8."""
    params = ContinuationParameters(ds=0.15, ds_max=0.3, p_min=-1.0, p_max=1.0, max_steps=100,
                                    corrector=corrector)
    branch, _ = hopf_curve(BautinNormalForm(), [0.0, 0.0], 0.0, -1.0, 1.0, params, lyapunov=True)
    b2, l1 = branch.p, branch.observable("l1")
    assert branch.stop_reason.startswith("reached p_max") and len(branch) > 5
    assert np.max(np.abs(branch.observable("p1"))) < 1e-10
    assert np.max(np.abs(branch.observable("omega") - 1.0)) < 1e-10
    assert np.max(np.abs(l1 - 2 * b2)) < 1e-8
    bautin = branch.special("bautin")
    assert len(bautin) == 1 and bautin[0].data["converged"]
    assert abs(bautin[0].param) < 1e-8


@pytest.mark.parametrize("direction", ["u", "p1", "omega", "p2", "all"])
def test_hopf_test_function_derivatives_taylor(direction):
    """Rows Re g, Im g of the Hopf system's Jacobian (J_u[v] for complex v, the mass
    derivative d/du (B(u) v), g_p1, g_omega, g_p2) against g: remainder ratios ~4."""
    pb = StateDependentMass()
    u, p1, p2, omega = np.array([0.7, -0.4, 0.9]), 1.3, 0.6, 0.8
    curve = HopfCurveProblem(pb, u, p1, p2, omega)
    x = curve.x0(u, p1, omega)
    rng = np.random.default_rng(3)
    dx, dp2 = rng.standard_normal(5), 0.0
    mask = {"u": [0, 1, 2], "p1": [3], "omega": [4], "p2": [], "all": [0, 1, 2, 3, 4]}[direction]
    dx[[i for i in range(5) if i not in mask]] = 0.0
    dp2 = 1.0 if direction in ("p2", "all") else 0.0
    f = lambda z: curve.residual(z[:-1], z[-1])
    derivative = curve.jacobian(x, p2) @ dx + curve.dparam(x, p2) * dp2
    _, rem = taylor_remainders(f, np.append(x, p2), np.append(dx, dp2), derivative, rows=[3, 4])
    assert rem[0] > 1e-12
    assert all(3.8 < q < 4.2 for q in ratios(rem)), ratios(rem)


def test_hopf_needs_mass():
    class NoMass(BrusselatorDAE):
        mass = None
    with pytest.raises(ValueError, match="mass"):
        HopfCurveProblem(NoMass(), [1.0, 2.0, 3.0], 2.0, 1.0, 1.0)


@pytest.mark.slow
def test_channel_hopf_system_taylor():
    """The channel's Hopf system on coarse (complex-step second derivatives of the model,
    ALE mass derivative d/dU (B(U) v) from the Jacobian with Udot = v): Taylor ratios ~4 in
    every unknown (U from eps = 2e-3 on: at 1e-2 the cubic term still shows, 5.95 -> 4.10)."""
    from bifurc import Channel
    from bifurc.curves import ChannelTwoParameters
    from bifurc.params import make_parameters
    channel = Channel("coarse")
    steady = channel.with_parameters(make_parameters(re=200.0, c_lambda=1600.0)).steady()
    curve = HopfCurveProblem(ChannelTwoParameters(channel, steady.par), steady.U, 200.0, 1600.0, 1.0)
    x, n = curve.x0(steady.U, 200.0, 1.0), curve.n
    rng = np.random.default_rng(0)
    for part in ("u", "re", "omega", "c_lambda"):
        dx, dp2 = np.zeros(n + 2), 0.0
        if part == "u":
            dx[:n] = 1e-2 * rng.standard_normal(n)
        elif part == "re":
            dx[n] = 1.0
        elif part == "omega":
            dx[n + 1] = 1.0
        else:
            dp2 = 10.0
        derivative = curve.jacobian(x, 1600.0) @ dx + curve.dparam(x, 1600.0) * dp2
        _, rem = taylor_remainders(lambda z: curve.residual(z[:-1], z[-1]), np.append(x, 1600.0),
                                   np.append(dx, dp2), derivative,
                                   eps0=2e-3 if part == "u" else 1e-2, rows=[n, n + 1])
        assert all(3.6 < q < 4.4 for q in ratios(rem)), (part, ratios(rem))


def test_killed_hopf_curve_resumes_point_by_point(tmp_path):
    """The Brusselator's Hopf curve killed after 4 points and resumed from its file: the
    complex borders come back from the side file and the curve repeats the uninterrupted
    one entry by entry (still on b = 1 + a^2, omega = a)."""
    pb = BrusselatorDAE()

    def run(name, callback=None, resume=None):
        params = ContinuationParameters(ds=0.05, ds_max=0.2, p_max=2.0, max_steps=100,
                                        save_path=str(tmp_path / name))
        return hopf_curve(pb, pb.steady(1.0, 2.0) + 0.01, 2.02, 1.0, 0.97,
                          None if resume else params, callback=callback, resume=resume)[0]
    def recorder(name, borders, then=None):
        def callback(branch):
            with np.load(borders_path(str(tmp_path / name))) as data:
                borders[int(data["index"])] = np.concatenate([data["b"], data["c"]])
            if then is not None:
                then(branch)
        return callback
    reference_borders, resumed_borders = {}, {}
    reference = run("reference.npz", callback=recorder("reference.npz", reference_borders))
    count = {"n": 0}

    def kill(branch):
        count["n"] += 1
        if count["n"] == 4:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run("killed.npz", callback=kill)
    resumed = run("killed.npz", resume=str(tmp_path / "killed.npz"),
                  callback=recorder("killed.npz", resumed_borders))
    assert resumed.statistics["resumed_borders"] == "borders of the last point restored"
    # the same complex borders (phase included: c^H v = 1 fixes the phase of v from c)
    assert sorted(resumed_borders) == list(range(5, len(reference)))
    for index, borders in resumed_borders.items():
        np.testing.assert_allclose(borders, reference_borders[index], rtol=0, atol=1e-10)
    assert len(resumed) == len(reference) > 6
    for key in ("p1", "omega"):
        np.testing.assert_allclose(resumed.observable(key), reference.observable(key),
                                   rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(resumed.p, reference.p, rtol=1e-12, atol=1e-12)
    assert list(resumed.newton_iterations) == list(reference.newton_iterations)
    a, b = resumed.p, resumed.observable("p1")
    assert np.max(np.abs(b - 1 - a**2)) < 1e-8


def test_channel_problem_mass_derivative_taylor(steady_state, channel):
    """ChannelProblem.mass_derivative(u, p, v) = d/du (B(u) v), which the crossing monitor's
    Hopf-system fallback uses (bifurc.crossings.hopf_newton): Taylor ratios ~4 with a
    smooth beam displacement and a random state direction, at the row scaling of a stiff
    beam too."""
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    st = steady_state("coarse", 200.0)
    rng = np.random.default_rng(3)
    n = st.U.size
    v = rng.standard_normal(n)
    du = 1e-2 * rng.standard_normal(n)
    for scaled in (False, True):
        problem = ChannelProblem(channel("coarse"), make_parameters(re=200.0, c_lambda=1600.0))
        if scaled:
            problem.row_scale = 1.0 + rng.random(n)
        K = problem.mass_derivative(st.U, 200.0, v)
        _, rem = taylor_remainders(lambda z: problem.mass(z, 200.0) @ v, st.U, du, K @ du,
                                   eps0=1e-2)
        assert rem[0] > 1e-10
        assert all(3.6 < q < 4.4 for q in ratios(rem)), (scaled, ratios(rem))


def test_channel_problem_third_derivatives_taylor(steady_state, channel):
    """ChannelProblem.third_derivative(u, p, x, y) = J_uu[x, y] and mass_second_derivative(u,
    p, v, c) = d/du (d/du (B(u) v))[c], which the Hopf normal form needs (complex steps,
    continuation.complexstep): the derivatives of second_derivative (Taylor ratios ~4) and
    of mass_derivative, J_uu symmetric, with and without a row scaling."""
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    st = steady_state("coarse", 200.0)
    rng = np.random.default_rng(5)
    n = st.U.size
    x, y, c = (1e-2 * rng.standard_normal(n) for _ in range(3))
    v, w = rng.standard_normal(n), rng.standard_normal(n)      # the forms are linear in these
    for scaled in (False, True):
        problem = ChannelProblem(channel("coarse"), make_parameters(re=200.0, c_lambda=1600.0))
        if scaled:
            problem.row_scale = 1.0 + rng.random(n)
        Jxy = problem.third_derivative(st.U, 200.0, x, y)
        _, rem = taylor_remainders(lambda z: problem.second_derivative(z, 200.0, x, 0.0)[0] @ w, st.U, y,
                                   Jxy @ w, eps0=1e-1)
        assert rem[0] > 1e-10
        assert all(3.6 < q < 4.4 for q in ratios(rem)), (scaled, ratios(rem))
        Jyx = problem.third_derivative(st.U, 200.0, y, x)
        assert abs(Jxy - Jyx).max() <= 1e-9 * abs(Jxy).max()
        K2 = problem.mass_second_derivative(st.U, 200.0, v, 10 * c)
        # B(u) v is quadratic in u here (the spine map is linear in the wall), so the
        # first-order remainder of d/du (B(u) v) sits at the rounding of the two Jacobians
        # whose difference mass_derivative is (~2e-11), for every eps: a wrong K2 would
        # leave a remainder of order eps |K2 w|
        eps, rem = taylor_remainders(lambda z: problem.mass_derivative(z, 200.0, v) @ w, st.U, 10 * c, K2 @ w,
                                     eps0=1e-1)
        first = np.linalg.norm(K2 @ w)
        assert first > 1.0
        assert all(r <= 1e-8 * e * first for e, r in zip(eps, rem)), (scaled, rem)


def test_second_complex_step_is_accurate_to_rounding():
    """continuation.complexstep on f(u) = exp(u0) sin(u1) u2^3 (vector-valued, analytic):
    f''[x, y] against the exact bilinear form, to 1e-11, and a real assembly refused."""
    from continuation.complexstep import complex_step, symmetric_second

    def f(u):
        return np.array([np.exp(u[0]) * np.sin(u[1]) * u[2] ** 3, u[0] * u[1] / u[2]])

    def hessians(u):
        e, s, co, z = np.exp(u[0]), np.sin(u[1]), np.cos(u[1]), u[2]
        H0 = np.array([[e * s * z**3, e * co * z**3, 3 * e * s * z**2],
                       [e * co * z**3, -e * s * z**3, 3 * e * co * z**2],
                       [3 * e * s * z**2, 3 * e * co * z**2, 6 * e * s * z]])
        H1 = np.array([[0, 1 / z, -u[1] / z**2], [1 / z, 0, -u[0] / z**2],
                       [-u[1] / z**2, -u[0] / z**2, 2 * u[0] * u[1] / z**3]])
        return H0, H1
    u = np.array([0.3, 1.1, 0.8])
    x, y = np.array([1.0, -2.0, 0.5]), np.array([0.2, 0.7, -1.3])
    H0, H1 = hessians(u)
    exact = np.array([x @ H0 @ y, x @ H1 @ y])
    assert np.max(np.abs(symmetric_second(f, u, x, y) - exact)) <= 1e-11 * np.max(np.abs(exact))
    assert np.max(np.abs(symmetric_second(f, u, x, x) - [x @ H0 @ x, x @ H1 @ x])) <= 1e-11 * 10
    with pytest.raises(TypeError, match="came back real"):
        complex_step(lambda z: np.real(f(z)), u, x)


def test_a_curve_file_of_a_killed_run_is_continued_not_taken_as_finished(tmp_path):
    """bifurc.curves reads each curve's checkpoint before a (resumed) neutral or fold-curve
    run: a file whose stop_reason is still "running" (the process was killed between two
    points) or "interrupted" is continued; any other reason is a finished curve.  (A hard
    kill of a neutral run on dynamic left its first curve "running", and the resumed run
    skipped it as finished.)"""
    from bifurc.curve_checkpoints import finished_curve as _finished
    pb = BrusselatorDAE()
    path = tmp_path / "curve.npz"
    params = ContinuationParameters(ds=0.05, ds_max=0.2, p_max=1.3, max_steps=100, save_path=str(path))
    branch, _ = hopf_curve(pb, pb.steady(1.0, 2.0), 2.0, 1.0, 1.0, params)
    assert branch.stop_reason.startswith("reached p_max")
    assert _finished(str(path)).stop_reason == branch.stop_reason
    assert _finished(str(tmp_path / "absent.npz")) is None
    for reason in ("running", "interrupted (KeyboardInterrupt)"):
        branch.stop_reason = reason
        branch.save(str(path))
        assert _finished(str(path)) is False, reason


def test_bordered_by_blocks_solves_the_bordered_hopf_matrix_near_and_at_singular_L():
    """continuation.hopfcurve.BorderedByBlocks against a dense solve of M = [[L, b], [r^T, 0]]
    and M^T, with L = J - i omega B regular and nearly singular (the shift at an eigenvalue to
    1e-12), and an error where a Schur complement vanishes."""
    from continuation.hopfcurve import BorderedByBlocks
    from continuation.twoparam import ComplexSuperLU
    rng = np.random.default_rng(11)
    n = 40
    J = sp.random(n, n, 0.2, random_state=3) + 3 * sp.eye(n)
    B = sp.diags(1.0 + rng.random(n))
    lam = np.linalg.eigvals(np.linalg.solve(B.toarray(), J.toarray()))
    mu = lam[np.argmax(np.abs(lam.imag))]
    b, r = rng.standard_normal(n) + 1j * rng.standard_normal(n), rng.standard_normal(n) + 1j * rng.standard_normal(n)
    for shift in (mu + 0.3j, mu * (1 + 1e-12)):
        L = sp.csr_matrix(J - shift * B)
        M = np.block([[L.toarray(), b[:, None]], [r[None, :], np.zeros((1, 1))]])
        solver = BorderedByBlocks(ComplexSuperLU(L), b, r)
        rhs = rng.standard_normal(n + 1) + 1j * rng.standard_normal(n + 1)
        for transpose, A in ((False, M), (True, M.T)):
            x = solver.solve(rhs, transpose)
            assert np.linalg.norm(A @ x - rhs) <= 1e-10 * np.linalg.norm(A, 2) * np.linalg.norm(x), (shift, transpose)
    e = np.eye(n, dtype=complex)
    with pytest.raises(ArithmeticError):              # r^T L^-1 b = 0: M singular, not eliminable
        BorderedByBlocks(ComplexSuperLU(sp.identity(n, dtype=complex, format="csc")), e[0], e[1])


class _FailingBorderedSolves(BrusselatorDAE):
    """The DAE Brusselator whose bordered Hopf matrix M (n + 1 unknowns) factorises but whose
    solves fail, as PARDISO's did at 446 240 unknowns; every other matrix is solved exactly."""

    def factorize(self, A):
        from solvers.linear import factorize

        class Failing:
            def solve(self, b, transpose=False):
                raise np.linalg.LinAlgError("linear solve failed: backward error 3e-06 (test)")
        if A.shape[0] == 4 and np.iscomplexobj(A.data):
            return Failing()
        return factorize(A, backend="superlu")


def test_a_bordered_matrix_whose_solves_fail_is_eliminated_by_blocks():
    """M is factorised by default; where its solves fail the curve goes over, with a warning,
    to an LU of J - i omega B and the border eliminated by blocks, and still lies on
    b = 1 + a^2, omega = a (the same curve as with M)."""
    pb = _FailingBorderedSolves()
    params = ContinuationParameters(ds=0.05, ds_max=0.2, p_max=2.0, max_steps=100)
    with pytest.warns(RuntimeWarning, match="bordered matrix's solves failed"):
        branch, _ = hopf_curve(pb, pb.steady(1.0, 2.0) + 0.01, 2.02, 1.0, 0.97, params)
    assert branch.stop_reason.startswith("reached p_max") and len(branch) > 5
    a, b, omega = branch.p, branch.observable("p1"), branch.observable("omega")
    assert np.max(np.abs(b - 1 - a**2)) < 1e-8
    assert np.max(np.abs(omega - a)) < 1e-8
    with pytest.warns(RuntimeWarning, match="bordered matrix's solves failed"):
        system = HopfCurveProblem(pb, pb.steady(1.0, 2.0) + 0.01, 2.02, 1.0, 0.97)
    assert system.by_blocks.startswith("LinAlgError: linear solve failed")
    plain = HopfCurveProblem(BrusselatorDAE(), pb.steady(1.0, 2.0) + 0.01, 2.02, 1.0, 0.97)
    assert plain.by_blocks is None


def test_a_curve_that_failed_mid_run_keeps_its_points_and_lu_count(tmp_path):
    """bifurc.curves marks a curve whose run raised as failed from its file; the file of a
    run stopped between points keeps the LU count in the side file, and the summary adds it
    up (it raised KeyError: 'lu_factorizations' instead, losing the run's report)."""
    from bifurc.curve_checkpoints import failed_curve as _failed
    pb = BrusselatorDAE()
    path = str(tmp_path / "curve.npz")
    params = ContinuationParameters(ds=0.05, ds_max=0.2, p_max=2.0, max_steps=100, save_path=path)
    count = {"n": 0}

    def fail(branch):
        count["n"] += 1
        if count["n"] == 4:
            raise np.linalg.LinAlgError("linear solve failed (test)")
    with pytest.raises(np.linalg.LinAlgError):
        hopf_curve(pb, pb.steady(1.0, 2.0) + 0.01, 2.02, 1.0, 0.97, params, callback=fail)
    branch = _failed(path, np.linalg.LinAlgError("linear solve failed (test)"), None)
    assert branch.stop_reason == "failed: LinAlgError: linear solve failed (test)"
    assert len(branch) >= 4 and branch.statistics["lu_factorizations"] > 0
