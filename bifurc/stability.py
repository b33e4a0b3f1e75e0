"""Linear stability of steady states and its changes along a branch.

A steady state U0 of B(U) Udot + F(U) = 0 is stable when every finite eigenvalue mu of
    J phi = mu B phi,   J = -dF/dU(U0),  B = B(U0)     (docs/MODEL.md)
has a negative real part.  The finite eigenvalues nearest a few targets on the imaginary
axis are found by shift-invert (solvers/eigen.py); the band searched is always reported.

Along a branch the spectrum becomes part of each point's data (unstable count, leading
eigenvalues).  Every crossing of the imaginary axis between two points is found and
located by bifurc.crossings.CrossingMonitor (Hopf points, branch points); the "eigen_fold"
event (a tracked real eigenvalue, located by the engine along the arclength) gives the zero
of the real eigenvalue at a limit point, which the engine also finds from the tangent: the
two locations are compared.
The problem needs residual/jacobian/dparam for continuation and `mass(u, p)` = B.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from continuation import Event
from solvers.eigen import eigs_near
from solvers.eigen_block import block_band

DEFAULT_BAND = (3.0, 4)        # omega_max, number of targets i omega on [0, omega_max]:
                               # the channel's modes near the axis have omega 0.1-1.7
REAL_TOL = 1e-9                # |Im mu| <= REAL_TOL (1 + |mu|): a real eigenvalue
AXIS_STRIP = 0.05              # a band search covers |Re mu| <= AXIS_STRIP along the axis: the
                               # coarse c_lambda = 100 pair 0.014 + 0.397i lay between the
                               # discs of the targets 0 and 1i and was missed before
STRIP_MAX = 0.5                # the widest strip SpectrumCache asks for along a branch
STRIP_SAFETY = 2.0             # the strip covers twice the last step's motion of Re mu
REAL_REACH = 1.0               # the block strategy finds the real eigenvalue nearest 0 if it
                               # lies within this distance (the eigen_fold tracker's)

# How the band is searched.  benchmarks/eigen_cost.py measured the choices: the cost of a
# solve here is its Krylov applications of (A - sigma B)^{-1} (80-90 % of the wall time on
# every level), not its factorisations, and the eigenvalues near the real axis are so
# dense that one real shift (or a Cayley transform, the same Krylov space) or fewer
# targets with more eigenvalues each need more applications, not fewer.
# "targets": the original solve: one shift-invert run per target, ncv = max(2 nev + 1, 20);
# "targets_wide": the same targets, nev, tolerance and residual test, ncv = max(4 nev + 6,
#     30): fewer Krylov-Schur restarts (the strict method, every eigenvalue reported to tol);
# "targets_reuse": as "targets_wide", and in a SpectrumCache the previous point's
#     eigenvectors join the random start vectors (measured: no fewer applications).
# "block_strip" (the default): shift-invert Arnoldi (solvers.eigen_block, block 1) from one
#     shift per 1.5 of omega; the eigenvalues in the strip |Re mu| <= strip converged to tol,
#     the others in the shifts' discs to 1e-6 once the sign of Re mu is certain
#     (EigenSolve.strict() says which).  Explicit targets (the crossing locator's) keep
#     Krylov-Schur.  Its contract matches what the rest of bifurc assumes of a band solve:
#     each disc holds at least the nev eigenvalues nearest its shift; the first also holds
#     the real eigenvalue nearest 0 when one lies within REAL_REACH (the eigen_fold tracker's,
#     even off the strip: a Bratu fold, a c_lambda = 1600 trace with band (0, 1)); and along
#     a branch SpectrumCache widens the strip to twice the last step's motion of Re mu, so
#     that an eigenvalue that can cross the axis within the next step is converged (up to
#     STRIP_MAX).  benchmarks/eigen_cost.py measured it on fine (c_lambda 1600, Re 210) in
#     one run against the original and the wide-targets solves; benchmarks/
#     eigen_strategy_trace.py compared it with targets_wide along the medium c_lambda = 100
#     and coarse c_lambda = 1600 traces (same unstable counts and Hopf points).
STRATEGIES = {"targets": {"ncv": None, "reuse": False},
              "targets_wide": {"ncv": "wide", "reuse": False},
              "targets_reuse": {"ncv": "wide", "reuse": True},
              "block_strip": {"ncv": None, "reuse": False, "block": True}}
DEFAULT_STRATEGY = "block_strip"


def _ncv(rule, nev):
    return None if rule is None else max(4 * nev + 6, 30) if rule == "wide" else int(rule)


def band_targets(band):
    omega_max, n = band
    return [1j * w if w else 0.0 for w in np.linspace(0.0, omega_max, int(n))]


@dataclass
class EigenSolve:
    """Finite eigenvalues nearest the targets, sorted by real part (descending)."""
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    residuals: np.ndarray
    band: str
    backend: str
    seconds: float
    targets: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)    # strategy, factorisations, solves, times

    @property
    def unstable_count(self):
        return int(np.sum(self.eigenvalues.real > 0))

    @property
    def stable(self):
        return self.unstable_count == 0

    def strict(self):
        """Mask of the eigenvalues converged to the strict tolerance: all of them, except
        under the block strategy, which converges only the strip |Re mu| <= stats["strip"]
        to it (the others to 1e-6, with the sign of Re mu certain)."""
        strip = self.stats.get("strip")
        return np.ones(len(self.eigenvalues), bool) if strip is None else np.abs(self.eigenvalues.real) <= strip

    def real_eigenvalues(self):
        mu = self.eigenvalues
        return mu[np.abs(mu.imag) <= REAL_TOL * (1 + np.abs(mu))].real

    def complex_pairs(self):
        """Eigenvalues with Im mu > 0 (one of each conjugate pair)."""
        mu = self.eigenvalues
        return mu[mu.imag > REAL_TOL * (1 + np.abs(mu))]

    def as_list(self, n=None):
        """Per eigenvalue: real, imag, residual and strict (converged to the strict
        tolerance; False: to 1e-6 with the sign of Re mu certain, see strict())."""
        return [{"real": float(z.real), "imag": float(z.imag), "residual": float(r), "strict": bool(k)}
                for z, r, k in list(zip(self.eigenvalues, self.residuals, self.strict()))[:n]]


def spectrum(problem, u, p, nev=6, band=DEFAULT_BAND, targets=None, backend="slepc", tol=1e-10,
             strategy=None, ncv=None, start=None, strip=AXIS_STRIP):
    """The finite eigenvalues of the steady state (u, p) of `problem` (needs jacobian and mass).

    nev eigenvalues nearest each target (default: band_targets(band)); strategy: a key of
    STRATEGIES (default DEFAULT_STRATEGY), which sets the Krylov space size (ncv overrides
    it); start: an EigenSolve of a nearby point whose eigenvectors start the Krylov runs
    (SpectrumCache passes the previous one when the strategy reuses); strip: the half-width
    of the strip along the axis that the block strategy converges to tol (SpectrumCache
    widens it from the eigenvalues' motion along a branch)."""
    strategy = DEFAULT_STRATEGY if strategy is None else strategy
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}, got {strategy!r}")
    A = -problem.jacobian(u, p)
    M = problem.mass(u, p)
    ncv = _ncv(STRATEGIES[strategy]["ncv"], nev) if ncv is None else ncv
    # a band (not explicit targets) must leave no gap along the axis (solvers.eigen cover)
    cover = (float(band[0]), AXIS_STRIP) if targets is None else None
    block = bool(STRATEGIES[strategy].get("block") and targets is None)
    if block:
        r = block_band(A, M, float(band[0]), strip=strip, tol=tol, min_count=nev, real_reach=REAL_REACH)
    else:
        targets = band_targets(band) if targets is None else list(targets)
        r = eigs_near(A, M, targets, nev=nev, backend=backend, tol=tol, ncv=ncv, start=start, cover=cover)
    mu = r.eigenvalues.copy()
    real = np.abs(mu.imag) <= REAL_TOL * (1 + np.abs(mu))
    mu[real] = mu[real].real                   # a real pencil and shift: real eigenvalues
    n_real = sum(1 for z in r.targets if z.imag == 0)
    stats = {"strategy": strategy, "ncv": ncv, "start": start is not None,
             "factorizations_real": n_real, "factorizations_complex": len(r.targets) - n_real,
             "solves": r.solves, "factor_seconds": r.factor_seconds, "solve_seconds": r.solve_seconds,
             "trust_radius": [float(x) for x in r.trust_radius],
             "strip": float(strip) if block else None}
    band_text = r.band + f"; strategy {strategy}" + (", started from the previous point" if start is not None else "")
    return EigenSolve(mu, r.eigenvectors, r.residuals, band_text, r.backend, r.seconds, list(r.targets), stats)


class SpectrumCache:
    """Spectra of the last few (u, p) asked for: observables, test functions and the crossing
    monitor of one branch point share one eigen solve."""

    def __init__(self, problem, size=4, **options):
        self.problem, self.options, self.size = problem, options, size
        self._entries = {}
        self._last = None
        self._band_history = []          # (p, eigenvalues) of the last two band solves
        self.solves = 0

    def __call__(self, u, p):
        key = (hash(np.asarray(u).tobytes()), float(p))
        if key not in self._entries:
            if len(self._entries) >= self.size:
                self._entries.pop(next(iter(self._entries)))
            strategy = self.options.get("strategy") or DEFAULT_STRATEGY
            start = self._last if STRATEGIES.get(strategy, {}).get("reuse") else None
            options = dict(self.options)
            block = STRATEGIES.get(strategy, {}).get("block") and options.get("targets") is None
            if block and "strip" not in options:
                options["strip"] = self.strip_for(float(p))
            sp = spectrum(self.problem, u, p, start=start, **options)
            self._entries[key] = self._last = sp
            if block:
                self._band_history = (self._band_history + [(float(p), sp.eigenvalues)])[-2:]
            self.solves += 1
        return self._entries[key]

    def strip_for(self, p):
        """The strip half-width for a band solve at parameter p: wide enough that an
        eigenvalue that can cross the axis before the next point is in it.  The rate of Re mu
        per unit parameter is measured over the last two band solves (each eigenvalue near
        the axis against the nearest one at the point before), and the strip covers
        STRIP_SAFETY times the motion over the step just taken (the next is of similar
        length), at least AXIS_STRIP and at most STRIP_MAX."""
        if len(self._band_history) < 2:
            return AXIS_STRIP
        (p0, mu0), (p1, mu1) = self._band_history
        near = mu1[np.abs(mu1.real) <= STRIP_MAX]
        if p1 == p0 or not len(near) or not len(mu0):
            return AXIS_STRIP
        # an eigenvalue with no partner within STRIP_MAX entered the discs at p1 (it did not
        # move there): it says nothing about the rate
        partner = [mu0[np.argmin(np.abs(mu0 - z))] for z in near]
        moved = max([abs((z - w).real) for z, w in zip(near, partner) if abs(z - w) <= STRIP_MAX],
                    default=0.0)
        rate = moved / abs(p1 - p0)
        return float(min(STRIP_MAX, max(AXIS_STRIP, STRIP_SAFETY * rate * abs(p - p1))))


def eigen_fold_value(sp: EigenSolve):
    """The real eigenvalue nearest zero (nan if none was found)."""
    real = sp.real_eigenvalues()
    return float(real[np.argmin(np.abs(real))]) if len(real) else float("nan")


class _Tracker:
    """A test function that follows one eigenvalue from evaluation to evaluation: each call
    takes the candidate nearest to the previous one (the first call: the one nearest zero
    for real eigenvalues, the rightmost for pairs).  "Nearest zero" or "rightmost" alone
    would jump when two eigenvalues swap places, and a jump of sign looks like a zero."""

    def __init__(self, cache, kind):
        self.cache, self.kind, self.last = cache, kind, None

    def __call__(self, u, p, tangent):
        sp = self.cache(u, p)
        cand = sp.real_eigenvalues().astype(complex) if self.kind == "real" else sp.complex_pairs()
        if not len(cand):
            return float("nan")
        k = None
        if self.last is not None:
            k = np.argmin(np.abs(cand - self.last))
            # the tracked eigenvalue is lost when nothing is nearer it than half its own
            # size (a far real eigenvalue found at one point, outside the discs at the next):
            # then start again, as at the first call
            if abs(cand[k] - self.last) > max(0.5 * abs(self.last), AXIS_STRIP):
                k = None
        if k is None:
            k = np.argmin(np.abs(cand)) if self.kind == "real" else np.argmax(cand.real)
        self.last = cand[k]
        return float(cand[k].real)


def stability_events(cache: SpectrumCache, tolerance=1e-9):
    """Events for the continuation engine: eigen_fold (a tracked real eigenvalue), see the
    module docstring; crossings of complex pairs are bifurc.crossings' job."""
    return [Event("eigen_fold", _Tracker(cache, "real"), tolerance)]


LEADING = 6      # eigenvalues kept per branch point


def stability_observables(sp: EigenSolve):
    """Per-point scalars kept in the branch: unstable count and the leading eigenvalue."""
    lead = sp.eigenvalues[0] if len(sp.eigenvalues) else complex("nan")
    pairs = sp.complex_pairs()
    lead_pair = pairs[np.argmax(pairs.real)] if len(pairs) else complex("nan")
    out = {"unstable_count": float(sp.unstable_count), "mu_real": float(lead.real),
           "mu_imag": float(abs(lead.imag)), "pair_real": float(lead_pair.real),
           "pair_imag": float(lead_pair.imag), "eigen_fold": eigen_fold_value(sp)}
    mu = sp.eigenvalues[sp.eigenvalues.imag >= 0][:LEADING]
    for k in range(LEADING):
        z = mu[k] if k < len(mu) else complex("nan")
        out[f"mu{k}_re"], out[f"mu{k}_im"] = float(z.real), float(z.imag)
    return out


def leading_from_observables(obs, i):
    """[(Re mu, Im mu)] of point i of a branch (Im >= 0 halves, by real part)."""
    return [(obs[f"mu{k}_re"][i], obs[f"mu{k}_im"][i]) for k in range(LEADING)
            if f"mu{k}_re" in obs and np.isfinite(obs[f"mu{k}_re"][i])]


def finish_stability(cache: SpectrumCache, branch, labels):
    """After a run: drop eigen_fold zeros that did not converge (a jump of the tracked
    eigenvalue, not a special point), name the branch of every Hopf point, and pair each
    eigen_fold with the nearest located fold (their Re difference is stored)."""
    folds = [sp for sp in branch.special_points if sp.kind == "fold"]
    fold_steps = {f.index for f in folds}
    # an eigen_fold zero that did not converge is a jump of the tracked eigenvalue; one on a
    # step without a fold is a branch point, which the crossing monitor reports already
    jumps = [sp for sp in branch.special_points if sp.kind == "event" and sp.name == "eigen_fold"
             and (not sp.data.get("converged", True) or not fold_steps & {sp.index - 1, sp.index, sp.index + 1})]
    branch.special_points = [sp for sp in branch.special_points if not any(sp is j for j in jumps)]
    branch.statistics["discarded_eigen_events"] = branch.statistics.get("discarded_eigen_events", 0) + len(jumps)
    branch.special_points.sort(key=lambda sp: (sp.index, sp.s))
    for sp in branch.special_points:
        if sp.kind == "hopf" or sp.name == "branch_point":
            sp.data["branch"] = labels[min(max(sp.index, 0), len(labels) - 1)]
        elif sp.name == "eigen_fold" and folds:
            nearest = min(folds, key=lambda f: abs(f.param - sp.param))
            sp.data["fold_re"] = nearest.param
            sp.data["fold_difference"] = abs(nearest.param - sp.param)
