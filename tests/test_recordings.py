"""armtraj.recordings: reading measured movements, arms files, frames, filtering, differentiation, segmentation."""

import numpy as np
import pytest

import armtraj
from armtraj.analysis import recordings as R

HEADER = "subject,trial,t,x,y\n"


def _rows(subject, trial, t, xy):
    return "".join(f"{subject},{trial},{tk!r},{x!r},{y!r}\n" for tk, (x, y) in zip(t, xy, strict=True))


def test_csv_round_trip_and_order():
    t = np.arange(5) * 0.01
    xy = np.column_stack([t, 2 * t])
    recs = [R.Recording("A", "1", t, xy), R.Recording("B 2", "x", t + 1, xy + 1)]
    back, problems = R.parse_movements(R.movements_csv_text(recs))
    assert problems == []
    assert [(r.subject, r.trial) for r in back] == [("A", "1"), ("B 2", "x")]
    for a, b in zip(recs, back, strict=True):
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.xy, b.xy)


def test_csv_columns_any_order_and_extra_columns():
    text = "t,Y,x,trial,subject,extra\n0.0,1,2,3,S,zz\n0.01,1.5,2.5,3,S,zz\n"
    recs, problems = R.parse_movements(text)
    assert not problems and recs[0].subject == "S" and recs[0].trial == "3"
    np.testing.assert_array_equal(recs[0].xy, [[2, 1], [2.5, 1.5]])


def test_csv_missing_header_column_is_an_error():
    with pytest.raises(armtraj.InputError, match="missing column.*y"):
        R.parse_movements("subject,trial,t,x\nS,1,0,0\n")
    with pytest.raises(armtraj.InputError, match="empty"):
        R.parse_movements("")


@pytest.mark.parametrize(
    "bad_row, reason",
    [
        ("S,2,0.02,abc,0.1", r"sample 3 \(line 7\): column x is not a number \('abc'\)"),
        ("S,2,0.02,inf,0.1", r"sample 3 \(line 7\): column x is inf \(expected a finite number\)"),
        ("S,2,0.02,0.1", r"sample 3 \(line 7\): 4 fields, expected 5"),
        ("S,2,0.02,0.1,0.1,7", r"sample 3 \(line 7\): 6 fields, expected 5"),
    ],
)
def test_csv_unreadable_rows_are_reported_per_movement(bad_row, reason):
    good = _rows("S", "1", [0.0, 0.01, 0.02], [(0, 0)] * 3)
    text = HEADER + good + "S,2,0.0,0,0\nS,2,0.01,0,0\n" + bad_row + "\nS,2,0.03,0,0\n"
    recs, problems = R.parse_movements(text)
    assert [(r.subject, r.trial) for r in recs] == [("S", "1")]
    assert len(problems) == 1 and problems[0].trial == "2" and problems[0].category == "bad-row"
    assert __import__("re").search(reason, problems[0].reason), problems[0].reason


@pytest.mark.parametrize(
    "row, x, t", [("S,2,0.02,nan,0.1", np.nan, 0.02), ("S,2,0.02,,0.1", np.nan, 0.02), ("S,2,0.01,0.1,0.1", 0.1, 0.01)]
)
def test_csv_missing_values_and_repeated_stamps_are_read_as_they_are(row, x, t):
    # NaN/empty cells are missing samples and a repeated stamp is a receipt artefact: both are
    # repaired later (repair_recording), by the stated policy, never rejected while reading
    recs, problems = R.parse_movements(HEADER + "S,2,0.0,0,0\nS,2,0.01,0,0\n" + row + "\nS,2,0.03,0,0\n")
    assert problems == [] and recs[0].n == 4
    np.testing.assert_array_equal(recs[0].t, [0.0, 0.01, t, 0.03])
    np.testing.assert_array_equal(recs[0].xy[2, 0], x)


def test_csv_delimiters_bom_comments_and_aliases():
    want = np.array([[0.1, 0.4], [0.11, 0.41]])
    for text in (
        "\ufeff# armtraj 1.0 compare\nsubject,trial,t_s,x_m,y_m\nS,1,0,0.1,0.4\n\nS,1,0.01,0.11,0.41\n",
        "subject\ttrial\ttime\tx\tz_m\nS\t1\t0\t0.1\t0.4\nS\t1\t0.01\t0.11\t0.41\n",
        "subject;trial;t;x;y\nS;1;0;0,1;0,4\nS;1;0,01;0,11;0,41\n",
    ):
        recs, problems = R.parse_movements(text)
        assert problems == [] and len(recs) == 1, text
        np.testing.assert_array_equal(recs[0].xy, want)
        np.testing.assert_array_equal(recs[0].t, [0.0, 0.01])
    with pytest.raises(armtraj.InputError, match="columns x and x_m both give x"):
        R.parse_movements("subject,trial,t,x,x_m,y\nS,1,0,1,1,1\n")


def test_read_movements_missing_file(tmp_path):
    with pytest.raises(armtraj.InputError, match="cannot read"):
        R.read_movements(tmp_path / "nope.csv")


def test_arms_toml(tmp_path):
    p = tmp_path / "arms.toml"
    p.write_text(
        '[MM]\nL1 = 0.30\nL2 = 0.33\nshoulder = [0.1, -0.2]\nfacing = [0, 2]\nside = "left"\n'
        '["S 2"]\nshoulder = [0.0, 0.0]\n'
    )
    arms = R.read_arms(p)
    mm = arms["MM"]
    assert mm.arm == armtraj.Arm().scaled(0.30, 0.33) and not mm.default_arm
    np.testing.assert_allclose(mm.facing, [0, 1])
    assert mm.side == "left"
    assert arms["S 2"].default_arm and arms["S 2"].arm == armtraj.Arm()
    assert R.subject_arm(arms, "nobody").default_arm
    back = R.parse_arms(__import__("tomllib").loads(R.arms_toml_text(arms)))
    assert back["MM"].arm == mm.arm and back["S 2"].default_arm


@pytest.mark.parametrize(
    "text, match",
    [
        ("L1 = 0.3\n", "not a table"),
        ("[A]\nL1 = 0.3\n", "both L1 and L2"),
        ("[A]\nL1 = 0.3\nL2 = 0.3\nfacing = [0, 0]\n", "non-zero"),
        ('[A]\nL1 = 0.3\nL2 = 0.3\nside = "up"\n', "side"),
        ("[A]\nL1 = 0.3\nL2 = 0.3\nshoulder = [1]\n", "shoulder"),
        ("[A]\nL1 = 0.3\nL2 = 0.3\nwrong = 1\n", "unknown key"),
        ("[A\n", "not valid TOML"),
    ],
)
def test_arms_toml_errors(tmp_path, text, match):
    p = tmp_path / "arms.toml"
    p.write_text(text)
    with pytest.raises(armtraj.InputError, match=match):
        R.read_arms(p)


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
@pytest.mark.parametrize("side", ["right", "left"])
def test_frames_round_trip(plane, side, rng):
    q = rng.normal(size=(7, 2))
    f = np.array([0.6, 0.8])
    p = R.to_arm_frame(q, (0.3, -0.1), f, plane, side)
    np.testing.assert_allclose(R.from_arm_frame(p, (0.3, -0.1), f, plane, side), q, atol=1e-15)


def test_frames_meaning():
    # Facing +x in the data: forward is data +x, the body's right is data -y.
    h = R.to_arm_frame([[1.0, 0.0], [0.0, -1.0]], (0, 0), (1, 0), "horizontal")
    np.testing.assert_allclose(h, [[0, 1], [1, 0]], atol=1e-15)
    # A left arm is mirrored: the body's right becomes -x.
    np.testing.assert_allclose(
        R.to_arm_frame([[0.0, -1.0]], (0, 0), (1, 0), "horizontal", "left"), [[-1, 0]], atol=1e-15
    )
    # Sagittal data with x forward, y up: facing [1, 0] is the identity.
    np.testing.assert_allclose(R.to_arm_frame([[0.2, 0.3]], (0, 0), (1, 0), "sagittal"), [[0.2, 0.3]])
    # Shoulder offset: the shoulder maps to the origin.
    np.testing.assert_allclose(R.to_arm_frame([[0.1, 0.2]], (0.1, 0.2)), [[0, 0]])


def test_lowpass_zero_lag_and_attenuation():
    fs = 200.0
    t = np.arange(0, 4, 1 / fs)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 40.0 * t)
    y = R.lowpass(slow + fast, fs, 10.0)
    inner = slice(100, -100)
    np.testing.assert_allclose(y[inner], slow[inner], atol=2e-3)  # no lag, 40 Hz removed
    with pytest.raises(R.MovementError, match="too low"):
        R.lowpass(slow, 15.0, 10.0)


def test_differentiate_analytic():
    fs = 200.0
    t = np.arange(0, 1, 1 / fs)
    w = 2 * np.pi * 2.0
    x = np.sin(w * t)
    v = R.differentiate(x, fs, 1)
    a = R.differentiate(x, fs, 2)
    np.testing.assert_allclose(v, w * np.cos(w * t), atol=2e-3 * w)
    np.testing.assert_allclose(a[2:-2], -(w**2) * np.sin(w * t)[2:-2], atol=3e-3 * w**2)
    p = 3 * t**2 - t  # quadratics are exact
    np.testing.assert_allclose(R.differentiate(p, fs, 1), 6 * t - 1, atol=1e-9)
    np.testing.assert_allclose(R.differentiate(p, fs, 2), 6.0, atol=1e-6)


def test_resample_uniform():
    t = np.sort(np.random.default_rng(1).uniform(0, 1, 300))
    x = np.column_stack([np.sin(t), t**2])
    tu, xu = R.resample_uniform(t, x)
    assert np.allclose(np.diff(tu), np.diff(tu)[0])
    np.testing.assert_allclose(xu, np.column_stack([np.sin(tu), tu**2]), atol=1e-6)
    tt = np.arange(10) * 0.01
    assert R.resample_uniform(tt, tt)[0] is tt


def test_onset_offset_five_percent_rule():
    v = np.array([0, 0.01, 0.04, 0.05, 0.5, 1.0, 0.5, 0.2, 0.06, 0.049, 0.0])
    assert R.onset_offset(v) == (3, 8)
    with pytest.raises(R.MovementError, match="starts while moving"):
        R.onset_offset(np.array([0.5, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(R.MovementError, match="ends while moving"):
        R.onset_offset(np.array([0, 0, 0, 0.5, 1.0, 0.5]))
    with pytest.raises(R.MovementError, match="too short to segment"):
        R.onset_offset(np.array([0, 0, 1.0, 0, 0, 0]))
    with pytest.raises(R.MovementError, match="no movement"):
        R.onset_offset(np.zeros(10))


def test_check_recording_reasons():
    t = np.arange(30) * 0.005
    xy = np.zeros((30, 2))
    with pytest.raises(R.MovementError, match="too short: 5 samples"):
        R.check_recording(R.Recording("S", "1", t[:5], xy[:5]))
    tg = t.copy()
    tg[20:] += 1.0
    with pytest.raises(R.MovementError, match="gap of 1.005 s before sample 21"):
        R.check_recording(R.Recording("S", "1", tg, xy))
    xn = xy.copy()
    xn[7, 1] = np.nan
    with pytest.raises(R.MovementError, match="column y is not finite at sample 8"):
        R.check_recording(R.Recording("S", "1", t, xn))


def test_segment_min_jerk_reach():
    # A minimum-jerk reach with rest on both sides: the 5 % rule finds onset/offset where the
    # analytic speed crosses 5 % of its peak, s(1-s) = sqrt(0.05/16).
    fs, T, rest = 200.0, 0.5, 0.3
    t = np.arange(0, 2 * rest + T + 1e-9, 1 / fs)
    s = np.clip((t - rest) / T, 0, 1)
    prof = 10 * s**3 - 15 * s**4 + 6 * s**5
    p = np.column_stack([0.1 + 0.2 * prof, 0.4 + 0 * prof])
    seg = R.segment(R.Recording("S", "1", t, p), None, "horizontal")
    s5 = (1 - np.sqrt(1 - 4 * np.sqrt(0.05 / 16))) / 2
    assert seg.onset_s == pytest.approx(rest + s5 * T, abs=1.5 / fs)
    assert seg.offset_s == pytest.approx(rest + (1 - s5) * T, abs=1.5 / fs)
    assert seg.peak_speed == pytest.approx(0.2 * 1.875 / T, rel=2e-3)


def _reach_from(fraction, noise=0.0, seed=0, fs=100.0, T=0.6):
    """A minimum-jerk reach recorded from the instant its speed is `fraction` of the peak (rising), resting after."""
    s0 = 0.0 if fraction == 0 else float(np.roots([16, -32, 16, 0, -fraction])[-1].real)  # 16 s^2 (1-s)^2 = f
    for r in np.roots([16, -32, 16, 0, -fraction]):
        if abs(r.imag) < 1e-12 and 0 <= r.real <= 0.5:
            s0 = float(r.real)
    t = np.arange(s0 * T - (0.3 if fraction == 0 else 0.0), T + 0.3, 1 / fs)
    s = np.clip(t / T, 0, 1)
    prof = 10 * s**3 - 15 * s**4 + 6 * s**5
    p = np.column_stack([0.25 * prof, 0.4 + 0.05 * prof]) + np.random.default_rng(seed).normal(0, noise, (len(t), 2))
    return R.Recording("S", f"{fraction}", t + 10.0, p)


def test_rest_is_judged_on_the_recording_not_on_the_filter_edges():
    # 40 % of the peak at the first sample: the zero-lag filter pulls the edge down below 5 %,
    # the raw speed over the first 50 ms does not
    rec = _reach_from(0.40)
    kin = R.hand_kinematics(rec.t, rec.xy)
    assert kin.speed[0] < 0.1 * kin.speed.max()  # what the filter shows at the edge
    assert R.rest_speeds(rec.t, rec.xy)[0] > 0.4 * kin.speed.max()
    with pytest.raises(R.MovementError, match="starts while moving") as info:
        R.segment(rec)
    assert info.value.category == "not-at-rest"
    # 5.1 %, noise-free and with 0.2 mm of noise: also not at rest (the mean speed over the first
    # 50 ms of a rising profile is above its first sample's), whatever the noise
    for seed in range(3):
        with pytest.raises(R.MovementError, match="starts while moving") as info:
            R.segment(_reach_from(0.051, noise=2e-4, seed=seed))
        assert info.value.category == "not-at-rest"
        pct = float(__import__("re").search(r"([0-9.]+) % of the peak", str(info.value)).group(1))
        assert 5.0 < pct < 15, str(info.value)
    # at rest before the onset, with the same noise: analysed, and the rest speeds are small
    for seed in range(3):
        seg = R.segment(_reach_from(0.0, noise=2e-4, seed=seed))
        assert max(seg.rest_speeds) < 0.03 * seg.peak_speed  # noise: about 5 mm/s, 2 sd 1 cm/s
        assert 10.0 < seg.onset_s < 10.1  # in the file's time base


def test_repeated_stamps_are_retimed_and_the_peak_speed_kept():
    rec = _reach_from(0.0)
    clean = R.segment(rec)
    t = rec.t.copy()
    t[[30, 31]] = t[31]  # a pair handed over together: the first stamp repeats the second
    t[50] = t[50] + 0.004  # receipt jitter
    seg = R.segment(R.Recording("S", "j", np.round(t, 3), rec.xy))
    assert seg.repair.clock == "retimed" and seg.repair.n_repeated_stamps == 1
    assert seg.repair.max_time_correction_ms == pytest.approx(10.0, abs=0.6)
    assert seg.peak_speed == pytest.approx(clean.peak_speed, rel=2e-3)
    assert seg.onset_s == pytest.approx(clean.onset_s, abs=1e-3)  # the recording's own time base
