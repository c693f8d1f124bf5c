r"""Compiled loops of the stacked kernel: the cost certificate, row by row, and its parts.

One compiled driver (:func:`_rows`) runs either the cost, gradient and Hessian of every row
(a loop over the rows around a loop over the quadrature nodes; the expressions at a node are
the generated ``*_loop`` functions of :mod:`armtraj._basis._generated.euler_poisson`), or the
whole cost certificate of every row (:func:`certify_rows`: Newton's method, the Gomi–Osu fixed
point, the enrichment steps and the minimum check; a solve is one call). The same functions run
as plain Python under ``NUMBA_DISABLE_JIT=1`` (what the coverage run sees).

Shapes (b rows, K1 = K + 1 Jacobi functions per joint, N = 2 K1, M nodes):

``P`` (b, 13)
    Parameters of the generated code, one row per movement.
``c`` (b, 4, 2, M)
    The Hermite (fixed) part of the n-th time derivative of joint i at node m, physical units.
``Tn`` (b, 4)
    :math:`T^{-n}`, the scale of the n-th time derivative of the Jacobi part.
``tw`` (b, M)
    :math:`T w_m`: the quadrature weights in seconds.
``Q`` (4, M, K1)
    n-th derivatives (in normalized time) of the Jacobi functions at the nodes.
``U`` (b, 2, K1)
    The unknowns.

With :math:`x_{(n,i)}(s_m) = c_{n,i,m} + T^{-n}\sum_k U_{ik} Q^{(n)}_{mk}` and
:math:`\dot\tau_l` the torque rates of Eq. (7) at a node, the cost is
:math:`C = \tfrac12\sum_m T w_m \sum_l \dot\tau_l^2`, the gradient
:math:`\partial C/\partial U_{ik} = \sum_m T w_m \sum_n T^{-n} Q^{(n)}_{mk}\, y_{(n,i),m}`,
:math:`y = \sum_l \dot\tau_l \nabla\dot\tau_l`, and the Hessian
:math:`\sum_m T w_m \sum_{n,n'} T^{-n-n'} Q^{(n)}_{mk} P_{(n,i),(n',i')} Q^{(n')}_{mk'}` with the
8 x 8 point matrix P (exact: ``galerkin_point``; Gauss–Newton:
:math:`\sum_l \nabla\dot\tau_l\nabla\dot\tau_l^\top`). Only the upper triangle is assembled.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from armtraj._basis._generated import euler_poisson as gen
from armtraj._basis._generated.euler_poisson import (
    GALERKIN_POINT_XY,
    galerkin_point_loop,
    taudot_grad_loop,
    taudot_loop,
)
from armtraj._model.viscosity import GOMI_OSU, _INTEG, _VANDER_INV, _WL, _XL, _abs_integrals, abs_integrals

__all__ = [
    "cost_rows",
    "derivative_rows",
    "spd_solve_rows",
    "certify_rows",
    "mean_abs_torque_rows",
    "LOOPS",
    "compile_all",
    "compile_shared",
    "compile_driver",
    "compile_helpers",
    "compiled_functions",
]

#: (36, 2): the (row, column) in the 8 x 8 point matrix of each entry ``galerkin_point`` returns.
_XY = np.array(GALERKIN_POINT_XY, dtype=np.int64)

#: What :func:`derivative_rows` assembles (COST: the cost alone, :func:`cost_rows`).
GRADIENT, EXACT, GAUSS_NEWTON, COST = 0, 1, 2, 3
_NO_COST, _NO_GRADIENT, _NO_HESSIAN = np.empty(0), np.empty((0, 0)), np.empty((0, 0, 0))


@numba.njit(cache=True, nogil=True)
def _row(P, r):
    """Row r of P as a (1, 13) C-contiguous array (the generated loops' parameter layout)."""
    Pr = np.empty((1, P.shape[1]))
    for j in range(P.shape[1]):
        Pr[0, j] = P[r, j]
    return Pr


# Inlined at its call sites (both kernels' state sums): no cached entry of its own, so the two
# kernels, compiled at once by two processes, never write one cache index.
@numba.njit(inline="always")
def node_sums(T, W, n, z):
    r"""z (4, 2, M): :math:`z_{d,i,m} = \sum_{k<n} W_{ik} T_{d,m,k}` (T (4, M, ≥ n), W (2, ≥ n)).

    The eight sums of a node side by side: each adds its terms in k order (the bits of one sum
    at a time), but eight independent chains keep the multipliers busy where one chain waits on
    its additions.
    """
    for m in range(T.shape[1]):
        z00 = z01 = z10 = z11 = z20 = z21 = z30 = z31 = 0.0
        for k in range(n):
            w0, w1 = W[0, k], W[1, k]
            t0, t1, t2, t3 = T[0, m, k], T[1, m, k], T[2, m, k], T[3, m, k]
            z00 += w0 * t0
            z01 += w1 * t0
            z10 += w0 * t1
            z11 += w1 * t1
            z20 += w0 * t2
            z21 += w1 * t2
            z30 += w0 * t3
            z31 += w1 * t3
        z[0, 0, m], z[0, 1, m], z[1, 0, m], z[1, 1, m] = z00, z01, z10, z11
        z[2, 0, m], z[2, 1, m], z[3, 0, m], z[3, 1, m] = z20, z21, z30, z31


@numba.njit(cache=True, nogil=True)
def _states(c, Tn, Q, U, r, q):
    """Fill q (4, 2, 1, M) with the joint-angle derivatives of row r at the nodes."""
    M = Q.shape[1]
    z = np.empty((4, 2, M))
    node_sums(Q, U[r], U.shape[2], z)
    for n in range(4):
        for i in range(2):
            for m in range(M):
                q[n, i, 0, m] = c[r, n, i, m] + z[n, i, m] * Tn[r, n]


@numba.njit(cache=True, nogil=True)
def _cost_row(P, c, Tn, tw, Q, U, r, cost, o):
    """cost[o] of row r."""
    M = Q.shape[1]
    q = np.empty((4, 2, 1, M))
    out = np.empty((2, 1, M))
    _states(c, Tn, Q, U, r, q)
    taudot_loop(_row(P, r), q, out)
    s = 0.0
    for m in range(M):
        s += tw[r, m] * (out[0, 0, m] ** 2 + out[1, 0, m] ** 2)
    cost[o] = 0.5 * s


@numba.njit(cache=True, nogil=True)
def _derivative_row(P, c, Tn, tw, Q, U, r, mode, XY, cost, grad, H, o):
    """cost[o], grad[o] and, unless ``mode`` is GRADIENT, H[o] (EXACT or GAUSS_NEWTON) of row r."""
    K1 = U.shape[2]
    M = Q.shape[1]
    q = np.empty((4, 2, 1, M))
    _states(c, Tn, Q, U, r, q)
    Pr = _row(P, r)
    if mode == EXACT:
        out = np.empty((54, 1, M))
        galerkin_point_loop(Pr, q, out)
    else:
        # the same layout as galerkin_point's first 18 rows: tau' (2), then its gradient (2 x 8)
        td = np.empty((2, 1, M))
        gr = np.empty((16, 1, M))
        taudot_loop(Pr, q, td)
        taudot_grad_loop(Pr, q, gr)
        out = np.empty((18, 1, M))
        # element loops, not slice assignment: an array-to-array slice compiles Numba's shape-error
        # message (string formatting), seconds of first compile for nothing
        for m in range(M):
            out[0, 0, m], out[1, 0, m] = td[0, 0, m], td[1, 0, m]
            for e in range(16):
                out[2 + e, 0, m] = gr[e, 0, m]
    y = np.zeros((8, M))  # sum_l tau'_l grad tau'_l, scaled by T w_m T^-n
    s = 0.0
    for m in range(M):
        t0, t1 = out[0, 0, m], out[1, 0, m]
        s += tw[r, m] * (t0 * t0 + t1 * t1)
        for e in range(8):
            y[e, m] = (out[2 + e, 0, m] * t0 + out[10 + e, 0, m] * t1) * tw[r, m] * Tn[r, e // 2]
    cost[o] = 0.5 * s
    # every entry's terms in (n, m) order, as a sum per entry adds them (the same bits), the
    # entries the innermost index: a loop along a row of Q, which vectorizes
    g0, g1 = np.zeros(K1), np.zeros(K1)
    for n in range(4):
        for m in range(M):
            y0, y1 = y[2 * n, m], y[2 * n + 1, m]
            Qnm = Q[n, m]
            for k in range(K1):
                g0[k] += y0 * Qnm[k]
                g1[k] += y1 * Qnm[k]
    for k in range(K1):
        grad[o, k] = g0[k]
        grad[o, K1 + k] = g1[k]
    if mode != GRADIENT:
        _hessian_row(out, tw, Tn, Q, r, mode, XY, H, o)


# Reassociation lets the compiler vectorize the Hessian's sums (they then differ from a sequential
# sum in the last bits, which no decision depends on); the cost and gradient, which the line search
# and the stopping rule compare with each other, keep the sequential order. No finite-math flags:
# a NaN or an infinity still propagates to the caller.
@numba.njit(cache=True, nogil=True, fastmath={"contract", "reassoc", "nsz"})
def _hessian_row(out, tw, Tn, Q, r, mode, XY, H, o):
    r"""H[o] (EXACT or GAUSS_NEWTON) from the node values ``out`` of :func:`_derivative_row`.

    With Qs the (4M, K1) matrix of the Jacobi functions' derivatives stacked by order, the block of
    joints (i, i') is :math:`Q_s^\top Z_{i'}` with :math:`Z_{i'}[(n, m), k] = \sum_{n'}
    P_{(n,i),(n',i')}(m)\, Q^{(n')}_{mk}`: a small loop builds Z for the blocks (0, 0), (0, 1) and
    (1, 1), one matrix product (BLAS) does the bulk of the arithmetic (three times the speed of the
    rank-8 updates it replaced; the block (1, 0) is the transpose of (0, 1), not computed).
    """
    K1 = Q.shape[2]
    M = Q.shape[1]
    N = 2 * K1
    # the scaled symmetric point matrices, the node the last index: each entry's loop over the
    # nodes runs along a row (and vectorizes), its scale T^-n T^-n' taken once
    Pm = np.empty((8, 8, M))
    twr = tw[r]
    if mode == EXACT:
        for j in range(XY.shape[0]):
            x, z = XY[j, 0], XY[j, 1]
            sc = Tn[r, x // 2] * Tn[r, z // 2]
            src, pxz, pzx = out[18 + j, 0], Pm[x, z], Pm[z, x]
            for m in range(M):
                v = src[m] * twr[m] * sc
                pxz[m] = v
                pzx[m] = v
    else:
        for x in range(8):
            for z in range(x, 8):
                sc = Tn[r, x // 2] * Tn[r, z // 2]
                a0, a1, b0, b1, pxz, pzx = (
                    out[2 + x, 0],
                    out[2 + z, 0],
                    out[10 + x, 0],
                    out[10 + z, 0],
                    Pm[x, z],
                    Pm[z, x],
                )
                for m in range(M):
                    v = (a0[m] * a1[m] + b0[m] * b1[m]) * twr[m] * sc
                    pxz[m] = v
                    pzx[m] = v
    Qs = Q.reshape(4 * M, K1)
    # the columns of Z: joint 0's rows against both joints (N), then joint 1's against joint 1
    # (K1): the block (1, 0) is the transpose of (0, 1), so one product of 3/4 the work does all
    Z = np.empty((4 * M, N + K1))
    for i in range(2):
        for n in range(4):
            for m in range(M):
                row = n * M + m
                for i2 in range(i, 2):
                    p0, p1 = Pm[2 * n + i, i2, m], Pm[2 * n + i, 2 + i2, m]
                    p2, p3 = Pm[2 * n + i, 4 + i2, m], Pm[2 * n + i, 6 + i2, m]
                    col = i2 * K1 if i == 0 else N
                    # views, so that the loop runs from 0: an index that might be negative (Numba
                    # wraps it around) keeps the compiler from vectorizing the loop
                    Zc, Q0, Q1, Q2, Q3 = Z[row, col : col + K1], Q[0, m], Q[1, m], Q[2, m], Q[3, m]
                    for k in range(K1):
                        Zc[k] = p0 * Q0[k] + p1 * Q1[k] + p2 * Q2[k] + p3 * Q3[k]
    Hc = np.dot(Qs.T, Z)  # (K1, N + K1)
    for a in range(K1):
        for b in range(a, N):  # joint 0's rows: the upper triangle, mirrored below
            H[o, a, b] = Hc[a, b]
            H[o, b, a] = Hc[a, b]
        for b in range(a, K1):  # joint 1's diagonal block
            H[o, K1 + a, K1 + b] = Hc[a, N + b]
            H[o, K1 + b, K1 + a] = Hc[a, N + b]


@numba.njit(cache=True, nogil=True)
def _cholesky(R):
    """R^T R = A in place: A's upper triangle (N, N) becomes R's; False if A is not (numerically)
    positive definite. The strictly lower triangle is neither read nor set.

    Right-looking (row k of R, then the trailing rows updated by it): each entry receives its
    terms in k order, as in the dot-product form, so the same bits, but the inner loops run along
    rows without a chain of dependent additions, and vectorize (on views, so that they run from
    0: see :func:`_hessian_row`).
    """
    N = R.shape[0]
    for k in range(N):
        s = R[k, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        R[k, k] = d
        Rk = R[k, k + 1 :]
        for c in range(Rk.shape[0]):
            Rk[c] = Rk[c] / d
        for i in range(k + 1, N):
            f = R[k, i]
            Ri, Rki = R[i, i:], R[k, i:]
            for c in range(Ri.shape[0]):
                Ri[c] -= f * Rki[c]
    return True


@numba.njit(cache=True, nogil=True)
def _spd_solve_row(H, g, r, step, ok):
    """step[r] = -H[r]⁻¹g[r] if H[r] is positive definite (ok[r] True); else 0 (ok[r] False)."""
    N = g.shape[1]
    d = np.empty(N)
    for a in range(N):
        d[a] = math.sqrt(max(H[r, a, a], 1e-300))
    # the scaled matrix's upper triangle, by rows (H is exactly symmetric: row a holds column a)
    R = np.empty((N, N))
    for a in range(N):
        Ra, Ha, da = R[a, a:], H[r, a, a:], d[a:]
        for b in range(Ra.shape[0]):
            Ra[b] = Ha[b] / da[b] / d[a]
    if not _cholesky(R):
        ok[r] = False
        for a in range(N):
            step[r, a] = 0.0
        return
    ok[r] = True
    # R^T y = g / d forward, a row of R at a time (each y[c] receives its terms in order), then
    # R x = y backward
    y = np.empty(N)
    for a in range(N):
        y[a] = g[r, a] / d[a]
    for a in range(N):
        ya = y[a] / R[a, a]
        y[a] = ya
        Ra, yr = R[a, a + 1 :], y[a + 1 :]
        for c in range(Ra.shape[0]):
            yr[c] -= Ra[c] * ya
    for a in range(N - 1, -1, -1):
        t = y[a]
        for k in range(a + 1, N):
            t -= R[a, k] * y[k]
        y[a] = t / R[a, a]
    for a in range(N):
        step[r, a] = -y[a] / d[a]


# One driver per task, a plain loop over the rows. No prange: a parallel twin of each driver
# (Numba's cache cannot hold one function compiled both ways, so it would be a second function)
# doubled the first compile (+15 s for the Hessian alone, which inlines the generated
# expressions), and for the one or few rows of a solve its thread start-up cost more than the
# work. Batches use the cores through processes (armtraj._parallel.map_chunks).


def _c_writable(a) -> np.ndarray:
    """``a`` if it is a C-contiguous, writable float64 array, else such a copy: ``np.require(a, float,
    ["C", "W"])`` without its Python overhead (3 µs a call, five calls per solve)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def cost_rows(P, c, Tn, tw, Q, U, cost):
    """cost (b,) of every row, in place."""
    derivative_rows(P, c, Tn, tw, Q, U, COST, cost, _NO_GRADIENT, _NO_HESSIAN)


def derivative_rows(P, c, Tn, tw, Q, U, mode, cost, grad, H):
    """cost (b,), gradient (b, N) and, unless ``mode`` is GRADIENT, the Hessian (b, N, N)
    (EXACT or GAUSS_NEWTON) of every row, in place (COST: the cost alone)."""
    U = _c_writable(U)
    _rows(DERIVATIVES, P, c, Tn, tw, Q, U, _XY, mode, cost, grad, H, *_NO_CERTIFY)


@numba.njit(cache=True, nogil=True)
def spd_solve_rows(H, g, step, ok):
    """step = -H⁻¹g for every row whose H (b, N, N) is positive definite (ok True); else step 0, ok False.

    The matrix is scaled to unit diagonal first (the Jacobi functions of different orders have
    very different norms), so that the factorization's test of definiteness does not depend on it.
    """
    for r in range(H.shape[0]):
        _spd_solve_row(H, g, r, step, ok)


#: Why a row's Newton iteration stopped (:func:`_newton_row`; the messages are in
#: :mod:`armtraj._solvers.kernels.stacked`).
CONVERGED, SINGULAR, LINE_SEARCH, MAX_ITER = 0, 1, 2, 3


#: What :func:`_newton_row` does: Newton's method (SOLVE); or, for the certificate, one step
#: without line search (STEP: the enrichment step), the minimum check (CHECK: is the exact Hessian
#: positive definite, and the cost of the angle-jerk trajectory, U = 0) or the cost alone (COST).
SOLVE, STEP, CHECK, COST_ONLY = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def _newton_row(P, c, Tn, tw, Q, U, r, XY, tol, max_iter, final_step, Uc, its, code, hist, nhist, kind, info):
    r"""Newton's method on row r, U[r] updated in place; True when it converged.

    The algorithm of :func:`armtraj._solvers.core.newton` (its docstring has the rules): per
    iteration the exact Hessian's step where the Hessian is positive definite and the step
    descends, else the Gauss–Newton step with a ridge of 1e-14 of its mean diagonal; a
    backtracking (Armijo) line search; the row stops when the Newton decrement :math:`-g^\top p`
    is at most ``tol`` times the cost (the step then taken too if ``final_step``). Sets
    ``its[r]`` (iterations), ``code[r]`` (CONVERGED, SINGULAR, LINE_SEARCH, MAX_ITER) and appends
    the cost after each iteration to ``hist[r]`` (``nhist[r]`` of them set).

    ``kind`` other than SOLVE (see above; one routine so that the assembly has one call site):
    ``info[r]`` gets (cost, decrement, cost after the full step, True if no step) for STEP, the
    trial point in Uc[r]; (cost, True if positive definite, cost at U = 0, 0) for CHECK; (cost,
    0, 0, 0) for COST_ONLY.
    """
    K1 = U.shape[2]
    N = 2 * K1
    cost, grad, H = np.empty(2), np.empty((2, N)), np.empty((2, N, N))
    steps, ok = np.empty((2, N)), np.empty(2, np.bool_)
    c_new = np.empty(1)
    o, gs, base, dec, last = 0, 0.0, 0.0, 0.0, False
    zero = np.int64(0)  # not the literal 0: one specialization of the cost
    step = steps[0]
    for it in range(1, max_iter + 1):
        if kind != COST_ONLY:
            # o = 0: the exact Hessian; o = 1, where that is not positive definite or its step does
            # not descend: the Gauss-Newton matrix with a ridge of 1e-14 of its mean diagonal, with
            # the exact gradient (the Gauss-Newton call recomputes it by other expressions). One call
            # site for both: each call site inlines the whole assembly, seconds of first compile.
            for o in range(2):
                _derivative_row(P, c, Tn, tw, Q, U, r, EXACT if o == 0 else GAUSS_NEWTON, XY, cost, grad, H, o)
                if o == 1:
                    tr = 0.0
                    for a in range(N):
                        tr += H[1, a, a]
                        grad[1, a] = grad[0, a]
                    ridge = 1e-14 * tr / N
                    for a in range(N):
                        H[1, a, a] += ridge
                _spd_solve_row(H, grad, o, steps, ok)
                gs = 0.0
                for a in range(N):
                    gs += grad[0, a] * steps[o, a]
                if o == 1 or (ok[0] and gs < 0.0) or kind == CHECK:
                    break
            step = steps[o]
        if kind == SOLVE:
            if not ok[o]:
                its[r], code[r] = it, SINGULAR
                return False
            base, dec = cost[0], -gs
            last = dec <= tol * max(base, 1e-300)
            if last and not final_step:
                its[r], code[r] = it - 1, CONVERGED
                hist[r, nhist[r]] = base
                nhist[r] += 1
                return True
        # backtracking (Armijo) line search on the cost; a final step is taken unless it raises
        # the cost beyond rounding (its decrement is tiny, so the Armijo test is at rounding's mercy).
        # The other kinds evaluate one cost here: of the full step (STEP), of U = 0 (CHECK), of U.
        # (One call site of the cost, for the same reason as above.)
        lam = 1.0
        while True:
            for i in range(2):
                for k in range(K1):
                    if kind == SOLVE or kind == STEP:
                        Uc[r, i, k] = U[r, i, k] + lam * step[i * K1 + k]
                    else:
                        Uc[r, i, k] = U[r, i, k] if kind == COST_ONLY else 0.0
            _cost_row(P, c, Tn, tw, Q, Uc, r, c_new, zero)
            if kind != SOLVE or c_new[0] <= base - 1e-4 * lam * dec or lam < 1e-10:
                break
            if last:
                if c_new[0] <= base * (1 + 1e-13):
                    break
                lam = 0.0  # give up: the final step is not taken
                break
            lam *= 0.5
        if kind != SOLVE:
            if kind == COST_ONLY:
                info[r, 0], info[r, 1], info[r, 2], info[r, 3] = c_new[0], 0.0, 0.0, 0.0
            elif kind == STEP:
                info[r, 0], info[r, 1], info[r, 2], info[r, 3] = cost[0], -gs, c_new[0], 0.0 if ok[o] else 1.0
            else:
                info[r, 0], info[r, 1], info[r, 2], info[r, 3] = cost[0], 1.0 if ok[0] else 0.0, c_new[0], 0.0
            return True
        if lam < 1e-10 and not last:
            its[r], code[r] = it, LINE_SEARCH
            return False
        its[r] = it
        if last and lam < 1e-10:
            hist[r, nhist[r]] = base
        else:
            for i in range(2):
                for k in range(K1):
                    U[r, i, k] = Uc[r, i, k]
            hist[r, nhist[r]] = c_new[0]
        nhist[r] += 1
        if last:
            code[r] = CONVERGED
            return True
    code[r] = MAX_ITER
    return False


@numba.njit(cache=True, nogil=True)
def _mean_abs_torque_row(Hp, Qp, hw, T, U, r, arm_c, half, xl, wl, vinv, integ, out):
    """out (2,): the mean |τᵢ| of row r (see :func:`mean_abs_torque_rows`)."""
    NP = Hp.shape[2]
    P_, N_ = half.shape[0], xl.shape[0]
    K1 = U.shape[2]
    a, b, d, k1, k2, g = arm_c[0], arm_c[1], arm_c[2], arm_c[3], arm_c[4], arm_c[5]
    f = np.empty((2, P_, N_))
    halves = np.empty((2, P_))
    x = np.empty((3, 2))
    inv = 1.0 / T[r]
    # the Hermite and Jacobi sums of every node at once, the node the innermost index: each node's
    # sums are added in the same order as one node at a time (the same bits), but the loop over the
    # nodes vectorizes where a sum over one node's terms is a chain of dependent additions. Both
    # joints in one pass over a table row, and several terms a pass (all six Hermite terms, the
    # Jacobi terms four at a time): the passes are bound by the stores of the sums, and each term
    # is still added in its place, left to right
    zh, zj = np.empty((3, 2, NP)), np.zeros((3, 2, NP))
    for n in range(3):
        a0, a1, a2, a3, a4, a5 = hw[r, 0, 0], hw[r, 1, 0], hw[r, 2, 0], hw[r, 3, 0], hw[r, 4, 0], hw[r, 5, 0]
        b0, b1, b2, b3, b4, b5 = hw[r, 0, 1], hw[r, 1, 1], hw[r, 2, 1], hw[r, 3, 1], hw[r, 4, 1], hw[r, 5, 1]
        for m in range(NP):
            h0, h1, h2, h3, h4, h5 = Hp[n, 0, m], Hp[n, 1, m], Hp[n, 2, m], Hp[n, 3, m], Hp[n, 4, m], Hp[n, 5, m]
            zh[n, 0, m] = (((((0.0 + h0 * a0) + h1 * a1) + h2 * a2) + h3 * a3) + h4 * a4) + h5 * a5
            zh[n, 1, m] = (((((0.0 + h0 * b0) + h1 * b1) + h2 * b2) + h3 * b3) + h4 * b4) + h5 * b5
        k = 0
        while k + 4 <= K1:
            u0, u1, u2, u3 = U[r, 0, k], U[r, 0, k + 1], U[r, 0, k + 2], U[r, 0, k + 3]
            v0, v1, v2, v3 = U[r, 1, k], U[r, 1, k + 1], U[r, 1, k + 2], U[r, 1, k + 3]
            for m in range(NP):
                q0, q1, q2, q3 = Qp[n, k, m], Qp[n, k + 1, m], Qp[n, k + 2, m], Qp[n, k + 3, m]
                zj[n, 0, m] = (((zj[n, 0, m] + u0 * q0) + u1 * q1) + u2 * q2) + u3 * q3
                zj[n, 1, m] = (((zj[n, 1, m] + v0 * q0) + v1 * q1) + v2 * q2) + v3 * q3
            k += 4
        while k < K1:
            u0, v0 = U[r, 0, k], U[r, 1, k]
            for m in range(NP):
                q0 = Qp[n, k, m]
                zj[n, 0, m] += u0 * q0
                zj[n, 1, m] += v0 * q0
            k += 1
    for m in range(NP):
        scale = 1.0
        for n in range(3):
            for i in range(2):
                x[n, i] = (zj[n, i, m] + zh[n, i, m]) * scale
            scale *= inv
        c2, s2 = math.cos(x[0, 1]), math.sin(x[0, 1])
        if g != 0.0:
            s1, s12 = math.sin(x[0, 0]), math.sin(x[0, 0] + x[0, 1])
        else:
            # the horizontal plane: the gravity terms are g = 0 times these sines, so skipping
            # them (half the libm calls) leaves every torque as it was, up to the sign of a
            # zero, which neither |τ| nor the sign tests of the integration see
            s1 = s12 = 0.0
        w1, w2, dd1, dd2 = x[1, 0], x[1, 1], x[2, 0], x[2, 1]
        m12 = d + b * c2
        p, j = m // N_, m % N_
        f[0, p, j] = (a + 2 * b * c2) * dd1 + m12 * dd2 + (-b * s2 * (2 * w1 + w2) * w2 + g * (k1 * s1 + k2 * s12))
        f[1, p, j] = m12 * dd1 + d * dd2 + (b * s2 * w1**2 + g * k2 * s12)
    for p in range(P_):
        halves[0, p] = half[p] * T[r]
        halves[1, p] = half[p] * T[r]
    _abs_integrals(f, halves, xl, wl, vinv, integ, out)
    out[0] *= inv
    out[1] *= inv


@numba.njit(cache=True, nogil=True)
def _mean_abs_torque_rows(Hp, Qp, hw, T, U, arm_c, half, xl, wl, vinv, integ, out):
    total = np.empty(2)
    for r in range(U.shape[0]):
        _mean_abs_torque_row(Hp, Qp, hw, T, U, r, arm_c, half, xl, wl, vinv, integ, total)
        out[r, 0], out[r, 1] = total[0], total[1]


def mean_abs_torque_rows(Hp, Qp, hw, T, U, arm_c, half, out):
    r"""Mean :math:`|\tau_i|` (N·m, B = 0) of every row, in place in ``out`` (b, 2).

    The torques of Eq. (7) without viscosity at the Gauss–Lobatto nodes of the panels of
    :func:`armtraj._model.viscosity.panel_times` on [0, 1], integrated by the rule of
    :func:`armtraj._model.viscosity.abs_integrals` (exact across sign changes), divided by T.
    ``Hp`` (3, 6, P·12) and ``Qp`` (3, K1, P·12): the Hermite and Jacobi functions' derivatives
    0..2 (normalized time) at the nodes; ``hw`` (b, 6, 2) the Hermite weights (end angles,
    T·velocities, T²·accelerations); ``T`` (b,) durations (s); ``U`` (b, 2, K1); ``arm_c`` (6,)
    a, b, d of the mass matrix, :math:`M_1S_1 + M_2L_1`, :math:`M_2S_2` and g; ``half`` (P,) half
    the panel widths in normalized time (read-only, as the tables of the certificate pass them:
    one specialization serves both).
    """
    _mean_abs_torque_rows(Hp, Qp, hw, T, U, arm_c, half, _XL, _WL, _VANDER_INV, _INTEG, out)


#: How a row's Gomi–Osu fixed point ended (:func:`_converge_row`; PAUSED: its history buffer was full).
FIXED_POINT, NEWTON_FAILED, UPDATES_EXHAUSTED, PAUSED = 0, 1, 2, 3


(_B11, _S11), (_B12, _S12), (_B22, _S22) = GOMI_OSU


@numba.njit(cache=True, nogil=True)
def _set_gomi_osu(P, r, t1, t2):
    """B of Eq. (9) from the mean |τ| (t1, t2) into row r of the parameters (columns 8-11: B11 B12 B21 B22)."""
    P[r, 8] = _B11 + _S11 * t1
    P[r, 9] = P[r, 10] = _B12 + _S12 * t2
    P[r, 11] = _B22 + _S22 * t2


@numba.njit(cache=True, nogil=True)
def _converge_row(
    P,
    c,
    Tn,
    tw,
    Q,
    U,
    r,
    XY,
    tol,
    max_iter,
    final_step,
    gomi,
    tables,
    vtol,
    vmax,
    tau,
    state,
    Uc,
    its,
    hist,
    nhist,
    code,
    v_its,
    v_change,
    solved,
    stop,
    kind,
    info,
):
    r"""Row r converged at this basis size: Newton's method, and with ``gomi`` the Gomi–Osu fixed point.

    The loop of :func:`armtraj._solvers.core.certify_cost` at one basis size: converge U[r] by
    :func:`_newton_row` at the row's B (``P[r, 8:12]``); with ``gomi`` take the mean |τ| of the
    result (:func:`_mean_abs_torque_row`), stop if B(τ) differs from B by at most ``vtol``
    (N·m·s/rad), else mix τ (Anderson, depth 1, as :func:`armtraj._solvers.core.anderson`) and
    set B = B(τ), at most ``vmax`` updates. In place: U, P's B, ``tau`` (b, 2) the mixed mean
    torques, ``state`` (b, 6) (has a previous update, updates so far, its G (2) and residual
    (2)), ``its`` (b,) Newton iterations added, ``hist`` (b, H) / ``nhist`` the costs after each
    iteration, ``code`` (b,) the last Newton stop, ``v_its`` (b,) updates added, ``v_change``
    (b,) the last change, ``solved`` (b, 4) the B of the last Newton solve, ``stop`` (b,)
    FIXED_POINT, NEWTON_FAILED, UPDATES_EXHAUSTED, or PAUSED when the history has no room for
    another Newton solve (read it, and call again with the same state). ``tables``: Hp, Qp, hw,
    T, arm_c, half and the rule's tables of :func:`_mean_abs_torque_row`. A ``kind`` other than
    SOLVE does that one task of :func:`_newton_row` instead.
    """
    Hp, Qp, hw, T, arm_c, half, xl, wl, vinv, integ = tables
    its1 = np.zeros(U.shape[0], np.int64)
    G = np.empty(2)
    while True:
        if kind == SOLVE and nhist[r] + max_iter > hist.shape[1] and nhist[r] > 0:
            stop[r] = PAUSED  # no room for another Newton history: the caller resumes
            return
        if kind == SOLVE:
            for e in range(4):
                solved[r, e] = P[r, 8 + e]
        ok = _newton_row(P, c, Tn, tw, Q, U, r, XY, tol, max_iter, final_step, Uc, its1, code, hist, nhist, kind, info)
        if kind != SOLVE:
            stop[r] = FIXED_POINT
            return
        its[r] += its1[r]
        if not ok:
            stop[r] = NEWTON_FAILED
            return
        if not gomi:
            stop[r] = FIXED_POINT
            return
        _mean_abs_torque_row(Hp, Qp, hw, T, U, r, arm_c, half, xl, wl, vinv, integ, G)
        ch = max(
            abs(_B11 + _S11 * G[0] - P[r, 8]),
            abs(_B12 + _S12 * G[1] - P[r, 9]),
            abs(_B12 + _S12 * G[1] - P[r, 10]),
            abs(_B22 + _S22 * G[1] - P[r, 11]),
        )
        v_change[r] = ch
        fin = ch <= vtol
        # Anderson mixing of depth 1 (armtraj._solvers.core.anderson): the secant step on the residual
        r0, r1 = G[0] - tau[r, 0], G[1] - tau[r, 1]
        n0, n1 = G[0], G[1]
        if state[r, 0] > 0 and not fin:
            d0, d1 = r0 - state[r, 4], r1 - state[r, 5]
            den = d0 * d0 + d1 * d1
            if den > 0:
                gam = (d0 * r0 + d1 * r1) / den
                c0, c1 = G[0] - gam * (G[0] - state[r, 2]), G[1] - gam * (G[1] - state[r, 3])
                if math.isfinite(c0) and math.isfinite(c1) and c0 >= 0 and c1 >= 0:
                    n0, n1 = c0, c1
        state[r, 0] = 1.0
        state[r, 2], state[r, 3], state[r, 4], state[r, 5] = G[0], G[1], r0, r1
        tau[r, 0], tau[r, 1] = n0, n1
        _set_gomi_osu(P, r, n0, n1)
        if fin:
            stop[r] = FIXED_POINT
            return
        v_its[r] += 1
        state[r, 1] += 1.0
        if state[r, 1] >= vmax:
            stop[r] = UPDATES_EXHAUSTED
            return


#: How a row of :func:`certify_rows` ended (the core turns these into statuses and messages):
#: Newton's method failed, the viscosity updates ran out, not certified (``certify`` off),
#: certified, enriched at the largest size without meeting the tolerance, converged (a plan that
#: only converges: :meth:`armtraj._solvers.kernels.stacked.StackedStage.newton`), or not finished
#: because it needs a size beyond the tables given (the caller runs it again with more).
END_NEWTON, END_VISCOSITY, END_NOT_CERTIFIED, END_CERTIFIED, END_AT_LARGEST, END_CONVERGED, END_MORE_SIZES = (
    0,
    1,
    2,
    3,
    4,
    5,
    6,
)

#: The entries of the ``plan`` of :func:`certify_rows` (one float array, so one type).
PLAN = (
    "tol",
    "max_iter",
    "final_step",
    "gomi",
    "certify",
    "enrich",
    "converge_only",
    "cost_tol",
    "tol_gomi",
    "viscosity_tol",
    "viscosity_max_iter",
    "sizes",
)

# the phases of one row's certificate (see _certify_row)
_CONVERGE, _STEP, _CONVERGE_ENRICHED, _COST, _CHECK, _DONE = 0, 1, 2, 3, 4, 5


@numba.njit(cache=True, nogil=True)
def _append(buf, n, hist, nh):
    """buf[n:n + nh] = hist[0, :nh], buf grown (doubled) when full; returns (buf, n + nh)."""
    if n + nh > buf.shape[0]:
        new = np.empty(max(2 * buf.shape[0], n + nh))
        for j in range(n):  # a loop, not new[:n] = buf[:n] (see _derivative_row)
            new[j] = buf[j]
        buf = new
    for j in range(nh):
        buf[n + j] = hist[0, j]
    return buf, n + nh


@numba.njit(cache=True, nogil=True, inline="always")
def _certify_row(r, P, knots, T, Tn, U0, tau, lv, plan, XY, mt, out_i, out_f, Uout, solved_out, buf, nbuf):
    """The cost certificate of row r (see :func:`certify_rows`); returns (buf, nbuf), its history appended.

    A loop over phases, each one call of :func:`_converge_row` (the one call site of the Newton
    loop and, through it, of the assembly) at the basis size it needs: converge at the level's
    size (Newton's method, with the Gomi–Osu rule the fixed point around it), take the enrichment
    step to the next size, converge the enriched solution (Gomi–Osu), evaluate a cost, check that
    the result is a minimum. The row works on one-row copies of its data.
    """
    sizes, off, Qf, Hbf, wf, Hpf, Qpf, halff = lv
    arm_c, xl, wl, vinv, integ = mt
    tol, max_iter, final_step = plan[0], int(plan[1]), plan[2] != 0.0
    gomi, certify, enrich, only = plan[3] != 0.0, plan[4] != 0.0, plan[5] != 0.0, plan[6] != 0.0
    cost_tol, tol_gomi, vtol, vmax = plan[7], plan[8], plan[9], int(plan[10])
    # the sizes of the certificate; the tables may hold only the first few (the rest are built
    # when a row needs them: their tables cost more than most solves)
    L = int(plan[11])
    # copies by element loops, not slices (see _derivative_row)
    P1 = np.empty((1, P.shape[1]))
    for j in range(P.shape[1]):
        P1[0, j] = P[r, j]
    # the Hermite weights: the knot states times T^m, as _basis.jacobi.hermite_weights makes them
    hw1 = np.empty((1, 6, 2))
    for j in range(6):
        scale = 1.0 if j % 3 == 0 else T[r] if j % 3 == 1 else T[r] * T[r]
        for i in range(2):
            hw1[0, j, i] = knots[r, j, i] if j % 3 == 0 else knots[r, j, i] * scale
    T1 = np.empty(1)
    T1[0] = T[r]
    Tn1 = np.empty((1, 4))
    for j in range(4):
        Tn1[0, j] = Tn[r, j]
    tau1 = np.empty((1, 2))
    tau1[0, 0], tau1[0, 1] = tau[r, 0], tau[r, 1]
    state1 = np.zeros((1, 6))
    its1, v_its1, code1, stop1 = (
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
    )
    v_ch1 = np.empty(1)
    v_ch1[0] = out_f[r, 2]
    solved1 = np.empty((1, 4))
    for e in range(4):
        solved1[0, e] = P[r, 8 + e]
    hist1 = np.empty((1, max(4 * max_iter, 64)))
    nhist1 = np.zeros(1, np.int64)
    info = np.zeros((1, 4))
    U1 = np.empty((1, 2, U0.shape[2]))
    for i in range(2):
        for k in range(U0.shape[2]):
            U1[0, i, k] = U0[r, i, k]
    U2 = U1
    # the row of the one-row arrays: an int64, not the literal 0 (a literal argument would be
    # another specialization of every routine below, compiled again)
    row = np.int64(0)
    lev, at = 0, 0  # the level of the loop (K = sizes[lev], K2 = sizes[lev + 1]); U1's level
    phase, first, resume, enriched_cost = _CONVERGE, True, False, False
    end, rec_cost, rec_change, c_K, ch = END_NEWTON, math.nan, math.nan, 0.0, 0.0
    cur = -1
    # placeholders of the types the level's tables have, set at the first pass
    Q = Qf[0:0].reshape((4, 0, 1))
    Hp, Qp, half = Hpf[0:0].reshape((3, 6, 0)), Qpf[0:0].reshape((3, 1, 0)), halff[0:0]
    c1, tw1, Uc1 = np.empty((1, 4, 2, 0)), np.empty((1, 0)), np.empty((1, 2, 1))
    while phase != _DONE:
        want = lev + 1 if phase == _STEP else at
        if want >= sizes.shape[0]:
            end = END_MORE_SIZES
            break
        if want != cur:
            # the basis tables of this size and the row's fixed (Hermite) part at its nodes
            K1 = sizes[want] + 1
            o0, o1, o2, o3, o4, o5 = off[want, 0], off[want, 1], off[want, 2], off[want, 3], off[want, 4], off[want, 5]
            e0, e1, e2, e3, e4, e5 = (
                off[want + 1, 0],
                off[want + 1, 1],
                off[want + 1, 2],
                off[want + 1, 3],
                off[want + 1, 4],
                off[want + 1, 5],
            )
            M = e2 - o2
            Q = Qf[o0:e0].reshape((4, M, K1))
            Hb = Hbf[o1:e1].reshape((4, M, 6))
            NPn = (e3 - o3) // 18
            Hp, Qp, half = Hpf[o3:e3].reshape((3, 6, NPn)), Qpf[o4:e4].reshape((3, K1, NPn)), halff[o5:e5]
            c1, tw1, Uc1 = np.empty((1, 4, 2, M)), np.empty((1, M)), np.empty((1, 2, K1))
            for n in range(4):
                for i in range(2):
                    for m in range(M):
                        z = 0.0
                        for j in range(6):
                            z += Hb[n, m, j] * hw1[0, j, i]
                        c1[0, n, i, m] = z * Tn[r, n]
            for m in range(M):
                tw1[0, m] = T[r] * wf[o2 + m]
            cur = want
        tables = (Hp, Qp, hw1, T1, arm_c, half, xl, wl, vinv, integ)
        kind = SOLVE
        Uw = U1
        if phase == _STEP:
            kind = STEP
            U2 = np.zeros((1, 2, sizes[lev + 1] + 1))
            for i in range(2):
                for k in range(min(U1.shape[2], U2.shape[2])):
                    U2[0, i, k] = U1[0, i, k]
            Uw = U2
        elif phase == _COST:
            kind = COST_ONLY
        elif phase == _CHECK:
            kind = CHECK
        elif not resume:
            state1[0, :] = 0.0  # a new fixed point: no Anderson history, no updates yet
        nhist1[0] = 0
        stop1[0] = PAUSED
        _converge_row(
            P1,
            c1,
            Tn1,
            tw1,
            Q,
            Uw,
            row,
            XY,
            tol,
            max_iter,
            final_step,
            gomi,
            tables,
            vtol,
            vmax,
            tau1,
            state1,
            Uc1,
            its1,
            hist1,
            nhist1,
            code1,
            v_its1,
            v_ch1,
            solved1,
            stop1,
            kind,
            info,
        )
        buf, nbuf = _append(buf, nbuf, hist1, nhist1[0])
        resume = stop1[0] == PAUSED  # the history buffer was full: go on where it stopped
        if resume:
            continue
        if phase == _CONVERGE or phase == _CONVERGE_ENRICHED:
            if stop1[0] == NEWTON_FAILED or stop1[0] == UPDATES_EXHAUSTED:
                end = END_NEWTON if stop1[0] == NEWTON_FAILED else END_VISCOSITY
                phase, enriched_cost = _COST, False
            elif phase == _CONVERGE_ENRICHED:
                phase, enriched_cost = _COST, True
            elif first and not certify:
                end, phase, enriched_cost = END_NOT_CERTIFIED, _COST, False
            elif only:
                end, phase = END_CONVERGED, _DONE
            else:
                phase = _STEP
            first = False
        elif phase == _STEP:
            its1[0] += 1
            c0, dec, c1v, failed = info[0, 0], info[0, 1], info[0, 2], info[0, 3] != 0.0
            predicted, drop = 0.5 * dec, c0 - c1v
            big = math.nan if math.isnan(predicted) or math.isnan(drop) else max(predicted, drop)
            change = big / (math.nan if math.isnan(c1v) else max(c1v, 1e-300))
            # a step that changes the cost only at rounding level counts as descending
            good = (not failed) and c1v <= c0 * (1 + 1e-13) and math.isfinite(c1v)
            last = lev == L - 2
            cert = good and change <= cost_tol
            if cert or last:
                end = END_CERTIFIED if cert else END_AT_LARGEST
                if not enrich or not gomi:
                    if enrich and good:
                        U1, at, rec_cost, rec_change = Uc1.copy(), lev + 1, c1v, change
                    else:
                        rec_cost, rec_change = c0, change if good else math.nan
                    phase = _CHECK
                elif not good:
                    end, rec_cost, rec_change, phase = END_AT_LARGEST, c0, math.nan, _CHECK
                else:
                    # B moves with K: bring the enriched solution to its own fixed point; the cost
                    # change counts that move too
                    c_K, ch = c0, change
                    U1, at, phase = Uc1.copy(), lev + 1, _CONVERGE_ENRICHED
            else:
                U1 = Uc1.copy() if good else U2
                lev += 1
                at = lev
                phase = _CONVERGE if gomi or not good else _STEP
        elif phase == _COST:
            rec_cost = info[0, 0]
            phase = _DONE
            if enriched_cost:
                t2 = abs(rec_cost - c_K) / max(rec_cost, 1e-300)
                total = t2 if t2 > ch else ch
                if total <= tol_gomi or lev == L - 2:
                    end = END_CERTIFIED if total <= cost_tol else END_AT_LARGEST
                    rec_change, phase = total, _CHECK
                else:
                    lev += 1  # carried: the next level re-converges it at this size
                    phase = _CONVERGE
        else:  # _CHECK
            out_f[r, 3], out_f[r, 4], out_f[r, 5] = info[0, 0], info[0, 1], info[0, 2]
            phase = _DONE
    out_i[r, 0], out_i[r, 1], out_i[r, 2], out_i[r, 3], out_i[r, 4] = end, lev, at, its1[0], v_its1[0]
    out_i[r, 5] = code1[0]
    out_f[r, 0], out_f[r, 1], out_f[r, 2] = rec_cost, rec_change, v_ch1[0]
    for i in range(2):
        for k in range(Uout.shape[2]):
            Uout[r, i, k] = U1[0, i, k] if k < U1.shape[2] else 0.0
    for e in range(4):
        P[r, 8 + e] = P1[0, 8 + e]
        solved_out[r, e] = solved1[0, e]
    tau[r, 0], tau[r, 1] = tau1[0, 0], tau1[0, 1]
    return buf, nbuf


#: The tasks of the one driver :func:`_rows`.
DERIVATIVES, CERTIFY = 0, 1


# One driver for the derivatives and the certificate (and Newton's method, a plan of it): every
# driver links and optimizes its own copy of the generated expressions (10-15 s of first compile
# each), so the stacked kernel has one, told by ``task`` what to do; the wrappers pass
# placeholders of the same types for the arguments a task does not use, so that one
# specialization serves every call.
@numba.njit(cache=True, nogil=True)
def _rows(
    task, P, c, Tn, tw, Q, U, XY, mode, cost, grad, H, knots, T, tau, lv, plan, mt, out_i, out_f, Uout, solved_out, hoff
):
    buf = np.empty(64)
    if task == DERIVATIVES:
        for r in range(U.shape[0]):
            if mode == COST:
                _cost_row(P, c, Tn, tw, Q, U, r, cost, r)
            else:
                _derivative_row(P, c, Tn, tw, Q, U, r, mode, XY, cost, grad, H, r)
        return buf[:0]
    nbuf = np.int64(0)  # not a literal 0: that would compile _append a second time
    hoff[0] = 0
    for r in range(U.shape[0]):
        buf, nbuf = _certify_row(
            r, P, knots, T, Tn, U, tau, lv, plan, XY, mt, out_i, out_f, Uout, solved_out, buf, nbuf
        )
        hoff[r + 1] = nbuf
    return buf[:nbuf]


def _readonly(a):
    a.setflags(write=False)
    return a


#: The arguments c, tw and Q of :func:`_rows` for a CERTIFY call (unused, the same types).
_NO_C, _NO_TW, _NO_Q = np.zeros((0, 4, 2, 1)), np.zeros((0, 1)), _readonly(np.zeros((4, 1, 1)))
#: The arguments of :func:`_rows` from ``hw`` on, for a DERIVATIVES call (unused, the same types).
_E = _readonly(np.zeros(0))
_NO_CERTIFY = (
    np.zeros((0, 6, 2)),
    np.zeros(0),
    np.zeros((0, 2)),
    (_readonly(np.zeros(1, np.int64)), _readonly(np.zeros((2, 6), np.int64)), _E, _E, _E, _E, _E, _E),
    np.zeros(len(PLAN)),
    (np.zeros(6), _XL, _WL, _VANDER_INV, _INTEG),
    np.zeros((0, 6), np.int64),
    np.zeros((0, 6)),
    np.zeros((0, 2, 1)),
    np.zeros((0, 4)),
    np.zeros(1, np.int64),
)


def certify_rows(P, knots, T, Tn, U0, tau, lv, plan, arm_c, K_max):
    r"""The cost certificate by basis enrichment, every row in one compiled call.

    The algorithm of :func:`armtraj._solvers.core.certify_cost` (its docstring has the rules;
    its Python loop is the reference, tests/test_stacked.py checks that the two agree), row by
    row: Newton's method at the first size (with the Gomi–Osu rule, the viscosity fixed point
    around it, Anderson-mixed), then per level the enrichment step to the next size, until the
    step changes the cost by at most ``cost_tol``; then the minimum check.

    Inputs (b rows): ``P`` (b, 13) the parameters with each row's (starting) B, updated in place
    to the final B; ``knots`` (b, 6, 2) the angles, velocities and accelerations at the start and
    at the end (rad, rad/s, rad/s²); ``T`` (b,) durations (s); ``Tn`` (b, 4)
    :math:`T^{-n}`; ``U0`` (b, 2, K0 + 1) the start at the first size; ``tau`` (b, 2) the mean
    torques B is made of (Gomi–Osu), updated in place; ``lv`` the basis tables of the sizes
    (:func:`armtraj._solvers.kernels.stacked.level_tables`); ``plan`` (see :data:`PLAN`);
    ``arm_c`` as for :func:`mean_abs_torque_rows`; ``K_max`` the largest size.

    Returns ``(ints, floats, U, solved_B, history, offsets)``: ``ints`` (b, 6) how the row ended
    (END_*), its level, the level of its solution, Newton iterations (enrichment steps count one
    each), viscosity updates, the last Newton stop code; ``floats`` (b, 6) the cost, the relative
    cost change of the certificate (NaN if none), the last change of B, and of the minimum check
    the cost by the Hessian's expressions, 1 if the Hessian is positive definite (else 0) and the
    cost of the angle-jerk trajectory (NaN where not checked); ``U`` (b, 2, K_max + 1) the solution,
    zero-padded; ``solved_B`` (b, 4) the B of the last Newton solve; the costs after each Newton
    iteration, row j's ``history[offsets[j]:offsets[j + 1]]``.
    """
    b = len(U0)
    out_i = np.zeros((b, 6), np.int64)
    out_f = np.empty((b, 6))
    out_f.fill(math.nan)
    out_f[:, 2] = 0.0
    Uout = np.empty((b, 2, int(K_max) + 1))
    solved = np.empty((b, 4))
    hoff = np.zeros(b + 1, np.int64)
    # C-contiguous and writable, whatever the caller's layout (np.concatenate keeps its inputs'
    # order): another layout would be another specialization, compiled inside a solve
    U0, knots, T, Tn = _c_writable(U0), _c_writable(knots), _c_writable(T), _c_writable(Tn)
    # writable, as mean_abs_torque_rows passes them: one specialization of the mean |tau| serves both
    mt = (_c_writable(arm_c), _XL, _WL, _VANDER_INV, _INTEG)
    hist = _rows(
        CERTIFY,
        P,
        _NO_C,
        Tn,
        _NO_TW,
        _NO_Q,
        U0,
        _XY,
        EXACT,
        _NO_COST,
        _NO_GRADIENT,
        _NO_HESSIAN,
        knots,
        T,
        tau,
        lv,
        plan,
        mt,
        out_i,
        out_f,
        Uout,
        solved,
        hoff,
    )
    return out_i, out_f, Uout, solved, hist, hoff


#: Every compiled driver.
LOOPS = (_rows, spd_solve_rows, _mean_abs_torque_rows)


def compiled_functions() -> tuple:
    """Every compiled function a solve can call: the generated loops, these drivers and the mean |τ|."""
    return tuple(gen.LOOPS) + LOOPS + (_abs_integrals,)


def compile_all() -> None:
    """Compile every kernel now (or load it from Numba's cache), by calling each on a tiny input.

    Calling, not ``compile(signature)``: the drivers are specialized on the argument types the
    solvers pass, which a call reproduces exactly, down to the read-only basis tables (a writable
    array is another type, and would leave the solvers' own specialization to compile in the
    first solve; tests/test_dense_loops.py checks that a solve adds none). A no-op cost under
    ``NUMBA_DISABLE_JIT=1``.
    """
    compile_shared()
    compile_driver()
    compile_helpers()


def compile_shared() -> None:
    """Compile (or load) what the piecewise kernel's driver calls too: the generated expressions
    and :func:`_hessian_row` with this kernel's types. Apart from :func:`compile_driver` so that
    another process can compile the piecewise kernel meanwhile without compiling either of these
    with other types at the same moment (:func:`armtraj._solvers.kernels.compile_all`)."""
    gen.compile_all(gen.NEWTON_LOOPS)
    M, K1 = 3, 2
    _hessian_row(
        np.zeros((54, 1, M)),
        np.ones((1, M)),
        np.ones((1, 4)),
        _readonly(np.zeros((4, M, K1))),
        0,
        EXACT,
        _XY,
        np.empty((1, 2 * K1, 2 * K1)),
        0,
    )


def compile_helpers() -> None:
    """Compile (or load) the drivers beside :func:`_rows`: the batched SPD solve, the mean |τ| and
    the |τ| integration rule. They call, with the same types, functions that :func:`_rows` calls
    too (one specialization each; tests/test_dense_loops.py checks it), so another process may
    compile them while this one compiles :func:`compile_driver`."""
    b, K1 = 1, 2
    U, grad = np.zeros((b, 2, K1)), np.empty((b, 2 * K1))
    spd_solve_rows(np.eye(2 * K1)[None].copy(), grad, np.empty((b, 2 * K1)), np.empty(b, bool))
    n_nodes = len(_XL)
    Hp, Qp = _readonly(np.zeros((3, 6, n_nodes))), _readonly(np.zeros((3, K1, n_nodes)))
    mean_abs_torque_rows(
        Hp, Qp, np.zeros((b, 6, 2)), np.ones(b), U, np.zeros(6), _readonly(np.ones(1)), np.empty((b, 2))
    )
    abs_integrals(np.ones((1, 1, 12)), np.ones((1, 1)))


def compile_driver() -> None:
    """Compile (or load) the driver :func:`_rows` (most of the first compile): one call of each of
    its tasks, the cost, the derivatives and the certificate (one specialization)."""
    b, K1, M = 1, 2, 3
    P, c, Tn = np.ones((b, 13)), np.zeros((b, 4, 2, M)), np.ones((b, 4))
    tw, Q, U = np.ones((b, M)), _readonly(np.zeros((4, M, K1))), np.zeros((b, 2, K1))
    cost, grad, H = np.empty(b), np.empty((b, 2 * K1)), np.empty((b, 2 * K1, 2 * K1))
    cost_rows(P, c, Tn, tw, Q, U, cost)
    derivative_rows(P, c, Tn, tw, Q, U, EXACT, cost, grad, H)
    n_nodes = len(_XL)
    Hp, Qp, half = _readonly(np.zeros((3, 6, n_nodes))), _readonly(np.zeros((3, K1, n_nodes))), np.ones(1)
    # one level of K = 1 with M nodes, and the certificate run on it to the first enrichment step
    w = np.full(M, 1.0 / M)
    flats = (Q.ravel(), np.zeros(4 * M * 6), w, Hp.ravel(), Qp.ravel(), half)
    off = np.zeros((3, 6), np.int64)
    off[1] = [len(f) for f in flats]
    off[2] = 2 * off[1]
    lv = (
        _readonly(np.array([K1 - 1, K1 - 1], np.int64)),
        _readonly(off),
        *(_readonly(np.concatenate([f, f])) for f in flats),
    )
    plan = np.array([1e-12, 1, 1, 1, 1, 1, 0, 1e-9, 1e-10, 1e-12, 1, 2], float)
    certify_rows(P, np.zeros((b, 6, 2)), np.ones(b), Tn, U, np.zeros((b, 2)), lv, plan, np.zeros(6), K1 - 1)
