"""The flow figures of docs/: a steady state and its least stable eigenvector, drawn by
bifurc.flow on the coarse mesh (c_lambda 1600, Re 205, lower branch: the collapsed wall
between the limit points' branches).

    .venv/bin/python benchmarks/flow_figures.py [OUT_DIR]      (default docs/figures)
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from bifurc import flow  # noqa: E402
from bifurc import Channel  # noqa: E402
from bifurc.params import make_parameters  # noqa: E402
from bifurc.problem import ChannelProblem  # noqa: E402
from bifurc.stability import spectrum  # noqa: E402


def main(out):
    os.makedirs(out, exist_ok=True)
    ch = Channel("coarse")
    par = make_parameters(re=205.0, c_lambda=1600.0)
    st = ch.with_parameters(par).steady(branch="lower")
    flow.plot_flow(ch, st.U, os.path.join(out, "flow_steady.png"),
                   title="coarse, c_lambda 1600, Re 205, lower branch")
    sp = spectrum(ChannelProblem(ch, par), st.U, par.re, band=(3.0, 4))
    lam = np.asarray(sp.eigenvalues)
    k = int(np.argmax(np.where(lam.imag > 1e-3, lam.real, -np.inf)))
    flow.plot_flow(ch, st.U, os.path.join(out, "flow_mode.png"), mode=sp.eigenvectors[:, k],
                   title=f"least stable pair mu = {lam[k].real:+.5f} {lam[k].imag:+.5f}i")
    print(f"wrote {out}/flow_steady.png and {out}/flow_mode.png (mu = {lam[k]:.6f})")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "figures"))
