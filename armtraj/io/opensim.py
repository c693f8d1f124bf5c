"""Joint trajectories as an OpenSim motion (``.mot``) file, to animate them in OpenSim.

Format (OpenSim's Storage text format, version 1)::

    armtraj-ctc                  <- the motion's name
    version=1
    nRows=101                    <- samples
    nColumns=3                   <- time included
    inDegrees=yes
    armtraj_version=0.1.0
    armtraj_criterion=commanded-torque-change
    armtraj_plane=sagittal
    endheader
    time<TAB>r_shoulder_elev<TAB>r_elbow_flex
    0.0<TAB>20.000000000000004<TAB>95.00000000000001
    ...

Times in s, angles in degrees, tab separated, floats at full precision (``repr``). The
coordinates are named after OpenSim's ``arm26`` model:

* ``r_shoulder_elev`` = ``theta1`` (shoulder), ``r_elbow_flex`` = ``theta2`` (elbow), both
  converted to degrees, with nothing else changed. In the **sagittal plane** they mean the same
  as in arm26: the shoulder angle is 0 with the arm hanging down and grows as the arm is raised
  forwards, and the elbow angle is 0 straight and grows with flexion.
* In the **horizontal plane** armtraj's ``theta1`` is measured from the +x axis (to the right),
  in a plane arm26 cannot move in (its shoulder coordinate rotates the arm in the sagittal
  plane). The file is written the same way, so arm26 shows the joint-angle time course in its
  sagittal plane, with "arm pointing right" replaced by "arm hanging down". For a faithful
  animation use a model whose shoulder coordinate turns the abducted arm about the vertical
  axis, and pass its coordinate names (``coordinates=``) and the angle of its zero
  (``shoulder_offset_deg=``). See docs/arm.md.

The file is written atomically (:func:`armtraj.io.results.write_files`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from armtraj._errors import InputError
from armtraj._version import __version__
from armtraj.io.results import check_output_path, write_files
from armtraj._validate import shown

__all__ = ["ARM26_COORDINATES", "mot_text", "write_mot"]

#: Names of the shoulder and elbow coordinates of OpenSim's arm26 model.
ARM26_COORDINATES = ("r_shoulder_elev", "r_elbow_flex")


def _check_names(coordinates) -> tuple[str, str]:
    try:
        names = tuple(coordinates)
    except TypeError:
        names = ()
    if (
        len(names) != 2
        or not all(isinstance(n, str) and n and not any(c.isspace() for c in n) for n in names)
        or names[0] == names[1]
        or "time" in names
    ):
        raise InputError(
            f"coordinates: expected two different coordinate names without spaces (not 'time'), got {coordinates!r}"
        )
    return names


def mot_text(
    result, *, coordinates=ARM26_COORDINATES, shoulder_offset_deg: float = 0.0, name: str | None = None
) -> str:
    """The text of an OpenSim ``.mot`` file of a result's joint angles.

    Parameters
    ----------
    result : SolveResult or ViaResult
        Anything with ``t`` (n,) in s and ``theta`` (n, 2) in rad; ``criterion`` and ``plane``
        are recorded in the header when present.
    coordinates : (str, str)
        The model's shoulder and elbow coordinate names (default: arm26's).
    shoulder_offset_deg : float
        Added to the shoulder angle (degrees), for a model whose shoulder zero is elsewhere.
    name : str, optional
        The motion's name, the file's first line (default ``armtraj-<criterion>``).

    Returns
    -------
    str
        Header and one row per sample: time (s), shoulder and elbow angles (degrees).

    Raises
    ------
    InputError
        If the times are not finite and strictly increasing, the angles are not a finite
        (n, 2) array, or a name is unusable.
    """
    names = _check_names(coordinates)
    t = np.asarray(getattr(result, "t", None), dtype=float)
    theta = np.asarray(getattr(result, "theta", None), dtype=float)
    if t.ndim != 1 or t.size < 1 or theta.shape != (t.size, 2):
        raise InputError(
            f"result: expected times t (n,) and joint angles theta (n, 2), got shapes {t.shape} and {theta.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(theta))):
        raise InputError("result: the times and joint angles must be finite numbers")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InputError("result: the times must increase strictly")
    try:
        offset = float(shoulder_offset_deg)
    except (TypeError, ValueError):
        raise InputError(
            f"shoulder_offset_deg: expected a number of degrees, got {shown(shoulder_offset_deg)}"
        ) from None
    if not math.isfinite(offset):
        raise InputError(f"shoulder_offset_deg: expected a finite number of degrees, got {offset!r}")
    criterion = getattr(result, "criterion", None)
    plane = getattr(result, "plane", None)
    title = name if name is not None else f"armtraj-{criterion or 'trajectory'}"
    if not isinstance(title, str) or not title.strip() or "\n" in title or "=" in title:
        raise InputError(f"name: expected one line of text without '=', got {title!r}")
    deg = np.degrees(theta)
    deg[:, 0] += offset
    lines = [title, "version=1", f"nRows={t.size}", "nColumns=3", "inDegrees=yes", f"armtraj_version={__version__}"]
    if criterion is not None:
        lines.append(f"armtraj_criterion={criterion}")
    if plane is not None:
        lines.append(f"armtraj_plane={plane}")
    if offset != 0.0:
        lines.append(f"armtraj_shoulder_offset_deg={offset!r}")
    lines += ["endheader", "\t".join(("time", *names))]
    lines += [f"{float(ti)!r}\t{float(a)!r}\t{float(b)!r}" for ti, (a, b) in zip(t, deg, strict=True)]
    return "\n".join(lines) + "\n"


def write_mot(
    result,
    path: str | os.PathLike,
    *,
    coordinates=ARM26_COORDINATES,
    shoulder_offset_deg: float = 0.0,
    name: str | None = None,
    flag: str = "path",
) -> Path:
    """Write a result's joint angles as an OpenSim ``.mot`` file, atomically.

    Parameters
    ----------
    result : SolveResult or ViaResult
        The trajectory (``t`` in s, ``theta`` in rad).
    path : str or path-like
        The file to write (replaced if it exists).
    coordinates, shoulder_offset_deg, name
        As for :func:`mot_text`.
    flag : str
        How the path is called in error messages (e.g. the CLI flag ``--mot``).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    InputError
        As :func:`mot_text`, or if the file cannot be written.
    """
    target = check_output_path(path, flag)
    text = mot_text(result, coordinates=coordinates, shoulder_offset_deg=shoulder_offset_deg, name=name)
    write_files({target: text}, flag)
    return target
