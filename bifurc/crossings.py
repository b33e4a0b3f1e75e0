"""Every eigenvalue that crosses the imaginary axis between two branch points, located.

A branch trace with stability computes the spectrum at every accepted point.  After each
step `CrossingMonitor` matches the eigenvalues of the two end points (each one to its
nearest neighbour at the other end, both ways) and takes every matched pair whose real
parts have opposite signs as a crossing (unless the crossings then add up to more than the
change of the unstable count and the pair breaks a mutual-nearest pair, see
matched_crossings): so a change of the unstable count by any number,
or two eigenvalues crossing in opposite directions within one step, is never missed, and
nothing depends on following one particular eigenvalue from step to step.

Each crossing is then located on the step: the steady state at Re(sigma) = Re_a + sigma
(Re_b - Re_a) by Newton at fixed Re from the linear interpolation of the end states, the
eigenvalue nearest the interpolated one by a shift-invert solve at i Im(mu), and the zero
of its real part in sigma by the Illinois variant of regula falsi, until |Re mu| <= tol.
When that fails for a complex pair (the fixed-Re Newton fails, the eigenvalue is lost
between evaluations, or |Re mu| stalls above tol at the noise that the fixed-Re Newton's
tolerance leaves in the states, as on the fine channel at c_lambda = 100), the point is
found instead by Newton on the minimally augmented Hopf system (u, Re, omega)
(continuation.hopfcurve at a fixed second parameter) from the best estimate so far, and
accepted only inside the step, within 2 % of the crossing's frequency and with
|Re mu| <= tol at the result.  A complex pair becomes a Hopf point (omega, period, critical
eigenvector, whether the branch gains or loses stability there).  A real eigenvalue through zero within a step that
contains a fold belongs to the fold (the engine's eigen_fold event locates it along the
arclength, where fixed-Re Newton cannot); elsewhere it is a branch point.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from continuation import HopfCurveProblem, SpecialPoint
from continuation.normalform import first_lyapunov
from solvers.newton import NewtonError, newton

from .stability import REAL_TOL, spectrum


# Regula falsi ends (a complex pair's then hands over to the Hopf system) when its best
# |Re mu| has not halved in this many evaluations.  Measured on the fine channel (c_lambda 100, Re 484.75,
# omega 3.19): |Re mu| fell to 1.7e-7 in 3 evaluations and then hovered at 0.6-2e-7 for 8
# more, the error that the fixed-Re Newton (tolerance 1e-9) leaves in each state; that
# crossing and one other had run out of their 30 evaluations on the earlier fine trace.
STALL_EVALUATIONS = 3
# The residual at or below which the Hopf Newton may stop on stalled steps (hopf_newton): the
# fixed-Re Newton tolerance of the states, 1e-9, is the accuracy the crossings work to.
STALL_RESIDUAL = 1e-9


def _upper_half(sp):
    mu = sp.eigenvalues
    keep = mu.imag >= -REAL_TOL * (1 + np.abs(mu))
    return mu[keep], sp.eigenvectors[:, keep]


def lyapunov_data(problem, u, p, omega, phi):
    """{l1, c1, law, criticality} of the Hopf point (continuation.normalform; four LUs), or
    {lyapunov_error} when the problem has no second derivatives or the solve fails: the
    located point is kept either way."""
    for name in ("second_derivative", "third_derivative"):
        if not hasattr(problem, name):
            return {"lyapunov_error": f"the problem has no {name}"}
    try:
        nf = first_lyapunov(problem, u, p, omega, q=phi)
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError, ValueError, TypeError) as err:
        return {"lyapunov_error": f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"}
    return {"l1": nf.l1, "c1": [nf.c1.real, nf.c1.imag], "law": nf.law, "criticality": nf.criticality}

class FixedSecondParameter:
    """A one-parameter problem (residual(u, p), jacobian, dparam(u, p), mass) seen as a
    two-parameter one (continuation.twoparam) whose second parameter does nothing, so that
    the Hopf system of continuation.hopfcurve can be solved by Newton at a fixed p2."""

    def __init__(self, problem):
        self.problem = problem
        for name in ("factorize", "inner_weights"):
            if callable(getattr(problem, name, None)):
                setattr(self, name, getattr(problem, name))
        if callable(getattr(problem, "mass_derivative", None)):
            self.mass_derivative = lambda u, p, v: problem.mass_derivative(u, p[0], v)

    def residual(self, u, p):
        return self.problem.residual(u, p[0])

    def jacobian(self, u, p):
        return self.problem.jacobian(u, p[0])

    def dparam(self, u, p, i):
        if i == 0:
            return self.problem.dparam(u, p[0])
        return np.zeros(len(u), dtype=np.result_type(u, p))

    def mass(self, u, p):
        return self.problem.mass(u, p[0])

    def observables(self, u, p):
        return self.problem.observables(u, p[0]) if hasattr(self.problem, "observables") else {}


class HopfNewton(NamedTuple):
    u: np.ndarray
    p: float
    omega: float
    phi: np.ndarray              # unit, -J phi = i omega B phi
    iterations: int
    noise: float = 0.0           # the steps' floor where Newton stopped on a stall (max-norm)


def hopf_newton(problem, u, p, omega, tol=1e-15, max_iterations=15) -> HopfNewton:
    """HopfNewton(u, p, omega, phi, iterations) of the Hopf point of the one-parameter `problem` near (u, p) with
    frequency near omega > 0, by Newton on the minimally augmented Hopf system; phi is the
    unit eigenvector of -J phi = i omega B phi (the crossing monitor's pencil).  The borders
    come from random vectors (two complex LUs): a right eigenvector alone would not do, the
    left one of this non-normal pencil differs from it.  Raises NewtonError on failure.
    tol: on max|(R, g)|; the default lies below round-off, so that Newton stops on its step
    (solvers.newton step_tol): g scales like |Re mu| |B| (|B| ~ 1e-4 on the coarse channel),
    and a residual test accepts points with |Re mu| ~ 1e-5.  For the same reason |R|_2 is no
    merit function: plain Newton steps.  Where the solves' noise keeps the steps above
    that (446 240 unknowns: steps stall at 1e-8 after 2e-7), Newton stops once they no longer
    contract with max|R| <= STALL_RESIDUAL (solvers.newton stall_tol); HopfNewton.noise is
    then that floor of the steps (0 otherwise)."""
    system = HopfCurveProblem(FixedSecondParameter(problem), u, float(p), 0.0, float(omega))
    res = newton(lambda x: system.residual(x, 0.0), lambda x: system.jacobian(x, 0.0),
                 system.x0(u, p, omega), tol=tol, max_iterations=max_iterations,
                 factorize=system.factorize, line_search=False, stall_tol=STALL_RESIDUAL)
    u, p, omega = system.split(res.x)
    return HopfNewton(np.array(u), float(p), float(omega),
                      np.conj(system.eigenvectors(res.x, 0.0)[0]), res.iterations, res.noise)


def matched_crossings(sp_a, sp_b):
    """[(mu_a, mu_b)]: eigenvalues (Im >= 0) matched to their nearest neighbour at the other
    end whose real parts change sign."""
    mu_a, _ = _upper_half(sp_a)
    mu_b, _ = _upper_half(sp_b)
    if not len(mu_a) or not len(mu_b):
        return []
    near_b = [int(np.argmin(np.abs(mu_b - m))) for m in mu_a]
    near_a = [int(np.argmin(np.abs(mu_a - m))) for m in mu_b]
    pairs = {(i, near_b[i]) for i in range(len(mu_a))} | {(near_a[j], j) for j in range(len(mu_b))}
    # each eigenvalue crosses once: nearest pairs first, no end used twice
    crossing = sorted((abs(mu_b[j] - mu_a[i]), i, j) for i, j in pairs
                      if mu_a[i].real * mu_b[j].real < 0)
    used_a, used_b, out = set(), set(), []
    for d, i, j in crossing:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((d, i, j))
    # The unstable counts of the two ends are what the crossings must add up to.  Where they
    # add up to more, a crossing that takes one end of a mutual-nearest pair from its partner
    # is not one: an eigenvalue whose continuation is missing at the other end (it left the
    # band) took another one's (medium, c_lambda 100, Re 486 -> 500: -0.035 + 3.986i with
    # +0.021 + 3.737i, whose partner +0.010 + 3.715i is unstable at both ends).  Such
    # crossings are dropped, farthest first, only while the sum exceeds the count change.
    # (Nearest neighbours alone would lose true crossings of a long step: test_crossing_matching.)
    weight = lambda i, j: (1 if abs(mu_a[i].imag) <= REAL_TOL * (1 + abs(mu_a[i])) else 2) \
        * (1 if mu_b[j].real > 0 else -1)                                    # noqa: E731
    change = int(np.sum(sp_b.eigenvalues.real > 0)) - int(np.sum(sp_a.eigenvalues.real > 0))
    total = sum(weight(i, j) for _, i, j in out)
    mutual = {(i, near_b[i]) for i in range(len(mu_a)) if near_a[near_b[i]] == i}
    for d, i, j in sorted(out, reverse=True):
        taken = any((i2 == i) != (j2 == j) for i2, j2 in mutual if i2 == i or j2 == j)
        if taken and abs(total - weight(i, j) - change) < abs(total - change):
            out.remove((d, i, j))
            total -= weight(i, j)
    return [(mu_a[i], mu_b[j]) for _, i, j in sorted(out)]


class CrossingMonitor:
    """A continuation callback (also chains a user callback) that finds and locates every
    crossing of the imaginary axis on every accepted step; see the module notes.

    cache: the SpectrumCache of the trace (its problem needs residual, jacobian, mass,
    observables); tol: |Re mu| at which a crossing counts as located; newton_tol: of the
    fixed-Re corrections; nev: eigenvalues per location solve.  Located points are added to
    branch.special_points (kind "hopf", or kind "event" named "branch_point") and the branch
    is saved again when it has a save path."""

    def __init__(self, cache, start, callback=None, tol=1e-8, newton_tol=1e-9, nev=4,
                 max_evaluations=30, save_path=None):
        """start: (u, p) of the branch point before the first step the monitor sees (the
        start of the run, or the last point of a resumed branch)."""
        self.cache, self.callback, self.tol, self.newton_tol = cache, callback, tol, newton_tol
        self.nev, self.max_evaluations, self.save_path = nev, max_evaluations, save_path
        self.previous = (np.array(start[0], dtype=float), float(start[1]), None)
        self.located, self.failed = 0, 0

    def __call__(self, branch):
        u, p = np.array(branch.resume["u"]), float(branch.resume["p"])
        sp = self.cache(u, p)
        if self.previous[2] is None:
            self.previous = self.previous[:2] + (self.cache(*self.previous[:2]),)
        if len(branch) >= 2:
            found = False
            for mu_a, mu_b in matched_crossings(self.previous[2], sp):
                special, reason = self._locate(branch, self.previous, (u, p, sp), mu_a, mu_b)
                if special is None and not self._is_fold_eigenvalue(branch, mu_a, mu_b):
                    special = self._not_located(branch, self.previous[1], p, mu_a, mu_b, reason)
                if special is not None:
                    branch.special_points.append(special)
                    found = True
            if found and self.save_path:
                branch.save(self.save_path)
        self.previous = (u, p, sp)
        if self.callback is not None:
            self.callback(branch)

    def _point(self, a, b, sigma, guess):
        problem = self.cache.problem
        p = a[1] + sigma * (b[1] - a[1])
        res = newton(lambda x: problem.residual(x, p), lambda x: problem.jacobian(x, p), guess,
                     tol=self.newton_tol, max_iterations=12, row_scaled=True)
        return res.x, p

    def _eigenvalue_near(self, u, p, mu_guess):
        target = 1j * mu_guess.imag if abs(mu_guess.imag) > REAL_TOL else 0.0
        sp = spectrum(self.cache.problem, u, p, nev=self.nev, targets=[target],
                      backend=self.cache.options.get("backend", "slepc"))
        mu, phi = _upper_half(sp)
        if not len(mu):
            return None, None
        k = int(np.argmin(np.abs(mu - mu_guess)))
        return mu[k], phi[:, k]

    @staticmethod
    def _is_fold_eigenvalue(branch, mu_a, mu_b):
        real = abs(mu_a.imag) <= REAL_TOL and abs(mu_b.imag) <= REAL_TOL
        return real and any(f.index == len(branch) - 2 for f in branch.folds)

    def _not_located(self, branch, p_a, p_b, mu_a, mu_b, reason=""):
        """A crossing that was detected (its eigenvalue changed sign over the step) but not
        located: kept as an event with its bracket, so that no change of the unstable count
        goes unreported."""
        real = abs(mu_a.imag) <= REAL_TOL and abs(mu_b.imag) <= REAL_TOL
        data = {"bracket": [float(p_a), float(p_b)], "mu_a": [float(mu_a.real), float(mu_a.imag)],
                "mu_b": [float(mu_b.real), float(mu_b.imag)], "converged": False,
                "kind_expected": "branch_point" if real else "hopf",
                "stability": "lost" if mu_b.real > 0 else "gained",
                "method": "detected by the sign change of Re mu over the step; the location "
                          "(Illinois regula falsi" + ("" if real else ", then the Hopf system")
                          + ") did not converge", "reason": reason}
        return SpecialPoint("event", "crossing_not_located", 0.5 * (p_a + p_b), len(branch) - 2, 0.5,
                            {}, float("nan"), None, data)

    def _locate(self, branch, a, b, mu_a, mu_b):
        """(special point or None, why not): regula falsi on Re mu, then for a complex pair
        the Hopf system from the best estimate (module notes)."""
        real = abs(mu_a.imag) <= REAL_TOL and abs(mu_b.imag) <= REAL_TOL
        if self._is_fold_eigenvalue(branch, mu_a, mu_b):
            return None, ""                           # the fold's eigenvalue (see notes)
        if a[1] == b[1]:
            self.failed += 1
            return None, "the step has no length in the parameter"
        s_a, s_b, f_a, f_b = 0.0, 1.0, mu_a.real, mu_b.real
        m_a, m_b = mu_a, mu_b
        # the best estimate so far, (|Re mu|, u, p, mu): the nearer end to start with
        best = min(((abs(mu_a.real), a[0], a[1], mu_a), (abs(mu_b.real), b[0], b[1], mu_b)),
                   key=lambda e: e[0])
        last, sigma, u, mu, phi = None, 1.0, b[0], mu_b, None
        evaluations, reason = 0, f"{self.max_evaluations} evaluations without |Re mu| <= {self.tol:g}"
        history = []
        converged = False
        for evaluations in range(1, self.max_evaluations + 1):
            sigma = (s_a * f_b - s_b * f_a) / (f_b - f_a)
            w = (sigma - s_a) / (s_b - s_a)
            p = a[1] + sigma * (b[1] - a[1])
            try:
                u, p = self._point(a, b, sigma, (1 - sigma) * a[0] + sigma * b[0])
            except NewtonError as err:
                reason = f"fixed-parameter Newton failed at {p:.8g} ({str(err).splitlines()[0]})"
                break
            mu, phi = self._eigenvalue_near(u, p, (1 - w) * m_a + w * m_b)
            if mu is None:
                reason = f"no eigenvalue found near the tracked one at {p:.8g}"
                break
            f = mu.real
            history.append(abs(f))
            if abs(f) < best[0]:
                best = (abs(f), u, p, mu)
            if abs(f) <= self.tol:
                converged = True
                break
            if len(history) > STALL_EVALUATIONS and \
                    min(history[-STALL_EVALUATIONS:]) > 0.5 * min(history[:-STALL_EVALUATIONS]):
                reason = (f"regula falsi stalled at |Re mu| = {best[0]:.2g} near {best[2]:.10g} "
                          f"(no halving in {STALL_EVALUATIONS} evaluations: the noise of the "
                          f"fixed-parameter Newton states)")
                break
            if math.copysign(1.0, f) == math.copysign(1.0, f_b):
                s_b, f_b, m_b = sigma, f, mu
                if last == "b":
                    f_a *= 0.5
                last = "b"
            else:
                s_a, f_a, m_a = sigma, f, mu
                if last == "a":
                    f_b *= 0.5
                last = "a"
        method = ("eigenvalue real part located by Illinois regula falsi in the parameter "
                  "(fixed-parameter Newton, one shift-invert solve per evaluation)")
        if not converged and not real:
            found, why = self._hopf_system(a, b, mu_a, mu_b, best)
            if found is None:
                reason = f"{reason}; the Hopf system: {why}"
            else:
                converged = True
                u, p, mu, phi = found
                sigma = (p - a[1]) / (b[1] - a[1])
                method = (f"Newton on the Hopf system (u, p, omega) from the estimate with |Re mu| "
                          f"= {best[0]:.3g} at {best[2]:.10g}, after the regula falsi ended: {reason}")
        if not converged:
            self.failed += 1
            return None, reason
        self.located += 1
        problem = self.cache.problem
        data = {"method": method, "converged": True, "evaluations": evaluations,
                "mu_real": float(mu.real), "stability": "lost" if mu_b.real > 0 else "gained"}
        if real:
            kind, name = "event", "branch_point"
        else:
            kind, name = "hopf", "hopf"
            data.update(omega=float(mu.imag), period=2 * np.pi / float(mu.imag),
                        eigenvector_real=np.ascontiguousarray(phi.real),
                        eigenvector_imag=np.ascontiguousarray(phi.imag))
            data.update(lyapunov_data(problem, u, p, float(mu.imag), phi))
        observables = problem.observables(u, p) if hasattr(problem, "observables") else {}
        return SpecialPoint(kind, name, float(p), len(branch) - 2, float(sigma), observables,
                            float("nan"), np.array(u), data), ""

    def _hopf_system(self, a, b, mu_a, mu_b, best):
        """((u, p, mu, phi) or None, why not): the Hopf point from best = (|Re mu|, u, p, mu)
        by hopf_newton, checked to lie in the step, within 2 % of the crossing's
        frequency, and to have |Re mu| <= tol by a shift-invert solve at the result."""
        _, u, p, mu = best
        try:
            h = hopf_newton(self.cache.problem, u, p, abs(mu.imag))
            u, p, omega = h.u, h.p, h.omega
        except NewtonError as err:
            return None, f"Newton failed from {best[2]:.8g} ({str(err).splitlines()[0]})"
        lo, hi = sorted((a[1], b[1]))
        low, high = sorted((abs(mu_a.imag), abs(mu_b.imag)))
        if not lo <= p <= hi:
            return None, f"converged to {p:.8g}, outside the step [{lo:.8g}, {hi:.8g}]"
        # 2 %: the channel's neighbouring modes lie 8 % apart in omega (0.25 at omega 3)
        slack = max(0.02 * high, high - low)
        if not low - slack <= omega <= high + slack:
            return None, f"converged to omega {omega:.6g}, not the crossing's {low:.6g} ... {high:.6g}"
        mu, phi = self._eigenvalue_near(u, p, 1j * omega)
        if mu is None or abs(mu.real) > self.tol or abs(mu.imag - omega) > 1e-6 * omega:
            return None, f"at {p:.8g} the eigenvalue nearest {omega:.6g}i is {mu}"
        return (u, p, mu, phi), ""
