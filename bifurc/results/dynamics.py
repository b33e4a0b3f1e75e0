"""Results in time: periodic orbits and time integrations."""
from __future__ import annotations

import json
import os

import numpy as np

from solvers.orbits import period_map

from .. import flow, plotting
from ..cycles import WALL_SAMPLES
from ..orbits import ChannelOrbitProblem, TRACE_KEYS, save_orbits
from ..storage import json_ready, write_npz
from .base import Result, StateMixin, figure_path


class Orbit(Result):
    """Periodic orbits of one run (a Hopf start's cycles, a family): per orbit a row (Re, T,
    p_mid mean and amplitude, Floquet multipliers, energy averages), its series over one
    period and its initial state.  .floquet, .period, .re: the first orbit's."""

    kind = "orbit"

    def __init__(self, channel, meta, series, U0s, walls):
        super().__init__(channel)
        self.meta, self.series, self.U0s, self.walls = meta, list(series), list(U0s), list(walls)

    @property
    def orbits(self):
        return self.meta["orbits"]

    def _row(self, k):
        if not self.orbits:
            raise ValueError("no orbit converged in this run")
        return self.orbits[k]

    @property
    def floquet(self):
        """The first orbit's Floquet multipliers (modulus descending), complex."""
        return np.array([m["real"] + 1j * m["imag"] for m in self._row(0)["multipliers"]])

    @property
    def period(self):
        return self._row(0)["T"]

    @property
    def re(self):
        return self._row(0)["p"]

    @property
    def stable(self):
        return self._row(0)["stable"]

    @property
    def criticality(self):
        hs = self.meta.get("hopf_start") or {}
        nf = self.meta.get("normal_form") or {}
        return hs.get("criticality") or nf.get("criticality")

    @property
    def U(self):
        return self.U0s[0]

    def describe(self):
        if not self.orbits:
            return "no orbits"
        return (f"{len(self.orbits)} orbits, first at Re = {self.re:.6f}, T = {self.period:.6f}, "
                f"{'stable' if self.stable else 'unstable'}" + (f", {self.criticality}" if self.criticality else "")
                + ", " + super().describe())

    def to_json(self):
        return json_ready({**self.header(), **self.meta})

    def save(self, path):
        return save_orbits(path, self.channel, self.orbits, self.series, self.U0s, self.walls,
                           {**self.meta, **self.header()})

    def arrays(self):
        """The orbit file's arrays (bifurc.orbits.save_orbits), for the figure."""
        k = max(len(r["multipliers"]) for r in self.orbits)
        mu = np.full((len(self.orbits), k), np.nan + 0j)
        for i, r in enumerate(self.orbits):
            mu[i, :len(r["multipliers"])] = [m["real"] + 1j * m["imag"] for m in r["multipliers"]]
        return {"p": np.array([r["p"] for r in self.orbits]), "T": np.array([r["T"] for r in self.orbits]),
                "multipliers": mu, "steady_wall": np.array(self.walls),
                "wall": np.array([[s[f"wall_{j:03d}"] for j in range(WALL_SAMPLES)] for s in self.series]).transpose(0, 2, 1),
                "l": np.linspace(0, self.channel.cmesh.L, WALL_SAMPLES),
                "meta": json.dumps(json_ready(self.to_json())),
                **{k: np.array([s[k] for s in self.series]) for k in TRACE_KEYS}}

    def plot(self, path=None):
        """p_mid over a period, the beam-end pressures, the phase portrait, wall snapshots,
        the multipliers and the family (bifurc.plotting.orbit_figure)."""
        return plotting.plot_orbit(self.arrays(), figure_path(path))

    def _orbit(self, index):
        k = 0 if index is None else int(index)
        if not 0 <= k < len(self.orbits):
            raise ValueError(f"index must be in [0, {len(self.orbits) - 1}] for these orbits (got {index})")
        return k

    def plot_flow(self, path=None, index=0, x_range=flow.DEFAULT_X_RANGE):
        """The flow of orbit `index` at t = 0."""
        index = self._orbit(index)
        row = self.orbits[index]
        return flow.plot_flow(self.channel, self.U0s[index], figure_path(path), x_range=x_range,
                              title=f"orbit {index} at t = 0, Re = {row['p']:.6g}, T = {row['T']:.6g}")

    def to_vtk(self, path, index=0):
        """Orbit `index` over one period (.pvd; recomputed by the period map from its initial
        state), or its initial state (.vtu)."""
        index = self._orbit(index)
        if not str(path).endswith(".pvd"):
            return flow.to_vtk(self.channel, self.U0s[index], os.fspath(path))
        states, times = orbit_period(self.channel, self.par, self.orbits[index], self.U0s[index],
                                     int(self.meta["steps"]))
        return flow.to_vtk(self.channel, states, os.fspath(path), times=times)


def orbit_period(channel, par, row, U0, steps):
    """(states, times) of one period of an orbit row from its initial state (the period map)."""
    p = par.replace(re=float(row["p"]))
    traj = period_map(ChannelOrbitProblem(channel, p), U0, float(row["T"]), float(row["p"]), steps)
    states, times = list(traj.states), list(traj.times)
    traj.release()
    return states, times


class Cycle(StateMixin, Result):
    """A time-stepping run from a perturbed steady state (bifurc.Channel.cycle): its series
    (observables, energy rates, wall samples per step), the summary (saturated limit cycle
    or decay, period, amplitude, energy averages) and the last state."""

    kind = "cycle"

    def __init__(self, channel, meta, summary, series, U, path=None):
        super().__init__(channel)
        self.meta, self.summary, self.series, self.U = meta, summary, series, U
        self.path = None if path is None else os.fspath(path)

    @property
    def state(self):
        return self.summary["state"]

    @property
    def period(self):
        return self.summary["period"]

    @property
    def amplitude(self):
        return self.summary["amplitude_p_mid"]

    def describe(self):
        s = self.summary
        text = f"{s['state']} after {s['steps']} steps"
        if s.get("period"):
            text += f", T = {s['period']:.5f}, amplitude of p_mid {s['amplitude_p_mid']:.4e}"
        return text + ", " + super().describe()

    def to_json(self):
        return json_ready({**self.header(), **self.summary})

    def save(self, path):
        return write_npz(path, {**self.to_json(), "settings": self.meta}, U=self.U,
                         **{f"series:{k}": np.asarray(v) for k, v in self.series.items()})

    def plot(self, path=None):
        """Time traces, the phase portrait and wall snapshots (bifurc.plotting.plot_cycle)."""
        return plotting.plot_cycle({k: np.asarray(v) for k, v in self.series.items()}, self.meta,
                                   figure_path(path))
