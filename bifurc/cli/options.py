"""What the commands share: the argument parser, the model and eigen options, their checks
and the printed tables."""
from __future__ import annotations

import argparse
import os
from contextlib import contextmanager

from channel.mesh import LEVELS

from ..api import Channel
from ..params import ParameterError, check_backend, check_band, check_level, check_nev, make_parameters
from ..resolution import resolution_note, validity
from ..results import state_of
from ..storage import write_npz


class Parser(argparse.ArgumentParser):
    def error(self, message):                      # one line, no usage dump
        self.exit(2, f"bifurc: error: {message}\n")


def model_args(p, re_required=True):
    if re_required:
        p.add_argument("--re", type=float, required=True, help="Reynolds number (> 0)")
    p.add_argument("--c-lambda", type=float, default=1600.0, help="extensional stiffness (> 0; default 1600)")
    p.add_argument("--p-e", type=float, default=1.95, help="external pressure (finite; default 1.95)")
    p.add_argument("--law", default="new", help="constitutive law: new (default) or old")
    p.add_argument("--outlet", default="parallel", help="outlet condition: parallel (default; "
                   "(-p I + grad u / Re) n = 0) or traction-free (sigma n = 0), docs/MODEL.md")
    p.add_argument("--wall-mass", type=float, default=0.0, help="wall inertia m per unit "
                   "length (>= 0; default 0, docs/MODEL.md \"Optional wall effects\")")
    p.add_argument("--wall-damping", type=float, default=0.0, help="wall damping c_d per unit "
                   "length (>= 0; default 0)")
    p.add_argument("--mesh", default="coarse", help="mesh level: " + ", ".join(LEVELS) + " (default "
                   "coarse; bifurc.resolution.VALIDITY says what each resolves)")
    p.add_argument("--json", metavar="FILE", help="also write the results to FILE as JSON")
    p.add_argument("--outside-range", action="store_true", help="compute at Re beyond the "
                   "steady model's range (Re <= 2000, bifurc.params.RE_MAX)")


def eigen_args(p):
    p.add_argument("--nev", type=int, default=6, help="eigenvalues per shift at least (default 6)")
    p.add_argument("--backend", default="slepc", choices=None, help="slepc (default) or arpack")
    p.add_argument("--band", default="3,4", help="OMEGA_MAX,N: the band 0 <= Im mu <= "
                   "OMEGA_MAX, one shift per 1.5 of it (N: the targets of the strict solve, "
                   "bifurc.stability's targets_wide) (default 3,4)")
    p.add_argument("--check-resolution", action="store_true", help="relocate every Hopf point "
                   "(stability: recompute the leading eigenvalues) on the next mesh rung, every "
                   "count x1.25, and report the differences (bifurc.resolution)")


def parse_band(text):
    """'OMEGA_MAX,N' -> (omega_max, n) with validation."""
    try:
        w, n = text.split(",")
        w, n = float(w), int(n)
    except ValueError:
        raise ParameterError(f"band must be OMEGA_MAX,N_TARGETS, e.g. 1.5,3 (got {text!r})") from None
    try:
        return check_band((w, n))
    except ParameterError:
        raise ParameterError(f"band needs 0 <= OMEGA_MAX < 1e6 and N_TARGETS in [1, 50] (>= 2 if "
                             f"OMEGA_MAX > 0); got {text!r}") from None


def check_eigen_args(args):
    check_nev(args.nev)
    check_backend(args.backend)
    parse_band(args.band)


def channel_from(args, re=None, **changes):
    """The problem of a command (bifurc.Channel) from its model options: mesh level and
    parameters, Re = re (default --re) and `changes` (e.g. c_lambda=...)."""
    par = params_from(args, re, **changes)
    return Channel(check_level(args.mesh), wall_inertia=par.wall_mass > 0).with_parameters(par)


def params_from(args, re=None, **changes):
    given = dict(re=args.re if re is None else re, c_lambda=getattr(args, "c_lambda", None),
                 p_e=args.p_e, law=args.law, outlet=args.outlet,
                 wall_mass=getattr(args, "wall_mass", 0.0), wall_damping=getattr(args, "wall_damping", 0.0),
                 outside_range=getattr(args, "outside_range", False))
    given.update(changes)
    return make_parameters(**given)


def print_table(title, rows):
    print(title)
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        if isinstance(v, float):
            v = f"{v:.10g}"
        print(f"  {k:<{width}}  {v}")


@contextmanager
def keep_last_state(ch, args):
    """A path to a steady state that gave up (bifurc.reach: a ParameterError with .last_state)
    saves its last state, beside --json (FILE.last.npz) or as steady_last.npz, and says so."""
    try:
        yield
    except ParameterError as err:
        last = getattr(err, "last_state", None)
        if last is None:
            raise
        U, at = last
        path = (os.path.splitext(args.json)[0] if args.json else "steady") + "_last.npz"
        state = state_of(ch.with_parameters(at), U, "last state of the path to a steady state")
        write_npz(path, {**state.to_json(), "error": str(err)}, U=U)
        raise ParameterError(f"{err}; the path's last state (Re = {at.re:.7g}, p_e = {at.p_e:g}) "
                             f"is saved in {path}") from None


def resolution_record(ch, what):
    """The level's validity entry for the JSON; its note, if any, printed once (stdout)."""
    text = resolution_note(ch.level, what)
    if text:
        print(text, flush=True)
    return {"level": ch.level, "validity": validity(ch.level), "note": text}

