"""bifurc.load: any file bifurc writes, as its result on its own problem (bifurc.results,
docs/api.md "The file format")."""
from __future__ import annotations

import json
import os

from continuation import Branch, SpecialPoint
from solvers.time_result import Statistics

from .api import Channel
from .channel import SteadyPoint, channel_of
from .cycles import cycle_summary
from .orbits import load_orbit_file
from .params import ParameterError
from .results import Curve, Curves, Cycle, Orbit, Point, Result, SteadyBranch, SteadyState, Spectrum, state_of
from .stability import EigenSolve
from .storage import read_npz

__all__ = ["load"]


def load(path) -> Result:
    """The result in `path`: any file bifurc writes (a result's .save, a branch or curve
    checkpoint, the command line's state, orbit, cycle and curves files), rebuilt on its own
    problem (mesh, model options and every parameter)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ParameterError(f"load: no such file {path}")
    if path.endswith(".json"):
        return _curves_file(path)
    if os.path.exists(f"{path}.meta.json"):
        return _cycle_checkpoint(path)
    meta, arrays = read_npz(path)
    if meta is None:
        if {"U", "info"} <= set(arrays):          # a state file of bifurc before RESULT_FORMAT
            info = json.loads(str(arrays["info"]))
            return state_of(channel_of(info, kind=Channel), arrays["U"], info.get("branch", "given"))
        raise ParameterError(f"load: {path} is not a result file of bifurc (no meta entry)")
    kind = meta.get("result") or ("orbit" if str(arrays.get("kind", "")) == "orbit" else None)
    if kind is None and "settings" in meta:
        return _branch_file(path)
    loaders = {"steady": _steady, "spectrum": _spectrum, "point": _point, "orbit": _orbit,
               "cycle": _cycle, "curves": _curves}
    if kind not in loaders:
        raise ParameterError(f"load: {path} holds an unknown result kind {kind!r}")
    return loaders[kind](path, meta, arrays)


def _problem(meta):
    return channel_of(meta, kind=Channel)


def _steady(path, meta, arrays):
    ch = _problem(meta)
    U = arrays["U"]
    point = SteadyPoint(U, ch.par, ch.observables(U), ch.energy(U, ch.par), meta.get("newton") or {},
                        meta.get("timing") or {}, meta.get("branch", "given"))
    return SteadyState(ch, point)


def _spectrum(path, meta, arrays):
    state = _steady(path, meta["state"], arrays)
    solve = EigenSolve(arrays["eigenvalues"], arrays["eigenvectors"], arrays["residuals"], meta["band"],
                       meta["backend"], meta["seconds"], list(arrays["targets"]), meta.get("eigen_solve") or {})
    return Spectrum(state, solve)


def _point(path, meta, arrays):
    ch = _problem(meta)
    data = dict(meta["data"])
    if "eigenvector" in arrays:
        data.update(eigenvector_real=arrays["eigenvector"].real, eigenvector_imag=arrays["eigenvector"].imag)
    kind = meta["type"] if meta["type"] in ("fold", "hopf") else "event"
    special = SpecialPoint(kind, meta["type"], meta["value"], -1, 0.0, meta["observables"],
                           state=arrays.get("U"), data=data)
    return Point(ch, ch.par, special, meta["param"], meta.get("branch"))


def _orbit(path, meta, arrays):
    ch = _problem(meta)
    n = len(arrays["p"])
    if "orbits" not in meta or "wall" not in arrays:
        # the initial states only (U0, T, p of each orbit): enough for their flow and period
        rows = [{"p": float(p), "T": float(T), "multipliers": []} for p, T in zip(arrays["p"], arrays["T"])]
        return Orbit(ch, {**meta, "orbits": rows}, [], list(arrays["U0"]), [])
    out, series, U0s, walls = load_orbit_file(path, n)
    return Orbit(ch, out, series, U0s, walls)


def _cycle(path, meta, arrays):
    ch = _problem(meta)
    series = {k.split(":", 1)[1]: v for k, v in arrays.items() if k.startswith("series:")}
    return Cycle(ch, meta["settings"], {k: v for k, v in meta.items() if k != "settings"}, series,
                 arrays["U"], path)


def _cycle_checkpoint(path):
    with open(f"{path}.meta.json") as f:
        meta = json.load(f)
    ch = _problem(meta)
    _, arrays = read_npz(path)
    series = {k.split(":", 1)[1]: v for k, v in arrays.items() if k.startswith("series:")}
    stats = Statistics(**json.loads(str(arrays["stats"])))
    summary = cycle_summary(meta, series, stats, "checkpoint", stats.wall_seconds, ch)
    return Cycle(ch, meta, summary, series, arrays["Us"][-1], path)


def _branch_file(path):
    data = Branch.load(path)
    meta = data.settings.get("metadata") or {}
    if "params" not in meta:
        raise ParameterError(f"load: {path} is a continuation file without the problem record of bifurc "
                             f"(a curve written before RESULT_FORMAT: load its curves file instead)")
    ch = _problem(meta)
    if meta.get("result") == "curve":
        return Curve(ch, data, meta["type"], path)
    return SteadyBranch(ch.with_parameters(ch.par), data, path)


def _curves(path, meta, arrays):
    folder = os.path.dirname(os.path.abspath(path))
    parts = [Branch.load(os.path.join(folder, name)) for name in meta["parts"]]
    trace = parts.pop(0) if meta["parts"] and meta["parts"][0].endswith("_trace.npz") else None
    ch = _problem(meta)
    return Curves(ch, {"curves": parts, "trace": trace}, meta["curves"][0]["kind"] if meta["curves"] else "hopf",
                  {k: v for k, v in meta.items() if k not in ("parts",)})


def _curves_file(path):
    """A curves file of `bifurc foldcurve` / `neutral` (JSON) with its curves' checkpoints."""
    with open(path) as f:
        summary = json.load(f)
    if "curves" not in summary:
        raise ParameterError(f"load: {path} has no curves in it (an unfinished run? resume it first)")
    args = summary["arguments"]
    c = args.get("c_lambda") or args.get("c_lambda_start")
    ch = Channel(args["mesh"], p_e=args["p_e"], law=args["law"], outlet=args["outlet"],
                 wall_mass=args.get("wall_mass", 0.0), wall_damping=args.get("wall_damping", 0.0),
                 c_lambda=c, outside_range=True)
    files = [os.path.join(os.path.dirname(os.path.abspath(path)), os.path.basename(f)) for f in summary.get("files", [])]
    curves = [Branch.load(f) for f in files if os.path.exists(f)]
    kind = "fold" if summary.get("command") == "foldcurve" else "hopf"
    return Curves(ch, {"curves": curves, "trace": None}, kind, summary)
