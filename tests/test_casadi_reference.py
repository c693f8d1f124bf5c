"""Tests of the independent CasADi/IPOPT reference solver (casadi_reference.py)."""

import numpy as np
import pytest

pytest.importorskip("casadi")

pytestmark = pytest.mark.xdist_group("casadi-reference")  # one worker: each reference NLP is built once

from casadi_reference import (  # noqa: E402
    DEFAULT_ARM,
    DEFAULT_N_INTERVALS,
    TABLE_B,
    ReferenceTC,
    _CACHE,
    _get_problem,
    evaluate_trajectory,
    gomi_osu_B,
    mean_abs_torque,
    reference_cost,
    torque,
)

DEG = np.pi / 180.0
START = np.array([20.0, 100.0]) * DEG
END = np.array([80.0, 40.0]) * DEG
# For the closed-form tests: with END, delta1 + delta2 = 0 would make tau2
# (and hence I2) drop out of the massless-arm cost.
END_CF = np.array([75.0, 50.0]) * DEG


def _rel(a, b):
    return abs(a - b) / abs(b)


# ----------------------------------------------------------------------------
# 1. Closed form: massless links (constant inertia, linear dynamics)
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("duration", [0.3, 1.0, 2.0])
def test_closed_form_constant_inertia(duration):
    arm = dict(DEFAULT_ARM, M1=0.0, M2=0.0, S1=0.37, S2=0.21)
    I1, I2 = arm["I1"], arm["I2"]
    Im = np.array([[I1 + I2, I2], [I2, I2]])
    delta = END_CF - START
    exact = 360.0 / duration**5 * delta @ Im @ Im @ delta

    res = reference_cost(arm, "horizontal", START, END_CF, duration)
    assert res["success"], res["status"]
    assert _rel(res["cost"], exact) < 1e-9

    s = res["t"] / duration
    q = START + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, delta)
    dq = np.outer(30 * s**2 - 60 * s**3 + 30 * s**4, delta) / duration
    ddq = np.outer(60 * s - 180 * s**2 + 120 * s**3, delta) / duration**2
    np.testing.assert_allclose(res["theta"], q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["dtheta"], dq, rtol=0, atol=1e-9 / duration)
    np.testing.assert_allclose(res["ddtheta"], ddq, rtol=0, atol=1e-8 / duration**2)
    sc = res["t_colloc"] / duration
    jerk = np.outer(60 - 360 * sc + 360 * sc**2, delta) / duration**3
    np.testing.assert_allclose(res["dddtheta_colloc"], jerk, rtol=0, atol=1e-7 / duration**3)


def test_closed_form_detects_wrong_inertia():
    """The closed-form check is sharp: a 1e-6 change in I2 is visible."""
    arm = dict(DEFAULT_ARM, M1=0.0, M2=0.0)
    Im = np.array([[arm["I1"] + arm["I2"], arm["I2"]], [arm["I2"], arm["I2"]]])
    delta = END_CF - START
    exact = 360.0 / 0.5**5 * delta @ Im @ Im @ delta
    res = reference_cost(dict(arm, I2=arm["I2"] * (1 + 1e-6)), "horizontal", START, END_CF, 0.5)
    assert _rel(res["cost"], exact) > 1e-7


# ----------------------------------------------------------------------------
# 2. Mesh convergence on the default arm
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
@pytest.mark.parametrize("B", [None, TABLE_B], ids=["B0", "tableB"])
@pytest.mark.parametrize("duration", [0.5, 2.0])
def test_mesh_convergence(plane, B, duration):
    n = DEFAULT_N_INTERVALS
    coarse = reference_cost(DEFAULT_ARM, plane, START, END, duration, B=B, n_intervals=n)
    fine = reference_cost(DEFAULT_ARM, plane, START, END, duration, B=B, n_intervals=2 * n)
    assert coarse["success"] and fine["success"]
    assert _rel(coarse["cost"], fine["cost"]) < 1e-10

    for res in (coarse, fine):
        np.testing.assert_allclose(res["theta"][0], START, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res["theta"][-1], END, rtol=0, atol=1e-12)
        for key in ("dtheta", "ddtheta"):
            np.testing.assert_allclose(res[key][[0, -1]], 0.0, rtol=0, atol=1e-10)


def test_other_degree_agrees():
    """A different collocation degree and mesh give the same cost."""
    a = reference_cost(DEFAULT_ARM, "sagittal", START, END, 0.8, B=TABLE_B)
    b = reference_cost(DEFAULT_ARM, "sagittal", START, END, 0.8, B=TABLE_B, n_intervals=40, degree=7)
    assert _rel(a["cost"], b["cost"]) < 1e-10


def test_uniform_mesh_is_worse_for_long_viscous_moves():
    """Mesh grading matters: documents why the default mesh is graded."""
    args = (DEFAULT_ARM, "horizontal", np.array([60, 160]) * DEG, np.array([0, 20]) * DEG, 2.0)
    ref = reference_cost(*args, B=TABLE_B, n_intervals=160)
    graded = reference_cost(*args, B=TABLE_B, n_intervals=40)
    uniform = reference_cost(*args, B=TABLE_B, n_intervals=40, grading=0.0)
    assert _rel(graded["cost"], ref["cost"]) < 1e-11
    assert _rel(uniform["cost"], ref["cost"]) > 1e-9


def test_rebuilt_problem_equals_reused_problem():
    """Parameters really are parameters: re-solving a built NLP is exact."""
    prob = _get_problem(DEFAULT_N_INTERVALS, 5, 0, True)
    prob.solve(dict(DEFAULT_ARM, M2=2.0), TABLE_B * 3, END, START, 1.7)
    reused = prob.solve(DEFAULT_ARM, TABLE_B, START, END, 0.8)
    fresh = ReferenceTC(DEFAULT_N_INTERVALS, 5, 0, sagittal=True).solve(DEFAULT_ARM, TABLE_B, START, END, 0.8)
    assert _rel(reused["cost"], fresh["cost"]) < 1e-12


def test_cache_reuses_built_problems():
    reference_cost(DEFAULT_ARM, "horizontal", START, END, 0.5)
    n = len(_CACHE)
    reference_cost(DEFAULT_ARM, "horizontal", END, START, 0.7, B=TABLE_B)
    assert len(_CACHE) == n


# ----------------------------------------------------------------------------
# Independent consistency of the cost with the returned trajectory
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_cost_matches_finite_difference_torque_rate(plane):
    """Recompute C from the trajectory with a finite-difference dtau/dt.

    This checks the CasADi chain-rule integrand against the numpy torque,
    independently of the collocation quadrature.
    """
    g = 9.8 if plane == "sagittal" else 0.0
    res = reference_cost(DEFAULT_ARM, plane, START, END, 0.6, B=TABLE_B)
    xg, wg = np.polynomial.legendre.leggauss(12)
    mesh = res["mesh"]
    a, b = mesh[:-1], mesh[1:]
    tq = (0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * xg[None, :]).ravel()
    wq = (0.5 * (b - a)[:, None] * wg[None, :]).ravel()
    eps = 1e-6

    def tau(t):
        th, dth, ddth = evaluate_trajectory(res, t)
        return torque(DEFAULT_ARM, th, dth, ddth, TABLE_B, g)

    # Points stay within their interval (Gauss nodes are interior).
    dtau = (tau(tq + eps) - tau(tq - eps)) / (2 * eps)
    cost_fd = 0.5 * np.sum(wq * np.sum(dtau**2, axis=1))
    assert _rel(cost_fd, res["cost"]) < 1e-6


def test_numpy_torque_matches_casadi_expression():
    prob = _get_problem(DEFAULT_N_INTERVALS, 5, 0, True)
    rng = np.random.default_rng(1)
    arm = np.array([DEFAULT_ARM[k] for k in ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")])
    Bv = np.array([0.7, 0.18, 0.18, 0.8])
    for _ in range(5):
        th, dth, ddth = rng.normal(size=(3, 2))
        ref = np.asarray(prob._tau_fun(th, dth, ddth, arm, Bv)).ravel()
        got = torque(DEFAULT_ARM, th, dth, ddth, TABLE_B, 9.8)
        np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-14)


def test_torque_static_gravity():
    """At rest only gravity acts: hand-computed values."""
    arm = DEFAULT_ARM
    th = np.array([0.3, 0.5])
    tq = torque(arm, th, [0, 0], [0, 0], TABLE_B, 9.8)
    t2 = 9.8 * arm["M2"] * arm["S2"] * np.sin(0.8)
    t1 = 9.8 * (arm["M1"] * arm["S1"] + arm["M2"] * arm["L1"]) * np.sin(0.3) + t2
    np.testing.assert_allclose(tq, [t1, t2], rtol=1e-14)


# ----------------------------------------------------------------------------
# 3. Via points
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("plane,B", [("horizontal", None), ("sagittal", TABLE_B)])
@pytest.mark.parametrize("frac", [0.37, 0.5])
def test_via_point_on_optimum_reproduces_cost(plane, B, frac):
    T = 0.7
    p2p = reference_cost(DEFAULT_ARM, plane, START, END, T, B=B)
    tv = frac * T
    thv, _, _ = evaluate_trajectory(p2p, [tv])
    via = reference_cost(DEFAULT_ARM, plane, START, END, T, B=B, via_times=[tv], via_thetas=thv)
    assert via["success"], via["status"]
    assert _rel(via["cost"], p2p["cost"]) < 1e-8
    k = np.argmin(np.abs(via["t"] - tv))
    assert via["t"][k] == pytest.approx(tv, abs=1e-15)
    np.testing.assert_allclose(via["theta"][k], thv[0], rtol=0, atol=1e-12)


def test_via_point_off_optimum_costs_more_and_converges():
    T = 0.8
    tv = (0.3 * T, 0.65 * T)
    thv = np.array([[40.0, 95.0], [70.0, 30.0]]) * DEG
    p2p = reference_cost(DEFAULT_ARM, "horizontal", START, END, T, B=TABLE_B)
    a = reference_cost(DEFAULT_ARM, "horizontal", START, END, T, B=TABLE_B, via_times=tv, via_thetas=thv)
    b = reference_cost(
        DEFAULT_ARM,
        "horizontal",
        START,
        END,
        T,
        B=TABLE_B,
        via_times=tv,
        via_thetas=thv,
        n_intervals=2 * DEFAULT_N_INTERVALS,
    )
    assert a["success"] and b["success"]
    assert a["cost"] > p2p["cost"] * 1.01
    assert _rel(a["cost"], b["cost"]) < 1e-9
    for t, th in zip(tv, thv):
        k = np.argmin(np.abs(a["t"] - t))
        np.testing.assert_allclose(a["theta"][k], th, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------
# 4. Gomi-Osu viscosity fixed point
# ----------------------------------------------------------------------------
def test_gomi_osu_rule():
    np.testing.assert_allclose(
        gomi_osu_B([2.0, 4.0]), [[0.63 + 0.19, 0.175 + 0.15], [0.175 + 0.15, 0.76 + 0.74]], rtol=1e-15
    )


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_gomi_osu_fixed_point(plane):
    res = reference_cost(DEFAULT_ARM, plane, START, END, 0.5, viscosity="gomi-osu")
    assert res["success"], res["status"]
    B = res["B"]
    # The returned trajectory was solved with B ...
    const = reference_cost(DEFAULT_ARM, plane, START, END, 0.5, B=B)
    assert _rel(const["cost"], res["cost"]) < 1e-12
    # ... and B follows the rule for that trajectory.
    np.testing.assert_allclose(gomi_osu_B(mean_abs_torque(res, DEFAULT_ARM)), B, rtol=0, atol=1e-9)
    assert not np.allclose(B, gomi_osu_B([0.0, 0.0]), atol=1e-3)


def test_mean_abs_torque_brute_force():
    """Root-split Gauss quadrature of |tau| against a very fine midpoint rule."""
    res = reference_cost(DEFAULT_ARM, "horizontal", START, END, 0.5, B=TABLE_B)
    T = 0.5
    n = 400_000
    t = (np.arange(n) + 0.5) * T / n
    th, dth, ddth = evaluate_trajectory(res, t)
    tq = torque(DEFAULT_ARM, th, dth, ddth, None, 0.0)  # B = 0 by definition
    brute = np.mean(np.abs(tq), axis=0)
    got = mean_abs_torque(res, DEFAULT_ARM)
    np.testing.assert_allclose(got, brute, rtol=1e-9)
    # Both torques change sign, so the kink handling is exercised.
    assert np.all(np.any(np.diff(np.sign(tq), axis=0) != 0, axis=0))
