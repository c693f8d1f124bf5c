r"""Rigid-body dynamics of the two-link arm (Eq. 7 of Wada et al. 2001).

.. math::
    \tau = M(\theta)\ddot\theta + h(\theta,\dot\theta) + B\dot\theta + g\,G(\theta)

with :math:`a = I_1 + I_2 + M_2L_1^2`, :math:`b = M_2L_1S_2`, :math:`d = I_2`,

.. math::
    M = \begin{pmatrix} a + 2b\cos\theta_2 & d + b\cos\theta_2 \\ d + b\cos\theta_2 & d\end{pmatrix},\quad
    h = b\sin\theta_2\begin{pmatrix} -(2\dot\theta_1+\dot\theta_2)\dot\theta_2 \\ \dot\theta_1^2\end{pmatrix},

.. math::
    G = \begin{pmatrix}(M_1S_1+M_2L_1)\sin\theta_1 + M_2S_2\sin(\theta_1+\theta_2)\\
                      M_2S_2\sin(\theta_1+\theta_2)\end{pmatrix},

``g = 9.8 m/s²`` in the sagittal plane and 0 in the horizontal plane. Torques
are in N·m. Everything is vectorised over leading (time, batch) axes:
angle-like inputs have shape ``(..., 2)``.
"""

from __future__ import annotations

import numpy as np

from armtraj._model.kinematics import GRAVITY, check_plane
from armtraj._errors import ArmtrajError

__all__ = ["mass_matrix", "inverse_dynamics", "torque_constants", "torque_rate", "forward_dynamics", "simulate"]


def _consts(arm):
    a = arm.I1 + arm.I2 + arm.M2 * arm.L1**2
    b = arm.M2 * arm.L1 * arm.S2
    d = arm.I2
    return a, b, d


def _gravity_consts(arm):
    """The coefficients of G: :math:`M_1S_1 + M_2L_1` and :math:`M_2S_2` (kg·m)."""
    return arm.M1 * arm.S1 + arm.M2 * arm.L1, arm.M2 * arm.S2


def torque_constants(arm, plane: str) -> np.ndarray:
    """(6,): a, b, d of M, the two coefficients of G and g: every constant of Eq. (7) with B = 0,
    for compiled code that evaluates the torques itself."""
    return np.array(_consts(arm) + _gravity_consts(arm) + (GRAVITY[check_plane(plane)],))


def _B(arm, B):
    return arm.B if B is None else np.asarray(B, dtype=float)


def mass_matrix(arm, theta) -> np.ndarray:
    """Inertia matrix ``M(theta)`` (kg·m²), shape ``(..., 2, 2)``."""
    theta = np.asarray(theta, dtype=float)
    a, b, d = _consts(arm)
    c2 = np.cos(theta[..., 1])
    m11 = a + 2 * b * c2
    m12 = d + b * c2
    m22 = np.full_like(c2, d)
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def _bias(arm, theta, dtheta, B, g):
    """h + B theta' + g G (everything but the inertial term), shape (..., 2)."""
    a, b, d = _consts(arm)
    th1, th2 = theta[..., 0], theta[..., 1]
    w1, w2 = dtheta[..., 0], dtheta[..., 1]
    s2 = np.sin(th2)
    s1, s12 = np.sin(th1), np.sin(th1 + th2)
    k1, k2 = _gravity_consts(arm)
    t1 = -b * s2 * (2 * w1 + w2) * w2 + B[..., 0, 0] * w1 + B[..., 0, 1] * w2 + g * (k1 * s1 + k2 * s12)
    t2 = b * s2 * w1**2 + B[..., 1, 0] * w1 + B[..., 1, 1] * w2 + g * k2 * s12
    return np.stack([t1, t2], -1)


def inverse_dynamics(arm, theta, dtheta, ddtheta, plane: str = "horizontal", B=None) -> np.ndarray:
    r"""Joint torques of Eq. (7), N·m, shape ``(..., 2)``.

    Parameters
    ----------
    arm : Arm
    theta, dtheta, ddtheta : array_like, shape (..., 2)
        Angles (rad), angular velocities (rad/s), accelerations (rad/s²).
    plane : {"horizontal", "sagittal"}
        Sets gravity (0 or 9.8 m/s²).
    B : array_like (2, 2) or (..., 2, 2), optional
        Viscosity (N·m·s/rad); default the arm's constant ``arm.B``. Pass
        zeros for the link torque without viscosity. Leading axes broadcast
        against those of the angles (one B per movement: shape (n, 1, 2, 2)
        for angles (n, m, 2)).
    """
    theta = np.asarray(theta, dtype=float)
    dtheta = np.asarray(dtheta, dtype=float)
    ddtheta = np.asarray(ddtheta, dtype=float)
    g = GRAVITY[check_plane(plane)]
    # M(θ) θ'' written out (M is symmetric, m22 constant): cheaper than forming M and an
    # einsum on the large arrays of the stacked Gomi-Osu iteration
    a, b, d = _consts(arm)
    c2 = np.cos(theta[..., 1])
    dd1, dd2 = ddtheta[..., 0], ddtheta[..., 1]
    m12 = d + b * c2
    inertial = np.stack([(a + 2 * b * c2) * dd1 + m12 * dd2, m12 * dd1 + d * dd2], -1)
    return inertial + _bias(arm, theta, dtheta, _B(arm, B), g)


def torque_rate(arm, theta, dtheta, ddtheta, dddtheta, plane: str = "horizontal", B=None) -> np.ndarray:
    r"""Time derivative of the torques of Eq. (7), N·m/s, shape ``(..., 2)``.

    .. math::
        \dot\tau = M\dddot\theta + \dot M\ddot\theta + \dot h + B\ddot\theta + g\dot G,

    with :math:`\dot M_{11} = -2b\sin\theta_2\dot\theta_2`,
    :math:`\dot M_{12} = -b\sin\theta_2\dot\theta_2`, and :math:`\dot h`,
    :math:`\dot G` by the chain rule.
    """
    th = np.asarray(theta, dtype=float)
    w = np.asarray(dtheta, dtype=float)
    al = np.asarray(ddtheta, dtype=float)
    j = np.asarray(dddtheta, dtype=float)
    B = _B(arm, B)
    g = GRAVITY[check_plane(plane)]
    a, b, d = _consts(arm)
    th1, th2 = th[..., 0], th[..., 1]
    w1, w2 = w[..., 0], w[..., 1]
    a1, a2 = al[..., 0], al[..., 1]
    s2, c2 = np.sin(th2), np.cos(th2)
    k1, k2 = _gravity_consts(arm)
    c1, c12 = np.cos(th1), np.cos(th1 + th2)
    M = mass_matrix(arm, th)
    inert = np.einsum("...ij,...j->...i", M, j)
    # dM/dt @ theta''
    dm1 = -2 * b * s2 * w2 * a1 - b * s2 * w2 * a2
    dm2 = -b * s2 * w2 * a1
    # d/dt of the Coriolis/centripetal terms
    dh1 = -b * (c2 * w2 * (2 * w1 + w2) * w2 + s2 * ((2 * a1 + a2) * w2 + (2 * w1 + w2) * a2))
    dh2 = b * (c2 * w2 * w1**2 + 2 * s2 * w1 * a1)
    dv = np.einsum("ij,...j->...i", B, al)
    dg1 = g * (k1 * c1 * w1 + k2 * c12 * (w1 + w2))
    dg2 = g * k2 * c12 * (w1 + w2)
    extra = np.stack([dm1 + dh1 + dg1, dm2 + dh2 + dg2], -1)
    return inert + extra + dv


def forward_dynamics(arm, theta, dtheta, tau, plane: str = "horizontal", B=None) -> np.ndarray:
    r"""Joint accelerations (rad/s²) produced by torques ``tau`` (N·m).

    Solves :math:`M(\theta)\ddot\theta = \tau - h - B\dot\theta - gG` for each
    sample; shapes ``(..., 2)``.
    """
    theta = np.asarray(theta, dtype=float)
    dtheta = np.asarray(dtheta, dtype=float)
    g = GRAVITY[check_plane(plane)]
    rhs = np.asarray(tau, dtype=float) - _bias(arm, theta, dtheta, _B(arm, B), g)
    return np.linalg.solve(mass_matrix(arm, theta), rhs[..., None])[..., 0]


def simulate(
    arm, torque, t_eval, theta0, dtheta0, plane: str = "horizontal", B=None, rtol: float = 1e-10, atol: float = 1e-12
):
    r"""Integrate the arm driven by a torque command.

    Parameters
    ----------
    torque : callable
        ``torque(t) -> (2,)`` torque (N·m) at time ``t`` (s).
    t_eval : array_like, shape (n,)
        Increasing output times (s); integration runs from ``t_eval[0]``.
    theta0, dtheta0 : array_like, shape (2,)
        Initial angles (rad) and velocities (rad/s).

    Returns
    -------
    theta, dtheta : ndarray, shape (n, 2)
    """
    from scipy.integrate import solve_ivp  # imported here: scipy.integrate costs ~0.5 s at import

    t_eval = np.asarray(t_eval, dtype=float)
    B = _B(arm, B)

    def rhs(t, y):
        th, w = y[:2], y[2:]
        return np.concatenate([w, forward_dynamics(arm, th, w, torque(t), plane, B)])

    y0 = np.concatenate([np.asarray(theta0, float), np.asarray(dtheta0, float)])
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), y0, t_eval=t_eval, rtol=rtol, atol=atol, method="DOP853")
    if not sol.success:
        raise ArmtrajError(f"forward simulation failed: {sol.message}")
    return sol.y[:2].T, sol.y[2:].T
