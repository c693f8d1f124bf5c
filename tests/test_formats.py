"""The one reader of recordings: delimited text, C3D, TRC, MOT/STO, arrays and DataFrames; repair on read."""

import numpy as np
import pandas as pd
import pytest

import armtraj
from armtraj.analysis import recordings as R

N = 40
T = np.arange(N) * 0.01 + 2.5
F = float  # repr of a plain float: the text a file holds
XY = np.column_stack([0.1 + 0.001 * np.arange(N), 0.4 - 0.0005 * np.arange(N)])


def test_c3d_marker_axes_and_units(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("elbow", "hand")
    pts = np.ones((4, 2, N))
    pts[0, 1], pts[1, 1], pts[2, 1] = 1e3 * XY[:, 0], 7.0, 1e3 * XY[:, 1]  # mm, the plane is x-z
    c["data"]["points"] = pts
    c.add_parameter("POINT", "UNITS", "mm")
    path = tmp_path / "reach.c3d"
    c.write(str(path))
    rec = R.read_recording(path, marker="HAND", axes="x,z")
    np.testing.assert_allclose(rec.xy, XY, rtol=1e-6)  # mm -> m (C3D stores float32)
    np.testing.assert_allclose(rec.t, np.arange(N) / 100.0)
    assert rec.repair.clock == "uniform" and not rec.repair.changed
    with pytest.raises(armtraj.InputError, match="2 markers .*name the one"):
        R.read_recording(path)
    with pytest.raises(armtraj.InputError, match="no marker 'wrist'"):
        R.read_recording(path, marker="wrist")
    with pytest.raises(armtraj.InputError, match="two different axes"):
        R.read_recording(path, marker="hand", axes="x,x")


def test_trc_marker_with_missing_frames(tmp_path):
    rows = []
    for k in range(N):
        x, y = (f"{F(1e3 * XY[k, 0])!r}", f"{F(1e3 * XY[k, 1])!r}") if k not in (10, 11) else ("", "")
        rows.append(f"{k + 1}\t{F(T[k])!r}\t1\t2\t3\t{x}\t{y}\t9")
    text = (
        "PathFileType\t4\t(X/Y/Z)\treach.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
        f"100\t100\t{N}\t2\tmm\t100\t1\t{N}\n"
        "Frame#\tTime\tShoulder\t\t\tHand\t\t\n"
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n" + "\n".join(rows) + "\n"
    )
    path = tmp_path / "reach.trc"
    path.write_text(text)
    rec = R.read_recording(path, marker="Hand", axes="x,y")
    np.testing.assert_allclose(rec.xy, XY, atol=1e-9)  # the two missing frames interpolated
    assert rec.repair.n_interpolated == 2 and rec.repair.longest_gap_ms == pytest.approx(20.0)
    np.testing.assert_allclose(rec.t, T)  # the file's own time base


@pytest.mark.parametrize("degrees", [True, False])
def test_mot_angles_to_hand(tmp_path, degrees):
    arm = armtraj.Arm()
    theta = np.column_stack([np.linspace(0.5, 1.0, N), np.linspace(1.2, 1.5, N)])
    vals = np.degrees(theta) if degrees else theta
    lines = [
        "reach",
        "version=1",
        f"nRows={N}",
        "nColumns=3",
        f"inDegrees={'yes' if degrees else 'no'}",
        "endheader",
        "time\tr_shoulder_elev\tr_elbow_flex",
    ]
    lines += [f"{F(T[k])!r}\t{F(vals[k, 0])!r}\t{F(vals[k, 1])!r}" for k in range(N)]
    path = tmp_path / "reach.mot"
    path.write_text("\n".join(lines) + "\n")
    rec = R.read_recording(path, arm=arm)
    np.testing.assert_allclose(rec.xy, armtraj.forward_kinematics(arm, theta), atol=1e-12)
    sto = tmp_path / "reach.sto"
    sto.write_text("\n".join(lines).replace("r_elbow_flex", "elbow").replace("r_shoulder_elev", "sh") + "\n")
    rec2 = R.read_recording(sto, coordinates="sh,elbow", arm=arm)
    np.testing.assert_allclose(rec2.xy, rec.xy)
    with pytest.raises(armtraj.InputError, match="coordinates 'a,b' not found"):
        R.read_recording(sto, coordinates="a,b")


def test_arrays_and_frames():
    a = R.recording_from_arrays(T, XY)
    b = R.recording_from_arrays(np.column_stack([T, XY]))
    c = R.recording_from_arrays(pd.DataFrame({"t_s": T, "x_m": XY[:, 0], "y_m": XY[:, 1]}))
    for r in (a, b, c):
        np.testing.assert_array_equal(r.t, T)
        np.testing.assert_array_equal(r.xy, XY)
    recs, problems = R.movements_from_frame(
        pd.DataFrame({"subject": ["S"] * N, "trial": [1] * N, "time": T, "x": XY[:, 0], "y": XY[:, 1]})
    )
    assert problems == [] and (recs[0].subject, recs[0].trial) == ("S", "1")
    with pytest.raises(armtraj.InputError, match="expected an .n, 3. array"):
        R.recording_from_arrays(T)


def test_armtraj_own_output_reads_back(tmp_path):
    res = armtraj.solve("hj", start=(0.0, 0.35), end=(0.15, 0.45), duration=0.5, samples=60)
    path = tmp_path / "hj.csv"
    from armtraj.io.results import write_csv

    write_csv(res, path)
    path.write_text("# armtraj solve --criterion hj\n" + path.read_text())
    rec = R.read_recording(path)
    np.testing.assert_array_equal(rec.xy, res.hand)
    np.testing.assert_allclose(rec.t, res.t, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "content, words",
    [
        (
            "t,x,y\n0,0.1,0.4\n".encode("latin-1") + "0.01,0.1,0.4 # caf\xe9\n".encode("latin-1"),
            ["not UTF-8 text", "byte 0xe9 on line 3"],
        ),
        (b"\x93NUMPY\x01\x00v\x00{'descr': '<f8'}", ["a NumPy .npy file, not a text table"]),
        (b"\x00\x01\x02\x03", ["binary data"]),
        (b"", ["empty (no header line)"]),
        (b"t,x,y\n", ["no samples after the header"]),
        (b"t,x\n0,1\n", ["missing column(s) y"]),
    ],
)
def test_unreadable_files_are_one_line_errors(tmp_path, content, words):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    with pytest.raises(armtraj.InputError) as info:
        R.read_recording(path)
    msg = str(info.value)
    assert msg.startswith(repr(str(path))) and "\n" not in msg
    assert all(w in msg for w in words), msg
