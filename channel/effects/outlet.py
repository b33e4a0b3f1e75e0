"""The outlet condition (docs/MODEL.md).  The symmetric-stress form's natural condition is
sigma n = 0 ("traction-free": nothing to add).  The "parallel" outlet adds
-(1/Re) int ((grad u)^T n) . v ds at x = L + Ld, which turns it into
(-p I + (1/Re) grad u) n = 0, the natural condition of the Laplacian form, satisfied by
every Poiseuille flow with zero outlet pressure.  Section C never moves: K_out is constant."""
import numpy as np
import scipy.sparse as sp
from skfem import BilinearForm, ElementTriP2, FacetBasis, asm

from ..parameters import OUTLETS
from . import Effect


def parallel_outlet(par):
    if par.outlet not in OUTLETS:
        raise ValueError(f"outlet must be one of {', '.join(OUTLETS)} (got {par.outlet!r})")
    return par.outlet == "parallel"


class Outlet(Effect):
    name = "outlet"
    parameters = ("re",)

    def add_blocks(self, layout):
        """K_out: rows v1 get du1/dx, rows v2 get du1/dy (n = e_x), full (2 nV x 2 nV) and on
        the reduced pattern (-K_out per unit 1/Re)."""
        cm = layout.cmesh
        m, x_out = cm.mesh, cm.L + cm.Ld
        facets = m.facets_satisfying(lambda x: np.abs(x[0] - x_out) < 1e-9)
        fb = FacetBasis(m, ElementTriP2(), facets=facets, intorder=4)
        Kx = asm(BilinearForm(lambda u, v, w: u.grad[0] * v), fb)
        Ky = asm(BilinearForm(lambda u, v, w: u.grad[1] * v), fb)
        Z = sp.csr_matrix((layout.nV, layout.nV))
        self.full = sp.bmat([[Kx, Z], [Ky, Z]], format="csr")        # rows (v1, v2), cols (u1, u2)
        self.reduced = (layout.Prow_v @ self.full).tocsr()
        self.layout = layout

    def _data(self):
        if not hasattr(self, "_pattern_data"):
            ko = (self.reduced @ self.layout.Pcol_v).tocoo()
            self._pattern_data = np.zeros(self.layout.scatter.nnz)
            np.add.at(self._pattern_data, self.layout.scatter.position(ko.row, ko.col), -ko.data)
        return self._pattern_data

    def residual(self, ev):
        return -(self.reduced @ ev.u.ravel()) / ev.par.re if parallel_outlet(ev.par) else None

    def jacobian(self, ev, blocks):
        return self._data() / ev.par.re if parallel_outlet(ev.par) else None

    def dparam(self, ev, name):
        if name == "re" and parallel_outlet(ev.par):
            return (self.reduced @ ev.u.ravel()) / ev.par.re ** 2
        return None

    def full_momentum(self, ev):
        """The term at every velocity node (Dirichlet ones included), (2 nV)."""
        return -(self.full @ ev.u.ravel()) / ev.par.re if parallel_outlet(ev.par) else 0.0

    def work(self, u, par):
        """Its rate of work on the flow, (1/Re) int ((grad u)^T n) . u ds (0 for parallel
        outflow and for the traction-free outlet)."""
        return float(u.ravel() @ (self.full @ u.ravel())) / par.re if parallel_outlet(par) else 0.0
