r"""The piecewise kernel: one movement through via points (or the residual certificate's point-to-point).

The unknowns u are those of :class:`armtraj._solvers.problem.Layout`: per
segment the Jacobi coefficients of Eq. (15), per interior knot the velocity
and acceleration (the positions at the knots are fixed). The cost is
discretized by Gauss–Legendre quadrature on each segment,
:math:`C(u) \approx \sum_j \tfrac{h_j}{2}\sum_q w_q \sum_i \dot\tau_i(s_q; u)^2`;
its optimality conditions :math:`\partial C/\partial u = 0` are the
Galerkin (weak) form of the Euler–Poisson equations in this basis. The
Hessian is exact (gradient and Hessian of :math:`\dot\tau` with respect to
:math:`(\theta,\dot\theta,\ddot\theta,\dddot\theta)` come from the generated
code). Each segment couples only with its two knots, so ordered segment by
segment the Hessian is banded and a banded Cholesky factorization solves
the Newton systems. The cost, gradient, Hessian, the banded solve, the duration
gradient and the whole Newton iteration (:meth:`PiecewiseStage.newton`) are
compiled loops over the segments and nodes
(:mod:`armtraj._solvers.kernels._piecewise_loops`) on tables built once per
layout (:func:`_tables`). :class:`PiecewiseStage` and :class:`PiecewiseKernel`
are this kernel's side of the interface of :mod:`armtraj._solvers.core`.
"""

from __future__ import annotations

import numpy as np

from armtraj._basis.jacobi import hermite_weights
from armtraj._basis.splines import quintic_spline_states
from armtraj._model.dynamics import torque_constants
from armtraj._solvers.kernels import _piecewise_loops as loops
from armtraj._solvers.kernels._dense_loops import mean_abs_torque_rows
from armtraj._solvers.kernels.stacked import _NEWTON_MESSAGES, _panel_tables, gauss_tables
from armtraj._solvers.problem import Layout, Problem, SpectralSolution

__all__ = [
    "PiecewiseStage",
    "PiecewiseKernel",
    "segment_costs",
    "duration_gradient",
    "spline_start",
    "segment_states",
    "all_states",
    "spd_solve_banded",
    "cost_grad_hess",
]


def segment_states(layout: Layout, j: int, s, u, order, key=None):
    """q[n, i, m], the n-th time derivative of joint i on segment j at normalized times s; and (c, X)."""
    c, X = layout.cached_affine(j, key, s, order) if key is not None else layout.affine(j, s, order)
    x = c + X @ u[layout.index(j)]
    return x.T.reshape(order + 1, 2, -1), c, X


def all_states(layout: Layout, s, u, order, key):
    """q for every segment at the same normalized times, stacked: (order+1, 2, n_seg * m).

    The generated expressions are long chains of elementwise operations, so one call on
    all segments' points costs little more than one call on a single segment's.
    """
    xs = []
    for j in range(layout.n_seg):
        c, X = layout.cached_affine(j, key, s, order)
        xs.append(c + X @ u[layout.index(j)])
    x = np.concatenate(xs, axis=0)  # (n_seg * m, 2(order+1))
    return x.T.reshape(order + 1, 2, -1)


def _tables(layout: Layout):
    """(c, F, nf, G, tw) of :mod:`armtraj._solvers.kernels._piecewise_loops` for this layout, built once.

    The layout's affine maps (:meth:`Layout.affine`) at the Gauss nodes, every segment at once:
    on segment j the unknowns of joint i enter the derivatives of joint i only, through the
    same functions for both joints, so the map is F (4, M, nf) and the positions G of each
    joint's unknowns in u. The same arithmetic as :meth:`Layout.affine`, term for term (the
    same bits; tests/test_piecewise_loops.py compares them), without its per-segment calls.
    """
    key = ("loops", layout.n_quad)
    if key not in layout._cache:
        layout._cache[key] = _gauss_tables(layout)
    return layout._cache[key]


def _gauss_tables(layout: Layout):
    _, w, Q, Hb = gauss_tables(layout.K, layout.n_quad)
    prob = layout.prob
    M, K1, S, nc = len(w), layout.K + 1, layout.n_seg, layout.nc
    h = layout.h
    hp = h[:, None] ** -np.arange(4)  # (S, 4): h^-n
    hph = hp * h[:, None]
    hphh = hph * h[:, None]
    left = np.arange(S) > 0  # the segment's left knot is free
    right = np.arange(S) < S - 1
    nf = (K1 + 2 * left + 2 * right).astype(np.int64)
    F = np.zeros((S, 4, M, int(nf.max())))
    G = np.zeros((S, 2, F.shape[-1]), dtype=np.int64)
    # over a long last axis, then copied in (NumPy's loops are slow over short ones)
    F[:, :, :, :K1] = (Q.reshape(1, 4, -1) * hp[:, :, None]).reshape(S, 4, M, K1)
    for i in range(2):
        G[:, i, :K1] = np.arange(S)[:, None] * nc + i * K1 + np.arange(K1)
    # the free knots' velocity and acceleration columns, the left knot's first: segment j > 0 has
    # its left knot's at K1, K1 + 1, segment j < S - 1 its right knot's after them (at K1 + 2 when
    # j > 0, at K1 for the first segment); as slices, not index arrays (a few columns of a few
    # segments each: NumPy's fancy indexing costs more than the copies)
    v = {e: Hb[None, :, :, iv] * hph[:, :, None] for e, iv in ((0, 1), (1, 4))}  # (S, 4, M)
    a = {e: Hb[None, :, :, ia] * hphh[:, :, None] for e, ia in ((0, 2), (1, 5))}
    base = layout.n_coef
    knot = 4 * np.arange(S - 1)  # the offset of each interior knot's four unknowns after the coefficients
    free = []  # (segments, left (0) or right (1) knot, first column, their knots' offsets)
    if S > 1:
        free += [(slice(1, S), 0, K1, knot), (slice(0, 1), 1, K1, knot[:1])]  # left knots; the first segment's right
    if S > 2:
        free.append((slice(1, S - 1), 1, K1 + 2, knot[1:]))  # the middle segments' right knots
    for segs, e, col, knots in free:
        F[segs, :, :, col] = v[e][segs]
        F[segs, :, :, col + 1] = a[e][segs]
        for i in range(2):
            G[segs, i, col] = base + knots + i
            G[segs, i, col + 1] = base + knots + 2 + i
    # the fixed part (S, 4, 2, M): given end states first (the start, then the end), then the
    # positions (the node the last axis: NumPy's loops are slow over an axis of two)
    c = np.zeros((S, 4, 2, M))
    for e, j, fixed in ((0, 0, prob.start_state), (1, S - 1, prob.end_state)):
        fixed = np.asarray(fixed, float)
        c[j] += v[e][j][:, None, :] * fixed[0][:, None] + a[e][j][:, None, :] * fixed[1][:, None]
    pos = prob.positions
    c += (Hb[None, :, :, 0] * hp[:, :, None])[:, :, None, :] * pos[:-1, None, :, None] + (
        Hb[None, :, :, 3] * hp[:, :, None]
    )[:, :, None, :] * pos[1:, None, :, None]
    return c, F, nf, G, np.ascontiguousarray(h[:, None] * w[None, :])


def _params(layout: Layout) -> np.ndarray:
    """(1, 13) parameters of the generated code (the layout's arm, plane and viscosity)."""
    return np.array([layout.prob.params], dtype=float)


def cost_grad_hess(layout: Layout, u, need_hess=True, gauss_newton=False):
    r"""The quadrature cost at u and its first and second derivatives.

    Parameters
    ----------
    layout : Layout
    u : array_like (N,)
        The unknowns (:class:`armtraj._solvers.problem.Layout`).
    need_hess : bool
        False: the cost alone.
    gauss_newton : bool
        The Gauss–Newton matrix :math:`\sum_m h w_m \nabla\dot\tau\nabla\dot\tau^\top` in place of the
        exact Hessian.

    Returns
    -------
    cost : float
        ½∫Σ(dτᵢ/dt)² dt, N²·m²/s.
    grad : ndarray (N,) or None
        ∂C/∂u (N²·m²/s per unit of each unknown).
    H : ndarray (N, N) or None
        The exact Hessian (or Gauss–Newton matrix), exactly symmetric.
    """
    tabs = _tables(layout)
    u = np.ascontiguousarray(u, dtype=float)
    seg = np.empty(layout.n_seg)
    if not need_hess:
        loops.segment_cost_loop(_params(layout), *tabs, u, seg)
        return float(seg.sum()), None, None
    grad, H = np.empty(layout.N), np.empty((layout.N, layout.N))
    loops.derivatives(_params(layout), *tabs, u, loops.GAUSS_NEWTON if gauss_newton else loops.EXACT, seg, grad, H)
    return float(seg.sum()), grad, H


def segment_costs(layout: Layout, u) -> np.ndarray:
    """Cost ½∫Σ(dτᵢ/dt)² of each segment (N²·m²/s), by the solver's quadrature."""
    seg = np.empty(layout.n_seg)
    loops.segment_cost_loop(_params(layout), *_tables(layout), np.ascontiguousarray(u, dtype=float), seg)
    return seg


def duration_gradient(layout: Layout, u) -> np.ndarray:
    r"""∂C/∂h_j of the total cost with respect to each segment duration, at fixed u (N²·m²/s²).

    At an optimum u*(h) this is, by the envelope theorem, the derivative of
    the optimal cost :math:`dC^*/dh_j`: the unknowns (Jacobi coefficients,
    knot velocities and accelerations) are free whatever h, and the knot
    positions do not depend on h. With :math:`C_j = \tfrac{h}{2}\sum_q w_q
    |\dot\tau(x(s_q; h))|^2` and :math:`x_n = \sum_m h^{m-n} A_m` (m = 0:
    positions and Jacobi terms, m = 1: knot velocities, m = 2: knot
    accelerations), :math:`\partial x_n/\partial h = \sum_m (m-n) h^{m-n-1} A_m`
    (:func:`armtraj._solvers.kernels._piecewise_loops.duration_gradient_loop`).
    Computed only when asked: the via-time optimization asks once per solve.
    """
    _, w, Q, Hb = gauss_tables(layout.K, layout.n_quad)
    coeffs, states = layout.unpack(np.asarray(u, dtype=float))
    g = np.empty(layout.n_seg)
    loops.duration_gradient_loop(
        _params(layout), Q, Hb, w, np.ascontiguousarray(layout.h, dtype=float), np.ascontiguousarray(coeffs), states, g
    )
    return g


def spd_solve_banded(H, g, layout: Layout | None = None, knot_rows: bool = False):
    """Solve H x = -g for symmetric positive definite H (diagonally scaled); None if not SPD.

    Through via points H couples each segment only with its two knots: ordered
    segment by segment (knot j, coefficients j, knot j + 1, ...) it is banded,
    and a banded Cholesky factorization replaces the dense one. ``knot_rows``:
    H also holds the knot conditions, which couple neighbouring segments (a
    band twice as wide). Without a layout, or with at most two segments, the
    factorization is dense (``_piecewise_loops.spd_solve_band``).
    """
    H = np.ascontiguousarray(H, dtype=float)
    N = len(H)
    perm, bw = _band(layout, N)
    if knot_rows and layout is not None and layout.n_seg > 2:
        bw = 2 * layout.nc + 11
    step = np.empty(N)
    ok = loops.spd_solve_band(H, np.ascontiguousarray(g, dtype=float), perm, bw, step)
    return step if ok else None


def _band(layout: Layout | None, N: int):
    """(perm, bw) of :func:`_piecewise_loops.spd_solve_band` for the Hessian of ``layout`` (N, N):
    the layout's band order beyond two segments (built once), else the dense factorization."""
    return _band_order(layout, N)[:2]


def _band_order(layout: Layout | None, N: int):
    """(perm, bw, ipos): :func:`_band` and the inverse order (the position of each unknown), which
    the band-stored Hessian is indexed by; built once per layout."""
    if layout is None or "band" not in layout._cache:
        if layout is not None and layout.n_seg > 2:
            perm, bw = layout.band_order()
            perm, bw = perm.astype(np.int64), int(bw)
        else:
            perm, bw = np.arange(N, dtype=np.int64), N - 1
        ipos = np.empty(N, np.int64)
        ipos[perm] = np.arange(N)
        if layout is None:
            return perm, bw, ipos
        layout._cache["band"] = (perm, bw, ipos)
    return layout._cache["band"]


def mean_abs_torque(layout: Layout, u) -> np.ndarray:
    """Mean |τᵢ| (2,) (N·m, B = 0) of the trajectory of u, for the Gomi–Osu rule.

    :func:`armtraj._model.viscosity.mean_abs_torque` of ``layout.trajectory(u)`` (the same Lobatto
    panels per segment, :func:`~armtraj._model.viscosity.panel_count` of the layout's K, and exact
    treatment of sign changes): the segments are the rows of
    the stacked kernel's compiled :func:`~armtraj._solvers.kernels._dense_loops.mean_abs_torque_rows`
    (each a quintic Hermite interpolant of its knots plus its Jacobi series, in its own normalized
    time), whose per-segment means, weighted by the segments' durations, make the movement's.
    """
    coeffs, states = layout.unpack(np.asarray(u, dtype=float))
    h = np.ascontiguousarray(layout.h, dtype=float)
    hw = hermite_weights(states[:-1], states[1:], h)  # (S, 6, 2)
    K1 = max(coeffs.shape[1], 1)  # the angle-jerk start has no Jacobi terms: zeros
    U = np.zeros((layout.n_seg, 2, K1))
    U[:, :, : coeffs.shape[1]] = coeffs.transpose(0, 2, 1)
    Hp, Qp, half = _panel_tables(K1 - 1)
    prob = layout.prob
    out = np.empty((layout.n_seg, 2))
    mean_abs_torque_rows(Hp, Qp, hw, h, U, torque_constants(prob.arm, prob.plane), half, out)
    return (out * h[:, None]).sum(0) / prob.T


def spline_start(prob: Problem) -> SpectralSolution:
    """The minimum angle-jerk spline through the knots: no Jacobi terms, C⁴ quintic pieces."""
    states = quintic_spline_states(prob.knots, prob.positions, prob.start_state, prob.end_state)
    layout = Layout(prob, 0)
    return SpectralSolution(layout.pack(None, states), layout, 0, True, "minimum angle-jerk spline")


class PiecewiseStage:
    """One problem's layout at one basis size, as a stage of :mod:`armtraj._solvers.core` (b = 1, U (1, N)).

    Its tables (:func:`_tables`, and the band order) are the layout's, built once; Newton's
    method is one compiled call (:meth:`newton`), which the core runs in place of its batched loop.
    """

    def __init__(self, layout: Layout):
        self.layout = layout
        self.K = layout.K
        self._tabs = _tables(layout)
        self._P = _params(layout)
        self._seg = np.empty(layout.n_seg)

    def sub(self, keep) -> "PiecewiseStage":
        return self  # one row: a subset is the row itself or nothing, and nothing is never evaluated

    def cost(self, U) -> np.ndarray:
        out = np.empty(len(U))
        for r, u in enumerate(np.ascontiguousarray(U, dtype=float).reshape(len(U), -1)):
            loops.segment_cost_loop(self._P, *self._tabs, u, self._seg)
            out[r] = self._seg.sum()
        return out

    def derivatives(self, U, hessian=True, gauss_newton=False):
        N = self.layout.N
        grad = np.empty(N)
        H = np.empty((N, N)) if hessian else np.empty((0, 0))
        mode = loops.GRADIENT if not hessian else loops.GAUSS_NEWTON if gauss_newton else loops.EXACT
        loops.derivatives(
            self._P, *self._tabs, np.ascontiguousarray(U, dtype=float).reshape(-1), mode, self._seg, grad, H
        )
        return np.array([self._seg.sum()]), grad[None], (H[None] if hessian else None)

    def newton(self, U, tol: float, max_iter: int, final_step: bool = True):
        """:func:`armtraj._solvers.core.newton` on the row in one compiled call
        (:func:`_piecewise_loops.newton`): the same iterations, stops, messages, histories
        and iterates as the core's batched loop :func:`~armtraj._solvers.core.newton_batched`,
        its reference (tests/test_piecewise_newton.py)."""
        U = np.array(U, dtype=float, order="C")
        u = U.reshape(-1)
        hist, res = np.empty(max(int(max_iter), 1)), np.empty(3, np.int64)
        perm, bw, ipos = _band_order(self.layout, len(u))
        loops.newton(self._P, *self._tabs, u, perm, ipos, bw, tol, max_iter, final_step, hist, res)
        its, code, nh = (int(v) for v in res)
        return (
            U,
            np.array([its]),
            np.array([code == loops.CONVERGED]),
            [_NEWTON_MESSAGES[code].format(max_iter=max_iter)],
            [hist[:nh].tolist()],
        )

    def spd_solve(self, H, g):
        step = spd_solve_banded(H[0], g[0], self.layout)
        if step is None:
            return np.zeros_like(g), np.zeros(1, bool)
        return step[None], np.ones(1, bool)

    def _band_solve(self, U, mode, g=None):
        """(cost, gradient (N,), step (N,), positive definite) with the Hessian of ``mode`` stored as
        its band (:func:`_piecewise_loops.derivative_loop`): the dense N x N matrix of
        :meth:`derivatives` is never made. ``g``: solve with this gradient (the Gauss–Newton step
        takes the exact call's), the Hessian with a ridge of 1e-14 of its mean diagonal."""
        u = np.ascontiguousarray(U, dtype=float).reshape(-1)
        N = len(u)
        perm, bw, ipos = _band_order(self.layout, N)
        grad, Hb, step = np.empty(N), np.empty((N, bw + 1)), np.empty(N)
        loops.derivatives(self._P, *self._tabs, u, mode, self._seg, grad, Hb, ipos)
        cost = self._seg.sum()
        if g is not None:
            loops.add_ridge(Hb, ipos)
            grad = g
        ok = loops.spd_solve_stored_band(Hb, grad, perm, bw, step)
        return cost, grad, step, ok

    def newton_step(self, U):
        """:func:`armtraj._solvers.core.newton_step` on the row with band storage (no dense Hessian):
        the same arithmetic, the same bits (tests/test_piecewise_newton.py)."""
        cost, grad, step, ok = self._band_solve(U, loops.EXACT)
        g, st = grad[None], step[None]
        good = ok & (np.einsum("bi,bi->b", g, st) < 0)
        failed = np.zeros(1, bool)
        if not good[0]:
            _, _, step2, ok2 = self._band_solve(U, loops.GAUSS_NEWTON, grad)
            st = step2[None]
            failed[0] = not ok2
        return np.array([cost]), g, st, failed

    def positive_definite(self, U):
        """(cost (1,), whether the exact Hessian is positive definite (1,)) at U, with band storage:
        what :func:`armtraj._solvers.core.minimum_check` needs of :meth:`derivatives` and :meth:`spd_solve`."""
        cost, _, _, ok = self._band_solve(U, loops.EXACT)
        return np.array([cost]), np.array([ok])


class PiecewiseKernel:
    """One problem through fixed knots, for :func:`armtraj._solvers.core.certify_cost`.

    ``lean``: the cost certificate's quadrature (K + 10 nodes per segment);
    ``start``: a :class:`SpectralSolution` of the same knots to warm-start
    from (else, through via points, the minimum angle-jerk spline; for one
    segment the angle-jerk base, zero coefficients).
    """

    n = 1

    def __init__(self, prob: Problem, lean: bool = True, start: SpectralSolution | None = None):
        self.prob = prob
        self.n_seg = prob.n_seg
        self.lean = lean
        self.B = np.asarray(prob.B, float)[None]
        # the spline is also the minimum check's feasible point (:meth:`feasible`): made once
        self._spline = spline_start(prob) if start is None and prob.n_seg > 1 else None
        self.start = self._spline if start is None else start
        self._caches: dict = {}

    def layout(self, K: int, B=None) -> Layout:
        prob = self.prob if B is None else self.prob.replace(B=np.asarray(B, float))
        lay = Layout(prob, K, self.lean)
        lay._cache = self._caches.setdefault(int(K), {})  # the affine maps do not depend on B
        return lay

    def initial(self, K: int, need_torque: bool = True):
        """(U (1, N) at K, mean |τ| (1, 2) of the start trajectory for the Gomi–Osu rule, or None)."""
        lay = self.layout(K)
        if self.start is None:
            base = SpectralSolution(np.zeros(Layout(self.prob, 0).N), Layout(self.prob, 0), 0, True, "")
            u = np.zeros(lay.N)
        else:
            base = self.start
            u = lay.repack(self.start.layout, self.start.u)
        G = mean_abs_torque(base.layout, base.u)[None] if need_torque else None
        return u[None], G

    def stage(self, idx, K: int, B) -> PiecewiseStage:
        return PiecewiseStage(self.layout(K, B[0]))

    def pad(self, U, K: int, K2: int) -> np.ndarray:
        return np.stack([self.layout(K2).repack(self.layout(K), u) for u in U])

    def mean_abs_torque(self, idx, U, K: int) -> np.ndarray:
        lay = self.layout(K)
        return np.stack([mean_abs_torque(lay, u) for u in U])

    def unknowns(self, idx, outcomes, K: int) -> np.ndarray:
        """U (1, N) of the finished row."""
        return np.stack([o.solution.u for o in outcomes])

    def feasible(self, idx, K: int) -> np.ndarray:
        """U of the minimum angle-jerk trajectory through the same knots (the quintic spline)."""
        lay = self.layout(K)
        if self.prob.n_seg == 1:
            return np.zeros((1, lay.N))
        base = self._spline if self._spline is not None else spline_start(self.prob)
        return lay.repack(base.layout, base.u)[None]

    def solution(self, row: int, u, K: int, B, solved_B):
        """(SpectralSolution, None, trajectory) of a finished row.

        The solution's layout carries the B it was solved with (its segment costs are those of
        the optimization); the trajectory the final B (at the Gomi–Osu fixed point they differ by
        at most ``viscosity_tol``)."""
        lay = self.layout(K, solved_B)
        return SpectralSolution(np.array(u, float), lay, 0, True, ""), None, lay.trajectory(u, B)
