"""The stages of a scene (bifurc.scenes): which a scene needs, and what each computes.

    steady     steady states at [steady] re (bifurc.channel.Channel.steady)
    branch     the steady branch [branch] re_start -> re_stop through the limit points
               (bifurc.branches.trace_branch), with eigenvalues at every point when the
               scene asks for stability or hopf; all states kept (for energy, figures)
    folds      the limit points of the branch
    stability  unstable count and leading eigenvalues along the branch, its crossings
    hopf       the Hopf points located on the branch (bifurc.crossings)
    energy     the energy budget P, F, D at [energy] points = [[Re, branch], ...]
    foldcurve  limit-point curves in (Re, c_lambda) (bifurc.curves.fold_curve_of_channel)
    neutral    neutral curves from the Hopf points of a trace (bifurc.curves.neutral_curves)
    cycle      a time integration to a limit cycle (bifurc.cycles.run_cycle)
    orbit      a periodic orbit with its Floquet multipliers (bifurc.orbits)
    figures    PNGs of the stages above that have one

Each compute function gets the context (scene, channel), its planned stage (inputs,
folder) and its upstream results; it returns the JSON result and may leave files in its
folder (listed in result["files"] / result["figures"]).  All quantities dimensionless.
"""
from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np

from continuation import Branch

from ..branches import BranchRows, branch_summary, state_at, trace_branch
from ..channel import Channel, steady_summary
from ..curves import curve_points, fold_curve_of_channel, hopf_rows, neutral_curves
from ..cycles import ChannelDAE, run_cycle
from ..orbits import (ChannelOrbitProblem, channel_cycle_from_hopf, channel_orbit, describe_orbit,
                      hopf_point_from_spectrum, map_hopf_state, orbit_cost, save_orbits,
                      steady_near)
from ..params import RunFailed, make_parameters
from ..problem import ChannelProblem
from ..reach import steady_at
from ..resolution import (check_curve_points, check_hopf, check_leading_hopf, format_hopf_check,
                          resolution_note)
from ..stability import spectrum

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

    def channel(self, level=None):
        """bifurc.channel.Channel on `level` (default: the scene's mesh); the effect switches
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
    return Branch.load(os.path.join(upstream["branch"][1], "branch.npz"))


def compute_steady(ctx, st, up):
    ch, label = ctx.channel(), st.inputs["branch"] or None
    rows, states, guess = [], [], None
    for re in st.inputs["re"]:
        s = ch.steady(ctx.par(re), guess=guess if label is None else None, branch=label, log=ctx.log)
        guess = s.U
        summary = steady_summary(ch, s)
        summary.pop("timing", None)
        rows.append({"re": re, **summary})
        states.append(s.U)
    np.savez(st.folder / "states.npz", re=np.array(st.inputs["re"]), U=np.array(states))
    return {"states": rows, "files": ["states.npz"]}


def _unreadable(path, log):
    """True (and the file moved aside to PATH.bad) when the branch file at `path` cannot be
    loaded at all (cut short by a kill during the write): that alone proves it invalid."""
    try:
        Branch.load(str(path))
        return False
    except Exception as err:                 # noqa: BLE001 - any failure to read is "unreadable"
        bad = path.with_name(path.name + ".bad")
        path.replace(bad)
        log(f"  cannot read {path} ({type(err).__name__}: {err}); moved aside to {bad.name}, tracing again")
        return True


def compute_branch(ctx, st, up):
    i, ch = st.inputs, ctx.channel()
    path = st.folder / "branch.npz"
    stability = None if i["stability"] is None else {
        "nev": i["stability"]["nev"], "band": (float(i["stability"]["band"][0]), int(i["stability"]["band"][1])),
        "backend": i["stability"]["backend"]}
    rows, branch = BranchRows(), None
    if path.exists():                        # an unfinished stage of a killed run: resume it
        if not _unreadable(path, ctx.log):
            # a readable file is resumed, and an error while resuming is the run's error: the
            # file stays for the next attempt (it used to be deleted on any ValueError)
            ctx.log(f"  resuming the trace saved in {path}")
            branch = trace_branch(ch, None, None, None, resume=str(path), callback=rows, log=ctx.log)
    if branch is None:
        branch = trace_branch(ch, ctx.par(i["re_start"]), i["re_start"], i["re_stop"], ds=i["ds"],
                              out=str(path), store_states="all", log=ctx.log, stability=stability,
                              callback=rows)
    reason = branch.stop_reason
    if reason.startswith("step failed") or reason.startswith("max_steps") or reason.startswith("interrupted"):
        raise RunFailed(f"the branch stopped at Re = {branch.params[-1]:.6g} before {i['re_stop']:g}: "
                        f"{reason.splitlines()[0]}; its {len(branch)} points are in {path} (the next "
                        f"run resumes it)")
    return {**branch_summary(branch), "files": ["branch.npz"]}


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
        for sp in _branch_file(up).special_points:
            if sp.kind == "hopf" and sp.state is not None:
                rows.append(check_hopf(ctx.channel(), ctx.par(sp.param), sp.state, sp.param,
                                       sp.data["omega"], log=ctx.log))
                ctx.log(format_hopf_check(rows[-1]))
        resolution["check"] = rows
    return {"hopf": hopf, "count": len(hopf), "band": b["statistics"].get("eigen_band"),
            "resolution": resolution}


def compute_energy(ctx, st, up):
    ch, branch = ctx.channel(), _branch_file(up)
    rows = []
    for re, label in st.inputs["points"]:
        par = ctx.par(float(re))
        U = state_at(ch, branch, float(re), label, par)
        e, o = ch.energy(U, par), ch.observables(U)
        rows.append({"re": float(re), "branch": label, "y_min": o["y_min"], "y_max": o["y_max"],
                     "p_mid": o["p_mid"], "P": e["P"], "F": e["F"], "D": e["D"],
                     "imbalance": e["imbalance"], "P_reaction": e["P_reaction"],
                     "imbalance_consistent": e["imbalance_consistent"]})
        if st.inputs["stability"] is not None:
            rows[-1].update(_spectrum_row(ch, par, U, st.inputs["stability"]))
    return {"points": rows}


def _spectrum_row(ch, par, U, options):
    """Unstable count, leading eigenvalue and wall mode (Re mu, Im mu) of the state U."""
    sp = spectrum(ChannelProblem(ch, par), U, par.re, nev=options["nev"], backend=options["backend"],
                  band=(float(options["band"][0]), int(options["band"][1])))
    mu = sp.eigenvalues
    wall = [z for z in mu if z.imag > WALL_OMEGA]
    best = max(wall, key=lambda z: z.real) if wall else None
    return {"unstable_count": sp.unstable_count, "leading": [float(mu[0].real), float(abs(mu[0].imag))] if len(mu) else None,
            "wall_pair": None if best is None else [float(best.real), float(best.imag)], "band": sp.band}


def _curve_summary(result, kind, extra):
    return {"curves": [curve_points(b, kind) for b in result["curves"]],
            "special_points": result["special_points"],
            "cost": {k: result[k] for k in ("accepted_points", "lu", "lu_per_point", "seconds")}, **extra}


def compute_foldcurve(ctx, st, up):
    i = st.inputs
    c0 = i["c_lambda_start"] or ctx.scene.tables["parameters"]["c_lambda"]
    r = fold_curve_of_channel(ctx.channel(i["mesh"]), ctx.par(i["re_start"], c_lambda=c0), c0, i["c_lambda_stop"],
                              re_start=i["re_start"], re_stop=i["re_stop"], ds=i["ds"],
                              max_steps=i["max_steps"], checkpoint=str(st.folder / "foldcurve"),
                              stop_at_cusp=i["stop_at_cusp"], log=ctx.log, callback=_curve_progress(ctx, "fold"))
    return _curve_summary(r, "fold", {"folds": [{"re": x, "c_lambda": c0} for x in r["folds"]],
                                      "fold_check": r["fold_check"]})


def compute_neutral(ctx, st, up):
    i = st.inputs
    c0 = i["c_lambda"] or ctx.scene.tables["parameters"]["c_lambda"]
    ch = ctx.channel(i["mesh"])
    r = neutral_curves(ch, ctx.par(i["re_start"], c_lambda=c0), c0, i["re_start"], i["re_stop"],
                       label=i["branch"], c_lambda_range=tuple(i["c_lambda_range"]), re_max=i["re_max"],
                       ds=i["ds"], max_steps=i["max_steps"], log=ctx.log, checkpoint=str(st.folder / "neutral"),
                       stability={"nev": i["nev"], "band": (float(i["band"][0]), int(i["band"][1])),
                                  "backend": i["backend"]}, callback=_curve_progress(ctx, "hopf"),
                       zero_hopf={"nev": 4, "backend": i["backend"]} if i["zero_hopf"] else None)
    resolution = _note(ctx, "neutral curves", i["mesh"])
    if i.get("check_resolution"):
        resolution["check"] = check_curve_points(ch, ctx.par(i["re_start"], c_lambda=c0), r["curves"])
    return _curve_summary(r, "hopf", {"hopf": hopf_rows(r, c0),
                                      "resolution": resolution})


def _curve_progress(ctx, kind):
    def callback(branch):
        k = len(branch) - 1
        ctx.log(f"  {kind} curve point {k}: c_lambda = {branch.params[k]:.6g}, Re = {branch.observables['p1'][k]:.6f}")
    return callback


def compute_cycle(ctx, st, up):
    i, path = st.inputs, st.folder / "cycle.npz"
    resume = str(path) if path.exists() and os.path.exists(f"{path}.meta.json") else None
    summary, _ = run_cycle(ctx.channel(i["mesh"]), ctx.par(i["re"]), branch=i["branch"], start=i["start"], dt=i["dt"],
                           periods=i["periods"] or None, t_end=i["t_end"] or None, out=str(path),
                           resume=resume, log=ctx.log, amplitude=i["amplitude"],
                           band=(float(i["band"][0]), int(i["band"][1])), omega=i["omega"] or None,
                           on_period=lambda k, c, t: ctx.log(f"  period {k}: T = {c['period']:.5f}, "
                                                             f"amplitude of p_mid {c['amplitude']:.3e} (t = {t:.3f})"))
    return {**summary, "files": ["cycle.npz", "cycle.npz.meta.json"]}


def compute_orbit(ctx, st, up):
    i = st.inputs
    ch = ctx.channel(i["mesh"])
    par = ctx.par(i["re"])
    U, label, _ = steady_at(ch, par, i["branch"], log=ctx.log)
    band = (float(i["band"][0]), int(i["band"][1]))
    sp = spectrum(ChannelProblem(ch, par), U, par.re, band=band, backend="arpack")
    problem = ChannelOrbitProblem(ch, par)
    omega = i["omega"] or None
    hopf, lam = hopf_point_from_spectrum(U, par.re, sp, omega)
    progress = lambda d: "gmres_step" in d or ctx.log(  # noqa: E731 (GMRES reports are skipped)
        f"  Newton {d['iteration']}: max|Phi - U0| = {d['residual']:.3e}, T = {d['T']:.6f}")
    if i["from_hopf"]:          # from the period map's Hopf point, as `bifurc orbit --from-hopf`
        U, par_h, sp, lam, _ = map_hopf_state(ch, par, U, sp, lam, i["steps"], band, log=ctx.log)
        start, _, _ = channel_cycle_from_hopf(problem, U, par_h.re, sp, N=i["steps"], amplitude=i["amplitude"],
                                              tol=i["tol"], omega=lam.imag, callback=progress)
        orbit = start.orbit
    else:
        orbit = channel_orbit(problem, U + i["amplitude"] * hopf.phi.real, 2 * np.pi / hopf.omega, par.re,
                              N=i["steps"], tol=i["tol"], callback=progress)
    parp = problem.par(orbit.trajectory.p)
    steady = steady_near(ch, parp, U)
    row, series = describe_orbit(ch, parp, orbit.trajectory, orbit.multipliers, steady)
    row.update(kind="hopf_start" if i["from_hopf"] else "orbit", cost=orbit_cost(orbit.stats))
    meta = {"params": ch.params_info(par), "mesh": ch.mesh_info(), "branch": label,
            "eigenvalue": [float(lam.real), float(lam.imag)], "steps": i["steps"], "orbits": [row]}
    save_orbits(str(st.folder / "orbit.npz"), ch, [row], [series], [orbit.trajectory.states[0]],
                [ChannelDAE(ch, parp).wall(steady)], meta)
    resolution = _note(ctx, "orbits and their Hopf points", i["mesh"])
    if i.get("check_resolution"):
        resolution["check"] = check_leading_hopf(ch, par, U, lam.imag, ctx.log)
    return {**meta, "files": ["orbit.npz"], "resolution": resolution}


def compute_figures(ctx, st, up):
    from .. import plotting
    made = []
    folder = st.folder
    for fig in st.inputs["draw"]:
        path = folder / f"{fig}.png"
        if fig == "walls":
            with np.load(os.path.join(up["steady"][1], "states.npz")) as f:
                states = [SimpleNamespace(U=U, par=ctx.par(float(re))) for re, U in zip(f["re"], f["U"])]
            plotting.plot_steady_states(ctx.channel(), states, path)
        elif fig == "diagram":
            plotting.plot_branch(Branch.load(os.path.join(up["branch"][1], "branch.npz")), path,
                                 title=_title(ctx))
        elif fig == "stability":
            stability_figure(up["stability"][0], path, _title(ctx))
        elif fig == "plane":
            kinds = [k for k in ("foldcurve", "neutral") if k in up]
            plotting.plot_curves([up[k][0] for k in kinds], path, title="Re-c_lambda plane: " + ", ".join(
                f"{k} on {ctx.scene.tables[k]['mesh']}" for k in kinds))
        elif fig == "cycle":
            plotting.plot_cycle(os.path.join(up["cycle"][1], "cycle.npz"), path)
        elif fig == "orbit":
            plotting.plot_orbit(os.path.join(up["orbit"][1], "orbit.npz"), path)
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

