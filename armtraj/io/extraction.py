"""The CSV file of a via-point extraction (``armtraj extract --csv``).

Format
------
One header line, then one row a sample of the extracted segment (from the
onset to the offset), floats at full precision (``repr``)::

    t_s,x_recorded_m,y_recorded_m,x_filtered_m,y_filtered_m,x_m,y_m,error_recorded_m,error_filtered_m

* ``t_s``: the sample's time (s) in the recording's own clock (not from the onset);
* ``x_recorded_m, y_recorded_m``: the recording as given (m, arm frame, unfiltered);
* ``x_filtered_m, y_filtered_m``: the low-pass filtered recording (m), the
  signal the tolerance is checked on and the via points are taken from;
* ``x_m, y_m``: the trajectory regenerated through the via points (m);
* ``error_recorded_m``, ``error_filtered_m``: the distance (m) of the
  regenerated trajectory to the recording as given and to the filtered one.

In the sagittal plane ``z`` replaces ``y`` in the column names. A recording
whose sample times are not uniform is resampled to a uniform rate before it is
filtered; a row at an instant where the recording has no sample of its own
then has ``nan`` in the ``*_recorded_m`` and ``error_recorded_m`` columns (the
JSON output lists the recording's own samples and the regenerated positions at
their times).
"""

from __future__ import annotations

import numpy as np

__all__ = ["EXTRACTION_CSV_COLUMNS", "extraction_csv_columns", "extraction_csv_text"]


def extraction_csv_columns(plane: str = "horizontal") -> tuple[str, ...]:
    """The column names of :func:`extraction_csv_text` (``z`` for ``y`` in the sagittal plane)."""
    s = "z" if plane == "sagittal" else "y"
    return (
        "t_s",
        "x_recorded_m",
        f"{s}_recorded_m",
        "x_filtered_m",
        f"{s}_filtered_m",
        "x_m",
        f"{s}_m",
        "error_recorded_m",
        "error_filtered_m",
    )


#: The columns in the horizontal plane.
EXTRACTION_CSV_COLUMNS = extraction_csv_columns("horizontal")


def extraction_csv_text(ex) -> str:
    """The CSV document of an :class:`armtraj.analysis.extract.ExtractionResult`.

    Parameters
    ----------
    ex : ExtractionResult
        Uses ``t`` (n,) in s, ``filtered``, ``hand`` and ``recorded_on_grid`` (n, 2) in m,
        and the plane of ``result``.
    """
    t = np.asarray(ex.t, dtype=float)
    filtered = np.asarray(ex.filtered, dtype=float)
    hand = np.asarray(ex.hand, dtype=float)
    recorded = np.asarray(ex.recorded_on_grid, dtype=float)
    err_f = np.linalg.norm(filtered - hand, axis=-1)
    err_r = np.linalg.norm(recorded - hand, axis=-1)
    lines = [",".join(extraction_csv_columns(getattr(ex.result, "plane", "horizontal")))]
    for k in range(len(t)):
        lines.append(",".join(repr(float(v)) for v in (t[k], *recorded[k], *filtered[k], *hand[k], err_r[k], err_f[k])))
    return "\n".join(lines) + "\n"
