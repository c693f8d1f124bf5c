r"""The Euler–Poisson residual certificate and the collocation methods ``wada2001`` and ``newton``.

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
    Through via points (as the polish of ``galerkin``) the collocated
    equations of every segment are joined by the natural conditions at the
    interior knots: with the position fixed and velocity and acceleration
    free, the third and fourth derivatives are continuous at the optimum.

Both find stationary points of the cost (solutions of the Euler–Poisson
equations), which need not be its minimum.

The certificate is the Euler–Poisson residual of Eq. (21),
:math:`|E|_{max} = \max_m \sum_i |E_i(t_m)|` on a uniform grid of at least 201
points of physical time, ends included, and its scale-free version
:math:`|E|_{max} / \max_m \sum_i\sum_{n=0}^{3} |E_i^{[n]}(t_m)|`, where the
:math:`E_i^{[n]} = D^n\,\partial F/\partial\theta_i^{(n)}` are the four terms
whose alternating sum is :math:`E_i` (Eq. 11). It is the fraction of the
size of the terms that fails to cancel.
"""

from __future__ import annotations

import numpy as np

from armtraj._basis._generated import euler_poisson as gen
from armtraj._solvers.kernels.piecewise import all_states, segment_states, spd_solve_banded
from armtraj._solvers.problem import Layout, SpectralSolution

__all__ = ["ep_residual", "ep_values", "wada2001", "newton_collocation"]


def _ep(params, q):
    t = gen.ep_terms(params, q)
    return t[:, 0] - t[:, 1] + t[:, 2] - t[:, 3], t


def ep_residual(layout: Layout, u, n_grid: int = 201):
    """Certificate: (|E|max, relative |E|max, per-segment list of (|E|max, relative)).

    Each segment is evaluated on its own uniform grid of ``n_grid`` (>= 201)
    points, ends included; the totals are the maxima over the segments.
    """
    s = np.linspace(0.0, 1.0, max(int(n_grid), 201))
    q = all_states(layout, s, u, 6, ("ep", len(s)))
    E, terms = _ep(layout.prob.params, q)
    m = len(s)
    per = []
    for j in range(layout.n_seg):
        sl = slice(j * m, (j + 1) * m)
        emax = float(np.max(np.sum(np.abs(E[:, sl]), axis=0)))
        scale = float(np.max(np.sum(np.abs(terms[:, :, sl]), axis=(0, 1))))
        per.append((emax, emax / scale if scale > 0 else 0.0))
    return max(p[0] for p in per), max(p[1] for p in per), per


def ep_values(layout: Layout, u, t) -> np.ndarray:
    """E_i (n, 2) at physical times t, N²·m²/(s²·rad) (for plots of |E_i| along the movement)."""
    t = np.asarray(t, float)
    knots = layout.prob.knots
    seg = np.clip(np.searchsorted(knots, t, side="left") - 1, 0, layout.n_seg - 1)
    out = np.empty((t.size, 2))
    for j in np.unique(seg):
        idx = np.nonzero(seg == j)[0]
        s = (t[idx] - knots[j]) / layout.h[j]
        out[idx] = _ep(layout.prob.params, segment_states(layout, j, s, u, 6)[0])[0].T
    return out


def _pinv_solve(A, b, rcond=None):
    """x = A⁺b, the minimum-norm least-squares solution, by a QR factorization with column
    pivoting (LAPACK ``gelsy``). Where A has full column rank (the collocated systems here: more
    points than unknowns) it is the same solution as the SVD's, in a third of the time or less;
    where A is rank deficient the numerical rank is the largest leading block of the pivoted R
    whose estimated condition stays below 1/rcond (default ε·max(A.shape), NumPy's cutoff for
    ``lstsq``), where the SVD would count the singular values above rcond times the largest."""
    # imported here: scipy.linalg is a fifth of `import armtraj`, and only these methods need it
    from scipy.linalg import lstsq

    cond = np.finfo(float).eps * max(A.shape) if rcond is None else rcond
    return lstsq(A, b, cond=cond, lapack_driver="gelsy", check_finite=False)[0]


def _uniform(M: int):
    return np.linspace(0.0, 1.0, M + 1)


def wada2001(layout: Layout, u, tol, max_iter, M, rcond=None):
    prob = layout.prob
    s = _uniform(M)
    c7, X7 = layout.cached_affine(0, ("uniform", M), s, 6)  # (m, 14), (m, 14, N)
    Xh, ch = X7[:, 8:14], c7[:, 8:14]  # derivative orders 4..6
    hist = []
    for it in range(1, max_iter + 1):
        q = segment_states(layout, 0, s, u, 3)[0]
        aff = gen.ep_affine(prob.params, q)  # (14, m)
        A = np.moveaxis(aff[:12].reshape(3, 2, 2, -1), -1, 0)  # [m, n-4, i, j]
        A = A.transpose(0, 2, 1, 3).reshape(M + 1, 2, 6)  # [m, i, 2(n-4) + j]
        R = aff[12:].T  # (m, 2)
        # E = A (c_high + X_high u) + R, so H = A X_high and J = R + A c_high
        H = np.swapaxes(A @ Xh, 0, 1).reshape(2 * (M + 1), -1)
        J = (R + np.einsum("mix,mx->mi", A, ch)).T.ravel()
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(J))):
            return SpectralSolution(u, layout, it, False, "the iteration diverged", hist)
        hist.append(float(np.max(np.sum(np.abs((H @ u + J).reshape(2, -1)), axis=0))))  # |E|max now
        # Column scaling: the basis derivatives of order 4-6 span many orders of
        # magnitude across k, and an unscaled pseudo-inverse discards the large-k columns.
        col = np.linalg.norm(H, axis=0)
        col[col == 0] = 1.0
        u_new = -_pinv_solve(H / col, J, rcond) / col
        change = np.max(np.abs(u_new - u))
        u = u_new
        if change <= tol * max(1.0, np.max(np.abs(u))):
            return SpectralSolution(u, layout, it, True, "coefficients converged", hist)
        if not np.all(np.isfinite(u)) or (it > 20 and hist[-1] > 1e6 * min(hist)):
            return SpectralSolution(u, layout, it, False, "the iteration diverged", hist)
    return SpectralSolution(u, layout, max_iter, False, f"no convergence in {max_iter} iterations", hist)


_ENDS = np.array([0.0, 1.0])


def _scatter(block, idx, N):
    out = np.zeros((block.shape[0], N))
    out[:, idx] = block
    return out


#: Iterative refinements of each Gauss–Newton step of :func:`newton_collocation`.
_REFINEMENTS = 2


def newton_collocation(layout: Layout, u, tol, max_iter, M):
    prob = layout.prob
    s = _uniform(M)
    key = ("uniform", M)
    n_if = layout.n_seg - 1
    rows = 2 * (M + 1)
    hist = []

    def resid(u):
        q = all_states(layout, s, u, 6, key)
        E = _ep(prob.params, q)[0]  # (2, n_seg * (M+1))
        # rows ordered segment by segment, joint-major within a segment
        rE = E.reshape(2, layout.n_seg, M + 1).transpose(1, 0, 2).ravel()
        jumps = []
        for i in range(n_if):  # third and fourth derivatives continuous at interior knots
            xl = segment_states(layout, i, _ENDS, u, 4, key="ends")[0][3:5, :, 1]
            xr = segment_states(layout, i + 1, _ENDS, u, 4, key="ends")[0][3:5, :, 0]
            jumps.append((xl - xr).ravel())
        return rE, (np.concatenate(jumps) if jumps else np.zeros(0)), q

    def blocks(q):
        """Per-segment Jacobian blocks of E (rows, n_local) and the knot-condition rows (4, N)."""
        dE = gen.ep_jac(prob.params, q)  # (7, i, j, n_seg*(M+1))
        dEx = np.moveaxis(dE, (0, 1, 2, 3), (2, 1, 3, 0)).reshape(-1, 2, 14)  # [point, i, 2n + j]
        JE = []
        for j in range(layout.n_seg):
            X = layout.cached_affine(j, key, s, 6)[1]
            sl = slice(j * (M + 1), (j + 1) * (M + 1))
            JE.append(np.swapaxes(dEx[sl] @ X, 0, 1).reshape(rows, -1))
        JJ = np.zeros((4 * n_if, layout.N))
        for i in range(n_if):
            Xl = layout.cached_affine(i, "ends", _ENDS, 4)[1][1, 6:10]  # orders 3, 4 at s = 1
            Xr = layout.cached_affine(i + 1, "ends", _ENDS, 4)[1][0, 6:10]  # and at s = 0
            JJ[4 * i : 4 * i + 4, layout.index(i)] += Xl
            JJ[4 * i : 4 * i + 4, layout.index(i + 1)] -= Xr
        return JE, JJ

    def normal_rhs(JE, JJ, rE, rJ, wJ, step=None):
        # J^T (r + J step) (J^T r without a step), segment by segment, the residual formed before
        # J^T multiplies it
        g = wJ**2 * (JJ.T @ (rJ if step is None else rJ + JJ @ step))
        for j, Jb in enumerate(JE):
            idx = layout.index(j)
            r = rE[j * rows : (j + 1) * rows]
            g[idx] += Jb.T @ (r if step is None else r + Jb @ step[idx])
        return g

    def gauss_newton_step(JE, JJ, rE, rJ, wJ):
        # Normal equations assembled segment by segment (each block touches only its own
        # unknowns), so that the banded Cholesky factor of an N x N matrix replaces a QR of the
        # much taller stacked Jacobian. Their matrix squares the Jacobian's condition number
        # (1e5-1e6 here): a step solved from them alone is accurate to 1e-6-1e-4 only, and
        # near the optimum the stopping test then reads rounding, which moves with the BLAS
        # kernels of the CPU (one 2-segment K = 40 polish took 12 or 14 iterations and ended
        # 2.5e-9 apart). Each refinement solves them again for the residual of the
        # least-squares problem itself, which gains that factor once more: after two, the
        # step is as accurate as a QR's and the same on every CPU tried.
        N = layout.N
        A = wJ**2 * (JJ.T @ JJ)
        for j, Jb in enumerate(JE):
            idx = layout.index(j)
            A[np.ix_(idx, idx)] += Jb.T @ Jb
        step = spd_solve_banded(A, normal_rhs(JE, JJ, rE, rJ, wJ), layout, knot_rows=True)
        if step is not None:
            for _ in range(_REFINEMENTS):
                correction = spd_solve_banded(A, normal_rhs(JE, JJ, rE, rJ, wJ, step), layout, knot_rows=True)
                if correction is None:
                    break
                step = step + correction
            return step
        # rank deficient: fall back to a least-squares solve of the stacked Jacobian
        d = np.sqrt(np.maximum(np.diag(A), 1e-300))
        full = np.vstack([_scatter(Jb, layout.index(j), N) for j, Jb in enumerate(JE)] + [wJ * JJ])
        r = np.concatenate([rE, wJ * rJ])
        return -_pinv_solve(full / d, r) / d

    def size(u):
        return max(1.0, np.max(np.abs(u[: layout.n_coef])))

    rE, rJ, qs = resid(u)
    for it in range(1, max_iter + 1):
        JE, JJ = blocks(qs)
        if not (all(np.all(np.isfinite(b)) for b in JE) and np.all(np.isfinite(rE))):
            return SpectralSolution(u, layout, it, False, "the iteration diverged", hist)
        # The knot conditions hold exactly at the optimum, as the collocated E = 0 do; their
        # units differ, so they are weighted to count like the E rows.
        wJ = (np.sqrt(sum(float(np.sum(b**2)) for b in JE)) / max(np.linalg.norm(JJ), 1e-300)) if n_if else 1.0
        step = gauss_newton_step(JE, JJ, rE, rJ, wJ)
        if np.max(np.abs(step[: layout.n_coef])) <= tol * size(u):
            # At the least-squares solution the step is rounding noise; a line
            # search on it would only halve its way down to failure.
            u = u + step
            rE, rJ, qs = resid(u)
            hist.append(float(np.max(np.abs(rE))))
            return SpectralSolution(u, layout, it, True, "coefficients converged", hist)
        f0 = float(rE @ rE + wJ**2 * (rJ @ rJ))
        lam = 1.0
        while True:
            trial = u + lam * step
            tE, tJ, tq = resid(trial)
            f1 = float(tE @ tE + wJ**2 * (tJ @ tJ))
            if np.isfinite(f1) and (f1 <= (1 - 1e-4 * lam) * f0 or lam < 1e-8):
                break
            lam *= 0.5
        change = lam * np.max(np.abs(step[: layout.n_coef]))
        u, rE, rJ, qs = trial, tE, tJ, tq
        hist.append(float(np.max(np.abs(rE))))
        if not np.all(np.isfinite(u)):
            return SpectralSolution(u, layout, it, False, "the iteration diverged", hist)
        if change <= tol * size(u):
            return SpectralSolution(u, layout, it, True, "coefficients converged", hist)
        if lam < 1e-8:
            return SpectralSolution(u, layout, it, False, "line search failed", hist)
    return SpectralSolution(u, layout, max_iter, False, f"no convergence in {max_iter} iterations", hist)
