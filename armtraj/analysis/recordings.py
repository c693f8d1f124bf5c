r"""Measured movements: reading, checking, smoothing, differentiating, segmenting, re-framing.

The reusable layer for recorded hand trajectories (used by ``armtraj compare``
and by anything else that starts from measured data). Pure functions, no
printing; problems with one movement raise :class:`MovementError` (an
:class:`~armtraj.InputError`) whose message is the precise reason, so callers can
report it per movement and go on with the rest.

File formats (docs/conventions.md, "Measured movements"; details in docs/compare.md)
------------------------------------------------------------------------------------
Movements CSV (long form)
    A header line with at least the columns ``subject,trial,t,x,y`` (any order,
    case-insensitive; further columns are ignored), then one row a sample, SI
    units (s, m). ``subject`` and ``trial`` are labels (strings); the rows of a
    movement are the rows with the same (subject, trial), in file order, and
    their ``t`` must increase strictly. ``x, y`` are in the data's frame (any
    fixed planar frame of the recording), turned into the arm's frame by the
    subject's ``shoulder`` and ``facing`` below.
Arms TOML
    One table per subject, named by the subject label::

        [MM]
        L1 = 0.30            # upper arm, m
        L2 = 0.33            # forearm (elbow to hand), m
        shoulder = [0.0, -0.05]   # shoulder position in the data's frame, m (default [0, 0])
        facing = [0.0, 1.0]       # forward unit vector in the data's frame (default [0, 1])
        side = "right"            # or "left": mirrored (horizontal plane)

    Labels that are not TOML bare keys are quoted: ``["S 01"]``. ``L1, L2``
    scale the default arm (``armtraj.Arm().scaled(L1, L2)``); a table may
    instead give all of ``M1 M2 L1 L2 S1 S2 I1 I2`` (and ``B11 ...``, ``preset``),
    as :meth:`armtraj.Arm.from_mapping` accepts. A table without ``L1, L2``
    (only ``shoulder``/``facing``/``side``) and a subject without a table get the
    default arm; :attr:`SubjectArm.default_arm` says so.

Frames
------
With ``f`` the facing vector (normalised) and ``s`` the shoulder, both in the
data's frame, a data point ``q`` maps to the arm frame of docs/conventions.md as

* horizontal plane: ``x = (q - s)·r`` with ``r = (f_y, -f_x)`` (the body's
  right: ``f`` turned clockwise), ``y = (q - s)·f``; a left arm is mirrored,
  ``x -> -x``, so that it moves like a right arm (the arm frame's x then points
  to the subject's left, i.e. laterally for that arm);
* sagittal plane: ``x = (q - s)·f`` (forward), ``z = (q - s)·u`` with
  ``u = (-f_y, f_x)`` (``f`` turned counter-clockwise: up, for a data frame whose
  second axis is counter-clockwise from its first). Data recorded with x
  forward and y up therefore need ``facing = [1, 0]``; the default ``[0, 1]``
  reads the data's y as forward and its -x as up. ``side`` does not change
  the sagittal plane (it is the same plane seen for either arm).

Signal processing
-----------------
:func:`resample_uniform` (cubic spline, only when the sampling is not already
uniform), :func:`lowpass` (Butterworth, zero lag: ``butter`` + ``filtfilt``
forwards and backwards, Gustafsson's edge handling; default 4th order, 10 Hz), :func:`differentiate`
(second-order central differences of the filtered signal, ``numpy.gradient``
with second-order one-sided differences at the ends), :func:`onset_offset`
(the 5 % rule of docs/conventions.md) and :func:`hand_kinematics`, which chains
them.
"""

from __future__ import annotations

import csv
import io as _stdio
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armtraj._model.arm import Arm
from armtraj._errors import InputError
from armtraj._model.kinematics import check_plane, forward_kinematics
from armtraj.analysis._formats import Table, file_kind, read_c3d, read_mot, read_table, read_trc, table_from_text
from armtraj.analysis._repair import REASON_CATEGORIES, MovementError, Repair, RepairPolicy, repair_samples
from armtraj._validate import shown

__all__ = [
    "Recording",
    "Skipped",
    "MovementError",
    "SubjectArm",
    "Kinematics",
    "Segment",
    "Repair",
    "RepairPolicy",
    "read_movements",
    "parse_movements",
    "movements_from_frame",
    "movements_csv_text",
    "read_recording",
    "recording_from_arrays",
    "repair_recording",
    "read_table",
    "Table",
    "read_arms",
    "parse_arms",
    "arms_toml_text",
    "subject_arm",
    "check_postures",
    "PostureWarning",
    "MAX_PLAUSIBLE_ELBOW",
    "check_recording",
    "resample_uniform",
    "lowpass",
    "differentiate",
    "onset_offset",
    "rest_speeds",
    "hand_kinematics",
    "segment",
    "to_arm_frame",
    "from_arm_frame",
    "REQUIRED_COLUMNS",
    "ONSET_FRACTION",
    "COLUMN_ALIASES",
    "REASON_CATEGORIES",
    "REST_WINDOW_S",
]

#: Columns the movements CSV must have (after :data:`COLUMN_ALIASES`).
REQUIRED_COLUMNS = ("subject", "trial", "t", "x", "y")

#: Accepted spellings of each column (case-insensitive), in order of preference. ``x_m, y_m,
#: z_m, t_s`` are the columns armtraj writes (``armtraj solve/via --csv``); ``z`` is the
#: second coordinate of the sagittal plane.
COLUMN_ALIASES = {
    "subject": ("subject",),
    "trial": ("trial",),
    "t": ("t", "t_s", "time", "time_s"),
    "x": ("x", "x_m"),
    "y": ("y", "y_m", "z", "z_m"),
}

#: Onset/offset threshold: fraction of the peak tangential speed (docs/conventions.md).
ONSET_FRACTION = 0.05

#: Length (s) of the window at each end of a recording over which the rest test measures the
#: raw hand speed (:func:`rest_speeds`).
REST_WINDOW_S = 0.05


class PostureWarning(UserWarning):
    """Postures along a subject's recorded paths are implausible (check the arms file)."""


@dataclass(frozen=True)
class Skipped:
    """A movement that was not used, and why.

    Attributes
    ----------
    subject, trial : str
    reason : str
        The precise reason.
    category : str
        One of :data:`REASON_CATEGORIES` (the key of ``skipped_by_reason``).
    """

    subject: str
    trial: str
    reason: str
    category: str = "unusable"

    def to_dict(self) -> dict:
        return {"subject": self.subject, "trial": self.trial, "category": self.category, "reason": self.reason}


@dataclass(frozen=True)
class Recording:
    """One measured movement: times and hand positions in the data's frame.

    Attributes
    ----------
    subject, trial : str
    t : ndarray (n,)
        Sample times, s. As read they may repeat or jitter; after
        :func:`repair_recording` they are uniform.
    xy : ndarray (n, 2)
        Hand positions in the data's frame, m (NaN: a missing sample, as read).
    lines : ndarray (n,) of int, optional
        Line number of each sample in its source file (for messages).
    repair : Repair, optional
        What :func:`repair_recording` did (None: not repaired).
    """

    subject: str
    trial: str
    t: np.ndarray
    xy: np.ndarray
    lines: np.ndarray | None = field(default=None, repr=False, compare=False)
    repair: Repair | None = field(default=None, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.t)

    def where(self, k: int) -> str:
        """How to name sample ``k`` (0-based) in a message: ``sample k+1 (line L)``."""
        if self.lines is not None and 0 <= k < len(self.lines):
            return f"sample {k + 1} (line {int(self.lines[k])})"
        return f"sample {k + 1}"


def repair_recording(rec: Recording, policy: RepairPolicy | None = None) -> Recording:
    """The recording with its timestamps and missing samples repaired (:mod:`armtraj.analysis._repair`).

    Returns a new :class:`Recording` whose ``t`` is uniform, ``xy`` finite and ``repair``
    says what was done; a recording already repaired is returned as it is.

    Raises
    ------
    MovementError
        With the reason and its category if the movement cannot be repaired.
    """
    if rec.repair is not None:
        return rec
    t, xy, rep = repair_samples(rec.t, rec.xy, policy, rec.where)
    lines = rec.lines if (rec.lines is not None and len(rec.lines) == len(t) and rep.n_trimmed == 0) else None
    return Recording(rec.subject, rec.trial, t, xy, lines, rep)


# -- tables ---------------------------------------------------------------------------------

_MISSING = {"", "nan", "na", "n/a", "null", "none"}


def _resolve(table: Table, wanted: Iterable[str]) -> dict[str, str]:
    """Canonical column -> the table's (lower-case) column, by :data:`COLUMN_ALIASES`."""
    low = [n.lower() for n in table.names]
    out = {}
    for canon in wanted:
        found = [a for a in COLUMN_ALIASES[canon] if a in low]
        if len(found) > 1:
            raise InputError(f"{table.source}: columns {' and '.join(found)} both give {canon}; keep one")
        if found:
            out[canon] = found[0]
    return out


def _numbers(cells: list, name: str):
    """(values with NaN for missing cells, index of the first cell that is not a number or -1, its text)."""
    import pandas as pd

    s = pd.Series(cells, dtype=object)
    v = pd.to_numeric(s, errors="coerce").to_numpy(float)
    low = s.str.lower()
    bad = np.isnan(v) & ~low.isin(_MISSING).to_numpy()
    bad |= np.isinf(v)
    k = int(np.argmax(bad)) if bad.any() else -1
    return v, bad, k


def _long_form(table: Table) -> tuple[list[Recording], list[Skipped]]:
    cols = _resolve(table, REQUIRED_COLUMNS)
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        raise InputError(
            f"{table.source}: missing column(s) {', '.join(missing)} in the header "
            f"{','.join(table.names)!r}; expected {','.join(REQUIRED_COLUMNS)} (SI units: s, m; "
            f"also accepted: {', '.join(a for c in ('t', 'x', 'y') for a in COLUMN_ALIASES[c][1:])})"
        )
    subj = table.column(cols["subject"])
    trial = table.column(cols["trial"])
    vals, bads = {}, {}
    for c in ("t", "x", "y"):
        vals[c], bads[c], _ = _numbers(table.column(cols[c]), c)
    width = len(table.names)
    groups: dict[tuple[str, str], list[int]] = {}
    for i, key in enumerate(zip(subj, trial, strict=True)):
        groups.setdefault(key, []).append(i)
    recs, problems = [], []
    for (s_, tr), rows in groups.items():
        rows = np.array(rows)
        error = None
        for k, i in enumerate(rows):
            where = f"sample {k + 1} (line {int(table.lines[i])})"
            if table.widths[i] != width:
                error = f"{where}: {table.widths[i]} fields, expected {width} ({','.join(table.names)})"
            elif s_ == "" or tr == "":
                error = f"{where}: empty {'subject' if s_ == '' else 'trial'} label"
            else:
                for c in ("t", "x", "y"):
                    if bads[c][i]:
                        cell = table.column(cols[c])[i]
                        error = (
                            f"{where}: column {c} is {cell} (expected a finite number)"
                            if np.isinf(vals[c][i])
                            else f"{where}: column {c} is not a number ({cell!r})"
                        )
                        break
            if error:
                break
        if error:
            problems.append(Skipped(s_, tr, error, "bad-row"))
            continue
        recs.append(
            Recording(s_, tr, vals["t"][rows], np.column_stack([vals["x"][rows], vals["y"][rows]]), table.lines[rows])
        )
    return recs, problems


def parse_movements(text: str, source: str = "movements") -> tuple[list[Recording], list[Skipped]]:
    """Parse long-form text (``subject,trial,t,x,y``) into recordings and per-movement problems.

    The text rules of :func:`armtraj.analysis._formats.table_from_text` (delimiter, comments,
    decimal comma) and the column aliases :data:`COLUMN_ALIASES` apply. A movement with a
    row that cannot be read (wrong number of fields, an empty label, text or an infinite
    value in a number column) is returned as a :class:`Skipped` (category ``bad-row``);
    the others as :class:`Recording` objects as read (not repaired: an empty or NaN
    cell is a missing sample, timestamps may repeat), in order of first appearance.

    Raises
    ------
    InputError
        If there is no header, or the header lacks a required column or names one twice.
    """
    return _long_form(table_from_text(text, source))


def read_movements(path: str | Path) -> tuple[list[Recording], list[Skipped]]:
    """Read a movements file (long form, any delimiter); see :func:`parse_movements`.

    Raises
    ------
    InputError
        If the file cannot be read or decoded, or its header lacks a required column.
    """
    return _long_form(read_table(path, f"movements file {str(path)!r}"))


def movements_from_frame(frame) -> tuple[list[Recording], list[Skipped]]:
    """Recordings from a pandas DataFrame with the long-form columns (aliases accepted)."""
    import pandas as pd

    if not isinstance(frame, pd.DataFrame):
        raise InputError(f"frame: expected a pandas DataFrame, got {type(frame).__name__}")
    names = tuple(str(c) for c in frame.columns)
    cells = {
        n.lower(): ["" if (isinstance(v, float) and math.isnan(v)) else str(v).strip() for v in frame[c].tolist()]
        for n, c in zip(names, frame.columns, strict=True)
    }
    n = len(frame)
    table = Table("frame", names, cells, np.arange(2, n + 2), np.full(n, len(names)))
    return _long_form(table)


def movements_csv_text(recordings: Iterable[Recording]) -> str:
    """The long-form CSV text (header ``subject,trial,t,x,y``) of recordings; floats round-trip."""
    out = _stdio.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(REQUIRED_COLUMNS)
    for r in recordings:
        for tk, (x, y) in zip(r.t, r.xy, strict=True):
            w.writerow([r.subject, r.trial, repr(float(tk)), repr(float(x)), repr(float(y))])
    return out.getvalue()


def recording_from_arrays(t, xy=None, subject: str = "array", trial: str = "1") -> Recording:
    """A :class:`Recording` from NumPy arrays or a DataFrame (API input).

    Parameters
    ----------
    t : array_like (n,) or (n, 3), or DataFrame
        Times (s); or an (n, 3) array of ``t, x, y``; or a DataFrame with the columns
        ``t, x, y`` (aliases :data:`COLUMN_ALIASES`).
    xy : array_like (n, 2), optional
        Positions (m), if ``t`` holds only the times.

    Raises
    ------
    InputError
        If the shapes do not fit.
    """
    import pandas as pd  # imported when a recording is read: it adds 0.2 s to `import armtraj`

    if isinstance(t, pd.DataFrame):
        low = {str(c).lower(): c for c in t.columns}
        pick = {}
        for canon in ("t", "x", "y"):
            found = [a for a in COLUMN_ALIASES[canon] if a in low]
            if not found:
                raise InputError(
                    f"frame: no column {canon} (or {', '.join(COLUMN_ALIASES[canon][1:])}); got "
                    f"{', '.join(map(str, t.columns))}"
                )
            pick[canon] = low[found[0]]
        tt = t[pick["t"]].to_numpy(float)
        p = np.column_stack([t[pick["x"]].to_numpy(float), t[pick["y"]].to_numpy(float)])
        return Recording(subject, trial, tt, p)
    a = np.asarray(t, float)
    if xy is None:
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError(f"t: expected an (n, 3) array of t, x, y (s, m) when xy is not given, got shape {a.shape}")
        return Recording(subject, trial, a[:, 0].copy(), a[:, 1:].copy())
    p = np.asarray(xy, float)
    if a.ndim != 1 or p.shape != (len(a), 2):
        raise InputError(f"t, xy: expected shapes (n,) and (n, 2), got {a.shape} and {p.shape}")
    return Recording(subject, trial, a.copy(), p.copy())


def read_recording(
    path,
    *,
    marker: str | None = None,
    axes="x,y",
    coordinates=None,
    arm: Arm | None = None,
    plane: str = "horizontal",
    repair: bool = True,
    policy: RepairPolicy | None = None,
) -> Recording:
    """Read one recorded movement from a file, by its suffix.

    * ``.c3d`` (needs ``pip install 'armtraj[c3d]'``), ``.trc``: the trajectory of
      ``marker`` (optional if the file has one marker), its ``axes`` (two of x, y, z,
      optionally signed: ``"x,y"``, ``"x,-z"``) as the plane's two coordinates, scaled
      to m from the file's units;
    * ``.mot``, ``.sto``: the shoulder and elbow angle columns (``coordinates``; degrees
      or radians by the header's ``inDegrees``), turned into hand positions by the forward
      kinematics of ``arm`` in ``plane``;
    * anything else: a delimited text table, either the single-movement columns
      ``t,x,y`` or the long form holding exactly one (subject, trial); column aliases
      :data:`COLUMN_ALIASES`.

    Parameters
    ----------
    path : str or path-like
    marker, axes : motion-capture files only.
    coordinates, arm, plane : ``.mot``/``.sto`` only.
    repair : bool
        Repair timestamps and missing samples (:func:`repair_recording`; default True).
        With False the samples are returned as read.
    policy : RepairPolicy, optional

    Returns
    -------
    Recording
        ``t`` (n,) s, ``xy`` (n, 2) m as in the file (no change of frame), ``repair``.
        For a single movement ``subject`` is ``"file"`` and ``trial`` the file name
        without its suffix.

    Raises
    ------
    InputError
        If the file cannot be read or decoded, lacks a column, has a row that cannot be
        read, holds more than one movement, or (with ``repair``) cannot be repaired.
        The message starts with the path.
    """
    p = Path(path)
    kind = file_kind(p)
    src = f"{str(path)!r}"
    lines = None
    if kind == "c3d":
        t, xy, _ = read_c3d(p, marker, axes, src)
        rec = Recording("file", p.stem, t, xy)
    elif kind == "trc":
        t, xy, info = read_trc(p, marker, axes, src)
        rec = Recording("file", p.stem, t, xy, info["lines"])
    elif kind == "mot":
        t, ang, info = read_mot(p, coordinates, src)
        arm = Arm() if arm is None else arm
        xy = forward_kinematics(arm, ang, check_plane(plane))
        rec = Recording("file", p.stem, t, xy, info["lines"])
    else:
        table = read_table(p, src)
        low = [n.lower() for n in table.names]
        if "subject" in low and "trial" in low:
            recs, problems = _long_form(table)
            if problems:
                raise InputError(f"{src}: {problems[0].reason}")
            if len(recs) != 1:
                raise InputError(f"{src}: expected one recording (one subject and trial), found {len(recs)}")
            rec = recs[0]
        else:
            cols = _resolve(table, ("t", "x", "y"))
            missing = [c for c in ("t", "x", "y") if c not in cols]
            if missing:
                raise InputError(
                    f"{src}: missing column(s) {', '.join(missing)}; expected a header with t,x,y "
                    f"(s, m; or t_s, time, x_m, y_m, z_m), got {','.join(table.names)}"
                )
            if table.n == 0:
                raise InputError(f"{src}: no samples after the header")
            bad_width = np.flatnonzero(table.widths != len(table.names))
            if bad_width.size:
                i = int(bad_width[0])
                raise InputError(
                    f"{src}: line {int(table.lines[i])}: {int(table.widths[i])} fields, expected "
                    f"{len(table.names)} ({','.join(table.names)})"
                )
            v = {}
            for c in ("t", "x", "y"):
                v[c], bad, k = _numbers(table.column(cols[c]), c)
                if k >= 0:
                    raise InputError(
                        f"{src}: line {int(table.lines[k])}: column {c}: expected a finite number, got "
                        f"{table.column(cols[c])[k]!r}"
                    )
            lines = table.lines
            rec = Recording("file", p.stem, v["t"], np.column_stack([v["x"], v["y"]]), lines)
    if not repair:
        return rec
    try:
        return repair_recording(rec, policy)
    except MovementError as exc:
        raise InputError(f"{src}: {exc}") from None


# -- subject arms -------------------------------------------------------------------------

_FRAME_KEYS = ("shoulder", "facing", "side")


@dataclass(frozen=True)
class SubjectArm:
    """A subject's arm and how the data's frame maps to it.

    Attributes
    ----------
    subject : str
    arm : Arm
        The subject's arm (the default arm scaled to L1, L2), or the default arm.
    shoulder : ndarray (2,)
        Shoulder position in the data's frame, m.
    facing : ndarray (2,)
        Unit vector pointing forward from the body, in the data's frame.
    side : str
        ``"right"`` or ``"left"`` (mirrored in the horizontal plane).
    default_arm : bool
        True if no arm lengths were given for the subject and the default arm is used.
    """

    subject: str
    arm: Arm
    shoulder: np.ndarray = field(default_factory=lambda: np.zeros(2))
    facing: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0]))
    side: str = "right"
    default_arm: bool = False

    def to_arm_frame(self, xy, plane: str = "horizontal") -> np.ndarray:
        """Data-frame points (m) -> the shoulder-centred arm frame of docs/conventions.md."""
        return to_arm_frame(xy, self.shoulder, self.facing, plane, self.side)

    def from_arm_frame(self, p, plane: str = "horizontal") -> np.ndarray:
        """Arm-frame points (m) -> the data's frame (the inverse of :meth:`to_arm_frame`)."""
        return from_arm_frame(p, self.shoulder, self.facing, plane, self.side)

    def to_dict(self) -> dict:
        return {
            "subject": self.subject,
            "L1": self.arm.L1,
            "L2": self.arm.L2,
            "shoulder": self.shoulder.tolist(),
            "facing": self.facing.tolist(),
            "side": self.side,
            "default_arm": self.default_arm,
            "arm": self.arm.to_dict(),
        }


def _vec(source: str, key: str, v) -> np.ndarray:
    if (
        not isinstance(v, list)
        or len(v) != 2
        or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
        or not all(math.isfinite(c) for c in v)
    ):
        raise InputError(f"{source}: {key} must be two finite numbers [a, b], got {shown(v)}")
    return np.array(v, float)


def _subject_entry(subject: str, data: Mapping, source: str, default: Arm) -> SubjectArm:
    src = f"{source} [{subject}]"
    shoulder = _vec(src, "shoulder", data["shoulder"]) if "shoulder" in data else np.zeros(2)
    if "facing" in data:
        f = _vec(src, "facing", data["facing"])
        nf = float(np.hypot(*f))
        if nf == 0.0:
            raise InputError(f"{src}: facing must be a non-zero vector (the forward direction), got [0, 0]")
        f = f / nf
    else:
        f = np.array([0.0, 1.0])
    side = data.get("side", "right")
    if side not in ("right", "left"):
        raise InputError(f'{src}: side must be "right" or "left", got {side!r}')
    arm_keys = {k: v for k, v in data.items() if k not in _FRAME_KEYS}
    if not arm_keys:
        return SubjectArm(subject, default, shoulder, f, side, default_arm=True)
    if "L1" not in arm_keys or "L2" not in arm_keys:
        raise InputError(f"{src}: give both L1 and L2 (m), got {', '.join(sorted(arm_keys))}")
    arm_keys.setdefault("name", f"{subject}")
    arm = Arm.from_mapping(arm_keys, source=src)
    return SubjectArm(subject, arm, shoulder, f, side, default_arm=False)


def parse_arms(data: Mapping, source: str = "arms", default: Arm | None = None) -> dict[str, SubjectArm]:
    """Subject arms from a parsed TOML mapping (one table per subject).

    Raises
    ------
    InputError
        If a top-level entry is not a table, or a table has a bad or unknown key.
    """
    default = Arm() if default is None else default
    out: dict[str, SubjectArm] = {}
    for subject, entry in data.items():
        if not isinstance(entry, Mapping):
            raise InputError(
                f"{source}: top-level key {subject!r} is not a table; expected one table per "
                "subject, e.g. [MM] with L1 = 0.30, L2 = 0.33 (m)"
            )
        out[str(subject)] = _subject_entry(str(subject), entry, source, default)
    return out


def read_arms(path: str | Path, default: Arm | None = None) -> dict[str, SubjectArm]:
    """Read a subject-arms TOML file (see the module docstring); subject label -> :class:`SubjectArm`.

    Raises
    ------
    InputError
        If the file cannot be read, is not valid TOML, or an entry is bad.
    """
    p = Path(path)
    src = f"arms file {str(p)!r}"
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"{src}: cannot read ({why})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{src}: not valid TOML ({exc})") from None
    return parse_arms(data, src, default)


def _toml_key(s: str) -> str:
    import re

    return s if re.fullmatch(r"[A-Za-z0-9_-]+", s) else '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def arms_toml_text(arms: Mapping[str, SubjectArm]) -> str:
    """TOML text of subject arms (L1, L2, shoulder, facing, side per subject; default arms without L1, L2)."""
    lines = []
    for subj, a in arms.items():
        lines.append(f"[{_toml_key(str(subj))}]")
        if not a.default_arm:
            lines.append(f"L1 = {a.arm.L1!r}")
            lines.append(f"L2 = {a.arm.L2!r}")
        lines.append(f"shoulder = [{float(a.shoulder[0])!r}, {float(a.shoulder[1])!r}]")
        lines.append(f"facing = [{float(a.facing[0])!r}, {float(a.facing[1])!r}]")
        lines.append(f'side = "{a.side}"')
        lines.append("")
    return "\n".join(lines)


def subject_arm(arms: Mapping[str, SubjectArm] | None, subject: str, default: Arm | None = None) -> SubjectArm:
    """The subject's entry, or the default arm with the shoulder at the origin (``default_arm=True``)."""
    if arms and subject in arms:
        return arms[subject]
    return SubjectArm(subject, Arm() if default is None else default, default_arm=True)


# -- plausibility of the arms file ------------------------------------------------------------

#: Largest plausible elbow flexion along a recorded path, rad (150 degrees).
MAX_PLAUSIBLE_ELBOW = math.radians(150.0)


def check_postures(
    subject: str, paths, frame: SubjectArm, plane: str = "horizontal", source: str = "arms file"
) -> str | None:
    """Why a subject's recorded postures are implausible, or None.

    The hand paths (arm frame, m) are turned into postures by the inverse kinematics of
    the subject's arm. Implausible: the elbow flexed beyond 150 deg (or not flexed), the
    or the hand not in front of the shoulder. Such postures
    usually mean a wrong ``shoulder``, ``facing``, ``side`` or wrong lengths in the arms file
    (for example offsets read as absolute positions).

    Parameters
    ----------
    subject : str
    paths : sequence of array_like (m, 2)
        Hand positions, arm frame, m (points outside the reach are ignored).
    frame : SubjectArm
    plane : str
    source : str
        How the message names the arms file.
    """
    plane = check_plane(plane)
    arm = frame.arm
    pts = [np.asarray(p, float).reshape(-1, 2) for p in paths]
    if not pts:
        return None
    p = np.concatenate(pts)
    r = np.hypot(p[:, 0], p[:, 1])
    rmin, rmax = arm.reach
    p = p[(r > rmin) & (r < rmax)]
    if len(p) == 0:
        return None
    c2 = np.clip((np.sum(p**2, axis=1) - arm.L1**2 - arm.L2**2) / (2 * arm.L1 * arm.L2), -1.0, 1.0)
    th2 = np.arccos(c2)
    fwd_axis = 1 if plane == "horizontal" else 0
    hand_fwd = p[:, fwd_axis]
    problems = []
    deg = np.degrees(th2)
    if np.any(th2 > MAX_PLAUSIBLE_ELBOW):
        share = 100 * float(np.mean(th2 > MAX_PLAUSIBLE_ELBOW))
        problems.append(
            f"elbow flexed {deg.min():.0f} to {deg.max():.0f} deg (beyond "
            f"{math.degrees(MAX_PLAUSIBLE_ELBOW):.0f} deg in {share:.0f} % of the samples)"
        )
    if np.any(hand_fwd <= 0):
        problems.append(f"the hand {-1e2 * hand_fwd.min():.1f} cm behind the shoulder")
    if not problems:
        return None
    return (
        f"{source} [{subject}]: implausible postures along the recorded paths: {'; '.join(problems)} "
        f"(hand {1e2 * np.min(hand_fwd):.1f} to {1e2 * np.max(hand_fwd):.1f} cm in front of the shoulder); "
        "check shoulder, facing, side, L1 and L2"
    )


# -- frames -------------------------------------------------------------------------------


def _axes(facing, plane: str) -> np.ndarray:
    f = np.asarray(facing, float)
    f = f / np.hypot(*f)
    if check_plane(plane) == "horizontal":
        return np.array([[f[1], -f[0]], f])  # rows: arm x (right), arm y (forward)
    return np.array([f, [-f[1], f[0]]])  # rows: arm x (forward), arm z (up)


def to_arm_frame(
    xy, shoulder=(0.0, 0.0), facing=(0.0, 1.0), plane: str = "horizontal", side: str = "right"
) -> np.ndarray:
    """Points in the data's frame (m, shape (..., 2)) -> the shoulder-centred arm frame (module docstring)."""
    q = np.asarray(xy, float) - np.asarray(shoulder, float)
    p = q @ _axes(facing, plane).T
    if side == "left" and check_plane(plane) == "horizontal":
        p = p * np.array([-1.0, 1.0])
    return p


def from_arm_frame(
    p, shoulder=(0.0, 0.0), facing=(0.0, 1.0), plane: str = "horizontal", side: str = "right"
) -> np.ndarray:
    """The inverse of :func:`to_arm_frame`."""
    p = np.asarray(p, float)
    if side == "left" and check_plane(plane) == "horizontal":
        p = p * np.array([-1.0, 1.0])
    return p @ _axes(facing, plane) + np.asarray(shoulder, float)


# -- signal processing --------------------------------------------------------------------


def check_recording(rec: Recording, min_samples: int = 20, max_gap_factor: float = 5.0) -> None:
    """Check a recording's samples; raise :class:`MovementError` with the reason if unusable.

    Checks: at least ``min_samples`` samples; finite values; strictly increasing
    times; no gap longer than ``max_gap_factor`` times the median sampling interval.
    """
    n = rec.n
    if n < min_samples:
        raise MovementError(f"too short: {n} samples, at least {min_samples} needed to filter and segment", "too-short")
    t, xy = np.asarray(rec.t, float), np.asarray(rec.xy, float)
    if t.shape != (n,) or xy.shape != (n, 2):
        raise MovementError(f"expected t of shape (n,) and xy of shape (n, 2), got {t.shape} and {xy.shape}")
    bad = ~np.isfinite(t)
    if bad.any():
        raise MovementError(f"column t is not finite at {rec.where(int(np.argmax(bad)))}", "timestamps")
    bad = ~np.all(np.isfinite(xy), axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        name = "x" if not np.isfinite(xy[k, 0]) else "y"
        raise MovementError(f"column {name} is not finite at {rec.where(k)}", "gap")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0)) + 1
        raise MovementError(
            f"column t not increasing at {rec.where(k)}: t = {t[k]!r} s after {t[k - 1]!r} s", "timestamps"
        )
    med = float(np.median(dt))
    if np.any(dt > max_gap_factor * med):
        k = int(np.argmax(dt > max_gap_factor * med)) + 1
        raise MovementError(
            f"gap of {dt[k - 1]:.4g} s before {rec.where(k)} ({dt[k - 1] / med:.3g} times the "
            f"median sampling interval {med:.4g} s)",
            "gap",
        )


def resample_uniform(t, xy, rate: float | None = None, rtol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Samples on a uniform time grid.

    Parameters
    ----------
    t : array_like (n,)
        Strictly increasing times, s.
    xy : array_like (n, ...)
        Samples.
    rate : float, optional
        Output rate (Hz); default ``1 / median(diff(t))``.
    rtol : float
        If ``rate`` is None and every interval equals the median within ``rtol``
        (relative), the samples are returned unchanged.

    Returns
    -------
    t_uniform (m,), xy_uniform (m, ...)
        Starting at ``t[0]``; a not-a-knot cubic spline through the samples.
    """
    t = np.asarray(t, float)
    xy = np.asarray(xy, float)
    dt = np.diff(t)
    med = float(np.median(dt))
    if rate is None:
        if np.all(np.abs(dt - med) <= rtol * med):
            return t, xy
        rate = 1.0 / med
    m = int(math.floor((t[-1] - t[0]) * rate * (1 + 1e-12))) + 1
    tu = t[0] + np.arange(m) / rate
    from scipy.interpolate import CubicSpline

    return tu, CubicSpline(t, xy, axis=0)(tu)


def lowpass(x, rate: float, cutoff: float = 10.0, order: int = 4) -> np.ndarray:
    """Zero-lag Butterworth low-pass filter along axis 0.

    ``scipy.signal.butter(order, cutoff, fs=rate)`` applied forwards and
    backwards with ``scipy.signal.filtfilt(..., method="gust")``: no phase lag,
    the magnitude response squared (-6 dB at ``cutoff``). Gustafsson's choice of
    initial conditions is used instead of padding the ends: odd padding
    reflects the signal about its (noisy) end samples, which was measured to
    put spurious speeds of up to 6.5 % of the peak at the ends of noisy
    rest-to-rest recordings (enough to defeat the 5 % rule); with ``gust`` they
    stay below 0.3 %.

    Raises
    ------
    MovementError
        If ``cutoff`` is not below the Nyquist frequency ``rate / 2`` or the
        signal is too short for the filter.
    """
    from scipy.signal import butter, filtfilt

    x = np.asarray(x, float)
    if not 0 < cutoff < rate / 2:
        raise MovementError(
            f"sampling rate {rate:.4g} Hz is too low for the {cutoff:g} Hz low-pass filter "
            f"(the cutoff must be below half the rate)",
            "sampling-rate",
        )
    b, a = butter(order, cutoff, btype="low", fs=rate)
    need = 3 * (order + 1)
    if len(x) <= need:
        raise MovementError(f"too short to filter: {len(x)} samples, more than {need} needed", "too-short")
    return filtfilt(b, a, x, axis=0, method="gust")


def differentiate(x, rate: float, order: int = 1) -> np.ndarray:
    """Time derivative of order 1 or 2 of uniformly sampled ``x`` (along axis 0).

    Repeated ``numpy.gradient``: second-order central differences inside,
    second-order one-sided differences at both ends. Meant for filtered signals.
    """
    x = np.asarray(x, float)
    h = 1.0 / rate
    for _ in range(order):
        x = np.gradient(x, h, axis=0, edge_order=2)
    return x


def onset_offset(
    speed, fraction: float = ONSET_FRACTION, min_peak_speed: float = 1e-3, allow_moving_end: bool = False
) -> tuple[int, int]:
    """Onset and offset: the first and last samples with ``speed >= fraction * max(speed)``.

    The 5 % rule of docs/conventions.md, the one implementation that ``compare``,
    ``extract`` and ``handwriting`` segment with. ``allow_moving_end``: a recording that
    starts or ends faster than the threshold (a handwriting demonstration that stops at
    its target) is cut at its first or last sample instead of being refused.

    Raises
    ------
    MovementError
        If the hand does not move (peak speed below ``min_peak_speed``, m/s), or the recording begins or ends
        while the hand moves faster than the threshold (the onset or offset is
        not in the recording; unless ``allow_moving_end``), or fewer than 5 samples lie between them.
    """
    v = np.asarray(speed, float)
    peak = float(np.max(v))
    if not peak >= min_peak_speed:
        raise MovementError(
            f"no movement: the peak speed {peak:.3g} m/s is below {min_peak_speed:g} m/s", "no-movement"
        )
    above = np.flatnonzero(v >= fraction * peak)
    on, off = int(above[0]), int(above[-1])
    if on == 0 and not allow_moving_end:
        raise MovementError(
            f"cannot segment: the recording starts while moving (speed {v[0]:.3g} m/s at the "
            f"first sample, {100 * v[0] / peak:.3g} % of the peak {peak:.3g} m/s; "
            f"the onset needs a sample below {100 * fraction:g} %)",
            "not-at-rest",
        )
    if off == len(v) - 1 and not allow_moving_end:
        raise MovementError(
            f"cannot segment: the recording ends while moving (speed {v[-1]:.3g} m/s at the "
            f"last sample, {100 * v[-1] / peak:.3g} % of the peak {peak:.3g} m/s; "
            f"the offset needs a sample below {100 * fraction:g} %)",
            "not-at-rest",
        )
    if off - on + 1 < 5:
        raise MovementError(
            f"too short to segment: {off - on + 1} samples between onset and offset "
            f"(speed >= {100 * fraction:g} % of the peak), at least 5 needed",
            "no-movement",
        )
    return on, off


@dataclass(frozen=True)
class Kinematics:
    """Uniformly sampled, filtered hand kinematics (arm frame): t (n,) s, p, v, a (n, 2) in m, m/s, m/s²."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    rate: float

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.v[:, 0], self.v[:, 1])


def hand_kinematics(t, p, cutoff: float = 10.0, order: int = 4, rate: float | None = None) -> Kinematics:
    """Resample uniformly, low-pass (zero lag) and differentiate hand positions.

    Parameters
    ----------
    t : (n,) s; p : (n, 2) m
    cutoff, order : the filter (:func:`lowpass`)
    rate : output rate (Hz) of :func:`resample_uniform`; default the recording's own.
    """
    tu, pu = resample_uniform(t, p, rate)
    fs = 1.0 / float(tu[1] - tu[0]) if rate is None else float(rate)
    pf = lowpass(pu, fs, cutoff, order)
    return Kinematics(tu, pf, differentiate(pf, fs, 1), differentiate(pf, fs, 2), fs)


def rest_speeds(t, p, window: float = REST_WINDOW_S) -> tuple[float, float]:
    """The raw hand speed at the start and at the end of a recording (m/s), for the rest test.

    Each is the speed of the least-squares straight line through the raw (repaired,
    unfiltered) positions of the first, or last, ``window`` seconds (at least 3
    samples): the mean velocity over that window. A line through several samples
    keeps the noise low (0.2 mm of noise at 100 Hz gives about 5 mm/s), and, unlike
    the zero-lag filter, it is not pulled towards zero at the recording's edges.

    Parameters
    ----------
    t : array_like (n,)
        Times, s.
    p : array_like (n, 2)
        Positions, m.
    window : float
        s (default :data:`REST_WINDOW_S`).
    """
    t = np.asarray(t, float)
    p = np.asarray(p, float)
    dt = float(np.median(np.diff(t)))
    m = max(3, int(round(window / dt)) + 1)
    m = min(m, len(t))
    out = []
    for sl in (slice(0, m), slice(len(t) - m, len(t))):
        tt = t[sl] - t[sl].mean()
        v = (tt @ (p[sl] - p[sl].mean(axis=0))) / float(tt @ tt)
        out.append(float(np.hypot(*v)))
    return out[0], out[1]


@dataclass(frozen=True)
class Segment:
    """A movement between onset and offset: times from onset (s) and kinematics (arm frame).

    Attributes
    ----------
    t : ndarray (m,)
        Times from onset, s.
    p, v, a : ndarray (m, 2)
        Filtered hand position, velocity, acceleration, arm frame (m, m/s, m/s²).
    onset_s, offset_s : float
        Onset and offset in the recording's time, s.
    rate : float
        Sampling rate, Hz.
    peak_speed : float
        Peak of the filtered speed, m/s.
    repair : Repair
        What was repaired before segmenting.
    rest_speeds : tuple of float
        Raw hand speed at the start and end (:func:`rest_speeds`), m/s.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    onset_s: float
    offset_s: float
    rate: float
    peak_speed: float
    repair: Repair | None = None
    rest_speeds: tuple = (math.nan, math.nan)

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def segment(
    rec: Recording,
    frame: SubjectArm | None = None,
    plane: str = "horizontal",
    cutoff: float = 10.0,
    order: int = 4,
    fraction: float = ONSET_FRACTION,
    min_samples: int = 20,
    policy: RepairPolicy | None = None,
) -> Segment:
    """Repair, check, re-frame, smooth, differentiate and segment one recording.

    1. :func:`repair_recording` (timestamps, missing samples; the policy of
       docs/conventions.md);
    2. :func:`check_recording`, the arm frame, :func:`hand_kinematics`;
    3. onset and offset by the 5 % rule on the filtered speed (:func:`onset_offset`);
    4. the **rest test, on the recording**: the raw speed at each end
       (:func:`rest_speeds`, the mean over the first and last 50 ms) must be below the
       same threshold, ``fraction`` times the peak of the filtered speed. The zero-lag
       filter pulls the speed at a recording's edges towards zero (a trial starting at
       40 % of its peak speed shows 3.6 % after filtering), so the filtered signal alone
       cannot tell whether the hand was at rest there.

    Raises
    ------
    MovementError
        With the reason and its category, if any step is impossible.
    """
    rec = repair_recording(rec, policy)
    check_recording(rec, min_samples)
    frame = frame if frame is not None else SubjectArm(rec.subject, Arm(), default_arm=True)
    p = frame.to_arm_frame(rec.xy, plane)
    kin = hand_kinematics(rec.t, p, cutoff, order)
    on, off = onset_offset(kin.speed, fraction)
    peak = float(np.max(kin.speed))
    v0, v1 = rest_speeds(rec.t, p)
    for which, v in (("starts", v0), ("ends", v1)):
        if v >= fraction * peak:
            raise MovementError(
                f"not at rest: the recording {which} while moving (raw speed {v:.3g} m/s over the "
                f"{'first' if which == 'starts' else 'last'} {1e3 * REST_WINDOW_S:g} ms, {100 * v / peak:.3g} % of "
                f"the peak {peak:.3g} m/s; at rest means below {100 * fraction:g} %)",
                "not-at-rest",
            )
    sl = slice(on, off + 1)
    return Segment(
        kin.t[sl] - kin.t[on],
        kin.p[sl],
        kin.v[sl],
        kin.a[sl],
        float(kin.t[on]),
        float(kin.t[off]),
        kin.rate,
        peak,
        rec.repair,
        (v0, v1),
    )
