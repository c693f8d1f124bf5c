r"""Reading recording files: delimited text (pandas), C3D (ezc3d), OpenSim TRC and MOT/STO.

One entry point per kind of input, used by every reader of :mod:`armtraj.analysis.recordings`
(and by ``armtraj via --via-file``); docs/conventions.md, "Input formats and repair policy":

* :func:`read_table`: a delimited text file -> :class:`Table` (string cells, the header's
  names, the file line of every row). UTF-8 with or without a byte-order mark; lines whose
  first non-blank character is ``#`` are comments (armtraj's own outputs may start with a
  ``# armtraj ...`` provenance line); blank lines are skipped; the delimiter (``,``, tab or
  ``;``) is the one of the header line; with ``;`` a decimal comma is accepted. Bytes that are
  not UTF-8 text (latin-1, a ``.npy`` or ``.c3d`` given as CSV) give one :class:`InputError`
  line naming the file.
* :func:`read_c3d`, :func:`read_trc`: one marker's trajectory, two of its axes as the plane,
  scaled to m from the file's units.
* :func:`read_mot`: an OpenSim coordinates file (``.mot``/``.sto``): two angle columns taken
  as armtraj's shoulder and elbow angles (degrees or radians by the header's ``inDegrees``).
"""

from __future__ import annotations

import csv
import io as _stdio
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armtraj._errors import InputError, require

__all__ = [
    "Table",
    "read_table",
    "table_from_text",
    "read_c3d",
    "read_trc",
    "read_mot",
    "parse_axes",
    "UNIT_SCALE",
    "file_kind",
]

#: Length units of motion-capture files and their factor to m.
UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001}

_MAGIC = (
    (b"\x93NUMPY", "a NumPy .npy file"),
    (b"PK\x03\x04", "a zip archive (.npz, .xlsx?)"),
    (b"\x89HDF", "an HDF5 file"),
    (b"\x89PNG", "a PNG image"),
    (b"%PDF", "a PDF file"),
)


def file_kind(path) -> str:
    """``c3d``, ``trc``, ``mot`` (``.mot`` and ``.sto``) or ``table`` (anything else), from the suffix."""
    suffix = Path(path).suffix.lower()
    return {".c3d": "c3d", ".trc": "trc", ".mot": "mot", ".sto": "mot"}.get(suffix, "table")


@dataclass(frozen=True)
class Table:
    """A delimited text file as read: string cells by column.

    Attributes
    ----------
    source : str
        How messages name the file (``recording 'a.csv'``).
    names : tuple of str
        The header's names, stripped, as written.
    cells : dict
        Lower-case name -> list of str, one per row (``""`` for an empty cell).
    lines : ndarray (n,) of int
        The file line of each row.
    widths : ndarray (n,) of int
        Number of fields of each row.
    delimiter : str
    """

    source: str
    names: tuple
    cells: dict = field(repr=False)
    lines: np.ndarray = field(repr=False)
    widths: np.ndarray = field(repr=False)
    delimiter: str = ","

    @property
    def n(self) -> int:
        return len(self.lines)

    def column(self, name: str) -> list:
        return self.cells[name.lower()]


def _decode(data: bytes, source: str) -> str:
    for magic, what in _MAGIC:
        if data.startswith(magic):
            raise InputError(f"{source}: {what}, not a text table; expected UTF-8 text with a header line")
    if b"\x00" in data[:4096]:
        raise InputError(
            f"{source}: binary data (NUL bytes), not a text table; expected UTF-8 text with a header "
            "line (a .c3d, .trc, .mot or .sto file needs that suffix)"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(
            f"{source}: not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); save the file "
            "as UTF-8 (for example: iconv -f latin1 -t utf-8 IN > OUT)"
        ) from None


def read_bytes(path, source: str) -> bytes:
    """The file's bytes, or one InputError line naming the file."""
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"{source}: cannot read ({exc.strerror or exc})") from None


def _sniff(header: str) -> str:
    counts = {d: header.count(d) for d in ("\t", ";", ",")}
    best = max(counts, key=lambda d: (counts[d], d == ","))
    return best if counts[best] > 0 else ","


def table_from_text(text: str, source: str = "table") -> Table:
    """Parse delimited text (see the module docstring) into a :class:`Table`.

    Raises
    ------
    InputError
        If there is no header line, or the header names a column twice.
    """
    import pandas as pd

    text = text[1:] if text.startswith("\ufeff") else text
    kept = [
        (k, ln) for k, ln in enumerate(text.splitlines(), start=1) if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not kept:
        raise InputError(f"{source}: empty (no header line); expected a header line naming the columns")
    delim = _sniff(kept[0][1])
    names = [c.strip() for c in next(csv.reader([kept[0][1]], delimiter=delim))]
    lower = [c.lower() for c in names]
    dup = sorted({c for c in lower if lower.count(c) > 1 and c})
    if dup:
        raise InputError(f"{source}: column {dup[0]!r} appears twice in the header")
    rows = kept[1:]
    lines = np.array([k for k, _ in rows], dtype=int)
    # field counts: quoted fields may hold the delimiter, so count with the csv module's rules
    widths = np.array([len(r) for r in csv.reader([ln for _, ln in rows], delimiter=delim)], dtype=int)
    width = max([len(names), *widths.tolist()]) if rows else len(names)
    body = "\n".join(ln for _, ln in rows)
    if rows:
        frame = pd.read_csv(
            _stdio.StringIO(body),
            sep=delim,
            header=None,
            names=list(range(width)),
            dtype=str,
            keep_default_na=False,
            skipinitialspace=True,
            skip_blank_lines=False,
            engine="c",
            quotechar='"',
            index_col=False,
        )
        if len(frame) != len(rows):  # a quoted field spanning lines: no line numbers to give
            raise InputError(f"{source}: a quoted field spans several lines; expected one row a line")
        cells = {lower[j]: [c.strip() for c in frame[j].tolist()] for j in range(len(names))}
    else:
        cells = {c: [] for c in lower}
    if delim == ";":
        # semicolon files usually come with a decimal comma: 0,25 -> 0.25
        dec = re.compile(r"^[+-]?\d*,\d+(?:[eE][+-]?\d+)?$")
        cells = {k: [c.replace(",", ".") if dec.match(c) else c for c in v] for k, v in cells.items()}
    return Table(source, tuple(names), cells, lines, widths, delim)


def read_table(path, source: str | None = None) -> Table:
    """Read a delimited text file into a :class:`Table` (module docstring); errors name the file."""
    source = source or f"{str(path)!r}"
    return table_from_text(_decode(read_bytes(path, source), source), source)


# -- motion capture ----------------------------------------------------------------------

_AXIS = re.compile(r"^([+-]?)([xyz])$")


def parse_axes(axes, source: str = "axes") -> list[tuple[int, float]]:
    """``"x,y"``, ``"x,-z"`` ... -> [(axis index, sign), (axis index, sign)]: the plane's two axes."""
    parts = [a.strip().lower() for a in (axes.split(",") if isinstance(axes, str) else axes)]
    out = []
    for a in parts:
        m = _AXIS.match(str(a))
        if not m:
            out = None
            break
        out.append(("xyz".index(m.group(2)), -1.0 if m.group(1) == "-" else 1.0))
    if out is None or len(out) != 2 or out[0][0] == out[1][0]:
        raise InputError(
            f"{source}: expected two different axes among x, y, z (optionally signed), e.g. x,y or x,-z; got {axes!r}"
        )
    return out


def _pick_marker(labels: list[str], marker: str | None, source: str) -> int:
    if marker is None:
        if len(labels) == 1:
            return 0
        raise InputError(
            f"{source}: {len(labels)} markers ({', '.join(labels[:12])}); name the one to use "
            "(marker=..., --marker NAME)"
        )
    low = [lb.strip().lower() for lb in labels]
    if marker.strip().lower() not in low:
        raise InputError(f"{source}: no marker {marker!r}; the file has {', '.join(labels[:20])}")
    return low.index(marker.strip().lower())


def _scale(units: str, source: str) -> float:
    u = str(units).strip().lower()
    if u not in UNIT_SCALE:
        raise InputError(f"{source}: unknown length unit {units!r}; expected one of {', '.join(UNIT_SCALE)}")
    return UNIT_SCALE[u]


def read_c3d(path, marker: str | None = None, axes="x,y", source: str | None = None):
    """One marker of a C3D file: (t (n,) s, xy (n, 2) m, info dict).

    ``t = (first_frame + k) / rate`` from the header (ezc3d counts frames from 0; the file's own time base);
    positions are scaled from ``POINT:UNITS`` to m; a point ezc3d marks invalid
    (residual < 0) is NaN (a missing sample, see the repair policy).
    """
    source = source or f"{str(path)!r}"
    ezc3d = require("ezc3d", "c3d", "reading .c3d files")
    if not os.path.isfile(path):
        raise InputError(f"{source}: cannot read (No such file or directory)")
    try:
        c = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises plain RuntimeErrors for files it cannot parse
        raise InputError(
            f"{source}: not a readable C3D file ({str(exc).splitlines()[0] if str(exc) else exc})"
        ) from None
    params = c["parameters"]["POINT"]
    labels = [str(x) for x in params["LABELS"]["value"]]
    units = params["UNITS"]["value"][0] if "UNITS" in params and params["UNITS"]["value"] else "mm"
    rate = float(c["header"]["points"]["frame_rate"])
    first = int(c["header"]["points"]["first_frame"])
    j = _pick_marker(labels, marker, source)
    ax = parse_axes(axes, "--axes" if source is None else f"{source}: axes")
    pts = np.asarray(c["data"]["points"], float)[:3, j, :].T * _scale(units, source)
    xy = np.column_stack([sign * pts[:, a] for a, sign in ax])
    t = (first + np.arange(len(xy))) / rate
    return t, xy, {"marker": labels[j], "units": units, "rate_hz": rate, "format": "c3d"}


def read_trc(path, marker: str | None = None, axes="x,y", source: str | None = None):
    """One marker of an OpenSim ``.trc`` file: (t (n,) s, xy (n, 2) m, info dict).

    The layout: a ``PathFileType`` line; a line of names (``DataRate ... Units ...``) and
    one of their values; the marker names (``Frame#  Time  NAME  ...``, each over three
    columns); the coordinate labels (``X1 Y1 Z1 ...``); then one row a frame. Empty
    cells (a missing marker) are NaN.
    """
    source = source or f"{str(path)!r}"
    text = _decode(read_bytes(path, source), source)
    lines = text.splitlines()
    if len(lines) < 5 or not lines[0].lower().startswith("pathfiletype"):
        raise InputError(f"{source}: not an OpenSim TRC file (expected a first line starting with PathFileType)")
    keys = [k.strip().lower() for k in lines[1].split("\t")]
    vals = [v.strip() for v in lines[2].split("\t")]
    meta = dict(zip(keys, vals, strict=False))  # a short value line leaves keys without values
    units = meta.get("units", "mm")
    names = [c.strip() for c in lines[3].split("\t")]
    if len(names) < 3 or names[0].lower() not in ("frame#", "frame") or names[1].lower() != "time":
        raise InputError(f"{source}: line 4: expected Frame#, Time and the marker names, got {lines[3][:60]!r}")
    labels = [nm for nm in names[2:] if nm]
    j = _pick_marker(labels, marker, source)
    ax = parse_axes(axes, f"{source}: axes")
    rows, row_lines = [], []
    for k, ln in enumerate(lines[5:], start=6):
        if not ln.strip():
            continue
        rows.append(ln.split("\t"))
        row_lines.append(k)
    if not rows:
        raise InputError(f"{source}: no frames after the header")
    width = 2 + 3 * len(labels)
    t = np.empty(len(rows))
    p = np.full((len(rows), 3), np.nan)
    for r, (cells, k) in enumerate(zip(rows, row_lines, strict=True)):
        cells = cells + [""] * (width - len(cells))
        try:
            t[r] = float(cells[1])
            for a in range(3):
                c = cells[2 + 3 * j + a].strip()
                p[r, a] = float(c) if c else np.nan
        except ValueError:
            raise InputError(f"{source}: line {k}: expected numbers, got {cells[1 : 2 + 3 * (j + 1)]}") from None
    p *= _scale(units, source)
    xy = np.column_stack([sign * p[:, a] for a, sign in ax])
    return t, xy, {"marker": labels[j], "units": units, "format": "trc", "lines": np.array(row_lines)}


def read_mot(path, coordinates=None, source: str | None = None):
    """Two coordinates of an OpenSim ``.mot``/``.sto`` file: (t (n,) s, angles (n, 2) rad, info dict).

    The header ends with ``endheader``; ``inDegrees=yes`` (the default when absent,
    as in OpenSim) means degrees, ``no`` radians. ``coordinates`` names the shoulder
    and elbow columns (default: the one column whose name contains ``shoulder`` and
    the one containing ``elbow``). They are taken as armtraj's θ₁ and θ₂
    (docs/conventions.md) without any offset.
    """
    source = source or f"{str(path)!r}"
    text = _decode(read_bytes(path, source), source)
    lines = text.splitlines()
    end = next((k for k, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise InputError(f"{source}: not an OpenSim .mot/.sto file (no endheader line)")
    header = {}
    for ln in lines[:end]:
        if "=" in ln:
            key, _, val = ln.partition("=")
            header[key.strip().lower()] = val.strip().lower()
    degrees = header.get("indegrees", "yes") in ("yes", "true", "1")
    table = table_from_text("\n".join([""] * (end + 1) + lines[end + 1 :]), source)
    low = [n.lower() for n in table.names]
    tname = next((n for n in ("time", "t") if n in low), None)
    if tname is None:
        raise InputError(f"{source}: no time column; expected a column named time")
    if coordinates is None:
        picks = []
        for word in ("shoulder", "elbow"):
            found = [n for n in low if word in n]
            if len(found) != 1:
                raise InputError(
                    f"{source}: {len(found)} columns contain {word!r} ({', '.join(found) or 'none'}); "
                    "name the shoulder and elbow columns (coordinates=..., --coordinates S,E)"
                )
            picks.append(found[0])
    else:
        picks = [c.strip().lower() for c in (coordinates.split(",") if isinstance(coordinates, str) else coordinates)]
        if len(picks) != 2 or any(c not in low for c in picks):
            raise InputError(f"{source}: coordinates {coordinates!r} not found; the file has {', '.join(table.names)}")
    cols = []
    for name in (tname, *picks):
        try:
            cols.append(np.array([float(c) if c else np.nan for c in table.column(name)]))
        except ValueError:
            raise InputError(f"{source}: column {name}: expected numbers") from None
    ang = np.column_stack(cols[1:])
    if degrees:
        ang = np.radians(ang)
    return cols[0], ang, {"coordinates": picks, "in_degrees": degrees, "format": "mot", "lines": table.lines}
