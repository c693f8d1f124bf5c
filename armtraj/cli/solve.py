"""``armtraj solve``: one optimal point-to-point trajectory."""

from __future__ import annotations

import argparse

from armtraj._errors import ConvergenceError, InputError
from armtraj._model.criteria import CRITERION_HELP
from armtraj._solvers.point_to_point import solve
from armtraj.cli._args import (
    ENDPOINT_USAGE,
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
    parse_samples,
    parse_viscosity,
    prepare_outputs,
    solver_options,
    write_outputs,
)
from armtraj.cli._format import format_summary
from armtraj.io.opensim import write_mot
from armtraj.io.results import check_output_path

__all__ = ["add", "run"]


def add(sub) -> argparse.ArgumentParser:
    """Add the ``solve`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "solve",
        help="compute one optimal point-to-point trajectory",
        # argparse cannot say "both of --start/--end, or both angle options": the required options by hand
        usage=f"{PROG} solve {ENDPOINT_USAGE} [options]",
        description="Compute the optimal rest-to-rest trajectory of one criterion between two hand "
        "positions (or joint postures) in a given time. Units are SI; the frame has the "
        "shoulder at the origin (docs/conventions.md).",
        allow_abbrev=False,
    )
    add_endpoint_options(p, "movement time (s), from 0.001 to 1000")
    add_arm_options(p)
    add_viscosity_option(p)
    add_samples_option(p)
    p.add_argument(
        "--method",
        default=None,
        metavar="galerkin|wada2001|newton",
        help="Euler-Poisson solver for tc/ctc (default: galerkin); ignored by hj/aj",
    )
    p.add_argument(
        "--basis-size",
        default="auto",
        metavar="auto|K",
        help="basis size K for tc/ctc (K + 1 Jacobi functions per joint), an integer from 4 to 200, "
        "or auto to increase K until the solution is certified (default: auto)",
    )
    add_certificate_option(p)
    add_limits_option(p)
    add_output_options(p)
    p.add_argument(
        "--mot",
        default=None,
        metavar="FILE.mot",
        help="write the joint angles as an OpenSim motion file (degrees; coordinates r_shoulder_elev, "
        "r_elbow_flex of OpenSim's arm26 model; see docs/arm.md for the mapping)",
    )
    p.set_defaults(func=run)
    return p


def solve_kwargs(args: argparse.Namespace) -> dict:
    """Keywords of :func:`armtraj._solvers.point_to_point.solve` from the parsed options."""
    if args.criterion is None:
        raise InputError(f"--criterion is required: {CRITERION_HELP}")
    if args.duration is None:
        raise InputError("--duration is required (movement time in s)")
    T = parse_duration("--duration", args.duration)
    kw = dict(
        criterion=args.criterion,
        duration=T,
        plane=args.plane,
        arm=args.arm,
        viscosity=parse_viscosity("--viscosity", args.viscosity),
        method=args.method,
        basis_size=parse_basis_size("--basis-size", args.basis_size),
        options=solver_options(args),
        samples=parse_samples(args, T),
    )
    kw.update(endpoint_kwargs(args))
    return kw


def run(args: argparse.Namespace) -> int:
    """Run ``armtraj solve``; return 0 (raise InputError / ConvergenceError for exit codes 2 / 3)."""
    kwargs = solve_kwargs(args)
    outputs = prepare_outputs(args)  # before the solve: a bad path costs nothing
    mot = _check_mot(args)
    try:
        with library_names_as_flags():
            result = solve(**kwargs)  # raises ConvergenceError unless converged
    except ConvergenceError as exc:
        hint = basis_size_hint(kwargs["basis_size"], getattr(exc.result, "status", None))
        if not hint:
            raise
        raise ConvergenceError(f"{exc}{hint}", exc.result) from None
    check_limits(args, result)
    # the files record the options and the library call that made them (docs/conventions.md)
    written = write_outputs(
        result,
        outputs,
        provenance={"options": kwargs.get("options"), "call": {k: v for k, v in kwargs.items() if k != "options"}},
    )
    if mot is not None:
        written.append(str(write_mot(result, mot, flag="--mot")))
    print(format_summary(result))
    for path in written:
        print(f"wrote {path}")
    if mot is not None and result.plane != "sagittal":
        print(
            "note: --mot: arm26's shoulder coordinate moves the arm in the sagittal plane; a horizontal-plane "
            "movement is shown there (docs/arm.md)"
        )
    return 0


def _check_mot(args: argparse.Namespace):
    """The ``--mot`` path, checked writable and distinct from the other outputs (before any work), or None."""
    path = getattr(args, "mot", None)
    if path is None:
        return None
    target = check_output_path(path, "--mot")
    for flag in ("json", "csv", "plot", "convergence_plot"):
        other = getattr(args, flag, None)
        if other is not None and check_output_path(other, f"--{flag.replace('_', '-')}").resolve() == target.resolve():
            raise InputError(f"--mot: {path!r} is also the --{flag.replace('_', '-')} file; give different files")
    return target
