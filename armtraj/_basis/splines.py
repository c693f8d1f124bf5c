r"""Minimum-jerk quintic splines through via points at given times.

The minimizer of :math:`\tfrac12\int_0^T |x'''|^2 dt` through positions
:math:`x_i` at times :math:`t_i`, with given velocity and acceleration at the
ends, is a quintic on each segment with :math:`x, x', \dots, x^{(4)}`
continuous at the interior knots (the Euler–Lagrange equation
:math:`x^{(6)} = 0` on each segment; the natural conditions at a knot whose
velocity and acceleration are free make the third and fourth derivatives
continuous; only :math:`x^{(5)}` jumps). This is the via-point solution of
Flash & Hogan (1985) for the hand (minimum hand jerk) and its joint-space
analogue (minimum angle jerk).

Each segment is written as the quintic Hermite interpolant of its end states
(:func:`armtraj._jacobi.hermite_basis`); the interior velocities and
accelerations solve the linear continuity conditions for the third and
fourth derivatives. Pure numerics.
"""

from __future__ import annotations

import functools

import numpy as np

from armtraj._basis.jacobi import gauss_legendre, hermite_basis

__all__ = [
    "quintic_spline_states",
    "spline_derivatives",
    "spline_cost",
    "spline_segment_costs",
    "spline_duration_gradient",
]

_H = hermite_basis(np.array([0.0, 1.0]), 5)  # (6 orders, s in {0, 1}, 6 functions)


def quintic_spline_states(knots, positions, start_state=None, end_state=None) -> np.ndarray:
    """Knot states of the minimum-jerk spline.

    Parameters
    ----------
    knots : array_like (n + 1,)
        Increasing times (s).
    positions : array_like (n + 1, d)
        Positions at the knots (any units u; d coordinates).
    start_state, end_state : array_like (2, d), optional
        Velocity (u/s) and acceleration (u/s²) at the first and last knot;
        zero by default (rest to rest).

    Returns
    -------
    ndarray (n + 1, 3, d)
        Position, velocity and acceleration at every knot.
    """
    t = np.asarray(knots, dtype=float)
    x = np.asarray(positions, dtype=float)
    n, d = len(t) - 1, x.shape[1]
    states = np.zeros((n + 1, 3, d))
    states[:, 0] = x
    if start_state is not None:
        states[0, 1:] = start_state
    if end_state is not None:
        states[-1, 1:] = end_state
    if n == 1:
        return states
    h = np.diff(t)
    m = n - 1
    seg, expo, const, knot, order, col = _continuity_terms(n)
    # h ** k as Python floats, as a scalar loop takes them (NumPy's own power may round h ** -1
    # otherwise); then each term's coefficient, sign * h**k * H, in that order of operations
    powers = np.array([[float(hs) ** k for hs in h] for k in (-4, -3, -2, -1)])
    coef = const[0] * powers[expo + 4, seg] * const[1]
    # the twelve terms of every row added in order (left segment then right, its two knots,
    # position to acceleration), all rows at once: the fixed ones to the right side, the free
    # ones to their column of A (a term of the other kind adds an exact zero, to a dummy column)
    fixed = col == 2 * m
    terms = np.where(fixed[..., None], coef[..., None] * states[knot, order], 0.0)  # (2m, 12, d)
    rhs = np.zeros((2 * m, d))
    for j in range(12):
        rhs -= terms[:, j]
    A = np.zeros((2 * m, 2 * m + 1))
    # np.add.at adds in index order (row by row, term by term), as the terms' loop did
    np.add.at(A, (np.arange(2 * m)[:, None], col), np.where(fixed, 0.0, coef))
    A = A[:, :-1]
    sol = np.linalg.solve(A, rhs)
    states[1:-1, 1:] = sol.reshape(m, 2, d)
    return states


@functools.lru_cache(maxsize=64)
def _continuity_terms(n: int):
    """The terms of the knot conditions of :func:`quintic_spline_states` for n segments, (2(n-1), 12) each.

    Row 2(i-1) + r of the conditions is order o = 3 + r at interior knot i: x^(o)(t_i-) - x^(o)(t_i+) = 0.
    Its terms, in order: the left segment (i - 1, which ends there: s = 1, sign +1) then the right
    one (i, s = 0, sign -1); each segment's first knot then its second; position, velocity,
    acceleration. Returns the segment of each term, the power of h it takes, the constants
    (sign, Hermite coefficient) (2, rows, 12), the knot and the order (0-2) of the state it
    multiplies, and its column of A ((v_i, a_i) of the interior knots; 2(n-1) for a fixed state,
    which goes to the right side: positions, and the end knots' states).
    """
    m = n - 1
    shape = (2 * m, 12)
    seg, expo, knot, order, col = (np.empty(shape, np.int64) for _ in range(5))
    const = np.empty((2,) + shape)
    for i in range(1, n):
        for r_o, o in enumerate((3, 4)):
            row = 2 * (i - 1) + r_o
            j = 0
            for sg, side, sign in ((i - 1, 1, 1.0), (i, 0, -1.0)):
                for kn, offs in ((sg, 0), (sg + 1, 3)):
                    for m_ord in range(3):
                        seg[row, j], expo[row, j], knot[row, j], order[row, j] = sg, m_ord - o, kn, m_ord
                        const[0, row, j], const[1, row, j] = sign, _H[o, side, offs + m_ord]
                        col[row, j] = 2 * m if m_ord == 0 or kn in (0, n) else 2 * (kn - 1) + (m_ord - 1)
                        j += 1
    for a in (seg, expo, const, knot, order, col):
        a.setflags(write=False)
    return seg, expo, const, knot, order, col


def spline_derivatives(knots, states, t, order: int = 3) -> np.ndarray:
    """Derivatives of the spline of ``states`` at times t, shape (order + 1, len(t), d)."""
    knots = np.asarray(knots, float)
    t = np.asarray(t, float)
    seg = np.clip(np.searchsorted(knots, t, side="left") - 1, 0, len(knots) - 2)
    out = np.empty((order + 1, t.size, states.shape[-1]))
    for j in np.unique(seg):
        idx = np.nonzero(seg == j)[0]
        h = knots[j + 1] - knots[j]
        s = (t[idx] - knots[j]) / h
        Hb = hermite_basis(s, order)
        w = np.concatenate([states[j] * (h ** np.arange(3))[:, None], states[j + 1] * (h ** np.arange(3))[:, None]])
        out[:, idx] = (Hb @ w) * (h ** -np.arange(order + 1))[:, None, None]
    return out


def spline_cost(knots, states) -> float:
    r"""Exact :math:`\tfrac12\int |x'''|^2 dt` of the spline (x''' is quadratic on each segment)."""
    xg, wg = gauss_legendre(4)
    knots = np.asarray(knots, float)
    total = 0.0
    for j in range(len(knots) - 1):
        a, b = knots[j], knots[j + 1]
        tt = (b - a) / 2 * xg + (a + b) / 2
        jerk = spline_derivatives(knots[j : j + 2], states[j : j + 2], tt, 3)[3]
        total += 0.5 * (b - a) / 2 * float(np.sum(wg[:, None] * jerk**2))
    return total


def _segment_parts(knots, states, j, s, order):
    """A_m^(n)(s) of segment j: the parts of the derivatives that scale as h^(m-n)."""
    Hb = hermite_basis(s, order)  # (order+1, q, 6)
    a, b = states[j], states[j + 1]
    return [Hb[..., m : m + 1] * a[m] + Hb[..., 3 + m : 4 + m] * b[m] for m in range(3)]  # each (order+1, q, d)


def _segment_jerks(knots, states):
    """Per segment: h, the Gauss weights, the jerk and its derivative with respect to h at fixed states."""
    xg, wg = gauss_legendre(4)
    s, w = (xg + 1) / 2, wg / 2
    knots = np.asarray(knots, float)
    for j in range(len(knots) - 1):
        h = knots[j + 1] - knots[j]
        A = _segment_parts(knots, states, j, s, 3)
        jerk = sum(A[m][3] * h ** (m - 3.0) for m in range(3))
        djerk = sum(A[m][3] * (m - 3.0) * h ** (m - 4.0) for m in range(3))
        yield h, w[:, None], jerk, djerk


def spline_segment_costs(knots, states) -> np.ndarray:
    r"""½∫|x'''|² dt of each segment (exact: Gauss–Legendre with 4 nodes on a quartic)."""
    return np.array([0.5 * h * float(np.sum(w * jerk**2)) for h, w, jerk, _ in _segment_jerks(knots, states)])


def spline_duration_gradient(knots, states) -> np.ndarray:
    r"""∂C/∂h_j of the spline cost at fixed knot states (positions, velocities, accelerations).

    With the velocities and accelerations those of the optimal spline, this
    is the derivative of the optimal cost with respect to the duration of
    each segment (envelope theorem). On a segment,
    :math:`x''' = \sum_m h^{m-3} A_m'''(s)`, so
    :math:`C_j = \tfrac h2\int_0^1 |x'''|^2 ds` and
    :math:`\partial C_j/\partial h = \tfrac12\int|x'''|^2 ds + h\int x'''\cdot\sum_m (m-3)h^{m-4}A_m'''\,ds`.
    """
    return np.array(
        [
            0.5 * float(np.sum(w * jerk**2)) + h * float(np.sum(w * jerk * djerk))
            for h, w, jerk, djerk in _segment_jerks(knots, states)
        ]
    )
