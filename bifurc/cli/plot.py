"""`bifurc plot FILE`: the figure of a branch, cycle, orbit or curves file; with --flow the
flow itself (streamlines and pressure on the deformed mesh) of a state the file holds, and
with --vtk the same fields for ParaView (bifurc.flow)."""
from __future__ import annotations

import os

from ..flow import DEFAULT_X_RANGE, file_state, plot_flow, to_vtk
from ..params import ParameterError
from ..reporting import first_line, note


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
        return _plot_file(args)
    x_range = _x_range(args.x_range)
    if args.vtk and not args.vtk.endswith((".vtu", ".pvd")):
        raise ParameterError(f"vtk must be a .vtu (one state) or .pvd (a time series) file (got {args.vtk!r})")
    try:
        channel, U, par, what, series = file_state(args.file, args.index)
    except ValueError as err:
        raise ParameterError(f"plot --flow: {first_line(err)}") from None
    except Exception as err:        # not a file of bifurc, unreadable
        raise ParameterError(f"plot --flow: cannot read a state from {args.file} (a branch, orbit, "
                             f"cycle or state file is needed): {type(err).__name__}: {first_line(err)[:160]}") from None
    if args.vtk and args.vtk.endswith(".pvd") and series is None:
        raise ParameterError(f"{args.file} holds one state ({what}): write it as .vtu")
    out = args.out or os.path.splitext(args.file)[0] + "_flow.png"
    plot_flow(channel, U, out, x_range=x_range,
              title=f"{what}, c_lambda = {par.c_lambda:g}, mesh {channel.level}")
    print(f"wrote {out}")
    if args.vtk:
        if args.vtk.endswith(".pvd"):
            note(f"recomputing the period of {what} ...")
            states, times = series()
            to_vtk(channel, states, args.vtk, times=times)
        else:
            to_vtk(channel, U, args.vtk)
        print(f"wrote {args.vtk}")
    return 0


def _plot_file(args):
    from ..plotting import plot_file        # matplotlib's pyplot: loaded only to draw
    try:
        path = plot_file(args.file, args.out)
    except Exception as err:        # unreadable file, another kind of file, bad --out
        why = "not a numpy .npz file" if "pickled" in str(err) else first_line(err)[:160]
        raise ParameterError(f"plot: cannot plot {args.file} (a branch file, cycle checkpoint, "
                             f"orbit file or curves file is needed): {type(err).__name__}: {why}") from None
    print(f"wrote {path}")
    return 0
