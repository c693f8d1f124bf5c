"""The stacked kernel and the cost certificate (armtraj._solvers.kernels.stacked, armtraj._solvers.core)."""

import numpy as np
import pytest

import armtraj
from armtraj._solvers import core
from armtraj._solvers.kernels import piecewise as pw
from armtraj._solvers.kernels import stacked as st
from armtraj._solvers.problem import Layout, Problem, StackedProblems
from armtraj._basis._generated import euler_poisson as gen

ARM = armtraj.Arm()
COST = armtraj.SolverOptions(certificate="cost")


def _problems(n, plane="horizontal", seed=0, per_movement_B=False, moving=False):
    rng = np.random.default_rng(seed)
    th0 = np.stack([np.radians(rng.uniform(-10, 70, n)), np.radians(rng.uniform(30, 140, n))], -1)
    th1 = np.stack([np.radians(rng.uniform(-10, 70, n)), np.radians(rng.uniform(30, 140, n))], -1)
    T = rng.uniform(0.3, 1.4, n)
    B = np.broadcast_to(ARM.B, (n, 2, 2)).copy()
    if per_movement_B:
        B *= rng.uniform(0.0, 3.0, (n, 1, 1))
    s0 = np.zeros((n, 2, 2))
    s1 = rng.normal(0, 0.5, (n, 2, 2)) if moving else np.zeros((n, 2, 2))
    return StackedProblems(ARM, plane, T, th0, th1, B, s0, s1)


def test_galerkin_point_is_the_point_matrix_of_the_separate_expressions():
    rng = np.random.default_rng(1)
    q = rng.normal(0, 1, (4, 2, 3, 5))
    p = (*[getattr(ARM, k) for k in ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")], 0.6, 0.2, 0.3, 0.7, 9.8)
    out = gen.galerkin_point(p, q)
    td, G, Hs = gen.taudot(p, q), gen.taudot_grad(p, q), gen.taudot_hess(p, q)
    np.testing.assert_allclose(out[:2], td, rtol=1e-13)
    np.testing.assert_allclose(out[2:18].reshape(G.shape), G, rtol=1e-13)
    full = np.einsum("ixbm,iybm->xybm", G, G) + np.einsum("ibm,ixybm->xybm", td, Hs)
    xs, ys = zip(*gen.GALERKIN_POINT_XY)
    np.testing.assert_allclose(out[18:], full[list(xs), list(ys)], rtol=1e-12, atol=1e-12)
    # the entries are what the assembly needs: each distinct one of the symmetric matrix once
    # for the two diagonal blocks, and all 16 of the coupling block
    assert len(set(gen.GALERKIN_POINT_XY)) == 36


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
@pytest.mark.parametrize("K", [6, 13])
def test_gradient_and_hessian_match_finite_differences(plane, K):
    probs = _problems(3, plane, seed=K, per_movement_B=True, moving=True)
    stage = st.StackedStage(probs, np.arange(3), K)
    rng = np.random.default_rng(K)
    U = rng.normal(0, 0.02, (3, 2, K + 1))
    cost, g, H = stage.derivatives(U)
    _, _, Hgn = stage.derivatives(U, gauss_newton=True)
    np.testing.assert_allclose(stage.cost(U), cost, rtol=1e-14)
    e = 1e-6
    for k in (0, K // 2, K + 1, 2 * K + 1):
        d = np.zeros(2 * (K + 1))
        d[k] = e
        d = d.reshape(2, K + 1)
        cp, gp, _ = stage.derivatives(U + d, hessian=False)
        cm, gm, _ = stage.derivatives(U - d, hessian=False)
        np.testing.assert_allclose((cp - cm) / (2 * e), g[:, k], rtol=1e-6, atol=1e-8 * np.abs(g).max())
        np.testing.assert_allclose((gp - gm) / (2 * e), H[:, :, k], rtol=1e-5, atol=1e-7 * np.abs(H).max())
    np.testing.assert_allclose(H, H.transpose(0, 2, 1), rtol=1e-12, atol=1e-12 * np.abs(H).max())
    # Gauss-Newton is the first-order part: positive semi-definite, and not the exact Hessian
    assert np.all(np.linalg.eigvalsh(Hgn) > -1e-9 * np.abs(Hgn).max())
    assert not np.allclose(Hgn, H)


def _compare_newtons(tol, max_iter, final_step, spread):
    """Run the stacked stage's compiled Newton loop and the batched reference loop from the same
    start; assert that they agree and return (messages, the stage, the start)."""
    probs = _problems(6, "sagittal", seed=7, per_movement_B=True, moving=True)
    K = 12
    stage = st.StackedStage(probs, np.arange(6), K)
    U0 = np.random.default_rng(5).normal(0, spread, (6, 2, K + 1))
    got = stage.newton(U0, tol, max_iter, final_step)
    ref = core.newton_batched(stage, U0, tol, max_iter, final_step)
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12, atol=1e-12 * np.abs(ref[0]).max())
    np.testing.assert_array_equal(got[1], ref[1])
    np.testing.assert_array_equal(got[2], ref[2])
    assert got[3] == ref[3]
    for a, b in zip(got[4], ref[4]):
        np.testing.assert_allclose(a, b, rtol=1e-12)
    assert core.newton(stage, U0, tol, max_iter, final_step)[3] == got[3]  # the core dispatches to it
    return got[3], stage, U0


@pytest.mark.parametrize(
    "tol, max_iter, final_step, spread",
    [
        (1e-11, 50, True, 0.02),  # the default certificate's stopping rule, near the optimum
        (1e-11, 50, False, 0.02),  # stop where the decrement is small (the step not taken)
        # far away: indefinite Hessians, Gauss-Newton steps, short line searches (a few iterations only: the
        # reference sums the decrement with NumPy, whose last bits depend on the arrays' alignment, and a
        # long path from so far away is chaotic enough to amplify them)
        (1e-11, 10, True, 3.0),
        (1e-11, 3, True, 3.0),  # out of iterations
        (0.0, 60, True, 0.02),  # a decrement that never counts as small: ends in a failed line search
    ],
)
def test_compiled_newton_is_the_batched_newton(tol, max_iter, final_step, spread):
    """The same iterations, stops, messages and histories, and the same iterates (the loops sum
    the decrement in other orders, so equal to rounding)."""
    _compare_newtons(tol, max_iter, final_step, spread)


def test_the_compiled_newton_cases_reach_every_stop():
    """The cases above are not all alike: together they end in every way but a singular
    Gauss-Newton matrix (positive semi-definite plus a ridge: not met on these problems), and
    the far start takes Gauss-Newton steps."""
    seen = set()
    for case in [(1e-11, 50, True, 0.02), (1e-11, 3, True, 3.0), (0.0, 60, True, 0.02)]:
        msgs, stage, U0 = _compare_newtons(*case)
        seen |= {m.split(" in ")[0].split(":")[0] for m in msgs}
    assert seen == {"Newton decrement below tolerance", "no convergence", "line search failed"}
    _, g, H = stage.derivatives(U0)
    _, pd = stage.spd_solve(H, g)
    assert not pd.all()


def _outcomes_and_reference(monkeypatch, probs, opts, gomi, warm_K=None, start=None):
    """certify_cost's outcomes with the kernel's compiled certificate, and with the core's Python loop
    (the reference: Newton's method and the fixed point as batched NumPy loops too)."""
    got = core.certify_cost(st.StackedKernel(probs, start), opts, gomi, warm_K)
    with monkeypatch.context() as m:
        m.delattr(st.StackedKernel, "certify")
        m.delattr(st.StackedStage, "newton")
        ref = core.certify_cost(st.StackedKernel(probs, start), opts, gomi, warm_K)
    return got, ref


def _assert_same_outcomes(got, ref):
    for a, b in zip(got, ref, strict=True):
        assert (a.status, a.message, a.K, a.iterations, a.viscosity_iterations, a.certificate) == (
            b.status,
            b.message,
            b.K,
            b.iterations,
            b.viscosity_iterations,
            b.certificate,
        )
        assert a.cost == pytest.approx(b.cost, rel=1e-13)
        assert np.isnan(a.cost_change) == np.isnan(b.cost_change)
        if not np.isnan(b.cost_change):
            assert a.cost_change == pytest.approx(b.cost_change, rel=1e-6, abs=1e-14)
        np.testing.assert_allclose(a.B, b.B, rtol=1e-13)
        assert a.viscosity_change == pytest.approx(b.viscosity_change, rel=1e-6, abs=1e-15)
        assert len(a.history) == len(b.history)
        np.testing.assert_allclose(a.history, b.history, rtol=1e-13)
        np.testing.assert_allclose(a.coeffs, b.coeffs, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("gomi", [False, True], ids=["constant-B", "gomi-osu"])
@pytest.mark.parametrize(
    "opts, statuses",
    [
        (COST, {"converged"}),
        (armtraj.SolverOptions(certificate="cost", viscosity_max_iter=2), None),  # out of updates (Gomi-Osu)
        (armtraj.SolverOptions(certificate="cost", max_iter=2), {"not-converged"}),  # Newton fails
        (armtraj.SolverOptions(certificate="cost", cost_sizes=(6, 8, 10)), None),  # at the largest size
        (armtraj.SolverOptions(certificate="cost", basis_size=9), None),  # a fixed size: no enrichment
        (armtraj.SolverOptions(certificate="cost", certify=False), {"cost-not-certified"}),
    ],
    ids=["default", "few-updates", "few-newton-iterations", "small-sizes", "fixed-size", "certify-false"],
)
def test_compiled_certificate_is_the_reference_loop(monkeypatch, gomi, opts, statuses):
    """The whole certificate in one compiled call (Newton, the enrichment steps, with the Gomi-Osu
    rule the fixed point at each size, the minimum check) gives what the core's Python loop gives:
    every field of every outcome, in every way a row can end."""
    probs = _problems(5, "sagittal", seed=11, moving=True, per_movement_B=not gomi)
    got, ref = _outcomes_and_reference(monkeypatch, probs, opts, gomi)
    _assert_same_outcomes(got, ref)
    seen = {o.status.value for o in got}
    if statuses is not None:
        assert seen == statuses
    if opts.viscosity_max_iter == 2 and gomi:
        assert "viscosity-not-converged" in seen
    if opts.cost_sizes == (6, 8, 10):
        assert any("at the largest size" in o.message for o in got)


def test_compiled_certificate_reaches_every_ending(monkeypatch):
    """Together with the cases above: carried rows (Gomi-Osu, the enriched fixed point moved the
    cost too much), steps that do not descend, warm starts from a larger basis, long histories
    (the compiled loop's history buffer grows), and a row the minimum check rejects."""
    probs = _problems(8, "horizontal", seed=3, moving=True)
    rng = np.random.default_rng(2)
    start = rng.normal(0, 0.5, (8, 2, 21))  # far from the optimum: long Newton histories
    for gomi in (False, True):
        got, ref = _outcomes_and_reference(monkeypatch, probs, COST, gomi, warm_K=20, start=start)
        _assert_same_outcomes(got, ref)
        assert sum(len(o.history) for o in got) > 64


@pytest.mark.parametrize("gomi", [False, True], ids=["constant-B", "gomi-osu"])
def test_rows_beyond_the_first_tables_are_run_again_with_all(monkeypatch, gomi):
    """The compiled certificate gets the tables of the first sizes only; a row that needs a larger
    one ends unfinished and is run again from the start with all of them: the same outcomes."""
    monkeypatch.setattr(st, "_FIRST_SIZES", 2)
    probs = _problems(6, "horizontal", seed=9, moving=True)
    got, ref = _outcomes_and_reference(monkeypatch, probs, COST, gomi)
    _assert_same_outcomes(got, ref)
    sizes = COST.levels(1)
    assert {o.K for o in got} & set(sizes[2:])  # some rows went beyond the first two sizes
    if not gomi:
        assert {o.K for o in got} - set(sizes[2:])  # and some did not (one call was enough for them)


def test_compiled_minimum_check_is_the_minimum_check():
    """The numbers the compiled certificate's minimum check returns are those of core.minimum_check
    at the solution: the cost by the Hessian's expressions, positive definiteness, the angle-jerk bound."""
    probs = _problems(4, "sagittal", seed=5, moving=True)
    kern = st.StackedKernel(probs)
    U0, _ = kern.initial(12, need_torque=False)
    out = kern.certify(
        (12, 16, 20),
        U0,
        np.zeros((4, 2)),
        probs.B,
        tol=1e-11,
        max_iter=50,
        gomi=False,
        certify=True,
        enrich=True,
        cost_tol=1e-9,
        tol_gomi=1e-9,
        viscosity_tol=1e-12,
        viscosity_max_iter=50,
    )
    for r in range(4):
        K = int(out["K"][r])
        stage = kern.stage(np.array([r]), K, probs.B[r : r + 1])
        U = out["U"][r : r + 1, :, : K + 1]
        cost, g, H = stage.derivatives(U)
        _, pd = stage.spd_solve(H, g)
        assert out["check_cost"][r] == cost[0] and out["positive_definite"][r] == pd[0]
        assert out["bound"][r] == stage.cost(np.zeros_like(U))[0]
        assert core.minimum_check(stage, U, np.zeros_like(U)) == [""]
    # and its verdicts are the core's
    assert core._not_a_minimum(1.0, True, 2.0) == ""
    assert "not positive definite" in core._not_a_minimum(1.0, False, 2.0)
    assert "is above" in core._not_a_minimum(3.0, True, 2.0)


def test_stacked_optimum_is_the_layout_optimum():
    probs = _problems(4, "sagittal", seed=3, moving=True)
    K = 14
    U, its, ok, _, _ = core.newton(st.StackedStage(probs, np.arange(4), K), np.zeros((4, 2, K + 1)), 1e-14, 50)
    assert ok.all()
    for b in range(4):
        prob = Problem(
            ARM,
            "sagittal",
            np.array([0.0, probs.T[b]]),
            np.stack([probs.theta_start[b], probs.theta_end[b]]),
            probs.B[b],
            probs.start_state[b],
            probs.end_state[b],
        )
        ref = core.solve_fixed_B(prob, K, polish=False)
        # the two use different quadratures (K + 10 and 2K + 32 nodes): the optima agree to
        # their discretization, the costs (second order in the difference) to rounding
        np.testing.assert_allclose(U[b].ravel(), ref.u, atol=1e-7 * np.abs(ref.u).max())
        fine = pw.cost_grad_hess(Layout(prob, K), U[b].ravel(), need_hess=False)[0]
        assert fine == pytest.approx(pw.cost_grad_hess(ref.layout, ref.u, need_hess=False)[0], rel=1e-13)


def test_rows_are_independent_of_the_batch():
    probs = _problems(6, seed=4, per_movement_B=True)
    full = core.certify_cost(st.StackedKernel(probs), COST, False)
    for b in (0, 5):
        one = core.certify_cost(
            st.StackedKernel(
                StackedProblems(
                    ARM,
                    "horizontal",
                    probs.T[b : b + 1],
                    probs.theta_start[b : b + 1],
                    probs.theta_end[b : b + 1],
                    probs.B[b : b + 1],
                    probs.start_state[b : b + 1],
                    probs.end_state[b : b + 1],
                )
            ),
            COST,
            False,
        )
        assert one[0].K == full[b].K and one[0].iterations == full[b].iterations
        np.testing.assert_allclose(one[0].coeffs, full[b].coeffs, rtol=0, atol=1e-13)


CASES = [
    ("tc", "horizontal", (20, 100), (80, 40), 0.5),
    ("tc", "sagittal", (10, 90), (60, 60), 0.8),
    ("ctc", "horizontal", (-10, 140), (70, 25), 1.6),
    ("ctc", "sagittal", (100, 40), (0, 100), 2.0),
    ("ctc", "horizontal", (60, 160), (0, 20), 0.25),
]


@pytest.mark.parametrize("crit,plane,a,b,T", CASES)
def test_cost_certificate_agrees_with_the_residual_certificate(crit, plane, a, b, T):
    kw = dict(
        start_angles=np.radians(a),
        end_angles=np.radians(b),
        duration=T,
        plane=plane,
        viscosity="table" if crit == "ctc" else None,
    )
    ref = armtraj.solve(crit, **kw, options=armtraj.SolverOptions(certificate="residual"))
    fast = armtraj.solve(crit, **kw, options=COST)
    assert fast.converged and fast.status == "converged" and fast.cost_change <= COST.cost_tol
    assert fast.ep_residual_rel is None and ref.cost_change is None
    assert fast.cost == pytest.approx(ref.cost, rel=1e-9)
    np.testing.assert_allclose(fast.theta, ref.theta, atol=1e-6)
    np.testing.assert_allclose(fast.torque, ref.torque, atol=1e-4 * np.abs(ref.torque).max())
    # the reported cost is the trajectory's (an independent quadrature)
    assert fast.trajectory.cost(fast.criterion, viscosity=fast.viscosity) == pytest.approx(fast.cost, rel=1e-12)


def test_cost_certificate_can_fail():
    kw = dict(
        start_angles=np.radians([-10, 140]),
        end_angles=np.radians([70, 25]),
        duration=1.6,
        plane="sagittal",
        viscosity="table",
        throw=False,
    )
    small = armtraj.solve("ctc", **kw, basis_size=5, options=COST)
    assert not small.converged and small.status == "cost-not-certified" and small.basis_size == 5
    assert small.cost_change > COST.cost_tol
    few = armtraj.SolverOptions(certificate="cost", cost_sizes=(6, 8))
    r = armtraj.solve("ctc", **kw, options=few)
    assert r.status == "cost-not-certified" and r.basis_size == 8
    with pytest.raises(armtraj.ConvergenceError, match="cost-not-certified"):
        armtraj.solve("ctc", **dict(kw, throw=True), options=few)


def test_certify_false_is_never_converged():
    r = armtraj.solve(
        "ctc",
        start_angles=np.radians([20, 100]),
        end_angles=np.radians([80, 40]),
        duration=0.8,
        viscosity="table",
        throw=False,
        options=armtraj.SolverOptions(certificate="cost", certify=False, basis_size=16),
    )
    assert not r.converged and r.status == "cost-not-certified" and r.basis_size == 16
    assert "certify=False" in r.message


def test_fixed_basis_size_returns_that_size():
    kw = dict(start_angles=np.radians([20, 100]), end_angles=np.radians([80, 40]), duration=0.8, viscosity="table")
    r = armtraj.solve("ctc", **kw, basis_size=24, options=COST)
    assert r.converged and r.basis_size == 24 and r.trajectory.coeffs.shape == (25, 2)


def test_start_and_end_states_and_torque_change():
    s1 = np.array([[0.3, -0.2], [1.0, 0.5]])
    kw = dict(start_angles=np.radians([20, 100]), end_angles=np.radians([80, 40]), duration=0.7, end_state=s1)
    ref = armtraj.solve("tc", **kw)
    fast = armtraj.solve("tc", **kw, options=COST)
    assert fast.cost == pytest.approx(ref.cost, rel=1e-9)
    np.testing.assert_allclose(fast.trajectory.derivatives(np.array([0.7]), 2)[1:, 0], s1, atol=1e-12)


def test_via_points_and_gomi_osu():
    kw = dict(
        start_angles=np.radians([20, 100]),
        end_angles=np.radians([80, 40]),
        duration=1.0,
        via_angles=np.radians([[50, 60], [70, 70]]),
        via_times=[0.35, 0.7],
        samples=11,
    )
    for visc in ("table", "gomi-osu"):
        ref = armtraj.solve_via("ctc", **kw, viscosity=visc)
        fast = armtraj.solve_via("ctc", **kw, viscosity=visc, options=COST)
        assert fast.converged and fast.cost == pytest.approx(ref.cost, rel=1e-9)
    p2p = dict(start_angles=np.radians([45, 30]), end_angles=np.radians([100, 150]), duration=0.3)
    ref = armtraj.solve("ctc", **p2p)  # Gomi-Osu by default
    fast = armtraj.solve("ctc", **p2p, options=COST)
    assert fast.converged and fast.cost == pytest.approx(ref.cost, rel=1e-9)
    np.testing.assert_allclose(fast.viscosity, ref.viscosity, rtol=1e-8)


@pytest.mark.parametrize(
    "opts,match",
    [
        (dict(certificate="energy"), "certificate"),
        (dict(certificate="cost", method="wada2001"), "galerkin"),
        (dict(certificate="cost", cost_tol=0.0), "cost_tol"),
    ],
)
def test_bad_certificate_options(opts, match):
    with pytest.raises(armtraj.InputError, match=match):
        armtraj.solve(
            "tc", start_angles=[0.3, 1.2], end_angles=[0.6, 1.0], duration=0.5, options=armtraj.SolverOptions(**opts)
        )


def test_warm_started_solves_do_not_climb_in_basis_size():
    # the via-time optimization re-solves warm-started from each previous (enriched) solution
    kw = dict(
        start_angles=np.radians([20, 100]),
        end_angles=np.radians([80, 40]),
        duration=1.0,
        via_angles=np.radians([[50, 60], [70, 70]]),
        viscosity="table",
        times="optimal",
        samples=11,
    )
    ref = armtraj.solve_via("ctc", **kw)
    fast = armtraj.solve_via("ctc", **kw, options=COST)
    assert fast.converged and fast.time_iterations >= 3
    assert fast.basis_size <= 20
    assert fast.cost == pytest.approx(ref.cost, rel=1e-9)
    np.testing.assert_allclose(fast.via_times, ref.via_times, atol=1e-6)
    again = armtraj.replan(fast, 0.3)
    assert again.converged and again.basis_size <= 20


@pytest.mark.parametrize("plane", ["sagittal", "horizontal"])
@pytest.mark.parametrize("K1", [1, 6, 13, 16])
def test_stacked_mean_abs_torque_is_that_of_the_trajectory(plane, K1):
    """The compiled mean |τ| (its Jacobi sums four terms a pass, every remainder of K + 1; the
    horizontal plane without the gravity sines) is the NumPy evaluation's."""
    probs = _problems(5, plane, seed=8, moving=True)
    rng = np.random.default_rng(8)
    U = rng.normal(0, 0.05, (5, 2, K1))
    got = st.stacked_mean_abs_torque(probs, np.arange(5), U)
    from armtraj._trajectory import SpectralTrajectory
    from armtraj._model.viscosity import mean_abs_torque

    for b in range(5):
        traj = SpectralTrajectory(
            ARM,
            plane,
            probs.T[b],
            probs.theta_start[b],
            probs.theta_end[b],
            U[b].T,
            None,
            probs.start_state[b],
            probs.end_state[b],
        )
        np.testing.assert_allclose(got[b], mean_abs_torque(traj), rtol=1e-13)


def test_stacked_gomi_osu_batch():
    rng = np.random.default_rng(5)
    a = np.radians(np.stack([rng.uniform(0, 90, 6), rng.uniform(30, 140, 6)], -1))
    b = np.radians(np.stack([rng.uniform(0, 90, 6), rng.uniform(30, 140, 6)], -1))
    T = rng.uniform(0.3, 1.2, 6)
    res = armtraj.solve_many("ctc", start_angles=a, end_angles=b, durations=T, options=COST, samples=11)
    for k, r in enumerate(res):
        ref = armtraj.solve("ctc", start_angles=a[k], end_angles=b[k], duration=T[k], samples=11)
        one = armtraj.solve("ctc", start_angles=a[k], end_angles=b[k], duration=T[k], samples=11, options=COST)
        assert r.converged and r.viscosity_iterations > 0
        assert r.cost == pytest.approx(ref.cost, rel=1e-9)
        np.testing.assert_allclose(r.viscosity, ref.viscosity, rtol=1e-8)
        # each movement has its own fixed point; the batch finds the one-by-one one (the fixed
        # point iteration stops within viscosity_tol, so not always at the same iterate)
        assert r.cost == pytest.approx(one.cost, rel=1e-10)
        np.testing.assert_allclose(r.torque, one.torque, rtol=1e-8, atol=1e-8)
        assert r.trajectory.torque(np.array([0.2 * T[k]]))[0] == pytest.approx(
            armtraj.inverse_dynamics(
                ARM, *r.trajectory.derivatives(np.array([0.2 * T[k]]), 2)[:, 0], "horizontal", r.viscosity
            ),
            rel=1e-12,
        )
    few = armtraj.SolverOptions(certificate="cost", viscosity_max_iter=2)
    bad = armtraj.solve_many("ctc", start_angles=a[:2], end_angles=b[:2], durations=T[:2], options=few)
    assert [x.status for x in bad] == ["viscosity-not-converged"] * 2


@pytest.mark.parametrize("via", [False, True])
def test_gomi_osu_fixed_point_is_a_true_fixed_point(via):
    # B is the Gomi-Osu matrix of the trajectory AND the trajectory is optimal for that B: a
    # re-solve with B held constant at the reported value gives the same trajectory. (A Newton
    # re-solve that did not move after a small update of B would pass the first test trivially.)
    kw = dict(start_angles=np.radians([45, 30]), end_angles=np.radians([100, 150]), duration=0.3, samples=21)
    if via:
        kw.update(via_angles=np.radians([[70, 90]]), via_times=[0.14])
    run = armtraj.solve_via if via else armtraj.solve
    r = run("ctc", **kw, options=COST)
    from armtraj._model.viscosity import gomi_osu, mean_abs_torque

    np.testing.assert_allclose(gomi_osu(mean_abs_torque(r.trajectory)), r.viscosity, rtol=0, atol=1e-11)
    fixed = run("ctc", **kw, viscosity=r.viscosity, options=COST)
    assert fixed.cost == pytest.approx(r.cost, rel=1e-11)
    np.testing.assert_allclose(fixed.theta, r.theta, atol=1e-9)
