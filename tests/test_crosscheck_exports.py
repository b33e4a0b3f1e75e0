"""Issue 25, the cross-check against a second code (crosscheck/): the bifurc side.

Default suite (coarse, seconds): the frozen-wall problem of channel/frozen.py and the
exported shape file the pyoomph side reads.  The pyoomph runs themselves are marked slow and
are skipped when crosscheck/.venv (crosscheck/setup.sh) is absent.
"""
import json
import os
import subprocess

import numpy as np
import pytest

from bifurc.params import make_parameters
from channel.frozen import FrozenWall, beam_dofs_from_shape, shape_of

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CC = os.path.join(ROOT, "crosscheck")
CC_PY = os.path.join(CC, ".venv", "bin", "python")
SHAPE = os.path.join(CC, "data", "frozen_cl100_re490.npz")
needs_venv = pytest.mark.skipif(not os.path.exists(CC_PY),
                                reason="crosscheck/.venv absent: run `bash crosscheck/setup.sh` (pyoomph, GPL-3)")


def test_frozen_flat_wall_is_the_rigid_channel(coarse):
    """A flat frozen wall is the rigid channel: Poiseuille flow, inlet pressure 12 (Lu+L+Ld)/Re
    exactly with the parallel outlet, u = 0 on the wall, and B_ff has no beam coupling."""
    m = coarse.model
    fw = FrozenWall(m, np.zeros(m.nb))
    par = make_parameters(re=100.0)
    Uf, res = fw.steady(par, re_steps=[100.0])
    obs = coarse.observables(fw.full(Uf))
    assert abs(obs["p_upstream"] - 4.8) < 1e-7
    assert abs(obs["p_mid"] - 12 * (30 + 2.5) / 100) < 1e-7
    u = m.split(fw.full(Uf))[0]
    assert np.max(np.abs(u[:, m.interface_nodes])) < 1e-12
    assert fw.jacobian(Uf, par).shape == (fw.nf, fw.nf) == fw.mass(Uf, par).shape


def test_frozen_state_of_a_full_steady_state(coarse, steady_state):
    """At a steady state of the full model the fluid part solves the frozen-wall problem at
    that wall (zero residual, Newton done at once), and the shape survives the round trip
    through the exported Hermite data."""
    st = steady_state("coarse", 190.0)
    m = coarse.model
    sh = shape_of(m, st.U)
    q0 = beam_dofs_from_shape(m, sh)
    assert np.max(np.abs(q0 - sh["q"])) < 1e-13
    fw = FrozenWall(m, q0)
    assert np.max(np.abs(fw.residual(fw.fluid(st.U), st.par))) < 1e-8
    Uf, res = fw.steady(st.par, guess=fw.fluid(st.U))
    assert res.iterations <= 1
    assert abs(coarse.observables(fw.full(Uf))["p_mid"] - st.observables["p_mid"]) < 1e-9


def test_frozen_shape_moves_between_levels(coarse):
    """A wall given on one beam grid is taken to another by its Hermite interpolant: a smooth
    test wall is reproduced to O(h^4)."""
    from bifurc import Channel
    other = Channel("coarse", scale=1.5).model
    l = np.asarray(coarse.model.beam.nodes)
    yb = 1 - 0.1 * np.sin(np.pi * l / 5) ** 2
    dyb = -0.1 * np.pi / 5 * np.sin(2 * np.pi * l / 5)
    sh = {"l_nodes": l, "xb_nodes": l, "dxb_nodes": np.ones_like(l), "yb_nodes": yb, "dyb_nodes": dyb}
    q = beam_dofs_from_shape(other, sh).reshape(-1, 4)
    lo = np.asarray(other.beam.nodes)
    assert np.max(np.abs(q[:, 2] - (-0.1 * np.sin(np.pi * lo / 5) ** 2))) < 1e-4
    assert np.all(q[[0, -1], 2] == 0) and np.all(q[[0, -1], 3] == 0)


@pytest.mark.skipif(not os.path.exists(SHAPE), reason="crosscheck/data/frozen_cl100_re490.npz not exported yet "
                    "(crosscheck/export_bifurc.py shape)")
def test_exported_shape_file():
    """The file the pyoomph side reads: the c_lambda = 100 lower-branch wall at Re 490, clamped,
    collapsed, and its dense sample consistent with its Hermite nodal data."""
    from scipy.interpolate import CubicHermiteSpline
    d = np.load(SHAPE)
    for k in ("l_nodes", "xb_nodes", "yb_nodes", "dxb_nodes", "dyb_nodes", "l", "x_b", "y_b", "p_mid", "p_upstream"):
        assert k in d.files
    assert float(d["re"]) == 490.0 and float(d["c_lambda"]) == 100.0 and str(d["branch"]) == "lower"
    l = d["l_nodes"]
    assert l[0] == 0 and l[-1] == 5.0
    assert d["xb_nodes"][0] == 0 and d["xb_nodes"][-1] == 5.0 and d["yb_nodes"][0] == 1 and d["yb_nodes"][-1] == 1
    assert d["dyb_nodes"][0] == 0 and d["dyb_nodes"][-1] == 0
    fy = CubicHermiteSpline(l, d["yb_nodes"], d["dyb_nodes"])
    assert np.max(np.abs(fy(d["l"]) - d["y_b"])) < 1e-12
    assert float(d["y_min"]) < 0.9 and abs(float(np.min(d["y_b"])) - float(d["y_min"])) < 1e-3


# ---------------------------------------------------------------- the pyoomph side (slow)
def _run_cc(*args, timeout=3600):
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    return subprocess.run([CC_PY, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
@needs_venv
def test_pyoomph_rigid_channel(tmp_path):
    out = tmp_path / "rigid.json"
    r = _run_cc(os.path.join(CC, "step1.py"), "rigid", "--level", "q1", "--result", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert abs(res["p_upstream"] - 4.8) < 1e-6


@pytest.mark.slow
@needs_venv
@pytest.mark.skipif(not os.path.exists(SHAPE), reason="shape not exported")
def test_pyoomph_frozen_wall_matches_bifurc(tmp_path, channel):
    """Step 1b on pyoomph's coarser grid q1 against bifurc's medium frozen wall (bifurc coarse
    is 0.06 off at this Re): p_mid to 1e-2 (measured 0.0065; q2 0.0020), the inlet pressure
    to 2e-3 (measured 8e-4)."""
    out = tmp_path / "frozen.json"
    r = _run_cc(os.path.join(CC, "step1.py"), "frozen", "--level", "q1", "--no-eigen", "--result", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    d = np.load(SHAPE)
    ch = channel("medium")
    fw = FrozenWall(ch.model, beam_dofs_from_shape(ch.model, {k: d[k] for k in d.files}))
    Uf, _ = fw.steady(make_parameters(re=490.0, c_lambda=100.0))
    obs = ch.observables(fw.full(Uf))
    assert abs(res["p_mid"] - obs["p_mid"]) < 1e-2
    assert abs(res["p_upstream"] - obs["p_upstream"]) < 2e-3


@pytest.mark.slow
@needs_venv
def test_pyoomph_fsi_wall_mode_decays(tmp_path):
    """Step 2 on pyoomph's coarser grid q1: the c_lambda = 1600 upper-branch wall mode at
    Re 199 decays with bifurc's rate (fine: -0.10254 + 1.16245i; q1 gave -0.10256)."""
    out = tmp_path / "step2.json"
    r = _run_cc(os.path.join(CC, "step2.py"), "c1600", "--level", "q1", "--no-folds", "--result", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    wall = [e for e in res["upper_199"]["eigenvalues"] if 1.0 < e[1] < 1.3]
    assert wall and abs(wall[0][0] - (-0.10254)) < 0.01


@pytest.mark.slow
@needs_venv
def test_pyoomph_newton_jump_lands_on_bifurc_upper_state(tmp_path, coarse):
    """crosscheck/inflated.py: pyoomph's Newton from its upper state at Re 192.21 straight to
    202.2 (c_lambda 1600) lands on the upper branch, not on another state: y_max as bifurc's
    upper state (coarse 1.088936, pyoomph q1 1.088882: within the two meshes' 1e-3), and the
    state does not move when re-solved with the time steppers made steady."""
    out = tmp_path / "jump.json"
    r = _run_cc(os.path.join(CC, "inflated.py"), "--path", "192.21,202.2", "--result", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    upper = coarse.observables(coarse.with_parameters(make_parameters(re=202.2, c_lambda=1600.0)).steady(branch="upper").U)
    assert abs(res["path"][-1]["y_max"] - upper["y_max"]) < 1e-3
    assert res["steady_resolve"]["max_change"] < 1e-8
