"""Via-point extraction of LASA GShape (2 mm, max), as ``armtraj extract --lasa GShape`` runs it.

The first extraction of this process (it pays the low-pass filter's SciPy import and loading the
compiled kernels, as a fresh ``armtraj extract`` does), then ``--repeat`` more: their median,
spread and best, the solves, and the search's Newton iterations and viscosity updates per trial.
The issue's target is 1 s.

    python benchmarks/bench_extract.py [--shape GShape] [--repeat 5] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from armtraj.analysis import datasets
from armtraj.analysis import extract as ex
from armtraj.analysis import handwriting as hw

TARGET_S = 1.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shape", default="GShape")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rec = datasets.load_lasa(a.shape, 0)
    xy = hw.place_in_workspace(rec.xy)[0]  # the command's default placement
    t0 = time.perf_counter()
    first = ex.extract_via_points(rec.t, xy, 0.002)
    first_s = time.perf_counter() - t0

    trials = []  # (Newton iterations, viscosity updates) of every search solve
    real = ex.regenerate

    def counting(*args, **kw):
        r, hand = real(*args, **kw)
        trials.append((r.iterations, r.viscosity_iterations))
        return r, hand

    ex.regenerate = counting
    try:
        times = []
        for _ in range(a.repeat):
            trials.clear()
            t0 = time.perf_counter()
            r = ex.extract_via_points(rec.t, xy, 0.002)
            times.append(time.perf_counter() - t0)
    finally:
        ex.regenerate = real
    ts = np.array(times)
    its = np.array(trials[:-1], float)  # the search's, without the final certified regeneration
    row = dict(
        shape=a.shape,
        via_count=r.count,
        solves=r.solves,
        max_error_mm=r.max_error * 1e3,
        first_s=first_s,
        median_s=float(np.median(ts)),
        q25_s=float(np.percentile(ts, 25)),
        q75_s=float(np.percentile(ts, 75)),
        best_s=float(ts.min()),
        newton_per_trial=float(its[:, 0].mean()),
        viscosity_updates_per_trial=float(its[:, 1].mean()),
        same_as_first=bool(np.array_equal(first.via_index, r.via_index)),
    )
    print(
        f"{a.shape}: {r.count} via points, {r.solves} solves, max error {row['max_error_mm']:.3f} mm; "
        f"per search trial {row['newton_per_trial']:.2f} Newton iterations, "
        f"{row['viscosity_updates_per_trial']:.2f} viscosity updates"
    )
    print(f"  first extraction of the process (filter import, kernel loads): {first_s:.2f} s")
    print(
        f"  then (n = {a.repeat}): median {row['median_s']:.3f} s "
        f"(IQR {row['q25_s']:.3f}-{row['q75_s']:.3f}), best {row['best_s']:.3f} s; "
        f"target {TARGET_S:g} s: {'met' if row['median_s'] <= TARGET_S else 'not met'}"
    )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(row, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
