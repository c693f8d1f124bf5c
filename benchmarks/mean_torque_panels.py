"""The panel rule of the mean |τ| (Gomi–Osu), measured against 1,024 panels.

Certified commanded-torque-change movements with random postures, both planes and durations of
0.15-6 s (basis sizes 16-80) are solved once; the mean |τᵢ| of each is then evaluated with the
rule (:func:`armtraj._model.viscosity.panel_count`: K + 16 panels, at least 16), with the 64
panels used before it, and with 1,024 (the reference). Prints, per basis size, the largest
relative error of each, and how often the rule is worse than 64 panels by more than 1e-14.

    python benchmarks/mean_torque_panels.py [--n 150]
"""

from __future__ import annotations

import argparse

import numpy as np

import armtraj
from armtraj._model import viscosity as V


def mean_with(traj, panels):
    t, half = V.panel_times(traj.breakpoints, panels)
    tau = traj.torque(t.ravel(), B=np.zeros((2, 2))).reshape(t.shape + (2,))
    f = np.moveaxis(tau, -1, 0)
    return V.abs_integrals(f, np.broadcast_to(half, f.shape[:2])) / traj.duration


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150, help="movements (default 150)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(7)
    rows = []
    for i in range(args.n):
        ths, thf = rng.uniform([-0.5, 0.2], [2.0, 2.8]), rng.uniform([-0.5, 0.2], [2.0, 2.8])
        T = float(rng.choice([0.15, 0.3, 0.5, 0.8, 1.2, 2.0, 3.0, 6.0]))
        r = armtraj.solve(
            "ctc",
            start_angles=ths,
            end_angles=thf,
            duration=T,
            plane="sagittal" if i % 2 else "horizontal",
            throw=False,
        )
        ref = mean_with(r.trajectory, 1024)
        rule = V.mean_abs_torque(r.trajectory)
        old = mean_with(r.trajectory, 64)
        rows.append((r.basis_size, np.max(np.abs(rule - ref) / ref), np.max(np.abs(old - ref) / ref)))
    K = np.array([k for k, _, _ in rows])
    e_rule, e_old = np.array([e for _, e, _ in rows]), np.array([e for _, _, e in rows])
    print(f"{'K':>4} {'n':>4} {'panels':>6} {'rule: max rel. error':>21} {'64 panels':>10}")
    for k in sorted(set(K)):
        sel = K == k
        print(f"{k:4d} {sel.sum():4d} {V.panel_count(k):6d} {e_rule[sel].max():21.1e} {e_old[sel].max():10.1e}")
    worse = e_rule > np.maximum(e_old, 1e-14)
    print(
        f"the rule worse than 64 panels by more than 1e-14: {worse.sum()} of {len(rows)}; "
        f"largest excess {np.max(e_rule - e_old):.1e}"
    )


if __name__ == "__main__":
    main()
