"""The solver core's kernels: the stacked (point-to-point) and piecewise (via-point) discretizations.

Their compiled loops (Numba) are in :mod:`._dense_loops` and :mod:`._piecewise_loops`; this module
holds what concerns all of them at once: compiling (or loading from Numba's cache) every one
before a command runs, and telling whether that will be quick (``armtraj warmup``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from armtraj._basis._generated import euler_poisson as gen
from armtraj._solvers.kernels import _dense_loops, _piecewise_loops

__all__ = ["compile_all", "kernels_cached", "compiled_functions"]


def compiled_functions() -> tuple:
    """Every compiled function a solve can call: the generated expressions, both kernels' drivers
    and the mean |τ| rule."""
    return tuple(dict.fromkeys(_dense_loops.compiled_functions() + _piecewise_loops.LOOPS))


#: What a second process compiles while this one compiles the stacked kernel's driver: the
#: stacked kernel's helpers (the batched SPD solve and the mean |τ|, which the driver calls too
#: and then loads from the cache), the collocation methods' expressions and the piecewise kernel
#: (about half of the first compile; here the driver took 41 s with its helpers, the rest 35 s).
#: The helpers and the collocation expressions share no function with what this process compiles
#: first (``_dense_loops.compile_shared``: the generated expressions and the Hessian row, which
#: the piecewise kernel calls with other types), so they start at once; the piecewise kernel waits
#: for a line on stdin, which this process writes when ``compile_shared`` is done (or for the end
#: of stdin, if this process has gone). So the two processes never compile one function with
#: different signatures at the same moment, which Numba's cache index (read, add the new
#: signature, write back) does not guard. (A function both compile with the same signature is
#: written twice with the same content.)
_ELSEWHERE = (
    "import sys\n"
    "from armtraj._basis._generated import euler_poisson as gen\n"
    "from armtraj._solvers.kernels import _dense_loops, _piecewise_loops\n"
    "_dense_loops.compile_helpers()\n"
    "gen.compile_all(gen.COLLOCATION_LOOPS)\n"
    "sys.stdin.readline()\n"
    "_piecewise_loops.compile_all()\n"
)


def compile_all(parallel: bool = True) -> None:
    """Compile every kernel now, or load it from Numba's cache (see :func:`_dense_loops.compile_all`).

    With ``parallel`` (the default), nothing cached yet and more than one core, a second Python
    process compiles the stacked kernel's helpers, the collocation expressions and the piecewise
    kernel while this one compiles the stacked kernel's driver (``_ELSEWHERE`` says in which
    order, and why it is safe), and this process then loads what the other compiled from the
    cache: the first compile's wall time is then about that of the driver alone. Whatever the
    other process did not finish (it failed, or could not be started) is compiled here
    afterwards, so the result is the same either way; the other process is stopped if this one
    is interrupted.
    """
    helper = _start_elsewhere() if parallel and _cores() > 1 and kernels_cached() is False else None
    try:
        _dense_loops.compile_shared()
        if helper is not None:
            _go(helper)
        _dense_loops.compile_driver()
        if helper is not None:
            helper.wait()
    finally:
        if helper is not None and helper.poll() is None:  # interrupted: no process outlives the call
            helper.kill()
            helper.wait()
    _dense_loops.compile_helpers()
    _piecewise_loops.compile_all()
    gen.compile_all(gen.COLLOCATION_LOOPS)


def _go(helper: subprocess.Popen) -> None:
    """Let the other process go on to the piecewise kernel (the end of its stdin)."""
    try:
        helper.stdin.write(b"\n")  # type: ignore[union-attr]
        helper.stdin.close()  # type: ignore[union-attr]
    except OSError:  # it has ended already: whatever it left is compiled here afterwards
        pass


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _start_elsewhere() -> subprocess.Popen | None:
    # the child imports this very package (its parent folder first on the path), whatever this
    # process's sys.path; its output is discarded: anything it fails to compile is compiled here
    root = str(Path(__file__).resolve().parents[3])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]))
    try:
        return subprocess.Popen(
            [sys.executable, "-c", _ELSEWHERE],
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def kernels_cached() -> bool | None:
    """True when every kernel is compiled in this process or has an entry in Numba's cache (loading
    is then quick), False when some must be compiled; None if Numba does not say."""
    try:
        return all(f.signatures or bool(f._cache._cache_file._load_index()) for f in compiled_functions())
    except AttributeError:  # a Numba without these internals, or NUMBA_DISABLE_JIT=1
        return None
