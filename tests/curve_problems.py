"""Small two-parameter problems with known fold, Hopf and codimension-2 points, written so
that jacobian and dparam extend to complex arguments (complex-step second derivatives).
Each has p = (p1, p2); R = -f for the dynamics u' = f (B u' + R = 0)."""
import numpy as np
import scipy.sparse as sp


class CuspNormalForm:
    """x' = mu1 + mu2 x - x^3, p = (mu1, mu2): folds on 27 mu1^2 = 4 mu2^3, cusp at 0."""

    def residual(self, u, p):
        x = u[0]
        return np.array([-(p[0] + p[1] * x - x**3)])

    def jacobian(self, u, p):
        return sp.csr_matrix(np.array([[-(p[1] - 3 * u[0]**2)]]))

    def dparam(self, u, p, i):
        return np.array([-1.0 + 0 * u[0]]) if i == 0 else np.array([-u[0]])

    def mass(self, u, p):
        return sp.identity(1, format="csr")


class BogdanovTakensNormalForm:
    """x' = y, y' = b1 + b2 x + x^2 + s x y, p = (b1, b2): fold curve b1 = b2^2/4 (x = -b2/2),
    Hopf curve b1 = 0, b2 < 0 (x = 0, omega^2 = -b2), BT at b1 = b2 = 0."""

    def __init__(self, s=-1.0):
        self.s = s

    def residual(self, u, p):
        x, y = u
        return -np.array([y, p[0] + p[1] * x + x**2 + self.s * x * y])

    def jacobian(self, u, p):
        x, y = u
        return sp.csr_matrix(-np.array([[0 * x, 1 + 0 * x], [p[1] + 2 * x + self.s * y, self.s * x]]))

    def dparam(self, u, p, i):
        x = u[0]
        return -np.array([0 * x, 1 + 0 * x]) if i == 0 else -np.array([0 * x, x])

    def mass(self, u, p):
        return sp.identity(2, format="csr")


class BrusselatorDAE:
    """x' = a - (b+1) x + x^2 y, y' = b x - x^2 y, 0 = z - x - y (B = diag(1, 1, 0)),
    p = (b, a): steady state (a, b/a, a + b/a); Hopf curve b = 1 + a^2, omega = a."""

    def steady(self, a, b):
        return np.array([a, b / a, a + b / a])

    def residual(self, u, p):
        x, y, z = u
        b, a = p
        return np.array([-(a - (b + 1) * x + x**2 * y), -(b * x - x**2 * y), z - x - y])

    def jacobian(self, u, p):
        x, y, z = u
        b, a = p
        one = 1 + 0 * x
        return sp.csr_matrix(np.array([[(b + 1) - 2 * x * y, -x**2, 0 * one],
                                       [-(b - 2 * x * y), x**2, 0 * one],
                                       [-one, -one, one]]))

    def dparam(self, u, p, i):
        x, y, z = u
        return np.array([x, -x, 0 * x]) if i == 0 else np.array([-1 + 0 * x, 0 * x, 0 * x])

    def mass(self, u, p):
        return sp.diags([1.0, 1.0, 0.0]).tocsr()


class ZeroHopfExample:
    """x' = p1 + x^2, y' = (p2 - x) y - z, z' = y + (p2 - x) z, p = (p1, p2).
    Fold curve p1 = 0 (x = 0; eigenvalues 0, p2 +- i); Hopf curve p1 = -p2^2 (x = p2,
    omega = 1; third eigenvalue 2 p2); both meet at the zero-Hopf point p = (0, 0)."""

    def residual(self, u, p):
        x, y, z = u
        return -np.array([p[0] + x**2, (p[1] - x) * y - z, y + (p[1] - x) * z])

    def jacobian(self, u, p):
        x, y, z = u
        m = p[1] - x
        return sp.csr_matrix(-np.array([[2 * x, 0 * x, 0 * x], [-y, m, -1 + 0 * x], [-z, 1 + 0 * x, m]]))

    def dparam(self, u, p, i):
        x, y, z = u
        return -np.array([1 + 0 * x, 0 * x, 0 * x]) if i == 0 else -np.array([0 * x, y, z])

    def mass(self, u, p):
        return sp.identity(3, format="csr")


class StateDependentMass:
    """A generic 3-unknown problem with B(u) depending on u, for Taylor tests only."""

    def residual(self, u, p):
        x, y, z = u
        return np.array([x**3 * p[0] + y * z - p[1], np.sin(y) * x + p[0] * p[1] * z, z**2 + x * y * p[1]])

    def jacobian(self, u, p):
        x, y, z = u
        return sp.csr_matrix(np.array([[3 * x**2 * p[0], z, y],
                                       [np.sin(y), np.cos(y) * x, p[0] * p[1] + 0 * x],
                                       [y * p[1], x * p[1], 2 * z]]))

    def dparam(self, u, p, i):
        x, y, z = u
        if i == 0:
            return np.array([x**3, p[1] * z, 0 * x])
        return np.array([-1 + 0 * x, p[0] * z, x * y])

    def mass(self, u, p):
        x, y, z = u
        return sp.csr_matrix(np.array([[1 + x**2, 0.0, 0.0], [0.0, 1.0, x * y], [0.0, 0.0, 0.0]]))

    def mass_derivative(self, u, p, v):
        """d/du (B(u) v)."""
        x, y, z = u
        return sp.csr_matrix(np.array([[2 * x * v[0], 0, 0], [y * v[2], x * v[2], 0], [0, 0, 0]]))


class BautinNormalForm:
    """z' = (b1 + i) z + b2 z |z|^2 - z |z|^4 in x, y (z = x + i y), p = (b1, b2): Hopf
    curve b1 = 0 at the origin with omega = 1 and first Lyapunov coefficient l1 = 2 b2
    (Re c1 / omega with |q| = 1 in R^2, continuation.normalform); the generalised-Hopf
    (Bautin) point is b1 = b2 = 0."""

    def residual(self, u, p):
        x, y = u
        r2 = x * x + y * y
        radial = p[0] + p[1] * r2 - r2 * r2
        return -np.array([radial * x - y, x + radial * y])

    def jacobian(self, u, p):
        x, y = u
        r2 = x * x + y * y
        radial = p[0] + p[1] * r2 - r2 * r2
        d = 2 * p[1] - 4 * r2                  # d radial / d(r2) times 2
        return sp.csr_matrix(-np.array([[radial + d * x * x, d * x * y - 1],
                                        [1 + d * x * y, radial + d * y * y]]))

    def dparam(self, u, p, i):
        x, y = u
        r2 = x * x + y * y
        return -np.array([x, y]) if i == 0 else -np.array([r2 * x, r2 * y])

    def mass(self, u, p):
        return sp.identity(2, format="csr")
