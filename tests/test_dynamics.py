import numpy as np
import pytest

import armtraj
from helpers import central_diff, random_angles, smooth_joint_path

PLANES = ["horizontal", "sagittal"]


def _eq7_scalar(arm, th, w, a, B, g):
    """Eq. (7) of Wada et al. 2001 written out term by term, one sample."""
    M1, M2, L1, S1, S2, I1, I2 = arm.M1, arm.M2, arm.L1, arm.S1, arm.S2, arm.I1, arm.I2  # (L2 does not enter Eq. 7)
    c2, s2 = np.cos(th[1]), np.sin(th[1])
    t1 = (
        (I1 + I2 + 2 * M2 * L1 * S2 * c2 + M2 * L1**2) * a[0]
        + (I2 + M2 * L1 * S2 * c2) * a[1]
        - M2 * L1 * S2 * (2 * w[0] + w[1]) * w[1] * s2
        + B[0][0] * w[0]
        + B[0][1] * w[1]
        + g * ((M1 * S1 + M2 * L1) * np.sin(th[0]) + M2 * S2 * np.sin(th[0] + th[1]))
    )
    t2 = (
        (I2 + M2 * L1 * S2 * c2) * a[0]
        + I2 * a[1]
        + M2 * L1 * S2 * w[0] ** 2 * s2
        + B[1][1] * w[1]
        + B[1][0] * w[0]
        + g * M2 * S2 * np.sin(th[0] + th[1])
    )
    return np.array([t1, t2])


@pytest.mark.parametrize("plane,g", [("horizontal", 0.0), ("sagittal", 9.8)])
def test_inverse_dynamics_is_eq7(arm, rng, plane, g):
    th = random_angles(rng, 20)
    w, a = rng.normal(0, 3, (20, 2)), rng.normal(0, 20, (20, 2))
    B = rng.normal(0, 1, (2, 2))
    tau = armtraj.inverse_dynamics(arm, th, w, a, plane, B)
    for k in range(20):
        np.testing.assert_allclose(tau[k], _eq7_scalar(arm, th[k], w[k], a[k], B, g), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("plane", PLANES)
def test_torque_rate_matches_finite_differences(arm, rng, plane):
    q = smooth_joint_path(rng)
    t = np.linspace(0.05, 0.95, 19)
    B = arm.B
    rate = armtraj.torque_rate(arm, q(t, 0), q(t, 1), q(t, 2), q(t, 3), plane, B)
    fd = central_diff(lambda tt: armtraj.inverse_dynamics(arm, q(tt, 0), q(tt, 1), q(tt, 2), plane, B), t, 1e-4)
    np.testing.assert_allclose(rate, fd, rtol=1e-8, atol=1e-8 * np.max(np.abs(rate)))


@pytest.mark.parametrize("plane", PLANES)
def test_forward_dynamics_inverts_inverse_dynamics(arm, rng, plane):
    th = random_angles(rng, 30)
    w, a = rng.normal(0, 3, (30, 2)), rng.normal(0, 20, (30, 2))
    tau = armtraj.inverse_dynamics(arm, th, w, a, plane)
    np.testing.assert_allclose(armtraj.forward_dynamics(arm, th, w, tau, plane), a, rtol=1e-11, atol=1e-10)


def test_simulation_reproduces_a_planned_movement(arm):
    r = armtraj.solve(
        "aj", start_angles=[0.3, 1.6], end_angles=[0.9, 1.0], duration=0.5, plane="sagittal", viscosity="table"
    )
    traj = r.trajectory
    t = np.linspace(0, 0.5, 11)
    th, w = armtraj.simulate(arm, lambda s: traj.torque([s])[0], t, traj.theta([0])[0], [0, 0], "sagittal", arm.B)
    np.testing.assert_allclose(th, traj.theta(t), atol=1e-7)


def test_mass_matrix_symmetric_positive_definite(arm, rng):
    M = armtraj.mass_matrix(arm, random_angles(rng, 100, elbow_deg=(0, 180)))
    np.testing.assert_array_equal(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_inverse_dynamics_with_one_viscosity_per_movement(arm, rng):
    th = rng.uniform(0.2, 2.0, (3, 5, 2))
    dth, ddth = rng.normal(0, 2, (3, 5, 2)), rng.normal(0, 5, (3, 5, 2))
    B = rng.uniform(0, 2, (3, 2, 2))
    both = armtraj.inverse_dynamics(arm, th, dth, ddth, "sagittal", B[:, None])
    for k in range(3):
        np.testing.assert_allclose(
            both[k], armtraj.inverse_dynamics(arm, th[k], dth[k], ddth[k], "sagittal", B[k]), rtol=1e-14, atol=1e-14
        )
    assert not np.allclose(both[0], armtraj.inverse_dynamics(arm, th[0], dth[0], ddth[0], "sagittal", B[1]))
