"""What every result shares (bifurc.results): its problem, its file header, its pictures."""
from __future__ import annotations

import os

from .. import flow
from ..storage import json_ready

RESULT_FORMAT = 1


def header(kind, channel, par):
    """The JSON header of every result file: its kind and its problem record."""
    return {"result": kind, "format": RESULT_FORMAT, "channel": dict(channel.spec),
            "params": channel.params_info(par), "mesh": channel.mesh_info()}


def figure_path(path):
    """A figure's file path as a string, or None (return the figure)."""
    return None if path is None else os.fspath(path)


class Result:
    """What every result shares: its problem (channel, par), files and pictures."""

    kind = "result"

    def __init__(self, channel, par=None):
        self.channel = channel
        self.par = channel.par if par is None else par

    def header(self):
        return header(self.kind, self.channel, self.par)

    def to_json(self):
        return json_ready(self.header())

    def save(self, path):
        raise NotImplementedError

    def plot(self, path=None):
        raise NotImplementedError

    def __repr__(self):
        return f"<{type(self).__name__}: {self.describe()}>"

    def describe(self):
        return f"c_lambda = {self.par.c_lambda:g}, mesh {self.channel.level}"


def one_state(result, index):
    if index is not None:
        raise ValueError(f"a {result.kind} holds one state: index must be None (got {index!r})")


class StateMixin:
    """plot_flow and to_vtk of a result with one state, `self.U`."""

    def plot_flow(self, path=None, index=None, x_range=flow.DEFAULT_X_RANGE):
        """Streamlines and pressure contours on the deformed mesh (bifurc.flow.plot_flow)."""
        one_state(self, index)
        return flow.plot_flow(self.channel, self.U, figure_path(path), x_range=x_range,
                              title=self.describe().split(", c_lambda")[0] + f", c_lambda = {self.par.c_lambda:g}")

    def to_vtk(self, path, index=None):
        """The state's fields for ParaView (.vtu)."""
        one_state(self, index)
        return flow.to_vtk(self.channel, self.U, os.fspath(path))
