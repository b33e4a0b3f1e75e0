"""Running a scene: the stages the store does not hold, in graph order; the others reused."""
from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from continuation.branch import SIDECAR

from ..reporting import failure_names
from ..storage import write_json
from .graph import DEFAULT_STORE, code_version, plan
from .paper import tables_text
from .schema import Scene
from .stages import StageContext, compute

def _read_json(path):
    with open(path) as f:
        return json.load(f)


@dataclass
class SceneRun:
    scene: Scene
    stages: list
    results: dict                     # stage -> result (the stored JSON)
    records: list                     # {stage, action, key, seconds, folder}


def run_scene(scene: Scene, store=DEFAULT_STORE, log=print, note=None):
    """Run the stages of `scene` that the store does not hold (in graph order), reuse the
    others.  Each computed stage writes result.json and files in its folder, then stage.json
    (so a folder without it is an unfinished stage).  Returns a SceneRun."""
    version = code_version()
    stages = plan(scene, store, version)
    ctx = StageContext(scene, note or log)
    results, records = {}, []
    for st in stages:
        t0 = time.perf_counter()
        if st.stored:
            results[st.name] = _read_json(st.folder / "result.json")
            action = "reused"
        else:
            log(f"stage {st.name}: running (key {st.key})")
            st.folder.mkdir(parents=True, exist_ok=True)
            done = [r["stage"] for r in records]
            kept = (f"the completed stages ({', '.join(done)}) are stored in {store}" if done
                    else "no stage was completed")
            with failure_names(f"scene {scene.name}: stage {st.name}", lambda: kept):
                result = compute(st.name, ctx, st, {u: (results[u], stages_by(stages, u).folder) for u in st.upstream})
            write_json(st.folder / "result.json", result)
            write_json(st.folder / "stage.json", {"stage": st.name, "key": st.key, "inputs": st.inputs,
                                                  "upstream": st.upstream, "code_version": version,
                                                  "scene": scene.source, "seconds": time.perf_counter() - t0})
            results[st.name] = _read_json(st.folder / "result.json")
            action = "ran"
        records.append({"stage": st.name, "action": action, "key": st.key,
                        "seconds": time.perf_counter() - t0, "folder": str(st.folder)})
        if action == "ran":
            log(f"stage {st.name}: done in {records[-1]['seconds']:.1f} s")
    return SceneRun(scene, stages, results, records)


def stages_by(stages, name):
    return next(s for s in stages if s.name == name)


def write_outputs(run: SceneRun, out):
    """Copy every stage's result (as <stage>.json) and figure into `out`, with tables.md."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for st in run.stages:
        shutil.copyfile(st.folder / "result.json", out / f"{st.name}.json")
        written.append(out / f"{st.name}.json")
        result = run.results[st.name]
        for name in result.get("figures", []) + result.get("files", []):   # PNGs, npz files
            shutil.copyfile(st.folder / name, out / name)
            written.append(out / name)
            states = st.folder / (name + SIDECAR)     # a branch file's states (continuation.branch)
            if states.exists():
                shutil.copyfile(states, out / states.name)
                written.append(out / states.name)
    (out / "tables.md").write_text(tables_text(run))
    return written + [out / "tables.md"]

