"""Progress bars of the commands that run for long (``extract``, ``via``): tqdm on stderr.

The library reports progress through callbacks and prints nothing; a command
turns the callbacks into a bar here. The bar is shown only when stderr is a
terminal and the command was not given ``--no-progress``, so that pipes, logs
and captured output stay clean.
"""

from __future__ import annotations

import sys
from typing import IO

from tqdm import tqdm

__all__ = ["ProgressBar", "progress_enabled"]


def progress_enabled(no_progress: bool, stream: IO | None = None) -> bool:
    """True unless ``--no-progress`` was given or ``stream`` (default stderr) is not a terminal."""
    stream = sys.stderr if stream is None else stream
    if no_progress:
        return False
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or file-less stream
        return False


class ProgressBar:
    """A tqdm bar that is a no-op when disabled; use as a context manager (it closes on any exit).

    Parameters
    ----------
    enabled : bool
        Draw the bar (see :func:`progress_enabled`).
    desc, unit : str
        tqdm's label and unit.
    total : int, optional
        Known number of steps; None shows a counter with the rate.
    file : stream, optional
        Where to draw (default stderr).
    """

    def __init__(self, enabled: bool, desc: str, unit: str, total: int | None = None, file: IO | None = None):
        self.bar = (
            tqdm(
                total=total,
                desc=desc,
                unit=unit,
                file=sys.stderr if file is None else file,
                dynamic_ncols=True,
                leave=False,
            )
            if enabled
            else None
        )

    def update(self, n: int = 1, **postfix) -> None:
        """Advance by ``n`` steps and show ``postfix`` (name=value pairs) after the bar."""
        if self.bar is None:
            return
        if postfix:
            self.bar.set_postfix(postfix, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
