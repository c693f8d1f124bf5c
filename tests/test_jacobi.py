import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss
from scipy.special import eval_jacobi

from armtraj._basis.jacobi import angle_jerk_profile, basis, jacobi


def test_recurrence_matches_scipy():
    x = np.linspace(-1, 1, 41)
    for a in (6, 7, 9, 12):
        P = jacobi(30, a, x)
        ref = np.array([eval_jacobi(k, a, a, x) for k in range(31)])
        np.testing.assert_allclose(P, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())


def test_paper_monic_polynomials_are_proportional():
    # Appendix A: P0 = 1, P1 = x, P2 = x^2 - 1/15 (monic)
    x = np.linspace(-1, 1, 9)
    P = jacobi(2, 6, x)
    np.testing.assert_allclose(P[1] / P[1][-1], x)
    np.testing.assert_allclose(P[2] / (P[2][-1] - P[2][4]), x**2 - 1 / 15)


def test_derivatives_match_finite_differences():
    s = np.linspace(0.02, 0.98, 13)
    B = basis(s, 25, 6)
    h = 1e-6
    for m in range(6):
        fd = (basis(s + h, 25, 6)[m] - basis(s - h, 25, 6)[m]) / (2 * h)
        np.testing.assert_allclose(B[m + 1], fd, rtol=1e-6, atol=1e-6 * np.abs(B[m + 1]).max())


def test_orthonormal_in_x():
    x, w = leggauss(100)
    Q = basis((x + 1) / 2, 40, 0)[0]
    np.testing.assert_allclose((Q * w[:, None]).T @ Q, np.eye(41), atol=1e-11)


def test_boundary_conditions_hold_exactly():
    B = basis(np.array([0.0, 1.0]), 60, 6)
    assert np.all(B[:3] == 0.0)
    assert np.all(np.abs(B[3]) > 0)  # the third derivative is free


def test_angle_jerk_profile():
    s = np.linspace(0, 1, 11)
    p = angle_jerk_profile(s, 6)
    np.testing.assert_allclose(p[0], 10 * s**3 - 15 * s**4 + 6 * s**5)
    np.testing.assert_allclose(p[3], 60 - 360 * s + 360 * s**2)
    assert np.all(p[6] == 0)
    np.testing.assert_allclose(p[:3, [0, -1]], [[0, 1], [0, 0], [0, 0]], atol=1e-15)


@pytest.mark.parametrize("in_order", [True, False])
def test_series_derivatives_at_is_each_segments_own_evaluation(in_order):
    """Each time evaluated on its own segment (a recording's clock on a piecewise trajectory) gives
    what evaluating that segment alone at that time gives (series_derivatives), for every
    derivative order and with or without Jacobi terms."""
    from armtraj._basis.jacobi import series_derivatives, series_derivatives_at

    rng = np.random.default_rng(3)
    S = 5
    h = rng.uniform(0.05, 0.4, S)
    states = rng.normal(0, 1, (S + 1, 3, 2))
    for K1 in (0, 1, 13):
        coeffs = rng.normal(0, 0.05, (S, K1, 2))
        seg = rng.choice([0, 1, 3, 4], 200)  # segment 2 has no time
        s = rng.uniform(0, 1, 200)
        if in_order:
            seg = np.sort(seg)
        s[:5] = [0.0, 1.0, 0.0, 1.0, 0.5]
        got = series_derivatives_at(s, seg, 6, states, coeffs, h)
        assert got.shape == (7, 200, 2)
        want = np.stack(
            [
                series_derivatives(
                    s[p : p + 1], 6, states[j : j + 1], states[j + 1 : j + 2], coeffs[j : j + 1], h[j : j + 1]
                )[:, 0, 0]
                for p, j in enumerate(seg)
            ],
            axis=1,
        )
        for n in range(7):  # each order against its own scale (h^-n spans ten decades)
            np.testing.assert_allclose(got[n], want[n], rtol=1e-12, atol=1e-13 * np.abs(want[n]).max())
