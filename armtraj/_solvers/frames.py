"""The pandas bridge, plain dicts and compact reprs of armtraj's result objects.

Every result class delegates here: :class:`~armtraj.SolveResult`,
:class:`~armtraj.ViaResult`, the batch result of :func:`armtraj.solve_many`, and
the results of :mod:`armtraj.analysis` (extraction, comparison, handwriting).
The functions read a result's documented attributes only (never dataclass
internals), so they work whether an attribute is a stored field or a computed
property. This module imports no other module of :mod:`armtraj._solvers`, so
that every result class may use it.

Conventions (docs/dataframes.md):

* **tidy frames**: one row per sample (or per movement, via point, set, ...),
  one column per quantity, SI units in the column names (``t_s``,
  ``shoulder_rad``, ``vx_m_s``, ``shoulder_torque_N_m``; ASCII, ``_s2`` for
  per second squared);
* the hand coordinates are named after the plane's axes: ``x``, ``y`` in the
  horizontal plane, ``x``, ``z`` (height) in the sagittal plane
  (docs/conventions.md);
* ``df.attrs`` holds what is one number per result (criterion, cost and its
  units, status, K, T, the armtraj version) and ``attrs["units"]`` the unit
  of every column;
* dicts (``to_dict``) hold only plain Python types (``float``, ``int``,
  ``bool``, ``str``, ``None``, lists and dicts), so :func:`json.dumps` and
  pandas accept them.
"""

from __future__ import annotations

import enum
import html
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from armtraj._errors import InputError
from armtraj._model.criteria import COST_UNITS
from armtraj._model.kinematics import hand_derivatives
from armtraj._version import __version__

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "ORIENTS",
    "axis_names",
    "plain",
    "check_orient",
    "frame_dict",
    "solve_frame",
    "via_frame",
    "via_points_frame",
    "segments_frame",
    "batch_frame",
    "batch_samples_frame",
    "extraction_frame",
    "extraction_via_frame",
    "extraction_rows",
    "records_frame",
    "movements_frame",
    "handwriting_frame",
    "solve_repr",
    "via_repr",
    "batch_repr",
    "extraction_repr",
    "movement_repr",
    "analysis_repr",
    "handwriting_repr",
    "html_table",
    "solve_html",
    "batch_html",
]

#: The ``orient`` values of the ``to_dict`` methods: the JSON document, or a table as pandas writes it.
ORIENTS = ("document", "list", "records")


# -- plain values ---------------------------------------------------------------------------


def plain(obj: Any) -> Any:
    """``obj`` with every value a plain Python type (for :func:`json.dumps` and pandas).

    NumPy arrays and scalars become lists, ``float``, ``int`` and ``bool``; tuples become
    lists; enumerations (such as the status) their value; mapping keys ``str``. Non-finite
    floats stay ``float`` (``nan``, ``inf``): the JSON writers of :mod:`armtraj.io` turn
    them into ``null``.
    """
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist() if obj.dtype.kind in "fiub" else plain(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, enum.Enum):
        return plain(obj.value)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if isinstance(obj, str):
        return str(obj)
    if obj is None:
        return None
    if hasattr(obj, "to_dict"):
        return plain(obj.to_dict())
    raise TypeError(f"cannot convert {type(obj).__name__} to a plain value")


def check_orient(orient: Any) -> str:
    """``orient`` of a ``to_dict`` method, checked."""
    if orient not in ORIENTS:
        raise InputError(f"orient: expected one of {', '.join(ORIENTS)}, got {orient!r}")
    return orient


def _column_list(s: pd.Series) -> list:
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    if str(s.dtype) == "Int64":  # nullable integers: missing values become None
        return [None if v is pd.NA else int(v) for v in s.tolist()]
    vals = s.tolist()  # plain Python numbers for numeric columns
    return vals if s.dtype.kind in "fiub" else [plain(v) for v in vals]


def frame_dict(df: pd.DataFrame, orient: str) -> Any:
    """A frame as plain ``{column: list}`` (``orient="list"``) or ``[{column: value}]`` (``"records"``).

    Built from each column's ``tolist`` (plain Python numbers, fast for millions of rows);
    missing integers (``pd.NA``) become None.
    """
    cols = {str(c): _column_list(df[c]) for c in df.columns}
    if orient == "list":
        return cols
    names = list(cols)
    return [dict(zip(names, row, strict=True)) for row in zip(*cols.values(), strict=True)]


def axis_names(plane: str) -> tuple[str, str]:
    """The names of the two hand coordinates in ``plane``: (x, y), or (x, z) in the sagittal plane."""
    return ("x", "z") if plane == "sagittal" else ("x", "y")


def _g(x: Any, digits: int = 4) -> str:
    """A number for a repr: ``digits`` significant digits, or ``None``/``nan`` as they are."""
    if x is None:
        return "None"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return f"{v:.{digits}g}"


def _K(r) -> int | None:
    K = getattr(r, "basis_size", None)
    return None if K is None else int(K)


# -- one movement ---------------------------------------------------------------------------


def _sample_columns(r) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The tidy per-sample columns of a SolveResult-like object and their units."""
    a, b = axis_names(r.plane)
    t = np.asarray(r.t, float)
    theta = np.asarray(r.theta, float)
    hand = np.asarray(r.hand, float)
    cols: dict[str, np.ndarray] = {"t_s": t, "shoulder_rad": theta[:, 0], "elbow_rad": theta[:, 1]}
    traj = getattr(r, "trajectory", None)
    q = hd = rate = None
    if traj is not None:
        q = traj.derivatives(t, 2)
        hd = traj.hand_derivatives(t, 2)
        # the torque rate with the B the result's torques used (after the Gomi–Osu fixed point)
        rate = traj.torque_rate(t, B=np.asarray(r.viscosity, float))
        cols.update(
            {
                "shoulder_vel_rad_s": q[1][:, 0],
                "elbow_vel_rad_s": q[1][:, 1],
                "shoulder_acc_rad_s2": q[2][:, 0],
                "elbow_acc_rad_s2": q[2][:, 1],
            }
        )
    cols.update({f"{a}_m": hand[:, 0], f"{b}_m": hand[:, 1]})
    if hd is not None:
        cols.update(
            {f"v{a}_m_s": hd[1][:, 0], f"v{b}_m_s": hd[1][:, 1], f"a{a}_m_s2": hd[2][:, 0], f"a{b}_m_s2": hd[2][:, 1]}
        )
    torque = np.asarray(r.torque, float)
    cols.update(
        {"speed_m_s": np.asarray(r.speed, float), "shoulder_torque_N_m": torque[:, 0], "elbow_torque_N_m": torque[:, 1]}
    )
    if rate is not None:
        cols.update({"shoulder_torque_rate_N_m_s": rate[:, 0], "elbow_torque_rate_N_m_s": rate[:, 1]})
    return cols, {c: _unit_of(c) for c in cols}


# longest first: "_N_m_s" before "_m_s", "_rad_s2" before "_rad_s"
_SUFFIX_UNITS = (
    ("_rad_s2", "rad/s^2"),
    ("_rad_s", "rad/s"),
    ("_rad", "rad"),
    ("_N_m_s", "N*m/s"),
    ("_N_m", "N*m"),
    ("_m_s2", "m/s^2"),
    ("_m_s", "m/s"),
    ("_m2", "m^2"),
    ("_m", "m"),
    ("_ms", "ms"),
    ("_s", "s"),
)


def _unit_of(column: str) -> str:
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return unit
    return ""


def _result_attrs(r) -> dict[str, Any]:
    """One-number-per-result facts of a SolveResult-like object, for ``df.attrs``."""
    crit = r.criterion
    return plain(
        {
            "criterion": crit,
            "plane": r.plane,
            "duration_s": float(r.duration),
            "cost": float(r.cost),
            "cost_units": COST_UNITS.get(crit, ""),
            "status": r.status,
            "converged": bool(r.converged),
            "K": _K(r),
            "method": getattr(r, "method", None),
            "iterations": getattr(r, "iterations", None),
            "viscosity_N_m_s_rad": np.asarray(r.viscosity, float),
            "within_joint_limits": getattr(r, "within_joint_limits", None),
            "armtraj_version": __version__,
        }
    )


def solve_frame(r) -> pd.DataFrame:
    """One row per sample of a :class:`~armtraj.SolveResult` (see :meth:`SolveResult.to_dataframe`)."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    cols, units = _sample_columns(r)
    df = pd.DataFrame(cols)
    df.attrs = _result_attrs(r) | {"units": units}
    return df


def _segment_of(r, t: np.ndarray) -> np.ndarray:
    """Segment index (0 before the first via point) of each time; a via time ends its segment."""
    knots = np.concatenate([[0.0], np.asarray(r.via_times, float), [float(r.duration)]])
    return np.clip(np.searchsorted(knots, t, side="left") - 1, 0, len(knots) - 2)


def via_frame(r) -> pd.DataFrame:
    """One row per sample of a :class:`~armtraj.ViaResult`: :func:`solve_frame` plus ``segment``."""
    df = solve_frame(r)
    df.insert(1, "segment", _segment_of(r, df["t_s"].to_numpy()))
    df.attrs["units"] = {"segment": "", **df.attrs["units"]}
    df.attrs.update(
        plain(
            {
                "via_times_s": np.asarray(r.via_times, float),
                "times_method": r.times_method,
                "time_iterations": r.time_iterations,
                "time_converged": r.time_converged,
                "solve_status": getattr(r, "solve_status", ""),
            }
        )
    )
    return df


def via_points_frame(r) -> pd.DataFrame:
    """One row per via point of a :class:`~armtraj.ViaResult`: time, hand, posture, initial time."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    a, b = axis_names(r.plane)
    vt = np.asarray(r.via_times, float).reshape(-1)
    n = len(vt)
    hand = np.asarray(r.via_hand, float).reshape(n, 2)
    ang = np.asarray(r.via_angles, float).reshape(n, 2)
    init = getattr(r, "initial_times", None)
    init = np.full(n, np.nan) if init is None else np.asarray(init, float).reshape(n)
    df = pd.DataFrame(
        {
            "via": np.arange(1, n + 1),
            "t_s": vt,
            f"{a}_m": hand[:, 0],
            f"{b}_m": hand[:, 1],
            "shoulder_rad": ang[:, 0],
            "elbow_rad": ang[:, 1],
            "initial_t_s": init,
        }
    )
    df.attrs = _result_attrs(r) | {"units": {c: _unit_of(c) for c in df.columns if c != "via"} | {"via": ""}}
    return df


def segments_frame(r) -> pd.DataFrame:
    """One row per segment of a :class:`~armtraj.ViaResult`: times, cost, and ∂C*/∂tᵢ."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    knots = np.concatenate([[0.0], np.asarray(r.via_times, float).reshape(-1), [float(r.duration)]])
    n = len(knots) - 1
    costs = np.asarray(r.segment_costs, float).reshape(n)
    grad = getattr(r, "duration_gradient", None)
    grad = np.full(n, np.nan) if grad is None else np.asarray(grad, float).reshape(n)
    df = pd.DataFrame(
        {
            "segment": np.arange(n),
            "t_start_s": knots[:-1],
            "t_end_s": knots[1:],
            "duration_s": np.diff(knots),
            "cost": costs,
            "duration_gradient": grad,
        }
    )
    cu = COST_UNITS.get(r.criterion, "")
    df.attrs = _result_attrs(r) | {
        "units": {
            "segment": "",
            "t_start_s": "s",
            "t_end_s": "s",
            "duration_s": "s",
            "cost": cu,
            "duration_gradient": f"({cu})/s",
        }
    }
    return df


# -- batches ----------------------------------------------------------------------------------


def batch_frame(results) -> pd.DataFrame:
    """One row per movement of a batch (see :meth:`BatchResult.to_dataframe`)."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    rows = []
    plane = results[0].plane if len(results) else "horizontal"
    a, b = axis_names(plane)
    for k, r in enumerate(results):
        th, hd = _ends(r)
        rows.append(
            {
                "movement": k,
                "criterion": r.criterion,
                "plane": r.plane,
                "duration_s": float(r.duration),
                "start_shoulder_rad": th[0, 0],
                "start_elbow_rad": th[0, 1],
                "end_shoulder_rad": th[-1, 0],
                "end_elbow_rad": th[-1, 1],
                f"start_{a}_m": hd[0, 0],
                f"start_{b}_m": hd[0, 1],
                f"end_{a}_m": hd[-1, 0],
                f"end_{b}_m": hd[-1, 1],
                "cost": float(r.cost),
                "status": str(plain(r.status)),
                "converged": bool(r.converged),
                "K": _K(r),
                "iterations": plain(getattr(r, "iterations", None)),
                "viscosity_iterations": plain(getattr(r, "viscosity_iterations", None)),
                "within_joint_limits": plain(getattr(r, "within_joint_limits", None)),
                "solve_time_s": plain(getattr(r, "solve_time_s", None)),
            }
        )
    columns = [
        "movement",
        "criterion",
        "plane",
        "duration_s",
        "start_shoulder_rad",
        "start_elbow_rad",
        "end_shoulder_rad",
        "end_elbow_rad",
        f"start_{a}_m",
        f"start_{b}_m",
        f"end_{a}_m",
        f"end_{b}_m",
        "cost",
        "status",
        "converged",
        "K",
        "iterations",
        "viscosity_iterations",
        "within_joint_limits",
        "solve_time_s",
    ]
    df = pd.DataFrame(rows, columns=columns)
    # K is None for closed forms: a nullable integer column instead of floats with NaN
    df["K"] = pd.array([r["K"] for r in rows], dtype="Int64")
    crits = sorted({r.criterion for r in results})
    units = {c: _unit_of(c) for c in columns}
    units.update(
        {
            "movement": "",
            "criterion": "",
            "plane": "",
            "status": "",
            "converged": "",
            "K": "",
            "iterations": "",
            "viscosity_iterations": "",
            "within_joint_limits": "",
            "cost": COST_UNITS.get(crits[0], "") if len(crits) == 1 else "units of each row's criterion",
        }
    )
    df.attrs = {
        "criterion": crits[0] if len(crits) == 1 else crits,
        "plane": plane,
        "n_movements": len(results),
        "units": units,
        "armtraj_version": __version__,
    }
    return df


def _ends(r) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (rad) and hand (m) at t = 0 and T of a result, shapes (2, 2): from its
    trajectory when it has one (the samples of a batch are made only when read, and a table
    of the movements needs only their ends), else its first and last samples."""
    traj = getattr(r, "trajectory", None)
    if traj is None:
        return np.asarray(r.theta, float)[[0, -1]], np.asarray(r.hand, float)[[0, -1]]
    th = traj.theta([0.0, traj.duration])
    return th, hand_derivatives(traj.arm, th, plane=traj.plane)[0]


def batch_samples_frame(results) -> pd.DataFrame:
    """Every movement's samples (:func:`solve_frame`) in one long frame, with a ``movement`` column first."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    if not len(results):
        return pd.DataFrame({"movement": pd.Series([], dtype=int)})
    parts = []
    for k, r in enumerate(results):
        f = solve_frame(r)
        f.insert(0, "movement", k)
        parts.append(f)
    units = {"movement": "", **parts[0].attrs["units"]}
    for f in parts:
        f.attrs = {}
    df = pd.concat(parts, ignore_index=True)
    crits = sorted({r.criterion for r in results})
    df.attrs = {
        "criterion": crits[0] if len(crits) == 1 else crits,
        "plane": results[0].plane,
        "n_movements": len(results),
        "units": units,
        "armtraj_version": __version__,
    }
    return df


# -- analysis results ---------------------------------------------------------------------------


def _extraction_plane(e) -> str:
    return getattr(e, "plane", None) or getattr(getattr(e, "result", None), "plane", "horizontal")


def extraction_frame(e) -> pd.DataFrame:
    """One row per sample of an extraction: recording as given and filtered, regenerated hand, distances
    (the columns of ``armtraj extract --csv``)."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    plane = _extraction_plane(e)
    a, b = axis_names(plane)
    filt, hand = np.asarray(e.filtered, float), np.asarray(e.hand, float)
    rec = np.asarray(e.recorded_on_grid, float)
    df = pd.DataFrame(
        {
            "t_s": np.asarray(e.t, float),
            f"{a}_recorded_m": rec[:, 0],
            f"{b}_recorded_m": rec[:, 1],
            f"{a}_filtered_m": filt[:, 0],
            f"{b}_filtered_m": filt[:, 1],
            f"{a}_m": hand[:, 0],
            f"{b}_m": hand[:, 1],
            "error_recorded_m": np.linalg.norm(rec - hand, axis=-1),
            "error_filtered_m": np.linalg.norm(filt - hand, axis=-1),
        }
    )
    df.attrs = _extraction_attrs(e, plane) | {"units": {c: _unit_of(c) for c in df.columns}}
    return df


def _extraction_attrs(e, plane) -> dict:
    r = getattr(e, "result", None)
    return plain(
        {
            "criterion": e.criterion,
            "plane": plane,
            "count": e.count,
            "cost": None if r is None else float(r.cost),
            "cost_units": COST_UNITS.get(e.criterion, ""),
            "max_error_m": e.max_error,
            "rms_error_m": e.rms_error,
            "tolerance_m": e.tolerance,
            "metric": e.metric,
            "within_tolerance": e.within_tolerance,
            "solves": e.solves,
            "armtraj_version": __version__,
        }
    )


def extraction_via_frame(e) -> pd.DataFrame:
    """One row per extracted via point: number, sample index, time, position."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    plane = _extraction_plane(e)
    a, b = axis_names(plane)
    vt = np.asarray(e.via_times, float).reshape(-1)
    p = np.asarray(e.via, float).reshape(len(vt), 2)
    df = pd.DataFrame(
        {
            "via": np.arange(1, len(vt) + 1),
            "index": np.asarray(e.via_index, int).reshape(len(vt)),
            "t_s": vt,
            f"{a}_m": p[:, 0],
            f"{b}_m": p[:, 1],
        }
    )
    df.attrs = _extraction_attrs(e, plane) | {
        "units": {"via": "", "index": "", "t_s": "s", f"{a}_m": "m", f"{b}_m": "m"}
    }
    return df


def records_frame(rows, columns, attrs: dict | None = None, units: dict | None = None) -> pd.DataFrame:
    """A frame of dict rows with the given column order (a table such as ``movements.csv``)."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    df = pd.DataFrame([{c: plain(r.get(c)) for c in columns} for r in rows], columns=list(columns))
    df.attrs = dict(attrs or {}) | {
        "units": dict(units) if units is not None else {c: _unit_of(c) for c in columns},
        "armtraj_version": __version__,
    }
    return df


def movements_frame(rows, columns, plane: str, mse_units: Mapping[str, str]) -> pd.DataFrame:
    """``movements.csv`` of ``armtraj compare`` as a frame (rows with horizontal names, renamed to ``z``
    in the sagittal plane); ``mse_units``: the units of the four MSE measures by measure."""
    if plane == "sagittal":
        rows = [{k.replace("_y_m", "_z_m"): v for k, v in r.items()} for r in rows]
    units = {c: _unit_of(c) for c in columns}
    units.update(
        {
            "wd_measured_m2": "m^2",
            "wd_predicted_m2": "m^2",
            "peak_speed_measured_m_per_s": "m/s",
            "peak_speed_predicted_m_per_s": "m/s",
            "mse_position_m2": mse_units["position"],
            "mse_velocity_m2_per_s2": mse_units["velocity"],
            "mse_acceleration_m2_per_s4": mse_units["acceleration"],
            "mse_torque_N2m2": mse_units["torque"],
            "cost": "units of the row's criterion (m^2/s^5, rad^2/s^5 or N^2*m^2/s)",
        }
    )
    return records_frame(rows, columns, {"plane": plane}, units)


def handwriting_frame(h) -> pd.DataFrame:
    """One row per random via-time set of the handwriting experiment (see ``HandwritingResult.to_dataframe``)."""
    import pandas as pd  # imported when a frame is asked for: it adds 0.2 s to `import armtraj`

    rt, ot = np.atleast_2d(np.asarray(h.random_times, float)), np.atleast_2d(np.asarray(h.optimized_times, float))
    n_sets = len(np.asarray(h.errors_b).reshape(-1))
    cols: dict[str, Any] = {
        "set": np.arange(n_sets),
        "err_b_m": np.asarray(h.errors_b, float).reshape(n_sets),
        "err_c_m": np.asarray(h.errors_c, float).reshape(n_sets),
        "converged_b": np.asarray(h.converged_b, bool).reshape(n_sets),
    }
    for i in range(rt.shape[1] if rt.size else 0):
        cols[f"random_t{i + 1}_s"] = rt[:, i]
    for i in range(ot.shape[1] if ot.size else 0):
        cols[f"optimized_t{i + 1}_s"] = ot[:, i]
    hist = list(getattr(h, "cost_histories", []) or [])
    cols["final_cost"] = (
        [float(c[-1]) if len(c) else math.nan for c in hist] if len(hist) == n_sets else np.full(n_sets, np.nan)
    )
    df = pd.DataFrame(cols)
    crit = (getattr(h, "settings", {}) or {}).get("criterion", "")
    units = {c: _unit_of(c) for c in df.columns}
    units.update({"set": "", "converged_b": "", "final_cost": COST_UNITS.get(crit, "")})
    df.attrs = plain(
        {
            "name": h.name,
            "criterion": crit,
            "err_a_m": h.err_a,
            "err_b_m": h.err_b,
            "err_c_m": h.err_c,
            "via_count": h.via_count,
            "via_times_extracted_s": np.asarray(h.via_times_extracted, float),
            "duration_s": float(np.asarray(h.t)[-1]),
            "units": units,
            "armtraj_version": __version__,
        }
    )
    return df


# -- reprs --------------------------------------------------------------------------------------


def _status_text(r) -> str:
    return str(plain(r.status))


def _solve_head(r, name: str) -> str:
    cu = COST_UNITS.get(r.criterion, "")
    K = _K(r)
    parts = [_status_text(r), f"cost = {_g(r.cost)} {cu}"]
    if K is not None:
        parts.append(f"K = {K}")
    n = len(np.asarray(r.t).reshape(-1))
    parts.append(f"{n} samples")
    if getattr(r, "within_joint_limits", True) is False:
        parts.append("elbow leaves (0, pi)")
    return f"<{name} {r.criterion}, {r.plane}, T = {_g(r.duration)} s: " + ", ".join(parts)


def solve_repr(r) -> str:
    """One line: criterion, plane, T, status, cost with units, K, samples."""
    return _solve_head(r, type(r).__name__) + ">"


def via_repr(r) -> str:
    """Two lines: :func:`solve_repr`'s, then the via points and the via-time optimization."""
    vt = np.asarray(r.via_times, float).reshape(-1)
    n = len(vt)
    shown = ", ".join(_g(t, 3) for t in vt[:6]) + (", ..." if n > 6 else "")
    line2 = f"  {n} via point{'s' if n != 1 else ''} at t = {shown} s; times {r.times_method}"
    if r.times_method != "given":
        line2 += f": {r.time_iterations} iterations, {'converged' if r.time_converged else 'not converged'}"
    return _solve_head(r, type(r).__name__) + "\n" + line2 + ">"


def _range(values, unit: str) -> str:
    v = np.asarray([x for x in values if x is not None], float)
    v = v[np.isfinite(v)]
    if not v.size:
        return "none"
    lo, hi = float(v.min()), float(v.max())
    return f"{_g(lo)} {unit}".rstrip() if lo == hi else f"{_g(lo)} to {_g(hi)} {unit}".rstrip()


def batch_repr(results, name: str = "BatchResult") -> str:
    """One or two lines: movements, plane, how many converged (and why not), the ranges of cost, T and K."""
    n = len(results)
    if n == 0:
        return f"<{name}: 0 movements>"
    crits = sorted({r.criterion for r in results})
    planes = sorted({r.plane for r in results})
    ok = sum(bool(r.converged) for r in results)
    bad: dict[str, int] = {}
    for r in results:
        if not r.converged:
            s = str(plain(r.status))
            bad[s] = bad.get(s, 0) + 1
    verdict = f"{ok} converged" + "".join(f", {c} {s}" for s, c in sorted(bad.items())[:3])
    if len(bad) > 3:
        verdict += ", ..."
    cu = COST_UNITS.get(crits[0], "") if len(crits) == 1 else ""
    Ks = [_K(r) for r in results]
    line1 = f"<{name}: {n} {'/'.join(crits)} movement{'s' if n != 1 else ''}, {'/'.join(planes)}: {verdict}"
    line2 = f"  cost {_range([r.cost for r in results], cu)}; T {_range([r.duration for r in results], 's')}" + (
        "" if all(K is None for K in Ks) else f"; K {_range(Ks, '')}"
    )
    return line1 + "\n" + line2 + ">"


def extraction_repr(e) -> str:
    """Two lines: criterion, via points and their times; errors against the tolerance, solves."""
    vt = np.asarray(e.via_times, float).reshape(-1)
    shown = ", ".join(_g(t, 3) for t in vt[:6]) + (", ..." if len(vt) > 6 else "")
    at = f" at t = {shown} s" if len(vt) else ""
    verdict = "within" if e.within_tolerance else "NOT within"
    return (
        f"<{type(e).__name__} {e.criterion}: {e.count} via point{'s' if e.count != 1 else ''}{at}\n"
        f"  max error {_g(e.max_error)} m, rms {_g(e.rms_error)} m, {verdict} tolerance {_g(e.tolerance)} m "
        f"({e.metric}); {e.solves} solves>"
    )


def movement_repr(m) -> str:
    """One line: subject, trial, plane, T, whole deviation, criteria and their position MSEs."""
    preds = getattr(m, "predictions", {}) or {}
    mses = ", ".join(f"{c} {_g(p.get('mse_position'), 3)}" for c, p in list(preds.items())[:4])
    return (
        f"<{type(m).__name__} {m.subject}/{m.trial}, {m.plane}, T = {_g(m.duration_s)} s: "
        f"wd {_g(m.wd_measured, 3)} m^2; mse_position (m^2) {mses or 'none'}>"
    )


def analysis_repr(a) -> str:
    """One line: movements analysed and skipped, plane, criteria."""
    o = a.options
    return (
        f"<{type(a).__name__}: {len(a.movements)} of {a.n_movements} movements analysed, "
        f"{len(a.skipped)} skipped; {o.plane}; criteria {' '.join(o.criteria)}>"
    )


def extraction_rows(e) -> list[tuple[str, Any]]:
    """(name, value) rows of an extraction for :func:`html_table`."""
    r = getattr(e, "result", None)
    return [
        ("criterion", e.criterion),
        ("via points", e.count),
        ("via times", ", ".join(_g(t) for t in np.asarray(e.via_times, float).reshape(-1)) + " s"),
        ("max error", f"{_g(e.max_error)} m"),
        ("rms error", f"{_g(e.rms_error)} m"),
        ("tolerance", f"{_g(e.tolerance)} m ({e.metric})"),
        ("within tolerance", bool(e.within_tolerance)),
        ("cost", "" if r is None else f"{_g(r.cost, 6)} {COST_UNITS.get(e.criterion, '')}"),
        ("solves", e.solves),
    ]


def handwriting_repr(h) -> str:
    """Two lines: name, via points, sets; the three errors."""
    n_sets = len(np.asarray(h.errors_b).reshape(-1))
    return (
        f"<{type(h).__name__} {h.name}: {h.via_count} via points, {n_sets} random sets, "
        f"T = {_g(float(np.asarray(h.t)[-1]))} s\n"
        f"  mean errors (m): a {_g(h.err_a, 3)}, b {_g(h.err_b, 3)}, c {_g(h.err_c, 3)}>"
    )


# -- HTML (Jupyter) -----------------------------------------------------------------------------


def html_table(title: str, rows) -> str:
    """A small two-column HTML table: a caption and one ``(name, value)`` row per item."""
    body = "".join(
        f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
        f"<td style='text-align:left'>{html.escape(str(v))}</td></tr>"
        for k, v in rows
    )
    return f"<table><caption>{html.escape(title)}</caption>{body}</table>"


def solve_html(r) -> str:
    """:func:`html_table` of a SolveResult or ViaResult."""
    rows = [
        ("criterion", r.criterion),
        ("plane", r.plane),
        ("T", f"{_g(r.duration)} s"),
        ("status", str(plain(r.status))),
        ("cost", f"{_g(r.cost, 6)} {COST_UNITS.get(r.criterion, '')}"),
        ("K", _K(r)),
        ("samples", len(np.asarray(r.t).reshape(-1))),
    ]
    if hasattr(r, "via_times"):
        rows += [
            ("via times", ", ".join(_g(t) for t in np.asarray(r.via_times, float).reshape(-1)) + " s"),
            ("times", r.times_method),
        ]
    return html_table(type(r).__name__, rows)


def batch_html(results, name: str = "BatchResult") -> str:
    """:func:`html_table` of a batch."""
    n = len(results)
    crits = sorted({r.criterion for r in results})
    cu = COST_UNITS.get(crits[0], "") if len(crits) == 1 else ""
    rows = [("movements", n), ("criterion", "/".join(crits)), ("converged", sum(bool(r.converged) for r in results))]
    if n:
        rows += [("cost", _range([r.cost for r in results], cu)), ("T", _range([r.duration for r in results], "s"))]
    return html_table(name, rows)
