"""Writing results: JSON with numpy values, atomic file replacement."""
from __future__ import annotations

import json
import os
import tempfile

import numpy as np


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write_json(path, obj):
    """Write obj as JSON to path atomically (a reader never sees a half-written file)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(_plain(obj), f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


def save_state(path, U, info):
    """One state vector U and its JSON-able description `info` (parameters, mesh, what it is)
    as an .npz (keys U and info), atomically; load_state reads it back."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        np.savez(f, U=np.asarray(U, dtype=float), info=np.array(json.dumps(_plain(info))))
    os.replace(tmp, path)
    return path


def load_state(path):
    """(U, info) of a save_state file."""
    with np.load(os.fspath(path), allow_pickle=False) as f:
        return f["U"], json.loads(str(f["info"]))
