"""The rows and files of an orbit run, shared by `bifurc orbit` (its start) and its family in
Re (bifurc.cli.orbit_family): every converged orbit is described, printed and written."""
from __future__ import annotations

from ..orbit_start import OrbitRecord, multiplier_settings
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
    --multiplier-radius (bifurc.orbit_start.multiplier_settings)."""
    return multiplier_settings(args.multipliers, args.multiplier_radius, args.method)


class OrbitRun(OrbitRecord):
    """The orbit record of a command (bifurc.orbit_start.OrbitRecord) with its files: the orbit
    file --out and --json, rewritten after every orbit, and each orbit's row printed."""

    def __init__(self, args, channel, problem, out, U_steady, series=(), U0s=(), walls=()):
        super().__init__(channel, problem.base, out, U_steady, series, U0s, walls)
        self.args = args

    def record(self, traj, multipliers, kind, cost):
        row = super().record(traj, multipliers, kind, cost)
        print_orbit(row)
        self.write()
        return row

    def write(self):
        if self.args.out:
            self.result().save(self.args.out)
        if self.args.json:
            write_json(self.args.json, self.out)


def finish_run(run):
    print("orbit table (excess = period average - steady value at the same Re):")
    print_orbit_table(run.rows)
    run.write()
    return 0
