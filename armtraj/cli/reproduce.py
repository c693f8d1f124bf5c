"""``armtraj reproduce``: the papers' figures and tables (:func:`armtraj.reproduce.pipeline.run_reproduce`)."""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from armtraj.cli._args import PROG, add_dpi_option, figure_dpi, no_empty_out_dir, parse_workers
from armtraj.cli._format import format_reproduce
from armtraj.io.results import check_out_dir
from armtraj.reproduce.pipeline import run_reproduce

__all__ = ["add", "run"]


def add(sub) -> argparse.ArgumentParser:
    """Add the ``reproduce`` subparser to an ``add_subparsers()`` object."""
    p = sub.add_parser(
        "reproduce",
        help="regenerate the figures and tables of Wada et al. 2001 and Wada & Kawato 2004",
        usage=f"{PROG} reproduce --out DIR [--quick] [--workers N] [--no-progress] [--dpi N]",
        description="Regenerate with armtraj's code: from Wada et al. (2001) Figs. 1-4, Table 2 and a robustness "
        "table; from Wada & Kawato (2004) Figs. 5-7 (one via point) and the handwriting figures (LASA "
        "data, if installed). Writes PNGs, DIR/report.md and DIR/results.json (every number). "
        "See docs/reproduce.md.",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="smaller grids and fewer sets: every figure and table, a 2-movement robustness grid, "
        "FIRM on a coarser grid, 3 handwriting sets (times: docs/reproduce.md)",
    )
    p.add_argument(
        "--workers",
        default=None,
        metavar="N",
        help="processes for Table 2's cases, the robustness grid and the handwriting sets, from 1 to 1024 "
        "(default: the machine's cores; 1: all in one process)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_dpi_option(p)
    p.set_defaults(func=run)
    return p


class _ProgressBar:
    """A tqdm bar on stderr fed by :func:`run_reproduce`'s ``progress(stage, n, total)``; closed when drawing starts."""

    def __init__(self):
        self.bar = None

    def __call__(self, stage: str, n: int, total: int) -> None:
        if stage == "start":
            self.bar = tqdm(total=total, desc="reproduce", unit="solve", file=sys.stderr)
        elif stage == "figures":
            self.close()
        elif self.bar is not None:
            self.bar.set_description(f"reproduce: {stage}", refresh=False)
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run(args: argparse.Namespace) -> int:
    """Run ``armtraj reproduce``; return 0 (raise InputError for exit code 2)."""
    workers = parse_workers("--workers", args.workers)
    dpi = figure_dpi(args, True, None)
    check_out_dir(args.out, "--out")  # before any work: an unusable --out costs nothing
    bar = None if args.no_progress else _ProgressBar()
    try:
        # the pipeline creates --out only to write its files; if that fails, it is not left behind empty
        with no_empty_out_dir(args.out):
            res = run_reproduce(
                args.out, "quick" if args.quick else "full", progress=bar, workers=workers, name="--out", dpi=dpi
            )
    finally:
        if bar is not None:
            bar.close()
    print(format_reproduce(res))
    if not res["table2"]["ours_le_all"]:
        print("WARNING: a converged baseline has a lower cost than ours (see report.md)", file=sys.stderr)
    hw = res["handwriting"]
    if hw.get("skipped"):
        print(f"handwriting skipped: {hw['reason']}")
    print(f"wrote {len(res['_files'])} files to {args.out} in {res['timings']['total']:.1f} s")
    return 0
