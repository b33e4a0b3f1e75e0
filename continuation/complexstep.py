"""Derivatives of an assembly that is analytic in the state, by complex steps.

For a matrix- or vector-valued f(u) whose assembly accepts a complex u (the channel's
does: every operation in it is analytic), with real directions x, y:

    f'(u)[x]       = Im f(u + i h x) / h + O(h^2)                 (h = 1e-30: exact)
    f''(u)[z, z]   = Im (f(u + h w z) + f(u - h w z)) / h^2 + O(h^4),  w = e^{i pi / 4}
    f''(u)[x, y]   = (f''[x + y, x + y] - f''[x - y, x - y]) / 4   (polarisation)

The second rule (Lai and Crassidis, J. Comput. Appl. Math. 2008: w^2 = i, so the even
Taylor terms of the two evaluations keep h^2 f'' in the imaginary part while w^4 = -1 makes
the h^4 term real) has no subtraction of nearly equal real numbers: its rounding error is
about eps / h, its truncation error h^4 / 360 |f^(6)| / |f''|, so with h = 1e-3 (relative to
the direction's max-norm) it is accurate to about 1e-12.  Used for the third derivative
J_uu[x, y] that the Hopf normal form needs (continuation.normalform), where the second
derivative J_u[x] is itself a complex step and cannot be stepped again.
"""
from __future__ import annotations

import numpy as np

__all__ = ["COMPLEX_STEP", "SECOND_STEP", "complex_step", "second_complex_step", "symmetric_second"]

COMPLEX_STEP = 1e-30
SECOND_STEP = 1e-3
_W = np.exp(0.25j * np.pi)


def _imag(value):
    if not np.iscomplexobj(value.data if hasattr(value, "tocsr") else value):
        raise TypeError("the assembly came back real for a complex state, so its complex-step "
                        "derivative is lost (an assembly that drops the imaginary part)")
    return value.imag


def complex_step(f, u, x, h=COMPLEX_STEP):
    """f'(u)[x] for a real direction x."""
    x = np.asarray(x, dtype=float)
    return _imag(f(np.asarray(u, dtype=float) + 1j * h * x)) / h


def second_complex_step(f, u, z, h=SECOND_STEP):
    """f''(u)[z, z] for a real direction z (zero for z = 0); h relative to max|z|."""
    z = np.asarray(z, dtype=float)
    size = float(np.max(np.abs(z))) if z.size else 0.0
    if size == 0.0:
        return 0.0 * _imag(f(np.asarray(u, dtype=float) + 0j))
    z = z / size
    u = np.asarray(u, dtype=float)
    return (_imag(f(u + h * _W * z)) + _imag(f(u - h * _W * z))) * (size * size / (h * h))


def symmetric_second(f, u, x, y, h=SECOND_STEP):
    """f''(u)[x, y] for real directions x, y (polarisation of second_complex_step)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if np.array_equal(x, y):
        return second_complex_step(f, u, x, h)
    return 0.25 * (second_complex_step(f, u, x + y, h) - second_complex_step(f, u, x - y, h))
