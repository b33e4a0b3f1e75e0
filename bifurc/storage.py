"""Writing results: JSON with numpy values, atomic file replacement."""
from __future__ import annotations

import contextlib
import json
import os
import tempfile

import numpy as np


def json_ready(obj):
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


@contextlib.contextmanager
def _replacing(path, mode):
    """A file object on a temporary file beside `path` that replaces `path` when the block
    ends without an error (else it is removed): a reader, or a resume after a kill, never sees
    a half-written file. The file gets the mode a plain open() would give (mkstemp's is
    0600: `out/demo.json` was readable by its owner only)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path, obj):
    """Write obj as JSON to path atomically (a reader never sees a half-written file)."""
    with _replacing(path, "w") as f:
        json.dump(json_ready(obj), f, indent=2)
        f.write("\n")


def write_npz(path, meta, **arrays):
    """An .npz of `arrays` with the JSON-able `meta` as its "meta" entry, atomically (the
    result file of bifurc.results); returns the path."""
    with _replacing(path, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(json_ready(meta))), **arrays)
    return os.fspath(path)


def read_npz(path):
    """(meta, arrays) of a write_npz file."""
    with np.load(os.fspath(path), allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files if k != "meta"}
        meta = json.loads(str(f["meta"])) if "meta" in f.files else None
    return meta, arrays
