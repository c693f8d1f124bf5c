"""Property-based fuzzing of the command line and the public API (Hypothesis), and a few fault tests.

The properties (issue #16 item 6):

* the command line exits with 0, 2 or 3 only: whatever the options hold (random numbers and text,
  NaN, inf, huge and tiny values, missing and repeated options), never 1 or a traceback;
* on exit 2 or 3 stderr is exactly one line ``armtraj: error: ...``, or, for an argparse usage
  error, the subcommand's one-line usage followed by that one error line;
* on exit 2 or 3 no file is left in the output directory;
* the public API returns, or raises :class:`armtraj.InputError` / :class:`armtraj.ConvergenceError`,
  and nothing else.

The CLI runs in-process through :func:`armtraj.cli.main` with captured streams (a subprocess per
example would be far too slow). Every test has a fixed budget of examples and is derandomized, so
that CI runs the same examples every time; the whole file takes well under a minute.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import armtraj
from armtraj.cli import main

#: A fixed budget per test; derandomized so that every run tries the same examples.
FUZZ = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    report_multiple_bugs=False,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


# -- running the CLI in-process -----------------------------------------------------------------


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


#: Commands whose usage is one line (so that a usage error is two lines in all).
ONE_LINE_USAGE = ("solve", "via", "reproduce", "warmup")


def check_cli(argv: list[str], outdir: Path) -> int:
    """Run ``argv`` and assert the properties of the module docstring; return the exit code."""
    code, _, err = run_cli(argv)
    assert code in (0, 2, 3), (code, argv, err)
    assert "Traceback" not in err, (argv, err)
    if code != 0:
        lines = err.splitlines()
        command = argv[0] if argv else ""
        if lines and lines[0].startswith("usage:"):  # an argparse usage error: the command's usage, one error
            assert lines[0].startswith(f"usage: armtraj {command} "), (argv, err)
            assert lines[-1].startswith(f"armtraj {command}: error: "), (argv, err)
            assert sum(": error: " in line for line in lines) == 1, (argv, err)
            if command in ONE_LINE_USAGE:
                assert len(lines) == 2, (argv, err)
        else:
            assert len(lines) == 1 and lines[0].startswith("armtraj: error: "), (argv, err)
        assert [p.name for p in outdir.iterdir()] == [], (argv, err)
    return code


# -- strategies: values as a command line receives them (text) -------------------------------------

SPECIAL = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "+inf",
    "1e309",
    "-1e309",
    "1e300",
    "-1e300",
    "1e-300",
    "5e-324",
    "0",
    "-0",
    "0.0",
    "1",
    "-1",
    "",
    " ",
    "1_000",
    "0x10",
    "1e",
    ".",
    "--",
    "١٢",
    "１",
    "9" * 400,
    "1,2",
    "a,b",
]

floats_text = st.floats(allow_nan=True, allow_infinity=True).map(repr)
ints_text = st.integers(-(10**30), 10**30).map(str)
# Text a shell can pass: no NUL, no lone surrogates.
junk = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12)
number = st.one_of(floats_text, ints_text, st.sampled_from(SPECIAL), junk)


def pair(valid: st.SearchStrategy) -> st.SearchStrategy:
    """'a,b' text: mostly plausible numbers, sometimes anything."""
    return st.one_of(
        st.tuples(valid, valid).map(lambda ab: f"{ab[0]!r},{ab[1]!r}"), st.tuples(number, number).map(",".join), number
    )


def option(flag: str, values: st.SearchStrategy) -> st.SearchStrategy:
    """Absent, ``--flag value`` or ``--flag=value``."""
    return st.one_of(st.just([]), values.map(lambda v: [flag, v]), values.map(lambda v: [f"{flag}={v}"]))


hand = pair(st.floats(-0.7, 0.7))
angles = pair(st.floats(-200, 200))
duration = st.one_of(st.floats(0.0005, 2.0).map(repr), number)
# Valid sample counts stay small (a million samples is valid and takes seconds); invalid ones are anything.
samples = st.one_of(st.integers(-5, 400).map(str), st.integers(10**6 - 1, 10**40).map(str), number)
rate = st.one_of(st.floats(0.0, 500.0).map(repr), number)
kinematic = st.sampled_from(["hj", "aj", "hand-jerk", "angle-jerk", "HJ"])
criterion = st.one_of(kinematic, st.sampled_from(["tc", "ctc", "min-effort", ""]), junk)
viscosity = st.one_of(
    st.sampled_from(["gomi-osu", "table", "none", "sticky"]),
    st.tuples(number, number, number, number).map(",".join),
    st.lists(st.floats(-2e3, 2e3), min_size=4, max_size=4).map(lambda v: ",".join(map(repr, v))),
)
arm = st.one_of(st.just("wada2004"), junk.filter(lambda s: not s.startswith("-")), st.just("/no/such/arm.toml"))
plane = st.one_of(st.sampled_from(["horizontal", "sagittal", "h", "s", "frontal"]), junk)


@st.composite
def endpoint_args(draw, criteria=criterion) -> list[str]:
    """--criterion, hand positions or postures (or a mixture, or neither), --duration, arm and sampling options."""
    args = draw(option("--criterion", criteria))
    kind = draw(st.sampled_from(["hand", "angles", "mixed", "none"]))
    if kind in ("hand", "mixed"):
        args += draw(option("--start", hand)) + draw(option("--end", hand))
    if kind in ("angles", "mixed"):
        args += draw(option("--start-angles-deg", angles)) + draw(option("--end-angles-deg", angles))
    args += draw(option("--duration", duration))
    args += draw(option("--plane", plane)) + draw(option("--arm", arm))
    args += draw(option("--viscosity", viscosity))
    args += draw(option("--samples", samples)) + draw(option("--rate", rate))
    args += draw(option("--certificate", st.one_of(st.sampled_from(["auto", "cost", "residual"]), junk)))
    if draw(st.booleans()):
        args += ["--strict-limits"]
    return args


def outputs(outdir: Path) -> list[str]:
    return ["--json", str(outdir / "r.json"), "--csv", str(outdir / "r.csv")]


# -- the CLI: solve and via -------------------------------------------------------------------------


@FUZZ
@given(
    endpoint_args(criteria=st.one_of(kinematic, junk)),
    option("--method", st.one_of(st.sampled_from(["galerkin", "wada2001", "newton"]), junk)),
    option("--basis-size", st.one_of(st.just("auto"), ints_text, number)),
    st.lists(st.sampled_from(["--bogus", "--samples", "x", "--json", "-"]), max_size=1),
)
def test_solve_cli_never_crashes(tmp_path_factory, args, method, basis, extra):
    # hj and aj (closed forms) keep the budget for many option combinations
    with tempfile.TemporaryDirectory(dir=tmp_path_factory.getbasetemp()) as d:
        out = Path(d)
        code = check_cli(["solve", *args, *method, *basis, *extra, *outputs(out)], out)
        if code == 0:
            assert sorted(p.name for p in out.iterdir()) == ["r.csv", "r.json"]


@settings(FUZZ, max_examples=12)
@given(
    criterion=st.sampled_from(["tc", "ctc"]),
    start=st.tuples(st.floats(20, 120), st.floats(10, 170)),
    end=st.tuples(st.floats(20, 120), st.floats(10, 170)),
    T=st.one_of(st.floats(0.001, 3.0), st.sampled_from([0.001, 1000.0, 1e-4, 1e4, math.nan])),
    basis=st.sampled_from(["4", "8", "12", "auto", "3", "201"]),
    visc=st.sampled_from(
        [
            [],
            ["--viscosity", "table"],
            ["--viscosity", "1000,0,0,1000"],
            ["--viscosity", "0,0,0,0"],
            ["--viscosity", "none"],
        ]
    ),
)
def test_torque_change_cli_exits_0_2_or_3(tmp_path_factory, criterion, start, end, T, basis, visc):
    # Valid dynamic problems at the edges of the ranges: they converge, or exit 3, or are refused (2).
    with tempfile.TemporaryDirectory(dir=tmp_path_factory.getbasetemp()) as d:
        out = Path(d)
        check_cli(
            [
                "solve",
                "--criterion",
                criterion,
                "--start-angles-deg",
                f"{start[0]!r},{start[1]!r}",
                "--end-angles-deg",
                f"{end[0]!r},{end[1]!r}",
                "--duration",
                repr(T),
                "--basis-size",
                basis,
                "--samples",
                "11",
                *visc,
                *outputs(out),
            ],
            out,
        )


via_point = st.one_of(
    st.tuples(st.floats(-0.4, 0.4), st.floats(0.1, 0.6)).map(lambda p: f"{p[0]!r},{p[1]!r}"),
    st.tuples(st.floats(-0.4, 0.4), st.floats(0.1, 0.6), st.floats(-0.5, 1.5)).map(
        lambda p: f"{p[0]!r},{p[1]!r}@{p[2]!r}"
    ),
    st.tuples(number, number).map(",".join),
    st.tuples(pair(st.floats()), number).map("@".join),
    junk,
)
VIA_FILES = {
    "ok": "x,y,t\n0.05,0.48,0.3\n",
    "nan": "x,y\nnan,0.4\n",
    "empty": "",
    "junk": "\x7f\x00\xff,\n",
    "huge": "x,y,t\n1e308,1e308,1e308\n",
    "units": "x_m,y_m\n0.05,0.48\n",
}


@settings(FUZZ, max_examples=40)
@given(
    endpoint_args(criteria=st.one_of(kinematic, junk)),
    st.lists(via_point, max_size=3).map(lambda vs: [a for v in vs for a in ("--via", v)]),
    st.one_of(st.none(), st.sampled_from(sorted(VIA_FILES) + ["absent"])),
    option("--times", st.one_of(st.sampled_from(["given", "wada2004", "optimal"]), junk)),
    option("--initial-times", st.one_of(st.sampled_from(["uniform", "random", "given"]), junk)),
    option("--seed", st.one_of(st.integers(-3, 2**33).map(str), number)),
    option("--beta", st.one_of(st.floats(0, 2).map(repr), number)),
    option("--basis-size", st.one_of(st.just("auto"), number)),
    st.booleans(),
)
def test_via_cli_never_crashes(tmp_path_factory, args, vias, via_file, times, initial, seed, beta, basis, allow):
    with tempfile.TemporaryDirectory(dir=tmp_path_factory.getbasetemp()) as d:
        root = Path(d)
        files, out = root / "in", root / "out"
        files.mkdir()
        out.mkdir()
        for name, text in VIA_FILES.items():
            (files / f"{name}.csv").write_text(text, encoding="utf-8", errors="surrogateescape")
        files_args = [] if via_file is None else ["--via-file", str(files / f"{via_file}.csv")]
        extra = ["--allow-unconverged-times"] if allow else []
        check_cli(
            ["via", *args, *vias, *files_args, *times, *initial, *seed, *beta, *basis, *extra, *outputs(out)], out
        )


# -- the CLI: the numeric options of extract, compare and handwriting, through their parsers ----------

RECORDING = "t,x,y\n" + "".join(
    f"{t:.3f},{-0.1 + 0.3 * s:.6f},{0.35 + 0.1 * s:.6f}\n"
    for t, s in ((k / 200, (10 * (k / 100) ** 3 - 15 * (k / 100) ** 4 + 6 * (k / 100) ** 5)) for k in range(101))
)


#: The numeric options of each analysis command.
NUMERIC = {
    "extract": ["--tolerance", "--scale", "--offset", "--cutoff", "--demo"],
    "compare": ["--cutoff-hz", "--filter-order", "--grid", "--alpha", "--workers", "--max-paths"],
    "handwriting": [
        "--tolerance",
        "--scale",
        "--offset",
        "--cutoff",
        "--demo",
        "--seed",
        "--sets",
        "--iterations",
        "--beta",
        "--workers",
    ],
}


@st.composite
def analysis_command(draw):
    command = draw(st.sampled_from(sorted(NUMERIC)))
    flags = st.one_of(st.sampled_from(NUMERIC[command]), st.sampled_from(["--samples", "--grid"]))
    return command, draw(st.lists(st.tuples(flags, number), max_size=4))


@settings(FUZZ, max_examples=60)
@given(analysis_command())
def test_analysis_options_never_crash(tmp_path_factory, command_opts):
    command, opts = command_opts
    # Options that the command does not have are usage errors; every value reaches its parser before
    # the (missing) input file is read, so each example is fast and must end in one clean line.
    with tempfile.TemporaryDirectory(dir=tmp_path_factory.getbasetemp()) as d:
        root = Path(d)
        out = root / "out"
        out.mkdir()
        argv = [command, str(root / "missing.csv")]
        if command != "extract":
            argv += ["--out", str(out / "dir")]
        for flag, value in opts:
            argv += [f"{flag}={value}"]
        code = check_cli(argv, out)
        assert code == 2


# -- the public API -----------------------------------------------------------------------------------

anything = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(),
    st.text(max_size=8),
    st.complex_numbers(max_magnitude=1e3),
    st.lists(st.floats(), max_size=5),
    st.lists(st.lists(st.floats(), min_size=2, max_size=2), max_size=3),
    st.just(np.float64(0.245)),
    st.just(np.array([np.nan, 1.0])),
    st.just(np.int64(7)),
    st.just(object()),
)
# Values of the types the API documents (numbers, None, text, sequences of numbers), malformed or not.
typed = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(),
    st.text(max_size=8),
    st.tuples(st.floats(), st.floats()),
    st.just(np.float64(0.245)),
    st.just(np.int64(7)),
)
near = st.one_of(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)), anything)
near_typed = st.one_of(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)), typed)


#: Settings of the API tests: no shrinking (it would only cost time on a failure), a smaller budget.
NO_SHRINK = dict(phases=[Phase.explicit, Phase.generate])


def api_call(fn, *args, **kwargs):
    """Call ``fn``: it returns, or raises InputError or ConvergenceError (with a one-line-able message)."""
    try:
        with np.errstate(all="ignore"):
            return fn(*args, **kwargs)
    except (armtraj.InputError, armtraj.ConvergenceError) as exc:
        assert str(exc).strip(), fn
        assert len(str(exc)) < 5000, str(exc)[:300]  # a message, not an array dump
        return None


@settings(FUZZ, **NO_SHRINK)
@given(
    crit=st.one_of(st.sampled_from(["hj", "aj"]), anything),
    start=near,
    end=near,
    T=st.one_of(st.floats(0.05, 2.0), anything),
    samples=st.one_of(st.integers(2, 300), anything),
    plane=st.one_of(st.just("horizontal"), anything),
    visc=st.one_of(st.none(), anything),
)
def test_api_solve(crit, start, end, T, samples, plane, visc):
    api_call(armtraj.solve, crit, start=start, end=end, duration=T, samples=samples, plane=plane, viscosity=visc)


@settings(FUZZ, max_examples=30, **NO_SHRINK)
@given(
    crit=st.one_of(st.sampled_from(["hj", "aj"]), anything),
    starts=st.one_of(st.lists(near, max_size=3), anything),
    ends=st.one_of(st.lists(near, max_size=3), anything),
    T=st.one_of(st.lists(st.floats(), max_size=3), anything),
)
def test_api_solve_many(crit, starts, ends, T):
    api_call(armtraj.solve_many, crit, starts, ends, T, workers=1)


@settings(FUZZ, max_examples=30, **NO_SHRINK)
@given(
    crit=st.sampled_from(["hj", "aj"]),
    via=st.one_of(st.lists(near, max_size=2), anything),
    via_times=st.one_of(st.none(), st.lists(st.floats(), max_size=2), anything),
    seed=st.one_of(st.none(), anything),
    times=st.sampled_from([None, "given", "optimal", "bogus"]),
)
def test_api_solve_via(crit, via, via_times, seed, times):
    api_call(
        armtraj.solve_via,
        crit,
        start=(-0.15, 0.35),
        end=(0.2, 0.4),
        duration=0.77,
        via=via,
        via_times=via_times,
        seed=seed,
        times=times,
        samples=11,
        time_options=armtraj.TimeOptions(max_iter=5),
    )


@FUZZ
@given(
    kw=st.dictionaries(
        st.sampled_from(
            [
                "method",
                "basis_size",
                "ep_tol",
                "tol",
                "max_iter",
                "collocation_points",
                "viscosity_tol",
                "viscosity_max_iter",
                "auto_sizes",
                "certify",
                "certificate",
                "cost_tol",
                "cost_sizes",
            ]
        ),
        anything,
        max_size=3,
    ),
    tkw=st.dictionaries(st.sampled_from(["beta", "time_tol", "max_iter", "min_fraction"]), anything, max_size=2),
    akw=st.dictionaries(
        st.sampled_from(["M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2", "B11", "B12"]),
        st.one_of(st.floats(), st.sampled_from([1e300, 1e-300, -1.0, 0.0])),
        max_size=3,
    ),
)
def test_api_options_and_arm(kw, tkw, akw):
    api_call(armtraj.SolverOptions, **kw)
    api_call(armtraj.TimeOptions, **tkw)
    arm = api_call(armtraj.Arm, **akw)
    if arm is not None:  # an accepted arm plans a movement or refuses it cleanly
        api_call(armtraj.solve, "aj", start_angles=(0.3, 1.5), end_angles=(0.9, 1.0), duration=0.5, arm=arm, samples=5)


# -- fault tests, in subprocesses --------------------------------------------------------------------


def _cli_process(args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "armtraj.cli", *args], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, **kw
    )


def _group_members(pgid: int) -> list[int]:
    """Processes of the process group ``pgid`` (``ps``; zombies count as ended)."""
    ps = subprocess.run(["ps", "-e", "-o", "pid=,pgid=,stat="], capture_output=True, text=True, check=True)
    return [
        int(pid)
        for pid, g, stat in (line.split()[:3] for line in ps.stdout.splitlines() if line.strip())
        if int(g) == pgid and not stat.startswith("Z")
    ]


@pytest.mark.skipif(subprocess.run(["which", "ps"], capture_output=True).returncode != 0, reason="needs ps")
def test_sigterm_to_compare_with_workers_leaves_no_process(tmp_path):
    from armtraj.analysis import compare as C, recordings as R

    recs, arms = C.synthetic_movements("CTC", 60, seed=3)
    (tmp_path / "m.csv").write_text(R.movements_csv_text(recs))
    (tmp_path / "a.toml").write_text(R.arms_toml_text(arms))
    out = tmp_path / "out"
    # Its own session: the command and its pool workers form one process group, that of its pid.
    p = _cli_process(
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
        start_new_session=True,
    )
    try:
        deadline = time.time() + 180  # generous: the machine may be loaded
        while len(_group_members(p.pid)) < 3 and time.time() < deadline:  # the parent and two workers
            time.sleep(0.2)
        assert len(_group_members(p.pid)) >= 3, "the workers did not start"
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, err
    assert err.count("\n") == 1 and "terminated" in err and "Traceback" not in err
    deadline = time.time() + 10
    while _group_members(p.pid) and time.time() < deadline:
        time.sleep(0.2)
    assert _group_members(p.pid) == [], "worker processes outlived the command"
    assert not out.exists() or not any(out.iterdir())
    assert not list(tmp_path.rglob("*.tmp"))


def _unwritable_out_args(tmp_path, command):
    # A regular file as the parent: unwritable for root too (a read-only mode would not bind for root).
    (tmp_path / "file").write_text("x")
    (tmp_path / "m.csv").write_text(RECORDING)
    target = str(tmp_path / "file" / "out")
    return {
        "reproduce": ["reproduce", "--quick", "--no-progress", "--out", target],
        "handwriting": ["handwriting", str(tmp_path / "m.csv"), "--no-progress", "--out", target],
        "compare": ["compare", str(tmp_path / "m.csv"), "--no-progress", "--out", target],
    }[command]


def test_out_under_an_unwritable_parent_fails_at_once_in_a_process(tmp_path):
    # handwriting used to compute for 74 s, then crash in mkdir
    t0 = time.perf_counter()
    p = _cli_process(_unwritable_out_args(tmp_path, "handwriting"))
    _, err = p.communicate(timeout=120)
    elapsed = time.perf_counter() - t0
    assert p.returncode == 2, err
    assert err.count("\n") == 1 and err.startswith("armtraj: error: --out: cannot create") and "Traceback" not in err
    assert elapsed < 45, f"handwriting took {elapsed:.0f} s before refusing --out"  # no computation first
    assert sorted(os.listdir(tmp_path)) == ["file", "m.csv"]


@pytest.mark.parametrize("command", ["reproduce", "handwriting", "compare"])
def test_out_under_an_unwritable_parent_fails_at_once(tmp_path, command):
    t0 = time.perf_counter()
    code, out, err = run_cli(_unwritable_out_args(tmp_path, command))
    assert code == 2 and out == "", err
    assert err.count("\n") == 1 and err.startswith("armtraj: error: --out: cannot create"), err
    assert time.perf_counter() - t0 < 5
    assert sorted(os.listdir(tmp_path)) == ["file", "m.csv"]


@FUZZ
@given(
    crit=st.one_of(st.sampled_from(["hj", "aj"]), typed),
    start=near_typed,
    end=near_typed,
    T=st.one_of(st.floats(0.05, 2.0), typed),
    samples=st.one_of(st.integers(2, 300), typed),
    plane=st.one_of(st.just("horizontal"), typed),
    visc=typed,
)
def test_api_solve_typed(crit, start, end, T, samples, plane, visc):
    api_call(armtraj.solve, crit, start=start, end=end, duration=T, samples=samples, plane=plane, viscosity=visc)


@settings(FUZZ, max_examples=30, **NO_SHRINK)
@given(
    crit=st.sampled_from(["hj", "aj"]),
    via=st.one_of(st.lists(near_typed, max_size=2), typed),
    via_times=st.one_of(st.lists(st.floats(), max_size=2), typed),
    seed=typed,
    times=st.sampled_from([None, "given", "optimal", "bogus"]),
)
def test_api_solve_via_typed(crit, via, via_times, seed, times):
    api_call(
        armtraj.solve_via,
        crit,
        start=(-0.15, 0.35),
        end=(0.2, 0.4),
        duration=0.77,
        via=via,
        via_times=via_times,
        seed=seed,
        times=times,
        samples=11,
        time_options=armtraj.TimeOptions(max_iter=5),
    )
