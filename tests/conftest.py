"""Shared fixtures: one coarse channel and a few of its steady states per test session."""
import functools

import numpy as np
import pytest

from bifurc import Channel


@pytest.fixture(scope="session")
def coarse():
    return Channel("coarse")


@functools.lru_cache(maxsize=None)
def _steady(level, re, c_lambda, law, outlet):
    ch = _channel(level)
    return ch.steady(re, c_lambda=c_lambda, law=law, outlet=outlet)


@functools.lru_cache(maxsize=None)
def _channel(level):
    return Channel(level)


@pytest.fixture(scope="session")
def steady_state():
    """steady_state(level, re, c_lambda=1600, law='new', outlet='parallel') -> SteadyState
    (cached)."""
    def get(level, re, c_lambda=1600.0, law="new", outlet="parallel"):
        return _steady(level, float(re), float(c_lambda), law, outlet)
    return get


@pytest.fixture(scope="session")
def channel():
    return _channel


def smooth_beam_mode(model, amplitude, k=1):
    """A smooth beam displacement (vertical sin(k pi l / L) bump and a small axial one)
    in the free beam dofs, as a vector on the reduced unknowns."""
    L = model.cmesh.L
    l = model.beam.nodes
    q = np.zeros(model.nb)
    w = np.pi * k / L
    q[0::4] = 0.2 * amplitude * np.sin(2 * w * l)
    q[1::4] = 0.2 * amplitude * 2 * w * np.cos(2 * w * l)
    q[2::4] = amplitude * np.sin(w * l) ** 2
    q[3::4] = amplitude * 2 * w * np.sin(w * l) * np.cos(w * l)
    U = np.zeros(model.n)
    U[model.b_slice] = q[model.beam_free]
    return U


@pytest.fixture(params=["gmres", "newton-picard"])
def orbit_method(request, monkeypatch):
    """Runs a test once per shooting Newton (issue 28: both must give the same orbit on every
    orbit test): solve_orbit's default method is set for the test's duration."""
    from solvers.orbits import solve_orbit
    monkeypatch.setitem(solve_orbit.__kwdefaults__, "method", request.param)
    return request.param


@pytest.fixture(scope="session")
def first_hopf_trace(tmp_path_factory):
    """The coarse c_lambda = 100 trace across the first lower-branch Hopf point, Re 424 -> 436
    with the spectrum at every point (bifurc.Channel.branch: a SteadyBranch; .data is its
    continuation Branch), shared by tests/test_hopf_channel.py and tests/test_api.py."""
    import bifurc
    out = tmp_path_factory.mktemp("hopf") / "h.npz"
    return bifurc.Channel("coarse", c_lambda=100.0).branch(re=(424.0, 436.0), ds=3.0, stability=True,
                                                           nev=6, band=(3.0, 4), out=str(out))

