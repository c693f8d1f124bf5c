r"""Handwriting regenerated from via-point positions alone (Wada & Kawato 2004, Section 3.2).

The experiment of the paper, on a recorded shape:

1. place the recording in the arm's workspace, segment it (onset by the 5 %
   rule) and extract the fewest via points that regenerate it within a
   tolerance (:func:`armtraj.extract_via_points`);
2. regenerate (a) through those via points at their extracted times,
   (b) at times found by via-time optimization from ``n_sets`` sets of random
   initial times (the paper: 15 sets, 35 iterations of its update), and
   (c) at those random times, unoptimized;
3. report the paper's errors. The paper writes
   :math:`Err = \sqrt{(x(t) - x^{meas}(t))^2 + (y(t) - y^{meas}(t))^2}` without
   saying how t is summarized; here each is the mean over the recording's
   samples of that distance (m), and :math:`Err_b, Err_c` average it over the
   sets, as the paper's :math:`\frac{1}{15}\sum_i`;
4. regenerate at half the duration from the rescaled via times (Fig. 12).

:func:`handwriting_experiment` does it all and returns a
:class:`HandwritingResult`; the figures are in :mod:`armtraj.plotting.handwriting`.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from collections.abc import Callable
from typing import Any

import numpy as np

from armtraj._errors import ArmtrajError, InputError
from armtraj._model.arm import get_arm
from armtraj._model.kinematics import check_plane
from armtraj._parallel import map_chunks
from armtraj._solvers import frames
from armtraj._solvers.options import TimeOptions
from armtraj._solvers.via import random_via_times, rescale
from armtraj._validate import positive_finite
from armtraj.analysis.extract import extract_via_points, regenerate, segment_recording
from armtraj.analysis.recordings import check_recording

__all__ = ["place_in_workspace", "prepare_recording", "handwriting_experiment", "HandwritingResult", "mean_distance"]

DEFAULT_SIZE = 0.15  # m, the larger side of the placed shape's bounding box
DEFAULT_CENTRE = (0.0, 0.42)  # m, in front of the shoulder (horizontal plane)


def place_in_workspace(
    xy,
    arm=None,
    plane: str = "horizontal",
    *,
    scale: float | None = None,
    offset=None,
    size: float = DEFAULT_SIZE,
    centre=DEFAULT_CENTRE,
    margin: float = 0.01,
):
    """Map tablet or pen coordinates into the arm's workspace.

    ``p = scale * xy + offset``. Defaults: ``scale`` makes the larger side of
    the bounding box ``size`` (m); ``offset`` puts the box's centre at ``centre``
    (m, in front of the shoulder). Every placed point must lie at least
    ``margin`` (m) inside the reachable annulus.

    Returns
    -------
    p (n, 2) m, scale, offset (2,)

    Raises
    ------
    InputError
        If the placed shape does not fit within reach.
    """
    arm = get_arm(arm)
    check_plane(plane)
    xy = np.asarray(xy, float)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    ext = float(np.max(hi - lo))
    if scale is None:
        if ext <= 0:
            raise InputError("recording: the shape has no extent (all samples at one point)")
        scale = size / ext
    scale = positive_finite("scale", scale)
    if offset is None:
        offset = np.asarray(centre, float) - scale * (lo + hi) / 2
    offset = np.asarray(offset, float)
    if offset.shape != (2,) or not np.all(np.isfinite(offset)):
        raise InputError(f"offset: expected two finite numbers (m), got {offset.tolist()}")
    p = scale * xy + offset
    r = np.linalg.norm(p, axis=1)
    inner, outer = abs(arm.L1 - arm.L2) + margin, arm.L1 + arm.L2 - margin
    if np.min(r) < inner or np.max(r) > outer:
        k = int(np.argmax(r)) if np.max(r) > outer else int(np.argmin(r))
        raise InputError(
            f"recording: the shape cannot be placed within reach: sample {k + 1} lands at "
            f"{np.round(p[k], 4).tolist()} m, {r[k]:.4g} m from the shoulder (reach {inner:.3g} to "
            f"{outer:.3g} m with a {margin:g} m margin); change --scale/--offset"
        )
    return p, float(scale), offset


def prepare_recording(rec, *, cutoff: float = 10.0, allow_moving_end: bool = True):
    """Filtered, segmented hand positions of a recording already in the arm's frame.

    The segmentation of :func:`armtraj.analysis.extract.segment_recording`
    (the one ``armtraj extract`` uses): onset (and offset) by the 5 % rule
    of docs/conventions.md; with ``allow_moving_end`` a recording that ends
    (or starts) faster than that — the LASA demonstrations stop at the
    target while still moving — is cut at its last (first) sample instead of
    being rejected.

    Returns
    -------
    t (m,) s in the recording's own clock (``t[0]`` is the onset), p (m, 2) m
    """
    check_recording(rec)  # first: its messages name the file's lines
    seg = segment_recording(rec.t, rec.xy, cutoff=cutoff, allow_moving_end=allow_moving_end)
    return seg.t, seg.p


def mean_distance(a, b) -> float:
    """Mean over samples of the distance between two (n, 2) paths, m."""
    return float(np.mean(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)))


@dataclass(frozen=True)
class HandwritingResult:
    """The handwriting experiment (see the module docs); lengths in m, times in s.

    Time base: the arrays (``t``, ``via_times_*``, ``random_times``,
    ``optimized_times``) count from the movement's start, ``onset_s`` in the
    recording's clock (the regenerated movements' own time); ``extraction``
    and :meth:`to_dict` (``results.json``) give every time in the recording's
    clock, with ``onset_s`` and ``offset_s``.
    """

    name: str
    t: np.ndarray
    data: np.ndarray
    extraction: object
    err_a: float
    err_b: float
    err_c: float
    via_count: int
    via_times_extracted: np.ndarray
    random_times: np.ndarray  # (n_sets, n_via)
    optimized_times: np.ndarray  # (n_sets, n_via)
    via_times_mean: np.ndarray
    via_times_sd: np.ndarray
    random_times_mean: np.ndarray
    random_times_sd: np.ndarray
    errors_b: np.ndarray
    errors_c: np.ndarray
    paths_b: np.ndarray  # (n_sets, n, 2)
    paths_c: np.ndarray
    speeds_b: np.ndarray  # (n_sets, n)
    cost_histories: list
    dt_std_histories: list
    converged_b: list
    half: object = None  # ViaResult at half the duration
    half_duration: float = 0.0
    settings: dict = field(default_factory=dict)
    time_s: float = 0.0
    onset_s: float = 0.0
    offset_s: float = 0.0

    def to_dict(self) -> dict:
        ex = self.extraction
        t0 = self.onset_s

        def clock(a):
            # times from the movement's start -> the recording's clock
            return (np.asarray(a, float) + t0).tolist()

        return {
            "name": self.name,
            "err_a": self.err_a,
            "err_b": self.err_b,
            "err_c": self.err_c,
            "via_count": self.via_count,
            "onset_s": self.onset_s,
            "offset_s": self.offset_s,
            "via_times_mean": clock(self.via_times_mean),
            "via_times_sd": self.via_times_sd.tolist(),
            "via_times_extracted": clock(self.via_times_extracted),
            "random_times_mean": clock(self.random_times_mean),
            "random_times_sd": self.random_times_sd.tolist(),
            "random_times": clock(self.random_times),
            "optimized_times": clock(self.optimized_times),
            "errors_b": self.errors_b.tolist(),
            "errors_c": self.errors_c.tolist(),
            "converged_b": self.converged_b,
            "mean_abs_shift_random": float(np.mean(np.abs(self.random_times - self.via_times_extracted))),
            "mean_abs_shift_optimized": float(np.mean(np.abs(self.optimized_times - self.via_times_extracted))),
            "extraction": {
                "count": ex.count,
                "max_error": ex.max_error,
                "rms_error": ex.rms_error,
                "tolerance": ex.tolerance,
                "metric": ex.metric,
                "solves": ex.solves,
                "onset_s": ex.onset_s,
                "offset_s": ex.offset_s,
                "via": [
                    {"t": float(t), "x": float(p[0]), "y": float(p[1])}
                    for t, p in zip(ex.via_times, ex.via, strict=True)
                ],
            },
            "duration": float(self.t[-1] - self.t[0]),
            "half_duration": self.half_duration,
            "half_cost": None if self.half is None else float(self.half.cost),
            "half_via_times": None if self.half is None else self.half.via_times.tolist(),
            "cost_histories": self.cost_histories,
            "dt_std_histories": self.dt_std_histories,
            "settings": self.settings,
            "time_s": self.time_s,
            "units": {
                "err_a": "m",
                "err_b": "m",
                "err_c": "m",
                "onset_s": "s, the recording's clock",
                "offset_s": "s, the recording's clock",
                "via_times_mean": "s, the recording's clock",
                "via_times_sd": "s",
                "via_times_extracted": "s, the recording's clock",
                "random_times": "s, the recording's clock",
                "optimized_times": "s, the recording's clock",
                "random_times_mean": "s, the recording's clock",
                "random_times_sd": "s",
                "extraction.via": "t in s (the recording's clock), x and y in m",
                "duration": "s",
                "half_duration": "s",
                "half_via_times": "s from the start of the half-duration movement",
                "cost_histories": "N^2*m^2/s",
            },
        }

    def to_dataframe(self):
        """One row per random via-time set: ``set``, the mean errors ``err_b_m`` (optimized
        times) and ``err_c_m`` (the random times kept), ``converged_b``, the random initial
        times ``random_t1_s``, ... and the optimized times ``optimized_t1_s``, ... (s from
        the start), and ``final_cost`` (the last entry of the set's cost history, units of
        the criterion's cost). ``df.attrs`` holds the name, criterion, ``err_a_m``,
        ``err_b_m``, ``err_c_m``, the extracted via times and the units.

        Returns
        -------
        pandas.DataFrame
            Shape (n_sets, 5 + 2 × via_count).
        """
        return frames.handwriting_frame(self)

    def __repr__(self) -> str:
        return frames.handwriting_repr(self)


def _one_set(args):
    """Regenerate with random times (c) and with optimized times (b) for one random set."""
    (criterion, t, p, idx, random_times, plane, arm, viscosity, times, time_options, options) = args
    r_c, hand_c = regenerate(
        criterion, t, p, idx, via_times=random_times, plane=plane, arm=arm, viscosity=viscosity, options=options
    )
    r_b, hand_b = regenerate(
        criterion,
        t,
        p,
        idx,
        via_times=random_times,
        plane=plane,
        arm=arm,
        viscosity=viscosity,
        options=options,
        times=times,
        time_options=time_options,
        initial_times="given",
        throw=False,
    )
    speed_b = r_b.trajectory.speed(np.clip(t - t[0], 0, r_b.duration))
    return dict(
        hand_c=hand_c,
        hand_b=hand_b,
        speed_b=speed_b,
        times_b=r_b.via_times,
        converged=bool(r_b.converged),
        status=r_b.status,
        cost_history=list(r_b.cost_history),
        dt_std_history=list(r_b.dt_std_history),
        cost_b=float(r_b.cost),
    )


#: Shortest random segment of the initial via-time sets, as a fraction of the mean segment duration.
RANDOM_MIN_FRACTION = 0.2


def handwriting_experiment(
    t,
    p,
    *,
    name: str = "recording",
    tolerance: float = 0.002,
    metric: str = "max",
    criterion: str = "commanded-torque-change",
    viscosity="table",
    plane="horizontal",
    arm=None,
    n_sets: int = 15,
    seed: int = 0,
    times: str = "wada2004",
    time_options=None,
    options=None,
    half: bool = True,
    workers: int | None = None,
    progress: bool | Callable[[int, int], Any] = False,
    backend: str | None = None,
    scheduler: Any = None,
) -> HandwritingResult:
    """Run the handwriting experiment on a segmented recording in the arm's frame.

    Parameters
    ----------
    t, p : arrays (n,), (n, 2)
        Times (s, the recording's clock: ``t[0]`` is the onset) and hand
        positions (m, arm frame) of a segmented recording; see
        :func:`prepare_recording` and :func:`place_in_workspace`. They are
        used as given (no further filtering or cut).
    tolerance, metric
        Extraction tolerance (m) and which error it bounds.
    criterion, viscosity
        Default: commanded torque change with the constant Table 1 viscosity
        (the setting of the 2004 paper).
    n_sets, seed
        Random initial via-time sets (the paper: 15), drawn by
        :func:`armtraj._solvers.via.random_via_times` (no segment shorter than
        0.2 of the mean).
    times, time_options
        Via-time optimization: ``wada2004`` (default; with
        ``TimeOptions(max_iter=35)``, the paper's 35 iterations) or ``optimal``.
    half : bool
        Also regenerate at half the duration (Fig. 12), starting from the
        rescaled optimized times of the best set.
    workers : int, optional
        Processes for the random sets (default: the machine's cores; 1 runs
        them in this process).
    progress : bool or callable
        True: a progress bar (tqdm) over the sets; a callable:
        ``progress(done, total)`` as sets finish.
    backend, scheduler
        As for :func:`armtraj._parallel.map_chunks` (default: a process pool
        when there is more than one worker and set). The results do not
        depend on them.
    """
    t0 = time.perf_counter()
    t = np.asarray(t, float)
    p = np.asarray(p, float)
    arm = get_arm(arm)
    time_options = time_options or TimeOptions(max_iter=35)
    # segmented already (prepare_recording): the extraction takes the samples as they are
    ex = extract_via_points(
        t,
        p,
        tolerance,
        criterion=criterion,
        metric=metric,
        plane=plane,
        arm=arm,
        viscosity=viscosity,
        options=options,
        segment="none",
    )
    if ex.count == 0:
        raise InputError(
            "recording: the whole shape is regenerated without any via point; lower --tolerance to extract some"
        )
    idx = ex.via_index
    err_a = mean_distance(p, ex.hand)
    T = float(t[-1] - t[0])
    rng = np.random.default_rng(seed)
    sets = [random_via_times(rng, ex.count, T, RANDOM_MIN_FRACTION) for _ in range(int(n_sets))]
    jobs = [(criterion, t, p, idx, rt, plane, arm, viscosity, times, time_options, options) for rt in sets]
    n_workers = max(1, min(len(jobs), workers if workers is not None else (os.cpu_count() or 1)))
    # one set per task: each is many solves
    results = map_chunks(
        _one_set,
        jobs,
        backend=backend,
        workers=n_workers,
        chunk_size=1,
        scheduler=scheduler,
        progress=progress,
        desc=f"{name}: random via-time sets",
        unit="set",
    )
    errors_b = np.array([mean_distance(p, r["hand_b"]) for r in results])
    errors_c = np.array([mean_distance(p, r["hand_c"]) for r in results])
    opt_times = np.array([r["times_b"] for r in results])
    rand_times = np.array(sets)
    half_res = None
    if half:
        best = int(np.argmin(errors_b))
        r_best, _ = regenerate(
            criterion,
            t,
            p,
            idx,
            via_times=opt_times[best],
            plane=plane,
            arm=arm,
            viscosity=viscosity,
            options=options,
            throw=False,
        )
        try:
            half_res = rescale(r_best, T / 2, times=times, time_options=time_options, throw=False)
        except ArmtrajError:
            half_res = None
    return HandwritingResult(
        name=name,
        t=t - t[0],
        data=p,
        extraction=ex,
        err_a=err_a,
        err_b=float(np.mean(errors_b)),
        err_c=float(np.mean(errors_c)),
        via_count=ex.count,
        via_times_extracted=ex.via_times - t[0],
        random_times=rand_times,
        optimized_times=opt_times,
        via_times_mean=opt_times.mean(axis=0),
        via_times_sd=opt_times.std(axis=0, ddof=1) if len(opt_times) > 1 else np.zeros(ex.count),
        random_times_mean=rand_times.mean(axis=0),
        random_times_sd=rand_times.std(axis=0, ddof=1) if len(rand_times) > 1 else np.zeros(ex.count),
        errors_b=errors_b,
        errors_c=errors_c,
        paths_b=np.array([r["hand_b"] for r in results]),
        paths_c=np.array([r["hand_c"] for r in results]),
        speeds_b=np.array([r["speed_b"] for r in results]),
        cost_histories=[r["cost_history"] for r in results],
        dt_std_histories=[r["dt_std_history"] for r in results],
        converged_b=[r["converged"] for r in results],
        half=half_res,
        half_duration=T / 2,
        settings=dict(
            tolerance=tolerance,
            metric=metric,
            criterion=ex.criterion,
            viscosity=viscosity if isinstance(viscosity, str) or viscosity is None else np.asarray(viscosity).tolist(),
            plane=plane,
            n_sets=int(n_sets),
            seed=seed,
            times=times,
            beta=time_options.beta,
            iterations=time_options.max_iter,
        ),
        time_s=time.perf_counter() - t0,
        onset_s=float(t[0]),
        offset_s=float(t[-1]),
    )
