"""The full accuracy ladders of issue 13 (bifurc.accuracy), one `bifurc accuracy` run per
quantity with its own rungs, merged into benchmarks/accuracy.json (and the cost-error
figure benchmarks/accuracy.png):

    folds   coarse*r, r = 1, 1.5, 2, 3, 4   (the limits from r = 2, 3, 4: fold_convergence.py)
    p0      coarse*r, r = 1, 1.5, 2, 3
    hopf    coarse*r, r = 1, 1.5, 2
    period  N = 20, 40, 80, 160 BDF2 steps per period on coarse

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/accuracy.py [folds p0 hopf period]
    .venv/bin/python benchmarks/accuracy.py --merge A.json B.json ...   # only merge

--merge adds the rungs of earlier `bifurc accuracy --json` files (rungs of one ladder from
several files are joined in rung order; h and the analysis are recomputed over the joined
ladder) before the groups named run.  A group that fails keeps its completed rungs (its
JSON is rewritten after every rung); the merged file is rewritten after every group.
"""
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bifurc.accuracy import extrapolate, mesh_h, plot_accuracy  # noqa: E402
from bifurc.cli import main  # noqa: E402
from bifurc.storage import write_json  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
GROUPS = {"folds": ["--rungs", "1,1.5,2,3,4"], "p0": ["--rungs", "1,1.5,2,3"],
          "hopf": ["--rungs", "1,1.5,2"], "period": ["--rungs", "1", "--steps", "20,40,80,160"]}


def merge(merged, result, source):
    for name, lad in result["ladders"].items():
        old = merged["ladders"].get(name, {"variable": lad["variable"], "rungs": []})
        rungs = {r["rung"]: r for r in old["rungs"]}
        rungs.update({r["rung"]: {**r, "source": source} for r in lad["rungs"]})
        rows = [rungs[k] for k in sorted(rungs)]
        for r in rows:
            if lad["variable"] == "mesh":
                r["h"] = mesh_h(r["rung"])
        new = {**old, **{k: v for k, v in lad.items() if k not in ("rungs", "analysis")}, "rungs": rows}
        new["analysis"] = extrapolate([r["h"] for r in rows], [r["value"] for r in rows])
        merged["ladders"][name] = new


if __name__ == "__main__":
    args = sys.argv[1:]
    files = args[args.index("--merge") + 1:] if "--merge" in args else []
    groups = args[:args.index("--merge")] if "--merge" in args else (args or list(GROUPS))
    out_path = os.path.join(HERE, "accuracy.json")
    merged = {"runs": [], "ladders": {}}
    if os.path.exists(out_path):          # groups not rerun keep their ladders
        with open(out_path) as f:
            merged = json.load(f)
    for path in files:
        with open(path) as f:
            result = json.load(f)
        merge(merged, result, os.path.basename(path))
        merged["runs"].append({"file": os.path.basename(path), "quantities": result["quantities"],
                               "rungs": result["rungs"], "steps": result["steps"],
                               "seconds": result.get("seconds")})
        write_json(out_path, merged)
    for g in groups:
        argv = ["accuracy", "--quantity", g, *GROUPS[g]]
        with tempfile.TemporaryDirectory() as tmp:
            part = os.path.join(tmp, f"{g}.json")
            t0 = time.perf_counter()
            status = main([*argv, "--json", part])
            seconds = time.perf_counter() - t0
            result = json.load(open(part)) if os.path.exists(part) else {"ladders": {}}
        merge(merged, result, "bifurc " + " ".join(argv))
        merged["runs"].append({"group": g, "command": "bifurc " + " ".join(argv), "status": status,
                               "seconds": seconds})
        write_json(out_path, merged)
        print(f"{g}: status {status}, {seconds:.0f} s", flush=True)
    plot_accuracy(merged, os.path.join(HERE, "accuracy.png"))
