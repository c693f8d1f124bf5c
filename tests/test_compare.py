"""armtraj.compare and ``armtraj compare``: whole deviation, statistics, identification, the command."""

import json

import numpy as np
import pytest
from scipy import stats

import armtraj
from armtraj import InputError
from armtraj.analysis import compare as C
from armtraj.analysis import recordings as R
from armtraj.cli import main as compare_main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


# -- whole deviation ----------------------------------------------------------------------


def test_whole_deviation_straight_path_is_zero():
    s = np.linspace(0, 1, 50)[:, None]
    path = np.array([0.1, 0.3]) + s * np.array([0.2, 0.15])
    assert C.whole_deviation(path) == pytest.approx(0.0, abs=1e-17)
    assert C.whole_deviation(path[[0, -1]]) == pytest.approx(0.0, abs=1e-18)


@pytest.mark.parametrize("half_angle", [0.3, 1.0, np.pi / 2, 2.5])
@pytest.mark.parametrize("rotation", [0.0, 2.0])
def test_whole_deviation_circular_arc(half_angle, rotation):
    # Chord from (-R sin a, 0) to (R sin a, 0), i.e. d = +x and n = (0, -1): an arc below the
    # chord is to the right (positive), above it to the left (negative). Segment area R^2 (2a - sin 2a) / 2.
    R_ = 0.2
    a = half_angle
    phi = np.linspace(-a, a, 4001)
    below = np.column_stack([R_ * np.sin(phi), R_ * np.cos(a) - R_ * np.cos(phi)])
    area = R_**2 * (2 * a - np.sin(2 * a)) / 2
    rot = np.array([[np.cos(rotation), -np.sin(rotation)], [np.sin(rotation), np.cos(rotation)]])
    for path, sign in ((below, 1.0), (below * [1, -1], -1.0)):
        p = path @ rot.T + [0.05, 0.4]
        assert C.whole_deviation(p) == pytest.approx(sign * area, rel=1e-6)
        assert C.whole_deviation(p[::-1]) == pytest.approx(-sign * area, rel=1e-6)  # reversed: other side


def test_whole_deviation_sign_convention_by_hand():
    # Moving forward (+y) and bulging to the right (+x) of the body: positive.
    assert C.whole_deviation([[0, 0.3], [0.05, 0.4], [0, 0.5]]) == pytest.approx(0.05 * 0.2 / 2)


def test_whole_deviation_bad_input():
    with pytest.raises(armtraj.InputError, match="coincide"):
        C.whole_deviation([[0, 0], [1, 1], [0, 0]])
    with pytest.raises(armtraj.InputError):
        C.whole_deviation([[0, 0]])


# -- statistics against SciPy -------------------------------------------------------------


def test_table3_row_matches_scipy(rng):
    x = rng.normal(size=25)
    y = 1.7 * x + rng.normal(scale=0.8, size=25)
    row = C.table3_rows(x, y)
    lr, pr = stats.linregress(x, y), stats.pearsonr(x, y)
    assert row["r"] == pytest.approx(pr.statistic, rel=1e-12)
    assert row["p"] == pytest.approx(pr.pvalue, rel=1e-9)
    assert row["slope"] == pytest.approx(lr.slope, rel=1e-12)
    assert row["df"] == 23
    r = pr.statistic
    assert row["t"] == pytest.approx(r * np.sqrt(23 / (1 - r**2)), rel=1e-9)
    assert row["p"] == pytest.approx(2 * stats.t.sf(abs(row["t"]), 23), rel=1e-6)


def test_table3_known_values():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    y = np.array([2.0, 4.1, 5.9, 8.2, 9.8])
    row = C.table3_rows(x, y)
    assert row["slope"] == pytest.approx(1.97, abs=1e-12)  # sum((x-3)(y-6)) / 10 = 19.7 / 10
    assert row["r"] == pytest.approx(19.7 / np.sqrt(10 * 38.9), rel=1e-12)
    assert row["df"] == 3


def test_table3_degenerate_cases():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    row = C.table3_rows(x, np.full(4, 1e-19) * [1, -1, 1, -1])
    assert row["r"] is None and row["t"] is None and row["p"] is None and row["slope"] == 0.0
    assert "constant" in row["note"]
    assert C.table3_rows(x[:2], x[:2])["r"] is None


def test_paired_test_matches_scipy_with_bonferroni(rng):
    a = rng.normal(1.0, 0.3, 20)
    b = a - 0.1 + rng.normal(0, 0.1, 20)
    res = C.paired_test(a, b, 6)
    ref = stats.ttest_rel(a, b)
    assert res["t"] == pytest.approx(ref.statistic, rel=1e-12)
    assert res["p_uncorrected"] == pytest.approx(ref.pvalue, rel=1e-12)
    assert res["p"] == pytest.approx(min(1.0, 6 * ref.pvalue), rel=1e-12)
    assert res["df"] == 19
    assert res["smaller"] == ("b" if res["p"] < 0.05 else None)
    # A p just significant alone but not after multiplying by 6: no "smaller".
    d = np.array([0.1, 0.25, -0.05, 0.2, 0.15, 0.05, 0.3, -0.1, 0.2, 0.1])
    r1 = C.paired_test(d, np.zeros(10), 1)
    r6 = C.paired_test(d, np.zeros(10), 6)
    assert r1["p"] < 0.05 < r6["p"] and r1["smaller"] == "b" and r6["smaller"] is None


def _fake(subject, mses, wd_m, wd_p):
    preds = {c: {"wd": wd_p[c], **{f"mse_{m}": mses[c][m] for m in C.MEASURES}} for c in mses}
    return C.MovementResult(
        subject,
        "1",
        "horizontal",
        False,
        armtraj.Arm(),
        100,
        200.0,
        0,
        1,
        1,
        np.zeros(2),
        np.ones(2),
        wd_m,
        1.0,
        0.5,
        preds,
        np.zeros(3),
        np.zeros((3, 2)),
        {},
    )


def test_tables_group_by_subject_and_pairs(rng):
    ms = []
    for s in ("A", "B"):
        for _ in range(8):
            base = rng.uniform(1, 2)
            mses = {
                c: {m: base * k + rng.normal(0, 0.01) for m in C.MEASURES}
                for k, c in zip((1.0, 2.0, 3.0), ("HJ", "AJ", "CTC"), strict=True)
            }
            w = rng.normal()
            ms.append(_fake(s, mses, w, {"HJ": 0.0, "AJ": 2 * w, "CTC": w}))
    t3 = C.table3(ms)
    assert [(r["subject"], r["criterion"]) for r in t3] == [(s, c) for s in "AB" for c in ("HJ", "AJ", "CTC")]
    assert next(r for r in t3 if r["criterion"] == "AJ")["slope"] == pytest.approx(2.0)
    t4 = C.table4(ms)
    assert len(t4) == 2 * 3 * 4 and all(r["n_comparisons"] == 3 for r in t4)
    assert {r["pair"] for r in t4} == {"HJ-AJ", "HJ-CTC", "AJ-CTC"}
    assert all(r["smaller"] == r["a"] for r in t4)  # HJ < AJ < CTC everywhere
    a_rows = [m for m in ms if m.subject == "A"]
    ref = stats.ttest_rel(
        [m.predictions["HJ"]["mse_torque"] for m in a_rows], [m.predictions["AJ"]["mse_torque"] for m in a_rows]
    )
    row = next(r for r in t4 if r["subject"] == "A" and r["pair"] == "HJ-AJ" and r["measure"] == "torque")
    assert row["t"] == pytest.approx(ref.statistic) and row["p"] == pytest.approx(min(1, 3 * ref.pvalue))


# -- identification on synthetic data -----------------------------------------------------


def _means(ms, crit):
    return {m: np.mean([x.predictions[crit][f"mse_{m}"] for x in ms]) for m in C.MEASURES}


def test_synthetic_ctc_identified_rest_to_rest():
    recs, arms = C.synthetic_movements("CTC", 12, seed=3)
    an = C.analyse(recs, arms, C.CompareOptions(), workers=2)
    assert an.skipped == [] and len(an.movements) == 12
    t3 = {r["criterion"]: r for r in C.table3(an.movements)}
    assert t3["CTC"]["r"] > 0.99 and abs(t3["CTC"]["slope"] - 1) < 0.1
    assert t3["HJ"]["slope"] == 0.0 and t3["HJ"]["r"] is None
    for c in ("AJ", "TC"):
        assert abs(t3[c]["slope"] - 1) > 0.2
    ctc = _means(an.movements, "CTC")
    for other in ("HJ", "AJ", "TC"):
        o = _means(an.movements, other)
        assert all(ctc[m] < o[m] for m in C.MEASURES), (other, ctc, o)
    t4 = C.table4(an.movements)
    for r in t4:
        if "CTC" in r["pair"]:
            assert r["smaller"] in ("CTC", None), r
    assert all(r["smaller"] == "CTC" for r in t4 if r["pair"] == "HJ-CTC")


def test_predictions_solved_together_equal_one_movement_at_a_time():
    # analyse() solves the TC and CTC predictions of a subject's movements together (solve_many, one
    # stacked batch per arm); analyse_movement() one movement at a time. Same numbers, to the
    # Gomi-Osu fixed point's tolerance (docs/batch.md: 1e-10 in the cost).
    subjects = {
        "S1": R.SubjectArm(
            "S1", armtraj.Arm().scaled(0.29, 0.34), np.array([0.12, -0.25]), np.array([0.0, 1.0]), "right"
        ),
        "S2": R.SubjectArm("S2", armtraj.Arm().scaled(0.26, 0.31), np.array([0.0, 0.0]), np.array([0.0, 1.0]), "right"),
    }
    recs, arms = C.synthetic_movements("CTC", 6, subjects=subjects, seed=4)
    assert len({r.subject for r in recs}) == 2  # two arms: two batches
    opts = C.CompareOptions()
    an = C.analyse(recs, arms, opts, workers=1)
    assert an.skipped == [] and len(an.movements) == 6
    for m, rec in zip(an.movements, recs, strict=True):
        alone = C.analyse_movement(rec, arms[rec.subject], opts)
        for label in ("TC", "CTC"):
            for k, v in alone.predictions[label].items():
                if k == "status":
                    assert m.predictions[label][k] == v
                else:
                    assert m.predictions[label][k] == pytest.approx(v, rel=1e-9, abs=1e-15), (label, k)


def test_synthetic_aj_identified_with_measured_boundary():
    recs, arms = C.synthetic_movements("AJ", 14, seed=5)
    an = C.analyse(recs, arms, C.CompareOptions(criteria=("HJ", "AJ"), boundary="measured"), workers=1)
    t3 = {r["criterion"]: r for r in C.table3(an.movements)}
    assert t3["AJ"]["r"] > 0.999 and t3["AJ"]["slope"] == pytest.approx(1.0, abs=0.03)
    assert all(r["smaller"] == "AJ" for r in C.table4(an.movements)), C.table4(an.movements)


def test_measured_and_predicted_agree_for_noise_free_generator():
    # Noise-free hand-jerk data: the HJ prediction with measured boundary states reproduces the
    # movement up to filtering, and the measured whole deviation of the straight path is ~0.
    recs, arms = C.synthetic_movements("HJ", 3, noise=0.0, seed=1)
    an = C.analyse(recs, arms, C.CompareOptions(criteria=("HJ",), boundary="measured"), workers=1)
    for m in an.movements:
        assert abs(m.wd_measured) < 1e-7
        assert m.predictions["HJ"]["mse_position"] < 1e-7  # (0.3 mm)^2: the filter


# -- bad input is reported per movement ---------------------------------------------------


def _write_dataset(tmp_path, n=4, criterion="HJ", extra_csv="", arms_text=None, **kw):
    recs, arms = C.synthetic_movements(criterion, n, seed=2, **kw)
    mov = tmp_path / "mov.csv"
    mov.write_text(R.movements_csv_text(recs) + extra_csv)
    arm_file = tmp_path / "arms.toml"
    arm_file.write_text(R.arms_toml_text(arms) if arms_text is None else arms_text)
    return mov, arm_file


def test_bad_movements_are_skipped_with_reasons(tmp_path, capsys):
    # Extra movements: non-increasing time, NaN, too short, one ending mid-movement, one that does
    # not move, and a subject without arms (analysed on the default arm, and reported).
    t = [float(v) for v in np.arange(60) * 0.005]
    still = [(0.1, 0.1)] * 60
    moving = [(0.1 + 0.5 * tk, 0.1) for tk in t]
    extra = (
        "S1,bad-t,0.0,0.1,0.1\nS1,bad-t,0.01,0.1,0.1\nS1,bad-t,0.01,0.1,0.1\n"
        "S1,nan,0.0,0.1,0.1\nS1,nan,0.01,nan,0.1\n"
        "S1,short,0.0,0.1,0.1\nS1,short,0.01,0.1,0.1\n"
        + "".join(f"S1,moving,{tk!r},{x!r},{y!r}\n" for tk, (x, y) in zip(t, moving, strict=True))
        + "".join(f"S1,still,{tk!r},{x!r},{y!r}\n" for tk, (x, y) in zip(t, still, strict=True))
    )
    recs, _ = C.synthetic_movements("HJ", 1, seed=9)
    nobody = R.movements_csv_text([R.Recording("NOARM", "1", recs[0].t, recs[0].xy)]).split("\n", 1)[1]
    mov, arm_file = _write_dataset(tmp_path, 4, extra_csv=extra + nobody)
    out = tmp_path / "out"
    code = compare_main(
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
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["n_movements"] == 10 and s["n_analysed"] == 5 and s["n_skipped"] == 5
    reasons = {p["trial"] if p["subject"] == "S1" else p["subject"]: p["reason"] for p in s["skipped"]}
    # a repeated stamp or a NaN is repaired, not a reason; these two are too short for any repair
    assert reasons["bad-t"].startswith("too short: 3 samples")
    assert reasons["nan"].startswith("too short: 2 samples")
    assert reasons["short"].startswith("too short: 2 samples")
    cats = {p["trial"] if p["subject"] == "S1" else p["subject"]: p["category"] for p in s["skipped"]}
    assert cats == {
        "bad-t": "too-short",
        "nan": "too-short",
        "short": "too-short",
        "moving": "not-at-rest",
        "still": "no-movement",
    }
    assert s["skipped_by_reason"] == {"too-short": 3, "not-at-rest": 1, "no-movement": 1}
    # the default arm with the shoulder at the data's origin: the postures are implausible, and
    # the command says so on one line naming the subject
    warn = [ln for ln in err.splitlines() if "NOARM" in ln]
    assert len(warn) == 1 and warn[0].startswith("armtraj: warning: ") and "implausible postures" in warn[0]
    assert "ends while moving" in reasons["moving"] or "starts while moving" in reasons["moving"]
    assert "no movement" in reasons["still"]
    assert "NOARM" not in reasons
    assert s["default_arm_subjects"] == ["NOARM"] and s["subjects"]["NOARM"]["default_arm"]
    assert "NOARM,1,HJ,horizontal,default," in (out / "movements.csv").read_text()
    assert "skipped:" in stdout and "default arm" in stdout


def test_missing_arm_skip_option(tmp_path, capsys):
    mov, arm_file = _write_dataset(tmp_path, 3, arms_text="[OTHER]\nL1 = 0.3\nL2 = 0.3\n")
    out = tmp_path / "o"
    assert (
        compare_main(
            [
                "compare",
                str(mov),
                "--arms",
                str(arm_file),
                "--out",
                str(out),
                "--criteria",
                "hj",
                "--missing-arm",
                "skip",
                "--no-progress",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "no movement could be analysed" in err and "no arm lengths" in err and not out.exists()


def test_default_arm_is_used_and_reported():
    recs, _ = C.synthetic_movements("HJ", 2, seed=4, subjects={"X": R.SubjectArm("X", armtraj.Arm(), default_arm=True)})
    an = C.analyse(recs, {}, C.CompareOptions(criteria=("HJ",)), workers=1)
    assert len(an.movements) == 2 and an.default_arm_subjects == ["X"]
    assert all(m.default_arm for m in an.movements)
    assert "default" in C.movements_csv_text(an.movements)


@pytest.mark.parametrize(
    "args, match",
    [
        (["nope.csv"], "cannot read"),
        (["{mov}", "--arms", "nope.toml"], "cannot read"),
        (["{mov}", "--arms", "{bad_toml}"], "not valid TOML"),
        (["{mov}", "--criteria", "xx"], "--criteria"),
        (["{mov}", "--plane", "vertical"], "--plane"),
        (["{mov}", "--alpha", "2"], "--alpha"),
        (["{header_only}"], "no movement"),
        (["{no_y}"], "missing column"),
    ],
)
def test_unusable_input_exits_2(tmp_path, capsys, args, match):
    mov, _ = _write_dataset(tmp_path, 1)
    files = {
        "mov": mov,
        "bad_toml": tmp_path / "bad.toml",
        "header_only": tmp_path / "h.csv",
        "no_y": tmp_path / "noy.csv",
    }
    files["bad_toml"].write_text("[S1\n")
    files["header_only"].write_text("subject,trial,t,x,y\n")
    files["no_y"].write_text("subject,trial,t,x\nS,1,0,0\n")
    argv = ["compare", "--out", str(tmp_path / "out"), "--no-progress", "--criteria", "hj"]
    argv += [a.format(**{k: str(v) for k, v in files.items()}) for a in args]
    out = tmp_path / "out"
    assert compare_main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
    assert not out.exists()


# -- the command ----------------------------------------------------------------------------


def test_compare_command_outputs(tmp_path, capsys):
    mov, arm_file = _write_dataset(
        tmp_path,
        6,
        criterion="AJ",
        plane="sagittal",
        subjects={
            "MM": R.SubjectArm("MM", armtraj.Arm().scaled(0.3, 0.33), np.array([0.5, 1.2]), np.array([1.0, 0.0]))
        },
    )
    out = tmp_path / "res"
    code = compare_main(
        [
            "compare",
            str(mov),
            "--arms",
            str(arm_file),
            "--plane",
            "sagittal",
            "--out",
            str(out),
            "--no-progress",
            "--workers",
            "2",
            "--criteria",
            "hj,aj",
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    assert "Table 3 - subject MM" in stdout and "Table 4 - subject MM" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["n_movements"] == 6 and s["n_analysed"] == 6 and s["skipped"] == []
    assert {tuple(sorted(r)) >= ("criterion", "df", "p", "r", "slope", "subject", "t") for r in s["table3"]}
    assert all({"subject", "pair", "measure", "t", "df", "p", "smaller"} <= set(r) for r in s["table4"])
    aj = next(r for r in s["table3"] if r["criterion"] == "AJ")
    assert aj["r"] > 0.999 and aj["slope"] == pytest.approx(1.0, abs=0.05)
    rows = armtraj.io.read_csv  # noqa: F841 - movements.csv has text columns; read with csv
    import csv

    with open(out / "movements.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 12 and {"wd_measured_m2", "wd_predicted_m2", "mse_torque_N2m2", "start_z_m"} <= set(table[0])
    for name in ("paths.png", "whole_deviation.png"):
        assert (out / name).read_bytes()[:8] == PNG_MAGIC
    assert (out / "table3.csv").read_text().startswith("subject,plane,criterion,n,r,t,df,p,slope")


def test_plots_build_with_labels():
    recs, arms = C.synthetic_movements("AJ", 3, seed=1)
    an = C.analyse(recs, arms, C.CompareOptions(criteria=("HJ", "AJ")), workers=1)
    from armtraj.plotting.compare import build_paths_figure, build_whole_deviation_figure

    fig = build_paths_figure(an.movements)
    assert fig.axes[0].get_xlabel() == "x (m)" and fig.axes[0].get_ylabel() == "y (m)"
    fig = build_whole_deviation_figure(an.movements, C.table3(an.movements))
    assert len(fig.axes) == 2 and "cm²" in fig.axes[1].get_xlabel()
    assert fig.axes[1].get_legend() is not None


def test_parser_like_cli_build_parser():
    import argparse

    from armtraj.cli.compare import add as add_compare

    parser = argparse.ArgumentParser(prog="armtraj")
    add_compare(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["compare", "m.csv", "--arms", "a.toml", "--plane", "horizontal", "--out", "d"])
    assert args.movements == "m.csv" and args.arms == "a.toml" and args.out == "d" and callable(args.func)


def test_registered_in_armtraj_cli(tmp_path, capsys):
    from armtraj.cli.app import main

    mov, arm_file = _write_dataset(tmp_path, 3)
    out = tmp_path / "o"
    assert (
        main(
            [
                "compare",
                str(mov),
                "--arms",
                str(arm_file),
                "--out",
                str(out),
                "--criteria",
                "hj",
                "--no-progress",
                "--no-plots",
            ]
        )
        == 0
    )
    assert json.loads((out / "summary.json").read_text())["n_analysed"] == 3


def test_out_of_reach_is_a_precise_reason():
    recs, _ = C.synthetic_movements("HJ", 1, seed=4)
    tiny = {"S1": R.SubjectArm("S1", armtraj.Arm().scaled(0.1, 0.1), np.array([0.12, -0.25]))}
    an = C.analyse(recs, tiny, C.CompareOptions(criteria=("HJ",)), workers=1)
    assert an.movements == [] and "outside the reach 0 m < r < 0.2 m of subject S1's arm" in an.skipped[0].reason


def test_process_pool_equals_serial_in_order_with_a_progress_callback():
    recs, arms = C.synthetic_movements("AJ", 5, seed=6)
    recs.insert(2, R.Recording("S1", "still", np.arange(30) / 100.0, np.tile([0.1, 0.4], (30, 1))))
    opts = C.CompareOptions(criteria=("HJ",))
    calls = []
    serial = C.analyse(recs, arms, opts, workers=1, progress=lambda d, t: calls.append((d, t)))
    # movements are analysed in chunks (their TC/CTC predictions solved together): the progress
    # advances by chunk, strictly, to the total
    done = [d for d, _ in calls]
    assert {t for _, t in calls} == {6} and done[-1] == 6 and done == sorted(set(done)) and len(done) >= 2
    pooled = C.analyse(recs, arms, opts, workers=2, backend="process")
    assert [(m.subject, m.trial) for m in pooled.movements] == [(m.subject, m.trial) for m in serial.movements]
    assert C.movements_csv_text(pooled.movements) == C.movements_csv_text(serial.movements)
    assert [s.trial for s in pooled.skipped] == [s.trial for s in serial.skipped] == ["still"]


def test_default_workers_start_processes_only_for_enough_movements(monkeypatch):
    """Starting a process costs about as much as a hundred movements: below that the default runs in
    this process; beyond it one process per MIN_MOVEMENTS_PER_PROCESS movements, at most one per core."""
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    per = C.MIN_MOVEMENTS_PER_PROCESS
    assert [C.default_workers(n) for n in (0, 1, 12, per - 1, per, 2 * per, 3 * per - 1, 100 * per)] == [
        1,
        1,
        1,
        1,
        1,
        2,
        2,
        8,
    ]
    monkeypatch.setattr("os.cpu_count", lambda: None)
    assert C.default_workers(10 * per) == 1


def test_analyse_by_default_runs_few_movements_here_and_says_so(monkeypatch):
    """The default for a dozen movements is this process (no pool is started), and the Analysis
    records how many processes it ran on; asked for two, it uses two."""
    recs, arms = C.synthetic_movements("AJ", 12, seed=6)
    opts = C.CompareOptions(criteria=("HJ",))
    seen = []
    real = C.map_chunks

    def spy(fn, items, **kw):
        seen.append((kw["backend"], kw["workers"]))
        return real(fn, items, **kw)

    monkeypatch.setattr(C, "map_chunks", spy)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    an = C.analyse(recs, arms, opts)
    assert seen[-1] == (None, 1) and an.workers == 1 and len(an.movements) == 12
    an2 = C.analyse(recs, arms, opts, workers=2)
    assert seen[-1] == (None, 2) and an2.workers == 2
    assert C.movements_csv_text(an2.movements) == C.movements_csv_text(an.movements)


@pytest.mark.parametrize("workers", [0, -2, 2.5, True, "2"])
def test_a_bad_worker_count_is_refused_before_any_work(workers, monkeypatch):
    recs, arms = C.synthetic_movements("AJ", 2, seed=6)
    monkeypatch.setattr(C, "map_chunks", lambda *a, **k: pytest.fail("work started"))
    with pytest.raises(InputError, match="workers: expected a positive integer, got"):
        C.analyse(recs, arms, workers=workers)
