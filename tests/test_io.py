"""JSON and CSV writers/readers of armtraj.io: round trips, units in the header, atomic writes."""

import dataclasses
import json
import os
import stat

import numpy as np
import pytest

import armtraj
from armtraj import InputError
from armtraj.io.results import (
    check_output_path,
    csv_columns,
    json_text,
    read_csv,
    read_json,
    write_csv,
    write_files,
    write_json,
)

START, END, T = (-0.1, 0.35), (0.2, 0.45), 0.6


@pytest.fixture(scope="module")
def hj():
    return armtraj.solve("hj", start=START, end=END, duration=T, samples=21)


@pytest.fixture(scope="module")
def aj_sagittal():
    return armtraj.solve("aj", start=(0.3, -0.3), end=(0.35, 0.1), duration=0.8, plane="sagittal", samples=13)


def _assert_same_json(loaded, expected):
    """A JSON document equals a to_dict(), key by key (arrays element by element, exactly)."""
    assert loaded["provenance"]["software"] == "armtraj"  # the file also records what produced it
    assert set(loaded) - {"provenance"} == set(expected)
    for k, v in expected.items():
        if isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, float, int)):
            np.testing.assert_array_equal(np.asarray(loaded[k], float), np.asarray(v, float), err_msg=k)
        else:
            assert loaded[k] == v, k


def test_json_round_trip(tmp_path, hj):
    path = tmp_path / "r.json"
    write_json(hj, path)
    loaded = read_json(path)
    _assert_same_json(loaded, hj.to_dict())
    # Strict JSON: a standard parser that rejects NaN accepts the file.
    json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"non-standard constant {c}"))


def test_json_non_finite_become_null(tmp_path, hj):
    bad = dataclasses.replace(
        hj, ep_residual_max=float("nan"), ep_residual_rel=float("inf"), residual_history=[1.0, float("-inf")]
    )
    text = json_text(bad)
    assert "NaN" not in text and "Infinity" not in text
    path = tmp_path / "r.json"
    write_json(bad, path)
    d = read_json(path)
    assert d["ep_residual_max"] is None and d["ep_residual_rel"] is None
    assert d["residual_history"] == [1.0, None]


def test_json_accepts_dict_and_numpy_scalars(tmp_path):
    path = tmp_path / "d.json"
    write_json({"a": np.float64(1.5), "b": np.int64(3), "c": np.array([[1.0, np.nan]]), "d": np.bool_(True)}, path)
    d = read_json(path)
    assert d.pop("provenance")["version"] == armtraj.__version__
    assert d == {"a": 1.5, "b": 3, "c": [[1.0, None]], "d": True}


def test_csv_round_trip_full_precision(tmp_path, hj):
    path = tmp_path / "r.csv"
    write_csv(hj, path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith(f"# armtraj {armtraj.__version__} {{")  # the provenance line
    assert lines[1] == "t_s,theta1_rad,theta2_rad,x_m,y_m,speed_m_per_s,tau1_Nm,tau2_Nm"
    assert len(lines) == 2 + 21
    cols = read_csv(path)
    assert list(cols) == list(csv_columns("horizontal"))
    # repr() round-trips doubles exactly: compare bit for bit.
    np.testing.assert_array_equal(cols["t_s"], hj.t)
    np.testing.assert_array_equal(np.column_stack([cols["theta1_rad"], cols["theta2_rad"]]), hj.theta)
    np.testing.assert_array_equal(np.column_stack([cols["x_m"], cols["y_m"]]), hj.hand)
    np.testing.assert_array_equal(cols["speed_m_per_s"], hj.speed)
    np.testing.assert_array_equal(np.column_stack([cols["tau1_Nm"], cols["tau2_Nm"]]), hj.torque)


def test_csv_sagittal_names_z(tmp_path, aj_sagittal):
    path = tmp_path / "s.csv"
    write_csv(aj_sagittal, path)
    cols = read_csv(path)
    assert "z_m" in cols and "y_m" not in cols
    assert len(cols["t_s"]) == 13
    np.testing.assert_array_equal(cols["z_m"], aj_sagittal.hand[:, 1])


def test_csv_from_json_dict_matches(tmp_path, hj):
    # The CSV writer also takes the dict form (e.g. a JSON file read back).
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    write_csv(hj, a)
    write_json(hj, tmp_path / "r.json")
    write_csv(read_json(tmp_path / "r.json"), b)
    assert a.read_text() == b.read_text()


@pytest.mark.parametrize("writer", [write_json, write_csv])
def test_missing_directory_rejected(tmp_path, hj, writer):
    target = tmp_path / "no-such-dir" / "out"
    with pytest.raises(InputError, match="does not exist"):
        writer(hj, target)
    assert not target.parent.exists()


@pytest.mark.parametrize("writer", [write_json, write_csv])
def test_directory_as_target_rejected(tmp_path, hj, writer):
    with pytest.raises(InputError, match="is a directory"):
        writer(hj, tmp_path)


def test_check_output_path_empty():
    with pytest.raises(InputError, match="--json"):
        check_output_path("", "--json")


def test_failed_replace_leaves_old_file_and_no_temp(tmp_path, hj, monkeypatch):
    path = tmp_path / "r.json"
    path.write_text("old")

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(InputError, match="No space left"):
        write_json(hj, path)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_group_write_is_all_or_nothing(tmp_path, monkeypatch):
    import armtraj.io.results as aio

    real = aio.tempfile.mkstemp
    calls = []

    def flaky(*a, **k):
        calls.append(1)
        if len(calls) == 2:  # the second file cannot be staged
            raise OSError(13, "Permission denied")
        return real(*a, **k)

    monkeypatch.setattr(aio.tempfile, "mkstemp", flaky)
    with pytest.raises(InputError):
        write_files({tmp_path / "a.txt": "a", tmp_path / "b.txt": b"b"})
    assert list(tmp_path.iterdir()) == []


def test_new_file_mode_respects_umask(tmp_path, hj):
    old = os.umask(0o027)
    try:
        write_csv(hj, tmp_path / "r.csv")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "r.csv").stat().st_mode) == 0o640


def test_read_csv_malformed(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("a,b\n1,2\n3\n")
    with pytest.raises(InputError, match="line 3"):
        read_csv(p)
    p.write_text("a,b\n1,x\n")
    with pytest.raises(InputError, match="not a number"):
        read_csv(p)


def test_read_json_errors(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        read_json(tmp_path / "missing.json")
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_json(p)


# -- output directories (the one check of armtraj compare, handwriting, reproduce) --------------

from armtraj.analysis.recordings import read_recording  # noqa: E402
from armtraj.analysis.extract import recorded_at  # noqa: E402
from armtraj.io.extraction import extraction_csv_text  # noqa: E402
from armtraj.io.results import check_out_dir, make_out_dir  # noqa: E402
from armtraj.analysis.via_points import read_via_points  # noqa: E402


def test_check_out_dir_accepts_existing_and_creatable(tmp_path):
    assert check_out_dir(tmp_path, "--out") == tmp_path
    new = tmp_path / "new"
    assert check_out_dir(str(new), "--out") == new
    assert not new.exists()  # checking creates nothing


@pytest.mark.parametrize(
    "case, words",
    [
        ("file", ["--out:", "exists and is not a directory"]),
        ("no-parent", ["--out: cannot create", "the parent directory", "does not exist"]),
        ("parent-is-file", ["--out: cannot create", "is not a directory"]),
        ("empty", ["--out: expected a directory path"]),
    ],
)
def test_check_out_dir_rejects(tmp_path, case, words):
    f = tmp_path / "f"
    f.write_text("x")
    path = {"file": f, "no-parent": tmp_path / "missing" / "out", "parent-is-file": f / "out", "empty": ""}[case]
    with pytest.raises(InputError) as info:
        check_out_dir(path, "--out")
    assert all(w in str(info.value) for w in words), str(info.value)


def test_check_out_dir_not_writable(tmp_path, monkeypatch):
    import armtraj.io.results as aio

    monkeypatch.setattr(aio.os, "access", lambda path, mode: False)  # root may write anywhere
    with pytest.raises(InputError, match=r"--out: directory .* is not writable"):
        check_out_dir(tmp_path, "--out")
    with pytest.raises(InputError, match=r"--out: cannot create .* the parent directory .* is not writable"):
        check_out_dir(tmp_path / "new", "--out")


def test_make_out_dir(tmp_path, monkeypatch):
    d = make_out_dir(tmp_path / "d", "--out")
    assert d.is_dir() and make_out_dir(d, "--out") == d  # existing: fine
    with pytest.raises(InputError, match="parent directory"):
        make_out_dir(tmp_path / "a" / "b", "--out")

    def boom(self, *a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(type(d), "mkdir", boom)
    with pytest.raises(InputError, match=r"--out: cannot create .*No space left"):
        make_out_dir(tmp_path / "e", "--out")


def test_the_three_commands_share_the_out_dir_check(tmp_path, capsys):
    from armtraj.cli.app import main

    f = tmp_path / "f"
    f.write_text("x")
    rec = tmp_path / "rec.csv"
    rec.write_text("t,x,y\n0,0.1,0.4\n")
    commands = {"compare": ["compare", str(rec)], "handwriting": ["handwriting", str(rec)], "reproduce": ["reproduce"]}
    for out in (f, tmp_path / "missing" / "out"):
        expected = None
        try:
            check_out_dir(str(out), "--out")
        except InputError as exc:
            expected = f"armtraj: error: {exc}\n"
        for argv in commands.values():
            assert main([*argv, "--out", str(out), "--no-progress"]) == 2
            assert capsys.readouterr().err == expected, argv
    assert not (tmp_path / "missing").exists()


# -- via-point files ----------------------------------------------------------------------------


def test_read_via_points(tmp_path):
    p = tmp_path / "via.csv"
    p.write_text("X_m, z_m ,t_s\n0.05,0.48,0.25\n\n-0.1, 0.4 ,\n")
    points, times = read_via_points(p)
    np.testing.assert_array_equal(points, [[0.05, 0.48], [-0.1, 0.4]])
    assert points.shape == (2, 2) and times.shape == (2,)
    assert times[0] == 0.25 and np.isnan(times[1])
    p.write_text("y,x\n0.48,0.05\n")  # any column order, no t column
    points, times = read_via_points(str(p))
    np.testing.assert_array_equal(points, [[0.05, 0.48]])
    assert np.isnan(times).all()


@pytest.mark.parametrize(
    "text, words",
    [
        (None, ["cannot read"]),
        ("", ["empty (no header line)"]),
        ("x,y\n", ["has a header but no via point"]),
        ("x,q\n1,2\n", ["unknown column 'q'"]),
        ("x,x_m,y\n1,2,3\n", ["column 'x' appears twice"]),
        ("x,t\n1,2\n", ["missing column(s) y"]),
        ("x,y\n1,2\n3\n", ["line 3: 1 fields, expected 2"]),
        ("x,y,t\n1,abc,2\n", ["line 2: column y: expected a number, got 'abc'"]),
        ("x,y\n1,inf\n", ["line 2: column y: expected a finite number"]),
    ],
)
def test_read_via_points_errors_name_the_file(tmp_path, text, words):
    p = tmp_path / "via.csv"
    if text is not None:
        p.write_text(text)
    with pytest.raises(InputError) as info:
        read_via_points(p, name="--via-file")
    msg = str(info.value)
    assert msg.startswith(f"--via-file: {str(p)!r}")
    assert all(w in msg for w in words), msg


# -- recordings and extraction CSV --------------------------------------------------------------


def test_read_recording_txy_and_long_form(tmp_path):
    p = tmp_path / "shape.csv"
    p.write_text("t,x,y,extra\n0,0.1,0.4,a\n\n0.01,0.11,0.41,b\n")
    rec = read_recording(p)
    assert (rec.subject, rec.trial) == ("file", "shape")
    np.testing.assert_array_equal(rec.t, [0.0, 0.01])
    assert rec.xy.shape == (2, 2) and rec.lines.tolist() == [2, 4]  # the blank line 3 is skipped
    p.write_text("x,y,t\n0.1,0.4,0\n\n0.1,0.4,0\n")
    with pytest.raises(InputError, match=r"too short: 2 samples.*time is not increasing at sample 2 \(line 4\)"):
        read_recording(p)
    long = tmp_path / "long.csv"
    long.write_text("subject,trial,t,x,y\n" + "".join(f"S,1,{k / 100},0.1,0.4\n" for k in range(3)))
    rec = read_recording(long)
    assert (rec.subject, rec.trial, rec.n) == ("S", "1", 3)
    long.write_text("subject,trial,t,x,y\nS,1,0,0.1,0.4\nS,2,0,0.1,0.4\n")
    with pytest.raises(InputError, match="expected one recording"):
        read_recording(long)
    with pytest.raises(InputError, match="cannot read"):
        read_recording(tmp_path / "absent.csv")


def test_extraction_csv_text():
    """Rows at the recording's own samples carry it as given; an instant without a sample has NaN there."""
    fields = ["t", "filtered", "hand", "recorded_on_grid", "result"]
    ex = dataclasses.make_dataclass("Ex", fields)(
        np.array([0.0, 0.1]),
        np.array([[0.0, 0.4], [0.1, 0.4]]),
        np.array([[0.0, 0.4], [0.1, 0.43]]),
        recorded_at([0.0, 0.1], [0.1], [[0.1, 0.41]]),
        None,
    )
    lines = extraction_csv_text(ex).splitlines()
    assert lines[0] == (
        "t_s,x_recorded_m,y_recorded_m,x_filtered_m,y_filtered_m,x_m,y_m,error_recorded_m,error_filtered_m"
    )
    first = lines[1].split(",")
    assert first[1:3] == ["nan", "nan"] and first[7] == "nan"
    assert [float(v) for v in lines[2].split(",")] == [
        0.1,
        0.1,
        0.41,
        0.1,
        0.4,
        0.1,
        0.43,
        pytest.approx(0.02),
        pytest.approx(0.03),
    ]
