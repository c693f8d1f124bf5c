"""Minimum-jerk quintic splines through via points (armtraj/_basis/splines.py)."""

import numpy as np
import pytest

from armtraj._basis.jacobi import hermite_basis
from armtraj._basis.splines import quintic_spline_states, spline_derivatives

_H = hermite_basis(np.array([0.0, 1.0]), 5)


def _states_by_loops(t, x, start_state, end_state):
    """The knot conditions assembled one term at a time (the module's former loop form)."""
    n, d = len(t) - 1, x.shape[1]
    rest = np.zeros((2, d))
    states = np.concatenate([x[:, None], np.zeros((n + 1, 2, d))], axis=1)
    states[0, 1:], states[-1, 1:] = (rest if s is None else s for s in (start_state, end_state))
    h = np.diff(t)
    m = n - 1
    A, rhs = np.zeros((2 * m, 2 * m)), np.zeros((2 * m, d))
    for i in range(1, n):
        for r_o, o in enumerate((3, 4)):
            row = 2 * (i - 1) + r_o
            for seg, side, sign in ((i - 1, 1, 1.0), (i, 0, -1.0)):
                for knot, offs in ((seg, 0), (seg + 1, 3)):
                    for m_ord in range(3):
                        coef = sign * float(h[seg]) ** (m_ord - o) * _H[o, side, offs + m_ord]
                        if m_ord == 0 or knot in (0, n):
                            rhs[row] -= coef * states[knot, m_ord]
                        else:
                            A[row, 2 * (knot - 1) + (m_ord - 1)] += coef
    states[1:-1, 1:] = np.linalg.solve(A, rhs).reshape(m, 2, d)
    return states


@pytest.mark.parametrize("n", [2, 3, 8, 21])
def test_knot_states_have_the_bits_of_the_term_by_term_assembly(rng, n):
    t = np.cumsum(rng.uniform(0.05, 1.0, n + 1))
    x = rng.normal(size=(n + 1, 2))
    s0, s1 = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    np.testing.assert_array_equal(quintic_spline_states(t, x, s0, s1), _states_by_loops(t, x, s0, s1))
    np.testing.assert_array_equal(quintic_spline_states(t, x), _states_by_loops(t, x, None, None))


def test_the_spline_meets_its_knot_conditions(rng):
    """Through the positions, the end states as given, and the third and fourth derivatives
    continuous at every interior knot (only the fifth jumps)."""
    n = 6
    t = np.cumsum(rng.uniform(0.1, 0.8, n + 1))
    x = rng.normal(size=(n + 1, 3))
    s0 = rng.normal(size=(2, 3))
    states = quintic_spline_states(t, x, s0)
    np.testing.assert_array_equal(states[:, 0], x)
    np.testing.assert_array_equal(states[0, 1:], s0)
    np.testing.assert_array_equal(states[-1, 1:], 0.0)
    eps = 1e-9
    for tk in t[1:-1]:
        left = spline_derivatives(t, states, np.array([tk - eps]), 4)[:, 0]
        right = spline_derivatives(t, states, np.array([tk + eps]), 4)[:, 0]
        scale = np.abs(left).max(axis=1) + 1.0
        np.testing.assert_allclose(left[3:5], right[3:5], atol=1e-6 * scale[3:5, None].max())


def test_one_segment_is_the_hermite_interpolant_of_the_end_states(rng):
    x = rng.normal(size=(2, 2))
    s0 = rng.normal(size=(2, 2))
    states = quintic_spline_states([0.0, 0.7], x, s0)
    np.testing.assert_array_equal(states[0, 1:], s0)
    np.testing.assert_array_equal(states[1, 1:], 0.0)
