"""The scene commands and their printed tables.

`bifurc run SCENE.toml [--dry-run] [--store DIR] [--out DIR] [--mesh L] [--json F]`: the
stages of the scene (bifurc.scenes), run or reused, a table of each result, and a table of
the stages (run or reused, key, wall time); the results are copied into --out.

`bifurc paper [--out DIR] [--mesh L] [--store DIR] [--plane]`: the original work's main
figures as far as our model gives them, i.e. the scenes scenes/c1600_diagram.toml and
scenes/c500_diagram.toml (bifurcation diagrams with stability and energy tables) and, with
--plane, scenes/overview.toml (the Re-c_lambda plane: fold curves on coarse, the resolved
neutral curve on dynamic), run
through bifurc.scenes (stored stages reused), their figures and tables copied into one
folder with report.md: our values beside the published ones of docs/REFERENCE.md.  All
quantities dimensionless."""
from __future__ import annotations

import os
import time
from pathlib import Path

from ..params import ParameterError
from ..reporting import note
from ..scenes import DEFAULT_STORE, code_version, load_scene, plan, run_scene, write_outputs
from ..scenes.paper import PAPER_SCENES, PLANE_SCENE, SCENES_DIR, report, tables_text
from ..storage import write_json


def add_commands(sub):
    """Register `bifurc run` and `bifurc paper`."""
    add_run_command(sub)
    add_paper_command(sub)


def add_run_command(sub):
    p = sub.add_parser("run", help="run a scene file: only the stages its results need, stored "
                       "results reused")
    p.add_argument("scene", help="scene file (TOML), e.g. scenes/c1600_diagram.toml")
    p.add_argument("--dry-run", action="store_true", help="print the plan (stages, run or reuse, keys) only")
    p.add_argument("--store", default=DEFAULT_STORE, help=f"store folder (default {DEFAULT_STORE})")
    p.add_argument("--out", help="folder for the tables, JSON and figures (default out/<scene name>)")
    p.add_argument("--mesh", help="mesh level (coarse, medium, fine, dynamic), overriding the scene's and every stage's own")
    p.add_argument("--json", metavar="FILE", help="also write the run record (stages, keys, times) as JSON")
    p.set_defaults(run=run_command)


def print_plan(stages, out=print):
    out(f"  {'stage':<10} {'action':<7} {'key':<20}  needs")
    for st in stages:
        out(f"  {st.name:<10} {'reuse' if st.stored else 'run':<7} {st.key:<20}  {', '.join(st.upstream) or '-'}")


def print_records(records, out=print):
    out(f"  {'stage':<10} {'action':<7} {'key':<20} {'wall s':>9}")
    for r in records:
        out(f"  {r['stage']:<10} {r['action']:<7} {r['key']:<20} {r['seconds']:9.2f}")
    ran = [r["stage"] for r in records if r["action"] == "ran"]
    skipped = [r["stage"] for r in records if r["action"] == "reused"]
    out(f"  ran: {', '.join(ran) or 'none'}; skipped (stored): {', '.join(skipped) or 'none'}; "
        f"{sum(r['seconds'] for r in records):.1f} s in all")


def run_command(args):
    scene = load_scene(args.scene, args.mesh)
    stages = plan(scene, args.store)
    print(f"scene {scene.name} ({scene.source}), mesh {scene.mesh_text()}, store {args.store}, "
          f"code version {code_version()}", flush=True)
    if args.dry_run:
        print_plan(stages)
        return 0
    t0 = time.perf_counter()
    run = run_scene(scene, args.store, log=lambda m: print(m, flush=True), note=note)
    print(tables_text(run), end="")
    print_records(run.records)
    out = args.out or os.path.join("out", scene.name)
    written = write_outputs(run, out)
    print(f"wrote {len(written)} files in {out} ({time.perf_counter() - t0:.1f} s)")
    if args.json:
        write_json(args.json, {"scene": scene.name, "source": scene.source, "mesh": scene.mesh,
                               "store": args.store, "code_version": code_version(),
                               "stages": run.records, "results": run.results})
    return 0


def add_paper_command(sub):
    p = sub.add_parser("paper", help="the c_lambda = 1600 and 500 diagrams with stability and energy "
                       "tables, the Re-c_lambda plane, figures and a report of ours against the published values")
    p.add_argument("--out", default="paper", help="output folder (default paper/)")
    p.add_argument("--mesh", help="mesh level for every scene (default: the scenes', coarse)")
    p.add_argument("--store", default=DEFAULT_STORE, help=f"store folder (default {DEFAULT_STORE})")
    p.add_argument("--plane", action="store_true", help="add the Re-c_lambda plane (scenes/"
                   f"{PLANE_SCENE}.toml: fold curves on coarse, the resolved neutral curve on dynamic, "
                   "which takes hours the first time; stored stages are reused)")
    p.add_argument("--scenes", metavar="DIR", default=str(SCENES_DIR), help="folder of the paper "
                   "scenes (default: scenes/ of the source tree; an installed wheel has none, so "
                   "give the scenes/ folder of a clone)")
    p.set_defaults(run=run_paper)


def run_paper(args):
    folder = Path(args.scenes)
    missing = [f"{name}.toml" for name in PAPER_SCENES if not (folder / f"{name}.toml").is_file()]
    if missing:
        raise ParameterError(f"paper: no {', '.join(missing)} in {folder}: the paper scenes are the "
                             f"scenes/ folder of the bifurc repository (not in an installed wheel); "
                             f"give it with --scenes DIR")
    t0 = time.perf_counter()
    runs = []
    for name in PAPER_SCENES:
        if name == PLANE_SCENE and not getattr(args, "plane", False):
            continue
        scene = load_scene(folder / f"{name}.toml", args.mesh)
        print(f"scene {scene.name} ({scene.source}), mesh {scene.mesh_text()}", flush=True)
        run = run_scene(scene, args.store, log=lambda m: print(m, flush=True))
        print_records(run.records)
        write_outputs(run, os.path.join(args.out, scene.name))
        runs.append(run)
    path = Path(args.out) / "report.md"
    path.write_text(report(runs, time.perf_counter() - t0))
    print(f"wrote {path} and the figures and tables of {', '.join(r.scene.name for r in runs)} in {args.out}")
    return 0
