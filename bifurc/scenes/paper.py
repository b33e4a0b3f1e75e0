"""The original work's main results beside ours: the paper scenes' tables and report.md
(`bifurc paper`, bifurc.cli.scenes), and the tables every scene run writes."""
from __future__ import annotations

import math
from pathlib import Path

from .graph import code_version

SCENES_DIR = Path(__file__).resolve().parents[2] / "scenes"


PAPER_SCENES = ("c1600_diagram", "c500_diagram", "overview")


PLANE_SCENE = "overview"         # its neutral stage runs on `dynamic`: hours the first time


CUSP_CONVERGED = (3221.97, 201.5256)     # docs/REFERENCE.md: c_lambda, Re over coarse, medium, fine


# Published values (docs/REFERENCE.md, "c_lambda = 1600"): fine mesh of 36 657 triangles; the
# Hopf values are brackets from time stepping, not eigenvalues.
PUBLISHED_1600 = {"upper limit point Re": 202.316, "lower limit point Re": 201.834,
                  "upper-branch Hopf Re": 192.2, "lower-branch Hopf Re": 212.65}


# docs/REFERENCE.md, "What our converged model gives": our converged folds with the parallel
# outlet (coarse to fine within 2e-5) and the c_lambda = 500 upper wall-mode periods.
CONVERGED_1600 = {"upper limit point Re": 202.323, "lower limit point Re": 201.854}


WALL_MODE_500 = {196.0: 5.4, 200.0: 6.6}


def _f(x, digits=6):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}" if isinstance(x, (int, float)) else str(x)


def _folds(run):
    folds = run.results.get("folds", {}).get("folds", [])
    up = [f["re"] for f in folds if f["branch"].startswith("upper")]
    low = [f["re"] for f in folds if f["branch"].startswith("intermediate")]
    return (max(up) if up else None), (min(low) if low else None)


def _hopf(run, branch):
    return [h for h in run.results.get("hopf", {}).get("hopf", []) if h.get("branch") == branch]


def _nearest_point(run, re, branch):
    """The energy table's state at (re, branch), which has its own spectrum; else the nearest
    point of the branch."""
    exact = [p for p in run.results.get("energy", {}).get("points", [])
             if p["branch"] == branch and abs(p["re"] - re) < 1e-9 and p.get("wall_pair")]
    if exact:
        return exact[0]
    pts = [p for p in run.results.get("stability", {}).get("points", []) if p["branch"] == branch]
    return min(pts, key=lambda p: abs(p["re"] - re)) if pts else None


def report(runs, seconds):
    by = {r.scene.name: r for r in runs}
    lines = ["# bifurc paper: our values beside the published ones", "",
             "Published: docs/REFERENCE.md (P2/P1, 36 657 triangles; Hopf values from time stepping). "
             f"Ours: mesh {runs[0].scene.mesh}, eigenvalue-based stability, code version {code_version()} "
             f"(bifurc.scenes). Total {seconds:.0f} s.", ""]
    r = by.get("c1600_diagram")
    if r is not None:
        upper, lower = _folds(r)
        lines += ["## c_lambda = 1600", "", "| quantity | ours | published | our converged (docs/REFERENCE.md) |",
                  "|---|---|---|---|",
                  f"| upper limit point Re | {_f(upper, 8)} | {PUBLISHED_1600['upper limit point Re']} | {CONVERGED_1600['upper limit point Re']} |",
                  f"| lower limit point Re | {_f(lower, 8)} | {PUBLISHED_1600['lower limit point Re']} | {CONVERGED_1600['lower limit point Re']} |"]
        for branch, key in (("upper", "upper-branch Hopf Re"), ("lower", "lower-branch Hopf Re")):
            h = _hopf(r, branch)
            ours = ", ".join(f"{x['re']:.4f} (omega {x['omega']:.4f})" for x in h) or "none: stable"
            lines.append(f"| {key} | {ours} | {PUBLISHED_1600[key]} | none: stable to Re 400 |")
        for re, branch in ((192.21, "upper"), (212.0, "lower")):
            p = _nearest_point(r, re, branch)
            if p and p["wall_pair"]:
                z = p["wall_pair"]
                lines.append(f"| wall mode, {branch} branch, Re {p['re']:.3f} | {z[0]:+.4f} {z[1]:+.4f}i | "
                             f"oscillates (Hopf {'192.2' if branch == 'upper' else '212.65'}) | "
                             f"{'-0.095 +- 1.50i (Re 192)' if branch == 'upper' else '-0.16 +- 1.6i (Re 212)'} |")
        lines += ["", "Energy budget of steady states (published: P0 + F0 = D0, F0 of order 1e-7 to 1e-6, "
                  "P0 about 2.3 to 2.5; at Re 202.1 the driving work is ordered lower > intermediate > upper):", "",
                  "| Re | branch | P0 | F0 | D0 | (P0 + F0 - D0)/D0 | consistent forms |", "|---|---|---|---|---|---|---|"]
        for e in r.results.get("energy", {}).get("points", []):
            lines.append(f"| {e['re']:g} | {e['branch']} | {e['P']:.6f} | {e['F']:.3e} | {e['D']:.6f} | "
                         f"{e['imbalance']:.2e} | {e['imbalance_consistent']:.1e} |")
        lines += ["", "(The published forms of P and F close the budget to the discretisation error; "
                  "the consistent forms (inlet reaction, volume form of F, outlet work) to round-off.)"]
        tongue = {e["branch"]: e["P"] for e in r.results.get("energy", {}).get("points", []) if abs(e["re"] - 202.1) < 1e-9}
        if len(tongue) == 3:
            ordered = tongue["lower"] > tongue["intermediate"] > tongue["upper"]
            lines += ["", f"Ordering at Re 202.1, lower > intermediate > upper: {'yes' if ordered else 'NO'}."]
        lines.append("")
    r = by.get("c500_diagram")
    if r is not None:
        upper, lower = _folds(r)
        lines += ["## c_lambda = 500", "", f"Limit points (ours): upper {_f(upper, 8)}, lower {_f(lower, 8)} "
                  "(no published values).", "",
                  "| upper branch, Re | wall mode, ours | its period | docs/REFERENCE.md period | published |",
                  "|---|---|---|---|---|"]
        for re, period in WALL_MODE_500.items():
            p = _nearest_point(r, re, "upper")
            if p and p["wall_pair"]:
                z = p["wall_pair"]
                lines.append(f"| {p['re']:.3f} | {z[0]:+.4f} {z[1]:+.4f}i | {2 * math.pi / z[1]:.3f} | {period} | "
                             f"oscillates (grows) |")
        h = _hopf(r, "upper") + _hopf(r, "lower")
        lines += ["", "Hopf points (ours): " + (", ".join(f"Re {x['re']:.4f} ({x['branch']})" for x in h) or "none"), ""]
    r = by.get(PLANE_SCENE)
    if r is not None:
        lines += plane_lines(r)
    lines += ["## Stages", ""]
    for run in runs:
        lines.append(f"- {run.scene.name}: " + ", ".join(f"{x['stage']} {x['action']} {x['seconds']:.1f} s"
                                                       for x in run.records))
    return "\n".join(lines) + "\n"


def plane_lines(run):
    """The report's Re-c_lambda section: the cusp beside the converged one, each neutral
    curve's extent and Re minimum, the codimension-2 points, and the meshes."""
    t = run.scene.tables
    fold, neutral = run.results.get("foldcurve", {}), run.results.get("neutral", {})
    lines = ["## The Re - c_lambda plane (p_e = 1.95)", "",
             f"Figure: {run.scene.name}/plane.png. Fold curves on {t['foldcurve']['mesh']}, neutral "
             f"curves on {t['neutral']['mesh']}"
             + (f" ({neutral['resolution']['note']})" if neutral.get("resolution", {}).get("note") else "")
             + ". Published (docs/REFERENCE.md): a tongue of three steady states closing at a cusp; a "
               "non-monotonic lower-branch neutral curve (restabilising at large Re for large c_lambda).", ""]
    cusps = [sp for sp in fold.get("special_points", []) if sp["kind"] == "cusp"]
    for sp in cusps:
        lines.append(f"Cusp (ours): c_lambda {sp['c_lambda']:.2f}, Re {sp['re']:.4f}; converged "
                     f"(docs/REFERENCE.md): c_lambda {CUSP_CONVERGED[0]}, Re {CUSP_CONVERGED[1]}.")
    hopf = neutral.get("hopf", [])
    starts = ", ".join(f"c_lambda {h['c_lambda']:g}, Re {h['re']:.4f} (omega {h['omega']:.4f})" for h in hopf)
    lines += ["", f"Neutral curves from the Hopf points {starts or 'none'}.", "",
              "| curve | points | c_lambda range | Re range | Re minimum (at c_lambda) | ends |", "|---|---|---|---|---|---|"]
    for i, c in enumerate(neutral.get("curves", [])):
        pts = c["points"]
        if not pts:
            continue
        re_, cl = [p["re"] for p in pts], [p["c_lambda"] for p in pts]
        k = min(range(len(pts)), key=lambda j: re_[j])
        lines.append(f"| {i} | {len(pts)} | {min(cl):.4g} - {max(cl):.4g} | {min(re_):.4f} - {max(re_):.4f} | "
                     f"{re_[k]:.4f} ({cl[k]:.4g}) | {c.get('stop_reason') or '-'} |")
    codim2 = [sp for sp in neutral.get("special_points", [])
              if sp["kind"] in ("bt", "zero_hopf", "double_hopf", "neutral_saddle") and sp.get("re") is not None]
    lines += ["", "Codimension-2 points on the neutral curves: " + (", ".join(
        f"{sp['kind']} (Re {sp['re']:.4f}, c_lambda {sp['c_lambda']:.4f})" for sp in codim2) or "none"), ""]
    return lines


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.8g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"
    if isinstance(v, list):
        return " ... ".join(_fmt(x) for x in v)
    return str(v)


def _table(title, rows, keys):
    if not rows:
        return f"### {title}\n\nnone\n\n"
    lines = [f"### {title}", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_fmt(r.get(k)) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n\n"


def tables_text(run):
    """Markdown tables of a scene run's results (the human view; JSON has everything)."""
    r, out = run.results, [f"## scene {run.scene.name} (mesh {run.scene.mesh_text()})\n\n"]
    if "steady" in r:
        rows = [{"re": s["re"], "branch": s["branch"], **s["observables"], **{k: s["energy"][k] for k in ("P", "F", "D", "imbalance")}}
                for s in r["steady"]["states"]]
        out.append(_table("steady states", rows, ["re", "branch", "y_min", "y_max", "p_mid", "P", "F", "D", "imbalance"]))
    if "folds" in r:
        out.append(_table("limit points", r["folds"]["folds"], ["re", "branch", "y_min", "y_max", "p_mid", "P"]))
    if "hopf" in r:
        out.append(_table(f"Hopf points (band: {r['hopf']['band']})", r["hopf"]["hopf"],
                          ["re", "omega", "period", "branch", "stability", "converged"]))
    if "stability" in r:
        rows = [{"branch": k, **v} for k, v in r["stability"]["branches"].items()]
        out.append(_table("stability along the branch", rows, ["branch", "re_range", "points", "unstable_points", "unstable_re"]))
        z = lambda v: "-" if not v else f"{v[0]:+.5f} {v[1]:+.5f}i"          # noqa: E731
        rows = [{"re": q["re"], "branch": q["branch"], "unstable": q["unstable_count"], "leading mu": z(q["leading"]),
                 "wall mode": z(q.get("wall_pair"))} for q in r["stability"]["points"]]
        out.append(_table("leading eigenvalues along the branch", rows, ["re", "branch", "unstable", "leading mu", "wall mode"]))
    if "energy" in r:
        out.append(_table("energy budget (steady)", r["energy"]["points"],
                          ["re", "branch", "y_min", "p_mid", "P", "F", "D", "imbalance", "imbalance_consistent"]))
        z = lambda v: "-" if not v else f"{v[0]:+.5f} {v[1]:+.5f}i"          # noqa: E731
        rows = [{"re": q["re"], "branch": q["branch"], "unstable": q["unstable_count"], "leading mu": z(q["leading"]),
                 "wall mode": z(q["wall_pair"])} for q in r["energy"]["points"] if "unstable_count" in q]
        if rows:
            out.append(_table("stability of the energy table's states", rows,
                              ["re", "branch", "unstable", "leading mu", "wall mode"]))
    for kind in ("foldcurve", "neutral"):
        if kind in r:
            rows = [{"curve": i, "points": len(c["points"]), "c_lambda": [c["points"][0]["c_lambda"], c["points"][-1]["c_lambda"]],
                     "re": [c["points"][0]["re"], c["points"][-1]["re"]], "stop": c["stop_reason"]}
                    for i, c in enumerate(r[kind]["curves"])]
            out.append(_table(f"{kind} curves", rows, ["curve", "points", "c_lambda", "re", "stop"]))
            out.append(_table(f"{kind} special points", r[kind]["special_points"], ["name", "c_lambda", "re", "curve", "converged"]))
    if "cycle" in r:
        out.append(_table("time integration", [r["cycle"]], ["state", "stop_reason", "cycles", "period",
                                                                "amplitude_p_mid", "mean_p_mid", "steps"]))
    if "orbit" in r:
        out.append(_table("periodic orbit", r["orbit"]["orbits"], ["p", "T", "p_mid_amplitude", "stable", "trivial_error"]))
    return "".join(out)

