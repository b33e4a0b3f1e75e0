"""I/O of a branch file that keeps every state: bytes written and seconds per save against N.

A Hopf curve keeps every point's state x = (u, Re, omega) (bifurc.curves: the double-Hopf
Newton starts from interpolated ones).  On medium (57 935 dofs) x has 173 807 entries,
1.39 MB.  The branch file used to rewrite every stored state at each save, so save k wrote
k states: 280 MB at point 200, 28 GB over a 200-point curve.  Now (continuation.branch,
format 2) the states go to the append-only PATH.states and each save writes one.

This script grows a branch of N points of that size exactly as the engine does (one
add_point and one save a point, store_states "all", no tangents as in bifurc.curves) and
reports, for the saves at points 1, 10, 50, 100, 200: the bytes the save wrote (the growth of
PATH.states and the size of the rewritten .npz) and its seconds, as ratios to the first
save's.  Linear I/O means a constant cost per save.

    .venv/bin/python benchmarks/branch_io.py [--points 200] [--size 173807] [--dir DIR] [--json F]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from continuation import Branch  # noqa: E402

MEDIUM_HOPF_STATE = 3 * 57_935 + 2     # u, the Hopf system's (u, Re, omega) on medium


def grow(folder, points, size):
    path = os.path.join(folder, "curve.npz")
    rng = np.random.default_rng(0)
    b, rows = Branch(), []
    for i in range(points):
        x = rng.standard_normal(size)
        b.add_point(100.0 + i, {"re": 480.0 + 0.1 * i}, 1.0, 2, 1.0, state=x)
        b.resume = {"u": x, "p": 100.0 + i, "tangent_u": x, "tangent_p": 1.0, "next_ds": 1.0}
        before = os.path.getsize(path + ".states") if os.path.exists(path + ".states") else 0
        t0 = time.perf_counter()
        b.save(path)
        seconds = time.perf_counter() - t0
        appended = os.path.getsize(path + ".states") - before
        rows.append({"point": i + 1, "seconds": seconds,
                     "bytes_written": appended + os.path.getsize(path),
                     "npz_bytes": os.path.getsize(path), "states_bytes": os.path.getsize(path + ".states")})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--size", type=int, default=MEDIUM_HOPF_STATE)
    ap.add_argument("--dir", help="where to write the branch (default: a temporary folder)")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(dir=args.dir) as folder:
        rows = grow(folder, args.points, args.size)
    first = rows[0]
    shown = [r for r in rows if r["point"] in (1, 10, 50, 100, 200, args.points)]
    print(f"{args.points} points of {args.size} entries ({8 * args.size / 1e6:.2f} MB a state)")
    print(f"{'point':>6} {'written MB':>11} {'/ first':>8} {'npz kB':>8} {'seconds':>8} {'/ first':>8}")
    for r in shown:
        print(f"{r['point']:>6} {r['bytes_written'] / 1e6:>11.3f} {r['bytes_written'] / first['bytes_written']:>8.3f} "
              f"{r['npz_bytes'] / 1e3:>8.1f} {r['seconds']:>8.4f} {r['seconds'] / first['seconds']:>8.2f}")
    total = sum(r["bytes_written"] for r in rows)
    rewrite = sum(r["point"] for r in rows) * 8 * args.size     # what format 1 wrote
    print(f"in all {total / 1e6:.1f} MB written ({total / (8 * args.size * args.points):.3f} states a "
          f"point); rewriting every state at each save: {rewrite / 1e9:.1f} GB")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"points": args.points, "size": args.size, "rows": shown,
                       "total_bytes": total, "rewrite_bytes": rewrite}, f, indent=2)


if __name__ == "__main__":
    main()
