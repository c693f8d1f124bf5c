"""The piecewise kernel (armtraj/_solvers/kernels/piecewise.py) and its compiled loops (_piecewise_loops.py)."""

import numpy as np
import pytest

from armtraj._model.arm import get_arm
from armtraj._model.viscosity import mean_abs_torque
from armtraj._solvers.kernels import _piecewise_loops as loops
from armtraj._solvers.kernels import piecewise as pw
from armtraj._solvers.kernels import stacked as st
from armtraj._solvers.problem import Layout, Problem
from helpers import spd_solve_dot_form

B = np.array([[0.7, 0.18], [0.18, 0.8]])


def _problem(rng, n_seg=4, plane="sagittal", h=None):
    h = rng.uniform(0.15, 0.4, n_seg) if h is None else np.asarray(h, float)
    knots = np.concatenate([[0.0], np.cumsum(h)])
    pos = np.column_stack([rng.uniform(0.2, 1.2, n_seg + 1), rng.uniform(0.4, 2.2, n_seg + 1)])
    # moving ends, so that the fixed part of the end segments has velocity and acceleration terms
    return Problem(get_arm(None), plane, knots, pos, B, rng.normal(0, 0.3, (2, 2)), rng.normal(0, 0.3, (2, 2)))


def _unknowns(rng, layout):
    u = rng.normal(0, 0.03, layout.N)
    u[layout.n_coef :] = rng.normal(0, 0.5, layout.N - layout.n_coef)  # knot velocities and accelerations
    return u


@pytest.mark.parametrize("n_seg", [1, 2, 3, 6])
def test_tables_reproduce_the_layouts_affine_map(rng, n_seg):
    """F, G and c are the layout's affine map (M, 8, n_local) at the Gauss nodes, nothing dropped,
    bit for bit (the tables are built for every segment at once, the map one segment at a time)."""
    lay = Layout(_problem(rng, n_seg), 5, lean=True)
    c, F, nf, G, tw = pw._tables(lay)
    s, w, _, _ = st.gauss_tables(lay.K, lay.n_quad)
    for j in range(n_seg):
        cj, X = lay.cached_affine(j, "gauss", s, 3)
        rebuilt = np.zeros((len(s), 8, lay.N))
        for i in range(2):
            for a in range(nf[j]):
                rebuilt[:, i::2, G[j, i, a]] += F[j, :, :, a].T
        full = np.zeros((len(s), 8, lay.N))
        full[:, :, lay.index(j)] = X
        np.testing.assert_array_equal(rebuilt, full)
        np.testing.assert_array_equal(c[j].transpose(2, 0, 1).reshape(len(s), 8), cj)
        assert np.all(F[j, :, :, nf[j] :] == 0)
    np.testing.assert_allclose(tw.sum(axis=1), lay.h, rtol=1e-14)


def test_gradient_and_hessian_are_the_derivatives_of_the_cost(rng):
    """Central differences of the compiled cost against the compiled gradient (coefficients and knot
    states), and of the gradient against the exact Hessian; the Gauss-Newton matrix is positive
    semi-definite; the cost of the derivative loop is the cost loop's, bit for bit."""
    lay = Layout(_problem(rng), 6, lean=True)
    u = _unknowns(rng, lay)
    cost, g, H = pw.cost_grad_hess(lay, u)
    assert cost == pw.cost_grad_hess(lay, u, need_hess=False)[0] == pw.segment_costs(lay, u).sum()
    h = 1e-6
    for k in (0, 3, lay.nc + 5, 2 * lay.nc + 1, lay.n_coef, lay.n_coef + 3, lay.N - 1):
        e = np.zeros(lay.N)
        e[k] = h
        fd = (pw.cost_grad_hess(lay, u + e, False)[0] - pw.cost_grad_hess(lay, u - e, False)[0]) / (2 * h)
        assert fd == pytest.approx(g[k], rel=1e-6, abs=1e-9 * np.abs(g).max())
        dg = (pw.cost_grad_hess(lay, u + e)[1] - pw.cost_grad_hess(lay, u - e)[1]) / (2 * h)
        np.testing.assert_allclose(dg, H[:, k], rtol=1e-5, atol=1e-7 * np.abs(H).max())
    assert np.array_equal(H, H.T)
    _, g2, Hgn = pw.cost_grad_hess(lay, u, gauss_newton=True)
    np.testing.assert_array_equal(g2, g)
    assert np.linalg.eigvalsh(Hgn).min() >= -1e-10 * np.abs(Hgn).max()
    assert np.abs(Hgn - H).max() > 1e-6 * np.abs(H).max()  # away from the optimum they differ


def test_stage_is_the_kernel_functions_in_cores_shapes(rng):
    lay = Layout(_problem(rng, 3), 5, lean=False)
    u = _unknowns(rng, lay)
    stage = pw.PiecewiseStage(lay)
    c, g, H = stage.derivatives(u[None])
    c0, g0, H0 = pw.cost_grad_hess(lay, u)
    assert c.shape == (1,) and g.shape == (1, lay.N) and H.shape == (1, lay.N, lay.N)
    assert c[0] == c0 == stage.cost(u[None])[0]
    np.testing.assert_array_equal(g[0], g0)
    np.testing.assert_array_equal(H[0], H0)
    c1, g1, none = stage.derivatives(u[None], hessian=False)
    assert none is None and c1[0] == c0
    np.testing.assert_array_equal(g1[0], g0)


def _banded_spd(rng, lay, shift=0.1):
    """A random SPD matrix with the sparsity of a piecewise Hessian (segment blocks over layout.index)."""
    A = np.zeros((lay.N, lay.N))
    for j in range(lay.n_seg):
        idx = lay.index(j)
        R = rng.normal(size=(len(idx), len(idx)))
        A[np.ix_(idx, idx)] += R @ R.T + shift * np.eye(len(idx))
    scale = np.exp(rng.uniform(-6, 6, lay.N))  # rows of very different size, as the local functions'
    return A * scale[:, None] * scale[None, :]


@pytest.mark.parametrize("n_seg", [1, 3, 6])
def test_banded_solve_has_the_bits_of_the_dot_product_form(rng, n_seg):
    """The band factorization runs right-looking (its loops vectorize) and skips exact zeros, but
    adds every entry's terms in the textbook order: the same bits as the dense dot-product form
    of the matrix in band order."""
    lay = Layout(_problem(rng, n_seg), 4)
    A = _banded_spd(rng, lay)
    g = rng.normal(size=lay.N)
    perm, _ = pw._band(lay, lay.N)
    want = np.empty(lay.N)
    want[perm] = spd_solve_dot_form(A[np.ix_(perm, perm)], g[perm])
    np.testing.assert_array_equal(pw.spd_solve_banded(A, g, lay), want)


@pytest.mark.parametrize("n_seg", [1, 2, 5])
def test_banded_solve_solves_and_detects_indefinite_matrices(rng, n_seg):
    lay = Layout(_problem(rng, n_seg), 4)
    A = _banded_spd(rng, lay)
    g = rng.normal(size=lay.N)
    x = pw.spd_solve_banded(A, g, lay)
    np.testing.assert_allclose(x, np.linalg.solve(A, -g), rtol=1e-8, atol=1e-12 * np.abs(x).max())
    np.testing.assert_allclose(pw.spd_solve_banded(A, g), x, rtol=1e-8, atol=1e-12 * np.abs(x).max())  # dense
    # indefinite: one negative eigenvalue in one segment's block
    idx = lay.index(n_seg - 1)
    v = np.zeros(lay.N)
    v[idx] = rng.normal(size=len(idx))
    d = np.sqrt(np.diag(A))
    Ad = A / d[:, None] / d[None, :]
    lam = v @ Ad @ v / (v @ v)
    bad = (Ad - 2 * lam * np.outer(v, v) / (v @ v)) * d[:, None] * d[None, :]
    assert np.linalg.eigvalsh(bad).min() < 0
    assert pw.spd_solve_banded(bad, g, lay) is None
    assert pw.spd_solve_banded(bad, g) is None
    nan = A.copy()
    nan[0, 0] = np.nan
    assert pw.spd_solve_banded(nan, g, lay) is None
    stage = pw.PiecewiseStage(lay)
    step, ok = stage.spd_solve(bad[None], g[None])
    assert not ok[0] and np.all(step == 0)
    step, ok = stage.spd_solve(A[None], g[None])
    assert ok[0]
    np.testing.assert_array_equal(step[0], x)


def test_knot_rows_band_is_wider(rng):
    """The collocation polish's normal equations couple neighbouring segments: the wider band solves them."""
    lay = Layout(_problem(rng, 5), 4)
    A = _banded_spd(rng, lay)
    for j in range(lay.n_seg - 1):  # a knot condition row couples segments j and j + 1
        idx = np.concatenate([lay.index(j), lay.index(j + 1)])
        r = rng.normal(size=len(idx)) * np.sqrt(np.diag(A)[idx])
        A[np.ix_(idx, idx)] += np.outer(r, r)
    g = rng.normal(size=lay.N)
    x = pw.spd_solve_banded(A, g, lay, knot_rows=True)
    np.testing.assert_allclose(A @ x, -g, rtol=1e-7, atol=1e-9 * np.abs(g).max())
    narrow = pw.spd_solve_banded(A, g, lay)  # the Hessian's band misses the coupling
    assert narrow is None or not np.allclose(A @ narrow, -g, rtol=1e-3)


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_duration_gradient_is_the_derivative_of_the_cost_in_h(rng, plane):
    """∂C/∂h_j at fixed u against a central difference of the cost with segment j's duration moved."""
    h = np.array([0.3, 0.22, 0.35])
    prob = _problem(rng, 3, plane, h)
    lay = Layout(prob, 6, lean=True)
    u = _unknowns(rng, lay)
    g = pw.duration_gradient(lay, u)
    eps = 1e-6
    for j in range(3):
        c = []
        for sgn in (1, -1):
            hj = h.copy()
            hj[j] += sgn * eps
            p2 = prob.replace(knots=np.concatenate([[0.0], np.cumsum(hj)]))
            c.append(pw.cost_grad_hess(Layout(p2, 6, lean=True), u, need_hess=False)[0])
        assert (c[0] - c[1]) / (2 * eps) == pytest.approx(g[j], rel=1e-6, abs=1e-9 * np.abs(g).max())


@pytest.mark.parametrize("n_seg, K", [(1, 10), (3, 6), (4, 0)])
def test_mean_abs_torque_is_the_trajectorys(rng, n_seg, K):
    """The Gomi-Osu rule's mean |tau| from the panel tables equals that of the layout's trajectory object."""
    lay = Layout(_problem(rng, n_seg), K, lean=True)
    u = _unknowns(rng, lay)
    want = mean_abs_torque(lay.trajectory(u))
    np.testing.assert_allclose(pw.mean_abs_torque(lay, u), want, rtol=1e-13)
    u2 = u.copy()
    u2[0] += 0.01
    assert np.abs(pw.mean_abs_torque(lay, u2) - want).max() > 1e-6 * want.max()


def test_compile_all_leaves_every_driver_ready():
    loops.compile_all()
    assert all(f.signatures for f in loops.LOOPS)
