"""``armtraj via``: via-point movements on the command line, run in-process through ``armtraj.cli.app``."""

import re

import numpy as np
import pytest

import armtraj
from armtraj.cli.app import main
from armtraj.io.results import read_csv, read_json

START, END, T = (-0.15, 0.35), (0.20, 0.40), 0.77
VIA = [(0.05, 0.48), (0.15, 0.46)]
POS = ["--start", "-0.15,0.35", "--end", "0.20,0.40", "--duration", "0.77"]
VIA_KEYS = {
    "via_times",
    "segment_costs",
    "time_iterations",
    "cost_history",
    "dt_std_history",
    "via",
    "via_angles",
    "times_method",
    "initial_times",
    "time_converged",
    "duration_gradient",
    "knot_jumps",
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def outputs(tmp_path, convergence=True):
    paths = {k: tmp_path / f"out.{ext}" for k, ext in (("json", "json"), ("csv", "csv"), ("plot", "png"))}
    flags = ["--json", str(paths["json"]), "--csv", str(paths["csv"]), "--plot", str(paths["plot"])]
    if convergence:
        paths["convergence_plot"] = tmp_path / "conv.png"
        flags += ["--convergence-plot", str(paths["convergence_plot"])]
    return flags, paths


def run_ok(capsys, args):
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    return out


def _equal(a, b, key):
    if isinstance(b, dict):
        assert set(a) == set(b), key
        for k in b:
            _equal(a[k], b[k], f"{key}.{k}")
    elif isinstance(b, list) and b and isinstance(b[0], dict):
        assert len(a) == len(b), key
        for x, y in zip(a, b, strict=True):
            _equal(x, y, key)
    elif isinstance(b, (list, tuple)):
        np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float), err_msg=key)
    elif isinstance(b, float) and not np.isfinite(b):
        assert a is None, key
    else:
        assert a == b, key


def check_round_trip(paths, expected):
    """JSON equals solve_via's result; CSV columns equal the JSON arrays; PNGs are PNGs."""
    d = read_json(paths["json"])
    exp = expected.to_dict()
    assert VIA_KEYS <= set(d)
    assert set(d) - {"provenance"} == set(exp)  # the file also records what produced it
    for k, v in exp.items():
        if k == "solve_time_s":
            assert d[k] > 0
        elif k == "knot_jumps":  # NaN (the hand-jerk 4th derivative) is written as null
            np.testing.assert_array_equal(np.array(d[k], dtype=float), np.asarray(v, float), err_msg=k)
        else:
            _equal(d[k], v, k)
    cols = read_csv(paths["csv"])
    assert list(cols) == ["t_s", "theta1_rad", "theta2_rad", "x_m", "y_m", "speed_m_per_s", "tau1_Nm", "tau2_Nm"]
    theta, hand, torque = (np.asarray(d[k]) for k in ("theta", "hand", "torque"))
    np.testing.assert_array_equal(cols["t_s"], d["t"])
    np.testing.assert_array_equal(cols["theta1_rad"], theta[:, 0])
    np.testing.assert_array_equal(cols["theta2_rad"], theta[:, 1])
    np.testing.assert_array_equal(cols["x_m"], hand[:, 0])
    np.testing.assert_array_equal(cols["y_m"], hand[:, 1])
    np.testing.assert_array_equal(cols["speed_m_per_s"], d["speed"])
    np.testing.assert_array_equal(cols["tau1_Nm"], torque[:, 0])
    np.testing.assert_array_equal(cols["tau2_Nm"], torque[:, 1])
    for key in ("plot", "convergence_plot"):
        if key in paths:
            png = paths[key].read_bytes()
            assert png[:8] == PNG_MAGIC and 10_000 < len(png) < 2_000_000
    return d


# -- successful runs --------------------------------------------------------------------------


def test_given_times_round_trip(tmp_path, capsys):
    flags, paths = outputs(tmp_path)
    out = run_ok(
        capsys, ["via", "--criterion", "hj", *POS, "--via", "0.05,0.48@0.3", "--via", "0.15,0.46@0.55", *flags]
    )
    expected = armtraj.solve_via("hj", START, END, T, VIA, via_times=[0.3, 0.55])
    d = check_round_trip(paths, expected)
    assert d["times_method"] == "given" and d["via_times"] == [0.3, 0.55] and d["time_iterations"] == 0
    assert len(d["segment_costs"]) == 3
    assert d["via"] == [{"t": 0.3, "x": 0.05, "y": 0.48}, {"t": 0.55, "x": 0.15, "y": 0.46}]
    for word in (
        "via point 1",
        "via point 2",
        "via times",
        "0.3, 0.55 s",
        "segment costs",
        "time method",
        "given",
        "m^2/s^5",
    ):
        assert word in out, word
    for p in paths.values():
        assert f"wrote {p}" in out


def test_optimal_times_round_trip(tmp_path, capsys):
    """Untimed via points: the default is --times optimal from uniform initial times."""
    flags, paths = outputs(tmp_path)
    out = run_ok(capsys, ["via", "--criterion", "aj", *POS, "--via", "0.05,0.48", "--samples", "41", *flags])
    expected = armtraj.solve_via("aj", START, END, T, VIA[:1], samples=41)
    d = check_round_trip(paths, expected)
    assert d["times_method"] == "optimal" and d["time_converged"] is True and d["time_iterations"] > 0
    assert d["initial_times"] == [pytest.approx(T / 2)]
    assert len(d["cost_history"]) == len(d["dt_std_history"]) >= 2
    g = d["duration_gradient"]
    assert g[0] == pytest.approx(g[1], rel=1e-5)  # optimality: equal dC*/dt_i
    for word in ("time method", "optimal", "time iterations", "initial times"):
        assert word in out, word
    assert re.search(r"times converged\s+yes", out)


def test_ctc_wada2004_small_beta_round_trip(tmp_path, capsys):
    flags, paths = outputs(tmp_path)
    args = [
        "via",
        "--criterion",
        "ctc",
        *POS,
        "--via",
        "0.05,0.48@0.25",
        "--times",
        "wada2004",
        "--beta",
        "0.2",
        "--samples",
        "21",
        "--certificate",
        "residual",
        *flags,
    ]
    out = run_ok(capsys, args)
    expected = armtraj.solve_via(
        "ctc",
        START,
        END,
        T,
        VIA[:1],
        via_times=[0.25],
        times="wada2004",
        samples=21,
        time_options=armtraj.TimeOptions(beta=0.2),
        options=armtraj.SolverOptions(certificate="residual"),
    )
    d = check_round_trip(paths, expected)
    assert d["converged"] and d["time_converged"] and d["initial_times"] == [0.25]
    assert len(d["cost_history"]) == d["time_iterations"] + 1
    for word in ("wada2004", "beta", "0.2 s", "N^2*m^2/s", "|E|max"):
        assert word in out, word
    assert re.search(r"times converged\s+yes", out)


def test_via_option_and_file_agree(tmp_path, capsys):
    (tmp_path / "via.csv").write_text("x,y,t\n0.05,0.48,0.3\n0.15,0.46,0.55\n")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    run_ok(
        capsys,
        ["via", "--criterion", "aj", *POS, "--via", "0.05,0.48@0.3", "--via", "0.15,0.46@0.55", "--json", str(a)],
    )
    run_ok(capsys, ["via", "--criterion", "aj", *POS, "--via-file", str(tmp_path / "via.csv"), "--json", str(b)])
    da, db = read_json(a), read_json(b)
    for k in da:
        if k != "solve_time_s":
            assert da[k] == db[k], k


def test_via_file_units_in_header_and_no_times(tmp_path, capsys):
    """Column names with units, any order, no t column: the times are optimized."""
    (tmp_path / "via.csv").write_text("y_m, x_m\n0.48, 0.05\n")
    run_ok(
        capsys,
        ["via", "--criterion", "aj", *POS, "--via-file", str(tmp_path / "via.csv"), "--json", str(tmp_path / "r.json")],
    )
    d = read_json(tmp_path / "r.json")
    assert d["via"][0]["x"] == 0.05 and d["via"][0]["y"] == 0.48 and d["times_method"] == "optimal"


def test_initial_times_and_seed(tmp_path, capsys):
    base = ["via", "--criterion", "aj", *POS, "--via", "0.05,0.48@0.25", "--via", "0.15,0.46@0.5"]
    run_ok(capsys, [*base, "--times", "optimal", "--json", str(tmp_path / "g.json")])
    assert read_json(tmp_path / "g.json")["initial_times"] == [0.25, 0.5]  # given times start the search
    run_ok(
        capsys,
        [*base, "--times", "optimal", "--initial-times", "random", "--seed", "3", "--json", str(tmp_path / "r.json")],
    )
    d = read_json(tmp_path / "r.json")
    exp = armtraj.solve_via("aj", START, END, T, VIA, times="optimal", initial_times="random", seed=3)
    assert d["initial_times"] == exp.initial_times.tolist() and d["via_times"] == exp.via_times.tolist()


def test_negative_via_coordinate(tmp_path, capsys):
    out = run_ok(capsys, ["via", "--criterion", "hj", *POS, "--via", "-0.05,0.45@0.3"])
    assert "(-0.05, 0.45) m at t = 0.3 s" in out


def test_allow_unconverged_times(tmp_path, capsys):
    """hj with the paper's beta = 0.65 s on this 0.77 s movement: a 2-cycle; outputs written with a warning."""
    flags, paths = outputs(tmp_path)
    code = main(
        [
            "via",
            "--criterion",
            "hj",
            *POS,
            "--via",
            "0.05,0.48@0.25",
            "--times",
            "wada2004",
            "--allow-unconverged-times",
            *flags,
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0
    assert len(err.strip().splitlines()) == 1 and err.startswith("armtraj: warning:")
    d = read_json(paths["json"])
    assert d["status"] == "times-not-converged" and d["time_converged"] is False and d["converged"] is False
    assert re.search(r"times converged\s+no", out)
    for p in paths.values():
        assert p.read_bytes()


def test_help(capsys):
    with pytest.raises(SystemExit) as e:
        armtraj.cli.build_parser().parse_args(["via", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for word in (
        "--via X,Y[@t]",
        "--via-file",
        "--times",
        "--beta",
        "--convergence-plot",
        "--allow-unconverged-times",
        "(s)",
        "(m)",
    ):
        assert word in out, word


# -- errors -----------------------------------------------------------------------------------

BASE = ["via", "--criterion", "hj", *POS]

BAD = {
    "decreasing-times": (["--via", "0.05,0.48@0.5", "--via", "0.15,0.46@0.4"], "strictly increasing"),
    "time-after-end": (["--via", "0.05,0.48@0.8"], "inside (0, 0.77)"),
    "time-zero": (["--via", "0.05,0.48@0"], "strictly increasing"),
    "bad-time": (["--via", "0.05,0.48@soon"], "expected a number (s)"),
    "inf-time": (["--via", "0.05,0.48@inf"], "finite"),
    "unreachable": (["--via", "0.05,0.98@0.3"], "outside the reachable annulus"),
    "same-place": (["--via", "0.05,0.48@0.3", "--via", "0.05,0.48@0.5"], "same place"),
    "at-end": (["--via", "0.2,0.4"], "same place"),
    "mixed-times": (["--via", "0.05,0.48@0.3", "--via", "0.15,0.46"], "no time while others do"),
    "given-no-times": (["--via", "0.05,0.48", "--times", "given"], "--times given needs a time"),
    "initial-given-no-times": (["--via", "0.05,0.48", "--initial-times", "given"], "needs a time"),
    "bad-times-method": (["--via", "0.05,0.48", "--times", "paper"], "--times: expected one of"),
    "bad-initial": (["--via", "0.05,0.48", "--initial-times", "middle"], "--initial-times: expected one of"),
    "bad-beta": (["--via", "0.05,0.48@0.3", "--times", "wada2004", "--beta", "0"], "--beta"),
    "bad-seed": (["--via", "0.05,0.48", "--initial-times", "random", "--seed", "x"], "--seed"),
    "via-one-number": (["--via", "0.05"], "expected 2 comma-separated numbers"),
    "no-via": ([], "at least one via point"),
    "via-and-file": (["--via", "0.05,0.48", "--via-file", "{dir}/ok.csv"], "not both"),
    "file-missing-column": (["--via-file", "{dir}/nox.csv"], "missing column(s) x"),
    "file-unknown-column": (["--via-file", "{dir}/extra.csv"], "unknown column"),
    "file-non-numeric": (["--via-file", "{dir}/text.csv"], "expected a number"),
    "file-nan": (["--via-file", "{dir}/nan.csv"], "finite"),
    "file-mixed-times": (["--via-file", "{dir}/mixed.csv"], "no time while others do"),
    "file-ragged": (["--via-file", "{dir}/ragged.csv"], "fields, expected"),
    "file-empty": (["--via-file", "{dir}/empty.csv"], "empty"),
    "file-header-only": (["--via-file", "{dir}/header.csv"], "no via point"),
    "file-absent": (["--via-file", "{dir}/absent.csv"], "cannot read"),
    "file-bad-times": (["--via-file", "{dir}/late.csv"], "strictly increasing"),
    "no-duration": (["--via", "0.05,0.48"], "--duration"),
    # bounds: the flag is named and the value shown as typed, a plain number
    "beta-nan": (
        ["--via", "0.05,0.48@0.3", "--times", "wada2004", "--beta", "nan"],
        "--beta: expected a number in (0, 1000] (s), got nan",
    ),
    "beta-huge": (["--via", "0.05,0.48@0.3", "--times", "wada2004", "--beta", "1e300"], "got 1e300"),
    "seed-negative": (
        ["--via", "0.05,0.48", "--initial-times", "random", "--seed", "-1"],
        "--seed: expected an integer from 0 to 4294967295, got -1",
    ),
    "seed-huge": (["--via", "0.05,0.48", "--initial-times", "random", "--seed", "99999999999"], "--seed"),
    "samples-huge": (["--via", "0.05,0.48", "--samples", "1000001"], "--samples: expected an integer from 2"),
    "rate-and-samples": (["--via", "0.05,0.48", "--samples", "11", "--rate", "100"], "not both"),
    "rate-zero": (["--via", "0.05,0.48", "--rate", "0"], "--rate: expected a finite number > 0 (Hz), got 0"),
    "basis-size-small": (
        ["--via", "0.05,0.48", "--basis-size", "3"],
        "--basis-size: expected auto or an integer from 4 to 200 (the basis size K), got 3",
    ),
    "viscosity-huge": (["--via", "0.05,0.48", "--viscosity", "1e5,0,0,1"], "--viscosity: expected numbers"),
    "via-time-nan": (["--via", "0.05,0.48@nan"], "finite"),
}

FILES = {
    "ok.csv": "x,y\n0.05,0.48\n",
    "nox.csv": "y,t\n0.48,0.3\n",
    "extra.csv": "x,y,speed\n0.05,0.48,1\n",
    "text.csv": "x,y,t\n0.05,zero,0.3\n",
    "nan.csv": "x,y,t\n0.05,NaN,0.3\n",
    "mixed.csv": "x,y,t\n0.05,0.48,0.3\n0.15,0.46,\n",
    "ragged.csv": "x,y,t\n0.05,0.48\n",
    "empty.csv": "",
    "header.csv": "x,y,t\n",
    "late.csv": "x,y,t\n0.05,0.48,0.5\n0.15,0.46,0.3\n",
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input(tmp_path, capsys, case):
    extra, fragment = BAD[case]
    indir = tmp_path / "in"
    indir.mkdir()
    for name, text in FILES.items():
        (indir / name).write_text(text)
    outdir = tmp_path / "out"
    outdir.mkdir()
    flags, _ = outputs(outdir)
    base = (
        BASE if case != "no-duration" else ["via", "--criterion", "hj", "--start", "-0.15,0.35", "--end", "0.20,0.40"]
    )
    code = main([*base, *[a.replace("{dir}", str(indir)) for a in extra], *flags])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armtraj: error: "), err
    assert fragment in lines[0], lines[0]
    assert list(outdir.iterdir()) == []


def test_rate_instead_of_samples(tmp_path, capsys):
    js = tmp_path / "r.json"
    run_ok(capsys, ["via", "--criterion", "hj", *POS, "--via", "0.05,0.48@0.3", "--rate", "100", "--json", str(js)])
    t = np.asarray(read_json(js)["t"])
    assert len(t) == round(0.77 * 100) + 1 == 78
    np.testing.assert_allclose(np.diff(t), 0.01, rtol=1e-12)


def test_unknown_option_prints_the_via_usage(capsys):
    assert main(["via", "--criterion", "hj", *POS, "--via", "0.05,0.48", "--vias", "1"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("usage: armtraj via --criterion CRITERION (--start X,Y --end X,Y | ")
    assert "(--via X,Y[@t] ... | --via-file FILE.csv) [options]" in lines[0]
    assert lines[1] == "armtraj via: error: unrecognized arguments: --vias 1"


def test_a_fixed_basis_too_small_is_named(tmp_path, capsys):
    js = tmp_path / "r.json"
    code = main(["via", "--criterion", "tc", *POS, "--via", "0.05,0.48@0.3", "--basis-size", "4", "--json", str(js)])
    err = capsys.readouterr().err
    assert code == 3 and err.count("\n") == 1
    assert "K = 4" in err and "--basis-size 4 is too small" in err and not js.exists()


def test_non_converging_times_exit_3(tmp_path, capsys):
    """The paper's iteration with beta = 0.65 s on a 0.77 s movement falls into a 2-cycle (hj)."""
    flags, _ = outputs(tmp_path)
    code = main([*BASE, "--via", "0.05,0.48@0.25", "--times", "wada2004", *flags])
    out, err = capsys.readouterr()
    assert code == 3 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armtraj: error: ")
    assert "times-not-converged" in lines[0] and "--allow-unconverged-times" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_non_converging_solve_exit_3_even_when_allowed(tmp_path, capsys):
    """A fixed K too small for ctc: the solve itself fails; --allow-unconverged-times does not hide that."""
    flags, _ = outputs(tmp_path, convergence=False)
    code = main(
        [
            "via",
            "--criterion",
            "ctc",
            *POS,
            "--via",
            "0.05,0.48@0.25",
            "--basis-size",
            "4",
            "--allow-unconverged-times",
            *flags,
        ]
    )
    _, err = capsys.readouterr()
    assert code == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armtraj: error: ") and "did not converge" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_convergence_plot_needs_a_figure_format(tmp_path, capsys):
    code = main([*BASE, "--via", "0.05,0.48@0.3", "--convergence-plot", str(tmp_path / "c.gif")])
    _, err = capsys.readouterr()
    assert code == 2 and "--convergence-plot:" in err and ".png, .pdf or .svg" in err
    assert list(tmp_path.iterdir()) == []


def test_solve_still_works(tmp_path, capsys):
    out = run_ok(capsys, ["solve", "--criterion", "hj", *POS, "--plot", str(tmp_path / "s.png")])
    assert "via" not in out and (tmp_path / "s.png").read_bytes()[:8] == PNG_MAGIC


def test_convergence_is_the_librarys_verdict(tmp_path, capsys, monkeypatch):
    """--allow-unconverged-times accepts the status times-not-converged as such (no re-derived residual test)."""
    import dataclasses

    import armtraj.cli.via as cli_via

    real = cli_via.solve_via

    def times_not_converged(**kw):
        r = real(**kw)
        return dataclasses.replace(
            r, converged=False, status="times-not-converged", time_converged=False, ep_residual_rel=1.0
        )  # far above any ep_tol: the CLI must not look

    monkeypatch.setattr(cli_via, "solve_via", times_not_converged)
    argv = ["via", "--criterion", "hj", *POS, "--via", "0.05,0.48@0.3", "--json", str(tmp_path / "r.json")]
    assert main(argv) == 3
    assert "(--allow-unconverged-times writes the outputs anyway)" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()
    assert main(argv + ["--allow-unconverged-times"]) == 0
    out, err = capsys.readouterr()
    assert err.startswith("armtraj: warning: the via-time optimization (given) did not converge")
    assert (tmp_path / "r.json").exists()
