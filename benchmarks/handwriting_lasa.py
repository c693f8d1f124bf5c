"""The handwriting experiment of Wada & Kawato (2004) on LASA shapes, with timings.

For each shape: extraction (tolerance 2 mm, max), then 15 random via-time sets
optimized by the paper's iteration (35 iterations), Err_a, Err_b, Err_c, the
via times' spread, and the wall time of each part.

    python benchmarks/handwriting_lasa.py [--shapes GShape Angle ...] [--sets 15] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from armtraj.analysis import datasets
from armtraj.analysis import handwriting as hw
from armtraj.analysis.recordings import Recording

DEFAULT_SHAPES = ["GShape", "Angle", "Sshape", "CShape", "JShape"]


def run_shape(shape: str, sets: int, seed: int = 0, tolerance: float = 0.002):
    rec = datasets.load_lasa(shape, 0)
    p, scale, offset = hw.place_in_workspace(rec.xy)
    t, pp = hw.prepare_recording(Recording("LASA", shape, rec.t, p))
    t0 = time.perf_counter()
    res = hw.handwriting_experiment(t, pp, name=shape, tolerance=tolerance, n_sets=sets, seed=seed)
    return res, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="*", default=DEFAULT_SHAPES)
    ap.add_argument("--sets", type=int, default=15)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = []
    print(
        f"{'shape':10s} {'T s':>6s} {'via':>4s} {'Err_a mm':>9s} {'Err_b mm':>9s} {'Err_c mm':>9s} "
        f"{'extract s':>9s} {'total s':>8s}  order"
    )
    for shape in a.shapes:
        res, wall = run_shape(shape, a.sets)
        ok = res.err_a <= res.err_b < res.err_c
        rows.append(
            dict(
                shape=shape,
                duration=float(res.t[-1]),
                via_count=res.via_count,
                err_a=res.err_a,
                err_b=res.err_b,
                err_c=res.err_c,
                extraction_s=res.extraction.time_s,
                extraction_solves=res.extraction.solves,
                within_tolerance=res.extraction.within_tolerance,
                total_s=wall,
                order_holds=ok,
                via_times_sd_max=float(res.via_times_sd.max()),
                converged_sets=int(sum(res.converged_b)),
            )
        )
        print(
            f"{shape:10s} {res.t[-1]:6.2f} {res.via_count:4d} {res.err_a * 1e3:9.3f} {res.err_b * 1e3:9.3f} "
            f"{res.err_c * 1e3:9.3f} {res.extraction.time_s:9.1f} {wall:8.1f}  {'a<=b<c' if ok else 'NO'}"
        )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
