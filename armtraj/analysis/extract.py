r"""Via-point extraction: the fewest via points that regenerate a recorded movement.

Wada & Kawato (1995), Eq. (2) of the 2004 paper: find the smallest set of via
points :math:`(X_{via}, t_{via})`, with :math:`X_{via} = X_{data}(t_{via})` on
the recording, such that the trajectory regenerated through them by a
criterion stays within a tolerance of the data,
:math:`|X_{data} - X_{reconst}| < \varepsilon`.

Segmentation (:func:`segment_recording`; ``armtraj extract`` and
:func:`extract_via_points` share it and its defaults). With
``segment="onset"`` (the default) the recording is resampled to a uniform
rate if it is not uniform already, low-pass filtered (zero-lag Butterworth,
``cutoff`` Hz, default 10) and cut at the onset and offset of the 5 % rule
(the first and last samples whose filtered speed is at least 5 % of the
peak; a recording that starts or ends faster than that is cut at its first
or last sample). The via points are samples of that *filtered* segment, and
the tolerance bounds the distance to it. With ``segment="none"`` the samples
are used as given, first to last, unfiltered.

The movement regenerated through the via points starts and ends at rest
(``boundary="rest"``, the paper's setting) or with the measured hand velocity
and acceleration at the segment's ends (``boundary="measured"``): a 5 % cut
leaves the hand moving at both ends, which a rest-to-rest movement can only
follow with extra via points.

The search (:func:`extract_via_points`):

1. *Greedy insertion.* Start from the point-to-point movement between the
   segment's first and last samples over its duration; while the error
   exceeds the tolerance, add a via point at the sample of largest error
   (never next to an existing via point or at a repeated position) and
   regenerate.
2. *Pruning.* Try removing each via point, the one whose neighbours are
   closest first; keep the removal when the error stays within tolerance.
   Repeat until no point can go.
3. *Sliding* (``refine=True``). A second pruning pass: when removing a via
   point misses the tolerance by at most a factor of ten, its two
   neighbours are slid along the recording (a few samples either way, while
   the error falls) and the removal is kept if that brings the error within
   tolerance: two well-placed points can do the work of three.

The error is the distance between the filtered segment and the regenerated
hand positions at the segment's sample times: its maximum (``metric="max"``)
or root mean square (``"rms"``). The result also states the distance to the
recording as given (its own samples between onset and offset, unfiltered).

Times. Every time in the result (sample times, via times, onset, offset) is
in the recording's own clock, the ``t`` it was given with; the regenerated
movement starts at the onset. Pure numerics; the recording is given as
arrays in the arm's frame (see :mod:`armtraj.analysis.recordings` for files).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from collections.abc import Callable

import numpy as np

from armtraj._errors import ArmtrajError, InputError
from armtraj._model.arm import get_arm
from armtraj._model.criteria import COST_UNITS
from armtraj._model.kinematics import check_plane, joint_derivatives
from armtraj._solvers import frames
from armtraj._solvers.options import SolverOptions
from armtraj._solvers.point_to_point import SolveResult, solve
from armtraj._solvers.via import ViaResult, solve_via
from armtraj._validate import choice, positive_finite
from armtraj.analysis.recordings import ONSET_FRACTION, Recording, check_recording, hand_kinematics, onset_offset

__all__ = [
    "extract_via_points",
    "ExtractionResult",
    "Segmentation",
    "segment_recording",
    "regenerate",
    "SEGMENTS",
    "BOUNDARIES",
    "DEFAULT_CUTOFF",
]

#: How :func:`segment_recording` chooses the part of the recording to extract from.
SEGMENTS = ("onset", "none")
#: The regenerated movement's state at its two ends.
BOUNDARIES = ("rest", "measured")
#: Low-pass cutoff (Hz) of the default segmentation, as ``armtraj extract --cutoff``.
DEFAULT_CUTOFF = 10.0


@dataclass(frozen=True)
class Segmentation:
    """The part of a recording that via points are extracted from.

    Attributes
    ----------
    t : ndarray (m,)
        Sample times of the segment (s, the recording's clock), uniformly
        spaced with ``segment="onset"``.
    p : ndarray (m, 2)
        Hand positions (m) the tolerance is checked on: the low-pass filtered
        recording with ``segment="onset"``, the samples as given with ``"none"``.
    v, a : ndarray (m, 2)
        Hand velocity (m/s) and acceleration (m/s²) of ``p`` (central
        differences); their end values are the measured boundary state.
    onset_s, offset_s : float
        Onset and offset (s, the recording's clock): the 5 % rule's first and
        last samples (``segment="onset"``), or the first and last samples.
    segment : str
        ``"onset"`` or ``"none"``.
    cutoff : float or None
        Low-pass cutoff (Hz); None when nothing was filtered.
    moving_start, moving_end : bool
        True when the recording starts (ends) faster than 5 % of the peak
        speed, so that the segment starts (ends) at its first (last) sample.
    peak_speed : float
        Peak speed of ``p`` (m/s).
    recorded_t : ndarray (k,)
        The recording's own sample times (s) from onset to offset.
    recorded : ndarray (k, 2)
        Its hand positions as given (m) at those times.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    onset_s: float
    offset_s: float
    segment: str
    cutoff: float | None
    moving_start: bool
    moving_end: bool
    peak_speed: float
    recorded_t: np.ndarray = field(repr=False)
    recorded: np.ndarray = field(repr=False)


def _check_recording_arrays(t, xy, min_samples: int):
    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if t.ndim != 1 or xy.shape != (len(t), 2):
        raise InputError(f"recording: expected t of shape (n,) and xy of shape (n, 2), got {t.shape} and {xy.shape}")
    if len(t) < min_samples:
        raise InputError(f"recording: {len(t)} samples are too few to segment (need at least {min_samples})")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
        raise InputError("recording: NaN or infinite values in t or x, y")
    if np.any(np.diff(t) <= 0):
        k = int(np.nonzero(np.diff(t) <= 0)[0][0]) + 1
        raise InputError(f"recording: time is not strictly increasing at sample {k}")
    return t, xy


def segment_recording(
    t,
    xy,
    *,
    segment: str = "onset",
    cutoff: float = DEFAULT_CUTOFF,
    allow_moving_end: bool = True,
    fraction: float = ONSET_FRACTION,
) -> Segmentation:
    """The segment of a recording that :func:`extract_via_points` works on (see the module docs).

    Parameters
    ----------
    t : array_like (n,)
        Sample times (s, any origin), strictly increasing.
    xy : array_like (n, 2)
        Hand positions (m) in the arm's frame.
    segment : {"onset", "none"}
        ``"onset"``: resample to a uniform rate if needed, low-pass filter at
        ``cutoff`` and cut at the 5 % onset and offset; ``"none"``: the
        samples as given, first to last.
    cutoff : float
        Low-pass cutoff (Hz), > 0 and below half the sampling rate (``"onset"`` only).
    allow_moving_end : bool
        With ``"onset"``: a recording that starts or ends faster than the
        threshold (a handwriting demonstration that stops at its target) is
        cut at its first or last sample instead of being refused.
    fraction : float
        The threshold, a fraction of the peak speed (default 0.05).

    Returns
    -------
    Segmentation

    Raises
    ------
    InputError
        A malformed recording, a cutoff that is not positive, or (a
        :class:`~armtraj.analysis.recordings.MovementError`) a recording that
        cannot be filtered or segmented, with the reason.
    """
    t, xy = _check_recording_arrays(t, xy, 2)
    segment = choice("segment", segment, SEGMENTS)
    if segment == "none":
        v = np.gradient(xy, t, axis=0, edge_order=2) if len(t) >= 3 else np.zeros_like(xy)
        a = np.gradient(v, t, axis=0, edge_order=2) if len(t) >= 3 else np.zeros_like(xy)
        return Segmentation(
            t=t,
            p=xy,
            v=v,
            a=a,
            onset_s=float(t[0]),
            offset_s=float(t[-1]),
            segment="none",
            cutoff=None,
            moving_start=False,
            moving_end=False,
            peak_speed=float(np.max(np.linalg.norm(v, axis=1))),
            recorded_t=t,
            recorded=xy,
        )
    # checked here, before the filter's message about the sampling rate could mislead
    cutoff = positive_finite("cutoff", cutoff)
    check_recording(Recording("recording", "", t, xy))
    kin = hand_kinematics(t, xy, cutoff)
    v = kin.speed
    peak = float(np.max(v))
    on, off = onset_offset(v, fraction, allow_moving_end=allow_moving_end)
    moving_start, moving_end = on == 0, off == len(v) - 1
    sl = slice(on, off + 1)
    t_on, t_off = float(kin.t[on]), float(kin.t[off])
    # the recording's own samples in [onset, offset] (a hair of slack for a resampled grid's rounding)
    slack = 1e-9 * max(1.0, abs(t_off))
    keep = (t >= t_on - slack) & (t <= t_off + slack)
    return Segmentation(
        t=kin.t[sl],
        p=kin.p[sl],
        v=kin.v[sl],
        a=kin.a[sl],
        onset_s=t_on,
        offset_s=t_off,
        segment="onset",
        cutoff=cutoff,
        moving_start=moving_start,
        moving_end=moving_end,
        peak_speed=peak,
        recorded_t=t[keep],
        recorded=xy[keep],
    )


def recorded_at(t, rec_t, rec) -> np.ndarray:
    """The recorded sample at each time of ``t`` (n,) s, from samples ``rec`` (k, 2) at ``rec_t`` (k,):
    (n, 2), NaN where the recording has no sample within a millionth of the sampling interval
    (exact for a uniform recording)."""
    t, rec_t, rec = np.asarray(t, float), np.asarray(rec_t, float), np.asarray(rec, float)
    out = np.full((len(t), 2), np.nan)
    if len(rec_t) == 0 or len(t) == 0:
        return out
    step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    k = np.clip(np.searchsorted(rec_t, t), 0, len(rec_t) - 1)
    k_left = np.clip(k - 1, 0, len(rec_t) - 1)
    nearest = np.where(np.abs(rec_t[k_left] - t) < np.abs(rec_t[k] - t), k_left, k)
    hit = np.abs(rec_t[nearest] - t) <= 1e-6 * step
    out[hit] = rec[nearest[hit]]
    return out


@dataclass(frozen=True)
class ExtractionResult:
    """Via points extracted from a recording.

    Every time is in the recording's own clock (s): the ``t`` the recording
    was given with, not counted from the onset.

    Attributes
    ----------
    count : int
        Number of via points.
    via_times : ndarray (count,)
        Times (s, the recording's clock) of the via points.
    via : ndarray (count, 2)
        Via-point positions (m): samples of ``filtered``.
    via_index : ndarray (count,)
        Their indices in ``t`` (the segment's samples).
    max_error, rms_error : float
        Distance (m) between the regenerated trajectory and ``filtered``, the
        signal the tolerance is checked on, at the times ``t``: maximum and
        root mean square.
    recorded_max_error, recorded_rms_error : float
        Distance (m) between the regenerated trajectory and the recording as
        given (``recorded``, unfiltered) at its own sample times
        ``recorded_t``: maximum and root mean square.
    tolerance : float
        m; ``metric`` says which error it bounds (``max_error`` or ``rms_error``).
    metric : str
    within_tolerance : bool
    onset_s, offset_s : float
        Onset and offset found by the 5 % rule (s, the recording's clock);
        with ``segment="none"`` the first and last samples. The regenerated
        movement runs from ``onset_s`` to ``offset_s``.
    segment, boundary : str
        How the recording was segmented and the regenerated movement's end states.
    cutoff : float or None
        Low-pass cutoff (Hz) of ``filtered``; None with ``segment="none"``.
    t : ndarray (n,)
        Sample times of the segment (s, the recording's clock).
    hand : ndarray (n, 2)
        The regenerated hand positions at ``t`` (m).
    filtered : ndarray (n, 2)
        The low-pass filtered recording at ``t`` (m): what the tolerance is
        checked on (with ``segment="none"``, the samples as given).
    recorded_t : ndarray (k,)
        The recording's own sample times from onset to offset (s).
    recorded : ndarray (k, 2)
        The recording as given at ``recorded_t`` (m).
    recorded_hand : ndarray (k, 2)
        The regenerated hand positions at ``recorded_t`` (m).
    result : ViaResult or SolveResult
        The regenerated movement; its own time runs from 0 at ``onset_s``.
    criterion : str
    history : list of dict
        Per step: ``{"step", "count", "max_error", "rms_error"}`` (m).
    solves : int
        Number of regenerations.
    time_s : float
        Wall time (s).
    """

    count: int
    via_times: np.ndarray
    via: np.ndarray
    via_index: np.ndarray
    max_error: float
    rms_error: float
    tolerance: float
    metric: str
    within_tolerance: bool
    t: np.ndarray
    hand: np.ndarray
    filtered: np.ndarray
    result: ViaResult | SolveResult = field(repr=False)
    criterion: str = "commanded-torque-change"
    history: list = field(default_factory=list, repr=False)
    solves: int = 0
    time_s: float = 0.0
    onset_s: float = 0.0
    offset_s: float = 0.0
    segment: str = "onset"
    boundary: str = "rest"
    cutoff: float | None = DEFAULT_CUTOFF
    recorded_t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    recorded: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    recorded_hand: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    recorded_max_error: float = float("nan")
    recorded_rms_error: float = float("nan")

    @property
    def data(self) -> np.ndarray:
        """The signal the tolerance is checked on: :attr:`filtered` (the former name)."""
        return self.filtered

    @property
    def plane(self) -> str:
        return getattr(self.result, "plane", "horizontal")

    @property
    def recorded_on_grid(self) -> np.ndarray:
        """The recording as given at each time of :attr:`t` (n, 2), m; NaN where it has no sample
        of its own there (a resampled recording). What ``extract --csv`` and :meth:`to_dataframe`
        compare the regenerated hand with."""
        return recorded_at(self.t, self.recorded_t, self.recorded)

    def to_dict(self) -> dict:
        return {
            "count": self.count,
            "via": [
                {"t": float(t), "x": float(p[0]), "y": float(p[1])}
                for t, p in zip(self.via_times, self.via, strict=True)
            ],
            "via_index": [int(i) for i in self.via_index],
            "onset_s": self.onset_s,
            "offset_s": self.offset_s,
            "segment": self.segment,
            "boundary": self.boundary,
            "cutoff": self.cutoff,
            "max_error": self.max_error,
            "rms_error": self.rms_error,
            "recorded_max_error": self.recorded_max_error,
            "recorded_rms_error": self.recorded_rms_error,
            "tolerance": self.tolerance,
            "metric": self.metric,
            "within_tolerance": self.within_tolerance,
            "criterion": self.criterion,
            "cost": float(self.result.cost),
            "history": self.history,
            "solves": self.solves,
            "time_s": self.time_s,
            "t": self.t.tolist(),
            "hand": self.hand.tolist(),
            "filtered": self.filtered.tolist(),
            "recorded_t": self.recorded_t.tolist(),
            "recorded": self.recorded.tolist(),
            "recorded_hand": self.recorded_hand.tolist(),
            "units": {
                "t": "s, the recording's clock",
                "via": "t in s (the recording's clock), x and y in m",
                "onset_s": "s",
                "offset_s": "s",
                "cutoff": "Hz",
                "max_error": "m, against filtered",
                "rms_error": "m, against filtered",
                "recorded_max_error": "m, against recorded",
                "recorded_rms_error": "m, against recorded",
                "tolerance": "m",
                "hand": "m",
                "filtered": "m",
                "recorded_t": "s",
                "recorded": "m",
                "recorded_hand": "m",
                "cost": _cost_unit(self.criterion),
            },
        }

    def to_dataframe(self):
        """One row per sample of the segment, the columns of ``armtraj extract --csv``: ``t_s``
        (the recording's clock), the recording as given ``x_recorded_m``, ``y_recorded_m`` (NaN
        where it has no sample of its own), the filtered signal the tolerance is checked on
        ``x_filtered_m``, ``y_filtered_m``, the regenerated hand ``x_m``, ``y_m`` and its
        distances ``error_recorded_m``, ``error_filtered_m`` (``z`` for ``y`` in the sagittal
        plane). ``df.attrs`` holds the criterion, count, cost,
        errors, tolerance and units.

        Returns
        -------
        pandas.DataFrame
            Shape (n, 6).
        """
        return frames.extraction_frame(self)

    def via_points_frame(self):
        """One row per via point: ``via`` (1, 2, ...), ``index`` (sample of :attr:`t`), ``t_s``,
        ``x_m``, ``y_m`` (``z_m`` in the sagittal plane).

        Returns
        -------
        pandas.DataFrame
            Shape (count, 5).
        """
        return frames.extraction_via_frame(self)

    def __repr__(self) -> str:
        return frames.extraction_repr(self)

    def _repr_html_(self) -> str:
        return frames.html_table(type(self).__name__, frames.extraction_rows(self))


def _cost_unit(criterion: str) -> str:
    return COST_UNITS.get(criterion, "")


def _errors(data, hand):
    d = np.linalg.norm(data - hand, axis=-1)
    return d, float(np.max(d)), float(np.sqrt(np.mean(d**2)))


def regenerate(
    criterion,
    t,
    xy,
    via_index,
    *,
    via_times=None,
    plane="horizontal",
    arm=None,
    viscosity=None,
    options=None,
    times="given",
    time_options=None,
    initial_times=None,
    seed=None,
    throw=True,
    start_state=None,
    end_state=None,
    warm_start=None,
):
    """The movement through the samples ``via_index`` of ``(t, xy)`` (start and end: first and last sample).

    ``t`` may have any origin; the movement's own time runs from 0 at
    ``t[0]``. ``via_times`` (s, counted from ``t[0]``) defaults to the
    samples' own times; ``times`` other than ``"given"`` optimizes them
    (starting from ``via_times`` unless ``initial_times`` says otherwise).
    ``start_state``, ``end_state``: joint velocities and accelerations at the
    ends (as for :func:`armtraj.solve`; default rest). ``warm_start``: a
    result to start from, through via points (:func:`armtraj.solve_via`).
    Returns (result,
    regenerated hand at the times ``t`` (n, 2)).
    """
    t = np.asarray(t, float)
    tt = t - t[0]
    T = float(tt[-1])
    idx = np.asarray(sorted(via_index), dtype=int)
    common = dict(
        plane=plane,
        arm=arm,
        viscosity=viscosity,
        options=options,
        samples=2,
        throw=throw,
        start_state=start_state,
        end_state=end_state,
    )
    if len(idx) == 0:
        r = solve(criterion, xy[0], xy[-1], T, **common)
    else:
        vt = tt[idx] if via_times is None else np.asarray(via_times, float)
        r = solve_via(
            criterion,
            xy[0],
            xy[-1],
            T,
            xy[idx],
            via_times=vt,
            times=times,
            initial_times=initial_times or ("given" if times != "given" else None),
            seed=seed,
            time_options=time_options,
            warm_start=warm_start,
            **common,
        )
    return r, r.trajectory.hand(np.clip(tt, 0.0, T))


def _count(name: str, value, minimum: int) -> int:
    """An integer >= ``minimum`` (bool refused), for the search's size limits."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or int(value) < minimum:
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


#: The Gomi–Osu fixed point's tolerance (N·m·s/rad) in an extraction's search (the final
#: regeneration keeps ``options.viscosity_tol``). With warm starts, stopping at 1e-5 instead of
#: 1e-12 moved the search's errors by 5.5e-8 m at most (1.1e-8 m at 1e-6; LASA GShape, Angle,
#: Sshape and CShape, each with the same via points and solves), far below any tolerance a
#: recording allows; most trials then need one solve instead of three.
SEARCH_VISCOSITY_TOL = 1e-5


def measured_state(arm, plane, p, v, a) -> np.ndarray:
    """Joint velocities and accelerations [[v1, v2], [a1, a2]] (rad/s, rad/s²) of one hand state (m, m/s, m/s²)."""
    _, dth, ddth = joint_derivatives(arm, p, v, a, plane=plane)
    return np.stack([dth, ddth])


def extract_via_points(
    t,
    xy,
    tolerance,
    *,
    criterion="commanded-torque-change",
    metric="max",
    plane="horizontal",
    arm=None,
    viscosity=None,
    options=None,
    refine=True,
    max_via=80,
    min_gap=3,
    search_basis_size=12,
    segment="onset",
    cutoff=DEFAULT_CUTOFF,
    boundary="rest",
    progress: Callable | None = None,
) -> ExtractionResult:
    """Extract the fewest via points that regenerate the recording within ``tolerance``.

    Parameters
    ----------
    t : array_like (n,)
        Sample times (s), strictly increasing, in the recording's own clock
        (any origin: every time in the result is in that clock).
    xy : array_like (n, 2)
        Hand positions (m) in the arm's frame (shoulder at the origin).
    tolerance : float
        Allowed distance (m) between the segment (filtered, with the default
        ``segment``) and the regenerated trajectory.
    criterion : str
        Criterion used to regenerate (default commanded torque change).
    metric : {"max", "rms"}
        Which error the tolerance bounds.
    plane, arm, viscosity, options
        As for :func:`armtraj.solve`.
    refine : bool
        Slide the via points along the recording after pruning (more solves,
        sometimes fewer points).
    max_via : int
        Give up (``within_tolerance = False``) beyond this many via points (>= 0).
    min_gap : int
        No two via points (or a via point and an end) closer than this many samples (>= 1).
    search_basis_size : int or None
        K of the solves during the search (fixed, not certified: the search
        only needs trajectories), with the Gomi–Osu viscosity iterated to
        :data:`SEARCH_VISCOSITY_TOL` and every trial started from the movement
        it changes; None searches with ``options`` as given (still warm-started).
        The final regeneration always uses ``options``, from a cold start, and
        is certified.
    segment : {"onset", "none"}
        ``"onset"`` (default, as ``armtraj extract``): low-pass filter at
        ``cutoff`` Hz and cut at the 5 % onset and offset; ``"none"``: the
        samples as given, first to last (for a recording segmented already).
        See :func:`segment_recording`.
    cutoff : float
        Low-pass cutoff (Hz), > 0 (default 10).
    boundary : {"rest", "measured"}
        The regenerated movement starts and ends at rest (default), or with
        the hand velocity and acceleration of the segment's first and last
        samples.
    progress : callable, optional
        Called as ``progress(step_name, count, error)`` after every
        regeneration of the search (``error`` in m, the metric's).

    Returns
    -------
    ExtractionResult
        Times in the recording's clock; the onset and offset; the errors
        against the filtered segment and against the recording as given.

    Raises
    ------
    InputError
        Malformed recording or argument; a recording that cannot be
        segmented (the reason); or a point-to-point movement between the
        segment's ends that cannot be planned.
    """
    t0_wall = time.perf_counter()
    min_gap = _count("min_gap", min_gap, 1)
    max_via = _count("max_via", max_via, 0)
    if search_basis_size is not None:
        search_basis_size = _count("search_basis_size", search_basis_size, 1)
    if progress is not None and not callable(progress):
        raise InputError(f"progress: expected a callable progress(step, count, error) or None, got {progress!r}")
    t, xy = _check_recording_arrays(t, xy, 2 * min_gap + 3)
    tol = positive_finite("tolerance", tolerance)
    metric = choice("metric", metric, ("max", "rms"))
    boundary = choice("boundary", boundary, BOUNDARIES)
    plane = check_plane(plane)
    arm = get_arm(arm)
    seg = segment_recording(t, xy, segment=segment, cutoff=cutoff)
    if len(seg.t) < 2 * min_gap + 3:
        raise InputError(
            f"recording: {len(seg.t)} samples from onset to offset are too few to extract from "
            f"(need at least {2 * min_gap + 3})"
        )
    st, sp = seg.t, seg.p
    states = {}
    if boundary == "measured":
        try:
            states = {
                "start_state": measured_state(arm, plane, sp[0], seg.v[0], seg.a[0]),
                "end_state": measured_state(arm, plane, sp[-1], seg.v[-1], seg.a[-1]),
            }
        except InputError as exc:
            raise InputError(f"recording: the measured state at the segment's ends cannot be used ({exc})") from None
    n = len(st)
    xy = sp  # the search places via points on the segment's samples
    solves = 0
    history: list = []

    base = options or SolverOptions()
    # The search needs trajectories, not certificates: a fixed basis without the polish is
    # accurate to far below any sensible tolerance, and several times faster; so is the
    # Gomi-Osu fixed point to SEARCH_VISCOSITY_TOL instead of the certified 1e-12.
    search = (
        dataclasses.replace(
            base,
            basis_size=search_basis_size,
            certify=False,
            viscosity_tol=max(base.viscosity_tol, SEARCH_VISCOSITY_TOL),
        )
        if search_basis_size
        else base
    )

    def evaluate(idx, step, parent=None):
        """Regenerate through idx; a trial starts from the movement it changes (``parent``)."""
        nonlocal solves
        solves += 1
        try:
            r, hand = regenerate(
                criterion,
                st,
                sp,
                idx,
                plane=plane,
                arm=arm,
                viscosity=viscosity,
                options=search,
                throw=False,
                warm_start=parent,
                **states,
            )
        except ArmtrajError as exc:
            return None, None, np.inf, np.inf, str(exc)
        d, emax, erms = _errors(sp, hand)
        history.append({"step": step, "count": len(idx), "max_error": emax, "rms_error": erms})
        if progress is not None:
            progress(step, len(idx), emax if metric == "max" else erms)
        return r, d, emax, erms, ""

    def score(emax, erms):
        return emax if metric == "max" else erms

    def allowed(k, idx):
        if k < min_gap or k > n - 1 - min_gap:
            return False
        if any(abs(k - j) < min_gap for j in idx):
            return False
        nb = [j for j in idx] + [0, n - 1]
        return all(np.linalg.norm(xy[k] - xy[j]) > 1e-9 for j in nb)

    def slide(state, positions, steps=(4, 2, 1), target=-np.inf, max_moves=3):
        """Pattern search: move the via points at ``positions`` along the recording while the error
        falls, at most ``max_moves`` moves per step size, until it reaches ``target``."""
        idx, r, d, emax, erms = state
        for k0 in [idx[p] for p in positions]:
            k_cur = k0
            for step in steps:
                improved, moves = True, 0
                while improved and moves < max_moves and score(emax, erms) > target:
                    improved, moves = False, moves + 1
                    for sign in (-1, 1):
                        k = k_cur + sign * step
                        others = [j for j in idx if j != k_cur]
                        if not allowed(k, others):
                            continue
                        trial = sorted(others + [k])
                        r2, d2, e2, rm2, why = evaluate(trial, "slide", r)
                        if r2 is not None and score(e2, rm2) < score(emax, erms) * (1 - 1e-9):
                            idx, r, d, emax, erms = trial, r2, d2, e2, rm2
                            k_cur, improved = k, True
                            break
        return idx, r, d, emax, erms

    def prune(state, with_slide):
        """Remove via points while the error stays within tolerance (sliding the neighbours of
        a removed point first when ``with_slide``)."""
        idx, r, d, emax, erms = state
        changed = True
        while changed and idx:
            changed = False
            full = [0] + idx + [n - 1]
            gaps = [full[i + 2] - full[i] for i in range(len(idx))]
            # closest neighbours first (most likely redundant); after a removal the pass goes on
            # with the others rather than starting again, and passes repeat while any succeeds
            for k in [idx[i] for i in np.argsort(gaps)]:
                if k not in idx:
                    continue
                trial = [j for j in idx if j != k]
                r2, d2, e2, rm2, why = evaluate(trial, "prune", r)
                if r2 is None:
                    continue
                cand = (trial, r2, d2, e2, rm2)
                # sliding the neighbours rescues a removal only when it misses by little
                if with_slide and tol < score(e2, rm2) <= 10 * tol and trial:
                    left = [i for i, j in enumerate(trial) if j < k][-1:]
                    right = [i for i, j in enumerate(trial) if j > k][:1]
                    cand = slide(cand, left + right, steps=(4, 1), target=tol, max_moves=2)
                if score(cand[3], cand[4]) <= tol:
                    idx, r, d, emax, erms = cand
                    changed = True
        return idx, r, d, emax, erms

    # 1. greedy insertion
    idx: list[int] = []
    r, d, emax, erms, why = evaluate(idx, "start")
    if r is None:
        raise InputError(f"recording: the point-to-point movement cannot be planned ({why})")
    state = (list(idx), r, d, emax, erms)
    rejected: set[int] = set()
    while score(state[3], state[4]) > tol and len(state[0]) < max_via:
        idx, r, d = state[0], state[1], state[2]
        order = np.argsort(-d)
        cand = next((int(k) for k in order if int(k) not in rejected and allowed(int(k), idx)), None)
        if cand is None:
            break
        trial = sorted(idx + [cand])
        r2, d2, e2, rm2, why = evaluate(trial, "insert", r)
        if r2 is None:  # that point cannot be planned through: never try it again
            rejected.add(cand)
            continue
        state = (trial, r2, d2, e2, rm2)
    # 2. pruning; 3. with refine, removals that the neighbours' sliding makes possible
    best = state
    if score(best[3], best[4]) <= tol:
        best = prune(best, with_slide=False)
        if refine:
            best = prune(best, with_slide=True)
    idx = sorted(best[0])
    # the final regeneration with the full, certified solver
    r, hand = regenerate(criterion, st, sp, idx, plane=plane, arm=arm, viscosity=viscosity, options=base, **states)
    solves += 1
    d, emax, erms = _errors(sp, hand)
    T = float(st[-1] - st[0])
    rec_hand = r.trajectory.hand(np.clip(seg.recorded_t - st[0], 0.0, T))
    _, rmax, rrms = _errors(seg.recorded, rec_hand)
    return ExtractionResult(
        count=len(idx),
        via_times=st[idx] if idx else np.zeros(0),
        via=sp[idx] if idx else np.zeros((0, 2)),
        via_index=np.asarray(idx, dtype=int),
        max_error=emax,
        rms_error=erms,
        tolerance=tol,
        metric=metric,
        within_tolerance=score(emax, erms) <= tol,
        t=st,
        hand=hand,
        filtered=sp,
        result=r,
        criterion=r.criterion,
        history=history,
        solves=solves,
        time_s=time.perf_counter() - t0_wall,
        onset_s=seg.onset_s,
        offset_s=seg.offset_s,
        segment=seg.segment,
        boundary=boundary,
        cutoff=seg.cutoff,
        recorded_t=seg.recorded_t,
        recorded=seg.recorded,
        recorded_hand=rec_hand,
        recorded_max_error=rmax,
        recorded_rms_error=rrms,
    )
