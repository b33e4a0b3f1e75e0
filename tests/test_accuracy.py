"""bifurc.accuracy: Richardson extrapolation and observed orders against analytic sequences,
the Pareto front, the command's argument errors, one small real run; slow: the fold limits of
benchmarks/fold_convergence.py."""
import json

import numpy as np
import pytest

from bifurc.accuracy import extrapolate, mesh_h, pareto_front, richardson
from bifurc.cli import main


def test_richardson_recovers_an_exact_power_law_on_uneven_ratios():
    h = np.array([1.0, 1 / 1.5, 1 / 2.0])          # the default rungs r = 1, 1.5, 2
    for p_true in (1.0, 2.0, 3.5):
        v = 7.25 - 0.8 * h ** p_true
        p, limit = richardson(h, v)
        assert abs(p - p_true) < 1e-9
        assert abs(limit - 7.25) < 1e-12


def test_richardson_error_falls_as_h_cubed_with_a_second_term():
    # v_h = v0 + C h^2 + D h^3: the fitted order tends to 2 and the limit's error is O(h^3)
    v0, C, D = 202.3, 0.6, -0.9
    f = lambda h: v0 + C * h ** 2 + D * h ** 3
    errors, orders = [], []
    for s in (8.0, 16.0, 32.0, 64.0):
        h = np.array([1 / s, 1 / (1.5 * s), 1 / (2 * s)])
        p, limit = richardson(h, f(h))
        errors.append(abs(limit - v0))
        orders.append(abs(p - 2))
    # measured: order errors 0.25, 0.11, 0.053, 0.026 (O(h)); limit errors 2.1e-4 ... 2.9e-7
    assert all(1.7 < a / b < 2.8 for a, b in zip(orders, orders[1:])), orders
    assert all(7.5 < a / b < 10.5 for a, b in zip(errors, errors[1:])), errors   # 2^3 per halving


def test_extrapolate_reports_orders_limit_and_errors():
    h = 1 / np.array([1.0, 1.5, 2.0, 3.0])
    v = 1.0 + 0.3 * h ** 2
    a = extrapolate(h, v)
    assert a["status"] == "asymptotic"
    assert np.allclose(a["orders"], 2.0, atol=1e-8)
    assert abs(a["limit"] - 1.0) < 1e-12
    assert np.allclose(a["errors"], 0.3 * h ** 2, atol=1e-12)


def test_extrapolate_refuses_non_monotone_or_insane_ladders():
    h = 1 / np.array([1.0, 1.5, 2.0])
    changing = extrapolate(h, [1.0, 1.1, 1.05])
    assert changing["limit"] is None and changing["errors"] is None
    assert changing["status"].startswith("not in the asymptotic range: the differences")
    # differences 0.5, 1e-6: an "order" far above any discretisation's
    steep = extrapolate(h, [1.0, 0.5, 0.499999])
    assert steep["limit"] is None and "outside" in steep["status"]
    # differences shrinking by 1.01 over a refinement by 1.5: order ~0.03
    flat = extrapolate(h, [1.0, 0.9, 0.801])
    assert flat["limit"] is None and flat["status"].startswith("not in the asymptotic range")
    # a turn among the coarser rungs only: the limit of the last three, the turn named
    h4 = 1 / np.array([1.0, 1.5, 2.0, 3.0])
    v4 = np.r_[1.0 + 0.1 * h4[0] ** 2 - 0.3, 1.0 + 0.1 * h4[1:] ** 2]
    turned = extrapolate(h4, v4)
    assert abs(turned["limit"] - 1.0) < 1e-12 and turned["status"].startswith("asymptotic over the last")
    short = extrapolate(h[:2], [1.0, 0.9])
    assert short["orders"] == [] and short["limit"] is None and "three rungs" in short["status"]


def test_mesh_h_is_one_over_r_where_the_counts_scale_exactly():
    assert mesh_h(1.0) == 1.0 and mesh_h(2.0) == 0.5 and abs(mesh_h(3.0) - 1 / 3) < 1e-15
    # r = 1.5 rounds two column counts down to even numbers (45 -> 44, 81 -> 80)
    assert 1 / 1.5 < mesh_h(1.5) < 1 / 1.45


def test_dynamic_family_scales_section_c_and_the_rows_only():
    from bifurc.accuracy import dynamic_counts
    from channel.mesh import LEVELS
    assert dynamic_counts(1.0) == LEVELS["fine"] and dynamic_counts(1.5) == LEVELS["dynamic"]
    # benchmarks/dynamic_resolution.py's x1.25 and x2 rungs
    assert dynamic_counts(1.25) == (40, 140, 256, 60) and dynamic_counts(2.0) == (40, 140, 408, 96)


def test_pareto_front_keeps_only_undominated_rungs():
    cost = [10.0, 1.0, 5.0, 20.0, 30.0]
    error = [1e-3, 1e-2, 2e-2, 1e-4, 2e-4]
    assert pareto_front(cost, error) == [1, 0, 3]


@pytest.mark.parametrize("argv, words", [
    (["--rungs", "1,0.2"], "rungs must be"),
    (["--rungs", "2,1"], "rungs must be"),
    (["--rungs", "a"], "rungs must be"),
    (["--steps", "40,20"], "steps must be"),
    (["--steps", "5"], "steps must be"),
    (["--quantity", "fold"], "quantity must be"),
    (["--hopf-rungs", "1.5,1.25"], "hopf_rungs must be"),
    (["--hopf-rungs", "3"], "hopf_rungs must be"),
    (["--amplitude", "0"], "amplitude must be > 0"),
    (["--plot", "f.txt"], "plot must be"),
])
def test_argument_errors_are_one_line_naming_the_parameter(argv, words, capsys):
    assert main(["accuracy", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bifurc: error: ") and words in err[0]


def test_p0_rung_runs_through_the_command(tmp_path, capsys):
    # one cheap rung (coarse*0.5, 3445 dofs, ~10 s): JSON row with the counters; the value
    # is within 2e-3 of the coarse p_upstream of `bifurc steady --re 100 --c-lambda 1600`
    # (4.574609; coarse*0.5 measured 4.576379)
    out = tmp_path / "acc.json"
    assert main(["accuracy", "--quantity", "p0", "--rungs", "0.5", "--json", str(out)]) == 0
    lad = json.loads(out.read_text())["ladders"]["p0"]
    (row,) = lad["rungs"]
    assert row["rung"] == 0.5 and row["mesh"] == "coarse*0.5" and row["dofs"] < 13225 / 3
    assert row["factorizations"] > 0 and row["solves"] >= row["factorizations"]
    assert row["seconds"] > 0 and row["lu_equivalents"] > 1
    assert abs(row["value"] - 4.574609) < 2e-3
    assert "three rungs" in lad["analysis"]["status"]
    text = capsys.readouterr()
    assert "p0 (mesh)" in text.out and "accuracy: p0 on coarse*0.5" in text.err


@pytest.mark.slow
def test_p0_ladder_matches_the_steady_command(tmp_path):
    out = tmp_path / "acc.json"
    assert main(["accuracy", "--quantity", "p0", "--rungs", "0.5,0.75,1", "--json", str(out)]) == 0
    lad = json.loads(out.read_text())["ladders"]["p0"]
    assert [r["rung"] for r in lad["rungs"]] == [0.5, 0.75, 1.0] and lad["rungs"][2]["dofs"] == 13225
    steady = tmp_path / "steady.json"
    assert main(["steady", "--re", "100", "--c-lambda", "1600", "--json", str(steady)]) == 0
    p = json.loads(steady.read_text())["observables"]["p_upstream"]
    assert abs(lad["rungs"][2]["value"] - p) < 1e-9 * abs(p)


@pytest.mark.slow
def test_fold_limits_reproduce_the_convergence_study():
    # benchmarks/fold_convergence.py 1 2 3 4: Richardson over r = 2, 3, 4 gives 202.323166
    # and 201.853511 (upper, lower limit point of c_lambda = 1600)
    from bifurc.accuracy import fold_rung
    rows = [fold_rung(r) for r in (2.0, 3.0, 4.0)]
    h = [row["h"] for row, _ in rows]
    for k, known in enumerate((202.323166, 201.853511)):
        a = extrapolate(h, [v[k] for _, v in rows])
        assert a["status"] == "asymptotic"
        assert abs(a["limit"] - known) < 1e-5, (k, a)


@pytest.mark.slow
def test_hopf_rung_agrees_with_the_crossing_locator():
    # Newton on the Hopf system from Re 428 (Re mu = -0.0044 there) against the Illinois
    # regula falsi of bifurc.crossings (benchmarks/hopf_convergence.json, coarse: Re
    # 429.8325967, omega 0.9144483990, |Re mu| <= 1e-8 there); measured 429.8326009, 0.9144484035
    from bifurc.accuracy import hopf_rung
    row, hopf = hopf_rung(1.0, 428.0, 0.92, family="coarse")
    assert "lost" not in hopf
    assert abs(hopf["re"] - 429.8325967) < 2e-5 and abs(hopf["omega"] - 0.9144483990) < 1e-7
    assert row["dofs"] == 13225 and row["factorizations"] > 0


@pytest.mark.slow
def test_dynamic_family_first_rung_is_fines_traced_hopf_point():
    # the Hopf ladder's first rung (fine, 165 901 dofs) by Newton on the Hopf system from a
    # guess 0.5 below, against the point located on fine by a stability trace and the
    # regula falsi of bifurc.crossings (docs/results.md: Re 484.752930, omega 3.173373; the direct
    # Newton of benchmarks/dynamic_resolution.py gave 484.752854, 3.173373); about 5 min
    from bifurc.accuracy import hopf_rung
    row, hopf = hopf_rung(1.0, 484.25, 3.17)
    assert "lost" not in hopf, hopf
    assert row["mesh"] == "fine" and row["dofs"] == 165901 and row["h"] == 1.0
    assert abs(hopf["re"] - 484.752930) < 2e-4 and abs(hopf["omega"] - 3.173373) < 2e-6
