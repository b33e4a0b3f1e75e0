"""Pictures and ParaView files of the flow (bifurc.flow, `bifurc plot FILE --flow`): the
fields on the deformed mesh, the VTK files read back with meshio (point data, moving node
coordinates), an eigenvector's animation and an orbit's period as .pvd series."""
from __future__ import annotations

import json
import os
import re

import meshio
import numpy as np
import pytest

from bifurc import flow
from bifurc import Channel
from bifurc.cli import main
from bifurc.params import make_parameters
from bifurc.problem import ChannelProblem
from bifurc.stability import spectrum


@pytest.fixture(scope="module")
def state():
    ch = Channel("coarse")
    par = make_parameters(re=205.0, c_lambda=1600.0)
    st = ch.with_parameters(par).steady(branch="lower")
    return ch, par, st.U


def test_fields_hold_the_state_on_the_moved_nodes(state):
    ch, par, U = state
    model = ch.model
    disp, u, p = flow.fields(ch, U)
    x, y = model.V.doflocs
    # the inlet carries the Poiseuille profile, the walls no slip
    inlet = model.inlet_nodes
    assert np.allclose(u[0, inlet], 6 * y[inlet] * (1 - y[inlet]), atol=1e-14)
    assert np.abs(u[:, np.isclose(y, 0.0)]).max() == 0.0
    # the mesh moves with the wall (S q) only where the spine map reaches: not upstream
    assert np.abs(disp[:, x < -1e-9]).max() == 0.0 and np.abs(disp[1]).max() > 0.05
    # the collapsed wall: the moved upper-wall nodes lie at the wall's y_min
    top = np.isclose(y, 1.0)
    assert (y + disp[1])[top].min() == pytest.approx(ch.observables(U)["y_min"], abs=1e-3)
    # P1 pressure: vertex values as they are, mid-edge nodes the means of their edges
    ed = model.V.element_dofs
    assert np.allclose(p[ed[3]], 0.5 * (p[ed[0]] + p[ed[1]]), atol=1e-15)
    assert np.array_equal(p[:ch.cmesh.mesh.p.shape[1]], model.split(U)[1])


def test_the_vtu_file_reads_back_with_its_fields_and_moved_points(state, tmp_path):
    ch, par, U = state
    path = flow.to_vtk(ch, U, tmp_path / "s.vtu")
    m = meshio.read(path)
    disp, u, p = flow.fields(ch, U)
    assert m.cells[0].type == "triangle6" and len(m.cells[0].data) == ch.cmesh.n_triangles
    assert set(m.point_data) == {"velocity", "pressure", "displacement"}
    assert np.allclose(m.points[:, :2].T, ch.model.V.doflocs + disp, atol=1e-12)
    assert np.allclose(m.point_data["velocity"][:, :2].T, u, atol=1e-12)
    assert np.allclose(m.point_data["pressure"], p, atol=1e-12)


def test_an_eigenvector_animates_over_its_period(state, tmp_path):
    ch, par, U = state
    sp = spectrum(ChannelProblem(ch, par), U, par.re, band=(3.0, 4))
    lam = np.asarray(sp.eigenvalues)
    k = int(np.argmax(np.where(lam.imag > 1e-3, lam.real, -np.inf)))
    phi, omega = sp.eigenvectors[:, k], float(lam[k].imag)
    fig = flow.plot_flow(ch, U, tmp_path / "mode.png", mode=phi)
    assert len(fig.axes) == 4 and os.path.getsize(tmp_path / "mode.png") > 10_000   # two panels, two colorbars
    frames, A = 8, 0.02
    pvd = flow.to_vtk(ch, U, tmp_path / "mode.pvd", mode=phi, omega=omega, frames=frames, amplitude=A)
    text = open(pvd).read()
    steps = [float(t) for t in re.findall(r'timestep="([^"]+)"', text)]
    assert len(steps) == frames and steps[1] == pytest.approx(2 * np.pi / omega / frames, rel=1e-9)
    base = meshio.read(flow.write_vtu(ch, U, tmp_path / "base.vtu")).points
    moved = [meshio.read(tmp_path / f"mode_{i:04d}.vtu").points for i in range(frames)]
    wall = [np.abs(m[:, 1] - base[:, 1]).max() for m in moved]
    # the amplitude is the mode's largest wall displacement over a period, measured on the
    # beam's displacement dofs (the nodes between them follow the Hermite wall: near it)
    b = ch.model.b_slice
    over_period = max(np.abs(flow.mode_state(ch, phi, th, A)[b][::2]).max()
                      for th in np.linspace(0, 2 * np.pi, 721))
    assert over_period == pytest.approx(A, rel=1e-5)
    assert 0.5 * A < max(wall) < 1.5 * A
    assert np.abs(moved[0] - moved[frames // 2]).max() > A
    upstream = base[:, 0] < -1e-9
    assert all(np.abs(m[upstream] - base[upstream]).max() == 0.0 for m in moved)


def test_plot_flow_from_the_command_line(tmp_path, capsys):
    st = tmp_path / "st.npz"
    assert main(["steady", "--re", "150", "--out", str(st)]) == 0
    assert main(["plot", str(st), "--flow", "--vtk", str(tmp_path / "st.vtu")]) == 0
    assert os.path.getsize(tmp_path / "st_flow.png") > 10_000
    assert meshio.read(tmp_path / "st.vtu").point_data["velocity"].shape[1] == 3
    capsys.readouterr()
    assert main(["plot", str(st), "--flow", "--vtk", str(tmp_path / "st.pvd")]) == 2
    assert "holds one state" in capsys.readouterr().err
    assert main(["plot", str(st), "--index", "2"]) == 2
    assert "--index needs --flow" in capsys.readouterr().err
    assert main(["plot", str(st), "--flow", "--x-range", "3,1"]) == 2
    assert "x-range must be X0,X1 with X0 < X1" in capsys.readouterr().err


def test_an_orbit_file_gives_its_period_as_a_series(tmp_path, capsys):
    """A steady state is a periodic orbit of any period: the series of its 'orbit file' is
    the period map's states, all equal to it to the step tolerance, written as a .pvd."""
    ch = Channel("coarse")
    par = make_parameters(re=150.0, c_lambda=1600.0)
    U = ch.with_parameters(par).steady().U
    path = tmp_path / "o.npz"
    meta = {"params": ch.params_info(par), "mesh": ch.mesh_info(), "steps": 10}
    np.savez(path, kind="orbit", meta=json.dumps(meta), U0=U[None], T=[1.0], p=[150.0])
    assert main(["plot", str(path), "--flow", "--vtk", str(tmp_path / "o.pvd")]) == 0
    names = re.findall(r'file="([^"]+)"', open(tmp_path / "o.pvd").read())
    assert len(names) >= 11
    last = meshio.read(tmp_path / names[-1])
    first = meshio.read(tmp_path / names[0])
    assert np.abs(last.point_data["velocity"] - first.point_data["velocity"]).max() < 1e-7
    assert main(["plot", str(path), "--flow", "--index", "3"]) == 2
    assert "index must be in [0, 0]" in capsys.readouterr().err
