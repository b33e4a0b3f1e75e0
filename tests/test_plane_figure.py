"""The Re-c_lambda plane figure (bifurc.plotting.plot_curves) on synthetic curves files: the
tongue of three steady states between two fold pieces, and the unstable side of the
neutral curve that bounds a stable branch hatched, the others not."""
import matplotlib
import numpy as np

matplotlib.use("Agg")

from bifurc import plotting  # noqa: E402


def _curve(kind, re, c):
    return {"kind": kind, "points": [{"re": float(a), "c_lambda": float(b)} for a, b in zip(re, c)]}


def _summaries():
    c = np.linspace(100.0, 3000.0, 30)
    tip = 3000.0
    back = c[-2::-1]                    # up to the cusp and back down
    fold = {"curves": [_curve("fold", np.r_[208.0 - 2e-3 * c, 201.0 - 1e-3 * back], np.r_[c, back])],
            "special_points": [{"kind": "cusp", "re": 201.0 - 1e-3 * tip, "c_lambda": tip}]}
    up, down = np.linspace(100.0, 400.0, 10), np.linspace(100.0, 20.0, 10)
    neutral = {"curves": [_curve("hopf", 484.0 + 0.05 * (down - 100), down),
                          _curve("hopf", 484.0 + 0.05 * (up - 100), up),
                          _curve("hopf", 488.0 + 0.04 * (up - 100), up)],
               "hopf": [{"re": 484.0, "omega": 3.17, "c_lambda": 100.0, "stability": "lost", "unstable_before": 0},
                        {"re": 488.0, "omega": 3.43, "c_lambda": 100.0, "stability": "lost", "unstable_before": 2}],
               "special_points": []}
    return fold, neutral


def test_only_the_curves_of_a_stable_branchs_first_hopf_point_bound_the_unstable_region():
    fold, neutral = _summaries()
    bounding = plotting._bounding_curves(neutral)
    assert len(bounding) == 1 and len(bounding[0]) == 2           # both directions of 484
    assert {round(c[-1]["c_lambda"]) for c in bounding[0]} == {20, 400}
    assert plotting._bounding_curves(fold) == []
    # an old curves file without the stability fields: nothing is hatched
    old = {**neutral, "hopf": [{"re": 484.0, "omega": 3.17, "c_lambda": 100.0}]}
    assert plotting._bounding_curves(old) == []


def test_the_plane_hatches_right_of_the_bounding_curve(tmp_path, monkeypatch):
    fold, neutral = _summaries()
    seen = {}
    original = plotting._shade_unstable

    def spy(ax, summaries):
        original(ax, summaries)
        seen["labels"] = [c.get_label() for c in ax.collections]
        hatched = [c for c in ax.collections if c.get_label() == "lower branch oscillatory-unstable"]
        seen["x"] = np.vstack([p.vertices for c in hatched for p in c.get_paths()])[:, 0]
        seen["xlim"] = ax.get_xlim()

    monkeypatch.setattr(plotting, "_shade_unstable", spy)
    path = plotting.plot_curves([fold, neutral], tmp_path / "plane.png")
    assert path.exists() and path.stat().st_size > 10_000
    assert "three steady states" in seen["labels"]
    assert seen["labels"].count("lower branch oscillatory-unstable") == 1
    # from the bounding curve (Re >= 480) to the right edge, never left of it
    assert seen["x"].min() >= 484.0 + 0.05 * (20 - 100) - 1e-9
    assert np.isclose(seen["x"].max(), seen["xlim"][1])
