r"""Compiled loops of the piecewise kernel: cost, gradient, Hessian, banded SPD solve and duration gradient.

One movement through via points, segment by segment. The whole Newton iteration of
:func:`armtraj._solvers.core.newton` (exact Hessian, Gauss–Newton fallback, banded solve, line
search, the final-step rule) is one compiled call, :func:`newton`; the cost, the derivatives
and the banded solve are also called on their own (the cost certificate's enrichment step, the
minimum check, the collocation polish).
The expressions at a node are the generated ``*_loop`` functions of
:mod:`armtraj._basis._generated.euler_poisson`; the Hessian of one segment is assembled by the
stacked kernel's :func:`armtraj._solvers.kernels._dense_loops._hessian_row` (the same sum over
nodes and derivative orders, with this segment's local functions in place of the Jacobi
functions). The same functions run as plain Python under ``NUMBA_DISABLE_JIT=1``.

Shapes (S segments, M nodes per segment, F local functions per joint at most, N unknowns):

``P`` (1, 13)
    Parameters of the generated code.
``c`` (S, 4, 2, M)
    The fixed part (knot positions, the movement's end states) of the n-th time derivative of
    joint i at node m of segment j, physical units (rad/sⁿ).
``F`` (S, 4, M, F)
    n-th time derivative at node m of segment j of its a-th local function: the K + 1 Jacobi
    functions, then the Hermite functions of the free velocity and acceleration of its left
    knot, then of its right knot (physical units; zero beyond ``nf[j]``). Both joints share them.
``nf`` (S,) int
    Local functions per joint of each segment.
``G`` (S, 2, F) int
    Index in u of the unknown that multiplies local function a of joint i on segment j.
``tw`` (S, M)
    :math:`h_j w_m`: the quadrature weights in seconds.
``u`` (N,)
    The unknowns (:class:`armtraj._solvers.problem.Layout`).

With :math:`x_{(n,i)}(s_m) = c_{j,n,i,m} + \sum_a F_{j,n,m,a}\, u_{G_{j,i,a}}` on segment j, the
cost is :math:`C = \sum_j \tfrac12 \sum_m h_j w_m \sum_l \dot\tau_l^2`; gradient and Hessian
follow as in :mod:`armtraj._solvers.kernels._dense_loops`, scattered into u's positions.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from armtraj._basis._generated import euler_poisson as gen
from armtraj._basis._generated.euler_poisson import galerkin_point_loop, taudot_grad_loop, taudot_loop
from armtraj._solvers.kernels._dense_loops import (
    _XY,
    CONVERGED,
    COST,
    EXACT,
    GAUSS_NEWTON,
    GRADIENT,
    LINE_SEARCH,
    MAX_ITER,
    SINGULAR,
    _hessian_row,
    _readonly,
    node_sums,
)

__all__ = [
    "segment_cost_loop",
    "derivative_loop",
    "spd_solve_band",
    "spd_solve_stored_band",
    "add_ridge",
    "duration_gradient_loop",
    "derivatives",
    "newton",
    "total",
    "LOOPS",
    "compile_all",
    "EXACT",
    "GAUSS_NEWTON",
    "GRADIENT",
    "CONVERGED",
    "SINGULAR",
    "LINE_SEARCH",
    "MAX_ITER",
]


@numba.njit(cache=True, nogil=True)
def _states(c, F, nf, G, u, j, q):
    """Fill q (4, 2, 1, M) with the joint-angle derivatives on segment j at its nodes."""
    M = F.shape[2]
    n_loc = nf[j]
    ul = np.empty((2, n_loc))  # the segment's unknowns, gathered once
    for i in range(2):
        for a in range(n_loc):
            ul[i, a] = u[G[j, i, a]]
    z = np.empty((4, 2, M))
    node_sums(F[j], ul, n_loc, z)
    for n in range(4):
        for i in range(2):
            for m in range(M):
                q[n, i, 0, m] = c[j, n, i, m] + z[n, i, m]


@numba.njit(cache=True, nogil=True)
def _segment_cost(td, tw, j):
    """½ Σ_m h w_m (τ̇₀² + τ̇₁²) of segment j from τ̇ ``td`` (>= 2, 1, M) at its nodes."""
    s = 0.0
    for m in range(tw.shape[1]):
        s += tw[j, m] * (td[0, 0, m] ** 2 + td[1, 0, m] ** 2)
    return 0.5 * s


def segment_cost_loop(P, c, F, nf, G, tw, u, seg):
    """seg (S,): the cost of every segment (N²·m²/s), in place (:func:`derivative_loop` in COST mode)."""
    _driver(False, P, c, F, nf, G, tw, u, COST, _XY, seg.reshape(1, -1), _NO_GRADIENT, _NO_HESSIAN, *_NO_NEWTON)


# Inlined (Numba IR) at its one call site, in :func:`_driver`: compiled on its own and again inside
# the driver that calls it, the assembly cost its optimization twice (6-7 s of first compile each).
@numba.njit(inline="always")
def derivative_loop(P, c, F, nf, G, tw, u, mode, XY, seg, grad, H, ipos):
    """seg (S,), unless ``mode`` is COST grad (N,), and if it is EXACT or GAUSS_NEWTON H (N, N), in place.

    grad and H are overwritten (COST: neither is touched; GRADIENT: H is not). ``ipos`` empty: H is
    dense (N, N); else H is stored as a band (N, w) in the order whose position of unknown a is
    ``ipos[a]``: entry (a, b) with ipos[b] >= ipos[a] at ``H[ipos[a], ipos[b] - ipos[a]]`` (the
    triangle the factorization reads; no N² matrix to clear and scatter into, 3 MB at 20 via
    points), each entry the same sums as the dense one's. The cost alone is
    the first part of the others' work, so all share one assembly (and its one call site). Each
    segment's Hessian block (its 2F local unknowns) is assembled by ``_hessian_row`` and added at
    u's positions: a knot's unknowns receive the blocks of both segments it joins, in segment
    order, so H is exactly symmetric. Called by :func:`_driver` (:func:`segment_cost_loop`,
    :func:`derivatives`, :func:`newton`).
    """
    S, M, Fm = F.shape[0], F.shape[2], F.shape[3]
    band = ipos.shape[0] > 0
    if mode != COST:
        for a in range(grad.shape[0]):
            grad[a] = 0.0
    if mode == EXACT or mode == GAUSS_NEWTON:
        for a in range(H.shape[0]):
            for b in range(H.shape[1]):
                H[a, b] = 0.0
    q = np.empty((4, 2, 1, M))
    td = np.empty((2, 1, M))
    gr = np.empty((16, 1, M))
    out = np.empty((54, 1, M))  # galerkin_point's layout: tau' (2), its gradient (2 x 8), the point matrix
    y = np.empty((8, M))
    gl = np.empty((2, Fm))  # a segment's gradient by its local unknowns
    tw1 = np.empty((1, M))  # this segment's weights and unit time scales, as _hessian_row's row 0
    ones = np.ones((1, 4))
    Hl = np.empty((1, 2 * Fm, 2 * Fm))
    for j in range(S):
        _states(c, F, nf, G, u, j, q)
        # cost and gradient from taudot and its gradient whatever the mode: the cost is then the
        # same bits in every mode (the line search compares the cost alone with the exact call's),
        # and the gradient does not depend on which Hessian is asked for (core keeps the exact
        # call's with a Gauss-Newton step)
        taudot_loop(P, q, td)
        seg[j] = _segment_cost(td, tw, j)
        if mode == COST:
            continue
        taudot_grad_loop(P, q, gr)
        for m in range(M):
            t0, t1 = td[0, 0, m], td[1, 0, m]
            for e in range(8):
                y[e, m] = (gr[e, 0, m] * t0 + gr[8 + e, 0, m] * t1) * tw[j, m]
        # every local entry's terms in (n, m) order, as a sum per entry adds them (the same bits),
        # the entries the innermost index: a loop along a row of F, which vectorizes
        n_loc = nf[j]
        for i in range(2):
            for a in range(n_loc):
                gl[i, a] = 0.0
        for n in range(4):
            for m in range(M):
                y0, y1, Fr = y[2 * n, m], y[2 * n + 1, m], F[j, n, m]
                for a in range(n_loc):
                    gl[0, a] += y0 * Fr[a]
                    gl[1, a] += y1 * Fr[a]
        for i in range(2):
            for a in range(n_loc):
                grad[G[j, i, a]] += gl[i, a]
        if mode == GRADIENT:
            continue
        if mode == EXACT:
            galerkin_point_loop(P, q, out)
        else:
            for e in range(16):  # a loop, not a slice (see _dense_loops._derivative_row)
                for m in range(M):
                    out[2 + e, 0, m] = gr[e, 0, m]
        for m in range(M):
            tw1[0, m] = tw[j, m]
        _hessian_row(out, tw1, ones, F[j], 0, mode, XY, Hl, 0)
        for i in range(2):
            for a in range(nf[j]):
                ga = G[j, i, a]
                for i2 in range(2):
                    for b in range(nf[j]):
                        gb = G[j, i2, b]
                        if not band:
                            H[ga, gb] += Hl[0, i * Fm + a, i2 * Fm + b]
                        elif ipos[gb] >= ipos[ga]:
                            H[ipos[ga], ipos[gb] - ipos[ga]] += Hl[0, i * Fm + a, i2 * Fm + b]


def derivatives(P, c, F, nf, G, tw, u, mode, seg, grad, H, ipos=None):
    """:func:`derivative_loop` (seg (S,), grad (N,), H (N, N) or (0, 0) for GRADIENT, in place), by the driver;
    with ``ipos`` (N,) int64, H is stored as the band (N, w) in that order (see :func:`derivative_loop`)."""
    rest = _NO_NEWTON if ipos is None else (_NO_NEWTON[0], ipos) + _NO_NEWTON[2:]
    _driver(False, P, c, F, nf, G, tw, u, mode, _XY, seg.reshape(1, -1), grad.reshape(1, -1), H, *rest)


@numba.njit(cache=True, nogil=True)
def spd_solve_band(H, g, perm, bw, step):
    """step = -H⁻¹g (N,) for symmetric positive definite H (N, N); returns False (step 0) if it is not.

    H is scaled to unit diagonal first (the local functions have very different norms), so that
    the factorization's test of definiteness does not depend on them, then factorized in the
    order ``perm`` (N,) in which it is banded with half bandwidth ``bw`` (entries farther from the
    diagonal are not read; ``bw`` = N - 1 is the dense factorization). The verdict is a pivot
    that is not positive (or NaN), as LAPACK's. :func:`spd_solve_stored_band` does the work.
    """
    N = g.shape[0]
    bw = min(bw, N - 1)
    # the band in the order perm, each entry from the triangle the row-wise lower factor read (H
    # need not be exactly symmetric: its entry (perm[k + t], perm[k]))
    Hb = np.empty((N, bw + 1))
    for k in range(N):
        for t in range(min(bw, N - 1 - k) + 1):
            Hb[k, t] = H[perm[k + t], perm[k]]
    return spd_solve_stored_band(Hb, g, perm, bw, step)


@numba.njit(cache=True, nogil=True)
def spd_solve_stored_band(Hb, g, perm, bw, step):
    """:func:`spd_solve_band` of a matrix stored as its band (N, bw + 1) in the order ``perm``
    (``Hb[k, t]`` the entry (perm[k], perm[k + t]), as :func:`derivative_loop` stores it), in place
    in ``step``; False (step 0) if it is not positive definite.

    Scaled to unit diagonal (each entry divided by the square root of its row's diagonal, then of
    its column's, the larger position first), then :func:`_band_factor_solve`.
    """
    N = g.shape[0]
    d = np.empty(N)
    for k in range(N):
        d[perm[k]] = math.sqrt(max(Hb[k, 0], 1e-300))
    R = np.zeros((N, bw + 1))
    for k in range(N):
        pk = perm[k]
        for t in range(min(bw, N - 1 - k) + 1):
            R[k, t] = Hb[k, t] / d[perm[k + t]] / d[pk]
    return _band_factor_solve(R, d, g, perm, bw, step)


@numba.njit(cache=True, nogil=True)
def _band_factor_solve(R, d, g, perm, bw, step):
    """The banded Cholesky factorization R^T R of the scaled matrix R (N, bw + 1) (upper band in the
    order ``perm``, in place) and the solve for -g, unscaled by ``d`` into ``step``; False (step 0)
    at a pivot that is not positive.

    Right-looking on the upper band (row k of the factor, then the rows below updated by it):
    every entry receives its terms in k order, as in the dot-product form, so the same bits, but
    the inner loops run along rows without a chain of dependent additions, and vectorize. A
    row whose multiplier is an exact zero is skipped: a knot's row reaches back over its segment,
    a coefficient's only to its left knot, so most of the band left of a row's first nonzero is
    zero, and skipping it halves the work.
    """
    N = g.shape[0]
    for k in range(N):
        s = R[k, 0]
        if not s > 0.0:
            for e in range(N):
                step[e] = 0.0
            return False
        dk = math.sqrt(s)
        R[k, 0] = dk
        n = min(bw, N - 1 - k)
        Rk = R[k, 1 : n + 1]
        for t in range(Rk.shape[0]):
            Rk[t] = Rk[t] / dk
        for i in range(1, n + 1):
            f = R[k, i]
            if f == 0.0:
                continue
            # row k + i, columns k + i .. k + n: views, so the loop runs from 0 (an index that
            # might be negative, which Numba wraps around, keeps the loop from vectorizing)
            Ri, Rki = R[k + i, 0 : n + 1 - i], R[k, i : n + 1]
            for c in range(Ri.shape[0]):
                Ri[c] -= f * Rki[c]
    x = np.empty(N)
    for a in range(N):
        x[a] = g[perm[a]] / d[perm[a]]
    for k in range(N):
        xk = x[k] / R[k, 0]
        x[k] = xk
        n = min(bw, N - 1 - k)
        Rk, xr = R[k, 1 : n + 1], x[k + 1 : k + 1 + n]
        for t in range(Rk.shape[0]):
            xr[t] -= Rk[t] * xk
    for a in range(N - 1, -1, -1):
        t = x[a]
        for k in range(a + 1, min(N, a + bw + 1)):
            t -= R[a, k - a] * x[k]
        x[a] = t / R[a, 0]
    for a in range(N):
        step[perm[a]] = -x[a] / d[perm[a]]
    return True


@numba.njit(cache=True, nogil=True)
def duration_gradient_loop(P, Q, Hb, w, h, coeffs, states, out):
    r"""out (S,): ∂C/∂h_j at fixed unknowns (N²·m²/s²), in place.

    ``Q`` (4, M, K+1) and ``Hb`` (4, M, 6): the Jacobi and quintic Hermite functions' derivatives
    in normalized time at the nodes, ``w`` (M,) the weights on [0, 1], ``h`` (S,) the durations,
    ``coeffs`` (S, K+1, 2) and ``states`` (S+1, 3, 2) of :meth:`Layout.unpack`. With
    :math:`x_n = \sum_p h^{p-n} A_p` (p = 0: positions and Jacobi terms, 1: velocities,
    2: accelerations), :math:`\partial x_n/\partial h = \sum_p (p-n) h^{p-n-1} A_p` and
    :math:`C_j = \tfrac h2 \sum_m w_m |\dot\tau|^2`,
    :math:`\partial C_j/\partial h = C_j/h + h\sum_m w_m \dot\tau\cdot\nabla\dot\tau\,\partial x/\partial h`.
    """
    M, K1 = Q.shape[1], Q.shape[2]
    q = np.empty((4, 2, 1, M))
    dx = np.empty((4, 2, M))
    td = np.empty((2, 1, M))
    gr = np.empty((16, 1, M))
    for j in range(h.shape[0]):
        hj = h[j]
        for n in range(4):
            for i in range(2):
                for m in range(M):
                    A0 = Hb[n, m, 0] * states[j, 0, i] + Hb[n, m, 3] * states[j + 1, 0, i]
                    for k in range(K1):
                        A0 += Q[n, m, k] * coeffs[j, k, i]
                    A1 = Hb[n, m, 1] * states[j, 1, i] + Hb[n, m, 4] * states[j + 1, 1, i]
                    A2 = Hb[n, m, 2] * states[j, 2, i] + Hb[n, m, 5] * states[j + 1, 2, i]
                    q[n, i, 0, m] = A0 * hj ** (-n) + A1 * hj ** (1 - n) + A2 * hj ** (2 - n)
                    dx[n, i, m] = -n * A0 * hj ** (-n - 1) + (1 - n) * A1 * hj ** (-n) + (2 - n) * A2 * hj ** (1 - n)
        taudot_loop(P, q, td)
        taudot_grad_loop(P, q, gr)
        s0 = 0.0
        s1 = 0.0
        for m in range(M):
            t0, t1 = td[0, 0, m], td[1, 0, m]
            s0 += w[m] * (t0 * t0 + t1 * t1)
            d0 = 0.0
            d1 = 0.0
            for e in range(8):
                d0 += gr[e, 0, m] * dx[e // 2, e % 2, m]
                d1 += gr[8 + e, 0, m] * dx[e // 2, e % 2, m]
            s1 += w[m] * (t0 * d0 + t1 * d1)
        out[j] = 0.5 * s0 + hj * s1


@numba.njit(inline="always")
def _pairwise_block(a, lo, n):
    """a[lo:lo + n], n <= 128, summed as NumPy's pairwise summation sums a block: below 8 terms in
    sequence, else eight interleaved partial sums added pairwise, then the remainder in sequence."""
    if n < 8:
        s = 0.0
        for i in range(lo, lo + n):
            s += a[i]
        return s
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        s += a[lo + i]
        i += 1
    return s


@numba.njit(inline="always")
def total(seg):
    """The sum of seg (S,), bit for bit NumPy's ``seg.sum()`` (the cost the reference loop compares).

    NumPy's pairwise summation: blocks of at most 128 terms (:func:`_pairwise_block`); a longer
    range is split in two at a multiple of 8 below its half and the halves' sums added. The
    recursion runs on an explicit stack (Numba's cache does not load a self-recursive function).
    """
    los, ns = np.empty(64, np.int64), np.empty(64, np.int64)
    state, left = np.zeros(64, np.int64), np.empty(64)  # 0: split, 1: left half summed, 2: both
    sp = 0
    los[0], ns[0] = 0, seg.shape[0]
    ret = 0.0
    while True:
        m = ns[sp]
        if m <= 128 or state[sp] == 2:
            if m <= 128:
                ret = _pairwise_block(seg, los[sp], m)
            else:
                ret = left[sp] + ret
            sp -= 1
            if sp < 0:
                return 0.0 + ret
            continue
        half = m // 2
        half -= half % 8
        if state[sp] == 0:
            state[sp] = 1
            los[sp + 1], ns[sp + 1], state[sp + 1] = los[sp], half, 0
        else:
            left[sp] = ret
            state[sp] = 2
            los[sp + 1], ns[sp + 1], state[sp + 1] = los[sp] + half, m - half, 0
        sp += 1


@numba.njit(inline="always")
def _dot(g, s):
    """g · s (N,), bit for bit the reference's ``np.einsum("bi,bi->b", g, s)`` of one row.

    NumPy's loop for it: two lanes (its baseline SIMD width), each summing its own terms, taken eight
    at a time last pair first (multiply, then add: no fused multiply-add), then the remaining pairs,
    the two lanes added at the end; the iterator hands it at most 8192 terms at a time, added to the
    output in turn. The Newton decrement decides when a row stops: summed in another order, a
    decrement at the tolerance could end the compiled loop one iteration before or after the reference.
    """
    n = g.shape[0]
    out = 0.0
    for lo in range(0, n, 8192):
        hi = min(n, lo + 8192)
        a0 = 0.0
        a1 = 0.0
        i = lo
        while hi - i >= 8:
            for k in (6, 4, 2, 0):
                a0 = g[i + k] * s[i + k] + a0
                a1 = g[i + k + 1] * s[i + k + 1] + a1
            i += 8
        while i < hi:
            a0 = g[i] * s[i] + a0
            if i + 1 < hi:
                a1 = g[i + 1] * s[i + 1] + a1
            else:
                a1 = a1 + 0.0
            i += 2
        out = out + (0.0 + (a0 + a1))
    return out


@numba.njit(cache=True, nogil=True)
def add_ridge(H, ipos):
    """H + 1e-14 (its mean diagonal) I in place, H stored as a band (:func:`derivative_loop`; ``ipos``
    the positions of the unknowns): the diagonal summed in the unknowns' order, as the core's
    reference sums it (``np.einsum("bii->b", H)``, a sequential sum), and added to it (the
    reference adds 0 off the diagonal)."""
    N = ipos.shape[0]
    tr = 0.0
    for a in range(N):
        tr += H[ipos[a], 0]
    ridge = 1e-14 * tr / N
    for k in range(N):
        H[k, 0] = H[k, 0] + ridge


@numba.njit(cache=True, nogil=True)
def _driver(
    newton, P, c, F, nf, G, tw, u, mode, XY, seg, grad, H, perm, ipos, bw, tol, max_iter, final_step, hist, res
):
    r"""The piecewise kernel's one driver of the derivative assembly: with ``newton`` False,
    :func:`derivative_loop` once in ``mode`` (COST, GRADIENT, EXACT or GAUSS_NEWTON) into seg[0]
    (S,), grad[0] (N,) and H (the arguments from ``perm`` on unused: :func:`segment_cost_loop`,
    :func:`derivatives`); with ``newton``, Newton's method on the unknowns u (N,), in place:
    :func:`armtraj._solvers.core.newton_batched` for the piecewise stage (b = 1), in one call,
    with seg (2, S), grad (2, N) and H its work space, stored as the band (N, bw + 1) in the order
    ``perm`` (``ipos`` its inverse; :func:`derivative_loop`) (``mode`` unused).

    Per iteration the exact Hessian's step where the Hessian is positive definite (banded
    Cholesky, :func:`spd_solve_stored_band` in the order ``perm`` with half bandwidth ``bw``) and the step
    descends, else the Gauss–Newton step with a ridge of 1e-14 of its mean diagonal (with the
    exact call's gradient); stop when the Newton decrement :math:`-g^\top p` is at most ``tol``
    times the cost (with ``final_step`` that step taken too unless it raises the cost beyond
    rounding), else a backtracking (Armijo) line search. The same arithmetic as the reference,
    sums included (:func:`total`, :func:`_dot`), so the same iterates bit for bit. Outputs:
    ``hist`` (max_iter,) the cost after each iteration, ``res`` (3,) int: the iterations, why it
    stopped (CONVERGED, SINGULAR, LINE_SEARCH, MAX_ITER) and how many costs ``hist`` holds.

    One call site for the derivatives (the derivatives alone, the exact Hessian and the Gauss–Newton
    matrix of an iteration, the line search's costs): each call site inlines the assembly and the
    generated expressions, seconds of first compile.
    """
    N = u.shape[0]
    n = N if newton else 0
    steps = np.empty((2, n))
    uc = np.empty(n)
    if newton:
        res[0], res[1], res[2] = 0, MAX_ITER, 0
        if max_iter < 1:
            return
    # One evaluation per pass, at x (u, or the trial point uc): ``phase`` EXACT (an iteration's
    # first), GAUSS_NEWTON (where the exact step is refused) or COST (a line-search trial).
    phase = EXACT if newton else mode
    x = u
    it, nh, o = 1, 0, 0
    base, dec, lam = 0.0, 0.0, 1.0
    last = False
    while True:
        derivative_loop(P, c, F, nf, G, tw, x, phase, XY, seg[o], grad[o], H, ipos)
        if not newton:
            return
        cost = total(seg[o]) if phase != GAUSS_NEWTON else 0.0  # the cost at x (the reference's sum)
        if phase != COST:
            if phase == EXACT:
                base = cost
            else:
                add_ridge(H, ipos)
            ok = spd_solve_stored_band(H, grad[0], perm, bw, steps[o])
            gs = _dot(grad[0], steps[o])
            if phase == EXACT and not (ok and gs < 0.0):
                phase, o = GAUSS_NEWTON, 1  # the Gauss-Newton matrix, with the exact call's gradient
                continue
            if not ok:
                res[0], res[1], res[2] = it, SINGULAR, nh
                return
            dec = -gs
            last = dec <= tol * (1e-300 if base < 1e-300 else base)  # np.maximum: a NaN cost stays NaN
            if last and not final_step:
                hist[nh] = base
                res[0], res[1], res[2] = it - 1, CONVERGED, nh + 1
                return
            # backtracking (Armijo) line search on the cost, from the full step; steps[o] is the step
            for a in range(N):
                uc[a] = u[a] + steps[o, a]
            lam, phase, x = 1.0, COST, uc
            continue
        c_new = cost
        if not (c_new <= base - 1e-4 * lam * dec or lam < 1e-10):
            if not last:
                lam *= 0.5
                for a in range(N):
                    uc[a] = u[a] + lam * steps[o, a]
                continue
            # a final step is taken unless it raises the cost beyond rounding
            if not c_new <= base * (1 + 1e-13):
                lam = 0.0  # give up: the final step is not taken
        if lam < 1e-10 and not last:
            res[0], res[1], res[2] = it, LINE_SEARCH, nh
            return
        res[0] = it
        if last and lam < 1e-10:
            hist[nh] = base
        else:
            for a in range(N):
                u[a] = uc[a]
            hist[nh] = c_new
        nh += 1
        if last:
            res[1], res[2] = CONVERGED, nh
            return
        if it == max_iter:
            res[2] = nh
            return
        it, phase, o, x = it + 1, EXACT, 0, u


def newton(P, c, F, nf, G, tw, u, perm, ipos, bw, tol, max_iter, final_step, hist, res):
    r"""Newton's method on the unknowns u (N,), in place (:func:`_driver`): ``perm``, ``bw`` the band
    order of :func:`spd_solve_band` (``ipos`` its inverse: the position of each unknown, which the
    band-stored Hessian is indexed by), stop at a Newton decrement of ``tol`` times the cost or after
    ``max_iter`` iterations, ``final_step`` the core's rule; ``hist`` (max(max_iter, 1),) and
    ``res`` (3,) int64 receive the history and (iterations, stop code, costs in hist)."""
    S, N = F.shape[0], u.shape[0]
    bw = min(int(bw), N - 1)
    _driver(
        True,
        P,
        c,
        F,
        nf,
        G,
        tw,
        u,
        GRADIENT,
        _XY,
        np.empty((2, S)),
        np.empty((2, N)),
        np.empty((N, bw + 1)),
        perm,
        ipos,
        bw,
        float(tol),
        int(max_iter),
        bool(final_step),
        hist,
        res,
    )


#: The arguments of :func:`_driver` from ``perm`` on, for the derivatives alone (unused, the same types).
_NO_NEWTON = (np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0.0, 1, False, np.empty(1), np.empty(3, np.int64))
#: grad and H of :func:`_driver` for the cost alone (untouched, the same types).
_NO_GRADIENT, _NO_HESSIAN = np.empty((1, 0)), np.empty((0, 0))

#: Every compiled driver.
LOOPS = (_driver, spd_solve_band, spd_solve_stored_band, add_ridge, duration_gradient_loop)


def compile_all() -> None:
    """Compile every driver now (or load it from Numba's cache), by calling each on a tiny input.

    Calling, not ``compile(signature)``: the drivers are specialized on the argument types the
    piecewise kernel passes, which a call reproduces exactly. A no-op cost under ``NUMBA_DISABLE_JIT=1``.
    """
    gen.compile_all(gen.NEWTON_LOOPS)
    S, M, Fm, K1, N = 1, 3, 2, 2, 4
    P, c, F = np.ones((1, 13)), np.zeros((S, 4, 2, M)), np.zeros((S, 4, M, Fm))
    nf = np.full(S, Fm, dtype=np.int64)
    G = np.arange(2 * Fm, dtype=np.int64).reshape(S, 2, Fm)
    tw, u = np.ones((S, M)), np.zeros(N)
    seg, grad, H, step = np.empty(S), np.empty(N), np.empty((N, N)), np.empty(N)
    segment_cost_loop(P, c, F, nf, G, tw, u, seg)
    derivatives(P, c, F, nf, G, tw, u, EXACT, seg, grad, H)
    spd_solve_band(np.eye(N), grad, np.arange(N, dtype=np.int64), N - 1, step)
    Hb = np.ones((N, N))
    derivatives(P, c, F, nf, G, tw, u, EXACT, seg, grad, Hb, np.arange(N, dtype=np.int64))
    add_ridge(Hb, np.arange(N, dtype=np.int64))
    spd_solve_stored_band(Hb, grad, np.arange(N, dtype=np.int64), N - 1, step)
    newton(
        P,
        c,
        F,
        nf,
        G,
        tw,
        u,
        np.arange(N, dtype=np.int64),
        np.arange(N, dtype=np.int64),
        N - 1,
        1e-12,
        1,
        True,
        np.empty(1),
        np.empty(3, np.int64),
    )
    # read-only tables, as the kernel passes them (shared by every layout of a size)
    Q, Hb, w = (_readonly(a) for a in (np.zeros((4, M, K1)), np.zeros((4, M, 6)), np.ones(M)))
    duration_gradient_loop(P, Q, Hb, w, np.ones(S), np.zeros((S, K1, 2)), np.zeros((S + 1, 3, 2)), seg)
