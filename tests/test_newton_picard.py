"""Newton-Picard (solvers.newton_picard) against the GMRES shooting Newton and the dense
monodromy, on the Brusselator driving twelve damped modes (n = 26; test_orbits_inexact)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers.newton_picard import NewtonPicard
from solvers.orbits import Trajectory, solve_orbit

from test_orbits_inexact import A, B, COUPLING, DrivenModes

N = 200


class DrivenModesB(DrivenModes):
    """With the parameter derivative of the residual u' - f(u, b): the orbit with b free."""

    def parameter_derivative(self, u, udot, b):
        return np.r_[u[0], -u[0], np.zeros(u.size - 2)]


@pytest.fixture(scope="module")
def start():
    """A point near the cycle and its period from an integration onto it (a start, not the answer)."""
    model = DrivenModesB()

    def crossing(t, u):
        return u[0] - A
    crossing.direction = 1
    sol = solve_ivp(lambda t, u: model.f(u, B), (0, 200), np.r_[1.0, 1.0, np.zeros(model.L.shape[0])],
                    rtol=1e-8, atol=1e-8, events=crossing, dense_output=True)
    te = sol.t_events[0]
    return model, sol.sol(te[-1]) + 0.01, 1.01 * (te[-1] - te[-2])


def test_a_block_tangent_is_its_columns(start):
    model, u0, T0 = start
    traj = Trajectory(model, u0, T0, B, 40, with_parameter=True)
    X = np.random.default_rng(1).standard_normal((u0.size, 3))
    dT, dp = np.array([0.0, 1.0, 0.3]), np.array([0.0, 0.0, 2.0])
    block = traj.tangent(X, dT, dp)
    for k in range(3):
        assert np.allclose(block[:, k], traj.tangent(X[:, k], dT[k], dp[k]), rtol=1e-13, atol=1e-13)


def test_newton_picard_finds_the_gmres_orbit_quadratically(start):
    model, u0, T0 = start
    gm = solve_orbit(model, u0, T0, B, N, tol=1e-9, multipliers=False)
    npk = solve_orbit(model, u0, T0, B, N, tol=1e-9, multipliers=False, method="newton-picard")
    assert gm.converged and npk.converged
    assert np.max(np.abs(npk.U0 - gm.U0)) < 1e-8 and abs(npk.T - gm.T) < 1e-9
    assert npk.iterations <= gm.iterations + 1          # an exact step: Newton's quadratic rate
    assert npk.stats.picard_iterations > 0 and npk.stats.gmres_iterations == 0


def test_newton_picard_with_a_free_parameter(start):
    """The period fixed by the constraint, the parameter b free (the bordered P system)."""
    model, u0, T0 = start
    ref = solve_orbit(model, u0, T0, B, N, tol=1e-10, multipliers=False)
    T_fix = ref.T * 1.002
    kw = dict(tol=1e-9, multipliers=False, constraint=(np.zeros(u0.size), 1.0, 0.0, T_fix))
    gm = solve_orbit(model, ref.U0, ref.T, B, N, **kw)
    npk = solve_orbit(model, ref.U0, ref.T, B, N, method="newton-picard", **kw)
    assert abs(gm.T - T_fix) < 1e-9 and abs(npk.T - T_fix) < 1e-9
    assert abs(npk.p - gm.p) < 1e-8 and abs(gm.p - B) > 1e-3       # the parameter moved
    assert np.max(np.abs(npk.U0 - gm.U0)) < 1e-8


def test_newton_picard_multipliers_are_the_dense_monodromy_eigenvalues(start):
    model, u0, T0 = start
    orbit = solve_orbit(model, u0, T0, B, N, tol=1e-10, method="newton-picard", n_multipliers=8,
                        multiplier_dense_limit=10)         # n = 26 > 10: from the subspace
    M = orbit.trajectory.tangent(np.eye(u0.size))
    exact = np.linalg.eigvals(M)
    exact = exact[np.argsort(-np.abs(exact))][:8]
    assert np.all(orbit.multiplier_residuals <= NewtonPicard().multiplier_tol)
    for mu in orbit.multipliers:
        assert np.min(np.abs(exact - mu)) < 1e-7
    assert np.allclose(np.sort(np.abs(orbit.multipliers)), np.sort(np.abs(exact)), atol=1e-7)
    assert orbit.trivial_error < 1e-3             # the trivial multiplier, to the map's accuracy


def test_unconverged_subspace_multipliers_are_left_to_arpack(start):
    """A block Arnoldi too short to converge them (one block, no restart): the multipliers are
    ARPACK's, never the unconverged Ritz values, and the fallback is counted."""
    model, u0, T0 = start
    kw = dict(tol=1e-10, n_multipliers=8, multiplier_dense_limit=10)
    arpack = solve_orbit(model, u0, T0, B, N, **kw)
    short = NewtonPicard(arnoldi_depth=1, multiplier_restarts=0, multiplier_tol=1e-14)
    npk = solve_orbit(model, u0, T0, B, N, method="newton-picard", newton_picard=short, **kw)
    assert npk.stats.multiplier_fallbacks == 1 and npk.multiplier_residuals is None
    assert np.allclose(np.sort_complex(npk.multipliers), np.sort_complex(arpack.multipliers), atol=1e-7)


def test_a_neighbouring_orbit_starts_from_the_recycled_subspace(start):
    model, u0, T0 = start
    first = solve_orbit(model, u0, T0, B, N, tol=1e-9, method="newton-picard", n_multipliers=8,
                        multiplier_dense_limit=10)
    cold = solve_orbit(model, first.U0, first.T, B + 0.02, N, tol=1e-9, method="newton-picard",
                       multipliers=False)
    warm = solve_orbit(model, first.U0, first.T, B + 0.02, N, tol=1e-9, method="newton-picard",
                       multipliers=False, subspace=first.subspace)
    assert np.max(np.abs(warm.U0 - cold.U0)) < 1e-8
    assert warm.stats.jacobian_products < cold.stats.jacobian_products


def test_bad_newton_picard_input_names_the_parameter(start):
    model, u0, T0 = start
    with pytest.raises(ValueError, match="method"):
        solve_orbit(model, u0, T0, B, N, method="picard")
    with pytest.raises(ValueError, match="rho"):
        NewtonPicard(rho=1.5)
    with pytest.raises(ValueError, match="max_inner"):
        NewtonPicard(max_inner=0)


def test_a_hopf_start_from_the_steady_eigenvectors_needs_fewer_products():
    """Near a Hopf point the monodromy of the small cycle is exp(T J) up to O(amplitude):
    spectral_subspace's basis of the steady eigenvectors with |exp(lambda T)| >= rho starts
    Newton-Picard and its multipliers near the dominant subspace.  The Brusselator's twelve
    driven modes (damping 0.02 j) put eight multipliers in a cluster in [0.3, 0.9], as the
    channel's are: from the seed, the orbits and multipliers are those of the random start
    and of the dense monodromy, for fewer monodromy columns."""
    from solvers.newton_picard import spectral_subspace
    from solvers.orbit_family import HopfPoint, cycle_from_hopf
    model, b = DrivenModesB(), 2.0                     # Brusselator (A = 1): Hopf at b = 1 + A^2
    u = np.r_[A, b / A, np.zeros(model.L.shape[0])]
    u[2:] = -np.linalg.solve(model.L, COUPLING * (u[0] - A) * model.drive)
    lam, vecs = np.linalg.eig(model.df(u, b))
    k = int(np.argmin(np.abs(lam - 1j * A)))
    hopf = HopfPoint(u, b, float(lam[k].imag), vecs[:, k])
    T = 2 * np.pi / hopf.omega
    seed = spectral_subspace(lam, vecs, T, NewtonPicard().rho)
    mu_seed = np.exp(lam * T)
    assert seed.dim == int(np.sum(np.abs(mu_seed) >= 0.5))          # pairs as Re and Im
    kw = dict(N=N, amplitude=0.05, tol=1e-10, method="newton-picard", n_multipliers=8,
              multiplier_dense_limit=10)
    cold = cycle_from_hopf(model, hopf, **kw)
    warm = cycle_from_hopf(model, hopf, subspace=seed, **kw)
    for c, w in zip((cold.orbit,), (warm.orbit,)):
        assert abs(c.p - w.p) < 1e-9 and abs(c.T - w.T) < 1e-9
        M = Trajectory(model, w.U0, w.T, w.p, N).tangent(np.eye(u.size))
        exact = np.linalg.eigvals(M)
        exact = exact[np.argsort(-np.abs(exact))][:8]
        assert w.stats.multiplier_fallbacks == 0
        for m in w.multipliers:
            assert np.min(np.abs(exact - m)) < 1e-7
    print(f"\nmonodromy columns of the A orbit: {cold.orbit.stats.jacobian_products} from a random "
          f"block, {warm.orbit.stats.jacobian_products} from the steady eigenvectors")
    assert warm.orbit.stats.jacobian_products < cold.orbit.stats.jacobian_products
