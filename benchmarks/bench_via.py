"""Benchmark of via-point planning: CTC through 5 and 20 via points, and via-time optimization.

A handwriting-like sequence of via points in front of the body (a loop
repeated three times), total duration 4 s, horizontal plane. Reports the
median wall time of a CTC solve at given times (constant and Gomi–Osu
viscosity; the default Euler–Poisson residual certificate and the cost
certificate) and of the via-time optimization: 35 iterations of the paper's
``wada2004`` update and a full ``optimal`` solve.

    python benchmarks/bench_via.py [--repeat 5] [--json out/bench_via.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import armtraj

COST = armtraj.SolverOptions(certificate="cost")


def sequence(n_via: int, T: float = 4.0):
    s = np.linspace(0, 1, n_via + 2)
    pts = np.stack([-0.12 + 0.24 * s + 0.04 * np.sin(6 * np.pi * s), 0.40 + 0.05 * np.cos(6 * np.pi * s)], -1)
    return pts[0], pts[-1], pts[1:-1], np.linspace(0, T, n_via + 2)[1:-1], T


def timed(fn, repeat):
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = []
    for n in (5, 20):
        start, end, via, tv, T = sequence(n)
        cases = [
            (
                "ctc given, table B",
                lambda: armtraj.solve_via("ctc", start, end, T, via, via_times=tv, viscosity="table"),
            ),
            (
                "ctc given, table B, cost cert.",
                lambda: armtraj.solve_via("ctc", start, end, T, via, via_times=tv, viscosity="table", options=COST),
            ),
            ("ctc given, Gomi-Osu", lambda: armtraj.solve_via("ctc", start, end, T, via, via_times=tv)),
            (
                "ctc given, Gomi-Osu, cost cert.",
                lambda: armtraj.solve_via("ctc", start, end, T, via, via_times=tv, options=COST),
            ),
            (
                "ctc wada2004 x35, table B",
                lambda: armtraj.solve_via(
                    "ctc",
                    start,
                    end,
                    T,
                    via,
                    via_times=tv,
                    times="wada2004",
                    viscosity="table",
                    throw=False,
                    time_options=armtraj.TimeOptions(max_iter=35, time_tol=1e-300),
                ),
            ),
            (
                "ctc optimal, table B",
                lambda: armtraj.solve_via("ctc", start, end, T, via, via_times=tv, times="optimal", viscosity="table"),
            ),
            (
                "ctc optimal, table B, cost cert.",
                lambda: armtraj.solve_via(
                    "ctc", start, end, T, via, via_times=tv, times="optimal", viscosity="table", options=COST
                ),
            ),
        ]
        for name, fn in cases:
            med, r = timed(fn, a.repeat if "given" in name else 1)
            rows.append(
                dict(
                    n_via=n,
                    case=name,
                    median_s=med,
                    cost=r.cost,
                    time_iterations=r.time_iterations,
                    basis_size=r.basis_size,
                    converged=r.converged,
                    status=r.status,
                )
            )
            print(
                f"{n:2d} via  {name:33s} {med * 1e3:9.1f} ms  cost {r.cost:.6g}  K {r.basis_size}  "
                f"time iterations {r.time_iterations}  {r.status}"
            )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
