"""The entry point :func:`solve` and its result object."""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from armtraj._model.arm import Arm, get_arm
from armtraj._parallel import single_thread_blas
from armtraj._errors import ConvergenceError, InputError
from armtraj._model.kinematics import (
    ELBOW_RANGE,
    check_elbow,
    check_plane,
    elbow_range,
    forward_kinematics,
    inverse_kinematics,
)
from armtraj._trajectory import PiecewiseTrajectory, Trajectory
from armtraj._validate import positive_finite, vector2, shown
from armtraj._model.criteria import COST_UNITS, CRITERION_INFO, canonical_criterion, criterion_viscosity
from armtraj._solvers import frames
from armtraj._solvers.options import SolverOptions, resolve_options
from armtraj._solvers.plan import Planner, certify_point
from armtraj._solvers.status import MESSAGES, Outcome, Status

__all__ = ["solve", "SolveResult", "SolverOptions"]


@dataclass(frozen=True)
class SolveResult:
    """The outcome of :func:`solve`. Field names match the keys of the JSON output.

    Attributes
    ----------
    criterion : str
        ``hand-jerk``, ``angle-jerk``, ``torque-change`` or ``commanded-torque-change``.
    plane : str
    duration : float
        Movement time T, s.
    cost : float
        The criterion's own cost (docs/conventions.md): m²/s⁵ (hand jerk), rad²/s⁵
        (angle jerk), N²·m²/s (torque change criteria).
    converged : bool
        True for closed forms, and for numerical solves that met every
        tolerance (inner iteration, Euler–Poisson certificate, viscosity fixed point).
    status : str
        ``closed-form``, ``converged``, or why not (``not-converged``,
        ``residual-too-large``, ``cost-not-certified``, ``viscosity-not-converged``).
    message : str
    iterations : int
        Inner iterations in total (all basis sizes and viscosity updates).
    solve_time_s : float
        Wall time of the solve, s.
    arm : Arm
    viscosity : ndarray (2, 2)
        B used (N·m·s/rad), after the Gomi–Osu fixed point where that applies.
    t, theta, hand, speed, torque : ndarray
        Samples: times (n,) s; joint angles (n, 2) rad; hand (n, 2) m; tangential
        speed (n,) m/s; joint torques of Eq. (7) with ``viscosity`` (n, 2) N·m.
        :func:`solve` and :func:`armtraj.solve_many` compute them from ``trajectory`` the
        first time one of them is read (all from one evaluation; ``t`` alone needs none)
        and keep them: a sweep that reads only costs and statuses does not pay for
        sampling. The values are the same either way; equality, ``to_dict``,
        ``to_dataframe`` and :func:`dataclasses.replace` read them like any field, and a
        pickled result carries what it has computed and computes the rest when asked.
    trajectory : Trajectory
        The planned trajectory, for evaluation at any time and the cost of any criterion.
    method : str or None
        Solver method (None for closed forms).
    basis_size : int or None
        K used (K + 1 Jacobi functions per joint).
    ep_residual_max : float or None
        |E|max of Eq. (21) in physical time on a 201-point grid, N²·m²/(s²·rad) (the units of ∂F/∂θ).
    ep_residual_rel : float or None
        |E|max divided by the largest summed magnitude of the four terms of Eq. (11).
        None with the ``"cost"`` certificate, which does not evaluate it.
    cost_change : float or None
        ``"cost"`` certificate: the relative change of the cost on enriching the
        basis (see :class:`SolverOptions`); None with the ``"residual"`` certificate.
    residual_history : list of float
        Per inner iteration: the cost (galerkin) or |E|max at the collocation points.
    viscosity_iterations : int
        Gomi–Osu fixed-point updates (0 when B is constant).
    timings : dict
        Wall time (s) of parts of the solve.
    elbow_range : (float, float)
        Smallest and largest elbow angle along the movement (rad), on 401 uniform samples
        (decided for every result, whether or not the samples above are read).
    within_joint_limits : bool
        The elbow stays inside (0, π) throughout. The criteria have no joint limits: an optimum
        may bend the elbow backwards (a rest-to-rest movement between two lawful postures can
        pass through an impossible one); then this is False and the CLI says so
        (``--strict-limits`` makes it an error).
    """

    criterion: str
    plane: str
    duration: float
    cost: float
    converged: bool
    status: str
    message: str
    iterations: int
    solve_time_s: float
    arm: Arm
    viscosity: np.ndarray
    # t ... torque: an array, or a LazySamples that makes it when first read (defer_fields, below)
    t: np.ndarray
    theta: np.ndarray
    hand: np.ndarray
    speed: np.ndarray
    torque: np.ndarray
    trajectory: Trajectory = field(repr=False)
    method: str | None = None
    basis_size: int | None = None
    ep_residual_max: float | None = None
    ep_residual_rel: float | None = None
    cost_change: float | None = None
    residual_history: list = field(default_factory=list, repr=False)
    viscosity_iterations: int = 0
    timings: dict = field(default_factory=dict)
    elbow_range: tuple | None = None
    within_joint_limits: bool = True

    @classmethod
    def _batch(cls, common: dict, rows: list[dict]) -> list:
        """Results that share the fields ``common`` and differ in the fields of each row of ``rows``.

        Between them ``common`` and every row name each field exactly once (checked). The
        fields are stored as unpickling stores them, all at once: the frozen ``__init__``
        sets the 27 fields one by one through ``object.__setattr__`` (8 µs, most of what
        a batch spends per movement around the solver). Nothing else differs: there is
        no ``__post_init__``, and the sample fields take a :class:`LazySamples` as well.
        """
        names = tuple(cls.__dataclass_fields__)
        out = []
        for row in rows:
            d = common | row
            if d.keys() != cls.__dataclass_fields__.keys() or len(common) + len(row) != len(names):
                raise TypeError(
                    f"{cls.__name__}._batch: fields missing, unknown or given twice: "
                    f"{sorted(set(names) ^ set(d)) or sorted(set(common) & set(row))}"
                )
            r = object.__new__(cls)
            r.__dict__.update(d)
            out.append(r)
        return out

    @classmethod
    def _make(cls, fields: dict, **named) -> "SolveResult":
        """One result of the fields ``named`` and ``fields``, the rest their defaults, stored as :meth:`_batch`
        stores them (:func:`solve` makes one per call, :func:`armtraj.solve_many` one per movement; the
        frozen ``__init__`` takes 8 µs), in the order of the fields as ``__init__`` sets them.

        Between them ``named`` and ``fields`` give every field without a default, and no field
        twice or unknown (checked).
        """
        template, required, factories = _layout(cls)
        d = template.copy()  # every field in order: its default, or a marker
        d.update(named)
        d.update(fields)
        if len(d) != len(template) or not named.keys().isdisjoint(fields):
            raise TypeError(
                f"{cls.__name__}._make: fields unknown or given twice: "
                f"{sorted((d.keys() - template.keys()) | (named.keys() & fields.keys()))}"
            )
        for name in required:
            if d[name] is _REQUIRED:
                raise TypeError(
                    f"{cls.__name__}._make: fields missing: {sorted(k for k in required if d[k] is _REQUIRED)}"
                )
        for name, make in factories:
            if d[name] is _REQUIRED:
                d[name] = make()
        r = object.__new__(cls)
        r.__dict__.update(d)
        return r

    def to_dict(self, orient: str = "document") -> Any:
        """JSON-ready dict of plain Python values.

        Parameters
        ----------
        orient : {"document", "list", "records"}
            ``"document"`` (default): the keys of the CLI's JSON output, arrays as nested
            lists. ``"list"``: the samples of :meth:`to_dataframe` as ``{column: list}``;
            ``"records"``: the same as ``[{column: value}]``, one per sample. Both of these
            are accepted by ``pandas.DataFrame`` and, through :func:`json.dumps`, by
            ``pandas.read_json`` (``orient="records"`` for the latter).
        """
        if frames.check_orient(orient) != "document":
            return frames.frame_dict(self.to_dataframe(), orient)
        d: dict[str, Any] = {
            "criterion": self.criterion,
            "plane": self.plane,
            "duration": self.duration,
            "cost": self.cost,
            "converged": self.converged,
            "status": self.status,
            "message": self.message,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "arm": self.arm.to_dict(),
            "viscosity": np.asarray(self.viscosity).tolist(),
            "method": self.method,
            "basis_size": self.basis_size,
            "ep_residual_max": self.ep_residual_max,
            "ep_residual_rel": self.ep_residual_rel,
            "cost_change": self.cost_change,
            "residual_history": list(self.residual_history),
            "viscosity_iterations": self.viscosity_iterations,
            "elbow_range": None if self.elbow_range is None else list(self.elbow_range),
            "within_joint_limits": self.within_joint_limits,
            "units": {
                "t": "s",
                "theta": "rad",
                "hand": "m",
                "speed": "m/s",
                "torque": "N*m",
                "viscosity": "N*m*s/rad",
                "cost": COST_UNITS[self.criterion],
                "duration": "s",
            },
        }
        d = frames.plain(d)  # no NumPy scalars or enums (json.dumps and pandas accept the dict)
        for k in ("t", "theta", "hand", "speed", "torque"):
            d[k] = np.asarray(getattr(self, k), dtype=float).tolist()
        return d

    def to_dataframe(self):
        """The samples as a tidy :class:`pandas.DataFrame`, one row per sample.

        Columns (SI units in the names; ``y`` becomes ``z`` in the sagittal plane):
        ``t_s``; ``shoulder_rad``, ``elbow_rad``; joint velocities ``shoulder_vel_rad_s``,
        ``elbow_vel_rad_s`` and accelerations ``shoulder_acc_rad_s2``, ``elbow_acc_rad_s2``;
        hand ``x_m``, ``y_m``, its velocity ``vx_m_s``, ``vy_m_s`` and acceleration
        ``ax_m_s2``, ``ay_m_s2``; ``speed_m_s``; torques ``shoulder_torque_N_m``,
        ``elbow_torque_N_m`` (Eq. 7 with :attr:`viscosity`) and their rates
        ``shoulder_torque_rate_N_m_s``, ``elbow_torque_rate_N_m_s``. The angles, hand,
        speed and torques are this result's arrays; the derivatives are the trajectory's
        at the same times. ``df.attrs`` holds ``criterion``, ``plane``, ``duration_s``,
        ``cost``, ``cost_units``, ``status``, ``converged``, ``K``, ``method``,
        ``iterations``, ``viscosity_N_m_s_rad``, ``within_joint_limits``,
        ``armtraj_version`` and ``units`` (column -> unit). See docs/dataframes.md.

        Returns
        -------
        pandas.DataFrame
            Shape (n_samples, 18).
        """
        return frames.solve_frame(self)

    def __repr__(self) -> str:
        return frames.solve_repr(self)

    def _repr_html_(self) -> str:
        return frames.solve_html(self)


_LAYOUTS: dict = {}
_REQUIRED = object()  # the marker of a field without a value yet in SolveResult._make


def _layout(cls) -> tuple:
    """For :meth:`SolveResult._make` of dataclass ``cls``: ``{field: default or a marker}`` in the order of the
    fields, the names of the fields without a default, and (name, factory) of those with a default factory."""
    try:
        return _LAYOUTS[cls]
    except KeyError:
        template, required, factories = {}, [], []
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING:
                template[f.name] = f.default
            else:
                template[f.name] = _REQUIRED
                if f.default_factory is not dataclasses.MISSING:
                    factories.append((f.name, f.default_factory))
                else:
                    required.append(f.name)
        _LAYOUTS[cls] = template, tuple(required), tuple(factories)
        return _LAYOUTS[cls]


#: The sample fields of a result, in the order :meth:`~armtraj.Trajectory.samples` returns them.
SAMPLE_FIELDS = ("t", "theta", "hand", "speed", "torque")


class Deferred:
    """Result fields made together from one call when the first of them is read.

    Give ``**Deferred(make, names).fields()`` to a result class whose fields ``names`` are
    deferred (:func:`defer_fields`); ``make()`` returns a dict of those names' values, and is
    called at most once. For fields that many solves are never asked for: the samples of a
    batch's results, the joint-limit verdict and knot jumps of an extraction's trials.
    """

    def __init__(self, make, names):
        self.make, self.names, self.values = make, tuple(names), None

    def fields(self) -> dict:
        """``{name: self}`` for every field this makes, keywords of the result class."""
        return dict.fromkeys(self.names, self)

    def value(self, name: str):
        """The field ``name``, made now or taken from the ones made before."""
        if self.values is None:
            self.values = self.make()
        return self.values[name]


class LazySamples(Deferred):
    """The sample fields of one result, made from its trajectory when one is first read.

    Give ``**lazy.fields()`` to :class:`SolveResult` instead of the five arrays. ``t``
    is made on its own (it needs no evaluation); the other four together, by one
    :meth:`~armtraj.Trajectory.samples`, and kept here for the fields not yet read.

    Parameters
    ----------
    trajectory : Trajectory
    viscosity : ndarray (2, 2)
        B of the torques, N·m·s/rad.
    n : int
        Number of samples (validated by the caller).
    """

    def __init__(self, trajectory: Trajectory, viscosity, n: int):
        super().__init__(self._samples, SAMPLE_FIELDS)
        self.trajectory, self.viscosity, self.n = trajectory, viscosity, int(n)

    def _samples(self) -> dict:
        # a diverged solve is reported by its status, not by warnings (as inside solve)
        with np.errstate(over="ignore", invalid="ignore"):
            made = self.trajectory.samples(self.n, self.viscosity)
        return dict(zip(SAMPLE_FIELDS, made, strict=True))

    def value(self, name: str):
        if name == "t" and self.values is None:
            return self.trajectory.sample_times(self.n)
        return super().value(name)

    array = value


class _DeferredField:
    """The descriptor of a result field that may hold a :class:`Deferred`: hands out the value,
    making it first (and storing it in place of the placeholder) if it is still deferred."""

    def __init__(self, name: str, default):
        self.name, self.default = name, default
        self.__doc__ = f"Field ``{name}`` (see the class)."

    def __get__(self, obj, owner=None):
        if obj is None:
            return self if self.default is dataclasses.MISSING else self.default
        value = obj.__dict__.get(self.name, self.default)
        if isinstance(value, Deferred):
            # a frozen result: its __dict__ is written directly, as the dataclass __init__ does
            value = obj.__dict__[self.name] = value.value(self.name)
        return value

    def __set__(self, obj, value) -> None:
        # only the dataclass __init__ gets here (object.__setattr__); frozen assignment raises before
        obj.__dict__[self.name] = value


def defer_fields(cls, names) -> None:
    """Let the dataclass ``cls``'s fields ``names`` hold a :class:`Deferred`. Set after the
    dataclass is made, so that required fields stay required and defaults stay defaults."""
    for name in names:
        setattr(cls, name, _DeferredField(name, cls.__dataclass_fields__[name].default))


defer_fields(SolveResult, SAMPLE_FIELDS)
defer_fields(SolveResult, ("elbow_range", "within_joint_limits"))


def _endpoints(arm, plane, start, end, start_angles, end_angles, hand: bool = True):
    if start_angles is not None or end_angles is not None:
        if start is not None or end is not None:
            raise InputError("give either start/end hand positions or start_angles/end_angles, not both")
        if start_angles is None or end_angles is None:
            raise InputError("start_angles and end_angles must be given together")
        ths = check_elbow(start_angles, "start_angles")
        thf = check_elbow(end_angles, "end_angles")
        if not hand:
            return ths, thf, None, None
        return (ths, thf, *hand_positions(arm, plane, ths, thf))
    if start is None or end is None:
        raise InputError("start and end hand positions (m) are required (or start_angles/end_angles in rad)")
    ps = vector2("start", start, " (m)")
    pf = vector2("end", end, " (m)")
    try:
        ths, thf = inverse_kinematics(arm, np.stack([ps, pf]), plane)
    except InputError as both:
        error = both
    else:
        return ths, thf, ps, pf
    # out of reach: the error names the position (raised outside the handler, so that a traceback
    # shows it alone, not as raised while handling the first)
    inverse_kinematics(arm, ps, plane, "start")
    inverse_kinematics(arm, pf, plane, "end")
    raise error


def hand_positions(arm, plane, ths, thf) -> np.ndarray:
    """The hand positions (2, 2) of the postures ``ths``, ``thf`` (m): what :func:`common_inputs` gives
    for postures given as angles."""
    # both postures in one call: the kinematics of two points is NumPy overhead, once instead of twice
    return forward_kinematics(arm, np.stack([ths, thf]), plane)


def common_inputs(
    criterion, plane, arm, duration, samples, start, end, start_angles, end_angles, hand: bool = True
) -> tuple[str, str, Arm, float, int, tuple]:
    """The arguments every planning entry point validates the same way: (criterion, plane, arm,
    duration, samples, (start angles, end angles, start hand, end hand)).

    ``hand=False``: postures given as angles come without their hand positions (None, None), for
    a caller that may not need them (:func:`hand_positions` makes them).
    """
    crit = canonical_criterion(criterion)
    plane = check_plane(plane)
    arm = get_arm(arm)
    T = positive_finite("duration", duration)
    samples = _check_samples(samples)
    return crit, plane, arm, T, samples, _endpoints(arm, plane, start, end, start_angles, end_angles, hand)


def check_state(name, value) -> np.ndarray:
    """A joint state (velocity rad/s, acceleration rad/s²) as a finite (2, 2) array; None is rest."""
    if value is None:
        return np.zeros((2, 2))
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected [[v1, v2], [a1, a2]] (rad/s, rad/s^2), got {shown(value)}") from None
    if a.shape != (2, 2) or not np.all(np.isfinite(a)):
        raise InputError(f"{name}: expected finite [[v1, v2], [a1, a2]] (rad/s, rad/s^2), got {shown(value)}")
    return a


#: Most samples a result holds (each is 9 numbers; a million take about 70 MB and seconds to build).
MAX_SAMPLES = 1_000_000


def _check_samples(samples) -> int:
    try:
        n = int(samples)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"samples: expected an integer from 2 to {MAX_SAMPLES}, got {shown(samples)}") from None
    if n != samples or not 2 <= n <= MAX_SAMPLES:
        raise InputError(f"samples: expected an integer from 2 to {MAX_SAMPLES}, got {shown(samples)}")
    return n


#: Samples of the elbow angle on which the joint-limit verdict is taken.
LIMIT_SAMPLES = 401


def joint_limit_fields(theta) -> dict:
    """``elbow_range`` and ``within_joint_limits`` of a result from joint-angle samples (..., n, 2), rad."""
    lo, hi, within = elbow_range(theta)
    return dict(elbow_range=(lo, hi), within_joint_limits=within)


def trajectory_limit_fields(trajectory: Trajectory) -> dict:
    """:func:`joint_limit_fields` of a trajectory on :data:`LIMIT_SAMPLES` uniform samples (angles only)."""
    if (
        isinstance(trajectory, PiecewiseTrajectory)
        and type(trajectory).uniform_derivatives is PiecewiseTrajectory.uniform_derivatives
    ):
        # one segment (every point-to-point solve): the elbow alone, the same numbers
        elbow = trajectory.uniform_elbow(LIMIT_SAMPLES)
        if elbow is not None:
            lo, hi = float(elbow.min()), float(elbow.max())
            return dict(elbow_range=(lo, hi), within_joint_limits=ELBOW_RANGE[0] < lo and hi < ELBOW_RANGE[1])
    return joint_limit_fields(trajectory.uniform_derivatives(LIMIT_SAMPLES, 0)[0])


def plan_cost(crit: str, plan) -> float:
    """The cost reported for a point-to-point plan (units of the criterion).

    The cost certificate's own quadrature value (the one it certified); for
    closed forms and the residual certificate the trajectory's cost.
    """
    if plan.outcome is not None and plan.outcome.certificate == "cost":
        return float(plan.cost)
    return plan.trajectory.cost(crit, viscosity=plan.B)


#: The criteria of the Euler–Poisson solver core (the others have closed forms).
_EULER_POISSON = frozenset(name for name, info in CRITERION_INFO.items() if info.euler_poisson)


def solve(
    criterion: str,
    start=None,
    end=None,
    duration=None,
    *,
    start_angles=None,
    end_angles=None,
    plane: str = "horizontal",
    arm: Arm | str | None = None,
    viscosity=None,
    method: str | None = None,
    basis_size: int | str | None = None,
    start_state=None,
    end_state=None,
    samples: int = 101,
    options: SolverOptions | None = None,
    throw: bool = True,
) -> SolveResult:
    r"""Optimal trajectory of one criterion between two postures.

    Parameters
    ----------
    criterion : str
        ``hand-jerk`` (``hj``), ``angle-jerk`` (``aj``), ``torque-change``
        (``tc``) or ``commanded-torque-change`` (``ctc``).
    start, end : array_like (2,)
        Hand positions (m) in the frame of docs/conventions.md (shoulder at the origin).
    duration : float
        Movement time T (s), > 0.
    start_angles, end_angles : array_like (2,), optional
        Joint angles (rad) instead of hand positions; elbow in (0, π).
    plane : {"horizontal", "sagittal"}
    arm : Arm, preset name or TOML path, optional
        Default the ``wada2004`` preset.
    viscosity : {"gomi-osu", "table", "none"} or array_like (2, 2), optional
        B (N·m·s/rad). Commanded torque change: default ``"gomi-osu"``
        (Eq. 9 of the 2001 paper, iterated to a fixed point). Torque change:
        B = 0 by definition (only ``"none"`` is accepted). Kinematic
        criteria: B only affects the reported torques; default ``"none"``.
    method : {"galerkin", "wada2001", "newton"}, optional
        Euler–Poisson method for tc/ctc (default ``galerkin``); overrides ``options.method``.
    basis_size : int or "auto", optional
        K for tc/ctc; overrides ``options.basis_size``.
    start_state, end_state : array_like (2, 2), optional
        Joint velocities (row 0, rad/s) and accelerations (row 1, rad/s²) at
        the start and the end, for a movement that does not start or end at
        rest (re-planning on the move). Default rest. For the hand-jerk
        criterion they are mapped to the hand.
    samples : int
        Number of uniformly spaced samples in the result (>= 2).
    options : SolverOptions, optional
        Solver settings (tolerances, iteration limits).
    throw : bool
        If True (default) a solve that does not converge raises
        :class:`ConvergenceError`; if False it returns the result with
        ``converged = False`` and the status.

    Returns
    -------
    SolveResult

    Notes
    -----
    Hand jerk has the closed form of Eqs. (2–3) (straight hand path),
    angle jerk that of Eq. (5); both are exact (with non-rest end states,
    the quintic Hermite interpolants of the end states, which are the
    minimum-jerk solutions then). Torque change and commanded torque change
    are solved by the Euler–Poisson spectral method
    (:mod:`armtraj._spectral`), whose certificate is reported.
    """
    t_start = time.perf_counter()
    # validated in this order, before any work (the hand positions of angles only if a solve needs them)
    crit, plane, arm, T, samples, (ths, thf, ps, pf) = common_inputs(
        criterion, plane, arm, duration, samples, start, end, start_angles, end_angles, hand=False
    )
    s0, s1 = check_state("start_state", start_state), check_state("end_state", end_state)
    opts = resolve_options(options, method, basis_size)
    kind, B = criterion_viscosity(crit, viscosity, arm)

    timings: dict[str, float] = {}
    stacked = opts.certificate == "cost" and crit in _EULER_POISSON
    # a diverged solve is reported by its status, not by warnings
    with single_thread_blas(), np.errstate(over="ignore", invalid="ignore"):
        if stacked:
            # the planner's path for this movement (the stacked kernel), without the planner
            o = certify_point(arm, plane, T, ths, thf, B, s0, s1, kind == "gomi-osu", opts)
            timings["solve"] = time.perf_counter() - t_start
            # the joint-limit verdict when first read, as the samples: most solves are never asked
            limits = Deferred(
                functools.partial(trajectory_limit_fields, cast(Trajectory, o.trajectory)),
                ("elbow_range", "within_joint_limits"),
            )
        else:
            if ps is None:
                ps, pf = hand_positions(arm, plane, ths, thf)
            planner = Planner(crit, arm, plane, np.stack([ths, thf]), np.stack([ps, pf]), s0, s1, kind, B, opts)
            plan = planner.solve(np.array([0.0, T]))
            timings["solve"] = time.perf_counter() - t_start
            fields = outcome_fields(plan.outcome, opts)
            fields["cost"] = plan_cost(crit, plan)
            fields.update(trajectory_limit_fields(plan.trajectory))
    elapsed = time.perf_counter() - t_start
    timings["total"] = elapsed
    if stacked:
        res = cost_certified_result(o, opts, crit, plane, arm, T, elapsed, timings, limits, limits, samples)
    else:
        B = np.asarray(plan.B, float)
        lazy = LazySamples(plan.trajectory, B, samples)
        res = SolveResult._make(
            fields,
            criterion=crit,
            plane=plane,
            duration=T,
            solve_time_s=elapsed,
            arm=arm,
            viscosity=B,
            t=lazy,
            theta=lazy,
            hand=lazy,
            speed=lazy,
            torque=lazy,
            trajectory=plan.trajectory,
            timings=timings,
        )
    if throw and not res.converged:
        raise ConvergenceError(f"{crit} solve did not converge ({res.status}): {res.message}", res)
    return res


def cost_certified_result(
    o: Outcome,
    opts: SolverOptions,
    criterion: str,
    plane: str,
    arm: Arm,
    duration: float,
    solve_time_s: float,
    timings: dict,
    elbow_range: tuple | Deferred,
    within_joint_limits: bool | Deferred,
    samples: int,
) -> SolveResult:
    """The :class:`SolveResult` of a point-to-point movement from its cost-certificate :class:`Outcome` (stacked
    kernel): :func:`outcome_fields` and the rest, samples made when first read. ``elbow_range`` and
    ``within_joint_limits``: the values, or one :class:`Deferred` that makes both.

    What :meth:`SolveResult._make` stores for these fields, written at once in the order of the
    fields (:func:`solve` makes one per call, :func:`armtraj.solve_many` one per movement).
    """
    if o.certificate != "cost":
        raise ValueError(f"cost_certified_result: an outcome of the {o.certificate!r} certificate")
    lazy = LazySamples(cast(Trajectory, o.trajectory), o.B, samples)
    r = object.__new__(SolveResult)
    object.__setattr__(
        r,
        "__dict__",
        {
            "criterion": criterion,
            "plane": plane,
            "duration": duration,
            "cost": o.cost,
            "converged": o.converged,
            "status": o.status,
            "message": o.message,
            "iterations": o.iterations,
            "solve_time_s": solve_time_s,
            "arm": arm,
            "viscosity": o.B,
            "t": lazy,
            "theta": lazy,
            "hand": lazy,
            "speed": lazy,
            "torque": lazy,
            "trajectory": o.trajectory,
            "method": opts.method,
            "basis_size": o.K,
            "ep_residual_max": None,
            "ep_residual_rel": None,
            "cost_change": o.cost_change,
            "residual_history": o.history,
            "viscosity_iterations": o.viscosity_iterations,
            "timings": timings,
            "elbow_range": elbow_range,
            "within_joint_limits": within_joint_limits,
        },
    )
    return r


def outcome_fields(o: Outcome | None, opts: SolverOptions) -> dict:
    """Status, message and solver fields of a result from the core's :class:`Outcome` (None: a closed form)."""
    if o is None:
        return dict(converged=True, status=Status.CLOSED_FORM, message=MESSAGES[Status.CLOSED_FORM], iterations=0)
    cost_cert = o.certificate == "cost"
    return dict(
        converged=o.converged,
        status=o.status,
        message=o.message,
        iterations=o.iterations,
        method=opts.method,
        basis_size=o.K,
        ep_residual_max=None if cost_cert else o.ep_max,
        ep_residual_rel=None if cost_cert else o.ep_rel,
        cost_change=o.cost_change if cost_cert else None,
        residual_history=o.history,
        viscosity_iterations=o.viscosity_iterations,
    )
