"""Reading via points from a CSV file.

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

import csv
import io as _stdio
import math
import os
from pathlib import Path

import numpy as np

from armtraj._errors import InputError

__all__ = ["read_via_points", "VIA_COLUMNS"]

#: Accepted column names and the column each one means.
VIA_COLUMNS = {"x": "x", "x_m": "x", "y": "y", "y_m": "y", "z": "y", "z_m": "y", "t": "t", "t_s": "t"}


def read_via_points(path: str | os.PathLike, name: str = "via file") -> tuple[np.ndarray, np.ndarray]:
    """Read the via points of a CSV file (header line, columns ``x,y[,t]``).

    Parameters
    ----------
    path : str or path-like
        The CSV file (UTF-8).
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
    src = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"{name}: cannot read {src!r} ({why})") from None
    rows = [(n, r) for n, r in enumerate(csv.reader(_stdio.StringIO(text)), start=1)
            if r and any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{name}: {src!r} is empty; expected a header line x,y[,t] and one row per via point")
    header = [c.strip().lower() for c in rows[0][1]]
    cols: dict[str, int] = {}
    for j, col in enumerate(header):
        key = VIA_COLUMNS.get(col)
        if key is None:
            raise InputError(f"{name}: {src!r}: unknown column {rows[0][1][j].strip()!r}; expected x,y[,t] "
                             "(or x_m,y_m[,t_s]; z for y in the sagittal plane)")
        if key in cols:
            raise InputError(f"{name}: {src!r}: column {key!r} appears twice in the header")
        cols[key] = j
    missing = [c for c in ("x", "y") if c not in cols]
    if missing:
        raise InputError(f"{name}: {src!r}: missing column(s) {', '.join(missing)} in the header "
                         f"{','.join(header)!r}; expected x,y[,t]")
    if len(rows) < 2:
        raise InputError(f"{name}: {src!r} has a header but no via point")
    points, times = [], []
    for lineno, row in rows[1:]:
        if len(row) != len(header):
            raise InputError(f"{name}: {src!r}, line {lineno}: {len(row)} fields, expected {len(header)} "
                             f"({','.join(header)})")
        values = {"t": math.nan}
        for key, j in cols.items():
            cell = row[j].strip()
            if key == "t" and cell == "":
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{name}: {src!r}, line {lineno}: column {key}: expected a number, "
                                 f"got {cell!r}") from None
            if not math.isfinite(v):
                raise InputError(f"{name}: {src!r}, line {lineno}: column {key}: expected a finite number, "
                                 f"got {cell!r}")
            values[key] = v
        points.append((values["x"], values["y"]))
        times.append(values["t"])
    return np.array(points, dtype=float).reshape(-1, 2), np.array(times, dtype=float)
