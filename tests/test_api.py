"""The Python API (bifurc.api, bifurc.results) on the coarse mesh: the tour of the README,
every result saved and loaded back on its own problem, and the errors a user meets.

The numbers are checked against values computed independently of the API: the coarse
limit points of c_lambda = 1600 (202.323204 and 201.853346: the engine's fold refinement,
pinned in tests/test_branch.py and converging to docs/REFERENCE.md's 202.3232 / 201.8535 on
finer meshes), the first lower-branch Hopf point of c_lambda = 100 (Re 429.832601, omega
0.914448, tests/test_hopf_channel.py), and on the neutral curve an eigen solve at every
checked point (a pair on the axis with the curve's omega), which the curve's own Newton does
not use.
"""
import json

import numpy as np
import pytest

import bifurc
from bifurc import ParameterError

FOLDS = (202.323204, 201.853346)
FIRST_HOPF = (429.832601, 0.914448)
# the crossing locator stops at |Re mu| <= 1e-8, and d Re mu / d Re ~ 2e-3 there: the located Re
# depends on the trace's steps to about 5e-6 (tests/test_accuracy.py: 429.8325967 against 429.8326009)
HOPF_RE_TOL, HOPF_OMEGA_TOL = 1e-5, 1e-6


@pytest.fixture(scope="module")
def ch():
    return bifurc.Channel("coarse", c_lambda=1600.0)


@pytest.fixture(scope="module")
def branch(ch, tmp_path_factory):
    out = tmp_path_factory.mktemp("api") / "b.npz"
    return ch.branch(re=(195.0, 215.0), out=str(out), store="all")


@pytest.fixture(scope="module")
def hopf_branch(first_hopf_trace):
    return first_hopf_trace                   # Re 424 -> 436 at c_lambda = 100 (conftest)


def test_the_tour_steady_branch_folds(ch, branch):
    st = ch.steady(re=200)
    assert st.branch == "upper" and st.par.re == 200.0 and st.par.c_lambda == 1600.0
    assert st.newton["residual"] < 1e-9 and 0.9 < st.observables["y_min"] <= 1.0
    folds = branch.folds
    assert [f.type for f in folds] == ["fold", "fold"]
    assert [f.value for f in folds] == pytest.approx(FOLDS, abs=2e-6)
    assert [f.branch for f in folds] == ["upper", "intermediate"]
    assert branch.hopf == [] and branch.param == "re" and branch.stop_reason.startswith("reached p_max")
    # the fold's state is a steady state there: R(U) = 0 at its own parameters
    f = folds[0]
    assert np.abs(f.channel.model.residual(f.U, None, f.par)).max() < 1e-8
    assert f.par.re == f.value


def test_a_trace_in_another_parameter(ch):
    br = ch.branch(c_lambda=(1600.0, 1700.0), re=150.0, ds=20.0)
    assert br.param == "c_lambda" and br.params[0] == 1600.0 and br.params[-1] == pytest.approx(1700.0)
    assert br.par.re == 150.0
    # its last point is the steady state there (Newton at fixed parameters from low Re agrees)
    direct = ch.steady(re=150.0, c_lambda=float(br.params[-1]))
    assert br.observable("y_min")[-1] == pytest.approx(direct.observables["y_min"], abs=1e-8)


def test_every_result_round_trips_through_its_file(ch, branch, tmp_path):
    st = ch.steady(re=190)
    sp = st.spectrum(nev=4, band=(1.0, 2))
    for result, name in ((st, "st.npz"), (sp, "sp.npz"), (branch, "br.npz"), (branch.folds[1], "fold.npz")):
        path = result.save(tmp_path / name)
        back = bifurc.load(path)
        assert type(back) is type(result) and back.par == result.par
        assert back.channel.spec == result.channel.spec
        assert json.dumps(back.to_json(), sort_keys=True) == json.dumps(result.to_json(), sort_keys=True)
    back = bifurc.load(tmp_path / "sp.npz")
    assert np.array_equal(back.eigenvalues, sp.eigenvalues) and np.array_equal(back.state.U, st.U)
    assert bifurc.load(tmp_path / "fold.npz").value == branch.folds[1].value


def test_a_loaded_result_rebuilds_exactly_its_problem(tmp_path):
    """Every parameter and model option survives the file: a loaded state's residual on the
    rebuilt problem is the original's, bit for bit (c_kappa given explicitly, the old law,
    the traction-free outlet, damping, a shorter downstream section)."""
    ch = bifurc.Channel("coarse", Ld=20.0, c_lambda=500.0, c_kappa=0.03, p_e=1.5, T=0.1, law="old",
                        outlet="traction-free", wall_damping=0.3, re=50.0)
    st = ch.steady()
    back = bifurc.load(st.save(tmp_path / "s.npz"))
    assert back.par == st.par and back.par.c_kappa == 0.03 and back.channel.spec == ch.spec
    assert back.channel.model.n == ch.model.n and back.channel.cmesh.Ld == 20.0
    r0 = ch.model.residual(st.U, None, st.par)
    r1 = back.channel.model.residual(back.U, None, back.par)
    assert np.array_equal(r0, r1)


def test_plots_and_flow(branch, tmp_path):
    fig = branch.plot()
    assert len(fig.axes) >= 2
    assert branch.plot(tmp_path / "b.png") == str(tmp_path / "b.png") and (tmp_path / "b.png").stat().st_size > 0
    st = branch.state()                    # the last stored point (the end of the trace)
    assert st.par.re == pytest.approx(215.0) and st.branch == "lower"
    assert len(st.plot_flow().axes) >= 1
    assert branch.folds[0].plot_flow(tmp_path / "f.png") is not None
    path = branch.folds[0].to_vtk(tmp_path / "f.vtu")
    assert (tmp_path / "f.vtu").exists() and path


def test_hopf_point_neutral_curve_and_its_file(hopf_branch, tmp_path):
    h = hopf_branch.hopf[0]
    assert h.type == "hopf" and h.branch == "lower"
    assert h.re == pytest.approx(FIRST_HOPF[0], abs=HOPF_RE_TOL)
    assert h.omega == pytest.approx(FIRST_HOPF[1], abs=HOPF_OMEGA_TOL)
    assert h.l1 is not None and h.criticality in ("supercritical", "subcritical")
    titles = [ax.get_title() for ax in h.plot().axes]                  # its mode's two parts
    assert h.eigenvector is not None and sum("eigenvector" in t for t in titles) == 2
    nc = bifurc.neutral_curve(h, c_lambda=(97.0, 103.0), ds=2.0, max_steps=3)
    c, re, omega = nc.c_lambda, nc.re, nc.omega
    assert c.min() < 100.0 < c.max() and np.all(np.diff(c) > 0)          # one curve, lower end first
    k = int(np.argmin(abs(c - 100.0)))
    assert c[k] == 100.0 and re[k] == pytest.approx(FIRST_HOPF[0], abs=HOPF_RE_TOL)
    assert omega[k] == pytest.approx(FIRST_HOPF[1], abs=HOPF_OMEGA_TOL)
    for i in (0, len(c) - 1):                 # the ends: an independent eigen solve at the state
        sp = nc.state(i).spectrum(nev=4, band=(1.5, 3))
        mu = sp.eigenvalues[np.argmin(abs(sp.eigenvalues - 1j * omega[i]))]
        assert abs(mu.real) < 1e-7 and mu.imag == pytest.approx(omega[i], abs=1e-7)
    with pytest.raises(ParameterError, match="store='all' to take states"):
        hopf_branch.steady(430.0, "lower")          # a trace that kept its special points' states only
    back = bifurc.load(nc.save(tmp_path / "nc.npz"))
    assert type(back) is bifurc.Curve and np.array_equal(back.c_lambda, c) and np.array_equal(back.re, re)
    assert back.par.c_lambda == 100.0 and back.type == "hopf"


def test_bad_input_names_the_parameter():
    with pytest.raises(ParameterError, match="mesh must be one of"):
        bifurc.Channel("nope")
    with pytest.raises(ParameterError, match="c_lambda must be > 0"):
        bifurc.Channel("coarse", c_lambda=-1)
    ch = bifurc.Channel("coarse")
    with pytest.raises(ParameterError, match="unknown parameter 'Re'"):
        ch.with_parameters(Re=3)
    with pytest.raises(ParameterError, match="exactly one parameter"):
        ch.branch(re=(190, 200), c_lambda=(1, 2))
    with pytest.raises(ParameterError, match="wall_mass"):
        ch.with_parameters(wall_mass=1.0)
    with pytest.raises(TypeError, match="with_parameters"):
        ch.steady(ch.par)
    with pytest.raises(ParameterError, match="re must be >|re = "):
        ch.steady(re=-5)
    with pytest.raises(ParameterError, match="needs a Hopf point"):
        bifurc.orbit(None)
    with pytest.raises(ParameterError, match="no such file"):
        bifurc.load("absent.npz")


@pytest.mark.slow
def test_orbit_from_a_hopf_point(hopf_branch, tmp_path):
    """bifurc.orbit from the coarse c_lambda = 100 Hopf point at N = 40 steps a period: the
    period map's Hopf point lies 0.44 past the equations' (docs/results.md, criticality
    study: Re_0 = 430.273), the cycles are supercritical with a = +6.6 (that study's N = 40
    law), and the trivial multiplier is 1."""
    orb = bifurc.orbit(hopf_branch.hopf[0], amplitude=0.05, steps=40)
    hs = orb.meta["hopf_start"]
    assert orb.criticality == "supercritical" and abs(hs["re_hopf_estimate"] - 430.273) < 0.01
    assert 6.0 < hs["law"] < 7.2 and orb.stable
    assert abs(orb.floquet[np.argmin(abs(orb.floquet - 1))] - 1) < 1e-4
    assert orb.period == pytest.approx(2 * np.pi / FIRST_HOPF[1], rel=0.01)
    back = bifurc.load(orb.save(tmp_path / "o.npz"))
    assert np.array_equal(back.floquet, orb.floquet) and back.par == orb.par
