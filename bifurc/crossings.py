"""Every eigenvalue that crosses the imaginary axis between two branch points, located.

A branch trace with stability computes the spectrum at every accepted point.  After each
step `CrossingMonitor` matches the eigenvalues of the two end points (each one to its
nearest neighbour at the other end, both ways) and takes every matched pair whose real
parts have opposite signs as a crossing: so a change of the unstable count by any number,
or two eigenvalues crossing in opposite directions within one step, is never missed, and
nothing depends on following one particular eigenvalue from step to step.

Each crossing is then located on the step: the steady state at Re(sigma) = Re_a + sigma
(Re_b - Re_a) by Newton at fixed Re from the linear interpolation of the end states, the
eigenvalue nearest the interpolated one by a shift-invert solve at i Im(mu), and the zero
of its real part in sigma by the Illinois variant of regula falsi, until |Re mu| <= tol.
A complex pair becomes a Hopf point (omega, period, critical eigenvector, whether the
branch gains or loses stability there).  A real eigenvalue through zero within a step that
contains a fold belongs to the fold (the engine's eigen_fold event locates it along the
arclength, where fixed-Re Newton cannot); elsewhere it is a branch point.
"""
from __future__ import annotations

import math

import numpy as np

from continuation import SpecialPoint
from solvers.newton import NewtonError, newton

from .stability import REAL_TOL, spectrum


def _upper_half(sp):
    mu = sp.eigenvalues
    keep = mu.imag >= -REAL_TOL * (1 + np.abs(mu))
    return mu[keep], sp.eigenvectors[:, keep]


def matched_crossings(sp_a, sp_b):
    """[(mu_a, mu_b)]: eigenvalues (Im >= 0) matched to their nearest neighbour at the other
    end whose real parts change sign."""
    mu_a, _ = _upper_half(sp_a)
    mu_b, _ = _upper_half(sp_b)
    if not len(mu_a) or not len(mu_b):
        return []
    pairs = set()
    for i, m in enumerate(mu_a):
        pairs.add((i, int(np.argmin(np.abs(mu_b - m)))))
    for j, m in enumerate(mu_b):
        pairs.add((int(np.argmin(np.abs(mu_a - m))), j))
    # each eigenvalue crosses once: nearest pairs first, no end used twice
    crossing = sorted((abs(mu_b[j] - mu_a[i]), i, j) for i, j in pairs
                      if mu_a[i].real * mu_b[j].real < 0)
    used_a, used_b, out = set(), set(), []
    for _, i, j in crossing:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((mu_a[i], mu_b[j]))
    return out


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
                special = self._locate(branch, self.previous, (u, p, sp), mu_a, mu_b)
                if special is None and not self._is_fold_eigenvalue(branch, mu_a, mu_b):
                    special = self._not_located(branch, self.previous[1], p, mu_a, mu_b)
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

    def _not_located(self, branch, p_a, p_b, mu_a, mu_b):
        """A crossing that was detected (its eigenvalue changed sign over the step) but not
        located: kept as an event with its bracket, so that no change of the unstable count
        goes unreported."""
        real = abs(mu_a.imag) <= REAL_TOL and abs(mu_b.imag) <= REAL_TOL
        data = {"bracket": [float(p_a), float(p_b)], "mu_a": [float(mu_a.real), float(mu_a.imag)],
                "mu_b": [float(mu_b.real), float(mu_b.imag)], "converged": False,
                "kind_expected": "branch_point" if real else "hopf",
                "stability": "lost" if mu_b.real > 0 else "gained",
                "method": "detected by the sign change of Re mu over the step; the location "
                          "(Illinois regula falsi) did not converge"}
        return SpecialPoint("event", "crossing_not_located", 0.5 * (p_a + p_b), len(branch) - 2, 0.5,
                            {}, float("nan"), None, data)

    def _locate(self, branch, a, b, mu_a, mu_b):
        index = len(branch) - 2
        real = abs(mu_a.imag) <= REAL_TOL and abs(mu_b.imag) <= REAL_TOL
        if self._is_fold_eigenvalue(branch, mu_a, mu_b):
            return None                               # the fold's eigenvalue (see notes)
        if a[1] == b[1]:
            self.failed += 1
            return None
        s_a, s_b, f_a, f_b = 0.0, 1.0, mu_a.real, mu_b.real
        m_a, m_b = mu_a, mu_b
        last, sigma, u, mu, phi = None, 1.0, b[0], mu_b, None
        evaluations = 0
        converged = False
        for evaluations in range(1, self.max_evaluations + 1):
            sigma = (s_a * f_b - s_b * f_a) / (f_b - f_a)
            w = (sigma - s_a) / (s_b - s_a)
            try:
                u, p = self._point(a, b, sigma, (1 - sigma) * a[0] + sigma * b[0])
            except NewtonError:
                break
            mu, phi = self._eigenvalue_near(u, p, (1 - w) * m_a + w * m_b)
            if mu is None:
                break
            f = mu.real
            if abs(f) <= self.tol:
                converged = True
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
        if not converged:
            self.failed += 1
            return None
        self.located += 1
        problem = self.cache.problem
        data = {"method": "eigenvalue real part located by Illinois regula falsi in Re "
                          "(fixed-Re Newton, one shift-invert solve per evaluation)",
                "converged": True, "evaluations": evaluations, "mu_real": float(mu.real),
                "stability": "lost" if mu_b.real > 0 else "gained"}
        if real:
            kind, name = "event", "branch_point"
        else:
            kind, name = "hopf", "hopf"
            data.update(omega=float(mu.imag), period=2 * np.pi / float(mu.imag),
                        eigenvector_real=np.ascontiguousarray(phi.real),
                        eigenvector_imag=np.ascontiguousarray(phi.imag))
        observables = problem.observables(u, p) if hasattr(problem, "observables") else {}
        return SpecialPoint(kind, name, float(p), index, float(sigma), observables,
                            float("nan"), np.array(u), data)
