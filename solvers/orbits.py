"""Periodic orbits of a DAE as fixed points of the period map of fixed-step BDF2.

Problem interface (the project's residual signature): R(u, udot, p) = B(u) udot + F(u, p) with
    residual(u, udot, p)            -> R (n,)
    jacobian(u, udot, p)            -> dR/du at fixed udot, including d(B(u) udot)/du
    mass(u, p)                      -> B(u) = dR/dudot (may be singular: algebraic rows)
    parameter_derivative(u, udot, p) -> dR/dp (n,), only for a free parameter (p a float)
Matrices may be dense arrays or scipy sparse.  All quantities are dimensionless.

Discrete period map Phi(U0, T, p): N fixed steps of h = T/N cover [0, T].  Start (the choice
of this module, same as solvers/timestep.py): the first interval [0, h] is covered by BDF1 at
h/2^k and BDF2 at h/2^k, h/2^(k-1), ..., h/2 (k = start_levels, default 2), then N - 1 BDF2
steps of h.  The map depends on U0 alone (no second starting value, so its fixed points and
multipliers are those of a map on R^n; a two-step periodic start U_{-1} = U_{N-1} would double
the state and add the parasitic root).  All step ratios are fixed, so the BDF coefficients do
not depend on T.  A fixed point differs from the exact cycle by O(h^2) (tests/test_orbits_*).

Linearisation (exact for the discrete map, up to the step Newton tolerance step_tol, default
1e-14 relative, estimated from the contraction rate; a step whose chord iteration stagnates
below 1e-10 is accepted as at its roundoff floor): every step
    R(U_{i+1}, Udot_{i+1}, p) = 0,  Udot_{i+1} = [alpha (U_{i+1} - U_i) - gamma (U_i - U_{i-1})] / h_i
is solved by chord Newton, then A_i = dR/du + (alpha/h_i) B at the converged (U_{i+1}, Udot_{i+1})
is factorised once (and used for one polishing Newton correction, so the step equations hold to
roundoff and A_i is at the state to step_tol): it is the next step's chord matrix and the
tangent-linear operator
    A_i dU_{i+1} = B_i [(alpha + gamma) dU_i - gamma dU_{i-1}] / h_i + B_i Udot_{i+1} dT / T - R_p dp
(h_i = s_i T, so dh_i / h_i = dT / T).  One factorisation per step (N + k per map; the count
is the cost in LU equivalents); a Jacobian-vector product costs N + k solves and mass products.
Memory: all N + k factorisations are kept (fine for small problems; for large ones mind the fill).

Newton on (U0, T): residual Phi(U0, T) - U0 and the phase condition <U0 - U_ref, v_ref> = 0
(v_ref the reference time derivative), bordered Jacobian [M - I, Phi_T; v_ref^T, 0] solved by
GMRES (method "gmres") or by Newton-Picard (method "newton-picard", solvers.newton_picard: the
monodromy's dominant subspace, its complement by Picard iteration); an optional extra linear
constraint (amplitude, arclength) frees p.  Converged when
max|Phi(U0, T) - U0| <= tol (period-map tolerance, default 1e-9) and the phase residual is
below tol.  Floquet multipliers: eigenvalues of M = dPhi/dU0 (dense for n <= multiplier_dense_limit,
else ARPACK with a LinearOperator: the leading k, or with a radius r as many as it takes for
the smallest to be < r, so that none near the unit circle hides behind the computed ones); the
one nearest 1 is the trivial multiplier, reported as |mu_1 - 1| (O(h^2), -> 0 with N).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .linear import factorize as sparse_factorize
from .newton_picard import NewtonPicard, newton_picard_step, start_subspace, subspace_multipliers
from .timestep import bdf_coefficients, extrapolate

__all__ = ["step_schedule", "Trajectory", "period_map", "Orbit", "OrbitError", "solve_orbit",
           "floquet_multipliers", "floquet_vector", "OrbitStats"]


class OrbitError(RuntimeError):
    pass


@dataclass
class OrbitStats:
    factorizations: int = 0          # LU equivalents
    solves: int = 0
    residual_evaluations: int = 0
    period_maps: int = 0
    jacobian_products: int = 0        # columns: a k-column block product counts k
    block_columns: int = 0            # right-hand sides of the tangent solves (solves counts calls)
    gmres_iterations: int = 0
    newton_iterations: int = 0
    picard_iterations: int = 0       # Newton-Picard: iterations on the complement (one product each)
    multiplier_fallbacks: int = 0    # Newton-Picard: multipliers left to ARPACK (the subspace's did not converge)


class _DenseLU:
    def __init__(self, A):
        self.lu = sla.lu_factor(A, check_finite=False)   # residuals are checked for finiteness

    def solve(self, b):
        return sla.lu_solve(self.lu, b, check_finite=False)


def _factorize(A, dense_limit, factorize):
    if factorize is not None:
        return factorize(A)
    if A.shape[0] <= dense_limit:
        return _DenseLU(A.toarray() if sp.issparse(A) else np.asarray(A, dtype=float))
    return sparse_factorize(sp.csr_matrix(A))


def step_schedule(N, start_levels=2, repeats=1):
    """Fractions s_i of T (sum 1), orders, alpha_i, gamma_i of the N + k steps of the period map;
    repeats = 2: the map composed with itself over T (the same start at 0 and T/2: a period-2
    point of the N-step map, e.g. the branch after a period doubling)."""
    if int(N) != N or N < 3:
        raise ValueError(f"N (steps per period) must be an integer >= 3, got {N!r}")
    if int(start_levels) != start_levels or not 0 <= start_levels <= 10:
        raise ValueError(f"start_levels must be an integer in [0, 10], got {start_levels!r}")
    if repeats not in (1, 2, 3, 4):
        raise ValueError(f"repeats must be 1, 2, 3 or 4, got {repeats!r}")
    k = int(start_levels)
    s = [2.0 ** -k] + [2.0 ** -(k - j) for j in range(k)] + [1.0] * (int(N) - 1)
    coef = [bdf_coefficients(s[0])] + [bdf_coefficients(s[i], s[i - 1]) for i in range(1, len(s))]
    r = int(repeats)
    return (np.tile(s, r) / (N * r), np.tile([1] + [2] * (len(s) - 1), r),
            np.tile([c[0] for c in coef], r), np.tile([c[1] for c in coef], r))


class Trajectory:
    """One evaluation of the period map with everything its linearisation needs."""

    def __init__(self, problem, U0, T, p, N, start_levels=2, step_tol=1e-14, max_step_iterations=20,
                 with_parameter=False, dense_limit=200, factorize=None, stats=None, repeats=1):
        self.problem, self.T, self.p, self.N, self.repeats = problem, float(T), p, N, repeats
        self.stats = stats if stats is not None else OrbitStats()
        self.s, self.orders, self.alpha, self.gamma = step_schedule(N, start_levels, repeats)
        self.h = self.s * self.T
        self.times = np.concatenate([[0.0], np.cumsum(self.h)])
        self.times[-1] = self.T
        self.states = [np.array(U0, dtype=float)]
        self.udots, self.lus, self.masses, self.dRdp = [], [], [], []
        lu, c_lu = None, None
        for i in range(len(self.h)):
            h, a, g = self.h[i], self.alpha[i], self.gamma[i]
            Un = self.states[-1]
            back = g * (Un - self.states[-2]) if self.orders[i] == 2 else 0.0

            def udot(U):
                return (a * (U - Un) - back) / h
            U = extrapolate(self.times[max(0, i - 2):i + 1], self.states[max(0, i - 2):], self.times[i + 1])
            if lu is None or abs(a / h - c_lu) > 1e-12 * c_lu:
                lu, c_lu = self._factor(U, udot(U), a / h, dense_limit, factorize), a / h
            fresh, prev = False, None
            for it in range(max_step_iterations):
                R = self._residual(U, udot(U))
                if not np.all(np.isfinite(R)):
                    raise OrbitError(f"step {i}: residual not finite (T = {T}, p = {p})")
                dU = -lu.solve(R)
                self.stats.solves += 1
                U = U + dU
                d = np.max(np.abs(dU)) / (1.0 + np.max(np.abs(U)))
                rate = d / prev if prev else None
                if d <= step_tol or (rate is not None and rate < 1 and rate / (1 - rate) * d <= step_tol):
                    break
                if fresh and rate is not None and rate >= 0.5 and d <= 1e-10:
                    break                                       # stagnation at the roundoff floor
                if rate is not None and rate > 0.2 and not fresh:   # the chord matrix is too old
                    lu, fresh, prev = self._factor(U, udot(U), a / h, dense_limit, factorize), True, None
                    continue
                prev = d
            else:
                raise OrbitError(f"step {i}: Newton did not converge in {max_step_iterations} "
                                 f"iterations (update {d:.2e}, T = {T}, p = {p})")
            lu = self._factor(U, udot(U), a / h, dense_limit, factorize)   # exact linearisation, next chord
            U = U - lu.solve(self._residual(U, udot(U)))   # one Newton polish: roundoff-level step error
            self.stats.solves += 1
            Ud = udot(U)
            self.lus.append(lu)
            self.masses.append(problem.mass(U, p))
            if with_parameter:
                self.dRdp.append(np.asarray(problem.parameter_derivative(U, Ud, p), dtype=float))
            self.states.append(U)
            self.udots.append(Ud)
        self.stats.period_maps += 1
        self.states = np.array(self.states)
        self.U_end = self.states[-1]

    def _residual(self, U, Ud):
        self.stats.residual_evaluations += 1
        return np.asarray(self.problem.residual(U, Ud, self.p), dtype=float)

    def _factor(self, U, Ud, c, dense_limit, factorize):
        J, B = self.problem.jacobian(U, Ud, self.p), self.problem.mass(U, self.p)
        A = (J + c * B) if not (sp.issparse(J) or sp.issparse(B)) else sp.csr_matrix(J) + c * sp.csr_matrix(B)
        self.stats.factorizations += 1
        return _factorize(A, dense_limit, factorize)

    def release(self):
        """Drop the factorisations, masses and dR/dp (N + k of each: ~1 GB on the coarse
        channel at N = 40), keeping the states and time derivatives; tangent() then raises."""
        self.lus, self.masses, self.dRdp, self.released = [], [], [], True

    def tangent(self, dU0, dT=0.0, dp=0.0):
        """dU_end for perturbations (dU0, dT, dp) of the discrete map (exact linearisation).
        A block: dU0 of shape (n, k), dT and dp scalars or k-vectors, gives the k columns by
        one sweep of block solves (a k-column solve costs far less than k single ones)."""
        if getattr(self, "released", False):
            raise ValueError("this trajectory's factorisations were released (Trajectory.release)")
        if np.any(dp) and not self.dRdp:
            raise ValueError("this trajectory was computed without with_parameter=True")
        cur = np.array(dU0, dtype=float)
        block = cur.ndim == 2
        dT = np.asarray(dT, dtype=float)
        dp = np.asarray(dp, dtype=float)
        if block:
            dT, dp = np.broadcast_to(dT, cur.shape[1:]), np.broadcast_to(dp, cur.shape[1:])
        self.stats.jacobian_products += cur.shape[1] if block else 1
        prev = None
        for i in range(len(self.h)):
            a, g, h = self.alpha[i], self.gamma[i], self.h[i]
            hist = (a + g) * cur - g * prev if self.orders[i] == 2 else a * cur
            ud = np.multiply.outer(self.udots[i], dT) if block else self.udots[i] * dT
            rhs = self.masses[i] @ (hist / h + ud / self.T)
            if np.any(dp):
                rhs = rhs - (np.multiply.outer(self.dRdp[i], dp) if block else dp * self.dRdp[i])
            prev, cur = cur, self.lus[i].solve(rhs)
            self.stats.solves += 1
            self.stats.block_columns += cur.shape[1] if block else 1
        return cur

    def bordered_product(self, x, v, constraint=None):
        """J x for the bordered shooting matrix J = [[M - I, Phi_T (, Phi_p)], [v^T, 0 (, 0)]
        (, [c_U^T, c_T, c_p])]: x = (dU, dT (, dp)), constraint = (c_U, c_T, c_p, value) or None."""
        n = self.states.shape[1]
        dU, dT = x[:n], x[n]
        dp = x[n + 1] if constraint is not None else 0.0
        rows = [self.tangent(dU, dT, dp) - dU, [v @ dU]]
        if constraint is not None:
            cU, cT, cp, _ = constraint
            rows.append([cU @ dU + cT * dT + cp * dp])
        return np.concatenate(rows)

    @property
    def udot_end(self):
        """BDF2 time derivative at t = T (= at t = 0 on a converged orbit)."""
        return self.udots[-1]


def period_map(problem, U0, T, p, N, **options) -> Trajectory:
    """Phi(U0, T, p) = Trajectory(...).U_end; options as Trajectory."""
    return Trajectory(problem, U0, T, p, N, **options)


def _drop_unpaired(mu):
    """Drop a complex multiplier whose conjugate is not in the list: ARPACK's k-th value may be
    one of a pair; counted alone it would fake or hide a Neimark-Sacker crossing."""
    keep = []
    for z in mu:
        if abs(z.imag) <= 1e-7 * max(1.0, abs(z)) or np.min(np.abs(mu - np.conj(z))) <= 1e-7 * max(1.0, abs(z)):
            keep.append(z)
    return np.array(keep, dtype=mu.dtype)


def arnoldi_start(n):
    """A fixed start vector for ARPACK: without it ARPACK draws one from its own generator,
    whose state moves with every call, so two calls on the same monodromy differed (by 2.5e-11
    on a random 200 x 200 one) and a resumed orbit family could not repeat its multipliers."""
    return np.random.default_rng(20261220).standard_normal(n)


def floquet_multipliers(traj: Trajectory, k=6, dense_limit=60, radius=None, k_max=48):
    """Eigenvalues of the monodromy M = dPhi/dU0, modulus descending: all of them if
    n <= dense_limit, else the k leading ones by ARPACK (a last complex one without its
    conjugate is dropped).  radius (e.g. 0.5): grow k (doubling, up to min(k_max, n - 2)) until
    the smallest computed modulus is below radius, so that every multiplier with |mu| >= radius
    -- the trivial one and any near the unit circle -- is among them; None: exactly k."""
    n = traj.states.shape[1]
    if n <= dense_limit:
        M = np.column_stack([traj.tangent(e) for e in np.eye(n)])
        mu = np.linalg.eigvals(M)
        return mu[np.argsort(-np.abs(mu))]
    if radius is not None and not 0 < radius < 1:
        raise ValueError(f"radius (multiplier radius) must be in (0, 1) or None, got {radius!r}")
    op = spla.LinearOperator((n, n), matvec=lambda v: traj.tangent(np.real(v)), dtype=float)
    k_top = max(1, min(int(k_max), n - 2))
    k = min(int(k), n - 2)
    while True:
        mu = spla.eigs(op, k=k, which="LM", return_eigenvectors=False, tol=1e-10,
                       v0=arnoldi_start(n))
        mu = _drop_unpaired(mu[np.argsort(-np.abs(mu))])
        if radius is None or np.min(np.abs(mu)) < radius or k >= k_top:
            return mu
        k = min(2 * k, k_top)


def floquet_vector(traj: Trajectory, target, k=6, dense_limit=60):
    """(mu, w): the monodromy's multiplier nearest `target` (e.g. -1 at a period doubling) and
    its eigenvector, |w| = 1, real if mu is (sign: largest component positive); dense if
    n <= dense_limit, else ARPACK shift-free (the k leading ones: target must be among them)."""
    n = traj.states.shape[1]
    if n <= dense_limit:
        M = np.column_stack([traj.tangent(e) for e in np.eye(n)])
        mu, W = np.linalg.eig(M)
    else:
        op = spla.LinearOperator((n, n), matvec=lambda v: traj.tangent(np.real(v)), dtype=float)
        mu, W = spla.eigs(op, k=min(k, n - 2), which="LM", tol=1e-10, v0=arnoldi_start(n))
    i = int(np.argmin(np.abs(mu - target)))
    w = W[:, i]
    if abs(mu[i].imag) <= 1e-7 * max(1.0, abs(mu[i])):
        w = np.real(w * np.exp(-1j * np.angle(w[np.argmax(np.abs(w))])))   # a real vector
        mu_i = float(mu[i].real)
    else:
        mu_i = complex(mu[i])
    w = w / np.linalg.norm(w)
    return mu_i, w * np.sign(np.real(w[np.argmax(np.abs(w))]))


@dataclass
class Orbit:
    U0: np.ndarray
    T: float
    p: object
    N: int
    converged: bool
    residual: float                  # max|Phi(U0, T) - U0| at the returned point
    phase_residual: float
    iterations: int
    trajectory: Trajectory = field(repr=False)
    multipliers: np.ndarray = None
    trivial_error: float = None      # |mu_1 - 1| of the multiplier nearest 1
    multiplier_radius: float = None  # the radius asked for (floquet_multipliers); None: fixed count
    stats: OrbitStats = None
    history: list = field(default_factory=list)   # residual per Newton iteration
    subspace: object = None          # the monodromy's dominant subspace (method "newton-picard")
    multiplier_residuals: np.ndarray = None   # relative Ritz residuals (method "newton-picard")

    @property
    def states(self):
        return self.trajectory.states

    @property
    def times(self):
        return self.trajectory.times

    def nontrivial_multipliers(self):
        if self.multipliers is None:
            return None
        i = int(np.argmin(np.abs(self.multipliers - 1)))
        return np.delete(self.multipliers, i)

    def stable(self):
        m = self.nontrivial_multipliers()
        return None if m is None else bool(np.all(np.abs(m) < 1))


    def multipliers_complete(self, radius=None):
        """True if every multiplier with |mu| >= radius (default the one asked for; else 1)
        is known: the smallest computed modulus is below it (always so for the dense case)."""
        if self.multipliers is None:
            return None
        r = radius or self.multiplier_radius or 1.0
        return bool(np.min(np.abs(self.multipliers)) < r)


def _set_multipliers(orbit, k, dense_limit, radius=None, k_max=48):
    mu = floquet_multipliers(orbit.trajectory, k=k, dense_limit=dense_limit, radius=radius, k_max=k_max)
    orbit.multipliers, orbit.multiplier_radius = mu, radius
    orbit.trivial_error = float(np.min(np.abs(mu - 1)))


FORCING_MAX = 1e-2          # loosest relative GMRES tolerance of a Newton step
GMRES_REPORT_EVERY = 25     # GMRES iterations between progress reports (callback)


def forcing_term(norm_F, tol, gmres_rtol):
    """Relative GMRES tolerance of a Newton step whose residual F has 2-norm norm_F (inexact
    Newton): GMRES's residual, at most rtol norm_F = 0.1 tol, is the linearised next F, so
    the linear error adds at most 0.1 tol to the next max|Phi - U0|, the step is as good as
    an exact one for reaching tol, and far from the orbit (norm_F >> tol) GMRES stops early.
    Never tighter than gmres_rtol, never looser than FORCING_MAX.  (Measured on the medium
    channel, Re 462, N = 40: one GMRES iteration is 42 solves, 3 s; at rtol 1e-10 the first
    Newton step had not finished after 25 min.)"""
    return min(FORCING_MAX, max(gmres_rtol, 0.1 * tol / max(norm_F, tol)))


def _gmres_step(traj, F, v, constraint, free_p, n, m, tol, gmres_rtol, gmres_restart, callback, it, stats):
    """The Newton correction of the bordered shooting system by GMRES (inexact: forcing_term)."""
    op = spla.LinearOperator((m, m), matvec=lambda x: traj.bordered_product(x, v, constraint if free_p else None),
                             dtype=float)
    count = [0]
    rtol = forcing_term(float(np.linalg.norm(F)), tol, gmres_rtol)

    def gmres_progress(relres):
        count[0] += 1
        if callback and count[0] % GMRES_REPORT_EVERY == 0:
            callback({"iteration": it, "gmres_step": count[0], "gmres_residual": float(relres),
                      "gmres_rtol": rtol})
    dx, info = spla.gmres(op, -F, rtol=rtol, atol=0.0, restart=gmres_restart or min(m, 200),
                          maxiter=20, callback=gmres_progress, callback_type="pr_norm")
    stats.gmres_iterations += count[0]
    stats.newton_iterations += 1
    return dx


def solve_orbit(problem, U0, T, p, N, *, phase=None, constraint=None, tol=1e-9, max_iterations=20,
                gmres_rtol=1e-10, gmres_restart=None, start_levels=2, step_tol=1e-14, repeats=1,
                multipliers=True, n_multipliers=6, multiplier_radius=None, max_multipliers=48,
                multiplier_dense_limit=60, dense_limit=200,
                factorize=None, stats=None, max_halvings=6, callback=None,
                method="gmres", newton_picard=None, subspace=None) -> Orbit:
    """Newton for a periodic orbit: Phi(U0, T, p) = U0, <U0 - U_ref, v_ref> = 0.

    phase: (U_ref, v_ref); default U_ref = U0 (the guess) and v_ref = BDF2 Udot(T) of the first map.
    constraint: None (p fixed) or (c_U, c_T, c_p, value): the extra equation
      <c_U, U0> + c_T T + c_p p = value that frees p (a float); needs problem.parameter_derivative.
    tol: on max|Phi - U0| and on |phase residual| (units of U).  gmres_rtol: relative GMRES
      tolerance of the bordered solve: the tightest one used; each Newton step uses
      forcing_term(|F|, tol, gmres_rtol).  N steps per period; start_levels, step_tol as Trajectory;
      repeats (step_schedule): T covers that many N-step maps.
    multipliers: compute the Floquet multipliers at the converged orbit (all from the dense
      monodromy if n <= multiplier_dense_limit, else the n_multipliers leading ones by ARPACK;
      with multiplier_radius r in (0, 1) more, up to max_multipliers, until the smallest is < r:
      floquet_multipliers).
    dense_limit: factorise step matrices densely up to this size (else solvers.linear.factorize,
      or the given factorize(A) -> object with solve(b)).
    max_halvings: step damping (a trial step whose map fails or whose residual grows tenfold
      is halved).  callback(info): progress after every residual evaluation (iteration,
      residual, T, p, GMRES iterations so far), and every GMRES_REPORT_EVERY GMRES iterations
      (iteration, gmres_step, gmres_residual, gmres_rtol); with Newton-Picard after every step
      (iteration, picard: the step's iterations on the complement, subspace: its dimension,
      leading: the three largest |mu| of the subspace).
    method: "gmres" (the bordered system by GMRES, multipliers by ARPACK) or "newton-picard"
      (solvers.newton_picard: the dominant subspace of the monodromy by subspace iteration,
      its complement by Picard iteration, the multipliers from the same subspace);
      newton_picard: its options (NewtonPicard), subspace: a DominantSubspace to start from
      (a neighbouring orbit's, Orbit.subspace).
    Raises OrbitError if Newton does not reach tol in max_iterations.
    """
    if method not in ("gmres", "newton-picard"):
        raise ValueError(f"method must be 'gmres' or 'newton-picard', got {method!r}")
    if not T > 0:
        raise ValueError(f"T (period) must be > 0, got {T!r}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol!r}")
    stats = stats if stats is not None else OrbitStats()
    np_opts = newton_picard if newton_picard is not None else NewtonPicard()
    free_p = constraint is not None
    opts = dict(start_levels=start_levels, step_tol=step_tol, with_parameter=free_p, repeats=repeats,
                dense_limit=dense_limit, factorize=factorize, stats=stats)
    U, T = np.array(U0, dtype=float), float(T)
    n = U.size
    traj = Trajectory(problem, U, T, p, N, **opts)
    U_ref, v_ref = (U.copy(), traj.udot_end.copy()) if phase is None else (np.asarray(phase[0], float),
                                                                          np.asarray(phase[1], float))
    vscale = np.linalg.norm(v_ref)
    if not vscale > 0:
        raise ValueError("phase reference derivative v_ref is zero (the guess is an equilibrium)")
    v = v_ref / vscale
    history = []
    m = n + 1 + free_p
    for it in range(max_iterations + 1):
        r = traj.U_end - U
        g = float(v @ (U - U_ref))
        rows = [r, [g]]
        if free_p:
            cU, cT, cp, value = constraint
            rows.append([float(cU @ U + cT * T + cp * p - value)])
        F = np.concatenate(rows)
        res = float(np.max(np.abs(r)))
        history.append(res)
        if callback:
            callback({"iteration": it, "residual": res, "T": T, "p": p, "gmres": stats.gmres_iterations})
        if res <= tol and np.max(np.abs(F[n:])) <= tol:
            orbit = Orbit(U, T, p, N, True, res, abs(g), it, traj, stats=stats, history=history)
            done = False
            if multipliers and method == "newton-picard" and n > multiplier_dense_limit:
                nsub = subspace if subspace is not None else start_subspace(traj, np_opts)
                mu, mres, ritz, done = subspace_multipliers(traj, nsub, np_opts, n_multipliers,
                                                            multiplier_radius, max_multipliers)
                if done:
                    orbit.subspace = ritz
                    orbit.multipliers, orbit.multiplier_radius = mu, multiplier_radius
                    orbit.multiplier_residuals = mres
                    orbit.trivial_error = float(np.min(np.abs(mu - 1)))
                else:       # the block Arnoldi did not converge them (clustered, non-normal): ARPACK
                    stats.multiplier_fallbacks += 1
            if multipliers and not done:
                _set_multipliers(orbit, n_multipliers, multiplier_dense_limit, multiplier_radius,
                                 max_multipliers)
            if orbit.subspace is None:
                orbit.subspace = subspace
            return orbit
        if it == max_iterations:
            break
        if method == "newton-picard":
            if subspace is None:
                subspace = start_subspace(traj, np_opts)
            rtol = forcing_term(float(np.linalg.norm(F)), tol, gmres_rtol)
            dx, subspace, info = newton_picard_step(traj, F, v, subspace, np_opts, rtol,
                                                    constraint if free_p else None)
            stats.newton_iterations += 1
            stats.picard_iterations += info["inner"]
            if callback:
                callback({"iteration": it, "picard": info["inner"], "subspace": info["dim"],
                          "leading": info["leading"][:3]})
        else:
            dx = _gmres_step(traj, F, v, constraint, free_p, n, m, tol, gmres_rtol, gmres_restart,
                             callback, it, stats)

        traj = None                    # free its factorisations before the trial map is built
        # damped: halve the step while the map fails (steps diverge, T <= 0) or the residual
        # grows more than tenfold (Newton from too far)
        for _ in range(max_halvings + 1):
            U1, T1, p1 = U + dx[:n], T + dx[n], (p + dx[n + 1]) if free_p else p
            try:
                if not T1 > 0:
                    raise OrbitError(f"the period became {T1}")
                trial = None       # drop the last trial (it may be the current map) before the next
                trial = Trajectory(problem, U1, T1, p1, N, **opts)
                if np.max(np.abs(trial.U_end - U1)) <= 10 * max(res, float(np.max(np.abs(F[n:]))), tol):
                    break
            except (OrbitError, np.linalg.LinAlgError, ValueError):
                pass
            dx = dx / 2
        else:
            raise OrbitError(f"no acceptable Newton step after {max_halvings} halvings "
                             f"(max|Phi - U0| = {res:.3e})")
        U, T, p, traj = U1, T1, p1, trial
    raise OrbitError(f"orbit Newton did not converge in {max_iterations} iterations: "
                     f"max|Phi - U0| = {history[-1]:.3e} (tol {tol:.1e}), history {history}")
