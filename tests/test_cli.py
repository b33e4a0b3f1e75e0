"""The command line: JSON contents, tables and input errors."""
import json
import os
import subprocess
import sys

import pytest

from bifurc.cli import main

BIN = os.path.join(os.path.dirname(sys.executable), "bifurc")


def test_steady_json(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["steady", "--re", "150", "--c-lambda", "1600", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert set(d["params"]) >= {"re", "c_lambda", "c_kappa", "p_e", "T", "h", "Lu", "L", "Ld", "law",
                                "outlet"}
    assert d["params"]["outlet"] == "parallel" and d["branch"] == "upper"
    assert set(d["mesh"]) >= {"level", "triangles", "beam_elements", "dofs"}
    assert set(d["observables"]) >= {"y_min", "y_max", "p_mid", "p_upstream", "p_beam_start", "p_beam_end"}
    assert set(d["energy"]) >= {"P", "F", "D", "imbalance"}
    assert set(d["newton"]) >= {"iterations", "residual"}
    assert set(d["timing"]) >= {"assembly_s", "factor_s", "total_s"}
    e = d["energy"]
    assert abs(e["imbalance"] - (e["P"] + e["F"] - e["D"]) / e["D"]) < 1e-12
    assert d["params"]["c_kappa"] == pytest.approx(0.01**2 / 12 * 1600)
    assert d["newton"]["residual"] < 1e-9
    assert "y_max" in capsys.readouterr().out


@pytest.mark.parametrize("args, word", [
    (["--re", "0"], "re must be > 0"),
    (["--re", "-5"], "re must be > 0"),
    (["--re", "100", "--c-lambda", "0"], "c_lambda must be > 0"),
    (["--re", "100", "--mesh", "huge"], "mesh must be one of coarse, medium, fine"),
    (["--re", "100", "--law", "newer"], "law must be one of new, old"),
    (["--re", "100", "--p-e", "inf"], "p_e must be a finite number"),
    (["--re", "100", "--p-e", "nan"], "p_e must be a finite number"),
    (["--re", "100", "--outlet", "open"], "outlet must be one of parallel, traction-free"),
    (["--re", "100", "--branch", "middle"], "branch must be one of upper, intermediate, lower"),
    (["--re", "30", "--branch", "lower"], "no lower branch there"),
])
def test_invalid_input_one_line_error(args, word, capsys):
    assert main(["steady", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and "\n" not in err


def test_console_script_and_argparse_errors():
    r = subprocess.run([BIN, "steady", "--re", "abc"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--re" in r.stderr
    r = subprocess.run([BIN, "mesh", "--level", "coarse"], capture_output=True, text=True)
    from channel.mesh import channel_mesh
    assert r.returncode == 0 and "triangles" in r.stdout
    assert str(channel_mesh("coarse").n_triangles) in r.stdout


def test_mesh_writes_paraview_file(tmp_path):
    f = tmp_path / "m.vtu"
    assert main(["mesh", "--level", "coarse", "--vtk", str(f)]) == 0
    assert f.stat().st_size > 1000


def test_demo_main_job(tmp_path):
    """The README's main job on the built-in default writes its figures and JSON summary."""
    assert main(["demo", "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "demo.json").read_text())
    assert len(d["states"]) == 5 and d["mesh"]["level"] == "coarse"
    assert [sp["kind"] for sp in d["branch"]["special_points"]] == ["fold", "fold"]
    for f in d["figures"]:
        assert os.path.getsize(f) > 10000


def test_steady_past_the_folds_names_its_branch(tmp_path, capsys):
    """c_lambda = 100 (limit points near Re 207 and 209 on coarse): Re = 300 lies on the lower
    branch, reached by the trace from low Re through both limit points; the upper branch
    does not exist there and the error says where it ends."""
    out = tmp_path / "s.json"
    assert main(["steady", "--re", "300", "--c-lambda", "100", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["branch"] == "lower" and len(d["newton"]["folds_passed"]) == 2
    assert d["observables"]["y_min"] < 0.6 and d["newton"]["residual"] < 1e-9
    assert main(["steady", "--re", "300", "--c-lambda", "100", "--branch", "upper"]) == 2
    err = capsys.readouterr().err
    assert "the upper branch ends at the limit point Re = 208." in err


def test_branch_in_another_parameter(tmp_path):
    """bifurc branch --param c_lambda: a short trace in c_lambda at fixed Re; the JSON names
    the parameter of every point."""
    out = tmp_path / "c.json"
    assert main(["branch", "--param", "c_lambda", "--start", "1600", "--stop", "1700", "--re", "150",
                 "--ds", "2", "--out", str(tmp_path / "c.npz"), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["metadata"]["parameter"] == "c_lambda"
    values = [p["c_lambda"] for p in d["points"]]
    assert values[0] == pytest.approx(1600) and values[-1] == pytest.approx(1700)
    assert all(p["re"] == 150 for p in d["points"])
    ymax = [p["y_max"] for p in d["points"]]
    assert all(a > b for a, b in zip(ymax, ymax[1:]))      # a stiffer wall inflates less
