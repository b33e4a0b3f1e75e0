"""The beam's internal virtual work: T f_T + c_lambda f_lambda + c_kappa f_kappa per element
(channel/beam.py; the "new" or "old" constitutive law of docs/MODEL.md by par.law)."""
from .. import beam as bm
from ..parameters import LAWS
from . import Effect, add


class BeamLaw(Effect):
    name = "beam"
    parameters = ("c_lambda", "T")

    def _forces(self, ev, jacobian):
        if ev.par.law not in LAWS:
            raise ValueError(f"law must be one of {', '.join(LAWS)} (got {ev.par.law!r})")
        return bm.internal_forces(ev.model.beam, ev.q[ev.model.beam.dofs], ev.par.law, jacobian)

    def residual(self, ev):
        f, par = self._forces(ev, False), ev.par
        return ev.model.Tb @ (par.T * f["T"] + par.c_lambda * f["lam"] + par.ck * f["kap"]).reshape(-1)

    def jacobian(self, ev, blocks):
        _, K = self._forces(ev, True)
        par = ev.par
        add(blocks, "bb", par.T * K["T"] + par.c_lambda * K["lam"] + par.ck * K["kap"])

    def dparam(self, ev, name):
        if name == "c_lambda":
            f = self._forces(ev, False)
            return ev.model.Tb @ (f["lam"] + ev.par.dck_dclambda * f["kap"]).reshape(-1)
        if name == "T":
            return ev.model.Tb @ self._forces(ev, False)["T"].reshape(-1)
        return None
