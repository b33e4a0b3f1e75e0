"""The `bifurc` command line.  All quantities are dimensionless (docs/MODEL.md).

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

import os
import sys
import warnings

import numpy as np

from ..params import RunFailed, RunInterrupted
from . import accuracy, branch, curves, cycle, demo, orbit, plot, scenes, stability, steady
from .options import Parser
from .resume import explicit_options

# the subcommands in the order `bifurc --help` lists them: each module's add_commands(sub)
COMMANDS = (steady, branch, stability, plot, cycle, curves, orbit, accuracy, scenes, demo)


def build_parser():
    parser = Parser(prog="bifurc", description="Continuation and bifurcation analysis of flow "
                    "in a collapsible channel (dimensionless units, see docs/MODEL.md).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_commands(sub)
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
