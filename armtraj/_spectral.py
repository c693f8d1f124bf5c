r"""Euler–Poisson solver for the torque-change criteria (Wada et al. 2001).

The unknowns are the coefficients :math:`a_{ik}` of the Jacobi series of
Eq. (15) (see :class:`armtraj._trajectory.SpectralTrajectory`); the boundary
conditions hold exactly for any coefficients. Three methods reach the same
optimum:

``galerkin`` (default)
    Newton's method on the cost discretized by Gauss–Legendre quadrature,
    :math:`C(a) \approx \tfrac{T}{2}\sum_q w_q \sum_i \dot\tau_i(s_q; a)^2`.
    Its optimality conditions :math:`\partial C/\partial a = 0` are the
    Galerkin (weak) form of the Euler–Poisson equations in this basis. The
    Hessian is exact (gradient and Hessian of :math:`\dot\tau` with respect to
    :math:`(\theta,\dot\theta,\ddot\theta,\dddot\theta)` come from the generated
    code); where it is not positive definite the Gauss–Newton matrix is used
    instead, and a backtracking line search on the cost makes every step a
    descent step.
``wada2001``
    The paper's iteration (Eqs. 16–20): collocate at M+1 equally spaced points
    of normalized time, ends included; :math:`E` is affine in
    :math:`(\theta^{(4)}, \theta^{(5)}, \theta^{(6)})`,
    :math:`E = A_4\theta^{(4)} + A_5\theta^{(5)} + A_6\theta^{(6)} + R`, with
    :math:`A_n` and :math:`R` depending on derivatives up to the third. With
    those frozen at the current iterate and the basis substituted, the affine
    part forms :math:`H` and the rest :math:`J`; then
    :math:`a^{d+1} = -H(a^d)^{\#} J(a^d)`.
``newton``
    Gauss–Newton (quadratically convergent for a zero residual) on the same
    collocated equations :math:`E(t_m; a) = 0` with their full Jacobian.

The certificate is the Euler–Poisson residual of Eq. (21),
:math:`|E|_{max} = \max_m \sum_i |E_i(t_m)|` on a uniform grid of at least 201
points of physical time, ends included, and its scale-free version
:math:`|E|_{max} / \max_m \sum_i\sum_{n=0}^{3} |E_i^{[n]}(t_m)|`, where the
:math:`E_i^{[n]} = D^n\,\partial F/\partial\theta_i^{(n)}` are the four terms
whose alternating sum is :math:`E_i` (Eq. 11). It is the fraction of the
size of the terms that fails to cancel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ._generated import euler_poisson as gen
from ._jacobi import angle_jerk_profile, basis, gauss_legendre
from ._kinematics import GRAVITY

__all__ = ["Problem", "SpectralSolution", "solve_fixed_B", "ep_residual"]

METHODS = ("galerkin", "wada2001", "newton")


@dataclass(frozen=True)
class Problem:
    """A point-to-point torque-change problem with a constant viscosity B.

    Attributes: arm, plane, T (s), theta_start/theta_end (rad, shape (2,)),
    B (2, 2) N·m·s/rad.
    """

    arm: object
    plane: str
    T: float
    theta_start: np.ndarray
    theta_end: np.ndarray
    B: np.ndarray

    @property
    def params(self) -> tuple:
        a = self.arm
        B = self.B
        return (a.M1, a.M2, a.L1, a.L2, a.S1, a.S2, a.I1, a.I2,
                B[0, 0], B[0, 1], B[1, 0], B[1, 1], GRAVITY[self.plane])


@dataclass
class SpectralSolution:
    coeffs: np.ndarray                # (K+1, 2)
    iterations: int
    converged: bool                   # the inner iteration met its tolerance
    message: str
    history: list = field(default_factory=list)   # |E|max (wada2001/newton) or cost (galerkin) per iteration


def _states(prob: Problem, s: np.ndarray, coeffs: np.ndarray, order: int, Phi=None) -> np.ndarray:
    """q[n, j, m]: n-th physical time derivative of joint j at normalized times s."""
    T = prob.T
    sig = angle_jerk_profile(s, order)                               # (order+1, m)
    d = prob.theta_end - prob.theta_start
    q = sig[:, None, :] * d[None, :, None]
    q[0] += prob.theta_start[:, None]
    if Phi is None:
        Phi = basis(s, coeffs.shape[0] - 1, order)                   # (order+1, m, K+1)
    q += np.einsum("nmk,kj->njm", Phi[: order + 1], coeffs)
    return q * (T ** -np.arange(order + 1))[:, None, None]


def ep_residual(prob: Problem, coeffs: np.ndarray, n_grid: int = 201):
    """(|E|max, relative |E|max, E of shape (n_grid, 2)) on a uniform grid, ends included."""
    s = np.linspace(0.0, 1.0, max(int(n_grid), 201))
    q = _states(prob, s, coeffs, 6)
    terms = gen.ep_terms(prob.params, q)                             # (2, 4, m)
    E = terms[:, 0] - terms[:, 1] + terms[:, 2] - terms[:, 3]        # (2, m)
    emax = float(np.max(np.sum(np.abs(E), axis=0)))
    scale = float(np.max(np.sum(np.abs(terms), axis=(0, 1))))
    return emax, emax / scale if scale > 0 else 0.0, E.T


# ----------------------------------------------------------------------------------------
# galerkin: Newton on the quadrature-discretized cost

def _gauss(K: int):
    nq = 2 * K + 32
    x, w = gauss_legendre(nq)
    return (x + 1) / 2, w / 2


def _expanded(P: np.ndarray) -> np.ndarray:
    r"""Map from the unknowns to the per-point variables, shape (m, 2 * n_orders, 2 (K+1)).

    ``out[q, 2n + j, j (K+1) + k] = P[n, q, k]``: the n-th derivative of joint
    j at point q depends on joint j's coefficients only. Dense (with zeros) so
    that every contraction below is a batched matrix product.
    """
    n_ord, m, Kp1 = P.shape
    out = np.zeros((m, n_ord, 2, 2, Kp1))
    for j in range(2):
        out[:, :, j, j, :] = np.moveaxis(P, 0, 1)
    return out.reshape(m, 2 * n_ord, 2 * Kp1)


def _cost_grad_hess(prob, coeffs, s, w, Phi, X=None, need_hess=True):
    T = prob.T
    q = _states(prob, s, coeffs, 3, Phi)
    td = gen.taudot(prob.params, q)                                  # (2, nq)
    wq = T * w
    cost = 0.5 * float(np.sum(wq * np.sum(td**2, axis=0)))
    if not need_hess:
        return cost, None, None, None
    G = np.moveaxis(gen.taudot_grad(prob.params, q), -1, 0)          # (nq, 2, 8): d taudot_i / d x
    Hs = np.moveaxis(gen.taudot_hess(prob.params, q), -1, 0)         # (nq, 2, 8, 8)
    R = G @ X                                                        # (nq, 2, N): d taudot_i / d a
    grad = np.einsum("q,qi,qia->a", wq, td.T, R)
    Rw = R * np.sqrt(wq)[:, None, None]
    Rf = Rw.reshape(-1, R.shape[-1])
    Hgn = Rf.T @ Rf
    W = np.einsum("q,qi,qixy->qxy", wq, td.T, Hs)                    # second-order weight per point
    H2 = X.reshape(-1, X.shape[-1]).T @ (W @ X).reshape(-1, X.shape[-1])
    return cost, grad, Hgn, Hgn + H2


def _spd_solve(H, g):
    d = np.sqrt(np.maximum(np.diag(H), 1e-300))
    Hs = H / d[:, None] / d[None, :]
    try:
        c = sla.cho_factor(Hs, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    return -sla.cho_solve(c, g / d, check_finite=False) / d


def _galerkin(prob, coeffs, tol, max_iter):
    K = coeffs.shape[0] - 1
    s, w = _gauss(K)
    Phi = basis(s, K, 3)
    X = _expanded(Phi * (prob.T ** -np.arange(4))[:, None, None])
    hist = []
    cost, grad, Hgn, H = _cost_grad_hess(prob, coeffs, s, w, Phi, X)
    a = coeffs.ravel(order="F").copy()        # unknowns ordered (joint, k)
    for it in range(1, max_iter + 1):
        step = _spd_solve(H, grad)
        if step is None or grad @ step >= 0:
            step = _spd_solve(Hgn + 1e-14 * np.trace(Hgn) / len(a) * np.eye(len(a)), grad)
        decrement = -float(grad @ step)
        if decrement <= tol * max(cost, 1e-300):
            hist.append(cost)
            return SpectralSolution(a.reshape(-1, 2, order="F"), it - 1, True,
                                    "Newton decrement below tolerance", hist)
        lam = 1.0
        while True:
            trial = a + lam * step
            c_new = _cost_grad_hess(prob, trial.reshape(-1, 2, order="F"), s, w, Phi, X, need_hess=False)[0]
            if c_new <= cost - 1e-4 * lam * decrement or lam < 1e-10:
                break
            lam *= 0.5
        if lam < 1e-10:
            return SpectralSolution(a.reshape(-1, 2, order="F"), it, False,
                                    "line search failed: no descent along the Newton direction", hist)
        a = trial
        cost, grad, Hgn, H = _cost_grad_hess(prob, a.reshape(-1, 2, order="F"), s, w, Phi, X)
        hist.append(cost)
    return SpectralSolution(a.reshape(-1, 2, order="F"), max_iter, False,
                            f"no convergence in {max_iter} Newton iterations", hist)


# ----------------------------------------------------------------------------------------
# collocation methods: wada2001 (the paper's iteration) and newton

def _uniform(M: int):
    return np.linspace(0.0, 1.0, M + 1)


def _wada2001(prob, coeffs, tol, max_iter, M, rcond=None):
    K = coeffs.shape[0] - 1
    s = _uniform(M)
    T = prob.T
    Phi = basis(s, K, 6) * (T ** -np.arange(7))[:, None, None]       # (7, M+1, K+1)
    sig = angle_jerk_profile(s, 6) * (T ** -np.arange(7))[:, None]
    d = prob.theta_end - prob.theta_start
    hist = []
    a = coeffs.copy()
    prev_e = np.inf
    for it in range(1, max_iter + 1):
        q = _states(prob, s, a, 3)
        aff = gen.ep_affine(prob.params, q)                          # (14, m)
        A = aff[:12].reshape(3, 2, 2, -1)                            # [n-4, i, j, m]
        R = aff[12:]                                                 # (2, m)
        # H[(i,m), (j,k)] = sum_n A_n[i,j,m] Phi_n[m,k];  J = R + sum_n A_n theta_AJ^(n)
        H = np.einsum("nijm,nmk->imjk", A, Phi[4:7]).reshape(2 * (M + 1), 2 * (K + 1))
        J = R + np.einsum("nijm,nm,j->im", A, sig[4:7], d)
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(J))):
            return SpectralSolution(a, it, False, "the iteration diverged", hist)
        e = float(np.max(np.sum(np.abs((H @ a.T.ravel()).reshape(2, -1) + J), axis=0)))
        hist.append(e)  # |E|max at the collocation points for the current iterate
        # Column scaling: the basis derivatives of order 4-6 span many orders of
        # magnitude across k, and an unscaled pseudo-inverse discards the large-k columns.
        col = np.linalg.norm(H, axis=0)
        col[col == 0] = 1.0
        a_new = -(np.linalg.lstsq(H / col, J.ravel(), rcond=rcond)[0] / col).reshape(2, K + 1).T
        change = np.max(np.abs(a_new - a))
        a = a_new
        if change <= tol * max(1.0, np.max(np.abs(a))):
            return SpectralSolution(a, it, True, "coefficients converged", hist)
        if not np.all(np.isfinite(a)) or (it > 20 and e > 1e6 * prev_e):
            return SpectralSolution(a, it, False, "the iteration diverged", hist)
        prev_e = min(prev_e, e)
    return SpectralSolution(a, max_iter, False, f"no convergence in {max_iter} iterations", hist)


def _newton_colloc(prob, coeffs, tol, max_iter, M):
    K = coeffs.shape[0] - 1
    s = _uniform(M)
    T = prob.T
    Phi = basis(s, K, 6)
    X = _expanded(Phi * (T ** -np.arange(7))[:, None, None])         # (m, 14, N)
    hist = []
    a = coeffs.copy()

    def resid(a):
        q = _states(prob, s, a, 6, Phi)
        t = gen.ep_terms(prob.params, q)
        return (t[:, 0] - t[:, 1] + t[:, 2] - t[:, 3]).ravel(), q

    r, q = resid(a)
    for it in range(1, max_iter + 1):
        dE = gen.ep_jac(prob.params, q)                              # (7, i, j, m)
        dEx = np.moveaxis(dE, (0, 1, 2, 3), (2, 1, 3, 0)).reshape(M + 1, 2, 14)  # [m, i, 2n + j]
        Jm = np.swapaxes(dEx @ X, 0, 1).reshape(2 * (M + 1), 2 * (K + 1))
        if not (np.all(np.isfinite(Jm)) and np.all(np.isfinite(r))):
            return SpectralSolution(a, it, False, "the iteration diverged", hist)
        col = np.linalg.norm(Jm, axis=0)
        col[col == 0] = 1.0
        step = -np.linalg.lstsq(Jm / col, r, rcond=None)[0] / col
        if np.max(np.abs(step)) <= tol * max(1.0, np.max(np.abs(a))):
            # At the least-squares solution the step is rounding noise; a line
            # search on it would only halve its way down to failure.
            a = a + step.reshape(2, K + 1).T
            r, q = resid(a)
            hist.append(float(np.max(np.sum(np.abs(r.reshape(2, -1)), axis=0))))
            return SpectralSolution(a, it, True, "coefficients converged", hist)
        f0 = float(r @ r)
        lam = 1.0
        while True:
            trial = a + lam * step.reshape(2, K + 1).T
            r_new, q_new = resid(trial)
            f1 = float(r_new @ r_new)
            if np.isfinite(f1) and (f1 <= (1 - 1e-4 * lam) * f0 or lam < 1e-8):
                break
            lam *= 0.5
        change = lam * np.max(np.abs(step))
        a, r, q = trial, r_new, q_new
        hist.append(float(np.max(np.sum(np.abs(r.reshape(2, -1)), axis=0))))
        if not np.all(np.isfinite(a)):
            return SpectralSolution(a, it, False, "the iteration diverged", hist)
        if change <= tol * max(1.0, np.max(np.abs(a))):
            return SpectralSolution(a, it, True, "coefficients converged", hist)
        if lam < 1e-8:
            return SpectralSolution(a, it, False, "line search failed", hist)
    return SpectralSolution(a, max_iter, False, f"no convergence in {max_iter} iterations", hist)


@dataclass(frozen=True)
class SolverOptions:
    """Settings of the Euler–Poisson solver, kept apart from the problem.

    Attributes
    ----------
    method : {"galerkin", "wada2001", "newton"}
        See the module documentation; all reach the same optimum.
    basis_size : int or "auto"
        K, the highest Jacobi index (K + 1 functions per joint). ``"auto"``
        raises K through ``auto_sizes`` until the certificate meets ``ep_tol``.
    ep_tol : float
        Required relative Euler–Poisson residual ``ep_residual_rel``.
    tol : float
        Inner tolerance: relative Newton decrement (galerkin) or relative
        coefficient change (wada2001, newton).
    max_iter : int
        Iteration limit of the inner method at one K.
    collocation_points : int or None
        M (M + 1 equally spaced points) of the collocation methods;
        default ``4 (K + 1)``.
    viscosity_tol : float
        Gomi–Osu fixed point: stop when B changes by less than this (N·m·s/rad).
    viscosity_max_iter : int
        Gomi–Osu fixed point iteration limit.
    """

    method: str = "galerkin"
    basis_size: int | str = "auto"
    ep_tol: float = 1e-6
    tol: float = 1e-12
    max_iter: int = 200
    collocation_points: int | None = None
    viscosity_tol: float = 1e-12
    viscosity_max_iter: int = 50
    auto_sizes: tuple = (24, 32, 40, 48, 56, 64, 80, 96, 128, 160)


def _pad(coeffs, K):
    c = np.zeros((K + 1, 2))
    if coeffs is not None and len(coeffs):
        n = min(K + 1, coeffs.shape[0])
        c[:n] = coeffs[:n]
    return c


def solve_fixed_B(prob: Problem, K: int, method: str = "galerkin", coeffs0=None,
                  tol: float = 1e-12, max_iter: int = 200, collocation_points: int | None = None,
                  polish: bool = True) -> SpectralSolution:
    """Run one method at one basis size K on a constant-B problem.

    ``coeffs0`` (shape (K0+1, 2)) warm-starts; it is truncated or zero-padded
    to K + 1. For ``galerkin`` with ``polish`` the Galerkin optimum is
    followed by a few collocation Newton steps, so that the Euler–Poisson
    equations hold pointwise (the Galerkin residual is weakest at the ends,
    where every basis function vanishes to third order).
    """
    # A diverging iterate overflows on its way out; that is detected (non-finite
    # coefficients or residuals end the iteration) and reported, not printed.
    with np.errstate(over="ignore", invalid="ignore"):
        return _solve_fixed_B(prob, K, method, _pad(coeffs0, K), tol, max_iter, collocation_points, polish)


def _solve_fixed_B(prob, K, method, c, tol, max_iter, collocation_points, polish):
    M = collocation_points if collocation_points is not None else 4 * (K + 1)
    if method == "galerkin":
        g = _galerkin(prob, c, tol, max_iter)
        if not (g.converged and polish):
            return g
        p = _newton_colloc(prob, g.coeffs, 1e-10, 10, M)
        if not p.converged:
            # Keep the Galerkin optimum (its cost is right); the certificate then tells.
            return SpectralSolution(g.coeffs, g.iterations + p.iterations, True,
                                    f"{g.message}; collocation polish failed ({p.message}), Galerkin solution kept",
                                    g.history + p.history)
        return SpectralSolution(p.coeffs, g.iterations + p.iterations, p.converged,
                                f"{g.message}; collocation polish: {p.message}", g.history + p.history)
    if method == "wada2001":
        return _wada2001(prob, c, tol, max_iter, M)
    if method == "newton":
        return _newton_colloc(prob, c, tol, max_iter, M)
    raise ValueError(f"unknown method {method!r}")


@dataclass
class Outcome:
    """Everything a torque-change solve found (see :func:`solve_point_to_point`)."""

    coeffs: np.ndarray
    K: int
    B: np.ndarray
    iterations: int
    history: list
    inner_converged: bool
    message: str
    ep_max: float
    ep_rel: float
    viscosity_iterations: int
    viscosity_converged: bool
    viscosity_change: float


def _tail(coeffs) -> float:
    """Size of the last three coefficients relative to the largest (basis resolution)."""
    big = np.max(np.abs(coeffs))
    return float(np.max(np.abs(coeffs[-3:])) / big) if big > 0 else 0.0


def solve_point_to_point(arm, plane, T, theta_start, theta_end, B, gomi_osu_rule: bool,
                         opts: SolverOptions) -> Outcome:
    r"""Minimum (commanded) torque change between two postures, rest to rest.

    Three phases:

    1. choose K: the smallest of ``opts.auto_sizes`` whose solution is
       resolved (galerkin: the last coefficients are below 1e-12 of the
       largest; collocation methods: the certificate meets ``ep_tol``), or
       the given ``basis_size``;
    2. with the Gomi–Osu rule, iterate B ← B(τ^{ma}(θ)) to a fixed point,
       re-solving warm-started at that K;
    3. certify: polish (galerkin), evaluate the Euler–Poisson residual,
       and raise K along ``auto_sizes`` while it exceeds ``ep_tol``; with
       the Gomi–Osu rule, check that B is still a fixed point for the
       certified trajectory (else return to phase 2).
    """
    from ._trajectory import SpectralTrajectory
    from ._viscosity import gomi_osu, mean_abs_torque

    ths, thf = np.asarray(theta_start, float), np.asarray(theta_end, float)
    auto = opts.basis_size == "auto"
    sizes = list(opts.auto_sizes) if auto else [int(opts.basis_size)]
    B = np.asarray(B, dtype=float)
    if gomi_osu_rule:
        B = gomi_osu(mean_abs_torque(SpectralTrajectory(arm, plane, T, ths, thf)))
    galerkin = opts.method == "galerkin"
    its, hist = 0, []

    def run(K, c0, B, polish):
        nonlocal its, hist
        prob = Problem(arm, plane, T, ths, thf, B)
        sol = solve_fixed_B(prob, K, opts.method, c0, opts.tol, opts.max_iter, opts.collocation_points, polish)
        its += sol.iterations
        hist += sol.history
        return prob, sol

    def fail(sol, K, prob):
        emax, erel, _ = ep_residual(prob, sol.coeffs)
        return Outcome(sol.coeffs, K, B, its, hist, False, sol.message, emax, erel, v_it, False, np.nan)

    v_it, v_change = 0, 0.0
    # phase 1: basis size
    coeffs, ki = None, 0
    for ki, K in enumerate(sizes):
        prob, sol = run(K, coeffs, B, polish=False)
        if not sol.converged:
            if ki + 1 < len(sizes) and not galerkin:
                continue
            return fail(sol, K, prob)
        coeffs = sol.coeffs
        if galerkin and _tail(coeffs) <= 1e-12:
            break
        if not galerkin and ep_residual(prob, coeffs)[1] <= opts.ep_tol:
            break
    K = sizes[ki]
    while True:
        # phase 2: viscosity fixed point
        while gomi_osu_rule:
            B_new = gomi_osu(mean_abs_torque(SpectralTrajectory(arm, plane, T, ths, thf, coeffs)))
            v_change = float(np.max(np.abs(B_new - B)))
            B = B_new
            if v_change <= opts.viscosity_tol:
                break
            v_it += 1
            if v_it >= opts.viscosity_max_iter:
                emax, erel, _ = ep_residual(Problem(arm, plane, T, ths, thf, B), coeffs)
                return Outcome(coeffs, K, B, its, hist, True, "viscosity fixed point not reached", emax, erel,
                               v_it, False, v_change)
            prob, sol = run(K, coeffs, B, polish=False)
            if not sol.converged:
                return fail(sol, K, prob)
            coeffs = sol.coeffs
        # phase 3: certificate
        while True:
            prob, sol = run(K, coeffs, B, polish=True)
            if not sol.converged:
                return fail(sol, K, prob)
            coeffs = sol.coeffs
            emax, erel, _ = ep_residual(prob, coeffs)
            if erel <= opts.ep_tol or not auto or ki + 1 >= len(sizes):
                break
            ki += 1
            K = sizes[ki]
        if gomi_osu_rule:
            B_chk = gomi_osu(mean_abs_torque(SpectralTrajectory(arm, plane, T, ths, thf, coeffs)))
            v_change = float(np.max(np.abs(B_chk - B)))
            if v_change > opts.viscosity_tol and v_it < opts.viscosity_max_iter:
                v_it += 1
                continue
        return Outcome(coeffs, K, B, its, hist, True, sol.message, emax, erel, v_it,
                       v_change <= opts.viscosity_tol, v_change)
