"""A realistic corpus, generated here (no downloads): what real acquisition does to recordings.

* manipulandum logs: several subjects, 100 Hz, receipt timestamps over a uniform sample clock
  (70 % of the movements with repeated stamps and jitter), dropped samples, short NaN gaps;
* pen-tablet strokes: a uniform tablet clock with pen-up gaps (rows missing);
* files no command may answer with a traceback.

Each asserts that nothing usable is skipped and that the repairs are reported.
"""

import json

import numpy as np
import pytest

from armtraj.analysis import compare as C
from armtraj.analysis import recordings as R
from armtraj.cli import main

SUBJECTS = {
    name: R.SubjectArm(name, __import__("armtraj").Arm().scaled(l1, l2), np.array(sh), np.array([0.0, 1.0]))
    for name, l1, l2, sh in (
        ("S1", 0.29, 0.34, [0.1, -0.25]),
        ("S2", 0.27, 0.33, [-0.05, -0.2]),
        ("S3", 0.31, 0.36, [0.0, -0.3]),
    )
}
OPTIONS = C.CompareOptions(criteria=("HJ", "AJ"))


def _receipt_stamps(t, rng):
    """Host receipt times of samples taken at `t`: 0-4 ms late, pairs handed over together, ms resolution."""
    s = t + rng.uniform(0.0, 0.004, len(t))
    for i in rng.choice(np.arange(2, len(t) - 3), size=rng.integers(2, 6), replace=False):
        s[i] = s[i + 1]  # sample i waited for sample i+1: the stamp repeats
    return np.round(s, 3)


def manipulandum(n_movements=24, seed=7):
    """(clean recordings, corrupted recordings, arms): the same movements before and after the logger."""
    clean, arms = C.synthetic_movements("AJ", n_movements, subjects=SUBJECTS, rate=100.0, noise=1e-4, seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for i, rec in enumerate(clean):
        t, xy = rec.t.copy(), rec.xy.copy()
        if i % 10 < 7:  # 70 % carry receipt timestamps
            t = _receipt_stamps(t, rng)
        if i % 4 == 1:  # a short NaN gap (2-3 samples) inside the movement
            k = rng.integers(30, len(t) - 30)
            xy[k : k + rng.integers(2, 4)] = np.nan
        if i % 5 == 2:  # one dropped sample
            k = int(rng.integers(30, len(t) - 30))
            t, xy = np.delete(t, k), np.delete(xy, k, axis=0)
        out.append(R.Recording(rec.subject, rec.trial, t, xy))
    return clean, out, arms


def test_manipulandum_api_keeps_every_movement_and_its_peak_speed():
    clean, logged, arms = manipulandum()
    n_stamped = sum(1 for r in logged if np.any(np.diff(r.t) <= 0))
    assert n_stamped >= 0.6 * len(logged)  # most carry repeated stamps: rejected before the repair
    a_clean = C.analyse(clean, arms, OPTIONS, workers=1)
    a_log = C.analyse(logged, arms, OPTIONS, workers=1)
    assert len(a_clean.movements) == len(clean) and a_clean.skipped == []
    assert len(a_log.movements) == len(logged) and a_log.skipped == []  # nothing usable lost
    for m0, m1 in zip(a_clean.movements, a_log.movements, strict=True):
        assert m1.peak_speed == pytest.approx(m0.peak_speed, rel=0.02), (m1.subject, m1.trial)
        assert m1.onset_s == pytest.approx(m0.onset_s, abs=0.015)  # the recording's time base
    reps = [m.repair for m in a_log.movements]
    assert sum(r.clock == "retimed" for r in reps) >= n_stamped
    assert sum(r.n_interpolated for r in reps) > 0 and sum(r.n_dropped for r in reps) > 0
    s = C.summary(a_log)
    assert s["repairs"]["n_retimed"] >= n_stamped and s["repairs"]["movements"]
    assert set(s["subjects"]) == set(SUBJECTS) and s["skipped_by_reason"] == {}


def test_manipulandum_cli_reports_repairs_and_groups_skips(tmp_path, capsys):
    clean, logged, arms = manipulandum(12, seed=11)
    # one subject whose only movement is unusable (a 0.2 s gap) must still be listed
    t = np.arange(120) * 0.01
    gap = R.Recording("S4", "1", np.delete(t, range(40, 60)), np.full((100, 2), 0.3))
    text = R.movements_csv_text(logged + [gap]).replace(",nan,", ",,")  # empty cells: missing
    mov = tmp_path / "log.csv"
    mov.write_text("# exported by the manipulandum logger\n" + text)
    arm_file = tmp_path / "arms.toml"
    arm_file.write_text(R.arms_toml_text(arms))
    out = tmp_path / "out"
    code = main(
        [
            "compare",
            str(mov),
            "--arms",
            str(arm_file),
            "--out",
            str(out),
            "--criteria",
            "hj,aj",
            "--no-progress",
            "--workers",
            "1",
            "--no-plots",
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["n_analysed"] == len(logged) and s["n_skipped"] == 1
    assert s["skipped_by_reason"] == {"gap": 1} and s["skipped"][0]["category"] == "gap"
    assert "S4" in s["subjects"] and s["subjects"]["S4"]["n_analysed"] == 0
    assert s["repairs"]["n_retimed"] >= 7
    rows = (out / "movements.csv").read_text().splitlines()
    assert rows[0].endswith("repair_clock,repair_max_time_correction_ms,repair_n_interpolated,repair_n_dropped,repair")
    assert sum("retimed" in r for r in rows[1:]) >= 2 * 7
    assert "repaired:" in stdout and "skipped by reason: gap 1" in stdout


def test_pen_tablet_strokes_with_pen_up_gaps():
    # strokes on a uniform 100 Hz tablet clock; the tablet sends nothing while the pen is up
    rng = np.random.default_rng(3)
    recs, _ = C.synthetic_movements(
        "HJ", 6, subjects={"W": R.SubjectArm("W", __import__("armtraj").Arm())}, rate=100.0, noise=5e-5, seed=5
    )
    strokes = []
    for i, r in enumerate(recs):
        k = int(rng.integers(30, r.n - 30))
        lift = 2 + i % 3 if i < 5 else 20  # 20-40 ms lifts; the last one 200 ms
        strokes.append(
            R.Recording(
                "W", f"stroke{i}", np.delete(r.t, range(k, k + lift)), np.delete(r.xy, range(k, k + lift), axis=0)
            )
        )
    text = R.movements_csv_text(strokes).replace(",", "\t")
    recs2, problems = R.parse_movements("\ufeff" + text)
    assert problems == []
    an = C.analyse(recs2, {}, OPTIONS, workers=1)
    assert [m.trial for m in an.movements] == [f"stroke{i}" for i in range(5)]
    assert [m.repair.n_dropped for m in an.movements] == [2, 3, 4, 2, 3]
    assert all(m.repair.n_interpolated == m.repair.n_dropped for m in an.movements)
    assert [(p.trial, p.category) for p in an.skipped] == [("stroke5", "gap")]
    assert "200" in an.skipped[0].reason or "210" in an.skipped[0].reason


BAD_FILES = {
    "latin1": "t,x,y\n0,0.1,0.4\n0.01,0.1,0.4 # caf\xe9\n".encode("latin-1"),
    "npy": b"\x93NUMPY\x01\x00v\x00{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }" + b"\x00" * 24,
    "empty": b"",
    "header": b"t,x,y\n",
    "bom": "\ufefft,x,y\n0,0.1,0.4\n0.01,0.1,0.4\n".encode(),
    "tsv": b"t\tx\ty\n0\t0.1\t0.4\n0.01\t0.1\t0.4\n",
    "semicolon": b"t;x;y\n0;0,1;0,4\n0,01;0,1;0,4\n",
    "long": b"subject;trial;t;x;y\nS;1;0;0,1;0,4\n",
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
@pytest.mark.parametrize("command", ["compare", "extract", "handwriting", "via"])
def test_no_input_file_gives_a_traceback(tmp_path, capsys, name, command):
    f = tmp_path / f"{name}.csv"
    f.write_bytes(BAD_FILES[name])
    argv = {
        "compare": ["compare", str(f), "--out", str(tmp_path / "o"), "--no-progress", "--no-plots"],
        "extract": ["extract", str(f)],
        "handwriting": ["handwriting", str(f), "--out", str(tmp_path / "o"), "--no-progress"],
        "via": [
            "via",
            "--criterion",
            "hj",
            "--start",
            "0,0.35",
            "--end",
            "0.1,0.45",
            "--duration",
            "0.5",
            "--via-file",
            str(f),
        ],
    }[command]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("armtraj: error: ")
