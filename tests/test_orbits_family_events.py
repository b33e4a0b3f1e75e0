"""Events on cycle families with exact answers.
Fold of cycles: the subcritical Stuart-Landau z' = (mu + i) z + (1 + 0.5 i)|z|^2 z - |z|^4 z has
cycles r^2 = q, mu = q^2 - q: the unstable and the stable family meet at mu = -1/4 (q = 1/2,
T = 2 pi / 1.25), where the nontrivial multiplier is 1.
Neimark-Sacker: z1' = (1 + i) z1 - |z1|^2 z1 (the cycle |z1| = 1, T = 2 pi) times
z2' = (nu + i w2) z2 - |z2|^2 z2: at z2 = 0 the multipliers are exp((nu +- i w2) 2 pi), a
complex pair through the unit circle at nu = 0 with angle 2 pi w2 (mod 2 pi).
"""
import numpy as np
import pytest

from solvers.orbit_family import continue_orbits
from solvers.orbits import solve_orbit
from test_orbits_hopf_normal_form import StuartLandau

pytestmark = pytest.mark.usefixtures("orbit_method")   # both shooting Newtons (conftest)


def test_fold_of_cycles_subcritical_stuart_landau():
    model = StuartLandau(l3=1.0, l5=-1.0, b3=0.5)
    (q, T, _), _ = model.exact(-0.1)
    T_fold = 2 * np.pi / 1.25
    errors = []
    for N in (50, 100):
        orbit = solve_orbit(model, np.array([np.sqrt(q), 0.0]), T, -0.1, N)
        assert not orbit.stable()                       # the small cycle is unstable
        family = continue_orbits(model, orbit, p_end=0.0, ds=0.05, ds_max=0.2, direction=-1, max_steps=8)
        folds = [s for s in family.special if s["kind"] == "fold"]
        assert len(folds) == 1
        fold = folds[0]
        m = np.sort(np.abs(fold["multipliers"]))
        stable_after = family.points[-1].stable
        errors.append((abs(fold["p"] + 0.25), abs(fold["T"] - T_fold), abs(m[0] - 1)))
        print(f"N={N}: fold at mu = {fold['p']:.8f}, T = {fold['T']:.6f} (exact -0.25, {T_fold:.6f}), "
              f"multipliers {fold['multipliers']}, stable after the fold: {stable_after}")
        assert stable_after and fold["between"][1] < len(family.points) - 1
    e = np.array(errors)
    h = T_fold / 100
    print("errors (mu, T, |mu_2 - 1|)", e, "ratios", e[0] / e[1])
    assert e[1, 0] < 0.1 * h * h and e[0, 0] / e[1, 0] > 4.0        # mu_fold: order >= 2
    assert 3.7 < e[0, 1] / e[1, 1] < 4.3                            # T_fold: order 2
    assert e[1, 2] < 1e-3 and e[0, 2] / e[1, 2] > 4.0               # the second multiplier -> 1


class TwoOscillators:
    def __init__(self, w2=2.3):
        self.w2 = w2

    @staticmethod
    def _sl(x, y, a, w):
        s = x * x + y * y
        f = np.array([(a - s) * x - w * y, w * x + (a - s) * y])
        J = np.array([[a - s - 2 * x * x, -w - 2 * x * y], [w - 2 * x * y, a - s - 2 * y * y]])
        return f, J

    def residual(self, u, udot, nu):
        return udot - np.concatenate([self._sl(u[0], u[1], 1.0, 1.0)[0], self._sl(u[2], u[3], nu, self.w2)[0]])

    def jacobian(self, u, udot, nu):
        J = np.zeros((4, 4))
        J[:2, :2] = -self._sl(u[0], u[1], 1.0, 1.0)[1]
        J[2:, 2:] = -self._sl(u[2], u[3], nu, self.w2)[1]
        return J

    def mass(self, u, nu):
        return np.eye(4)

    def parameter_derivative(self, u, udot, nu):
        return np.array([0.0, 0.0, -u[2], -u[3]])


def test_neimark_sacker_on_a_product_of_oscillators():
    model = TwoOscillators()
    found = []
    for N in (60, 120):
        family_points = []
        orbit = solve_orbit(model, np.array([1.05, 0.0, 0.0, 0.0]), 6.0, -0.3, N)
        seen = []                                       # on_special: each point once, as found
        family = continue_orbits(model, orbit, p_end=0.3, ds=0.1, ds_max=0.2,
                                 on_special=lambda d: seen.append((d["kind"], len(family_points))),
                                 callback=lambda q: family_points.append(q))
        ns = [s for s in family.special if s["kind"] == "neimark_sacker"]
        # reported once, before the callback of the point after it (the callback had seen i points)
        assert seen == [("neimark_sacker", ns[0]["between"][0])]
        traj = ns[0]["orbit"].trajectory           # factorisations released, states kept (memory)
        assert traj.lus == [] and traj.states.shape == (N + 3, 4)
        with pytest.raises(ValueError, match="released"):
            traj.tangent(np.zeros(4))
        assert [s["kind"] for s in family.special] == ["neimark_sacker"] and ns[0]["orbit"] is not None
        mu = ns[0]["multipliers"]
        pair = mu[np.abs(mu.imag) > 1e-6]
        angle = abs(np.angle(pair[0]))
        exact_angle = abs(np.angle(np.exp(2j * np.pi * model.w2)))
        found.append((abs(ns[0]["p"]), abs(angle - exact_angle), abs(ns[0]["T"] - 2 * np.pi)))
        print(f"N={N}: Neimark-Sacker at nu = {ns[0]['p']:.3e}, multipliers {mu}, |mu| {np.abs(pair)}, "
              f"angle error {found[-1][1]:.2e}, T error {found[-1][2]:.2e}")
        assert np.allclose(np.abs(pair), 1, atol=1e-9)
    e = np.array(found)
    h, T = 2 * np.pi / 120, 2 * np.pi
    print("errors (nu, angle, T)", e, "ratios", e[0] / e[1])
    assert e[1, 0] < h * h and e[0, 0] / e[1, 0] > 3.5             # nu_NS -> 0, order >= 2
    # BDF2's phase error: O((w2 h)^2) per radian of rotation, w2 T radians in a period
    assert e[1, 1] < 0.5 * (model.w2 * h) ** 2 * model.w2 * T and 3.5 < e[0, 1] / e[1, 1] < 4.5
