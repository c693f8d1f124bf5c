r"""Planned trajectories: one representation that every criterion's solver returns.

A :class:`Trajectory` gives the joint angles and their time derivatives at
any time in ``[0, T]``, and from them the hand path, the tangential speed,
the joint torques and the cost of *any* criterion (CONVENTIONS.md):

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

import numpy as np

from ._errors import InputError
from ._jacobi import angle_jerk_profile, basis, gauss_legendre
from ._kinematics import hand_derivatives, joint_derivatives, check_plane
from ._dynamics import inverse_dynamics, torque_rate

__all__ = ["Trajectory", "SpectralTrajectory", "HandJerkTrajectory", "CRITERIA", "canonical_criterion"]

#: Accepted criterion names and aliases.
CRITERIA = {
    "hand-jerk": "hand-jerk", "hj": "hand-jerk", "minimum-hand-jerk": "hand-jerk",
    "angle-jerk": "angle-jerk", "aj": "angle-jerk", "minimum-angle-jerk": "angle-jerk",
    "torque-change": "torque-change", "tc": "torque-change",
    "commanded-torque-change": "commanded-torque-change", "ctc": "commanded-torque-change",
}


def canonical_criterion(criterion: str) -> str:
    from ._validate import choice

    return choice("criterion", criterion, CRITERIA)


_QUAD_NODES = 160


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
        tol = 1e-12 * max(self.duration, 1.0)
        if not np.all(np.isfinite(t)) or np.any(t < -tol) or np.any(t > self.duration + tol):
            raise InputError(f"t: times must lie in [0, {self.duration:g}] s")
        return np.clip(t, 0.0, self.duration)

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
        """Cost of ``criterion`` evaluated on this trajectory (CONVENTIONS.md units).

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
        from ._viscosity import resolve_viscosity, gomi_osu, mean_abs_torque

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


class SpectralTrajectory(Trajectory):
    r"""Angle-jerk trajectory plus a Jacobi-series correction (Eq. 15).

    .. math::
        \theta_i(t) = \theta_i^s + (\theta_i^f - \theta_i^s)\,\sigma(s)
                      + \sum_{k=0}^{K} a_{ik}\,Q_k(s),\qquad s = t/T,

    with :math:`\sigma(s) = 10s^3 - 15s^4 + 6s^5` and :math:`Q_k` of
    :mod:`armtraj._jacobi`. With all :math:`a_{ik} = 0` this is exactly the
    minimum angle-jerk trajectory (Eq. 5).

    Parameters
    ----------
    theta_start, theta_end : array_like (2,)
        Joint angles (rad) at t = 0 and t = T.
    coeffs : array_like (K + 1, 2), optional
        :math:`a_{ik}` (rad), column i for joint i; None for none.
    """

    max_order = 6

    def __init__(self, arm, plane, duration, theta_start, theta_end, coeffs=None, viscosity=None):
        super().__init__(arm, plane, duration, viscosity)
        self.theta_start = np.asarray(theta_start, dtype=float)
        self.theta_end = np.asarray(theta_end, dtype=float)
        self.coeffs = np.zeros((0, 2)) if coeffs is None else np.asarray(coeffs, dtype=float)

    @property
    def basis_size(self) -> int:
        return self.coeffs.shape[0]

    def _derivs(self, t, order):
        T = self.duration
        s = t / T
        sig = angle_jerk_profile(s, order)                       # (order+1, n)
        out = sig[:, :, None] * (self.theta_end - self.theta_start)
        out[0] += self.theta_start
        if self.coeffs.shape[0]:
            out += basis(s, self.coeffs.shape[0] - 1, order) @ self.coeffs
        scale = T ** -np.arange(order + 1)
        return out * scale[:, None, None]


class HandJerkTrajectory(Trajectory):
    r"""Minimum hand-jerk trajectory (Eqs. 2–3): a straight hand path with the
    minimum-jerk time profile, mapped to joint space by inverse kinematics.

    .. math:: p(t) = p^s + (p^f - p^s)\,\sigma(t/T)

    Raises :class:`InputError` if the straight segment leaves the reachable
    annulus of the arm.
    """

    max_order = 3

    def __init__(self, arm, plane, duration, hand_start, hand_end, viscosity=None):
        super().__init__(arm, plane, duration, viscosity)
        self.hand_start = np.asarray(hand_start, dtype=float)
        self.hand_end = np.asarray(hand_end, dtype=float)
        d = self.hand_end - self.hand_start
        # The distance to the shoulder is convex along the segment: its maximum is at an
        # end (checked by IK of the ends) and its minimum at the closest point.
        u = np.clip(-np.dot(self.hand_start, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
        rmin = np.linalg.norm(self.hand_start + u * d)
        inner = abs(arm.L1 - arm.L2)
        if rmin <= inner:
            raise InputError(
                f"start/end: the straight hand path passes {rmin:.4g} m from the shoulder, inside the "
                f"unreachable disc of radius {inner:.4g} m of this arm")
        self._theta_ref = None

    def _derivs(self, t, order):
        T = self.duration
        sig = angle_jerk_profile(t / T, order)
        d = self.hand_end - self.hand_start
        hd = [sig[m][:, None] * d * T**-m for m in range(order + 1)]
        hd[0] = hd[0] + self.hand_start
        q = joint_derivatives(self.arm, *hd, plane=self.plane)
        # inverse kinematics wraps theta1 into (-pi, pi]; keep it continuous with the start
        th = q[0]
        ref = joint_derivatives(self.arm, self.hand_start, plane=self.plane)[0]
        th[:, 0] = ref[0] + np.mod(th[:, 0] - ref[0] + np.pi, 2 * np.pi) - np.pi
        return np.stack(q)
