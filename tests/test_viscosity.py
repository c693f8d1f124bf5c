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
    assert V.panel_count(None) == 64               # angles that are not polynomials


@pytest.mark.parametrize("T, plane", [(0.5, "horizontal"), (3.0, "sagittal"), (6.0, "horizontal")])
def test_the_panel_rule_agrees_with_a_thousand_panels(T, plane):
    """The rule's mean |τ| against 1,024 panels, from short movements (K about 20) to slow ones
    (K about 80, where the 64 panels used before were off by 1e-13 and more)."""
    r = armtraj.solve("ctc", start_angles=[0.7, 1.96], end_angles=[0.69, 0.76], duration=T, plane=plane)
    traj = r.trajectory
    got = V.mean_abs_torque(traj)
    np.testing.assert_allclose(got, _mean_with(traj, 1024), rtol=1e-13)
    assert traj.segment_coeffs.shape[1] - 1 == r.basis_size          # the rule took the result's own K


def test_a_hand_space_trajectory_keeps_64_panels():
    r = armtraj.solve("hj", start=(-0.15, 0.30), end=(0.20, 0.45), duration=0.6)
    np.testing.assert_array_equal(V.mean_abs_torque(r.trajectory), _mean_with(r.trajectory, 64))
