"""armtraj.io.opensim: OpenSim .mot files of joint trajectories, read back by a parser of the format."""

import os
from pathlib import Path

import numpy as np
import pytest

import armtraj
from armtraj import InputError
from armtraj.cli.app import main
from armtraj.io.opensim import mot_text, write_mot


def parse_mot(path):
    """An OpenSim Storage (.mot) reader: name line, key=value header up to endheader, column labels, rows."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    name = lines[0]
    end = lines.index("endheader")
    header = dict(line.split("=", 1) for line in lines[1:end] if "=" in line)
    labels = lines[end + 1].split("\t")
    rows = np.array([[float(x) for x in line.split("\t")] for line in lines[end + 2 :] if line.strip()])
    return name, header, labels, rows


@pytest.fixture(scope="module")
def sagittal():
    return armtraj.solve(
        "aj",
        start_angles=np.radians([20.0, 95.0]),
        end_angles=np.radians([70.0, 60.0]),
        duration=0.5,
        plane="sagittal",
        samples=51,
    )


def test_write_and_parse_back(tmp_path, sagittal):
    p = write_mot(sagittal, tmp_path / "reach.mot")
    name, header, labels, rows = parse_mot(p)
    assert name == "armtraj-angle-jerk"
    assert header["version"] == "1" and header["inDegrees"] == "yes"
    assert int(header["nRows"]) == rows.shape[0] == 51 and int(header["nColumns"]) == rows.shape[1] == 3
    assert header["armtraj_plane"] == "sagittal" and header["armtraj_criterion"] == "angle-jerk"
    assert header["armtraj_version"] == armtraj.__version__
    assert labels == ["time", "r_shoulder_elev", "r_elbow_flex"]
    # Full precision: time and degrees read back bit for bit.
    np.testing.assert_array_equal(rows[:, 0], sagittal.t)
    np.testing.assert_array_equal(rows[:, 1:], np.degrees(sagittal.theta))
    np.testing.assert_allclose(rows[[0, -1], 1:], [[20.0, 95.0], [70.0, 60.0]], atol=1e-12)
    assert sorted(os.listdir(tmp_path)) == ["reach.mot"]  # no temporary file left


def test_other_model_names_and_offset(tmp_path, sagittal):
    p = write_mot(
        sagittal, tmp_path / "m.mot", coordinates=("shoulder_flex", "elbow"), shoulder_offset_deg=-90.0, name="trial 3"
    )
    name, header, labels, rows = parse_mot(p)
    assert name == "trial 3" and labels == ["time", "shoulder_flex", "elbow"]
    assert header["armtraj_shoulder_offset_deg"] == "-90.0"
    np.testing.assert_allclose(rows[:, 1], np.degrees(sagittal.theta[:, 0]) - 90.0, rtol=0, atol=1e-12)


def test_bad_input_leaves_the_file_alone(tmp_path, sagittal):
    p = tmp_path / "old.mot"
    p.write_text("old content")

    class Broken:
        t = sagittal.t
        theta = np.where(np.arange(51)[:, None] == 7, np.nan, sagittal.theta)

    with pytest.raises(InputError, match="finite"):
        write_mot(Broken(), p)
    for coords, match in (
        (("a",), "two different"),
        (("a", "a"), "two different"),
        (("a b", "c"), "spaces"),
        (("time", "x"), "not 'time'"),
    ):
        with pytest.raises(InputError, match=match):
            write_mot(sagittal, p, coordinates=coords)
    with pytest.raises(InputError, match="shoulder_offset_deg"):
        mot_text(sagittal, shoulder_offset_deg=float("inf"))
    with pytest.raises(InputError, match="does not exist"):
        write_mot(sagittal, tmp_path / "missing" / "x.mot", flag="--mot")
    assert p.read_text() == "old content" and sorted(os.listdir(tmp_path)) == ["old.mot"]


def test_cli_mot(tmp_path, capsys):
    out = tmp_path / "hj.mot"
    code = main(
        [
            "solve",
            "--criterion",
            "hj",
            "--plane",
            "sagittal",
            "--start-angles-deg",
            "20,95",
            "--end-angles-deg",
            "70,60",
            "--duration",
            "0.5",
            "--samples",
            "21",
            "--mot",
            str(out),
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    assert f"wrote {out}" in stdout and "note: --mot" not in stdout
    name, header, labels, rows = parse_mot(out)
    assert rows.shape == (21, 3) and labels[1:] == ["r_shoulder_elev", "r_elbow_flex"]
    np.testing.assert_allclose(rows[[0, -1], 1:], [[20.0, 95.0], [70.0, 60.0]], atol=1e-9)
    # The horizontal plane is written too, with a note on stdout.
    code = main(
        [
            "solve",
            "--criterion",
            "hj",
            "--start=-0.1,0.35",
            "--end",
            "0.2,0.45",
            "--duration",
            "0.6",
            "--mot",
            str(tmp_path / "h.mot"),
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0 and "note: --mot" in stdout
    assert parse_mot(tmp_path / "h.mot")[1]["armtraj_plane"] == "horizontal"


def test_cli_mot_checked_before_work(tmp_path, capsys):
    code = main(
        [
            "solve",
            "--criterion",
            "ctc",
            "--start=-0.1,0.35",
            "--end",
            "0.2,0.45",
            "--duration",
            "0.6",
            "--mot",
            str(tmp_path / "no" / "x.mot"),
        ]
    )
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "--mot" in err and "does not exist" in err
    same = str(tmp_path / "a.out")
    code = main(
        [
            "solve",
            "--criterion",
            "ctc",
            "--start=-0.1,0.35",
            "--end",
            "0.2,0.45",
            "--duration",
            "0.6",
            "--mot",
            same,
            "--json",
            same,
        ]
    )
    _, err = capsys.readouterr()
    assert code == 2 and "also the --json file" in err
    assert os.listdir(tmp_path) == []
