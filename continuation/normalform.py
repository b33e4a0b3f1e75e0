"""The first Lyapunov coefficient of a Hopf point of B(u) u' + F(u, p) = 0.

Periodic solutions near the Hopf point (u0, p0, omega0) are expanded in their amplitude eps
(harmonic balance, Lyapunov-Schmidt), with tau = omega t:

    u = u0 + eps (q e^{i tau} + c.c.) + eps^2 (h20 e^{2 i tau} + h11 + c.c. of h20) + O(eps^3),
    p = p0 + p2 eps^2,   omega = omega0 + omega2 eps^2,

where (J + i omega0 B) q = 0, J = F_u and B = B(u0) at the Hopf point.  Order eps^2 gives

    (2 i omega B + J) h20 = -(1/2 F''(q, q) + i omega B'(q)[q]),
    J h11 = -(F''(q, qb) + i omega (B'(qb)[q] - B'(q)[qb])),

(qb = conj q; B'(a)[b] = d/du (B(u) b)[a], the mesh moving the mass with the state), and
the solvability of order eps^3 on e^{i tau}, with the left vector p^H (J + i omega B) = 0
normalised to p^H B q = 1, gives  i omega2 - p2 mu' + c3 = 0,  where mu' = d mu / dp of the
critical eigenvalue (mu B + J) phi = 0 and

    c3 = p^H [ F''(q, h11) + F''(qb, h20) + 1/2 F'''(q, q, qb)
               + omega (2 i B'(qb)[h20] + i B'(h11)[q] - i B'(h20)[qb]
                        - i/2 B''(q, q)[qb] + i B''(q, qb)[q]) ].

In the normal form z' = mu(p) z + c1 |z|^2 z (z ~ eps e^{i omega t}) the cycle has
Re mu' (p - p0) + Re c1 eps^2 = 0, so c1 = -c3 and

    l1 = Re c1 / omega0      (the convention of Kuznetsov's book: l1 < 0 supercritical,
                              the cycles stable and on the side where u0 is unstable),
    p2 = -Re c1 / Re mu',    omega2 = Im mu' p2 + Im c1.

c1 and p2 depend on the normalisation of q, here |q|_2 = 1 with Re q orthogonal to Im q
(solvers.orbit_family.normalised_eigenvector, the orbit solver's phi): a cycle whose start
state is u0 + A Re(q) at its phase (cycle_from_hopf's amplitude A) has A = 2 eps, so its law
p - p0 = a A^2 has a = p2 / 4.

Derivatives: F''(a, b) = J_u[a] b with J_u[a] exact from problem.second_derivative (complex
step in the channel); F'''(a, a, b) = J_uu[a, a] b from problem.third_derivative(u, p, x, y)
= J_uu[x, y] for real x, y (polarisation for complex directions; in the channel a second-order
complex step, continuation.complexstep: no cancellation, accurate to about 1e-12); B'(a)[b]
from problem.mass_derivative (exact: the residual is linear in u'), B''(a, c)[b] from
problem.mass_second_derivative(u, p, b, c) = d/du (d/du (B(u) b))[c] (in the channel a
complex step of mass_derivative: exact).  No finite differences.  Cost: four LUs (two
complex bordered ones for the eigenvectors, one complex for h20, one real for h11 and u0')
and about 30 assemblies.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["HopfNormalForm", "first_lyapunov"]


@dataclass
class HopfNormalForm:
    l1: float              # first Lyapunov coefficient (Re c1 / omega)
    c1: complex            # cubic normal form coefficient
    mu_prime: complex      # d mu / dp of the critical eigenvalue
    p2: float              # p - p0 = p2 eps^2 along the cycles (|q| = 1)
    omega2: float          # omega - omega0 = omega2 eps^2
    law: float             # p2 / 4: the law a in p - p0 = a A^2 of the cycles' amplitude A
    q: np.ndarray          # critical eigenvector (J + i omega B) q = 0, |q| = 1
    criticality: str       # "supercritical" (l1 < 0), "subcritical" (l1 > 0)
    omega: float = float("nan")     # omega0 of the Hopf point
    h20: np.ndarray = None          # second harmonic (module notes)
    h11: np.ndarray = None          # mean shift at fixed p
    du: np.ndarray = None           # u0'(p) along the steady branch

    def cycle(self, A, phi=None, iterations=6):
        """The cycle of amplitude A predicted to second order: dict(u_offset, p_offset,
        omega, eps, tau). u_offset = U0 - u0 at the phase of the orbit solver
        (solvers.orbit_family: <U0 - u0, Im phi> = 0, <U0 - u0, e> = A, e = Re phi /
        |Re phi|^2), from U(tau) - u0 = 2 eps Re(q e^{i tau}) + eps^2 (2 Re(h20 e^{2 i tau})
        + h11 + p2 u0') with p - p0 = p2 eps^2 (the steady state moves with p: the last
        term) and omega = omega0 + omega2 eps^2. phi: the solver's eigenvector (|phi| = 1,
        Re phi _|_ Im phi; e.g. at a nearby base, the period map's Hopf point) takes q's place,
        and h20 turns with it (q -> q e^{i theta}: h20 -> h20 e^{2 i theta}). Errors: O(A^3) in
        u_offset, O(A^4) in p_offset and omega (plus the base's own offset)."""
        q, h20 = self.q, self.h20
        if phi is not None:
            phi = np.asarray(phi, dtype=complex)
            turn = np.vdot(q, phi)
            turn /= abs(turn)
            q, h20 = phi, h20 * turn ** 2
        e = q.real / (q.real @ q.real)
        m = q.imag @ q.imag
        mean = np.real(self.h11 + self.p2 * self.du)

        def second(tau):
            return 2 * (h20 * np.exp(2j * tau)).real + mean
        eps, tau = A / 2, 0.0
        for _ in range(iterations):     # the two conditions, O(eps) contraction
            # <2 eps Re(q e^{i tau}), Im q> = -2 eps sin(tau) m, cancelled by the second order
            tau = float(np.arcsin(np.clip(eps * (second(tau) @ q.imag) / (2 * m), -1, 1))) if m > 0 else 0.0
            s, c = second(tau) @ e, np.cos(tau)
            disc = c * c + s * A
            eps = A / (c + np.sqrt(disc)) if disc > 0 else A / (2 * c)
        offset = 2 * eps * (q * np.exp(1j * tau)).real + eps ** 2 * second(tau)
        return {"u_offset": offset, "p_offset": self.p2 * eps ** 2,
                "omega": self.omega + self.omega2 * eps ** 2, "eps": eps, "tau": tau}

    def as_dict(self):
        return {"l1": self.l1, "c1": [self.c1.real, self.c1.imag],
                "mu_prime": [self.mu_prime.real, self.mu_prime.imag], "p2": self.p2,
                "omega2": self.omega2, "law": self.law, "criticality": self.criticality}


def _normalised(q):
    """q e^{i theta} with Re q orthogonal to Im q, |Re q| >= |Im q|, |q| = 1."""
    a, b, c = q.real @ q.real, q.imag @ q.imag, q.real @ q.imag
    q = q * np.exp(0.5j * np.arctan2(-2 * c, a - b))
    return q / np.linalg.norm(q)


def _null_vectors(L, factorize, q=None, rounds=2):
    """Right and left null vectors of the singular complex L by bordered solves: [[L, b],
    [c^H, 0]] [v; g] = [0; 1] and its transpose, the borders set to the last vectors."""
    n = L.shape[0]
    rng = np.random.default_rng(20261224)
    c = q if q is not None else rng.standard_normal(n) + 1j * rng.standard_normal(n)
    b = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    e = np.zeros(n + 1, dtype=complex)
    e[-1] = 1.0
    for _ in range(rounds):
        M = sp.bmat([[L, sp.csc_matrix(b.reshape(n, 1))],
                     [sp.csr_matrix(np.conj(c).reshape(1, n)), None]], format="csc")
        lu = factorize(M)
        v = lu.solve(e)[:-1]
        w = lu.solve(e, transpose=True)[:-1]
        c, b = v / np.linalg.norm(v), np.conj(w) / np.linalg.norm(w)
    return v, w


class _Derivatives:
    """The multilinear forms of F and of B(u) u' at (u, p), for complex arguments."""

    def __init__(self, problem, u, p):
        self.problem, self.u, self.p = problem, u, p
        self._dJ = {}

    def dJ(self, x):
        """J_u[x] (x real)."""
        key = x.tobytes()
        if key not in self._dJ:
            self._dJ[key] = self.problem.second_derivative(self.u, self.p, x, 0.0)[0]
        return self._dJ[key]

    def F2(self, a, b):
        """F''(a, b) for complex a, b."""
        Ja = self.dJ(a.real) + 1j * self.dJ(a.imag) if np.iscomplexobj(a) else self.dJ(a)
        return Ja @ b

    def _J2(self, x, y):
        """J_uu[x, y] (x, y real), from the problem."""
        return self.problem.third_derivative(self.u, self.p, x, y)

    def F3(self, a, c):
        """F'''(a, a, c) for complex a, by the symmetric bilinear J_uu."""
        xr, xi = a.real, a.imag
        Jaa = self._J2(xr, xr) - self._J2(xi, xi) + 2j * self._J2(xr, xi)
        return Jaa @ c

    def K(self, b):
        """d/du (B(u) b) (a matrix), for complex b."""
        md = self.problem.mass_derivative
        if not np.iscomplexobj(b):
            return md(self.u, self.p, b)
        return md(self.u, self.p, b.real) + 1j * md(self.u, self.p, b.imag)

    def B1(self, a, b):
        """B'(a)[b] = d/du (B(u) b)[a]."""
        return self.K(b) @ a

    def B2(self, a, c, b):
        """B''(a, c)[b] = d^2/du^2 (B(u) b)[a, c], for complex a, b, c."""
        out = 0
        for cpart, cf in ((c.real, 1.0), (c.imag, 1j)):
            for bpart, bf in ((b.real, 1.0), (b.imag, 1j)):
                if np.any(cpart) and np.any(bpart):
                    out = out + cf * bf * (self.problem.mass_second_derivative(self.u, self.p, bpart, cpart) @ a)
        return out


def first_lyapunov(problem, u, p, omega, q=None) -> HopfNormalForm:
    """The normal form of the Hopf point (u, p, omega > 0) of problem (module notes).

    problem: jacobian(u, p) = F_u, mass(u, p) = B(u), dparam(u, p) = F_p,
    second_derivative(u, p, du, dp) -> (d/de J, d/de F_p) exact, third_derivative(u, p, x, y)
    -> J_uu[x, y], factorize(A) (complex A), and mass_derivative(u, p, v) = d/du (B(u) v) with
    mass_second_derivative(u, p, v, c) = d/du (d/du (B(u) v))[c] (a constant mass without
    them).  TypeError when the problem lacks a derivative the normal form needs.
    q: an approximation of the critical eigenvector ((J + i omega B) q = 0), else found."""
    u = np.asarray(u, dtype=float)
    for name in ("second_derivative", "third_derivative") + (
            ("mass_second_derivative",) if hasattr(problem, "mass_derivative") else ()):
        if not callable(getattr(problem, name, None)):
            raise TypeError(f"the Hopf normal form needs problem.{name}")
    J, B = problem.jacobian(u, p), problem.mass(u, p)
    if not hasattr(problem, "mass_derivative"):
        problem = _ConstantMass(problem, u.size)
    L = (J + 1j * omega * B).tocsc()
    v, w = _null_vectors(L, problem.factorize, None if q is None else np.asarray(q, complex))
    q = _normalised(v)
    w = w / (w @ (B @ q))              # p^H = w^T: w^T B q = 1
    d = _Derivatives(problem, u, p)
    qb = np.conj(q)
    r20 = 0.5 * d.F2(q, q) + 1j * omega * d.B1(q, q)
    r11 = (d.F2(q, qb) + 1j * omega * (d.B1(qb, q) - d.B1(q, qb))).real
    h20 = -problem.factorize((2j * omega * B + J).tocsc()).solve(r20)
    real_lu = problem.factorize(J.tocsc())
    h11 = -real_lu.solve(r11)
    cubic = (d.F2(q, h11) + d.F2(qb, h20) + 0.5 * d.F3(q, qb)
             + omega * (2j * d.B1(qb, h20) + 1j * d.B1(h11, q) - 1j * d.B1(h20, qb)
                        - 0.5j * d.B2(q, q, qb) + 1j * d.B2(q, qb, q)))
    c1 = -complex(w @ cubic)
    # mu' = -p^H (d/dp (J + i omega B)) q along the steady branch, u0'(p) = -J^{-1} F_p
    du = -real_lu.solve(problem.dparam(u, p))
    Jp = problem.second_derivative(u, p, np.zeros_like(u), 1.0)[0]
    dL_q = Jp @ q + d.F2(du, q) + 1j * omega * d.B1(du, q)
    mu_prime = -complex(w @ dL_q)
    p2 = -c1.real / mu_prime.real
    l1 = c1.real / omega
    return HopfNormalForm(l1=l1, c1=c1, mu_prime=mu_prime, p2=p2,
                          omega2=mu_prime.imag * p2 + c1.imag, law=p2 / 4, q=q,
                          criticality="supercritical" if l1 < 0 else "subcritical",
                          omega=float(omega), h20=h20, h11=h11, du=du)


class _ConstantMass:
    """A problem without mass_derivative: B does not depend on u."""

    def __init__(self, problem, n):
        self._problem, self._zero = problem, sp.csr_matrix((n, n))

    def __getattr__(self, name):
        return getattr(self._problem, name)

    def mass_derivative(self, u, p, v):
        return self._zero

    def mass_second_derivative(self, u, p, v, c):
        return self._zero
