"""The rows and files of an orbit run, shared by `bifurc orbit` (its start) and its family in
Re (bifurc.cli.orbit_family): every converged orbit is described, printed and written."""
from __future__ import annotations

from ..cycles import ChannelDAE
from ..orbits import describe_orbit, save_orbits, steady_near
from ..storage import write_json


def _mu_text(row, k=4):
    return ", ".join(f"{m['real']:+.5f}{m['imag']:+.5f}i" for m in row["multipliers"][:k])


def print_orbit(row):
    e = row["energy"]
    print(f"  {row['kind']}: Re = {row['p']:.6f}, T = {row['T']:.6f}, p_mid = {row['p_mid_mean']:.6f} "
          f"+- {row['p_mid_amplitude']:.4e} (steady {row['steady_p_mid']:.6f}), |mu_1 - 1| = "
          f"{row['trivial_error']:.1e}, {'stable' if row['stable'] else 'unstable'}", flush=True)
    print(f"    multipliers ({row['n_multipliers']} computed, smallest |mu| "
          f"{row['smallest_multiplier_abs']:.3f}): {_mu_text(row)}")
    print(f"    energy averages P {e['average']['P']:.6f} F {e['average']['F']:.6f} D {e['average']['D']:.6f}; "
          f"excess P {e['excess']['P']:+.4e} F {e['excess']['F']:+.4e} D {e['excess']['D']:+.4e}; "
          f"balance of averages {e['average_balance']:+.1e}")
    c = row["cost"]
    if c is not None:
        print(f"    cost: {c['lu_equivalents']} LU, {c['solves']} solves ({c['block_columns']} columns), "
              f"{c['gmres_iterations']} GMRES / {c['picard_iterations']} Picard iterations, "
              f"{c['period_maps']} period maps ({c['seconds']:.1f} s)", flush=True)


def print_orbit_table(rows):
    print(f"{'Re':>11} {'T':>9} {'amp p_mid':>10} {'|mu2|':>8} {'mu2':>19} {'mu3':>19} {'stable':>6} "
          f"{'excess P':>11} {'excess F':>11} {'excess D':>11}")
    for r in rows:
        mu = [m for m in r["multipliers"] if abs(complex(m["real"], m["imag"]) - 1) > r["trivial_error"]]
        txt = [f"{m['real']:+.5f}{m['imag']:+.5f}i" for m in mu[:2]] + ["", ""]
        x = r["energy"]["excess"]
        print(f"{r['p']:11.5f} {r['T']:9.5f} {r['p_mid_amplitude']:10.4e} {mu[0]['abs'] if mu else float('nan'):8.5f} "
              f"{txt[0]:>19} {txt[1]:>19} {str(r['stable']):>6} {x['P']:+11.4e} {x['F']:+11.4e} {x['D']:+11.4e}")


def multiplier_options(args):
    """solve_orbit's method and multiplier options from --method, --multipliers and
    --multiplier-radius."""
    return dict(n_multipliers=args.multipliers, multiplier_radius=args.multiplier_radius or None,
                method=args.method)


class OrbitRun:
    """The rows of a run and its files: the orbit file --out and --json, rewritten after every
    orbit (`out` is the JSON summary; its "orbits" list is the rows)."""

    def __init__(self, args, channel, problem, out, U_steady, series=(), U0s=(), walls=()):
        self.args, self.ch, self.problem, self.out = args, channel, problem, out
        self.rows, self.series, self.U0s, self.walls = out["orbits"], list(series), list(U0s), list(walls)
        self.steady = [U_steady]       # the steady state at the last orbit's p: the next Newton guess

    def record(self, traj, multipliers, kind, cost):
        parp = self.problem.par(traj.p)
        self.steady.append(steady_near(self.ch, parp, self.steady[-1]))
        row, s = describe_orbit(self.ch, parp, traj, multipliers, self.steady[-1])
        row.update(kind=kind, cost=cost)
        self.rows.append(row)
        self.series.append(s)
        self.U0s.append(traj.states[0])
        self.walls.append(ChannelDAE(self.ch, parp).wall(self.steady[-1]))
        print_orbit(row)
        self.write()

    def write(self):
        if self.args.out:
            save_orbits(self.args.out, self.ch, self.rows, self.series, self.U0s, self.walls, self.out)
        if self.args.json:
            write_json(self.args.json, self.out)


def finish_run(run):
    print("orbit table (excess = period average - steady value at the same Re):")
    print_orbit_table(run.rows)
    run.write()
    return 0

