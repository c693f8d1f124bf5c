"""Via-point movements: fixed via times, via-time optimization, re-planning (armtraj._via)."""

import numpy as np
import pytest

import armtraj
from armtraj import InputError, TimeOptions

START, END, VIA = (-0.15, 0.35), (0.20, 0.40), [(0.05, 0.48)]
T1 = 0.77


def _flash_hogan(t_knots, x_knots, t):
    """Minimum-jerk path through via points at given times, rest to rest, in the truncated-power
    form x(t) = sum_k c_k t^k + sum_i pi_i (t - t_i)_+^5 (Flash & Hogan 1985): a quintic with
    jumps only in the fifth derivative at the via points. Independent of armtraj's splines."""
    T = t_knots[-1]
    vias = t_knots[1:-1]
    n = len(vias)
    x0, xT = x_knots[0], x_knots[-1]

    def row(tt, d):
        # d-th derivative of the basis [t^3, t^4, t^5, (t - t_i)_+^5 ...] at tt (c0 = x0, c1 = c2 = 0)
        poly = [np.prod(range(k - d + 1, k + 1)) * tt ** (k - d) for k in (3, 4, 5)]
        tp = [np.prod(range(5 - d + 1, 6)) * max(tt - ti, 0.0) ** (5 - d) for ti in vias]
        return poly + tp

    A = [row(T, 0), row(T, 1), row(T, 2)] + [row(ti, 0) for ti in vias]
    out = []
    for dim in range(x_knots.shape[1]):
        rhs = [xT[dim] - x0[dim], 0.0, 0.0] + [x_knots[i + 1][dim] - x0[dim] for i in range(n)]
        c = np.linalg.solve(np.array(A, float), rhs)
        out.append(x0[dim] + np.array([np.dot(row(tt, 0), c) for tt in t]))
    return np.stack(out, -1)


@pytest.mark.parametrize("vias,times", [([(0.05, 0.48)], [0.3]), ([(0.0, 0.45), (0.12, 0.30)], [0.2, 0.55])])
def test_hand_jerk_via_solution_is_flash_and_hogan(vias, times):
    r = armtraj.solve_via("hj", START, END, T1, vias, via_times=times, samples=301)
    knots = np.array([0.0] + times + [T1])
    ref = _flash_hogan(knots, np.array([START] + vias + [END]), r.t)
    np.testing.assert_allclose(r.hand, ref, atol=1e-12)
    np.testing.assert_allclose(r.trajectory.hand(knots[1:-1]), vias, atol=1e-12)


@pytest.mark.parametrize("crit", ["hj", "aj", "tc", "ctc"])
def test_via_on_the_point_to_point_optimum_reproduces_it(crit):
    visc = "table" if crit == "ctc" else None
    p2p = armtraj.solve(crit, START, END, T1, viscosity=visc)
    tv = 0.37 * T1
    via = p2p.trajectory.hand([tv])
    r = armtraj.solve_via(crit, START, END, T1, via, via_times=[tv], viscosity=visc)
    assert r.cost == pytest.approx(p2p.cost, rel=1e-9)
    np.testing.assert_allclose(r.theta, p2p.theta, atol=1e-8)


def test_angle_jerk_via_is_a_C4_quintic_spline():
    r = armtraj.solve_via("aj", START, END, T1, [(0.0, 0.45), (0.12, 0.30)], via_times=[0.2, 0.55])
    jumps = r.trajectory.knot_jumps(5)
    scale = np.abs(r.trajectory.derivatives(np.linspace(0, T1, 50), 5)).max(axis=(1, 2))
    assert np.all(np.abs(jumps[:, :5]).max(axis=(0, 2)) <= 1e-9 * scale[:5])
    assert np.all(np.abs(jumps[:, 5]).max(axis=-1) > 1e-3 * scale[5])  # only the 5th derivative jumps


@pytest.mark.parametrize("crit", ["tc", "ctc"])
def test_derivatives_0_to_4_continuous_at_via_points(crit):
    # the residual certificate: the natural conditions at the knots hold pointwise
    r = armtraj.solve_via(
        crit,
        START,
        END,
        1.0,
        [(0.0, 0.45), (0.12, 0.30), (0.18, 0.36)],
        via_times=[0.25, 0.5, 0.72],
        options=armtraj.SolverOptions(certificate="residual"),
    )
    traj = r.trajectory
    jumps = np.abs(traj.knot_jumps(5)).max(axis=(0, 2))
    scale = np.abs(traj.derivatives(np.linspace(0, 1.0, 200), 5)).max(axis=(1, 2))
    assert np.all(jumps[:5] <= 1e-7 * scale[:5]), jumps / scale
    assert jumps[5] > 1e-4 * scale[5]  # the 5th may jump: the test can tell
    assert np.all(r.knot_jumps <= 1e-7 * scale[:5])
    assert r.converged and r.ep_residual_rel <= 1e-6


casadi_reference = pytest.importorskip("casadi_reference")
ARM = armtraj.Arm()
ARM_DICT = {k: getattr(ARM, k) for k in ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")}


@pytest.mark.parametrize(
    "crit,plane,vias,times,T,visc",
    [
        ("tc", "horizontal", [(0.05, 0.48)], [0.3], 0.77, None),
        ("ctc", "sagittal", [(0.25, -0.30), (0.35, -0.10), (0.20, 0.05)], [0.3, 0.6, 0.9], 1.2, "table"),
        (
            "ctc",
            "horizontal",
            [(-0.1, 0.45), (0.0, 0.5), (0.1, 0.42), (0.15, 0.3), (0.05, 0.25)],
            [0.2, 0.4, 0.65, 0.9, 1.1],
            1.4,
            "gomi-osu",
        ),
    ],
)
def test_via_costs_agree_with_casadi_ipopt(crit, plane, vias, times, T, visc):
    start, end = ((0.1, -0.45), (0.3, -0.2)) if plane == "sagittal" else (START, END)
    r = armtraj.solve_via(crit, start, end, T, vias, via_times=times, plane=plane, viscosity=visc)
    assert r.converged
    ths = armtraj.inverse_kinematics(ARM, np.array(start), plane)
    thf = armtraj.inverse_kinematics(ARM, np.array(end), plane)
    vth = [armtraj.inverse_kinematics(ARM, np.array(v), plane) for v in vias]
    kw = dict(via_times=times, via_thetas=vth)
    if visc == "gomi-osu":
        ref = casadi_reference.reference_cost(ARM_DICT, plane, ths, thf, T, viscosity="gomi-osu", **kw)
    else:
        B = np.zeros((2, 2)) if visc is None else ARM.B
        ref = casadi_reference.reference_cost(ARM_DICT, plane, ths, thf, T, B=B, **kw)
    assert ref["success"]
    assert r.cost == pytest.approx(ref["cost"], rel=1e-6)


def test_envelope_gradient_matches_finite_differences_of_the_optimal_cost():
    r = armtraj.solve_via("ctc", START, END, T1, VIA, via_times=[0.33], viscosity="table")
    g = r.duration_gradient  # dC*/dh for h = (t_v, T - t_v)

    def cost(tv, T):
        return armtraj.solve_via("ctc", START, END, T, VIA, via_times=[tv], viscosity="table").cost

    d = 1e-5
    dh1 = (cost(0.33 + d, T1 + d) - cost(0.33 - d, T1 - d)) / (2 * d)  # first segment longer
    dh2 = (cost(0.33, T1 + d) - cost(0.33, T1 - d)) / (2 * d)  # second segment longer
    np.testing.assert_allclose(g, [dh1, dh2], rtol=1e-6)


@pytest.mark.parametrize("crit", ["hj", "aj", "tc", "ctc"])
def test_optimal_times_are_never_worse_than_wada2004(crit):
    w = armtraj.solve_via(
        crit, START, END, T1, VIA, via_times=[0.25], times="wada2004", time_options=TimeOptions(beta=0.12), throw=False
    )
    o = armtraj.solve_via(crit, START, END, T1, VIA, via_times=[0.25], times="optimal")
    assert o.converged and o.time_converged
    assert o.cost <= w.cost * (1 + 1e-12)
    g = o.duration_gradient
    if crit != "ctc":  # at the optimum all dC*/dt_i are equal (Eq. 19 of the 2004 paper)
        assert np.ptp(g) <= 1e-5 * abs(g.mean())


def test_wada2004_lowers_the_cost_monotonically_on_the_one_via_example():
    r = armtraj.solve_via(
        "aj", START, END, T1, VIA, via_times=[0.25], times="wada2004", time_options=TimeOptions(beta=0.2)
    )
    h = np.array(r.cost_history)
    assert r.time_converged and r.time_iterations > 3
    assert np.all(np.diff(h) <= 1e-12 * h[0])
    assert len(r.dt_std_history) == len(h)


def test_wada2004_with_the_papers_beta_on_a_short_movement_reports_its_cycle():
    # beta = 0.65 s against T = 0.77 s: the relaxation factor beta/(T + beta) = 0.46 makes the
    # paper's update overshoot every time; it is reported, not returned as converged.
    r = armtraj.solve_via("ctc", START, END, T1, VIA, via_times=[0.25], times="wada2004", throw=False)
    assert not r.converged and r.status == "times-not-converged" and "period-2" in r.message
    with pytest.raises(armtraj.ConvergenceError):
        armtraj.solve_via("ctc", START, END, T1, VIA, via_times=[0.25], times="wada2004")


def test_wada2004_fixed_point_is_not_the_optimum_for_ctc():
    """The paper's condition (B): its iteration settles where the dC*/dt_i differ."""
    w = armtraj.solve_via(
        "ctc", START, END, T1, VIA, via_times=[0.25], times="wada2004", time_options=TimeOptions(beta=0.12)
    )
    o = armtraj.solve_via("ctc", START, END, T1, VIA, via_times=[0.25], times="optimal")
    assert w.time_converged
    assert abs(w.via_times[0] - o.via_times[0]) > 1e-3
    assert w.cost > o.cost
    assert np.ptp(w.duration_gradient) > 0.1 * abs(w.duration_gradient.mean())


def test_replanning_on_the_move_follows_the_rest_of_the_plan():
    """Principle of optimality: from the planned state at t_now, the optimal rest of the movement
    through the remaining via points at their times is the rest of the plan."""
    vias, times = [(0.0, 0.45), (0.12, 0.30)], [0.25, 0.55]
    for crit in ("aj", "tc"):
        r = armtraj.solve_via(crit, START, END, 0.9, vias, via_times=times)
        for t_now in (0.1, 0.4):
            rp = armtraj.replan(r, t_now)
            t = np.linspace(0, 0.9 - t_now, 40)
            np.testing.assert_allclose(rp.trajectory.theta(t), r.trajectory.theta(t + t_now), atol=1e-7)
        last = armtraj.replan(r, 0.7)  # no via point left: a point-to-point solve from a moving state
        t = np.linspace(0, 0.2, 20)
        np.testing.assert_allclose(last.trajectory.theta(t), r.trajectory.theta(t + 0.7), atol=1e-7)


def test_point_to_point_from_a_moving_state():
    full = armtraj.solve("tc", START, END, 0.8)
    q = full.trajectory.derivatives([0.3], 2)[:, 0]
    tail = armtraj.solve("tc", start_angles=q[0], end_angles=full.theta[-1], duration=0.5, start_state=[q[1], q[2]])
    t = np.linspace(0, 0.5, 30)
    np.testing.assert_allclose(tail.trajectory.theta(t), full.trajectory.theta(t + 0.3), atol=1e-7)


def test_rescale_starts_from_the_papers_rescaled_times():
    r = armtraj.solve_via("aj", START, END, T1, [(0.0, 0.45), (0.12, 0.30)], via_times=[0.3, 0.5])
    g = armtraj.rescale(r, 0.5, times="given")
    np.testing.assert_allclose(g.via_times, np.array([0.3, 0.5]) * 0.5 / T1)
    o = armtraj.rescale(r, 0.5, times="optimal")
    np.testing.assert_allclose(o.initial_times, g.via_times)
    assert o.cost <= g.cost


def test_random_initial_times_are_seeded_and_ordered():
    a = armtraj.solve_via(
        "aj",
        START,
        END,
        T1,
        [(0.0, 0.45), (0.12, 0.30)],
        times="wada2004",
        initial_times="random",
        seed=3,
        time_options=TimeOptions(beta=0.2),
    )
    b = armtraj.solve_via(
        "aj",
        START,
        END,
        T1,
        [(0.0, 0.45), (0.12, 0.30)],
        times="wada2004",
        initial_times="random",
        seed=3,
        time_options=TimeOptions(beta=0.2),
    )
    np.testing.assert_array_equal(a.initial_times, b.initial_times)
    assert np.all(np.diff(np.concatenate([[0], a.initial_times, [T1]])) > 0)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(via=VIA, via_times=[0.9]), "strictly increasing"),
        (dict(via=[(0.0, 0.45), (0.1, 0.4)], via_times=[0.5, 0.3]), "strictly increasing"),
        (dict(via=VIA, via_times=[0.0]), "strictly increasing"),
        (dict(via=[(0.0, 0.45), (0.1, 0.4)], via_times=[0.3]), "one per via point"),
        (dict(via=[(0.9, 0.4)], via_times=[0.3]), "via point 1"),
        (dict(via=[(0.0, 0.45), (0.9, 0.4)], via_times=[0.3, 0.5]), r"via point 2: \[0.9, 0.4\] m .* reachable"),
        (dict(via=[(0.0, 0.45), (np.nan, 0.4)], via_times=[0.3, 0.5]), "via point 2: expected finite"),
        (dict(via=[(0.0, 0.45), (0.0, 0.45)], via_times=[0.3, 0.5]), "same place"),
        (dict(via=[START], via_times=[0.3]), "same place"),
        (dict(via=VIA, times="given"), "needs via_times"),
        (dict(via=VIA, via_times=[0.3], times="later"), "times"),
        (dict(via=[], via_times=[]), "at least one"),
    ],
)
def test_bad_via_input(kw, match):
    with pytest.raises(InputError, match=match):
        armtraj.solve_via("aj", START, END, T1, **kw)


def test_knot_jumps_and_joint_limits_are_made_when_first_read(monkeypatch):
    """A search (extraction) reads neither of a trial's knot jumps nor its joint-limit verdict:
    they are made on first reading, once, with the numbers an eager computation gives; an unread
    result pickles (results cross process boundaries) and reads the same afterwards."""
    import pickle

    from armtraj._solvers import via as via_module
    from armtraj._solvers.point_to_point import trajectory_limit_fields

    calls = []
    real = via_module._knot_jumps
    monkeypatch.setattr(via_module, "_knot_jumps", lambda *a: calls.append(1) or real(*a))
    r = armtraj.solve_via("ctc", start=(-0.1, 0.35), end=(0.2, 0.45), via=[(0.05, 0.5)], via_times=[0.5], duration=1.0)
    assert calls == []
    again = pickle.loads(pickle.dumps(r))
    limits = trajectory_limit_fields(r.trajectory)
    assert r.elbow_range == limits["elbow_range"] and r.within_joint_limits == limits["within_joint_limits"]
    np.testing.assert_array_equal(r.knot_jumps, real(r.trajectory, np.r_[0.0, r.via_times, r.duration]))
    assert len(calls) == 1
    r.knot_jumps
    assert len(calls) == 1  # kept, not made again
    assert again.elbow_range == r.elbow_range and again.within_joint_limits == r.within_joint_limits
    np.testing.assert_array_equal(again.knot_jumps, r.knot_jumps)
    assert r.to_dict()["knot_jumps"] == np.asarray(r.knot_jumps).tolist()


def test_the_duration_gradient_is_made_when_first_read(monkeypatch):
    """Given via times need no gradient to move them: it is made on first reading, with the
    numbers the planner gives, and an unread result pickles and reads the same afterwards."""
    import pickle

    from armtraj._solvers import via as via_module

    calls = []
    real = via_module.plan_duration_gradient
    monkeypatch.setattr(via_module, "plan_duration_gradient", lambda p: calls.append(1) or real(p))
    r = armtraj.solve_via("ctc", start=(-0.1, 0.35), end=(0.2, 0.45), via=[(0.05, 0.5)], via_times=[0.5], duration=1.0)
    assert calls == []
    again = pickle.loads(pickle.dumps(r))
    g = r.duration_gradient
    assert len(calls) == 1 and g.shape == (2,) and np.all(np.isfinite(g))
    np.testing.assert_array_equal(again.duration_gradient, g)
    assert r.to_dict()["duration_gradient"] == g.tolist()


WARM_VIAS = [(0.1, 0.3), (0.18, 0.4)]


@pytest.mark.parametrize("times, certificate", [("given", "cost"), ("optimal", "cost"), ("given", "residual")])
def test_a_warm_start_changes_the_iterations_not_the_answer(times, certificate, monkeypatch):
    """A result through the via points moved a little starts Newton's method and the Gomi–Osu
    fixed point (of the first solve, where the times are optimized): fewer iterations, the cold
    start's answer to its tolerances."""
    from armtraj._solvers.plan import Planner

    starts = []
    real = Planner.solve
    monkeypatch.setattr(
        Planner, "solve", lambda self, k, warm=None, start=None: starts.append(start) or real(self, k, warm, start)
    )
    options = armtraj.SolverOptions(certificate=certificate)
    moved = dict(via=[(0.1, 0.31), (0.18, 0.4)], via_times=[0.42, 0.8], times=times, options=options)
    near = armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, WARM_VIAS, via_times=[0.4, 0.8])
    cold = armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, **moved)
    starts.clear()
    warm = armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, warm_start=near, **moved)
    assert starts[0].trajectory is near.trajectory and all(s is None for s in starts[1:])
    assert warm.converged and cold.converged
    if times == "given":  # one solve, whose iterations the result reports
        assert warm.iterations < cold.iterations
    assert warm.cost == pytest.approx(cold.cost, rel=1e-9)
    np.testing.assert_allclose(warm.via_times, cold.via_times, atol=1e-6)
    t = np.linspace(0.0, 1.2, 97)
    np.testing.assert_allclose(warm.trajectory.derivatives(t, 0), cold.trajectory.derivatives(t, 0), atol=1e-6)


def test_a_warm_start_through_other_via_points_starts_the_viscosity_only():
    from armtraj._model.viscosity import gomi_osu
    from armtraj._solvers.plan import Start
    from armtraj._trajectory import PiecewiseTrajectory
    from armtraj._solvers.problem import Problem
    from armtraj._solvers.via import _start_of

    two = armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, WARM_VIAS, via_times=[0.4, 0.8])
    one = dict(via=[(0.1, 0.31)], via_times=[0.42])
    cold = armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, **one)
    warm = armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, warm_start=two, **one)
    assert warm.cost == pytest.approx(cold.cost, rel=1e-9)
    start = _start_of(two)
    np.testing.assert_allclose(gomi_osu(start.tau), two.viscosity, rtol=1e-14)
    prob = Problem(two.arm, "horizontal", np.array([0.0, 0.42, 1.2]), two.via_angles[[0, 0, 1]], np.zeros((2, 2)))
    assert start.solution(prob) is None  # two segments, not three
    three = Problem(two.arm, "horizontal", np.r_[0.0, two.via_times, 1.2], np.zeros((4, 2)), np.zeros((2, 2)))
    sol = start.solution(three)
    np.testing.assert_array_equal(sol.coeffs, two.trajectory.segment_coeffs)
    # a diverged movement starts nothing
    bad = two.trajectory.segment_coeffs.copy()
    bad[1, 3, 0] = np.nan
    diverged = PiecewiseTrajectory(two.arm, "horizontal", two.trajectory.knots, two.trajectory.states, bad)
    assert Start(diverged).solution(three) is None
    # a point-to-point result has no knot states to give, nor a spline's trajectory Jacobi terms
    assert Start(armtraj.solve("ctc", (0.2, 0.42), (0.0, 0.45), 1.2).trajectory).solution(three) is None
    # a constant B that is no mean torques' Gomi-Osu viscosity starts nothing of the fixed point
    assert _start_of(armtraj.solve("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, viscosity=[[0, 0], [0, 0]])).tau is None


def test_a_warm_start_must_be_a_result():
    with pytest.raises(
        InputError, match="warm_start: expected a result of armtraj.solve or armtraj.solve_via, got dict"
    ):
        armtraj.solve_via("ctc", (0.2, 0.42), (0.0, 0.45), 1.2, WARM_VIAS, via_times=[0.4, 0.8], warm_start={})
