"""``armtraj extract`` / ``handwriting`` / ``via`` at the command line: time base, segmentation, robust edges.

The CLI and :func:`armtraj.extract_via_points` segment a recording the same way; every time is in
the recording's clock; files are written before the summary (a closed stdout cannot lose them),
atomically (an interrupt leaves no partial file); progress bars go to stderr.
"""

import csv
import io
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import armtraj
from armtraj.analysis.extract import extract_via_points
from armtraj.cli import extract as cli_extract
from armtraj.cli import via as cli_via
from armtraj.cli._progress import ProgressBar, progress_enabled
from armtraj.cli.app import main
from armtraj.io import results as io_results


def _write_txy(path, t, xy):
    rows = zip(t, xy, strict=True)
    path.write_text("t,x,y\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, (b, c) in rows))


@pytest.fixture(scope="module")
def ctc_reach():
    """A noise-free minimum commanded torque change reach, 0.8 s at 100 Hz, at rest at both ends."""
    r = armtraj.solve("ctc", (-0.15, 0.35), (0.20, 0.42), 0.8)
    t = np.arange(0.0, 0.8 + 1e-9, 0.01)
    return t, r.trajectory.hand(t)


@pytest.fixture(scope="module")
def shape():
    """An angle-jerk movement through three via points, 1.6 s at 100 Hz, its clock starting at 3 s."""
    vias = [(-0.05, 0.47), (0.05, 0.37), (0.12, 0.45)]
    r = armtraj.solve_via("aj", (-0.12, 0.38), (0.18, 0.36), 1.6, vias, via_times=[0.4, 0.8, 1.2])
    t = np.arange(0, 1.6 + 1e-9, 0.01)
    return 3.0 + t, r.trajectory.hand(t)


def test_cli_and_api_segment_a_noise_free_ctc_reach_the_same_way(tmp_path, ctc_reach, capsys):
    # The case: the CLI cut at the 5 % onset/offset and found via points where the API, on the whole
    # recording, found none. Now both cut, and both find the same via points at the same times.
    t, xy = ctc_reach
    f, js = tmp_path / "reach.csv", tmp_path / "reach.json"
    _write_txy(f, t, xy)
    assert main(["extract", str(f), "--no-refine", "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    ex = extract_via_points(t, xy, 0.002, refine=False)
    assert ex.count >= 1 and d["count"] == ex.count  # a rest-to-rest movement on a moving cut
    np.testing.assert_allclose([v["t"] for v in d["via"]], ex.via_times, rtol=0, atol=1e-12)
    assert d["onset_s"] == pytest.approx(ex.onset_s) and d["offset_s"] == pytest.approx(ex.offset_s)
    assert 0.0 < ex.onset_s < 0.1 and 0.7 < ex.offset_s < 0.8
    # starting and ending with the measured state, the reach needs no via point, through either
    assert main(["extract", str(f), "--boundary", "measured", "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    ex = extract_via_points(t, xy, 0.002, boundary="measured")
    assert d["count"] == ex.count == 0 and d["boundary"] == "measured"
    assert d["max_error"] == pytest.approx(ex.max_error, rel=1e-9) and ex.max_error < 0.002
    assert "boundary measured" in capsys.readouterr().out


def test_outputs_are_in_the_recordings_clock_with_both_errors(tmp_path, shape, capsys):
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)
    js, cs, png = tmp_path / "e.json", tmp_path / "e.csv", tmp_path / "e.png"
    code = main(
        [
            "extract",
            str(f),
            "--tolerance",
            "0.001",
            "--criterion",
            "aj",
            "--no-refine",
            "--json",
            str(js),
            "--csv",
            str(cs),
            "--plot",
            str(png),
        ]
    )
    assert code == 0
    d = json.loads(js.read_text())
    for key in (
        "count",
        "via",
        "max_error",
        "rms_error",
        "tolerance",
        "t",
        "hand",
        "onset_s",
        "offset_s",
        "recorded_max_error",
        "recorded_rms_error",
        "filtered",
        "recorded_t",
        "recorded",
    ):
        assert key in d
    assert d["max_error"] <= 0.001 and d["tolerance"] == 0.001
    assert 3.0 < d["onset_s"] < 3.1 and 4.5 < d["offset_s"] < 4.6  # the file's clock starts at 3 s
    assert d["t"][0] == d["onset_s"] and all(d["onset_s"] < v["t"] < d["offset_s"] for v in d["via"])
    assert d["recorded_max_error"] > 0 and d["units"]["max_error"] == "m, against filtered"
    text = cs.read_text()
    assert f'"onset_s":{d["onset_s"]!r}' in text.splitlines()[0]  # the comment line states it
    rows = [r for r in csv.reader(io.StringIO(text)) if not r[0].startswith("#")]  # after the provenance line
    assert rows[0] == [
        "t_s",
        "x_recorded_m",
        "y_recorded_m",
        "x_filtered_m",
        "y_filtered_m",
        "x_m",
        "y_m",
        "error_recorded_m",
        "error_filtered_m",
    ]
    table = np.array(rows[1:], float)
    assert len(table) == len(d["t"])
    np.testing.assert_array_equal(table[:, 0], d["t"])
    # the recorded columns are the file's samples at the same instants (the file is uniformly sampled)
    k0 = int(np.argmin(np.abs(t - d["onset_s"])))
    np.testing.assert_array_equal(table[:, 1:3], xy[k0 : k0 + len(table)])
    np.testing.assert_allclose(table[:, 7], np.linalg.norm(table[:, 1:3] - table[:, 5:7], axis=1), rtol=1e-12)
    np.testing.assert_allclose(table[:, 8], np.linalg.norm(table[:, 3:5] - table[:, 5:7], axis=1), rtol=1e-12)
    assert table[:, 8].max() == pytest.approx(d["max_error"], rel=1e-12)
    assert table[:, 7].max() == pytest.approx(d["recorded_max_error"], rel=1e-12)
    assert png.read_bytes().startswith(b"\x89PNG")
    out = capsys.readouterr().out.splitlines()
    assert "onset 3.0" in out[0] and "against the filtered recording (10 Hz low-pass; tolerance 1 mm, max)" in out[0]
    assert "against the recording as given" in out[1]


@pytest.mark.parametrize(
    "content,match",
    [
        # the reader's own messages are tested with the reader; here: one line naming the file, exit 2, no output
        ("a,b,c\n0,0.1,0.4\n", "bad"),
        ("t,x,y\n0,0.1,0.4\n0.1,abc,0.4\n", "abc"),
        ("t,x,y\n" + "".join(f"{k / 100},0.1,0.4\n" for k in range(8)), "bad: 8 samples are too few"),
        ("t,x,y\n" + "".join(f"{k / 100},0.1,0.4\n" for k in range(40)), "bad: no movement"),
    ],
)
def test_bad_recordings(tmp_path, capsys, content, match):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    out = tmp_path / "o.json"
    assert main(["extract", str(f), "--tolerance", "0.001", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err
    assert "Traceback" not in err[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "flags,message",
    [
        (["--cutoff", "0"], "--cutoff: expected a finite number > 0 (Hz), got 0"),
        (["--cutoff", "nan"], "--cutoff: expected a finite number > 0 (Hz), got nan"),
        (["--tolerance", "-1"], "--tolerance: expected a finite number > 0 (m), got -1"),
        (["--metric", "mean"], "--metric: unknown value 'mean'; expected one of max, rms"),
        (["--boundary", "moving"], "--boundary: unknown value 'moving'"),
        (["--max-via", "-1"], "--max-via: expected an integer >= 0, got -1"),
        (["--json", "/nonexistent-dir/e.json"], "--json: cannot write"),
    ],
)
def test_bad_options_name_their_flag(tmp_path, shape, capsys, flags, message):
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)
    start = time.perf_counter()
    assert main(["extract", str(f), *flags]) == 2
    assert time.perf_counter() - start < 5.0  # refused before any solve
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_out_of_reach(tmp_path, shape, capsys):
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)
    assert main(["extract", str(f), "--tolerance", "0.001", "--scale", "10"]) == 2
    assert "within reach" in capsys.readouterr().err


# -- interrupted and closed-pipe runs ----------------------------------------------------------------------


def test_closed_stdout_leaves_the_files_complete(tmp_path, shape):
    """``armtraj extract ... | head -1`` with the reader gone: exit 141, the files written in full."""
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)
    js, cs = tmp_path / "e.json", tmp_path / "e.csv"
    code = "import sys; from armtraj.cli.app import main; sys.exit(main())"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            code,
            "extract",
            str(f),
            "--criterion",
            "aj",
            "--tolerance",
            "0.003",
            "--no-refine",
            "--json",
            str(js),
            "--csv",
            str(cs),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
    )
    proc.stdout.close()  # the reader is gone before anything is printed
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 141, err
    assert b"Traceback" not in err
    d = json.loads(js.read_text())  # complete JSON
    assert d["count"] >= 1
    assert len([r for r in cs.read_text().splitlines() if not r.startswith("#")]) == len(d["t"]) + 1
    assert sorted(os.listdir(tmp_path)) == ["e.csv", "e.json", "rec.csv"]  # no temporary file left


def test_interrupt_during_the_computation_writes_nothing(tmp_path, shape, capsys, monkeypatch):
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_extract, "extract_via_points", interrupted)
    assert main(["extract", str(f), "--json", str(tmp_path / "e.json")]) == 130
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert sorted(os.listdir(tmp_path)) == ["rec.csv"]


def test_interrupt_while_writing_leaves_no_partial_file(tmp_path, shape, capsys, monkeypatch):
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)
    js, cs = tmp_path / "e.json", tmp_path / "e.csv"
    js.write_text("old\n")
    real_replace = os.replace
    calls = []

    def replace_then_interrupt(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise KeyboardInterrupt  # Ctrl-C between the two renames
        real_replace(src, dst)

    monkeypatch.setattr(io_results.os, "replace", replace_then_interrupt)
    assert (
        main(
            [
                "extract",
                str(f),
                "--criterion",
                "aj",
                "--tolerance",
                "0.003",
                "--no-refine",
                "--json",
                str(js),
                "--csv",
                str(cs),
            ]
        )
        == 130
    )
    assert len(calls) == 2
    # each target is either complete or untouched; nothing half written, no temporary file
    d = json.loads(js.read_text())
    assert d["count"] >= 1 and not cs.exists()
    assert sorted(os.listdir(tmp_path)) == ["e.json", "rec.csv"]
    assert "wrote" not in capsys.readouterr().out


# -- progress -------------------------------------------------------------------------------------------------


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_helper():
    assert progress_enabled(False, _Tty()) and not progress_enabled(True, _Tty())
    assert not progress_enabled(False, io.StringIO())  # not a terminal: no bar
    buf = _Tty()
    with ProgressBar(True, desc="extract x", unit="solve", file=buf) as bar:
        bar.update(1, via=2)
        bar.update(1, via=3)
        assert bar.bar.n == 2 and "via=3" in str(bar.bar)
    assert "extract x" in buf.getvalue() and bar.bar is None  # drawn, then closed
    silent = ProgressBar(False, desc="d", unit="u")
    silent.update(5)
    silent.close()
    assert silent.bar is None


def test_extract_draws_its_bar_on_stderr_only(tmp_path, shape, capsys, monkeypatch):
    t, xy = shape
    f = tmp_path / "rec.csv"
    _write_txy(f, t, xy)
    monkeypatch.setattr(cli_extract, "progress_enabled", lambda no_progress, stream=None: not no_progress)
    assert main(["extract", str(f), "--criterion", "aj", "--tolerance", "0.003", "--no-refine"]) == 0
    cap = capsys.readouterr()
    assert "extract rec:" in cap.err and "solve" in cap.err
    assert "solve/s" not in cap.out and cap.out.startswith("rec: ")
    assert main(["extract", str(f), "--criterion", "aj", "--tolerance", "0.003", "--no-refine", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


def test_via_time_optimization_reports_its_iterations(capsys, monkeypatch):
    calls = []
    r = armtraj.solve_via(
        "aj",
        (-0.15, 0.35),
        (0.20, 0.42),
        1.0,
        [(0.0, 0.45)],
        times="wada2004",
        progress=lambda *a: calls.append(a),
        throw=False,
    )
    assert len(calls) == r.time_iterations >= 1 and all(c[1] == armtraj.TimeOptions().max_iter for c in calls)
    assert [c[0] for c in calls] == list(range(1, r.time_iterations + 1))
    assert calls[-1][2] == pytest.approx(r.cost_history[-1])
    with pytest.raises(armtraj.InputError, match="progress"):
        armtraj.solve_via("aj", (-0.15, 0.35), (0.20, 0.42), 1.0, [(0.0, 0.45)], times="wada2004", progress=3)
    monkeypatch.setattr(cli_via, "progress_enabled", lambda no_progress, stream=None: not no_progress)
    assert (
        main(
            [
                "via",
                "--criterion",
                "aj",
                "--start",
                "-0.15,0.35",
                "--end",
                "0.2,0.42",
                "--duration",
                "1",
                "--via",
                "0,0.45",
                "--times",
                "optimal",
            ]
        )
        == 0
    )
    cap = capsys.readouterr()
    assert "via times:" in cap.err and "via times" in cap.out  # (tqdm redraws at most every 0.1 s)


# -- handwriting ----------------------------------------------------------------------------------------------


def test_handwriting_no_plots_and_the_recordings_clock(tmp_path, shape, capsys):
    t, xy = shape
    f = tmp_path / "shape.csv"
    _write_txy(f, t, xy)
    out = tmp_path / "hw"
    assert (
        main(
            [
                "handwriting",
                str(f),
                "--out",
                str(out),
                "--criterion",
                "aj",
                "--tolerance",
                "0.003",
                "--sets",
                "2",
                "--iterations",
                "3",
                "--workers",
                "1",
                "--no-progress",
                "--no-plots",
            ]
        )
        == 0
    )
    assert sorted(os.listdir(out)) == ["results.json"]
    d = json.loads((out / "results.json").read_text())
    assert 3.0 < d["onset_s"] < 3.1 and 4.5 < d["offset_s"] < 4.6
    assert d["extraction"]["onset_s"] == d["onset_s"]
    # every via time in the file's clock, inside the movement
    for key in ("via_times_extracted", "via_times_mean", "random_times_mean"):
        assert all(d["onset_s"] < v < d["offset_s"] for v in d[key]), key
    np.testing.assert_allclose(d["via_times_extracted"], [v["t"] for v in d["extraction"]["via"]], atol=1e-12)
    assert d["duration"] == pytest.approx(d["offset_s"] - d["onset_s"])
    assert "onset 3.0" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags,message",
    [
        (["--beta", "-1"], "--beta: expected a number in (0, 1000] (s), got -1"),
        (["--beta", "nan"], "--beta: expected a number in (0, 1000] (s), got nan"),
        (["--cutoff", "0"], "--cutoff: expected a finite number > 0 (Hz), got 0"),
        (["--tolerance", "0"], "--tolerance: expected a finite number > 0 (m), got 0"),
        (["--metric", "x"], "--metric: unknown value 'x'"),
    ],
)
def test_handwriting_refuses_bad_options_at_once(tmp_path, shape, capsys, flags, message):
    t, xy = shape
    f = tmp_path / "shape.csv"
    _write_txy(f, t, xy)
    out = tmp_path / "hw"
    start = time.perf_counter()
    assert main(["handwriting", str(f), "--out", str(out), "--no-plots", *flags]) == 2
    assert time.perf_counter() - start < 5.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()
