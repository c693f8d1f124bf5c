"""The one figure writer of armtraj.plotting: new figures, file bytes (PNG, PDF, SVG), atomic files.

matplotlib is imported only inside these functions (``import armtraj.plotting``
does not load it). Every figure armtraj makes is a
:class:`matplotlib.figure.Figure` on its own Agg canvas with the constrained
layout: no display is needed and the caller's pyplot backend and state are
left alone. A builder given ``fig=`` (a Figure or SubFigure, empty) or ``ax=``
(an Axes) draws there instead, so figures compose in a notebook.

The file format follows the file name's extension (:data:`FORMATS`); the
resolution is ``dpi`` dots per inch (:data:`DEFAULT_DPI` unless given; within
:data:`DPI_RANGE`). In PDF and SVG files the dpi only matters for raster
content (none in armtraj's figures). The files carry the armtraj and
matplotlib versions in their metadata and no creation date, so the same
figure gives the same bytes.
"""

from __future__ import annotations

import io as _stdio
import math
import os
import textwrap
from pathlib import Path
from collections.abc import Callable
from typing import Any

from armtraj._errors import InputError, require
from armtraj._version import __version__
from armtraj.io.results import check_output_path, write_files

__all__ = [
    "FORMATS",
    "DEFAULT_DPI",
    "DPI_RANGE",
    "require_matplotlib",
    "figure_format",
    "check_dpi",
    "equal_axes",
    "blank_figure",
    "new_figure",
    "target_figure",
    "target_axes",
    "figure_bytes",
    "png_bytes",
    "write_figure",
    "wrap_title",
    "log_ticks",
    "legend_below",
]

#: Figure file formats, by file-name extension (lower case, without the dot).
FORMATS = ("png", "pdf", "svg")

#: Resolution of the figure files (dots per inch) when none is given.
DEFAULT_DPI = 150

#: Accepted resolutions, dots per inch (inclusive): below 20 text is unreadable, above 1200 a
#: figure of armtraj's size is a file of hundreds of MB.
DPI_RANGE = (20, 1200)


def require_matplotlib():
    """Import and return matplotlib, or raise :class:`~armtraj.MissingDependencyError` with the pip line.

    Raises
    ------
    MissingDependencyError
        An :class:`ImportError` and an :class:`~armtraj.InputError`.
    """
    return require("matplotlib", "plot", "plotting")


def _format_list() -> str:
    names = [f".{f}" for f in FORMATS]
    return ", ".join(names[:-1]) + " or " + names[-1]


def figure_format(path: str | os.PathLike, name: str = "path") -> str:
    """The figure format of a file name, from its extension: ``"png"``, ``"pdf"`` or ``"svg"``.

    Parameters
    ----------
    path : str or path-like
    name : str
        How the path is called in error messages (a CLI flag such as ``--plot``).

    Raises
    ------
    InputError
        If the extension (case-insensitive) is not one of :data:`FORMATS`.
    """
    suffix = Path(os.fspath(path)).suffix
    fmt = suffix[1:].lower()
    if fmt not in FORMATS:
        what = f"the extension {suffix!r}" if suffix else "no extension"
        raise InputError(f"{name}: {str(path)!r} has {what}; expected a figure file name ending in {_format_list()}")
    return fmt


def check_dpi(dpi: Any, name: str = "dpi") -> float:
    """``dpi`` as a float, checked: a finite number of dots per inch within :data:`DPI_RANGE`.

    Raises
    ------
    InputError
        If ``dpi`` is not a real number (bools included) or lies outside the range.
    """
    lo, hi = DPI_RANGE
    if isinstance(dpi, bool):
        raise InputError(f"{name}: expected a number of dots per inch from {lo} to {hi}, got {dpi!r}")
    try:
        v = float(dpi)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number of dots per inch from {lo} to {hi}, got {dpi!r}") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InputError(f"{name}: expected a number of dots per inch from {lo} to {hi}, got {v:g}")
    return v


def blank_figure(w: float, h: float, dpi: float = 100):
    """An empty Figure of ``w`` x ``h`` inches on its own Agg canvas, constrained layout."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def target_figure(fig, w: float, h: float):
    """``fig`` checked (an empty Figure or SubFigure), or a new :func:`blank_figure` of ``w`` x ``h`` inches.

    Raises
    ------
    InputError
        If ``fig`` is not a matplotlib Figure/SubFigure or already holds axes.
    """
    if fig is None:
        return blank_figure(w, h)
    require_matplotlib()
    from matplotlib.figure import FigureBase

    if not isinstance(fig, FigureBase):
        raise InputError(f"fig: expected a matplotlib Figure or SubFigure, got {type(fig).__name__}")
    if fig.axes:
        raise InputError(
            f"fig: expected an empty Figure or SubFigure, got one with {len(fig.axes)} axes "
            "(use fig.subfigures() to place a figure beside others)"
        )
    return fig


def target_axes(ax, w: float = 6.0, h: float = 4.2):
    """``ax`` checked (a matplotlib Axes), or the one Axes of a new :func:`blank_figure`.

    Raises
    ------
    InputError
        If ``ax`` is not a matplotlib Axes.
    """
    if ax is None:
        return blank_figure(w, h).subplots()
    require_matplotlib()
    from matplotlib.axes import Axes

    if not isinstance(ax, Axes):
        raise InputError(f"ax: expected a matplotlib Axes, got {type(ax).__name__}")
    return ax


def new_figure(w: float = 10.0, h: float = 4.6, ncols: int = 2, ratios=None, dpi: float = 100, fig=None):
    """One row of ``ncols`` axes (``ratios``: their widths) on ``fig`` or a new figure: (fig, axes)."""
    fig = target_figure(fig, w, h) if fig is not None else blank_figure(w, h, dpi)
    axes = fig.subplots(1, ncols, gridspec_kw={"width_ratios": ratios} if ratios else None)
    return fig, axes


def _root(fig):
    # A SubFigure is saved through the Figure that holds it.
    root = getattr(fig, "figure", None)
    return fig if root is None else root


def figure_bytes(fig, fmt: str = "png", dpi: float | None = None) -> bytes:
    """The file of a Figure (or of the Figure holding a SubFigure) in format ``fmt``, as bytes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure or SubFigure
    fmt : {"png", "pdf", "svg"}
    dpi : float, optional
        Dots per inch (default :data:`DEFAULT_DPI`); checked by :func:`check_dpi`.
    """
    if fmt not in FORMATS:
        raise InputError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    dpi = DEFAULT_DPI if dpi is None else check_dpi(dpi)
    mpl = require_matplotlib()
    who = f"armtraj {__version__} (matplotlib {mpl.__version__})"
    # No dates: the same figure gives the same bytes.
    metadata = {
        "png": {"Software": who},
        "pdf": {"Creator": who, "CreationDate": None},
        "svg": {"Creator": who, "Date": None},
    }[fmt]
    buf = _stdio.BytesIO()
    with mpl.rc_context({"svg.hashsalt": "armtraj"}):
        _root(fig).savefig(buf, format=fmt, dpi=dpi, metadata=metadata)
    return buf.getvalue()


def png_bytes(fig, dpi: float | None = None) -> bytes:
    """The PNG file of a Figure, as bytes (:func:`figure_bytes`, default :data:`DEFAULT_DPI`)."""
    return figure_bytes(fig, "png", dpi)


def write_figure(
    path: str | os.PathLike, make: Callable[[], Any], name: str = "path", dpi: float | None = None
) -> None:
    """Check ``path`` and ``dpi``, then write the figure ``make()`` returns there, atomically.

    Parameters
    ----------
    path : str or path-like
        The figure file; its extension gives the format (:data:`FORMATS`) and
        its directory must exist.
    make : callable
        Returns a Figure. Called only after the path and dpi passed, so a bad
        path fails before the (slow) drawing.
    name : str
        How the path is called in error messages.
    dpi : float, optional
        Dots per inch (default :data:`DEFAULT_DPI`).

    Raises
    ------
    InputError
        If the extension is not a figure format, the dpi is out of range, the
        path cannot be written (:func:`armtraj.io.results.check_output_path`)
        or matplotlib is missing (:class:`~armtraj.MissingDependencyError`).
    """
    fmt = figure_format(path, name)
    if dpi is not None:
        dpi = check_dpi(dpi)
    check_output_path(path, name)
    require_matplotlib()
    write_files({path: figure_bytes(make(), fmt, dpi)}, name=name)


# -- layout helpers shared by the figure modules -----------------------------------------------


def wrap_title(text: str, width_in: float, fontsize_pt: float = 12.0) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize_pt`` (so no title is clipped).

    The width of a character is taken as 0.6 of the font size, a safe bound
    for DejaVu Sans; existing line breaks are kept.
    """
    chars = max(20, int(width_in * 72.0 / (0.6 * fontsize_pt)))
    return "\n".join(textwrap.fill(line, chars, break_on_hyphens=False) for line in text.split("\n"))


def _log_candidates(lo: float, hi: float, subs) -> int:
    """How many ticks ``sub * 10**k`` lie in [lo, hi]."""
    k0, k1 = math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1
    return sum(1 for k in range(k0, k1 + 1) for m in subs if lo <= m * 10.0**k <= hi)


def log_ticks(ax, axis: str = "y") -> None:
    """Label a log axis with at least three ticks, however few decades its view spans.

    Call after the data are drawn (it reads the view limits). The major ticks
    are the first of these that puts three or more ticks in view: every
    decade; 1, 2 and 5 times the powers of ten; 1, 2, 3 and 5 times them.
    Otherwise (a view of less than about a decade) evenly spaced plain numbers.
    Minor ticks mark 1 to 9 times the powers of ten, unlabelled, over up to six decades.
    """
    from matplotlib.ticker import (
        FuncFormatter,
        LogFormatterSciNotation,
        LogLocator,
        MaxNLocator,
        NullFormatter,
        NullLocator,
    )

    a = ax.yaxis if axis == "y" else ax.xaxis
    lo, hi = sorted(ax.get_ylim() if axis == "y" else ax.get_xlim())
    if not (lo > 0 and math.isfinite(hi) and hi > lo):
        return
    for subs in ((1.0,), (1.0, 2.0, 5.0), (1.0, 2.0, 3.0, 5.0)):
        if _log_candidates(lo, hi, subs) >= 3:
            # Decades only: thinned to at most 10 labels (still >= 3). Otherwise never thinned.
            a.set_major_locator(LogLocator(base=10, subs=subs, numticks=10 if len(subs) == 1 else 50))
            # minor_thresholds = inf: label every major tick (by default a narrow view labels only some).
            a.set_major_formatter(
                LogFormatterSciNotation(base=10, labelOnlyBase=False, minor_thresholds=(math.inf, math.inf))
            )
            few = math.log10(hi / lo) <= 6  # over more decades minor ticks (and their grid lines) are clutter
            a.set_minor_locator(
                LogLocator(base=10, subs=tuple(float(m) for m in range(1, 10)), numticks=200) if few else NullLocator()
            )
            a.set_minor_formatter(NullFormatter())
            return
    a.set_major_locator(MaxNLocator(nbins=5, min_n_ticks=3))
    a.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.4g}"))
    a.set_minor_locator(NullLocator())
    a.set_minor_formatter(NullFormatter())


def equal_axes(ax) -> None:
    """Equal scales on both axes of a workspace or path panel (metres), with at most six tick
    labels per axis: an equal-aspect panel widened to fit its data otherwise crowds its x labels
    into each other."""
    from matplotlib.ticker import MaxNLocator

    ax.set_aspect("equal", adjustable="datalim")
    ax.xaxis.set_major_locator(MaxNLocator(nbins=6))
    ax.yaxis.set_major_locator(MaxNLocator(nbins=6))


def legend_below(ax, ncols: int = 2, **kw):
    """A legend under ``ax``, outside the data (constrained layout makes room for it)."""
    kw.setdefault("fontsize", "small")
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=ncols, frameon=False, **kw)
