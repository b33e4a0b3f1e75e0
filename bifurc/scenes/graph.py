"""The stage graph of a scene and the store's keys: which stages a scene's results need, in
dependency order, each under a key that hashes everything that can change its result."""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from solvers.linear import default_backend

DEFAULT_STORE = ".bifurc-store"
CODE_PACKAGES = ("bifurc", "channel", "solvers", "continuation")
BRANCH_USERS = ("branch", "folds", "stability", "hopf", "energy")
INDEPENDENT = ("steady", "foldcurve", "neutral", "cycle", "orbit")
# figure -> the stage it draws
FIGURE_SOURCES = {"walls": "steady", "diagram": "branch", "stability": "stability", "plane": None,
                  "cycle": "cycle", "orbit": "orbit"}


def needed_tables(scene):
    """(result, option table) pairs whose required keys must be given."""
    r = scene.results
    pairs = [(x, x) for x in r if x in ("steady", "energy", "foldcurve", "neutral", "cycle", "orbit")]
    users = [x for x in r if x in BRANCH_USERS]
    if users:
        pairs.append((users[0], "branch"))
    return pairs


def _wants_branch(scene):
    return any(x in scene.results for x in BRANCH_USERS)


def figure_inputs(scene):
    """The figures the scene's results give: walls, diagram, stability, plane, cycle, orbit
    (restricted to [figures] draw when given)."""
    r, have = scene.results, []
    if "steady" in r:
        have.append("walls")
    if _wants_branch(scene):
        have.append("diagram")
    if "stability" in r:
        have.append("stability")
    if "foldcurve" in r or "neutral" in r:
        have.append("plane")
    have += [x for x in ("cycle", "orbit") if x in r]
    draw = scene.tables["figures"]["draw"]
    return [f for f in have if not draw or f in draw]



@dataclass
class PlannedStage:
    name: str
    inputs: dict
    upstream: list
    key: str = ""
    folder: Path = None
    stored: bool = False



def stage_graph(scene):
    """PlannedStage list in dependency order (keys are filled in by bifurc.scenes.plan)."""
    t = scene.tables
    common = {"mesh": scene.mesh, "parameters": t["parameters"], "model": t["model"]}
    stages = []
    if "steady" in scene.results:
        stages.append(PlannedStage("steady", {**common, **t["steady"]}, []))
    if _wants_branch(scene):
        stability = t["stability"] if ("stability" in scene.results or "hopf" in scene.results) else None
        stages.append(PlannedStage("branch", {**common, **t["branch"], "stability": stability}, []))
        check = {"check_resolution": True} if t["resolution"]["check"] else {}
        for name in ("folds", "stability", "hopf"):
            if name in scene.results:
                stages.append(PlannedStage(name, check if name == "hopf" else {}, ["branch"]))
        if "energy" in scene.results:        # with the spectrum of each state when stability is asked
            stages.append(PlannedStage("energy", {**common, **t["energy"], "stability": stability}, ["branch"]))
    for name in ("foldcurve", "neutral", "cycle", "orbit"):
        if name in scene.results:
            check = {"check_resolution": True} if name in ("neutral", "orbit") and t["resolution"]["check"] else {}
            stages.append(PlannedStage(name, {**common, **t[name], **check}, []))
    if "figures" in scene.results:
        figs = figure_inputs(scene)
        ups = [s.name for s in stages if s.name in ("steady", "branch", "stability", "foldcurve",
                                                    "neutral", "cycle", "orbit")]
        need = {FIGURE_SOURCES[f] for f in figs if FIGURE_SOURCES[f]} | ({"foldcurve", "neutral"} if "plane" in figs else set())
        stages.append(PlannedStage("figures", {"draw": figs}, [u for u in ups if u in need]))
    return stages



_CODE_VERSION = {}


def code_version(root=None):
    """Hash of the .py files of the packages bifurc/, channel/, solvers/, continuation/ that
    exist beside this package (paths and contents; no git needed)."""
    root = Path(root or Path(__file__).resolve().parents[2])
    if root not in _CODE_VERSION:
        h = hashlib.sha256()
        for pkg in CODE_PACKAGES:
            for path in sorted((root / pkg).rglob("*.py")) if (root / pkg).is_dir() else ():
                h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
        _CODE_VERSION[root] = h.hexdigest()[:16]
    return _CODE_VERSION[root]


# What besides the code and the inputs can change a stored result beyond rounding:
# - the LU backend (solvers.linear, BIFURC_LU): PARDISO perturbs tiny pivots where SuperLU
#   pivots by threshold, and runs out of memory later, so a near-singular step or a large
#   mesh can fail on one and pass on the other (where both pass, the coarse c_lambda 1600
#   trace's folds agree to 5e-14);
# - scikit-fem (the mesh's dof numbering and quadrature: the meaning of a stored state),
#   numpy and scipy (ARPACK, SuperLU, sparse orderings), pypardiso (the MKL it brings),
#   petsc4py and slepc4py (the eigen backend and its defaults): any version change.
# Not in the key: the thread count.  MKL's conditional numerical reproducibility makes a
# run bitwise repeatable for a given count (solvers.linear), not across counts: another
# count sums in another order.  Measured on that trace with 1 and 2 threads: the folds agree
# to 8e-14, the branch points lie up to 1.1e-5 apart in Re (the step control meets the
# rounding differences), each converged to 1e-9 on the same branch: the same result.
KEY_PACKAGES = ("numpy", "scipy", "scikit-fem", "pypardiso", "petsc4py", "slepc4py")


def environment():
    """The LU backend and the versions of KEY_PACKAGES (None where not installed)."""

    def installed(name):
        try:
            return version(name)
        except PackageNotFoundError:
            return None
    return {"lu": default_backend(), "versions": {name: installed(name) for name in KEY_PACKAGES}}


def stage_key(name, inputs, upstream_keys, version, env=None):
    text = json.dumps({"stage": name, "inputs": inputs, "upstream": upstream_keys, "code": version,
                       "environment": environment() if env is None else env}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def plan(scene, store=DEFAULT_STORE, version=None):
    """The stages the scene's results need, in order, each with its key and whether the
    store holds it."""
    version = version or code_version()
    env = environment()
    stages = stage_graph(scene)
    keys = {}
    for st in stages:
        st.key = keys[st.name] = stage_key(st.name, st.inputs, {u: keys[u] for u in st.upstream},
                                           version, env)
        st.folder = Path(store) / f"{st.name}-{st.key}"
        st.stored = (st.folder / "stage.json").is_file()
    return stages

