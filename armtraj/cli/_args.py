"""What the subcommands share: value parsing, option groups, output files, flag names in messages.

Parsing helpers raise :class:`~armtraj.InputError` (exit code 2, one line) whose
message names the flag, the value and what was expected. Nothing here prints.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable, Sequence

import numpy as np

from armtraj._errors import ConvergenceError, InputError
from armtraj._model.arm import get_arm
from armtraj._model.criteria import CRITERION_HELP
from armtraj._solvers.options import SolverOptions
from armtraj._solvers.point_to_point import MAX_SAMPLES as _MAX_SAMPLES
from armtraj.analysis.datasets import load_lasa
from armtraj.analysis.handwriting import place_in_workspace, prepare_recording
from armtraj.analysis.recordings import MovementError, Recording, read_recording
from armtraj.io.results import check_output_path, csv_text, json_text, write_files
from armtraj._errors import MissingDependencyError
from armtraj._validate import shown as _number  # a bound or computed value, plainly (never np.float64(...))
from armtraj.plotting._figure import DEFAULT_DPI, DPI_RANGE, check_dpi, figure_bytes, figure_format
from armtraj.plotting._figure import require_matplotlib
from armtraj.plotting.solve import build_figure

__all__ = [
    "PROG",
    "FLAG_OF",
    "MAX_SAMPLES",
    "MIN_DURATION",
    "MAX_DURATION",
    "MAX_VISCOSITY",
    "MAX_WORKERS",
    "MAX_SEED",
    "shown",
    "parse_float",
    "parse_range",
    "parse_numbers",
    "parse_int",
    "parse_positive",
    "parse_viscosity",
    "parse_duration",
    "parse_workers",
    "parse_seed",
    "parse_basis_size",
    "parse_samples",
    "add_arm_options",
    "add_viscosity_option",
    "add_output_options",
    "add_dpi_option",
    "figure_dpi",
    "add_endpoint_options",
    "add_certificate_option",
    "add_samples_option",
    "add_limits_option",
    "check_limits",
    "add_recording_options",
    "load_recording",
    "Outputs",
    "prepare_outputs",
    "write_outputs",
    "solver_options",
    "endpoint_kwargs",
    "library_names_as_flags",
    "no_empty_out_dir",
    "ENDPOINT_USAGE",
    "basis_size_hint",
]

PROG = "armtraj"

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
        if tok.startswith("--") and "=" not in tok and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


# -- value parsing (InputError, so that bad values give one-line messages) -----------------

#: Most samples of an output (the library's bound, armtraj._solvers.point_to_point.MAX_SAMPLES).
MAX_SAMPLES = _MAX_SAMPLES
#: Shortest and longest movement the command line plans (s): below 1 ms the costs (~ 1/T^5) overflow
#: towards inf; above 1000 s nothing is a reaching movement and the Gomi-Osu rule is far outside its data.
MIN_DURATION, MAX_DURATION = 1e-3, 1e3
#: Largest magnitude of a viscosity entry (N*m*s/rad); human joints are near 1 (Gomi & Osu 1998).
MAX_VISCOSITY = 1e3
#: Most worker processes (a guard against a typo such as --workers 20000, which would fork them all).
MAX_WORKERS = 1024
#: Largest seed (NumPy's legacy seeds are 32-bit; kept for every command so a seed means the same everywhere).
MAX_SEED = 2**32 - 1


def shown(text) -> str:
    """A value typed by the user, as a message shows it: a number plainly (``0.245``), other text quoted."""
    s = str(text).strip()
    try:
        float(s)
    except ValueError:
        return repr(str(text))
    return s


def parse_float(flag: str, text: str, unit: str) -> float:
    """One number, e.g. ``--duration 0.6``; finiteness and range are checked by :func:`parse_range` or the consumer."""
    try:
        return float(text)
    except (TypeError, ValueError):
        what = f"a number ({unit})" if unit else "a number"
        raise InputError(f"{flag}: expected {what}, got {shown(text)}") from None


def parse_range(
    flag: str, text: str, unit: str, low: float | None = None, high: float | None = None, *, low_open: bool = False
) -> float:
    """A finite number in ``[low, high]`` (``(low, high]`` with ``low_open``); None leaves a side unbounded."""
    v = parse_float(flag, text, unit)
    below = low is not None and (v <= low if low_open else v < low)
    above = high is not None and v > high
    if not math.isfinite(v) or below or above:
        if low is not None and high is not None:
            what = f"a number in {'(' if low_open else '['}{_number(low)}, {_number(high)}]"
        elif low is not None:
            what = f"a finite number {'>' if low_open else '>='} {_number(low)}"
        elif high is not None:
            what = f"a finite number <= {_number(high)}"
        else:
            what = "a finite number"
        raise InputError(f"{flag}: expected {what}{f' ({unit})' if unit else ''}, got {shown(text)}")
    return v


def parse_positive(flag: str, text: str, unit: str = "", maximum: float | None = None) -> float:
    """A positive finite number, at most ``maximum`` if given."""
    return parse_range(flag, text, unit, 0.0, maximum, low_open=True)


def parse_duration(flag: str, text: str) -> float:
    """A movement time (s) in [:data:`MIN_DURATION`, :data:`MAX_DURATION`]."""
    return parse_range(flag, text, "s", MIN_DURATION, MAX_DURATION)


def parse_numbers(flag: str, text: str, count: int, names: str, unit: str, bound: float | None = None) -> np.ndarray:
    """``count`` comma-separated finite numbers, e.g. ``--start -0.1,0.35``; with ``bound``, each ``|v| <= bound``."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = None
    if values is None or len(values) != count:
        raise InputError(f"{flag}: expected {count} comma-separated numbers {names} ({unit}), got {shown(text)}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag}: expected finite numbers {names} ({unit}), got {shown(text)}")
    if bound is not None and any(abs(v) > bound for v in values):
        raise InputError(
            f"{flag}: expected numbers {names} from {_number(-bound)} to {_number(bound)} ({unit}), got {shown(text)}"
        )
    return np.array(values)


def parse_int(flag: str, text: str, minimum: int, maximum: int | None = None) -> int:
    """An integer >= ``minimum`` (and <= ``maximum`` if given)."""
    what = f"an integer >= {minimum}" if maximum is None else f"an integer from {minimum} to {maximum}"
    # Very long inputs are not echoed in full (a 5000-digit number is also beyond Python's int() limit).
    got = shown(text) if len(str(text)) <= 40 else f"{str(text)[:20]!r}... ({len(str(text))} characters)"
    try:
        n = int(str(text).strip())
    except ValueError:
        raise InputError(f"{flag}: expected {what}, got {got}") from None
    if n < minimum or (maximum is not None and n > maximum):
        raise InputError(f"{flag}: expected {what}, got {got}")
    return n


def parse_workers(flag: str, text: str | None) -> int | None:
    """``--workers N``: None (the default: the machine's cores) or an integer from 1 to :data:`MAX_WORKERS`."""
    return None if text is None else parse_int(flag, text, 1, MAX_WORKERS)


def parse_seed(flag: str, text: str | None) -> int | None:
    """``--seed N``: None or an integer from 0 to :data:`MAX_SEED`."""
    return None if text is None else parse_int(flag, text, 0, MAX_SEED)


def parse_basis_size(flag: str, text: str):
    """``--basis-size``: ``auto`` or an integer K from 4 to 200."""
    if str(text).strip().lower() == "auto":
        return "auto"
    try:
        return parse_int(flag, text, 4, 200)
    except InputError:
        raise InputError(
            f"{flag}: expected auto or an integer from 4 to 200 (the basis size K), got {shown(text)}"
        ) from None


def parse_samples(args: argparse.Namespace, duration: float) -> int:
    """The number of samples from ``--samples N`` or ``--rate HZ`` (:func:`add_samples_option`).

    With ``--rate``, ``samples = round(duration * rate) + 1``: the samples span
    [0, T] with both ends, spaced T / (samples - 1), which is 1 / rate exactly
    when T * rate is an integer.
    """
    rate = getattr(args, "rate", None)
    if rate is not None and args.samples is not None:
        raise InputError("--samples, --rate: give the number of samples or the sampling rate, not both")
    if rate is None:
        return parse_int("--samples", "101" if args.samples is None else args.samples, 2, MAX_SAMPLES)
    hz = parse_positive("--rate", rate, "Hz")
    n = math.floor(duration * hz + 0.5) + 1 if math.isfinite(duration * hz) else math.inf
    if not 2 <= n <= MAX_SAMPLES:
        raise InputError(
            f"--rate: {shown(rate)} Hz over --duration {_number(duration)} s gives "
            f"{n if math.isfinite(n) else 'too many'} samples; expected 2 to {MAX_SAMPLES} "
            "(samples = round(duration * rate) + 1)"
        )
    return int(n)


def parse_viscosity(flag: str, text: str | None):
    """``gomi-osu``, ``table``, ``none`` (checked by the library) or four numbers B11,B12,B21,B22."""
    if text is None:
        return None
    if "," in text:
        return parse_numbers(flag, text, 4, "B11,B12,B21,B22", "N*m*s/rad", bound=MAX_VISCOSITY).reshape(2, 2)
    return text


# -- shared option groups ---------------------------------------------------------------------


def add_arm_options(p: argparse.ArgumentParser) -> None:
    """``--plane`` and ``--arm``."""
    p.add_argument(
        "--plane",
        default="horizontal",
        metavar="horizontal|sagittal",
        help="plane of the movement (default: horizontal). Horizontal: x right, y forward; "
        "sagittal: x forward, z up, gravity 9.8 m/s^2 along -z",
    )
    p.add_argument(
        "--arm",
        default="wada2004",
        metavar="PRESET|FILE.toml",
        help="arm parameters: a preset name or a TOML file with M1 M2 (kg), L1 L2 S1 S2 (m), "
        "I1 I2 (kg*m^2), optional B11 B12 B21 B22 (N*m*s/rad), or only L1 L2 (m) to scale "
        "the preset (default: wada2004, Table 1 of Wada & Kawato 2004)",
    )


def add_viscosity_option(p: argparse.ArgumentParser) -> None:
    """``--viscosity``."""
    p.add_argument(
        "--viscosity",
        default=None,
        metavar="gomi-osu|table|none|B11,B12,B21,B22",
        help="joint viscosity B (N*m*s/rad): gomi-osu (Eq. 9 of Wada et al. 2001, iterated to "
        "a fixed point), table (the arm's constant B), none (B = 0) or four numbers. "
        "Default: gomi-osu for ctc; none for tc (B = 0 by definition) and for hj/aj "
        "(where B only changes the reported torques)",
    )


def add_samples_option(p: argparse.ArgumentParser) -> None:
    """``--samples`` or ``--rate`` (one of them; read with :func:`parse_samples`)."""
    p.add_argument(
        "--samples",
        default=None,
        metavar="N",
        help=f"number of uniformly spaced time samples in the outputs, both ends included, from 2 to "
        f"{MAX_SAMPLES} (default: 101)",
    )
    p.add_argument(
        "--rate",
        default=None,
        metavar="HZ",
        help="instead of --samples: a sampling rate (Hz, > 0), e.g. a recording's 200; "
        "samples = round(duration * rate) + 1",
    )


def add_limits_option(p: argparse.ArgumentParser) -> None:
    """``--strict-limits``."""
    p.add_argument(
        "--strict-limits",
        action="store_true",
        help="exit with code 3 (writing nothing) when the elbow leaves its range (0, 180) deg along "
        "the movement; the criteria have no joint limits, so an optimum may bend the elbow "
        "backwards (by default the summary says so)",
    )


def check_limits(args: argparse.Namespace, result) -> None:
    """With ``--strict-limits``, a result whose elbow leaves (0, π) is an error (exit code 3)."""
    if getattr(args, "strict_limits", False) and not result.within_joint_limits:
        lo, hi = np.degrees(result.elbow_range)
        raise ConvergenceError(
            f"--strict-limits: the elbow leaves its range (0, 180) deg along the movement "
            f"(from {lo:.4g} to {hi:.4g} deg); the criteria have no joint limits",
            result,
        )


def add_certificate_option(p: argparse.ArgumentParser) -> None:
    """``--certificate``."""
    p.add_argument(
        "--certificate",
        default="auto",
        metavar="auto|cost|residual",
        help="what a converged tc/ctc solution guarantees: cost: the cost changes by at most 1e-9 "
        "(relative) when the basis is enlarged; residual: the pointwise Euler-Poisson residual "
        "meets its tolerance (several times slower); auto (default): cost for galerkin, "
        "residual for the collocation methods",
    )


def add_output_options(p: argparse.ArgumentParser, plot: bool = True):
    """``--json``, ``--csv`` and (optionally) ``--plot``; returns the argument group (for more outputs)."""
    g = p.add_argument_group("outputs (written only if the whole command succeeds)")
    g.add_argument(
        "--json",
        metavar="FILE",
        default=None,
        help="write the full result as JSON (SI units, listed under the 'units' key)",
    )
    g.add_argument(
        "--csv",
        metavar="FILE",
        default=None,
        help="write the samples as CSV: t_s, theta1_rad, theta2_rad, x_m, y_m (z_m in the "
        "sagittal plane), speed_m_per_s, tau1_Nm, tau2_Nm",
    )
    if plot:
        g.add_argument(
            "--plot",
            metavar="FILE.png|.pdf|.svg",
            default=None,
            help="write a figure, in the format of the file name's extension (png, pdf or svg): the "
            "workspace with the arm at start and end and the hand path (m); speed (m/s), joint "
            "angles (deg), joint torques (N*m) and torque rate (N*m/s) against time (s)",
        )
        add_dpi_option(g)
    return g


def figure_dpi(args: argparse.Namespace, plots: bool, off_flag: str | None) -> float | None:
    """``--dpi`` of a command that writes a directory of PNG figures: None (the default) or
    checked; refused with ``off_flag`` (e.g. ``--no-plots``), which writes no figure."""
    dpi = getattr(args, "dpi", None)
    if dpi is None:
        return None
    if not plots:
        raise InputError(f"--dpi: no figure is written with {off_flag}")
    return check_dpi(dpi, "--dpi")


def add_dpi_option(g) -> None:
    """``--dpi N``: the resolution of the figure files (checked by :func:`prepare_outputs`)."""
    g.add_argument(
        "--dpi",
        metavar="N",
        default=None,
        help=f"resolution of the figure files, dots per inch, {DPI_RANGE[0]} to {DPI_RANGE[1]} "
        f"(default {DEFAULT_DPI}; in pdf and svg files only raster content depends on it)",
    )


#: The required options of :func:`add_endpoint_options`, for the usage lines of ``solve`` and ``via``.
ENDPOINT_USAGE = (
    "--criterion CRITERION (--start X,Y --end X,Y | --start-angles-deg A,B --end-angles-deg A,B) --duration T"
)


def add_endpoint_options(p: argparse.ArgumentParser, duration_help: str) -> None:
    """``--criterion``, the start and end (hand positions or postures) and ``--duration``."""
    p.add_argument("--criterion", metavar="CRITERION", help=f"optimality criterion: {CRITERION_HELP}")
    p.add_argument(
        "--start", metavar="X,Y", help="start hand position (m), shoulder at the origin; X,Z in the sagittal plane"
    )
    p.add_argument("--end", metavar="X,Y", help="end hand position (m); X,Z in the sagittal plane")
    p.add_argument(
        "--start-angles-deg",
        metavar="A,B",
        help="start posture instead of --start: shoulder, elbow angles (deg); the shoulder angle from "
        "+x (horizontal plane) or from hanging down (sagittal), the elbow relative to "
        "the upper arm, in (0, 180)",
    )
    p.add_argument(
        "--end-angles-deg",
        metavar="A,B",
        help="end posture instead of --end: shoulder, elbow angles (deg); elbow in (0, 180)",
    )
    p.add_argument("--duration", metavar="T", help=duration_help)


# -- parsed options -> library keywords -------------------------------------------------------

#: Statuses of a solution that did not meet its certificate at the basis size it was given.
_BASIS_TOO_SMALL = ("cost-not-certified", "residual-too-large")


def basis_size_hint(basis_size, status) -> str:
    """What to add to a convergence error when a fixed ``--basis-size`` is the cause ('' otherwise)."""
    if basis_size in (None, "auto") or str(status) not in _BASIS_TOO_SMALL:
        return ""
    return f" (--basis-size {basis_size} is too small to meet the certificate: give a larger K or auto)"


def solver_options(args: argparse.Namespace) -> SolverOptions:
    """The SolverOptions of the --certificate flag (validated by the library, at construction)."""
    with library_names_as_flags():
        return SolverOptions(certificate=args.certificate)


def endpoint_kwargs(args: argparse.Namespace) -> dict:
    """The ``start``/``end`` or ``start_angles``/``end_angles`` keywords of the solvers."""
    hand = {"--start": args.start, "--end": args.end}
    deg = {"--start-angles-deg": args.start_angles_deg, "--end-angles-deg": args.end_angles_deg}
    if any(v is not None for v in hand.values()) and any(v is not None for v in deg.values()):
        used = [f for f, v in {**hand, **deg}.items() if v is not None]
        raise InputError(
            f"{', '.join(used)}: give hand positions (--start/--end, m) or joint angles "
            "(--start-angles-deg/--end-angles-deg), not both"
        )
    if any(v is not None for v in deg.values()):
        out = {}
        for flag, key in (("--start-angles-deg", "start_angles"), ("--end-angles-deg", "end_angles")):
            text = deg[flag]
            if text is None:
                other = "--end-angles-deg" if flag == "--start-angles-deg" else "--start-angles-deg"
                raise InputError(f"{flag} is required with {other} (shoulder,elbow in deg)")
            a = parse_numbers(flag, text, 2, "shoulder,elbow", "deg")
            # Checked here, in degrees, so the message speaks the units of the flag.
            if not -180.0 <= a[0] <= 180.0:
                raise InputError(
                    f"{flag}: shoulder angle {a[0]:g} deg is outside [-180, 180] deg "
                    "(one turn; give the same posture within it)"
                )
            if not 0.0 < a[1] < 180.0:
                raise InputError(
                    f"{flag}: elbow angle {a[1]:g} deg is outside (0, 180); "
                    "a human elbow is flexed between 0 and 180 deg"
                )
            out[key] = np.radians(a)
        return out
    for flag, other in (("--start", "--end"), ("--end", "--start")):
        if hand[flag] is None:
            if hand[other] is None:
                raise InputError(
                    "--start and --end (hand positions, m) are required, or --start-angles-deg and --end-angles-deg"
                )
            raise InputError(f"{flag} is required with {other} (hand position X,Y in m)")
    return {
        "start": parse_numbers("--start", args.start, 2, "X,Y", "m"),
        "end": parse_numbers("--end", args.end, 2, "X,Y", "m"),
    }


#: Keyword names of the library that have a command-line flag of another spelling.
FLAG_OF = {
    "criterion": "--criterion",
    "duration": "--duration",
    "start": "--start",
    "end": "--end",
    "plane": "--plane",
    "arm": "--arm",
    "viscosity": "--viscosity",
    "method": "--method",
    "basis_size": "--basis-size",
    "samples": "--samples",
    "options.certificate": "--certificate",
    "start_angles": "--start-angles-deg",
    "end_angles": "--end-angles-deg",
}


@contextlib.contextmanager
def library_names_as_flags(flags: dict | None = None, via_flag: str | None = None):
    """Re-raise a library InputError that starts with ``name:`` as ``--flag:``.

    The library names its keyword arguments; a command-line user typed flags.
    ``flags`` maps keyword names to flags (default :data:`FLAG_OF`); with
    ``via_flag``, messages about ``via point k`` are prefixed with that flag.
    """
    flags = FLAG_OF if flags is None else flags
    try:
        yield
    except InputError as exc:
        msg = str(exc)
        name, sep, rest = msg.partition(":")
        if sep and name in flags:
            raise InputError(f"{flags[name]}:{rest}") from None
        if via_flag is not None and msg.startswith("via point"):
            raise InputError(f"{via_flag}: {msg}") from None
        raise


@contextlib.contextmanager
def no_empty_out_dir(path):
    """Remove the output directory ``path`` again if the block fails after creating it and left it empty.

    Commands create ``--out DIR`` only when their results are ready
    (:func:`armtraj.io.results.make_out_dir`); if writing then fails (a full
    disk, a signal), the files are removed by the atomic writer, and this
    removes the directory it had created, so that a failed command leaves
    nothing behind. A directory that existed before is never removed.
    """
    existed = Path(path).exists()
    try:
        yield
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):  # not empty, or already gone: leave it as it is
                Path(path).rmdir()
        raise


# -- output files -----------------------------------------------------------------------------


@dataclass
class Outputs:
    """Validated output paths of a command (None where not requested)."""

    json: str | None = None
    csv: str | None = None
    plot: str | None = None
    convergence_plot: str | None = None
    dpi: float | None = None

    def figure(self, path: str, fig) -> bytes:
        """The file of the Figure ``fig`` for ``path``: its extension's format (checked already), ``dpi``."""
        return figure_bytes(fig, figure_format(path), self.dpi)


def prepare_outputs(args: argparse.Namespace) -> Outputs:
    """Check the output paths before any work is done.

    Raises
    ------
    InputError
        If a directory does not exist or is not writable, the same file is
        requested twice, a figure file's extension is not .png, .pdf or .svg,
        ``--dpi`` is not a number from 20 to 1200 or is given without a
        figure, or matplotlib is needed and missing
        (:class:`~armtraj.MissingDependencyError`, also an ImportError).
    """
    out = Outputs(
        json=getattr(args, "json", None),
        csv=getattr(args, "csv", None),
        plot=getattr(args, "plot", None),
        convergence_plot=getattr(args, "convergence_plot", None),
    )
    dpi = getattr(args, "dpi", None)
    if dpi is not None:
        out.dpi = check_dpi(dpi, "--dpi")
        if out.plot is None and out.convergence_plot is None:
            flags = "--plot or --convergence-plot" if hasattr(args, "convergence_plot") else "--plot"
            raise InputError(f"--dpi: only with a figure file ({flags}); no figure is written")
    seen: dict[str, str] = {}
    for flag, path in (
        ("--json", out.json),
        ("--csv", out.csv),
        ("--plot", out.plot),
        ("--convergence-plot", out.convergence_plot),
    ):
        if path is None:
            continue
        p = check_output_path(path, flag)
        key = str(p.resolve())
        if key in seen:
            raise InputError(f"{flag}: {path!r} is also the {seen[key]} file; give different files")
        seen[key] = flag
    for flag, path in (("--plot", out.plot), ("--convergence-plot", out.convergence_plot)):
        if path is None:
            continue
        figure_format(path, flag)
        try:
            require_matplotlib()
        except MissingDependencyError as exc:
            raise MissingDependencyError(f"{flag}: {exc}") from None
    return out


def write_outputs(
    result,
    outputs: Outputs,
    plot: Callable | None = None,
    convergence_plot: Callable | None = None,
    provenance: dict | None = None,
) -> list[str]:
    """Render every requested output, then write them together (atomically); return the paths.

    ``plot`` and ``convergence_plot`` turn the result into a matplotlib Figure
    (default for ``plot``: :func:`armtraj.plotting.solve.build_figure`, the
    solve figure), written in the format of the file's extension at
    ``outputs.dpi`` (:meth:`Outputs.figure`).
    ``provenance`` adds entries (the solver options, the library call) to the
    provenance block of the JSON and CSV files (:func:`armtraj.io.results.provenance`).
    """
    files: dict[str, str | bytes] = {}
    if outputs.json is not None:
        files[outputs.json] = json_text(result, provenance)
    if outputs.csv is not None:
        files[outputs.csv] = csv_text(result, provenance)
    if outputs.plot is not None:
        files[outputs.plot] = outputs.figure(outputs.plot, (build_figure if plot is None else plot)(result))
    if outputs.convergence_plot is not None:
        if convergence_plot is None:
            raise InputError("--convergence-plot: this command has no convergence figure")
        files[outputs.convergence_plot] = outputs.figure(outputs.convergence_plot, convergence_plot(result))
    if files:
        write_files(files)
    return list(files)


# -- a recorded movement (armtraj extract, armtraj handwriting) --------------------------------


def add_recording_options(p: argparse.ArgumentParser, what: str) -> None:
    """The recording (a file or ``--lasa``), its placement, ``--tolerance``, ``--metric``, ``--criterion``,
    ``--cutoff``."""
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "file",
        nargs="?",
        metavar="FILE",
        help=f"the {what}: a table with columns t,x,y (s, m; also t_s, time, x_m, y_m, z_m; comma, tab "
        "or ';' separated, UTF-8) in the arm's frame (shoulder at the origin; kept as they are "
        "unless --scale/--offset), or the long form subject,trial,t,x,y with one movement; or a "
        ".c3d/.trc marker (--marker, --axes) or an OpenSim .mot/.sto (--coordinates). Timestamps "
        "and short gaps are repaired and reported (docs/conventions.md)",
    )
    src.add_argument(
        "--lasa",
        metavar="SHAPE",
        help="a shape of the LASA handwriting dataset instead (needs pip install 'armtraj[datasets]'); "
        "placed in front of the body unless --scale/--offset are given",
    )
    p.add_argument("--demo", default="0", metavar="N", help="LASA demonstration, 0 to 6 (default 0)")
    p.add_argument(
        "--marker",
        default=None,
        metavar="NAME",
        help=".c3d/.trc only: the marker to use (optional if the file has one)",
    )
    p.add_argument(
        "--axes",
        default="x,y",
        metavar="A,B",
        help=".c3d/.trc only: the file's two axes that give the plane's x and y (or z), optionally "
        "signed, e.g. x,-z (default x,y); lengths are scaled to m from the file's units",
    )
    p.add_argument(
        "--coordinates",
        default=None,
        metavar="SHOULDER,ELBOW",
        help=".mot/.sto only: the shoulder and elbow angle columns, taken as the angles of "
        "docs/conventions.md (default: the columns whose names contain shoulder and elbow)",
    )
    p.add_argument(
        "--scale",
        default=None,
        metavar="S",
        help="multiply the recorded coordinates by S (dimensionless) before --offset",
    )
    p.add_argument(
        "--offset",
        default=None,
        metavar="X,Y",
        help="then add this offset (m); with either option alone the other is chosen to place the "
        "shape's centre at 0,0.42 m and its larger side at 0.15 m",
    )
    p.add_argument(
        "--tolerance",
        default="0.002",
        metavar="D",
        help="allowed distance between recording and regenerated trajectory, m (default 0.002)",
    )
    p.add_argument(
        "--metric",
        default="max",
        metavar="max|rms",
        help="which distance --tolerance bounds: the maximum or the root mean square (default max)",
    )
    p.add_argument(
        "--criterion", default="ctc", metavar="CRITERION", help="criterion that regenerates the movement (default ctc)"
    )
    p.add_argument(
        "--cutoff",
        default="10",
        metavar="HZ",
        help="zero-lag low-pass filter cutoff before segmentation, Hz (default 10)",
    )


def load_recording(args: argparse.Namespace, prepare: bool = True):
    """(name, t (s, the file's clock), p (m, arm frame), placement dict, arm) from
    :func:`add_recording_options`' options.

    The file goes through :func:`armtraj.analysis.recordings.read_recording` (every format,
    the repair policy); what was repaired is set as ``args.repair`` (a ``Repair``, or None
    for a LASA shape) and, if anything was, written to stderr as one ``armtraj: note:`` line.
    With ``prepare`` the recording is low-pass filtered and cut to the movement (5 % rule,
    :func:`armtraj.analysis.handwriting.prepare_recording`); without, it is returned as
    recorded (placed), for :func:`armtraj.extract_via_points` to segment itself.
    """
    scale = None if args.scale is None else parse_float("--scale", args.scale, "dimensionless")
    offset = None if args.offset is None else parse_numbers("--offset", args.offset, 2, "X,Y", "m")
    arm = get_arm(args.arm)
    if args.lasa is not None:
        with library_names_as_flags({"demo": "--demo"}):
            rec = load_lasa(args.lasa, parse_int("--demo", args.demo, 0))
        name = rec.trial
        place = True
    else:
        with library_names_as_flags({"axes": "--axes", "coordinates": "--coordinates", "marker": "--marker"}):
            rec = read_recording(
                args.file,
                marker=getattr(args, "marker", None),
                axes=getattr(args, "axes", "x,y"),
                coordinates=getattr(args, "coordinates", None),
                arm=arm,
                plane=args.plane,
            )
        name = Path(args.file).stem
        place = scale is not None or offset is not None
        repair = getattr(rec, "repair", None)
        if repair is not None and repair.changed:
            print(f"{PROG}: note: {args.file}: repaired: {repair.text()}", file=sys.stderr)
    args.repair = getattr(rec, "repair", None)
    placement = {"scale": 1.0, "offset": [0.0, 0.0]}
    xy = np.asarray(rec.xy, float)
    if place:
        with library_names_as_flags({"scale": "--scale", "offset": "--offset"}):
            xy, s, off = place_in_workspace(xy, arm, args.plane, scale=scale, offset=offset)
        placement = {"scale": s, "offset": off.tolist()}
    t, p = np.asarray(rec.t, float), xy
    if prepare:
        try:
            t, p = prepare_recording(
                Recording(rec.subject, rec.trial, rec.t, xy, rec.lines),
                cutoff=parse_positive("--cutoff", args.cutoff, "Hz"),
            )
        except MovementError as exc:
            raise InputError(f"{name}: {exc}") from None
    r = np.linalg.norm(p, axis=1)
    if np.max(r) >= arm.L1 + arm.L2 or np.min(r) <= abs(arm.L1 - arm.L2):
        raise InputError(
            f"{name}: the recording leaves the arm's reach ({r.min():.3g} to {r.max():.3g} m from "
            f"the shoulder); place it with --scale/--offset"
        )
    return name, t, p, placement, arm
