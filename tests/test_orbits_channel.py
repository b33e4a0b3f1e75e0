"""Channel glue of the periodic-orbit solver: the `bifurc orbit` arguments, and (slow) a
Taylor test of the channel's period map (its state, period and Re columns)."""
import argparse

import numpy as np
import pytest

from bifurc.orbit_commands import add_orbit_command, run_orbit
from bifurc.params import ParameterError
from taylor import ratios, taylor_remainders


def parser():
    p = argparse.ArgumentParser(prog="bifurc")
    add_orbit_command(p.add_subparsers(dest="command"))
    return p


def test_orbit_command_arguments_and_validation():
    args = parser().parse_args(["orbit", "--re", "430", "--c-lambda", "100", "--from-hopf",
                                "--continue-to", "450", "--steps", "80", "--out", "o.npz"])
    assert (args.re, args.c_lambda, args.branch, args.from_hopf, args.continue_to, args.steps,
            args.mesh, args.out) == (430.0, 100.0, "lower", True, 450.0, 80, "coarse", "o.npz")
    assert args.run is run_orbit
    for bad in (["--steps", "5"], ["--amplitude", "0"], ["--continue-to", "-1"]):
        a = parser().parse_args(["orbit", "--re", "430", "--c-lambda", "100", *bad])
        with pytest.raises(ParameterError, match=bad[0][2:]):
            run_orbit(a)


@pytest.mark.slow
def test_channel_period_map_taylor():
    from bifurc.channel import Channel
    from bifurc.orbits import ChannelOrbitProblem
    from bifurc.params import make_parameters
    from solvers.orbits import Trajectory
    ch = Channel("coarse")
    par = make_parameters(re=200, c_lambda=1600)
    U = ch.steady(par).U
    problem = ChannelOrbitProblem(ch, par)
    rng = np.random.default_rng(0)
    U0 = U + 1e-3 * rng.standard_normal(U.size)
    opts = dict(factorize=problem.factorize, dense_limit=0)
    base = Trajectory(problem, U0, 0.2, 200.0, 4, with_parameter=True, **opts)
    for dU, dT, dp in ((1e-2 * rng.standard_normal(U.size), 0.0, 0.0), (np.zeros(U.size), 1.0, 0.0),
                       (np.zeros(U.size), 0.0, 10.0)):
        f = lambda x: Trajectory(problem, U0 + x[0] * dU, 0.2 + x[0] * dT, 200.0 + x[0] * dp, 4, **opts).U_end
        _, rem = taylor_remainders(f, np.zeros(1), np.ones(1), base.tangent(dU, dT, dp), eps0=1e-2, halvings=3)
        assert all(3.5 < r < 4.5 for r in ratios(rem)), ratios(rem)
