"""The traction-free outlet with the Poiseuille shear traction supplied at it: the experiment
that explained the limit points of docs/REFERENCE.md before the parallel outlet existed as a model
option (benchmarks/outlet_experiment.py compares the two).  R(u, Re) - load / Re, load / Re being the discrete
outlet shear traction int 6 (1 - 2y)/Re v2 dy of Poiseuille flow."""
import numpy as np
from skfem import ElementTriP2, FacetBasis, LinearForm

from continuation import continuation
from solvers.newton import newton

from .branches import continuation_parameters
from .channel import steady_state
from .params import make_parameters
from .problem import ChannelProblem


def outlet_shear_load(ch, re):
    """The reduced-row vector of int (1/Re) 6 (1 - 2y) v2 dy over the outlet."""
    model, m = ch.model, ch.cmesh.mesh
    x_out = ch.cmesh.L + ch.cmesh.Ld
    fb = FacetBasis(m, ElementTriP2(), facets=m.facets_satisfying(lambda x: np.abs(x[0] - x_out) < 1e-9),
                    intorder=6)

    @LinearForm
    def shear(v, w):
        return 6 * (1 - 2 * w.x[1]) / re * v

    full = np.zeros(2 * model.nV)
    full[model.nV:] = shear.assemble(fb)
    out = np.zeros(model.n)
    out[:model.n_vel] = full[model.vel_free]
    return out


class ParallelOutflow(ChannelProblem):

    def __init__(self, channel, par):
        super().__init__(channel, par.replace(outlet="traction-free"), energy=False)
        self.load1 = outlet_shear_load(channel, 1.0)

    def residual(self, u, p):
        return super().residual(u, p) - self.load1 / p

    def dparam(self, u, p):
        return super().dparam(u, p) + self.load1 / p**2

    def second_derivative(self, u, p, du, dp):
        dJ, dRp = super().second_derivative(u, p, du, dp)
        return dJ, dRp - 2 * dp * self.load1 / p**3


def parallel_outflow_folds(channel, re0=201.0, re1=202.8):
    par = make_parameters(re=re0, outlet="traction-free")
    pb = ParallelOutflow(channel, par)
    U = newton(lambda x: pb.residual(x, re0), lambda x: pb.jacobian(x, re0), steady_state(channel, par).U).x
    b = continuation(pb, U, re0, continuation_parameters(re0, re1, 0.3))
    return sorted(s.param for s in b.folds)
