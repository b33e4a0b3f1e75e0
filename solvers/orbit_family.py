"""Cycles from a Hopf point and families of cycles in a parameter (generic; see solvers/orbits.py).

Start at a Hopf point (u_H, p_H, omega, phi: B phi i omega = -J phi, the linearisation's
solution u_H + A Re(phi e^{i omega t})): guess U0 = u_H + A Re(phi), T = 2 pi / omega, and solve
the periodic problem with p free and the amplitude fixed, <U0 - u_H, e> = A (e = Re phi / |Re phi|^2),
phase <U0 - u_H, Im phi> = 0.  The cycle then tells its own side: two amplitudes give the law
p - p_0 = a A^2 (p_0 = the discrete map's Hopf value, p_H + O(h^2)); the radial multiplier
(the nontrivial real one nearest 1) inside the unit circle means the cycle attracts within the
centre manifold: supercritical; outside: subcritical.  (A ~ sqrt(|p - p_H| / |a|) then gives
the amplitude for a target p.)

Family: pseudo-arclength on x = (U0, T, p), inner product <a, b> = w_U a_U.b_U + a_T b_T + a_p b_p
(w_U = 1/n by default), each corrector a free-p solve_orbit whose extra row is the arclength
condition; the tangent from one GMRES on the bordered Jacobian.  Events between accepted
points: fold of cycles (the tangent's p component changes sign), period doubling (the number
of real multipliers below -1 changes), Neimark-Sacker (the number of complex multipliers
outside the unit circle changes), period growth (T above T_max, e.g. approach to a homoclinic
orbit; orbit_events.fit_log_period fits T = -a log|p - p_c| + b).  orbit_events.locate_crossing
refines a multiplier crossing by regula falsi on fixed-p orbits.  Branch switching at a period
doubling: cycle_from_period_doubling (the period-2 branch of Phi o Phi along the Floquet vector
of -1).  Checkpoints: after every accepted point the continuation's state (orbit_events.
FamilyState: x, tangent, phase vector, step, arclength, multiplier count, test-function signs,
the last orbit as a bracket) goes to checkpoint(state, family); resume=(state, family)
continues from it as the uninterrupted run would.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from .orbit_events import (FamilyPoint, FamilyState, OrbitFamily, crossing_value, locate_crossing,
                           multiplier_counts, saved_orbit)
from .orbits import Orbit, OrbitError, OrbitStats, Trajectory, floquet_vector, solve_orbit

__all__ = ["HopfPoint", "HopfStart", "cycle_from_hopf", "FamilyPoint", "OrbitFamily", "FamilyState",
           "continue_orbits", "normalised_eigenvector", "DoublingStart", "cycle_from_period_doubling"]


@dataclass
class HopfPoint:
    u: np.ndarray          # equilibrium at the Hopf point
    p: float               # parameter value
    omega: float           # imaginary part of the critical eigenvalue (> 0)
    phi: np.ndarray        # complex eigenvector: -J phi = i omega B phi


def normalised_eigenvector(phi):
    """phi e^{i theta} with Re phi orthogonal to Im phi and |Re phi| >= |Im phi|, |phi| = 1."""
    phi = np.asarray(phi, dtype=complex)
    a, b, c = phi.real @ phi.real, phi.imag @ phi.imag, phi.real @ phi.imag
    phi = phi * np.exp(0.5j * np.arctan2(-2 * c, a - b))
    return phi / np.linalg.norm(phi)


@dataclass
class HopfStart:
    orbit: Orbit                   # the cycle at amplitude A
    amplitudes: tuple              # (A, A/2)
    parameters: tuple              # p at those amplitudes
    law: float                     # a in p - p_0 = a A^2
    hopf_estimate: float           # p_0 (discrete map's Hopf value)
    radial_multiplier: float
    criticality: str               # "supercritical" | "subcritical"
    predictions: list = None       # with predict: per amplitude {A, p, T, p_error, T_error, u_error}

    def amplitude_at(self, p):
        """A = sqrt((p - p_0) / a): the start amplitude for a cycle at p (on the cycles' side)."""
        ratio = (p - self.hopf_estimate) / self.law
        if not ratio > 0:
            raise ValueError(f"p = {p} is on the side of the Hopf point without small cycles "
                             f"(p_0 = {self.hopf_estimate}, law a = {self.law})")
        return float(np.sqrt(ratio))


def cycle_from_hopf(problem, hopf: HopfPoint, N, amplitude, on_orbit=None, predict=None,
                    **options) -> HopfStart:
    """Cycles at amplitudes A and A/2 from a Hopf point; options go to solve_orbit.
    amplitude A: of the guess u_H + A Re(phi) (phi normalised to |phi| = 1, Re phi _|_ Im phi).
    predict(A, phi) -> (U0, T, p): a better guess of the cycle at amplitude A (the normal
    form's, continuation.normalform.HopfNormalForm.cycle); each orbit then starts from it
    and HopfStart.predictions says how far it was from the converged cycle.
    on_orbit(A, orbit): called as each of the two orbits converges, before the next is solved
    (its trajectory still held), so that a caller can write it at once: on a large mesh one
    orbit is an hour's work, and a failure of the A/2 solve must not lose the A orbit.
    The A orbit's factorisations are released (Trajectory.release) before the A/2 orbit is
    solved (memory: one period map's N + k factors at a time; continue_orbits recomputes them)."""
    if not amplitude > 0:
        raise ValueError(f"amplitude must be > 0, got {amplitude!r}")
    if not hopf.omega > 0:
        raise ValueError(f"hopf.omega must be > 0, got {hopf.omega!r}")
    phi = normalised_eigenvector(hopf.phi)
    u = np.asarray(hopf.u, dtype=float)
    e = phi.real / (phi.real @ phi.real)
    orbits, predictions = [], []
    first_subspace = options.pop("subspace", None)       # Newton-Picard's first basis (then recycled)
    for A in (amplitude, amplitude / 2):
        guess = orbits[-1] if orbits else None
        if predict is not None:
            U0, T, p = predict(A, phi)
        else:
            U0 = u + A * phi.real if guess is None else u + (guess.U0 - u) / 2
            T = 2 * np.pi / hopf.omega if guess is None else guess.T
            p = hopf.p if guess is None else guess.p
        if orbits:                 # only its U0, T, p are used from here: one map's factors at a time
            orbits[0].trajectory.release()
        orbits.append(solve_orbit(problem, U0, T, p, N, phase=(u, -phi.imag),
                                  constraint=(e, 0.0, 0.0, A + e @ u),
                                  subspace=orbits[-1].subspace if orbits else first_subspace, **options))
        if predict is not None:
            o = orbits[-1]
            predictions.append({"A": float(A), "p": float(p), "T": float(T),
                                "p_error": float(p - o.p), "T_error": float(T - o.T),
                                "u_error": float(np.linalg.norm(U0 - o.U0) / np.linalg.norm(o.U0 - u)),
                                "newton_iterations": int(o.stats.newton_iterations)})
        if on_orbit is not None:
            on_orbit(A, orbits[-1])
    (o1, o2), A = orbits, amplitude
    law = (o1.p - o2.p) / (A ** 2 - (A / 2) ** 2)
    m = o2.nontrivial_multipliers()
    real = m[np.abs(m.imag) <= 1e-8 * np.maximum(1, np.abs(m))].real
    if real.size == 0:
        raise OrbitError("no real nontrivial multiplier near 1 (is this a Hopf point?)")
    radial = float(real[np.argmin(np.abs(real - 1))])
    return HopfStart(o1, (A, A / 2), (o1.p, o2.p), law, o1.p - law * A ** 2, radial,
                     "supercritical" if radial < 1 else "subcritical", predictions or None)


@dataclass
class DoublingStart:
    orbit: Orbit                   # the period-2 cycle at amplitude A (repeats = 2, T ~ 2 T_PD)
    amplitudes: tuple              # (A, A/2) along the Floquet vector
    parameters: tuple              # p at those amplitudes
    law: float                     # a in p - p_0 = a A^2
    pd_estimate: float             # p_0: the doubled map's branch point
    multiplier: float              # the PD orbit's multiplier nearest -1
    floquet_vector: np.ndarray     # w (|w| = 1), M w = mu w


def cycle_from_period_doubling(problem, orbit: Orbit, amplitude, **options) -> DoublingStart:
    """Branch switching at a period doubling: the period-2 cycles of amplitudes A and A/2.
    orbit: a cycle at (or near) the crossing (p a float; e.g. family.special[i]["orbit"]; its
    factorisations may be released: one period map is recomputed).  w: the Floquet vector of
    the multiplier nearest -1.  The doubled map Phi o Phi (repeats = 2: the same N-step map
    twice, so the PD orbit is an exact fixed point and the pitchfork is not broken by the
    start steps; continue the branch with repeats=2) is solved from U0 + A w, 2T with p free,
    amplitude <U0' - U0, w> = A and phase <U0' - U0, Udot(0)> = 0 (the PD branch is a pitchfork of the doubled map, tangent w, so fixing the
    amplitude and freeing p is the well-posed start, as at a Hopf point); A/2 gives the law
    p - p_0 = a A^2 (a > 0: the doubled cycles lie on the side p > p_0).  options: solve_orbit."""
    if not amplitude > 0:
        raise ValueError(f"amplitude must be > 0, got {amplitude!r}")
    keys = ("start_levels", "step_tol", "dense_limit", "factorize")
    traj = Trajectory(problem, orbit.U0, orbit.T, orbit.p, orbit.N,
                      **{k: v for k, v in options.items() if k in keys})
    options = {**options, "repeats": 2}
    mu, w = floquet_vector(traj, -1.0, k=options.get("n_multipliers", 6),
                           dense_limit=options.get("multiplier_dense_limit", 60))
    if not isinstance(mu, float) or mu > 0:
        raise OrbitError(f"the multiplier nearest -1 is {mu}: not a period doubling")
    u, v = np.asarray(orbit.U0, dtype=float), traj.udot_end.copy()
    del traj
    orbits = []
    for A in (amplitude, amplitude / 2):
        guess = orbits[-1] if orbits else None
        if guess is not None:
            guess.trajectory.release()
        U0 = u + A * w if guess is None else u + (guess.U0 - u) / 2
        orbits.append(solve_orbit(problem, U0, 2 * orbit.T if guess is None else guess.T,
                                  orbit.p if guess is None else guess.p, orbit.N, phase=(u, v),
                                  constraint=(w, 0.0, 0.0, A + w @ u), **options))
    (o1, o2), A = orbits, amplitude
    law = (o1.p - o2.p) / (A ** 2 - (A / 2) ** 2)
    return DoublingStart(o1, (A, A / 2), (o1.p, o2.p), law, o1.p - law * A ** 2, mu, w)


def _tangent(traj: Trajectory, v, row, wU, gmres_rtol):
    """t with J t = 0 (J the (n+1) x (n+2) Jacobian of map and phase rows), <row, t> = 1."""
    n = traj.states.shape[1]
    m = n + 2

    def matvec(x):
        dU, dT, dp = x[:n], x[n], x[n + 1]
        return np.concatenate([traj.tangent(dU, dT, dp) - dU, [v @ dU], [row @ x]])
    rhs = np.zeros(m)
    rhs[-1] = 1.0
    op = spla.LinearOperator((m, m), matvec=matvec, dtype=float)
    t, info = spla.gmres(op, rhs, rtol=gmres_rtol, atol=0.0, restart=min(m, 200), maxiter=20)
    residual = np.linalg.norm(op.matvec(t) - rhs)
    if info != 0 and residual > 1e-6:        # the tangent only predicts: 1e-6 is plenty
        raise OrbitError(f"tangent GMRES did not converge (info {info}, residual {residual:.1e})")
    return t / np.sqrt(wU * t[:n] @ t[:n] + t[n] ** 2 + t[n + 1] ** 2)


def continue_orbits(problem, orbit: Orbit, *, p_end, ds=0.05, ds_min=1e-5, ds_max=0.5, max_steps=200,
                    direction=1, T_max=None, weight_U=None, tol=1e-9, gmres_rtol=1e-10, n_multipliers=6,
                    keep_orbits=False, fold_tol=1e-8, callback=None, on_special=None, checkpoint=None,
                    resume=None, **options) -> OrbitFamily:
    """Pseudo-arclength continuation of a cycle family from `orbit` (p a float) until a step
    reaches or crosses p = p_end (possibly after folds), or another stop (T_max, max_steps, ds_min).

    ds, ds_min, ds_max: arclength step (weighted norm, module notes); halved on failure, x1.5
      after an easy step.  direction: +1/-1, the sign of dp of the first step.
    T_max: stop when the period exceeds it (period growth).  max_steps: accepted points.
    weight_U: w_U (default 1/n).  tol, gmres_rtol and options (N is orbit.N): as solve_orbit.
    n_multipliers, and multiplier_radius r in options: every point's count grows until the
    smallest computed |mu| < r (FamilyPoint.complete: all multipliers outside r, the trivial
    one included, are known, so no crossing hides behind the computed ones); the next point
    starts from the count the last one needed.  Without r exactly n_multipliers.
    keep_orbits: keep each converged Orbit (family.orbits) with its factorisations; otherwise
    the factorisations of every orbit (the start's included) are released once its tangent is
    known (Trajectory.release: states and derivatives stay).
    Special points (family.special, dicts with kind, p, T, orbit): folds refined by a secant on
    the tangent's p component (to |t_p| <= fold_tol), period doubling and Neimark-Sacker by
    locate_crossing; if a refinement fails the point is interpolated and orbit is None.
    callback(FamilyPoint) after each accepted point; on_special(dict) for each special point
    as soon as it is found (before that point's callback).
    checkpoint(FamilyState, family) after each accepted point (the start's included; after the
    point's callback) and once more at the stop (family.stop_reason set): save it then
    (orbit_events.save_family), the family object goes on growing.
    resume=(state, family) (e.g. orbit_events.load_family): continue from there instead of
    `orbit` (pass None), as the uninterrupted run would (the same points, bitwise, where the
    factorisations and eigen solves are reproducible); the other options must be the run's
    (ValueError naming the first that differs; ds and direction are the state's); a family
    with a stop_reason is returned as it is.  Its orbits come back as orbit_events.SavedOrbit
    and family.orbits as None; stats continue from the state's counts (a new OrbitStats unless
    options has one).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    if not 0 < ds_min <= ds <= ds_max:
        raise ValueError(f"need 0 < ds_min <= ds <= ds_max, got {ds_min}, {ds}, {ds_max}")
    settings = dict(p_end=p_end, ds_min=ds_min, ds_max=ds_max, max_steps=max_steps, T_max=T_max,
                    weight_U=weight_U, tol=tol, gmres_rtol=gmres_rtol, n_multipliers=n_multipliers,
                    fold_tol=fold_tol, **options)
    settings = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in settings.items()
                if v is None or isinstance(v, (bool, int, float, str, np.generic))}
    opts = dict(tol=tol, gmres_rtol=gmres_rtol, n_multipliers=n_multipliers, **options)
    n = orbit.U0.size if resume is None else resume[0].x.size - 2
    wU = 1.0 / n if weight_U is None else float(weight_U)
    W = np.concatenate([np.full(n, wU), [1.0, 1.0]])
    family = OrbitFamily()

    def add(o, tp, s):
        amp = float(np.max(np.ptp(o.states, axis=0)))
        family.points.append(FamilyPoint(float(o.p), o.T, o.U0.copy(), o.multipliers, amp, o.stable(), s,
                                         o.multipliers_complete()))
        family.orbits.append(o if keep_orbits else None)
        return (tp, multiplier_counts(o.multipliers, int(np.argmin(np.abs(o.multipliers - 1)))))
    if resume is not None:
        state, saved = resume
        differ = sorted(k for k in set(settings) | set(state.settings) if settings.get(k) != state.settings.get(k))
        if differ:
            k = differ[0]
            raise ValueError(f"resume: {k} = {settings.get(k)!r} differs from the run's {state.settings.get(k)!r}")
        family = OrbitFamily(list(saved.points), list(saved.special), [None] * len(saved.points),
                             saved.stop_reason, dict(saved.stats))
        if family.stop_reason:
            return family
        x, t, v, ds, s, cur, scale = state.x, state.t, state.v, state.ds, state.s, state.orbit, state.udot_max
        last, N = (state.tangent_p, tuple(state.counts)), state.orbit.N
        opts.setdefault("stats", OrbitStats(**state.stats))
        opts["n_multipliers"] = state.n_multipliers
    else:
        N, s = orbit.N, 0.0
        opts.setdefault("stats", orbit.stats)
        if not orbit.trajectory.dRdp and not keep_orbits:
            orbit.trajectory.release()          # a map with dR/dp is computed instead (memory)
        traj = orbit.trajectory if orbit.trajectory.dRdp else Trajectory(
            problem, orbit.U0, orbit.T, orbit.p, N, with_parameter=True, stats=opts["stats"],
            **{k: v for k, v in options.items() if k in ("start_levels", "step_tol", "dense_limit", "factorize",
                                                         "repeats")})
        x = np.concatenate([orbit.U0, [orbit.T, orbit.p]])
        v = traj.udot_end / np.linalg.norm(traj.udot_end)
        first = np.zeros(n + 2)
        first[-1] = float(direction)
        t = _tangent(traj, v, first, wU, gmres_rtol)
        if not keep_orbits:
            traj.release()
        del traj
        cur = orbit if orbit.multipliers is not None else solve_orbit(problem, orbit.U0, orbit.T, orbit.p, N, **opts)
        scale = float(np.max(np.abs(cur.trajectory.udots)))
        if opts.get("multiplier_radius"):
            opts["n_multipliers"] = max(n_multipliers, min(cur.multipliers.size + 1, opts.get("max_multipliers", 48)))
        last = add(cur, t[-1], s)

    def save_state():
        if checkpoint:
            checkpoint(FamilyState(x, t, v, float(last[0]), last[1], ds, s, opts["n_multipliers"],
                                   saved_orbit(cur), scale, vars(opts["stats"]).copy(), settings), family)
    if resume is None:
        save_state()

    def step(x, t, v, sigma):
        """The orbit at arclength sigma from (x, t) and its tangent (oriented along t)."""
        x_pred = x + sigma * t
        o = solve_orbit(problem, x_pred[:n], x_pred[n], x_pred[n + 1], N, phase=(x[:n], v),
                        constraint=(W[:n] * t[:n], t[n], t[n + 1], float((W * t) @ x) + sigma),
                        subspace=getattr(cur, "subspace", None), **opts)   # Newton-Picard: the last
        if np.max(np.abs(o.trajectory.udots)) < 1e-6 * scale:
            raise OrbitError("collapsed onto an equilibrium (any T is a period there)")
        ud = o.trajectory.udot_end
        tn = _tangent(o.trajectory, ud / np.linalg.norm(ud), W * t, wU, gmres_rtol)
        if not keep_orbits:     # nothing later needs the factorisations: ~1 GB each on the channel
            o.trajectory.release()
        return o, tn

    def refine_fold(x, t, v, tp_a, tp_b, sigma_b):
        """Secant on the tangent's p component over the arclength from the last point."""
        sa, sb, ga, gb, best = 0.0, sigma_b, tp_a, tp_b, None
        for _ in range(12):
            sigma = sb - gb * (sb - sa) / (gb - ga)
            o, tn = step(x, t, v, sigma)
            best = (o, sigma)
            if abs(tn[-1]) <= fold_tol:
                break
            sa, ga, sb, gb = sb, gb, sigma, tn[-1]
        return best

    while True:
        if len(family.points) > max_steps:
            family.stop_reason = "max_steps"
            break
        try:
            new, t_new = step(x, t, v, ds)
        except (OrbitError, np.linalg.LinAlgError):
            ds /= 2
            if ds < ds_min:
                family.stop_reason = "ds_min"
                break
            continue
        s += ds
        n_special = len(family.special)
        x_new = np.concatenate([new.U0, [new.T, new.p]])
        this = add(new, t_new[-1], s)
        i = len(family.points) - 2
        a, b = family.points[i], family.points[i + 1]
        if np.sign(last[0]) != np.sign(this[0]):
            try:
                o, sigma = refine_fold(x, t, v, last[0], this[0], ds)
                family.special.append(dict(kind="fold", p=float(o.p), T=o.T, s=a.s + sigma,
                                           between=(i, i + 1), orbit=o, multipliers=o.multipliers))
            except (OrbitError, np.linalg.LinAlgError):
                f = last[0] / (last[0] - this[0])           # unrefined: interpolated
                family.special.append(dict(kind="fold", p=a.p + f * (b.p - a.p), T=a.T + f * (b.T - a.T),
                                           s=a.s + f * ds, between=(i, i + 1), orbit=None))
        for kind, j in (("period_doubling", 0), ("neimark_sacker", 1)):
            if last[1][j] != this[1][j]:
                point = dict(kind=kind, between=(i, i + 1), orbit=None)
                try:
                    p_x, o = locate_crossing(problem, cur, new, kind, **opts)
                    point.update(p=float(p_x), T=o.T, orbit=o, multipliers=o.multipliers)
                except (OrbitError, ValueError, np.linalg.LinAlgError):
                    ga, gb = crossing_value(a.multipliers, kind), crossing_value(b.multipliers, kind)
                    f = ga / (ga - gb) if ga is not None and gb is not None and ga != gb else 0.5
                    point.update(p=a.p + f * (b.p - a.p), T=a.T + f * (b.T - a.T))
                family.special.append(point)
        for d in family.special[n_special:] if on_special else ():
            on_special(d)
        if callback:
            callback(family.points[-1])
        cur, scale = new, float(np.max(np.abs(new.trajectory.udots)))
        if opts.get("multiplier_radius"):   # start the next count where this one ended (ARPACK restarts cost)
            opts["n_multipliers"] = max(n_multipliers, min(new.multipliers.size + 1, opts.get("max_multipliers", 48)))
        x, t, v, last = x_new, t_new, new.trajectory.udot_end / np.linalg.norm(new.trajectory.udot_end), this
        if new.iterations <= 3:
            ds = min(1.5 * ds, ds_max)
        if (a.p - p_end) * (b.p - p_end) <= 0:           # the last step reached or crossed p_end
            family.stop_reason = "p_end"
            break
        if T_max is not None and new.T > T_max:
            family.special.append(dict(kind="period_growth", p=new.p, T=new.T, s=s, between=(i + 1, i + 1)))
            if on_special:
                on_special(family.special[-1])
            family.stop_reason = "T_max"
            break
        save_state()
    family.stats = vars(opts["stats"]).copy()
    save_state()
    return family
