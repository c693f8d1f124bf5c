r"""The boundary-respecting Jacobi basis of Eq. (15) and its derivatives.

On normalized time :math:`s \in [0, 1]` with :math:`x = 2s - 1`, the basis
functions are

.. math::
    Q_k(s) = 64 s^3 (1-s)^3 \, \hat P_k^{(6,6)}(2s-1) = (1-x^2)^3 \hat P_k^{(6,6)}(x),

where :math:`\hat P_k^{(6,6)} = P_k^{(6,6)} / \sqrt{h_k}` is the Jacobi
polynomial normalised so that :math:`\int_{-1}^{1} (1-x^2)^6 \hat P_k \hat P_l\,dx = \delta_{kl}`.
Hence :math:`\int_{-1}^1 Q_k Q_l\,dx = \delta_{kl}`, which keeps the
coefficients well scaled; it differs from the paper's monic
:math:`\tilde P_k` only by a constant factor per k. Each :math:`Q_k` and its
first two derivatives vanish at both ends, so the boundary conditions hold by
construction.

Evaluation is stable: three-term recurrences for :math:`P_k^{(\alpha,\alpha)}`
and, for derivatives, :math:`\frac{d^m}{dx^m}P_k^{(a,a)} =
\frac{\Gamma(k+2a+1+m)}{2^m\Gamma(k+2a+1)} P_{k-m}^{(a+m,a+m)}`, then Leibniz'
rule for the product with :math:`(1-x^2)^3`. No monomial coefficients of the
Jacobi polynomials are ever formed.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.polynomial import polynomial as P

# math.lgamma, not scipy.special.gammaln: importing scipy.special costs a quarter of a second
_lgamma = np.frompyfunc(math.lgamma, 1, 1)


def gammaln(x) -> np.ndarray:
    """log Γ(x) elementwise (x > 0), as float."""
    return np.asarray(_lgamma(np.asarray(x, dtype=float)), dtype=float)


__all__ = [
    "jacobi",
    "basis",
    "angle_jerk_profile",
    "gauss_legendre",
    "hermite_basis",
    "hermite_weights",
    "series_derivatives",
    "series_derivatives_at",
    "series_tables",
]

ALPHA = 6


def jacobi(n_max: int, a: float, x: np.ndarray) -> np.ndarray:
    r"""Standard Jacobi polynomials :math:`P_k^{(a,a)}(x)`, k = 0..n_max.

    Returns shape ``(n_max + 1,) + x.shape``; the symmetric case of the
    classical recurrence
    :math:`2k(k+2a)(2k+2a-2)P_k = (2k+2a-1)(2k+2a)(2k+2a-2)\,x P_{k-1} - 2(k+a-1)^2(2k+2a) P_{k-2}`.
    """
    x = np.asarray(x, dtype=float)
    out = np.empty((max(n_max, 0) + 1,) + x.shape)
    if n_max < 0:
        return out[:0]
    out[0] = 1.0
    if n_max >= 1:
        out[1] = (a + 1.0) * x
    for k in range(2, n_max + 1):
        c = 2 * k + 2 * a
        out[k] = ((c - 1) * c * (c - 2) * x * out[k - 1] - 2 * (k + a - 1) ** 2 * c * out[k - 2]) / (
            2 * k * (k + 2 * a) * (c - 2)
        )
    return out


@lru_cache(maxsize=64)
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [-1, 1] (cached; read-only arrays)."""
    from numpy.polynomial.legendre import leggauss

    x, w = leggauss(int(n))
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _log_norm(k: np.ndarray, a: float) -> np.ndarray:
    # log h_k for weight (1-x)^a (1+x)^a on [-1, 1]
    return (
        (2 * a + 1) * np.log(2.0)
        - np.log(2 * k + 2 * a + 1)
        + 2 * gammaln(k + a + 1)
        - gammaln(k + 2 * a + 1)
        - gammaln(k + 1)
    )


def basis(s, K: int, n_deriv: int = 3) -> np.ndarray:
    r"""Derivatives of the basis with respect to normalized time.

    Parameters
    ----------
    s : array_like, shape (n,)
        Normalized times in [0, 1].
    K : int
        Highest index; there are K + 1 functions :math:`Q_0..Q_K`.
    n_deriv : int
        Highest derivative order (0..6 or more).

    Returns
    -------
    ndarray, shape (n_deriv + 1, n, K + 1)
        ``out[m, i, k]`` = :math:`d^m Q_k / ds^m` at ``s[i]``.
    """
    s = np.asarray(s, dtype=float)
    return _basis_cached(s.tobytes(), s.shape, int(K), int(n_deriv)).copy()


_W = P.polypow([1.0, 0.0, -1.0], 3)  # (1 - x^2)^3
_W_DERIVS = [P.polyder(_W, r) for r in range(7)]
_SIGMA = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])  # 10 s^3 - 15 s^4 + 6 s^5
_SIGMA_DERIVS = [P.polyder(_SIGMA, r) for r in range(6)]


@lru_cache(maxsize=512)
def _basis_cached(s_bytes, shape, K, n_deriv):
    s = np.frombuffer(s_bytes, dtype=float).reshape(shape)
    x = 2.0 * s - 1.0
    k = np.arange(K + 1)
    scale = np.exp(-0.5 * _log_norm(k, ALPHA))
    # d^m/dx^m of the normalised Jacobi polynomials, m = 0..n_deriv
    pd = np.zeros((n_deriv + 1, K + 1) + x.shape)
    for m in range(n_deriv + 1):
        if K - m < 0:
            continue
        lower = jacobi(K - m, ALPHA + m, x)  # P_{k-m}^{(a+m, a+m)}, k = m..K
        kk = np.arange(m, K + 1)
        fac = np.exp(gammaln(kk + 2 * ALPHA + 1 + m) - gammaln(kk + 2 * ALPHA + 1) - m * np.log(2.0))
        pd[m, m:] = (fac * scale[m:])[:, None] * lower.reshape(K + 1 - m, -1).reshape((K + 1 - m,) + x.shape)
    # derivatives of w(x) = (1 - x^2)^3, a fixed sextic
    wd = [P.polyval(x, _W_DERIVS[r]) if r <= 6 else np.zeros_like(x) for r in range(n_deriv + 1)]
    out = np.empty((n_deriv + 1,) + x.shape + (K + 1,))
    for n in range(n_deriv + 1):
        acc = np.zeros((K + 1,) + x.shape)
        for m in range(n + 1):
            acc += math.comb(n, m) * wd[n - m] * pd[m]
        out[n] = np.moveaxis(acc, 0, -1) * 2.0**n  # d/ds = 2 d/dx
    out.setflags(write=False)
    return out


def angle_jerk_profile(s, n_deriv: int = 3) -> np.ndarray:
    r"""The minimum-jerk profile :math:`\sigma(s) = 10s^3 - 15s^4 + 6s^5` and its derivatives.

    Returns shape ``(n_deriv + 1,) + s.shape``; ``out[m]`` is
    :math:`d^m\sigma/ds^m`. The angle-jerk trajectory of Eq. (5) is
    :math:`\theta^s + (\theta^f - \theta^s)\sigma(t/T)`.
    """
    s = np.asarray(s, dtype=float)
    out = np.empty((n_deriv + 1,) + s.shape)
    for m in range(n_deriv + 1):
        out[m] = P.polyval(s, _SIGMA_DERIVS[m]) if m <= 5 else 0.0
    return out


# Quintic Hermite basis on [0, 1]: value, first and second derivative at s = 0 (H00, H01, H02)
# and at s = 1 (H10, H11, H12); each is 1 in its own slot and 0 in the five others.
_HERMITE = np.array(
    [
        [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
        [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
        [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
        [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
        [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
        [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
    ]
)
_HERMITE_DERIVS = [[P.polyder(c, m) for c in _HERMITE] for m in range(6)]


def hermite_basis(s, n_deriv: int = 3) -> np.ndarray:
    r"""The quintic Hermite functions and their derivatives with respect to s.

    ``out[m, i, r]`` is :math:`d^m H_r/ds^m` at ``s[i]`` for
    ``r = 0..5`` = (H00, H01, H02, H10, H11, H12): the quintics whose value,
    first and second derivative at s = 0 and s = 1 are all zero but one,
    which is one. A segment of duration h from state (θ, θ', θ'') at its
    start to state (θ, θ', θ'') at its end is
    :math:`\theta_a H_{00} + h\theta_a' H_{01} + h^2\theta_a'' H_{02}
    + \theta_b H_{10} + h\theta_b' H_{11} + h^2\theta_b'' H_{12}`.
    H10 is the minimum-jerk profile :math:`10s^3 - 15s^4 + 6s^5`.
    """
    s = np.asarray(s, dtype=float)
    return _hermite_cached(s.tobytes(), s.shape, int(n_deriv)).copy()


@lru_cache(maxsize=512)
def _hermite_cached(s_bytes, shape, n_deriv):
    s = np.frombuffer(s_bytes, dtype=float).reshape(shape)
    out = np.zeros((n_deriv + 1,) + s.shape + (6,))
    for m in range(min(n_deriv, 5) + 1):
        for r in range(6):
            out[m, ..., r] = P.polyval(s, _HERMITE_DERIVS[m][r])
    out.setflags(write=False)
    return out


def series_tables(s, order: int, K: int):
    """The Hermite functions (order+1) m x 6 and the Jacobi functions (order+1) m x (K+1) of
    :func:`series_derivatives` at normalized times s (m,), rows (n, m); K = -1: no Jacobi part."""
    s = np.asarray(s, float)
    n = (int(order) + 1) * len(s)
    Hb = hermite_basis(s, order).reshape(n, 6)
    Q = basis(s, K, order).reshape(n, K + 1) if K >= 0 else np.zeros((n, 0))
    return Hb, Q


def hermite_weights(start, end, h) -> np.ndarray:
    r"""(b, 6, 2): the weights :math:`h^m a_m` and :math:`h^m b_m` (m = 0, 1, 2) of the six quintic
    Hermite functions of :func:`series_derivatives`, from the knot states ``start``, ``end``
    (b, 3, 2) (angle rad, velocity rad/s, acceleration rad/s²) and the durations ``h`` (b,), s."""
    h = np.asarray(h, float)
    hp = np.stack([np.ones_like(h), h, h * h], axis=1)[:, :, None]  # (b, 3, 1): h^m, exact products
    return np.concatenate([np.asarray(start, float) * hp, np.asarray(end, float) * hp], axis=1)


def series_derivatives(s, order: int, start, end, coeffs, h, tables=None) -> np.ndarray:
    r"""Time derivatives of segments represented as a quintic Hermite interpolant plus a Jacobi series.

    The one evaluator of the representation, used by the trajectory objects
    and the kernels alike. On a segment of duration h from knot state
    :math:`a = (\theta, \theta', \theta'')` to knot state b, at normalized
    times :math:`s = (t - t_0)/h`,

    .. math::
        \theta^{(n)}(t) = h^{-n}\Big[\sum_{m=0}^{2} h^m\big(a_m H_{0m}^{(n)}(s) + b_m H_{1m}^{(n)}(s)\big)
                          + \sum_{k=0}^{K} c_k Q_k^{(n)}(s)\Big]

    (:func:`hermite_basis`, :func:`basis`).

    Parameters
    ----------
    s : array_like (m,)
        Normalized times in [0, 1].
    order : int
        Highest derivative returned.
    start, end : array_like (b, 3, 2)
        Angle (rad), velocity (rad/s) and acceleration (rad/s²) of each segment's two knots.
    coeffs : array_like (b, K + 1, 2)
        Jacobi coefficients (rad); K + 1 = 0 for none.
    h : array_like (b,)
        Segment durations, s.
    tables : (ndarray, ndarray), optional
        :func:`series_tables` of the same s, order and K, for a caller that evaluates at the
        same times again and again (the Gomi–Osu rule's mean torques).

    Returns
    -------
    ndarray (order + 1, b, m, 2)
        Derivatives 0..order in physical time (rad/s^n).
    """
    s = np.asarray(s, float)
    a, b_, c = np.asarray(start, float), np.asarray(end, float), np.asarray(coeffs, float)
    h = np.asarray(h, float)
    n_seg, n_ord, m = len(h), int(order) + 1, len(s)
    w = hermite_weights(a, b_, h)  # (b, 6, 2)
    Hb, Q = tables if tables is not None else series_tables(s, order, c.shape[1] - 1)
    # matrix products (BLAS) over all segments and joints at once: (2b, 6) @ (6, n m)
    x = w.transpose(0, 2, 1).reshape(2 * n_seg, 6) @ Hb.T
    if c.shape[1]:
        x = c.transpose(0, 2, 1).reshape(2 * n_seg, -1) @ Q.T + x
    x = x.reshape(n_seg, 2, n_ord, m).transpose(2, 0, 3, 1)  # (n, b, m, 2)
    return x * (h[None, :] ** -np.arange(float(n_ord))[:, None])[:, :, None, None]


def series_derivatives_at(s, segment, order: int, states, coeffs, h) -> np.ndarray:
    r"""The derivatives of :func:`series_derivatives` with each time on its own segment.

    The same representation and formula, for a piecewise trajectory sampled at times that
    fall on different segments (a recording's clock): point p is evaluated on segment
    ``segment[p]`` only. One table of the basis functions serves all points; the points are
    taken in segment order (sorted and put back if they are not), so that each segment's
    points are one slice of it, and two matrix products per segment give their derivatives.
    :func:`series_derivatives` instead evaluates every segment at every time.

    Parameters
    ----------
    s : array_like (m,)
        Normalized times in [0, 1], each on its own segment.
    segment : array_like of int (m,)
        The segment of each time, 0 <= segment < S.
    order : int
        Highest derivative returned.
    states : array_like (S + 1, 3, 2)
        Angle (rad), velocity (rad/s) and acceleration (rad/s²) at the knots.
    coeffs : array_like (S, K + 1, 2)
        Jacobi coefficients of each segment (rad); K + 1 = 0 for none.
    h : array_like (S,)
        Segment durations, s.

    Returns
    -------
    ndarray (order + 1, m, 2)
        Derivatives 0..order in physical time (rad/s^n).
    """
    s = np.asarray(s, float)
    seg = np.asarray(segment, dtype=np.intp)
    states, c, h = np.asarray(states, float), np.asarray(coeffs, float), np.asarray(h, float)
    n_ord, m, S = int(order) + 1, len(s), len(h)
    w = hermite_weights(states[:-1], states[1:], h)  # (S, 6, 2)
    # the points in segment order (a clock's times are already), so that each segment's points
    # are one slice: per segment two matrix products (BLAS) on views of the one table
    perm = None if m < 2 or bool(np.all(seg[1:] >= seg[:-1])) else np.argsort(seg, kind="stable")
    if perm is not None:
        s, seg = s[perm], seg[perm]
    Hb, Q = series_tables(s, order, c.shape[1] - 1)
    Hb, Q = Hb.reshape(n_ord, m, 6), Q.reshape(n_ord, m, -1)
    scale = h[:, None] ** -np.arange(float(n_ord))  # (S, n): h^-n
    bounds = np.searchsorted(seg, np.arange(S + 1))
    x = np.empty((n_ord, m, 2))
    for j in range(S):
        a, b = bounds[j], bounds[j + 1]
        if a == b:
            continue
        xj = Hb[:, a:b] @ w[j]
        if c.shape[1]:
            xj += Q[:, a:b] @ c[j]
        x[:, a:b] = xj * scale[j][:, None, None]
    if perm is None:
        return x
    out = np.empty_like(x)
    out[:, perm] = x
    return out
