"""Hard cases that must stay numerically stable (issue 13, part 2), the long ones (all
@pytest.mark.slow; the fast ones are in tests/test_hard_cases.py).  Coarse mesh.

- the lower branch at c_lambda = 500 up to Re = 400 with both laws (the original work's law
  comparison point): converged, y_min falling along the branch, the laws close where the wall
  is nearly flat and further apart where it is collapsed, the energy budget closing; and 50
  time units from the perturbed steady state at Re = 400 (stable there by its eigenvalues):
  the perturbation decays at the rate and frequency of the least-damped eigenvalue;
- near the cusp: the folds of the Re traces against the ends of the fold curves and the cusp
  normal form (fold separation ~ (c_cusp - c)^(3/2));
- a strongly collapsed wall: c_lambda = 100, Re = 500, y_min < 0.4;
- tiny steps through the fold pair: ds = ds_max = 0.01 finds the pinned folds;
- a very soft wall, c_lambda = 10, at Re = 100: p_e = 1.95 converges (blown up to y_max 3.3);
  p_e = 4 is reached past two limit points in p_e; p_e = 0 has no state on the branch from
  the soft-wall start (the spine mesh inverts first), and the error says what the trace met.
"""
import numpy as np
import pytest

from bifurc.branches import branch_labels, continuation_parameters, trace_branch
from bifurc.cycles import ChannelDAE
from bifurc.params import ParameterError, make_parameters
from bifurc.problem import ChannelProblem
from bifurc.stability import spectrum
from continuation import continuation
from channel.steady import smallest_area_ratio, solve_steady
from solvers.timestep import integrate
from test_branch import COARSE_FOLDS
from test_hard_cases import C_NEAR_CUSP, CUSP, FOLDS_NEAR_CUSP

pytestmark = pytest.mark.slow

C500 = 500.0


@pytest.fixture(scope="module")
def lower_500(coarse):
    """The c_lambda = 500 trace Re 190 -> 400 for each law, with its Re = 400 end polished."""
    out = {}
    for law in ("new", "old"):
        b = trace_branch(coarse, make_parameters(re=190.0, c_lambda=C500, law=law), 190.0, 400.0, ds=0.5,
                         store_states="all")
        end = coarse.with_parameters(make_parameters(re=400.0, c_lambda=C500, law=law)).steady(guess=b.states[len(b) - 1])
        out[law] = b, end
    return out


def test_lower_branch_c500_to_re400_both_laws(lower_500):
    """Measured on coarse (new / old law): folds 204.56429 / 204.56438 and 202.52166 /
    202.52199, y_min at Re = 400 0.5227145 / 0.5226959, residual ~1e-13, consistent
    imbalance ~1e-16, published imbalance -6.3e-4."""
    for law, (b, end) in lower_500.items():
        labels = branch_labels(b)
        ymin = np.asarray(b.observables["y_min"])
        lower = np.array([lab == "lower" for lab in labels])
        print(f"{law}: {len(b)} points, folds {[sp.param for sp in b.folds]}, y_min(400) "
              f"{end.observables['y_min']:.7f}, residual {end.newton['residual']:.1e}, imbalance "
              f"consistent {end.energy['imbalance_consistent']:.1e} published {end.energy['imbalance']:.2e}")
        assert b.stop_reason.startswith("reached p_max") and b.params[-1] == pytest.approx(400.0)
        assert len(b.folds) == 2 and all(sp.data["converged"] for sp in b.folds)
        assert labels[-1] == "lower" and lower.sum() > 50
        # the wall collapses further as Re grows along the whole lower branch
        assert np.all(np.diff(np.asarray(b.params)[lower]) > 0)
        assert np.all(np.diff(ymin[lower]) < 0)
        assert end.newton["residual"] < 1e-9
        assert 0.4 < end.observables["y_min"] < 0.6 and end.observables["y_max"] == 1.0
        assert abs(end.energy["imbalance_consistent"]) < 1e-9
        assert abs(end.energy["imbalance"]) < 2e-3
    # the laws differ only in the bending moment (by 1/lambda), so the folds nearly coincide
    f_new, f_old = ([sp.param for sp in lower_500[law][0].folds] for law in ("new", "old"))
    assert f_new == pytest.approx(f_old, abs=1e-3)


def test_laws_differ_more_as_the_wall_collapses(coarse, lower_500):
    """The laws differ only in the bending moment, c_kappa theta' against c_kappa theta' /
    lambda, and the stretch lambda - 1 grows with the deflection: along the c_lambda = 500
    lower branch (Re 205 ... 400, 1 - y_min 0.2 ... 0.48) the wall-shape difference relative
    to the deflection must grow with the deflection and stay small (the laws "close").  At
    each Re the old-law state is Newton's from the new-law one.  Measured: 7.1e-5 at Re 190 on
    the upper branch (deflection 0.24), 1.17e-4 at Re 400 (0.48); the nearly-flat comparison
    (c_lambda = 1e6) is tests/test_steady.py's."""
    b, end = lower_500["new"]
    labels = branch_labels(b)
    rel, defl = [], []
    for re in (205.0, 250.0, 300.0, 400.0):
        i = min((k for k in range(len(b)) if labels[k] == "lower"), key=lambda k: abs(b.params[k] - re))
        new = make_parameters(re=b.params[i], c_lambda=C500)
        old = new.replace(law="old")
        U_new = solve_steady(coarse.model, new, b.states[i]).x
        res = solve_steady(coarse.model, old, U_new)
        y_new, y_old = (ChannelDAE(coarse, new).wall(x) for x in (U_new, res.x))
        defl.append(np.max(np.abs(y_new - 1.0)))
        rel.append(np.max(np.abs(y_new - y_old)) / defl[-1])
        print(f"Re = {b.params[i]:.3f}: deflection {defl[-1]:.4f}, max |y_new - y_old| / deflection "
              f"{rel[-1]:.3e}, old-law residual {res.residual:.1e}")
        assert res.residual < 1e-9
    assert np.all(np.diff(defl) > 0)
    assert np.all(np.diff(rel) > 0)
    assert max(rel) < 1e-3


@pytest.mark.parametrize("law", ["new", "old"])
def test_lower_branch_c500_re400_perturbation_decays(coarse, lower_500, law):
    """`bifurc stability` first: the Re = 400 lower-branch state is stable, least-damped pair
    mu = -0.0589 +- 0.2525i (coarse, both laws).  Then the "perturb" start of `bifurc cycle`
    (the steady state of c_lambda * 1.01) run at c_lambda = 500, BDF2 for 50 time units at dt = 0.05: the
    deviation of p_mid decays (last 10 time units < 0.2 x the first 10), y_min stays within
    0.01 of its steady value, the consistent energy budget closes at every step, and a fit of
    a damped cosine plus a decaying exponential to p_mid - p_mid_steady over t in [20, 50]
    gives the decay rate of the eigenvalue to 5 % and its frequency to 2 % (measured, new law:
    -0.0580 and 0.2521)."""
    from scipy.optimize import curve_fit
    par = make_parameters(re=400.0, c_lambda=C500, law=law)
    U0 = lower_500[law][1].U
    sp = spectrum(ChannelProblem(coarse, par), U0, 400.0)
    lead = sp.eigenvalues[np.argmax(sp.eigenvalues.real)]
    print(f"{law}: {sp.unstable_count} unstable, least damped {lead:.6f}, band {sp.band}")
    assert sp.unstable_count == 0 and abs(lead.imag) > 0.1
    # the "perturb" start of run_cycle (bifurc.cycles.start_state) from this steady state,
    # integrated without the stop rule (its decay test may end the run before t = 50)
    U_start = solve_steady(coarse.model, par.replace(c_lambda=1.01 * C500), U0).x
    r = integrate(ChannelDAE(coarse, par), U_start, 0.0, t_end=50.0, dt=0.05, newton_rtol=1e-10)
    t = np.asarray(r.series["t"])
    d = np.asarray(r.series["p_mid"]) - lower_500[law][1].observables["p_mid"]
    y = np.asarray(r.series["y_min"])
    first, last = np.max(np.abs(d[t <= 10])), np.max(np.abs(d[t >= 40]))
    imb = float(np.nanmax(np.abs(np.asarray(r.series["imbalance_consistent"])[1:])))
    print(f"steady p_mid {lower_500[law][1].observables['p_mid']:.6f}; max |dp_mid| over t <= 10: {first:.3e}, t >= 40: "
          f"{last:.3e}; max |y_min - steady| {np.max(np.abs(y - lower_500[law][1].observables['y_min'])):.2e}; "
          f"consistent imbalance max {imb:.1e}; {r.stats.steps} steps, {r.stats.wall_seconds:.0f} s")
    assert r.t == pytest.approx(50.0)
    assert last < 0.2 * first
    assert np.max(np.abs(y - lower_500[law][1].observables["y_min"])) < 0.01
    assert imb < 1e-8
    sel = t >= 20.0

    def model(t, a, b, sigma, omega, c, lam):
        return np.exp(sigma * t) * (a * np.cos(omega * t) + b * np.sin(omega * t)) + c * np.exp(lam * t)

    p, _ = curve_fit(model, t[sel], d[sel], p0=[0.01, 0.01, -0.05, 0.3, 0.0, -0.1], maxfev=20000)
    print(f"fit over t in [20, 50]: decay {p[2]:.5f}, omega {p[3]:.5f}; eigenvalue {lead:.5f}")
    assert p[2] == pytest.approx(lead.real, rel=0.05)
    assert abs(p[3]) == pytest.approx(abs(lead.imag), rel=0.02)


def test_strongly_collapsed_wall_c100_re500(coarse):
    """c_lambda = 100, Re = 500 on the lower branch (steady_on_branch: the trace from low Re
    through both limit points).  Measured on coarse: folds 208.924 / 207.049, y_min 0.37678,
    residual 5e-14, consistent imbalance 5e-16, published imbalance 1.6e-2 (the boundary forms
    degrade as the outflow behind the collapse stops being parallel)."""
    st = coarse.with_parameters(make_parameters(re=500.0, c_lambda=100.0)).steady(branch="lower")
    print(f"branch {st.branch}, folds {st.newton['folds_passed']}, y_min {st.observables['y_min']:.6f}, "
          f"residual {st.newton['residual']:.1e}, imbalance consistent {st.energy['imbalance_consistent']:.1e} "
          f"published {st.energy['imbalance']:.2e}, {st.timing['total_s']:.0f} s")
    assert st.branch == "lower" and len(st.newton["folds_passed"]) == 2
    assert st.newton["residual"] < 1e-9
    assert 0.2 < st.observables["y_min"] < 0.4
    assert abs(st.energy["imbalance_consistent"]) < 1e-9


def test_tiny_steps_through_the_fold_pair(coarse):
    """ds = ds_max = 0.01 from Re 201.7 to 202.5 at c_lambda = 1600 (about 500 steps): both
    folds found, located as the pinned ones of test_branch.py (measured: to 1e-13)."""
    st = coarse.with_parameters(make_parameters(re=201.7, c_lambda=1600.0)).steady()
    prm = continuation_parameters(201.7, 202.5, ds=0.01).replace(ds_max=0.01, max_steps=5000)
    b = continuation(ChannelProblem(coarse, st.par), st.U, 201.7, prm)
    tp = np.asarray(b.tangent_params)
    print(f"{len(b)} points, statistics {dict(b.statistics)}, folds {[repr(sp.param) for sp in b.folds]}")
    assert b.stop_reason.startswith("reached p_max") and len(b) > 300
    assert np.max(b.step_sizes) <= 0.01 + 1e-15
    assert int(np.sum(np.diff(np.sign(tp)) != 0)) == 2
    assert len(b.folds) == 2
    for sp, (re, ymin) in zip(b.folds, COARSE_FOLDS):
        assert sp.data["converged"]
        assert sp.param == pytest.approx(re, rel=1e-6)
        assert sp.observables["y_min"] == pytest.approx(ymin, rel=1e-6)


def test_cusp_folds_against_the_fold_curve_and_the_normal_form(coarse):
    """Near a cusp the fold separation is K (c_cusp - c)^(3/2) to leading order.  Traces at
    c_lambda = 3100 and 3160 (ds = 0.05) give K and, from their ratio, c_cusp, to compare with
    the cusp of the fold curve (CUSP); the separation at C_NEAR_CUSP predicted from them must
    match the one traced there (test_hard_cases.py), and the fold curves continued from the
    3100 folds to c_lambda = C_NEAR_CUSP must end on the folds of that trace."""
    from bifurc.curves import fold_curve_of_channel
    gaps, traced = {}, {}
    for c in (3100.0, 3160.0, C_NEAR_CUSP):
        b = trace_branch(coarse, make_parameters(re=201.3, c_lambda=c), 201.3, 201.8, ds=0.05)
        f = sorted(sp.param for sp in b.folds)
        assert len(f) == 2 and all(sp.data["converged"] for sp in b.folds)
        gaps[c], traced[c] = f[1] - f[0], f
    (c1, g1), (c2, g2) = (3100.0, gaps[3100.0]), (3160.0, gaps[3160.0])
    r = (g1 / g2) ** (2 / 3)
    c_cusp = (r * c2 - c1) / (r - 1)
    K = g2 / (c_cusp - c2) ** 1.5
    predicted = K * (c_cusp - C_NEAR_CUSP) ** 1.5
    print(f"separations {gaps}; normal form: c_cusp {c_cusp:.3f} (fold curve {CUSP[0]}), "
          f"predicted separation at {C_NEAR_CUSP:g}: {predicted:.4e}")
    assert c_cusp == pytest.approx(CUSP[0], rel=2e-3)
    assert gaps[C_NEAR_CUSP] == pytest.approx(predicted, rel=0.05)
    result = fold_curve_of_channel(coarse, make_parameters(c_lambda=3100.0), 3100.0, C_NEAR_CUSP,
                                   re_start=201.3, re_stop=201.8, trace_ds=0.05, ds=20.0)
    ends = sorted(float(cv.observables["p1"][-1]) for cv in result["curves"])
    print("fold curves end at c_lambda", [cv.params[-1] for cv in result["curves"]], "Re", [repr(e) for e in ends])
    assert all(cv.params[-1] == pytest.approx(C_NEAR_CUSP, abs=1e-9) for cv in result["curves"])
    assert ends == pytest.approx(traced[C_NEAR_CUSP], abs=1e-6)
    assert ends == pytest.approx(FOLDS_NEAR_CUSP, abs=1e-6)      # the pin of the fast test


SOFT = make_parameters(re=100.0, c_lambda=10.0)


def test_soft_wall_at_low_re(coarse):
    """c_lambda = 10, Re = 100, p_e = 1.95 (the soft-wall start at channel.steady.FLAT_RE = 190,
    then down in Re; tests/test_steady.py takes the same wall up to Re 300 past its six limit
    points).  Measured on coarse: y_max 3.3217, P 4.5665, residual 2e-14, published imbalance
    -2.5e-4.  The Poiseuille pressure at the beam midpoint, 12 (Ld + L/2) / Re = 3.9, is twice
    p_e: the wall is blown up to more than three channel widths, and the wider channel needs
    less driving work than the rigid one, P < 12 (Lu + L + Ld) / Re = 4.8."""
    st = coarse.with_parameters(SOFT).steady()
    print(f"y_min {st.observables['y_min']}, y_max {st.observables['y_max']:.4f}, P {st.energy['P']:.4f}, "
          f"residual {st.newton['residual']:.1e}, imbalance consistent {st.energy['imbalance_consistent']:.1e} "
          f"published {st.energy['imbalance']:.1e}, start Re {st.newton['start_re']}, {st.timing['total_s']:.0f} s")
    assert st.newton["residual"] < 1e-9 and abs(st.energy["imbalance_consistent"]) < 1e-9
    assert st.observables["y_min"] == 1.0 and st.observables["y_max"] > 3.0
    assert 4.0 < st.energy["P"] < 4.8


def test_soft_wall_no_state_at_re100_without_external_pressure(coarse):
    """c_lambda = 10, Re = 100, p_e = 0: no steady state on the branch from the soft-wall
    start.  Down in Re from FLAT_RE = 190 the wall inflates (the transmural pressure grows
    as 12 (Ld + L/2) / Re); natural continuation stops near the first limit point (at Re
    115.262 in this module, 117.929 in a fresh process), the arclength trace from there
    (bifurc.reach._trace_to_target) turns at the limit points Re = 115.24994 and 118.93847
    (both refined by Newton on the minimally augmented system, step < 1e-10; from the two
    starts they agree to 3e-13, the inversion point to 2e-12) and
    heads down in Re again until the spine mesh inverts at Re = 110.74581309 (a triangle's
    deformed area through zero, located as an event to 1e-12 in the area ratio, ~1e-10 in
    Re): the wall, y_max 3.31, has moved further than the straight spines can follow, so the
    states beyond (the trace went on, measured, to three more limit points, 106.653 the
    lowest Re, and stalled at Re 111.73 with inverted elements) are no flow.  Pinned to 1e-8
    (the last digit given; the locators and the two starts agree far below it)."""
    with pytest.raises(ParameterError) as err:
        coarse.with_parameters(SOFT.replace(p_e=0.0)).steady()
    found, text = err.value.found, str(err.value)
    print(text, found)
    assert text.startswith("no steady state at Re = 100 (c_lambda = 10, p_e = 0): the trace down in "
                           "Re from the start at Re = 190")
    assert ("arclength): limit points passed at Re = 115.2499, 118.9385; the mesh inverts at Re = "
            "110.7458 (y_max 3.313" in text)
    assert found["folds"] == pytest.approx([115.24993649, 118.93847061], abs=1e-8)
    assert found["stop"] == "mesh inverts"
    assert found["stopped_at"] == pytest.approx(110.74581309, abs=1e-8)
    assert 100.0 < found["stopped_at"] < min(found["folds"])     # below the first fold, above the target
    assert 3.2 < found["y_max"] < 3.4
    U, at = err.value.last_state         # what the path reached, for the commands to save
    assert at.re == pytest.approx(110.74581309, abs=1e-8) and at.c_lambda == 10
    assert abs(smallest_area_ratio(coarse.model, U)) < 1e-10     # the event located to 1e-12


def test_soft_wall_high_external_pressure_past_its_limit_points_in_p_e(coarse):
    """c_lambda = 10, Re = 100, p_e = 4.  No low-Re start exists: the parameter path at
    FLAT_RE (c_lambda 1600 -> 10, p_e 1.95 -> 4) meets a limit point in p_e near 3.80 and
    stalls (NewtonError).  At Re 190 itself the trace in p_e from 1.95 wanders through 23
    limit points in p_e between 2.09 and 3.03 (a collapsed soft wall, y_min ~ 0.5, measured)
    without reaching 4 in 400 steps; so steady_at (bifurc.reach._by_external_pressure)
    takes the p_e = 1.95 state at the target Re 100 (the inflated upper branch, y_max 3.32)
    and traces in p_e there: two limit points, p_e = 3.99360413 (y_max 1.637) and
    3.95470345 (y_max 1.472), then p_e = 4 is crossed on the third piece of the S, named
    "lower" (one branch on per limit point, as in Re).  Measured: y_min 0.974322, y_max
    1.502270 (the pressure on the wall straddles p_e: 3.9985 at the beam start, 4.0793 at
    its midpoint, 3.5342 at its end; the wall bulges out and dips in), P 4.61482, residual 3e-15,
    consistent imbalance -4e-16, published 1.4e-5.  The folds agree to 4e-12 between a run
    from the polished and from the unpolished p_e = 1.95 state; pinned to 1e-8."""
    from bifurc.reach import steady_at
    par = SOFT.replace(p_e=4.0)
    U, label, info = steady_at(coarse, par)
    st = coarse.with_parameters(par).steady(guess=U)
    print(label, info, {k: st.observables[k] for k in ("y_min", "y_max")}, st.energy["P"],
          st.newton["residual"], st.energy["imbalance_consistent"], st.energy["imbalance"])
    assert st.newton["residual"] < 1e-9 and abs(st.energy["imbalance_consistent"]) < 1e-9
    assert label == "lower" and info["start_re"] == 190.0 and info["folds"] == []
    assert info["p_e_folds"] == pytest.approx([3.99360413, 3.95470345], abs=1e-8)
    assert st.observables["y_min"] == pytest.approx(0.974322, abs=1e-6)
    assert st.observables["y_max"] == pytest.approx(1.502270, abs=1e-6)
    assert st.energy["P"] == pytest.approx(4.61482, abs=1e-5)
    assert smallest_area_ratio(coarse.model, st.U) > 0.5
