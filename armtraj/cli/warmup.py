"""``armtraj warmup``: compile the solver's kernels now, so that no later command waits for it."""

from __future__ import annotations

import argparse
import time

from armtraj._solvers import kernels

__all__ = ["add", "run", "ensure_compiled"]


def add(sub) -> argparse.ArgumentParser:
    """Add the ``warmup`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "warmup",
        help="compile the solver kernels now (once per installation)",
        description="Compile the solver's compiled kernels (Numba) for this installation, or load them "
        "from the cache if they are compiled already; prints which and how long it took. "
        "Every other command does this itself on its first run.",
    )
    p.set_defaults(func=run, compiles=False)
    return p


def ensure_compiled(err) -> None:
    """Compile the kernels before a command runs when some are not in Numba's cache, saying so on ``err``.

    When every kernel is cached, nothing is done here: each loads from the cache at its first call
    (milliseconds each), and a command loads only those it calls (``armtraj solve --criterion hj``
    none; loading all of them took 0.8 s of every command's start).
    """
    cached = kernels.kernels_cached()
    if cached:
        return
    if cached is False:
        print(
            "armtraj: compiling the solver kernels for this installation (once; about a minute) ...",
            file=err,
            flush=True,
        )
    kernels.compile_all()


def run(args: argparse.Namespace) -> int:
    cached = kernels.kernels_cached()
    t0 = time.perf_counter()
    kernels.compile_all()
    dt = time.perf_counter() - t0
    how = {True: "loaded from the cache", False: "compiled", None: "ready"}[cached]
    print(f"solver kernels {how} in {dt:.1f} s ({len(kernels.compiled_functions())} kernels)")
    return 0
