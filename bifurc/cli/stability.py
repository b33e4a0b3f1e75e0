"""`bifurc stability`: the leading eigenvalues of one steady state and the verdict."""
from __future__ import annotations

from ..params import ParameterError
from ..reporting import failure_names, note
from ..stability import DEFAULT_STRATEGY
from ..storage import write_json
from .options import (channel_from, check_eigen_args, eigen_args, keep_last_state, model_args,
                      parse_band, resolution_record)


def add_commands(sub):
    p = sub.add_parser("stability", help="leading eigenvalues of a steady state and the verdict")
    p.add_argument("--branch", help="upper, intermediate or lower (default: the first branch met "
                   "from low Re)")
    p.add_argument("--show", type=int, default=12, help="eigenvalues printed (default 12; all in --json)")
    p.add_argument("--hopf", action="store_true", help="locate the Hopf point of the complex pair "
                   "nearest the axis (Newton on the Hopf system in Re from this state) and give "
                   "its normal form: l1, criticality, the cycles' law (about six LUs more)")
    eigen_args(p)
    model_args(p)
    p.set_defaults(run=run_stability)


def run_stability(args):
    ch = channel_from(args)
    par = ch.par
    check_eigen_args(args)
    if args.branch not in (None, "upper", "intermediate", "lower"):
        raise ParameterError(f"branch must be one of upper, intermediate, lower (got {args.branch!r})")
    where = f"Re = {par.re:g}, c_lambda = {par.c_lambda:g}, p_e = {par.p_e:g}, mesh {ch.level}"
    with keep_last_state(ch, args), failure_names(
            f"steady state at {where}" + (f", {args.branch} branch" if args.branch else "")):
        st = ch.steady(branch=args.branch, log=note)
    label = st.branch
    record = {}
    w, n = parse_band(args.band)
    note(f"eigen solve: band 0 <= Im mu <= {w:g}, at least {args.nev} eigenvalues per shift "
         f"(strategy {DEFAULT_STRATEGY}), {ch.model.n} dofs ...")

    def saved():
        if not args.json:
            return "nothing was saved"
        write_json(args.json, {**st.to_json(), "eigenvalues": None, "eigen_solve": "failed"})
        return f"the steady state is saved in {args.json}"
    with failure_names(f"eigen solve at {where}, {label} branch (band {args.band}, nev {args.nev}, "
                       f"backend {args.backend})", saved):
        result = st.spectrum(nev=args.nev, band=(w, n), backend=args.backend)
    sp = result.solve
    note(f"eigen solve done: {len(sp.eigenvalues)} eigenvalues in {sp.seconds:.1f} s")
    verdict = "stable" if sp.stable else f"unstable ({sp.unstable_count} eigenvalues with Re mu > 0)"
    print(f"linear stability, {label} branch, Re = {par.re:g}, c_lambda = {par.c_lambda:g}, "
          f"mesh = {ch.level} ({ch.model.n} dofs), backend {sp.backend}")
    print(f"  band searched: {sp.band}")
    print(f"  {'Re mu':>12} {'Im mu':>12} {'residual':>10}  solved for")
    shown = sp.as_list(max(args.show, 0))
    for e in shown:
        print(f"  {e['real']:+12.6f} {e['imag']:+12.6f} {e['residual']:10.1e}  "
              f"{'1e-10 (in the strip)' if e['strict'] else 'the sign of Re mu (off the strip)'}")
    if len(sp.eigenvalues) > len(shown):
        print(f"  ... {len(sp.eigenvalues) - len(shown)} more (all of them in --json)")
    print(f"  verdict: {verdict}; eigen solve {sp.seconds:.1f} s")
    resolution = resolution_record(ch, "eigenvalues")
    if getattr(args, "check_resolution", False):
        with failure_names(f"--check-resolution of the eigenvalues at {where}", saved):
            check = result.check_resolution(log=note)
        resolution["check"] = check
        for row in check["eigenvalues"]:
            print(f"  resolution check on {check['rung']} ({check['dofs']} dofs): "
                  f"{row['mu'][0]:+.6f}{row['mu'][1]:+.6f}i -> {row['rung_mu'][0]:+.6f}"
                  f"{row['rung_mu'][1]:+.6f}i (d Re mu {row['d_real']:+.2e}, d Im mu {row['d_imag']:+.2e})")
    if getattr(args, "hopf", False):
        with failure_names(f"--hopf at {where}", saved):
            record["hopf"] = result.nearest_hopf(log=note)
        _print_nearest_hopf(record["hopf"])
    if args.json:
        write_json(args.json, {**result.to_json(), **record, "resolution": resolution})
    return 0


def _print_nearest_hopf(h):
    if "lost" in h:
        print(f"  nearest Hopf point: not located ({h['lost']})")
        return
    mu = h["from_eigenvalue"]
    text = (f"  nearest Hopf point (from {mu[0]:+.6f}{mu[1]:+.6f}i): Re = {h['re']:.6f}, "
            f"omega = {h['omega']:.6f}")
    if "l1" in h:
        text += (f"; l1 = {h['l1']:.6e} ({h['criticality']}), cycles Re - Re_0 = "
                 f"{h['law']:+.4g} A^2")
    else:
        text += f"; no normal form ({h.get('lyapunov_error')})"
    print(text)

