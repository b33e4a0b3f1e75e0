"""No slip on the elastic wall: the fluid velocity at the beam's fluid nodes equals the wall
velocity, rows u - C dq/dt = 0 (C = the spine map's rows on the wall nodes).  Algebraic in u,
differential in q: the -C block is in B."""
import numpy as np

from . import Effect, add


class NoSlip(Effect):
    name = "no_slip"

    def residual(self, ev):
        m = ev.model
        R = np.zeros(m.n, np.result_type(ev.U, ev.qdot, float))
        R[m.iface_red] = ev.u.ravel()[m.iface_full] - m.S[m.iface_full] @ ev.qdot
        return R

    def jacobian(self, ev, blocks):
        add(blocks, "ns_u", np.ones((len(ev.model.iface_red), 1, 1)))

    def mass(self, ev, blocks):
        add(blocks, "ns_b", -np.ones((len(ev.model.iface_red), 1, 1)))
