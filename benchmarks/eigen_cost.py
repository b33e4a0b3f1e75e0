"""Cost of one stability solve for the default band, per mesh level, in LU equivalents.

For each level (coarse, medium, fine) and representative state (lower branch: c_lambda =
1600, Re = 210, and c_lambda = 100, Re = 480), in one process per level:
- the denominators: one real PARDISO factorisation of J, "full" (the first of its sparsity
  pattern, with the symbolic analysis) and "numeric" (analysis reused, best of two), and the
  time of one real and one complex solve;
- the complex factorisation options for J - 2i B: PARDISO complex (mtype 13, the
  solvers.linear default), PARDISO on the real 2n x 2n form [[Re, -Im], [Im, Re]], SuperLU
  (COLAMD, diag_pivot_thresh 0.1; not on fine, where docs/DESIGN.md measured it at 20 s real);
- each eigen strategy of bifurc.stability for the default band (omega_max 3, 4 targets):
  wall time, LU equivalents (wall / full and / numeric real LU of the same run), counts
  (real / complex factorisations, solves = applications of (A - sigma B)^{-1}), and the
  eigenvalues with Re mu > -0.5, |Im mu| <= 3 it finds that the "before" strategy finds
  too (and those it does not).  Strategy "before" is the 4-target solve of the unchanged
  code (ncv 20, random start), "after" the new default; the others are named in
  bifurc.stability.STRATEGIES.  A strategy that reuses is timed at the state after one
  solve at the neighbouring branch point Re - dRe (its eigenvectors start the Krylov
  runs), as along a branch.
The eigen solves are timed warm (the complex pattern analysed once before), as along a
branch, where every factorisation after the first reuses its analysis.  Each row also has
the ratio of process CPU seconds (lu_full_cpu: the solve's CPU time over the full real LU's),
which a loaded machine disturbs less than wall time (both are single-threaded).

Single-threaded on purpose (set OMP/MKL/OPENBLAS_NUM_THREADS=1 before running, as every
LU compared must use the same thread setting; the script sets them if unset).

    .venv/bin/python benchmarks/eigen_cost.py [--levels coarse,medium] [--states 1600/210,100/480]
        [--strategies before,after] [--state-dir DIR] [--json out.jsonl]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np                                   # noqa: E402
import scipy.sparse as sp                            # noqa: E402

REGION_RE, OMEGA_MAX = -0.5, 3.0
DRE = {1600.0: 0.5, 100.0: 3.0}          # neighbouring branch point for the reuse strategies


CPU = {}          # process CPU seconds of the last timed() call: on a loaded machine the
                  # single-threaded CPU time of an LU and of an eigen solve are far steadier
                  # than their wall times, so their ratio is reported too


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    CPU["last"] = time.process_time() - c0
    return time.perf_counter() - t0, out


def state(channel, cl, re, state_dir):
    """Lower-branch steady state (cached in state_dir as npz)."""
    from bifurc.params import make_parameters
    par = make_parameters(re=re, c_lambda=cl)
    path = os.path.join(state_dir, f"state_{channel.level}_{int(cl)}_{int(re)}.npz") if state_dir else None
    if path and os.path.exists(path):
        return np.load(path)["U"], par
    st = channel.with_parameters(par).steady(branch="lower")
    if path:
        os.makedirs(state_dir, exist_ok=True)
        np.savez(path, U=st.U, re=re, c_lambda=cl)
    return st.U, par


def lu_options(J, B, level):
    """Factorisation and solve times: real J, and J - 2i B by each complex option."""
    from solvers import linear
    n = J.shape[0]
    rng = np.random.default_rng(0)
    b = rng.standard_normal(n)
    out = {}
    linear.forget_analyses()
    out["real_full_s"], F = timed(lambda: linear.factorize(J))
    out["real_full_cpu_s"] = CPU["last"]
    out["real_numeric_s"] = min(timed(lambda: linear.factorize(J))[0] for _ in range(2))
    out["real_solve_s"] = min(timed(lambda: F.solve(b))[0] for _ in range(3))
    out["real_solve_complex_rhs_s"] = min(timed(lambda: F.solve(b + 1j * b[::-1]))[0] for _ in range(3))
    del F
    Z = (J - 2j * B).tocsr()
    bc = b + 1j * b[::-1]
    out["pardiso_complex_full_s"], F = timed(lambda: linear.factorize(Z))
    out["pardiso_complex_numeric_s"] = min(timed(lambda: linear.factorize(Z))[0] for _ in range(2))
    out["pardiso_complex_solve_s"] = min(timed(lambda: F.solve(bc))[0] for _ in range(3))
    del F
    R2 = sp.bmat([[Z.real, -Z.imag], [Z.imag, Z.real]]).tocsr()
    b2 = np.concatenate([bc.real, bc.imag])
    out["pardiso_real2n_full_s"], F = timed(lambda: linear.factorize(R2))
    out["pardiso_real2n_numeric_s"] = timed(lambda: linear.factorize(R2))[0]
    out["pardiso_real2n_solve_s"] = min(timed(lambda: F.solve(b2))[0] for _ in range(3))
    del F, R2
    if level != "fine":
        out["superlu_real_s"] = timed(lambda: linear.factorize(J, backend="superlu"))[0]
        out["superlu_complex_s"], F = timed(lambda: linear.factorize(Z, backend="superlu"))
        out["superlu_complex_solve_s"] = min(timed(lambda: F.solve(bc))[0] for _ in range(3))
        del F
    return out


def region(mu):
    return mu[(mu.real > REGION_RE) & (np.abs(mu.imag) <= OMEGA_MAX)]


def missing(reference, found):
    if not len(found):
        return list(reference)
    return [m for m in reference if np.min(np.abs(found - m)) > 1e-6 * max(1.0, abs(m))]


def run_strategy(name, problem, U, p, neighbour):
    """(seconds, EigenSolve, counts) of one stability solve by strategy `name`."""
    from bifurc.stability import DEFAULT_BAND, DEFAULT_STRATEGY, STRATEGIES, SpectrumCache, spectrum
    from solvers import linear
    if name == "before":
        # the unchanged code's solve: 4 targets, nev 6 per target, ncv 20, random start
        opts = {"strategy": "targets", "ncv": 20, "nev": 6, "band": DEFAULT_BAND}
    else:
        opts = {"strategy": DEFAULT_STRATEGY if name == "after" else name, "band": DEFAULT_BAND}
    reuse = STRATEGIES[opts["strategy"]]["reuse"]
    if reuse:
        cache = SpectrumCache(problem, **opts)
        cache(*neighbour)                            # the previous branch point
        f0 = dict(linear.FACTOR_STATS)
        seconds, sp_ = timed(lambda: cache(U, p))
        counts_cpu = CPU["last"]
    else:
        f0 = dict(linear.FACTOR_STATS)
        seconds, sp_ = timed(lambda: spectrum(problem, U, p, **opts))
        counts_cpu = CPU["last"]
    counts = {"factorizations": linear.FACTOR_STATS["factorizations"] - f0["factorizations"],
              "factorizations_real": sp_.stats.get("factorizations_real"),
              "factorizations_complex": sp_.stats.get("factorizations_complex"),
              "solves": sp_.stats.get("solves"), "factor_s": sp_.stats.get("factor_seconds"),
              "solve_s": sp_.stats.get("solve_seconds"), "cpu_s": counts_cpu}
    return seconds, sp_, counts


def measure(level, states, strategies, state_dir):
    from bifurc import Channel
    from bifurc.problem import ChannelProblem
    from solvers import linear
    from channel.steady import solve_steady
    ch = Channel(level)
    rows = []
    for cl, re in states:
        U, par = state(ch, cl, re, state_dir)
        J = ch.model.jacobian(U, None, par).tocsr()
        B = ch.model.mass(U, par).tocsr()
        lu = lu_options(J, B, level)
        # warm: the complex pattern of the shifted pencil analysed once, as along a branch
        linear.factorize((-J - 1j * B).tocsr())
        problem = ChannelProblem(ch, par)
        from bifurc.stability import STRATEGIES
        neighbour = None
        if any(STRATEGIES.get(name, {}).get("reuse") for name in strategies):
            p0 = re - DRE.get(cl, 1.0)
            neighbour = (solve_steady(ch.model, par.replace(re=p0), U).x, p0)
        reference = None
        for name in strategies:
            seconds, spec, counts = run_strategy(name, problem, U, re, neighbour)
            mu = region(spec.eigenvalues)
            if reference is None:
                reference = mu
            row = {"level": level, "dofs": int(ch.model.n), "c_lambda": cl, "re": re,
                   "strategy": name, "seconds": seconds,
                   "lu_full": seconds / lu["real_full_s"], "lu_numeric": seconds / lu["real_numeric_s"],
                   "lu_full_cpu": counts["cpu_s"] / lu["real_full_cpu_s"],
                   **counts, "found": len(spec.eigenvalues), "in_region": len(mu),
                   "missing_vs_first": [str(np.round(m, 5)) for m in missing(reference, mu)],
                   "max_residual": float(np.max(spec.residuals, initial=0.0)),
                   "unstable": spec.unstable_count, "band": spec.band}
            if name == strategies[0]:
                row.update(lu)
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def table(rows):
    print(f"\n| level | dofs | state | strategy | wall s | LU (full) | LU (numeric) | LU (full, CPU s) "
          f"| fact. real/complex | solves | in region | missing |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['level']} | {r['dofs']} | {r['c_lambda']:g}/{r['re']:g} | {r['strategy']} | "
              f"{r['seconds']:.2f} | {r['lu_full']:.2f} | {r['lu_numeric']:.1f} | {r['lu_full_cpu']:.2f} | "
              f"{r['factorizations_real']}/{r['factorizations_complex']} | {r['solves']} | "
              f"{r['in_region']} | {len(r['missing_vs_first'])} |")
    print("\nLU options (s): level, real full / numeric / solve, complex PARDISO full / numeric / solve, "
          "real 2n PARDISO full / solve, SuperLU real / complex")
    for r in rows:
        if "real_full_s" in r:
            print(f"  {r['level']} {r['c_lambda']:g}/{r['re']:g}: {r['real_full_s']:.2f} / {r['real_numeric_s']:.2f} / "
                  f"{r['real_solve_s']:.3f} (complex rhs {r['real_solve_complex_rhs_s']:.3f}); "
                  f"{r['pardiso_complex_full_s']:.2f} / {r['pardiso_complex_numeric_s']:.2f} / {r['pardiso_complex_solve_s']:.3f}; "
                  f"{r['pardiso_real2n_full_s']:.2f} / {r['pardiso_real2n_solve_s']:.3f}; "
                  f"{r.get('superlu_real_s', float('nan')):.2f} / {r.get('superlu_complex_s', float('nan')):.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", default="coarse,medium,fine")
    parser.add_argument("--states", default="1600/210,100/480")
    parser.add_argument("--strategies", default="before,after")
    parser.add_argument("--state-dir", default=None, help="cache of the steady states (npz)")
    parser.add_argument("--json", default=None, help="append the rows (JSON lines) here")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    states = [tuple(float(x) for x in s.split("/")) for s in args.states.split(",")]
    strategies = args.strategies.split(",")
    if args.one:
        measure(args.one, states, strategies, args.state_dir)
        return
    rows = []
    for level in args.levels.split(","):
        cmd = [sys.executable, __file__, "--one", level, "--states", args.states,
               "--strategies", args.strategies] + (["--state-dir", args.state_dir] if args.state_dir else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("{"):
                rows.append(json.loads(line))
                print(line, flush=True)
    if args.json:
        with open(args.json, "a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
    table(rows)


if __name__ == "__main__":
    main()
