"""Time ``armtraj compare`` on synthetic movements (default 200 movements x 4 criteria).

    .venv/bin/python benchmarks/bench_compare.py [--n 200] [--criterion ctc] [--subjects 3]
                                                 [--plane horizontal] [--workers N] [--keep DIR]

Makes the movements with :func:`armtraj.compare.synthetic_movements` (the chosen
criterion plus 0.2 mm noise, 200 Hz, subjects with different arms, shoulder
positions and facings), writes them in the CSV long form with an arms TOML,
then runs the command in a subprocess (``python -m armtraj.cli compare``) and
reports its wall time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="movements (default 200)")
    ap.add_argument("--criterion", default="ctc", help="criterion that makes the data (default ctc)")
    ap.add_argument("--subjects", type=int, default=3, help="subjects (default 3)")
    ap.add_argument("--plane", default="horizontal")
    ap.add_argument("--workers", default=None, help="--workers of the command (default: all cores)")
    ap.add_argument("--keep", default=None, help="directory to keep the data and outputs in")
    a = ap.parse_args(argv)

    import armtraj
    from armtraj.analysis import compare as C
    from armtraj.analysis import recordings as R

    lengths = [(0.29, 0.34), (0.31, 0.36), (0.27, 0.33), (0.30, 0.32), (0.28, 0.35)]
    subjects = {}
    for k in range(a.subjects):
        L1, L2 = lengths[k % len(lengths)]
        ang = np.radians(90 + 10 * k)
        subjects[f"S{k + 1}"] = R.SubjectArm(
            f"S{k + 1}", armtraj.Arm().scaled(L1, L2), np.array([0.1 * k, -0.2]), np.array([np.cos(ang), np.sin(ang)])
        )
    t0 = time.perf_counter()
    recs, arms = C.synthetic_movements(a.criterion, a.n, subjects, plane=a.plane, seed=7)
    t_gen = time.perf_counter() - t0

    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="bench_compare_"))
    work.mkdir(parents=True, exist_ok=True)
    mov, arm_file, out = work / "movements.csv", work / "arms.toml", work / "out"
    mov.write_text(R.movements_csv_text(recs))
    arm_file.write_text(R.arms_toml_text(arms))

    cmd = [sys.executable, "-m", "armtraj.cli", "compare"]
    cmd += [str(mov), "--arms", str(arm_file), "--plane", a.plane, "--out", str(out), "--no-progress"]
    if a.workers:
        cmd += ["--workers", str(a.workers)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout, proc.stderr, file=sys.stderr)
        return proc.returncode
    import json

    s = json.loads((out / "summary.json").read_text())
    print(f"data: {a.n} movements by {a.criterion} ({a.subjects} subjects, {a.plane}), generated in {t_gen:.1f} s")
    print(f"command: {' '.join(cmd[:4])} ...")
    print(f"cores: {os.cpu_count()}, workers: {s['workers']}")
    print(
        f"analysed {s['n_analysed']} of {s['n_movements']} movements x {len(s['options']['criteria'])} criteria, "
        f"skipped {s['n_skipped']}"
    )
    print(f"wall time of the command: {wall:.1f} s (analysis {s['elapsed_s']:.1f} s)")
    if not a.keep:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    else:
        print(f"kept in {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
