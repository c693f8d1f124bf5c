r"""Timestamp and sample repair of one recorded movement, with a stated policy.

The policy (docs/conventions.md, "Input formats and repair policy"), applied by
:func:`repair` to one movement and reported in a :class:`Repair`:

1. **A uniform sample clock behind the timestamps.** Loggers often write the
   host's *receipt* time: it repeats (two samples handed over together), lags
   by a few ms and jumps where a sample was lost, while the samples themselves
   were taken on a uniform clock. The clock interval ``h`` is the median of the
   positive timestamp intervals (then refined by a least-squares fit). Each
   row is given the integer tick ``k`` of that clock that explains its stamp
   with the smallest receipt delay (stamps may lag their tick, not lead it, by
   more than ``h / 4``), the ticks increasing by at least one per row. A row
   whose stamp can only be explained by skipping ticks marks *dropped samples*;
   a skip in the last three rows is not confirmed by any later stamp and is
   taken for a receipt delay. The clock explains the stamps if every receipt
   delay stays within :attr:`RepairPolicy.max_delay_s` and dropped ticks are at
   most :attr:`RepairPolicy.max_dropped_fraction` of the samples. The samples
   are then **re-timed** ``t_k = t_first + k h``: the first timestamp stays the
   origin, so every output keeps the recording's time base. Repeated stamps
   therefore never leave zero or sub-millisecond intervals.
2. **Truly irregular clocks** (the uniform clock does not explain the
   stamps): samples closer than :attr:`RepairPolicy.min_interval_s` (1 ms) to
   the previous one are merged (averaged); timestamps that then still go
   backwards make the movement unusable; the rest is **resampled by time**
   onto a uniform grid at the median interval (not-a-knot cubic spline).
3. **Missing samples** — NaN or empty positions and dropped ticks — are
   interpolated (not-a-knot cubic spline through the valid samples) where the
   gap lasts at most :attr:`RepairPolicy.max_gap_s` (50 ms, i.e. 5 samples at
   100 Hz); a longer gap makes the movement unusable ("gap"). Missing samples
   at the very start or end are trimmed (nothing to interpolate from).

Nothing is changed silently: every action is counted in the :class:`Repair`
record, and an unusable movement raises :class:`MovementError` with a reason
and a :attr:`MovementError.category`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armtraj._errors import InputError
from armtraj._validate import shown

__all__ = ["MovementError", "Repair", "RepairPolicy", "repair_samples", "REASON_CATEGORIES"]

#: Categories of the reasons a movement is not used (``summary.json``'s ``skipped_by_reason`` keys).
REASON_CATEGORIES = {
    "bad-row": "a row of the file could not be read (wrong number of fields, text in a number column, empty label)",
    "too-short": "too few samples to filter and segment",
    "gap": "missing samples (NaN, empty or dropped) longer than the repair policy's maximum gap",
    "timestamps": "timestamps that no repair can use (going backwards on an irregular clock, not finite)",
    "sampling-rate": "sampling rate too low for the low-pass filter",
    "not-at-rest": "the recording starts or ends while the hand moves (onset or offset not recorded)",
    "no-movement": "the hand does not move (peak speed below 1 mm/s) or too few samples between onset and offset",
    "out-of-reach": "the hand leaves the subject's reach (check L1, L2, shoulder, facing)",
    "prediction-failed": "a criterion's prediction did not converge",
    "no-arm": "the subject has no arm lengths (--missing-arm skip)",
    "unusable": "any other reason",
}


class MovementError(InputError):
    """A problem with one movement; the message is the reason it cannot be used.

    Parameters
    ----------
    message : str
        The precise reason.
    category : str
        One of :data:`REASON_CATEGORIES` (default ``"unusable"``).
    """

    def __init__(self, message: str, category: str = "unusable"):
        super().__init__(message)
        self.category = category if category in REASON_CATEGORIES else "unusable"


@dataclass(frozen=True)
class RepairPolicy:
    """The limits of :func:`repair_samples` (SI).

    Attributes
    ----------
    max_gap_s : float
        Longest run of missing samples that is interpolated, s (default 0.05).
    max_delay_s : float
        Largest receipt delay of a stamp behind its tick that a uniform clock may
        explain, s (default 0.03: three samples at 100 Hz).
    max_dropped_fraction : float
        Largest fraction of dropped ticks for a uniform clock (default 0.1).
    min_interval_s : float
        Irregular clocks only: samples closer than this to the previous one are
        merged, s (default 0.001).
    uniform_rtol : float
        Intervals equal to the median within this relative tolerance count as
        uniform already (default 1e-6).
    """

    max_gap_s: float = 0.05
    max_delay_s: float = 0.03
    max_dropped_fraction: float = 0.1
    min_interval_s: float = 0.001
    uniform_rtol: float = 1e-6

    def __post_init__(self):
        for name in ("max_gap_s", "max_delay_s", "max_dropped_fraction", "min_interval_s", "uniform_rtol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"{name}: expected a non-negative finite number, got {shown(v)}")

    def to_dict(self) -> dict:
        return {
            "max_gap_s": self.max_gap_s,
            "max_delay_s": self.max_delay_s,
            "max_dropped_fraction": self.max_dropped_fraction,
            "min_interval_s": self.min_interval_s,
        }


@dataclass(frozen=True)
class Repair:
    """What :func:`repair_samples` did to one movement (all counts are samples).

    Attributes
    ----------
    clock : str
        ``"uniform"`` (timestamps used as given), ``"retimed"`` (samples put on
        the uniform clock found behind the stamps) or ``"resampled"``
        (irregular clock, resampled by time).
    interval_s : float
        The sample interval of the repaired movement, s.
    n_read, n_out : int
        Samples read; samples of the repaired movement.
    max_time_correction_ms : float
        Largest change of a timestamp by re-timing, ms (0 if not re-timed).
    n_repeated_stamps, n_backward_stamps : int
        Rows whose stamp equals, or is earlier than, the previous row's.
    n_dropped : int
        Dropped ticks found by re-timing (inserted, then interpolated).
    n_interpolated : int
        Missing samples interpolated (NaN/empty positions and dropped ticks).
    longest_gap_ms : float
        Longest interpolated gap, ms.
    n_trimmed : int
        Missing samples removed at the start and end.
    n_merged : int
        Irregular clock only: samples merged into their predecessor (closer than 1 ms).
    """

    clock: str = "uniform"
    interval_s: float = math.nan
    n_read: int = 0
    n_out: int = 0
    max_time_correction_ms: float = 0.0
    n_repeated_stamps: int = 0
    n_backward_stamps: int = 0
    n_dropped: int = 0
    n_interpolated: int = 0
    longest_gap_ms: float = 0.0
    n_trimmed: int = 0
    n_merged: int = 0

    @property
    def changed(self) -> bool:
        """True if anything was repaired."""
        return self.clock != "uniform" or self.n_interpolated > 0 or self.n_trimmed > 0 or self.n_merged > 0

    def actions(self) -> list[str]:
        """The repairs as short phrases (empty if nothing was repaired)."""
        out = []
        if self.clock == "retimed":
            extra = []
            if self.n_repeated_stamps:
                extra.append(f"{self.n_repeated_stamps} repeated")
            if self.n_backward_stamps:
                extra.append(f"{self.n_backward_stamps} backward")
            why = f" ({', '.join(extra)} stamps)" if extra else ""
            out.append(
                f"re-timed to a uniform {1 / self.interval_s:.6g} Hz clock{why}, max correction "
                f"{self.max_time_correction_ms:.3g} ms"
            )
        elif self.clock == "resampled":
            out.append(f"irregular clock resampled by time at {1 / self.interval_s:.6g} Hz")
        if self.n_merged:
            out.append(f"{self.n_merged} samples < 1 ms apart merged")
        if self.n_dropped:
            out.append(f"{self.n_dropped} dropped samples")
        if self.n_interpolated:
            out.append(f"{self.n_interpolated} missing samples interpolated (longest gap {self.longest_gap_ms:.3g} ms)")
        if self.n_trimmed:
            out.append(f"{self.n_trimmed} missing samples trimmed at the ends")
        return out

    def text(self) -> str:
        """One line: the actions joined by ``"; "``, or ``"none"``."""
        return "; ".join(self.actions()) or "none"

    def to_dict(self) -> dict:
        return {
            "clock": self.clock,
            "interval_s": self.interval_s,
            "n_read": self.n_read,
            "n_out": self.n_out,
            "max_time_correction_ms": self.max_time_correction_ms,
            "n_repeated_stamps": self.n_repeated_stamps,
            "n_backward_stamps": self.n_backward_stamps,
            "n_dropped": self.n_dropped,
            "n_interpolated": self.n_interpolated,
            "longest_gap_ms": self.longest_gap_ms,
            "n_trimmed": self.n_trimmed,
            "n_merged": self.n_merged,
            "text": self.text(),
        }


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True in a 1-d boolean array."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _ticks(s: np.ndarray, fin: np.ndarray, h: float, w: int = 5) -> np.ndarray:
    """Clock ticks of the rows (k[0] = 0, +1 per row, more where samples were dropped).

    A row ``j`` whose stamp is at least 1.5 h after the previous stamp is a
    dropped-sample candidate; the number of dropped ticks is the rise, in units of h,
    of the lower envelope (the minimum) of the offsets ``s_i - i h`` of the ``w`` rows
    after it over that of the ``w`` rows before it. Receipt delays only ever make a
    stamp late, so the minimum over a few rows is the clock itself, whatever the
    delays of held rows; a small error in h only adds the drift over ``w`` rows. A
    candidate with fewer than three rows on either side is not confirmed (a receipt
    delay at the ends of the recording).
    """
    n = len(s)
    idx = np.arange(n)
    off = np.where(fin, s - idx * h, np.nan)
    k = idx.astype(np.int64)
    last = -1
    for j in range(n):
        if not fin[j]:
            continue
        if last >= 0 and s[j] - s[last] >= (j - last + 0.5) * h:
            before = off[max(0, j - w) : j]
            after = off[j : j + w]
            before, after = before[np.isfinite(before)], after[np.isfinite(after)]
            if before.size >= 3 and after.size >= 3:
                jump = int(round((float(np.min(after)) - float(np.min(before))) / h))
                if jump >= 1:
                    k[j:] += jump
                    off[j:] -= jump * h
        last = j
    return k


def _interpolate(t: np.ndarray, xy: np.ndarray, missing: np.ndarray) -> np.ndarray:
    from scipy.interpolate import CubicSpline

    good = ~missing
    out = xy.copy()
    if np.count_nonzero(good) >= 4:
        out[missing] = CubicSpline(t[good], xy[good], axis=0)(t[missing])
    else:
        for j in range(xy.shape[1]):
            out[missing, j] = np.interp(t[missing], t[good], xy[good, j])
    return out


def repair_samples(t, xy, policy: RepairPolicy | None = None, where=None) -> tuple[np.ndarray, np.ndarray, Repair]:
    """Repair one movement's timestamps and missing samples (module docstring).

    Parameters
    ----------
    t : array_like (n,)
        Timestamps as recorded, s (may repeat, go backwards by receipt jitter, or be NaN).
    xy : array_like (n, 2)
        Positions, m; NaN marks a missing sample.
    policy : RepairPolicy, optional
    where : callable, optional
        ``where(k)`` names row ``k`` in messages (e.g. ``"sample 8 (line 12)"``).

    Returns
    -------
    t (m,), xy (m, 2), Repair
        Uniformly sampled (interval ``Repair.interval_s``), finite.

    Raises
    ------
    MovementError
        If the movement cannot be repaired; ``category`` says why (``gap``,
        ``timestamps``, ``too-short``).
    """
    policy = RepairPolicy() if policy is None else policy
    where = where or (lambda k: f"sample {k + 1}")
    s = np.asarray(t, float).reshape(-1)
    p = np.asarray(xy, float)
    n = len(s)
    if p.shape != (n, 2):
        raise MovementError(f"expected t of shape (n,) and xy of shape (n, 2), got {s.shape} and {p.shape}")
    dt = np.diff(s)
    if n < 4:
        # too few samples to find a clock: usable only as they are (later checks say whether enough)
        if n >= 1 and np.all(np.isfinite(s)) and np.all(dt > 0) and np.all(np.isfinite(p)):
            return s.copy(), p.copy(), Repair("uniform", float(np.median(dt)) if n > 1 else math.nan, n, n)
        bad = np.flatnonzero(~(dt > 0))
        why = f"; time is not increasing at {where(int(bad[0]) + 1)}" if bad.size else ""
        raise MovementError(f"too short: {n} samples, too few to repair{why}", "too-short")
    n_rep = int(np.count_nonzero(dt == 0))
    n_back = int(np.count_nonzero(dt < 0))
    fin = np.isfinite(s)
    if np.count_nonzero(fin) < 2:
        raise MovementError("timestamps: fewer than two finite timestamps", "timestamps")
    pos = dt[np.isfinite(dt) & (dt > 0)]
    if pos.size == 0:
        raise MovementError(
            f"timestamps: every timestamp equals {shown(s[fin][0])} s; no sample clock can be found", "timestamps"
        )
    med = float(np.median(pos))
    # The clock interval: median of lag-m differences over m rows. Holds (a zero interval and a
    # double one) and jitter cancel inside the window, which the median of single intervals does not.
    m_lag = max(1, min(10, n // 4))
    lag = (s[m_lag:] - s[:-m_lag]) / m_lag
    lag = lag[np.isfinite(lag) & (lag > 0)]
    h0 = float(np.median(lag)) if lag.size else med
    missing = ~np.all(np.isfinite(p), axis=1)
    uniform = n_rep == 0 and n_back == 0 and fin.all() and bool(np.all(np.abs(dt - med) <= policy.uniform_rtol * med))
    if uniform:
        clock, h, k, correction, n_dropped = "uniform", med, np.arange(n), 0.0, 0
        tt = s
    else:
        h = h0
        for _ in range(3):  # ticks with the current interval, then the least-squares interval of the ticks
            k = _ticks(s, fin, h)
            h_ls = float(np.polyfit(k[fin], s[fin], 1)[0])
            if not (h_ls > 0 and abs(h_ls - h0) < 0.05 * h0):
                break
            h = h_ls
        k = _ticks(s, fin, h)
        c = float(np.min(s[fin] - k[fin] * h))
        delay = s[fin] - (c + k[fin] * h)
        n_dropped = int(k[-1] - (n - 1))
        ok = float(np.max(delay)) <= policy.max_delay_s + 0.25 * h and n_dropped <= policy.max_dropped_fraction * n
        if ok:
            clock = "retimed"
            tt = s[0] + k * h if fin[0] else (c + k * h)
            correction = float(np.max(np.abs(s[fin] - tt[fin]))) * 1e3
            if n_dropped:
                full_t = tt[0] + np.arange(k[-1] + 1) * h
                full_p = np.full((k[-1] + 1, 2), np.nan)
                full_p[k] = p
                tt, p = full_t, full_p
                missing = ~np.all(np.isfinite(p), axis=1)
            # re-timing may only shift the clock by whole receipt delays, never reorder
            if correction > 1e3 * (policy.max_delay_s + h):
                ok = False
        if not ok:
            clock, correction, n_dropped = "resampled", 0.0, 0
    n_merged = 0
    if clock == "resampled":
        keep = fin & ~missing
        ts, ps = s[keep], p[keep]
        rows = np.flatnonzero(keep)
        if len(ts) < 4:
            raise MovementError(f"too short: {len(ts)} samples with a finite time and position", "too-short")
        # merge samples closer than min_interval to the previous kept one (their mean)
        groups = [[0]]
        for i in range(1, len(ts)):
            if ts[i] - ts[groups[-1][0]] < policy.min_interval_s and ts[i] >= ts[groups[-1][0]]:
                groups[-1].append(i)
            else:
                groups.append([i])
        n_merged = sum(len(g) - 1 for g in groups)
        tg = np.array([ts[g].mean() for g in groups])
        pg = np.array([ps[g].mean(axis=0) for g in groups])
        rg = np.array([rows[g[0]] for g in groups])
        back = np.flatnonzero(np.diff(tg) <= 0)
        if back.size:
            j = int(back[0]) + 1
            raise MovementError(
                f"timestamps: t = {shown(tg[j])} s at {where(int(rg[j]))} is before "
                f"{shown(tg[j - 1])} s, "
                "and no uniform clock explains the timestamps (receipt delays above "
                f"{1e3 * policy.max_delay_s:g} ms or more than "
                f"{100 * policy.max_dropped_fraction:g} % dropped samples)",
                "timestamps",
            )
        gaps = np.diff(tg)
        h = float(np.median(gaps))
        big = np.flatnonzero(gaps > policy.max_gap_s + h)
        if big.size:
            j = int(big[0]) + 1
            raise MovementError(
                f"gap: no sample for {1e3 * gaps[j - 1]:.4g} ms before {where(int(rg[j]))} "
                f"(at most {1e3 * policy.max_gap_s:g} ms are interpolated)",
                "gap",
            )
        from scipy.interpolate import CubicSpline

        m = int(math.floor((tg[-1] - tg[0]) / h * (1 + 1e-12))) + 1
        tt = tg[0] + np.arange(m) * h
        p = CubicSpline(tg, pg, axis=0)(tt)
        longest = float(np.max(gaps)) - h if len(gaps) else 0.0
        rep = Repair("resampled", h, n, m, 0.0, n_rep, n_back, 0, 0, 1e3 * max(0.0, longest), 0, n_merged)
        return tt, p, rep
    # missing samples on the uniform (or re-timed) grid
    n_trim = 0
    if missing.any():
        good = np.flatnonzero(~missing)
        if good.size < 4:
            raise MovementError(f"too short: {good.size} samples with a finite position", "too-short")
        lo, hi = int(good[0]), int(good[-1]) + 1
        n_trim = lo + (len(tt) - hi)
        tt, p, missing = tt[lo:hi], p[lo:hi], missing[lo:hi]
    n_interp, longest = 0, 0.0
    if missing.any():
        runs = _runs(missing)
        lengths = [(b - a) * h for a, b in runs]
        j = int(np.argmax(lengths))
        if lengths[j] > policy.max_gap_s * (1 + 1e-9):
            a, b = runs[j]
            raise MovementError(
                f"gap: {b - a} missing samples ({1e3 * lengths[j]:.4g} ms) from t = {tt[a]:.6g} s "
                f"(at most {1e3 * policy.max_gap_s:g} ms are interpolated)",
                "gap",
            )
        p = _interpolate(tt, p, missing)
        n_interp, longest = int(np.count_nonzero(missing)), 1e3 * float(max(lengths))
    rep = Repair(
        clock,
        float(h),
        n,
        len(tt),
        float(correction),
        n_rep,
        n_back,
        int(n_dropped),
        n_interp,
        longest,
        n_trim,
        n_merged,
    )
    return np.asarray(tt, float), np.asarray(p, float), rep
