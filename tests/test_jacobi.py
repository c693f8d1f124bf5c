import numpy as np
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
