"""The stages of a scene (bifurc.scenes): which a scene needs, and what each computes.

    steady     steady states at [steady] re (bifurc.Channel.steady)
    branch     the steady branch [branch] re_start -> re_stop through the limit points
               (bifurc.Channel.branch), with eigenvalues at every point when the
               scene asks for stability or hopf; all states kept (for energy, figures)
    folds      the limit points of the branch
    stability  unstable count and leading eigenvalues along the branch, its crossings
    hopf       the Hopf points located on the branch (bifurc.crossings)
    energy     the energy budget P, F, D at [energy] points = [[Re, branch], ...]
    foldcurve  limit-point curves in (Re, c_lambda) (bifurc.Channel.fold_curves)
    neutral    neutral curves from the Hopf points of a trace (bifurc.Channel.neutral_curves)
    cycle      a time integration to a limit cycle (bifurc.Channel.cycle)
    orbit      a periodic orbit with its Floquet multipliers (bifurc.Channel.orbit)
    figures    PNGs of the stages above that have one (the results' plot, bifurc.plotting
               for the figures that combine several)

The stages compute through the API (bifurc.api, bifurc.results) only.

Each compute function gets the context (scene, channel), its planned stage (inputs,
folder) and its upstream results; it returns the JSON result and may leave files in its
folder (listed in result["files"] / result["figures"]).  All quantities dimensionless.
"""
from __future__ import annotations

import os

import numpy as np

from .. import plotting
from ..api import Channel, resume
from ..loading import load
from ..branches import BranchRows
from ..params import RunFailed, make_parameters
from ..results import state_of
from ..resolution import format_hopf_check, resolution_note

WALL_OMEGA = 0.5       # complex pairs above this frequency are wall modes


class StageContext:
    """What stages share: the scene, its parameters, one Channel per mesh level (built on
    first use)."""

    def __init__(self, scene, log=print):
        self.scene, self.log, self._channels = scene, log, {}

    def par(self, re=200.0, **changes):
        p, m = self.scene.tables["parameters"], self.scene.tables["model"]
        kw = dict(re=re, c_lambda=p["c_lambda"], p_e=p["p_e"], T=p["T"], law=m["law"], outlet=m["outlet"],
                  wall_mass=m["wall_mass"], wall_damping=m["wall_damping"])
        kw.update(changes)
        return make_parameters(**kw)

    def problem(self, re=200.0, level=None, **changes):
        """The scene's problem (bifurc.Channel on `level`) at Re = re and its parameters
        with `changes`."""
        return self.channel(level).with_parameters(self.par(re, **changes))

    def channel(self, level=None):
        """bifurc.Channel on `level` (default: the scene's mesh); the effect switches
        convection and beam are passed only when they differ from the defaults (True, "elastic")."""
        level = level or self.scene.mesh
        if level not in self._channels:
            m = self.scene.tables["model"]
            kw = {"wall_inertia": m["wall_mass"] > 0}
            if not m["convection"]:
                kw["convection"] = False
            if m["beam"] != "elastic":
                kw["beam"] = m["beam"]
            self._channels[level] = Channel(level, **kw)
        return self._channels[level]


def _branch_file(upstream):
    return load(os.path.join(upstream["branch"][1], "branch.npz"))


def compute_steady(ctx, st, up):
    label = st.inputs["branch"] or None
    rows, states, guess = [], [], None
    for re in st.inputs["re"]:
        s = ctx.problem(re).steady(guess=guess if label is None else None, branch=label, log=ctx.log)
        guess = s.U
        summary = s.to_json()
        summary.pop("timing", None)
        rows.append({"re": re, **summary})
        states.append(s.U)
    np.savez(st.folder / "states.npz", re=np.array(st.inputs["re"]), U=np.array(states))
    return {"states": rows, "files": ["states.npz"]}


def _unreadable(path, log):
    """True (and the file moved aside to PATH.bad) when the branch file at `path` cannot be
    loaded at all (cut short by a kill during the write): that alone proves it invalid."""
    try:
        load(str(path))
        return False
    except Exception as err:                 # noqa: BLE001 - any failure to read is "unreadable"
        bad = path.with_name(path.name + ".bad")
        path.replace(bad)
        log(f"  cannot read {path} ({type(err).__name__}: {err}); moved aside to {bad.name}, tracing again")
        return True


def compute_branch(ctx, st, up):
    i = st.inputs
    path = st.folder / "branch.npz"
    rows, result = BranchRows(), None
    if path.exists():                        # an unfinished stage of a killed run: resume it
        if not _unreadable(path, ctx.log):
            # a readable file is resumed, and an error while resuming is the run's error: the
            # file stays for the next attempt (it used to be deleted on any ValueError)
            ctx.log(f"  resuming the trace saved in {path}")
            result = resume(str(path), callback=rows, log=ctx.log)
    if result is None:
        s = i["stability"] or {}
        result = ctx.problem(i["re_start"]).branch(
            re=(i["re_start"], i["re_stop"]), ds=i["ds"], out=str(path), store="all", log=ctx.log,
            stability=i["stability"] is not None, nev=s.get("nev", 6), backend=s.get("backend", "slepc"),
            band=(float(s["band"][0]), int(s["band"][1])) if s else (3.0, 4), callback=rows)
    branch = result.data
    reason = branch.stop_reason
    if reason.startswith("step failed") or reason.startswith("max_steps") or reason.startswith("interrupted"):
        raise RunFailed(f"the branch stopped at Re = {branch.params[-1]:.6g} before {i['re_stop']:g}: "
                        f"{reason.splitlines()[0]}; its {len(branch)} points are in {path} (the next "
                        f"run resumes it)")
    return {**result.to_json(), "files": ["branch.npz"]}


def compute_folds(ctx, st, up):
    b = up["branch"][0]
    folds = [{k: sp.get(k) for k in ("re", "branch", "y_min", "y_max", "p_mid", "P", "converged",
                                     "eigenvalue_zero_re")} for sp in b["special_points"] if sp["kind"] == "fold"]
    return {"folds": folds, "count": len(folds), "stop_reason": b["stop_reason"]}


def compute_stability(ctx, st, up):
    b = up["branch"][0]
    rows = []
    for q in b["points"]:
        lead = q.get("leading_eigenvalues") or []
        pairs = [z for z in lead if z[1] > 1e-9]
        rows.append({"re": q["re"], "branch": q["branch"], "unstable_count": q.get("unstable_count"),
                     "leading": lead[0] if lead else None,
                     "leading_pair": max(pairs, key=lambda z: z[0]) if pairs else None,
                     # the wall mode (omega about 1-1.6, docs/REFERENCE.md), not the slow mode (0.14)
                     "wall_pair": max(wall, key=lambda z: z[0]) if (wall := [z for z in pairs if z[1] > WALL_OMEGA]) else None})
    verdict = {}
    for name in ("upper", "intermediate", "lower"):
        on = [r for r in rows if r["branch"] == name]
        if on:
            bad = [r["re"] for r in on if r["unstable_count"]]
            verdict[name] = {"re_range": [min(r["re"] for r in on), max(r["re"] for r in on)],
                             "points": len(on), "unstable_points": len(bad),
                             "unstable_re": [min(bad), max(bad)] if bad else None}
    crossings = [sp for sp in b["special_points"] if sp["kind"] == "hopf"]
    return {"points": rows, "branches": verdict, "crossings": crossings,
            "band": b["statistics"].get("eigen_band"), "resolution": _note(ctx, "eigenvalues")}


def _note(ctx, what, level=None):
    """The mesh level's resolution note (bifurc.resolution), logged once per stage."""
    level = level or ctx.scene.mesh
    text = resolution_note(level, what)
    if text:
        ctx.log(text)
    return {"level": level, "note": text}


def compute_hopf(ctx, st, up):
    b = up["branch"][0]
    keys = ("re", "omega", "period", "branch", "mu_real", "stability", "converged", "y_min", "p_mid")
    hopf = [{k: sp.get(k) for k in keys} for sp in b["special_points"] if sp["kind"] == "hopf"]
    resolution = _note(ctx, "Hopf points")
    if st.inputs.get("check_resolution"):
        rows = []
        for h in _branch_file(up).hopf:
            rows.append(h.check_resolution(log=ctx.log))
            ctx.log(format_hopf_check(rows[-1]))
        resolution["check"] = rows
    return {"hopf": hopf, "count": len(hopf), "band": b["statistics"].get("eigen_band"),
            "resolution": resolution}


def compute_energy(ctx, st, up):
    branch = _branch_file(up)
    rows = []
    for re, label in st.inputs["points"]:
        state = branch.steady(float(re), label)
        e, o = state.energy, state.observables
        rows.append({"re": float(re), "branch": label, "y_min": o["y_min"], "y_max": o["y_max"],
                     "p_mid": o["p_mid"], "P": e["P"], "F": e["F"], "D": e["D"],
                     "imbalance": e["imbalance"], "P_reaction": e["P_reaction"],
                     "imbalance_consistent": e["imbalance_consistent"]})
        if st.inputs["stability"] is not None:
            rows[-1].update(_spectrum_row(state, st.inputs["stability"]))
    return {"points": rows}


def _spectrum_row(state, options):
    """Unstable count, leading eigenvalue and wall mode (Re mu, Im mu) of the state."""
    sp = state.spectrum(nev=options["nev"], backend=options["backend"],
                        band=(float(options["band"][0]), int(options["band"][1])))
    mu = sp.eigenvalues
    wall = [z for z in mu if z.imag > WALL_OMEGA]
    best = max(wall, key=lambda z: z.real) if wall else None
    return {"unstable_count": sp.unstable_count, "leading": [float(mu[0].real), float(abs(mu[0].imag))] if len(mu) else None,
            "wall_pair": None if best is None else [float(best.real), float(best.imag)], "band": sp.band}


def compute_foldcurve(ctx, st, up):
    i = st.inputs
    c0 = i["c_lambda_start"] or ctx.scene.tables["parameters"]["c_lambda"]
    curves = ctx.problem(i["re_start"], i["mesh"], c_lambda=c0).fold_curves(
        (c0, i["c_lambda_stop"]), re=(i["re_start"], i["re_stop"]), ds=i["ds"], max_steps=i["max_steps"],
        checkpoint=str(st.folder / "foldcurve"), stop_at_cusp=i["stop_at_cusp"], log=ctx.log,
        callback=_curve_progress(ctx, "fold"))
    return curves.summary


def compute_neutral(ctx, st, up):
    i = st.inputs
    c0 = i["c_lambda"] or ctx.scene.tables["parameters"]["c_lambda"]
    ch = ctx.problem(i["re_start"], i["mesh"], c_lambda=c0)
    curves = ch.neutral_curves((i["re_start"], i["re_stop"]), tuple(i["c_lambda_range"]), branch=i["branch"],
                               re_max=i["re_max"], ds=i["ds"], max_steps=i["max_steps"], nev=i["nev"],
                               band=(float(i["band"][0]), int(i["band"][1])), backend=i["backend"],
                               zero_hopf=bool(i["zero_hopf"]), checkpoint=str(st.folder / "neutral"),
                               log=ctx.log, callback=_curve_progress(ctx, "hopf"))
    resolution = _note(ctx, "neutral curves", i["mesh"])
    if i.get("check_resolution"):
        resolution["check"] = curves.check_resolution()
    return {**curves.summary, "resolution": resolution}


def _curve_progress(ctx, kind):
    def callback(branch):
        k = len(branch) - 1
        ctx.log(f"  {kind} curve point {k}: c_lambda = {branch.params[k]:.6g}, Re = {branch.observables['p1'][k]:.6f}")
    return callback


def compute_cycle(ctx, st, up):
    i, path = st.inputs, st.folder / "cycle.npz"
    on_period = lambda k, c, t: ctx.log(f"  period {k}: T = {c['period']:.5f}, "   # noqa: E731
                                        f"amplitude of p_mid {c['amplitude']:.3e} (t = {t:.3f})")
    if path.exists() and os.path.exists(f"{path}.meta.json"):
        result = resume(str(path), log=ctx.log, on_period=on_period)
    else:
        result = ctx.problem(i["re"], i["mesh"]).cycle(
            branch=i["branch"], start=i["start"], dt=i["dt"], periods=i["periods"] or None,
            t_end=i["t_end"] or None, out=str(path), log=ctx.log, amplitude=i["amplitude"],
            band=(float(i["band"][0]), int(i["band"][1])), omega=i["omega"] or None, on_period=on_period)
    return {**result.summary, "files": ["cycle.npz", "cycle.npz.meta.json"]}


def compute_orbit(ctx, st, up):
    i = st.inputs
    progress = lambda d: "iteration" in d and ctx.log(  # noqa: E731 (GMRES/Picard reports are skipped)
        f"  Newton {d['iteration']}: max|Phi - U0| = {d['residual']:.3e}, T = {d['T']:.6f}")
    state = ctx.problem(i["re"], i["mesh"]).steady(branch=i["branch"], log=ctx.log)
    orbit = state.channel.orbit(state=state, from_hopf=i["from_hopf"], amplitude=i["amplitude"],
                                omega=i["omega"] or None, steps=i["steps"], tol=i["tol"],
                                band=(float(i["band"][0]), int(i["band"][1])), log=ctx.log, progress=progress)
    orbit.save(str(st.folder / "orbit.npz"))
    resolution = _note(ctx, "orbits and their Hopf points", i["mesh"])
    if i.get("check_resolution"):
        resolution["check"] = state.check_hopf_start(orbit.meta["eigenvalue"][1], ctx.log)
    return {**orbit.to_json(), "files": ["orbit.npz"], "resolution": resolution}


def compute_figures(ctx, st, up):
    made = []
    folder = st.folder
    for fig in st.inputs["draw"]:
        path = folder / f"{fig}.png"
        if fig == "walls":
            with np.load(os.path.join(up["steady"][1], "states.npz")) as f:
                states = [state_of(ctx.problem(float(re)), U, "stage") for re, U in zip(f["re"], f["U"])]
            plotting.plot_steady_states(ctx.channel(), states, path)
        elif fig == "diagram":
            _branch_file(up).plot(path, title=_title(ctx))
        elif fig == "stability":
            stability_figure(up["stability"][0], path, _title(ctx))
        elif fig == "plane":
            kinds = [k for k in ("foldcurve", "neutral") if k in up]
            plotting.plot_curves([up[k][0] for k in kinds], path, title="Re-c_lambda plane: " + ", ".join(
                f"{k} on {ctx.scene.tables[k]['mesh']}" for k in kinds))
        elif fig in ("cycle", "orbit"):
            load(os.path.join(up[fig][1], f"{fig}.npz")).plot(path)
        made.append(path.name)
    return {"figures": made}


def _title(ctx):
    p, m = ctx.scene.tables["parameters"], ctx.scene.tables["model"]
    return (f"c_lambda = {p['c_lambda']:g}, p_e = {p['p_e']:g}, law {m['law']}, outlet {m['outlet']}, "
            f"mesh {ctx.scene.mesh}")


def stability_figure(result, path, title=""):
    """Real part of the leading eigenvalue and of the leading complex pair along the branch
    (by steady branch), with Re mu = 0 marked."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    styles = {"upper": "-", "intermediate": "--", "lower": "-."}
    for name, ls in styles.items():
        on = [r for r in result["points"] if r["branch"] == name and r["leading"]]
        if on:
            ax.plot([r["re"] for r in on], [r["leading"][0] for r in on], ls, color="C0", lw=3,
                    alpha=0.4, label=f"leading mu ({name})")
            for key, colour, what in (("leading_pair", "C3", "leading complex pair"),
                                      ("wall_pair", "C2", f"wall mode, omega > {WALL_OMEGA:g}")):
                pairs = [r for r in on if r.get(key)]
                ax.plot([r["re"] for r in pairs], [r[key][0] for r in pairs], ls, color=colour,
                        label=f"{what} ({name})")
    for sp in result["crossings"]:
        ax.plot(sp["re"], 0.0, "ks", mfc="none")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("Re")
    ax.set_ylabel("Re mu")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


COMPUTE = {"steady": compute_steady, "branch": compute_branch, "folds": compute_folds,
           "stability": compute_stability, "hopf": compute_hopf, "energy": compute_energy,
           "foldcurve": compute_foldcurve, "neutral": compute_neutral, "cycle": compute_cycle,
           "orbit": compute_orbit, "figures": compute_figures}


def compute(name, ctx, st, up):
    return COMPUTE[name](ctx, st, up)

