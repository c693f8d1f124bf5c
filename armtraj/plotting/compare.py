"""Figures of ``armtraj compare`` (needs matplotlib: ``pip install armtraj[plot]``).

* :func:`build_paths_figure`: a grid of movements, each panel the measured hand
  path (between onset and offset) and the path every criterion predicts;
* :func:`build_whole_deviation_figure`: one panel per criterion, predicted
  against measured whole deviation per movement, coloured by subject, with each
  subject's regression line (Table 3) and the identity line.

matplotlib is imported only when a figure is made; figures are drawn on their
own Agg canvas (no display, the caller's pyplot state untouched), or on a given
``fig=`` (an empty Figure or SubFigure). The ``render_*`` functions return PNG
bytes, the ``plot_*`` functions write a file (``.png``, ``.pdf`` or ``.svg`` by
its extension) atomically (:mod:`armtraj.plotting._figure`).

The figures take the computed results of :mod:`armtraj.analysis.compare`
(:class:`~armtraj.analysis.compare.MovementResult` objects and the rows of
:func:`~armtraj.analysis.compare.table3`) as arguments; this module does not
compute them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

from armtraj.plotting._figure import png_bytes, target_figure, write_figure

__all__ = [
    "build_paths_figure",
    "render_paths_png",
    "plot_paths",
    "build_whole_deviation_figure",
    "render_whole_deviation_png",
    "plot_whole_deviation",
]

_COLOURS = {"HJ": "tab:blue", "AJ": "tab:orange", "TC": "tab:green", "CTC": "tab:red"}
_CM2 = 1e4  # m^2 -> cm^2 for the axes


def build_paths_figure(movements: Sequence, max_movements: int = 16, ncols: int = 4, fig=None):
    """Measured against predicted hand paths for the first ``max_movements`` movements.

    Parameters
    ----------
    movements : sequence of MovementResult
    max_movements : int
    ncols : int
        Panels per row.
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on; default a new Figure sized for the grid.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
        One panel per movement (x and y or z in m, arm frame, shoulder at the
        origin); one legend above the panels.
    """
    from matplotlib.ticker import MaxNLocator

    ms = list(movements)[: max(1, int(max_movements))]
    n = max(1, len(ms))
    ncols = min(ncols, n)
    nrows = math.ceil(n / ncols)
    fig = target_figure(fig, 3.2 * ncols, 3.0 * nrows + 0.8)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    second = "z" if ms and ms[0].plane == "sagittal" else "y"
    handles = {}
    for ax, m in zip(axes, ms, strict=False):
        (h,) = ax.plot(m.hand_measured[:, 0], m.hand_measured[:, 1], "k-", lw=2.2, label="measured")
        handles["measured"] = h
        for c, hp in m.hand_predicted.items():
            (h,) = ax.plot(hp[:, 0], hp[:, 1], "-", lw=1.2, color=_COLOURS.get(c), label=c)
            handles[c] = h
        (h,) = ax.plot(*m.start, "ko", ms=4, label="start")
        handles["start"] = h
        (h,) = ax.plot(*m.hand_measured[-1], "ks", ms=4, mfc="none", label="end (measured)")
        handles["end (measured)"] = h
        ax.set_aspect("equal", adjustable="datalim")
        # Few ticks: small panels otherwise print overlapping labels.
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.yaxis.set_major_locator(MaxNLocator(5))
        ax.set_title(f"{m.subject} / {m.trial}  (T = {m.duration_s:.3g} s)", fontsize="small")
        ax.set_xlabel("x (m)", fontsize="small")
        ax.set_ylabel(f"{second} (m)", fontsize="small")
        ax.tick_params(labelsize="x-small")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(ms) :]:
        ax.set_visible(False)
    if not ms:
        axes[0].text(0.5, 0.5, "no movement analysed", ha="center", va="center", transform=axes[0].transAxes)
    fig.legend(list(handles.values()), list(handles), loc="outside upper center", ncols=len(handles), fontsize="small")
    return fig


def render_paths_png(movements: Sequence, max_movements: int = 16, dpi: float | None = None) -> bytes:
    """:func:`build_paths_figure` as PNG bytes."""
    return png_bytes(build_paths_figure(movements, max_movements), dpi)


def build_whole_deviation_figure(movements: Sequence, table3_rows: Sequence, fig=None):
    """Predicted against measured whole deviation (cm²), one panel per criterion, regression lines per subject.

    The panels share both axes, so the criteria can be compared by eye: a
    criterion whose points lie on the identity line predicts the measured
    curvature.

    Parameters
    ----------
    movements : sequence of MovementResult
    table3_rows : sequence of dict
        The rows of :func:`armtraj.analysis.compare.table3` for these
        movements: each subject's regression line is drawn from its row's
        ``slope`` and ``intercept``.
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on; default a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
        ``fig.axes``: one panel per criterion (shared x and y, cm²), each with
        its legend (subjects, their slope and r) below it.
    """
    ms = list(movements)
    rows = list(table3_rows)
    crits = list(ms[0].predictions) if ms else []
    n = max(1, len(crits))
    fig = target_figure(fig, 3.6 * n, 4.8)
    # One y range (and x range) for every criterion: otherwise each panel is scaled to its own
    # predictions and a criterion predicting ten times too little curvature looks as good as one on the line.
    axes = np.atleast_1d(fig.subplots(1, n, squeeze=False, sharex=True, sharey=True)).ravel()
    subjects = list(dict.fromkeys(m.subject for m in ms))
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    x_all = np.array([m.wd_measured for m in ms]) * _CM2 if ms else np.zeros(1)
    lo, hi = (float(np.min(x_all)), float(np.max(x_all))) if ms else (-1.0, 1.0)
    pad = 0.05 * (hi - lo or 1.0)
    xs = np.array([lo - pad, hi + pad])
    for ax, c in zip(axes, crits, strict=False):
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.axvline(0.0, color="0.7", lw=0.8)
        ax.plot(xs, xs, "k:", lw=1.0, label="predicted = measured")
        for k, s in enumerate(subjects):
            sm = [m for m in ms if m.subject == s]
            x = np.array([m.wd_measured for m in sm]) * _CM2
            y = np.array([m.predictions[c]["wd"] for m in sm]) * _CM2
            col = cmap(k % 10)
            ax.plot(x, y, "o", ms=3.5, color=col, alpha=0.75, label=f"{s}")
            row = next((r for r in rows if r["subject"] == s and r["criterion"] == c), None)
            if row is not None and row["slope"] is not None:
                r_txt = "r = -" if row["r"] is None else f"r = {row['r']:.2f}"
                ax.plot(
                    xs,
                    row["slope"] * xs + row["intercept"] * _CM2,
                    "-",
                    color=col,
                    lw=1.4,
                    label=f"{s}: slope {row['slope']:.2f}, {r_txt}",
                )
        ax.set_title(c)
        ax.set_xlabel("measured whole deviation (cm²)")
        if ax is axes[0]:
            ax.set_ylabel("predicted whole deviation (cm²)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    if not crits:
        axes[0].text(0.5, 0.5, "no movement analysed", ha="center", va="center", transform=axes[0].transAxes)
    fig.suptitle(
        "whole deviation: predicted against measured (positive: curved to the right of start→end)", fontsize="medium"
    )
    return fig


def render_whole_deviation_png(movements: Sequence, table3_rows: Sequence, dpi: float | None = None) -> bytes:
    """:func:`build_whole_deviation_figure` as PNG bytes."""
    return png_bytes(build_whole_deviation_figure(movements, table3_rows), dpi)


def plot_paths(movements: Sequence, path: str | os.PathLike, max_movements: int = 16, dpi: float | None = None) -> None:
    """Write the paths figure to a file (``.png``, ``.pdf``, ``.svg``), atomically."""
    write_figure(path, lambda: build_paths_figure(movements, max_movements), dpi=dpi)


def plot_whole_deviation(
    movements: Sequence, path: str | os.PathLike, table3_rows: Sequence, dpi: float | None = None
) -> None:
    """Write the whole-deviation figure (rows of :func:`armtraj.analysis.compare.table3`) to a file, atomically."""
    write_figure(path, lambda: build_whole_deviation_figure(movements, table3_rows), dpi=dpi)
