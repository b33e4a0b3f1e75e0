"""Our continuation engine before/after issue 14 and its peers, side by side (one thread).

Bratu u'' + lam e^u = 0 (1-D, N interior points, h = 1/(N+1)) and Laplace(u) + lam e^u = 0
(2-D, m x m interior grid of the unit square), second-order finite differences, Dirichlet
u = 0; analytic sparse Jacobian, SuperLU (COLAMD) for every engine. Each engine starts at
lam = 0.1, u = 0, passes the fold and stops where max(u) = 3 (u_max = 2.5 in 2-D).

  ours-before   continuation/ at git HEAD (extract it first:
                git -C /work/main archive HEAD | tar -x -C /tmp/before-engine)
  ours-after    continuation/ of this tree (chord corrector on J, BEM bordering)
  pacopy-style  pacopy's Euler-Newton scheme re-implemented here (LOCA-style: two solves
                with one LU of J per Newton iteration, LU kept for the tangent at the same
                point, pacopy's step-size rule and angle test; no fold location, no end
                location: it reports its largest lam)
  bice          bice 0.4.6 PseudoArclengthContinuation (spsolve of the bordered matrix per
                Newton iteration, FD dR/dlam), 20 eigenvalues per step, folds located by its
                bisection on the eigenvalue (always_locate_bifurcations); ds and ds_max
                scaled by sqrt(n) (bice's Euclidean norm against our RMS norm)

Fold error: against the fold of the same discrete problem from the standard extended
system (R = 0, J phi = 0, l.phi = 1) solved by Newton to rounding (independent of all of the
above). "ratio" = wall time / ours-after's in the same run.

Channel (c_lambda = 1600, Re 190 -> 215, bifurc.branches.trace_branch settings), both
engines on the SAME model code in one process: LU per accepted step, LU to refine a fold,
wall time and LU equivalents (wall / one numeric PARDISO factorisation of J there).

    python3 benchmarks/peers.py bratu [--no-bice]
    python3 benchmarks/peers.py channel coarse|fine
"""
import os

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_v] = "1"

import importlib.util  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
BEFORE = os.environ.get("BEFORE_ENGINE", "/tmp/before-engine")


def load_before():
    """The engine at git HEAD as the package `continuation_before`."""
    init = os.path.join(BEFORE, "continuation", "__init__.py")
    if not os.path.exists(init):
        raise SystemExit(f"no {init}: git -C {ROOT} archive HEAD | tar -x -C {BEFORE}")
    spec = importlib.util.spec_from_file_location("continuation_before", init,
                                                  submodule_search_locations=[os.path.dirname(init)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["continuation_before"] = module
    spec.loader.exec_module(module)
    return module


class Counter:
    def __init__(self):
        self.factorizations = self.solves = 0

    def factorize(self, A):
        self.factorizations += 1
        lu = spla.splu(sp.csc_matrix(A), permc_spec="COLAMD")
        counter = self

        class Solver:
            def solve(self, b, transpose=False):
                counter.solves += 1
                return lu.solve(np.asarray(b, dtype=float), trans="T" if transpose else "N")
        return Solver()


class Bratu:
    """The discrete Bratu problem, 1-D (dim=1, N points) or 2-D (dim=2, N x N grid), each
    equation multiplied by h^2 (same solutions; residual entries O(1), so that one newton_tol
    = 1e-10 is above rounding for every N)."""

    def __init__(self, N, dim):
        self.h2 = (1.0 / (N + 1)) ** 2
        T = sp.diags([np.ones(N - 1), -2 * np.ones(N), np.ones(N - 1)], [-1, 0, 1])
        if dim == 1:
            self.L = T.tocsr()
        else:
            I = sp.identity(N)
            self.L = (sp.kron(T, I) + sp.kron(I, T)).tocsr()
        self.n = self.L.shape[0]
        self.counter = Counter()

    def residual(self, u, lam):
        return self.L @ u + self.h2 * lam * np.exp(u)

    def jacobian(self, u, lam):
        return (self.L + sp.diags(self.h2 * lam * np.exp(u))).tocsr()

    def dparam(self, u, lam):
        return self.h2 * np.exp(u)

    def second_derivative(self, u, lam, du, dlam):
        e = self.h2 * np.exp(u)
        return sp.diags(e * (lam * du + dlam)).tocsr(), e * du

    def observables(self, u, lam):
        return {"u_max": float(np.max(u))}

    def factorize(self, A):
        return self.counter.factorize(A)


def reference_fold(problem, u, lam):
    """Fold of the discrete problem from the extended system R = 0, J phi = 0, l.phi = 1
    (unknowns u, phi, lam), Newton with sparse LU to rounding."""
    n = problem.n
    J = problem.jacobian(u, lam)
    phi = spla.spsolve(J.tocsc() + 1e-8 * sp.identity(n, format="csc"), np.ones(n))
    phi /= np.max(np.abs(phi))
    ell = phi.copy()
    for _ in range(30):
        e = problem.h2 * np.exp(u)
        J = problem.jacobian(u, lam)
        F = np.concatenate([problem.residual(u, lam), J @ phi, [ell @ phi - 1.0]])
        K = sp.bmat([[J, None, e[:, None]],
                     [sp.diags(lam * e * phi), J, (e * phi)[:, None]],
                     [None, ell[None, :], None]], format="csc")
        d = spla.spsolve(K, -F)
        u, phi, lam = u + d[:n], phi + d[n:2 * n], lam + d[-1]
        if np.max(np.abs(d)) < 1e-15 * max(1.0, np.max(np.abs(u))):
            break
    return lam


def run_ours(module, problem, u_max, extra=None):
    prm = dict(ds=0.1, ds_max=1.0, newton_tol=1e-10, max_steps=500,
               observable_bounds={"u_max": (-1.0, u_max)})
    prm.update(extra or {})
    t = time.perf_counter()
    b = module.continuation(problem, np.zeros(problem.n), 0.1, module.ContinuationParameters(**prm))
    wall = time.perf_counter() - t
    s = b.statistics
    fold = b.folds[0].param if b.folds else float("nan")
    return dict(steps=s["accepted_steps"], rejected=s["rejected_steps"], stop=b.stop_reason,
                factorizations=problem.counter.factorizations, solves=problem.counter.solves,
                fact_steps=s["factorizations_steps"], fact_events=s["factorizations_events"],
                fact_folds=s["factorizations_folds"], wall=wall, fold=fold,
                end=b.observable("u_max")[-1])


def run_pacopy_style(problem, u_max, tol=1e-10, ds=0.1, ds_max=1.0, max_newton=5,
                     aggressiveness=2.0, cos_alpha_min=0.9, theta=1.0):
    """pacopy.euler_newton's scheme (see its source): tangent predictor, Newton corrector
    solving the bordered system by two solves with J (plain block elimination), one LU of J
    per (u, lam) kept for the tangent there, ds *= 1 + a ((kmax - k) / (kmax - 1))^2."""
    n, counter = problem.n, problem.counter
    inner = lambda a, b: float(a @ b) / n
    cache = {}

    def solve(u, lam, rhs):
        key = (u.tobytes(), lam)
        if key not in cache:
            cache.clear()
            cache[key] = counter.factorize(problem.jacobian(u, lam))
        return cache[key].solve(rhs)
    t0 = time.perf_counter()
    u, lam = np.zeros(n), 0.1
    for _ in range(10):                                   # Newton at fixed lam
        r = problem.residual(u, lam)
        if np.linalg.norm(r) < tol:
            break
        u = u + solve(u, lam, -r)
    du = solve(u, lam, -problem.dparam(u, lam))
    dl = 1.0
    nrm = math.sqrt(theta**2 * inner(du, du) + dl**2)
    du, dl = du / nrm, dl / nrm
    steps = rejected = 0
    lam_max = lam
    while np.max(u) < u_max and steps < 500:
        u1, l1 = u + ds * du, lam + ds * dl
        k, ok = 0, False
        while True:
            r = problem.residual(u1, l1)
            q = theta**2 * inner(u1 - u, du) + (l1 - lam) * dl - ds
            if np.linalg.norm(r)**2 + q**2 < tol**2:
                ok = True
                break
            if k >= max_newton:
                break
            z1 = solve(u1, l1, -r)
            z2 = solve(u1, l1, -problem.dparam(u1, l1))
            dlam = -(q + theta**2 * inner(du, z1)) / (dl + theta**2 * inner(du, z2))
            u1, l1, k = u1 + z1 + dlam * z2, l1 + dlam, k + 1
        if not ok:
            ds *= 0.5
            rejected += 1
            continue
        v = solve(u1, l1, -problem.dparam(u1, l1))        # tangent from the kept LU
        s = 1.0 if theta**2 * inner(v, u1 - u) + (l1 - lam) > 0 else -1.0
        nv, nl = s * v, s
        cos = (inner(du, nv) + dl * nl) / math.sqrt(inner(du, du) + dl**2) / math.sqrt(inner(nv, nv) + nl**2)
        if cos < cos_alpha_min:
            ds *= 0.5
            rejected += 1
            continue
        nrm = math.sqrt(theta**2 * inner(nv, nv) + nl**2)
        u, lam, du, dl = u1, l1, nv / nrm, nl / nrm
        lam_max = max(lam_max, lam)
        steps += 1
        ds = min(ds_max, ds * (1 + aggressiveness * ((max_newton - k) / (max_newton - 1))**2))
    return dict(steps=steps, rejected=rejected, factorizations=counter.factorizations,
                solves=counter.solves, wall=time.perf_counter() - t0, fold=lam_max,
                end=float(np.max(u)), note="fold not located: largest lam on the branch")


def run_bice(problem, u_max):
    """bice 0.4.6 with its defaults except ds, ds_max and tolerances matched to ours."""
    from bice import Equation, Problem
    from bice.continuation import PseudoArclengthContinuation
    counts = {"spsolve": 0, "eigs": 0}
    spsolve, eigs = spla.spsolve, spla.eigs

    def counted_spsolve(*a, **k):
        counts["spsolve"] += 1
        return spsolve(*a, **k)

    def counted_eigs(*a, **k):
        counts["eigs"] += 1          # shift-invert: one LU inside
        return eigs(*a, **k)
    spla.spsolve, spla.eigs = counted_spsolve, counted_eigs

    class BratuEquation(Equation):
        def __init__(self):
            super().__init__(shape=(problem.n,))
            self.u = np.zeros(problem.n)
            self.lam = 0.1

        def rhs(self, u):
            return problem.residual(u, self.lam)

        def jacobian(self, u):
            return problem.jacobian(u, self.lam)

        def mass_matrix(self):
            return sp.identity(problem.n, format="csr")

    class BratuProblem(Problem):
        def __init__(self):
            super().__init__()
            equation = BratuEquation()
            self.add_equation(equation)
            self.continuation_parameter = (equation, "lam")
            # bice measures steps in the Euclidean norm of (u, lam); ours in the RMS norm
            # of u: the same steps are sqrt(n) times longer in bice's units
            self.continuation_stepper = PseudoArclengthContinuation(ds=0.1 * math.sqrt(problem.n))
            self.continuation_stepper.ds_max = 1.0 * math.sqrt(problem.n)
            self.continuation_stepper.convergence_tolerance = 1e-10
            self.settings.always_locate_bifurcations = True
            self.settings.neigs = 20
            self.settings.verbose = False
    try:
        t0 = time.perf_counter()
        pb = BratuProblem()
        pb.newton_solve()
        steps = 0
        while np.max(pb.u) < u_max and steps < 500:
            pb.continuation_step()
            steps += 1
        wall = time.perf_counter() - t0
        folds = [s.p for s in pb.bifurcation_diagram.active_branch.bifurcations()]
        fold = folds[0] if folds else float("nan")
    finally:
        spla.spsolve, spla.eigs = spsolve, eigs
    return dict(steps=steps, factorizations=counts["spsolve"] + counts["eigs"],
                solves=counts["spsolve"] + counts["eigs"], eigen_solves=counts["eigs"],
                wall=wall, fold=fold, end=float(np.max(pb.u)))


def bratu(with_bice=True):
    import continuation as after
    before = load_before()
    rows = []
    for name, N, dim, u_max in (("1-D N=400", 400, 1, 3.0), ("1-D N=4000", 4000, 1, 3.0),
                                ("2-D 100x100", 100, 2, 2.5)):
        results = {}
        results["ours-before"] = run_ours(before, Bratu(N, dim), u_max)
        results["ours-after"] = run_ours(after, Bratu(N, dim), u_max)
        results["pacopy-style"] = run_pacopy_style(Bratu(N, dim), u_max)
        if with_bice:
            results["bice"] = run_bice(Bratu(N, dim), u_max)
        pb = Bratu(N, dim)
        b = after.continuation(pb, np.zeros(pb.n), 0.1, after.ContinuationParameters(
            ds=0.1, ds_max=1.0, newton_tol=1e-12, observable_bounds={"u_max": (-1.0, u_max)},
            store_states="special"))
        fold_state = b.folds[0].state
        lam_ref = reference_fold(pb, fold_state, b.folds[0].param)
        for engine, r in results.items():
            r["fold_error"] = abs(r["fold"] - lam_ref) if np.isfinite(r["fold"]) else float("nan")
            r["ratio"] = r["wall"] / results["ours-after"]["wall"]
            r["fact_per_step"] = r["factorizations"] / max(r["steps"], 1)
            rows.append(dict(problem=name, engine=engine, **r))
            print(json.dumps(rows[-1]), flush=True)
        print(f"# {name}: reference fold {lam_ref:.15f}", flush=True)
    return rows


def channel(level):
    """Before and after engines on the channel, same model code, one process."""
    import continuation as after
    from bifurc.branches import continuation_parameters, trace_branch
    from bifurc import Channel
    from bifurc.params import make_parameters
    from bifurc.problem import ChannelProblem
    from solvers import linear
    before = load_before()
    ch = Channel(level)
    par = make_parameters(re=190.0, c_lambda=1600.0)
    start = ch.with_parameters(par).steady()
    J = ch.model.jacobian(start.U, None, start.par)
    linear.factorize(J)
    t = time.perf_counter()
    for _ in range(3):
        linear.factorize(J)
    lu = (time.perf_counter() - t) / 3
    out = {"level": level, "dofs": int(ch.model.n), "lu_numeric_s": lu}
    prm = continuation_parameters(190.0, 215.0, 0.5)
    known = set(before.ContinuationParameters.__dataclass_fields__)
    for name in ("before", "after"):
        t = time.perf_counter()
        if name == "after":
            b = trace_branch(ch, par, 190.0, 215.0, ds=0.5)
        else:
            d = {k: v for k, v in prm.to_dict().items() if k in known}
            d["observable_bounds"] = {}
            b = before.continuation(ChannelProblem(ch, start.par), start.U, 190.0,
                                    before.ContinuationParameters(**d))
        wall = time.perf_counter() - t
        s = b.statistics
        out[name] = dict(steps=s["accepted_steps"], rejected=s["rejected_steps"],
                         factorizations=s["factorizations"],
                         lu_per_step=s["factorizations_steps"] / s["accepted_steps"],
                         lu_per_step_total=s["factorizations"] / s["accepted_steps"],
                         lu_events=s["factorizations_events"],
                         lu_per_fold=[f.data.get("factorizations") for f in b.folds],
                         folds=[(f.param, f.observables.get("y_min")) for f in b.folds],
                         solves=s.get("solves"), wall=wall, lu_equivalents=wall / lu)
        print(json.dumps({name: out[name]}), flush=True)
    fb, fa = out["before"]["folds"], out["after"]["folds"]
    out["fold_rel_diff"] = [max(abs(a[0] - b_[0]) / abs(b_[0]), abs(a[1] - b_[1]) / abs(b_[1]))
                            for a, b_ in zip(fa, fb)]
    print(json.dumps({"level": level, "dofs": out["dofs"], "lu_numeric_s": lu,
                      "fold_rel_diff": out["fold_rel_diff"]}), flush=True)
    return out


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "bratu"
    if what == "bratu":
        bratu(with_bice="--no-bice" not in sys.argv)
    elif what == "channel":
        channel(sys.argv[2] if len(sys.argv) > 2 else "coarse")
    else:
        raise SystemExit(__doc__)
