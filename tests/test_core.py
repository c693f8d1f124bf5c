"""The one solver core (armtraj._solvers.core): its kernels agree, and every option reaches every entry point."""

import json

import numpy as np
import pytest

import armtraj
from armtraj.io import json_text
from armtraj._solvers import core
from armtraj._solvers.kernels import piecewise as pw
from armtraj._solvers.kernels import stacked as st
from armtraj._solvers.problem import Layout, Problem, StackedProblems
from armtraj._solvers.status import MESSAGES, Status

ARM = armtraj.Arm()
START, END, T = (-0.15, 0.30), (0.20, 0.45), 0.6


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_stacked_and_piecewise_kernels_agree_on_one_segment(plane):
    """The contract of the two kernels: the same cost, gradient and Hessian for a point-to-point movement."""
    rng = np.random.default_rng(7)
    K = 11
    th0, th1 = np.radians([20.0, 95.0]), np.radians([70.0, 40.0])
    B = ARM.B * 1.7
    s0, s1 = rng.normal(0, 0.4, (2, 2)), rng.normal(0, 0.4, (2, 2))
    prob = Problem(ARM, plane, np.array([0.0, 0.8]), np.stack([th0, th1]), B, s0, s1)
    stage_s = st.StackedStage(StackedProblems.of([prob]), np.arange(1), K, B[None])
    stage_p = pw.PiecewiseStage(Layout(prob, K, lean=True))
    U = rng.normal(0, 0.05, (1, 2, K + 1))
    cs, gs, Hs = stage_s.derivatives(U)
    cp, gp, Hp = stage_p.derivatives(U.reshape(1, -1))
    assert cs[0] == pytest.approx(cp[0], rel=1e-13)
    np.testing.assert_allclose(gs, gp, rtol=0, atol=1e-12 * np.abs(gp).max())
    np.testing.assert_allclose(Hs, Hp, rtol=0, atol=1e-12 * np.abs(Hp).max())
    _, _, Gs = stage_s.derivatives(U, gauss_newton=True)
    _, _, Gp = stage_p.derivatives(U.reshape(1, -1), gauss_newton=True)
    np.testing.assert_allclose(Gs, Gp, rtol=0, atol=1e-12 * np.abs(Gp).max())
    assert stage_s.cost(U)[0] == pytest.approx(stage_p.cost(U.reshape(1, -1))[0], rel=1e-13)
    # and the core reaches the same certified optimum on both
    opts = armtraj.SolverOptions(certificate="cost")
    o_s = core.certify_cost(st.StackedKernel(StackedProblems.of([prob])), opts, False)[0]
    o_p = core.certify_cost(pw.PiecewiseKernel(prob), opts, False)[0]
    assert o_s.status == o_p.status == Status.CONVERGED
    assert (o_s.K, o_s.iterations) == (o_p.K, o_p.iterations)
    assert o_s.cost == pytest.approx(o_p.cost, rel=1e-12)
    np.testing.assert_allclose(o_s.coeffs, o_p.solution.coeffs, rtol=0, atol=1e-10 * np.abs(o_s.coeffs).max())


@pytest.mark.parametrize("kernel", ["stacked", "piecewise"])
def test_the_gomi_osu_fixed_point_starts_from_a_given_tau(kernel):
    """Started at its own fixed point's mean torques, the fixed point needs no update (one solve,
    no viscosity iteration) and gives the cold start's B; started elsewhere, it still gets there."""
    from armtraj._model.viscosity import tau_of

    knots = np.array([0.0, 0.8]) if kernel == "stacked" else np.array([0.0, 0.35, 0.8])
    postures = np.radians(
        [[20.0, 95.0], [70.0, 40.0]] if kernel == "stacked" else [[20.0, 95.0], [45, 80], [70.0, 40.0]]
    )
    prob = Problem(ARM, "horizontal", knots, postures, np.zeros((2, 2)))

    def make():
        return st.StackedKernel(StackedProblems.of([prob])) if kernel == "stacked" else pw.PiecewiseKernel(prob)

    opts = armtraj.SolverOptions(basis_size=12)
    cold = core.certify_cost(make(), opts, True)[0]
    assert cold.viscosity_iterations >= 2
    at = core.certify_cost(make(), opts, True, tau=tau_of(cold.B)[None])[0]
    assert at.viscosity_iterations == 0 and at.iterations < cold.iterations
    np.testing.assert_allclose(at.B, cold.B, rtol=0, atol=1e-12)
    far = core.certify_cost(make(), opts, True, tau=np.array([[3.0, 0.5]]))[0]
    np.testing.assert_allclose(far.B, cold.B, rtol=0, atol=1e-11)
    assert far.cost == pytest.approx(cold.cost, rel=1e-12)


def _three(options, **kw):
    """The same movement through solve, solve_many and solve_via (a via point on its own optimal path)."""
    one = armtraj.solve("ctc", START, END, T, options=options, throw=False, **kw)
    many = armtraj.solve_many("ctc", [START], [END], T, options=options, backend="serial", **kw)[0]
    ref = armtraj.solve("ctc", START, END, T, **kw)
    t_via = 0.3
    via = armtraj.solve_via(
        "ctc", START, END, T, [ref.trajectory.hand([t_via])[0]], via_times=[t_via], options=options, throw=False, **kw
    )
    return one, many, via, ref


@pytest.mark.parametrize("viscosity", ["table", "gomi-osu"])
def test_non_default_options_reach_every_entry_point(viscosity):
    opts = armtraj.SolverOptions(certificate="cost", tol=1e-9, cost_tol=1e-10, max_iter=60)
    one, many, via, ref = _three(opts, viscosity=viscosity)
    for r in (one, many, via):
        assert r.status == "converged", r.message
        assert r.cost_change <= 1e-10
    # solve and solve_many run the same driver and kernel: equal to rounding
    assert many.cost == pytest.approx(one.cost, rel=1e-12)
    assert (many.iterations, many.basis_size) == (one.iterations, one.basis_size)
    # a via point on the optimal path constrains nothing: the same optimum, to the certificate
    assert via.cost == pytest.approx(ref.cost, rel=1e-8)
    assert one.cost == pytest.approx(ref.cost, rel=1e-9)


def test_newton_tolerance_reaches_every_entry_point():
    """tol is the Newton tolerance of the cost certificate too (it was not passed to batches)."""
    loose = armtraj.SolverOptions(certificate="cost", tol=0.2, cost_tol=1e-3)
    tight = armtraj.SolverOptions(certificate="cost", tol=1e-13, cost_tol=1e-3)
    loose3, tight3 = _three(loose, viscosity="table")[:3], _three(tight, viscosity="table")[:3]
    for a, b in zip(loose3, tight3):
        assert a.iterations < b.iterations
    assert core.newton_tolerance(loose) == 0.2 and core.newton_tolerance(tight) == 1e-5


def test_an_iteration_limit_reaches_every_entry_point():
    one, many, via, _ = _three(armtraj.SolverOptions(certificate="cost", max_iter=1), viscosity="table")
    for r in (one, many, via):
        assert r.status == "not-converged" and not r.converged
        assert "no convergence in 1 Newton iterations" in r.message


def test_status_table():
    assert {s.value for s in Status} == {
        "closed-form",
        "converged",
        "not-converged",
        "viscosity-not-converged",
        "cost-not-certified",
        "residual-too-large",
        "not-a-minimum",
        "times-not-converged",
    }
    assert set(MESSAGES) == set(Status)
    assert [s for s in Status if s.converged] == [Status.CLOSED_FORM, Status.CONVERGED]
    r = armtraj.solve("hj", START, END, T)
    assert r.status is Status.CLOSED_FORM and r.status == "closed-form" and r.converged
    assert json.loads(json_text(r))["status"] == "closed-form"


# --------------------------------------------------------------------------------------------
# a stationary point is not a minimum

STRAIGHT_ELBOW = dict(start_angles=np.radians([20.0, 5.0]), end_angles=np.radians([80.0, 5.0]), duration=0.6)


def test_a_saddle_of_the_newton_method_is_not_reported_as_converged():
    """armtraj solve --criterion tc --start-angles-deg 20,5 --end-angles-deg 80,5 --duration 0.6 --method newton
    stopped at a stationary point of cost 338.89 and called it converged; the minimum is 224.342149."""
    best = armtraj.solve("tc", **STRAIGHT_ELBOW)
    assert best.status == "converged" and best.cost == pytest.approx(224.342149, abs=1e-6)
    r = armtraj.solve("tc", method="newton", throw=False, **STRAIGHT_ELBOW)
    assert r.status == "not-a-minimum" and not r.converged
    assert r.cost > best.cost * 1.4 and "not its minimum" in r.message
    with pytest.raises(armtraj.ConvergenceError, match="not-a-minimum"):
        armtraj.solve("tc", method="newton", **STRAIGHT_ELBOW)


class _Saddle:
    """A stage whose Hessian is indefinite (diag(1, -1)) at a cost below the bound."""

    def derivatives(self, U):
        return np.array([1.0]), np.zeros((1, 2)), np.diag([1.0, -1.0])[None]

    def spd_solve(self, H, g):
        return np.zeros_like(g), np.array([np.all(np.linalg.eigvalsh(H[0]) > 0)])

    def cost(self, U):
        return np.array([2.0])


def test_the_minimum_check_can_fail_either_way():
    assert "not positive definite" in core.minimum_check(_Saddle(), np.zeros((1, 2)), np.zeros((1, 2)))[0]
    prob = Problem(ARM, "horizontal", np.array([0.0, 0.6]), np.radians([[20.0, 100.0], [80.0, 40.0]]), ARM.B)
    stage = pw.PiecewiseStage(Layout(prob, 12))
    opt = core.certify_cost(pw.PiecewiseKernel(prob), armtraj.SolverOptions(basis_size=12), False)[0]
    u = opt.solution.u[None]
    assert core.minimum_check(stage, u, np.zeros_like(u)) == [""]  # the optimum passes
    why = core.minimum_check(stage, np.zeros_like(u), u)[0]  # the angle-jerk start, bounded by it
    assert "is above" in why


@pytest.mark.parametrize("method", ["newton", "wada2001"])
def test_no_converged_collocation_result_is_above_the_galerkin_optimum(method):
    rng = np.random.default_rng(11)
    # 40 iterations per basis size, not 200, and K up to 96, not 160: the third movement's Newton
    # collocation climbs through every size without converging either way (42 s with 200 and 160,
    # 19 s with 40, 5 s with 96 too); the others end at K <= 96, and every verdict is the same
    opts = armtraj.SolverOptions(max_iter=40, auto_sizes=(24, 32, 40, 48, 56, 64, 80, 96))
    converged = 0
    for _ in range(4):
        a = np.radians([rng.uniform(0, 90), rng.uniform(3, 12)])  # one end near a straight elbow
        b = np.radians([rng.uniform(0, 90), rng.uniform(30, 150)])
        kw = dict(start_angles=a, end_angles=b, duration=rng.uniform(0.4, 1.0))
        best = armtraj.solve("tc", **kw)
        r = armtraj.solve("tc", method=method, throw=False, options=opts, **kw)
        assert not r.converged or r.cost <= best.cost * (1 + 1e-8), (method, r.cost, best.cost)
        converged += r.converged
    # the Newton collocation converges on two of them (and stops at a saddle on one: not-a-minimum),
    # so the bound is tested; wada2001's fixed-point iteration converges on none near a straight elbow
    assert converged == {"newton": 2, "wada2001": 0}[method]


# --------------------------------------------------------------------------------------------
# physical validity: the criteria have no joint limits, and a result says where its elbow went

BACKWARDS = dict(
    start_angles=np.radians([33.0, 7.0]),
    end_angles=np.radians([117.0, 5.0]),
    duration=0.4,
    plane="sagittal",
    viscosity="table",
)


def test_an_elbow_bent_backwards_is_reported_by_every_entry_point():
    r = armtraj.solve("ctc", **BACKWARDS)
    assert r.converged and not r.within_joint_limits  # the true optimum, and impossible
    assert np.degrees(r.elbow_range[0]) == pytest.approx(-57.73, abs=0.05)
    assert np.degrees(r.elbow_range[1]) == pytest.approx(7.0, abs=1e-6)
    many = armtraj.solve_many(
        "ctc",
        start_angles=[BACKWARDS["start_angles"]],
        end_angles=[BACKWARDS["end_angles"]],
        durations=0.4,
        plane="sagittal",
        viscosity="table",
    )[0]
    assert not many.within_joint_limits and many.elbow_range == pytest.approx(r.elbow_range, abs=1e-9)
    d = r.to_dict()
    assert d["within_joint_limits"] is False and len(d["elbow_range"]) == 2
    ok = armtraj.solve("ctc", START, END, T)
    assert ok.within_joint_limits and 0 < ok.elbow_range[0] <= ok.elbow_range[1] < np.pi
    via = armtraj.solve_via("ctc", (-0.15, 0.35), (0.20, 0.40), 0.77, [(0.05, 0.48)], via_times=[0.25])
    assert via.within_joint_limits


@pytest.mark.parametrize("shoulder", [-720.0, 181.0, 400.0])
def test_shoulder_angles_outside_one_turn_are_rejected(shoulder):
    with pytest.raises(armtraj.InputError, match=r"shoulder angle .* outside \[-180, 180\] deg"):
        armtraj.solve(
            "ctc", start_angles=np.radians([shoulder, 90.0]), end_angles=np.radians([60.0, 60.0]), duration=0.5
        )
    with pytest.raises(armtraj.InputError, match="shoulder angle"):
        armtraj.solve_many(
            "tc",
            start_angles=np.radians([[10.0, 90.0], [shoulder, 90.0]]),
            end_angles=np.radians([[60.0, 60.0], [60.0, 60.0]]),
            durations=0.5,
        )


@pytest.mark.parametrize(
    "B,match",
    [
        ([[-1.0, 0.0], [0.0, 1.0]], "dissipate energy"),
        ([[0.5, 2.0], [2.0, 0.5]], "dissipate energy"),
        ([[1 + 1j, 0], [0, 1]], "real 2x2 matrix"),
    ],
)
def test_a_viscosity_that_adds_energy_or_is_complex_is_rejected(B, match):
    with pytest.raises(armtraj.InputError, match=match):
        armtraj.solve("ctc", START, END, T, viscosity=B)


def test_samples_are_bounded():
    with pytest.raises(armtraj.InputError, match="samples: expected an integer from 2 to 1000000"):
        armtraj.solve("hj", START, END, T, samples=10**9)


@pytest.mark.slow
def test_sampled_sweep_no_converged_result_of_any_method_is_above_the_galerkin_optimum():
    """The slow sweep of #16: 40 random TC and CTC movements in both planes, a third of them with an end
    near a straight elbow, solved by every method and both certificates. A result reported converged
    is never above the default (galerkin, cost-certified) optimum by more than the certificates'
    tolerance; the methods that stop at stationary points report it (not-a-minimum), not converged."""
    rng = np.random.default_rng(2026)
    variants = [
        dict(method="newton"),
        dict(method="wada2001"),
        dict(options=armtraj.SolverOptions(certificate="residual")),
        dict(options=armtraj.SolverOptions(certificate="cost", cost_tol=1e-11)),
    ]
    worst, n_converged = 0.0, 0
    for k in range(40):
        straight = k % 3 == 0
        a = np.radians([rng.uniform(-20, 100), rng.uniform(3, 12) if straight else rng.uniform(20, 150)])
        b = np.radians([rng.uniform(-20, 100), rng.uniform(30, 150)])
        crit = "tc" if k % 2 else "ctc"
        plane = "sagittal" if k % 4 >= 2 else "horizontal"
        kw = dict(start_angles=a, end_angles=b, duration=rng.uniform(0.35, 1.0), plane=plane)
        if crit == "ctc":
            kw["viscosity"] = "table" if k % 5 else "gomi-osu"
        best = armtraj.solve(crit, throw=False, **kw)
        assert best.converged or best.status == "not-a-minimum", (k, best.status, best.message)
        if not best.converged:
            continue
        for v in variants:
            r = armtraj.solve(crit, throw=False, **kw, **v)
            if r.converged:
                n_converged += 1
                excess = (r.cost - best.cost) / best.cost
                worst = max(worst, excess)
                assert excess <= 1e-8, (k, crit, plane, v, r.cost, best.cost)
            else:
                assert r.status != "converged"
    assert n_converged >= 100  # the sweep tests something: most variants converge
