"""Exceptions raised at the public boundary of armtraj."""

from __future__ import annotations

import importlib
import importlib.util

__all__ = ["ArmtrajError", "ConvergenceError", "InputError", "MissingDependencyError", "require"]


class ArmtrajError(Exception):
    """Base class of every error armtraj raises on purpose."""


class InputError(ArmtrajError, ValueError):
    """An argument is malformed, out of range or inconsistent.

    The message names the argument, the value received and what was expected.
    The command line turns it into a one-line message and exit code 2.
    """


class ConvergenceError(ArmtrajError, RuntimeError):
    """A solver stopped without meeting its tolerance.

    Attributes
    ----------
    result : object
        The (unconverged) result object, with ``converged = False``, its status,
        message and residual history, for inspection. The command line exits
        with code 3.
    """

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class MissingDependencyError(InputError, ImportError):
    """An optional dependency is not installed; the message says what to install.

    An :class:`ImportError` (what Python code catches for a missing module) and an
    :class:`InputError` (the command line's exit code 2 and one-line message).
    """


def require(module: str, extra: str, purpose: str):
    """Import and return the optional *module*, or raise :class:`MissingDependencyError`.

    Parameters
    ----------
    module : str
        Importable name, e.g. ``"matplotlib"`` or ``"ezc3d"``.
    extra : str
        The armtraj extra that installs it (``pip install 'armtraj[extra]'``).
    purpose : str
        What needs it, for the message ("plotting", "reading .c3d files").
    """
    if importlib.util.find_spec(module.split(".")[0]) is None:
        raise MissingDependencyError(
            f"{purpose} needs {module.split('.')[0]}, which is not installed: pip install 'armtraj[{extra}]'"
        )
    return importlib.import_module(module)
