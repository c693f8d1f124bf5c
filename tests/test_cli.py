"""The ``armtraj`` command line, run in-process through ``armtraj.cli.app``."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armtraj
from armtraj.cli.app import main
from armtraj.io.results import read_csv, read_json

START, END, T = (-0.1, 0.35), (0.2, 0.45), 0.6
POS = ["--start", "-0.1,0.35", "--end", "0.2,0.45", "--duration", "0.6"]

COMMON_KEYS = {
    "criterion",
    "plane",
    "duration",
    "cost",
    "converged",
    "status",
    "message",
    "iterations",
    "solve_time_s",
    "arm",
    "viscosity",
    "t",
    "theta",
    "hand",
    "speed",
    "torque",
}
DYNAMIC_KEYS = {"method", "basis_size", "ep_residual_max", "ep_residual_rel", "residual_history"}
ARRAYS = ("t", "theta", "hand", "speed", "torque", "viscosity")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def outputs(tmp_path):
    """Output flags into tmp_path, and the paths."""
    paths = {k: tmp_path / f"out.{ext}" for k, ext in (("json", "json"), ("csv", "csv"), ("plot", "png"))}
    return ["--json", str(paths["json"]), "--csv", str(paths["csv"]), "--plot", str(paths["plot"])], paths


def run_ok(capsys, args):
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    return out


def check_round_trip(paths, expected, plane="horizontal"):
    """JSON equals armtraj.solve's result; CSV columns equal the JSON arrays; the PNG is a PNG."""
    d = read_json(paths["json"])
    exp = expected.to_dict()
    assert COMMON_KEYS <= set(d)
    if expected.criterion in ("torque-change", "commanded-torque-change"):
        assert DYNAMIC_KEYS <= set(d)
    for k, v in exp.items():
        if k == "solve_time_s":  # wall time differs between two solves
            assert d[k] > 0
        elif k in ARRAYS or k == "residual_history":
            np.testing.assert_array_equal(np.asarray(d[k], float), np.asarray(v, float), err_msg=k)
        else:
            assert d[k] == v, k
    n = len(d["t"])
    assert np.shape(d["theta"]) == np.shape(d["hand"]) == np.shape(d["torque"]) == (n, 2)
    assert np.shape(d["viscosity"]) == (2, 2)

    cols = read_csv(paths["csv"])
    second = "z_m" if plane == "sagittal" else "y_m"
    assert list(cols) == ["t_s", "theta1_rad", "theta2_rad", "x_m", second, "speed_m_per_s", "tau1_Nm", "tau2_Nm"]
    theta, hand, torque = (np.asarray(d[k]) for k in ("theta", "hand", "torque"))
    np.testing.assert_array_equal(cols["t_s"], d["t"])
    np.testing.assert_array_equal(cols["theta1_rad"], theta[:, 0])
    np.testing.assert_array_equal(cols["theta2_rad"], theta[:, 1])
    np.testing.assert_array_equal(cols["x_m"], hand[:, 0])
    np.testing.assert_array_equal(cols[second], hand[:, 1])
    np.testing.assert_array_equal(cols["speed_m_per_s"], d["speed"])
    np.testing.assert_array_equal(cols["tau1_Nm"], torque[:, 0])
    np.testing.assert_array_equal(cols["tau2_Nm"], torque[:, 1])

    png = paths["plot"].read_bytes()
    assert png[:8] == PNG_MAGIC and 10_000 < len(png) < 2_000_000
    return d


# -- successful runs --------------------------------------------------------------------------


@pytest.mark.parametrize("alias, criterion", [("hj", "hand-jerk"), ("angle-jerk", "angle-jerk")])
def test_kinematic_round_trip(tmp_path, capsys, alias, criterion):
    flags, paths = outputs(tmp_path)
    out = run_ok(capsys, ["solve", "--criterion", alias, *POS, *flags])
    expected = armtraj.solve(criterion, start=START, end=END, duration=T)
    d = check_round_trip(paths, expected)
    assert d["criterion"] == criterion and len(d["t"]) == 101
    assert criterion in out and "/s^5" in out  # the cost's units
    for p in paths.values():
        assert f"wrote {p}" in out


def test_ctc_round_trip(tmp_path, capsys):
    flags, paths = outputs(tmp_path)
    # the residual certificate (the default is the cost certificate, see the cost round trip below)
    out = run_ok(capsys, ["solve", "--criterion", "ctc", *POS, "--samples", "31", "--certificate", "residual", *flags])
    expected = armtraj.solve(
        "ctc", start=START, end=END, duration=T, samples=31, options=armtraj.SolverOptions(certificate="residual")
    )
    d = check_round_trip(paths, expected)
    assert d["method"] == "galerkin" and d["converged"] is True
    assert d["ep_residual_rel"] <= 1e-6 and d["basis_size"] >= 4
    # The summary reports the certificate and the B used.
    for word in (
        "commanded-torque-change",
        "N^2*m^2/s",
        "converged",
        "iterations",
        "solve time",
        "K ",
        "|E|max",
        "relative residual",
        "N*m*s/rad",
        "Gomi-Osu",
    ):
        assert word in out, word


def test_tc_sagittal_round_trip(tmp_path, capsys):
    flags, paths = outputs(tmp_path)
    args = [
        "solve",
        "--criterion",
        "tc",
        "--plane",
        "sagittal",
        "--start",
        "0.3,-0.3",
        "--end",
        "0.35,0.1",
        "--duration",
        "0.8",
        "--samples",
        "21",
        "--method",
        "wada2001",
        *flags,
    ]
    run_ok(capsys, args)
    expected = armtraj.solve(
        "tc", start=(0.3, -0.3), end=(0.35, 0.1), duration=0.8, plane="sagittal", samples=21, method="wada2001"
    )
    d = check_round_trip(paths, expected, plane="sagittal")
    assert d["method"] == "wada2001" and d["viscosity"] == [[0.0, 0.0], [0.0, 0.0]]


def test_samples(tmp_path, capsys):
    run_ok(
        capsys,
        [
            "solve",
            "--criterion",
            "aj",
            *POS,
            "--samples",
            "7",
            "--json",
            str(tmp_path / "r.json"),
            "--csv",
            str(tmp_path / "r.csv"),
        ],
    )
    d = read_json(tmp_path / "r.json")
    assert len(d["t"]) == 7 and np.shape(d["theta"]) == (7, 2)
    assert len(read_csv(tmp_path / "r.csv")["t_s"]) == 7
    assert d["t"][0] == 0.0 and d["t"][-1] == pytest.approx(0.6)


@pytest.mark.parametrize("start", [["--start", "-0.1,0.35"], ["--start=-0.1,0.35"], ["--start", "-.1,.35"]])
def test_negative_numbers_parse(tmp_path, capsys, start):
    run_ok(
        capsys,
        [
            "solve",
            "--criterion",
            "hj",
            *start,
            "--end",
            "0.2,0.45",
            "--duration",
            "0.6",
            "--json",
            str(tmp_path / "r.json"),
        ],
    )
    assert read_json(tmp_path / "r.json")["hand"][0] == pytest.approx([-0.1, 0.35], abs=1e-12)


def test_angles_in_degrees(tmp_path, capsys):
    run_ok(
        capsys,
        [
            "solve",
            "--criterion",
            "aj",
            "--start-angles-deg",
            "-10,90",
            "--end-angles-deg",
            "45,60",
            "--duration",
            "0.5",
            "--viscosity",
            "table",
            "--json",
            str(tmp_path / "r.json"),
        ],
    )
    expected = armtraj.solve(
        "aj", start_angles=np.radians([-10, 90]), end_angles=np.radians([45, 60]), duration=0.5, viscosity="table"
    )
    d = read_json(tmp_path / "r.json")
    np.testing.assert_array_equal(d["theta"], expected.theta)
    np.testing.assert_array_equal(d["torque"], expected.torque)
    assert d["viscosity"] == [[0.7, 0.18], [0.18, 0.8]]


def test_viscosity_matrix_and_arm_file(tmp_path, capsys):
    arm_file = tmp_path / "subject.toml"
    arm_file.write_text("L1 = 0.30\nL2 = 0.33\n")
    run_ok(
        capsys,
        [
            "solve",
            "--criterion",
            "hj",
            *POS,
            "--arm",
            str(arm_file),
            "--viscosity",
            "0.1,0,0,1",
            "--json",
            str(tmp_path / "r.json"),
        ],
    )
    d = read_json(tmp_path / "r.json")
    assert d["arm"]["L1"] == 0.30 and d["arm"]["L2"] == 0.33
    assert d["viscosity"] == [[0.1, 0.0], [0.0, 1.0]]
    # a viscosity that adds energy (here B11 < 0) is refused, naming the flag
    assert main(["solve", "--criterion", "hj", *POS, "--viscosity", "-0.1,0,0,1"]) == 2
    assert capsys.readouterr().err.startswith("armtraj: error: --viscosity: B must dissipate energy")


def test_summary_without_outputs(capsys):
    out = run_ok(capsys, ["solve", "--criterion", "hj", *POS])
    assert "hand-jerk" in out and "horizontal" in out and "0.6 s" in out and "closed-form" in out
    assert "wrote" not in out


def test_version(capsys):
    assert main(["--version"]) == 0
    assert armtraj.__version__ in capsys.readouterr().out


def test_help_states_units(capsys):
    assert main(["solve", "--help"]) == 0
    out = capsys.readouterr().out
    for flag in (
        "--criterion",
        "--start",
        "--start-angles-deg",
        "--duration",
        "--plane",
        "--arm",
        "--viscosity",
        "--samples",
        "--method",
        "--basis-size",
        "--json",
        "--csv",
        "--plot",
    ):
        assert flag in out
    for unit in ("(m)", "(deg)", "(s)", "N*m*s/rad"):
        assert unit in out


# -- bad input: exit 2, one line naming the input, no file --------------------------------------


def _toml(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


BAD_INPUTS = {
    # bad numbers
    "start-not-numbers": (["--criterion", "hj", "--start", "a,b", "--end", "0.2,0.45", "--duration", "0.6"], "--start"),
    "end-three-numbers": (["--criterion", "hj", "--start", "0,0.4", "--end", "0.2,0.45,1", "--duration", "1"], "--end"),
    "start-nan": (["--criterion", "hj", "--start", "nan,0.4", "--end", "0.2,0.45", "--duration", "1"], "--start"),
    "duration-not-number": (["--criterion", "hj", *POS[:4], "--duration", "fast"], "--duration"),
    "samples-not-integer": (["--criterion", "hj", *POS, "--samples", "7.5"], "--samples"),
    "samples-too-few": (["--criterion", "hj", *POS, "--samples", "1"], "--samples"),
    "viscosity-bad-matrix": (["--criterion", "ctc", *POS, "--viscosity", "1,2,3"], "--viscosity"),
    "basis-size-bad": (["--criterion", "tc", *POS, "--basis-size", "many"], "--basis-size"),
    # unreachable positions
    "start-unreachable": (
        ["--criterion", "hj", "--start", "1.0,1.0", "--end", "0.2,0.45", "--duration", "1"],
        "--start",
    ),
    "end-at-shoulder": (["--criterion", "aj", "--start", "0,0.4", "--end", "0,0", "--duration", "1"], "--end"),
    # elbow outside (0, pi)
    "elbow-too-large": (
        ["--criterion", "aj", "--start-angles-deg", "10,190", "--end-angles-deg", "20,90", "--duration", "1"],
        "--start-angles-deg",
    ),
    "elbow-negative": (
        ["--criterion", "aj", "--start-angles-deg", "10,90", "--end-angles-deg", "20,-5", "--duration", "1"],
        "--end-angles-deg",
    ),
    # durations
    "duration-zero": (["--criterion", "hj", *POS[:4], "--duration", "0"], "--duration"),
    "duration-negative": (["--criterion", "hj", *POS[:4], "--duration", "-1"], "--duration"),
    "duration-inf": (["--criterion", "hj", *POS[:4], "--duration", "inf"], "--duration"),
    "duration-nan": (["--criterion", "hj", *POS[:4], "--duration", "nan"], "--duration"),
    # unknown names
    "criterion-unknown": (["--criterion", "min-effort", *POS], "--criterion"),
    "plane-unknown": (["--criterion", "hj", *POS, "--plane", "frontal"], "--plane"),
    "preset-unknown": (["--criterion", "hj", *POS, "--arm", "gorilla"], "gorilla"),
    "method-unknown": (["--criterion", "tc", *POS, "--method", "magic"], "--method"),
    "viscosity-unknown": (["--criterion", "ctc", *POS, "--viscosity", "sticky"], "--viscosity"),
    "tc-with-viscosity": (["--criterion", "tc", *POS, "--viscosity", "table"], "--viscosity"),
    # TOML
    "toml-malformed": (["--criterion", "hj", *POS, "--arm", "@TOML:bad.toml:L1 = = 0.3"], "bad.toml"),
    "toml-incomplete": (["--criterion", "hj", *POS, "--arm", "@TOML:part.toml:M1 = 1.5\nL1 = 0.3\n"], "missing"),
    "toml-missing-file": (["--criterion", "hj", *POS, "--arm", "/no/such/arm.toml"], "arm.toml"),
    # missing or conflicting arguments
    "missing-criterion": ([*POS], "--criterion"),
    "missing-duration": (["--criterion", "hj", *POS[:4]], "--duration"),
    "missing-positions": (["--criterion", "hj", "--duration", "1"], "--start"),
    "missing-end": (["--criterion", "hj", "--start", "0,0.4", "--duration", "1"], "--end"),
    "missing-end-angles": (["--criterion", "aj", "--start-angles-deg", "10,90", "--duration", "1"], "--end-angles-deg"),
    "mixed-start-and-angles": (
        [
            "--criterion",
            "hj",
            "--start",
            "0,0.4",
            "--start-angles-deg",
            "10,90",
            "--end",
            "0.2,0.45",
            "--duration",
            "1",
        ],
        "--start-angles-deg",
    ),
    # bounds, checked before any work; the flag named, the value shown as typed (never np.float64(...))
    "duration-huge": (
        ["--criterion", "hj", *POS[:4], "--duration", "1e300"],
        "--duration: expected a number in [0.001, 1000] (s), got 1e300",
    ),
    "duration-tiny": (["--criterion", "hj", *POS[:4], "--duration", "1e-300"], "got 1e-300"),
    "duration-text": (
        ["--criterion", "hj", *POS[:4], "--duration", "fast"],
        "--duration: expected a number (s), got 'fast'",
    ),
    "samples-too-many": (
        ["--criterion", "hj", *POS, "--samples", "1000001"],
        "--samples: expected an integer from 2 to 1000000, got 1000001",
    ),
    "samples-huge": (["--criterion", "hj", *POS, "--samples", "9" * 30], "--samples"),
    "samples-very-long": (["--criterion", "hj", *POS, "--samples", "9" * 5000], "(5000 characters)"),
    "rate-and-samples": (
        ["--criterion", "hj", *POS, "--samples", "11", "--rate", "100"],
        "--samples, --rate: give the number of samples or the sampling rate, not both",
    ),
    "rate-negative": (["--criterion", "hj", *POS, "--rate", "-200"], "--rate: expected a finite number > 0"),
    "rate-nan": (["--criterion", "hj", *POS, "--rate", "nan"], "--rate"),
    "rate-too-many-samples": (["--criterion", "hj", *POS, "--rate", "1e7"], "gives 6000001 samples"),
    "rate-too-few-samples": (["--criterion", "hj", *POS, "--rate", "0.1"], "gives 1 samples"),
    "basis-size-too-small": (
        ["--criterion", "tc", *POS, "--basis-size", "3"],
        "--basis-size: expected auto or an integer from 4 to 200 (the basis size K), got 3",
    ),
    "basis-size-float": (["--criterion", "tc", *POS, "--basis-size", "12.5"], "got 12.5"),
    "shoulder-many-turns": (
        ["--criterion", "aj", "--start-angles-deg", "-720,90", "--end-angles-deg", "20,90", "--duration", "1"],
        "--start-angles-deg: shoulder angle -720 deg is outside [-180, 180]",
    ),
    "shoulder-inf": (
        ["--criterion", "aj", "--start-angles-deg", "10,90", "--end-angles-deg", "inf,90", "--duration", "1"],
        "--end-angles-deg: expected finite numbers",
    ),
    "viscosity-huge": (
        ["--criterion", "ctc", *POS, "--viscosity", "1e300,0,0,1e300"],
        "--viscosity: expected numbers B11,B12,B21,B22 from -1000 to 1000 (N*m*s/rad)",
    ),
    "viscosity-nan": (["--criterion", "ctc", *POS, "--viscosity", "nan,0,0,1"], "--viscosity: expected finite"),
    "viscosity-negative": (["--criterion", "ctc", *POS, "--viscosity", "-1,0,0,1"], "--viscosity: B must dissipate"),
}


def _materialise(tmp_path, args):
    # "@TOML:name:text" stands for a TOML file with that content, made in tmp_path.
    out = []
    for a in args:
        if a.startswith("@TOML:"):
            _, name, text = a.split(":", 2)
            a = _toml(tmp_path, name, text)
        out.append(a)
    return out


def _assert_input_error(capsys, tmp_path, args, needle, outdir=None, code=2):
    outdir = outdir or tmp_path / "out"
    outdir.mkdir(exist_ok=True)
    flags, paths = outputs(outdir)
    rc = main(["solve", *args, *flags])
    out, err = capsys.readouterr()
    assert rc == code, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("armtraj: error: ")
    assert needle in lines[0]
    assert "Traceback" not in err and out == ""
    assert list(outdir.iterdir()) == []
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input(tmp_path, capsys, case):
    args, needle = BAD_INPUTS[case]
    _assert_input_error(capsys, tmp_path, _materialise(tmp_path, args), needle)


@pytest.mark.parametrize("flag, name", [("--json", "r.json"), ("--csv", "r.csv"), ("--plot", "r.png")])
def test_unwritable_output_path(tmp_path, capsys, flag, name):
    # The other two outputs are valid: none of them may be written.
    out = tmp_path / "out"
    out.mkdir()
    good = {"--json": out / "ok.json", "--csv": out / "ok.csv", "--plot": out / "ok.png"}
    args = ["solve", "--criterion", "hj", *POS]
    for f, p in good.items():
        args += [f, str(tmp_path / "missing-dir" / name) if f == flag else str(p)]
    assert main(args) == 2
    _, err = capsys.readouterr()
    assert len(err.splitlines()) == 1 and flag in err and "does not exist" in err
    assert list(out.iterdir()) == []


def test_plot_needs_a_figure_format(tmp_path, capsys):
    assert main(["solve", "--criterion", "hj", *POS, "--plot", str(tmp_path / "fig.gif")]) == 2
    assert "--plot" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_same_file_twice(tmp_path, capsys):
    p = str(tmp_path / "r.out")
    assert main(["solve", "--criterion", "hj", *POS, "--json", p, "--csv", p]) == 2
    assert "--csv" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


SOLVE_USAGE = (
    "usage: armtraj solve --criterion CRITERION (--start X,Y --end X,Y | --start-angles-deg A,B "
    "--end-angles-deg A,B) --duration T [options]"
)


def test_usage_error(capsys):
    # An unknown option is reported with the usage of the command it was given to, in two lines.
    assert main(["solve", "--criterion", "hj", *POS, "--no-such-flag"]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [SOLVE_USAGE, "armtraj solve: error: unrecognized arguments: --no-such-flag"]
    assert main(["reproduce", "--out", "x", "--fast"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "usage: armtraj reproduce --out DIR [--quick] [--workers N] [--no-progress] [--dpi N]",
        "armtraj reproduce: error: unrecognized arguments: --fast",
    ]
    assert main(["reproduce"]) == 2  # --out is required, and its usage says so
    assert capsys.readouterr().err.splitlines()[-1] == (
        "armtraj reproduce: error: the following arguments are required: --out"
    )
    assert main([]) == 2  # a subcommand is required
    capsys.readouterr()


def test_usage_shows_the_required_options(capsys):
    assert main(["solve", "--help"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == SOLVE_USAGE


def test_rate_instead_of_samples(tmp_path, capsys):
    # samples = round(duration * rate) + 1: 0.6 s at 200 Hz is 121 samples, 5 ms apart
    run_ok(capsys, ["solve", "--criterion", "aj", *POS, "--rate", "200", "--json", str(tmp_path / "r.json")])
    t = np.asarray(read_json(tmp_path / "r.json")["t"])
    assert len(t) == 121
    np.testing.assert_allclose(np.diff(t), 0.005, rtol=1e-12)
    # not a multiple: 0.6 s at 7 Hz is round(4.2) + 1 = 5 samples, spaced T/4
    run_ok(capsys, ["solve", "--criterion", "aj", *POS, "--rate", "7", "--json", str(tmp_path / "r.json")])
    np.testing.assert_allclose(read_json(tmp_path / "r.json")["t"], np.linspace(0, 0.6, 5), rtol=1e-15)


def test_a_fixed_basis_too_small_blames_the_basis_not_the_viscosity(tmp_path, capsys):
    # The residual certificate with the Gomi-Osu rule used to end as viscosity-not-converged here.
    line = _assert_input_error(
        capsys,
        tmp_path,
        ["--criterion", "ctc", *POS, "--basis-size", "4", "--certificate", "residual"],
        "residual-too-large",
        code=3,
    )
    assert "K = 4" in line and "--basis-size 4 is too small" in line and "viscosity" not in line


# -- convergence failure: exit 3 ----------------------------------------------------------------


def test_convergence_error(tmp_path, capsys):
    # K = 4 cannot meet the Euler-Poisson tolerance: the library raises ...
    with pytest.raises(armtraj.ConvergenceError):
        armtraj.solve("tc", start=START, end=END, duration=T, basis_size=4)
    # ... and the command line turns it into exit code 3 and one line, with no output written.
    line = _assert_input_error(
        capsys, tmp_path, ["--criterion", "tc", *POS, "--basis-size", "4"], "did not converge", code=3
    )
    assert "K = 4" in line


# -- the installed entry point ------------------------------------------------------------------


def test_console_script(tmp_path):
    script = Path(sys.executable).with_name("armtraj")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "armtraj.cli"]
    r = subprocess.run(
        [
            *cmd,
            "solve",
            "--criterion",
            "hj",
            "--start",
            "-0.1,0.35",
            "--end",
            "0.2,0.45",
            "--duration",
            "0.6",
            "--samples",
            "5",
            "--csv",
            str(tmp_path / "r.csv"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "hand-jerk" in r.stdout
    assert len(read_csv(tmp_path / "r.csv")["t_s"]) == 5
    bad = subprocess.run(
        [*cmd, "solve", "--criterion", "hj", "--start", "-0.1,0.35", "--end", "0.2,0.45", "--duration", "-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr


def test_solve_with_the_cost_certificate(capsys, tmp_path):
    base = [
        "solve",
        "--criterion",
        "ctc",
        "--start-angles-deg",
        "20,100",
        "--end-angles-deg",
        "80,40",
        "--duration",
        "0.5",
        "--viscosity",
        "table",
    ]
    out = run_ok(capsys, base + ["--certificate", "cost", "--json", str(tmp_path / "r.json")])
    assert "cost change" in out and "|E|max" not in out
    data = read_json(tmp_path / "r.json")
    assert data["converged"] and data["cost_change"] <= 1e-9 and data["ep_residual_rel"] is None
    ref = armtraj.solve(
        "ctc", start_angles=np.radians([20, 100]), end_angles=np.radians([80, 40]), duration=0.5, viscosity="table"
    )
    assert data["cost"] == pytest.approx(ref.cost, rel=1e-9)
    assert main(base + ["--certificate", "energy"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armtraj: error: --certificate: unknown value 'energy'") and "Traceback" not in err


# -- armtraj reproduce: the pipeline's progress callback and the printed summary -------------------


def _fake_reproduce(monkeypatch):
    """Replace the slow compute and drawing of armtraj.reproduce.pipeline by stand-ins."""
    import armtraj.reproduce.pipeline as pipeline

    def run(size, progress=None):
        if progress is not None:
            progress("fig1", 2)
            progress("table2")
        row = {
            "plane": "horizontal",
            "movement": "A",
            "label": "ours (galerkin)",
            "cost": 1.5,
            "converged": True,
            "status": "converged",
            "ours_le": True,
        }
        bad = dict(row, label="FIRM", cost=None, converged=False, status="not-converged")
        return {
            "size": {"name": size.name},
            "timings": {},
            "table2": {"rows": [row, bad], "ours_le_all": False},
            "robustness": {"summary": [{"label": "FIRM", "converged": 1, "n": 2}]},
            "handwriting": {"skipped": True, "reason": "no LASA data"},
            "_handwriting_result": None,
        }

    monkeypatch.setattr(pipeline, "run", run)
    monkeypatch.setattr(
        pipeline, "draw_figures", lambda res, hw, dpi=None, workers=None: {"fig1_ep_vs_K.png": PNG_MAGIC}
    )
    monkeypatch.setattr(pipeline, "report_markdown", lambda res, figures: f"report {sorted(figures)}\n")
    return pipeline


def test_reproduce_pipeline_reports_progress_and_writes_at_the_end(tmp_path, monkeypatch):
    pipeline = _fake_reproduce(monkeypatch)
    calls = []
    out = tmp_path / "out"
    res = pipeline.run_reproduce(out, "quick", progress=lambda *a: calls.append(a), workers=1)
    total = calls[0][2]
    assert calls == [("start", 0, total), ("fig1", 2, total), ("table2", 1, total), ("figures", 0, total)]
    from armtraj.reproduce.compute import SIZES, work_units

    assert total == sum(work_units(SIZES["quick"]).values())
    assert sorted(p.name for p in out.iterdir()) == ["fig1_ep_vs_K.png", "report.md", "results.json"]
    assert res["_files"] == sorted(str(out / n) for n in ("fig1_ep_vs_K.png", "report.md", "results.json"))
    assert set(res["timings"]) == {"figures", "total"} and "_handwriting_result" not in res
    with pytest.raises(armtraj.InputError, match=r"^out: cannot create .* parent directory"):
        pipeline.run_reproduce(tmp_path / "a" / "b", "quick", progress=False)


@pytest.mark.parametrize("progress", [True, False])
def test_reproduce_command_prints_the_summary(tmp_path, monkeypatch, capsys, progress):
    _fake_reproduce(monkeypatch)
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--quick", *([] if progress else ["--no-progress"])]) == 0
    stdout, err = capsys.readouterr()
    lines = stdout.splitlines()
    assert lines[0] == "Table 2 (cost, N^2*m^2/s; '-' did not converge):"
    assert "1.500000" in lines[1] and "- (not-converged)" in lines[2]
    assert lines[3].startswith("robustness: FIRM") and lines[3].endswith("1/2 converged")
    assert lines[4] == "handwriting skipped: no LASA data"
    assert lines[5].startswith(f"wrote 3 files to {out} in ")
    assert "WARNING: a converged baseline has a lower cost than ours" in err
    assert ("reproduce" in err.replace("WARNING", "")) == progress  # the progress bar, on stderr only


def _no_work(monkeypatch):
    """Make any computation of ``armtraj reproduce`` fail the test: the checks must come first."""
    import armtraj.reproduce.pipeline as pipeline

    def fail(*args, **kwargs):
        raise AssertionError("the computation started")

    monkeypatch.setattr(pipeline, "run", fail)


def _one_error_line(capsys, needle):
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and err.startswith("armtraj: error: "), err
    assert needle in err and "Traceback" not in err
    return err


def test_reproduce_out_under_a_regular_file_fails_at_once(tmp_path, monkeypatch, capsys):
    # A path under a regular file cannot be created by anyone, root included.
    _no_work(monkeypatch)
    (tmp_path / "file").write_text("x")
    assert main(["reproduce", "--quick", "--no-progress", "--out", str(tmp_path / "file" / "out")]) == 2
    _one_error_line(capsys, "--out: cannot create")
    assert main(["reproduce", "--quick", "--no-progress", "--out", str(tmp_path / "file")]) == 2
    _one_error_line(capsys, "exists and is not a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_reproduce_out_in_a_read_only_directory_fails_at_once(tmp_path, monkeypatch, capsys):
    import os

    _no_work(monkeypatch)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: a read-only mode does not bind (the regular-file test covers root)")
        assert main(["reproduce", "--quick", "--no-progress", "--out", str(ro / "out")]) == 2
        _one_error_line(capsys, "is not writable")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize(
    "workers, shown", [("0", "0"), ("-3", "-3"), ("5000", "5000"), ("two", "'two'"), ("1.5", "1.5")]
)
def test_reproduce_bad_workers(tmp_path, monkeypatch, capsys, workers, shown):
    _no_work(monkeypatch)
    assert main(["reproduce", "--quick", "--no-progress", "--workers", workers, "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, f"--workers: expected an integer from 1 to 1024, got {shown}\n")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_leaves_no_empty_out_directory(tmp_path, monkeypatch, capsys):
    import errno
    import os

    _fake_reproduce(monkeypatch)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)  # the atomic writer syncs every staged file
    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--no-progress", "--out", str(out)]) == 2
    _one_error_line(capsys, "No space left on device")
    assert list(tmp_path.iterdir()) == []  # neither the directory nor a temporary file
    # An --out that existed before is kept (empty, as it was).
    out.mkdir()
    assert main(["reproduce", "--quick", "--no-progress", "--out", str(out)]) == 2
    capsys.readouterr()
    assert out.is_dir() and list(out.iterdir()) == []


def test_an_elbow_outside_its_range_is_said_and_strict_limits_make_it_an_error(tmp_path, capsys):
    args = [
        "solve",
        "--criterion",
        "ctc",
        "--plane",
        "sagittal",
        "--start-angles-deg",
        "33,7",
        "--end-angles-deg",
        "117,5",
        "--duration",
        "0.4",
        "--viscosity",
        "table",
    ]
    out = run_ok(capsys, args)
    assert re.search(r"elbow range\s+-57.7\d? to 7 deg, OUTSIDE \(0, 180\) deg", out)
    js = tmp_path / "r.json"
    assert main(args + ["--strict-limits", "--json", str(js)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--strict-limits" in err and "-57.73" in err
    assert not js.exists()
    ok = run_ok(capsys, ["solve", "--criterion", "ctc", *POS, "--strict-limits"])
    assert re.search(r"elbow range\s+[\d.]+ to [\d.]+ deg, within \(0, 180\) deg", ok)


# --------------------------------------------------------------------------------------------
# signals and a closed pipe: one line, a documented exit code, nothing half-done left behind


def _as_a_shell_starts_it():
    # A shell starts a command with SIGINT at its default and unblocked; a child inherits both from
    # the test process, which need not have them so. Under pytest-xdist, compare twice ran to its end
    # (exit 0, nothing on stderr) through the test's SIGINT, as it does when SIGINT is inherited
    # ignored or blocked (the failure message below shows the test process's state).
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def _cli(args, marker, **kw):
    import os

    env = dict(os.environ, ARMTRAJ_TEST_MARKER=marker)
    return subprocess.Popen(
        [sys.executable, "-m", "armtraj.cli", *args],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_as_a_shell_starts_it,
        **kw,
    )


def _processes_with(marker) -> list:
    import os

    found = []
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                if f"ARMTRAJ_TEST_MARKER={marker}".encode() in open(f"/proc/{pid}/environ", "rb").read():
                    found.append(int(pid))
            except OSError:
                pass
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to look for left-over workers")
@pytest.mark.parametrize("sig,code,word", [("SIGTERM", 143, "terminated"), ("SIGINT", 130, "interrupted")])
def test_a_signal_stops_compare_and_its_workers_with_one_line(tmp_path, sig, code, word):
    import signal
    import time

    from armtraj.analysis import compare as C, recordings as R

    # 120 movements: on a loaded machine (the suite runs on every core) 60 were done before the signal
    recs, arms = C.synthetic_movements("CTC", 120, seed=3)
    (tmp_path / "m.csv").write_text(R.movements_csv_text(recs))
    (tmp_path / "a.toml").write_text(R.arms_toml_text(arms))
    out = tmp_path / "out"
    marker = f"{sig}-{time.time()}"
    p = _cli(
        [
            "compare",
            str(tmp_path / "m.csv"),
            "--arms",
            str(tmp_path / "a.toml"),
            "--out",
            str(out),
            "--workers",
            "2",
            "--no-progress",
        ],
        marker,
        stdout=subprocess.DEVNULL,
    )
    deadline = time.time() + 180  # generous: the machine may be loaded
    while len(_processes_with(marker)) < 3 and time.time() < deadline:  # the parent and its two workers
        time.sleep(0.2)
    assert len(_processes_with(marker)) >= 3, "the workers did not start"
    time.sleep(1.0)
    p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=60)
    here = (signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, []))
    assert p.returncode == code, f"{err!r}; the test process's SIGINT handler and blocked signals: {here}"
    assert err.count("\n") == 1 and word in err and "Traceback" not in err
    time.sleep(0.5)
    assert _processes_with(marker) == [], "workers outlived the command"
    assert not out.exists() or not any(out.iterdir())
    assert not list(tmp_path.rglob("*.tmp")) and not list(tmp_path.rglob(".*tmp*"))


def test_a_closed_stdout_is_no_traceback_and_the_outputs_are_written(tmp_path):
    js = tmp_path / "r.json"
    p = _cli(["solve", "--criterion", "ctc", *POS, "--json", str(js)], "pipe", stdout=subprocess.PIPE)
    p.stdout.close()  # as `armtraj solve ... | head -0` does
    err = p.stderr.read()
    p.wait(timeout=120)
    assert p.returncode in (0, 141) and "Traceback" not in err and "BrokenPipe" not in err
    assert js.exists() and read_json(js)["converged"]
