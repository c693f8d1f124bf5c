r"""Planned trajectories: one representation that every criterion's solver returns.

A :class:`Trajectory` gives the joint angles and their time derivatives at
any time in ``[0, T]``, and from them the hand path, the tangential speed,
the joint torques and the cost of *any* criterion (docs/conventions.md):

* hand jerk :math:`\tfrac12\int(\dddot x^2+\dddot y^2)dt` (m²/s⁵),
* angle jerk :math:`\tfrac12\int\sum_i(\theta_i^{(3)})^2dt` (rad²/s⁵),
* torque change :math:`\tfrac12\int\sum_i\dot\tau_i^2dt` with B = 0 (N²·m²/s),
* commanded torque change, the same with the viscosity B (a constant, or
  the Gomi–Osu rule evaluated on this trajectory).

Integrals use Gauss–Legendre quadrature on each smooth piece (between
``breakpoints``) with enough nodes to integrate the polynomial-trigonometric
integrands to rounding accuracy.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from armtraj._errors import InputError
from armtraj._basis.jacobi import gauss_legendre, series_derivatives, series_derivatives_at, series_tables
from armtraj._model.kinematics import hand_derivatives, joint_derivatives, check_plane
from armtraj._model.criteria import CRITERIA, canonical_criterion
from armtraj._model.dynamics import inverse_dynamics, torque_rate
from armtraj._basis.splines import spline_derivatives
from armtraj._model.viscosity import gomi_osu, mean_abs_torque, resolve_viscosity

__all__ = [
    "Trajectory",
    "PiecewiseTrajectory",
    "SpectralTrajectory",
    "HandSplineTrajectory",
    "HandJerkTrajectory",
    "CRITERIA",
    "canonical_criterion",
]

_QUAD_NODES = 160

#: Most numbers in the basis tables of one (n, order, K) that :meth:`Trajectory.uniform_derivatives`
#: keeps (1 MB; 32 of them at most): the 401 angles of the joint-limit verdict at K = 160 take 0.5 MB.
_TABLE_NUMBERS = 2**17


@lru_cache(maxsize=32)
def _uniform_tables(n: int, order: int, K: int):
    """``n`` uniform normalized times s of [0, 1] and their :func:`~armtraj._basis.jacobi.series_tables`."""
    s = np.linspace(0.0, 1.0, n)
    tables = series_tables(s, order, K)
    for a in (s, *tables):
        a.setflags(write=False)  # shared by every later call
    return s, tables


class Trajectory:
    """A rest-to-rest joint trajectory on ``[0, duration]`` (abstract base).

    Attributes
    ----------
    arm : Arm
    plane : str
        ``"horizontal"`` or ``"sagittal"``.
    duration : float
        Movement time T, s.
    max_order : int
        Highest time derivative of the joint angles that is available.
    breakpoints : tuple of float
        Times (s), ends included, between which the trajectory is smooth.
    viscosity : ndarray (2, 2)
        B (N·m·s/rad) used for :meth:`torque` when none is given.
    """

    max_order = 3

    def __init__(self, arm, plane: str, duration: float, viscosity=None):
        self.arm = arm
        self.plane = check_plane(plane)
        self.duration = float(duration)
        self.viscosity = np.zeros((2, 2)) if viscosity is None else np.asarray(viscosity, dtype=float)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return (0.0, self.duration)

    # -- to be provided by subclasses -------------------------------------------------
    def _derivs(self, t: np.ndarray, order: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- joint space ------------------------------------------------------------------
    def _times(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1:
            raise InputError(f"t: expected a 1-D array of times (s), got shape {t.shape}")
        if not t.size:
            return t
        # two reductions instead of five passes: NaN fails both comparisons, ±inf one of them
        lo, hi, T = t.min(), t.max(), self.duration
        tol = 1e-12 * max(T, 1.0)
        if not (lo >= -tol and hi <= T + tol):
            raise InputError(f"t: times must lie in [0, {T:g}] s")
        return np.clip(t, 0.0, T) if lo < 0.0 or hi > T else t

    def derivatives(self, t, order: int = 3) -> np.ndarray:
        r"""Joint angles and time derivatives, shape ``(order + 1, n, 2)``.

        ``out[m]`` is :math:`d^m\theta/dt^m` (rad/s^m) at the times ``t`` (s).
        """
        if not 0 <= order <= self.max_order:
            raise InputError(f"order: this trajectory provides derivatives up to {self.max_order}, asked {order}")
        return self._derivs(self._times(t), order)

    def theta(self, t) -> np.ndarray:
        """Joint angles (rad), shape (n, 2)."""
        return self.derivatives(t, 0)[0]

    def sample_times(self, n: int = 101) -> np.ndarray:
        """``n`` uniformly spaced times (s), both ends included."""
        return np.linspace(0.0, self.duration, int(n))

    def uniform_derivatives(self, n: int, order: int = 0) -> np.ndarray:
        r"""Joint angles and time derivatives at ``n`` uniformly spaced times, shape ``(order + 1, n, 2)``.

        The values of :meth:`derivatives` at :meth:`sample_times` (to rounding: a one-piece
        trajectory is evaluated at the normalized times ``linspace(0, 1, n)``, on basis tables
        kept per (n, order, K), which makes a verdict on many samples cheap for every result).
        """
        return self.derivatives(self.sample_times(n), order)

    def samples(self, n: int = 101, B=None) -> tuple[np.ndarray, ...]:
        """Everything a result holds per sample, from one evaluation of the joint derivatives.

        Parameters
        ----------
        n : int
            Number of uniformly spaced samples (:meth:`sample_times`), >= 2.
        B : array_like (2, 2), optional
            Viscosity of the torques (N·m·s/rad); default :attr:`viscosity`.

        Returns
        -------
        t : ndarray (n,)
            Times, s.
        theta : ndarray (n, 2)
            Joint angles, rad.
        hand : ndarray (n, 2)
            Hand positions, m.
        speed : ndarray (n,)
            Tangential hand speed, m/s.
        torque : ndarray (n, 2)
            Joint torques of Eq. (7) with B, N·m.
        """
        t = self.sample_times(n)
        q = self.derivatives(t, 2)
        hd = hand_derivatives(self.arm, q[0], q[1], plane=self.plane)
        torque = inverse_dynamics(self.arm, q[0], q[1], q[2], self.plane, self._B(B))
        return t, q[0], hd[0], np.linalg.norm(hd[1], axis=-1), torque

    # -- hand space -------------------------------------------------------------------
    def hand_derivatives(self, t, order: int = 3) -> np.ndarray:
        """Hand position (m) and time derivatives up to ``order`` (<= 3), shape (order+1, n, 2)."""
        q = self.derivatives(t, order)
        return np.stack(hand_derivatives(self.arm, *q, plane=self.plane))

    def hand(self, t) -> np.ndarray:
        """Hand position (m), shape (n, 2)."""
        return self.hand_derivatives(t, 0)[0]

    def speed(self, t) -> np.ndarray:
        """Tangential hand speed (m/s), shape (n,)."""
        return np.linalg.norm(self.hand_derivatives(t, 1)[1], axis=-1)

    # -- dynamics ---------------------------------------------------------------------
    def _B(self, B):
        return self.viscosity if B is None else np.asarray(B, dtype=float)

    def torque(self, t, B=None) -> np.ndarray:
        """Joint torques of Eq. (7) (N·m), shape (n, 2), with viscosity B (default ``self.viscosity``)."""
        q = self.derivatives(t, 2)
        return inverse_dynamics(self.arm, q[0], q[1], q[2], self.plane, self._B(B))

    def torque_rate(self, t, B=None) -> np.ndarray:
        """Time derivative of the torques (N·m/s), shape (n, 2)."""
        q = self.derivatives(t, 3)
        return torque_rate(self.arm, q[0], q[1], q[2], q[3], self.plane, self._B(B))

    # -- costs ------------------------------------------------------------------------
    def quadrature(self, n_nodes: int = _QUAD_NODES):
        """Gauss–Legendre nodes (s) and weights on each smooth piece, concatenated."""
        x, w = gauss_legendre(n_nodes)
        bp = np.asarray(self.breakpoints)
        a, b = bp[:-1, None], bp[1:, None]
        return ((b - a) / 2 * x + (a + b) / 2).ravel(), ((b - a) / 2 * w).ravel()

    def cost(self, criterion: str, viscosity=None) -> float:
        """Cost of ``criterion`` evaluated on this trajectory (docs/conventions.md units).

        Parameters
        ----------
        criterion : str
            ``hand-jerk``, ``angle-jerk``, ``torque-change`` or
            ``commanded-torque-change`` (or hj, aj, tc, ctc).
        viscosity : str or array_like, optional
            For the commanded torque change only: ``"gomi-osu"`` (the default;
            Eq. 9 evaluated on this trajectory), ``"table"``, ``"none"`` or a
            2×2 matrix.
        """
        crit = canonical_criterion(criterion)
        t, w = self.quadrature()
        if crit == "hand-jerk":
            f = self.hand_derivatives(t, 3)[3]
        elif crit == "angle-jerk":
            f = self.derivatives(t, 3)[3]
        elif crit == "torque-change":
            f = self.torque_rate(t, B=np.zeros((2, 2)))
        else:
            kind, B = resolve_viscosity("gomi-osu" if viscosity is None else viscosity, self.arm)
            if kind == "gomi-osu":
                B = gomi_osu(mean_abs_torque(self))
            f = self.torque_rate(t, B=B)
        return 0.5 * float(np.sum(w * np.sum(f**2, axis=-1)))

    # -- display ----------------------------------------------------------------------
    def __repr__(self) -> str:
        """One line: the class, plane, T, the smooth pieces and the Jacobi functions per joint."""
        parts = [self.plane, f"T = {self.duration:.4g} s"]
        n_pieces = len(self.breakpoints) - 1
        if n_pieces > 1:
            parts.append(f"{n_pieces} segments")
        coeffs = getattr(self, "segment_coeffs", None)
        if coeffs is not None:
            # K + 1 Jacobi functions per joint (docs/solver.md); none for a pure Hermite base
            parts.append(f"K = {coeffs.shape[1] - 1}" if coeffs.shape[1] else "no Jacobi correction")
        return f"<{type(self).__name__} " + ", ".join(parts) + ">"


def _segments(knots: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Segment index of each time (a knot time belongs to the segment it ends, 0 to the first)."""
    return np.clip(np.searchsorted(knots, t, side="left") - 1, 0, len(knots) - 2)


class PiecewiseTrajectory(Trajectory):
    r"""Joint trajectory made of segments between knots (via points), each a quintic
    Hermite interpolant of the knot states plus a Jacobi-series correction.

    On segment j, from knot time :math:`t_j` to :math:`t_{j+1}` (duration h,
    :math:`s = (t - t_j)/h`),

    .. math::
        \theta(t) = \sum_{m=0}^{2} h^m\big(\theta^{(m)}_j H_{0m}(s) + \theta^{(m)}_{j+1} H_{1m}(s)\big)
                    + \sum_{k=0}^{K} a_{jk} Q_k(s),

    where :math:`\theta^{(m)}_j` are the angle, velocity and acceleration at
    knot j and :math:`H` the quintic Hermite functions
    (:func:`armtraj._jacobi.hermite_basis`). The :math:`Q_k` vanish to second
    order at both ends, so the knot states are met exactly and θ, θ', θ''
    are continuous whatever the coefficients.

    Parameters
    ----------
    knots : array_like (n_seg + 1,)
        Increasing knot times (s), from 0 to T.
    states : array_like (n_seg + 1, 3, 2)
        Angle (rad), velocity (rad/s) and acceleration (rad/s²) at each knot.
    coeffs : array_like (n_seg, K + 1, 2), optional
        Jacobi coefficients per segment (rad); None for none.
    """

    max_order = 6

    def __init__(self, arm, plane, knots, states, coeffs=None, viscosity=None):
        knots = np.asarray(knots, dtype=float)
        super().__init__(arm, plane, knots[-1], viscosity)
        self.knots = knots
        self.states = np.asarray(states, dtype=float)
        n_seg = len(knots) - 1
        self.segment_coeffs = np.zeros((n_seg, 0, 2)) if coeffs is None else np.asarray(coeffs, dtype=float)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.knots)

    @property
    def basis_size(self) -> int:
        return self.segment_coeffs.shape[1]

    def _segment_derivs(self, j, s, order):
        h = self.knots[j + 1] - self.knots[j]
        return series_derivatives(
            s, order, self.states[j : j + 1], self.states[j + 1 : j + 2], self.segment_coeffs[j : j + 1], np.array([h])
        )[:, 0]

    def uniform_derivatives(self, n: int, order: int = 0) -> np.ndarray:
        n, order = int(n), int(order)
        if (
            len(self.knots) != 2
            or n * (order + 1) * (self.basis_size + 6) > _TABLE_NUMBERS
            or not 0 <= order <= self.max_order
        ):
            return super().uniform_derivatives(n, order)
        s, tables = _uniform_tables(n, order, self.basis_size - 1)
        return series_derivatives(
            s, order, self.states[:1], self.states[1:], self.segment_coeffs, np.array([self.duration]), tables
        )[:, 0]

    def uniform_elbow(self, n: int) -> np.ndarray | None:
        """The elbow angles (n,) of :meth:`uniform_derivatives` ``(n, 0)[0][:, 1]``, rad, for one segment.

        The same basis tables and matrix products, bit for bit, without the joint and the
        reshaping the joint-limit verdict of every result does not need; None for several
        segments (call :meth:`uniform_derivatives` then).
        """
        n = int(n)
        K1 = self.basis_size
        if len(self.knots) != 2 or n * (K1 + 6) > _TABLE_NUMBERS:
            return None
        _, (Hb, Q) = _uniform_tables(n, 0, K1 - 1)
        h = self.duration
        # the Hermite weights h^m a_m, h^m b_m (exact products), one row per joint, as series_derivatives lays them out
        w = (self.states * np.array((1.0, h, h * h))[:, None]).transpose(2, 0, 1).reshape(2, 6)
        # np.dot: the same BLAS product as @ (bit for bit, tested), at half the call's cost on these sizes
        x = np.dot(w, Hb.T)
        if K1:
            x = np.dot(self.segment_coeffs.transpose(0, 2, 1).reshape(2, K1), Q.T) + x
        return x[1]  # times h^0 = 1 there: the values themselves

    def _derivs(self, t, order):
        if len(self.knots) == 2:
            # one segment (every point-to-point movement): no search for the segments of the times
            return self._segment_derivs(0, (t - self.knots[0]) / (self.knots[1] - self.knots[0]), order)
        # every time on its own segment in one evaluation (not one per segment: a recording's
        # clock puts a few samples on each of many segments, and the calls cost more than the sums)
        seg = _segments(self.knots, t)
        k0 = self.knots[seg]
        s = (t - k0) / (self.knots[seg + 1] - k0)
        return series_derivatives_at(s, seg, order, self.states, self.segment_coeffs, np.diff(self.knots))

    def knot_jumps(self, order: int = 6) -> np.ndarray:
        """Jumps (right limit minus left limit) of derivatives 0..order at the interior knots.

        Returns shape (n_seg - 1, order + 1, 2), in rad/s^n.
        """
        n = len(self.knots) - 1
        out = np.zeros((max(n - 1, 0), order + 1, 2))
        for i in range(1, n):
            left = self._segment_derivs(i - 1, np.array([1.0]), order)[:, 0]
            right = self._segment_derivs(i, np.array([0.0]), order)[:, 0]
            out[i - 1] = right - left
        return out


class SpectralTrajectory(PiecewiseTrajectory):
    r"""Point-to-point trajectory of Eq. (15): the angle-jerk quintic plus a Jacobi series.

    .. math::
        \theta_i(t) = \theta_i^s + (\theta_i^f - \theta_i^s)\,\sigma(s)
                      + \sum_{k=0}^{K} a_{ik}\,Q_k(s),\qquad s = t/T,

    with :math:`\sigma(s) = 10s^3 - 15s^4 + 6s^5` and :math:`Q_k` of
    :mod:`armtraj._jacobi`. With all :math:`a_{ik} = 0` this is exactly the
    minimum angle-jerk trajectory (Eq. 5). A movement that does not start or
    end at rest (re-planning on the move) gives ``start_state`` /
    ``end_state``: velocity and acceleration (rad/s, rad/s²), shape (2, 2);
    the base is then the quintic Hermite interpolant of the end states.

    Parameters
    ----------
    theta_start, theta_end : array_like (2,)
        Joint angles (rad) at t = 0 and t = T.
    coeffs : array_like (K + 1, 2), optional
        :math:`a_{ik}` (rad), column i for joint i; None for none.
    """

    def __init__(
        self,
        arm,
        plane,
        duration,
        theta_start,
        theta_end,
        coeffs=None,
        viscosity=None,
        start_state=None,
        end_state=None,
    ):
        states = np.zeros((2, 3, 2))
        states[0, 0], states[1, 0] = theta_start, theta_end
        if start_state is not None:
            states[0, 1:] = start_state
        if end_state is not None:
            states[1, 1:] = end_state
        c = None if coeffs is None else np.asarray(coeffs, dtype=float)[None]
        super().__init__(arm, plane, [0.0, float(duration)], states, c, viscosity)
        self.theta_start = self.states[0, 0]
        self.theta_end = self.states[1, 0]

    @classmethod
    def of_solver(
        cls, arm, plane: str, duration: float, states: np.ndarray, coeffs: np.ndarray, viscosity: np.ndarray
    ) -> "SpectralTrajectory":
        """The trajectory of a solver's own arrays, taken as they are: the same attributes as the
        constructor makes, without its conversions (the stacked kernel makes one per movement of a
        batch; the constructor took 14 µs of it, this 2 µs).

        ``plane`` canonical, ``duration`` a float (s), ``states`` (2, 3, 2) float64 (the ends'
        angles, velocities and accelerations), ``coeffs`` (K + 1, 2) float64, ``viscosity`` (2, 2)
        float64; all kept, not copied. tests/test_trajectory.py checks the attributes against the
        constructor's.
        """
        self = cls.__new__(cls)
        self.__dict__.update(
            arm=arm,
            plane=plane,
            duration=duration,
            viscosity=viscosity,
            knots=np.array((0.0, duration)),
            states=states,
            segment_coeffs=coeffs[None],
            theta_start=states[0, 0],
            theta_end=states[1, 0],
        )
        return self

    @property
    def coeffs(self) -> np.ndarray:
        """Jacobi coefficients, shape (K + 1, 2)."""
        return self.segment_coeffs[0]


class HandSplineTrajectory(Trajectory):
    r"""Minimum hand-jerk trajectory: the hand follows the minimum-jerk quintic spline
    through its knots (Flash & Hogan 1985; Eqs. 2–3 of Wada et al. 2001 without
    via points), mapped to joint space by inverse kinematics.

    Parameters
    ----------
    knots : array_like (n_seg + 1,)
        Knot times (s), 0 to T.
    hand_states : array_like (n_seg + 1, 3, 2)
        Hand position (m), velocity (m/s) and acceleration (m/s²) at the knots
        (see :func:`armtraj._splines.quintic_spline_states`).

    Raises :class:`InputError` if the hand path leaves the reachable annulus of the arm.
    """

    max_order = 3

    def __init__(self, arm, plane, knots, hand_states, viscosity=None):
        knots = np.asarray(knots, dtype=float)
        super().__init__(arm, plane, knots[-1], viscosity)
        self.knots = knots
        self.hand_states = np.asarray(hand_states, dtype=float)
        inner, outer = abs(arm.L1 - arm.L2), arm.L1 + arm.L2
        if len(knots) == 2 and not np.any(self.hand_states[:, 1:]):
            # a straight segment: the distance to the shoulder is convex along it, so its
            # minimum is at the closest point and its maximum at an end (checked by IK)
            p0, d = self.hand_states[0, 0], self.hand_states[1, 0] - self.hand_states[0, 0]
            u = np.clip(-np.dot(p0, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
            r = np.array([np.linalg.norm(p0 + u * d)])
        else:
            t = np.concatenate([np.linspace(a, b, 65) for a, b in zip(knots[:-1], knots[1:])])
            r = np.linalg.norm(spline_derivatives(knots, self.hand_states, t, 0)[0], axis=-1)
        if np.min(r) <= inner:
            raise InputError(
                f"start/end: the hand path passes {np.min(r):.4g} m from the shoulder, inside the "
                f"unreachable disc of radius {inner:.4g} m of this arm"
            )
        if np.max(r) >= outer:
            raise InputError(
                f"via: the hand path reaches {np.max(r):.4g} m from the shoulder, beyond the "
                f"reach {outer:.4g} m of this arm"
            )

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.knots)

    def _derivs(self, t, order):
        hd = spline_derivatives(self.knots, self.hand_states, t, order)
        q = joint_derivatives(self.arm, *hd, plane=self.plane)
        # inverse kinematics wraps theta1 into (-pi, pi]; keep it continuous with the start
        th = q[0]
        ref = joint_derivatives(self.arm, self.hand_states[0, 0], plane=self.plane)[0]
        th[:, 0] = ref[0] + np.mod(th[:, 0] - ref[0] + np.pi, 2 * np.pi) - np.pi
        return np.stack(q)


class HandJerkTrajectory(HandSplineTrajectory):
    r"""Point-to-point minimum hand-jerk trajectory (Eqs. 2–3): a straight hand path with
    the minimum-jerk time profile :math:`p(t) = p^s + (p^f - p^s)\,\sigma(t/T)`, mapped
    to joint space by inverse kinematics.
    """

    def __init__(self, arm, plane, duration, hand_start, hand_end, viscosity=None):
        states = np.zeros((2, 3, 2))
        states[0, 0], states[1, 0] = hand_start, hand_end
        super().__init__(arm, plane, [0.0, float(duration)], states, viscosity)
        self.hand_start = self.hand_states[0, 0]
        self.hand_end = self.hand_states[1, 0]
