"""``armtraj via``: an optimal trajectory through via points, at given or optimized via times."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from armtraj._errors import ConvergenceError, InputError
from armtraj._model.criteria import CRITERION_HELP
from armtraj._solvers.options import TimeOptions
from armtraj._solvers.via import solve_via
from armtraj.cli._args import (
    ENDPOINT_USAGE,
    FLAG_OF,
    MAX_DURATION,
    PROG,
    add_arm_options,
    add_certificate_option,
    add_endpoint_options,
    add_limits_option,
    add_output_options,
    add_samples_option,
    add_viscosity_option,
    basis_size_hint,
    check_limits,
    endpoint_kwargs,
    library_names_as_flags,
    parse_basis_size,
    parse_duration,
    parse_float,
    parse_numbers,
    parse_positive,
    parse_samples,
    parse_seed,
    parse_viscosity,
    prepare_outputs,
    shown,
    solver_options,
    write_outputs,
)
from armtraj.cli._format import format_via_summary
from armtraj.cli._progress import ProgressBar, progress_enabled
from armtraj.analysis.via_points import read_via_points
from armtraj.plotting.solve import build_time_convergence_figure, build_via_figure

__all__ = ["add", "run"]

_TIMES = ("given", "wada2004", "optimal")
_INITIAL = ("uniform", "random", "given")

#: The status of a result whose trajectory converged and whose via-time optimization did not.
_TIMES_NOT_CONVERGED = "times-not-converged"


def add(sub) -> argparse.ArgumentParser:
    """Add the ``via`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "via",
        help="compute an optimal trajectory through via points",
        usage=f"{PROG} via {ENDPOINT_USAGE} (--via X,Y[@t] ... | --via-file FILE.csv) [options]",
        description="Compute the optimal rest-to-rest trajectory of one criterion from a start to an end "
        "through via points, at given via times or with the via times optimized for a fixed "
        "total duration (Wada & Kawato 2004). Units are SI; the frame has the shoulder at the "
        "origin (docs/conventions.md). See docs/via.md.",
        allow_abbrev=False,
    )
    add_endpoint_options(p, "total movement time (s), from 0.001 to 1000")
    g = p.add_argument_group("via points (one of)")
    g.add_argument(
        "--via",
        action="append",
        default=None,
        metavar="X,Y[@t]",
        help="a via point: hand position (m), optionally with the time it is passed (s, inside "
        "(0, T)), e.g. 0.05,0.48@0.25. Repeat for several via points, in the order they are "
        "passed; give a time to every via point or to none",
    )
    g.add_argument(
        "--via-file",
        metavar="FILE.csv",
        default=None,
        help="via points from a CSV file with a header line and columns x,y[,t] (y is z in the "
        "sagittal plane; the names may carry units: x_m, y_m, t_s), one row a via point, SI units",
    )
    t = p.add_argument_group("via times")
    t.add_argument(
        "--times",
        default=None,
        metavar="given|wada2004|optimal",
        help="given: the via times given; wada2004: the iteration of Eqs. 6-7 of Wada & Kawato "
        "2004; optimal: minimize the total cost over the via times (envelope-theorem "
        "gradient). Default: given if every via point has a time, else optimal",
    )
    t.add_argument(
        "--initial-times",
        default=None,
        metavar="uniform|random|given",
        help="where wada2004/optimal start: equal segment durations, random ones (--seed), or the "
        "given via times. Default: given if the via points have times, else uniform",
    )
    t.add_argument(
        "--seed", default=None, metavar="N", help="seed of --initial-times random (an integer from 0 to 4294967295)"
    )
    t.add_argument(
        "--beta",
        default=None,
        metavar="B",
        help="beta of wada2004 (s), > 0 and at most 1000: the total lengthening per iteration "
        "(default 0.65, the paper's value)",
    )
    t.add_argument(
        "--allow-unconverged-times",
        action="store_true",
        help="if the via-time optimization does not converge (status times-not-converged), warn "
        "and write the outputs anyway (exit code 0) instead of failing with exit code 3",
    )
    add_arm_options(p)
    add_viscosity_option(p)
    add_samples_option(p)
    p.add_argument(
        "--basis-size",
        default="auto",
        metavar="auto|K",
        help="basis size K per segment for tc/ctc (K + 1 Jacobi functions per joint and segment), "
        "an integer from 4 to 200, or auto (default: auto)",
    )
    add_certificate_option(p)
    add_limits_option(p)
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar over the via-time iterations (drawn on stderr only when stderr is a "
        "terminal, and only with --times wada2004 or optimal)",
    )
    g = add_output_options(p)
    g.add_argument(
        "--convergence-plot",
        metavar="FILE.png|.pdf|.svg",
        default=None,
        help="write a figure of the via-time optimization (format by the extension, as --plot): total cost "
        "and the standard deviation of the paper's dt'_i per iteration",
    )
    p.set_defaults(func=run)
    return p


def _parse_via_option(texts: Sequence[str]) -> tuple[list, list]:
    """``--via X,Y`` / ``--via X,Y@t`` options -> (positions, times or None per point)."""
    points, times = [], []
    for k, text in enumerate(texts, start=1):
        pos, sep, tt = str(text).partition("@")
        points.append(parse_numbers(f"--via (via point {k})", pos, 2, "X,Y", "m"))
        if sep:
            v = parse_float(f"--via (via point {k})", tt.strip(), "s")
            if not math.isfinite(v):
                raise InputError(f"--via (via point {k}): expected a finite time (s) after '@', got {shown(text)}")
            times.append(v)
        else:
            times.append(None)
    return points, times


def _read_via_file(path: str) -> tuple[list, list]:
    """``--via-file`` -> (positions, times or None per point)."""
    # the one reader of recordings (encodings, delimiters, comments), then the via-point rules
    points, times = read_via_points(path, name="--via-file")
    return list(points), [None if math.isnan(t) else float(t) for t in times]


def via_kwargs(args: argparse.Namespace) -> tuple[dict, str]:
    """Keywords of :func:`armtraj._solvers.via.solve_via` from the parsed options, and the via flag used."""
    if args.criterion is None:
        raise InputError(f"--criterion is required: {CRITERION_HELP}")
    if args.duration is None:
        raise InputError("--duration is required (total movement time in s)")
    T = parse_duration("--duration", args.duration)
    if args.via is not None and args.via_file is not None:
        raise InputError("--via, --via-file: give the via points either as --via options or in a file, not both")
    if args.via is None and args.via_file is None:
        raise InputError("--via X,Y[@t] (repeatable) or --via-file FILE.csv is required: at least one via point")
    flag = "--via" if args.via is not None else "--via-file"
    points, times = _parse_via_option(args.via) if args.via is not None else _read_via_file(args.via_file)
    timed = [t is not None for t in times]
    if any(timed) and not all(timed):
        which = ", ".join(str(k + 1) for k, ok in enumerate(timed) if not ok)
        raise InputError(
            f"{flag}: via point(s) {which} have no time while others do; give a time to every via point or to none"
        )
    via_times = np.array(times, dtype=float) if all(timed) else None
    if via_times is not None:
        full = np.concatenate([[0.0], via_times, [T]])
        if np.any(np.diff(full) <= 0):
            shown_times = ", ".join(f"{t:g}" for t in via_times)
            raise InputError(
                f"{flag}: via times {shown_times} s must be strictly increasing inside (0, {T:g}) s (the duration)"
            )
    times_method = args.times
    if times_method is not None and times_method not in _TIMES:
        raise InputError(f"--times: expected one of {', '.join(_TIMES)}, got {times_method!r}")
    if times_method is None:
        times_method = "given" if via_times is not None else "optimal"
    if times_method == "given" and via_times is None:
        raise InputError(f"--times given needs a time for every via point ({flag} X,Y@t, or a t column)")
    initial = args.initial_times
    if initial is not None and initial not in _INITIAL:
        raise InputError(f"--initial-times: expected one of {', '.join(_INITIAL)}, got {initial!r}")
    if initial == "given" and via_times is None:
        raise InputError(f"--initial-times given needs a time for every via point ({flag} X,Y@t, or a t column)")
    if initial is not None and times_method == "given":
        raise InputError("--initial-times: only with --times wada2004 or optimal (given times are not optimized)")
    if initial is None and times_method != "given":
        initial = "given" if via_times is not None else "uniform"
    seed = parse_seed("--seed", args.seed)
    topts = None
    if args.beta is not None:
        topts = TimeOptions(beta=parse_positive("--beta", args.beta, "s", maximum=MAX_DURATION))
    kw = dict(
        criterion=args.criterion,
        duration=T,
        via=np.array(points),
        via_times=via_times,
        times=times_method,
        initial_times=initial,
        seed=seed,
        time_options=topts,
        plane=args.plane,
        arm=args.arm,
        viscosity=parse_viscosity("--viscosity", args.viscosity),
        basis_size=parse_basis_size("--basis-size", args.basis_size),
        samples=parse_samples(args, T),
        options=solver_options(args),
    )
    kw.update(endpoint_kwargs(args))
    return kw, flag


def run(args: argparse.Namespace) -> int:
    """Run ``armtraj via``; return 0 (raise InputError / ConvergenceError for exit codes 2 / 3).

    Whether the result converged is the library's verdict (``result.converged``,
    ``result.status``); ``--allow-unconverged-times`` accepts exactly the status
    ``times-not-converged`` (a converged trajectory at via times that did not settle).
    """
    kwargs, via_flag = via_kwargs(args)
    outputs = prepare_outputs(args)  # before the solve: a bad path costs nothing
    names = dict(
        FLAG_OF,
        via=via_flag,
        via_times=via_flag,
        times="--times",
        initial_times="--initial-times",
        seed="--seed",
        start_angles="--start-angles-deg",
        end_angles="--end-angles-deg",
    )
    optimizing = kwargs["times"] != "given"
    with ProgressBar(
        optimizing and progress_enabled(args.no_progress),
        desc="via times",
        unit="it",
        total=(kwargs["time_options"] or TimeOptions()).max_iter if kwargs["times"] == "wada2004" else None,
    ) as bar:

        def progress(iteration, max_iter, cost):
            bar.update(1, cost=f"{cost:.6g}")

        with library_names_as_flags(names, via_flag):
            result = solve_via(**kwargs, throw=False, progress=progress if optimizing else None)
    warning = None
    if not result.converged:
        times_only = result.status == _TIMES_NOT_CONVERGED
        if not (args.allow_unconverged_times and times_only):
            hint = (
                " (--allow-unconverged-times writes the outputs anyway)"
                if times_only
                else basis_size_hint(kwargs["basis_size"], result.status)
            )
            raise ConvergenceError(
                f"{result.criterion} via-point solve did not converge ({result.status}): {result.message}{hint}", result
            )
        warning = (
            f"{PROG}: warning: the via-time optimization ({result.times_method}) did not converge "
            f"after {result.time_iterations} iterations; writing the last iterate "
            f"(via times {', '.join(f'{t:.6g}' for t in result.via_times)} s)"
        )
    check_limits(args, result)
    written = write_outputs(
        result,
        outputs,
        plot=build_via_figure,
        convergence_plot=build_time_convergence_figure,
        provenance={"options": kwargs.get("options"), "call": {k: v for k, v in kwargs.items() if k != "options"}},
    )
    if warning:
        print(" ".join(warning.split()), file=sys.stderr)
    print(format_via_summary(result))
    for path in written:
        print(f"wrote {path}")
    return 0
