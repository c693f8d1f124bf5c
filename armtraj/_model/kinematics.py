r"""Forward and inverse kinematics of the planar two-link arm, both planes.

Frames follow docs/conventions.md. The shoulder is the origin.

* Horizontal plane (x right, y forward, angles from +x counter-clockwise):
  :math:`p = L_1 e^{i\theta_1} + L_2 e^{i(\theta_1+\theta_2)}` read as ``(x, y)``.
* Sagittal plane (x forward, z up, ``theta1`` from the arm hanging down):
  :math:`x = L_1\sin\theta_1 + L_2\sin(\theta_1+\theta_2)`,
  :math:`z = -L_1\cos\theta_1 - L_2\cos(\theta_1+\theta_2)`, which is the
  horizontal formula with ``theta1`` replaced by ``theta1 - pi/2``.

Time derivatives are exact: with :math:`\phi_1 = \theta_1 + c`,
:math:`\phi_2 = \phi_1 + \theta_2` (``c`` the plane's offset), the hand is a
sum of terms :math:`L e^{i\phi}` whose derivatives are

.. math::
    \tfrac{d}{dt} e^{i\phi} = i\dot\phi\,e^{i\phi},\quad
    \tfrac{d^2}{dt^2} e^{i\phi} = (i\ddot\phi - \dot\phi^2)e^{i\phi},\quad
    \tfrac{d^3}{dt^3} e^{i\phi} = (i\dddot\phi - 3\dot\phi\ddot\phi - i\dot\phi^3)e^{i\phi}.

All functions broadcast over leading axes: angles have shape ``(..., 2)``
(shoulder, elbow), hand quantities shape ``(..., 2)`` (x, y) or (x, z).
"""

from __future__ import annotations

import numpy as np

from armtraj._errors import InputError
from armtraj._validate import choice, vector2

__all__ = [
    "PLANES",
    "plane_offset",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "hand_derivatives",
    "joint_derivatives",
]

#: Accepted plane names and aliases.
PLANES = {"horizontal": "horizontal", "h": "horizontal", "sagittal": "sagittal", "s": "sagittal"}

#: Gravity (m/s²) acting along -z in the sagittal plane; none in the horizontal plane.
GRAVITY = {"horizontal": 0.0, "sagittal": 9.8}


def check_plane(plane: str) -> str:
    """Canonical plane name, or :class:`InputError`."""
    # an accepted spelling as it is (PLANES' keys are stripped and lower case): what choice() gives, at a
    # dict lookup (trajectories and the kernels' tables ask for every solve)
    if type(plane) is str:
        canonical = PLANES.get(plane)
        if canonical is not None:
            return canonical
    return choice("plane", plane, PLANES)


def plane_offset(plane: str) -> float:
    """Angle (rad) added to ``theta1`` to reuse the horizontal-plane formulas."""
    return 0.0 if check_plane(plane) == "horizontal" else -np.pi / 2


def _phases(theta: np.ndarray, plane: str):
    off = plane_offset(plane)
    phi1 = theta[..., 0] + off
    phi2 = phi1 + theta[..., 1]
    return np.exp(1j * phi1), np.exp(1j * phi2)


def _to_xy(z: np.ndarray) -> np.ndarray:
    return np.stack([z.real, z.imag], axis=-1)


def forward_kinematics(arm, theta, plane: str = "horizontal") -> np.ndarray:
    """Hand position (m) from joint angles (rad), shape ``(..., 2)``."""
    theta = np.asarray(theta, dtype=float)
    e1, e2 = _phases(theta, plane)
    return _to_xy(arm.L1 * e1 + arm.L2 * e2)


def jacobian(arm, theta, plane: str = "horizontal") -> np.ndarray:
    r"""Jacobian :math:`\partial p/\partial\theta` (m/rad), shape ``(..., 2, 2)``.

    ``J[..., a, j]`` is the derivative of hand coordinate ``a`` with respect to
    joint angle ``j``.
    """
    theta = np.asarray(theta, dtype=float)
    e1, e2 = _phases(theta, plane)
    c1 = _to_xy(1j * (arm.L1 * e1 + arm.L2 * e2))  # d p / d theta1
    c2 = _to_xy(1j * arm.L2 * e2)  # d p / d theta2
    return np.stack([c1, c2], axis=-1)


def hand_derivatives(
    arm, theta, dtheta=None, ddtheta=None, dddtheta=None, plane: str = "horizontal"
) -> list[np.ndarray]:
    r"""Hand position and its time derivatives from joint derivatives.

    Parameters
    ----------
    arm : Arm
    theta, dtheta, ddtheta, dddtheta : array_like, shape (..., 2)
        Joint angles (rad) and their first three time derivatives (rad/s,
        rad/s², rad/s³). Give as many as the orders wanted; a missing higher
        order stops the list.
    plane : {"horizontal", "sagittal"}

    Returns
    -------
    list of ndarray, each shape (..., 2)
        ``[p, p', p'', p''']`` up to the highest order given (m, m/s, m/s², m/s³).
    """
    theta = np.asarray(theta, dtype=float)
    e1, e2 = _phases(theta, plane)
    out = [_to_xy(arm.L1 * e1 + arm.L2 * e2)]
    if dtheta is None:
        return out
    d = np.asarray(dtheta, dtype=float)
    w1, w2 = d[..., 0], d[..., 0] + d[..., 1]
    out.append(_to_xy(arm.L1 * 1j * w1 * e1 + arm.L2 * 1j * w2 * e2))
    if ddtheta is None:
        return out
    dd = np.asarray(ddtheta, dtype=float)
    a1, a2 = dd[..., 0], dd[..., 0] + dd[..., 1]
    out.append(_to_xy(arm.L1 * (1j * a1 - w1**2) * e1 + arm.L2 * (1j * a2 - w2**2) * e2))
    if dddtheta is None:
        return out
    ddd = np.asarray(dddtheta, dtype=float)
    j1, j2 = ddd[..., 0], ddd[..., 0] + ddd[..., 1]
    out.append(
        _to_xy(arm.L1 * (1j * j1 - 3 * w1 * a1 - 1j * w1**3) * e1 + arm.L2 * (1j * j2 - 3 * w2 * a2 - 1j * w2**3) * e2)
    )
    return out


def _solve2(J: np.ndarray, b: np.ndarray) -> np.ndarray:
    # Explicit 2x2 inverse: vectorised, and exact enough away from singularity
    # (inverse kinematics already rejects elbow angles at 0 or pi).
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    x0 = (J[..., 1, 1] * b[..., 0] - J[..., 0, 1] * b[..., 1]) / det
    x1 = (-J[..., 1, 0] * b[..., 0] + J[..., 0, 0] * b[..., 1]) / det
    return np.stack([x0, x1], axis=-1)


def joint_derivatives(arm, hand, dhand=None, ddhand=None, dddhand=None, plane: str = "horizontal") -> list[np.ndarray]:
    r"""Joint angles and their time derivatives from hand derivatives.

    The inverse of :func:`hand_derivatives`:
    :math:`\theta = \mathrm{IK}(p)`, :math:`\dot\theta = J^{-1}\dot p`,
    :math:`\ddot\theta = J^{-1}(\ddot p - b_2)`, :math:`\dddot\theta = J^{-1}(\dddot p - b_3)`,
    where :math:`b_n` is the part of the n-th hand derivative that does not
    contain the n-th joint derivative (computed with it set to zero).

    Returns
    -------
    list of ndarray, each shape (..., 2)
        ``[theta, theta', theta'', theta''']`` up to the highest order given.
    """
    theta = inverse_kinematics(arm, hand, plane)
    out = [theta]
    if dhand is None:
        return out
    J = jacobian(arm, theta, plane)
    zero = np.zeros_like(theta)
    d = _solve2(J, np.asarray(dhand, dtype=float))
    out.append(d)
    if ddhand is None:
        return out
    b2 = hand_derivatives(arm, theta, d, zero, plane=plane)[2]
    dd = _solve2(J, np.asarray(ddhand, dtype=float) - b2)
    out.append(dd)
    if dddhand is None:
        return out
    b3 = hand_derivatives(arm, theta, d, dd, zero, plane=plane)[3]
    out.append(_solve2(J, np.asarray(dddhand, dtype=float) - b3))
    return out


def inverse_kinematics(arm, hand, plane: str = "horizontal", name: str = "hand position") -> np.ndarray:
    """Joint angles (rad) of the human branch (elbow in (0, π)) for hand positions (m).

    Raises
    ------
    InputError
        If any position is not finite or lies outside the open annulus
        ``|L1 - L2| < r < L1 + L2`` (where the elbow would be at 0 or π or
        the point is out of reach). ``name`` labels the argument in the message.
    """
    # the same ufuncs on the same arrays as ever (the values bit for bit), with the method forms of the
    # reductions and no np.stack: a solve from hand positions spends its validation here
    p = np.asarray(hand, dtype=float)
    if p.shape[-1:] != (2,):
        raise InputError(f"{name}: expected (x, y) pairs, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise InputError(f"{name}: expected finite coordinates, got {p.tolist()}")
    r2 = np.square(p).sum(axis=-1)
    c2 = (r2 - arm.L1**2 - arm.L2**2) / (2 * arm.L1 * arm.L2)
    inside = (c2 > -1.0) & (c2 < 1.0)
    if not inside.all():
        rmin, rmax = abs(arm.L1 - arm.L2), arm.L1 + arm.L2
        first = p[~inside][0] if p.ndim > 1 else p
        r = float(np.hypot(*first))
        raise InputError(
            f"{name}: {np.round(first, 6).tolist()} m (distance {r:.4g} m from the shoulder) is "
            f"outside the reachable annulus {rmin:.4g} m < r < {rmax:.4g} m of this arm"
        )
    th2 = np.arccos(c2)
    off = plane_offset(plane)
    th1 = np.arctan2(p[..., 1], p[..., 0]) - np.arctan2(arm.L2 * np.sin(th2), arm.L1 + arm.L2 * np.cos(th2)) - off
    out = np.empty(p.shape)
    out[..., 0] = (th1 + np.pi) % (2 * np.pi) - np.pi
    out[..., 1] = th2
    return out


def _elbow_error(name: str, elbow: float, where: str = "") -> InputError:
    return InputError(
        f"{name}: elbow angle {elbow:.6g} rad ({np.degrees(elbow):.4g} deg){where} is outside "
        "(0, pi); a human elbow is flexed between 0 and 180 deg"
    )


#: The elbow's range (rad, open): a straight arm is 0, an elbow folded onto the upper arm π.
ELBOW_RANGE = (0.0, np.pi)

#: The shoulder angles accepted as postures (rad, closed): one turn; an angle outside is another
#: description of a posture inside, and a movement to it would spin the arm.
SHOULDER_RANGE = (-np.pi, np.pi)


def _shoulder_error(name: str, shoulder: float, where: str = "") -> InputError:
    return InputError(
        f"{name}{where}: shoulder angle {float(np.degrees(shoulder)):.6g} deg is outside "
        f"[-180, 180] deg (one turn; give the same posture within it)"
    )


def check_elbow(theta, name: str = "angles") -> np.ndarray:
    """Validate joint angles: finite, shape (2,), elbow strictly inside (0, π), shoulder in [-π, π]."""
    th = vector2(name, theta, " (rad)")
    if not ELBOW_RANGE[0] < th[1] < ELBOW_RANGE[1]:
        raise _elbow_error(name, th[1])
    if not SHOULDER_RANGE[0] <= th[0] <= SHOULDER_RANGE[1]:
        raise _shoulder_error(name, th[0])
    return th


def elbow_range(theta) -> tuple:
    """(smallest, largest) elbow angle (rad) of joint-angle samples ``theta`` (..., n, 2), and whether
    it stays inside the elbow's range (0, π) throughout: ``(lo, hi, within)``."""
    e = np.asarray(theta, float)[..., 1]
    lo, hi = float(np.min(e)), float(np.max(e))
    return lo, hi, bool(ELBOW_RANGE[0] < lo and hi < ELBOW_RANGE[1])


def check_elbows(theta, name: str, labels=None) -> np.ndarray:
    """Validate finite (n, 2) joint angles row by row, elbow inside (0, π); the message names the
    first bad row as ``movement labels[k]`` (default k)."""
    th = np.asarray(theta, dtype=float)
    bad = np.nonzero(~((th[:, 1] > 0.0) & (th[:, 1] < np.pi)))[0]
    if len(bad):
        k = bad[0]
        raise _elbow_error(name, th[k, 1], f" of movement {k if labels is None else labels[k]}")
    bad = np.nonzero(~((th[:, 0] >= SHOULDER_RANGE[0]) & (th[:, 0] <= SHOULDER_RANGE[1])))[0]
    if len(bad):
        k = bad[0]
        raise _shoulder_error(name, th[k, 0], f" of movement {k if labels is None else labels[k]}")
    return th
