"""The ``armtraj`` command line.

``armtraj solve`` computes one optimal trajectory (see docs/cli.md). Further
subcommands are added with :func:`_add_subcommand`-style functions that reuse
the shared option groups (:func:`add_arm_options`, :func:`add_viscosity_option`,
:func:`add_output_options`) and the shared steps (:func:`prepare_outputs`,
:func:`write_outputs`).

Exit codes: 0 success; 2 bad input (an :class:`~armtraj.InputError`, or an
argparse usage error); 3 a solver did not converge
(:class:`~armtraj.ConvergenceError`). No output file is written unless the
whole command succeeds.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import sys
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from . import __version__
from ._errors import ConvergenceError, InputError

__all__ = ["main", "build_parser"]

PROG = "armtraj"

_CRITERION_HELP = "hand-jerk (hj), angle-jerk (aj), torque-change (tc), commanded-torque-change (ctc)"

# A value that argparse would take for an option because it starts with '-':
# a negative number or a comma-separated list of numbers starting with one.
_NEGATIVE_VALUE = re.compile(r"^-(?:\d|\.\d|inf|nan)", re.IGNORECASE)


def _attach_negative_values(argv: Sequence[str]) -> list[str]:
    """Rewrite ``--opt -1,2`` as ``--opt=-1,2``.

    argparse only recognises plain negative numbers (``-1``, ``-0.5``) as
    values, and only when no option looks like one; ``-0.1,0.35`` would be
    taken for an unknown option. Attaching it with ``=`` makes both spellings
    work. Nothing after a ``--`` separator is touched.
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            out.extend(argv[i:])
            break
        if (tok.startswith("--") and "=" not in tok and i + 1 < len(argv)
                and _NEGATIVE_VALUE.match(argv[i + 1])):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


# -- value parsing (InputError, so that bad values give one-line messages) -----------------

def parse_float(flag: str, text: str, unit: str) -> float:
    """One number, e.g. ``--duration 0.6``; finiteness is checked by the consumer."""
    try:
        return float(text)
    except (TypeError, ValueError):
        raise InputError(f"{flag}: expected a number ({unit}), got {text!r}") from None


def parse_numbers(flag: str, text: str, count: int, names: str, unit: str) -> np.ndarray:
    """``count`` comma-separated finite numbers, e.g. ``--start -0.1,0.35``."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = None
    if values is None or len(values) != count:
        raise InputError(f"{flag}: expected {count} comma-separated numbers {names} ({unit}), got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag}: expected finite numbers {names} ({unit}), got {text!r}")
    return np.array(values)


def parse_int(flag: str, text: str, minimum: int) -> int:
    """An integer >= ``minimum``."""
    try:
        n = int(str(text).strip())
    except ValueError:
        raise InputError(f"{flag}: expected an integer >= {minimum}, got {text!r}") from None
    if n < minimum:
        raise InputError(f"{flag}: expected an integer >= {minimum}, got {text!r}")
    return n


def parse_viscosity(flag: str, text: str | None):
    """``gomi-osu``, ``table``, ``none`` (checked by the library) or four numbers B11,B12,B21,B22."""
    if text is None:
        return None
    if "," in text:
        return parse_numbers(flag, text, 4, "B11,B12,B21,B22", "N*m*s/rad").reshape(2, 2)
    return text


# -- shared option groups ---------------------------------------------------------------------

def add_arm_options(p: argparse.ArgumentParser) -> None:
    """``--plane`` and ``--arm``."""
    p.add_argument("--plane", default="horizontal", metavar="horizontal|sagittal",
                   help="plane of the movement (default: horizontal). Horizontal: x right, y forward; "
                        "sagittal: x forward, z up, gravity 9.8 m/s^2 along -z")
    p.add_argument("--arm", default="wada2004", metavar="PRESET|FILE.toml",
                   help="arm parameters: a preset name or a TOML file with M1 M2 (kg), L1 L2 S1 S2 (m), "
                        "I1 I2 (kg*m^2), optional B11 B12 B21 B22 (N*m*s/rad), or only L1 L2 (m) to scale "
                        "the preset (default: wada2004, Table 1 of Wada & Kawato 2004)")


def add_viscosity_option(p: argparse.ArgumentParser) -> None:
    """``--viscosity``."""
    p.add_argument("--viscosity", default=None, metavar="gomi-osu|table|none|B11,B12,B21,B22",
                   help="joint viscosity B (N*m*s/rad): gomi-osu (Eq. 9 of Wada et al. 2001, iterated to "
                        "a fixed point), table (the arm's constant B), none (B = 0) or four numbers. "
                        "Default: gomi-osu for ctc; none for tc (B = 0 by definition) and for hj/aj "
                        "(where B only changes the reported torques)")


def add_output_options(p: argparse.ArgumentParser, plot: bool = True) -> None:
    """``--json``, ``--csv`` and (optionally) ``--plot``."""
    g = p.add_argument_group("outputs (written only if the whole command succeeds)")
    g.add_argument("--json", metavar="FILE", default=None,
                   help="write the full result as JSON (SI units, listed under the 'units' key)")
    g.add_argument("--csv", metavar="FILE", default=None,
                   help="write the samples as CSV: t_s, theta1_rad, theta2_rad, x_m, y_m (z_m in the "
                        "sagittal plane), speed_m_per_s, tau1_Nm, tau2_Nm")
    if plot:
        g.add_argument("--plot", metavar="FILE.png", default=None,
                       help="write a PNG figure: workspace (m) and tangential speed (m/s) against time (s)")


@dataclass
class Outputs:
    """Validated output paths of a command (None where not requested)."""

    json: str | None = None
    csv: str | None = None
    plot: str | None = None


def prepare_outputs(args: argparse.Namespace) -> Outputs:
    """Check the output paths before any work is done.

    Raises
    ------
    InputError
        If a directory does not exist or is not writable, the same file is
        requested twice, the plot file does not end in ``.png``, or matplotlib
        is needed and missing.
    """
    from .io import check_output_path

    out = Outputs(json=getattr(args, "json", None), csv=getattr(args, "csv", None),
                  plot=getattr(args, "plot", None))
    seen: dict[str, str] = {}
    for flag, path in (("--json", out.json), ("--csv", out.csv), ("--plot", out.plot)):
        if path is None:
            continue
        p = check_output_path(path, flag)
        key = str(p.resolve())
        if key in seen:
            raise InputError(f"{flag}: {path!r} is also the {seen[key]} file; give different files")
        seen[key] = flag
    if out.plot is not None:
        if not out.plot.lower().endswith(".png"):
            raise InputError(f"--plot: expected a .png file name, got {out.plot!r}")
        from .plotting import require_matplotlib

        try:
            require_matplotlib()
        except InputError as exc:
            raise InputError(f"--plot: {exc}") from None
    return out


def write_outputs(result, outputs: Outputs) -> list[str]:
    """Render every requested output, then write them together (atomically); return the paths."""
    from .io import csv_text, json_text, write_files

    files: dict[str, str | bytes] = {}
    if outputs.json is not None:
        files[outputs.json] = json_text(result)
    if outputs.csv is not None:
        files[outputs.csv] = csv_text(result)
    if outputs.plot is not None:
        from .plotting import render_png

        files[outputs.plot] = render_png(result)
    if files:
        write_files(files)
    return list(files)


# -- armtraj solve ---------------------------------------------------------------------------

def _add_solve(sub) -> None:
    p = sub.add_parser(
        "solve", help="compute one optimal point-to-point trajectory",
        description="Compute the optimal rest-to-rest trajectory of one criterion between two hand "
                    "positions (or joint postures) in a given time. Units are SI; the frame has the "
                    "shoulder at the origin (CONVENTIONS.md).",
        allow_abbrev=False)
    p.add_argument("--criterion", metavar="CRITERION", help=f"optimality criterion: {_CRITERION_HELP}")
    p.add_argument("--start", metavar="X,Y",
                   help="start hand position (m), shoulder at the origin; X,Z in the sagittal plane")
    p.add_argument("--end", metavar="X,Y", help="end hand position (m); X,Z in the sagittal plane")
    p.add_argument("--start-angles-deg", metavar="A,B",
                   help="start posture instead of --start: shoulder, elbow angles (deg); the shoulder angle from "
                        "+x (horizontal plane) or from hanging down (sagittal), the elbow relative to "
                        "the upper arm, in (0, 180)")
    p.add_argument("--end-angles-deg", metavar="A,B",
                   help="end posture instead of --end: shoulder, elbow angles (deg); elbow in (0, 180)")
    p.add_argument("--duration", metavar="T", help="movement time (s), > 0")
    add_arm_options(p)
    add_viscosity_option(p)
    p.add_argument("--samples", default="101", metavar="N",
                   help="number of uniformly spaced time samples in the outputs, >= 2 (default: 101)")
    p.add_argument("--method", default=None, metavar="galerkin|wada2001|newton",
                   help="Euler-Poisson solver for tc/ctc (default: galerkin); ignored by hj/aj")
    p.add_argument("--basis-size", default="auto", metavar="auto|K",
                   help="basis size K for tc/ctc (K + 1 Jacobi functions per joint), an integer from 4 to 200, "
                        "or auto to increase K until the Euler-Poisson residual meets its tolerance "
                        "(default: auto)")
    add_output_options(p)
    p.set_defaults(func=_cmd_solve)


def _endpoints(args) -> dict:
    """The ``start``/``end`` or ``start_angles``/``end_angles`` keywords of :func:`armtraj.solve`."""
    hand = {"--start": args.start, "--end": args.end}
    deg = {"--start-angles-deg": args.start_angles_deg, "--end-angles-deg": args.end_angles_deg}
    if any(v is not None for v in hand.values()) and any(v is not None for v in deg.values()):
        used = [f for f, v in {**hand, **deg}.items() if v is not None]
        raise InputError(f"{', '.join(used)}: give hand positions (--start/--end, m) or joint angles "
                         "(--start-angles-deg/--end-angles-deg), not both")
    if any(v is not None for v in deg.values()):
        out = {}
        for flag, key in (("--start-angles-deg", "start_angles"), ("--end-angles-deg", "end_angles")):
            text = deg[flag]
            if text is None:
                other = "--end-angles-deg" if flag == "--start-angles-deg" else "--start-angles-deg"
                raise InputError(f"{flag} is required with {other} (shoulder,elbow in deg)")
            a = parse_numbers(flag, text, 2, "shoulder,elbow", "deg")
            # Checked here, in degrees, so the message speaks the units of the flag.
            if not 0.0 < a[1] < 180.0:
                raise InputError(f"{flag}: elbow angle {a[1]:g} deg is outside (0, 180); "
                                 "a human elbow is flexed between 0 and 180 deg")
            out[key] = np.radians(a)
        return out
    for flag, other in (("--start", "--end"), ("--end", "--start")):
        if hand[flag] is None:
            if hand[other] is None:
                raise InputError("--start and --end (hand positions, m) are required, "
                                 "or --start-angles-deg and --end-angles-deg")
            raise InputError(f"{flag} is required with {other} (hand position X,Y in m)")
    return {"start": parse_numbers("--start", args.start, 2, "X,Y", "m"),
            "end": parse_numbers("--end", args.end, 2, "X,Y", "m")}


def _solve_kwargs(args) -> dict:
    if args.criterion is None:
        raise InputError(f"--criterion is required: {_CRITERION_HELP}")
    if args.duration is None:
        raise InputError("--duration is required (movement time in s)")
    kw = dict(criterion=args.criterion, duration=parse_float("--duration", args.duration, "s"),
              plane=args.plane, arm=args.arm, viscosity=parse_viscosity("--viscosity", args.viscosity),
              method=args.method, basis_size=args.basis_size,
              samples=parse_int("--samples", args.samples, 2))
    kw.update(_endpoints(args))
    return kw


def _fmt_pair(a, fmt: str = ".4g") -> str:
    return "(" + ", ".join(format(float(v), fmt) for v in a) + ")"


def format_summary(result) -> str:
    """A short human-readable report of a :class:`~armtraj.SolveResult`."""
    from ._solve import COST_UNITS

    second = "z" if result.plane == "sagittal" else "y"
    B = np.asarray(result.viscosity)
    rows = [
        ("criterion", result.criterion),
        ("plane", result.plane),
        ("arm", result.arm.name),
        ("duration", f"{result.duration:g} s"),
        ("start", f"hand (x, {second}) = {_fmt_pair(result.hand[0])} m, "
                   f"angles = {_fmt_pair(np.degrees(result.theta[0]))} deg"),
        ("end", f"hand (x, {second}) = {_fmt_pair(result.hand[-1])} m, "
                 f"angles = {_fmt_pair(np.degrees(result.theta[-1]))} deg"),
        ("cost", f"{result.cost:.10g} {COST_UNITS.get(result.criterion, '')}"),
        ("status", f"{result.status} (converged: {'yes' if result.converged else 'no'})"),
        ("iterations", str(result.iterations)),
        ("solve time", f"{result.solve_time_s:.3g} s"),
        ("peak speed", f"{float(np.max(result.speed)):.4g} m/s"),
    ]
    if result.method is not None:
        rows += [
            ("method", result.method),
            ("K", str(result.basis_size)),
            # E_i of Eq. (11) has the units of dF/dtheta_i, F = sum (dtau_i/dt)^2.
            ("|E|max", f"{result.ep_residual_max:.3g} N^2*m^2/(s^2*rad)"),
            ("relative residual", f"{result.ep_residual_rel:.3g}"),
        ]
    b_note = ""
    if result.viscosity_iterations:
        b_note = f" (Gomi-Osu fixed point, {result.viscosity_iterations} updates)"
    rows.append(("B", f"[[{B[0, 0]:.4g}, {B[0, 1]:.4g}], [{B[1, 0]:.4g}, {B[1, 1]:.4g}]] N*m*s/rad{b_note}"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


#: Keyword names of the library that have a command-line flag of another spelling.
_FLAG_OF = {"criterion": "--criterion", "duration": "--duration", "start": "--start", "end": "--end",
            "plane": "--plane", "arm": "--arm", "viscosity": "--viscosity", "method": "--method",
            "basis_size": "--basis-size", "samples": "--samples"}


@contextlib.contextmanager
def _library_names_as_flags():
    """Re-raise a library InputError that starts with ``name:`` as ``--flag:``.

    The library names its keyword arguments; a command-line user typed flags.
    """
    try:
        yield
    except InputError as exc:
        msg = str(exc)
        name, sep, rest = msg.partition(":")
        if sep and name in _FLAG_OF:
            raise InputError(f"{_FLAG_OF[name]}:{rest}") from None
        raise


def _cmd_solve(args) -> int:
    import armtraj

    kwargs = _solve_kwargs(args)
    outputs = prepare_outputs(args)   # before the solve: a bad path costs nothing
    with _library_names_as_flags():
        result = armtraj.solve(**kwargs)  # raises ConvergenceError unless converged
    written = write_outputs(result, outputs)
    print(format_summary(result))
    for path in written:
        print(f"wrote {path}")
    return 0


# -- entry point -----------------------------------------------------------------------------

#: Functions adding one subcommand each to the subparsers object.
SUBCOMMANDS: list[Callable] = [_add_solve]


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (every subcommand in :data:`SUBCOMMANDS`)."""
    parser = argparse.ArgumentParser(
        prog=PROG, allow_abbrev=False,
        description="Optimal trajectories of the two-link human arm (SI units; see docs/cli.md).",
        epilog="exit codes: 0 success, 2 invalid input, 3 solver did not converge")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def _error(message: str) -> None:
    # One line whatever the message holds (TOML parse errors, paths with newlines).
    one_line = " ".join(str(message).split())
    print(f"{PROG}: error: {one_line}", file=sys.stderr)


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
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (2), --help and --version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return args.func(args)
    except InputError as exc:
        _error(str(exc))
        return 2
    except ConvergenceError as exc:
        _error(str(exc))
        return 3


if __name__ == "__main__":
    sys.exit(main())
