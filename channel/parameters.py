"""The dimensionless parameters of docs/MODEL.md, as one frozen object."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

LAWS = ("new", "old")
OUTLETS = ("parallel", "traction-free")


@dataclass(frozen=True)
class ModelParameters:
    """Dimensionless parameters of docs/MODEL.md (defaults of the reference results)."""
    re: float = 200.0          # Reynolds number
    c_lambda: float = 1600.0   # extensional stiffness
    p_e: float = 1.95          # external pressure
    T: float = 0.0             # axial pre-tension
    h: float = 0.01            # beam thickness (sets c_kappa = h^2/12 c_lambda)
    c_kappa: float | None = None   # bending stiffness; None: h^2/12 c_lambda
    law: str = "new"           # constitutive law, "new" or "old"
    outlet: str = "parallel"   # outlet condition, "parallel" or "traction-free" (docs/MODEL.md)
    wall_mass: float = 0.0     # wall inertia m per unit reference length (rho D); > 0 needs
                               # a model built with wall_inertia=True (docs/MODEL.md)
    wall_damping: float = 0.0  # external viscous wall damping c_d per unit reference length

    @property
    def ck(self):
        return self.h ** 2 / 12 * self.c_lambda if self.c_kappa is None else self.c_kappa

    @property
    def dck_dclambda(self):
        """d c_kappa / d c_lambda (c_kappa follows c_lambda unless given explicitly)."""
        return self.h ** 2 / 12 if self.c_kappa is None else 0.0

    def replace(self, **kw):
        return dataclasses.replace(self, **kw)

    def as_dict(self):
        d = dataclasses.asdict(self)
        d["c_kappa"] = self.ck
        return d
