"""bifurc.storage: atomic writes that leave the usual file mode and no temporary behind."""
import json
import os
import stat

import numpy as np
import pytest

from bifurc.storage import read_npz, write_json, write_npz


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield 0o022
    os.umask(old)


def test_written_files_get_the_mode_of_a_plain_open(tmp_path, umask_022):
    # mkstemp's 0600 made out/demo.json readable by its owner only
    write_json(tmp_path / "a.json", {"x": np.float64(1.5), "n": np.int64(3)})
    write_npz(tmp_path / "s.npz", {"re": 100.0}, U=np.arange(4.0))
    with open(tmp_path / "plain.txt", "w") as f:
        f.write("x")
    assert _mode(tmp_path / "a.json") == _mode(tmp_path / "plain.txt") == 0o644
    assert _mode(tmp_path / "s.npz") == 0o644
    assert json.load(open(tmp_path / "a.json")) == {"x": 1.5, "n": 3}
    info, arrays = read_npz(tmp_path / "s.npz")
    assert np.array_equal(arrays["U"], np.arange(4.0)) and info == {"re": 100.0}


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    write_json(path, {"kept": True})
    with pytest.raises(TypeError):
        write_json(path, {"bad": object()})
    assert json.load(open(path)) == {"kept": True}
    assert sorted(os.listdir(tmp_path)) == ["a.json"]
