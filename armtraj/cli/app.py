"""The ``armtraj`` command line: the parser of every subcommand, and :func:`main`.

Each subcommand is a module of :mod:`armtraj.cli` with ``add(subparsers)``
(its parser, with ``func`` set to its ``run``) and ``run(args)`` (the
command, returning the exit code); :data:`SUBCOMMANDS` lists them in the
order of ``armtraj --help``. The shared option groups and steps are in
:mod:`armtraj.cli._args`, the printed text in :mod:`armtraj.cli._format`.

Exit codes: 0 success; 2 bad input (an :class:`~armtraj.InputError`, or an
argparse usage error); 3 a solver did not converge
(:class:`~armtraj.ConvergenceError`); 130 interrupted (Ctrl-C, SIGINT); 143
terminated (SIGTERM); 141 the standard output was closed before the summary
was printed (``armtraj ... | head``; the requested files are written before
the summary). No output file is written unless the whole command succeeds:
outputs are written atomically, and an interrupted run leaves none behind
(pool workers are ended too).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Sequence

from armtraj._errors import ConvergenceError, InputError
from armtraj._version import __version__
from armtraj.cli import compare, extract, handwriting, reproduce, solve, via, warmup
from armtraj.cli._args import PROG, _attach_negative_values

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: The subcommand modules, each with ``add(subparsers)`` and ``run(args)``, in the order of ``--help``.
SUBCOMMANDS = (solve, via, extract, handwriting, compare, reproduce, warmup)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (every subcommand in :data:`SUBCOMMANDS`).

    The subcommands' parsers are in its ``subcommand_parsers`` attribute (a dict
    by command name), so that :func:`main` can report an unknown option with
    the usage of the command it was given to.
    """
    parser = argparse.ArgumentParser(
        prog=PROG,
        allow_abbrev=False,
        description="Optimal trajectories of the two-link human arm (SI units; see docs/cli.md).",
        epilog="exit codes: 0 success, 2 invalid input, 3 solver did not converge",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    parser.subcommand_parsers = {}
    for command in SUBCOMMANDS:
        p = command.add(sub)
        parser.subcommand_parsers[p.prog.split()[-1]] = p
    return parser


def _error(message: str) -> None:
    # One line whatever the message holds (TOML parse errors, paths with newlines).
    one_line = " ".join(str(message).split())
    print(f"{PROG}: error: {one_line}", file=sys.stderr)


class _Terminated(Exception):
    """SIGTERM, raised in the main thread so that ``finally`` blocks (pools, temporary files) run."""


def _raise_terminated(signum, frame):
    raise _Terminated()


def _stdout_closed() -> int:
    # Point stdout at /dev/null so that the interpreter's final flush does not fail a second time.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real file descriptor (e.g. a test's captured stdout)
        pass
    return 141


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on invalid input or usage, 3 if a solver did not converge.
    """
    argv = _attach_negative_values(sys.argv[1:] if argv is None else list(argv))
    parser = build_parser()
    try:
        # Unknown options are collected by the top-level parser, which would print its own usage;
        # they are reported by the subcommand's parser instead, with that command's usage line.
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            parser.subcommand_parsers.get(args.command, parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    except SystemExit as exc:  # usage errors (2), --help and --version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if main_thread else None
    try:
        if getattr(args, "compiles", True):
            warmup.ensure_compiled(sys.stderr)
        return args.func(args)
    except InputError as exc:
        _error(str(exc))
        return 2
    except ConvergenceError as exc:
        _error(str(exc))
        return 3
    except KeyboardInterrupt:
        _error("interrupted; no output file was written by the unfinished step")
        return 130
    except _Terminated:
        _error("terminated; no output file was written by the unfinished step")
        return 143
    except BrokenPipeError:
        return _stdout_closed()
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
