"""Cost of one eigen solve (issue 4) and of one time step (issue 5) on each mesh level, as
ratios to one real LU factorisation of the Jacobian measured in the same run.

At the upper-branch steady state Re = 195, c_lambda = 1600:
  - eigen solve: one complex target 0.6i, nev = 6, SLEPc and ARPACK (each includes its
    complex factorisation of J - sigma B);
  - time step: BDF2 at dt = 0.01 from the steady state at c_lambda + 1 %, amortised over
    100 steps after the start (the factorisation is reused over steps).
LU: PARDISO, "full" = the first matrix of its pattern (with the symbolic analysis),
"numeric" = a later one (analysis reused).

    .venv/bin/python benchmarks/channel_costs.py [coarse medium fine]
"""
import json
import subprocess
import sys
import time


def measure(level):
    from bifurc import Channel
    from bifurc.cycles import ChannelDAE
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    from bifurc.stability import spectrum
    from solvers import linear
    from channel.steady import solve_steady
    from solvers.timestep import integrate
    ch = Channel(level)
    par = make_parameters(re=195.0)
    U = ch.with_parameters(par).steady().U
    J = ch.model.jacobian(U, None, par)
    linear.forget_analyses()
    t = time.perf_counter(); linear.factorize(J); lu_full = time.perf_counter() - t
    t = time.perf_counter(); linear.factorize(J); lu_num = time.perf_counter() - t
    row = {"level": level, "dofs": int(ch.model.n), "lu_full_s": lu_full, "lu_numeric_s": lu_num}
    pb = ChannelProblem(ch, par)
    for backend in ("slepc", "arpack"):
        sp = spectrum(pb, U, 195.0, nev=6, targets=[0.6j], backend=backend)
        row[f"eigen_{backend}_s"] = sp.seconds
        row[f"eigen_{backend}/lu_full"] = sp.seconds / lu_full
        row[f"leading_{backend}"] = str(sp.eigenvalues[0])
    U1 = solve_steady(ch.model, par.replace(c_lambda=1616.0), U).x
    dae = ChannelDAE(ch, par)
    stamps = []                                  # wall clock at every accepted step
    r = integrate(dae, U1, 0.0, n_steps=110, dt=0.01, callback=lambda info: stamps.append(time.perf_counter()))
    per_step = (stamps[-1] - stamps[-101]) / 100  # the last 100 steps, after the start ramp
    row.update(step_s=per_step, **{"step/lu_full": per_step / lu_full, "step/lu_numeric": per_step / lu_num},
               step_factorizations=r.stats.factorizations, step_newton=r.stats.newton_iterations / 100)
    return row


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--one":
        print(json.dumps(measure(sys.argv[2])))
    else:
        for level in sys.argv[1:] or ["coarse", "medium", "fine"]:
            out = subprocess.run([sys.executable, __file__, "--one", level], capture_output=True,
                                 text=True, check=True).stdout
            print(out.strip().splitlines()[-1], flush=True)
