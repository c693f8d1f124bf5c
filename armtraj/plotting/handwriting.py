"""Figures of via-point extraction and of the handwriting experiment (needs matplotlib).

Like :mod:`armtraj.plotting`: matplotlib is imported inside the functions,
every figure is drawn on its own Agg canvas, and files are written atomically
(:mod:`armtraj.plotting._figure`). The handwriting figures follow Figs. 8–12
of Wada & Kawato (2004); they take the computed results
(:class:`armtraj.analysis.extract.ExtractionResult`,
:class:`armtraj.analysis.handwriting.HandwritingResult`) as arguments.
"""

from __future__ import annotations

import functools
import os

import numpy as np

from armtraj._errors import InputError
from armtraj.io.results import write_files
from armtraj.plotting._figure import (
    equal_axes,
    legend_below,
    log_ticks,
    new_figure,
    png_bytes,
    wrap_title,
    write_figure,
)

__all__ = [
    "build_extraction_figure",
    "plot_extraction",
    "handwriting_figures",
    "handwriting_figure_makers",
    "write_handwriting_figures",
    "fig8_random_times",
    "fig9_10_optimized",
    "fig11_convergence",
    "fig12_half_duration",
]


def _figure(w=10.0, h=5.4, ncols=2, ratios=None, fig=None):
    return new_figure(w, h, ncols, ratios, fig=fig)


def _path_axes(ax, title):
    equal_axes(ax)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize="medium")
    ax.grid(True, alpha=0.3)


def build_extraction_figure(ex, title: str | None = None, fig=None):
    """Recorded and regenerated paths with the via points; the error along the movement.

    Parameters
    ----------
    ex : ExtractionResult
    title : str, optional
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on; default a new 10 x 5.4 inch Figure.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
        ``fig.axes[0]``: the paths (m), ``fig.axes[1]``: the distance (mm)
        against time (s); legends below the panels.
    """
    fig, (ax, ax_e) = _figure(ratios=[1.2, 1.0], fig=fig)
    ax.plot(ex.data[:, 0], ex.data[:, 1], color="0.6", lw=3, label="recording")
    ax.plot(ex.hand[:, 0], ex.hand[:, 1], "tab:blue", lw=1.3, label="regenerated")
    ax.plot(ex.via[:, 0], ex.via[:, 1], "o", color="tab:red", ms=5, label=f"{ex.count} via points")
    ax.plot(*ex.data[0], "k>", ms=8, label="start")
    ax.plot(*ex.data[-1], "ks", ms=7, label="end")
    _path_axes(ax, "paths")
    legend_below(ax, ncols=3)
    err = np.linalg.norm(ex.data - ex.hand, axis=-1) * 1e3
    ax_e.plot(ex.t, err, "k-", lw=1.2, label="distance")
    ax_e.axhline(ex.tolerance * 1e3, color="tab:red", ls="--", lw=1, label=f"tolerance ({ex.metric})")
    for tv in ex.via_times:
        ax_e.axvline(tv, color="tab:red", lw=0.6, alpha=0.4)
    ax_e.set_xlabel("time (s)")
    ax_e.set_ylabel("distance recording to regenerated (mm)")
    ax_e.set_title("error (vertical lines: via times)", fontsize="medium")
    ax_e.grid(True, alpha=0.3)
    legend_below(ax_e, ncols=2)
    fig.suptitle(
        wrap_title(
            title
            or f"via-point extraction ({ex.criterion}): {ex.count} via points, "
            f"max {ex.max_error * 1e3:.3g} mm, rms {ex.rms_error * 1e3:.3g} mm",
            10.0,
        )
    )
    return fig


def plot_extraction(ex, path, title: str | None = None, dpi: float | None = None) -> None:
    """Write :func:`build_extraction_figure` to a file (``.png``, ``.pdf``, ``.svg``), atomically."""
    write_figure(path, lambda: build_extraction_figure(ex, title), dpi=dpi)


def fig8_random_times(res, fig=None):
    """(c) two random via-time sets, not optimized, and (a) the extracted via times (cf. Fig. 8); two panels."""
    data, ex = res.data, res.extraction
    fig, (ax, ax2) = _figure(fig=fig)
    ax.plot(data[:, 0], data[:, 1], color="0.6", lw=3, label="recording")
    for k, ls in zip(range(min(2, len(res.paths_c))), ("--", ":"), strict=False):
        ax.plot(res.paths_c[k, :, 0], res.paths_c[k, :, 1], ls=ls, lw=1.3, label=f"random via times, set {k + 1}")
    ax.plot(ex.via[:, 0], ex.via[:, 1], "o", color="tab:red", ms=4, label="via points")
    _path_axes(ax, "(c) random via times, not optimized")
    legend_below(ax, ncols=2)
    ax2.plot(data[:, 0], data[:, 1], color="0.6", lw=3, label="recording")
    ax2.plot(ex.hand[:, 0], ex.hand[:, 1], "tab:blue", lw=1.3, label="(a) extracted via times")
    ax2.plot(ex.via[:, 0], ex.via[:, 1], "o", color="tab:red", ms=4, label="via points")
    _path_axes(ax2, "(a) extracted via times")
    legend_below(ax2, ncols=2)
    fig.suptitle(f"{res.name}: initial conditions (cf. Fig. 8 of Wada & Kawato 2004)")
    return fig


def _speed(res):
    return np.linalg.norm(np.gradient(res.data, res.t, axis=0), axis=-1)


def fig9_10_optimized(res, fig=None):
    """(b) every set's path after the via-time optimization and the speed profiles (cf. Figs. 9–10)."""
    data, t, ex = res.data, res.t, res.extraction
    fig, (ax, ax2) = _figure(fig=fig)
    ax.plot(data[:, 0], data[:, 1], color="0.6", lw=3, label="recording")
    for k in range(len(res.paths_b)):
        ax.plot(
            res.paths_b[k, :, 0],
            res.paths_b[k, :, 1],
            color="tab:blue",
            lw=0.7,
            alpha=0.6,
            label="optimized via times" if k == 0 else None,
        )
    ax.plot(ex.via[:, 0], ex.via[:, 1], "o", color="tab:red", ms=4, label="via points")
    _path_axes(ax, f"(b) {len(res.paths_b)} sets after time optimization")
    legend_below(ax, ncols=3)
    ax2.plot(t, _speed(res), color="0.6", lw=3, label="recording")
    for k in range(len(res.speeds_b)):
        ax2.plot(
            t, res.speeds_b[k], color="tab:blue", lw=0.7, alpha=0.6, label="optimized via times" if k == 0 else None
        )
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("tangential speed (m/s)")
    ax2.set_title("speed profiles (cf. Fig. 10)", fontsize="medium")
    ax2.grid(True, alpha=0.3)
    legend_below(ax2, ncols=2)
    fig.suptitle(f"{res.name}: regenerated from via-point positions alone (cf. Figs. 9-10)")
    return fig


def fig11_convergence(res, fig=None):
    """Total cost and sd of Δt′ᵢ per iteration for every random set, log y (cf. Fig. 11); two panels."""
    fig, (ax, ax2) = _figure(fig=fig)
    for k, h in enumerate(res.cost_histories):
        ax.plot(np.arange(len(h)), h, color="tab:blue", lw=0.8, alpha=0.7, label="each random set" if k == 0 else None)
    ax.set_xlabel("iteration")
    ax.set_ylabel("total cost (N²·m²/s)")
    ax.set_yscale("log")
    ax.set_title("cost per iteration", fontsize="medium")
    ax.grid(True, which="both", alpha=0.3)
    for k, h in enumerate(res.dt_std_histories):
        ax2.plot(
            np.arange(len(h)), h, color="tab:orange", lw=0.8, alpha=0.7, label="each random set" if k == 0 else None
        )
    ax2.set_xlabel("iteration")
    ax2.set_ylabel("sd of Δt'ᵢ (N²·m²/s²)")
    ax2.set_yscale("log")
    ax2.set_title("standard deviation of Δt'ᵢ", fontsize="medium")
    ax2.grid(True, which="both", alpha=0.3)
    for a in (ax, ax2):
        log_ticks(a)
        legend_below(a, ncols=1)
    fig.suptitle(f"{res.name}: convergence of the via-time optimization (cf. Fig. 11)")
    return fig


def fig12_half_duration(res, fig=None):
    """Path and speed regenerated at half the duration from the learned via points (cf. Fig. 12); two panels.

    Raises
    ------
    InputError
        If the result has no half-duration regeneration (``res.half`` is None).
    """
    if res.half is None:
        raise InputError("res: this handwriting result has no half-duration regeneration (res.half is None)")
    data, t = res.data, res.t
    fig, (ax, ax2) = _figure(fig=fig)
    ax.plot(data[:, 0], data[:, 1], color="0.6", lw=3, label=f"recording ({t[-1]:.2f} s)")
    hh = res.half.trajectory.hand(np.linspace(0, res.half.duration, 400))
    ax.plot(hh[:, 0], hh[:, 1], "tab:green", lw=1.3, label=f"regenerated in {res.half.duration:.2f} s")
    _path_axes(ax, "path at half the duration")
    legend_below(ax, ncols=2)
    th = np.linspace(0, res.half.duration, 400)
    ax2.plot(t, _speed(res), color="0.6", lw=3, label="recording")
    ax2.plot(th, res.half.trajectory.speed(th), "tab:green", lw=1.3, label="half duration")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("tangential speed (m/s)")
    ax2.set_title("speed profiles", fontsize="medium")
    ax2.grid(True, alpha=0.3)
    legend_below(ax2, ncols=2)
    fig.suptitle(f"{res.name}: a new speed from the learned via points (cf. Fig. 12)")
    return fig


def handwriting_figures(res) -> dict:
    """The figures of the handwriting experiment, by file stem (matplotlib Figures).

    ``fig8_random_times``, ``fig9_10_optimized``, ``fig11_convergence`` and,
    if the result has a half-duration regeneration, ``fig12_half_duration``:
    the functions of those names, each of which also draws on a given ``fig=``.
    """
    return {stem: make() for stem, make in handwriting_figure_makers(res).items()}


def handwriting_figure_makers(res) -> dict:
    """What makes each figure of :func:`handwriting_figures`, by file stem (nothing drawn yet)."""
    makers = {
        "fig8_random_times": fig8_random_times,
        "fig9_10_optimized": fig9_10_optimized,
        "fig11_convergence": fig11_convergence,
    }
    if res.half is not None:
        makers["fig12_half_duration"] = fig12_half_duration
    return {stem: functools.partial(f, res) for stem, f in makers.items()}


def write_handwriting_figures(res, out_dir) -> list[str]:
    """Write the handwriting figures as PNGs into ``out_dir`` (atomically, all or none); return the paths."""
    files = {
        os.path.join(os.fspath(out_dir), f"{stem}.png"): png_bytes(fig)
        for stem, fig in handwriting_figures(res).items()
    }
    write_files(files, name="--out")
    return sorted(files)
