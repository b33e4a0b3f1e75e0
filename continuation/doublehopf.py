"""Double-Hopf (Hopf-Hopf) points: where two Hopf curves cross with distinct frequencies.

There the pencil (J, B) of one steady state has two pairs +-i omega1, +-i omega2 on the
imaginary axis. Two stages:
 1. curve_crossings: intersections of two Hopf-curve polylines (continuation.hopf_curve;
    p1 = observables["p1"], p2 = params) with the omegas and states interpolated there;
 2. double_hopf_point: Newton on DoubleHopfSystem, X = (u, p1, p2, omega1, omega2),
        F(u, p) = 0,   Re g1 = Im g1 = 0,   Re g2 = Im g2 = 0,
    g_k from the complex bordered solve of J - i omega_k B of its own HopfCurveProblem
    (its borders fixed during the solve, its exact g_u, g_p, g_omega), so the Jacobian
    [[J, F_p1, F_p2, 0, 0], [g1 rows], [g2 rows]] is exact. One real LU of it per iteration.

Omega rule: a crossing counts only if ||w_a| - |w_b|| > omega_rtol max(|w_a|, |w_b|) and
min(|w_a|, |w_b|) > omega_rtol max(...) (OMEGA_RTOL = 1e-2; |w|: past a Bogdanov-Takens point
a curve goes on with w < 0). It removes one pair met twice: the two directions of a curve
at their common start, a curve traced from two Hopf points (chords of its polylines cross
where the interpolated omegas differ by interpolation error only), a curve crossing itself
at the same frequency. A curve crossing itself at another frequency is a genuine
double-Hopf point and is kept. The rule is applied to the converged point too (two g's on
one pair: a singular, 1:1 resonant system), which is then reported as not converged.

States: a Hopf-curve branch keeps x = (u, p1, omega) only where store_states says
("special": special points only). On segment k -> k+1 the state is interpolated if points
k and k+1 are stored, else it is the nearest along the curve of the stored points, the
special points' states and the last point (branch.resume["u"]); Crossing.state_offsets
gives that distance in points (0: interpolated).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .hopfcurve import HopfCurveProblem
from .twoparam import TwoParameterProblem

__all__ = ["Crossing", "curve_crossings", "distinct_frequencies", "DoubleHopfSystem",
           "DoubleHopfPoint", "DoubleHopfNotConverged", "double_hopf_point", "double_hopf_points"]

OMEGA_RTOL = 1e-2
_ENDPOINT = 1e-12          # segment parameters within this of [0, 1] count (vertex hits)


def distinct_frequencies(omega_a, omega_b, rtol=OMEGA_RTOL):
    """The omega rule above."""
    a, b = abs(omega_a), abs(omega_b)
    return abs(a - b) > rtol * max(a, b) and min(a, b) > rtol * max(a, b)


@dataclass
class Crossing:
    """Two curves' polylines cross at (p1, p2), on segment k -> k + 1 of each (segments)
    at fractions (s_a, s_b); omegas, states (u only, None if the branch keeps none) and
    state_offsets (0 if interpolated, else the distance in points of the state used)."""
    p1: float
    p2: float
    segments: tuple
    fractions: tuple
    omegas: tuple
    states: tuple
    state_offsets: tuple

    def start_state(self):
        """The state to start Newton from: the one taken nearest the crossing."""
        offsets = [o if s is not None else np.inf for s, o in zip(self.states, self.state_offsets)]
        return self.states[int(np.argmin(offsets))]


def _segment_hits(P, Q, same):
    """[(k_a, s_a, k_b, s_b)]: polylines P, Q (m x 2) cross at P[k_a] + s_a (P[k_a+1] - P[k_a]);
    same (P is Q): non-adjacent segments k_a < k_b - 1 only."""
    (a0, da), (b0, db) = (P[:-1], np.diff(P, axis=0)), (Q[:-1], np.diff(Q, axis=0))
    d = b0[None, :, :] - a0[:, None, :]
    cross = da[:, None, 0] * db[None, :, 1] - da[:, None, 1] * db[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (d[..., 0] * db[None, :, 1] - d[..., 1] * db[None, :, 0]) / cross
        t = (d[..., 0] * da[:, None, 1] - d[..., 1] * da[:, None, 0]) / cross
    # parallel (cross = 0) segments: collinear overlap is the same curve twice, not a crossing
    hit = (cross != 0) & (s >= -_ENDPOINT) & (s <= 1 + _ENDPOINT) \
        & (t >= -_ENDPOINT) & (t <= 1 + _ENDPOINT)
    if same:
        i, j = np.indices(hit.shape)
        hit &= i < j - 1
    hits = {}
    for ka, kb in zip(*np.nonzero(hit)):
        sa, sb = float(np.clip(s[ka, kb], 0, 1)), float(np.clip(t[ka, kb], 0, 1))
        # a vertex hit shows on both segments at the vertex: keyed by the position on each
        hits.setdefault((round(ka + sa, 9), round(kb + sb, 9)), (int(ka), sa, int(kb), sb))
    return list(hits.values())


def _state_at(branch, k, s):
    """(u, offset) at fraction s of segment k: see the module docstring; (None, inf) if the
    branch holds no state at all. States x = (u, p1, omega) lose their last two entries."""
    if k in branch.states and k + 1 in branch.states:
        x = (1 - s) * np.asarray(branch.states[k]) + s * np.asarray(branch.states[k + 1])
        return x[:-2], 0.0
    candidates = [(float(i), x) for i, x in branch.states.items()]
    for special in branch.special_points:   # on step index -> index + 1, at s of its ds
        if special.state is not None and 0 <= special.index < len(branch) - 1:
            ds = branch.step_sizes[special.index + 1]
            fraction = float(np.clip(special.s / ds if ds > 0 else 0.0, 0.0, 1.0))
            candidates.append((special.index + fraction, special.state))
    if "u" in branch.resume:
        candidates.append((float(len(branch) - 1), branch.resume["u"]))
    if not candidates:
        return None, np.inf
    position, x = min(candidates, key=lambda c: abs(c[0] - k - s))
    return np.asarray(x, dtype=float)[:-2], abs(position - k - s)


def curve_crossings(branch_a, branch_b, omega_rtol=OMEGA_RTOL):
    """Crossings of two Hopf-curve branches (branch_b may be branch_a: self-crossings) that
    pass the omega rule, as Crossing objects in the order of branch_a's segments."""
    if len(branch_a) < 2 or len(branch_b) < 2:
        return []
    P = np.column_stack([branch_a.observable("p1"), branch_a.p])
    Q = np.column_stack([branch_b.observable("p1"), branch_b.p])
    wa, wb = branch_a.observable("omega"), branch_b.observable("omega")
    crossings = []
    for ka, sa, kb, sb in _segment_hits(P, Q, branch_a is branch_b):
        omegas = ((1 - sa) * wa[ka] + sa * wa[ka + 1], (1 - sb) * wb[kb] + sb * wb[kb + 1])
        if not distinct_frequencies(*omegas, omega_rtol):
            continue
        p = (1 - sa) * P[ka] + sa * P[ka + 1]
        (ua, oa), (ub, ob) = _state_at(branch_a, ka, sa), _state_at(branch_b, kb, sb)
        crossings.append(Crossing(float(p[0]), float(p[1]), (ka, kb), (sa, sb),
                                  tuple(float(w) for w in omegas), (ua, ub), (oa, ob)))
    return crossings


class DoubleHopfSystem:
    """The double-Hopf system as two HopfCurveProblem evaluators sharing u, p1, p2.
    eigenvectors: None (borders from random ones, two complex LUs per pair) or ((v1, y1),
    (v2, y2)), right and left eigenvectors of the pairs (HopfCurveProblem.eigenvectors)."""

    def __init__(self, problem, u, p1, p2, omega1, omega2, eigenvectors=None):
        vectors = eigenvectors if eigenvectors is not None else ((None, None), (None, None))
        self.hopf = [HopfCurveProblem(problem, u, p1, p2, omega, v, y)
                     for omega, (v, y) in zip((omega1, omega2), vectors)]
        self.base, self.n = self.hopf[0].base, self.hopf[0].n

    def x0(self, u, p1, p2, omega1, omega2):
        return np.concatenate([np.asarray(u, dtype=float), [p1, p2, omega1, omega2]])

    def split(self, X):
        return (X[:self.n],) + tuple(float(z) for z in X[self.n:self.n + 4])

    def _curve_points(self, X):
        """[(x_k, p2)]: X as the augmented state (u, p1, omega_k) of Hopf evaluator k."""
        u, p1, p2, omega1, omega2 = self.split(X)
        return [(np.concatenate([u, [p1, omega]]), p2) for omega in (omega1, omega2)]

    def residual(self, X):
        u, p1, p2, _, _ = self.split(X)
        gs = [curve.point(x, p2).g for curve, (x, p2) in zip(self.hopf, self._curve_points(X))]
        return np.concatenate([self.base.residual(u, np.array([p1, p2])),
                               [part for g in gs for part in (g.real, g.imag)]])

    def jacobian(self, X):
        u, p1, p2, _, _ = self.split(X)
        p = np.array([p1, p2])
        points = self._curve_points(X)
        F_p = np.column_stack([self.base.dparam(u, p, 0), self.base.dparam(u, p, 1),
                               np.zeros((self.n, 2))])      # g1, g2: no omega in F
        rows, corner = [], np.zeros((4, 4))
        for k, (curve, (x, p2_)) in enumerate(zip(self.hopf, points)):
            g_u, g_p1, g_p2, g_omega = curve.derivatives(x, p2_)
            for r, part in ((2 * k, np.real), (2 * k + 1, np.imag)):
                rows.append(part(g_u))
                corner[r, :2] = part(g_p1), part(g_p2)
                corner[r, 2 + k] = part(g_omega)
        return sp.bmat([[self.hopf[0].point(*points[0]).J, sp.csc_matrix(F_p)],
                        [sp.csr_matrix(np.vstack(rows)), sp.csr_matrix(corner)]], format="csr")

    def factorize(self, A):
        return self.base.factorize(A)

    def eigenvectors(self, X):
        """((v1, y1), (v2, y2)): unit right and left eigenvectors of the two pairs."""
        return tuple(curve.eigenvectors(x, p2)
                     for curve, (x, p2) in zip(self.hopf, self._curve_points(X)))

    @property
    def lu_count(self):
        return sum(curve.lu_count for curve in self.hopf)


@dataclass
class DoubleHopfPoint:
    """Newton's result; residual_norms (max-norm, the start's first) and step_norms (max-norm
    of each update / max(1, |X|)) per iteration; factorizations: all LUs, borders included."""
    u: np.ndarray
    p1: float
    p2: float
    omega1: float
    omega2: float
    converged: bool
    iterations: int
    residual_norms: list = field(default_factory=list)
    step_norms: list = field(default_factory=list)
    factorizations: int = 0
    reason: str = ""
    eigenvectors: tuple | None = None      # ((v1, y1), (v2, y2)) if converged


class DoubleHopfNotConverged(RuntimeError):
    def __init__(self, result):
        super().__init__(f"double-Hopf Newton did not converge: {result.reason}")
        self.result = result


_FAILURES = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError)
DIVERGED = 1e6             # residual above this times the start's: Newton is diverging


def double_hopf_point(problem, u, p1, p2, omega1, omega2, eigenvectors=None, tol=1e-10,
                      max_iterations=20, residual_tol=1e-9, omega_rtol=OMEGA_RTOL,
                      raise_on_failure=False):
    """Newton on the double-Hopf system from (u, p1, p2, omega1, omega2), borders fixed
    (eigenvectors: see DoubleHopfSystem). Converged: an update <= tol max(1, |X|) (max-norms)
    after which |residual| <= residual_tol, with frequencies passing the omega rule. Else
    converged = False and reason says why (DoubleHopfNotConverged if raise_on_failure)."""
    X = np.concatenate([np.asarray(u, dtype=float), [p1, p2, omega1, omega2]])
    system, residuals, steps, converged, reason, iteration = None, [], [], False, "", 0
    try:
        system = DoubleHopfSystem(problem, u, p1, p2, omega1, omega2, eigenvectors)
        r = system.residual(X)
        residuals.append(float(np.max(np.abs(r))))
        for iteration in range(1, max_iterations + 1):
            dX = system.factorize(system.jacobian(X)).solve(-r)
            X = X + dX
            r = system.residual(X)
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(X))):
                reason = f"not finite at iteration {iteration}"
                break
            steps.append(float(np.max(np.abs(dX)) / max(1.0, np.max(np.abs(X)))))
            residuals.append(float(np.max(np.abs(r))))
            if steps[-1] <= tol and residuals[-1] <= residual_tol:
                converged = True
                break
            if residuals[-1] > DIVERGED * max(residuals[0], residual_tol):
                reason = f"diverging (residual {residuals[-1]:.3g} at iteration {iteration})"
                break
        else:
            reason = f"no convergence in {max_iterations} iterations"
    except _FAILURES as exc:
        reason = f"linear solve failed at iteration {iteration}: {exc}"
    n = X.size - 4
    u, (p1, p2, omega1, omega2) = X[:n], (float(z) for z in X[n:])
    if converged and not distinct_frequencies(omega1, omega2, omega_rtol):
        converged, reason = False, (f"converged to one pair twice (omega1 = {omega1:.6g}, "
                                    f"omega2 = {omega2:.6g}): not a double-Hopf point")
    result = DoubleHopfPoint(u, p1, p2, omega1, omega2, converged, iteration, residuals, steps,
                             system.lu_count if system else 0, reason,
                             system.eigenvectors(X) if converged else None)
    if not converged and raise_on_failure:
        raise DoubleHopfNotConverged(result)
    return result


def _steady_state(problem, u, p, residual_tol, max_iterations=8):
    """Newton on F(u, p) = 0 at the crossing's p from the state taken at or near it: the
    double-Hopf Newton starts on the steady branch. The start state if that fails."""
    base, v = TwoParameterProblem(problem, u.size), np.array(u, dtype=float)
    try:
        for _ in range(max_iterations):
            r = base.residual(v, p)
            if not np.all(np.isfinite(r)):
                return u
            if np.max(np.abs(r)) <= residual_tol:
                return v
            v = v - base.factorize(base.jacobian(v, p)).solve(r)
    except _FAILURES:
        return u
    return v if np.all(np.isfinite(base.residual(v, p))) else u


def _row(crossing, curves, result):
    """A failed row carries the crossing's interpolated values, never a Newton iterate."""
    ok = result is not None and result.converged
    values = (result.p1, result.p2, result.omega1, result.omega2) if ok else \
        (crossing.p1, crossing.p2) + crossing.omegas
    return dict(zip(("p1", "p2", "omega1", "omega2"), values),
                kind="double_hopf" if ok else "double_hopf_failed", curves=curves, converged=ok,
                iterations=result.iterations if result else 0,
                residual_norm=result.residual_norms[-1] if ok else None,
                factorizations=result.factorizations if result else 0,
                reason=result.reason if result else "no state on either curve",
                crossing=dict(p1=crossing.p1, p2=crossing.p2, omegas=crossing.omegas,
                              segments=crossing.segments, state_offsets=crossing.state_offsets),
                also_found_on=[])


def _same_point(a, b, rtol):
    close = lambda x, y: abs(x - y) <= rtol * max(1.0, abs(x), abs(y))
    omegas = lambda row: sorted([abs(row["omega1"]), abs(row["omega2"])])
    return close(a["p1"], b["p1"]) and close(a["p2"], b["p2"]) and \
        all(close(x, y) for x, y in zip(omegas(a), omegas(b)))


def double_hopf_points(problem, branches, tol=1e-10, max_iterations=20, residual_tol=1e-9,
                       omega_rtol=OMEGA_RTOL, same_rtol=1e-6, state_at=None):
    """Double-Hopf points on Hopf-curve branches of one problem (each paired with every other
    and with itself): one row (dict) per point, kind "double_hopf", p1, p2, omega1 (of curve
    i), omega2 (of curve j), converged, curves (i, j), iterations, residual_norm,
    factorizations, crossing (the interpolated estimate), also_found_on (other pairs (i, j)
    that gave the same point within same_rtol; factorizations: the double-Hopf Newton's,
    the steady correction's not counted). A crossing whose Newton fails gives a row of
    kind "double_hopf_failed" (converged False, reason): never a located point.
    state_at(p1, p2) -> u, if given, replaces the curves' states as the Newton start (before
    the steady Newton at the crossing's p, done in either case)."""
    rows = []
    for i in range(len(branches)):
        for j in range(i, len(branches)):
            for crossing in curve_crossings(branches[i], branches[j], omega_rtol):
                u = crossing.start_state() if state_at is None else state_at(crossing.p1,
                                                                             crossing.p2)
                result = None
                if u is not None:
                    u = _steady_state(problem, u, np.array([crossing.p1, crossing.p2]),
                                      residual_tol)
                    result = double_hopf_point(problem, u, crossing.p1, crossing.p2,
                                               *crossing.omegas, tol=tol,
                                               max_iterations=max_iterations,
                                               residual_tol=residual_tol, omega_rtol=omega_rtol)
                row = _row(crossing, (i, j), result)
                twin = next((k for k in rows if row["converged"] and k["converged"]
                             and _same_point(row, k, same_rtol)), None)
                if twin is None:
                    rows.append(row)
                else:
                    twin["also_found_on"].append((i, j))
    return rows
