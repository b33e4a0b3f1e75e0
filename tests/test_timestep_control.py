"""Cost and control of solvers/timestep.py: Jacobian reuse against full Newton on a few
thousand unknowns, the adaptive controller on a fast transient then a slow decay, recovery
from failed steps, checkpoints (bitwise resume, interruption), stop and progress callbacks."""
import os

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import linear
from solvers.time_result import StepFailure
from solvers.timestep import integrate


class Brusselator:
    """u' = a + u^2 v - (b+1) u + D u_xx, v' = b u - u^2 v + D v_xx on [0, 1] (Neumann),
    U = (u, v) on N points; b > 1 + a^2 oscillates (a Hopf limit cycle)."""

    def __init__(self, N=1500, a=1.0, b=3.0, D=1e-3):
        self.N, self.a, self.b = N, a, b
        h = 1.0 / (N - 1)
        L = sp.diags([np.ones(N - 1), -2 * np.ones(N), np.ones(N - 1)], [-1, 0, 1]).tolil()
        L[0, 1] = L[N - 1, N - 2] = 2.0                     # mirrored ghost points
        self.L = (D / h ** 2) * L.tocsr()
        self.x = np.linspace(0, 1, N)

    def initial(self):
        return np.concatenate([self.a + 0.5 * np.cos(np.pi * self.x), self.b / self.a + 0 * self.x])

    def residual(self, U, Udot, p=None):
        u, v = U[:self.N], U[self.N:]
        fu = self.a + u * u * v - (self.b + 1) * u + self.L @ u
        fv = self.b * u - u * u * v + self.L @ v
        return Udot - np.concatenate([fu, fv])

    def jacobian(self, U, Udot, p=None):
        u, v = U[:self.N], U[self.N:]
        J = sp.bmat([[sp.diags(2 * u * v - (self.b + 1)) + self.L, sp.diags(u * u)],
                     [sp.diags(self.b - 2 * u * v), sp.diags(-u * u) + self.L]])
        return (-J).tocsr()

    def mass(self, U, p=None):
        return sp.identity(2 * self.N, format="csr")

    def observe(self, t, U, Udot):
        return {"u_mid": U[self.N // 2], "u_max": np.max(U[:self.N])}


def test_jacobian_reuse_few_factorisations_same_solution_as_full_newton():
    dae = Brusselator(N=1000)                               # 2000 unknowns
    runs = {}
    for tol in (1e-8, 1e-10):                               # newton_rtol (default, tight)
        for newton in ("modified", "full"):
            runs[tol, newton] = integrate(dae, dae.initial(), 0.0, t_end=4.0, dt=0.01, newton=newton,
                                          newton_rtol=tol, newton_atol=tol / 100)
    m, f = runs[1e-8, "modified"].stats, runs[1e-8, "full"].stats
    print("\nmodified:", m.summary(), "\nfull:    ", f.summary())
    assert m.steps == f.steps == 403                        # 400 intervals, the first in 4 steps
    assert m.factorizations / m.steps < 0.05
    assert f.factorizations >= f.steps
    assert m.newton_iterations / m.steps < 4
    U = runs[1e-8, "full"].U
    assert np.max(np.abs(U - dae.initial())) > 0.5         # the state moved a lot
    # the two converged solutions differ by what the Newton tolerance allows, accumulated
    diff = {tol: np.max(np.abs(runs[tol, "modified"].U - runs[tol, "full"].U)) / np.max(np.abs(U))
            for tol in (1e-8, 1e-10)}
    print("relative difference modified - full Newton:", diff)
    assert diff[1e-8] < 1e-5 and diff[1e-10] < 1e-7 and diff[1e-10] < diff[1e-8] / 10


class FastSlow:
    """y1' = -k (y1 - y2), y2' = -y2, y = (0, 1) at t = 0: a transient of time scale 1/k, then
    a slow decay."""

    def __init__(self, k=1000.0):
        self.k = k
        self.A = sp.csr_matrix(np.array([[k, -k], [0.0, 1.0]]))

    def residual(self, U, Udot, p=None):
        return Udot + self.A @ U

    def jacobian(self, U, Udot, p=None):
        return self.A

    def mass(self, U, p=None):
        return sp.identity(2, format="csr")

    def exact(self, t):
        k = self.k
        return np.array([k / (k - 1) * (np.exp(-t) - np.exp(-k * t)), np.exp(-t)])

    def observe(self, t, U, Udot):
        e = np.abs(U - self.exact(t))
        return {"error": np.max(e), "scaled_error": np.max(e / (1e-8 + 1e-5 * np.abs(self.exact(t))))}


def test_adaptive_steps_grow_and_error_follows_tolerance():
    dae = FastSlow()
    runs = {}
    for rtol in (1e-4, 1e-5):
        r = integrate(dae, [0.0, 1.0], 0.0, t_end=5.0, dt=1e-5, adaptive=True, rtol=rtol, atol=1e-8)
        h = np.diff(r.times)
        runs[rtol] = r
        print(f"\nrtol {rtol}: {r.stats.summary()}; h from {h[2]:.2e} to {h[-2]:.2e}; "
              f"max error {np.max(r.series['error']):.2e}")
        assert r.stop_reason == "t_end" and r.t == 5.0
        assert h[-2] > 1e3 * h[2]                           # steps grew by three decades
        assert np.all(h[1:] <= 2.2 * h[:-1])                 # bounded growth
        assert np.max(r.series["error"]) < 20 * rtol          # global error ~ local tolerance
    # a tenfold tighter tolerance: more steps, smaller error (about 10^(2/3) for BDF2)
    e4, e5 = (np.max(runs[k].series["error"]) for k in (1e-4, 1e-5))
    assert runs[1e-5].stats.steps > 1.8 * runs[1e-4].stats.steps
    assert 2 < e4 / e5 < 20


class Faulty:
    """Wraps a dae: the residual is NaN on chosen calls (a failing step) or from a time on
    (a blow-up), or raises `error` on call number raise_at (an interruption)."""

    def __init__(self, dae, nan_calls=(), nan_after_t=np.inf, raise_at=None, error=RuntimeError):
        self.dae, self.nan_calls, self.nan_after_t = dae, set(nan_calls), nan_after_t
        self.raise_at, self.error, self.calls = raise_at, error, 0
        self.jacobian, self.mass, self.observe = dae.jacobian, dae.mass, dae.observe

    def residual(self, U, Udot, p=None):
        self.calls += 1
        if self.calls == self.raise_at:
            raise self.error("interrupted inside the dae")
        R = self.dae.residual(U, Udot)
        return R * np.nan if self.calls in self.nan_calls or U[-1] > self.nan_after_t else R


class Clocked:
    """The Brusselator with a clock unknown appended (tau' = 1), to place faults in time."""

    def __init__(self, N):
        self.b = Brusselator(N)

    def initial(self):
        return np.append(self.b.initial(), 0.0)

    def residual(self, U, Udot, p=None):
        return np.append(self.b.residual(U[:-1], Udot[:-1]), Udot[-1] - 1)

    def jacobian(self, U, Udot, p=None):
        return sp.block_diag([self.b.jacobian(U[:-1], Udot[:-1]), sp.csr_matrix((1, 1))]).tocsr()

    def mass(self, U, p=None):
        return sp.identity(len(U), format="csr")

    def observe(self, t, U, Udot):
        return self.b.observe(t, U[:-1], Udot[:-1])


def test_failed_step_is_halved_and_the_fixed_grid_is_recovered():
    dae = Clocked(50)
    clean = integrate(dae, dae.initial(), 0.0, n_steps=40, dt=0.05)
    faulty = Faulty(dae, nan_calls=[60])
    r = integrate(faulty, dae.initial(), 0.0, n_steps=40, dt=0.05)
    assert r.stats.newton_failures == 1
    assert r.stop_reason == "n_steps" and r.t == clean.t
    grid = 0.05 * np.arange(1, 41)
    assert np.all(np.isin(grid, r.times))                   # every grid point was reached exactly
    assert len(r.times) == len(clean.times) + 1             # one interval took two half steps
    assert np.max(np.abs(r.U - clean.U)) < 1e-3


def test_step_failure_keeps_the_last_state_and_the_checkpoint(tmp_path):
    dae = Clocked(50)
    path = tmp_path / "run.npz"
    with pytest.raises(StepFailure) as info:
        integrate(Faulty(dae, nan_after_t=0.52), dae.initial(), 0.0, t_end=1.0, dt=0.05,
                  dt_min=0.05 / 64, checkpoint=path)
    err = info.value
    assert "dt_min" in str(err) and 0.5 <= err.t < 0.52            # halved steps got closer
    assert err.result.stop_reason == "failure" and err.U[-1] == pytest.approx(err.t)
    assert np.all(np.isfinite(err.U)) and err.result.times[-1] == err.t
    with np.load(path) as z:
        assert z["ts"][-1] == err.t and np.array_equal(z["Us"][-1], err.U)


@pytest.fixture(params=["pardiso", "superlu"])
def backend(request):
    if request.param not in linear.available_backends():
        pytest.skip("no MKL")
    return lambda A: linear.factorize(A, request.param)


def test_resume_from_checkpoint_is_bitwise_identical(tmp_path, backend):
    dae = Clocked(200)
    kw = dict(n_steps=80, dt=0.05, factorize=backend)
    whole = integrate(dae, dae.initial(), 0.0, **kw)
    assert whole.stats.factorizations < whole.stats.steps / 4      # the matrix is really reused
    path = tmp_path / "run.npz"
    first = integrate(dae, dae.initial(), 0.0, checkpoint=path, checkpoint_every=10,
                      stop=lambda t, U, series: "paused" if len(series) == 38 else None, **kw)
    assert first.stop_reason == "paused" and first.stats.steps == 37
    second = integrate(dae, dae.initial(), 0.0, resume=path, **kw)
    assert second.stop_reason == "n_steps" and second.stats.steps == whole.stats.steps
    assert np.array_equal(second.U, whole.U) and np.array_equal(second.Udot, whole.Udot)
    assert np.array_equal(second.times, whole.times)
    assert np.array_equal(second.series["u_mid"], whole.series["u_mid"])
    third = integrate(dae, dae.initial(), 0.0, resume=first.state, **kw)      # from memory
    assert np.array_equal(third.U, whole.U)


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_interrupted_run_keeps_a_checkpoint_and_resumes_to_the_same_state(tmp_path, error):
    dae = Clocked(200)
    kw = dict(n_steps=60, dt=0.05)
    whole = integrate(dae, dae.initial(), 0.0, **kw)
    path = tmp_path / "run.npz"
    seen = []
    with pytest.raises(error):
        integrate(Faulty(dae, raise_at=100, error=error), dae.initial(), 0.0, checkpoint=path,
                  checkpoint_every=25, callback=seen.append, **kw)
    last = seen[-1]                                          # the last accepted step
    assert 10 < last["steps"] < 60
    with np.load(path) as z:
        assert z["ts"][-1] == last["t"]                     # written for the last accepted step
    resumed = integrate(dae, dae.initial(), 0.0, resume=path, **kw)
    assert np.array_equal(resumed.U, whole.U)
    assert np.array_equal(resumed.series["u_max"], whole.series["u_max"])
    assert not os.path.exists(f"{path}.tmp")


def test_resume_rejects_a_different_problem(tmp_path):
    dae = Clocked(20)
    path = tmp_path / "run.npz"
    integrate(dae, dae.initial(), 0.0, n_steps=5, dt=0.05, checkpoint=path)
    with pytest.raises(ValueError, match="does not match"):
        integrate(Clocked(30), Clocked(30).initial(), 0.0, n_steps=10, dt=0.05, resume=path)


def test_adaptive_run_resumes_bitwise_and_a_finished_run_stays_finished(tmp_path):
    dae = Clocked(100)
    kw = dict(t_end=3.0, dt=1e-3, adaptive=True, rtol=1e-4)
    whole = integrate(dae, dae.initial(), 0.0, **kw)
    assert whole.stats.steps > 30 and np.ptp(np.diff(whole.times)) > 1e-2   # the step varied
    path = tmp_path / "run.npz"
    first = integrate(dae, dae.initial(), 0.0, checkpoint=path,
                      stop=lambda t, U, series: "paused" if t > 1.0 else None, **kw)
    assert first.stop_reason == "paused"
    second = integrate(dae, dae.initial(), 0.0, resume=path, **kw)
    assert np.array_equal(second.times, whole.times) and np.array_equal(second.U, whole.U)
    again = integrate(dae, dae.initial(), 0.0, resume=second.state, **kw)
    assert again.stop_reason == "t_end" and again.stats.steps == second.stats.steps
