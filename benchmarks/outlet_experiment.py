"""Experiment: the limit points with the Poiseuille ("parallel outflow") outlet traction
added to the traction-free outlet of docs/MODEL.md.

The symmetric-stress traction-free outlet asks for zero shear stress where Poiseuille flow
has 6 (1 - 2y)/Re; the outlet corners are singular and lower the pressure level of the
whole channel by ~0.0019 at Re = 200 (rigid channel), which moves the limit points by
~0.19 in Re (dp_mid/dRe ~ -0.0098).  Supplying the Poiseuille shear traction at the outlet
removes both the singularity and the shift.  The "parallel" outlet (docs/MODEL.md's default now)
does the same inside the model; this script keeps the experiment that explained it, and
prints the default's folds beside it for comparison.

    .venv/bin/python benchmarks/outlet_experiment.py 1 2 3      # mesh scales of "coarse"
"""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bifurc import Channel  # noqa: E402
from bifurc.parallel_outflow import parallel_outflow_folds  # noqa: E402

if __name__ == "__main__":
    for scale in [float(a) for a in sys.argv[1:]] or [1.0]:
        ch = Channel("coarse", scale=scale)
        folds = sorted(parallel_outflow_folds(ch), reverse=True)
        from fold_convergence import folds_on
        default = folds_on("coarse", scale)["folds"]
        print(json.dumps({"scale": scale, "traction_free_plus_poiseuille_traction": folds,
                          "parallel_outlet": default}), flush=True)
