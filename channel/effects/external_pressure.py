"""The external pressure p_e on the beam: p_e int (lambda e2) . dx_b dl (a follower load)."""
from .. import beam as bm
from . import Effect, add


class ExternalPressure(Effect):
    name = "external_pressure"
    parameters = ("p_e",)

    def residual(self, ev):
        f = bm.pressure_load(ev.model.beam, ev.q[ev.model.beam.dofs], jacobian=False)
        return ev.model.Tb @ (ev.par.p_e * f).reshape(-1)

    def jacobian(self, ev, blocks):
        _, K = bm.pressure_load(ev.model.beam, ev.q[ev.model.beam.dofs], jacobian=True)
        add(blocks, "bb", ev.par.p_e * K)

    def dparam(self, ev, name):
        if name != "p_e":
            return None
        return ev.model.Tb @ bm.pressure_load(ev.model.beam, ev.q[ev.model.beam.dofs], jacobian=False).reshape(-1)
