"""Damped Newton iteration with an affine-covariant step control and a readable history.

A failed solve raises NewtonError carrying the full iteration history (residual norms by
block: momentum, no-slip, continuity, beam), so the user sees where and how it failed.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .linear import factorize as default_factorize

ROW_FLOOR = 1e-16     # row-scaled convergence test: |R_i| <= max(tol, ROW_FLOOR sum_j |J_ij|)


@dataclass
class NewtonResult:
    x: np.ndarray
    converged: bool
    iterations: int
    residual: float                      # max-norm of the final residual
    history: list = field(default_factory=list)
    message: str = ""
    assembly_seconds: float = 0.0
    factor_seconds: float = 0.0
    solve_seconds: float = 0.0
    factorization: object = None         # factorisation of the last Jacobian (for reuse)
    noise: float = 0.0                   # stall_tol: the steps' floor at which it stopped

    def table(self):
        """The iteration history as text."""
        if not self.history:
            return "(no iterations)"
        names = list(self.history[0]["blocks"])
        head = f"{'it':>3} {'|R|max':>10} " + " ".join(f"{n:>11}" for n in names) + f" {'|dx|max':>10} {'step':>6}"
        rows = [head]
        for h in self.history:
            rows.append(f"{h['iteration']:>3} {h['residual']:10.3e} "
                        + " ".join(f"{h['blocks'][n]:11.3e}" for n in names)
                        + f" {h.get('dx', float('nan')):10.3e} {h.get('step', float('nan')):6.3f}")
        return "\n".join(rows)


class NewtonError(RuntimeError):
    def __init__(self, message, result: NewtonResult):
        super().__init__(f"{message}\n{result.table()}")
        self.result = result


def _block_norms(R, blocks):
    if not blocks:
        return {"all": float(np.max(np.abs(R)))}
    return {k: float(np.max(np.abs(R[v]))) if len(v) else 0.0 for k, v in blocks.items()}


def newton(residual, jacobian, x0, *, tol=1e-9, max_iterations=25, blocks=None,
           factorize=default_factorize, line_search=True, min_step=1 / 64, step_tol=1e-12,
           raise_on_failure=True, callback=None, row_scaled=False, stall_tol=None):
    """Solve residual(x) = 0 from x0.

    tol: convergence when max|R| <= tol (absolute; the residual rows are the discrete
    weak-form equations).  row_scaled=True tests |R_i| <= max(tol, ROW_FLOOR sum_j |J_ij|)
    instead (row sums of the last Jacobian): rows whose coefficients are huge, such as the
    beam rows at c_lambda = 1e12 (5e13 per unit displacement), cannot be evaluated more
    accurately than about 2e-18 times their row sum (measured on the channel), far above any
    absolute tol; ROW_FLOOR = 1e-16 sits 50 times above that floor, and below tol for every
    row with coefficients under tol / 1e-16 (all rows at the reference parameters).  The
    history still shows the unscaled norms.  Also converged when the Newton step is below step_tol (1 + max|x|):
    the residual has then reached its round-off floor.  blocks: name -> row indices for the history table.
    stall_tol: also converged when max|R| <= stall_tol and a step is not below half the
    smallest one before it, that one below 1e-6 (1 + max|x|): the steps have stopped
    contracting, and the iteration only moves x within the noise of its solves (the Hopf
    system at 446 240 unknowns: steps 0.11, 7e-5, 2e-7, 1.1e-8, then 1.4e-8, 3.4e-9, 1.7e-8,
    ... with max|R| ~ 2e-13 throughout).  res.noise is then the larger of the two steps.

    Step control (line_search=True): halve the step t (down to min_step) until the natural
    monotonicity test of Deuflhard holds, |dxb|_2 <= (1 - t/4) |dx|_2 with the simplified
    Newton correction dxb = -J(x)^-1 R(x + t dx) (one more solve with the same LU). It is
    invariant under scaling of the equations, unlike a decrease of |R|_2: with the fluid,
    no-slip and beam rows of the channel on different scales, that test refused the full
    step where plain Newton converges in 3-9 iterations (coarse, c_lambda 1600, from the
    upper state at Re 202.0 or 192.21 to Re 202.2; found by the pyoomph cross-check) and then
    crept at t = 1/64 with a growing residual.
    """
    x = np.array(x0, dtype=float, copy=True)
    res = NewtonResult(x=x, converged=False, iterations=0, residual=np.inf)
    t = time.perf_counter()
    R = residual(x)
    res.assembly_seconds += time.perf_counter() - t
    scale = 1.0                                       # row scales of the last Jacobian
    for it in range(max_iterations + 1):
        rmax = float(np.max(np.abs(R)))
        rtest = float(np.max(np.abs(R) / scale))
        entry = {"iteration": it, "residual": rmax, "blocks": _block_norms(R, blocks)}
        res.history.append(entry)
        res.residual, res.iterations = rmax, it
        if callback:
            callback(entry)
        if not np.isfinite(rmax):
            res.message = "residual is not finite"
            break
        if rtest <= tol:
            res.converged = True
            break
        if it == max_iterations:
            res.message = f"no convergence in {max_iterations} iterations"
            break
        t = time.perf_counter()
        J = jacobian(x)
        res.assembly_seconds += time.perf_counter() - t
        if row_scaled:
            scale = np.maximum(1.0, ROW_FLOOR / tol * np.asarray(abs(J).sum(axis=1)).ravel())
        t = time.perf_counter()
        lu = res.factorization = None      # the last LU goes before the next is made (peak memory)
        try:
            lu = factorize(J)
        except Exception as exc:                      # singular Jacobian
            res.message = f"factorisation failed: {exc}"
            break
        res.factorization = lu
        res.factor_seconds += time.perf_counter() - t
        t = time.perf_counter()
        dx = -lu.solve(R)
        res.solve_seconds += time.perf_counter() - t
        step, size = 1.0, np.linalg.norm(dx)
        while True:
            t = time.perf_counter()
            x_new = x + step * dx
            R_new = residual(x_new)
            res.assembly_seconds += time.perf_counter() - t
            if not line_search:
                break
            if np.all(np.isfinite(R_new)):
                t = time.perf_counter()
                simplified = np.linalg.norm(lu.solve(R_new))
                res.solve_seconds += time.perf_counter() - t
                if simplified <= (1 - step / 4) * size:
                    break
            if step / 2 < min_step:
                break                                 # take the smallest step anyway
            step /= 2
        dxmax = float(np.max(np.abs(dx)))
        entry["dx"], entry["step"] = dxmax, step
        # a Newton step at round-off level: the residual is at its floor, whatever the
        # line search made of it
        small_step = dxmax <= step_tol * (1 + np.max(np.abs(x)))
        steps = [h["dx"] for h in res.history if "dx" in h]
        stalled = (stall_tol is not None and len(steps) >= 2 and steps[-1] > min(steps[:-1]) / 2
                   and min(steps[:-1]) <= 1e-6 * (1 + np.max(np.abs(x)))
                   and float(np.max(np.abs(R_new))) <= stall_tol)
        x, R = x_new, R_new
        res.x = x
        if stalled:
            res.noise = max(steps[-1], min(steps[:-1]))
        if small_step or stalled or (row_scaled and float(np.max(np.abs(R) / scale)) <= tol):
            rmax = float(np.max(np.abs(R)))
            res.history.append({"iteration": it + 1, "residual": rmax, "blocks": _block_norms(R, blocks)})
            res.converged, res.iterations, res.residual = True, it + 1, rmax
            break
    res.x = x
    if not res.converged and raise_on_failure:
        raise NewtonError(f"Newton failed: {res.message}", res)
    return res
