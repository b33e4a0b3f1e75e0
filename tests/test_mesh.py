"""Mesh levels: sizes asked for by the issue, grading, spines."""
import numpy as np
import pytest

from channel.mesh import LEVELS, channel_mesh


def test_level_sizes():
    assert channel_mesh("coarse").n_triangles <= 3000
    fine = channel_mesh("fine")
    assert fine.n_triangles >= 36657 and fine.n_beam_elements >= 140
    sizes = [channel_mesh(lv).n_triangles for lv in LEVELS]
    assert sizes == sorted(sizes)


@pytest.mark.parametrize("level", list(LEVELS))
def test_grading_towards_beam_ends_walls_and_outlet(level):
    m = channel_mesh(level)
    dx, dy = np.diff(m.xs), np.diff(m.ys)
    ib = np.flatnonzero(np.isclose(m.xs, 0.0))[0]
    ie = np.flatnonzero(np.isclose(m.xs, m.L))[0]
    beam = dx[ib:ie]
    assert beam[0] < beam[len(beam) // 2] and beam[-1] < beam[len(beam) // 2]
    assert dx[ib - 1] < dx[0]                           # section A: finer at the beam
    assert dx[-1] < dx[ie + len(dx[ie:]) // 2]          # section C: finer at the outlet
    assert dy[0] < dy[len(dy) // 2] and dy[-1] < dy[len(dy) // 2]
    assert np.isclose(m.xs[0], -m.Lu) and np.isclose(m.xs[-1], m.L + m.Ld)
    assert np.any(np.isclose(m.xs, m.L / 2))            # the beam midpoint is a node


def test_scaled_family_and_custom_counts():
    m = channel_mesh("coarse", scale=2)
    assert m.n_triangles == 4 * channel_mesh("coarse").n_triangles
    c = channel_mesh(counts=(4, 10, 12, 6))
    assert c.n_triangles == 2 * 26 * 6 and c.n_beam_elements == 10
    assert c.level == "custom4x10x12x6"
    # a named level's counts on its geometry are that level; on another Ld they are not
    assert channel_mesh(counts=(40, 140, 306, 72)).level == "dynamic"
    assert channel_mesh(counts=(8, 30, 54, 16), Ld=40.0).level == "custom8x30x54x16"
