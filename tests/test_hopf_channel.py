"""The Hopf points this model has: c_lambda = 100, lower (collapsed) branch (REFERENCE.md).

Coarse regression pins (this code's own values, parallel outlet), from
`bifurc branch --c-lambda 100 --re-start 400 --re-stop 500 --stability` on coarse: three
complex pairs cross into the right half plane,

    Re 429.832601, omega 0.914448;   Re 448.097330, omega 0.641054;   Re 457.778571, omega 1.329928

and the unstable count goes 0 -> 2 -> 4 -> 6.  The first one is found independently by the
minimally augmented Hopf system of continuation/hopfcurve.py (bifurc neutral): Re 429.8326,
omega 0.91445.  Here: a short trace across the first one.
"""
import numpy as np
import pytest

from bifurc.branches import branch_summary, trace_branch
from bifurc.params import make_parameters

FIRST_HOPF = (429.832601, 0.914448)


def _backend():
    try:
        import slepc4py  # noqa: F401
        return "slepc"
    except ImportError:
        return "arpack"


@pytest.fixture(scope="module")
def across_first_hopf(coarse, tmp_path_factory):
    path = tmp_path_factory.mktemp("hopf") / "h.npz"
    par = make_parameters(re=424.0, c_lambda=100.0)
    return trace_branch(coarse, par, 424.0, 436.0, ds=3.0, out=str(path),
                        stability={"nev": 6, "band": (3.0, 4), "backend": _backend()})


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
    """J phi = i omega B phi at the located point (the pencil of MODEL.md)."""
    sp = [s for s in across_first_hopf.special_points if s.kind == "hopf"][0]
    par = make_parameters(re=sp.param, c_lambda=100.0)
    J, B = -coarse.model.jacobian(sp.state, par), coarse.model.mass(sp.state, par)
    phi = sp.data["eigenvector_real"] + 1j * sp.data["eigenvector_imag"]
    r = J @ phi - 1j * sp.data["omega"] * (B @ phi)
    assert np.linalg.norm(r) < 1e-6 * np.linalg.norm(J @ phi)
