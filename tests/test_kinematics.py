import numpy as np
import pytest

import armtraj
from armtraj import InputError
from helpers import central_diff, random_angles, smooth_joint_path

PLANES = ["horizontal", "sagittal"]


@pytest.mark.parametrize("plane", PLANES)
def test_fk_ik_identity_over_workspace(arm, rng, plane):
    th = random_angles(rng, 2000, elbow_deg=(0.5, 179.5), shoulder_deg=(-179, 179))
    p = armtraj.forward_kinematics(arm, th, plane)
    back = armtraj.inverse_kinematics(arm, p, plane)
    np.testing.assert_allclose(armtraj.forward_kinematics(arm, back, plane), p, atol=1e-12)
    np.testing.assert_allclose(back[:, 1], th[:, 1], atol=1e-6)
    d = np.angle(np.exp(1j * (back[:, 0] - th[:, 0])))
    np.testing.assert_allclose(d, 0, atol=1e-6)


def test_frames_follow_conventions(arm):
    # horizontal: theta1 from +x counter-clockwise; straight arm along +y at theta1 = pi/2
    np.testing.assert_allclose(armtraj.forward_kinematics(arm, [np.pi / 2, 0.0]), [0, arm.L1 + arm.L2], atol=1e-15)
    # sagittal: theta1 = 0 is hanging straight down, positive is forward (+x)
    np.testing.assert_allclose(
        armtraj.forward_kinematics(arm, [0.0, 0.0], "sagittal"), [0, -(arm.L1 + arm.L2)], atol=1e-15
    )
    x, z = armtraj.forward_kinematics(arm, [0.1, 0.0], "sagittal")
    assert x > 0
    # elbow flexion moves the hand counter-clockwise around the elbow
    x, y = armtraj.forward_kinematics(arm, [0.0, np.pi / 2])
    np.testing.assert_allclose([x, y], [arm.L1, arm.L2], atol=1e-15)


@pytest.mark.parametrize("plane", PLANES)
def test_jacobian_matches_finite_differences(arm, rng, plane):
    th = random_angles(rng, 50)
    J = armtraj.jacobian(arm, th, plane)
    h = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        fd = (armtraj.forward_kinematics(arm, th + e, plane) - armtraj.forward_kinematics(arm, th - e, plane)) / (2 * h)
        np.testing.assert_allclose(J[..., j], fd, atol=1e-9)


@pytest.mark.parametrize("plane", PLANES)
def test_hand_derivative_maps_match_finite_differences(arm, rng, plane):
    q = smooth_joint_path(rng)
    t = np.linspace(0.1, 0.9, 17)
    hd = armtraj.hand_derivatives(arm, q(t, 0), q(t, 1), q(t, 2), q(t, 3), plane=plane)
    h = 1e-4
    for n in range(3):
        fd = central_diff(
            lambda tt: armtraj.hand_derivatives(arm, q(tt, 0), q(tt, 1), q(tt, 2), q(tt, 3), plane=plane)[n], t, h
        )
        np.testing.assert_allclose(hd[n + 1], fd, rtol=1e-7, atol=1e-7 * np.max(np.abs(hd[n + 1])))


@pytest.mark.parametrize("plane", PLANES)
def test_joint_derivative_maps_invert_hand_maps(arm, rng, plane):
    q = smooth_joint_path(rng)
    t = np.linspace(0, 1, 23)
    qs = [q(t, n) for n in range(4)]
    hd = armtraj.hand_derivatives(arm, *qs, plane=plane)
    back = armtraj.joint_derivatives(arm, *hd, plane=plane)
    for n in range(4):
        if n == 0:
            d = np.angle(np.exp(1j * (back[0] - qs[0])))
            np.testing.assert_allclose(d, 0, atol=1e-9)
        else:
            np.testing.assert_allclose(back[n], qs[n], rtol=1e-8, atol=1e-8 * np.max(np.abs(qs[n])))


def test_ik_rejects_unreachable(arm):
    with pytest.raises(InputError, match="outside the reachable annulus"):
        armtraj.inverse_kinematics(arm, [0.7, 0.0])
    with pytest.raises(InputError, match="outside the reachable annulus"):
        armtraj.inverse_kinematics(arm, [0.01, 0.02])  # inside the inner disc
    with pytest.raises(InputError, match="outside the reachable annulus"):
        armtraj.inverse_kinematics(arm, [arm.L1 + arm.L2, 0.0])  # elbow exactly straight
    with pytest.raises(InputError, match="finite"):
        armtraj.inverse_kinematics(arm, [np.nan, 0.3])


def test_ik_picks_human_elbow_branch(arm, rng):
    # Points anywhere in the annulus: IK returns the elbow in (0, pi), never the mirrored branch.
    r = rng.uniform(abs(arm.L1 - arm.L2) + 1e-6, arm.L1 + arm.L2 - 1e-6, 500)
    phi = rng.uniform(-np.pi, np.pi, 500)
    p = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
    for plane in ("horizontal", "sagittal"):
        th = armtraj.inverse_kinematics(arm, p, plane)
        assert np.all((th[:, 1] > 0) & (th[:, 1] < np.pi))
        np.testing.assert_allclose(armtraj.forward_kinematics(arm, th, plane), p, atol=1e-12)


def test_check_plane_takes_every_spelling_choice_takes():
    from armtraj._model.kinematics import PLANES, check_plane
    from armtraj._validate import choice

    assert all(k == k.strip().lower() for k in PLANES)  # what the lookup of the spelling as given relies on
    for value in [*PLANES, " Horizontal", "SAGITTAL ", "S", "vertical", "", 3, None, ["h"]]:
        try:
            want = choice("plane", value, PLANES)
        except armtraj.InputError as e:
            with pytest.raises(armtraj.InputError, match=str(e).replace("[", r"\[").replace("]", r"\]")):
                check_plane(value)
        else:
            assert check_plane(value) == want


def test_inverse_kinematics_is_the_formula_bit_for_bit():
    from armtraj._model.kinematics import inverse_kinematics, plane_offset

    def reference(arm, p, plane):  # the formula as first written (np.sum, np.stack)
        p = np.asarray(p, dtype=float)
        th2 = np.arccos((np.sum(p**2, axis=-1) - arm.L1**2 - arm.L2**2) / (2 * arm.L1 * arm.L2))
        th1 = (
            np.arctan2(p[..., 1], p[..., 0])
            - np.arctan2(arm.L2 * np.sin(th2), arm.L1 + arm.L2 * np.cos(th2))
            - plane_offset(plane)
        )
        return np.stack([(th1 + np.pi) % (2 * np.pi) - np.pi, th2], axis=-1)

    rng = np.random.default_rng(11)
    arm = armtraj.get_arm(None)
    for shape in [(2,), (1, 2), (2, 2), (50, 2), (3, 4, 2)]:
        r = rng.uniform(0.09, 0.62, shape[:-1])
        phi = rng.uniform(-np.pi, np.pi, shape[:-1])
        p = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
        for plane in ("horizontal", "sagittal"):
            got, want = inverse_kinematics(arm, p, plane), reference(arm, p, plane)
            assert got.shape == want.shape and got.tobytes() == want.tobytes()
