"""Results that hold one state: a steady state, its spectrum, a located special point."""
from __future__ import annotations

import os

import numpy as np

from .. import flow, plotting
from ..channel import SteadyPoint, steady_summary
from ..params import check_band, check_nev
from ..problem import ChannelProblem
from ..resolution import check_eigenvalues, check_hopf, check_leading_hopf, nearest_hopf
from ..stability import DEFAULT_BAND, EigenSolve, spectrum
from ..storage import json_ready, write_npz
from .base import Result, StateMixin, figure_path, one_state


class SteadyState(StateMixin, Result):
    """A converged steady state U at par, on its named branch (upper, intermediate, lower)."""

    kind = "steady"

    def __init__(self, channel, point):
        super().__init__(channel, point.par)
        self.U, self.observables, self.energy = point.U, point.observables, point.energy
        self.newton, self.timing, self.branch = point.newton, point.timing, point.branch

    @property
    def re(self):
        return self.par.re

    def describe(self):
        return f"steady state, {self.branch} branch, Re = {self.par.re:g}, " + super().describe()

    def to_json(self):
        return json_ready({**self.header(), **steady_summary(self.channel, self)})

    def save(self, path):
        return write_npz(path, self.to_json(), U=self.U)

    def plot(self, path=None):
        """The wall shape and the wall pressure (bifurc.plotting.plot_steady_states)."""
        return plotting.plot_steady_states(self.channel, [self], figure_path(path))

    def check_hopf_start(self, omega, log=None):
        """The equations' Hopf point of the pair near i omega located on this mesh and on the
        next rung (bifurc.resolution.check_leading_hopf: an orbit start's resolution check)."""
        return check_leading_hopf(self.channel, self.par, self.U, omega, log)

    def spectrum(self, nev=6, band=DEFAULT_BAND, backend="slepc"):
        """The finite eigenvalues nearest the imaginary axis (bifurc.stability.spectrum): at
        least nev per shift over the band 0 <= Im mu <= band[0] (band: (omega_max, targets
        of the strict solve)), the strip |Re mu| <= 0.05 converged to 1e-10."""
        check_band(band)
        check_nev(nev)
        solve = spectrum(ChannelProblem(self.channel, self.par), self.U, self.par.re, nev=nev,
                         band=tuple(band), backend=backend)
        return Spectrum(self, solve)


def state_of(channel, U, branch, newton=None):
    """The SteadyState of a converged state U at channel.par (its observables and energy; no
    Newton)."""
    U = np.asarray(U, dtype=float)
    point = SteadyPoint(U, channel.par, channel.observables(U), channel.energy(U, channel.par),
                        newton or {}, {}, branch)
    return SteadyState(channel, point)


class Spectrum(Result):
    """The finite eigenvalues mu of J phi = mu B phi nearest the axis at a steady state,
    sorted by real part (descending); stable when every Re mu < 0."""

    kind = "spectrum"

    def __init__(self, state, solve: EigenSolve):
        super().__init__(state.channel, state.par)
        self.state, self.solve = state, solve

    @property
    def eigenvalues(self):
        return self.solve.eigenvalues

    @property
    def eigenvectors(self):
        return self.solve.eigenvectors

    @property
    def stable(self):
        return self.solve.stable

    @property
    def unstable_count(self):
        return self.solve.unstable_count

    @property
    def band(self):
        return self.solve.band

    def describe(self):
        mu = self.eigenvalues[0] if len(self.eigenvalues) else complex("nan")
        return (f"{len(self.eigenvalues)} eigenvalues, leading {mu.real:+.6f}{mu.imag:+.6f}i, "
                f"{'stable' if self.stable else f'{self.unstable_count} unstable'}; "
                + self.state.describe())

    def to_json(self):
        s = self.solve
        return json_ready({**self.header(), "eigenvalues": s.as_list(), "unstable_count": s.unstable_count,
                           "stable": s.stable, "band": s.band, "backend": s.backend, "seconds": s.seconds,
                           "branch": self.state.branch, "observables": self.state.observables,
                           "eigen_solve": s.stats})

    def save(self, path):
        s = self.solve
        meta = {**self.to_json(), "state": self.state.to_json()}
        return write_npz(path, meta, U=self.state.U, eigenvalues=s.eigenvalues,
                         eigenvectors=s.eigenvectors, residuals=s.residuals,
                         targets=np.asarray(s.targets, dtype=complex))

    def check_resolution(self, n=4, log=None):
        """The leading n eigenvalues recomputed on the next mesh rung (every count x1.25) from
        this state moved there, with the differences (bifurc.resolution.check_eigenvalues)."""
        return check_eigenvalues(self.channel, self.par, self.state.U, self.eigenvalues, n=n, log=log)

    def nearest_hopf(self, log=None):
        """The Hopf point of the complex pair nearest the axis (Newton on the Hopf system in Re
        from this state) with its normal form, a JSON-ready dict, or {"lost": why}."""
        return nearest_hopf(self.channel, self.par, self.state.U, self.eigenvalues, log=log)

    def mode(self, k=0):
        """(mu_k, phi_k): eigenvalue k (the order of .eigenvalues) and its eigenvector."""
        if not 0 <= k < len(self.eigenvalues):
            raise IndexError(f"mode k must be in [0, {len(self.eigenvalues) - 1}] (got {k})")
        return complex(self.eigenvalues[k]), self.eigenvectors[:, k]

    def plot(self, path=None):
        """The eigenvalues in the complex plane, the strict strip along the axis shaded."""
        fig, ax = plotting.subplots(figsize=(6, 4.5))
        mu, strict = self.eigenvalues, self.solve.strict()
        ax.axvline(0, color="k", lw=0.8)
        strip = self.solve.stats.get("strip")
        if strip:
            ax.axvspan(-strip, strip, color="C0", alpha=0.1, label=f"|Re mu| <= {strip:g} (to 1e-10)")
        ax.plot(mu.real[strict], mu.imag[strict], "o", color="C3", label="eigenvalues")
        ax.plot(mu.real[~strict], mu.imag[~strict], "o", mfc="none", color="C3",
                label="off the strip (sign of Re mu certain)")
        ax.set_xlabel("Re mu (growth rate)")
        ax.set_ylabel("Im mu (frequency)")
        ax.set_title(f"spectrum, Re = {self.par.re:g}, c_lambda = {self.par.c_lambda:g}, "
                     f"{self.state.branch} branch, mesh {self.channel.level}", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        return plotting.finish(fig, figure_path(path))

    def plot_flow(self, path=None, index=0, x_range=flow.DEFAULT_X_RANGE):
        """The real and imaginary parts of mode `index` on the state's geometry."""
        mu, phi = self.mode(0 if index is None else index)
        return flow.plot_flow(self.channel, self.state.U, figure_path(path), mode=phi, x_range=x_range,
                              title=f"mode mu = {mu.real:+.5f}{mu.imag:+.5f}i, Re = {self.par.re:g}")

    def to_vtk(self, path, index=0, frames=24, amplitude=0.02):
        """Mode `index`'s motion over one period on the state (.pvd), or the state moved by the
        mode (.vtu) for a real eigenvalue."""
        mu, phi = self.mode(0 if index is None else index)
        if abs(mu.imag) <= 1e-12:
            return flow.to_vtk(self.channel, self.state.U + flow.mode_state(self.channel, phi, 0.0, amplitude),
                               os.fspath(path))
        return flow.to_vtk(self.channel, self.state.U, os.fspath(path), mode=phi, omega=abs(mu.imag),
                           frames=frames, amplitude=amplitude)


class Point(StateMixin, Result):
    """A located special point of a branch or curve: a fold, a Hopf point or a branch point
    (`type`), at the parameter `param` = `value`, with its state and, for a Hopf point, omega,
    the critical eigenvector and the normal form (l1, criticality)."""

    kind = "point"

    def __init__(self, channel, par, special, param="re", branch=None):
        super().__init__(channel, par.replace(**{param: float(special.param)}))
        self.special, self.param, self.value = special, param, float(special.param)
        self.type = special.kind if special.kind in ("fold", "hopf") else special.name
        self.U, self.data, self.branch = special.state, special.data, branch

    @property
    def re(self):
        return self.par.re

    @property
    def omega(self):
        return abs(self.data["omega"]) if "omega" in self.data else None

    @property
    def l1(self):
        return self.data.get("l1")

    @property
    def criticality(self):
        return self.data.get("criticality")

    @property
    def eigenvector(self):
        """The critical eigenvector (a Hopf point's), or None."""
        if "eigenvector_real" not in self.data:
            return None
        return np.asarray(self.data["eigenvector_real"]) + 1j * np.asarray(self.data["eigenvector_imag"])

    def describe(self):
        text = f"{self.type} at {self.param} = {self.value:.6f}"
        if self.omega is not None:
            text += f", omega = {self.omega:.6f}"
        if self.l1 is not None:
            text += f", l1 = {self.l1:+.4g} ({self.criticality})"
        return text + (f", {self.branch} branch" if self.branch else "") + ", " + super().describe()

    def check_resolution(self, log=None):
        """A Hopf point relocated on the next mesh rung (every count x1.25): a JSON-ready dict
        with the rung, Re and omega there and the differences, or `lost`
        (bifurc.resolution.check_hopf)."""
        if self.type != "hopf":
            raise ValueError(f"check_resolution relocates Hopf points (this is a {self.type})")
        if self.param != "re":
            raise ValueError(f"check_resolution solves the Hopf system in Re (this point is on a trace in {self.param})")
        return check_hopf(self.channel, self.par, self.U, self.value, self.omega, log=log)

    def to_json(self):
        scalars = {k: v for k, v in self.data.items() if not isinstance(v, np.ndarray)}
        return json_ready({**self.header(), "type": self.type, "param": self.param, "value": self.value,
                           "branch": self.branch, "observables": self.special.observables, "data": scalars})

    def save(self, path):
        arrays = {"U": self.U} if self.U is not None else {}
        if self.eigenvector is not None:
            arrays["eigenvector"] = self.eigenvector
        return write_npz(path, self.to_json(), **arrays)

    def plot(self, path=None):
        """The flow at the point; for a Hopf point, its critical mode."""
        if self.eigenvector is not None:
            return flow.plot_flow(self.channel, self.U, figure_path(path), mode=self.eigenvector,
                                  title=self.describe().split(", c_lambda")[0])
        return self.plot_flow(path)

    def to_vtk(self, path, index=None, frames=24, amplitude=0.02):
        """A Hopf point's critical mode over one period (.pvd); else the state (.vtu)."""
        one_state(self, index)
        if self.eigenvector is not None and str(path).endswith(".pvd"):
            return flow.to_vtk(self.channel, self.U, os.fspath(path), mode=self.eigenvector,
                               omega=self.omega, frames=frames, amplitude=amplitude)
        return flow.to_vtk(self.channel, self.U, os.fspath(path))
