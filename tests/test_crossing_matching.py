"""bifurc.crossings.matched_crossings on given spectra: which eigenvalue at one end of a step
is which at the other, and which of them cross the imaginary axis."""
from types import SimpleNamespace

import numpy as np

from bifurc.crossings import matched_crossings


def spectrum(*upper):
    """A spectrum of the given upper-half eigenvalues and their conjugates."""
    mu = np.array([complex(z) for z in upper] + [complex(z).conjugate() for z in upper if complex(z).imag > 0])
    return SimpleNamespace(eigenvalues=mu, eigenvectors=np.eye(max(len(mu), 1))[:, :len(mu)])


def test_a_pair_crossing_within_the_step_is_found():
    out = matched_crossings(spectrum(-0.01 + 3.17j, -0.2 + 2.9j), spectrum(0.01 + 3.18j, -0.19 + 2.91j))
    assert out == [(-0.01 + 3.17j, 0.01 + 3.18j)]


def test_two_pairs_crossing_in_opposite_directions_are_both_found():
    out = matched_crossings(spectrum(-0.01 + 2.0j, 0.01 + 3.0j), spectrum(0.01 + 2.01j, -0.01 + 3.01j))
    assert sorted(out, key=lambda t: t[0].imag) == [(-0.01 + 2.0j, 0.01 + 2.01j), (0.01 + 3.0j, -0.01 + 3.01j)]


def test_an_eigenvalue_that_left_the_band_takes_no_other_ones_continuation():
    """The medium c_lambda = 100 step Re 486.35 -> 500 (band omega <= 4; mu_a and mu_b of the
    crossing that benchmarks/eigen_strategy_trace.py's block_strip run reported as not
    located): the stable pair -0.035 + 3.986i is not in the spectrum at 500, and its nearest
    neighbour there is the continuation of the pair that is unstable at both ends,
    +0.021 + 3.737i.  Not a crossing; the omega 2.43 pair, which crosses at Re 497.05, is."""
    a = spectrum(-0.034993746506669546 + 3.9855836756901355j, 0.0102 + 3.7146j, 0.004 + 2.67j,
                 -0.0207 + 2.43j)
    b = spectrum(0.021165061724596985 + 3.7372151797300717j, 0.012 + 2.68j, 0.004 + 2.432j)
    assert matched_crossings(a, b) == [(-0.0207 + 2.43j, 0.004 + 2.432j)]


def test_real_eigenvalue_through_zero():
    assert matched_crossings(spectrum(-0.002, -1.0), spectrum(0.003, -0.98)) == [(-0.002, 0.003)]


def test_a_large_step_keeps_the_crossing_whose_end_is_nearer_another_eigenvalue():
    """The Brusselator step of tests/test_stability.py (b 0.3 below its Hopf point, step
    0.5): -0.2892 -> +0.1868 crosses, although -0.2892 is nearer -0.4641 (the continuation of
    -0.911) than +0.1868; the Hopf pair crosses too."""
    a = spectrum(-0.15 + 0.7656j, -0.2892, -0.911)
    b = spectrum(0.1868, 0.1 + 0.5932j, -0.4641)
    assert sorted(matched_crossings(a, b), key=lambda t: t[0].imag) == [(-0.2892, 0.1868), (-0.15 + 0.7656j, 0.1 + 0.5932j)]
