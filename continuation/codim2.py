"""Codimension-2 points as events on fold and Hopf curves, and the curve drivers.

Test functions (zeros located by the engine's regula falsi on arclength, each trial point
corrected back onto the curve):

  on a fold curve (FoldCurveProblem, unit null vectors v, w oriented along the borders)
    cusp        a = w^T J_u[v] v / 2, the fold's quadratic coefficient
    bt          w^T B v: the zero eigenvalue becomes double (Bogdanov-Takens)
    zero_hopf   sign(prod (l_i + l_j)) * min |l_i + l_j| over pairs of the eigenvalues of
                (J, B) other than the zero one: vanishes where a pair +-i omega crosses
                (a real pair +-k gives a neutral saddle; located points are classified)
  on a Hopf curve (HopfCurveProblem)
    bt          omega (the frequency vanishes where the curve ends on a fold curve)
    zero_hopf   sign(prod l_i) * min |l_i| over the eigenvalues other than +-i omega: a real
                eigenvalue through 0
  on both
    turning_p1, turning_p2   the p1 and p2 components of the curve's tangent

The zero-Hopf tests need eigenvalues: `spectrum(J, B) -> array`; the default is a dense
generalized eigensolve (all finite eigenvalues), used for n <= DENSE_SPECTRUM_MAX only
(larger problems get no zero-Hopf test unless a spectrum is given); spectrum=False switches
the test off. A partial spectrum (eigenvalues near targets only, e.g. shift-invert) says so
with the attribute `near_axis = True`; it is then called as spectrum(J, B, omega, factorize)
(omega: the current Hopf frequency, 0 on a fold curve; factorize: the curve's counted LU),
and the Hopf test uses the signed real eigenvalue nearest 0 instead of the sign of the
product of all eigenvalues (which a subset cannot give: a stable real eigenvalue entering
or leaving the subset would flip it). Such a test can also change sign by a jump (the
nearest real eigenvalue changing from -a to about +a); a located point where the test is
not small is renamed kind "zero_hopf_jump" (not a codimension-2 point).
"""
from __future__ import annotations

import os

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from .branch import Branch
from .engine import continuation
from .events import BoundEvent, Event
from .foldcurve import FoldCurveProblem
from .hopfcurve import HopfCurveProblem
from .parameters import ContinuationParameters

__all__ = ["fold_curve", "hopf_curve", "fold_curve_events", "hopf_curve_events",
           "dense_spectrum", "saved_curve", "DENSE_SPECTRUM_MAX"]

DENSE_SPECTRUM_MAX = 400
_INFINITE = 1e12          # |eigenvalue| above this: an infinite eigenvalue of a singular B


def dense_spectrum(J, B=None):
    """All finite eigenvalues of J v = l B v (dense; small problems only)."""
    Jd = J.toarray() if sp.issparse(J) else np.asarray(J)
    if B is None:
        return la.eigvals(Jd)
    Bd = B.toarray() if sp.issparse(B) else np.asarray(B)
    alpha, beta = la.eigvals(Jd, Bd, homogeneous_eigvals=True)
    finite = np.abs(beta) > np.abs(alpha) / _INFINITE
    return alpha[finite] / beta[finite]


def _signed_min(values):
    """sign(prod values) * min |values| for a conjugation-closed set: continuous, zero
    exactly where a value is."""
    values = np.asarray(values, dtype=complex)
    if values.size == 0:
        return 1.0
    magnitudes = np.abs(values)
    if np.min(magnitudes) == 0.0:
        return 0.0
    sign = np.real(np.prod(values / magnitudes))
    return float(np.sign(sign) * np.min(magnitudes))


def _pair_sums(eigenvalues):
    i, j = np.triu_indices(eigenvalues.size, k=1)
    return eigenvalues[i] + eigenvalues[j]


def fold_zero_hopf_test(eigenvalues):
    """Test function of a fold curve: pairs summing to zero, the zero eigenvalue excluded."""
    rest = np.delete(eigenvalues, np.argmin(np.abs(eigenvalues)))
    return _signed_min(_pair_sums(rest))


PAIR_RTOL = 1e-3          # an eigenvalue within PAIR_RTOL max(1, omega) of +-i omega is the Hopf pair
REAL_RTOL = 1e-6          # |Im l| <= REAL_RTOL max(1, |l|): a real eigenvalue (as solvers.eigen merges)


def _without_pair(eigenvalues, omega):
    """The eigenvalues with the Hopf pair +-i omega removed: each of the two only if present
    (a partial spectrum may lack it; removing the nearest eigenvalue regardless would remove
    another one, possibly the real one the test is after)."""
    rest = np.asarray(eigenvalues, dtype=complex)
    for target in (1j * omega, -1j * omega):
        if rest.size:
            k = int(np.argmin(np.abs(rest - target)))
            if abs(rest[k] - target) <= PAIR_RTOL * max(1.0, abs(omega)):
                rest = np.delete(rest, k)
    return rest


def hopf_zero_hopf_test(eigenvalues, omega, complete=True):
    """Test function of a Hopf curve: a real eigenvalue through 0, +-i omega excluded.
    complete (all finite eigenvalues): sign(prod l_i) min |l_i|; otherwise (a subset near
    the axis) the real eigenvalue nearest 0, signed (the subset's largest |l| with + sign
    when it has no real one)."""
    rest = _without_pair(eigenvalues, omega)
    if complete:
        return _signed_min(rest)
    real = rest[np.abs(rest.imag) <= REAL_RTOL * np.maximum(1.0, np.abs(rest))].real
    if real.size == 0:
        return float(np.max(np.abs(rest), initial=1.0))
    return float(real[np.argmin(np.abs(real))])


def _event(kind, name, g, tolerance=None):
    event = Event(name, g, tolerance)
    event.kind = kind
    return event


def _spectrum_for(curve, spectrum):
    if spectrum is False:
        return None
    if spectrum is not None:
        return spectrum
    return dense_spectrum if curve.n <= DENSE_SPECTRUM_MAX else None


def _eigenvalues(spectrum, curve, x, p2, omega=0.0):
    """The spectrum's eigenvalues of the pencil (J, B) at the curve point (x, p2)."""
    J, B = curve.matrices(x, p2)
    if getattr(spectrum, "near_axis", False):
        return np.asarray(spectrum(J, B, abs(omega), curve.factorize))
    return np.asarray(spectrum(J, B))


def _hopf_test(spectrum, curve, x, p2):
    omega = x[curve.n + 1]
    return hopf_zero_hopf_test(_eigenvalues(spectrum, curve, x, p2, omega), abs(omega),
                               complete=not getattr(spectrum, "near_axis", False))


def fold_curve_events(curve: FoldCurveProblem, spectrum=None, tolerance=None):
    """cusp, bt (if the problem has a mass), zero_hopf (if a spectrum is available) and the
    turning points of a fold curve."""
    n = curve.n
    events = [_event("cusp", "cusp", lambda x, p2, t: curve.quadratic_coefficient(x, p2), tolerance)]
    if curve.base.has_mass:
        events.append(_event("bt", "bt", lambda x, p2, t: curve.jordan_coefficient(x, p2), tolerance))
    spectrum = _spectrum_for(curve, spectrum)
    if spectrum is not None:
        events.append(_event("zero_hopf", "zero_hopf", lambda x, p2, t: fold_zero_hopf_test(
            _eigenvalues(spectrum, curve, x, p2)), tolerance))
    events += [_event("turning_point", "turning_p1", lambda x, p2, t: t.u[n], tolerance),
               _event("turning_point", "turning_p2", lambda x, p2, t: t.p, tolerance)]
    return events


def hopf_curve_events(curve: HopfCurveProblem, spectrum=None, tolerance=None):
    """bt (omega -> 0), bautin (l1 through 0, if curve.lyapunov), zero_hopf (if a spectrum
    is available) and the turning points of a Hopf curve."""
    n = curve.n
    events = [_event("bt", "bt", lambda x, p2, t: x[n + 1], tolerance)]
    if curve.lyapunov:
        # generalised Hopf: the first Lyapunov coefficient changes sign (the criticality)
        events.append(_event("bautin", "bautin", lambda x, p2, t: curve.normal_form(x, p2).l1,
                             tolerance))
    spectrum = _spectrum_for(curve, spectrum)
    if spectrum is not None:
        events.append(_event("zero_hopf", "zero_hopf",
                             lambda x, p2, t: _hopf_test(spectrum, curve, x, p2), tolerance))
    events += [_event("turning_point", "turning_p1", lambda x, p2, t: t.u[n], tolerance),
               _event("turning_point", "turning_p2", lambda x, p2, t: t.p, tolerance)]
    return events


class StopPast(BoundEvent):
    """Ends a curve just past the first zero of another event's test function: a bound on
    -s0 g / |g0| (s0, g0: sign and value at the first evaluation) at STOP_MARGIN, so the zero
    itself is located and kept as a special point before the run stops (the engine keeps
    only events located before the bound)."""

    STOP_MARGIN = 1e-2

    def __init__(self, event):
        self.event, self.first = event, None
        super().__init__(f"stop_past_{event.name}", lambda u, p: 0.0, 0.0, True)
        self.g = self._g

    def _g(self, u, p, tangent):
        g = float(self.event(u, p, tangent))
        if self.first is None:
            self.first = g if g != 0.0 else 1.0
        return -g / abs(self.first) * np.sign(self.first) - self.STOP_MARGIN


def _stops(events, kinds):
    unknown = set(kinds) - {e.kind for e in events}
    if unknown:
        raise ValueError(f"stop_after names kinds without an event: {sorted(unknown)}; "
                         f"allowed {sorted({e.kind for e in events})}")
    return [StopPast(e) for e in events if e.kind in set(kinds)]


def borders_path(save_path):
    """Side file of a saved curve: the bordering vectors b, c of its bordered matrix M (a
    resumed run continues with the same borders, so it repeats the uninterrupted one)."""
    stem = save_path[:-4] if str(save_path).endswith(".npz") else str(save_path)
    return f"{stem}.borders.npz"


def _save_borders(curve, path, index, p2, lu):
    """b, c as updated at accepted point `index` (at p2): the borders of point index + 1;
    lu: the curve's LU factorisations so far. Written to a temporary file and renamed, so a
    kill leaves the previous record whole."""
    tmp = path + ".tmp.npz"
    np.savez(tmp, b=curve.b, c=curve.c, index=index, p=p2, lu=lu)
    os.replace(tmp, path)


def saved_curve(path):
    """A saved curve (finished or interrupted) as a Branch, with statistics
    "lu_factorizations" (an interrupted file keeps its count in the side file)."""
    branch = Branch.load(path)
    branch.statistics.setdefault("lu_factorizations", _saved_lu(borders_path(os.fspath(path))))
    return branch


def _saved_lu(path):
    if path is None or not os.path.exists(path):
        return 0
    with np.load(path) as data:
        return int(data["lu"]) if "lu" in data else 0


def _restore_borders(curve, branch, path):
    """Set the borders a resumed curve needs at its last point K: those updated at K if the
    side file has them; the ones used for K (updated at K - 1, or the construction's for
    K = 1) updated again at K otherwise. Returns how (kept in the branch statistics)."""
    K = len(branch) - 1
    x, p2 = np.asarray(branch.resume["u"]), float(branch.resume["p"])
    record = None
    if path is not None and os.path.exists(path):
        with np.load(path) as data:
            record = {k: data[k] for k in ("b", "c", "index", "p")}
    if K == 0:
        return "construction borders (no point after the first)"
    if record is not None and int(record["index"]) in (K, K - 1):
        curve.restore_borders(record["b"], record["c"])
        how = "borders of the last point restored"
        if int(record["index"]) == K - 1:
            curve.update_borders(x, p2)
            how = "borders of the point before the last restored and updated at the last"
    else:
        curve.update_borders(x, p2)
        how = "construction borders updated at the last point" if K == 1 else (
            f"borders record missing or of another point (K = {K}): updated at K, the run "
            "may differ from an uninterrupted one by rounding")
    curve.prepare_resume(x, p2)
    return how


def _run(curve, x0, p2, params, events, callback, metadata, resume=None):
    if resume is None or params is not None:
        params = (params or ContinuationParameters()).replace(detect_folds=False)
    start = curve.lu_count
    save_path = params.save_path if params is not None else None
    if save_path is None and resume is not None:     # the engine saves to the resumed file
        save_path = os.fspath(resume)
    side = borders_path(save_path) if save_path else None

    def on_point(branch):
        # new borders from the accepted point: keeps M well conditioned along the curve
        curve.update_borders(branch.resume["u"], branch.resume["p"])
        if side is not None:
            _save_borders(curve, side, len(branch) - 1, float(branch.resume["p"]),
                          before + curve.lu_count - start)
        if callback is not None:
            callback(branch)
    restored, before = None, 0
    if resume is not None:          # a saved curve (x0, p2: its last point) goes on
        saved = Branch.load(resume)
        # LUs before the kill: a finished file has them, an interrupted one the side file
        before = saved.statistics.get("lu_factorizations", _saved_lu(side))
        restored = _restore_borders(curve, saved, side)
        branch = continuation(curve, params=params, events=events, resume=resume,
                              callback=on_point)
        params = ContinuationParameters.from_dict(branch.settings["parameters"])
    else:
        branch = continuation(curve, x0, p2, params, events, callback=on_point, metadata=metadata)
    branch.statistics["lu_factorizations"] = before + curve.lu_count - start
    if restored is not None:
        branch.statistics["resumed_borders"] = restored
    for special in branch.special_points:
        special.observables.setdefault("p2", special.param)
    if params.save_path:
        branch.save(params.save_path)
    return branch


def fold_curve(problem, u, p1, p2, params=None, null_vector=None, adjoint_vector=None,
               p1_weight=1.0, state_weight=1.0, events=None, spectrum=None, callback=None,
               metadata=None, resume=None, stop_after=()):
    """Continue the fold through (u, p1) at p2 (a fold in p1) in (p1, p2).

    params: ContinuationParameters for p2 (ds, bounds p_min/p_max on p2, max_steps; bounds
    on p1 via observable_bounds={"p1": (lo, hi)}); detect_folds is switched off (turning
    points are events). p1_weight, state_weight: arclength weights (FoldCurveProblem). events: None for fold_curve_events. Returns (branch, curve): the
    Branch has p = p2 and observables p1, g (plus the problem's); special points of kind
    cusp, bt, zero_hopf/neutral_saddle, turning_point; statistics["lu_factorizations"].
    resume: path of a curve saved by an earlier run (u, p1, p2 then its last point); its
    borders come back from the side file borders_path(save_path), written after each point.
    stop_after: event kinds (e.g. ("cusp",)) whose first zero ends the run (StopPast).
    """
    curve = FoldCurveProblem(problem, u, p1, p2, null_vector, adjoint_vector, p1_weight,
                             state_weight)
    events = fold_curve_events(curve, spectrum) if events is None else list(events)
    events += _stops(events, stop_after)
    branch = _run(curve, curve.x0(u, p1), p2, params, events, callback, metadata, resume)
    _classify(branch, curve, spectrum, fold=True)
    return branch, curve


def hopf_curve(problem, u, p1, p2, omega, params=None, eigenvector=None,
               adjoint_eigenvector=None, p1_weight=1.0, omega_weight=1.0, state_weight=1.0,
               events=None, spectrum=None, callback=None, metadata=None, resume=None,
               stop_after=(), lyapunov=False):
    """Continue the Hopf point (u, p1, omega) at p2 in (p1, p2); see fold_curve. The Branch
    has observables p1 and omega (and l1 with lyapunov=True); special points bt, bautin
    (with lyapunov), zero_hopf (data real_eigenvalue: the test at the point; zero_hopf_jump
    where a partial spectrum's test jumped through 0), turning_point."""
    curve = HopfCurveProblem(problem, u, p1, p2, omega, eigenvector, adjoint_eigenvector,
                             p1_weight, omega_weight, state_weight, lyapunov=lyapunov)
    events = hopf_curve_events(curve, spectrum) if events is None else list(events)
    events += _stops(events, stop_after)
    branch = _run(curve, curve.x0(u, p1, omega), p2, params, events, callback, metadata, resume)
    _classify(branch, curve, spectrum, fold=False)
    return branch, curve


JUMP_RTOL = 1e-6          # a located Hopf-curve zero-Hopf test above this (x max(1, omega)): a jump


def _classify(branch, curve, spectrum, fold):
    """Zero-Hopf points on a fold curve: a vanishing sum of a real pair is a neutral saddle;
    store the frequency of a genuine one. On a Hopf curve: keep the real eigenvalue at the
    point (data "real_eigenvalue"); a test not small there was a jump (kind zero_hopf_jump)."""
    spectrum = _spectrum_for(curve, spectrum)
    for special in branch.special_points:
        if special.kind != "zero_hopf" or special.state is None or spectrum is None:
            continue
        omega = 0.0 if fold else abs(special.state[curve.n + 1])
        eigenvalues = _eigenvalues(spectrum, curve, special.state, special.param, omega)
        if not fold:
            g = hopf_zero_hopf_test(eigenvalues, omega,
                                    complete=not getattr(spectrum, "near_axis", False))
            special.data["real_eigenvalue"] = g
            if abs(g) > JUMP_RTOL * max(1.0, omega):
                special.kind = special.name = "zero_hopf_jump"
        if fold:
            rest = np.delete(eigenvalues, np.argmin(np.abs(eigenvalues)))
            sums = _pair_sums(rest)
            i, j = np.triu_indices(rest.size, k=1)
            k = int(np.argmin(np.abs(sums)))
            pair = rest[[i[k], j[k]]]
            if np.min(np.abs(pair.imag)) <= 1e-8 * max(1.0, np.max(np.abs(pair))):
                special.kind = special.name = "neutral_saddle"
            else:
                special.data["omega"] = float(np.max(np.abs(pair.imag)))
        special.data["eigenvalues_near_axis"] = eigenvalues[np.argsort(np.abs(eigenvalues.real))][:6]
