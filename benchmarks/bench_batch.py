"""Batch benchmark: a workspace sweep of point-to-point CTC movements with solve_many.

Movements between random pairs of points in front of the body (horizontal
plane, 0.25-0.55 m from the shoulder), durations 0.4-1.2 s, constant (Table 1)
viscosity (and, with the cost certificate, the Gomi–Osu rule). Two ways:

* the cost certificate (``SolverOptions(certificate="cost")``): stacked, all
  movements through one Newton iteration together, in this process (and, for
  comparison, split over a process pool);
* the default Euler–Poisson residual certificate: one movement at a time,
  serially, over a process pool and on a local Dask cluster (``--n-residual``
  movements, fewer, as these take about 15 ms each).

    python benchmarks/bench_batch.py [--n 1200] [--n-residual 240] [--backends serial process dask]
                                     [--repeat 3] [--json FILE]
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


def run(n, certificate, backend, repeat, viscosity="table"):
    starts, ends, T = workspace(n)
    opts = armtraj.SolverOptions(certificate=certificate)
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = armtraj.solve_many("ctc", starts, ends, T, viscosity=viscosity, backend=backend, samples=2, options=opts)
        walls.append(time.perf_counter() - t0)
    wall = float(np.median(walls))
    conv = sum(r.converged for r in res)
    K = np.bincount([r.basis_size for r in res])
    row = dict(
        certificate=certificate,
        viscosity=viscosity,
        backend=backend,
        n=n,
        wall_s=wall,
        min_wall_s=float(min(walls)),
        per_movement_ms=1e3 * wall / n,
        converged=conv,
        cores=os.cpu_count(),
        basis_sizes={int(k): int(c) for k, c in enumerate(K) if c},
    )
    print(
        f"{certificate:8s} {viscosity:8s} {backend:8s} {n:5d} movements in {wall:7.3f} s (median of {repeat}; "
        f"{1e3 * wall / n:6.3f} ms each), {conv} converged, K used {row['basis_sizes']}"
    )
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1200)
    ap.add_argument("--n-residual", type=int, default=240, help="movements with the residual certificate (0: none)")
    ap.add_argument("--backends", nargs="*", default=["serial", "process", "dask"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = []
    for backend in a.backends:
        if backend != "dask":
            rows.append(run(a.n, "cost", backend, a.repeat))
    if "serial" in a.backends:
        rows.append(run(a.n, "cost", "serial", 1, viscosity="gomi-osu"))
    for backend in a.backends if a.n_residual > 0 else ():  # --n-residual 0: the cost certificate only
        rows.append(run(a.n_residual, "residual", backend, 1))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
