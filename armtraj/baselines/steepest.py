r"""Steepest descent with a penalty on the boundary conditions (after Nakano et al. 1999).

Wada et al. (2001) describe this method only as "the steepest descent method
combined with a penalty method", stable but "unreliable about the
optimality of the obtained solution" (Nakano et al. used it to compute
"quasi-optimal" trajectories). What follows is a reconstruction; the choices
the papers do not state are marked *(choice)*.

Discretization *(choice)*
    The jerk :math:`\theta'''(t)` of each joint is piecewise linear on a uniform
    grid of ``n_grid`` intervals; its nodal values u (rad/s³, (n_grid + 1) × 2)
    are the unknowns. θ'', θ' and θ are its exact integrals from the start
    state (θ_s, 0, 0), so the start conditions hold by construction and
    θ is a C³ piecewise quartic. The end conditions θ(T) = θ_f, θ'(T) = 0,
    θ''(T) = 0 are six linear conditions :math:`A u = b` on the jerk.
Objective
    :math:`F(u) = C(u) + \tfrac{\mu}{2}\sum_j \lVert W (A u_j - b_j)\rVert^2`,
    with the cost :math:`C = \tfrac12\int\sum_i\dot\tau_i^2 dt` by 4-point
    Gauss–Legendre quadrature on each interval and W = diag(T², T, 1) for the
    acceleration, velocity and position rows (all in rad). The penalty weight
    is :math:`\mu = \text{penalty}\cdot C_{AJ}/\lVert\theta_f-\theta_s\rVert^2`
    *(choice: dimensionless, scaled by the cost* :math:`C_{AJ}` *of the
    angle-jerk start)*.
Gradient
    By the chain rule through the quadrature: the generated ``taudot_grad``
    gives :math:`\partial\dot\tau_i/\partial(\theta,\theta',\theta'',\theta''')`
    at every quadrature point; the derivatives of those with respect to u are a
    fixed linear map, applied as the exact integrals' running sums run
    backwards (its transpose; compiled, see :func:`_jerk_states_adjoint`). The
    descent direction is the gradient in the :math:`L^2` metric of the jerk
    (the nodal gradient divided by the lumped nodal weights), which does not
    change with the grid *(choice)*.
Step and stopping rule
    Steepest descent :math:`u \leftarrow u - \alpha\,g` with an Armijo
    backtracking line search (trial step twice the last accepted one, halved
    until :math:`F` decreases by at least :math:`10^{-4}\alpha\lVert g\rVert^2`).
    Stop when the relative decrease of F over the last ``window`` iterations,
    :math:`(F_{k-w} - F_k)/F_k`, is below ``tol`` (converged), or after
    ``max_iter`` iterations (status ``max-iter``).
Reported trajectory
    The penalty leaves the end conditions slightly violated; the returned
    trajectory is the last iterate projected onto :math:`A u = b` (the
    smallest :math:`L^2` change of the jerk that meets them exactly), so it
    is admissible and its cost, evaluated accurately, is an upper bound of
    the optimum. The penalty bias and the early stop make it slightly higher
    (Table 2 of Wada et al. 2001: 33.4619 against 33.4432).
"""

from __future__ import annotations

import time
from math import factorial

import numba
import numpy as np

from armtraj._model.dynamics import mass_matrix
from armtraj._errors import InputError
from armtraj._basis._generated import euler_poisson as gen
from armtraj._basis.jacobi import gauss_legendre
from armtraj.baselines._common import (
    BaselineResult,
    FunctionTrajectory,
    accurate_cost,
    angle_jerk_derivs,
    boundary_error,
    check_inputs,
    gauss_pieces,
    params,
)

__all__ = ["steepest_descent"]


def _trunc(t, a, m):
    """(t - a)_+^m / m!, shape (len(t), len(a))."""
    d = np.clip(t[:, None] - a[None, :], 0.0, None)
    return d**m / factorial(m) if m > 0 else (t[:, None] >= a[None, :]).astype(float)


def _jerk_maps(nodes, t):
    """P[n] (len(t), N+1): θ^(3-n)(t) per unit nodal jerk, for n = 0..3 (jerk, θ'', θ', θ), from zero start state.

    The jerk's hat functions are written with truncated powers (nodes uniform, spacing h):
    φ_0 = R0(0) - R1(0)/h + R1(t_1)/h, φ_k = (R1(t_{k-1}) - 2 R1(t_k) + R1(t_{k+1}))/h,
    φ_N = R1(t_{N-1})/h (on [0, T]); an n-fold integral from 0 raises every R_m to R_{m+n}.
    """
    h = nodes[1] - nodes[0]
    N = len(nodes) - 1
    out = []
    for n in range(4):
        R1 = _trunc(t, nodes, 1 + n)  # (m, N+1), column k: R_{1+n}(t_k)
        P = np.zeros((len(t), N + 1))
        P[:, 0] = _trunc(t, nodes[:1], n)[:, 0] - R1[:, 0] / h + R1[:, 1] / h
        if N > 1:
            P[:, 1:N] = (R1[:, 0 : N - 1] - 2 * R1[:, 1:N] + R1[:, 2 : N + 1]) / h
        P[:, N] = R1[:, N - 1] / h
        out.append(P)
    return out


def _local_maps(h: float, tau: np.ndarray) -> np.ndarray:
    r"""C (5, 4 len(tau)): θ, θ', θ'', θ''' at the local times ``tau`` (s) of an interval of length h,
    from the interval's start state and its two jerk values.

    Row r of C multiplies [θ_k, θ'_k, θ''_k, u_k, u_{k+1}]; column ``n * len(tau) + q`` gives
    :math:`\theta^{(n)}(t_k + \tau_q)`: with :math:`j(\tau) = u_k + (u_{k+1} - u_k)\tau/h`,
    :math:`\theta''(\tau) = \theta''_k + u_k(\tau - \tau^2/2h) + u_{k+1}\tau^2/2h`, and so on.
    """
    t2, t3, t4 = tau**2, tau**3, tau**4
    one, zero = np.ones_like(tau), np.zeros_like(tau)
    return np.concatenate(
        [
            np.stack([one, tau, t2 / 2, t3 / 6 - t4 / (24 * h), t4 / (24 * h)]),  # θ
            np.stack([zero, one, tau, t2 / 2 - t3 / (6 * h), t3 / (6 * h)]),  # θ'
            np.stack([zero, zero, one, tau - t2 / (2 * h), t2 / (2 * h)]),  # θ''
            np.stack([zero, zero, zero, one - tau / h, tau / h]),
        ],
        axis=1,
    )  # θ'''


# The jerk's integrals below are loops compiled by Numba: written with NumPy (cumulative sums on
# views) they took 76 and 113 µs a call, more than the dense products they replace; compiled, a
# few µs. They compile at their first call (about 2 s, once per installation: cache=True).


@numba.njit(cache=True, nogil=True)
def _jerk_states(u, h, C, ths, q):
    r"""q (4, 2, 1, 4N) in place: θ, θ', θ'', θ''' of both joints at the quadrature points, from the
    piecewise-linear jerk u (N+1, 2) (rad/s³) on intervals of length h (s), integrated exactly
    from (θs, 0, 0).

    Node to node, :math:`\theta''_{k+1} = \theta''_k + h(u_k + u_{k+1})/2`,
    :math:`\theta'_{k+1} = \theta'_k + h\theta''_k + h^2(2u_k + u_{k+1})/6`,
    :math:`\theta_{k+1} = \theta_k + h\theta'_k + h^2\theta''_k/2 + h^3(3u_k + u_{k+1})/24`;
    inside interval k, :func:`_local_maps` ``C`` (5, 4 n_q) applied to
    :math:`(\theta_k, \theta'_k, \theta''_k, u_k, u_{k+1})`.
    """
    N = u.shape[0] - 1
    nq = C.shape[1] // 4
    for j in range(2):
        th, v, a = 0.0, 0.0, 0.0
        for k in range(N):
            u0, u1 = u[k, j], u[k + 1, j]
            for n in range(4):
                for i in range(nq):
                    c = n * nq + i
                    x = C[0, c] * th + C[1, c] * v + C[2, c] * a + C[3, c] * u0 + C[4, c] * u1
                    q[n, j, 0, k * nq + i] = x + ths[j] if n == 0 else x
            th += h * v + (h * h / 2) * a + (h * h * h / 24) * (3 * u0 + u1)
            v += h * a + (h * h / 6) * (2 * u0 + u1)
            a += (h / 2) * (u0 + u1)


@numba.njit(cache=True, nogil=True)
def _jerk_states_adjoint(dx, h, C):
    """g (N+1, 2): the gradient with respect to the jerk u of a function whose gradient with respect
    to :func:`_jerk_states`' values is dx (8, 4N) (row 2n + j: the n-th derivative of joint j): that
    map's transpose. Backwards through the running sums: the step from node k to k + 1 reaches
    every later node, so its sensitivity is the sum of theirs, each counting what it passes on
    through the later steps."""
    N = dx.shape[1] // (C.shape[1] // 4)
    nq = C.shape[1] // 4
    g = np.zeros((N + 1, 2))
    G = np.empty(5)
    for j in range(2):
        s_th, s_v, s_a = 0.0, 0.0, 0.0  # the sensitivities of the states after node k, summed
        for k in range(N - 1, -1, -1):
            for r in range(5):
                s = 0.0
                for n in range(4):
                    for i in range(nq):
                        s += C[r, n * nq + i] * dx[2 * n + j, k * nq + i]
                G[r] = s
            g_v = G[1] + h * s_th
            g_a = G[2] + (h * h / 2) * s_th + h * s_v
            g[k, j] += G[3] + (3 * h * h * h / 24) * s_th + (2 * h * h / 6) * s_v + (h / 2) * s_a
            g[k + 1, j] += G[4] + (h * h * h / 24) * s_th + (h * h / 6) * s_v + (h / 2) * s_a
            s_th += G[0]
            s_v += g_v
            s_a += g_a
    return g


def steepest_descent(
    arm,
    plane,
    theta_start,
    theta_end,
    duration,
    B,
    *,
    n_grid: int = 50,
    penalty: float = 1e4,
    max_iter: int = 5000,
    tol: float = 1e-7,
    window: int = 20,
    metric: str = "penalty",
    samples: int = 101,
) -> BaselineResult:
    r"""Steepest descent with a quadratic penalty on the end conditions, on a piecewise-linear jerk.

    Parameters
    ----------
    arm, plane, theta_start, theta_end, duration, B
        As for :func:`newton_like` (rad, s, N·m·s/rad).
    n_grid : int
        Intervals of the uniform time grid of the jerk (>= 4).
    penalty : float
        Dimensionless penalty weight; μ = penalty · C_AJ / |θ_f − θ_s|² (N²·m²/s per rad²).
    max_iter : int
        Largest number of gradient steps.
    tol : float
        Stop when the penalized objective decreased by less than ``tol``
        (relative) over the last ``window`` steps.
    window : int
    samples : int
        Uniform samples in ``t``/``theta``.

    Returns
    -------
    BaselineResult
        ``method="steepest-descent"``; ``history`` is the relative decrease of
        the objective over the last ``window`` steps at each step (the stopping
        quantity; nan for the first ``window`` steps); ``cost_history`` the
        penalized objective F per step; ``info`` holds ``mu``,
        ``penalized_objective``, ``unprojected_cost``, ``bc_violation``
        (largest end-condition violation of the last iterate before the
        projection, rad after the W scaling) and ``projection_cost_change``.
    """
    t_start = time.perf_counter()
    arm, plane, ths, thf, T, B = check_inputs(arm, plane, theta_start, theta_end, duration, B)
    N = max(int(n_grid), 4)
    p = params(arm, plane, B)
    nodes = np.linspace(0.0, T, N + 1)
    h = T / N
    tq, wq = gauss_pieces(nodes, 4)
    x4, _ = gauss_legendre(4)
    Cq = _local_maps(h, h / 2 * (x4 + 1))  # the angles' derivatives at an interval's nodes
    PT = _jerk_maps(nodes, np.array([T]))
    A = np.concatenate([PT[1], PT[2], PT[3]])  # θ''(T), θ'(T), θ(T) per unit jerk, (3, N+1)
    Wrow = np.array([T**2, T, 1.0])
    Aw = A * Wrow[:, None]
    b = np.stack([np.zeros(2), np.zeros(2), thf - ths])  # (3, 2)
    bw = b * Wrow[:, None]
    lump = np.full(N + 1, T / N)
    lump[[0, -1]] /= 2

    # The generated loops called directly, on arrays laid out once: thousands of evaluations per
    # solve, where the general wrappers' argument handling cost more than the arithmetic
    m = len(tq)
    P13 = np.array([p], dtype=float)  # (1, 13)
    q = np.empty((4, 2, 1, m))  # θ..θ''' at the quadrature points
    td_out, G_out = np.empty((2, 1, m)), np.empty((16, 1, m))
    td, dtd = td_out[:, 0], G_out.reshape(2, 8, m)  # (2, m) and (2, 8, m) views

    def states(u):
        """q[n, joint, 0, point] (θ..θ''') at the quadrature points, in place (:func:`_jerk_states`;
        the dense maps of the jerk to every point were four products of (4N x N) matrices,
        memory-bound: 70 µs an evaluation)."""
        _jerk_states(u, h, Cq, ths, q)

    def cost_grad(u, need_grad=True):
        states(u)
        gen.taudot_loop(P13, q, td_out)
        C = 0.5 * float(np.sum(wq * np.sum(td**2, axis=0)))
        r = Aw @ u - bw  # (3, 2)
        F = C + 0.5 * mu * float(np.sum(r**2))
        if not need_grad:
            return F, C
        gen.taudot_grad_loop(P13, q, G_out)
        wt = wq * td  # (2, m)
        dx = np.einsum("im,ikm->km", wt, dtd)  # dC/dx_k at each point, (8, m)
        g = _jerk_states_adjoint(dx, h, Cq)  # the transpose of states()
        g += mu * Aw.T @ r
        return F, C, g

    mu = 0.0
    u = angle_jerk_derivs(ths, thf, T, nodes, 3)[3]  # the angle-jerk start (quintic's jerk)
    C_aj = cost_grad(u, need_grad=False)[1]
    dth = float(np.sum((thf - ths) ** 2))
    mu = float(penalty) * max(C_aj, 1e-12) / max(dth, 1e-12)

    if metric == "penalty":
        # G = m² L + μ A_wᵀA_w: the L² metric of the jerk scaled by the inertia (m² = tr(M(θs)²)/2), plus the
        # penalty's own (constant) Hessian, so that the penalty directions are not stiff
        Mm = mass_matrix(arm, ths)
        m2 = float(np.trace(Mm @ Mm)) / 2
        G = m2 * np.diag(lump) + mu * Aw.T @ Aw
        import scipy.linalg as sla  # here: every command line start imports this module

        cho, lower = sla.cho_factor(G)
        potrs = sla.get_lapack_funcs("potrs", (cho,))

        def direction(g):
            # LAPACK's solve with the factor, as cho_solve calls it, without its checks of the
            # inputs (100 µs of each of thousands of steps)
            x, info = potrs(cho, g, lower=lower)
            if info != 0:
                raise ValueError(f"steepest_descent: potrs returned info = {info}")
            return x

        alpha = 1.0
    elif metric == "l2":

        def direction(g):
            return g / lump[:, None]

        alpha = 1.0 / (mu * float(np.sum(Aw**2 / lump)))  # a first step that cannot overshoot the penalty
    else:
        raise InputError(f"metric: expected 'penalty' or 'l2', got {metric!r}")

    F, C, g = cost_grad(u)
    Fs, hist = [F], [float("nan")]
    status, message, it = "max-iter", "", 0
    with np.errstate(all="ignore"):
        for it in range(1, int(max_iter) + 1):
            d = direction(g)
            slope = float(np.sum(g * d))
            a = 2.0 * alpha
            while True:
                u_new = u - a * d
                F_new, C_new = cost_grad(u_new, need_grad=False)
                if np.isfinite(F_new) and F_new <= F - 1e-4 * a * slope:
                    break
                a *= 0.5
                if a < 1e-30 * alpha:
                    break
            if not (np.isfinite(F_new) and F_new <= F):
                status, message = "line-search-failed", f"no descent along the gradient at step {it}"
                break
            alpha = a
            u = u_new
            F, C, g = cost_grad(u)
            Fs.append(F)
            rel = (Fs[-1 - window] - F) / abs(F) if len(Fs) > window else float("nan")
            hist.append(rel)
            if not np.isfinite(F):
                status, message = "diverged", f"objective not finite at step {it}"
                break
            if rel < tol:
                status = "converged"
                message = (
                    f"relative decrease {rel:.3g} of the penalized objective over {window} steps "
                    f"< tol {tol:.3g} after {it} steps"
                )
                break
    if status == "max-iter":
        message = f"stopping rule not met in {max_iter} steps (last relative decrease {hist[-1]:.3g})"

    viol = float(np.max(np.abs(Aw @ u - bw)))
    F_last, C_last = cost_grad(u, need_grad=False)
    # projection onto the end conditions, smallest L2 change of the jerk
    Linv = 1.0 / lump
    K = (A * Linv) @ A.T
    u_proj = u - (Linv[:, None] * A.T) @ np.linalg.solve(K, A @ u - b)
    traj = _trajectory(arm, plane, T, B, nodes, u_proj, ths)
    cost = accurate_cost(traj, B)
    tt = traj.sample_times(samples)
    info = dict(
        n_grid=N,
        penalty=float(penalty),
        mu=mu,
        tol=tol,
        window=int(window),
        max_iter=int(max_iter),
        penalized_objective=F_last,
        unprojected_cost=C_last,
        bc_violation=viol,
        projection_cost_change=cost - C_last,
    )
    return BaselineResult(
        method="steepest-descent",
        converged=status == "converged",
        status=status,
        message=message,
        iterations=it,
        cost=cost,
        t=tt,
        theta=traj.theta(tt),
        trajectory=traj,
        arm=arm,
        plane=plane,
        duration=T,
        viscosity=B,
        solve_time_s=time.perf_counter() - t_start,
        history=hist,
        history_label=f"relative decrease of the penalized objective over the last {window} steps",
        cost_history=Fs,
        boundary_error=boundary_error(traj, ths, thf),
        info=info,
    )


def _trajectory(arm, plane, T, B, nodes, u, ths) -> FunctionTrajectory:
    """θ..θ''' of the piecewise-linear jerk u (N+1, 2) integrated exactly from (θs, 0, 0)."""

    def derivs(t, order):
        P = _jerk_maps(nodes, np.asarray(t, float))
        q = np.stack([P[3] @ u, P[2] @ u, P[1] @ u, P[0] @ u])[: order + 1]
        q[0] += ths
        return q

    return FunctionTrajectory(arm, plane, T, derivs, 3, breakpoints=nodes, viscosity=B)
