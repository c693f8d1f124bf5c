"""What the baseline solvers share: the result object, a sampled trajectory, E along a trajectory."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from armtraj._model.arm import Arm, get_arm
from armtraj._errors import InputError
from armtraj._basis._generated import euler_poisson as gen
from armtraj._basis.jacobi import angle_jerk_profile, gauss_legendre
from armtraj._model.kinematics import GRAVITY, check_elbow, check_plane
from armtraj._trajectory import Trajectory
from armtraj._validate import positive_finite
from armtraj._model.viscosity import resolve_viscosity

__all__ = [
    "BaselineResult",
    "FunctionTrajectory",
    "euler_poisson_along",
    "ep_certificate",
    "check_inputs",
    "params",
    "angle_jerk_derivs",
    "accurate_cost",
]

COST_UNITS = "N^2*m^2/s"


def params(arm: Arm, plane: str, B) -> tuple:
    """The parameter tuple p of the generated code (M1, M2, L1, L2, S1, S2, I1, I2, B11, B12, B21, B22, g)."""
    B = np.asarray(B, float)
    return (
        arm.M1,
        arm.M2,
        arm.L1,
        arm.L2,
        arm.S1,
        arm.S2,
        arm.I1,
        arm.I2,
        B[0, 0],
        B[0, 1],
        B[1, 0],
        B[1, 1],
        GRAVITY[plane],
    )


def check_inputs(arm, plane, theta_start, theta_end, duration, B):
    """Validated (arm, plane, theta_start, theta_end, T, B) of a baseline call."""
    arm = get_arm(arm)
    plane = check_plane(plane)
    ths = check_elbow(theta_start, "theta_start")
    thf = check_elbow(theta_end, "theta_end")
    T = positive_finite("duration", duration)
    if B is None:
        raise InputError(
            "B: the baselines need an explicit constant viscosity (2x2, N*m*s/rad); "
            "use zeros for the torque-change criterion"
        )
    kind, Bm = resolve_viscosity(B, arm)
    if kind != "constant":
        raise InputError(
            "B: the baselines take a constant viscosity (a 2x2 matrix, 'table' or 'none'); "
            "for the Gomi-Osu rule pass the B of armtraj.solve's result"
        )
    return arm, plane, ths, thf, T, np.asarray(Bm, float)


def angle_jerk_derivs(theta_start, theta_end, T, t, order: int = 5) -> np.ndarray:
    """The minimum angle-jerk quintic (Eq. 5) and its time derivatives, shape (order + 1, n, 2)."""
    s = np.asarray(t, float) / T
    sig = angle_jerk_profile(s, order)  # (order+1, n)
    d = np.asarray(theta_end, float) - np.asarray(theta_start, float)
    out = sig[:, :, None] * d * (T ** -np.arange(order + 1.0))[:, None, None]
    out[0] += np.asarray(theta_start, float)
    return out


class FunctionTrajectory(Trajectory):
    """A :class:`armtraj.Trajectory` given by a function of time.

    Parameters
    ----------
    derivs : callable
        ``derivs(t, order) -> (order + 1, n, 2)``: joint angles (rad) and time
        derivatives (rad/s^m) at the times ``t`` (s, 1-D array inside [0, T]).
    max_order : int
        Highest derivative ``derivs`` provides.
    breakpoints : sequence of float, optional
        Times (s), ends included, between which the trajectory is smooth
        (quadrature for costs is done piece by piece).
    """

    def __init__(self, arm, plane, duration, derivs: Callable, max_order: int, breakpoints=None, viscosity=None):
        super().__init__(arm, plane, duration, viscosity)
        self._fn = derivs
        self.max_order = int(max_order)
        self._bp = (0.0, float(duration)) if breakpoints is None else tuple(float(b) for b in breakpoints)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return self._bp

    def _derivs(self, t, order):
        return np.asarray(self._fn(t, order), float)

    def quadrature(self, n_nodes: int | None = None):
        """Gauss–Legendre nodes and weights per smooth piece (fewer nodes per piece when there are many)."""
        n_pieces = len(self._bp) - 1
        if n_nodes is None:
            n_nodes = 160 if n_pieces == 1 else max(8, min(40, 1600 // n_pieces))
        return super().quadrature(n_nodes)


def accurate_cost(traj: Trajectory, B) -> float:
    """½∫Σ(dτ_i/dt)² dt (N²·m²/s) of a trajectory with the constant viscosity B, by piecewise Gauss quadrature."""
    return float(traj.cost("ctc", viscosity=np.asarray(B, float)))


def euler_poisson_along(traj: Trajectory, t, B) -> tuple[np.ndarray, np.ndarray]:
    """E_i of Eq. (11) (physical time) along a trajectory with derivatives up to order 6.

    Works for any :class:`armtraj.Trajectory` whose ``max_order`` is at least 6
    (armtraj.solve's spectral trajectories, the Newton-like baseline's
    collocation interpolant).

    Returns
    -------
    E : ndarray (n, 2)
        N²·m²/(s²·rad).
    terms : ndarray (n, 2, 4)
        The four terms ∂F/∂θ_i, D ∂F/∂θ_i', D² ∂F/∂θ_i'', D³ ∂F/∂θ_i''' whose
        alternating sum is E_i.
    """
    if traj.max_order < 6:
        raise InputError(f"this trajectory provides derivatives up to {traj.max_order}; E needs 6")
    q = np.moveaxis(traj.derivatives(t, 6), 1, 2)  # (7, 2, n)
    terms = gen.ep_terms(params(traj.arm, traj.plane, B), q)  # (2, 4, n)
    E = terms[:, 0] - terms[:, 1] + terms[:, 2] - terms[:, 3]
    return E.T, np.moveaxis(terms, -1, 0)


def ep_certificate(traj: Trajectory, B, n_grid: int = 201) -> tuple[float, float]:
    """(|E|max of Eq. (21) on a uniform grid of ``n_grid`` (>= 201) points, relative |E|max).

    The relative value divides by the largest summed magnitude of the four
    terms of Eq. (11), as armtraj.solve's certificate does.
    """
    t = np.linspace(0.0, traj.duration, max(int(n_grid), 201))
    E, terms = euler_poisson_along(traj, t, B)
    emax = float(np.max(np.sum(np.abs(E), axis=1)))
    scale = float(np.max(np.sum(np.abs(terms), axis=(1, 2))))
    return emax, (emax / scale if scale > 0 else 0.0)


@dataclass(frozen=True)
class BaselineResult:
    """The outcome of one baseline solve (Newton-like, steepest descent, FIRM).

    Attributes
    ----------
    method : str
        ``newton-like``, ``steepest-descent`` or ``firm``.
    converged : bool
        The method's own stopping rule was met (and, for the Newton-like
        method, solve_bvp reported success and the residual is small).
        A table of results shows '–' where this is False.
    status : str
        ``converged`` or why not (method specific, e.g. ``max-nodes``,
        ``singular-jacobian``, ``bc-not-satisfied``, ``max-iter``, ``diverged``).
    message : str
        Human-readable detail (for the Newton-like method, solve_bvp's own message).
    iterations : int
        Iterations of the method (Newton-like: solve_bvp's mesh iterations;
        steepest descent: gradient steps; FIRM: relaxation cycles).
    cost : float
        ½∫Σ(dτ_i/dt)² dt with the viscosity B (N²·m²/s), evaluated accurately on
        the returned trajectory (nan if the method produced no finite trajectory).
    t : ndarray (n,)
        Uniform sample times (s), both ends included.
    theta : ndarray (n, 2)
        Joint angles at ``t`` (rad).
    trajectory : Trajectory
        The method's trajectory as an :class:`armtraj.Trajectory` (evaluation at
        any time, hand path, torques, any criterion's cost).
        ``trajectory.max_order`` says how many derivatives exist: 6 for the
        Newton-like method (so E can be evaluated), 3 for the others.
    arm : Arm
    plane : str
    duration : float
        T, s.
    viscosity : ndarray (2, 2)
        The constant B (N·m·s/rad).
    solve_time_s : float
        Wall time, s.
    history : list of float
        The stopping quantity per iteration (see ``history_label``).
    history_label : str
        What ``history`` holds.
    cost_history : list of float
        N²·m²/s per iteration where the method has one: steepest descent, the
        penalized objective (cost + penalty) of each iterate, first entry the
        start; FIRM, the cost of each cycle's admissible trajectory, first
        entry the compensated start. Empty for the Newton-like method.
    boundary_error : float
        Largest violation of the boundary conditions by the returned trajectory:
        max over both ends and joints of |θ - θ_end| (rad), |θ'| (rad/s) and
        |θ''| (rad/s²) (a mixed-unit maximum, a feasibility check).
    via_times : ndarray (n_via,)
        Via times (s) (FIRM only; empty otherwise).
    via_thetas : ndarray (n_via, 2)
        Via postures (rad).
    via_error : float
        Largest |θ(t_via) - θ_via| (rad), 0 without via points.
    ep_residual_max, ep_residual_rel : float or None
        |E|max of Eq. (21) on 201 points of physical time and its relative
        version, where the trajectory has six derivatives (Newton-like); None
        otherwise.
    info : dict
        Method-specific details (settings, solve_bvp's status code, mesh size,
        penalty weight, grid size...).
    """

    method: str
    converged: bool
    status: str
    message: str
    iterations: int
    cost: float
    t: np.ndarray
    theta: np.ndarray
    trajectory: Trajectory = field(repr=False)
    arm: Arm = field(repr=False)
    plane: str = "horizontal"
    duration: float = 0.0
    viscosity: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    solve_time_s: float = 0.0
    history: list = field(default_factory=list, repr=False)
    history_label: str = ""
    cost_history: list = field(default_factory=list, repr=False)
    boundary_error: float = 0.0
    via_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    via_thetas: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    via_error: float = 0.0
    ep_residual_max: float | None = None
    ep_residual_rel: float | None = None
    info: dict = field(default_factory=dict)

    def ep_values(self, t=None) -> np.ndarray:
        """E_i (n, 2) of Eq. (11) at times ``t`` (s; default ``self.t``), N²·m²/(s²·rad).

        Only for trajectories with six derivatives (the Newton-like method); for
        the paper's Fig. 4, ``np.abs(result.ep_values(t))``.
        """
        t = self.t if t is None else np.asarray(t, float)
        return euler_poisson_along(self.trajectory, t, self.viscosity)[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (arrays as lists), with units."""

        def clean(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, (np.floating, np.integer)):
                return v.item()
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            return v

        d = {
            k: clean(getattr(self, k))
            for k in (
                "method",
                "converged",
                "status",
                "message",
                "iterations",
                "cost",
                "plane",
                "duration",
                "viscosity",
                "solve_time_s",
                "history",
                "history_label",
                "cost_history",
                "boundary_error",
                "via_times",
                "via_thetas",
                "via_error",
                "ep_residual_max",
                "ep_residual_rel",
                "info",
                "t",
                "theta",
            )
        }
        d["arm"] = self.arm.to_dict()
        d["units"] = {
            "cost": COST_UNITS,
            "t": "s",
            "theta": "rad",
            "duration": "s",
            "viscosity": "N*m*s/rad",
            "solve_time_s": "s",
            "via_times": "s",
            "via_thetas": "rad",
            "via_error": "rad",
        }
        return d


def boundary_error(traj: Trajectory, theta_start, theta_end) -> float:
    """max |θ - θ_end|, |θ'|, |θ''| at both ends (mixed units: rad, rad/s, rad/s²)."""
    q = traj.derivatives(np.array([0.0, traj.duration]), 2)  # (3, 2, 2)
    err = np.abs(q.copy())
    err[0, 0] = np.abs(q[0, 0] - theta_start)
    err[0, 1] = np.abs(q[0, 1] - theta_end)
    return float(np.max(err)) if np.all(np.isfinite(err)) else float("nan")


def gauss_pieces(edges: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes (n per piece) and weights on the pieces between consecutive ``edges``."""
    x, w = gauss_legendre(n)
    a, b = edges[:-1, None], edges[1:, None]
    return ((b - a) / 2 * x + (a + b) / 2).ravel(), ((b - a) / 2 * w).ravel()
