"""Argument checks shared by the public entry points (private)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armtraj._errors import InputError


def shown(value: Any, limit: int = 60) -> str:
    """``value`` as a message shows it: numbers plainly (``0.245``, not ``np.float64(0.245)``),
    arrays as lists, anything else by its repr, cut to ``limit`` characters."""
    if isinstance(value, (bool, np.bool_)):
        text = str(bool(value))
    elif isinstance(value, (int, float, np.integer, np.floating)):
        text = f"{value:.6g}" if isinstance(value, (float, np.floating)) else str(int(value))
    elif isinstance(value, np.ndarray):
        text = repr(value.tolist())
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def positive_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not finite and > 0."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a positive number, got {shown(value)}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise InputError(f"{name}: expected a positive finite number, got {shown(value)}")
    return x


#: The element types whose float() is what ``np.asarray(..., dtype=float)`` makes of them (bool excluded,
#: so that the checks below see exactly the values the general path would).
_PLAIN_NUMBERS = (float, int, np.float64)


def vector2(name: str, value: Any, unit: str = "") -> np.ndarray:
    """Return ``value`` as a finite float array of shape (2,)."""
    # the common cases first, without np.asarray/np.isfinite (a few microseconds each on two numbers):
    # a float array of shape (2,) is returned as np.asarray returns it (itself), two plain numbers as a
    # new array; anything else, valid or not, takes the general path below (same values, same messages)
    if type(value) is np.ndarray:
        if value.dtype == np.float64 and value.shape == (2,) and math.isfinite(value[0]) and math.isfinite(value[1]):
            return value
    elif type(value) in (tuple, list) and len(value) == 2:
        a, b = value
        if type(a) in _PLAIN_NUMBERS and type(b) in _PLAIN_NUMBERS:
            try:
                fa, fb = float(a), float(b)
            except OverflowError:  # an int beyond float: the general path says so
                pass
            else:
                if math.isfinite(fa) and math.isfinite(fb):
                    return np.array((fa, fb))
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected two numbers{unit}, got {shown(value)}") from None
    if a.shape != (2,):
        raise InputError(f"{name}: expected two numbers{unit}, got shape {a.shape} ({shown(value)})")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: expected finite numbers{unit}, got {shown(value)}")
    return a


def choice(name: str, value: Any, options: dict[str, str] | tuple[str, ...]) -> str:
    """Return the canonical option for ``value``.

    ``options`` maps every accepted spelling (aliases included) to its
    canonical name, or is a tuple of accepted names.
    """
    table = options if isinstance(options, dict) else {o: o for o in options}
    key = str(value).strip().lower() if isinstance(value, str) else value
    try:
        known = key in table
    except TypeError:  # unhashable (a list, an array): not an option either
        known = False
    if not known:
        accepted = ", ".join(sorted(str(k) for k in set(table)))
        raise InputError(f"{name}: unknown value {shown(value)}; expected one of {accepted}")
    return table[key]
