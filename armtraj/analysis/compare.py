r"""Which criterion explains measured movements: whole deviations, MSEs, Tables 3–4 of Wada et al. 2001.

Pure numerics: every function returns values or result objects and prints
nothing. The pipeline (docs/compare.md):

1. each measured movement (:class:`armtraj.analysis.recordings.Recording`) is re-framed
   to the subject's shoulder-centred arm frame, resampled, low-passed with zero
   lag, differentiated and segmented by the 5 % rule
   (:func:`armtraj.analysis.recordings.segment`);
2. each criterion predicts the rest-to-rest movement with the same start
   (hand at onset), end (hand at offset), duration and plane, on the subject's
   arm (CTC with the Gomi–Osu viscosity): TC and CTC for all movements of a
   subject together (:func:`armtraj.solve_many`, the default cost certificate),
   the closed forms HJ and AJ one by one (:func:`armtraj.solve`);
3. per movement and criterion: the whole deviation of measured and predicted
   paths (:func:`whole_deviation`), the mean squared errors of hand position,
   velocity, acceleration and joint torque on a common normalized time grid,
   and peak speeds with their times;
4. per subject (and the run's plane): Table 3 (:func:`table3`: predicted
   against measured whole deviation, ``scipy.stats.pearsonr`` and
   ``scipy.stats.linregress``) and Table 4 (:func:`table4`:
   ``scipy.stats.ttest_rel`` on the MSEs of every pair of criteria, Bonferroni
   corrected).

Torques, measured and predicted alike, are the link torques of Eq. (7) with
B = 0 (gravity included in the sagittal plane): the measured movement has no
known viscosity, and comparing the same quantity for every criterion keeps the
torque MSE a property of the kinematics.
"""

from __future__ import annotations

import csv
import io as _stdio
import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from armtraj._errors import ArmtrajError, InputError
from armtraj._model.arm import Arm
from armtraj._model.dynamics import inverse_dynamics
from armtraj._model.kinematics import check_plane, joint_derivatives
from armtraj._parallel import check_workers, map_chunks, pool_size, resolve_workers
from armtraj._solvers import frames
from armtraj._solvers.batch import solve_many
from armtraj._solvers.point_to_point import solve
from armtraj._model.criteria import canonical_criterion, solved_by_euler_poisson
from armtraj.analysis.recordings import (
    REASON_CATEGORIES,
    MovementError,
    PostureWarning,
    Recording,
    Repair,
    RepairPolicy,
    Segment,
    Skipped,
    SubjectArm,
    check_postures,
    segment,
    subject_arm,
)
from armtraj._validate import shown

__all__ = [
    "CRITERIA",
    "MEASURES",
    "MSE_UNITS",
    "CompareOptions",
    "MovementResult",
    "Analysis",
    "whole_deviation",
    "analyse_movement",
    "analyse",
    "table3",
    "table4",
    "summary",
    "movements_csv_text",
    "table3_csv_text",
    "table4_csv_text",
    "synthetic_movements",
]

#: Criterion labels of the tables (accepted by :func:`armtraj.solve`).
CRITERIA = ("HJ", "AJ", "TC", "CTC")

#: The four MSE measures of Table 4.
MEASURES = ("position", "velocity", "acceleration", "torque")

#: Units of the MSEs (mean over the grid of the squared Euclidean norm of the difference).
MSE_UNITS = {"position": "m^2", "velocity": "m^2/s^2", "acceleration": "m^2/s^4", "torque": "N^2*m^2"}

_LABEL = {"hand-jerk": "HJ", "angle-jerk": "AJ", "torque-change": "TC", "commanded-torque-change": "CTC"}


def criterion_label(criterion: str) -> str:
    """``HJ``, ``AJ``, ``TC`` or ``CTC`` for any accepted spelling of a criterion."""
    return _LABEL[canonical_criterion(criterion)]


@dataclass(frozen=True)
class CompareOptions:
    """Settings of the comparison (all SI).

    Attributes
    ----------
    plane : str
        ``horizontal`` or ``sagittal``: the plane of every movement of the run.
    criteria : tuple of str
        Labels (``HJ AJ TC CTC`` or any spelling :func:`armtraj.solve` accepts).
    cutoff_hz, filter_order : float, int
        Zero-lag Butterworth low-pass (:func:`armtraj.analysis.recordings.lowpass`).
    onset_fraction : float
        The 5 % rule (docs/conventions.md).
    grid_points : int
        Points of the common normalized time grid s = t/T in [0, 1], ends included.
    min_samples : int
        Fewest samples a recording may have.
    alpha : float
        Significance level of Table 4 (after the Bonferroni correction).
    missing_arm : str
        ``default``: a subject without arm lengths gets the default arm
        (reported in :attr:`MovementResult.default_arm` and the summary);
        ``skip``: its movements are skipped with that reason.
    boundary : str
        ``rest`` (default; docs/conventions.md and the paper): predictions are rest to
        rest between the hand at onset and at offset. ``measured``: they start
        and end with the measured joint velocities and accelerations at onset
        and offset (``start_state``/``end_state`` of :func:`armtraj.solve`),
        which removes the error the 5 % truncation puts into the velocity,
        acceleration and torque MSEs of every criterion.
    repair : RepairPolicy
        Limits of the timestamp and missing-sample repair (docs/conventions.md,
        "Input formats and repair policy").
    """

    plane: str = "horizontal"
    criteria: tuple = CRITERIA
    cutoff_hz: float = 10.0
    filter_order: int = 4
    onset_fraction: float = 0.05
    grid_points: int = 101
    min_samples: int = 20
    alpha: float = 0.05
    missing_arm: str = "default"
    boundary: str = "rest"
    repair: RepairPolicy = field(default_factory=RepairPolicy)

    def __post_init__(self):
        object.__setattr__(self, "plane", check_plane(self.plane))
        labels = tuple(criterion_label(c) for c in self.criteria)
        if len(labels) < 1 or len(set(labels)) != len(labels):
            raise InputError(
                f"criteria: expected distinct criteria among {', '.join(CRITERIA)}, got {list(self.criteria)!r}"
            )
        object.__setattr__(self, "criteria", labels)
        for name in ("cutoff_hz", "onset_fraction", "alpha"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name}: expected a positive number, got {shown(v)}")
        for name in ("onset_fraction", "alpha"):
            if not getattr(self, name) < 1:
                raise InputError(f"{name}: expected a number in (0, 1), got {shown(getattr(self, name))}")
        if int(self.grid_points) != self.grid_points or self.grid_points < 3:
            raise InputError(f"grid_points: expected an integer >= 3, got {shown(self.grid_points)}")
        if int(self.filter_order) != self.filter_order or not 1 <= self.filter_order <= 10:
            raise InputError(f"filter_order: expected an integer from 1 to 10, got {shown(self.filter_order)}")
        if self.missing_arm not in ("default", "skip"):
            raise InputError(f"missing_arm: expected default or skip, got {self.missing_arm!r}")
        if self.boundary not in ("rest", "measured"):
            raise InputError(f"boundary: expected rest or measured, got {self.boundary!r}")
        if not isinstance(self.repair, RepairPolicy):
            raise InputError(f"repair: expected a RepairPolicy, got {type(self.repair).__name__}")

    def to_dict(self) -> dict:
        return {
            "plane": self.plane,
            "criteria": list(self.criteria),
            "cutoff_hz": self.cutoff_hz,
            "filter_order": self.filter_order,
            "onset_fraction": self.onset_fraction,
            "grid_points": self.grid_points,
            "min_samples": self.min_samples,
            "alpha": self.alpha,
            "missing_arm": self.missing_arm,
            "boundary": self.boundary,
            "repair_policy": self.repair.to_dict(),
        }


# -- whole deviation ------------------------------------------------------------------------


def whole_deviation(path) -> float:
    r"""Signed area (m²) between the straight segment start→end and a hand path.

    With ``d`` the unit vector from the first to the last point and
    ``n = (d_y, -d_x)`` (its right), each point has the coordinates
    ``u = (p - p_0)·d`` along the chord and ``w = (p - p_0)·n`` across it; the
    whole deviation is :math:`\int w\,du` along the path (trapezoid rule on
    the given points), which is the area enclosed by the path and the chord,
    positive where the path lies to the right of the start→end direction
    (docs/conventions.md). A path that crosses the chord counts the areas on
    either side with their signs (the net area).

    Parameters
    ----------
    path : array_like (n, 2)
        Hand positions, m, n >= 2.

    Raises
    ------
    InputError
        If the path has fewer than two points, is not finite, or starts and ends
        at the same point (no chord).
    """
    p = np.asarray(path, float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise InputError(f"path: expected an (n, 2) array with n >= 2, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("path: expected finite coordinates")
    q = p - p[0]
    chord = q[-1]
    L = float(np.hypot(*chord))
    scale = float(np.max(np.hypot(q[:, 0], q[:, 1])))
    if L == 0.0 or L <= 1e-12 * scale:
        raise InputError("path: start and end coincide; the whole deviation needs a start-to-end segment")
    d = chord / L
    n = np.array([d[1], -d[0]])
    u, w = q @ d, q @ n
    return float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(u)))


# -- one movement ---------------------------------------------------------------------------


@dataclass(frozen=True)
class MovementResult:
    """Measures of one movement against every criterion.

    Attributes
    ----------
    subject, trial, plane : str
    default_arm : bool
        True if the subject had no arm lengths and the default arm was used.
    arm : Arm
    n_samples, rate_hz : int, float
        Samples in the recording; sampling rate used (Hz).
    onset_s, offset_s, duration_s : float
        Onset and offset in the recording's time, and T = offset - onset (s).
    start, end : ndarray (2,)
        Hand at onset and offset, arm frame, m.
    wd_measured : float
        Whole deviation of the measured path, m².
    peak_speed, t_peak : float
        Measured peak speed (m/s) and its time from onset (s).
    predictions : dict
        Label -> dict with ``wd`` (m²), ``mse_position`` ... ``mse_torque``
        (units :data:`MSE_UNITS`), ``peak_speed`` (m/s), ``t_peak`` (s from
        onset), ``cost``, ``status``.
    s : ndarray (N,)
        The normalized time grid.
    hand_measured : ndarray (N, 2)
        Measured hand on the grid, m.
    hand_predicted : dict
        Label -> (N, 2) predicted hand on the grid, m.
    repair : Repair
        What was repaired in the recording before it was analysed.
    """

    subject: str
    trial: str
    plane: str
    default_arm: bool
    arm: Arm
    n_samples: int
    rate_hz: float
    onset_s: float
    offset_s: float
    duration_s: float
    start: np.ndarray
    end: np.ndarray
    wd_measured: float
    peak_speed: float
    t_peak: float
    predictions: dict
    s: np.ndarray = field(repr=False)
    hand_measured: np.ndarray = field(repr=False)
    hand_predicted: dict = field(repr=False)
    repair: Repair | None = field(default=None, repr=False)

    def to_dataframe(self):
        """One row per criterion: the columns of ``movements.csv`` (:func:`movement_columns`;
        ``start_z_m``, ``end_z_m`` in the sagittal plane), units in the names and in
        ``df.attrs["units"]``.

        Returns
        -------
        pandas.DataFrame
            Shape (n_criteria, len(movement_columns(plane))).
        """
        return frames.movements_frame(movement_rows([self]), movement_columns(self.plane), self.plane, MSE_UNITS)

    def __repr__(self) -> str:
        return frames.movement_repr(self)


def _check_reach(seg: Segment, arm: Arm, subject: str):
    r = np.hypot(seg.p[:, 0], seg.p[:, 1])
    rmin, rmax = arm.reach
    bad = ~((r > rmin * (1 + 1e-9)) & (r < rmax * (1 - 1e-9)))
    if bad.any():
        k = int(np.argmax(bad))
        raise MovementError(
            f"hand at {np.round(seg.p[k], 4).tolist()} m (arm frame) at t = {seg.t[k]:.4g} s after onset is "
            f"{r[k]:.4g} m from the shoulder, outside the reach {rmin:.4g} m < r < {rmax:.4g} m of "
            f"subject {subject}'s arm (L1 = {arm.L1:g} m, L2 = {arm.L2:g} m); check L1, L2, shoulder, facing",
            "out-of-reach",
        )


def _mse(a, b) -> float:
    return float(np.mean(np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=-1)))


@dataclass(frozen=True)
class _Prepared:
    """A segmented movement with its measured quantities on the normalized grid, ready to be predicted.

    ``T`` s; ``tg`` (N,) grid times s; ``P``, ``V``, ``A`` (N, 2) measured hand m, m/s, m/s²;
    ``tau_m`` (N, 2) measured link torque N·m; ``k`` the sample of the measured peak speed;
    ``wd_m`` m²; ``states`` the end states of ``boundary="measured"`` (empty for rest).
    """

    rec: Recording
    frame: SubjectArm
    seg: Segment
    T: float
    s: np.ndarray
    tg: np.ndarray
    P: np.ndarray
    V: np.ndarray
    A: np.ndarray
    tau_m: np.ndarray
    speed: np.ndarray
    k: int
    wd_m: float
    states: dict


def _prepare(rec: Recording, frame: SubjectArm, options: CompareOptions) -> _Prepared:
    """Segment a recording and sample the measured movement on the grid (raises MovementError)."""
    plane = options.plane
    arm = frame.arm
    seg = segment(
        rec,
        frame,
        plane,
        options.cutoff_hz,
        options.filter_order,
        options.onset_fraction,
        options.min_samples,
        options.repair,
    )
    _check_reach(seg, arm, rec.subject)
    T = seg.duration
    s = np.linspace(0.0, 1.0, int(options.grid_points))
    tg = s * T
    # imported here: scipy.interpolate takes half a second to import, which every command of the
    # command line (whose parser imports this module) would pay
    from scipy.interpolate import CubicSpline

    P, V, A = (CubicSpline(seg.t, x, axis=0)(tg) for x in (seg.p, seg.v, seg.a))
    th, dth, ddth = joint_derivatives(arm, P, V, A, plane=plane)
    tau_m = inverse_dynamics(arm, th, dth, ddth, plane, B=np.zeros((2, 2)))
    speed = np.hypot(seg.v[:, 0], seg.v[:, 1])
    states = {}
    if options.boundary == "measured":
        states = {"start_state": np.stack([dth[0], ddth[0]]), "end_state": np.stack([dth[-1], ddth[-1]])}
    return _Prepared(
        rec, frame, seg, T, s, tg, P, V, A, tau_m, speed, int(np.argmax(speed)), whole_deviation(seg.p), states
    )


def _solve_one(label: str, m: _Prepared, plane: str):
    """One prediction by :func:`armtraj.solve`: its SolveResult, or the MovementError that skips the movement."""
    try:
        return solve(
            label,
            start=m.seg.p[0],
            end=m.seg.p[-1],
            duration=m.T,
            plane=plane,
            arm=m.frame.arm,
            samples=2,
            throw=False,
            **m.states,
        )
    except InputError as exc:
        return MovementError(f"{label} prediction: {exc}", "prediction-failed")


def _solve_group(label: str, group: list, plane: str) -> list:
    """Rest-to-rest TC or CTC predictions of movements on one arm, solved together (solve_many, cost certificate).

    If the batch is refused as a whole (an input error), each movement is solved alone, so that
    the error is reported for the movement it belongs to.
    """
    try:
        return list(
            solve_many(
                label,
                [m.seg.p[0] for m in group],
                [m.seg.p[-1] for m in group],
                [m.T for m in group],
                plane=plane,
                arm=group[0].frame.arm,
                samples=2,
                backend="serial",
            )
        )
    except InputError:
        return [_solve_one(label, m, plane) for m in group]


def _predict(label: str, prepared: list, options: CompareOptions) -> list:
    """One criterion's prediction of every prepared movement: a SolveResult or a MovementError each.

    Rest-to-rest torque-change and commanded-torque-change predictions (the default boundary) go
    through the solver core together, one batch per subject's arm, with the default cost
    certificate; the closed forms (HJ, AJ) and movements with measured end states (each its own
    state, which a batch does not take) are solved one by one.
    """
    if not (solved_by_euler_poisson(label) and options.boundary == "rest"):
        return [_solve_one(label, m, options.plane) for m in prepared]
    out: list = [None] * len(prepared)
    groups: dict = {}
    for i, m in enumerate(prepared):
        groups.setdefault(m.rec.subject, []).append(i)
    for idx in groups.values():
        for i, r in zip(idx, _solve_group(label, [prepared[i] for i in idx], options.plane), strict=True):
            out[i] = r
    return out


def _measure(m: _Prepared, results: dict, options: CompareOptions) -> MovementResult:
    """The measures of one movement against each criterion's converged prediction.

    ``results``: criterion label -> SolveResult.
    """
    zero = np.zeros((2, 2))
    t_dense = np.linspace(0.0, m.T, 1001)
    preds, hands = {}, {}
    for label in options.criteria:
        r = results[label]
        traj = r.trajectory
        hp = traj.hand_derivatives(m.tg, 2)
        tau_p = traj.torque(m.tg, B=zero)
        hd, vd = traj.hand_derivatives(t_dense, 1)  # path and speed from one evaluation
        sp = np.linalg.norm(vd, axis=-1)
        j = int(np.argmax(sp))
        preds[label] = {
            "wd": whole_deviation(hd),
            "mse_position": _mse(m.P, hp[0]),
            "mse_velocity": _mse(m.V, hp[1]),
            "mse_acceleration": _mse(m.A, hp[2]),
            "mse_torque": _mse(m.tau_m, tau_p),
            "peak_speed": float(sp[j]),
            "t_peak": float(t_dense[j]),
            "cost": float(r.cost),
            "status": r.status,
        }
        hands[label] = hp[0]
    rec, seg = m.rec, m.seg
    return MovementResult(
        subject=rec.subject,
        trial=rec.trial,
        plane=options.plane,
        default_arm=m.frame.default_arm,
        arm=m.frame.arm,
        n_samples=rec.n,
        rate_hz=seg.rate,
        onset_s=seg.onset_s,
        offset_s=seg.offset_s,
        duration_s=m.T,
        start=seg.p[0].copy(),
        end=seg.p[-1].copy(),
        wd_measured=m.wd_m,
        peak_speed=float(m.speed[m.k]),
        t_peak=float(seg.t[m.k]),
        predictions=preds,
        s=m.s,
        hand_measured=m.P,
        hand_predicted=hands,
        repair=seg.repair,
    )


def _outcome(label: str, r):
    """A converged SolveResult as is; a MovementError for an input error or a prediction that did not converge."""
    if isinstance(r, MovementError) or r.converged:
        return r
    return MovementError(f"{label} prediction did not converge ({r.status}): {r.message}", "prediction-failed")


def analyse_movement(rec: Recording, frame: SubjectArm, options: CompareOptions) -> MovementResult:
    """Segment one recording, predict it by every criterion and measure the differences.

    Raises
    ------
    MovementError
        With the precise reason if the movement cannot be analysed (bad
        samples, no onset/offset, out of reach, a prediction that does not
        converge).
    """
    m = _prepare(rec, frame, options)
    results = {}
    for label in options.criteria:
        r = _outcome(label, _predict(label, [m], options)[0])
        if isinstance(r, MovementError):
            raise r
        results[label] = r
    return _measure(m, results, options)


def _skipped(rec: Recording, exc: Exception) -> Skipped:
    if isinstance(exc, ArmtrajError):
        return Skipped(rec.subject, rec.trial, " ".join(str(exc).split()), getattr(exc, "category", "unusable"))
    return Skipped(rec.subject, rec.trial, f"internal error ({type(exc).__name__}): {exc}")


def _run_chunk(tasks: list) -> list:
    """Analyse a chunk of ``(recording, SubjectArm, CompareOptions)`` tasks: a MovementResult or Skipped each.

    Every movement is prepared on its own; each criterion then predicts the chunk's movements
    together (:func:`_predict`), the first failed prediction of a movement skips it.
    """
    out: list = [None] * len(tasks)
    live: list = []  # (task index, prepared movement, results so far)
    for i, (rec, frame, options) in enumerate(tasks):
        try:
            live.append((i, _prepare(rec, frame, options), {}))
        except Exception as exc:  # noqa: BLE001 - reported per movement, never dropped
            out[i] = _skipped(rec, exc)
    if live:
        options = tasks[live[0][0]][2]
        for label in options.criteria:
            try:
                preds = _predict(label, [m for _, m, _ in live], options)
            except Exception as exc:  # noqa: BLE001 - the batch failed as a whole: every movement says why
                preds = [exc] * len(live)
            still = []
            for (i, m, res), r in zip(live, preds, strict=True):
                r = r if isinstance(r, Exception) else _outcome(label, r)
                if isinstance(r, Exception):
                    out[i] = _skipped(m.rec, r)
                else:
                    res[label] = r
                    still.append((i, m, res))
            live = still
        for i, m, res in live:
            try:
                out[i] = _measure(m, res, options)
            except Exception as exc:  # noqa: BLE001 - reported per movement, never dropped
                out[i] = _skipped(m.rec, exc)
    return out


# -- many movements ---------------------------------------------------------------------------


@dataclass
class Analysis:
    """Every movement's result and every skipped movement, in input order.

    Attributes
    ----------
    options : CompareOptions
    movements : list of MovementResult
    skipped : list of Skipped
    n_movements : int
        Movements in the input (analysed + skipped).
    default_arm_subjects : list of str
        Subjects for which the default arm was used.
    arms : dict
        Subject -> :class:`SubjectArm` used.
    workers : int
        The processes (or Dask workers) the movements were analysed on; 1: this process.
    """

    options: CompareOptions
    movements: list
    skipped: list
    n_movements: int
    default_arm_subjects: list
    arms: dict
    workers: int = 1

    def to_dataframe(self):
        """One row per analysed movement and criterion: ``movements.csv`` as a
        :class:`pandas.DataFrame` (:func:`movement_columns` of the run's plane).

        Returns
        -------
        pandas.DataFrame
            Shape (n_analysed × n_criteria, len(movement_columns(plane))).
        """
        return frames.movements_frame(
            movement_rows(self.movements), movement_columns(self.options.plane), self.options.plane, MSE_UNITS
        )

    def __repr__(self) -> str:
        return frames.analysis_repr(self)


#: Most movements per task of :func:`analyse` (whose TC and CTC predictions are solved together).
CHUNK_MOVEMENTS = 64

#: Movements a worker process must have before :func:`analyse`'s default starts processes. Each
#: process starts a Python with armtraj, Numba's kernels and SciPy's filters (about 3 s on the
#: machine of docs/benchmarks.md), while a chunk's movements are solved as batches (about 20 ms
#: a movement with all four criteria): there, 96 movements took 5.2 s in one process and 5.7 s
#: on two, 384 movements 11.6 s and 8.9 s.
MIN_MOVEMENTS_PER_PROCESS = 96


def default_workers(n_movements: int) -> int:
    """The processes :func:`analyse` runs on by default for ``n_movements`` movements: one per
    :data:`MIN_MOVEMENTS_PER_PROCESS` movements, at least one (this process), at most one per core."""
    return max(1, min(resolve_workers(None), int(n_movements) // MIN_MOVEMENTS_PER_PROCESS))


def analyse(
    recordings: Sequence[Recording],
    arms: Mapping[str, SubjectArm] | None = None,
    options: CompareOptions | None = None,
    *,
    problems: Iterable[Skipped] = (),
    workers: int | None = None,
    progress: bool | Callable[[int, int], Any] = False,
    default_arm: Arm | None = None,
    backend: str | None = None,
    scheduler: Any = None,
    arms_source: str = "arms",
) -> Analysis:
    """Analyse every recording, in parallel over movements (:func:`armtraj._parallel.map_chunks`).

    Parameters
    ----------
    recordings : sequence of Recording
    arms : mapping subject -> SubjectArm, optional
        Subjects not in it get the default arm with the shoulder at the origin
        (or are skipped, with ``options.missing_arm = "skip"``).
    options : CompareOptions
    problems : iterable of Skipped
        Movements already found unusable (e.g. while reading); carried into
        :attr:`Analysis.skipped` and counted in ``n_movements``.
    workers : int, optional
        Processes, a positive integer; 1 runs in this process. Default
        :func:`default_workers` of the movements: this process below
        :data:`MIN_MOVEMENTS_PER_PROCESS` movements a process (starting
        processes then costs more than it saves), at most one per core; with an
        explicit ``backend``, ``os.cpu_count()``. With ``backend="dask"``: the
        local cluster's workers.
    progress : bool or callable
        True: a tqdm progress bar (stderr) over the movements; a callable:
        ``progress(done, total)`` as movements finish.
    default_arm : Arm, optional
        The arm of subjects without arm lengths (default :class:`Arm`).
    backend : {"serial", "process", "dask"}, optional
        Default: ``"process"`` with more than one worker and movement, else
        ``"serial"``.
    scheduler : str or distributed.Client, optional
        ``backend="dask"`` only: an existing scheduler (default a local cluster).
    arms_source : str
        How the posture warnings name the arms (e.g. ``"arms.toml"``).

    Warns
    -----
    PostureWarning
        Once per subject whose recorded paths give implausible postures on its arm
        (:func:`armtraj.analysis.recordings.check_postures`): usually a wrong shoulder,
        facing or side in the arms file.

    Returns
    -------
    Analysis
        Movements and skipped movements in input order, whatever the backend.
    """
    options = options or CompareOptions()
    workers = check_workers(workers)  # before any work: a bad count is refused, not rounded
    skipped = list(problems)
    n_read_problems = len(skipped)
    tasks, frames_used = [], {}
    # every subject of the input is listed in the summary, also one whose movements were all
    # skipped while reading or for a missing arm
    for p in skipped:
        frames_used.setdefault(p.subject, subject_arm(arms, p.subject, default_arm))
    for rec in recordings:
        frame = subject_arm(arms, rec.subject, default_arm)
        frames_used.setdefault(rec.subject, frame)
        if frame.default_arm and options.missing_arm == "skip":
            skipped.append(
                Skipped(
                    rec.subject,
                    rec.trial,
                    f"subject {rec.subject!r} has no arm lengths (L1, L2) in the arms file (--missing-arm skip)",
                    "no-arm",
                )
            )
            continue
        tasks.append((rec, frame, options))
    if workers is None:
        # the default is the quick one: processes only for enough movements to repay their start
        workers = default_workers(len(tasks)) if backend is None else resolve_workers(None)
    # a chunk's TC and CTC predictions are solved together, so chunks are large: two per worker,
    # at most CHUNK_MOVEMENTS movements (the progress still moves, and a batch beyond that gains little)
    chunk = max(1, min(CHUNK_MOVEMENTS, math.ceil(len(tasks) / (2 * workers))))
    results = map_chunks(
        _run_chunk,
        tasks,
        backend=backend,
        workers=workers,
        chunk_size=chunk,
        scheduler=scheduler,
        progress=progress,
        desc=f"compare x {len(options.criteria)} criteria",
        unit="movement",
        batched=True,
    )
    movements = [r for r in results if isinstance(r, MovementResult)]
    skipped += [r for r in results if isinstance(r, Skipped)]
    default_subjects = sorted(s for s, f in frames_used.items() if f.default_arm)
    for subj, frame in frames_used.items():
        why = check_postures(
            subj, [m.hand_measured for m in movements if m.subject == subj], frame, options.plane, source=arms_source
        )
        if why:
            warnings.warn(why, PostureWarning, stacklevel=2)
    used = pool_size(len(tasks), workers=workers, chunk_size=chunk, backend=backend)
    return Analysis(options, movements, skipped, len(recordings) + n_read_problems, default_subjects, frames_used, used)


# -- statistics -------------------------------------------------------------------------------


def _subjects(movements) -> list[str]:
    seen: dict[str, None] = {}
    for m in movements:
        seen.setdefault(m.subject, None)
    return list(seen)


def _finite(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def table3_rows(x, y) -> dict:
    """One Table 3 entry for measured (``x``) and predicted (``y``) whole deviations.

    ``r`` and the two-sided ``p`` from ``scipy.stats.pearsonr``; ``slope``,
    ``intercept`` of the regression of predicted on measured from
    ``scipy.stats.linregress``; ``t = slope / stderr = r sqrt(df / (1 - r²))``
    (signed, the sign of r; the paper prints |t|), ``df = n - 2``. If the
    predicted values are constant (the straight hand-jerk paths: their whole
    deviations are 0 up to rounding, below 1e-9 of the measured spread) the
    correlation is undefined: r, t and p are None and the slope is 0. With
    constant measured values or fewer than 3 movements everything is None.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    n = len(x)
    row = {
        "n": n,
        "r": None,
        "t": None,
        "df": n - 2 if n >= 3 else None,
        "p": None,
        "slope": None,
        "intercept": None,
        "note": "",
    }
    if n < 3:
        row["note"] = f"fewer than 3 movements ({n})"
        return row
    sx, sy = float(np.std(x)), float(np.std(y))
    if sx == 0.0:
        row["note"] = "measured whole deviations are constant"
        return row
    if sy <= 1e-9 * sx:
        row.update(
            slope=0.0,
            intercept=float(np.mean(y)),
            note="predicted whole deviations are constant (straight paths): no correlation",
        )
        return row
    # scipy.stats is imported here, not at module top: it takes about a second, and every
    # command of the command line imports this module
    from scipy import stats

    lr = stats.linregress(x, y)
    pr = stats.pearsonr(x, y)
    t = lr.slope / lr.stderr if lr.stderr > 0 else math.copysign(math.inf, lr.slope)
    row.update(
        r=_finite(pr.statistic),
        t=_finite(t),
        p=_finite(pr.pvalue),
        slope=float(lr.slope),
        intercept=float(lr.intercept),
    )
    return row


def table3(
    movements: Sequence[MovementResult], criteria: Sequence[str] | None = None, plane: str | None = None
) -> list[dict]:
    """Table 3: per subject and criterion, predicted against measured whole deviation.

    Rows ``{subject, plane, criterion, n, r, t, df, p, slope, intercept, note}``
    (see :func:`table3_rows`), subjects in order of first appearance.
    """
    criteria = list(criteria or (movements[0].predictions if movements else CRITERIA))
    rows = []
    for subj in _subjects(movements):
        ms = [m for m in movements if m.subject == subj]
        x = [m.wd_measured for m in ms]
        for c in criteria:
            y = [m.predictions[c]["wd"] for m in ms]
            rows.append({"subject": subj, "plane": plane or ms[0].plane, "criterion": c, **table3_rows(x, y)})
    return rows


def paired_test(a, b, n_comparisons: int, alpha: float = 0.05) -> dict:
    """Paired t-test (``scipy.stats.ttest_rel``, two-sided) of a against b, Bonferroni corrected.

    ``t`` is signed (positive: a has the larger mean); ``df = n - 1``;
    ``p = min(1, p_uncorrected * n_comparisons)``; ``smaller`` is ``"a"`` or ``"b"``
    if ``p < alpha``, else None.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    n = len(a)
    out = {
        "n": n,
        "t": None,
        "df": n - 1 if n >= 2 else None,
        "p": None,
        "p_uncorrected": None,
        "mean_a": float(np.mean(a)) if n else None,
        "mean_b": float(np.mean(b)) if n else None,
        "smaller": None,
        "note": "",
    }
    if n < 2:
        out["note"] = f"fewer than 2 movements ({n})"
        return out
    d = a - b
    if np.all(d == d[0]) and d[0] == 0:
        out["note"] = "identical MSEs"
        return out
    from scipy import stats  # see table3_rows

    res = stats.ttest_rel(a, b)
    t, p = float(res.statistic), float(res.pvalue)
    if not math.isfinite(p):
        out.update(t=_finite(t), note="t-test undefined (constant differences)")
        if math.isinf(t):
            out.update(p=0.0, p_uncorrected=0.0, smaller="a" if t < 0 else "b")
        return out
    padj = min(1.0, p * n_comparisons)
    out.update(t=t, p=padj, p_uncorrected=p)
    if padj < alpha:
        out["smaller"] = "a" if t < 0 else "b"
    return out


def table4(
    movements: Sequence[MovementResult],
    criteria: Sequence[str] | None = None,
    alpha: float = 0.05,
    plane: str | None = None,
) -> list[dict]:
    """Table 4: paired comparisons of the MSEs between every pair of criteria, per subject.

    For each subject and measure (position, velocity, acceleration, torque),
    every pair (A, B) of the criteria is compared by a paired t-test over the
    subject's movements (:func:`paired_test`). The Bonferroni family is the set
    of criterion pairs of one subject, plane and measure: each p is multiplied
    by the number of pairs, ``k (k - 1) / 2`` for k criteria (6 for all four), as
    in the paper's "pairwise comparisons ... for four models". Rows
    ``{subject, plane, pair, a, b, measure, n, t, df, p, p_uncorrected, mean_a,
    mean_b, smaller, n_comparisons, note}``; ``pair`` is ``"A-B"``, ``t > 0``
    means A has the larger mean MSE, ``smaller`` is the criterion whose MSEs are
    significantly smaller (corrected ``p < alpha``), else None.
    """
    criteria = list(criteria or (movements[0].predictions if movements else CRITERIA))
    pairs = list(itertools.combinations(criteria, 2))
    rows = []
    for subj in _subjects(movements):
        ms = [m for m in movements if m.subject == subj]
        for a, b in pairs:
            for meas in MEASURES:
                key = f"mse_{meas}"
                res = paired_test(
                    [m.predictions[a][key] for m in ms], [m.predictions[b][key] for m in ms], len(pairs), alpha
                )
                res["smaller"] = {"a": a, "b": b}.get(res["smaller"])
                rows.append(
                    {
                        "subject": subj,
                        "plane": plane or ms[0].plane,
                        "pair": f"{a}-{b}",
                        "a": a,
                        "b": b,
                        "measure": meas,
                        **res,
                        "n_comparisons": len(pairs),
                    }
                )
    return rows


# -- outputs ----------------------------------------------------------------------------------


def summary(analysis: Analysis, t3: list | None = None, t4: list | None = None, extra: dict | None = None) -> dict:
    """The summary document (``summary.json``) of an analysis."""
    o = analysis.options
    t3 = table3(analysis.movements, o.criteria, o.plane) if t3 is None else t3
    t4 = table4(analysis.movements, o.criteria, o.alpha, o.plane) if t4 is None else t4
    reasons: dict[str, int] = {}
    for p in analysis.skipped:
        reasons[p.category] = reasons.get(p.category, 0) + 1
    second = "z" if o.plane == "sagittal" else "y"
    repairs = [m.repair for m in analysis.movements if m.repair is not None]
    repaired = {
        "n_repaired": sum(1 for r in repairs if r.changed),
        "n_retimed": sum(1 for r in repairs if r.clock == "retimed"),
        "n_resampled": sum(1 for r in repairs if r.clock == "resampled"),
        "n_samples_interpolated": sum(r.n_interpolated for r in repairs),
        "n_dropped_samples": sum(r.n_dropped for r in repairs),
        "max_time_correction_ms": max([r.max_time_correction_ms for r in repairs], default=0.0),
        "movements": [
            {"subject": m.subject, "trial": m.trial, **m.repair.to_dict()}
            for m in analysis.movements
            if m.repair is not None and m.repair.changed
        ],
        "policy": o.repair.to_dict(),
    }
    d = {
        "n_movements": analysis.n_movements,
        "n_analysed": len(analysis.movements),
        "n_skipped": len(analysis.skipped),
        "skipped": [p.to_dict() for p in analysis.skipped],
        "skipped_by_reason": reasons,
        "reason_categories": {c: REASON_CATEGORIES[c] for c in reasons},
        "repairs": repaired,
        "default_arm_subjects": list(analysis.default_arm_subjects),
        "subjects": {
            s: {
                "L1": f.arm.L1,
                "L2": f.arm.L2,
                "default_arm": f.default_arm,
                "shoulder": f.shoulder.tolist(),
                "facing": f.facing.tolist(),
                "side": f.side,
                "n_analysed": sum(1 for m in analysis.movements if m.subject == s),
                "n_skipped": sum(1 for m in analysis.skipped if m.subject == s),
            }
            for s, f in analysis.arms.items()
        },
        "options": o.to_dict(),
        "table3": t3,
        "table4": t4,
        "bonferroni": "p of table4 = min(1, p_uncorrected * n_comparisons); the family is the criterion "
        "pairs of one subject, plane and measure",
        "torque": "link torque of Eq. (7) with B = 0 (measured and predicted)",
        "units": {
            "whole_deviation": "m^2",
            "mse_position": MSE_UNITS["position"],
            "mse_velocity": MSE_UNITS["velocity"],
            "mse_acceleration": MSE_UNITS["acceleration"],
            "mse_torque": MSE_UNITS["torque"],
            "slope": "1",
            "t": "1",
            "time": "s",
            "frame": f"shoulder-centred arm frame, x and {second} (docs/conventions.md)",
        },
    }
    if extra:
        d.update(extra)
    return d


MOVEMENT_COLUMNS_H = (
    "subject",
    "trial",
    "criterion",
    "plane",
    "arm",
    "L1_m",
    "L2_m",
    "onset_s",
    "offset_s",
    "duration_s",
    "start_x_m",
    "start_y_m",
    "end_x_m",
    "end_y_m",
    "wd_measured_m2",
    "wd_predicted_m2",
    "mse_position_m2",
    "mse_velocity_m2_per_s2",
    "mse_acceleration_m2_per_s4",
    "mse_torque_N2m2",
    "peak_speed_measured_m_per_s",
    "t_peak_measured_s",
    "peak_speed_predicted_m_per_s",
    "t_peak_predicted_s",
    "cost",
    "status",
    "repair_clock",
    "repair_max_time_correction_ms",
    "repair_n_interpolated",
    "repair_n_dropped",
    "repair",
)

#: The repair columns of ``movements.csv`` (:class:`armtraj.analysis.recordings.Repair`).
REPAIR_COLUMNS = MOVEMENT_COLUMNS_H[-5:]


def movement_columns(plane: str) -> tuple[str, ...]:
    """Columns of ``movements.csv`` (``start_z_m``, ``end_z_m`` in the sagittal plane)."""
    if check_plane(plane) == "sagittal":
        return tuple(c.replace("_y_m", "_z_m") for c in MOVEMENT_COLUMNS_H)
    return MOVEMENT_COLUMNS_H


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(v) else ""
    return str(v)


def _csv(columns, rows) -> str:
    out = _stdio.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return out.getvalue()


def movement_rows(movements: Sequence[MovementResult], repairs: bool = False) -> list[dict]:
    """One dict per movement and criterion with the keys of :func:`movement_columns` (horizontal names).

    Without ``repairs`` the :data:`REPAIR_COLUMNS` are left out.
    """
    rows = []
    for m in movements:
        rep = m.repair
        extra = (
            {}
            if not repairs
            else {
                "repair_clock": rep.clock if rep else None,
                "repair_max_time_correction_ms": rep.max_time_correction_ms if rep else None,
                "repair_n_interpolated": rep.n_interpolated if rep else None,
                "repair_n_dropped": rep.n_dropped if rep else None,
                "repair": rep.text() if rep else None,
            }
        )
        for c, p in m.predictions.items():
            rows.append(
                {
                    "subject": m.subject,
                    "trial": m.trial,
                    "criterion": c,
                    "plane": m.plane,
                    "arm": "default" if m.default_arm else "subject",
                    "L1_m": m.arm.L1,
                    "L2_m": m.arm.L2,
                    "onset_s": m.onset_s,
                    "offset_s": m.offset_s,
                    "duration_s": m.duration_s,
                    "start_x_m": m.start[0],
                    "start_y_m": m.start[1],
                    "end_x_m": m.end[0],
                    "end_y_m": m.end[1],
                    "wd_measured_m2": m.wd_measured,
                    "wd_predicted_m2": p["wd"],
                    "mse_position_m2": p["mse_position"],
                    "mse_velocity_m2_per_s2": p["mse_velocity"],
                    "mse_acceleration_m2_per_s4": p["mse_acceleration"],
                    "mse_torque_N2m2": p["mse_torque"],
                    "peak_speed_measured_m_per_s": m.peak_speed,
                    "t_peak_measured_s": m.t_peak,
                    "peak_speed_predicted_m_per_s": p["peak_speed"],
                    "t_peak_predicted_s": p["t_peak"],
                    "cost": p["cost"],
                    "status": p["status"],
                    **extra,
                }
            )
    return rows


def movements_csv_text(movements: Sequence[MovementResult], plane: str = "horizontal") -> str:
    """``movements.csv``: one row per movement and criterion (columns :func:`movement_columns`)."""
    cols = movement_columns(plane)
    rows = movement_rows(movements, repairs=True)
    if check_plane(plane) == "sagittal":
        rows = [{k.replace("_y_m", "_z_m"): v for k, v in r.items()} for r in rows]
    return _csv(cols, rows)


TABLE3_COLUMNS = ("subject", "plane", "criterion", "n", "r", "t", "df", "p", "slope", "intercept", "note")
TABLE4_COLUMNS = (
    "subject",
    "plane",
    "pair",
    "measure",
    "n",
    "t",
    "df",
    "p",
    "p_uncorrected",
    "smaller",
    "mean_a",
    "mean_b",
    "n_comparisons",
    "note",
)


def table3_csv_text(rows) -> str:
    """``table3.csv``."""
    return _csv(TABLE3_COLUMNS, rows)


def table4_csv_text(rows) -> str:
    """``table4.csv`` (``mean_a``, ``mean_b``: mean MSE of the pair's first and second criterion)."""
    return _csv(TABLE4_COLUMNS, rows)


# -- synthetic data ---------------------------------------------------------------------------


def synthetic_movements(
    criterion: str = "AJ",
    n_movements: int = 20,
    subjects: Mapping[str, SubjectArm] | None = None,
    plane: str = "horizontal",
    rate: float = 200.0,
    noise: float = 2e-4,
    seed: int = 0,
    rest: float = 0.2,
    duration: tuple = (0.45, 0.75),
    min_distance: float = 0.15,
    max_distance: float = 0.35,
) -> tuple[list[Recording], dict[str, SubjectArm]]:
    """Movements made by one criterion across the workspace, with measurement noise.

    Each movement rests for ``rest`` s at its start, moves along the
    criterion's optimal trajectory (random start and end at 50-80 % of the
    reach in front of the body, ``min_distance`` to ``max_distance`` m apart,
    random duration in ``duration`` s) on the
    subject's arm, and rests ``rest`` s at its end; it is sampled at ``rate``
    Hz, Gaussian noise of standard deviation ``noise`` (m) is added to each
    coordinate, and it is mapped to the data's frame of the subject
    (shoulder, facing, side). Movements cycle through the subjects.

    Returns
    -------
    recordings, arms
        Write them with :func:`armtraj.analysis.recordings.movements_csv_text` and
        :func:`armtraj.analysis.recordings.arms_toml_text`.
    """
    plane = check_plane(plane)
    if subjects is None:
        subjects = {
            "S1": SubjectArm("S1", Arm().scaled(0.29, 0.34), np.array([0.12, -0.25]), np.array([0.0, 1.0]), "right")
        }
    rng = np.random.default_rng(seed)
    names = list(subjects)
    recs = []
    for i in range(n_movements):
        subj = names[i % len(names)]
        frame = subjects[subj]
        arm = frame.arm
        reach = arm.L1 + arm.L2
        for _ in range(1000):
            r = rng.uniform(0.5, 0.8, 2) * reach
            if plane == "horizontal":
                phi = np.radians(rng.uniform(35.0, 135.0, 2))
                pts = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
            else:
                phi = np.radians(rng.uniform(30.0, 110.0, 2))
                pts = np.stack([r * np.sin(phi), -r * np.cos(phi)], -1)
            if min_distance <= np.hypot(*(pts[1] - pts[0])) <= max_distance:
                break
        T = float(rng.uniform(*duration))
        res = solve(criterion, start=pts[0], end=pts[1], duration=T, plane=plane, arm=arm, samples=2)
        n = int(round((2 * rest + T) * rate)) + 1
        t = np.arange(n) / rate
        p = np.empty((n, 2))
        pre, post = t < rest, t > rest + T
        mid = ~(pre | post)
        p[pre], p[post] = pts[0], pts[1]
        p[mid] = res.trajectory.hand(np.clip(t[mid] - rest, 0.0, T))
        p = p + rng.normal(0.0, noise, p.shape)
        recs.append(Recording(subj, str(i + 1), t + float(rng.uniform(0, 5)), frame.from_arm_frame(p, plane)))
    return recs, dict(subjects)
