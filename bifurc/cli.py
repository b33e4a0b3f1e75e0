"""The `bifurc` command line.  All quantities are dimensionless (MODEL.md).

    bifurc mesh --level coarse [--vtk mesh.vtu]
    bifurc steady --re 200 --c-lambda 1600 [--p-e 1.95] [--law new] [--mesh coarse] [--json f]
    bifurc branch --c-lambda 1600 --re-start 190 --re-stop 215 [--mesh coarse] [--out b.npz]
    bifurc plot b.npz
    bifurc stability --re 195 --c-lambda 1600 [--branch upper|intermediate|lower] [--nev 6] [--hopf]
    bifurc cycle --re 199 --c-lambda 1600 [--branch upper|lower] [--start perturb|hopf] [--dt 0.01]
                 [--periods N | --t-end T] [--out c.npz] [--resume c.npz]
    bifurc foldcurve --c-lambda-start 1600 --c-lambda-stop 4000 [--mesh coarse] [--json f]
    bifurc neutral --c-lambda 100 --re-start 420 --re-stop 440 [--branch lower] [--json f]
    bifurc orbit --re 430.3 --c-lambda 100 [--branch lower] [--from-hopf] [--continue-to RE2] [--json f]
    bifurc accuracy [--quantity folds|p0|hopf|period|all] [--rungs 1,1.5,2] [--steps 20,40,80] [--json f]
    bifurc demo [--out out/]

Every command prints a human table on stdout; --json writes machine-readable results.
Progress: a table row per computed point on stdout (branch, demo), every other progress line
(steady paths, eigen solves, periods of a time integration) on stderr, one line each, also
when the output is a file.  Errors, one line on stderr:
    status 2  "bifurc: error: ..."   input: a parameter and its range, a file that is missing
              or of another kind, a --resume option that contradicts the file
    status 1  "bifurc: failed: ..."  a numerical failure (Newton, continuation, eigen solve,
              time step): what failed, where, and the file that holds what was computed
    status 130 on Ctrl-C, naming that file too.  BIFURC_DEBUG=1 shows the traceback.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings

import numpy as np

from channel.mesh import LEVELS

from .params import RunFailed, RunInterrupted
from .resume_check import explicit_options


class _Parser(argparse.ArgumentParser):
    def error(self, message):                      # one line, no usage dump
        self.exit(2, f"bifurc: error: {message}\n")


def _model_args(p, re_required=True):
    if re_required:
        p.add_argument("--re", type=float, required=True, help="Reynolds number (> 0)")
    p.add_argument("--c-lambda", type=float, default=1600.0, help="extensional stiffness (> 0; default 1600)")
    p.add_argument("--p-e", type=float, default=1.95, help="external pressure (finite; default 1.95)")
    p.add_argument("--law", default="new", help="constitutive law: new (default) or old")
    p.add_argument("--outlet", default="parallel", help="outlet condition: parallel (default; "
                   "(-p I + grad u / Re) n = 0) or traction-free (sigma n = 0), MODEL.md")
    p.add_argument("--wall-mass", type=float, default=0.0, help="wall inertia m per unit "
                   "length (>= 0; default 0, MODEL.md \"Optional wall effects\")")
    p.add_argument("--wall-damping", type=float, default=0.0, help="wall damping c_d per unit "
                   "length (>= 0; default 0)")
    p.add_argument("--mesh", default="coarse", help="mesh level: " + ", ".join(LEVELS) + " (default "
                   "coarse; bifurc.resolution.VALIDITY says what each resolves)")
    p.add_argument("--json", metavar="FILE", help="also write the results to FILE as JSON")
    p.add_argument("--outside-range", action="store_true", help="compute at Re beyond the "
                   "steady model's range (Re <= 2000, bifurc.params.RE_MAX)")


def _eigen_args(p):
    p.add_argument("--nev", type=int, default=6, help="eigenvalues per shift at least (default 6)")
    p.add_argument("--backend", default="slepc", choices=None, help="slepc (default) or arpack")
    p.add_argument("--band", default="3,4", help="OMEGA_MAX,N: the band 0 <= Im mu <= "
                   "OMEGA_MAX, one shift per 1.5 of it (N: the targets of the strict solve, "
                   "bifurc.stability's targets_wide) (default 3,4)")
    p.add_argument("--check-resolution", action="store_true", help="relocate every Hopf point "
                   "(stability: recompute the leading eigenvalues) on the next mesh rung, every "
                   "count x1.25, and report the differences (bifurc.resolution)")


def build_parser():
    from . import commands as c
    parser = _Parser(prog="bifurc", description="Continuation and bifurcation analysis of flow "
                     "in a collapsible channel (dimensionless units, see MODEL.md).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("mesh", help="mesh sizes of a level; optionally write it for ParaView")
    p.add_argument("--level", default="coarse", help="one of " + ", ".join(LEVELS) + " (default coarse)")
    p.add_argument("--vtk", metavar="FILE", help="write the reference mesh (.vtu/.vtk/.xdmf)")
    p.set_defaults(run=c.run_mesh)

    p = sub.add_parser("steady", help="one steady state: observables, energy budget, Newton")
    p.add_argument("--branch", help="upper, intermediate or lower (default: the first branch met "
                   "from low Re, upper where it exists); reached past any limit points")
    _model_args(p)
    p.set_defaults(run=c.run_steady)

    p = sub.add_parser("branch", help="trace the steady branch in Re (or another parameter) "
                       "through the limit points")
    p.add_argument("--param", default="re", help="continuation parameter: re (default), c_lambda, "
                   "p_e or T")
    p.add_argument("--re-start", type=float, help="Re of the first point (> 0; not with --resume)")
    p.add_argument("--re-stop", type=float, help="Re where the trace ends (> 0; not with --resume)")
    p.add_argument("--start", type=float, help="first value of --param (the same as --re-start "
                   "for re)")
    p.add_argument("--stop", type=float, help="last value of --param")
    p.add_argument("--re", type=float, help="Reynolds number of a trace in another parameter (> 0)")
    p.add_argument("--branch", help="with --param other than re: start on this branch (upper, "
                   "intermediate, lower; default the first met from low Re)")
    p.add_argument("--ds", type=float, default=0.5, help="first arclength step (> 0; default 0.5)")
    p.add_argument("--out", metavar="FILE", help="branch file, saved after every point (default branch.npz)")
    p.add_argument("--resume", metavar="FILE", help="continue the run saved in FILE")
    p.add_argument("--store", default="special", help="states kept in the file: special (default), all, none")
    p.add_argument("--stability", action="store_true", help="eigenvalues at every point; locate "
                   "eigenvalue crossings (folds, Hopf points)")
    _eigen_args(p)
    _model_args(p, re_required=False)
    p.set_defaults(run=c.run_branch)

    p = sub.add_parser("stability", help="leading eigenvalues of a steady state and the verdict")
    p.add_argument("--branch", help="upper, intermediate or lower (default: the first branch met "
                   "from low Re)")
    p.add_argument("--show", type=int, default=12, help="eigenvalues printed (default 12; all in --json)")
    p.add_argument("--hopf", action="store_true", help="locate the Hopf point of the complex pair "
                   "nearest the axis (Newton on the Hopf system in Re from this state) and give "
                   "its normal form: l1, criticality, the cycles' law (about six LUs more)")
    _eigen_args(p)
    _model_args(p)
    p.set_defaults(run=c.run_stability)

    p = sub.add_parser("plot", help="figure of a branch, cycle, orbit or curves file")
    p.add_argument("file", help="a file of `bifurc branch` (bifurcation diagram), `cycle`, `orbit` "
                   "or `foldcurve`/`neutral` (the Re-c_lambda plane)")
    p.add_argument("--out", metavar="PNG", help="figure path (default: FILE with .png)")
    p.set_defaults(run=c.run_plot)

    p = sub.add_parser("cycle", help="time integration from a perturbed steady state to a limit cycle")
    p.add_argument("--branch", default="upper", help="upper (default) or lower")
    p.add_argument("--start", default="perturb", help="perturb (c_lambda + 1 %%, default) or hopf")
    p.add_argument("--dt", type=float, default=0.01, help="time step (> 0; default 0.01)")
    from .cycles import START_AMPLITUDE, START_BAND
    p.add_argument("--amplitude", type=float, help="with --start hopf: the size of the eigenvector "
                   f"perturbation relative to the state, max|dU| / max|U| (> 0; default {START_AMPLITUDE:g}); "
                   "start near the cycle's own size to reach it quickly")
    p.add_argument("--band", help="with --start hopf: OMEGA_MAX,N: the eigenvalues searched, 0 <= Im mu "
                   f"<= OMEGA_MAX (N targets; default {START_BAND[0]:g},{START_BAND[1]}); the start's pair must be in it (the "
                   "resolved c_lambda = 100 Hopf mode has omega 3.17: 4,5)")
    p.add_argument("--omega", type=float, help="with --start hopf: the pair nearest i OMEGA (> 0; "
                   "default: the least stable pair of the band)")
    until = p.add_mutually_exclusive_group()
    until.add_argument("--periods", type=int, help="stop after N periods of p_mid (not with --t-end)")
    until.add_argument("--t-end", type=float, help="stop at time T (not with --periods)")
    p.add_argument("--out", metavar="FILE", help="checkpoint file (default cycle.npz), with FILE.meta.json")
    p.add_argument("--resume", metavar="FILE", help="continue the run checkpointed in FILE")
    _model_args(p, re_required=False)
    p.add_argument("--re", type=float, help="Reynolds number (> 0)")
    from .cycles import cycle_command
    p.set_defaults(run=cycle_command)

    from .curve_commands import add_curve_commands
    from .orbit_commands import add_orbit_command
    add_curve_commands(sub)
    add_orbit_command(sub)
    from .accuracy import add_accuracy_command
    add_accuracy_command(sub)
    from .scenes import add_scene_commands      # run SCENE.toml, paper
    add_scene_commands(sub)

    p = sub.add_parser("demo", help="the built-in default job: steady states on the coarse mesh "
                       "at c_lambda = 1600, a figure and a JSON summary")
    p.add_argument("--out", default="out", help="output folder (default out/)")
    p.add_argument("--mesh", default="coarse", help="mesh level (default coarse)")
    p.add_argument("--outlet", default="parallel", help="outlet condition: parallel (default) or traction-free")
    p.set_defaults(run=c.run_demo)
    return parser


def failure_report(command, err):
    """(exit status, one line) for an exception that ended `command`."""
    text = str(err).strip()
    line = text.splitlines()[0].strip() if text else ""
    kind = type(err).__name__
    if isinstance(err, RunFailed):
        return 1, f"bifurc: failed: {line}"
    if isinstance(err, RunInterrupted):
        return 130, f"bifurc: interrupted: {line}"
    if isinstance(err, KeyboardInterrupt):
        return 130, "bifurc: interrupted (results computed so far are kept)"
    if isinstance(err, (np.linalg.LinAlgError, RuntimeError, ArithmeticError, MemoryError)):
        return 1, (f"bifurc: failed: {command}: {kind}: {line or kind} "
                   f"(BIFURC_DEBUG=1 shows the details)")
    if isinstance(err, (ValueError, OSError)):     # parameters, settings, files
        return 2, f"bifurc: error: {line or kind}"
    return 1, (f"bifurc: internal error in {command}: {kind}: {line} (BIFURC_DEBUG=1 shows the "
               f"traceback; please report it)")


def _warning_line(message, category, filename, lineno, file=None, line=None):
    print(f"bifurc: warning: {category.__name__}: {str(message).strip().splitlines()[0]}",
          file=sys.stderr, flush=True)


def main(argv=None):
    os.environ.setdefault("MPLBACKEND", "Agg")     # the commands write figure files only
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else [os.fspath(a) for a in argv]
    args = parser.parse_args(argv)
    args.given_options = explicit_options(parser, argv)
    with warnings.catch_warnings():
        if not os.environ.get("BIFURC_DEBUG"):
            warnings.showwarning = _warning_line        # one line each, like the errors
        try:
            return args.run(args) or 0
        except Exception as err:
            if os.environ.get("BIFURC_DEBUG"):
                raise
            status, line = failure_report(args.command, err)
        except KeyboardInterrupt as err:
            status, line = failure_report(args.command, err)
    print(line, file=sys.stderr, flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
