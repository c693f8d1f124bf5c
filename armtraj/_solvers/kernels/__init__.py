"""The solver core's kernels: the stacked (point-to-point) and piecewise (via-point) discretizations.

Their compiled loops (Numba) are in :mod:`._dense_loops` and :mod:`._piecewise_loops`; this module
holds what concerns all of them at once: compiling (or loading from Numba's cache) every one
before a command runs, and telling whether that will be quick (``armtraj warmup``).
"""

from __future__ import annotations

from armtraj._solvers.kernels import _dense_loops, _piecewise_loops

__all__ = ["compile_all", "kernels_cached", "compiled_functions"]


def compiled_functions() -> tuple:
    """Every compiled function a solve can call: the generated expressions, both kernels' drivers
    and the mean |τ| rule."""
    return tuple(dict.fromkeys(_dense_loops.compiled_functions() + _piecewise_loops.LOOPS))


def compile_all() -> None:
    """Compile every kernel now, or load it from Numba's cache (see :func:`_dense_loops.compile_all`)."""
    _dense_loops.compile_all()
    _piecewise_loops.compile_all()


def kernels_cached() -> bool | None:
    """True when every kernel is compiled in this process or has an entry in Numba's cache (loading
    is then quick), False when some must be compiled; None if Numba does not say."""
    try:
        return all(f.signatures or bool(f._cache._cache_file._load_index()) for f in compiled_functions())
    except AttributeError:   # a Numba without these internals, or NUMBA_DISABLE_JIT=1
        return None
