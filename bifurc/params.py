"""User-facing parameters with validation: every bad value is rejected with a message that
names the parameter and its allowed range."""
from __future__ import annotations

import math
import numbers

from channel.mesh import LEVELS
from channel.parameters import LAWS, OUTLETS, ModelParameters

GEOMETRY = {"Lu": 5.0, "L": 5.0, "Ld": 30.0}

# the steady branches in the order a trace from low Re meets them (bifurc.reach)
BRANCH_NAMES = ("upper", "intermediate", "lower")

# The steady model's range in Re.  Every result bifurc measures lies at Re <= 600 (the limit
# points near 202, the neutral curves); docs/MODEL.md's range of interest is 190-400.  Beyond
# RE_MAX the 2D steady laminar flow is no longer what a channel carries (plane channel flow
# turns turbulent from a centreline, half-width Reynolds number near 1000, 0.75 Re here),
# and the meshes stop resolving it: coarse's energy budget in its published form, which
# measures the discretisation, is out by 6.8e-5 at Re 200, 6.7e-4 at 600 and 3.4e-3 at 3000.
# A path to Re 1e7 from low Re would step for hours (natural continuation moves at most 50
# in Re per step).  make_parameters(outside_range=True), `--outside-range` on the command
# line, computes such states anyway.
RE_MAX = 2000.0


class ParameterError(ValueError):
    """A parameter outside its allowed range."""


class RunFailed(RuntimeError):
    """A numerical failure of a command (Newton, continuation, eigen solve, time step); its
    one-line message says what failed, where, and which file holds what was computed."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C in a command; the message names the file holding what was computed."""


def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a finite number (got {value!r})") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be a finite number (got {value!r})")
    return v


def _positive(name, value):
    v = _finite(name, value)
    if v <= 0:
        raise ParameterError(f"{name} must be > 0 (got {value!r})")
    return v


def check_level(level):
    if level not in LEVELS:
        raise ParameterError(f"mesh must be one of {', '.join(LEVELS)} (got {level!r})")
    return level


def check_law(law):
    if law not in LAWS:
        raise ParameterError(f"law must be one of {', '.join(LAWS)} (got {law!r})")
    return law


def check_outlet(outlet):
    if outlet not in OUTLETS:
        raise ParameterError(f"outlet must be one of {', '.join(OUTLETS)} (got {outlet!r})")
    return outlet


def _nonnegative(name, value):
    v = _finite(name, value)
    if v < 0:
        raise ParameterError(f"{name} must be >= 0 (got {value!r})")
    return v


def check_re(name, value, outside_range=False):
    """value of an Re-like parameter (re, re_stop, re_max...): > 0 and, unless outside_range,
    at most RE_MAX (see there why)."""
    v = _positive(name, value)
    if v > RE_MAX and not outside_range:
        raise ParameterError(f"{name} = {value:g} lies outside the steady model's range 0 < Re <= "
                             f"{RE_MAX:g} (beyond it 2D steady laminar flow is not what the channel "
                             f"carries and the meshes do not resolve it); --outside-range "
                             f"(outside_range=True) computes it anyway")
    return v


def make_parameters(re=200.0, c_lambda=1600.0, p_e=1.95, T=0.0, h=0.01, c_kappa=None, law="new",
                    outlet="parallel", wall_mass=0.0, wall_damping=0.0, outside_range=False):
    """Validated ModelParameters.  Allowed: 0 < re <= RE_MAX (any re > 0 with
    outside_range=True), c_lambda > 0, p_e finite, T finite,
    h > 0, c_kappa > 0 or None (= h^2/12 c_lambda), law in {new, old}, outlet in
    {parallel (default), traction-free}, wall_mass >= 0 and wall_damping >= 0 (default 0,
    docs/MODEL.md "Optional wall effects"; wall_mass > 0 needs Channel(..., wall_inertia=True))."""
    return ModelParameters(
        wall_mass=_nonnegative("wall_mass", wall_mass),
        wall_damping=_nonnegative("wall_damping", wall_damping),
        re=check_re("re", re, outside_range), c_lambda=_positive("c_lambda", c_lambda), p_e=_finite("p_e", p_e),
        T=_finite("T", T), h=_positive("h", h),
        c_kappa=None if c_kappa is None else _positive("c_kappa", c_kappa), law=check_law(law),
        outlet=check_outlet(outlet))


def parameters_from_info(p):
    """ModelParameters from a params_info dict (JSON, branch and cycle files); files written
    before the outlet option existed used the traction-free outlet, before the wall options
    no wall mass or damping.  Files from before c_kappa_given (the explicit bending
    stiffness, None where it follows c_lambda) stored only the value in force: one that is
    not h^2/12 c_lambda was given explicitly.  A stored Re is taken as it is (a run made with
    outside_range=True resumes without it)."""
    if "c_kappa_given" in p:
        c_kappa = p["c_kappa_given"]
    else:
        derived = p["h"] ** 2 / 12 * p["c_lambda"]
        c_kappa = None if math.isclose(p.get("c_kappa", derived), derived, rel_tol=1e-12) else p["c_kappa"]
    return make_parameters(re=p["re"], c_lambda=p["c_lambda"], p_e=p["p_e"], T=p["T"], h=p["h"],
                           c_kappa=c_kappa, law=p["law"], outlet=p.get("outlet", "traction-free"),
                           wall_mass=p.get("wall_mass", 0.0), wall_damping=p.get("wall_damping", 0.0),
                           outside_range=True)


def check_positive(name, value):
    return _positive(name, value)


def check_finite(name, value):
    return _finite(name, value)


def check_band(band):
    """The eigenvalue band (omega_max, n): the band 0 <= Im mu <= omega_max searched, n the
    targets of the strict solve; 0 <= omega_max < 1e6, n in [1, 50] (>= 2 if omega_max > 0)."""
    try:
        w, n = band
        w, n = float(w), int(n)
    except (TypeError, ValueError):
        raise ParameterError(f"band must be (omega_max, n_targets), e.g. (1.5, 3) (got {band!r})") from None
    if not (0 <= w < 1e6 and 1 <= n <= 50) or (w > 0 and n < 2):
        raise ParameterError(f"band needs 0 <= omega_max < 1e6 and n_targets in [1, 50] (>= 2 if "
                             f"omega_max > 0); got {band!r}")
    return (w, n)


def check_nev(nev):
    """Eigenvalues per shift: an integer in [1, 200]."""
    if isinstance(nev, bool) or not isinstance(nev, numbers.Integral) or not 1 <= nev <= 200:
        raise ParameterError(f"nev must be in [1, 200] (got {nev!r})")
    return int(nev)


def check_backend(backend):
    """The eigen solver: slepc or arpack."""
    if backend not in ("slepc", "arpack"):
        raise ParameterError(f"backend must be slepc or arpack (got {backend!r})")
    return backend

