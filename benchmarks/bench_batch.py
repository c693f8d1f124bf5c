"""Batch benchmark: a workspace sweep of point-to-point CTC movements with solve_many.

Movements between random pairs of points in front of the body (horizontal
plane, 0.25-0.55 m from the shoulder), durations 0.4-1.2 s, constant (Table 1)
viscosity, solved serially, over a process pool and on a local Dask cluster.

    python benchmarks/bench_batch.py [--n 1200] [--backends serial process dask] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

import armtraj


def workspace(n, seed=0):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.25, 0.55, (n, 2))
    phi = rng.uniform(np.radians(30), np.radians(150), (n, 2))
    pts = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
    return pts[:, 0], pts[:, 1], rng.uniform(0.4, 1.2, n)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1200)
    ap.add_argument("--backends", nargs="*", default=["serial", "process", "dask"])
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    starts, ends, T = workspace(a.n)
    rows = []
    for backend in a.backends:
        t0 = time.perf_counter()
        res = armtraj.solve_many("ctc", starts, ends, T, viscosity="table", backend=backend, samples=2)
        wall = time.perf_counter() - t0
        conv = sum(r.converged for r in res)
        rows.append(dict(backend=backend, n=a.n, wall_s=wall, per_movement_ms=1e3 * wall / a.n, converged=conv,
                         cores=os.cpu_count()))
        print(f"{backend:8s} {a.n} movements in {wall:7.2f} s ({1e3 * wall / a.n:6.2f} ms each), "
              f"{conv} converged")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
