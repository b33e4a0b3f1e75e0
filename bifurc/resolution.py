"""How well a mesh level resolves what it reports, and checking it on the next rung.

`VALIDITY` is the one table of what each named mesh level resolves, from measured ladders
(benchmarks/accuracy.py, fold_convergence.py, hopf_resolution.py, dynamic_resolution.py;
docs/results.md, "Which mesh resolves what"): every command that reports eigenvalues, Hopf points, neutral curves or
orbits reads it and, on a level not validated for them, prints one note line (and puts
it in the JSON).  A note, never an error.

`check_hopf` relocates a Hopf point on the next rung (every mesh count of the level times
NEXT_RUNG, the same grading): the state moves by interpolation (channel.transfer), Newton
at the same Re, the eigenvalue nearest i omega by one shift-invert target, then Newton on
the minimally augmented Hopf system (bifurc.crossings.hopf_newton).  The differences in
Re and omega are the user's error estimate.  A mode that the next rung does not have (a
Newton failure, a jump, or no eigenvalue near i omega) is reported as lost: the point is
then a property of the coarser mesh.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from channel.mesh import scaled_count
from channel.steady import solve_steady
from channel.transfer import transfer_state
from solvers.linear import release_unused_analyses
from solvers.newton import NewtonError

from .crossings import hopf_newton, lyapunov_data
from .problem import ChannelProblem
from .stability import spectrum


__all__ = ["VALIDITY", "NEXT_RUNG", "validity", "resolution_note", "next_rung", "relocate_hopf",
           "check_hopf", "check_eigenvalues", "check_leading_hopf", "check_curve_points", "format_hopf_check",
           "nearest_hopf"]

NEXT_RUNG = 1.25          # the check's rung: every count times 1.25 (~1.56 x the dofs)
HOPF_JUMP = (25.0, 0.25)  # |d Re| and |d omega| / omega beyond which the mode is lost
MODE_SEARCH = 0.05        # the eigenvalue nearest i omega must be within this relative distance

# level -> {"statics": what it resolves, "dynamics": what it resolves or None}.  "dynamics"
# is eigenvalues, Hopf points, neutral curves and orbits; None: not validated for them.
VALIDITY = {
    "coarse": {
        "statics": "limit points to 2e-4 in Re, p_upstream to 1.4e-4 relative (coarse*r ladder)",
        "dynamics": None,
        "why": "its c_lambda = 100 lower-branch Hopf points (omega 0.39-1.33) are "
               "under-resolution modes that finer meshes do not have",
    },
    "medium": {
        "statics": "limit points to about 1e-5 in Re (the coarse*2 rung)",
        "dynamics": None,
        "why": "its c_lambda = 100 Hopf points lie 20-35 in Re from fine's (section C and "
               "the rows under-resolved)",
    },
    "fine": {
        "statics": "limit points to 5e-6 in Re",
        "dynamics": None,
        "why": "its first c_lambda = 100 Hopf point lies 0.63-0.73 in Re above its Richardson "
               "limit (section C columns and rows under-resolved)",
    },
    "dynamic": {
        "statics": "every count >= fine's: limit points as fine's or better (not re-measured)",
        "dynamics": "the first c_lambda = 100 lower-branch Hopf point (omega 3.17) within "
                    "0.10-0.20 in Re (+0.03 from the beam columns) and 6e-4 in omega of its "
                    "Richardson limit (section C and rows x1, 1.25, 1.5, 2; "
                    "benchmarks/dynamic_resolution.py)",
        "why": "",
    },
}
RESOLVED_LEVELS = [name for name, v in VALIDITY.items() if v["dynamics"]]


def validity(level):
    """The VALIDITY entry of a named level, or None for a scaled or custom mesh."""
    return VALIDITY.get(level)


def resolution_note(level, what="eigenvalues and Hopf points"):
    """One line for output and JSON when `level` is not validated for dynamics, else None."""
    entry = validity(level)
    if entry is not None and entry["dynamics"]:
        return None
    resolved = (f"mesh {', '.join(RESOLVED_LEVELS)} resolves them" if RESOLVED_LEVELS
                else "no level is validated for them yet")
    why = entry["why"] if entry else "it is not a named level, so it has no validation record"
    return (f"note: mesh {level} is not validated for {what}: {why}; {resolved}, and "
            f"--check-resolution relocates them on the next rung")


def next_rung(channel, scale=NEXT_RUNG):
    """The channel on the next rung: every mesh count times `scale` (the same grading, the
    same geometry and model options)."""
    counts = tuple(scaled_count(c, scale) for c in channel.cmesh.counts)
    return channel.on_mesh(counts=counts)


def _nearest_pair(problem, u, p, omega, nev=4):
    sp = spectrum(problem, u, p, nev=nev, targets=[1j * omega])
    pairs = sp.complex_pairs()
    return pairs[np.argmin(np.abs(pairs - 1j * omega))] if len(pairs) else None


def relocate_hopf(channel, par, u, re, omega, log=None):
    """dict(re, omega, u, phi, newton_iterations, newton_noise, start_eigenvalue) of the Hopf point of `channel` nearest the state u at
    (re, omega) (u: a state of this channel, e.g. moved from another mesh), or dict(lost=
    reason) when the mode is not there."""
    p = par.replace(re=float(re))
    try:
        u = solve_steady(channel.model, p, u).x
    except NewtonError as err:
        return {"lost": f"no steady state at Re {re:.6g} on {channel.level} from the moved state "
                        f"({str(err).splitlines()[0]})"}
    problem = ChannelProblem(channel, p, energy=False)
    release_unused_analyses()           # the steady Jacobian's: the eigen solve is next
    lam = _nearest_pair(problem, u, float(re), omega)
    release_unused_analyses()           # the shifts': the Hopf system is next
    if lam is None or abs(lam - 1j * omega) > MODE_SEARCH * omega:
        near = "none" if lam is None else f"{lam.real:+.4g}{lam.imag:+.4g}i"
        return {"lost": f"no eigenvalue within {MODE_SEARCH:g} omega of {omega:.6g}i at Re {re:.6g} "
                        f"on {channel.level} (nearest complex: {near})"}
    if log:
        log(f"  {channel.level}: eigenvalue {lam.real:+.3e}{lam.imag:+.6f}i at Re {re:.6g}; Hopf system ...")
    try:
        h = hopf_newton(problem, u, float(re), float(lam.imag))
    except (NewtonError, np.linalg.LinAlgError) as err:     # a solve that failed loses the point, not the run
        return {"lost": f"Newton on the Hopf system failed on {channel.level} from the eigenvalue "
                        f"{lam.real:+.4g}{lam.imag:+.4g}i ({str(err).splitlines()[0]})",
                "start_eigenvalue": [float(lam.real), float(lam.imag)]}
    if abs(h.p - re) > HOPF_JUMP[0] or abs(h.omega - omega) > HOPF_JUMP[1] * omega:
        return {"lost": f"the Hopf system converged to another point (Re {h.p:.6g}, omega {h.omega:.6g})",
                "start_eigenvalue": [float(lam.real), float(lam.imag)]}
    return {"re": h.p, "omega": h.omega, "u": h.u, "phi": h.phi, "newton_iterations": h.iterations,
            "newton_noise": h.noise, "start_eigenvalue": [float(lam.real), float(lam.imag)]}


def check_hopf(channel, par, u, re, omega, log=None, scale=NEXT_RUNG):
    """The Hopf point (u, re, omega) of `channel` relocated on the next rung: a JSON-ready
    dict with the rung, its dofs, Re and omega there and the differences (or `lost`)."""
    t0 = time.perf_counter()
    rung = next_rung(channel, scale)
    if log:
        log(f"--check-resolution: Hopf point Re {re:.6f}, omega {omega:.6f} on {rung.level} "
            f"({rung.model.n} dofs) ...")
    moved = transfer_state(channel.model, rung.model, u)
    out = relocate_hopf(rung, par, moved, re, omega, log=log)
    row = {"rung": rung.level, "scale": scale, "dofs": int(rung.model.n), "re": re, "omega": omega}
    if "lost" in out:
        row["lost"] = out["lost"]
    else:
        row.update(rung_re=out["re"], rung_omega=out["omega"], d_re=out["re"] - re,
                   d_omega=out["omega"] - omega)
    row["seconds"] = time.perf_counter() - t0
    return row


def check_eigenvalues(channel, par, u, eigenvalues, n=4, log=None, scale=NEXT_RUNG):
    """The leading eigenvalues (the first n of `eigenvalues`, Im >= 0) of the steady state u
    recomputed on the next rung: one shift-invert target at each, the nearest eigenvalue
    there, and the difference."""
    t0 = time.perf_counter()
    rung = next_rung(channel, scale)
    mus = [complex(m) for m in eigenvalues if complex(m).imag >= 0][:n]
    if log:
        log(f"--check-resolution: {len(mus)} leading eigenvalues on {rung.level} ({rung.model.n} dofs) ...")
    U = solve_steady(rung.model, par, transfer_state(channel.model, rung.model, u)).x
    sp = spectrum(ChannelProblem(rung, par), U, par.re, nev=4, targets=[1j * m.imag for m in mus])
    rows = []
    for m in mus:
        k = int(np.argmin(np.abs(sp.eigenvalues - m))) if len(sp.eigenvalues) else None
        z = sp.eigenvalues[k] if k is not None else complex("nan")
        rows.append({"mu": [m.real, m.imag], "rung_mu": [float(z.real), float(z.imag)],
                     "d_real": float(z.real - m.real), "d_imag": float(z.imag - m.imag)})
    return {"rung": rung.level, "scale": scale, "dofs": int(rung.model.n), "eigenvalues": rows,
            "unstable_count": sp.unstable_count, "seconds": time.perf_counter() - t0}


def check_leading_hopf(channel, par, U, omega, log=None):
    """The equations' Hopf point of the pair near i omega located on this mesh (Newton on the
    Hopf system from the steady state U at par.re), then relocated on the next rung: the
    check of an orbit's start (orbit --from-hopf)."""
    here = relocate_hopf(channel, par, U, par.re, float(omega), log=log)
    if "lost" in here:
        print(f"  resolution check: no Hopf point located on {channel.level} ({here['lost']})", flush=True)
        return {"lost_here": here["lost"]}
    row = check_hopf(channel, par, here["u"], here["re"], here["omega"], log=log)
    print(format_hopf_check(row), flush=True)
    return row


def format_hopf_check(row):
    """One line for the terminal."""
    if "lost" in row:
        return (f"  resolution check, Hopf Re {row['re']:.6f}: on {row['rung']} ({row['dofs']} dofs) "
                f"the mode is LOST ({row['lost']}): a property of the coarser mesh")
    return (f"  resolution check, Hopf Re {row['re']:.6f} omega {row['omega']:.6f}: on {row['rung']} "
            f"({row['dofs']} dofs) Re {row['rung_re']:.6f} omega {row['rung_omega']:.6f} "
            f"(dRe {row['d_re']:+.3g}, domega {row['d_omega']:+.3g}; {row['seconds']:.0f} s)")


def check_curve_points(ch, par, curves, per_curve=3, saved=(), on_row=None):
    """--check-resolution of neutral curves: `per_curve` points of each (of those with a
    stored state: the first, the last, and between them those nearest evenly spaced values of
    log c_lambda) relocated on the next rung at their own c_lambda. A point two curves share
    (their common start) is relocated once; the second curve's row says whose it is.
    saved: rows of an earlier, interrupted check (a row of the same point is taken as it is);
    on_row(rows): called after every row (to write them at once: a relocation on the next
    rung of the resolved level is minutes of work)."""
    rows = []

    def same_point(row, c, re):        # two curves' starts agree to their corrector's 1e-9
        return abs(row["c_lambda"] - c) <= 1e-9 * (1 + abs(c)) and abs(row["re"] - re) <= 1e-8 * (1 + abs(re))
    done = [row for row in saved if "re" in row and "c_lambda" in row]
    for k, b in enumerate(curves):
        stored = sorted(b.states)
        if not stored:
            print(f"  resolution check, curve {k}: no stored states, not checked", flush=True)
            continue
        for i in _spread_in_log_c(b.params, stored, per_curve):
            x = b.states[i]
            n = ch.model.n
            u, re, omega = x[:n], float(x[n]), float(x[n + 1])
            c = float(b.params[i])
            known = next((r for r in done if same_point(r, c, re)), None)
            if known is not None and known["curve"] == k and known["point"] == i:
                row = known                        # from the interrupted check
            elif known is not None:
                row = dict(known, curve=k, point=int(i), same_as=[known["curve"], known["point"]])
            else:
                row = check_hopf(ch, par.replace(c_lambda=c), u, re, omega,
                                 log=lambda m: print(m, file=sys.stderr))
                row.update(curve=k, point=int(i), c_lambda=c)
                done.append(row)
            shared = f" (curve {row['same_as'][0]}'s point {row['same_as'][1]})" if "same_as" in row else ""
            print(f"  curve {k}, c_lambda {c:.6g}:" + format_hopf_check(row)[1:] + shared, flush=True)
            rows.append(row)
            if on_row is not None:
                on_row(rows)
    return rows


def _spread_in_log_c(params, stored, count):
    """`count` indices of `stored` spread over the curve: its first and last, and those
    nearest evenly spaced values of log c_lambda between them (a curve's points crowd where
    it crawls, so evenly spaced indices would not be spread)."""
    logs = np.log(np.asarray(params, float)[stored])
    targets = np.linspace(logs[0], logs[-1], max(count, 1))
    picks = []
    for t in targets:
        free = [j for j in range(len(stored)) if stored[j] not in picks]
        if not free:
            break
        picks.append(stored[min(free, key=lambda j: abs(logs[j] - t))])
    return sorted(picks)


def nearest_hopf(ch, par, U, eigenvalues, log=None):
    """The Hopf point of the complex pair nearest the axis, by Newton on the Hopf system in
    Re from U (bifurc.resolution.relocate_hopf), with its normal form (crossings.lyapunov_data):
    a JSON-ready dict, or {"lost": why}."""
    lam = np.asarray(eigenvalues, dtype=complex)
    pairs = lam[lam.imag > 1e-6]
    if pairs.size == 0:
        return {"lost": "no complex eigenvalue in the band searched"}
    mu = pairs[np.argmin(np.abs(pairs.real))]
    h = relocate_hopf(ch, par, U, par.re, float(mu.imag), log=log)
    if "lost" in h:
        return {"from_eigenvalue": [float(mu.real), float(mu.imag)], **h}
    at = par.replace(re=float(h["re"]))
    form = lyapunov_data(ChannelProblem(ch, at, energy=False), h["u"], float(h["re"]),
                         float(h["omega"]), h["phi"])
    return {"from_eigenvalue": [float(mu.real), float(mu.imag)], "re": float(h["re"]),
            "omega": float(h["omega"]), "newton_iterations": h["newton_iterations"], **form}

