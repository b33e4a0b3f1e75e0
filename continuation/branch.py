"""The result of a continuation run as plain data, saved atomically after every point.

File format: one .npz holding the numeric columns, array data of the special points, the
resume state (last point, its tangent, the next step size) and a JSON string "meta"
(settings, stop reason, statistics, special points' scalar data).  It is written to a
temporary file and moved over the old one with os.replace, so the file on disk is always a
complete branch, whatever interrupts the run.

The states and tangents kept at branch points (store_states "all" or every k-th) go to an
append-only file beside it, PATH.states: a save appends the ones not yet written, so a run
of N points writes O(N) bytes, not O(N^2) (a 200-point medium Hopf curve would rewrite
280 MB at its last point).  The .npz records how many bytes of PATH.states are valid and
where each state lies; bytes past that (an append cut short by a kill) are ignored and cut
at the next save.  Move, rename or copy the two files together (PATH and PATH.states).  Format 1 (before PATH.states: the
states inside the .npz) is still read.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Branch", "SpecialPoint", "goes_on", "joined"]

FORMAT_VERSION = 2
READABLE_FORMATS = (1, 2)
SIDECAR = ".states"      # PATH + SIDECAR: the append-only states file of branch file PATH
_TABLES = ("states", "tangents")


def goes_on(stop_reason):
    """Does a resumed run continue a branch that stopped for this reason? Yes for an
    interrupted run and for "running" (the file of a hard-killed one); every other stop
    reason ends the branch."""
    return stop_reason.startswith("interrupted") or stop_reason == "running"
_DTYPES = (np.float64, np.complex128)


@dataclass
class SpecialPoint:
    """A located point: a fold, an event zero or the bound that ended the run.

    index: the point lies on the step from branch point `index` to `index + 1`, at
    arclength offset `s` (in the step's units) from point `index`.
    data: extra results (method, iterations, factorisations, null and adjoint vectors...).
    """
    kind: str
    name: str
    param: float
    index: int
    s: float
    observables: dict = field(default_factory=dict)
    tangent_param: float = float("nan")
    state: np.ndarray | None = None
    data: dict = field(default_factory=dict)
    # a problem's own solution object there (continuation.problem: e.g. the located orbit);
    # in memory only, not saved (what of it a file keeps is in data and state)
    solution: object = field(default=None, repr=False, compare=False)


@dataclass
class Branch:
    """Points of a branch (one entry per accepted point, the start included).

    params, observables[name], tangent_params: the values at each point; step_sizes: the
    step that reached it (0 for the start); newton_iterations: corrector iterations there.
    states / tangents: {point index: array}, as ContinuationParameters.store_states and
    store_tangents ask. resume: what a resumed run needs (last state and tangent, next step,
    previous point for the secant predictor).
    """
    params: list = field(default_factory=list)
    observables: dict = field(default_factory=dict)
    step_sizes: list = field(default_factory=list)
    newton_iterations: list = field(default_factory=list)
    tangent_params: list = field(default_factory=list)
    states: dict = field(default_factory=dict)
    tangents: dict = field(default_factory=dict)
    special_points: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    stop_reason: str = "running"
    statistics: dict = field(default_factory=dict)
    resume: dict = field(default_factory=dict)
    # what this object last wrote to (or read from) a PATH.states file: {"file": it, "bytes":
    # valid length, "entries": [[table, index, offset, size, dtype], ...]}; a save to PATH appends
    _sidecar: dict | None = field(default=None, repr=False, compare=False)

    def __len__(self):
        return len(self.params)

    def add_point(self, p, observables, ds, iterations, tangent_p, state=None, tangent=None):
        index = len(self.params)
        for name in set(self.observables) | set(observables):
            column = self.observables.setdefault(name, [float("nan")] * index)
            column.append(float(observables.get(name, float("nan"))))
        self.params.append(float(p))
        self.step_sizes.append(float(ds))
        self.newton_iterations.append(int(iterations))
        self.tangent_params.append(float(tangent_p))
        if state is not None:
            self.states[index] = np.array(state, dtype=float)
        if tangent is not None:
            self.tangents[index] = np.array(tangent, dtype=float)
        return index

    @property
    def p(self) -> np.ndarray:
        return np.asarray(self.params, dtype=float)

    @property
    def arclength(self) -> np.ndarray:
        """Cumulative step sizes (pseudo-arclength from the start)."""
        return np.cumsum(np.asarray(self.step_sizes, dtype=float))

    def observable(self, name) -> np.ndarray:
        return np.asarray(self.observables[name], dtype=float)

    @property
    def folds(self) -> list:
        return [sp for sp in self.special_points if sp.kind == "fold"]

    def special(self, kind=None, name=None) -> list:
        return [sp for sp in self.special_points
                if (kind is None or sp.kind == kind) and (name is None or sp.name == name)]

    # ---------------------------------------------------------------- storage
    def save(self, path):
        path = os.fspath(path)
        arrays = {"params": self.p,
                  "step_sizes": np.asarray(self.step_sizes, dtype=float),
                  "newton_iterations": np.asarray(self.newton_iterations, dtype=np.int64),
                  "tangent_params": np.asarray(self.tangent_params, dtype=float)}
        for i, name in enumerate(sorted(self.observables)):
            arrays[f"observable_{i}"] = self.observable(name)
        sidecar = self._append_states(path)
        if sidecar is not None:
            arrays["sidecar_entries"] = np.asarray(sidecar["entries"], dtype=np.int64).reshape(-1, 5)
        special_meta = []
        for i, sp in enumerate(self.special_points):
            scalars = {}
            for key, value in sp.data.items():
                if isinstance(value, np.ndarray):
                    arrays[f"special_{i}_data_{key}"] = value
                else:
                    scalars[key] = value
            if sp.state is not None:
                arrays[f"special_{i}_state"] = sp.state
            special_meta.append(dict(kind=sp.kind, name=sp.name, param=sp.param, index=sp.index,
                                     s=sp.s, observables=sp.observables,
                                     tangent_param=sp.tangent_param, data=scalars,
                                     array_keys=[k for k, v in sp.data.items()
                                                 if isinstance(v, np.ndarray)]))
        resume_scalars = {}
        for key, value in self.resume.items():
            if isinstance(value, np.ndarray):
                arrays[f"resume_{key}"] = value
            else:
                resume_scalars[key] = value
        meta = dict(format_version=FORMAT_VERSION, observable_names=sorted(self.observables),
                    settings=self.settings, stop_reason=self.stop_reason,
                    statistics=self.statistics, special_points=special_meta,
                    resume=resume_scalars, resume_arrays=[k for k, v in self.resume.items()
                                                          if isinstance(v, np.ndarray)],
                    sidecar=None if sidecar is None else {"file": os.path.basename(path) + SIDECAR,
                                                          "bytes": sidecar["bytes"]})
        arrays["meta"] = np.array(json.dumps(meta, default=_json_default))
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        tmp = f"{path}.tmp{os.getpid()}"
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)

    def _append_states(self, path):
        """Append the states and tangents not yet in PATH.states to it (after cutting it to
        its last valid length); returns the sidecar record, or None with nothing to store."""
        wanted = [(t, i) for t, table in enumerate((self.states, self.tangents)) for i in sorted(table)]
        if not wanted:
            return None
        side = os.path.abspath(path) + SIDECAR
        known = self._sidecar if self._sidecar and self._sidecar["file"] == side else None
        if known is None or not os.path.exists(side):
            known = {"file": side, "bytes": 0, "entries": []}       # a new file: every state
        written = {(e[0], e[1]) for e in known["entries"]}
        offset, keep = known["bytes"], set(wanted)
        entries = [e for e in known["entries"] if (e[0], e[1]) in keep]
        with open(side, "r+b" if offset else "wb") as f:
            f.truncate(offset)
            f.seek(offset)
            for t, i in wanted:
                if (t, i) in written:
                    continue
                a = np.asarray((self.states, self.tangents)[t][i])
                kind = 1 if np.iscomplexobj(a) else 0
                a = np.ascontiguousarray(a, dtype=_DTYPES[kind])
                f.write(a.tobytes())
                entries.append([t, i, offset, a.size, kind])
                offset += a.nbytes
        self._sidecar = {"file": side, "bytes": offset, "entries": entries}
        return self._sidecar

    @classmethod
    def load(cls, path) -> "Branch":
        with np.load(os.fspath(path), allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
        meta = json.loads(str(data["meta"]))
        if meta.get("format_version") not in READABLE_FORMATS:
            raise ValueError(f"{path}: unknown branch format {meta.get('format_version')!r}")
        b = cls(params=data["params"].tolist(), step_sizes=data["step_sizes"].tolist(),
                newton_iterations=data["newton_iterations"].tolist(),
                tangent_params=data["tangent_params"].tolist(),
                settings=meta["settings"], stop_reason=meta["stop_reason"],
                statistics=meta["statistics"])
        b.observables = {name: data[f"observable_{i}"].tolist()
                         for i, name in enumerate(meta["observable_names"])}
        if meta["format_version"] == 1:
            for key in _TABLES:
                indices = data[f"{key}_index"].tolist()
                setattr(b, key, {i: data[key][j] for j, i in enumerate(indices)})
        elif meta.get("sidecar"):
            b._read_states(os.fspath(path), meta["sidecar"], data["sidecar_entries"])
        for i, m in enumerate(meta["special_points"]):
            extra = {k: data[f"special_{i}_data_{k}"] for k in m["array_keys"]}
            b.special_points.append(SpecialPoint(
                kind=m["kind"], name=m["name"], param=m["param"], index=m["index"], s=m["s"],
                observables=m["observables"], tangent_param=m["tangent_param"],
                state=data.get(f"special_{i}_state"), data={**m["data"], **extra}))
        b.resume = dict(meta["resume"])
        b.resume.update({k: data[f"resume_{k}"] for k in meta["resume_arrays"]})
        return b

    def _read_states(self, path, sidecar, entries):
        side = os.path.abspath(path) + SIDECAR      # beside the .npz, whatever it is named now
        size = os.path.getsize(side) if os.path.exists(side) else -1
        if size < sidecar["bytes"]:
            raise ValueError(f"{path}: its states file {side} is "
                             + ("missing" if size < 0 else f"cut short ({size} of {sidecar['bytes']} bytes)")
                             + " (move or copy a branch file together with its .states file)")
        with open(side, "rb") as f:
            for t, i, offset, n, kind in entries.tolist():
                f.seek(offset)
                getattr(self, _TABLES[t])[i] = np.fromfile(f, dtype=_DTYPES[kind], count=n)
        # a later save to the same path appends after the valid bytes
        self._sidecar = {"file": side, "bytes": sidecar["bytes"], "entries": entries.tolist()}


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in a branch file")


def joined(backward: Branch, forward: Branch) -> Branch:
    """One branch from two runs that start at the same point in opposite directions (a curve
    continued both ways from a point): the backward run reversed, then the forward one, the
    shared start once.  Points keep their states, tangents (the backward ones turned round to
    the joined direction) and special points (indices renumbered, a special point's offset s
    measured from its new left point).  Statistics add up; the joined branch is a result, not
    a checkpoint (its runs' files are those)."""
    if not (len(backward) and len(forward)):
        raise ValueError("joined: both runs need at least their start point")
    if backward.params[0] != forward.params[0]:
        raise ValueError(f"joined: the runs start at different points ({backward.params[0]!r}, "
                         f"{forward.params[0]!r})")
    nb = len(backward)
    out = Branch(settings={"metadata": forward.settings.get("metadata", {}),
                           "joined": [backward.settings, forward.settings]},
                 stop_reason=f"backward: {backward.stop_reason}; forward: {forward.stop_reason}")
    for k in range(nb):                        # the backward run, last point first
        i = nb - 1 - k
        ds = backward.step_sizes[i + 1] if k else 0.0
        tangent = backward.tangents.get(i)
        out.add_point(backward.params[i], {n: c[i] for n, c in backward.observables.items()}, ds,
                      backward.newton_iterations[i], -backward.tangent_params[i], backward.states.get(i),
                      None if tangent is None else -np.asarray(tangent))
    for i in range(1, len(forward)):
        out.add_point(forward.params[i], {n: c[i] for n, c in forward.observables.items()},
                      forward.step_sizes[i], forward.newton_iterations[i], forward.tangent_params[i],
                      forward.states.get(i), forward.tangents.get(i))
    for sp in backward.special_points:
        index = min(max(sp.index, 0), nb - 2)
        step = backward.step_sizes[index + 1] if nb > 1 else 0.0
        out.special_points.append(SpecialPoint(sp.kind, sp.name, sp.param, nb - 2 - index, step - sp.s,
                                               sp.observables, -sp.tangent_param, sp.state, sp.data))
    out.special_points += [SpecialPoint(sp.kind, sp.name, sp.param, nb - 1 + sp.index, sp.s, sp.observables,
                                        sp.tangent_param, sp.state, sp.data) for sp in forward.special_points]
    out.special_points.sort(key=lambda sp: (sp.index, sp.s))
    for key in set(backward.statistics) | set(forward.statistics):
        a, b = backward.statistics.get(key, 0), forward.statistics.get(key, 0)
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
            out.statistics[key] = a + b
    return out
