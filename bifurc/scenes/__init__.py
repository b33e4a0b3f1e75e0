"""Scenes: a TOML file naming parameters, mesh, model options and the results wanted, run as
a graph of stages whose results are stored under content keys (bifurc.scenes.graph).

    schema  the scene file: its tables, keys, kinds and defaults; load_scene, parse_scene
    graph   the stages a scene needs, in dependency order, and their store keys; plan
    stages  what each stage computes (bifurc's analysis modules)
    run     run_scene: the stages the store does not hold; write_outputs
    paper   the paper scenes' report and the tables of every run
"""
from __future__ import annotations

from .graph import DEFAULT_STORE, PlannedStage, code_version, plan
from .run import SceneRun, run_scene, write_outputs
from .schema import Scene, SceneError, load_scene, parse_scene

__all__ = ["DEFAULT_STORE", "PlannedStage", "Scene", "SceneError", "SceneRun", "code_version",
           "load_scene", "parse_scene", "plan", "run_scene", "write_outputs"]
