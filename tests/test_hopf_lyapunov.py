"""The first Lyapunov coefficient (continuation.normalform) against exact values.

Small systems B(u) u' + F(u, p) = 0 written once in sympy, their derivatives exact:
- Stuart-Landau, z' = (mu + i w) z + (l3 + i b3) |z|^2 z in u = (x, y): with the
  critical eigenvector normalised to |q| = 1, z = sqrt 2 eps e^{i w t}, so c1 = 2 (l3 + i b3),
  l1 = 2 l3 / w, p2 = -2 l3, omega2 = 2 b3, mu' = 1;
- the same flow with a state-dependent mass, rows times (1 + x + s) and the algebraic
  unknown s = x^2 + y^2 (B(u) = diag(1 + x + s, 1 + x + s, 0): every mass-derivative term
  of the expansion is non-zero, and the coefficients must not change);
- the Brusselator at its Hopf point b = 1 + a^2, against the amplitude of its limit cycle
  integrated by scipy's solve_ivp (an independent code) at b - b0 = 1e-3 and 4e-4.
"""
import numpy as np
import pytest
import scipy.sparse as sp
import sympy

from continuation.normalform import first_lyapunov
from continuation.twoparam import ComplexSuperLU


class SymbolicDAE:
    """B(u) u' + F(u, p) = 0 from sympy expressions of F and B in the unknowns and p."""

    def __init__(self, unknowns, p, F, B):
        n = len(unknowns)
        u, v = sympy.Matrix(unknowns), sympy.Matrix(sympy.symbols(f"v0:{n}"))
        F, B = sympy.Matrix(F), sympy.Matrix(B)
        J = F.jacobian(u)
        du = sympy.Matrix(sympy.symbols(f"d0:{n}"))
        dJ = sympy.Matrix(n, n, lambda i, j: sum(sympy.diff(J[i, j], u[k]) * du[k] for k in range(n)))
        K = (B * v).jacobian(u)
        dy = sympy.Matrix(sympy.symbols(f"e0:{n}"))
        ddJ = sympy.Matrix(n, n, lambda i, j: sum(sympy.diff(dJ[i, j], u[k]) * dy[k] for k in range(n)))
        dK = sympy.Matrix(n, n, lambda i, j: sum(sympy.diff(K[i, j], u[k]) * dy[k] for k in range(n)))
        args = (list(u), p)
        self._F = sympy.lambdify(args, F, "numpy")
        self._J = sympy.lambdify(args, J, "numpy")
        self._B = sympy.lambdify(args, B, "numpy")
        self._Fp = sympy.lambdify(args, F.diff(p), "numpy")
        self._Jp = sympy.lambdify(args, J.diff(p), "numpy")
        self._dJ = sympy.lambdify((list(u), p, list(du)), dJ, "numpy")
        self._K = sympy.lambdify((list(u), p, list(v)), K, "numpy")
        self._ddJ = sympy.lambdify((list(u), p, list(du), list(dy)), ddJ, "numpy")
        self._dK = sympy.lambdify((list(u), p, list(v), list(dy)), dK, "numpy")
        self.n = n

    def _m(self, f, *a):
        return sp.csr_matrix(np.array(f(*a), dtype=float))

    def jacobian(self, u, p):
        return self._m(self._J, list(u), p)

    def mass(self, u, p):
        return self._m(self._B, list(u), p)

    def dparam(self, u, p):
        return np.array(self._Fp(list(u), p), dtype=float).ravel()

    def residual(self, u, p):
        return np.array(self._F(list(u), p), dtype=float).ravel()

    def second_derivative(self, u, p, du, dp):
        dJ = np.array(self._dJ(list(u), p, list(du)), dtype=float) + dp * np.array(self._Jp(list(u), p), dtype=float)
        return sp.csr_matrix(dJ), None

    def mass_derivative(self, u, p, v):
        return self._m(self._K, list(u), p, list(v))

    def third_derivative(self, u, p, x, y):
        return self._m(self._ddJ, list(u), p, list(x), list(y))

    def mass_second_derivative(self, u, p, v, c):
        return self._m(self._dK, list(u), p, list(v), list(c))

    def factorize(self, A):
        return ComplexSuperLU(sp.csc_matrix(A, dtype=complex))


W, L3, B3 = 1.3, -0.7, 0.4


def stuart_landau(mass="constant"):
    x, y, s, mu = sympy.symbols("x y s mu")
    r2 = x**2 + y**2
    a, b = mu + L3 * r2, W + B3 * r2
    f = [a * x - b * y, b * x + a * y]
    if mass == "constant":
        return SymbolicDAE([x, y], mu, [-f[0], -f[1]], sympy.eye(2)), np.zeros(2)
    m = 1 + x + s                          # a mass that moves with the state
    F = [-m * f[0], -m * f[1], s - r2]
    return SymbolicDAE([x, y, s], mu, F, sympy.diag(m, m, 0)), np.zeros(3)


@pytest.mark.parametrize("mass", ["constant", "state-dependent"])
def test_stuart_landau_coefficients_are_exact(mass):
    problem, u0 = stuart_landau(mass)
    nf = first_lyapunov(problem, u0, 0.0, W)
    assert nf.c1 == pytest.approx(2 * (L3 + 1j * B3), abs=1e-8)
    assert nf.l1 == pytest.approx(2 * L3 / W, abs=1e-8)
    assert nf.mu_prime == pytest.approx(1.0, abs=1e-10)
    assert nf.p2 == pytest.approx(-2 * L3, abs=1e-8) and nf.omega2 == pytest.approx(2 * B3, abs=1e-8)
    assert nf.criticality == "supercritical" and nf.law == pytest.approx(nf.p2 / 4)
    assert np.linalg.norm(nf.q) == pytest.approx(1.0) and abs(nf.q.real @ nf.q.imag) < 1e-12


def test_a_subcritical_point_says_so():
    x, y, mu = sympy.symbols("x y mu")
    r2 = x**2 + y**2
    a, b = mu + 0.3 * r2, 1.0 - 0.2 * r2
    problem = SymbolicDAE([x, y], mu, [-(a * x - b * y), -(b * x + a * y)], sympy.eye(2))
    nf = first_lyapunov(problem, np.zeros(2), 0.0, 1.0)
    assert nf.l1 == pytest.approx(0.6, abs=1e-8) and nf.criticality == "subcritical"


def brusselator(a):
    x, y, b = sympy.symbols("x y b")
    f = [a - (b + 1) * x + x**2 * y, b * x - x**2 * y]
    return SymbolicDAE([x, y], b, [-f[0], -f[1]], sympy.eye(2))


def _cycle_amplitude(a, b):
    """Half the peak-to-peak of x on the Brusselator's limit cycle: its crossing of the
    section x = a (upwards) by shooting with solve_ivp (the cycle attracts at a rate of only
    2 Re mu' (b - b0), so it is found as the fixed point of the return map, by brentq)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def f(t, u):
        x, y = u
        return [a - (b + 1) * x + x * x * y, b * x - x * x * y]

    def section(t, u):
        return u[0] - a
    section.direction = 1

    def run(y):
        return solve_ivp(f, (0, 3 * 2 * np.pi / a), [a, y], rtol=1e-12, atol=1e-14, events=section,
                         dense_output=True)

    def gap(y):                   # return map minus identity on the section
        r = run(y)
        t_back = [t for t in r.t_events[0] if t > 1.0]
        return r.sol(t_back[0])[1] - y
    y0 = b / a                    # the fixed point: near it the map pushes out, far it pulls in
    for side in (1, -1):
        ys = [y0 + side * d for d in (1e-4, 3e-3, 1e-2, 3e-2, 0.1, 0.3)]
        gaps = [gap(y) for y in ys]
        k = next((k for k in range(len(ys) - 1) if gaps[k] * gaps[k + 1] < 0), None)
        if k is not None:
            break
    y_cycle = brentq(gap, ys[k], ys[k + 1], xtol=1e-14)
    r = run(y_cycle)
    T = [t for t in r.t_events[0] if t > 1.0][0]
    x = r.sol(np.linspace(0, T, 200001))[0]
    return 0.5 * (x.max() - x.min())


def test_brusselator_amplitude_law_against_integration():
    """Near the Hopf point b0 = 1 + a^2 (omega = a) the cycle is u0 + 2 eps Re(q e^{i omega t})
    with b - b0 = p2 eps^2, so x swings by 2 |q_x| sqrt((b - b0) / p2).  The cycles found by
    shooting with solve_ivp at b - b0 = 1e-3 and 4e-4, their amplitudes' squares over
    b - b0 extrapolated linearly to 0 (the next term is O(b - b0)), give that slope (measured:
    1.33333297 against the normal form's 1.33333333, 2.7e-7 apart; l1 = -0.5 at a = 1)."""
    a = 1.0
    b0 = 1 + a * a
    nf = first_lyapunov(brusselator(a), np.array([a, b0 / a]), b0, a)
    assert nf.criticality == "supercritical" and nf.mu_prime.real == pytest.approx(0.5, abs=1e-10)
    deltas = [1e-3, 4e-4]
    slopes = [_cycle_amplitude(a, b0 + d) ** 2 / d for d in deltas]
    slope0 = slopes[1] + (slopes[1] - slopes[0]) * deltas[1] / (deltas[0] - deltas[1])
    predicted = 4 * abs(nf.q[0]) ** 2 / nf.p2
    print("amplitude^2 / (b - b0):", slopes, "extrapolated", slope0, "normal form", predicted,
          "l1", nf.l1, "c1", nf.c1)
    assert predicted == pytest.approx(slope0, rel=1e-5)


L5, GAMMA = 0.9, 0.6


def test_cycle_prediction_against_exact_cycles():
    """HopfNormalForm.cycle on a flow with exact cycles and non-zero second-order terms:
    Stuart-Landau with an r^4 term, z' = (mu + i w) z + (l3 + i b3) |z|^2 z + l5 |z|^4 z, and
    a slaved w' = -gamma w + x^2 (its mean and second harmonic are h11 and h20). A cycle of
    radius r has mu = -l3 r^2 - l5 r^4, frequency W + b3 r^2 and w = r^2 / (2 gamma) + r^2/2
    Re(e^{2 i theta} / (gamma + 2 i Omega)) at phase theta. The second-order prediction
    misses exactly the l5 r^4 in mu and is exact in omega; its state error, relative to the
    cycle's offset, falls at least like A^2."""
    x, y, w, mu = sympy.symbols("x y w mu")
    r2 = x**2 + y**2
    a, b = mu + L3 * r2 + L5 * r2**2, W + B3 * r2
    f = [a * x - b * y, b * x + a * y, -GAMMA * w + x**2]
    problem = SymbolicDAE([x, y, w], mu, [-g for g in f], sympy.eye(3))
    nf = first_lyapunov(problem, np.zeros(3), 0.0, W)
    assert abs(nf.h20[2]) > 0.1 and abs(nf.h11[2]) > 0.1      # the slaved variable is in them
    re_q = nf.q.real
    theta = np.arctan2(re_q[1], re_q[0])          # the solver's phase: along Re q (q_w = 0)
    errors = []
    for A in (0.2, 0.1, 0.05):
        guess = nf.cycle(A)
        r = A * np.linalg.norm(re_q)               # <U0, Re q / |Re q|^2> = A on the circle
        Omega = W + B3 * r**2
        exact = np.array([r * np.cos(theta), r * np.sin(theta),
                          r**2 / (2 * GAMMA) + r**2 / 2 * (np.exp(2j * theta) / (GAMMA + 2j * Omega)).real])
        assert guess["p_offset"] - (-L3 * r**2 - L5 * r**4) == pytest.approx(L5 * r**4, rel=1e-7)
        assert guess["omega"] == pytest.approx(Omega, rel=1e-10)
        errors.append(np.linalg.norm(guess["u_offset"] - exact) / np.linalg.norm(exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # generic: relative error O(A^2); here O(A^3) (measured 3.00), as the one term missed is
    # Omega's r^2 in w's second harmonic
    assert errors[-1] < 1e-6 and np.all(orders > 2.5), (errors, orders)
