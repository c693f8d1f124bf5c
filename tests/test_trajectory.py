"""The planned-trajectory object and the closed-form kinematic criteria."""

import numpy as np
import pytest
from scipy.integrate import quad

import armtraj
from armtraj import InputError

START, END = (-0.15, 0.30), (0.20, 0.45)


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_hand_jerk_is_straight_with_closed_form_speed_and_cost(plane):
    start, end = ((0.15, -0.45), (0.40, -0.10)) if plane == "sagittal" else (START, END)
    T = 0.7
    r = armtraj.solve("hj", start, end, T, plane=plane, samples=201)
    d = np.subtract(end, start)
    D = np.linalg.norm(d)
    # straight: every sample lies on the segment
    rel = r.hand - start
    cross = rel[:, 0] * d[1] - rel[:, 1] * d[0]
    np.testing.assert_allclose(cross, 0, atol=1e-12)
    np.testing.assert_allclose(r.hand[[0, -1]], [start, end], atol=1e-12)
    # peak speed 1.875 D / T at T / 2
    assert r.speed.max() == pytest.approx(1.875 * D / T, rel=1e-12)
    assert r.t[np.argmax(r.speed)] == pytest.approx(T / 2)
    # cost 360 D^2 / T^5 per axis
    assert r.cost == pytest.approx(360 * (d @ d) / T**5, rel=1e-12)
    # the joint trajectory reproduces that hand path
    np.testing.assert_allclose(armtraj.forward_kinematics(r.arm, r.theta, plane), r.hand, atol=1e-12)


def test_angle_jerk_matches_eq5():
    ths, thf, T = np.array([0.2, 1.7]), np.array([1.1, 0.8]), 0.6
    r = armtraj.solve("aj", start_angles=ths, end_angles=thf, duration=T, samples=51)
    s = r.t / T
    eq5 = ths + (ths - thf) * (-10 * s**3 + 15 * s**4 - 6 * s**5)[:, None]
    np.testing.assert_allclose(r.theta, eq5, atol=1e-14)
    assert r.cost == pytest.approx(360 * np.sum((thf - ths) ** 2) / T**5, rel=1e-12)


@pytest.mark.parametrize("criterion", ["hj", "aj"])
def test_rest_to_rest_boundary_conditions_exact(criterion):
    r = armtraj.solve(criterion, START, END, 0.5)
    q = r.trajectory.derivatives([0.0, 0.5], 2)
    np.testing.assert_allclose(q[0], armtraj.inverse_kinematics(r.arm, np.array([START, END])), atol=1e-14)
    np.testing.assert_allclose(q[1:], 0, atol=1e-12)


def test_cost_of_any_criterion_by_quadrature_is_accurate():
    r = armtraj.solve("hj", START, END, 0.5)
    traj = r.trajectory
    B = traj.arm.B
    for crit, f in [
        ("torque-change", lambda t: np.sum(traj.torque_rate([t], B=np.zeros((2, 2)))[0] ** 2)),
        ("angle-jerk", lambda t: np.sum(traj.derivatives([t], 3)[3, 0] ** 2)),
    ]:
        ref = 0.5 * quad(f, 0, 0.5, epsabs=0, epsrel=1e-13, limit=200)[0]
        assert traj.cost(crit) == pytest.approx(ref, rel=1e-11)
    ref = 0.5 * quad(lambda t: np.sum(traj.torque_rate([t], B=B)[0] ** 2), 0, 0.5, epsrel=1e-13, limit=200)[0]
    assert traj.cost("ctc", viscosity="table") == pytest.approx(ref, rel=1e-11)


def test_each_closed_form_is_optimal_for_its_own_criterion():
    hj = armtraj.solve("hj", START, END, 0.5).trajectory
    aj = armtraj.solve("aj", START, END, 0.5).trajectory
    assert hj.cost("hj") < aj.cost("hj")
    assert aj.cost("aj") < hj.cost("aj")


def test_gomi_osu_torques_for_kinematic_criteria():
    r = armtraj.solve("aj", START, END, 0.5, viscosity="gomi-osu")
    from armtraj._model.viscosity import gomi_osu, mean_abs_torque

    np.testing.assert_allclose(r.viscosity, gomi_osu(mean_abs_torque(r.trajectory)))
    assert r.viscosity[0, 1] == r.viscosity[1, 0] > 0.175


def test_mean_abs_torque_with_sign_changes():
    from armtraj._model.viscosity import mean_abs_torque

    traj = armtraj.solve("aj", START, END, 0.5).trajectory
    for i in range(2):
        ref = (
            quad(
                lambda t: abs(traj.torque([t], B=np.zeros((2, 2)))[0, i]), 0, 0.5, limit=400, epsabs=1e-14, epsrel=1e-13
            )[0]
            / 0.5
        )
        assert mean_abs_torque(traj)[i] == pytest.approx(ref, rel=1e-10)


def test_trajectory_rejects_times_outside_and_high_orders():
    traj = armtraj.solve("hj", START, END, 0.5).trajectory
    for bad in ([0.6], [0.1, np.nan], [np.inf], [-np.inf, 0.2], [-1e-6]):
        with pytest.raises(InputError, match="times must lie"):
            traj.theta(bad)
    with pytest.raises(InputError, match="up to 3"):
        traj.derivatives([0.1], 4)
    # rounding outside [0, T] is clipped to the ends; the caller's times are not touched
    t = np.array([-1e-14, 0.25, 0.5 + 1e-14])
    np.testing.assert_array_equal(traj.theta(t), traj.theta([0.0, 0.25, 0.5]))
    assert t[0] == -1e-14 and traj.theta(np.zeros(0)).shape == (0, 2)


def _trajectories():
    """One of each kind: one-segment spectral (ctc), angle jerk without Jacobi part, via points, hand spline."""
    yield armtraj.solve("ctc", START, END, 0.6, viscosity="table").trajectory
    yield armtraj.solve("aj", START, END, 0.6).trajectory
    yield armtraj.solve_via("ctc", START, END, 0.8, [(0.05, 0.48)], via_times=[0.3], viscosity="table").trajectory
    yield armtraj.solve("hj", START, END, 0.6).trajectory


@pytest.mark.parametrize("traj", list(_trajectories()), ids=["spectral", "aj", "via", "hand-spline"])
def test_samples_and_uniform_derivatives_are_the_trajectorys_values(traj):
    n, B = 31, np.array([[1.4, 0.3], [0.3, 1.6]])  # none of the trajectories carries this B
    t, theta, hand, speed, torque = traj.samples(n, B)
    np.testing.assert_array_equal(t, traj.sample_times(n))
    np.testing.assert_array_equal(theta, traj.theta(t))
    np.testing.assert_allclose(hand, traj.hand(t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(speed, traj.speed(t), rtol=0, atol=1e-14)
    np.testing.assert_allclose(torque, traj.torque(t, B=B), rtol=0, atol=1e-12)
    assert not np.allclose(torque, traj.torque(t))  # B given, not the trajectory's own
    for order in (0, 2):
        want = traj.derivatives(t, order)
        got = traj.uniform_derivatives(n, order)
        scale = np.max(np.abs(want), axis=(1, 2), keepdims=True)
        assert got.shape == want.shape and np.all(np.abs(got - want) <= 1e-13 * scale)
        again = traj.uniform_derivatives(n, order)  # from the kept tables: the same numbers
        np.testing.assert_array_equal(again, got)


def test_uniform_derivatives_past_the_kept_tables_and_at_every_order():
    from armtraj._trajectory import _TABLE_NUMBERS, _uniform_tables

    traj = next(_trajectories())
    n = _TABLE_NUMBERS // (2 * (traj.basis_size + 6)) + 1
    misses = _uniform_tables.cache_info().misses
    np.testing.assert_array_equal(traj.uniform_derivatives(n, 1), traj.derivatives(traj.sample_times(n), 1))
    assert _uniform_tables.cache_info().misses == misses  # too large to keep: not kept
    traj.uniform_derivatives(n - 1, 1)
    assert _uniform_tables.cache_info().misses == misses + 1
    assert traj.uniform_derivatives(5, 6).shape == (7, 5, 2)
    with pytest.raises(InputError, match="up to 6"):
        traj.uniform_derivatives(5, 7)


def test_hand_path_through_the_unreachable_disc_is_rejected():
    with pytest.raises(InputError, match="unreachable disc"):
        armtraj.solve("hj", (-0.2, 0.05), (0.2, 0.05), 0.5)


def test_uniform_elbow_is_that_of_uniform_derivatives():
    # the joint-limit verdict of every point-to-point result reads the elbow alone: the same numbers, bit for bit
    from armtraj._trajectory import PiecewiseTrajectory, SpectralTrajectory

    rng = np.random.default_rng(7)
    arm = armtraj.Arm()
    for _ in range(200):
        K = int(rng.integers(-1, 60))
        coeffs = None if K < 0 else rng.normal(size=(K + 1, 2)) * 10.0 ** rng.integers(-8, 2)
        states = [rng.normal(size=(2, 2)) if rng.random() < 0.5 else None for _ in range(2)]
        traj = SpectralTrajectory(
            arm,
            "sagittal",
            float(rng.uniform(0.05, 3.0)),
            rng.uniform(-3, 3, 2),
            rng.uniform(0.1, 3, 2),
            coeffs,
            None,
            *states,
        )
        for n in (2, 101, 401):
            elbow = traj.uniform_elbow(n)
            assert elbow.tobytes() == traj.uniform_derivatives(n, 0)[0][:, 1].tobytes()
    via = PiecewiseTrajectory(arm, "horizontal", [0.0, 0.3, 0.7], np.zeros((3, 3, 2)) + 0.5)
    assert via.uniform_elbow(401) is None


def test_a_solver_made_trajectory_has_the_constructors_attributes():
    """SpectralTrajectory.of_solver (the stacked kernel's) sets what the constructor sets: the same
    attribute names, values, dtypes and shapes, and so the same samples."""
    arm = armtraj.Arm()
    a, b = np.array([0.1, 1.2]), np.array([0.6, 0.8])
    s0, s1 = np.array([[0.3, -0.2], [1.0, 2.0]]), np.array([[0.1, 0.4], [-1.0, 0.5]])
    coeffs = np.random.default_rng(3).normal(size=(9, 2)) * 1e-3
    B = arm.B.copy()
    made = armtraj.SpectralTrajectory(arm, "sagittal", 0.7, a, b, coeffs, B, s0, s1)
    states = np.stack([np.vstack([a, s0]), np.vstack([b, s1])])
    fast = armtraj.SpectralTrajectory.of_solver(arm, "sagittal", 0.7, states, coeffs.copy(), B)
    assert type(fast) is type(made) and vars(fast).keys() == vars(made).keys()
    for name, value in vars(made).items():
        other = getattr(fast, name)
        assert type(other) is type(value), name
        if isinstance(value, np.ndarray):
            assert other.dtype == value.dtype and other.shape == value.shape, name
            np.testing.assert_array_equal(other, value, err_msg=name)
        else:
            assert other == value, name
    np.testing.assert_array_equal(fast.samples(11, B)[1], made.samples(11, B)[1])
