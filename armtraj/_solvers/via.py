r"""Movements through via points: fixed via times, and via-time optimization (Wada & Kawato 2004).

:func:`solve_via` plans a movement through via points for any criterion.
With ``times="given"`` the via times are those given; otherwise they are
optimized with the total duration fixed:

``wada2004``
    The paper's iteration (Eqs. 6–7 of Wada & Kawato 2004): with
    :math:`\Delta t'_i = \frac{1}{t_i}\int_{seg\ i}\sum_k(\dot\tau_k)^2 dt` (for
    the kinematic criteria, the same with their own integrand) and
    :math:`\varepsilon = \beta/\sum_i\Delta t'_i` (β = 0.65 s), each segment
    is lengthened by :math:`\Delta t_i = \varepsilon\Delta t'_i`, then all
    are scaled back to the total duration,
    :math:`t_i \leftarrow (t_i + \Delta t_i)\,t_f/(t_f + \sum\Delta t_i)`;
    repeated until the via times move by less than ``time_tol``. The total
    cost and the standard deviation of the :math:`\Delta t'_i` are recorded
    per iteration (the paper's Figs. 7 and 11).
``optimal``
    The minimum of the total optimal cost :math:`C^*(t_1, \dots, t_n)` over
    the segment durations with their sum fixed. The derivative of the
    optimal cost with respect to each segment duration comes from the
    envelope theorem at no extra solve (:meth:`armtraj._solvers.plan.Planner.duration_gradient`);
    the durations are parametrized as :math:`t_f\,\mathrm{softmax}(z)` (positive,
    summing to :math:`t_f`) and z is found by BFGS. At the optimum all
    :math:`\partial C^*/\partial t_i` are equal (the paper's Eq. 19); the
    paper's iteration can stop where they are not (its condition (B)).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from armtraj._parallel import single_thread_blas
from armtraj._errors import ConvergenceError, InputError
from armtraj._model.kinematics import check_elbow, forward_kinematics, inverse_kinematics
from armtraj._model.criteria import criterion_viscosity
from armtraj._model.viscosity import tau_of
from armtraj._solvers import frames
from armtraj._solvers.options import SolverOptions, TimeOptions, resolve_options
from armtraj._solvers.plan import Planner, Start, plan_duration_gradient
from armtraj._solvers.point_to_point import (
    Deferred,
    LazySamples,
    SolveResult,
    check_state,
    common_inputs,
    defer_fields,
    outcome_fields,
    solve,
    trajectory_limit_fields,
)
from armtraj._solvers.status import Status
from armtraj._trajectory import PiecewiseTrajectory
from armtraj._validate import choice, positive_finite, shown

__all__ = ["solve_via", "ViaResult", "replan", "rescale", "random_via_times"]

TIMES = ("given", "wada2004", "optimal")
INITIAL = ("uniform", "random", "given")


@dataclass(frozen=True)
class ViaResult(SolveResult):
    """A :class:`SolveResult` through via points, with the via times and their optimization.

    The attributes of :class:`SolveResult`, and these:

    Attributes
    ----------
    via_times : ndarray (n_via,)
        Times (s) at which the via points are passed.
    via_hand : ndarray (n_via, 2)
        Hand positions of the via points (m).
    via_angles : ndarray (n_via, 2)
        Postures at the via points (rad).
    segment_costs : ndarray (n_via + 1,)
        The criterion's cost on each segment (units of ``cost``).
    times_method : str
        ``given``, ``wada2004`` or ``optimal``.
    initial_times : ndarray (n_via,)
        Via times the optimization started from (s).
    time_iterations : int
        Iterations of the via-time optimization (0 for given times).
    time_converged : bool
    cost_history : list of float
        Total cost per time iteration (the first entry at the initial times).
    dt_std_history : list of float
        Standard deviation of the paper's Δt'ᵢ per time iteration.
    duration_gradient : ndarray (n_via + 1,)
        ∂C*/∂tᵢ of the total optimal cost with respect to each segment's
        duration at the final times (equal at the optimum).
    knot_jumps : ndarray (n_via, 5)
        Largest jump over both joints of the joint-angle derivatives of
        orders 0–4 at each via point (rad/s^n); ~0 at an optimum.
    solve_status : str
        Status of the final trajectory solve alone (``status`` also covers
        the time optimization).
    """

    via_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    via_hand: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    via_angles: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    segment_costs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    times_method: str = "given"
    initial_times: np.ndarray | None = None
    time_iterations: int = 0
    time_converged: bool = True
    cost_history: list = field(default_factory=list, repr=False)
    dt_std_history: list = field(default_factory=list, repr=False)
    duration_gradient: np.ndarray | None = None
    knot_jumps: np.ndarray | None = None
    solve_status: str = ""
    request: dict = field(default_factory=dict, repr=False, compare=False)

    def to_dict(self, orient: str = "document") -> Any:
        """JSON-ready dict of plain Python values (see :meth:`SolveResult.to_dict`).

        ``orient="document"`` adds the via-point keys of ``armtraj via``'s JSON;
        ``"list"`` and ``"records"`` give the samples of :meth:`to_dataframe`.
        """
        if frames.check_orient(orient) != "document":
            return frames.frame_dict(self.to_dataframe(), orient)
        d = super().to_dict()
        d.update(
            frames.plain(
                {
                    "via_times": np.asarray(self.via_times).tolist(),
                    "via": [
                        {"t": float(t), "x": float(p[0]), "y": float(p[1])}
                        for t, p in zip(self.via_times, self.via_hand, strict=True)
                    ],
                    "via_angles": np.asarray(self.via_angles).tolist(),
                    "segment_costs": np.asarray(self.segment_costs).tolist(),
                    "times_method": self.times_method,
                    "initial_times": np.asarray(self.initial_times).tolist(),
                    "time_iterations": self.time_iterations,
                    "time_converged": self.time_converged,
                    "cost_history": list(self.cost_history),
                    "dt_std_history": list(self.dt_std_history),
                    "duration_gradient": np.asarray(self.duration_gradient).tolist(),
                    "knot_jumps": np.asarray(self.knot_jumps).tolist(),
                    "solve_status": self.solve_status,
                }
            )
        )
        cu = d["units"]["cost"]
        d["units"].update(
            {
                "via_times": "s",
                "via": "t in s, x and y in m",
                "via_angles": "rad",
                "segment_costs": cu,
                "cost_history": cu,
                "initial_times": "s",
                "dt_std_history": f"({cu})/s",
                "duration_gradient": f"({cu})/s",
                "knot_jumps": "rad/s^n for n = 0..4",
            }
        )
        return d

    def to_dataframe(self):
        """The samples as a tidy :class:`pandas.DataFrame`: the columns of
        :meth:`SolveResult.to_dataframe` plus ``segment`` (0 before the first via point; a
        sample at a via time belongs to the segment it ends). ``df.attrs`` adds
        ``via_times_s``, ``times_method``, ``time_iterations``, ``time_converged`` and
        ``solve_status``.

        Returns
        -------
        pandas.DataFrame
            Shape (n_samples, 19).
        """
        return frames.via_frame(self)

    def via_points_frame(self):
        """One row per via point: ``via`` (1, 2, ...), ``t_s``, ``x_m``, ``y_m`` (``z_m`` in
        the sagittal plane), ``shoulder_rad``, ``elbow_rad``, ``initial_t_s`` (where the
        via-time optimization started).

        Returns
        -------
        pandas.DataFrame
            Shape (n_via, 7).
        """
        return frames.via_points_frame(self)

    def segments_frame(self):
        """One row per segment: ``segment``, ``t_start_s``, ``t_end_s``, ``duration_s``,
        ``cost`` (units of :attr:`cost`) and ``duration_gradient`` (∂C*/∂tᵢ, units of
        ``cost`` per s).

        Returns
        -------
        pandas.DataFrame
            Shape (n_via + 1, 6).
        """
        return frames.segments_frame(self)

    def __repr__(self) -> str:
        return frames.via_repr(self)

    def _repr_html_(self) -> str:
        return frames.solve_html(self)


defer_fields(ViaResult, ("knot_jumps", "duration_gradient"))


def _via_points(arm, plane, via, via_angles):
    """(joint (n, 2), hand (n, 2)) of the via points given in hand or joint space."""
    if via is not None and via_angles is not None:
        raise InputError("give via points either as hand positions (via) or as postures (via_angles), not both")
    if via_angles is not None:
        try:
            a = np.asarray(via_angles, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"via_angles: expected an (n, 2) array of postures (rad), got {shown(via_angles)}"
            ) from None
        if a.ndim != 2 or a.shape[1] != 2:
            raise InputError(f"via_angles: expected an (n, 2) array of postures (rad), got shape {a.shape}")
        th = np.stack([check_elbow(row, f"via_angles[{k}]") for k, row in enumerate(a)]) if len(a) else a
        return th, forward_kinematics(arm, th, plane)
    try:
        p = np.asarray([] if via is None else via, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"via: expected an (n, 2) array of hand positions (m), got {shown(via)}") from None
    if p.size == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError(f"via: expected an (n, 2) array of hand positions (m), got shape {p.shape}")
    try:
        # all at once (the same ufuncs elementwise: the same angles as one point at a time)
        th = inverse_kinematics(arm, p, plane, "via")
    except InputError:
        # one at a time, for the message that names the first point that cannot be reached
        th = np.stack([inverse_kinematics(arm, row, plane, f"via point {k + 1}") for k, row in enumerate(p)])
    return th, p


def _check_times(via_times, n_via, T) -> np.ndarray:
    t = np.atleast_1d(np.asarray(via_times, dtype=float))
    if t.ndim != 1 or len(t) != n_via:
        raise InputError(f"via_times: expected {n_via} time(s), one per via point, got {len(t)}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"via_times: expected finite times (s), got {t.tolist()}")
    full = np.concatenate([[0.0], t, [T]])
    if np.any(np.diff(full) <= 0):
        raise InputError(f"via_times: {t.tolist()} s must be strictly increasing inside (0, {T:g}) s")
    return t


def _initial_times(initial, via_times, n_via, T, seed, min_fraction):
    if initial == "given":
        if via_times is None:
            raise InputError("initial_times='given' needs via_times")
        return _check_times(via_times, n_via, T)
    if initial == "uniform":
        return np.linspace(0.0, T, n_via + 2)[1:-1]
    return random_via_times(np.random.default_rng(seed), n_via, T, min_fraction)


def random_via_times(rng: np.random.Generator, n_via: int, T: float, min_fraction: float) -> np.ndarray:
    """Random via times (s) in (0, T): random segment durations, none shorter than
    ``min_fraction`` of the mean duration T / (n_via + 1), so ordered and never inverted.

    The durations are ``min_fraction + (1 - min_fraction)(n_via + 1) w / sum(w)`` of the
    mean with w uniform in [0, 1): they sum to T.
    """
    w = rng.uniform(0.0, 1.0, n_via + 1)
    h = min_fraction + (1.0 - min_fraction) * (n_via + 1) * w / w.sum()
    h = h / h.sum() * T
    return np.cumsum(h)[:-1]


def solve_via(
    criterion: str,
    start=None,
    end=None,
    duration=None,
    via=None,
    *,
    via_times=None,
    via_angles=None,
    start_angles=None,
    end_angles=None,
    times: str | None = None,
    initial_times: str | None = None,
    seed: int | None = None,
    plane: str = "horizontal",
    arm=None,
    viscosity=None,
    method: str | None = None,
    basis_size=None,
    start_state=None,
    end_state=None,
    samples: int = 101,
    options: SolverOptions | None = None,
    time_options: TimeOptions | None = None,
    throw: bool = True,
    progress=None,
    warm_start: SolveResult | None = None,
) -> ViaResult:
    r"""Optimal trajectory through via points, with given or optimized via times.

    Parameters
    ----------
    criterion : str
        ``hand-jerk``, ``angle-jerk``, ``torque-change``,
        ``commanded-torque-change`` (or hj, aj, tc, ctc).
    start, end : array_like (2,)
        Hand positions (m), or ``start_angles``/``end_angles`` (rad).
    duration : float
        Total movement time T (s).
    via : array_like (n, 2)
        Via-point hand positions (m); or ``via_angles`` (n, 2) postures (rad).
    via_times : array_like (n,), optional
        Times (s) strictly increasing inside (0, T): the times themselves
        (``times="given"``, the default when they are given) or the start of
        an optimization (``initial_times="given"``).
    times : {"given", "wada2004", "optimal"}, optional
        Default ``"given"`` when ``via_times`` are given, else ``"optimal"``.
    initial_times : {"uniform", "random", "given"}, optional
        Where an optimization starts: equal segment durations, random ones
        (``seed``), or ``via_times``. Default ``"given"`` when ``via_times``
        are given, else ``"uniform"``.
    plane, arm, viscosity, method, basis_size, start_state, end_state, samples, options, throw
        As for :func:`armtraj.solve` (``method`` must be ``galerkin`` with
        via points).
    time_options : TimeOptions, optional
    progress : callable, optional
        Called as ``progress(iteration, max_iter, cost)`` after every
        iteration of a via-time optimization (``iteration`` counts from 1 and
        can exceed ``time_options.max_iter`` when the Gomi–Osu viscosity's
        outer loop of ``times="optimal"`` runs several rounds); not called
        for given times. For progress bars; it must not raise.
    warm_start : SolveResult, optional
        A solved movement nearby to start from (the same through one via
        point moved, say, as an extraction tries): its viscosity starts the
        Gomi–Osu fixed point of the cost certificate and, through as many via
        points, its trajectory starts Newton's method (at its basis size;
        the residual certificate takes the trajectory only). Where the via times are
        optimized, it starts the first solve (each later one starts from the
        one before). It changes where the iterations begin, not the
        tolerances: the answer is the cold start's to those. Used by the
        torque-change criteria; the closed forms (hand and angle jerk) need no
        start.

    Returns
    -------
    ViaResult
        Fields of :class:`SolveResult` plus the via times, per-segment costs
        and the optimization history.
    """
    t_start = time.perf_counter()
    if progress is not None and not callable(progress):
        raise InputError(f"progress: expected a callable progress(iteration, max_iter, cost) or None, got {progress!r}")
    crit, plane, arm, T, samples, (ths, thf, ps, pf) = common_inputs(
        criterion, plane, arm, duration, samples, start, end, start_angles, end_angles
    )
    vj, vh = _via_points(arm, plane, via, via_angles)
    n_via = len(vj)
    if n_via == 0:
        raise InputError("via: at least one via point is needed (use solve() for point-to-point movements)")
    joints = np.concatenate([ths[None], vj, thf[None]])
    hands = np.concatenate([ps[None], vh, pf[None]])
    # consecutive points within 1e-9 (m or rad) in every coordinate, all pairs at once
    same = np.all(np.abs(np.diff(hands, axis=0)) <= 1e-9, axis=1) | np.all(
        np.abs(np.diff(joints, axis=0)) <= 1e-9, axis=1
    )
    if same.any():
        k = int(np.argmax(same))
        names = ["start"] + [f"via point {i + 1}" for i in range(n_via)] + ["end"]
        raise InputError(
            f"via: {names[k]} and {names[k + 1]} are at the same place "
            f"({hands[k].round(6).tolist()} m); consecutive points must differ"
        )
    times = choice("times", times if times is not None else ("given" if via_times is not None else "optimal"), TIMES)
    if times == "given":
        if via_times is None:
            raise InputError("times='given' needs via_times, one per via point")
        t0 = _check_times(via_times, n_via, T)
    else:
        initial = choice(
            "initial_times",
            initial_times if initial_times is not None else ("given" if via_times is not None else "uniform"),
            INITIAL,
        )
        topts0 = time_options or TimeOptions()
        t0 = _initial_times(initial, via_times, n_via, T, seed, topts0.min_fraction)
    s0, s1 = check_state("start_state", start_state), check_state("end_state", end_state)
    start_from = _start_of(warm_start)
    opts = resolve_options(options, method, basis_size)
    if opts.method != "galerkin" and crit in ("torque-change", "commanded-torque-change"):
        raise InputError(f"method: {opts.method!r} solves point-to-point movements only; use galerkin with via points")
    topts = time_options or TimeOptions()
    kind, B = criterion_viscosity(crit, viscosity, arm)

    timings: dict[str, float] = {}
    # a diverged solve is reported by its status, not by warnings
    with single_thread_blas(), np.errstate(over="ignore", invalid="ignore"):
        planner = Planner(crit, arm, plane, joints, hands, s0, s1, kind, B, opts)
        knots0 = np.concatenate([[0.0], t0, [T]])
        if times == "given":
            plan = planner.solve(knots0, start=start_from)
            hist, std_hist, n_it, t_ok, note = [plan.cost], [float(np.std(_dt_prime(plan)))], 0, True, ""
        elif times == "wada2004":
            plan, hist, std_hist, n_it, t_ok, note = _wada2004(planner, knots0, topts, progress, start_from)
        else:
            plan, hist, std_hist, n_it, t_ok, note = _optimal(planner, knots0, topts, progress, start_from)
        timings["solve"] = time.perf_counter() - t_start
        fields = outcome_fields(plan.outcome, opts)
        fields["cost"] = plan.cost
        traj = plan.trajectory
        # made when first read: a search (extraction) solves many trials and reads neither
        # (partials of module functions, not lambdas: results cross process boundaries unread)
        fields.update(
            Deferred(functools.partial(trajectory_limit_fields, traj), ("elbow_range", "within_joint_limits")).fields()
        )
        jumps = Deferred(functools.partial(_knot_jump_fields, traj, plan.knots), ("knot_jumps",))
        # given times need no gradient to move them: made when read
        grad = Deferred(functools.partial(_gradient_fields, plan), ("duration_gradient",))
    fields["solve_status"] = fields["status"]
    if not t_ok:
        # the solve's own failure, if any, is the more basic one and keeps the status
        if fields["converged"]:
            fields["status"] = Status.TIMES_NOT_CONVERGED
        fields["converged"] = False
        fields["message"] = (
            f"via-time optimization ({times}) did not converge in {n_it} iterations"
            + (f": {note}" if note else "")
            + "; "
            + fields["message"]
        )
    elapsed = time.perf_counter() - t_start
    timings["total"] = elapsed
    request = dict(
        criterion=crit,
        plane=plane,
        arm=arm,
        viscosity=viscosity,
        method=opts.method,
        options=opts,
        time_options=topts,
        joints=joints,
        hands=hands,
        end_state=s1,
        times=times,
    )
    res = ViaResult(
        criterion=crit,
        plane=plane,
        duration=T,
        arm=arm,
        viscosity=np.asarray(plan.B, float),
        **LazySamples(traj, np.asarray(plan.B, float), samples).fields(),
        trajectory=traj,
        solve_time_s=elapsed,
        timings=timings,
        via_times=plan.knots[1:-1].copy(),
        via_hand=vh,
        via_angles=vj,
        segment_costs=plan.segment_costs,
        times_method=times,
        initial_times=t0,
        time_iterations=n_it,
        time_converged=t_ok,
        cost_history=hist,
        dt_std_history=std_hist,
        **grad.fields(),
        request=request,
        **jumps.fields(),
        **fields,
    )
    if throw and not res.converged:
        raise ConvergenceError(f"{crit} via-point solve did not converge ({res.status}): {res.message}", res)
    return res


def _start_of(warm_start) -> Start | None:
    """The :class:`~armtraj._solvers.plan.Start` of ``solve_via``'s ``warm_start`` (validated)."""
    if warm_start is None:
        return None
    if not isinstance(warm_start, SolveResult):
        raise InputError(
            f"warm_start: expected a result of armtraj.solve or armtraj.solve_via, got {type(warm_start).__name__}"
        )
    tau = tau_of(np.asarray(warm_start.viscosity, float))
    # a constant B need not be any mean torques' Gomi-Osu viscosity: then only the trajectory starts
    usable = bool(np.all(np.isfinite(tau)) and np.all(tau >= 0.0))
    return Start(warm_start.trajectory, tau if usable else None)


def _gradient_fields(plan) -> dict:
    return {"duration_gradient": plan_duration_gradient(plan)}


def _knot_jump_fields(traj, knots) -> dict:
    return {"knot_jumps": _knot_jumps(traj, knots)}


def _knot_jumps(traj, knots) -> np.ndarray:

    n_via = len(knots) - 2
    if isinstance(traj, PiecewiseTrajectory):
        return np.max(np.abs(traj.knot_jumps(4)), axis=-1)
    # hand-jerk: joint derivatives from both sides of each knot, through the hand spline
    out = np.zeros((n_via, 5))
    order = 3
    for i, tk in enumerate(knots[1:-1]):
        left = traj.derivatives([tk], order)[:, 0]  # a knot belongs to the segment it ends
        eps = 1e-9 * traj.duration
        right = traj.derivatives([tk + eps], order)[:, 0]
        out[i, : order + 1] = np.max(np.abs(right - left), axis=-1)
        out[i, 4] = np.nan  # the 4th joint derivative is not formed
    return out


def _dt_prime(plan) -> np.ndarray:
    # The paper's Δt'_i = (1/t_i) ∫_seg Σ (dτ/dt)² dt; its integral has no ½, our costs do.
    return 2.0 * plan.segment_costs / np.diff(plan.knots)


def _wada2004(planner, knots0, topts: TimeOptions, progress=None, start=None):
    """The paper's iteration; returns (plan, cost history, std history, iterations, converged, note)."""
    T = knots0[-1]
    knots = knots0.copy()
    plan = planner.solve(knots, start=start)
    hist, std_hist = [plan.cost], [float(np.std(_dt_prime(plan)))]
    moves: list[float] = []
    for it in range(1, topts.max_iter + 1):
        dtp = _dt_prime(plan)
        eps = topts.beta / np.sum(dtp)  # ε = β / Σ Δt'_i
        dt = eps * dtp  # Eq. (6)
        h = (np.diff(knots) + dt) * T / (T + np.sum(dt))  # Eq. (7)
        new = np.concatenate([[0.0], np.cumsum(h)[:-1], [T]])
        move = float(np.max(np.abs(new - knots)))
        try:
            nxt = planner.solve(new, warm=plan)
        except InputError as exc:
            return (
                plan,
                hist,
                std_hist,
                it,
                False,
                f"the update moved the via times to where the movement cannot be planned ({exc})",
            )
        knots, plan = new, nxt
        hist.append(plan.cost)
        std_hist.append(float(np.std(_dt_prime(plan))))
        if progress is not None:
            progress(it, topts.max_iter, plan.cost)
        if move <= topts.time_tol:
            return plan, hist, std_hist, it, True, ""
        moves.append(move)
        # A period-2 cycle: the steps stop shrinking while the times jump back and forth.
        if len(moves) >= 8 and all(moves[-k] >= 0.999 * moves[-k - 2] for k in (1, 2, 3, 4)):
            return (
                plan,
                hist,
                std_hist,
                it,
                False,
                (
                    f"the iteration alternates between two sets of via times (a period-2 cycle) with "
                    f"beta = {topts.beta:g} s for a {T:g} s movement; a smaller beta damps it"
                ),
            )
    return plan, hist, std_hist, topts.max_iter, False, ""


def _optimal_fixed(planner, knots0, topts: TimeOptions, progress=None, start=None):
    from scipy.optimize import minimize

    T = knots0[-1]
    n = len(knots0) - 1
    cache: dict = {}
    state = {"plan": None}

    def h_of(z):
        p = np.exp(z - np.max(z))
        p /= p.sum()
        return p, T * p

    def evaluate(z):
        key = z.tobytes()
        if key not in cache:
            p, h = h_of(z)
            try:
                plan = planner.solve(np.concatenate([[0.0], np.cumsum(h)[:-1], [T]]), warm=state["plan"])
            except InputError:
                # Trial times for which the movement cannot be planned (a hand path that
                # leaves the workspace): a rejected step, so the line search backs off.
                return None, None, p
            state["plan"] = plan
            g = planner.duration_gradient(plan)
            cache.clear()  # BFGS asks for the current point only; keep memory flat
            cache[key] = (plan, g, p)
        return cache[key]

    plan0 = planner.solve(knots0, start=start)
    state["plan"] = plan0
    c0 = plan0.cost
    hist, std_hist = [plan0.cost], [float(np.std(_dt_prime(plan0)))]

    def fun(z):
        plan, g, p = evaluate(z)
        if plan is None:
            return 1e3, np.zeros_like(z)
        # h = T softmax(z): dh/dz = T (diag(p) - p p^T); the objective is scaled by the first cost
        grad_z = T * p * (g - np.dot(p, g))
        return plan.cost / c0, grad_z / c0

    def spread(g):
        return float(np.max(np.abs(g - np.mean(g))) / max(abs(np.mean(g)), 1e-300))

    def callback(zk):
        plan, g, p = evaluate(zk)
        if plan is None:
            return
        hist.append(plan.cost)
        std_hist.append(float(np.std(_dt_prime(plan))))
        if progress is not None:
            progress(len(hist) - 1, topts.max_iter, plan.cost)
        if spread(g) <= topts.time_tol:
            raise StopIteration

    h0 = np.diff(knots0)
    z0 = np.log(h0 / T)
    lo = np.log(topts.min_fraction / n)
    res = minimize(
        fun,
        z0,
        jac=True,
        method="L-BFGS-B",
        callback=callback,
        bounds=[(lo, None)] * n,
        options={"maxiter": topts.max_iter, "gtol": 1e-14, "ftol": 1e-15},
    )
    plan, g, p = evaluate(res.x)
    if plan is None:
        plan, g = plan0, planner.duration_gradient(plan0)
    ok = spread(g) <= max(topts.time_tol, 1e-6) or bool(res.success and spread(g) <= 1e-4)
    if plan.cost > plan0.cost * (1 + 1e-12):  # never worse than where it started
        plan, ok = plan0, False
    return plan, hist, std_hist, int(res.nit), ok, ""


def _optimal(planner, knots0, topts: TimeOptions, progress=None, start=None):
    """Optimal via times. With the Gomi–Osu rule B depends on the trajectory and is not a
    minimizer, so the envelope gradient holds only at fixed B: optimize the times at fixed B,
    update B to its fixed point at those times, and repeat until B stops changing."""
    if planner.kind != "gomi-osu":
        return _optimal_fixed(planner, knots0, topts, progress, start)
    import copy

    plan = planner.solve(knots0, start=start)
    hist, std_hist, total = [plan.cost], [float(np.std(_dt_prime(plan)))], 0
    knots = knots0
    for _ in range(20):
        fixed = copy.copy(planner)
        fixed.kind, fixed.B = "constant", plan.B
        # iterations counted over the rounds, so that a progress bar never runs backwards
        step = None if progress is None else (lambda k, m, c, done=total: progress(done + k, m, c))
        p_fixed, h, sh, n_it, ok, note = _optimal_fixed(fixed, knots, topts, step)
        total += n_it
        knots = p_fixed.knots
        new = planner.solve(knots, warm=plan)
        change = float(np.max(np.abs(new.B - plan.B)))
        plan = new
        hist += h[1:] + [plan.cost]
        std_hist += sh[1:] + [float(np.std(_dt_prime(plan)))]
        if change <= 1e-9:
            return plan, hist, std_hist, total, ok, note
    return plan, hist, std_hist, total, False, "the Gomi-Osu viscosity did not settle while the times moved"


def replan(
    result: ViaResult, t_now: float, *, duration=None, times: str | None = None, **kw
) -> ViaResult | SolveResult:
    """Re-plan on the move: from the state at ``t_now`` through the via points not yet passed.

    The new movement starts at the posture, velocity and acceleration that
    ``result`` has at ``t_now`` (s), passes the remaining via points (those
    with via time > ``t_now``) and ends where ``result`` ends, in the
    remaining time (or ``duration``). ``times`` defaults to the method of
    ``result``; with ``"given"`` the remaining via times are kept (shifted by
    ``t_now``). Other keywords go to :func:`solve_via` (or, with no via point
    left, :func:`armtraj.solve`). Times of the new result count from ``t_now``.
    """

    req = result.request
    T = result.duration
    t_now = float(t_now)
    if not 0.0 <= t_now < T:
        raise InputError(f"t_now: expected a time in [0, {T:g}) s, got {shown(t_now)}")
    q = result.trajectory.derivatives([t_now], 2)[:, 0]
    remaining = result.via_times > t_now + 1e-9 * T
    new_T = T - t_now if duration is None else positive_finite("duration", duration)
    common = dict(
        start_angles=q[0],
        end_angles=req["joints"][-1],
        plane=req["plane"],
        arm=req["arm"],
        viscosity=req["viscosity"],
        method=req["method"],
        options=req["options"],
        start_state=np.stack([q[1], q[2]]),
        end_state=req["end_state"],
    )
    common.update(kw)
    if not np.any(remaining):
        return solve(req["criterion"], duration=new_T, **common)
    times = times or req["times"]
    vt = (result.via_times[remaining] - t_now) * (new_T / (T - t_now))
    return solve_via(
        req["criterion"],
        duration=new_T,
        via_angles=result.via_angles[remaining],
        via_times=vt,
        times=times,
        initial_times="given",
        time_options=req["time_options"],
        **common,
    )


def rescale(result: ViaResult, duration: float, *, times: str | None = None, **kw) -> ViaResult:
    """Plan a learned via-point sequence at another total duration (a new speed).

    Starts from the paper's rescaling of the via times,
    ``t_new = t_learned * T_new / T_learned``, and then, with ``times``
    ``"wada2004"`` or ``"optimal"`` (default: the method of ``result``),
    optimizes them; ``"given"`` keeps the rescaled times. Other keywords go to
    :func:`solve_via`.
    """
    req = result.request
    T_new = positive_finite("duration", duration)
    vt = result.via_times * T_new / result.duration
    times = times or req["times"]
    args = dict(
        start_angles=req["joints"][0],
        end_angles=req["joints"][-1],
        via_angles=req["joints"][1:-1],
        via_times=vt,
        times=times,
        initial_times="given",
        plane=req["plane"],
        arm=req["arm"],
        viscosity=req["viscosity"],
        method=req["method"],
        options=req["options"],
        time_options=req["time_options"],
    )
    args.update(kw)
    return solve_via(req["criterion"], duration=T_new, **args)
