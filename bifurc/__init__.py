"""bifurc: continuation and bifurcation analysis of flow in a collapsible channel.

The layers, each importing only those below it (tests/test_layout.py):
    bifurc.cli       the command line: options, one module per command
    bifurc.scenes    scene files run as a graph of stored stages
    bifurc.*         the analysis: channel (the model on a mesh, steady states), reach (the
                     path to any branch), branches, stability, crossings, resolution, curves,
                     cycles, orbits, accuracy, flow (pictures and VTK of the flow), plotting
    channel          the physics (docs/MODEL.md); continuation, solvers: generic numerics
"""
