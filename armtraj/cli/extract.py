"""``armtraj extract``: the fewest via points that regenerate a recorded movement."""

from __future__ import annotations

import argparse

from armtraj._errors import InputError
from armtraj._validate import choice
from armtraj.analysis.extract import BOUNDARIES, extract_via_points
from armtraj.analysis.recordings import MovementError
from armtraj.cli._args import (
    FLAG_OF,
    add_arm_options,
    add_dpi_option,
    add_recording_options,
    add_viscosity_option,
    library_names_as_flags,
    load_recording,
    parse_int,
    parse_positive,
    parse_viscosity,
    prepare_outputs,
)
from armtraj.cli._format import format_extraction
from armtraj.cli._progress import ProgressBar, progress_enabled
from armtraj.io.extraction import extraction_csv_text
from armtraj.io.results import json_text, provenance, provenance_line, write_files
from armtraj.plotting.handwriting import build_extraction_figure

__all__ = ["add", "run"]


def add(sub) -> argparse.ArgumentParser:
    """Add the ``extract`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "extract",
        help="extract the fewest via points that regenerate a recorded movement",
        description="Extract the fewest via points (positions on the recording and their times) such that the "
        "trajectory regenerated through them by a criterion stays within a tolerance of the "
        "recording (Wada & Kawato 1995; Eq. 2 of Wada & Kawato 2004). The recording is low-pass "
        "filtered (--cutoff) and cut at the onset and offset where its speed crosses 5 % of the "
        "peak; the tolerance is checked against that filtered signal, and the distance to the "
        "recording as given is reported too. Every time is in the recording's own clock. Units SI.",
    )
    add_recording_options(p, "recording")
    p.add_argument(
        "--boundary",
        default="rest",
        metavar="rest|measured",
        help="the regenerated movement starts and ends at rest (default, the paper's setting), or "
        "with the filtered recording's velocity and acceleration at the onset and offset "
        "(measured: the 5 %% cut leaves the hand moving at both ends)",
    )
    p.add_argument(
        "--no-refine", action="store_true", help="greedy insertion and pruning only (no sliding of via points; faster)"
    )
    p.add_argument(
        "--max-via",
        default="80",
        metavar="N",
        help="give up (tolerance not met, exit 0 with a warning) beyond N via points (default 80)",
    )
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (it is drawn on stderr only when stderr is a terminal)",
    )
    add_arm_options(p)
    add_viscosity_option(p)
    g = p.add_argument_group("outputs (written only if the whole command succeeds, before the summary is printed)")
    g.add_argument(
        "--json",
        metavar="FILE",
        default=None,
        help="write the result as JSON: count, via (t s, x m, y m), onset_s and offset_s, max_error "
        "and rms_error (m, against the filtered recording: the tolerance), recorded_max_error "
        "and recorded_rms_error (m, against the recording as given), t, hand (regenerated), "
        "filtered, and recorded_t, recorded; times in the recording's clock",
    )
    g.add_argument(
        "--csv",
        metavar="FILE",
        default=None,
        help="write the samples from onset to offset as CSV: t_s (the recording's clock), "
        "x_recorded_m, y_recorded_m (as given), x_filtered_m, y_filtered_m (what the tolerance "
        "is checked on), x_m, y_m (regenerated), error_recorded_m, error_filtered_m; z instead "
        "of y in the sagittal plane",
    )
    g.add_argument(
        "--plot",
        metavar="FILE.png|.pdf|.svg",
        default=None,
        help="write a figure (png, pdf or svg, by the extension): filtered and regenerated paths (m) "
        "with the via points, and the error (mm) against time (s)",
    )
    add_dpi_option(g)
    p.set_defaults(func=run)
    return p


def _options(args: argparse.Namespace) -> dict:
    """The validated numeric and choice options (checked before the recording is read)."""
    tol = parse_positive("--tolerance", args.tolerance, "m")
    # checked here: the filter itself would blame the sampling rate for a cutoff of 0
    cutoff = parse_positive("--cutoff", args.cutoff, "Hz")
    return dict(
        tolerance=tol,
        cutoff=cutoff,
        metric=choice("--metric", args.metric, ("max", "rms")),
        boundary=choice("--boundary", args.boundary, BOUNDARIES),
        max_via=parse_int("--max-via", args.max_via, 0),
        viscosity=parse_viscosity("--viscosity", args.viscosity),
    )


def run(args: argparse.Namespace) -> int:
    """Run ``armtraj extract``; return 0 (raise InputError / ConvergenceError for exit codes 2 / 3).

    The requested files are written (atomically, all together) before anything
    is printed, so that a closed stdout (``armtraj extract ... | head -1``)
    cannot lose them.
    """
    outputs = prepare_outputs(args)
    opts = _options(args)
    name, t, xy, placement, arm = load_recording(args, prepare=False)
    flags = dict(
        FLAG_OF,
        tolerance="--tolerance",
        metric="--metric",
        cutoff="--cutoff",
        boundary="--boundary",
        max_via="--max-via",
        recording=name,
    )
    with ProgressBar(progress_enabled(args.no_progress), desc=f"extract {name}", unit="solve") as bar:

        def progress(step, count, error):
            bar.update(1, via=count, error=f"{error * 1e3:.3g} mm")

        try:
            with library_names_as_flags(flags):
                ex = extract_via_points(
                    t,
                    xy,
                    opts["tolerance"],
                    criterion=args.criterion,
                    metric=opts["metric"],
                    plane=args.plane,
                    arm=arm,
                    viscosity=opts["viscosity"],
                    refine=not args.no_refine,
                    max_via=opts["max_via"],
                    cutoff=opts["cutoff"],
                    boundary=opts["boundary"],
                    progress=progress,
                )
        except MovementError as exc:
            raise InputError(f"{name}: {exc}") from None
    files: dict = {}
    # what produced the files (docs/conventions.md): the arm and plane of the regeneration, the options
    recorded = {"arm": ex.result.arm, "plane": ex.result.plane, "options": dict(opts, refine=not args.no_refine)}
    if outputs.json:
        d = ex.to_dict()
        d["placement"] = placement
        d["name"] = name
        files[outputs.json] = json_text(d, recorded)
    if outputs.csv:
        # the first row is the onset, the last the offset; the comment line states them as well
        segment = {"onset_s": ex.onset_s, "offset_s": ex.offset_s, "cutoff_Hz": ex.cutoff, "boundary": ex.boundary}
        files[outputs.csv] = provenance_line(provenance(ex, **recorded, **segment)) + "\n" + extraction_csv_text(ex)
    if outputs.plot:
        files[outputs.plot] = outputs.figure(
            outputs.plot, build_extraction_figure(ex, title=f"{name}: {ex.count} via points")
        )
    if files:
        used = [
            flag for flag, path in (("--json", outputs.json), ("--csv", outputs.csv), ("--plot", outputs.plot)) if path
        ]
        write_files(files, name="/".join(used))
    print(format_extraction(name, ex))
    for f in files:
        print(f"wrote {f}")
    if not ex.within_tolerance:
        print(f"warning: the tolerance was not met with {ex.count} via points")
    return 0
