"""Writing and reading solve results: JSON, CSV, and the atomic file writes they share.

Formats
-------
JSON
    ``result.to_dict()``: every field of :class:`armtraj.SolveResult` (SI units,
    listed under the ``units`` key), arrays as nested lists, time first.
    Non-finite floats (NaN, ±inf) are written as ``null`` so that the file is
    strict JSON that any parser accepts.
CSV
    One header line naming the columns with their units, then one row per
    sample, floats at full precision (``repr``, so they read back bit for bit)::

        t_s,theta1_rad,theta2_rad,x_m,y_m,speed_m_per_s,tau1_Nm,tau2_Nm

    In the sagittal plane the second hand coordinate is the height: ``z_m``.

Provenance
    Every JSON document gets a ``provenance`` block (its first key) and every
    CSV file a first comment line ``# armtraj <version> <the same block as
    one-line JSON>``: the armtraj, Python, NumPy, SciPy and Numba versions,
    the criterion, plane and arm, and the solver options used where the
    writer was told them (:func:`provenance`; read back with
    :func:`read_provenance`). Readers skip ``#`` lines (:func:`read_csv`,
    ``pandas.read_csv(path, comment="#")``).

Every writer is atomic: the data go to a temporary file in the target's
directory, which then replaces the target with :func:`os.replace`. A failure
at any point leaves the target as it was (absent, or with its old content),
never half written. :func:`write_files` extends this to a group of files:
all are staged before any target is touched.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _stdio
import json
import math
import os
import platform
import tempfile
from importlib import metadata
from pathlib import Path
from collections.abc import Mapping
from typing import Any

import numpy as np

from armtraj._errors import InputError
from armtraj._version import __version__

__all__ = [
    "check_output_path",
    "check_out_dir",
    "make_out_dir",
    "write_files",
    "json_text",
    "csv_text",
    "csv_columns",
    "write_json",
    "write_csv",
    "read_json",
    "read_csv",
    "provenance",
    "provenance_line",
    "read_provenance",
]


# -- output paths and atomic writes ---------------------------------------------------------


def check_output_path(path: str | os.PathLike, name: str = "output") -> Path:
    """Check that ``path`` can be created or replaced, before any work is done.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    name : str
        How the path is called in error messages (e.g. the CLI flag ``--json``).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If the path is empty or a directory, or its directory does not exist,
        is not a directory, or is not writable.
    """
    if path is None or str(path) == "":
        raise InputError(f"{name}: expected a file path, got {path!r}")
    p = Path(path)
    parent = p.parent
    if not parent.exists():
        raise InputError(f"{name}: cannot write {str(p)!r}: directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise InputError(f"{name}: cannot write {str(p)!r}: {str(parent)!r} is not a directory")
    if p.is_dir():
        raise InputError(f"{name}: cannot write {str(p)!r}: it is a directory")
    # W for creating the temporary file, X for reaching it (a directory without
    # X cannot be entered even if it is writable).
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{name}: cannot write {str(p)!r}: directory {str(parent)!r} is not writable")
    return p


def check_out_dir(path: str | os.PathLike, name: str = "output directory") -> Path:
    """Check that ``path`` is a directory that results can be written into, or can be created.

    The check of every command that writes into an output directory, run
    before any work is done; nothing is created (:func:`make_out_dir` does that
    when the results are ready).

    Parameters
    ----------
    path : str or path-like
        The output directory; it may be missing if its parent directory exists.
    name : str
        How the directory is called in error messages (e.g. the CLI flag ``--out``).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If the path is empty, exists and is not a directory, or is a directory
        that is not writable; or if it does not exist and its parent directory
        does not exist, is not a directory or is not writable.
    """
    if path is None or str(path) == "":
        raise InputError(f"{name}: expected a directory path, got {path!r}")
    text = os.fspath(path)
    d = Path(path)
    if d.exists():
        if not d.is_dir():
            raise InputError(f"{name}: {text!r} exists and is not a directory")
        # W for creating files, X for reaching them.
        if not os.access(d, os.W_OK | os.X_OK):
            raise InputError(f"{name}: directory {text!r} is not writable")
        return d
    parent = d.parent
    if not parent.exists():
        raise InputError(f"{name}: cannot create {text!r}: the parent directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise InputError(f"{name}: cannot create {text!r}: {str(parent)!r} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{name}: cannot create {text!r}: the parent directory {str(parent)!r} is not writable")
    return d


def make_out_dir(path: str | os.PathLike, name: str = "output directory") -> Path:
    """:func:`check_out_dir`, then create the directory if it is missing (its parent must exist).

    Raises
    ------
    InputError
        As :func:`check_out_dir`, or if the directory cannot be created.
    """
    d = check_out_dir(path, name)
    try:
        d.mkdir(exist_ok=True)
    except OSError as exc:
        raise InputError(f"{name}: cannot create {os.fspath(path)!r} ({exc.strerror or exc})") from None
    return d


def _new_file_mode(target: Path) -> int:
    # mkstemp creates files with mode 0600; a plain open() would have given
    # 0666 & ~umask, or kept an existing file's mode. Reproduce that, so that
    # writing atomically does not silently make results private.
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        pass
    umask = None
    try:  # Linux exposes the umask without having to change it (os.umask is racy)
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    umask = int(line.split()[1], 8)
                    break
    except (OSError, ValueError):
        pass
    if umask is None:
        umask = os.umask(0o022)
        os.umask(umask)
    return 0o666 & ~umask


def write_files(files: Mapping[str | os.PathLike, str | bytes], name: str = "output") -> None:
    """Write several files as a group, each one atomically.

    Every file is first written to a temporary file in its target's directory
    (flushed and synced); only when all of them are staged are they moved into
    place with :func:`os.replace`. A failure while staging removes the
    temporary files and leaves every target untouched. (The final renames are
    not one transaction: if the operating system failed between two renames
    the earlier ones would stand, but none is ever half written.)

    Parameters
    ----------
    files : mapping of path to str or bytes
        Content of each file; ``str`` is encoded as UTF-8.
    name : str
        How the paths are called in error messages.

    Raises
    ------
    InputError
        If a target's directory does not exist or is not writable, or a
        file cannot be written.
    """
    targets = [(check_output_path(p, name), data) for p, data in files.items()]
    staged: list[tuple[str, Path]] = []
    try:
        for target, data in targets:
            raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
            fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
            staged.append((tmp, target))
            with os.fdopen(fd, "wb") as fh:
                fh.write(raw)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, _new_file_mode(target))
        for tmp, target in staged:
            os.replace(tmp, target)
    except OSError as exc:
        raise InputError(f"{name}: cannot write {str(target)!r} ({exc.strerror or exc})") from None
    finally:
        # After a successful replace the temporary name no longer exists; after
        # a failure this removes whatever was staged.
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass


# -- JSON -----------------------------------------------------------------------------------


def _jsonable(obj: Any) -> Any:
    """Plain JSON types, with non-finite floats as None."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if obj is None or isinstance(obj, str):
        return obj
    if hasattr(obj, "to_dict"):
        return _jsonable(obj.to_dict())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):  # options objects
        return _jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


# -- provenance -----------------------------------------------------------------------------

#: The keys of a provenance block, in order (``call`` and any other recorded entries follow).
PROVENANCE_KEYS = (
    "software",
    "version",
    "python",
    "numpy",
    "scipy",
    "numba",
    "criterion",
    "plane",
    "arm",
    "method",
    "basis_size",
    "options",
)


def _package_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _field(source: Any, key: str) -> Any:
    """``source.key`` or ``source[key]`` (None if absent), also looking into ``source.result``."""
    for obj in (source, getattr(source, "result", None)):
        if obj is None:
            continue
        if isinstance(obj, Mapping):
            if obj.get(key) is not None:
                return obj[key]
        elif getattr(obj, key, None) is not None:
            return getattr(obj, key)
    return None


def _nested(doc: Any, key: str, depth: int = 6) -> list:
    """The distinct values of ``key`` anywhere in nested dicts and lists (first occurrence order)."""
    found: dict[str, Any] = {}

    def walk(obj, level):
        if level > depth:
            return
        if isinstance(obj, Mapping):
            for k, v in obj.items():
                if k == key and v is not None:
                    found.setdefault(json.dumps(v, sort_keys=True, default=str), v)
                else:
                    walk(v, level + 1)
        elif isinstance(obj, list) and obj and isinstance(obj[0], (Mapping, list)):
            for v in obj:  # lists of numbers (samples) cannot hold the key
                walk(v, level + 1)

    walk(doc, 0)
    return list(found.values())


def provenance(source: Any = None, **recorded: Any) -> dict[str, Any]:
    """What produced an output: armtraj's version, the criterion, plane, arm and options.

    Parameters
    ----------
    source : object or dict, optional
        The result being written (a :class:`armtraj.SolveResult`, a
        ``ViaResult``, an ``ExtractionResult``, or a result's dict). Its
        ``criterion``, ``plane``, ``arm``, ``method``, ``basis_size`` and
        ``options`` (or ``settings``) are recorded. A document that holds
        several results (``armtraj reproduce``, the demo) gives the distinct
        values found inside it, as a list.
    **recorded
        Entries to record as well, overriding the ones found in ``source``;
        ``options=`` the solver options used (an :class:`armtraj.SolverOptions`
        or a dict), ``call=`` the keyword arguments of the library call.

    Returns
    -------
    dict
        JSON-ready: ``software`` (``"armtraj"``), ``version``, the ``python``,
        ``numpy``, ``scipy`` and ``numba`` versions, ``criterion``, ``plane``,
        ``arm`` (the eight link parameters in SI units, ``B`` and ``name``),
        ``method``, ``basis_size``, ``options`` (``None`` when neither the
        source nor the caller said which options were used), then the
        recorded entries.
    """
    doc = _jsonable(_as_dict(source)) if source is not None else {}
    block: dict[str, Any] = {
        "software": "armtraj",
        "version": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": _package_version("scipy"),
        "numba": _package_version("numba"),
    }
    for key in ("criterion", "plane", "arm", "method", "basis_size"):
        value = _field(source, key) if source is not None else None
        if value is None and doc:
            values = _nested(doc, key)
            value = values[0] if len(values) == 1 else (values or None)
        block[key] = value
    if block["arm"] is None and isinstance(doc.get("subjects"), Mapping):
        # armtraj compare: one arm per subject (L1, L2 scaling the default arm, or the default arm)
        block["arm"] = {"per_subject": doc["subjects"]}
    options = None
    for key in ("options", "settings"):
        options = _field(source, key) if source is not None else None
        if options is not None:
            break
    block["options"] = options
    block.update(recorded)
    return _jsonable(block)


def provenance_line(block: Mapping[str, Any]) -> str:
    """The first line of a CSV output: ``# armtraj <version> <block as one-line JSON>``."""
    text = json.dumps(_jsonable(dict(block)), allow_nan=False, ensure_ascii=False, separators=(",", ":"))
    return f"# armtraj {block.get('version', __version__)} {text}"


def read_provenance(path: str | os.PathLike) -> dict[str, Any]:
    """The provenance block of an output file written by armtraj (JSON or CSV).

    Raises
    ------
    InputError
        If the file cannot be read or records no provenance.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"path: cannot read {str(p)!r} ({exc.strerror})") from None
    first = text.lstrip("\ufeff").split("\n", 1)[0]
    if first.startswith("# armtraj "):
        parts = first.split(" ", 3)
        try:
            return json.loads(parts[3])
        except (IndexError, json.JSONDecodeError):
            raise InputError(f"path: {str(p)!r}: the first line is not an armtraj provenance line") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        data = None
    if isinstance(data, dict) and isinstance(data.get("provenance"), dict):
        return data["provenance"]
    raise InputError(
        f'path: {str(p)!r} records no provenance (expected a JSON object with a "provenance" '
        f"key or a first line '# armtraj VERSION {{...}}')"
    )


def _as_dict(result: Any) -> dict:
    return result.to_dict() if hasattr(result, "to_dict") else dict(result)


def _with_provenance(result: Any, d: dict, extra: Mapping[str, Any] | None) -> dict:
    if "provenance" in d and extra is None:  # the document brings its own
        return d
    block = provenance(result, **dict(extra or {}))
    return {"provenance": block, **{k: v for k, v in d.items() if k != "provenance"}}


def json_text(result: Any, provenance: Mapping[str, Any] | None = None) -> str:
    """The JSON document of a result (a :class:`SolveResult` or a dict).

    One top-level key per line, values compact, so the file stays readable
    (``grep '"cost"'``) without spreading arrays over thousands of lines.
    Floats are written with ``repr`` (round-trip exact); NaN and ±inf as ``null``.

    Parameters
    ----------
    result : SolveResult, other result, or dict
    provenance : mapping, optional
        Entries for the ``provenance`` block (first key of the document),
        e.g. ``{"options": SolverOptions(...)}``; the rest is found in
        ``result`` (:func:`provenance`). A dict that already has a
        ``provenance`` key keeps it unless this is given.
    """
    d = _with_provenance(result, _jsonable(_as_dict(result)), provenance)
    body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v, allow_nan=False, ensure_ascii=False)}" for k, v in d.items())
    return "{\n" + body + "\n}\n"


def write_json(result: Any, path: str | os.PathLike, provenance: Mapping[str, Any] | None = None) -> None:
    """Write ``result.to_dict()`` as JSON, atomically, with a ``provenance`` block.

    Parameters
    ----------
    result : SolveResult or dict
    path : str or path-like
        The directory must exist.
    provenance : mapping, optional
        Entries for the provenance block, e.g. ``{"options": options}`` (see :func:`json_text`).

    Raises
    ------
    InputError
        If the directory does not exist or the file cannot be written.
    """
    write_files({path: json_text(result, provenance)}, name="json")


def read_json(path: str | os.PathLike) -> dict:
    """Read a JSON result file back as a dict (``null`` stays None).

    Raises
    ------
    InputError
        If the file cannot be read or is not a JSON object.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"json file {str(path)!r}: cannot read ({exc.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"json file {str(path)!r}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"json file {str(path)!r}: expected a JSON object, got {type(data).__name__}")
    return data


# -- CSV ------------------------------------------------------------------------------------


def csv_columns(plane: str) -> tuple[str, ...]:
    """Column names (with units) of the CSV output for a plane."""
    second = "z_m" if plane == "sagittal" else "y_m"
    return ("t_s", "theta1_rad", "theta2_rad", "x_m", second, "speed_m_per_s", "tau1_Nm", "tau2_Nm")


def _sample_table(result: Any) -> tuple[tuple[str, ...], np.ndarray]:
    if hasattr(result, "to_dict") and hasattr(result, "t"):
        plane, t, theta, hand, speed, torque = (
            result.plane,
            result.t,
            result.theta,
            result.hand,
            result.speed,
            result.torque,
        )
    else:
        d = dict(result)
        plane, t, theta, hand, speed, torque = (d["plane"], d["t"], d["theta"], d["hand"], d["speed"], d["torque"])

    def col(a, shape):
        a = np.asarray([np.nan if v is None else v for v in np.ravel(np.asarray(a, dtype=object))], dtype=float)
        return a.reshape(shape)

    n = len(t)
    table = np.column_stack(
        [col(t, (n,)), col(theta, (n, 2)), col(hand, (n, 2)), col(speed, (n,)), col(torque, (n, 2))]
    )
    return csv_columns(plane), table


def csv_text(result: Any, provenance: Mapping[str, Any] | None = None) -> str:
    """The CSV document of a result (a :class:`SolveResult` or its dict).

    The first line is the provenance comment (:func:`provenance_line`), the
    second the header; ``provenance`` adds entries as in :func:`json_text`.
    """
    names, table = _sample_table(result)
    own = dict(result) if isinstance(result, Mapping) else {}
    block = _with_provenance(result, own, provenance)["provenance"]
    lines = [provenance_line(block), ",".join(names)]
    # repr gives the shortest string that reads back to the same double.
    lines += [",".join(repr(float(v)) for v in row) for row in table]
    return "\n".join(lines) + "\n"


def write_csv(result: Any, path: str | os.PathLike, provenance: Mapping[str, Any] | None = None) -> None:
    """Write the time samples of a result as CSV, atomically.

    A first comment line ``# armtraj <version> {...}`` (the provenance, see
    :func:`csv_text`), the header, then one row per sample. Columns: ``t_s,
    theta1_rad, theta2_rad, x_m, y_m (z_m in the sagittal plane),
    speed_m_per_s, tau1_Nm, tau2_Nm``.

    Raises
    ------
    InputError
        If the directory does not exist or the file cannot be written.
    """
    write_files({path: csv_text(result, provenance)}, name="csv")


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a CSV file with one header line into ``{column name: float array}``.

    Lines starting with ``#`` (the provenance line) are skipped.

    Raises
    ------
    InputError
        If the file cannot be read, has no header, or a row has the wrong
        number of fields or a field that is not a number.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"csv file {str(path)!r}: cannot read ({exc.strerror})") from None
    reader = csv.reader(_stdio.StringIO(text.lstrip("\ufeff")))
    # (file line, fields): blank lines and comment lines (the provenance line) are skipped
    rows = [(reader.line_num, r) for r in reader if r and not r[0].startswith("#")]
    if not rows:
        raise InputError(f"csv file {str(path)!r}: empty, expected a header line")
    names = [c.strip() for c in rows[0][1]]
    values = []
    for lineno, row in rows[1:]:
        if len(row) != len(names):
            raise InputError(
                f"csv file {str(path)!r}, line {lineno}: {len(row)} fields, expected {len(names)} ({','.join(names)})"
            )
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise InputError(f"csv file {str(path)!r}, line {lineno}: not a number in {row!r}") from None
    table = np.array(values, dtype=float).reshape(len(values), len(names))
    return {name: table[:, j].copy() for j, name in enumerate(names)}
