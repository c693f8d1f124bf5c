"""Regenerate the example files of armtraj/data (python tests/make_example_data.py).

The files are synthetic: optimal trajectories of armtraj itself sampled at 200 Hz with
Gaussian measurement noise, rounded to 0.1 mm and 1 ms-exact times, so that they stay
small and readable. tests/test_package.py checks their content against the table in
armtraj/data/__init__.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import armtraj
from armtraj.analysis import recordings as R
from armtraj.analysis.compare import synthetic_movements
from armtraj.analysis.recordings import SubjectArm

OUT = Path(__file__).resolve().parents[1] / "armtraj" / "data"
RATE = 200.0


def _rest_padded(res, rest: float, rng, noise: float):
    """Samples of a via/solve result at RATE with ``rest`` s of rest before and after, plus noise."""
    T = res.duration
    n = int(round(T * RATE))
    tt = np.arange(n + 1) / RATE
    hand = res.trajectory.hand(np.clip(tt, 0, T))
    pad = int(round(rest * RATE))
    before = np.repeat(hand[:1], pad, 0)
    after = np.repeat(hand[-1:], pad, 0)
    xy = np.concatenate([before, hand, after]) + rng.normal(0.0, noise, (2 * pad + n + 1, 2))
    t = np.arange(len(xy)) / RATE
    return t, xy


def _txy(t, xy) -> str:
    lines = ["t,x,y"] + [f"{a:.3f},{x:.5f},{y:.5f}" for a, (x, y) in zip(t, xy, strict=True)]
    return "\n".join(lines) + "\n"


def main() -> None:
    rng = np.random.default_rng(2026)
    reach = armtraj.solve_via(
        "ctc",
        start=(-0.15, 0.35),
        end=(0.20, 0.40),
        duration=0.6,
        via=[(0.02, 0.46)],
        via_times=[0.27],
        viscosity="table",
        samples=11,
    )
    t, xy = _rest_padded(reach, 0.15, rng, 2e-4)
    (OUT / "reach.csv").write_text(_txy(t, xy))

    stroke = armtraj.solve_via(
        "ctc",
        start=(-0.08, 0.36),
        end=(0.10, 0.44),
        duration=1.2,
        via=[(0.02, 0.33), (0.09, 0.38), (-0.02, 0.47)],
        via_times=[0.3, 0.6, 0.9],
        viscosity="table",
        samples=11,
    )
    t, xy = _rest_padded(stroke, 0.1, rng, 1e-4)
    (OUT / "stroke.csv").write_text(_txy(t, xy))

    subjects = {
        "S1": SubjectArm(
            "S1", armtraj.Arm().scaled(0.29, 0.34), np.array([0.12, -0.25]), np.array([0.0, 1.0]), "right"
        ),
        "S2": SubjectArm(
            "S2", armtraj.Arm().scaled(0.27, 0.31), np.array([-0.10, -0.22]), np.array([0.0, 1.0]), "right"
        ),
    }
    recs, arms = synthetic_movements("AJ", n_movements=12, subjects=subjects, seed=7, rest=0.1)
    rows = ["subject,trial,t,x,y"]
    for r in recs:
        rows += [f"{r.subject},{r.trial},{a:.3f},{x:.5f},{y:.5f}" for a, (x, y) in zip(r.t, r.xy, strict=True)]
    (OUT / "movements.csv").write_text("\n".join(rows) + "\n")
    (OUT / "arms.toml").write_text(R.arms_toml_text(arms))

    (OUT / "arm.toml").write_text(
        "# an arm file (armtraj --arm arm.toml): the segment lengths scale the default arm\n"
        "# (wada2004) by geometric similarity: S ~ r, M ~ r^3, I ~ r^5; docs/conventions.md\n"
        'name = "subject A"\n'
        "L1 = 0.30   # upper arm, m\n"
        "L2 = 0.33   # forearm, elbow to hand, m\n"
    )
    (OUT / "via.csv").write_text("x,y,t\n0.05,0.48,0.25\n0.15,0.46,0.55\n")


if __name__ == "__main__":
    main()
