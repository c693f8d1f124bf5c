r"""Compiled loops of the stacked kernel: cost, gradient, Hessian and the SPD solve, row by row.

One Numba function per task, each a loop over the rows (movements) of a batch
around a loop over the quadrature nodes; the expressions at a node are the generated ``*_loop`` functions of
:mod:`armtraj._basis._generated.euler_poisson`. The same functions run as
plain Python under ``NUMBA_DISABLE_JIT=1`` (what the coverage run sees).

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

__all__ = ["cost_rows", "derivative_rows", "spd_solve_rows", "newton_rows", "mean_abs_torque_rows",
           "fixed_point_rows", "LOOPS", "compile_all", "compiled_functions"]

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


@numba.njit(cache=True, nogil=True)
def _states(c, Tn, Q, U, r, q):
    """Fill q (4, 2, 1, M) with the joint-angle derivatives of row r at the nodes."""
    K1 = U.shape[2]
    M = Q.shape[1]
    for n in range(4):
        for i in range(2):
            for m in range(M):
                z = 0.0
                for k in range(K1):
                    z += U[r, i, k] * Q[n, m, k]
                q[n, i, 0, m] = c[r, n, i, m] + z * Tn[r, n]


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
        out[:2] = td
        out[2:] = gr
    y = np.zeros((8, M))               # sum_l tau'_l grad tau'_l, scaled by T w_m T^-n
    s = 0.0
    for m in range(M):
        t0, t1 = out[0, 0, m], out[1, 0, m]
        s += tw[r, m] * (t0 * t0 + t1 * t1)
        for e in range(8):
            y[e, m] = (out[2 + e, 0, m] * t0 + out[10 + e, 0, m] * t1) * tw[r, m] * Tn[r, e // 2]
    cost[o] = 0.5 * s
    for i in range(2):
        for k in range(K1):
            g = 0.0
            for n in range(4):
                for m in range(M):
                    g += y[2 * n + i, m] * Q[n, m, k]
            grad[o, i * K1 + k] = g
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
    P_{(n,i),(n',i')}(m)\, Q^{(n')}_{mk}`: a small loop builds Z, one matrix product (BLAS) per
    joint does the bulk of the arithmetic (three times the speed of the rank-8 updates it replaced).
    """
    K1 = Q.shape[2]
    M = Q.shape[1]
    N = 2 * K1
    Pm = np.empty((M, 8, 8))
    for m in range(M):
        # the scaled symmetric point matrix at node m
        if mode == EXACT:
            for j in range(XY.shape[0]):
                x, z = XY[j, 0], XY[j, 1]
                v = out[18 + j, 0, m] * tw[r, m] * Tn[r, x // 2] * Tn[r, z // 2]
                Pm[m, x, z] = v
                Pm[m, z, x] = v
        else:
            for x in range(8):
                for z in range(x, 8):
                    v = (out[2 + x, 0, m] * out[2 + z, 0, m] + out[10 + x, 0, m] * out[10 + z, 0, m]) \
                        * tw[r, m] * Tn[r, x // 2] * Tn[r, z // 2]
                    Pm[m, x, z] = v
                    Pm[m, z, x] = v
    Qs = Q.reshape(4 * M, K1)
    Z = np.empty((4 * M, N))
    for i in range(2):
        for n in range(4):
            for m in range(M):
                row = n * M + m
                for i2 in range(2):
                    p0, p1 = Pm[m, 2 * n + i, i2], Pm[m, 2 * n + i, 2 + i2]
                    p2, p3 = Pm[m, 2 * n + i, 4 + i2], Pm[m, 2 * n + i, 6 + i2]
                    for k in range(K1):
                        Z[row, i2 * K1 + k] = p0 * Q[0, m, k] + p1 * Q[1, m, k] + p2 * Q[2, m, k] + p3 * Q[3, m, k]
        Hi = np.dot(Qs.T, Z)                         # (K1, N): the rows of joint i
        for a in range(K1):
            for b in range(i * K1 + a, N):           # the upper triangle, mirrored below
                H[o, i * K1 + a, b] = Hi[a, b]
                H[o, b, i * K1 + a] = Hi[a, b]


@numba.njit(cache=True, nogil=True)
def _cholesky(A, L):
    """L L^T = A (N, N) in place in L; False if A is not (numerically) positive definite."""
    N = A.shape[0]
    for j in range(N):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, N):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@numba.njit(cache=True, nogil=True)
def _spd_solve_row(H, g, r, step, ok):
    """step[r] = -H[r]⁻¹g[r] if H[r] is positive definite (ok[r] True); else 0 (ok[r] False)."""
    N = g.shape[1]
    d = np.empty(N)
    for a in range(N):
        d[a] = math.sqrt(max(H[r, a, a], 1e-300))
    A = np.empty((N, N))
    for a in range(N):
        for b in range(N):
            A[a, b] = H[r, a, b] / d[a] / d[b]
    L = np.empty((N, N))
    if not _cholesky(A, L):
        ok[r] = False
        for a in range(N):
            step[r, a] = 0.0
        return
    ok[r] = True
    y = np.empty(N)
    for a in range(N):
        t = g[r, a] / d[a]
        for k in range(a):
            t -= L[a, k] * y[k]
        y[a] = t / L[a, a]
    for a in range(N - 1, -1, -1):
        t = y[a]
        for k in range(a + 1, N):
            t -= L[k, a] * y[k]
        y[a] = t / L[a, a]
    for a in range(N):
        step[r, a] = -y[a] / d[a]


# One driver per task, a plain loop over the rows. No prange: a parallel twin of each driver
# (Numba's cache cannot hold one function compiled both ways, so it would be a second function)
# doubled the first compile (+15 s for the Hessian alone, which inlines the generated
# expressions), and for the one or few rows of a solve its thread start-up cost more than the
# work. Batches use the cores through processes (armtraj._parallel.map_chunks).


def cost_rows(P, c, Tn, tw, Q, U, cost):
    """cost (b,) of every row, in place."""
    derivative_rows(P, c, Tn, tw, Q, U, COST, cost, _NO_GRADIENT, _NO_HESSIAN)


def derivative_rows(P, c, Tn, tw, Q, U, mode, cost, grad, H):
    """cost (b,), gradient (b, N) and, unless ``mode`` is GRADIENT, the Hessian (b, N, N)
    (EXACT or GAUSS_NEWTON) of every row, in place (COST: the cost alone)."""
    U = np.require(U, dtype=float, requirements=["C", "W"])
    _rows(DERIVATIVES, P, c, Tn, tw, Q, U, _XY, mode, cost, grad, H, 0.0, 0, False, False, *_NO_LEVEL)


@numba.njit(cache=True, nogil=True)
def spd_solve_rows(H, g, step, ok):
    """step = -H⁻¹g for every row whose H (b, N, N) is positive definite (ok True); else step 0, ok False.

    The matrix is scaled to unit diagonal first (the Jacobi functions of different orders have
    very different norms), so that the factorization's test of definiteness does not depend on it.
    """
    for r in range(H.shape[0]):
        _spd_solve_row(H, g, r, step, ok)


#: Why a row's Newton iteration stopped (:func:`newton_rows`; the messages are in
#: :mod:`armtraj._solvers.kernels.stacked`).
CONVERGED, SINGULAR, LINE_SEARCH, MAX_ITER = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def _newton_row(P, c, Tn, tw, Q, U, r, XY, tol, max_iter, final_step, Uc, its, code, hist, nhist):
    """Newton's method on row r, U[r] updated in place; True when it converged (see :func:`newton_rows`)."""
    K1 = U.shape[2]
    N = 2 * K1
    cost, grad, H = np.empty(2), np.empty((2, N)), np.empty((2, N, N))
    steps, ok = np.empty((2, N)), np.empty(2, np.bool_)
    c_new = np.empty(1)
    for it in range(1, max_iter + 1):
        # o = 0: the exact Hessian; o = 1, where that is not positive definite or its step does not
        # descend: the Gauss-Newton matrix with a ridge of 1e-14 of its mean diagonal, with the exact
        # gradient (the Gauss-Newton call recomputes it by other expressions). One call site for
        # both: each call site inlines the whole assembly, seconds of first compile.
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
            if o == 1 or (ok[0] and gs < 0.0):
                break
        if not ok[o]:
            its[r], code[r] = it, SINGULAR
            return False
        step = steps[o]
        base, dec = cost[0], -gs
        last = dec <= tol * max(base, 1e-300)
        if last and not final_step:
            its[r], code[r] = it - 1, CONVERGED
            hist[r, nhist[r]] = base
            nhist[r] += 1
            return True
        # backtracking (Armijo) line search on the cost; a final step is taken unless it raises
        # the cost beyond rounding (its decrement is tiny, so the Armijo test is at rounding's mercy)
        lam = 1.0
        while True:
            for i in range(2):
                for k in range(K1):
                    Uc[r, i, k] = U[r, i, k] + lam * step[i * K1 + k]
            _cost_row(P, c, Tn, tw, Q, Uc, r, c_new, 0)
            if c_new[0] <= base - 1e-4 * lam * dec or lam < 1e-10:
                break
            if last:
                if c_new[0] <= base * (1 + 1e-13):
                    break
                lam = 0.0                    # give up: the final step is not taken
                break
            lam *= 0.5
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


def newton_rows(P, c, Tn, tw, Q, U, tol, max_iter, final_step, its, done, code, hist, nhist):
    r"""Newton's method with a backtracking line search on every row, U (b, 2, K1) updated in place.

    The algorithm of :func:`armtraj._solvers.core.newton` (its docstring has the rules), one row
    at a time in one compiled call: per iteration the exact Hessian's step where the Hessian is
    positive definite and the step descends, else the Gauss–Newton step with a ridge of 1e-14 of
    its mean diagonal; the row stops when the Newton decrement :math:`-g^\top p` is at most
    ``tol`` times the cost (the step then taken too if ``final_step``). Outputs per row:
    ``its`` (b,) iterations, ``done`` (b,) converged, ``code`` (b,) why it stopped (CONVERGED,
    SINGULAR, LINE_SEARCH, MAX_ITER), ``hist`` (b, max_iter) the cost after each iteration, of
    which the first ``nhist`` (b,) are set.
    """
    b = U.shape[0]
    stop = np.full(b, PAUSED, np.int64)
    its[:] = 0
    _rows(CONVERGE, P, c, Tn, tw, Q, U, _XY, EXACT, _NO_COST, _NO_GRADIENT, _NO_HESSIAN, float(tol), int(max_iter),
          bool(final_step), False, _NO_TABLES, 0.0, 0, np.zeros((b, 2)), np.zeros((b, 6)), its, hist, nhist, code,
          np.zeros(b, np.int64), np.zeros(b), np.empty((b, 4)), stop)
    done[:] = stop == FIXED_POINT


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
    # nodes vectorizes where a sum over one node's terms is a chain of dependent additions
    zh, zj = np.zeros((3, 2, NP)), np.zeros((3, 2, NP))
    for n in range(3):
        for i in range(2):
            for j in range(6):
                w = hw[r, j, i]
                for m in range(NP):
                    zh[n, i, m] += Hp[n, j, m] * w
            for k in range(K1):
                u = U[r, i, k]
                for m in range(NP):
                    zj[n, i, m] += u * Qp[n, k, m]
    for m in range(NP):
        scale = 1.0
        for n in range(3):
            for i in range(2):
                x[n, i] = (zj[n, i, m] + zh[n, i, m]) * scale
            scale *= inv
        c2, s2 = math.cos(x[0, 1]), math.sin(x[0, 1])
        s1, s12 = math.sin(x[0, 0]), math.sin(x[0, 0] + x[0, 1])
        w1, w2, dd1, dd2 = x[1, 0], x[1, 1], x[2, 0], x[2, 1]
        m12 = d + b * c2
        p, j = m // N_, m % N_
        f[0, p, j] = (a + 2 * b * c2) * dd1 + m12 * dd2 + (-b * s2 * (2 * w1 + w2) * w2 + g * (k1 * s1 + k2 * s12))
        f[1, p, j] = m12 * dd1 + d * dd2 + (b * s2 * w1 ** 2 + g * k2 * s12)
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
    the panel widths in normalized time.
    """
    _mean_abs_torque_rows(Hp, Qp, hw, T, U, arm_c, half, _XL, _WL, _VANDER_INV, _INTEG, out)


#: How a row's Gomi–Osu fixed point ended (:func:`fixed_point_rows`).
FIXED_POINT, NEWTON_FAILED, UPDATES_EXHAUSTED, PAUSED = 0, 1, 2, 3



def _readonly(a):
    a.setflags(write=False)
    return a


#: The tables of :func:`fixed_point_rows` for Newton's method alone (unused then, but of the same
#: types, read-only where the solvers' are: one specialization serves both).
_NO_TABLES = (_readonly(np.zeros((3, 1, 6))), _readonly(np.zeros((3, 1, 1))), np.zeros((1, 6, 2)), np.ones(1),
              np.zeros(6), np.ones(1), _XL, _WL, _VANDER_INV, _INTEG)
#: The arguments of :func:`_rows` from ``tables`` on, for a DERIVATIVES call (unused, the same types).
_NO_LEVEL = (_NO_TABLES, 0.0, 0, np.zeros((0, 2)), np.zeros((0, 6)), np.zeros(0, np.int64), np.zeros((0, 1)),
             np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 4)),
             np.zeros(0, np.int64))

(_B11, _S11), (_B12, _S12), (_B22, _S22) = GOMI_OSU


@numba.njit(cache=True, nogil=True)
def _set_gomi_osu(P, r, t1, t2):
    """B of Eq. (9) from the mean |τ| (t1, t2) into row r of the parameters (columns 8-11: B11 B12 B21 B22)."""
    P[r, 8] = _B11 + _S11 * t1
    P[r, 9] = P[r, 10] = _B12 + _S12 * t2
    P[r, 11] = _B22 + _S22 * t2


@numba.njit(cache=True, nogil=True)
def _converge_row(P, c, Tn, tw, Q, U, r, XY, tol, max_iter, final_step, gomi, tables, vtol, vmax, tau, state, Uc,
                  its, hist, nhist, code, v_its, v_change, solved, stop):
    """Row r converged at this basis size: Newton's method, and with ``gomi`` the Gomi–Osu fixed
    point around it (see :func:`fixed_point_rows`)."""
    Hp, Qp, hw, T, arm_c, half, xl, wl, vinv, integ = tables
    its1 = np.zeros(U.shape[0], np.int64)
    G = np.empty(2)
    while True:
        if nhist[r] + max_iter > hist.shape[1] and nhist[r] > 0:
            stop[r] = PAUSED                 # no room for another Newton history: the caller resumes
            return
        for e in range(4):
            solved[r, e] = P[r, 8 + e]
        ok = _newton_row(P, c, Tn, tw, Q, U, r, XY, tol, max_iter, final_step, Uc, its1, code, hist, nhist)
        its[r] += its1[r]
        if not ok:
            stop[r] = NEWTON_FAILED
            return
        if not gomi:
            stop[r] = FIXED_POINT
            return
        _mean_abs_torque_row(Hp, Qp, hw, T, U, r, arm_c, half, xl, wl, vinv, integ, G)
        ch = max(abs(_B11 + _S11 * G[0] - P[r, 8]), abs(_B12 + _S12 * G[1] - P[r, 9]),
                 abs(_B12 + _S12 * G[1] - P[r, 10]), abs(_B22 + _S22 * G[1] - P[r, 11]))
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


#: The tasks of the one driver :func:`_rows`.
DERIVATIVES, CONVERGE = 0, 1


# One driver for the derivatives, Newton's method and the fixed point: every driver links and
# optimizes its own copy of the generated expressions (10-15 s of first compile each), so the
# stacked kernel has one, told by ``task`` what to do; the wrappers pass placeholders of the same
# types for the arguments a task does not use, so that one specialization serves every call.
@numba.njit(cache=True, nogil=True)
def _rows(task, P, c, Tn, tw, Q, U, XY, mode, cost, grad, H, tol, max_iter, final_step, gomi, tables, vtol, vmax,
          tau, state, its, hist, nhist, code, v_its, v_change, solved, stop):
    if task == DERIVATIVES:
        for r in range(U.shape[0]):
            if mode == COST:
                _cost_row(P, c, Tn, tw, Q, U, r, cost, r)
            else:
                _derivative_row(P, c, Tn, tw, Q, U, r, mode, XY, cost, grad, H, r)
        return
    Uc = np.empty_like(U)
    for r in range(U.shape[0]):
        if stop[r] != PAUSED:
            continue
        nhist[r] = 0
        _converge_row(P, c, Tn, tw, Q, U, r, XY, tol, max_iter, final_step, gomi, tables, vtol, vmax, tau, state, Uc,
                      its, hist, nhist, code, v_its, v_change, solved, stop)


def fixed_point_rows(P, c, Tn, tw, Q, U, tol, max_iter, tables, vtol, vmax, tau, state, its, hist, nhist, code,
                     v_its, v_change, solved, stop):
    r"""Newton's method and the Gomi–Osu update :math:`B \leftarrow B(\tau^{ma})` to the fixed point, every row.

    The loop of :func:`armtraj._solvers.core.certify_cost` at one basis size, row by row in one
    compiled call: converge U[r] by :func:`newton_rows` at the row's B (``P[r, 8:12]``), take the
    mean |τ| of the result (:func:`mean_abs_torque_rows`), stop if B(τ) differs from B by at most
    ``vtol`` (N·m·s/rad), else mix τ (Anderson, depth 1, as :func:`armtraj._solvers.core.anderson`)
    and set B = B(τ), at most ``vmax`` updates. In place: U, P's B, ``tau`` (b, 2) the mixed mean
    torques, ``state`` (b, 6) (has a previous update, updates so far, its G (2) and residual (2)),
    ``its`` (b,) Newton iterations added, ``hist`` (b, H) / ``nhist`` the costs after each
    iteration, ``code`` (b,) the last Newton stop, ``v_its`` (b,) updates added, ``v_change`` (b,)
    the last change, ``solved`` (b, 4) the B of the last Newton solve, ``stop`` (b,) FIXED_POINT,
    NEWTON_FAILED, UPDATES_EXHAUSTED or PAUSED. Only rows whose ``stop`` is PAUSED on entry are
    worked on (so set it so); a row whose history has no room for another Newton iteration stops
    PAUSED again: read its history and call again with the same state. ``tables``: Hp, Qp, hw, T,
    arm_c and half of :func:`mean_abs_torque_rows`.
    """
    Hp, Qp, hw, T, arm_c, half = tables
    _rows(CONVERGE, P, c, Tn, tw, Q, U, _XY, EXACT, _NO_COST, _NO_GRADIENT, _NO_HESSIAN, float(tol), int(max_iter),
          True, True, (Hp, Qp, hw, T, arm_c, half, _XL, _WL, _VANDER_INV, _INTEG), float(vtol), int(vmax), tau, state,
          its, hist, nhist, code, v_its, v_change, solved, stop)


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
    gen.compile_all()
    b, K1, M = 1, 2, 3
    P, c, Tn = np.ones((b, 13)), np.zeros((b, 4, 2, M)), np.ones((b, 4))
    tw, Q, U = np.ones((b, M)), _readonly(np.zeros((4, M, K1))), np.zeros((b, 2, K1))
    cost, grad, H = np.empty(b), np.empty((b, 2 * K1)), np.empty((b, 2 * K1, 2 * K1))
    step, ok = np.empty((b, 2 * K1)), np.empty(b, bool)
    cost_rows(P, c, Tn, tw, Q, U, cost)
    derivative_rows(P, c, Tn, tw, Q, U, EXACT, cost, grad, H)
    spd_solve_rows(np.eye(2 * K1)[None].copy(), grad, step, ok)
    its, done, code = np.empty(b, np.int64), np.empty(b, bool), np.empty(b, np.int64)
    hist, nhist = np.empty((b, 1)), np.empty(b, np.int64)
    newton_rows(P, c, Tn, tw, Q, U, 1e-12, 1, True, its, done, code, hist, nhist)
    n_nodes = len(_XL)
    Hp, Qp = _readonly(np.zeros((3, 6, n_nodes))), _readonly(np.zeros((3, K1, n_nodes)))
    mean_abs_torque_rows(Hp, Qp, np.zeros((b, 6, 2)), np.ones(b), U, np.zeros(6), np.ones(1), np.empty((b, 2)))
    tables = (Hp, Qp, np.zeros((b, 6, 2)), np.ones(b), np.zeros(6), np.ones(1))
    fixed_point_rows(P, c, Tn, tw, Q, U, 1e-12, 1, tables, 1e-12, 1, np.zeros((b, 2)), np.zeros((b, 6)),
                     np.zeros(b, np.int64), hist, nhist, code, np.zeros(b, np.int64), np.zeros(b), np.empty((b, 4)),
                     np.full(b, PAUSED, np.int64))
    abs_integrals(np.ones((1, 1, 12)), np.ones((1, 1)))
