"""`bifurc plot FILE`: the figure of a branch, cycle, orbit or curves file; with --flow the
flow itself (streamlines and pressure on the deformed mesh) of a state the file holds, and
with --vtk the same fields for ParaView (bifurc.flow)."""
from __future__ import annotations

import os

from ..loading import load
from ..flow import DEFAULT_X_RANGE
from ..params import ParameterError
from ..reporting import first_line, note
from ..results import Cycle, Orbit, Point, Spectrum, SteadyState


def add_commands(sub):
    p = sub.add_parser("plot", help="figure of a branch, cycle, orbit or curves file; --flow: the "
                       "flow of a state it holds")
    p.add_argument("file", help="a file of `bifurc branch` (bifurcation diagram), `cycle`, `orbit` "
                   "or `foldcurve`/`neutral` (the Re-c_lambda plane); with --flow also a state file "
                   "of `bifurc steady --out`")
    p.add_argument("--out", metavar="PNG", help="figure path (default: FILE with .png, or "
                   "FILE_flow.png with --flow)")
    p.add_argument("--flow", action="store_true", help="streamlines and pressure contours on the "
                   "deformed mesh of a state of FILE: a branch point's stored state, an orbit's "
                   "initial state, a cycle's last state, a state file")
    p.add_argument("--index", type=int, metavar="K", help="with --flow: branch point K (default: "
                   "the last with a stored state) or orbit K (default 0)")
    p.add_argument("--x-range", default=f"{DEFAULT_X_RANGE[0]:g},{DEFAULT_X_RANGE[1]:g}",
                   metavar="X0,X1", help="with --flow: the part of the channel drawn (default "
                   f"{DEFAULT_X_RANGE[0]:g},{DEFAULT_X_RANGE[1]:g}: the beam at 0 <= x <= 5 and after)")
    p.add_argument("--vtk", metavar="FILE", help="with --flow: also write the fields for ParaView: "
                   "FILE.vtu (one state) or FILE.pvd (an orbit over its period, recomputed from "
                   "its initial state)")
    p.set_defaults(run=run_plot)


def _x_range(text):
    try:
        x0, x1 = (float(v) for v in str(text).split(","))
    except ValueError:
        x0 = x1 = None
    if x0 is None or not x0 < x1:
        raise ParameterError(f"x-range must be X0,X1 with X0 < X1 (got {text!r})")
    return x0, x1


def run_plot(args):
    if not os.path.isfile(args.file):
        raise ParameterError(f"plot: no such file {args.file}")
    if not args.flow:
        for option in ("index", "vtk"):
            if getattr(args, option) is not None:
                raise ParameterError(f"--{option} needs --flow")
    x_range = _x_range(args.x_range)
    if args.vtk and not args.vtk.endswith((".vtu", ".pvd")):
        raise ParameterError(f"vtk must be a .vtu (one state) or .pvd (a time series) file (got {args.vtk!r})")
    try:
        result = load(args.file)
    except ParameterError as err:
        raise ParameterError(f"plot: {first_line(err)}") from None
    except Exception as err:        # not a file of bifurc, unreadable
        why = "not a numpy .npz file" if "pickled" in str(err) else first_line(err)[:160]
        raise ParameterError(f"plot: cannot read {args.file} (a file of bifurc is needed: a branch, "
                             f"curves, orbit, cycle or state file): {type(err).__name__}: {why}") from None
    if not args.flow:
        out = args.out or os.path.splitext(args.file)[0] + ".png"
        try:
            path = result.plot(out)
        except Exception as err:        # a bad --out, a result without points
            raise ParameterError(f"plot: cannot plot {args.file}: {type(err).__name__}: "
                                 f"{first_line(err)[:160]}") from None
        print(f"wrote {path}")
        return 0
    if not hasattr(result, "plot_flow"):
        raise ParameterError(f"plot --flow: {args.file} holds no state ({result.kind}: {result.describe()})")
    single = isinstance(result, (SteadyState, Cycle, Point))
    if single and args.index is not None:
        raise ParameterError(f"plot --flow: {args.file} holds one state ({result.describe()}): no --index")
    if args.vtk and args.vtk.endswith(".pvd") and not isinstance(result, (Orbit, Point, Spectrum)):
        raise ParameterError(f"{args.file} holds one state at a time ({result.describe()}): write it as .vtu")
    out = args.out or os.path.splitext(args.file)[0] + "_flow.png"
    try:
        result.plot_flow(out, index=args.index, x_range=x_range)
    except (ValueError, IndexError) as err:
        raise ParameterError(f"plot --flow: {first_line(err)}") from None
    print(f"wrote {out}")
    if args.vtk:
        if args.vtk.endswith(".pvd") and isinstance(result, Orbit):
            note(f"recomputing the period of orbit {args.index or 0} ...")
        result.to_vtk(args.vtk, index=args.index)
        print(f"wrote {args.vtk}")
    return 0
