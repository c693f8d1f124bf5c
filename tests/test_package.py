"""The package as a user receives it: metadata, licence, sdist content, entry points, example data,
and the provenance every output file records (issue 15, item 3)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tarfile
import tomllib
from pathlib import Path

import numpy as np
import pytest

import armtraj
from armtraj.analysis import recordings as R
from armtraj.io.results import read_csv, read_json, read_provenance
from armtraj.analysis.via_points import read_via_points

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
BIN = Path(sys.executable).parent


# -- metadata and licence ------------------------------------------------------------------------


def test_license_file_and_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n") and "Copyright (c) 2026 the armtraj developers" in text
    project = PYPROJECT["project"]
    assert project["license"] == "MIT"
    # an SPDX licence expression needs setuptools >= 77 (PEP 639), and forbids License classifiers
    assert any(
        re.fullmatch(r"setuptools>=(\d+)", r) and int(r.split(">=")[1]) >= 77
        for r in PYPROJECT["build-system"]["requires"]
    )
    assert not any(c.startswith("License ::") for c in project["classifiers"])
    assert "Typing :: Typed" in project["classifiers"]
    assert {"Homepage", "Source", "Issues", "Documentation"} <= set(project["urls"])
    assert project["scripts"]["armtraj"] == "armtraj.cli:main"
    assert (ROOT / "armtraj" / "py.typed").exists()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["armtraj"]


def test_version_everywhere():
    assert PYPROJECT["project"]["version"] == armtraj.__version__
    for cmd in ([sys.executable, "-m", "armtraj", "--version"], [str(BIN / "armtraj"), "--version"]):
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert p.returncode == 0, p.stderr
        assert p.stdout.strip() == f"armtraj {armtraj.__version__}"


def test_python_dash_m_runs_the_command_line():
    p = subprocess.run(
        [sys.executable, "-m", "armtraj", "solve", "--criterion", "nonsense"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert p.returncode == 2 and p.stderr.startswith("armtraj")


# -- the sdist -----------------------------------------------------------------------------------

# Files that must be in the sdist for the tests to run from it, beyond the package itself.
SDIST_REQUIRED = [
    "LICENSE",
    "README.md",
    "pyproject.toml",
    "MANIFEST.in",
    "Makefile",
    "armtraj/py.typed",
    "armtraj/__main__.py",
    *[f"armtraj/data/{n}" for n in armtraj.data.names()],
    "tests/conftest.py",
    "tests/helpers.py",
    "tests/casadi_reference.py",
    "tests/golden/golden.json",
    "tests/golden/record.py",
    "tests/test_package.py",
    "tests/test_docs.py",
    "tests/test_layers.py",
    "docs/conventions.md",
    "docs/architecture.md",
    "docs/tutorial.md",
    "docs/api/conf.py",
    "docs/api/index.rst",
    "benchmarks/sweep_robustness.py",
]


def _build_sdist(tmp: Path) -> Path:
    """Build the sdist of a copy of the tree into ``tmp/dist``; return the archive.

    ``python -m build --sdist`` when the ``build`` package is installed. Otherwise setuptools'
    ``sdist`` command in-process (no network); setuptools older than 77 cannot read the SPDX
    ``license = "MIT"``, so for those alone the copy's pyproject.toml spells it the legacy
    way (``license = {text = "MIT"}``). What is checked, the list of files, is the same.
    """
    src = tmp / "src"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".venv",
            ".git",
            "__pycache__",
            "*.egg-info",
            "build",
            "dist",
            "out",
            "_build",
            ".pytest_cache",
            ".hypothesis",
        ),
    )
    dist = tmp / "dist"
    try:
        import build  # noqa: F401

        have_build = True
    except ImportError:
        have_build = False
    if have_build:
        cmd = [sys.executable, "-m", "build", "--sdist", "--outdir", str(dist), str(src)]
    else:
        import setuptools

        if int(setuptools.__version__.split(".")[0]) < 77:
            pp = src / "pyproject.toml"
            pp.write_text(pp.read_text().replace('license = "MIT"', 'license = {text = "MIT"}'))
        cmd = [sys.executable, "-c", "from setuptools import setup; setup()", "sdist", "--dist-dir", str(dist)]
    p = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    (archive,) = dist.glob("armtraj-*.tar.gz")
    return archive


@pytest.fixture(scope="module")
def sdist_names(tmp_path_factory):
    archive = _build_sdist(tmp_path_factory.mktemp("sdist"))
    with tarfile.open(archive) as tar:
        names = tar.getnames()
    prefix = f"armtraj-{armtraj.__version__}/"
    assert all(n == prefix.rstrip("/") or n.startswith(prefix) for n in names)
    return {n[len(prefix) :] for n in names if n.startswith(prefix)}


def test_sdist_holds_what_the_tests_need(sdist_names):
    missing = [f for f in SDIST_REQUIRED if f not in sdist_names]
    assert not missing, f"not in the sdist: {missing}"
    # every test module and every package module of the tree is in it
    for f in [*ROOT.glob("tests/*.py"), *ROOT.glob("armtraj/**/*.py")]:
        rel = f.relative_to(ROOT).as_posix()
        assert rel in sdist_names, rel
    assert not [n for n in sdist_names if "__pycache__" in n or n.endswith(".pyc")]
    assert not [n for n in sdist_names if n.startswith(("docs/api/_build", ".venv", "out/"))]


# -- example data ---------------------------------------------------------------------------------


def test_example_files_exist_and_are_package_data():
    assert armtraj.data.names() == ["reach.csv", "stroke.csv", "movements.csv", "arms.toml", "arm.toml", "via.csv"]
    for name in armtraj.data.names():
        p = armtraj.data.path(name)
        assert p.is_file() and p.parent == armtraj.data.folder()
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["armtraj.data"]
    assert {Path(n).suffix for n in armtraj.data.names()} <= {Path(x).suffix for x in patterns}


def test_unknown_example_is_an_input_error():
    with pytest.raises(
        armtraj.InputError, match=r"^name: expected one of the example files reach.csv, .* got 'nope.csv'"
    ):
        armtraj.data.path("nope.csv")


def test_example_files_say_what_the_table_says():
    # reach.csv: t,x,y at 200 Hz, 0.15 s rest + 0.6 s + 0.15 s rest
    reach = R.read_recording(armtraj.data.path("reach.csv"))
    assert len(reach.t) == 181
    np.testing.assert_allclose(np.diff(reach.t), 0.005, atol=1e-9)
    np.testing.assert_allclose(reach.xy[0], (-0.15, 0.35), atol=1e-3)  # noise 2e-4 m
    np.testing.assert_allclose(reach.xy[-1], (0.20, 0.40), atol=1e-3)
    stroke = R.read_recording(armtraj.data.path("stroke.csv"))
    assert len(stroke.t) == 281 and np.allclose(np.diff(stroke.t), 0.005, atol=1e-9)
    recs, problems = R.read_movements(armtraj.data.path("movements.csv"))
    assert not problems and len(recs) == 12
    assert sorted({r.subject for r in recs}) == ["S1", "S2"]
    arms = R.read_arms(armtraj.data.path("arms.toml"))
    assert set(arms) == {"S1", "S2"}
    assert (arms["S1"].arm.L1, arms["S1"].arm.L2, arms["S2"].arm.L1, arms["S2"].arm.L2) == (0.29, 0.34, 0.27, 0.31)
    arm = armtraj.get_arm(str(armtraj.data.path("arm.toml")))
    assert (arm.L1, arm.L2, arm.name) == (0.30, 0.33, "subject A")
    # scaled by geometric similarity from the default arm: M ~ r^3
    base = armtraj.Arm()
    assert arm.M1 == pytest.approx(base.M1 * (0.30 / base.L1) ** 3, rel=1e-12)
    via, times = read_via_points(armtraj.data.path("via.csv"))
    np.testing.assert_array_equal(via, [[0.05, 0.48], [0.15, 0.46]])
    np.testing.assert_array_equal(times, [0.25, 0.55])


# -- provenance of the output files ------------------------------------------------------------


def _cli(args, cwd):
    return subprocess.run([str(BIN / "armtraj"), *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def test_solve_files_record_version_criterion_arm_and_options(tmp_path):
    arm_file = armtraj.data.path("arm.toml")
    p = _cli(
        [
            "solve",
            "--criterion",
            "ctc",
            "--start",
            "-0.15,0.30",
            "--end",
            "0.20,0.45",
            "--duration",
            "0.6",
            "--arm",
            str(arm_file),
            "--certificate",
            "residual",
            "--samples",
            "5",
            "--json",
            "r.json",
            "--csv",
            "r.csv",
        ],
        tmp_path,
    )
    assert p.returncode == 0, p.stderr
    js = read_json(tmp_path / "r.json")
    assert list(js)[0] == "provenance"
    for prov in (js["provenance"], read_provenance(tmp_path / "r.csv")):
        assert prov["software"] == "armtraj" and prov["version"] == armtraj.__version__
        assert prov["numpy"] == np.__version__
        assert prov["criterion"] == "commanded-torque-change" and prov["plane"] == "horizontal"
        assert prov["arm"]["name"] == "subject A" and prov["arm"]["L1"] == 0.30
        # the options of this call, not the defaults: --certificate residual
        assert prov["options"]["certificate"] == "residual"
        assert prov["call"]["duration"] == 0.6 and prov["call"]["start"] == [-0.15, 0.30]
        assert prov["method"] == "galerkin" and prov["basis_size"] == js["basis_size"]
    first = (tmp_path / "r.csv").read_text().splitlines()[0]
    assert first.startswith(f"# armtraj {armtraj.__version__} {{")
    assert len(read_csv(tmp_path / "r.csv")["t_s"]) == 5  # the reader skips the line
    pd = pytest.importorskip("pandas")
    assert pd.read_csv(tmp_path / "r.csv", comment="#").shape == (5, 8)


def test_library_writers_record_provenance(tmp_path):
    from armtraj.io import write_csv, write_json

    r = armtraj.solve("aj", start=(0.3, -0.3), end=(0.35, 0.1), duration=0.8, plane="sagittal", samples=4)
    write_json(r, tmp_path / "a.json")
    write_csv(r, tmp_path / "a.csv", provenance={"options": armtraj.SolverOptions(tol=1e-10)})
    a, b = read_provenance(tmp_path / "a.json"), read_provenance(tmp_path / "a.csv")
    assert a["criterion"] == b["criterion"] == "angle-jerk" and a["plane"] == "sagittal"
    assert a["options"] is None  # not told: recorded as unknown, not as the defaults
    assert b["options"]["tol"] == 1e-10
    (tmp_path / "plain.json").write_text(json.dumps({"a": 1}))
    with pytest.raises(armtraj.InputError, match="records no provenance"):
        read_provenance(tmp_path / "plain.json")


def test_extract_files_record_the_arm(tmp_path):
    p = _cli(
        [
            "extract",
            str(armtraj.data.path("reach.csv")),
            "--criterion",
            "aj",
            "--tolerance",
            "0.003",
            "--json",
            "e.json",
            "--csv",
            "e.csv",
        ],
        tmp_path,
    )
    assert p.returncode == 0, p.stderr
    for prov in (read_provenance(tmp_path / "e.json"), read_provenance(tmp_path / "e.csv")):
        assert prov["version"] == armtraj.__version__ and prov["criterion"] == "angle-jerk"
        assert prov["arm"]["name"] == "wada2004" and prov["options"]["tolerance"] == 0.003


def test_import_leaves_the_heavy_optional_parts_unloaded():
    """`import armtraj` stays quick: SciPy's linalg and special, pandas, matplotlib and the peers are
    loaded by the functions that use them (scipy.linalg alone was a fifth of the import)."""
    heavy = (
        "scipy.linalg",
        "scipy.special",
        "scipy.integrate",
        "scipy.sparse",
        "pandas",
        "matplotlib",
        "casadi",
        "dask",
    )
    code = f"import sys, armtraj; print([m for m in {heavy!r} if m in sys.modules])"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "[]"


def test_the_command_line_starts_without_the_heavy_parts():
    """Every ``armtraj`` command imports the parser of every subcommand; the heavy parts are loaded
    by the commands that use them (scipy.interpolate, scipy.io and scipy.linalg, imported by the
    parsers' modules, were 0.8 s of every command's start), and with the kernels in Numba's cache
    a closed-form solve loads none of them."""
    heavy = (
        "scipy.linalg",
        "scipy.special",
        "scipy.integrate",
        "scipy.sparse",
        "scipy.interpolate",
        "scipy.io",
        "scipy.optimize",
        "pandas",
        "matplotlib",
        "casadi",
        "dask",
    )
    code = (
        "import sys, contextlib, io, armtraj.cli.app as app\n"
        f"loaded = [m for m in {heavy!r} if m in sys.modules]\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    rc = app.main(['solve', '--criterion', 'hj', '--start', '-0.1,0.35', '--end', '0.2,0.45',"
        " '--duration', '0.6'])\n"
        "from armtraj._solvers import kernels\n"
        "print(rc, loaded, [f.__name__ for f in kernels.compiled_functions() if f.signatures])"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "0 [] []"
