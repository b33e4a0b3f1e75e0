"""Memory and cost of a Hopf curve per accepted point (issue 10), in one run.

The steady state at RE on the lower branch at c_lambda = 100 (bifurc.reach.steady_at), then
continuation.hopf_curve from the Hopf point (RE, OMEGA) towards lower c_lambda for STEPS
points (borders from random vectors: no trace needed), printing per accepted point the
resident memory, live factorisations, PARDISO handles, LUs and seconds; at the end one real
and one complex LU of that level are timed in the same process (the LU-equivalent unit).

    OMP_NUM_THREADS=1 python3 benchmarks/hopf_curve_memory.py fine 484.752930 3.173373 5
"""
import gc
import sys
import time

import numpy as np

from bifurc import Channel
from bifurc.curves import ChannelTwoParameters, curve_parameters
from bifurc.params import make_parameters
from bifurc.reach import steady_at
from continuation import hopf_curve
from solvers import linear


def rss_gb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1e6
    return float("nan")


def main(level, re_hopf, omega, steps):
    ch = Channel(level)
    par = make_parameters(re=re_hopf, c_lambda=100.0)
    t0 = time.perf_counter()
    U, label, _ = steady_at(ch, par, "lower")
    print(f"steady state at Re {re_hopf} ({label}) in {time.perf_counter() - t0:.0f} s, "
          f"{rss_gb():.2f} GB", flush=True)
    problem = ChannelTwoParameters(ch, par)
    last = {"lu": problem.factorizations, "t": time.perf_counter()}

    def per_point(branch):
        gc.collect()
        live = sum(isinstance(o, linear.Factorization) for o in gc.get_objects())
        i, now = len(branch) - 1, time.perf_counter()
        print(f"point {i}: c_lambda {branch.params[i]:.4f}  Re {branch.observables['p1'][i]:.6f}  "
              f"omega {branch.observables['omega'][i]:.6f}  {now - last['t']:.0f} s  "
              f"LU {problem.factorizations - last['lu']}  {rss_gb():.2f} GB  live LUs {live}  "
              f"PARDISO handles {linear.kept_analyses()}", flush=True)
        last.update(lu=problem.factorizations, t=now)
    prm = curve_parameters(90.0, 110.0, -1, 1.0, steps, (1e-3, 1000.0), None, "all")
    branch, _ = hopf_curve(problem, U, re_hopf, 100.0, omega, prm, p1_weight=1.0,
                           omega_weight=1e4, state_weight=1e4, spectrum=False,
                           callback=per_point)
    print(f"stop: {branch.stop_reason}; {rss_gb():.2f} GB; {linear.FACTOR_STATS}", flush=True)
    u = branch.resume["u"][:ch.model.n]
    end = par.replace(re=branch.observables["p1"][-1], c_lambda=branch.params[-1])
    J, B = ch.model.jacobian(u, None, end), ch.model.mass(u, end)
    for name, A in (("real J", J), ("complex J - i omega B", (J - 1j * omega * B).tocsr())):
        times = []
        for _ in range(3):
            t = time.perf_counter()
            linear.factorize(A)
            times.append(time.perf_counter() - t)
        print(f"one LU, {name}: first {times[0]:.2f} s, numeric {np.median(times[1:]):.2f} s",
              flush=True)


if __name__ == "__main__":
    level, re_hopf, omega, steps = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
    main(level, re_hopf, omega, steps)
