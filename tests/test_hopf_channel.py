"""The Hopf points this model has: c_lambda = 100, lower (collapsed) branch (docs/REFERENCE.md).

Coarse regression pins (this code's own values, parallel outlet), from
`bifurc branch --c-lambda 100 --re-start 400 --re-stop 500 --stability` on coarse: four
complex pairs cross into the right half plane,

    Re 429.832601, omega 0.914448;   Re 448.097330, omega 0.641054;
    Re 457.778571, omega 1.329928;   Re 470.548844, omega 0.393729

and the unstable count goes 0 -> 2 -> 4 -> 6 -> 8.  The fourth lay between the trusted
discs of the targets 0 and 1i and was missed until the band search covered the axis
(bifurc.stability.AXIS_STRIP).  The first and the fourth are found independently by the
minimally augmented Hopf system of continuation/hopfcurve.py (bifurc neutral): Re 429.8326,
omega 0.91445; Re 470.548844, omega 0.393729.  Here: short traces across both.
(These coarse points are not converged in the mesh: medium has none of them; docs/results.md.)
"""
import numpy as np
import pytest

from bifurc.branches import branch_summary, trace_branch
from bifurc.params import make_parameters

FIRST_HOPF = (429.832601, 0.914448)
GAP_HOPF = (470.548844, 0.393729)     # between the discs of the targets 0 and 1i


def _backend():
    try:
        import slepc4py  # noqa: F401
        return "slepc"
    except ImportError:
        return "arpack"


@pytest.fixture(scope="module")
def across_first_hopf(first_hopf_trace):
    return first_hopf_trace.data          # the continuation Branch of the shared trace (conftest)


def test_first_hopf_point_of_the_lower_branch(across_first_hopf):
    b = across_first_hopf
    s = branch_summary(b)
    hopf = [sp for sp in s["special_points"] if sp["kind"] == "hopf"]
    assert len(hopf) == 1
    h = hopf[0]
    print("Hopf:", h)
    assert h["branch"] == "lower" and h["stability"] == "lost"
    assert abs(h["mu_real"]) < 1e-6
    assert h["re"] == pytest.approx(FIRST_HOPF[0], rel=1e-6)
    assert h["omega"] == pytest.approx(FIRST_HOPF[1], rel=1e-5)
    assert h["period"] == pytest.approx(2 * np.pi / h["omega"], rel=1e-12)
    counts = [p["unstable_count"] for p in s["points"]]
    assert counts[0] == 0 and counts[-1] == 2
    assert all(p["branch"] == "lower" and p["leading_eigenvalues"] for p in s["points"])


def test_critical_eigenvector(coarse, across_first_hopf):
    """J phi = i omega B phi at the located point (the pencil of docs/MODEL.md)."""
    sp = [s for s in across_first_hopf.special_points if s.kind == "hopf"][0]
    par = make_parameters(re=sp.param, c_lambda=100.0)
    J, B = -coarse.model.jacobian(sp.state, None, par), coarse.model.mass(sp.state, par)
    phi = sp.data["eigenvector_real"] + 1j * sp.data["eigenvector_imag"]
    r = J @ phi - 1j * sp.data["omega"] * (B @ phi)
    assert np.linalg.norm(r) < 1e-6 * np.linalg.norm(J @ phi)


def test_the_hopf_point_between_two_targets_is_found(coarse, tmp_path):
    """The default band (targets 0, 1i, 2i, 3i) leaves the axis near 0.4i outside its
    trusted discs at these states; the band search adds targets there and the crossing of
    the pair 0.3937i is located (and the count goes 6 -> 8)."""
    par = make_parameters(re=468.0, c_lambda=100.0)
    b = trace_branch(coarse, par, 468.0, 473.0, ds=3.0, out=str(tmp_path / "g.npz"),
                     stability={"nev": 6, "band": (3.0, 4), "backend": _backend()})
    s = branch_summary(b)
    hopf = [sp for sp in s["special_points"] if sp["kind"] == "hopf"]
    assert len(hopf) == 1 and hopf[0]["stability"] == "lost" and abs(hopf[0]["mu_real"]) < 1e-6
    assert hopf[0]["re"] == pytest.approx(GAP_HOPF[0], rel=1e-6)
    assert hopf[0]["omega"] == pytest.approx(GAP_HOPF[1], rel=1e-5)
    counts = [p["unstable_count"] for p in s["points"]]
    assert counts[0] == 6 and counts[-1] == 8
    assert "strip |Re mu| <= 0.05" in s["statistics"]["eigen_band"]


# The cycles' law Re - Re_0 = a A^2 of the coarse first Hopf point from the orbit solver
# (`bifurc orbit --re 429.9 --c-lambda 100 --branch lower --from-hopf --steps N --amplitude
# 0.05`: cycles at A = 0.05 and 0.025 of the N-step BDF2 period map; docs/results.md, criticality
# study): a = -0.44, 6.64, 8.14, 8.328 at N = 20, 40, 80, 160.
CYCLES_LAW_N160 = 8.328


def test_first_lyapunov_coefficient_of_the_first_hopf_point(across_first_hopf):
    """The normal form at the located point (continuation.normalform): l1 < 0, supercritical,
    and the law of the small cycles it predicts, a = p2 / 4 in the orbit solver's amplitude
    A, against the cycles of the period map: 8.3185 against 8.328 at N = 160 (what is left,
    1.1e-3 relative, is the map's O(h^2) and the cycles' finite amplitude: N = 80 gave 8.14)."""
    h = [sp for sp in branch_summary(across_first_hopf)["special_points"] if sp["kind"] == "hopf"][0]
    assert h["criticality"] == "supercritical" and h["l1"] < 0
    assert h["law"] == pytest.approx(CYCLES_LAW_N160, rel=5e-3)
    assert h["l1"] == pytest.approx(-0.0857523, rel=1e-5)    # this code's value, for regressions


def test_lyapunov_coefficient_along_the_neutral_curve(coarse, across_first_hopf):
    """hopf_curve(lyapunov=True) from the located point towards lower c_lambda: l1 at the
    first curve point is the one-parameter value at the Hopf point (-0.0857523), and at the
    last point it equals continuation.normalform on the one-parameter channel problem at that
    point's c_lambda (the curve's SliceAtP2 and complex-step derivatives against
    ChannelProblem's); no Bautin point on this short stretch (l1 < 0 throughout)."""
    from bifurc.curves import ChannelTwoParameters
    from bifurc.problem import ChannelProblem
    from continuation import ContinuationParameters, hopf_curve
    from continuation.normalform import first_lyapunov
    h = [sp for sp in across_first_hopf.special_points if sp.kind == "hopf"][0]
    base = make_parameters(re=h.param, c_lambda=100.0)
    params = ContinuationParameters(ds=5.0, ds_max=5.0, direction=-1, p_min=90.0, p_max=100.0,
                                    max_steps=2, newton_tol=1e-9)
    branch, _ = hopf_curve(ChannelTwoParameters(coarse, base), h.state, h.param, 100.0,
                           abs(h.data["omega"]), params, omega_weight=1e4, state_weight=1e4,
                           lyapunov=True, spectrum=False)
    l1 = branch.observable("l1")
    assert len(branch) == 3 and np.all(l1 < 0) and not branch.special("bautin")
    assert l1[0] == pytest.approx(-0.0857523, rel=1e-5)
    re, c, omega = branch.observable("p1")[-1], branch.p[-1], branch.observable("omega")[-1]
    u = np.asarray(branch.resume["u"])[:coarse.model.n]              # the last point's state
    one = ChannelProblem(coarse, base.replace(c_lambda=float(c), re=float(re)), energy=False)
    assert first_lyapunov(one, u, float(re), float(omega)).l1 == pytest.approx(l1[-1], rel=1e-6)
    assert abs(l1[-1] - l1[0]) > 1e-6                       # it did move along the curve


def test_stability_hopf_locates_the_nearest_hopf_point_and_its_normal_form(coarse, across_first_hopf):
    """`bifurc stability --hopf` (bifurc.resolution.nearest_hopf): from the steady state at Re 431 the
    pair nearest the axis is continued by Newton on the Hopf system to the located point of
    the trace (FIRST_HOPF), with the same l1 as the trace's (-0.0857523)."""
    from bifurc.resolution import nearest_hopf
    from bifurc.problem import ChannelProblem
    from bifurc.stability import spectrum
    from channel.steady import solve_steady
    h = [sp for sp in across_first_hopf.special_points if sp.kind == "hopf"][0]
    par = make_parameters(re=431.0, c_lambda=100.0)
    U = solve_steady(coarse.model, par, h.state).x
    sp = spectrum(ChannelProblem(coarse, par), U, par.re, nev=6, band=(3.0, 4), backend=_backend())
    out = nearest_hopf(coarse, par, U, sp.eigenvalues)
    assert out["from_eigenvalue"][0] > 0                         # unstable at 431
    assert out["re"] == pytest.approx(FIRST_HOPF[0], rel=1e-6)
    assert out["omega"] == pytest.approx(FIRST_HOPF[1], rel=1e-5)
    assert out["criticality"] == "supercritical"
    assert out["l1"] == pytest.approx(-0.0857523, rel=1e-5)
