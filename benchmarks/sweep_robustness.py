"""Robustness sweep of the torque-change solvers across the workspace.

Random point-to-point movements with both postures inside the human range
(elbow 20-160 deg), durations 0.25-2 s, constant viscosity 0-5x Table 1 (0 is
the literal torque-change criterion) plus a share solved with the Gomi-Osu
rule, in both planes. Every solve must either converge with a certificate
below ``ep_tol`` or say that it did not; the summary counts both and gives
the worst certificate. With ``--certificate cost`` the solves use the cost
certificate, and each converged one is compared with the residual-certified
solve of the same movement (the worst relative cost difference is reported).

    python benchmarks/sweep_robustness.py --n 500 [--certificate cost] --json out/sweep.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import armtraj


def movements(n: int, seed: int = 0):
    """Yield dicts of solve() keyword arguments for n random movements."""
    rng = np.random.default_rng(seed)
    table = armtraj.Arm().B
    for k in range(n):
        plane = "horizontal" if k % 2 == 0 else "sagittal"
        lo, hi = (-30.0, 120.0) if plane == "horizontal" else (-20.0, 130.0)
        ths = np.radians([rng.uniform(lo, hi), rng.uniform(20, 160)])
        thf = np.radians([rng.uniform(lo, hi), rng.uniform(20, 160)])
        while np.max(np.abs(thf - ths)) < np.radians(10):  # a movement, not a twitch
            thf = np.radians([rng.uniform(lo, hi), rng.uniform(20, 160)])
        T = float(rng.uniform(0.25, 2.0))
        if k % 5 == 4:
            crit, visc, factor = "ctc", "gomi-osu", None
        else:
            factor = float(rng.uniform(0.0, 5.0)) if k % 5 else 0.0
            crit, visc = ("tc", None) if factor == 0.0 else ("ctc", factor * table)
        yield dict(criterion=crit, start_angles=ths, end_angles=thf, duration=T, plane=plane, viscosity=visc), factor


def run(
    n: int = 500, seed: int = 0, method: str = "galerkin", progress: bool = False, certificate: str = "residual"
) -> dict:
    """Solve the sweep; return a summary dict and per-movement rows."""
    opts = armtraj.SolverOptions(certificate=certificate)
    rows = []
    it = movements(n, seed)
    if progress:
        try:
            from tqdm import tqdm

            it = tqdm(it, total=n, desc="sweep")
        except ImportError:
            pass
    for kw, factor in it:
        t0 = time.perf_counter()
        r = armtraj.solve(method=method, throw=False, samples=2, options=opts, **kw)
        elapsed = time.perf_counter() - t0
        extra = {}
        if certificate == "cost":
            ref = armtraj.solve(method=method, throw=False, samples=2, **kw)
            extra = dict(
                cost_change=r.cost_change,
                reference_converged=ref.converged,
                cost_rel_diff=abs(r.cost - ref.cost) / ref.cost if (ref.converged and r.converged) else None,
            )
        rows.append(
            dict(
                plane=kw["plane"],
                criterion=r.criterion,
                duration=kw["duration"],
                start_deg=np.degrees(kw["start_angles"]).round(3).tolist(),
                end_deg=np.degrees(kw["end_angles"]).round(3).tolist(),
                viscosity_factor=factor,
                converged=r.converged,
                status=r.status,
                ep_residual_rel=r.ep_residual_rel,
                ep_residual_max=r.ep_residual_max,
                basis_size=r.basis_size,
                iterations=r.iterations,
                time_s=elapsed,
                **extra,
            )
        )
    conv = [r for r in rows if r["converged"]]
    summary = dict(
        n=len(rows),
        converged=len(conv),
        failed=len(rows) - len(conv),
        method=method,
        certificate=certificate,
        failures=[r for r in rows if not r["converged"]],
        worst_ep_residual_rel=max(
            (r["ep_residual_rel"] for r in conv if r["ep_residual_rel"] is not None), default=None
        ),
        worst_ep_residual_max=max(
            (r["ep_residual_max"] for r in conv if r["ep_residual_max"] is not None), default=None
        ),
        median_time_s=float(np.median([r["time_s"] for r in rows])),
        max_time_s=float(np.max([r["time_s"] for r in rows])),
        basis_sizes={str(k): sum(r["basis_size"] == k for r in rows) for k in sorted({r["basis_size"] for r in rows})},
    )
    if certificate == "cost":
        diffs = [r["cost_rel_diff"] for r in conv if r["cost_rel_diff"] is not None]
        summary["worst_cost_rel_diff"] = max(diffs, default=None)
        summary["compared"] = len(diffs)
    return dict(summary=summary, rows=rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="number of movements (default 500)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", default="galerkin", choices=["galerkin", "newton", "wada2001"])
    ap.add_argument("--certificate", default="residual", choices=["residual", "cost"])
    ap.add_argument("--json", help="write the summary and every row to this file")
    a = ap.parse_args(argv)
    out = run(a.n, a.seed, a.method, progress=True, certificate=a.certificate)
    s = out["summary"]
    print(
        f"{s['converged']}/{s['n']} converged ({s['failed']} reported failures), method {s['method']}, "
        f"certificate {s['certificate']}"
    )
    if a.certificate == "cost":
        print(
            f"worst relative cost difference to the residual-certified solve: {s['worst_cost_rel_diff']:.3g} "
            f"({s['compared']} compared)"
        )
    else:
        print(
            f"worst certificate of the converged: relative {s['worst_ep_residual_rel']:.3g}, "
            f"|E|max {s['worst_ep_residual_max']:.3g}"
        )
    print(f"time per solve: median {s['median_time_s'] * 1e3:.1f} ms, max {s['max_time_s'] * 1e3:.1f} ms")
    print(f"basis sizes used: {s['basis_sizes']}")
    for f in s["failures"][:10]:
        print(
            f"  failed: {f['plane']} {f['criterion']} T={f['duration']:.3f} {f['start_deg']}->{f['end_deg']} "
            f"B x{f['viscosity_factor']}: {f['status']} ({f.get('cost_change') or f['ep_residual_rel']})"
        )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
