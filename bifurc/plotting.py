"""Figures (matplotlib).  No backend is forced here: the command line selects Agg (files
only, bifurc.cli.main), a notebook keeps its inline backend.  Every figure function takes
`path`: given, the figure is written there and closed (the path is returned); None, the
figure is returned (a notebook shows it)."""
from __future__ import annotations

import json

import numpy as np

from channel.observables import wall_shape

from .branches import branch_labels
from .cycles import WALL_SAMPLES, oscillation
from .params import BRANCH_NAMES


def pyplot():
    """matplotlib.pyplot, imported when a figure is drawn (every command loads this module)."""
    import matplotlib.pyplot as plt
    return plt


def subplots(*args, **kwargs):
    return pyplot().subplots(*args, **kwargs)


def finish(fig, path, dpi=120):
    """Write and close `fig` at `path` (returned), or return `fig` when path is None."""
    fig.tight_layout()
    if path is None:
        return fig
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def wall_of(ch, U):
    """Deformed wall (l, x_b, y_b) and the wall pressure at the beam's fluid vertices."""
    model = ch.model
    _, p, q = model.split(U)
    l, xb, yb = wall_shape(model.beam, q)
    xp, yp = model.Q.doflocs
    on_beam = np.flatnonzero((yp > 1 - 1e-9) & (xp > -1e-9) & (xp < ch.cmesh.L + 1e-9))
    order = on_beam[np.argsort(xp[on_beam])]
    return l, xb, yb, xp[order], p[order]


def plot_steady_states(ch, states, path=None):
    fig, (ax1, ax2) = subplots(2, 1, figsize=(7, 6), sharex=True)
    for st in states:
        l, xb, yb, lp, pw = wall_of(ch, st.U)
        label = f"Re = {st.par.re:g}"
        ax1.plot(xb, yb, label=label)
        ax2.plot(lp, pw, label=label)
    ax2.axhline(states[0].par.p_e, color="k", lw=0.8, ls="--", label="p_e")
    ax1.set_ylabel("wall height y_b")
    ax2.set_ylabel("wall pressure p")
    ax2.set_xlabel("x (wall) / material coordinate l (pressure)")
    ax1.legend(fontsize=8)
    ax1.set_title(f"steady states, c_lambda = {states[0].par.c_lambda:g}, mesh {ch.level}")
    return finish(fig, path)


def branch_curve(branch):
    """Re, observables and branch labels of the points with the folds inserted where they
    lie, so that each drawn branch ends exactly at its limit point."""
    labels = branch_labels(branch)
    names = ("y_min", "y_max", "p_mid")
    rows = [(i, branch.params[i], [branch.observables[k][i] for k in names], labels[i])
            for i in range(len(branch))]
    for sp in branch.folds:                        # belongs to both neighbouring branches
        obs = [sp.observables[k] for k in names]
        rows.append((sp.index + 0.5, sp.param, obs, labels[sp.index]))
        rows.append((sp.index + 0.5 + 1e-9, sp.param, obs, labels[min(sp.index + 1, len(labels) - 1)]))
    rows.sort(key=lambda r: r[0])
    re = np.array([r[1] for r in rows])
    obs = {k: np.array([r[2][j] for r in rows]) for j, k in enumerate(names)}
    return re, obs, np.array([r[3] for r in rows])


def plot_branch(branch, path=None, title=None):
    """Bifurcation diagram: y_min, y_max and p_mid against Re; line style by steady branch
    (upper solid, intermediate dashed, lower dash-dotted); folds (and Hopf points) marked."""
    re, obs, labels = branch_curve(branch)
    fig, (ax1, ax2) = subplots(2, 1, figsize=(7, 7), sharex=True)
    styles = {"upper": "-", "intermediate": "--", "lower": "-."}
    colors = {"y_max": "C0", "y_min": "C1", "p_mid": "C2"}
    for name in BRANCH_NAMES:
        sel = labels == name
        if not sel.any():
            continue
        for k in ("y_max", "y_min"):
            ax1.plot(re[sel], obs[k][sel], styles[name], color=colors[k],
                     label=f"{k} ({name})" if k == "y_max" or name == "upper" else None)
        ax2.plot(re[sel], obs["p_mid"][sel], styles[name], color=colors["p_mid"], label=name)
    for sp in branch.special_points:
        if sp.kind in ("fold", "hopf"):
            marker = "o" if sp.kind == "fold" else "s"
            for ax, keys in ((ax1, ("y_min", "y_max")), (ax2, ("p_mid",))):
                for k in keys:
                    ax.plot(sp.param, sp.observables[k], marker, color="k", mfc="none", ms=6)
            ax1.annotate(f"{sp.kind} Re = {sp.param:.3f}", (sp.param, sp.observables["y_min"]),
                         textcoords="offset points", xytext=(6, -4), fontsize=7)
    folds = [sp.param for sp in branch.folds]
    if len(folds) >= 2:                                  # zoom on the tongue of three states
        lo, hi = min(folds), max(folds)
        pad = max(hi - lo, 0.05)
        ins = ax1.inset_axes([0.08, 0.12, 0.3, 0.4])
        for name in BRANCH_NAMES:
            sel = labels == name
            for k in ("y_max", "y_min"):
                ins.plot(re[sel], obs[k][sel], styles[name], color=colors[k])
        for sp in branch.folds:
            for k in ("y_min", "y_max"):
                ins.plot(sp.param, sp.observables[k], "o", color="k", mfc="none", ms=4)
        ins.set_xlim(lo - pad, hi + pad)
        ins.tick_params(labelsize=6)
    ax1.set_ylabel("y_max (blue), y_min (orange)")
    ax2.set_ylabel("p_mid")
    ax2.set_xlabel("Re")
    ax2.legend(fontsize=8, title="branch", title_fontsize=8)
    meta = branch.settings.get("metadata", {})
    if title is None and meta:
        p = meta["params"]
        title = f"c_lambda = {p['c_lambda']:g}, p_e = {p['p_e']:g}, law {p['law']}, mesh {meta['mesh']}"
    ax1.set_title(title or "steady branch")
    return finish(fig, path)


def plot_cycle(s, meta, path=None):
    """Figure of an unsteady run (its series s and settings meta, bifurc.cycles.run_cycle):
    time traces of p_mid, y_min, y_max; the phase portrait of the wall pressures at the two
    ends of the beam; wall perturbations y_b(l, t) - y_b0(l) at eight instants of the last
    full period (or of the run, if no period completed)."""
    t = s["t"]
    fig, ax = subplots(2, 2, figsize=(11, 7))
    ax[0, 0].plot(t, s["p_mid"], lw=0.8)
    ax[0, 0].axhline(meta["steady"]["observables"]["p_mid"], color="k", ls=":", lw=0.8, label="steady")
    ax[0, 0].set_xlabel("t"); ax[0, 0].set_ylabel("p_mid"); ax[0, 0].legend(fontsize=7)
    ax[0, 1].plot(t, s["y_min"], lw=0.8, label="y_min")
    ax[0, 1].plot(t, s["y_max"], lw=0.8, label="y_max")
    ax[0, 1].set_xlabel("t"); ax[0, 1].legend(fontsize=7)
    ax[1, 0].plot(s["p_beam_start"], s["p_beam_end"], lw=0.6)
    ax[1, 0].set_xlabel("p at beam start (0, 1)"); ax[1, 0].set_ylabel("p at beam end (L, 1)")
    cyc = oscillation(t, s["p_mid"])             # about the running mean, as `bifurc cycle` counts
    a, b = (cyc[-1]["start"], cyc[-1]["end"]) if cyc else (t[0], t[-1])
    l = np.linspace(0, meta["params"]["L"], WALL_SAMPLES)
    walls = np.array([s[f"wall_{i:03d}"] for i in range(WALL_SAMPLES)])        # (samples, steps)
    base = np.asarray(meta["steady"].get("wall", walls[:, 0]))            # the steady wall
    for k, tk in enumerate(np.linspace(a, b, 8, endpoint=False)):
        j = int(np.argmin(np.abs(t - tk)))
        ax[1, 1].plot(l, walls[:, j] - base, lw=0.8, label=f"t = {t[j]:.2f}")
    ax[1, 1].set_xlabel("l"); ax[1, 1].set_ylabel("y_b - y_b(steady)"); ax[1, 1].legend(fontsize=6)
    p = meta["params"]
    fig.suptitle(f"Re = {p['re']:g}, c_lambda = {p['c_lambda']:g}, {meta['branch']} branch, "
                 f"start {meta['start']}, dt = {meta['dt']:g}, mesh {meta['mesh']}")
    return finish(fig, path)


def _monotone_pieces(c, re):
    """Pieces of a curve along which c_lambda is monotone (split at its turning points)."""
    cuts = [0] + [i for i in range(1, len(c) - 1) if (c[i] - c[i - 1]) * (c[i + 1] - c[i]) < 0] + [len(c) - 1]
    return [(c[a:b + 1], re[a:b + 1]) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def _envelope(pieces, n=400):
    """(grid, left, right, count) on a c_lambda grid over the pieces (c_lambda monotone along
    each): the least and largest Re of the pieces covering each grid c_lambda, and how many."""
    grid = np.linspace(min(p[0].min() for p in pieces), max(p[0].max() for p in pieces), n)
    left, right = np.full(grid.size, np.inf), np.full(grid.size, -np.inf)
    count = np.zeros(grid.size, dtype=int)
    for pc, pre in pieces:
        order = np.argsort(pc)
        inside = (grid >= pc.min()) & (grid <= pc.max())
        r = np.interp(grid[inside], pc[order], pre[order])
        left[inside], right[inside] = np.minimum(left[inside], r), np.maximum(right[inside], r)
        count[inside] += 1
    return grid, left, right, count


def _bounding_curves(s):
    """Point lists of the neutral curves through a Hopf point where the traced branch is
    stable before it and loses stability (bifurc.curves.hopf_rows): the branch is stable
    on their lower-Re side and oscillatory-unstable on the other, near the curve."""
    out = []
    for h in s.get("hopf", []):
        if h.get("stability") != "lost" or h.get("unstable_before") != 0:
            continue
        own = [c["points"] for c in s["curves"] if c["kind"] == "hopf" and c["points"]
               and abs(c["points"][0]["re"] - h["re"]) < 1e-6 * h["re"]
               and abs(c["points"][0]["c_lambda"] - h["c_lambda"]) < 1e-9 * h["c_lambda"]]
        if own:
            out.append(own)
    return out


def _shade_unstable(ax, summaries):
    """Hatch the region right of each bounding neutral curve (its leftmost Re at each c_lambda)."""
    lo_x, hi_x = ax.get_xlim()
    done = False
    for s in summaries:
        for own in _bounding_curves(s):
            pieces = [pc for pts in own for pc in _monotone_pieces(np.array([q["c_lambda"] for q in pts]),
                                                                 np.array([q["re"] for q in pts]))]
            if not pieces:
                continue
            grid, left, _, count = _envelope(pieces)
            ok = count >= 1
            ax.fill_betweenx(grid[ok], left[ok], hi_x, facecolor="none", edgecolor="C3", alpha=0.35,
                             hatch="//", lw=0, label=None if done else "lower branch oscillatory-unstable")
            done = True
    ax.set_xlim(lo_x, hi_x)


def plot_curves(summary, path=None, title=None):
    """The Re-c_lambda plane of a curves file (bifurc foldcurve / neutral JSON, or a list of
    them): fold curves with the region of three steady states (between two fold curves)
    shaded, neutral curves with the side where the branch is unstable hatched (curves
    through a Hopf point where a stable branch loses stability), codimension-2 points marked. c_lambda on a log axis when it
    spans more than a decade."""
    summaries = summary if isinstance(summary, list) else [summary]
    fig, ax = subplots(figsize=(7, 5))
    pieces, c_all, marked = [], [], set()
    colours = {"fold": "C0", "hopf": "C3"}
    for s in summaries:
        for curve in s["curves"]:
            re = np.array([q["re"] for q in curve["points"]])
            c = np.array([q["c_lambda"] for q in curve["points"]])
            c_all += list(c)
            kind = curve["kind"]
            label = "fold (limit-point) curve" if kind == "fold" else "neutral (Hopf) curve"
            ax.plot(re, c, "-", color=colours.get(kind, "k"), lw=1.5,
                    label=None if kind in marked else label)
            marked.add(kind)
            if kind == "fold":
                pieces += _monotone_pieces(c, re)
        for sp in s.get("special_points", []):
            if sp["kind"] in ("cusp", "bt", "zero_hopf", "neutral_saddle", "double_hopf") \
                    and sp.get("re") is not None:
                style = {"cusp": "k*", "bt": "ms", "zero_hopf": "gD", "neutral_saddle": "cv",
                         "double_hopf": "rP"}[sp["kind"]]
                text = f"{sp['kind']} ({sp['re']:.2f}, {sp['c_lambda']:.1f})"
                ax.plot(sp["re"], sp["c_lambda"], style, ms=11, label=text)
    if len(pieces) >= 2:           # three steady states where two fold pieces cover c_lambda
        grid, left, right, count = _envelope(pieces)
        where = count >= 2
        ax.fill_betweenx(grid, np.where(where, left, np.nan), np.where(where, right, np.nan),
                         where=where, color="C0", alpha=0.25, lw=0, label="three steady states")
    _shade_unstable(ax, summaries)
    if c_all and max(c_all) > 10 * max(min(c_all), 1e-300):
        ax.set_yscale("log")
    ax.set_xlabel("Re")
    ax.set_ylabel("c_lambda")
    args = summaries[0].get("arguments", {})
    ax.set_title(title or "Re-c_lambda plane" + (f", mesh {args['mesh']}, outlet {args['outlet']}, "
                                                 f"p_e = {args['p_e']:g}" if "mesh" in args else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return finish(fig, path)


def orbit_figure(data):
    """Figure of an orbit file's arrays (bifurc.orbits.save_orbits): p_mid over one period of
    every orbit (colour by Re); the pressures at the beam ends over one period of the last
    orbit; the phase portrait p(0, 1) against p(L, 1) of every orbit; wall snapshots
    y_b - y_b(steady) of the last orbit at eight phases; the Floquet multipliers of every orbit
    in the unit disc.  Returns the figure (axes titled "p_mid", "beam-end pressures", "phase
    portrait", "wall snapshots", "multipliers")."""
    p, T, t = data["p"], data["T"], data["t"]
    colours = pyplot().cm.viridis(np.linspace(0, 0.9, len(p)))
    fig, ax = subplots(2, 3, figsize=(14, 8))
    a = ax[0, 0]
    for i in range(len(p)):
        a.plot(t[i] / T[i], data["p_mid"][i], color=colours[i], lw=0.9, label=f"Re = {p[i]:.3f}")
    a.set_xlabel("t / T"); a.set_ylabel("p_mid"); a.set_title("p_mid"); a.legend(fontsize=6)
    a = ax[0, 1]                                # about their means: the two differ by ~3
    for key, name in (("p_beam_start", "p(0, 1), beam start"), ("p_beam_end", "p(L, 1), beam end")):
        y = data[key][-1]
        a.plot(t[-1], y - y.mean(), label=f"{name} - {y.mean():.5f}")
    a.set_xlabel("t"); a.set_ylabel("p - mean"); a.set_title(f"beam-end pressures, Re = {p[-1]:.3f}")
    a.legend(fontsize=7)
    a = ax[0, 2]
    for i in range(len(p)):
        a.plot(data["p_beam_start"][i], data["p_beam_end"][i], color=colours[i], lw=0.9)
    a.set_xlabel("p at beam start (0, 1)"); a.set_ylabel("p at beam end (L, 1)"); a.set_title("phase portrait")
    a = ax[1, 0]
    for phase in np.arange(8) / 8:              # the states nearest eight equal phases
        k = int(np.argmin(np.abs(t[-1] / T[-1] - phase)))
        a.plot(data["l"], data["wall"][-1, k] - data["steady_wall"][-1], lw=0.9,
               label=f"t/T = {t[-1][k] / T[-1]:.2f}")
    a.set_xlabel("l"); a.set_ylabel("y_b - y_b(steady)"); a.set_title("wall snapshots"); a.legend(fontsize=6)
    a = ax[1, 1]
    z = np.exp(1j * np.linspace(0, 2 * np.pi, 361))
    a.plot(z.real, z.imag, "k-", lw=0.8)
    for i in range(len(p)):
        mu = data["multipliers"][i]
        mu = mu[np.isfinite(mu)]
        a.plot(mu.real, mu.imag, "o", color=colours[i], ms=4, mfc="none")
    a.set_aspect("equal"); a.set_xlabel("Re mu"); a.set_ylabel("Im mu"); a.set_title("multipliers")
    a = ax[1, 2]
    amp = 0.5 * np.ptp(data["p_mid"], axis=1)
    a.plot(p, amp, "o-", color="C0")
    a.set_xlabel("Re"); a.set_ylabel("amplitude of p_mid", color="C0"); a.set_title("family")
    b = a.twinx()
    b.plot(p, T, "s--", color="C3")
    b.set_ylabel("period T", color="C3")
    fig.tight_layout()
    return fig


def plot_orbit(data, path=None):
    """Figure of an orbit run's arrays (orbit_figure) with its title from data["meta"]."""
    meta = json.loads(str(data["meta"]))
    fig = orbit_figure(data)
    pr = meta.get("params", {})
    fig.suptitle(f"periodic orbits, c_lambda = {pr.get('c_lambda', float('nan')):g}, "
                 f"{meta.get('branch', '')} branch, mesh {meta.get('mesh', {}).get('level', '?')}, "
                 f"{meta.get('steps', '?')} BDF2 steps per period")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    if path is None:
        return fig
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
    return path
