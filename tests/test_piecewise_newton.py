"""The piecewise kernel's compiled Newton loop (PiecewiseStage.newton, _piecewise_loops.newton)
against the core's batched Python loop (core.newton_batched), its reference."""

import numpy as np
import pytest

from armtraj._model.arm import get_arm
from armtraj._model.viscosity import gomi_osu
from armtraj._solvers import core
from armtraj._solvers.kernels import _piecewise_loops as loops
from armtraj._solvers.kernels import piecewise as pw
from armtraj._solvers.problem import Layout, Problem

B = np.array([[0.7, 0.18], [0.18, 0.8]])


def _problem(seed, n_seg, plane):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.15, 0.4, n_seg)
    knots = np.concatenate([[0.0], np.cumsum(h)])
    pos = np.column_stack([rng.uniform(0.2, 1.2, n_seg + 1), rng.uniform(0.4, 2.2, n_seg + 1)])
    return Problem(get_arm(None), plane, knots, pos, B, rng.normal(0, 0.3, (2, 2)), rng.normal(0, 0.3, (2, 2)))


def _via_stage(n_seg, plane, K=8, gomi=False, seed=3):
    """A via-point stage of the cost certificate (lean quadrature) and its start (the angle-jerk
    spline); ``gomi``: B after one Gomi-Osu update from the start's mean |tau|."""
    kern = pw.PiecewiseKernel(_problem(seed, n_seg, plane), lean=True)
    U0, G = kern.initial(K)
    Bs = gomi_osu(G) if gomi else kern.B
    return kern.stage(None, K, Bs), U0


def _one_segment_stage(plane, K=10):
    """The residual certificate's stage: one segment, 2K + 32 nodes, from the angle-jerk base."""
    lay = Layout(_problem(5, 1, plane), K, lean=False)
    return pw.PiecewiseStage(lay), np.zeros((1, lay.N))


def _compare(stage, U0, tol, max_iter, final_step):
    """The compiled loop and the reference from the same start agree; returns the compiled result."""
    got = stage.newton(U0, tol, max_iter, final_step)
    ref = core.newton_batched(stage, U0, tol, max_iter, final_step)
    assert got[0].shape == ref[0].shape == U0.shape
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12, atol=1e-12 * np.abs(ref[0]).max())
    np.testing.assert_array_equal(got[1], ref[1])
    np.testing.assert_array_equal(got[2], ref[2])
    assert got[3] == ref[3]
    assert len(got[4]) == len(ref[4]) == 1 and len(got[4][0]) == len(ref[4][0])
    np.testing.assert_allclose(got[4][0], ref[4][0], rtol=1e-13)
    assert core.newton(stage, U0, tol, max_iter, final_step)[3] == got[3]  # the core dispatches to it
    return got


def _far(U0, spread, seed=11):
    """A start far from the optimum: the exact Hessian indefinite there, Gauss-Newton steps."""
    return U0 + np.random.default_rng(seed).normal(0, spread, U0.shape)


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
@pytest.mark.parametrize("n_seg, gomi", [(4, False), (4, True), (2, False), (7, True)])
@pytest.mark.parametrize(
    "tol, max_iter, final_step, spread",
    [
        (1e-11, 50, True, 0.0),  # the cost certificate's rule from the angle-jerk spline
        (1e-11, 50, False, 0.0),  # stop where the decrement is small, that step not taken
        (1e-11, 12, True, 2.0),  # far away: indefinite Hessians, Gauss-Newton steps, short line searches
        (1e-11, 2, True, 0.0),  # out of iterations
        (0.0, 40, True, 0.0),  # a decrement that never counts as small: steps at rounding level to the end
        (1e-11, 20, True, 1e30),  # every trial cost overflows: the line search fails
        (1e-11, 20, False, 1e60),  # infinite derivatives: neither matrix positive definite
    ],
)
def test_compiled_newton_is_the_batched_newton_through_via_points(
    plane, n_seg, gomi, tol, max_iter, final_step, spread
):
    stage, U0 = _via_stage(n_seg, plane, gomi=gomi)
    U0 = _far(U0, spread) if spread else U0
    keep = U0.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        _compare(stage, U0, tol, max_iter, final_step)
    np.testing.assert_array_equal(U0, keep)  # the start is not modified


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
@pytest.mark.parametrize(
    "tol, max_iter, final_step", [(1e-12, 200, False), (1e-12, 200, True), (1e-12, 1, False), (0.0, 40, False)]
)
def test_compiled_newton_is_the_batched_newton_on_one_segment(plane, tol, max_iter, final_step):
    """solve_fixed_B's Newton solve (the residual certificate's; final_step is its ``lean``)."""
    stage, U0 = _one_segment_stage(plane)
    _compare(stage, U0, tol, max_iter, final_step)


def test_the_compiled_newton_cases_reach_every_stop():
    """The cases above are not all alike: they end in every way (a singular Gauss-Newton matrix also
    on an arm without inertia, viscosity or gravity, whose torque rates vanish: both matrices are
    zero), the far start takes Gauss-Newton steps, and zero iterations return the start.

    (A failed line search needs non-finite trial costs here: the cost of the derivative call is the
    cost loop's bit for bit, so a trial step too small to move u is accepted at rounding level.)"""
    seen = {}
    stage, U0 = _via_stage(4, "sagittal")
    with np.errstate(over="ignore", invalid="ignore"):
        for tol, max_iter, final_step, spread in [
            (1e-11, 50, True, 0.0),
            (1e-11, 50, False, 0.0),
            (1e-11, 2, True, 0.0),
            (0.0, 40, True, 0.0),
            (1e-11, 12, True, 2.0),
            (1e-11, 20, True, 1e30),
            (1e-11, 20, False, 1e60),
        ]:
            got = _compare(stage, _far(U0, spread) if spread else U0, tol, max_iter, final_step)
            seen[(tol, max_iter, final_step, spread)] = (got[3][0].split(" in ")[0].split(":")[0], int(got[1][0]))
    assert seen[(1e-11, 50, True, 0.0)][0] == seen[(1e-11, 50, False, 0.0)][0] == "Newton decrement below tolerance"
    # without the final step the last iteration is not counted
    assert seen[(1e-11, 50, False, 0.0)][1] == seen[(1e-11, 50, True, 0.0)][1] - 1
    assert seen[(1e-11, 2, True, 0.0)] == ("no convergence", 2)
    assert seen[(0.0, 40, True, 0.0)] == ("no convergence", 40)
    assert seen[(1e-11, 20, True, 1e30)] == ("line search failed", 1)
    assert seen[(1e-11, 20, False, 1e60)] == ("singular Gauss-Newton matrix", 1)
    far = _far(U0, 2.0)
    _, g, H = stage.derivatives(far)
    step, pd = stage.spd_solve(H, g)
    assert not (pd[0] and g[0] @ step[0] < 0)  # the exact step is refused there
    # singular: no inertia, no viscosity, no gravity: tau' = 0, H = 0 and the Gauss-Newton matrix 0
    flat = pw.PiecewiseStage(stage.layout)
    flat._P = np.zeros_like(stage._P)
    got = _compare(flat, U0, 1e-11, 20, True)
    assert got[3] == ["singular Gauss-Newton matrix"] and got[1][0] == 1 and got[4] == [[]]
    np.testing.assert_array_equal(got[0], U0)
    got = _compare(stage, U0, 1e-11, 0, True)
    assert got[3] == ["no convergence in 0 Newton iterations"] and got[1][0] == 0
    np.testing.assert_array_equal(got[0], U0)


@pytest.mark.parametrize("value", [np.nan, 1e200])
def test_a_non_finite_start_ends_as_the_reference_does(value):
    """NaN or overflowing unknowns end both loops alike, without a step (an infinite one stops the
    generated expressions uncompiled: math.sin(inf) raises)."""
    stage, U0 = _via_stage(4, "horizontal")
    U = U0.copy()
    U[0, 3] = value
    with np.errstate(over="ignore", invalid="ignore"):
        got = stage.newton(U, 1e-11, 20, True)
        ref = core.newton_batched(stage, U, 1e-11, 20, True)
    assert got[3] == ref[3] == ["singular Gauss-Newton matrix"] and got[1][0] == ref[1][0] == 1
    np.testing.assert_array_equal(got[0], U)
    assert got[4] == ref[4] == [[]]


@pytest.mark.parametrize("n", [1, 2, 3, 7, 8, 9, 15, 16, 17, 63, 128, 129, 130, 255, 256, 257, 1000])
def test_sums_are_numpys_bit_for_bit(rng, n):
    """The loop's cost is NumPy's ``sum`` of the segment costs and its decrement NumPy's einsum, to
    the bit (the reference's; the decisions depend on them), at every length's remainder cases."""
    for _ in range(20):
        a = rng.normal(size=n) * np.exp(rng.uniform(-8, 8, n))
        b = rng.normal(size=n)
        assert loops.total(a) == a.sum()
        assert loops._dot(a, b) == np.einsum("bi,bi->b", a[None], b[None])[0]
        A = rng.normal(size=(n, n)) if n <= 300 else None
        if A is not None:
            tr = 0.0
            for x in np.diag(A):
                tr += x
            assert tr == np.einsum("bii->b", A[None])[0]  # the ridge's trace: in sequence


def test_via_solves_match_the_reference_loop(monkeypatch):
    """A whole solve_via (Gomi-Osu, cost certificate) with the compiled loop and with the core's
    reference loop: the same status, iterations, cost and trajectory."""
    import armtraj

    kw = dict(start=(-0.1, 0.35), end=(0.2, 0.45), via=[(0.05, 0.5), (0.12, 0.42), (0.0, 0.46)], duration=1.6)
    got = armtraj.solve_via("ctc", **kw)
    with monkeypatch.context() as m:
        m.delattr(pw.PiecewiseStage, "newton")
        ref = armtraj.solve_via("ctc", **kw)
    assert got.status == ref.status == "converged" and got.iterations == ref.iterations
    assert got.message == ref.message
    assert got.cost == pytest.approx(ref.cost, rel=1e-12)
    np.testing.assert_allclose(got.theta, ref.theta, rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_seg, spread", [(1, 0.0), (4, 0.0), (4, 2.0), (7, 5.0)])
def test_the_band_stored_step_is_the_dense_step(n_seg, spread):
    """PiecewiseStage.newton_step (the Hessian stored as its band) against core.newton_step_dense
    (the dense Hessian of stage.derivatives and stage.spd_solve), bit for bit: near the optimum
    (the exact step) and far from it (the Gauss-Newton step with its ridge); the core dispatches
    to the stage's; the minimum check's definiteness likewise."""
    stage, U0 = _via_stage(n_seg, "sagittal")
    U = _far(U0, spread) if spread else U0
    got, ref = stage.newton_step(U), core.newton_step_dense(stage, U)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    if spread:
        _, _, H = stage.derivatives(U)
        assert (
            not stage.spd_solve(H, np.zeros((1, H.shape[-1])))[1][0]
            or np.einsum("bi,bi->b", ref[1], stage.spd_solve(H, ref[1])[0])[0] >= 0
        )  # the fallback ran
    cost, g, H = stage.derivatives(U)
    np.testing.assert_array_equal(stage.positive_definite(U)[0], cost)
    np.testing.assert_array_equal(stage.positive_definite(U)[1], stage.spd_solve(H, g)[1])
    assert all(np.array_equal(a, b) for a, b in zip(core.newton_step(stage, U), got, strict=True))
