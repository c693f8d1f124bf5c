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
from armtraj._model.viscosity import _abs_integrals, abs_integrals

__all__ = ["cost_rows", "derivative_rows", "spd_solve_rows", "LOOPS", "compile_all", "kernels_cached"]

#: (36, 2): the (row, column) in the 8 x 8 point matrix of each entry ``galerkin_point`` returns.
_XY = np.array(GALERKIN_POINT_XY, dtype=np.int64)

#: What :func:`derivative_rows` assembles.
GRADIENT, EXACT, GAUSS_NEWTON = 0, 1, 2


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
def _cost_row(P, c, Tn, tw, Q, U, r, cost):
    """cost[r] of row r."""
    M = Q.shape[1]
    q = np.empty((4, 2, 1, M))
    out = np.empty((2, 1, M))
    _states(c, Tn, Q, U, r, q)
    taudot_loop(_row(P, r), q, out)
    s = 0.0
    for m in range(M):
        s += tw[r, m] * (out[0, 0, m] ** 2 + out[1, 0, m] ** 2)
    cost[r] = 0.5 * s


@numba.njit(cache=True, nogil=True)
def _derivative_row(P, c, Tn, tw, Q, U, r, mode, XY, cost, grad, H):
    """cost[r], grad[r] and, unless ``mode`` is GRADIENT, H[r] (EXACT or GAUSS_NEWTON) of row r."""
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
    cost[r] = 0.5 * s
    for i in range(2):
        for k in range(K1):
            g = 0.0
            for n in range(4):
                for m in range(M):
                    g += y[2 * n + i, m] * Q[n, m, k]
            grad[r, i * K1 + k] = g
    if mode != GRADIENT:
        _hessian_row(out, tw, Tn, Q, r, mode, XY, H)


# Reassociation lets the compiler vectorize the Hessian's sums (they then differ from a sequential
# sum in the last bits, which no decision depends on); the cost and gradient, which the line search
# and the stopping rule compare with each other, keep the sequential order. No finite-math flags:
# a NaN or an infinity still propagates to the caller.
@numba.njit(cache=True, nogil=True, fastmath={"contract", "reassoc", "nsz"})
def _hessian_row(out, tw, Tn, Q, r, mode, XY, H):
    """H[r] (EXACT or GAUSS_NEWTON) from the node values ``out`` of :func:`_derivative_row`."""
    K1 = Q.shape[2]
    M = Q.shape[1]
    N = 2 * K1
    Hl = np.zeros((N, N))              # accumulated locally: contiguous rows the compiler vectorizes
    Pm = np.empty((8, 8))
    W = np.empty((8, N))
    for m in range(M):
        # the scaled symmetric point matrix at node m
        if mode == EXACT:
            for j in range(XY.shape[0]):
                x, z = XY[j, 0], XY[j, 1]
                v = out[18 + j, 0, m] * tw[r, m] * Tn[r, x // 2] * Tn[r, z // 2]
                Pm[x, z] = v
                Pm[z, x] = v
        else:
            for x in range(8):
                for z in range(x, 8):
                    v = (out[2 + x, 0, m] * out[2 + z, 0, m] + out[10 + x, 0, m] * out[10 + z, 0, m]) \
                        * tw[r, m] * Tn[r, x // 2] * Tn[r, z // 2]
                    Pm[x, z] = v
                    Pm[z, x] = v
        # W[(n, i), (i', k')] = sum_n' P[(n, i), (n', i')] Q_n'(k'), then H[(i, k), :] += Q_n(k) W[(n, i), :]
        # (upper triangle): both as contiguous multiply-adds along the last index
        for e in range(8):
            for b in range(N):
                W[e, b] = 0.0
            for i2 in range(2):
                for n2 in range(4):
                    p = Pm[e, 2 * n2 + i2]
                    for k2 in range(K1):
                        W[e, i2 * K1 + k2] += p * Q[n2, m, k2]
        for i in range(2):
            W0, W1, W2, W3 = W[i], W[2 + i], W[4 + i], W[6 + i]
            for k in range(K1):
                a = i * K1 + k
                q0, q1, q2, q3 = Q[0, m, k], Q[1, m, k], Q[2, m, k], Q[3, m, k]
                Ha = Hl[a]
                # one pass over the row for the four derivative orders: a quarter of the loads and
                # stores of the row, and a loop the compiler vectorizes
                for b in range(a, N):
                    Ha[b] += q0 * W0[b] + q1 * W1[b] + q2 * W2[b] + q3 * W3[b]
    for a in range(N):
        for b in range(a, N):
            H[r, a, b] = Hl[a, b]
            H[r, b, a] = Hl[a, b]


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


@numba.njit(cache=True, nogil=True)
def cost_rows(P, c, Tn, tw, Q, U, cost):
    """cost (b,) of every row, in place."""
    for r in range(U.shape[0]):
        _cost_row(P, c, Tn, tw, Q, U, r, cost)


@numba.njit(cache=True, nogil=True)
def _derivative_rows(P, c, Tn, tw, Q, U, mode, XY, cost, grad, H):
    for r in range(U.shape[0]):
        _derivative_row(P, c, Tn, tw, Q, U, r, mode, XY, cost, grad, H)


def derivative_rows(P, c, Tn, tw, Q, U, mode, cost, grad, H):
    """cost (b,), gradient (b, N) and, unless ``mode`` is GRADIENT, the Hessian (b, N, N)
    (EXACT or GAUSS_NEWTON) of every row, in place."""
    _derivative_rows(P, c, Tn, tw, Q, U, mode, _XY, cost, grad, H)


@numba.njit(cache=True, nogil=True)
def spd_solve_rows(H, g, step, ok):
    """step = -H⁻¹g for every row whose H (b, N, N) is positive definite (ok True); else step 0, ok False.

    The matrix is scaled to unit diagonal first (the Jacobi functions of different orders have
    very different norms), so that the factorization's test of definiteness does not depend on it.
    """
    for r in range(H.shape[0]):
        _spd_solve_row(H, g, r, step, ok)


#: Every compiled driver.
LOOPS = (cost_rows, _derivative_rows, spd_solve_rows)


def _compiled_functions() -> tuple:
    """Every compiled function a solve can call: the generated loops, these drivers and the mean |τ|."""
    return tuple(gen.LOOPS) + LOOPS + (_abs_integrals,)


def compile_all() -> None:
    """Compile every kernel now (or load it from Numba's cache), by calling each on a tiny input.

    Calling, not ``compile(signature)``: the drivers are specialized on the argument types the
    solvers pass, which a call reproduces exactly. A no-op cost under ``NUMBA_DISABLE_JIT=1``.
    """
    gen.compile_all()
    b, K1, M = 1, 2, 3
    P, c, Tn = np.ones((b, 13)), np.zeros((b, 4, 2, M)), np.ones((b, 4))
    tw, Q, U = np.ones((b, M)), np.zeros((4, M, K1)), np.zeros((b, 2, K1))
    cost, grad, H = np.empty(b), np.empty((b, 2 * K1)), np.empty((b, 2 * K1, 2 * K1))
    step, ok = np.empty((b, 2 * K1)), np.empty(b, bool)
    cost_rows(P, c, Tn, tw, Q, U, cost)
    derivative_rows(P, c, Tn, tw, Q, U, EXACT, cost, grad, H)
    spd_solve_rows(np.eye(2 * K1)[None].copy(), grad, step, ok)
    abs_integrals(np.ones((1, 1, 12)), np.ones((1, 1)))


def kernels_cached() -> bool | None:
    """True when every kernel is compiled in this process or has an entry in Numba's cache (loading
    is then quick), False when some must be compiled; None if Numba does not say."""
    try:
        return all(f.signatures or bool(f._cache._cache_file._load_index()) for f in _compiled_functions())
    except AttributeError:   # a Numba without these internals, or NUMBA_DISABLE_JIT=1
        return None
