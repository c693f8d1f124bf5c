"""Benchmark of the torque-change solvers: wall time per solve for each method.

Runs point-to-point TC and CTC movements in both planes with each method,
``--repeat`` times each, and prints the median and the interquartile range,
plus the time of a cold start (a fresh interpreter importing armtraj and
solving one CTC movement). ``--json FILE`` writes the numbers.

    python benchmarks/bench_solve.py [--repeat 15] [--json out/bench.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time

import numpy as np

import armtraj

CASES = [
    ("tc", "horizontal", np.radians([20, 100]), np.radians([80, 40]), 0.5),
    ("tc", "sagittal", np.radians([10, 90]), np.radians([60, 60]), 0.8),
    ("ctc", "horizontal", np.radians([20, 100]), np.radians([80, 40]), 0.5),
    ("ctc", "sagittal", np.radians([10, 90]), np.radians([60, 60]), 0.8),
]
VISCOSITIES = {"tc": [None], "ctc": ["table", "gomi-osu"]}
METHODS = ["galerkin", "newton", "wada2001"]

COLD = (
    "import time; t0 = time.perf_counter(); import armtraj; t1 = time.perf_counter(); "
    "armtraj.solve('ctc', start=(-0.1, 0.35), end=(0.2, 0.45), duration=0.6); "
    "print(t1 - t0, time.perf_counter() - t0)"
)


def time_solve(kw, repeat):
    armtraj.solve(**kw)  # warm caches (basis matrices) as a sweep would
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = armtraj.solve(**kw)
        ts.append(time.perf_counter() - t0)
    return np.array(ts), r


def cold_start(runs=3):
    out = []
    for _ in range(runs):
        p = subprocess.run([sys.executable, "-c", COLD], capture_output=True, text=True, check=True)
        out.append([float(x) for x in p.stdout.split()])
    a = np.array(out)
    return dict(import_s=float(np.median(a[:, 0])), import_and_first_solve_s=float(np.median(a[:, 1])))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--json", help="write results to this file")
    a = ap.parse_args(argv)
    rows = []
    print(
        f"{'criterion':9s} {'plane':10s} {'viscosity':9s} {'method':9s} {'median ms':>10s} {'IQR ms':>14s} "
        f"{'K':>3s} {'iter':>4s} {'cost':>18s}"
    )
    for crit, plane, ths, thf, T in CASES:
        for visc in VISCOSITIES[crit]:
            for m in METHODS:
                kw = dict(
                    criterion=crit, start_angles=ths, end_angles=thf, duration=T, plane=plane, viscosity=visc, method=m
                )
                ts, r = time_solve(kw, a.repeat)
                q1, med, q3 = np.percentile(ts, [25, 50, 75]) * 1e3
                rows.append(
                    dict(
                        criterion=crit,
                        plane=plane,
                        viscosity=visc or "none",
                        method=m,
                        median_s=med / 1e3,
                        q1_s=q1 / 1e3,
                        q3_s=q3 / 1e3,
                        basis_size=r.basis_size,
                        iterations=r.iterations,
                        cost=r.cost,
                        ep_residual_rel=r.ep_residual_rel,
                    )
                )
                print(
                    f"{crit:9s} {plane:10s} {visc or 'none':9s} {m:9s} {med:10.2f} {q1:6.2f}-{q3:6.2f} "
                    f"{r.basis_size:3d} {r.iterations:4d} {r.cost:18.10f}"
                )
    cold = cold_start()
    print(
        f"cold start: import {cold['import_s']:.3f} s, "
        f"import + first CTC solve {cold['import_and_first_solve_s']:.3f} s"
    )
    if a.json:
        machine = dict(
            python=platform.python_version(),
            machine=platform.machine(),
            processor=platform.processor(),
            numpy=np.__version__,
        )
        with open(a.json, "w") as fh:
            json.dump(dict(machine=machine, solves=rows, cold_start=cold), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
