"""What a time integration returns (solvers/timestep.py): the cost statistics, the series
recorded at accepted steps, the result, and the failure that carries the run so far."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Statistics:
    steps: int = 0                      # accepted steps
    rejected: int = 0                   # rejected by the local error test
    newton_failures: int = 0            # attempts whose Newton iteration failed -> h/2
    newton_iterations: int = 0
    factorizations: int = 0
    residual_evaluations: int = 0
    jacobian_assemblies: int = 0
    mass_assemblies: int = 0
    iteration_matrix_assemblies: int = 0   # calls of dae.iteration_matrix
    refreshes: dict = field(default_factory=dict)   # reason -> number of matrix refreshes
    assembly_seconds: float = 0.0
    factor_seconds: float = 0.0
    solve_seconds: float = 0.0
    wall_seconds: float = 0.0

    def per_step(self) -> dict:
        """The amortised cost of one accepted step (counts and seconds)."""
        return {k: getattr(self, k) / max(self.steps, 1) for k in (
            "newton_iterations", "factorizations", "residual_evaluations", "assembly_seconds",
            "factor_seconds", "solve_seconds", "wall_seconds")}

    def summary(self) -> str:
        p = self.per_step()
        other = self.wall_seconds - self.assembly_seconds - self.factor_seconds - self.solve_seconds
        return (f"{self.steps} steps ({self.rejected} rejected, {self.newton_failures} Newton failures), "
                f"{p['newton_iterations']:.2f} Newton iterations/step, {self.factorizations} factorisations "
                f"({p['factorizations']:.3f}/step; {self.refreshes}), {self.residual_evaluations} residuals; "
                f"wall {self.wall_seconds:.2f} s = assembly {self.assembly_seconds:.2f} + factor "
                f"{self.factor_seconds:.2f} + solve {self.solve_seconds:.2f} + other {other:.2f}; "
                f"{1e3 * p['wall_seconds']:.2f} ms/step")


class Series:
    """Time series recorded at accepted steps; series["t"] and series[name] are array views of
    growing buffers, so a stop test can read them at every step for free."""

    def __init__(self, columns=None):
        columns = columns or {}
        self._n = len(next(iter(columns.values()))) if columns else 0
        self._cap = max(16, 2 * self._n)
        self._data = {}
        for name, values in columns.items():
            self._column(name)[:self._n] = values

    def _column(self, name):
        if name not in self._data:                # a late column is NaN before it appeared
            self._data[name] = np.full(self._cap, np.nan)
        return self._data[name]

    def append(self, row):
        if self._n == self._cap:
            self._cap *= 2
            for name, buf in self._data.items():
                self._data[name] = np.concatenate([buf, np.full(len(buf), np.nan)])
        for name, value in row.items():
            self._column(name)[self._n] = value
        self._n += 1

    def __getitem__(self, name):
        return self._data[name][:self._n]

    def __len__(self):
        return self._n

    def keys(self):
        return self._data.keys()

    def as_dict(self):
        return {name: self[name].copy() for name in self._data}


@dataclass
class TimeResult:
    times: np.ndarray
    series: dict                        # name -> array at every accepted step ("t" included)
    U: np.ndarray
    Udot: np.ndarray
    t: float
    stats: Statistics
    stop_reason: str                    # "t_end", "n_steps" or the string returned by stop()
    state: dict                         # the checkpoint content: pass as resume= to continue


class StepFailure(RuntimeError):
    """No convergence down to dt_min; .t, .U, .Udot are the last accepted state and .result
    the run so far (the checkpoint file, if any, holds the same state)."""

    def __init__(self, message, result: TimeResult):
        super().__init__(message)
        self.result, self.t, self.U, self.Udot = result, result.t, result.U, result.Udot
