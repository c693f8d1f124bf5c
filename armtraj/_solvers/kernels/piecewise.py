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
the Newton systems. :class:`PiecewiseStage` and :class:`PiecewiseKernel` are
this kernel's side of the interface of :mod:`armtraj._solvers.core`.
"""

from __future__ import annotations

import numpy as np

from armtraj._basis._generated import euler_poisson as gen
from armtraj._basis.jacobi import basis, gauss_legendre, hermite_basis
from armtraj._basis.splines import quintic_spline_states
from armtraj._model.viscosity import mean_abs_torque
from armtraj._solvers.problem import Layout, Problem, SpectralSolution

__all__ = ["PiecewiseStage", "PiecewiseKernel", "segment_costs", "duration_gradient", "spline_start",
           "segment_states", "all_states", "spd_solve_banded", "cost_grad_hess"]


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
    x = np.concatenate(xs, axis=0)                                    # (n_seg * m, 2(order+1))
    return x.T.reshape(order + 1, 2, -1)


def _gauss(layout: Layout):
    x, w = gauss_legendre(layout.n_quad)
    return (x + 1) / 2, w / 2


def cost_grad_hess(layout: Layout, u, need_hess=True):
    prob = layout.prob
    s, w = _gauss(layout)
    m = len(s)
    q = all_states(layout, s, u, 3, "gauss")
    td = gen.taudot(prob.params, q)                                  # (2, n_seg * nq)
    wq = (layout.h[:, None] * w[None, :]).ravel()
    cost = 0.5 * float(np.sum(wq * np.sum(td**2, axis=0)))
    if not need_hess:
        return cost, None, None, None
    grad = np.zeros(layout.N)
    Hgn = np.zeros((layout.N, layout.N))
    H2 = np.zeros((layout.N, layout.N))
    G_all = np.moveaxis(gen.taudot_grad(prob.params, q), -1, 0)      # (n_seg*nq, 2, 8): d taudot_i / d x
    Hs_all = np.moveaxis(gen.taudot_hess(prob.params, q), -1, 0)     # (n_seg*nq, 2, 8, 8)
    # second-order weight per point: sum_i w taudot_i d2 taudot_i / dx2
    W_all = np.einsum("q,qi,qixy->qxy", wq, td.T, Hs_all)
    for j in range(layout.n_seg):
        sl = slice(j * m, (j + 1) * m)
        X = layout.cached_affine(j, "gauss", s, 3)[1]
        idx = layout.index(j)
        R = G_all[sl] @ X                                            # (nq, 2, n_local): d taudot_i / d u
        grad[idx] += np.einsum("q,qi,qia->a", wq[sl], td[:, sl].T, R)
        Rf = (R * np.sqrt(wq[sl])[:, None, None]).reshape(-1, R.shape[-1])
        ix = np.ix_(idx, idx)
        Hgn[ix] += Rf.T @ Rf
        H2[ix] += X.reshape(-1, X.shape[-1]).T @ (W_all[sl] @ X).reshape(-1, X.shape[-1])
    return cost, grad, Hgn, Hgn + H2


def segment_costs(layout: Layout, u) -> np.ndarray:
    """Cost ½∫Σ(dτᵢ/dt)² of each segment (N²·m²/s), by the solver's quadrature."""
    s, w = _gauss(layout)
    td = gen.taudot(layout.prob.params, all_states(layout, s, u, 3, "gauss"))
    per_point = np.sum(td**2, axis=0).reshape(layout.n_seg, -1)
    return 0.5 * layout.h * (per_point @ w)


def duration_gradient(layout: Layout, u) -> np.ndarray:
    r"""∂C/∂h_j of the total cost with respect to each segment duration, at fixed u (N²·m²/s²).

    At an optimum u*(h) this is, by the envelope theorem, the derivative of
    the optimal cost :math:`dC^*/dh_j`: the unknowns (Jacobi coefficients,
    knot velocities and accelerations) are free whatever h, and the knot
    positions do not depend on h. With :math:`C_j = \tfrac{h}{2}\sum_q w_q
    |\dot\tau(x(s_q; h))|^2` and :math:`x_n = \sum_m h^{m-n} A_m` (m = 0:
    positions and Jacobi terms, m = 1: knot velocities, m = 2: knot
    accelerations), :math:`\partial x_n/\partial h = \sum_m (m-n) h^{m-n-1} A_m`.

    It needs the parts :math:`A_m` of the series separately, so it evaluates them here
    rather than through :func:`armtraj._basis.jacobi.series_derivatives` (which sums them);
    the via-time optimization follows this gradient to a tolerance of 1e-14, so its rounding is
    part of the answers and kept as it was.
    """
    prob = layout.prob
    s, w = _gauss(layout)
    g = np.zeros(layout.n_seg)
    Q = basis(s, layout.K, 3)
    Hb = hermite_basis(s, 3)
    coeffs, states = layout.unpack(u)
    n = np.arange(4.0)
    for j in range(layout.n_seg):
        h = layout.h[j]
        a, b = states[j], states[j + 1]
        A = [Hb[..., 0:1] * a[0] + Hb[..., 3:4] * b[0] + Q @ coeffs[j],   # (4, m, 2)
             Hb[..., 1:2] * a[1] + Hb[..., 4:5] * b[1],
             Hb[..., 2:3] * a[2] + Hb[..., 5:6] * b[2]]
        x = sum(A[m] * (h ** (m - n))[:, None, None] for m in range(3))
        dx = sum(A[m] * ((m - n) * h ** (m - n - 1.0))[:, None, None] for m in range(3))
        q = np.moveaxis(x, 1, 2)                                     # (4, 2, m)
        td = gen.taudot(prob.params, q)
        G = gen.taudot_grad(prob.params, q).reshape(2, 4, 2, -1)     # [i, n, j, q]
        dtd = np.einsum("injq,nqj->iq", G, dx)
        g[j] = 0.5 * np.sum(w * np.sum(td**2, axis=0)) + h * np.sum(w * np.sum(td * dtd, axis=0))
    return g


def spd_solve_banded(H, g, layout: Layout | None = None, knot_rows: bool = False):
    """Solve H x = -g for symmetric positive definite H (diagonally scaled); None if not SPD.

    Through via points H couples each segment only with its two knots: ordered
    segment by segment (knot j, coefficients j, knot j + 1, ...) it is banded,
    and a banded Cholesky factorization replaces the dense one. ``knot_rows``:
    H also holds the knot conditions, which couple neighbouring segments (a
    band twice as wide).
    """
    import scipy.linalg as sla   # only through via points: it adds 0.2 s to `import armtraj`

    d = np.sqrt(np.maximum(np.diag(H), 1e-300))
    Hs = H / d[:, None] / d[None, :]
    rhs = g / d
    try:
        if layout is not None and layout.n_seg > 2:
            perm, bw = layout.band_order()
            if knot_rows:
                bw = 2 * layout.nc + 11
            A = Hs[np.ix_(perm, perm)]
            ab = np.zeros((bw + 1, len(perm)))
            for k in range(bw + 1):
                ab[bw - k, k:] = np.diagonal(A, k)
            cb = sla.cholesky_banded(ab, check_finite=False)
            x = np.empty_like(rhs)
            x[perm] = sla.cho_solve_banded((cb, False), rhs[perm], check_finite=False)
            return -x / d
        c = sla.cho_factor(Hs, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    return -sla.cho_solve(c, rhs, check_finite=False) / d


def spline_start(prob: Problem) -> SpectralSolution:
    """The minimum angle-jerk spline through the knots: no Jacobi terms, C⁴ quintic pieces."""
    states = quintic_spline_states(prob.knots, prob.positions, prob.start_state, prob.end_state)
    layout = Layout(prob, 0)
    return SpectralSolution(layout.pack(None, states), layout, 0, True, "minimum angle-jerk spline")


class PiecewiseStage:
    """One problem's layout at one basis size, as a stage of :mod:`armtraj._solvers.core` (b = 1, U (1, N))."""

    def __init__(self, layout: Layout):
        self.layout = layout
        self.K = layout.K

    def sub(self, keep) -> "PiecewiseStage":
        return self      # one row: a subset is the row itself or nothing, and nothing is never evaluated

    def cost(self, U) -> np.ndarray:
        return np.array([cost_grad_hess(self.layout, u, need_hess=False)[0] for u in U.reshape(len(U), -1)])

    def derivatives(self, U, hessian=True, gauss_newton=False):
        cost, grad, Hgn, H = cost_grad_hess(self.layout, U.reshape(-1))
        return np.array([cost]), grad[None], (Hgn if gauss_newton else H)[None]

    def spd_solve(self, H, g):
        step = spd_solve_banded(H[0], g[0], self.layout)
        if step is None:
            return np.zeros_like(g), np.zeros(1, bool)
        return step[None], np.ones(1, bool)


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
        if start is None and prob.n_seg > 1:
            start = spline_start(prob)
        self.start = start
        self._caches: dict = {}

    def layout(self, K: int, B=None) -> Layout:
        prob = self.prob if B is None else self.prob.replace(B=np.asarray(B, float))
        lay = Layout(prob, K, self.lean)
        lay._cache = self._caches.setdefault(int(K), {})   # the affine maps do not depend on B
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
        G = mean_abs_torque(base.layout.trajectory(base.u))[None] if need_torque else None
        return u[None], G

    def stage(self, idx, K: int, B) -> PiecewiseStage:
        return PiecewiseStage(self.layout(K, B[0]))

    def pad(self, U, K: int, K2: int) -> np.ndarray:
        return np.stack([self.layout(K2).repack(self.layout(K), u) for u in U])

    def mean_abs_torque(self, idx, U, K: int) -> np.ndarray:
        lay = self.layout(K)
        return np.stack([mean_abs_torque(lay.trajectory(u)) for u in U])

    def unknowns(self, idx, outcomes, K: int) -> np.ndarray:
        """U (1, N) of the finished row."""
        return np.stack([o.solution.u for o in outcomes])

    def feasible(self, idx, K: int) -> np.ndarray:
        """U of the minimum angle-jerk trajectory through the same knots (the quintic spline)."""
        lay = self.layout(K)
        if self.prob.n_seg == 1:
            return np.zeros((1, lay.N))
        base = spline_start(self.prob)
        return lay.repack(base.layout, base.u)[None]

    def solution(self, row: int, u, K: int, B, solved_B):
        """(SpectralSolution, None, trajectory) of a finished row.

        The solution's layout carries the B it was solved with (its segment costs are those of
        the optimization); the trajectory the final B (at the Gomi–Osu fixed point they differ by
        at most ``viscosity_tol``)."""
        lay = self.layout(K, solved_B)
        return SpectralSolution(np.array(u, float), lay, 0, True, ""), None, lay.trajectory(u, B)
