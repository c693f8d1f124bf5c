"""``armtraj compare``: which criterion explains measured movements (Tables 3–4 of Wada et al. 2001).

Exit codes as for the other subcommands: 0 success, 2 unusable input as a
whole (missing or unreadable file, bad header, bad arms TOML, no movement that
could be analysed, bad option). Problems with single movements are reported in
the summary instead; every output is written at the end, atomically
(:func:`armtraj.io.results.write_files`). See docs/compare.md.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

from armtraj._errors import InputError
from armtraj.analysis.compare import (
    MIN_MOVEMENTS_PER_PROCESS,
    CompareOptions,
    analyse,
    movements_csv_text,
    summary,
    table3,
    table3_csv_text,
    table4,
    table4_csv_text,
)
from armtraj.analysis.recordings import PostureWarning, read_arms, read_movements
from armtraj.cli._args import (
    MAX_SAMPLES,
    add_dpi_option,
    figure_dpi,
    library_names_as_flags,
    no_empty_out_dir,
    parse_int,
    parse_positive,
    parse_range,
    parse_workers,
)
from armtraj.cli._format import format_compare
from armtraj.io.results import check_out_dir, json_text, make_out_dir, write_files
from armtraj.plotting.compare import render_paths_png, render_whole_deviation_png
from armtraj.plotting.solve import require_matplotlib

__all__ = ["add", "run", "OUTPUT_FILES"]

#: Files written into ``--out DIR``.
OUTPUT_FILES = ("summary.json", "movements.csv", "table3.csv", "table4.csv", "paths.png", "whole_deviation.png")

#: Keyword names of :class:`~armtraj.analysis.compare.CompareOptions` and their flags.
_FLAGS = {
    "plane": "--plane",
    "criteria": "--criteria",
    "criterion": "--criteria",
    "alpha": "--alpha",
    "filter_order": "--filter-order",
    "missing_arm": "--missing-arm",
    "boundary": "--boundary",
}


def add(sub) -> argparse.ArgumentParser:
    """Add the ``compare`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "compare",
        help="compare measured movements with the four criteria (Tables 3-4 of Wada et al. 2001)",
        description="Segment measured movements (5 % rule), predict each by hj, aj, tc and ctc with the same "
        "start, end, duration and plane on the subject's arm, and compare: whole deviations "
        "(Table 3: r, t, df, p, slope of predicted on measured) and mean squared errors of hand "
        "position, velocity, acceleration and joint torque (Table 4: paired t-tests between "
        "criteria, Bonferroni corrected). SI units; see docs/compare.md.",
        allow_abbrev=False,
    )
    p.add_argument(
        "movements",
        metavar="MOVEMENTS.csv",
        help="measured movements, long form with a header: subject,trial,t,x,y (s, m; the data's "
        "frame; also t_s, time, x_m, y_m), one row a sample; comma, tab or ';' separated, UTF-8. "
        "Repeated or jittered timestamps and short gaps are repaired and reported "
        "(docs/conventions.md, 'Input formats and repair policy')",
    )
    p.add_argument(
        "--arms",
        metavar="ARMS.toml",
        default=None,
        help="subject arms: one table per subject, e.g. [MM] L1 = 0.30 L2 = 0.33 (m), optional "
        "shoulder = [x, y] (m, data frame; default [0, 0]), facing = [fx, fy] (default [0, 1]), "
        'side = "left" (mirrored). Subjects without arm lengths get the default arm',
    )
    p.add_argument(
        "--plane",
        default="horizontal",
        metavar="horizontal|sagittal",
        help="plane of the movements (default: horizontal)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="output directory (created if missing; its parent must exist): " + ", ".join(OUTPUT_FILES),
    )
    p.add_argument(
        "--criteria",
        default="hj,aj,tc,ctc",
        metavar="LIST",
        help="comma-separated criteria to compare (default: hj,aj,tc,ctc)",
    )
    p.add_argument(
        "--cutoff-hz",
        default="10",
        metavar="F",
        help="cutoff (Hz) of the zero-lag Butterworth low-pass filter (default: 10)",
    )
    p.add_argument("--filter-order", default="4", metavar="N", help="Butterworth order (default: 4)")
    p.add_argument(
        "--grid", default="101", metavar="N", help="points of the normalized time grid of the MSEs, >= 3 (default: 101)"
    )
    p.add_argument(
        "--alpha",
        default="0.05",
        metavar="A",
        help="significance level of Table 4 after the Bonferroni correction (default: 0.05)",
    )
    p.add_argument(
        "--boundary",
        default="rest",
        metavar="rest|measured",
        help="rest: predictions are rest to rest (default, as in the paper); measured: they start and "
        "end with the measured velocity and acceleration at onset and offset",
    )
    p.add_argument(
        "--missing-arm",
        default="default",
        metavar="default|skip",
        help="a subject without L1, L2: use the default arm (default; reported) or skip its movements",
    )
    p.add_argument(
        "--workers",
        default=None,
        metavar="N",
        help=f"worker processes (default: one per {MIN_MOVEMENTS_PER_PROCESS} movements, at most one per core; "
        "fewer run quicker in this process); 1 runs in one process",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="do not write paths.png and whole_deviation.png")
    add_dpi_option(p)
    p.add_argument(
        "--max-paths", default="16", metavar="N", help="movements drawn in paths.png (default: 16, the first ones)"
    )
    p.set_defaults(func=run)
    return p


def _options(args: argparse.Namespace) -> CompareOptions:
    crits = tuple(c.strip() for c in str(args.criteria).split(",") if c.strip())
    with library_names_as_flags(_FLAGS):
        return CompareOptions(
            plane=args.plane,
            criteria=crits,
            cutoff_hz=parse_positive("--cutoff-hz", args.cutoff_hz, "Hz"),
            filter_order=parse_int("--filter-order", args.filter_order, 1, 10),
            grid_points=parse_int("--grid", args.grid, 3, MAX_SAMPLES),
            alpha=parse_range("--alpha", args.alpha, "", 0.0, 1.0, low_open=True),
            missing_arm=args.missing_arm,
            boundary=args.boundary,
        )


def run(args: argparse.Namespace) -> int:
    """Run ``armtraj compare`` from parsed arguments; return the exit code (raise InputError for exit 2)."""
    t_start = time.perf_counter()
    options = _options(args)
    out_dir = check_out_dir(args.out, "--out")
    workers = parse_workers("--workers", args.workers)
    max_paths = parse_int("--max-paths", args.max_paths, 1, 10_000)
    plots = not args.no_plots
    dpi = figure_dpi(args, plots, "--no-plots")
    if plots:
        require_matplotlib()
    arms = read_arms(args.arms) if args.arms is not None else {}
    recordings, problems = read_movements(args.movements)
    if not recordings and not problems:
        raise InputError(f"{args.movements!r}: no movement (a header but no sample rows)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PostureWarning)
        analysis = analyse(
            recordings,
            arms,
            options,
            problems=problems,
            workers=workers,
            progress=not args.no_progress,
            arms_source=args.arms or "default arm",
        )
    for w in caught:
        if issubclass(w.category, PostureWarning):
            print(f"armtraj: warning: {' '.join(str(w.message).split())}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if not analysis.movements:
        first = analysis.skipped[0] if analysis.skipped else None
        why = f" (first: subject {first.subject} trial {first.trial}: {first.reason})" if first else ""
        raise InputError(f"no movement could be analysed: {analysis.n_movements} movement(s), all skipped{why}")
    t3 = table3(analysis.movements, options.criteria, options.plane)
    t4 = table4(analysis.movements, options.criteria, options.alpha, options.plane)
    elapsed = time.perf_counter() - t_start
    doc = summary(
        analysis,
        t3,
        t4,
        extra={
            "input": {"movements": str(args.movements), "arms": args.arms},
            "elapsed_s": elapsed,
            "workers": analysis.workers,
        },
    )
    files: dict[str, str | bytes] = {
        str(out_dir / "summary.json"): json_text(doc),
        str(out_dir / "movements.csv"): movements_csv_text(analysis.movements, options.plane),
        str(out_dir / "table3.csv"): table3_csv_text(t3),
        str(out_dir / "table4.csv"): table4_csv_text(t4),
    }
    if plots:
        files[str(out_dir / "paths.png")] = render_paths_png(analysis.movements, max_movements=max_paths, dpi=dpi)
        files[str(out_dir / "whole_deviation.png")] = render_whole_deviation_png(analysis.movements, t3, dpi=dpi)
    with no_empty_out_dir(out_dir):
        make_out_dir(out_dir, "--out")
        write_files(files, name="--out")
    print(format_compare(analysis, options, t3, t4, elapsed))
    rep = doc["repairs"]
    if rep["n_repaired"]:
        print(
            f"repaired: {rep['n_repaired']} of {len(analysis.movements)} analysed movements ({rep['n_retimed']} "
            f"re-timed to their sample clock, max correction {rep['max_time_correction_ms']:.3g} ms; "
            f"{rep['n_resampled']} resampled; {rep['n_samples_interpolated']} missing samples interpolated); "
            "details in summary.json and movements.csv"
        )
    if analysis.skipped:
        print("skipped by reason: " + ", ".join(f"{k} {v}" for k, v in doc["skipped_by_reason"].items()))
    for path in files:
        print(f"wrote {path}")
    return 0
