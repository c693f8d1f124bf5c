"""Exceptions raised at the public boundary of armtraj."""

from __future__ import annotations

__all__ = ["ArmtrajError", "InputError", "ConvergenceError"]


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
