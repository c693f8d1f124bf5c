"""Reading via points from a table file.

Format
------
A header line naming the columns, then one row a via point, SI units::

    x,y,t
    0.05,0.48,0.25

``x, y`` are the hand position (m) in the frame of docs/conventions.md (shoulder
at the origin); in the sagittal plane the second coordinate is the height and
may be called ``z``. ``t`` (optional) is the time the point is passed (s); a
row may leave it empty. The names are case-insensitive and may carry their
units: ``x_m, y_m, z_m, t_s``. Blank lines are ignored.
"""

from __future__ import annotations

import math
import os

import numpy as np

from armtraj._errors import InputError
from armtraj.analysis._formats import read_table

__all__ = ["read_via_points", "via_points_from_table", "VIA_COLUMNS"]

#: Accepted column names and the column each one means.
VIA_COLUMNS = {"x": "x", "x_m": "x", "y": "y", "y_m": "y", "z": "y", "z_m": "y", "t": "t", "t_s": "t"}


def read_via_points(path: str | os.PathLike, name: str = "via file") -> tuple[np.ndarray, np.ndarray]:
    """Read the via points of a table file (header line, columns ``x,y[,t]``).

    The file is read by the one reader of recordings
    (:func:`armtraj.analysis._formats.read_table`: UTF-8 with or without BOM, ``#``
    comments, comma, tab or ``;``, one-line errors for bytes that are not text).

    Parameters
    ----------
    path : str or path-like
        The file.
    name : str
        How the file is called in error messages (e.g. the CLI flag ``--via-file``).

    Returns
    -------
    points : ndarray (n, 2)
        Hand positions of the via points, m (``x, y``, or ``x, z`` in the
        sagittal plane), in the order of the rows.
    times : ndarray (n,)
        Time each via point is passed, s; NaN where a row gives no time (all
        NaN if the file has no ``t`` column). Times given are finite; whether
        they increase is checked by :func:`armtraj.solve_via`.

    Raises
    ------
    InputError
        If the file cannot be read or is empty; the header has an unknown
        column, a column twice, or lacks ``x`` or ``y``; there is no row after
        the header; or a row has the wrong number of fields, or a field that
        is not a finite number (an empty ``t`` is allowed). The message names
        the file and the line.
    """
    return via_points_from_table(read_table(path, f"{name}: {os.fspath(path)!r}"), name=name)


def via_points_from_table(table, name: str = "via file") -> tuple[np.ndarray, np.ndarray]:
    """The via points of a table already read by the recordings reader.

    :func:`read_via_points` reads the file with :func:`armtraj.analysis._formats.read_table`
    and hands the table here.

    Parameters
    ----------
    table : object
        With ``source`` (str), ``names`` (header names), ``cells`` (lower-case name ->
        list of str), ``lines`` (file line of each row) and ``widths`` (fields of each row).
    name : str
        How the file is called in error messages (the CLI flag).

    Returns
    -------
    points (n, 2) m, times (n,) s (NaN where a row gives no time)

    Raises
    ------
    InputError
        The rules of :func:`read_via_points`; messages start with ``name: source``.
    """
    # the reader names the file as "NAME: 'path'" already, or just by its path
    src = table.source if table.source.startswith(f"{name}:") else f"{name}: {table.source}"
    names = list(table.names)
    header = [c.lower() for c in names]
    cols: dict[str, str] = {}
    for raw, col in zip(names, header, strict=True):
        key = VIA_COLUMNS.get(col)
        if key is None:
            raise InputError(
                f"{src}: unknown column {raw!r}; expected x,y[,t] (or x_m,y_m[,t_s]; z for y in the sagittal plane)"
            )
        if key in cols:
            raise InputError(f"{src}: column {key!r} appears twice in the header")
        cols[key] = col
    missing = [c for c in ("x", "y") if c not in cols]
    if missing:
        raise InputError(
            f"{src}: missing column(s) {', '.join(missing)} in the header {','.join(header)!r}; expected x,y[,t]"
        )
    if len(table.lines) == 0:
        raise InputError(f"{src} has a header but no via point")
    points, times = [], []
    for i, lineno in enumerate(table.lines):
        if int(table.widths[i]) != len(header):
            raise InputError(
                f"{src}, line {int(lineno)}: {int(table.widths[i])} fields, expected {len(header)} ({','.join(header)})"
            )
        values = {"t": math.nan}
        for key, col in cols.items():
            cell = table.cells[col][i].strip()
            if key == "t" and cell == "":
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{src}, line {int(lineno)}: column {key}: expected a number, got {cell!r}") from None
            if not math.isfinite(v):
                raise InputError(f"{src}, line {int(lineno)}: column {key}: expected a finite number, got {cell!r}")
            values[key] = v
        points.append((values["x"], values["y"]))
        times.append(values["t"])
    return np.array(points, dtype=float).reshape(-1, 2), np.array(times, dtype=float)
