"""Figures of solve results (needs matplotlib: ``pip install 'armtraj[plot]'``).

The summary figure of a point-to-point result (:func:`build_figure`) and of a
via-point result (:func:`build_via_figure`) has five panels:

* the workspace: the shoulder at the origin, the arm drawn at its start and
  end postures, the hand path with its start and end (and the numbered via
  points) marked;
* against time: the tangential hand speed (m/s), the joint angles (deg), the
  joint torques of Eq. (7) (N·m) with the viscosity B of the result, and the
  torque rate dτ/dt (N·m/s), whose squared integral is the torque-change
  cost. Via times are vertical lines on every time panel.

Every panel is also a function of its own (:func:`workspace_panel`,
:func:`speed_panel`, :func:`joint_angles_panel`, :func:`torque_panel`,
:func:`torque_rate_panel`) that draws on a given ``ax=`` and returns it; the
multi-panel builders draw on a given ``fig=`` (an empty Figure or SubFigure)
and return it. :func:`build_comparison_figure` draws several results of one
movement; :func:`build_time_convergence_figure` the via-time optimization.

matplotlib is imported only when a figure is made. Files are written by
:func:`armtraj.plotting._figure.write_figure` in the format of their
extension (``.png``, ``.pdf``, ``.svg``) at ``dpi`` dots per inch.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from armtraj._model.kinematics import plane_offset
from armtraj.plotting._figure import (
    equal_axes,
    figure_bytes,
    log_ticks,
    require_matplotlib,
    target_axes,
    target_figure,
    wrap_title,
    write_figure,
)

__all__ = [
    "plot_result",
    "render_png",
    "build_figure",
    "require_matplotlib",
    "plot_comparison",
    "build_comparison_figure",
    "plot_via",
    "build_via_figure",
    "render_via_png",
    "plot_time_convergence",
    "build_time_convergence_figure",
    "render_time_convergence_png",
    "workspace_panel",
    "speed_panel",
    "joint_angles_panel",
    "torque_panel",
    "torque_rate_panel",
]

# Cost units as mathtext (the JSON output spells them in ASCII under "units").
_COST_UNITS_TEX = {
    "hand-jerk": r"$\mathrm{m^2/s^5}$",
    "angle-jerk": r"$\mathrm{rad^2/s^5}$",
    "torque-change": r"$\mathrm{N^2\,m^2/s}$",
    "commanded-torque-change": r"$\mathrm{N^2\,m^2/s}$",
}

# Dense sampling for smooth curves whatever the result's own number of samples.
_N_PLOT = 401

# Joint colours and line styles, the same on every joint panel.
_JOINTS = (("shoulder joint (θ₁, τ₁)", "tab:purple", "-"), ("elbow joint (θ₂, τ₂)", "tab:olive", "--"))
_VIA_COLOUR = "tab:green"

# Figure size of the five-panel summary (inches).
_SUMMARY_SIZE = (13.0, 7.2)


def _times(result: Any) -> np.ndarray:
    """Plot times (s): uniform, plus the breakpoints (via times) so kinks are drawn where they are."""
    t = np.linspace(0.0, result.duration, _N_PLOT)
    bp = getattr(result.trajectory, "breakpoints", ())
    return np.union1d(t, np.clip(np.asarray(bp, dtype=float), 0.0, result.duration))


def _curves(result: Any):
    """Times (s), hand path (m) and speed (m/s) to draw."""
    traj = getattr(result, "trajectory", None)
    if traj is not None:
        t = _times(result)
        return t, np.asarray(traj.hand(t)), np.asarray(traj.speed(t))
    return np.asarray(result.t), np.asarray(result.hand), np.asarray(result.speed)


def _elbow(result: Any, theta: np.ndarray) -> np.ndarray:
    # Link 1 alone: the forward kinematics of docs/conventions.md with L2 = 0; the
    # plane offset turns the sagittal angle (from hanging down) into the
    # horizontal-plane formula.
    a = theta[0] + plane_offset(result.plane)
    return result.arm.L1 * np.array([np.cos(a), np.sin(a)])


def _second(result: Any) -> str:
    return "z" if result.plane == "sagittal" else "y"


def _via(result: Any):
    via = getattr(result, "via_hand", None)
    times = getattr(result, "via_times", None)
    if via is None or times is None:
        return np.zeros((0, 2)), np.zeros(0)
    return np.asarray(via, dtype=float).reshape(-1, 2), np.asarray(times, dtype=float).ravel()


def _mark_via_times(ax, result: Any, label: bool = False) -> None:
    for k, tv in enumerate(_via(result)[1], start=1):
        ax.axvline(tv, color=_VIA_COLOUR, ls="--", lw=1.1, label="via times" if label and k == 1 else None)


def _time_axes(ax, result: Any, ylabel: str, title: str) -> None:
    ax.set_xlim(0.0, result.duration)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    ax.grid(True, alpha=0.3)


def _viscosity_text(B: np.ndarray) -> str:
    B = np.asarray(B, dtype=float).reshape(2, 2)
    if not np.any(B):
        return "B = 0"
    return "B = [[{:.3g}, {:.3g}], [{:.3g}, {:.3g}]] N·m·s/rad".format(*B.ravel())


# -- the panels ------------------------------------------------------------------------------


def workspace_panel(result: Any, ax=None):
    """The workspace of a result: shoulder, arm at start and end, hand path, start/end/via points marked.

    Parameters
    ----------
    result : SolveResult or ViaResult
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new figure with one axes.

    Returns
    -------
    matplotlib.axes.Axes
        Equal axes in m (x, and y or z in the sagittal plane), shoulder at
        the origin. Lines are labelled ``start posture``, ``end posture``,
        ``hand path``, ``shoulder``, ``start``, ``end`` and ``via points``
        (numbered 1, 2, ... in the order they are passed).
    """
    require_matplotlib()
    ax = target_axes(ax, 5.5, 5.0)
    _, hand, _ = _curves(result)
    theta = np.asarray(result.theta)
    hand_samples = np.asarray(result.hand)
    # The arm as shoulder -> elbow -> hand polylines (drawn first: fig.axes[0].lines[0] is the start posture).
    for th, p, colour, label in (
        (theta[0], hand_samples[0], "tab:blue", "start posture"),
        (theta[-1], hand_samples[-1], "tab:red", "end posture"),
    ):
        e = _elbow(result, th)
        ax.plot([0.0, e[0], p[0]], [0.0, e[1], p[1]], "-o", color=colour, lw=2.5, ms=4, alpha=0.55, label=label)
    ax.plot(hand[:, 0], hand[:, 1], "k-", lw=1.6, label="hand path")
    ax.plot([0.0], [0.0], "ks", ms=8, label="shoulder")
    ax.plot([hand_samples[0, 0]], [hand_samples[0, 1]], "o", color="tab:blue", ms=10, mfc="none", mew=2, label="start")
    ax.plot([hand_samples[-1, 0]], [hand_samples[-1, 1]], "s", color="tab:red", ms=10, mfc="none", mew=2, label="end")
    via, _ = _via(result)
    if len(via):
        ax.plot(via[:, 0], via[:, 1], "D", color=_VIA_COLOUR, ms=8, label="via points")
        for k, p in enumerate(via, start=1):
            ax.annotate(str(k), p, xytext=(6, 6), textcoords="offset points", color=_VIA_COLOUR, fontweight="bold")
    equal_axes(ax)
    ax.set_xlabel("x (m), to the right" if result.plane == "horizontal" else "x (m), forward")
    ax.set_ylabel("y (m), forward" if result.plane == "horizontal" else "z (m), up")
    ax.set_title(f"workspace ({result.plane} plane)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    return ax


def speed_panel(result: Any, ax=None):
    """Tangential hand speed (m/s) against time (s), via times as dashed lines; returns the Axes.

    The speed line is labelled ``speed``; the only vertical lines are the via times.
    """
    require_matplotlib()
    ax = target_axes(ax)
    t, _, speed = _curves(result)
    ax.plot(t, speed, "k-", lw=1.6, label="speed")
    _mark_via_times(ax, result, label=True)
    ax.set_ylim(bottom=0.0)
    _time_axes(ax, result, "speed (m/s)", "tangential hand speed")
    return ax


def _joint_panel(ax, result, t, values, ylabel, title, zero_line=False):
    for (name, colour, ls), v in zip(_JOINTS, values.T, strict=True):
        ax.plot(t, v, ls=ls, color=colour, lw=1.6, label=name)
    if zero_line:
        ax.axhline(0.0, color="0.6", lw=0.8)
    _mark_via_times(ax, result)
    _time_axes(ax, result, ylabel, title)
    return ax


def joint_angles_panel(result: Any, ax=None):
    """Shoulder and elbow angles (deg, docs/conventions.md) against time (s); returns the Axes."""
    require_matplotlib()
    ax = target_axes(ax)
    t = _times(result)
    th = np.degrees(np.asarray(result.trajectory.theta(t)))
    return _joint_panel(ax, result, t, th, "joint angle (deg)", "joint angles θ")


def torque_panel(result: Any, ax=None):
    """Joint torques of Eq. (7) (N·m) with the result's viscosity B, against time (s); returns the Axes."""
    require_matplotlib()
    ax = target_axes(ax)
    t = _times(result)
    B = np.asarray(result.viscosity, dtype=float)
    tau = np.asarray(result.trajectory.torque(t, B=B))
    title = "joint torques τ (Eq. 7" + (", with the viscosity B)" if np.any(B) else ", B = 0)")
    return _joint_panel(ax, result, t, tau, "torque (N·m)", title, zero_line=True)


def torque_rate_panel(result: Any, ax=None):
    """Torque rate dτ/dt (N·m/s) with the result's viscosity B, against time (s); returns the Axes.

    ½∫(dτ₁/dt)² + (dτ₂/dt)² dt is the torque-change cost (B = 0) or the
    commanded-torque-change cost (B of the result).
    """
    require_matplotlib()
    ax = target_axes(ax)
    t = _times(result)
    rate = np.asarray(result.trajectory.torque_rate(t, B=np.asarray(result.viscosity, dtype=float)))
    return _joint_panel(ax, result, t, rate, "torque rate (N·m/s)", "torque rate dτ/dt", zero_line=True)


# -- the summary figures ---------------------------------------------------------------------


def _summary(result: Any, fig, title: str, caption: str):
    fig = target_figure(fig, *_SUMMARY_SIZE)
    # A third, axis-less row holds the legend of every panel and the caption: they never cover data,
    # and the constrained layout sizes it with the rest.
    gs = fig.add_gridspec(3, 3, width_ratios=[1.35, 1.0, 1.0], height_ratios=[1.0, 1.0, 0.3])
    ax_ws = fig.add_subplot(gs[:2, 0])
    ax_v = fig.add_subplot(gs[0, 1])
    ax_th = fig.add_subplot(gs[0, 2], sharex=ax_v)
    ax_tau = fig.add_subplot(gs[1, 1], sharex=ax_v)
    ax_r = fig.add_subplot(gs[1, 2], sharex=ax_v)
    ax_note = fig.add_subplot(gs[2, :])
    ax_note.set_axis_off()
    workspace_panel(result, ax_ws)
    speed_panel(result, ax_v)
    joint_angles_panel(result, ax_th)
    torque_panel(result, ax_tau)
    torque_rate_panel(result, ax_r)
    for a in (ax_v, ax_th):
        a.set_xlabel("")
    handles = ax_ws.get_legend_handles_labels()[0] + ax_th.get_legend_handles_labels()[0]
    handles += [h for h in ax_v.get_legend_handles_labels()[0] if h.get_label() == "via times"]
    ax_note.legend(
        handles,
        [h.get_label() for h in handles],
        loc="upper center",
        ncols=(len(handles) + 1) // 2,
        fontsize="small",
        frameon=False,
    )
    width = fig.get_size_inches()[0] if hasattr(fig, "get_size_inches") else _SUMMARY_SIZE[0]
    ax_note.text(
        0.5,
        0.0,
        wrap_title(caption, width, 9.0),
        fontsize=9,
        color="0.25",
        ha="center",
        va="bottom",
        transform=ax_note.transAxes,
    )
    fig.suptitle(wrap_title(title, width))
    return fig


def _caption(result: Any) -> str:
    B = np.asarray(result.viscosity, dtype=float)
    rule = {
        "commanded-torque-change": "commanded torque change: τ includes the viscous torque Bθ′",
        "torque-change": "torque change: B = 0 by definition",
    }.get(result.criterion, "the criterion does not involve torques; τ is evaluated with the B shown")
    ref = "from +x" if result.plane == "horizontal" else "from hanging down"
    return (
        f"Shoulder at the origin; the arm is at rest at start and end. Angles: shoulder {ref}, elbow relative "
        f"to the upper arm. Torques τ: Eq. (7) of Wada et al. 2001 with {_viscosity_text(B)} ({rule}); "
        "the torque-change costs are ½∫Σ(dτᵢ/dt)² dt."
    )


def build_figure(result: Any, fig=None):
    """The five-panel summary figure of a point-to-point result (not saved).

    Parameters
    ----------
    result : SolveResult
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on (e.g. one of ``Figure.subfigures()``);
        default a new 13 x 7.2 inch Figure on its own Agg canvas.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
        ``fig.axes``: [0] the workspace (m), [1] the speed (m/s), [2] the
        joint angles (deg), [3] the joint torques (N·m), [4] the torque rate
        (N·m/s), all against time (s). The title gives the criterion, the
        duration and the cost with its units; a caption at the bottom says
        which viscosity the torques include.
    """
    require_matplotlib()
    unit = _COST_UNITS_TEX.get(result.criterion, "")
    title = f"{result.criterion}, {result.plane} plane:  T = {result.duration:g} s,  cost = {result.cost:.5g} {unit}"
    return _summary(result, fig, title, _caption(result))


def render_png(result: Any, dpi: float | None = None) -> bytes:
    """The summary figure of a result as PNG bytes (see :func:`build_figure`)."""
    return figure_bytes(build_figure(result), "png", dpi)


def plot_result(result: Any, path: str | os.PathLike, dpi: float | None = None) -> None:
    """Write the summary figure of a result to a file, atomically.

    Parameters
    ----------
    result : SolveResult
    path : str or path-like
        Output file, ``.png``, ``.pdf`` or ``.svg``; its directory must exist.
    dpi : float, optional
        Dots per inch (default 150; 20 to 1200).

    Raises
    ------
    InputError
        If the extension or dpi is not accepted, the directory does not exist
        or is not writable, or matplotlib is not installed.
    """
    write_figure(path, lambda: build_figure(result), dpi=dpi)


_CRITERION_STYLE = {
    "hand-jerk": ("HJ", "tab:gray", "--"),
    "angle-jerk": ("AJ", "tab:green", "-."),
    "torque-change": ("TC", "tab:orange", ":"),
    "commanded-torque-change": ("CTC", "tab:blue", "-"),
}


def build_comparison_figure(results, title: str | None = None, fig=None):
    """Paths and speed profiles of several results of the same movement on one figure.

    Parameters
    ----------
    results : sequence of SolveResult
        Typically the four criteria for one start, end and duration.
    title : str, optional
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on; default a new 11 x 5 inch Figure.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
        ``fig.axes[0]``: the hand paths (m) with the arm at start and end and
        the start and end marked; ``fig.axes[1]``: the speeds (m/s) against
        time (s). One legend, below the panels.
    """
    require_matplotlib()
    results = list(results)
    first = results[0]
    fig = target_figure(fig, 11.0, 5.0)
    ax, ax_v = fig.subplots(1, 2, width_ratios=[1.15, 1.0])
    theta = np.asarray(first.theta)
    for th, p, colour, label in (
        (theta[0], first.hand[0], "0.55", "start posture"),
        (theta[-1], first.hand[-1], "0.25", "end posture"),
    ):
        e = _elbow(first, th)
        ax.plot([0.0, e[0], p[0]], [0.0, e[1], p[1]], "-o", color=colour, lw=2, ms=4, alpha=0.6, label=label)
    ax.plot([0.0], [0.0], "ks", ms=8, label="shoulder")
    for r in results:
        short, colour, ls = _CRITERION_STYLE.get(r.criterion, (r.criterion, None, "-"))
        t, hand, speed = _curves(r)
        ax.plot(hand[:, 0], hand[:, 1], ls=ls, color=colour, lw=1.8, label=short)
        ax_v.plot(t, speed, ls=ls, color=colour, lw=1.8, label=short)
    ax.plot(*first.hand[0], "o", color="k", ms=10, mfc="none", mew=2, label="start")
    ax.plot(*first.hand[-1], "s", color="k", ms=10, mfc="none", mew=2, label="end")
    equal_axes(ax)
    ax.set_xlabel("x (m)")
    ax.set_ylabel(f"{_second(first)} (m)")
    ax.set_title(f"hand paths ({first.plane} plane), shoulder at the origin", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax_v.set_xlim(0.0, first.duration)
    ax_v.set_ylim(bottom=0.0)
    ax_v.set_xlabel("time (s)")
    ax_v.set_ylabel("speed (m/s)")
    ax_v.set_title("tangential hand speed", fontsize="medium")
    ax_v.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize="small", frameon=False)
    fig.suptitle(wrap_title(title or f"{len(results)} criteria, T = {first.duration:g} s", 11.0))
    return fig


def plot_comparison(results, path: str | os.PathLike, title: str | None = None, dpi: float | None = None) -> None:
    """Write :func:`build_comparison_figure` to a file (``.png``, ``.pdf``, ``.svg``), atomically."""
    write_figure(path, lambda: build_comparison_figure(results, title), dpi=dpi)


# -- via-point movements ---------------------------------------------------------------------

# Units of the paper's dt'_i = (1/t_i) * integral of the cost integrand over segment i: cost units per s.
_DT_PRIME_UNITS_TEX = {
    "hand-jerk": r"$\mathrm{m^2/s^6}$",
    "angle-jerk": r"$\mathrm{rad^2/s^6}$",
    "torque-change": r"$\mathrm{N^2\,m^2/s^2}$",
    "commanded-torque-change": r"$\mathrm{N^2\,m^2/s^2}$",
}


def _times_label(result: Any) -> str:
    method = getattr(result, "times_method", "given")
    if method == "wada2004":
        topts = getattr(result, "request", {}).get("time_options")
        beta = getattr(topts, "beta", None)
        return f"wada2004, β = {beta:g} s" if beta is not None else "wada2004"
    return method


def build_via_figure(result: Any, fig=None):
    """The five-panel summary figure of a via-point result (:class:`armtraj.ViaResult`), not saved.

    As :func:`build_figure`, with the via points marked and numbered on the
    workspace (``fig.axes[0]``) and the via times as dashed vertical lines on
    the four time panels (``fig.axes[1:]``; on the speed panel they are the
    only vertical lines). The title gives the criterion, the number of via
    points, the duration, the cost with its units, the via-time method and the
    via times.

    Parameters
    ----------
    result : ViaResult
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on; default a new 13 x 7.2 inch Figure.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
    """
    require_matplotlib()
    via, via_t = _via(result)
    n = len(via)
    unit = _COST_UNITS_TEX.get(result.criterion, "")
    vt = ", ".join(f"{t:.4g}" for t in via_t)
    how = _times_label(result) + ("" if getattr(result, "time_converged", True) else ", NOT converged: last iterate")
    title = (
        f"{result.criterion} through {n} via point{'s' if n != 1 else ''}, {result.plane} plane:  "
        f"T = {result.duration:g} s,  cost = {result.cost:.5g} {unit},  via times {vt}\u00a0s ({how})"
    )
    return _summary(result, fig, title, _caption(result))


def render_via_png(result: Any, dpi: float | None = None) -> bytes:
    """:func:`build_via_figure` as PNG bytes."""
    return figure_bytes(build_via_figure(result), "png", dpi)


def plot_via(result: Any, path: str | os.PathLike, dpi: float | None = None) -> None:
    """Write :func:`build_via_figure` of a via-point result to a file (``.png``, ``.pdf``, ``.svg``), atomically.

    Raises
    ------
    InputError
        If the extension or dpi is not accepted, the directory does not exist
        or is not writable, or matplotlib is not installed.
    """
    write_figure(path, lambda: build_via_figure(result), dpi=dpi)


def build_time_convergence_figure(result: Any, fig=None):
    """The via-time optimization of a :class:`armtraj.ViaResult`, per iteration (not saved).

    Left (``fig.axes[0]``): the total cost (``result.cost_history``, units
    of the criterion) against the iteration (0 = the initial via times), the
    final cost dotted. Right (``fig.axes[1]``): the standard deviation of the
    paper's Δt'ᵢ = (1/tᵢ)∫ F dt over the segments (``result.dt_std_history``,
    cost units per s, log scale when positive), as in Figs. 7 and 11 of Wada &
    Kawato 2004: it goes to zero when the paper's iteration converges.

    Parameters
    ----------
    result : ViaResult
    fig : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw on; default a new 10 x 4.4 inch Figure.

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
    """
    require_matplotlib()
    from matplotlib.ticker import MaxNLocator

    cost = np.asarray(result.cost_history, dtype=float)
    std = np.asarray(result.dt_std_history, dtype=float)
    fig = target_figure(fig, 10.0, 4.4)
    ax_c, ax_s = fig.subplots(1, 2)
    ax_c.plot(np.arange(len(cost)), cost, "o-", color="tab:blue", ms=4, lw=1.5)
    ax_c.axhline(result.cost, color="0.5", ls=":", lw=1)
    ax_c.set_xlabel("iteration")
    ax_c.set_ylabel(f"total cost ({_COST_UNITS_TEX.get(result.criterion, '')})")
    ax_c.set_title(f"total cost (dotted: final, {result.cost:.5g})", fontsize="medium")
    ax_s.plot(np.arange(len(std)), std, "o-", color="tab:orange", ms=4, lw=1.5)
    finite = std[np.isfinite(std)]
    log = finite.size > 0 and bool(np.all(finite > 0))
    if log:
        ax_s.set_yscale("log")
    ax_s.set_xlabel("iteration")
    ax_s.set_ylabel(f"std of Δt'ᵢ ({_DT_PRIME_UNITS_TEX.get(result.criterion, '')})")
    ax_s.set_title("standard deviation of Δt'ᵢ over the segments", fontsize="medium")
    for a in (ax_c, ax_s):
        a.grid(True, which="both", alpha=0.3)
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    if log:
        log_ticks(ax_s)
    ok = "converged" if getattr(result, "time_converged", True) else "NOT converged"
    vt = ", ".join(f"{t:.4g}" for t in np.ravel(result.via_times))
    width = fig.get_size_inches()[0] if hasattr(fig, "get_size_inches") else 10.0
    fig.suptitle(
        wrap_title(
            f"{result.criterion}, T = {result.duration:g} s, via times: {_times_label(result)}, "
            f"{result.time_iterations} iterations, {ok}\nfinal via times {vt} s",
            width,
        )
    )
    return fig


def render_time_convergence_png(result: Any, dpi: float | None = None) -> bytes:
    """:func:`build_time_convergence_figure` as PNG bytes."""
    return figure_bytes(build_time_convergence_figure(result), "png", dpi)


def plot_time_convergence(result: Any, path: str | os.PathLike, dpi: float | None = None) -> None:
    """Write :func:`build_time_convergence_figure` to a file (``.png``, ``.pdf``, ``.svg``), atomically."""
    write_figure(path, lambda: build_time_convergence_figure(result), dpi=dpi)
