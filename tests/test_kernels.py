"""armtraj._solvers.kernels: compiling every kernel, on two processes when nothing is cached yet.

The compile itself (tens of seconds) is exercised by ``armtraj warmup`` in ``make test`` and by
tests/test_dense_loops.py; these tests check the orchestration around it with the compile steps
replaced by stand-ins: which steps run where and in what order, that a failed or missing second
process changes nothing but the time, and that no second process outlives an interrupted call.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from armtraj._solvers import kernels


@pytest.fixture
def steps(monkeypatch):
    """Record the compile steps instead of running them; the kernels count as not cached."""
    done: list[str] = []
    monkeypatch.setattr(kernels._dense_loops, "compile_shared", lambda: done.append("shared"))
    monkeypatch.setattr(kernels._dense_loops, "compile_driver", lambda: done.append("driver"))
    monkeypatch.setattr(kernels._dense_loops, "compile_helpers", lambda: done.append("helpers"))
    monkeypatch.setattr(kernels._piecewise_loops, "compile_all", lambda: done.append("piecewise"))
    monkeypatch.setattr(kernels, "kernels_cached", lambda: False)
    monkeypatch.setattr(kernels, "_cores", lambda: 2)
    return done


def _child(monkeypatch, code: str) -> list:
    started: list = []
    real = kernels._start_elsewhere

    def start():
        monkeypatch.setattr(kernels, "_ELSEWHERE", code)
        started.append(real())
        return started[-1]

    monkeypatch.setattr(kernels, "_start_elsewhere", start)
    return started


def test_the_second_process_goes_on_to_the_piecewise_kernel_after_the_shared_part_and_is_waited_for(
    steps, monkeypatch, tmp_path
):
    """The second process starts at once, but its line to go on (to the piecewise kernel, which calls
    what ``compile_shared`` compiles, with other types) comes only when the shared part is done: the
    two never compile one function with different signatures at once. This process waits for it."""
    shared_done, mark = tmp_path / "shared", tmp_path / "child"
    real_shared = kernels._dense_loops.compile_shared

    def shared():
        time.sleep(0.5)  # the child is running by now, waiting for its line
        shared_done.write_text("x")
        real_shared()

    monkeypatch.setattr(kernels._dense_loops, "compile_shared", shared)
    code = (
        "import sys, time, pathlib\n"
        "line = sys.stdin.readline()\n"
        f"done = pathlib.Path({str(shared_done)!r}).exists()\n"
        "time.sleep(0.3)\n"
        f"pathlib.Path({str(mark)!r}).write_text(repr((line, done)))\n"
    )
    started = _child(monkeypatch, code)
    kernels.compile_all()
    assert steps == ["shared", "driver", "helpers", "piecewise"]
    assert len(started) == 1 and started[0].returncode == 0
    # waited for (the child had finished before compile_all returned), and told to go on only after
    # the shared part
    assert mark.read_text() == repr(("\n", True))


def test_the_second_process_imports_this_very_package(steps, monkeypatch, tmp_path):
    out = tmp_path / "where"
    _child(monkeypatch, f"import pathlib, armtraj\npathlib.Path({str(out)!r}).write_text(armtraj.__file__)\n")
    kernels.compile_all()
    assert os.path.samefile(out.read_text(), kernels.__file__.replace(os.path.join("_solvers", "kernels", ""), ""))


@pytest.mark.parametrize("why", ["cached", "one core", "not asked"])
def test_no_second_process_when_it_would_not_help(steps, monkeypatch, why):
    started = _child(monkeypatch, "raise SystemExit(0)")
    if why == "cached":
        monkeypatch.setattr(kernels, "kernels_cached", lambda: True)
    elif why == "one core":
        monkeypatch.setattr(kernels, "_cores", lambda: 1)
    kernels.compile_all(parallel=why != "not asked")
    assert started == []
    assert steps == ["shared", "driver", "helpers", "piecewise"]


def test_a_failing_second_process_changes_nothing_but_the_time(steps, monkeypatch):
    started = _child(monkeypatch, "raise SystemExit(3)")
    kernels.compile_all()
    assert started[0].returncode == 3
    assert steps == ["shared", "driver", "helpers", "piecewise"]  # the piecewise kernel compiled here instead


def test_a_second_process_that_cannot_start_changes_nothing_but_the_time(steps, monkeypatch):
    def no_python(*args, **kwargs):
        raise OSError("no such file")

    monkeypatch.setattr(kernels.subprocess, "Popen", no_python)
    kernels.compile_all()
    assert steps == ["shared", "driver", "helpers", "piecewise"]


def test_an_interrupted_compile_leaves_no_process_behind(steps, monkeypatch):
    started = _child(monkeypatch, "import time\ntime.sleep(60)\n")

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(kernels._dense_loops, "compile_driver", interrupted)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        kernels.compile_all()
    assert time.perf_counter() - t0 < 30
    assert started[0].poll() is not None  # ended and reaped, not left running
    assert "piecewise" not in steps and "helpers" not in steps


def test_the_real_child_script_names_what_exists():
    """The script the second process runs imports and names what exists (a rename would otherwise
    only make the first compile slower, silently)."""
    code = kernels._ELSEWHERE.replace("_piecewise_loops.compile_all()", "print(_piecewise_loops.compile_all)").replace(
        "_dense_loops.compile_helpers()", "print(_dense_loops.compile_helpers)"
    )
    res = subprocess.run([sys.executable, "-c", code], input="\n", capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "compile_all" in res.stdout and "compile_helpers" in res.stdout
