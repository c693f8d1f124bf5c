"""``armtraj handwriting``: the 2004 paper's handwriting experiment, a shape regenerated from via-point positions."""

from __future__ import annotations

import argparse

from armtraj._errors import InputError
from armtraj._solvers.options import TimeOptions
from armtraj._validate import choice
from armtraj.analysis.handwriting import handwriting_experiment
from armtraj.cli._args import (
    FLAG_OF,
    MAX_DURATION,
    add_arm_options,
    add_dpi_option,
    add_recording_options,
    figure_dpi,
    library_names_as_flags,
    load_recording,
    no_empty_out_dir,
    parse_int,
    parse_positive,
    parse_seed,
    parse_viscosity,
    parse_workers,
)
from armtraj.cli._format import format_handwriting
from armtraj.cli._progress import progress_enabled
from armtraj.io.results import check_out_dir, json_text, make_out_dir, write_files
from armtraj.plotting._figure import png_bytes
from armtraj.plotting.handwriting import build_extraction_figure, handwriting_figures
from armtraj.plotting.solve import require_matplotlib

__all__ = ["add", "run"]


def add(sub) -> argparse.ArgumentParser:
    """Add the ``handwriting`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "handwriting",
        help="the 2004 paper's handwriting experiment: regenerate a shape from via-point positions",
        description="Extract via points from a recorded shape and regenerate it (a) at the extracted via times, "
        "(b) at times optimized from random initial times, (c) at those random times; report "
        "Err_a, Err_b, Err_c (Wada & Kawato 2004), the via times' mean and sd over the random sets, "
        "figures like Figs. 8-12, and the shape at half the duration. Writes DIR/results.json and "
        "PNGs.",
    )
    add_recording_options(p, "recorded shape")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--seed", default="0", metavar="N", help="seed of the random initial via times (default 0)")
    p.add_argument("--sets", default="15", metavar="N", help="number of random initial via-time sets (default 15)")
    p.add_argument(
        "--times",
        default="wada2004",
        metavar="wada2004|optimal",
        help="via-time optimization (default wada2004, the paper's iteration)",
    )
    p.add_argument(
        "--iterations",
        default="35",
        metavar="N",
        help="iterations of the via-time optimization (default 35, as in the paper)",
    )
    p.add_argument("--beta", default="0.65", metavar="B", help="wada2004's beta, s (default 0.65)")
    p.add_argument("--workers", default=None, metavar="N", help="processes (default: the machine's cores)")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (it is drawn on stderr only when stderr is a terminal)",
    )
    p.add_argument(
        "--no-plots", action="store_true", help="write DIR/results.json only, no figures (and no need for matplotlib)"
    )
    add_dpi_option(p)
    add_arm_options(p)
    p.add_argument(
        "--viscosity",
        default=None,
        metavar="table|gomi-osu|none|B11,B12,B21,B22",
        help="joint viscosity B (N*m*s/rad) of the regenerations; default table, the constant "
        "Table 1 viscosity the 2004 paper used for handwriting",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``armtraj handwriting``; return 0 (raise InputError / ConvergenceError for exit codes 2 / 3).

    Every option is checked before the recording is read and before any
    computation; the output directory is created and written only at the end.
    """
    out = check_out_dir(args.out, "--out")
    dpi = figure_dpi(args, not args.no_plots, "--no-plots")
    if not args.no_plots:
        try:
            require_matplotlib()
        except InputError as exc:
            raise InputError(f"--out: the figures {exc} (or give --no-plots)") from None
    tol = parse_positive("--tolerance", args.tolerance, "m")
    metric = choice("--metric", args.metric, ("max", "rms"))
    parse_positive("--cutoff", args.cutoff, "Hz")  # before the filter would blame the sampling rate
    times = choice("--times", args.times, ("wada2004", "optimal"))
    topts = TimeOptions(
        beta=parse_positive("--beta", args.beta, "s", maximum=MAX_DURATION),
        max_iter=parse_int("--iterations", args.iterations, 1, 10_000),
    )
    n_sets, seed = parse_int("--sets", args.sets, 1, 1000), parse_seed("--seed", args.seed)
    workers = parse_workers("--workers", args.workers)
    visc = parse_viscosity("--viscosity", args.viscosity) if args.viscosity is not None else "table"
    name, t, p, placement, arm = load_recording(args)
    flags = dict(FLAG_OF, tolerance="--tolerance", metric="--metric", recording=name)
    with library_names_as_flags(flags):
        res = handwriting_experiment(
            t,
            p,
            name=name,
            tolerance=tol,
            metric=metric,
            criterion=args.criterion,
            viscosity=visc,
            plane=args.plane,
            arm=arm,
            n_sets=n_sets,
            seed=seed,
            times=times,
            time_options=topts,
            workers=workers,
            progress=progress_enabled(args.no_progress),
        )
    d = res.to_dict()
    d["placement"] = placement
    files = {str(out / "results.json"): json_text(d)}
    if not args.no_plots:
        files[str(out / "extraction.png")] = png_bytes(
            build_extraction_figure(res.extraction, title=f"{name}: extraction"), dpi
        )
        files.update({str(out / f"{stem}.png"): png_bytes(fig, dpi) for stem, fig in handwriting_figures(res).items()})
    with no_empty_out_dir(out):
        make_out_dir(out, "--out")
        write_files(files, name="--out")
    print(format_handwriting(name, res, tol, metric, times, float(res.t[-1] - res.t[0])))
    print(f"wrote {len(files)} files to {out} in {res.time_s:.1f} s")
    return 0
