"""The Gomi–Osu viscosity's mean absolute torque (armtraj/_model/viscosity.py)."""

import numpy as np
import pytest

import armtraj
from armtraj._model import viscosity as V


def _mean_with(traj, panels):
    t, half = V.panel_times(traj.breakpoints, panels)
    tau = traj.torque(t.ravel(), B=np.zeros((2, 2))).reshape(t.shape + (2,))
    f = np.moveaxis(tau, -1, 0)
    return V.abs_integrals(f, np.broadcast_to(half, f.shape[:2])) / traj.duration


def test_panel_count_grows_with_the_basis_size():
    assert [V.panel_count(K) for K in (0, 12, 24, 80)] == [16, 28, 40, 96]
    assert V.panel_count(None) == 64  # angles that are not polynomials


@pytest.mark.parametrize("T, plane", [(0.5, "horizontal"), (3.0, "sagittal"), (6.0, "horizontal")])
def test_the_panel_rule_agrees_with_a_thousand_panels(T, plane):
    """The rule's mean |τ| against 1,024 panels, from short movements (K about 20) to slow ones
    (K about 80, where the 64 panels used before were off by 1e-13 and more)."""
    r = armtraj.solve("ctc", start_angles=[0.7, 1.96], end_angles=[0.69, 0.76], duration=T, plane=plane)
    traj = r.trajectory
    got = V.mean_abs_torque(traj)
    np.testing.assert_allclose(got, _mean_with(traj, 1024), rtol=1e-13)
    assert traj.segment_coeffs.shape[1] - 1 == r.basis_size  # the rule took the result's own K


def test_a_hand_space_trajectory_keeps_64_panels():
    r = armtraj.solve("hj", start=(-0.15, 0.30), end=(0.20, 0.45), duration=0.6)
    np.testing.assert_array_equal(V.mean_abs_torque(r.trajectory), _mean_with(r.trajectory, 64))


def test_the_dissipation_check_decides_as_the_eigenvalues_do():
    """resolve_viscosity's closed-form smaller eigenvalue of the symmetric part accepts and rejects
    the same matrices as numpy.linalg.eigvalsh, from 1e-3 to 1e3 N·m·s/rad, at the boundary too."""
    arm = armtraj.Arm()
    rng = np.random.default_rng(7)
    mats = [rng.normal(size=(2, 2)) * 10.0 ** rng.uniform(-3, 3) for _ in range(400)]
    # on the boundary: semi-definite (eigenvalue 0, accepted), and just past it (rejected)
    mats += [
        np.array([[1.0, 1.0], [1.0, 1.0]]),
        np.array([[2.0, 1.0 + 1e-9], [1.0 + 1e-9, 0.5]]),
        np.array([[1.0, 3.0], [-1.0, 1.0]]),
        np.zeros((2, 2)),
    ]
    for B in mats:
        low = np.linalg.eigvalsh((B + B.T) / 2)[0]
        ok = low >= -1e-12 * max(np.abs(B).max(), 1.0)
        if ok:
            kind, got = V.resolve_viscosity(B, arm)
            assert kind == "constant" and np.array_equal(got, B)
        else:
            with pytest.raises(armtraj.InputError, match="dissipate energy") as e:
                V.resolve_viscosity(B, arm)
            shown = float(str(e.value).rsplit("eigenvalue ", 1)[1])
            assert shown == pytest.approx(low, rel=1e-5, abs=1e-12)


@pytest.mark.parametrize("B", [[[np.nan, 0.0], [0.0, 1.0]], [[1.0, np.inf], [0.0, 1.0]], [1.0, 2.0, 3.0]])
def test_a_viscosity_that_is_not_a_finite_2x2_matrix_is_rejected(B):
    with pytest.raises(armtraj.InputError, match="expected a finite 2x2 matrix"):
        V.resolve_viscosity(B, armtraj.Arm())
