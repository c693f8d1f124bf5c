"""Small example files shipped with armtraj, the ones the documentation uses.

========================  ==================================================================
file                      content
========================  ==================================================================
``reach.csv``             one recorded reach, columns ``t,x,y`` (s, m, arm frame), 200 Hz:
                          a 0.6 s movement through one via point with rests, 2e-4 m noise
``stroke.csv``            one handwriting-like stroke, ``t,x,y`` (s, m, arm frame), 200 Hz,
                          through three via points (the input of ``armtraj extract`` and
                          ``armtraj handwriting``)
``movements.csv``         measured movements in long form ``subject,trial,t,x,y`` (s, m,
                          data frame): two subjects, six minimum-angle-jerk reaches each
``arms.toml``             the subjects file of ``movements.csv``: ``L1``, ``L2`` (m),
                          ``shoulder``, ``facing``, ``side`` per subject
``arm.toml``              an arm file (``--arm``): segment lengths scaling the default arm
``via.csv``               two via points ``x,y,t`` (m, m, s) for ``armtraj via --via-file``
========================  ==================================================================

Formats: ``docs/conventions.md``, "File layouts". The files were made with
armtraj itself (``tests/test_package.py`` checks that they read and describe
what this table says); they are synthetic, not measurements of people.

Examples
--------
>>> import armtraj
>>> p = armtraj.data.path("reach.csv")
>>> p.name
'reach.csv'
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from armtraj._errors import InputError

__all__ = ["path", "names", "folder"]

#: The example files, in the order of the table above.
NAMES = ("reach.csv", "stroke.csv", "movements.csv", "arms.toml", "arm.toml", "via.csv")


def folder() -> Path:
    """The directory holding the example files (inside the installed package).

    Returns
    -------
    Path
        An existing directory; treat it as read-only (copy a file before editing it).
    """
    # armtraj is installed as plain files (the wheel is not zip-safe), so the
    # package's resource folder is a real directory.
    return Path(str(resources.files(__name__)))


def names() -> list[str]:
    """The names of the example files, as accepted by :func:`path`.

    Returns
    -------
    list of str
    """
    return list(NAMES)


def path(name: str) -> Path:
    """The path of one example file.

    Parameters
    ----------
    name : str
        A file name of :func:`names`, e.g. ``"reach.csv"``.

    Returns
    -------
    Path
        The file inside the installed package (read-only: copy it before editing it).

    Raises
    ------
    InputError
        If ``name`` is not one of the example files.
    """
    if not isinstance(name, str) or name not in NAMES:
        raise InputError(f"name: expected one of the example files {', '.join(NAMES)}, got {name!r}")
    p = folder() / name
    if not p.is_file():  # a broken installation, not a user error: say what is missing
        raise FileNotFoundError(f"the example file {name} is missing from the installation ({p})")
    return p
