"""`bifurc mesh` and `bifurc steady`."""
from __future__ import annotations

from channel.mesh import LEVELS

from ..api import Channel
from ..params import ParameterError, check_level
from ..reporting import failure_names, first_line, note
from ..storage import write_json
from .options import channel_from, keep_last_state, model_args, print_table


def add_commands(sub):
    p = sub.add_parser("mesh", help="mesh sizes of a level; optionally write it for ParaView")
    p.add_argument("--level", default="coarse", help="one of " + ", ".join(LEVELS) + " (default coarse)")
    p.add_argument("--vtk", metavar="FILE", help="write the reference mesh (.vtu/.vtk/.xdmf)")
    p.set_defaults(run=run_mesh)

    p = sub.add_parser("steady", help="one steady state: observables, energy budget, Newton")
    p.add_argument("--branch", help="upper, intermediate or lower (default: the first branch met "
                   "from low Re, upper where it exists); reached past any limit points")
    p.add_argument("--out", metavar="FILE", help="save the state (npz, with its parameters and mesh): "
                   "`bifurc plot FILE --flow` draws its flow")
    model_args(p)
    p.set_defaults(run=run_steady)


def run_mesh(args):
    ch = Channel(check_level(args.level))
    info = ch.mesh_info()
    print_table(f"mesh level {args.level}", [
        ("triangles", info["triangles"]), ("nodes (vertices)", info["nodes"]),
        ("P2 velocity nodes", info["velocity_nodes"]), ("P1 pressure nodes", info["pressure_nodes"]),
        ("beam elements", info["beam_elements"]), ("dofs (unknowns)", info["dofs"]),
        ("smallest element size", info["smallest_element"])])
    if args.vtk:
        try:
            ch.cmesh.mesh.save(args.vtk)
        except Exception as err:    # meshio: unknown extension; OSError: the path
            raise ParameterError(f"--vtk {args.vtk}: cannot write the mesh there ({first_line(err)}; "
                                 f"use .vtu, .vtk or .xdmf)") from None
        print(f"wrote {args.vtk}")


def run_steady(args):
    ch = channel_from(args)
    par, level = ch.par, ch.level
    with keep_last_state(ch, args), failure_names(
            f"steady state at Re = {par.re:g}, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, "
            f"mesh {level}" + (f", {args.branch} branch" if args.branch else "")):
        st = ch.steady(log=note, branch=args.branch)
    s = st.to_json()
    folds = ", ".join(f"{r:.6g}" for r in st.newton["folds_passed"]) or "none"
    print_table(f"steady state, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, "
                 f"law = {par.law}, outlet = {par.outlet}, mesh = {level} ({s['mesh']['dofs']} dofs)",
                 [("branch", st.branch), ("limit points passed at Re", folds),
                  *s["observables"].items(),
                  ("P (published form)", s["energy"]["P"]), ("F (boundary form)", s["energy"]["F"]),
                  ("D", s["energy"]["D"]), ("(P + F - D)/D", s["energy"]["imbalance"]),
                  ("P (inlet reaction)", s["energy"]["consistent"]["P"]),
                  ("F (volume form)", s["energy"]["consistent"]["F"]),
                  ("W_outlet (outlet work)", s["energy"]["consistent"]["W_outlet"]),
                  ("(P_r + F_vol + W_out - D)/D", s["energy"]["consistent"]["imbalance"]),
                  ("Newton iterations", s["newton"]["iterations"]),
                  ("Newton residual", s["newton"]["residual"]),
                  ("parameter steps", s["newton"]["path_steps"]),
                  ("assembly s", s["timing"]["assembly_s"]), ("factor s", s["timing"]["factor_s"]),
                  ("total s", s["timing"]["total_s"])])
    if args.json:
        write_json(args.json, s)
    if args.out:
        st.save(args.out)
        print(f"wrote {args.out} (bifurc plot {args.out} --flow)")
    return 0

