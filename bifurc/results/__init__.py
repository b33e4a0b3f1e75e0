"""The results of bifurc, one kind of object: steady states, spectra, special points,
branches, curves, orbits and cycles.

Every result knows the problem it belongs to (its `channel`: mesh, model options and the
parameter record `par`) and has
    .to_json()    the JSON view (a dict of plain values; the command line's --json writes it)
    .save(path)   one .npz file, read back by bifurc.load (bifurc.api)
    .plot(path=None)  its figure (returned; written to `path` when given)
State-bearing results (a steady state, a spectrum's modes, a special point, a branch's
stored points, a curve's points, an orbit, a cycle's last state) also have
    .plot_flow(path=None, index=None)  streamlines and pressure on the deformed mesh
    .to_vtk(path, index=None)          the fields for ParaView (.vtu; .pvd for a time series)
(bifurc.flow), `index` choosing the point, mode or orbit where the result holds several.

The file format: an .npz whose JSON entry "meta" names the result ("result": its kind,
"format": RESULT_FORMAT) and carries the problem record ("channel": the mesh and model
spec, "params": every parameter, c_kappa as given), so that a loaded result rebuilds exactly
its own problem.  Branches and curves are continuation.Branch files (the checkpoint format
of every continuation run), with the same record in their metadata; a set of curves is a
small index file beside its curves' files.
"""
from .base import RESULT_FORMAT, Result, StateMixin, header
from .branches import Curve, Curves, SteadyBranch
from .dynamics import Cycle, Orbit, orbit_period
from .states import Point, Spectrum, SteadyState, state_of

__all__ = ["Result", "StateMixin", "SteadyState", "Spectrum", "Point", "SteadyBranch", "Curve", "Curves",
           "Orbit", "Cycle", "RESULT_FORMAT", "header", "state_of", "orbit_period"]
