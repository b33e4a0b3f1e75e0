"""bifurc: continuation and bifurcation analysis of flow in a collapsible channel.

    import bifurc
    ch = bifurc.Channel("coarse", c_lambda=100)
    br = ch.branch(re=(400, 440), stability=True)
    br.hopf, br.folds, br.plot()
    bifurc.neutral_curve(br.hopf[0], c_lambda=(80, 120)), bifurc.orbit(br.hopf[0], amplitude=0.05)

The surface (bifurc.api, bifurc.results): Channel (the problem: mesh, model options,
parameters; verbs steady, spectrum, branch, fold_curves, neutral_curves, cycle),
neutral_curve and orbit (from a located Hopf point), load and resume (files), and the
results SteadyState, Spectrum, Point, SteadyBranch, Curve, Curves, Orbit, Cycle, each with
to_json, save, plot (and plot_flow, to_vtk where it holds states).  ParameterError: a bad
argument, named with its range.

The layers, each importing only those below it (tests/test_layout.py):
    bifurc.cli       the command line: options, one module per command
    bifurc.scenes    scene files run as a graph of stored stages
    bifurc.api       the verbs users call (bifurc.loading: load); bifurc.results the
                     objects they get back
    bifurc.*         the analysis: channel (the model on a mesh, steady states), reach (the
                     path to any branch), branches, stability, crossings, resolution, curves,
                     cycles, orbits, orbit_start, accuracy, flow (pictures and VTK of the
                     flow), plotting
    channel          the physics (docs/MODEL.md); continuation, solvers: generic numerics
"""
from .api import Channel, neutral_curve, orbit, resume
from .loading import load
from .params import ParameterError, RunFailed
from .results import Curve, Curves, Cycle, Orbit, Point, SteadyBranch, SteadyState, Spectrum

__all__ = ["Channel", "load", "neutral_curve", "orbit", "resume", "ParameterError", "RunFailed",
           "SteadyState", "Spectrum", "Point", "SteadyBranch", "Curve", "Curves", "Orbit", "Cycle"]
