"""Planning one movement through fixed knots, for any criterion (private).

:class:`Planner` holds everything about a movement except the knot times:
the criterion, arm, plane, the postures (and hand positions) at the start,
the via points and the end, the start and end states, and the viscosity.
:meth:`Planner.solve` plans it for given knot times and returns a
:class:`Plan` with the trajectory, the total and per-segment costs and the
solver's outcome; :meth:`Planner.duration_gradient` gives the derivative of
the optimal cost with respect to the segment durations, which the via-time
optimization uses. Both the point-to-point :func:`armtraj.solve` and
:func:`armtraj.solve_via` stand on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtraj._model.kinematics import hand_derivatives
from armtraj._solvers.core import certify_cost, certify_residual
from armtraj._solvers.kernels.piecewise import PiecewiseKernel, duration_gradient, segment_costs
from armtraj._solvers.kernels.stacked import StackedKernel
from armtraj._solvers.options import SolverOptions
from armtraj._solvers.problem import Layout, Problem, SpectralSolution, StackedProblems
from armtraj._basis.splines import quintic_spline_states, spline_duration_gradient, spline_segment_costs
from armtraj._solvers.status import Outcome
from armtraj._trajectory import HandSplineTrajectory, PiecewiseTrajectory, SpectralTrajectory, Trajectory
from armtraj._model.viscosity import gomi_osu, mean_abs_torque

__all__ = ["Planner", "Plan", "Start"]


@dataclass
class Plan:
    knots: np.ndarray
    trajectory: Trajectory
    cost: float
    segment_costs: np.ndarray
    B: np.ndarray
    outcome: Outcome | None = None  # spectral Outcome (tc, ctc) or None (closed forms)
    states: np.ndarray | None = None  # knot states of the spline (hj: hand, aj: joints)


@dataclass(frozen=True)
class Start:
    """Where a torque-change solve starts, taken from another solved movement nearby.

    Parameters
    ----------
    trajectory : Trajectory
        Its trajectory. When it is piecewise with as many segments as the new
        movement, its Jacobi coefficients and the velocities and accelerations
        at its inner knots start Newton's method (the new movement's own knot
        positions replace its); else the minimum angle-jerk spline does.
    tau : ndarray (2,) or None
        Its mean absolute torques (N·m), the start of the Gomi–Osu fixed
        point (else the start trajectory's); ignored with a constant B.
        A trajectory or tau that is not finite everywhere (a diverged
        movement) is not used.

    Only where the iterations begin: the solve's tolerances, its certificate
    and its answer are those of a cold start (to the tolerances).
    """

    trajectory: Trajectory
    tau: np.ndarray | None = None

    def solution(self, prob: Problem) -> SpectralSolution | None:
        """The unknowns of ``prob`` at the trajectory's basis size, or None where it does not carry over."""
        traj = self.trajectory
        if not isinstance(traj, PiecewiseTrajectory) or len(traj.knots) != prob.n_seg + 1:
            return None
        coeffs = traj.segment_coeffs
        if coeffs.shape[1] == 0:  # a spline: no Jacobi terms, the cold start is the same kind
            return None
        if not (np.all(np.isfinite(coeffs)) and np.all(np.isfinite(traj.states))):
            return None  # a diverged movement starts nothing: the spline does
        layout = Layout(prob, coeffs.shape[1] - 1, lean=True)
        return SpectralSolution(layout.pack(coeffs, traj.states), layout, 0, True, "warm start")


class Planner:
    """A movement to plan through fixed postures; the knot times are chosen per solve.

    Parameters
    ----------
    criterion : str
        Canonical criterion name.
    arm, plane
    joint_positions, hand_positions : ndarray (n_knots, 2)
        Postures (rad) and hand positions (m) at the start, via points and end.
    start_state, end_state : ndarray (2, 2)
        Joint velocity (rad/s) and acceleration (rad/s²) at t = 0 and t = T.
    kind, B
        Viscosity: ``("gomi-osu", None)`` or ``("constant", B)``.
    options : SolverOptions
    """

    def __init__(
        self,
        criterion,
        arm,
        plane,
        joint_positions,
        hand_positions,
        start_state,
        end_state,
        kind,
        B,
        options: SolverOptions,
    ):
        self.criterion = criterion
        self.arm, self.plane = arm, plane
        self.joint_positions = np.asarray(joint_positions, float)
        self.hand_positions = np.asarray(hand_positions, float)
        self.start_state = np.asarray(start_state, float)
        self.end_state = np.asarray(end_state, float)
        self.kind, self.B = kind, B
        self.options = options

    # hand-space end states for the hand-jerk spline
    def _hand_state(self, k, joint_state):
        th = self.joint_positions[k]
        d = hand_derivatives(self.arm, th, joint_state[0], joint_state[1], plane=self.plane)
        return np.stack([d[1], d[2]])

    def solve(self, knots, warm: Plan | None = None, start: Start | None = None) -> Plan:
        """Plan the movement for the knot times ``knots`` (s, from 0 to T).

        ``warm``: a plan of this planner (other knot times) to start from, as
        the via-time optimization does; ``start``: a :class:`Start` from
        another movement (used only without ``warm``).
        """
        knots = np.asarray(knots, float)
        crit = self.criterion
        if crit == "hand-jerk":
            states = quintic_spline_states(
                knots, self.hand_positions, self._hand_state(0, self.start_state), self._hand_state(-1, self.end_state)
            )
            traj = HandSplineTrajectory(self.arm, self.plane, knots, states)
            seg = spline_segment_costs(knots, states)
            return self._kinematic(knots, traj, seg, states)
        if crit == "angle-jerk":
            states = quintic_spline_states(knots, self.joint_positions, self.start_state, self.end_state)
            if len(knots) == 2:
                traj = SpectralTrajectory(
                    self.arm,
                    self.plane,
                    knots[-1],
                    states[0, 0],
                    states[1, 0],
                    start_state=self.start_state,
                    end_state=self.end_state,
                )
            else:
                traj = PiecewiseTrajectory(self.arm, self.plane, knots, states)
            seg = spline_segment_costs(knots, states)
            return self._kinematic(knots, traj, seg, states)
        prob = Problem(
            self.arm,
            self.plane,
            knots,
            self.joint_positions,
            np.zeros((2, 2)) if self.B is None else np.asarray(self.B, float),
            self.start_state,
            self.end_state,
        )
        o = solve_torque_change(
            prob,
            self.kind == "gomi-osu",
            self.options,
            warm.outcome if (warm is not None and warm.outcome is not None) else None,
            None if warm is not None else start,
        )
        if o.solution is not None:
            seg = segment_costs(o.layout, o.solution.u)
        else:
            seg = np.array([o.cost])
        return Plan(knots, o.trajectory, float(np.sum(seg)), seg, o.B, o)

    def _kinematic(self, knots, traj, seg, states):
        B = self.B
        if self.kind == "gomi-osu":
            B = gomi_osu(mean_abs_torque(traj))
        traj.viscosity = np.asarray(B, float)
        return Plan(knots, traj, float(np.sum(seg)), seg, np.asarray(B, float), None, states)

    def duration_gradient(self, plan: Plan) -> np.ndarray:
        """dC*/dh_j, the derivative of the optimal cost with respect to each segment duration.

        Exact for the closed forms and for a constant viscosity (envelope
        theorem). With the Gomi–Osu rule B is held at its fixed point, which
        neglects how B would move with the times.
        """
        return plan_duration_gradient(plan)


def plan_duration_gradient(plan: Plan) -> np.ndarray:
    """:meth:`Planner.duration_gradient` of ``plan`` (it needs nothing of the planner)."""
    if plan.outcome is None:
        return spline_duration_gradient(plan.knots, plan.states)
    # only via-point plans ask (the via-time optimization), and those come from the piecewise kernel
    return duration_gradient(plan.outcome.layout, plan.outcome.solution.u)


def solve_torque_change(prob: Problem, gomi_osu_rule: bool, opts: SolverOptions, warm=None, start: Start | None = None):
    """The :class:`~armtraj._solvers.status.Outcome` of one torque-change problem through the core.

    The kernel follows from the problem and the certificate: the cost
    certificate runs the stacked kernel on a point-to-point movement (the code
    :func:`armtraj.solve_many` runs on many) and the piecewise kernel through
    via points; the residual certificate, whose Galerkin quadrature (2K + 32
    nodes) and collocation polish it needs, the piecewise kernel. ``warm``, an
    Outcome of as many knots (the same or moved), warm-starts; without it, a
    :class:`Start` from another movement may (through via points).
    """
    solution, tau = None if warm is None else warm.solution, None
    if warm is None and start is not None and prob.n_seg > 1:
        solution = start.solution(prob)
        tau = None if start.tau is None else np.asarray(start.tau, float)[None]
    if opts.certificate == "residual":
        return certify_residual(prob, gomi_osu_rule, opts, solution)
    warm_K = warm.K if warm is not None else None if solution is None else solution.K
    if prob.n_seg == 1:
        probs = StackedProblems.of([prob])
        coeffs = None if warm is None else _coefficients(warm)[None]
        kernel = StackedKernel(probs, coeffs)
    else:
        kernel = PiecewiseKernel(prob, lean=True, start=solution)
    return certify_cost(kernel, opts, gomi_osu_rule, warm_K, tau)[0]


def certify_point(
    arm, plane, T: float, theta_start, theta_end, B, start_state, end_state, gomi_osu_rule: bool, opts: SolverOptions
) -> Outcome:
    """The :class:`Outcome` of one point-to-point torque-change movement with the cost certificate.

    What :meth:`Planner.solve` runs for it (:func:`solve_torque_change` on the stacked kernel,
    without a warm start), on the same arrays, without the :class:`Problem` and the planner
    around it: :func:`armtraj.solve` calls this once per solve. ``B`` (2, 2), or None (zero;
    the Gomi–Osu rule starts from its own).
    """
    probs = StackedProblems.single(
        arm, plane, T, theta_start, theta_end, _ZERO_B if B is None else B, start_state, end_state
    )
    return certify_cost(StackedKernel(probs, None), opts, gomi_osu_rule, None)[0]


_ZERO_B = np.zeros((2, 2))
_ZERO_B.setflags(write=False)  # copied into the problem, never written


def _coefficients(o) -> np.ndarray:
    """Jacobi coefficients (2, K+1) of a one-segment outcome from either kernel."""
    if o.coeffs is not None:
        return o.coeffs.T
    return o.solution.coeffs.T
