"""Memory of the orbit Newton: at most one period map's factorisations are alive at a time
(issue 11: a medium channel map holds ~7 GB of SuperLU factors at N = 40; the accepted trial
map used to stay referenced while the next trial was built, doubling the peak -- 16.7 GB
measured on medium before the fix)."""
import weakref

import numpy as np

from solvers.orbits import solve_orbit
from test_orbits_hopf_normal_form import StuartLandau
import pytest

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)


class CountedLU:
    """Dense LU whose live instances are counted (weakref.finalize on collection)."""
    alive = peak = made = 0

    def __init__(self, A):
        import scipy.linalg as sla
        self.lu = sla.lu_factor(np.asarray(A))
        cls = CountedLU
        cls.alive += 1
        cls.made += 1
        cls.peak = max(cls.peak, cls.alive)
        weakref.finalize(self, CountedLU._gone)

    @staticmethod
    def _gone():
        CountedLU.alive -= 1

    def solve(self, b):
        import scipy.linalg as sla
        return sla.lu_solve(self.lu, b)


def test_newton_keeps_one_map_of_factorisations():
    model = StuartLandau()
    mu, N = 0.5, 20
    (r2, T, _), = model.exact(mu)
    orbit = solve_orbit(model, np.array([1.3 * np.sqrt(r2), 0.1]), 1.1 * T, mu, N, factorize=CountedLU,
                        multipliers=False)
    print(f"Newton iterations {orbit.iterations}, factorisations made {CountedLU.made}, "
          f"peak alive {CountedLU.peak} (one map: N + 2 = {N + 2})")
    assert orbit.iterations >= 3 and CountedLU.made > 3 * (N + 2)       # several maps were built
    assert CountedLU.peak <= N + 2 + 2              # one map's N + 2, plus a step's chord matrix
